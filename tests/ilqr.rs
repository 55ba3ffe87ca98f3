//! Statements about the iLQR solver and the walking cost.

mod ilqr_toys;

use ilqr_toys::{Cliff, Linear, ToyWalker};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use stepwise::cost::{
    Cost, Flat, FootholdCost, GaussianBump, LocalQuadratic, QuadraticCost, WalkingCost,
    WalkingCostSettings,
};
use stepwise::ilqr::{
    BoxQpSettings, Dynamics, MAX_HORIZON, Settings, SetupError, Solution, Solver, Status, Tail,
    solve_box_qp,
};

type V4 = SVector<f64, 4>;
type V6 = SVector<f64, 6>;

const N: usize = 10;

/// A bump whose flank sits on the toy walker's passive 4th foothold (p_4 = 2.0).
fn bump() -> GaussianBump {
    GaussianBump {
        height: 5.0,
        center: 2.03,
        width: 0.1,
    }
}

fn walking_cost<F: FootholdCost>(f: F) -> WalkingCost<F> {
    WalkingCost::new(V4::zeros(), f, WalkingCostSettings::default()).unwrap()
}

/// True cost of a control sequence, rolled out from `x0` (None if it falls).
fn rollout_cost<const NX: usize, const NU: usize>(
    dynamics: &impl Dynamics<NX, NU>,
    cost: &impl Cost<NX, NU>,
    x0: &SVector<f64, NX>,
    us: &[SVector<f64, NU>],
) -> Option<f64> {
    let mut x = *x0;
    let mut j = 0.0;
    for (n, u) in us.iter().enumerate() {
        j += cost.stage_cost(n, &x, u);
        x = dynamics.step(&x, u)?;
    }
    Some(j + cost.final_cost(&x))
}

fn solve_bump(walker: &ToyWalker) -> Solution<4, 6> {
    let cost = walking_cost(bump());
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    solver
        .solve(&V4::zeros(), &[V6::zeros(); N], walker, &cost)
        .unwrap()
        .clone()
}

// ---------------------------------------------------------------- linear–quadratic

#[test]
fn linear_quadratic_problem_is_solved_in_one_newton_step_to_the_riccati_solution() {
    let a = SMatrix::<f64, 3, 3>::new(1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.05, -0.02, 0.95);
    let b = SMatrix::<f64, 3, 2>::new(0.0, 0.01, 0.1, 0.0, 0.02, 0.1);
    let q = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from([1.0, 0.5, 0.2]));
    let r = SMatrix::<f64, 2, 2>::new(0.1, 0.02, 0.02, 0.3);
    let q_final = q * 50.0;
    let dynamics = Linear::unbounded(a, b);
    let cost = QuadraticCost {
        x_ref: SVector::zeros(),
        q,
        r,
        q_final,
    };
    let x0 = SVector::from([1.0, -0.5, 0.3]);

    // Discrete Riccati recursion: P_N = Q_N, K_n = −(R + BᵀPB)⁻¹BᵀPA, P_n = Q + AᵀP(A + BK).
    let mut p = vec![SMatrix::<f64, 3, 3>::zeros(); N + 1];
    let mut k = vec![SMatrix::<f64, 2, 3>::zeros(); N];
    p[N] = q_final;
    for n in (0..N).rev() {
        let s = r + b.transpose() * p[n + 1] * b;
        k[n] = -s.try_inverse().unwrap() * b.transpose() * p[n + 1] * a;
        p[n] = q + a.transpose() * p[n + 1] * (a + b * k[n]);
    }

    let mut solver = Solver::<3, 2>::new(N, Settings::default()).unwrap();
    let sol = solver
        .solve(&x0, &[SVector::zeros(); N], &dynamics, &cost)
        .unwrap();

    assert_eq!(sol.status, Status::Converged);
    // Iteration 1 takes the full Newton step; iteration 2 only finds nothing left to do.
    assert_eq!(sol.history[0].step_size, 1.0);
    assert!(sol.iterations <= 2, "iterations = {}", sol.iterations);
    let j_star = 0.5 * x0.dot(&(p[0] * x0));
    assert!(
        (sol.history[0].cost - j_star).abs() <= 1e-12 * j_star,
        "{} vs {}",
        sol.history[0].cost,
        j_star
    );
    for n in 0..N {
        assert!((sol.k_fb[n] - k[n]).amax() < 1e-10, "K_{n} differs");
        // Cost-to-go from stage n along the plan equals ½ x_nᵀ P_n x_n.
        let to_go: f64 = (n..N)
            .map(|m| cost.stage_cost(m, &sol.xs[m], &sol.us[m]))
            .sum::<f64>()
            + cost.final_cost(&sol.xs[N]);
        let v_n = 0.5 * sol.xs[n].dot(&(p[n] * sol.xs[n]));
        assert!(
            (to_go - v_n).abs() <= 1e-10 * (1.0 + v_n),
            "V_{n}: {to_go} vs {v_n}"
        );
        assert!((sol.us[n] - k[n] * sol.xs[n]).amax() < 1e-10);
    }
}

// ---------------------------------------------------------------- nonlinear toy walker

#[test]
fn cost_never_increases_across_iterations() {
    let walker = ToyWalker::default();
    let cost = walking_cost(bump());
    let j0 = rollout_cost(&walker, &cost, &V4::zeros(), &[V6::zeros(); N]).unwrap();
    let sol = solve_bump(&walker);
    assert!(sol.history.len() >= 2, "a nontrivial solve");
    let mut previous = j0;
    for it in &sol.history {
        assert!(it.cost <= previous, "{} > {}", it.cost, previous);
        if it.step_size > 0.0 {
            assert!(it.cost < previous, "an accepted step must lower the cost");
        }
        previous = it.cost;
    }
    assert!(sol.cost < j0);
}

#[test]
fn optimised_foothold_leaves_the_bump_and_gait_returns_to_passive() {
    let walker = ToyWalker::default();
    let sol = solve_bump(&walker);
    let bump = bump();
    let passive_cost = bump.cost(2.0);
    assert_eq!(sol.status, Status::Converged, "{:?}", sol.history);
    let p4 = sol.xs[4][3];
    assert!(
        bump.cost(p4) < 0.2 * passive_cost,
        "p_4 = {p4}: c = {} (passive c = {passive_cost})",
        bump.cost(p4)
    );
    for n in 1..=N {
        assert!(
            bump.cost(sol.xs[n][3]) < 0.2 * passive_cost,
            "foothold {n} on the bump"
        );
    }
    let final_dev = sol.xs[N].fixed_rows::<3>(0).amax();
    assert!(
        final_dev < 1e-2,
        "final deviation from the passive gait {final_dev}"
    );
    assert!(sol.terrain_cost < 0.2 * passive_cost);
}

#[test]
fn reported_cost_is_the_true_cost_of_the_accepted_rollout() {
    // A deliberately poor local model (curvature and slope exaggerated): the expansion differs
    // from the truth, the accepted cost must not.
    struct Exaggerated(GaussianBump);
    impl FootholdCost for Exaggerated {
        fn cost(&self, p: f64) -> f64 {
            self.0.cost(p)
        }
        fn local(&self, p0: f64) -> LocalQuadratic {
            let l = self.0.local(p0);
            LocalQuadratic {
                slope: 3.0 * l.slope,
                curvature: 10.0 * l.curvature.abs(),
                ..l
            }
        }
        fn smoothed(&self, p0: f64, sigma: f64) -> LocalQuadratic {
            self.0.smoothed(p0, sigma)
        }
    }
    let walker = ToyWalker::default();
    let cost = walking_cost(Exaggerated(bump()));
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let sol = solver
        .solve(&V4::zeros(), &[V6::zeros(); N], &walker, &cost)
        .unwrap();
    let truth = rollout_cost(&walker, &cost, &V4::zeros(), &sol.us).unwrap();
    assert_eq!(sol.cost.to_bits(), truth.to_bits());
    assert_eq!(sol.history.last().unwrap().cost.to_bits(), truth.to_bits());
    // Terrain part: the true bump at the true footholds.
    let terrain: f64 = (1..=N).map(|n| bump().cost(sol.xs[n][3])).sum();
    assert!((sol.terrain_cost - terrain).abs() < 1e-12);
    // The states are the rollout of the controls through the true map.
    let mut x = V4::zeros();
    for n in 0..N {
        x = walker.step(&x, &sol.us[n]).unwrap();
        assert_eq!(x, sol.xs[n + 1]);
    }
}

#[test]
fn flat_terrain_from_the_passive_gait_stays_passive() {
    let walker = ToyWalker::default();
    let cost = walking_cost(Flat);
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let sol = solver
        .solve(&V4::zeros(), &[V6::zeros(); N], &walker, &cost)
        .unwrap();
    assert_eq!(sol.status, Status::Converged);
    assert_eq!(sol.iterations, 1);
    assert!(sol.us.iter().all(|u| *u == V6::zeros()));
    assert_eq!(sol.cost, 0.0);
}

#[test]
fn controls_stay_within_bounds_exactly_and_reach_them() {
    let walker = ToyWalker {
        impulse_max: 0.05,
        gain_max: 0.5,
        ..ToyWalker::default()
    };
    let sol = solve_bump(&walker);
    let (lower, upper) = walker.control_bounds();
    let mut at_upper = 0;
    for u in &sol.us {
        for i in 0..6 {
            assert!(lower[i] <= u[i] && u[i] <= upper[i], "u_{i} = {}", u[i]);
            at_upper += usize::from(u[i] == upper[i]);
        }
    }
    assert!(at_upper > 0, "tight bounds should be active: {:?}", sol.us);
    assert!(sol.cost.is_finite());
}

#[test]
fn rollouts_that_fall_are_rejected() {
    // Target beyond the cliff: the full Newton step falls, the plan must stop at the edge.
    let cliff = Cliff {
        cliff: 1.5,
        ..Cliff::default()
    };
    let cost = QuadraticCost::<1, 1> {
        x_ref: SVector::repeat(3.0),
        q: SMatrix::zeros(),
        r: SMatrix::repeat(0.01),
        q_final: SMatrix::repeat(100.0),
    };
    let x0 = SVector::repeat(0.0);
    let us0 = [SVector::<f64, 1>::zeros(); 3];
    let j0 = rollout_cost(&cliff, &cost, &x0, &us0).unwrap();
    let mut solver = Solver::<1, 1>::new(3, Settings::default()).unwrap();
    let sol = solver.solve(&x0, &us0, &cliff, &cost).unwrap().clone();
    assert!(
        cliff.falls.get() > 0,
        "the test must exercise a falling candidate"
    );
    assert_ne!(sol.status, Status::InitialRolloutFailed);
    assert!(sol.cost < j0);
    assert!(sol.xs.iter().all(|x| x[0] <= 1.5));
    assert!(
        sol.xs[3][0] > 1.0,
        "it still walks towards the target: {:?}",
        sol.xs
    );
    let truth = rollout_cost(&cliff, &cost, &x0, &sol.us).expect("the plan does not fall");
    assert_eq!(truth.to_bits(), sol.cost.to_bits());
}

/// `x⁺ = x + u` with no cliff inside the horizon, but from beyond `edge` the motion cannot go
/// on: [`Dynamics::terminal_viable`] is false there.
struct Edge {
    edge: f64,
}

impl Dynamics<1, 1> for Edge {
    fn step(&self, x: &SVector<f64, 1>, u: &SVector<f64, 1>) -> Option<SVector<f64, 1>> {
        Some(x + u)
    }
    fn linearize(
        &self,
        x: &SVector<f64, 1>,
        u: &SVector<f64, 1>,
    ) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>)> {
        Some((self.step(x, u)?, SMatrix::identity(), SMatrix::identity()))
    }
    fn control_bounds(&self) -> (SVector<f64, 1>, SVector<f64, 1>) {
        (
            SVector::repeat(f64::NEG_INFINITY),
            SVector::repeat(f64::INFINITY),
        )
    }
    fn terminal_viable(&self, x: &SVector<f64, 1>) -> bool {
        x[0] <= self.edge
    }
}

#[test]
fn a_plan_that_ends_where_the_motion_cannot_go_on_is_rejected() {
    // The target lies past the edge: unconstrained, the plan would end near 3; it must end
    // at or before the edge, still moving towards the target. A start that ends past the
    // edge is an infeasible start, as one that falls.
    let edge = Edge { edge: 1.5 };
    let cost = QuadraticCost::<1, 1> {
        x_ref: SVector::repeat(3.0),
        q: SMatrix::zeros(),
        r: SMatrix::repeat(0.01),
        q_final: SMatrix::repeat(100.0),
    };
    let x0 = SVector::repeat(0.0);
    let mut solver = Solver::<1, 1>::new(3, Settings::default()).unwrap();
    let sol = solver
        .solve(&x0, &[SVector::zeros(); 3], &edge, &cost)
        .unwrap()
        .clone();
    assert_ne!(sol.status, Status::InitialRolloutFailed);
    assert!(sol.xs[3][0] <= 1.5 && sol.xs[3][0] > 1.0, "{:?}", sol.xs);
    let free = Linear::<1, 1>::unbounded(SMatrix::identity(), SMatrix::identity());
    let unconstrained = Solver::<1, 1>::new(3, Settings::default())
        .unwrap()
        .solve(&x0, &[SVector::zeros(); 3], &free, &cost)
        .unwrap()
        .clone();
    assert!(unconstrained.xs[3][0] > 2.5, "{:?}", unconstrained.xs);
    let past = solver
        .solve(&x0, &[SVector::repeat(0.6); 3], &edge, &cost)
        .unwrap();
    assert_eq!(past.status, Status::InitialRolloutFailed);
}

#[test]
fn an_initial_guess_that_falls_is_a_status_not_an_error() {
    let cliff = Cliff {
        cliff: 1.5,
        ..Cliff::default()
    };
    let cost = QuadraticCost::<1, 1> {
        x_ref: SVector::zeros(),
        q: SMatrix::repeat(1.0),
        r: SMatrix::repeat(1.0),
        q_final: SMatrix::repeat(1.0),
    };
    let mut solver = Solver::<1, 1>::new(3, Settings::default()).unwrap();
    let sol = solver
        .solve(
            &SVector::repeat(0.0),
            &[SVector::repeat(2.0); 3],
            &cliff,
            &cost,
        )
        .unwrap();
    assert_eq!(sol.status, Status::InitialRolloutFailed);
}

#[test]
fn same_inputs_give_identical_bits_even_on_a_reused_solver() {
    let walker = ToyWalker::default();
    let cost = walking_cost(bump());
    let x0 = SVector::from([0.05, -0.02, 0.01, 0.0]);
    let guess = [V6::from([0.1, 0.0, 1.0, 0.0, 0.0, 0.0]); N];

    let mut fresh = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let a = fresh.solve(&x0, &guess, &walker, &cost).unwrap().clone();

    let mut reused = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    reused
        .solve(
            &V4::zeros(),
            &[V6::zeros(); N],
            &walker,
            &walking_cost(Flat),
        )
        .unwrap();
    reused
        .solve(&V4::zeros(), &[V6::zeros(); N], &walker, &cost)
        .unwrap();
    let b = reused.solve(&x0, &guess, &walker, &cost).unwrap().clone();

    let bits = |s: &Solution<4, 6>| {
        let mut v = solution_bits(s);
        for it in &s.history {
            v.extend([
                it.cost.to_bits(),
                it.terrain_cost.to_bits(),
                it.step_size.to_bits(),
                it.mu.to_bits(),
                it.expected_reduction.to_bits(),
            ]);
        }
        v
    };
    assert_eq!(a.status, b.status);
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn shifted_plan_warm_starts_the_next_step() {
    let walker = ToyWalker::default();
    let cost = walking_cost(bump());
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let cold = solver
        .solve(&V4::zeros(), &[V6::zeros(); N], &walker, &cost)
        .unwrap()
        .clone();

    solver.shift(Tail::RepeatLast);
    assert_eq!(solver.solution().us[..N - 1], cold.us[1..]);
    assert_eq!(solver.solution().us[N - 1], cold.us[N - 1]);

    // The walker took step 0 as planned; replan from x_1 (the cost's stage 0 is now step 1).
    let x1 = cold.xs[1];
    let warm = solver.solve_warm(&x1, &walker, &cost).unwrap();
    assert_eq!(warm.status, Status::Converged);
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {}",
        warm.iterations,
        cold.iterations
    );

    solver.shift(Tail::Zero);
    assert_eq!(solver.solution().us[N - 1], V6::zeros());
    assert_eq!(solver.solution().k_fb[N - 1], SMatrix::<f64, 6, 4>::zeros());
}

#[test]
fn running_out_of_iterations_is_a_status_with_the_best_plan_so_far() {
    let walker = ToyWalker::default();
    let cost = walking_cost(bump());
    let settings = Settings {
        max_iterations: 2,
        ..Settings::default()
    };
    let mut solver = Solver::<4, 6>::new(N, settings).unwrap();
    let sol = solver
        .solve(&V4::zeros(), &[V6::zeros(); N], &walker, &cost)
        .unwrap();
    assert_eq!(sol.status, Status::MaxIterations);
    assert_eq!(sol.iterations, 2);
    assert_eq!(sol.history.len(), 2);
    let truth = rollout_cost(&walker, &cost, &V4::zeros(), &sol.us).unwrap();
    assert_eq!(truth.to_bits(), sol.cost.to_bits());
}

#[test]
fn a_linearisation_that_fails_or_a_hopeless_hessian_is_a_status() {
    struct NoJacobians;
    impl Dynamics<1, 1> for NoJacobians {
        fn step(&self, x: &SVector<f64, 1>, u: &SVector<f64, 1>) -> Option<SVector<f64, 1>> {
            Some(x + u)
        }
        fn linearize(
            &self,
            _: &SVector<f64, 1>,
            _: &SVector<f64, 1>,
        ) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>)> {
            None
        }
        fn control_bounds(&self) -> (SVector<f64, 1>, SVector<f64, 1>) {
            (SVector::repeat(-1.0), SVector::repeat(1.0))
        }
    }
    let cost = |r: f64| QuadraticCost::<1, 1> {
        x_ref: SVector::repeat(1.0),
        q: SMatrix::repeat(1.0),
        r: SMatrix::repeat(r),
        q_final: SMatrix::repeat(1.0),
    };
    let mut solver = Solver::<1, 1>::new(3, Settings::default()).unwrap();
    let x0 = SVector::zeros();
    let guess = [SVector::zeros(); 3];
    let sol = solver.solve(&x0, &guess, &NoJacobians, &cost(1.0)).unwrap();
    assert_eq!(sol.status, Status::LinearizationFailed);

    // q_uu = r + … stays indefinite for every μ ≤ mu_max.
    let linear = Linear::unbounded(SMatrix::<f64, 1, 1>::identity(), SMatrix::identity());
    let sol = solver.solve(&x0, &guess, &linear, &cost(-1e12)).unwrap();
    assert_eq!(sol.status, Status::BackwardPassFailed);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]
    #[test]
    fn from_any_start_bounds_hold_and_the_cost_only_goes_down(
        e in proptest::collection::vec(-0.2..0.2f64, 3),
        impulse_max in 0.01..1.0f64,
        gain_max in 0.1..20.0f64,
        center in 1.0..4.0f64,
    ) {
        let walker = ToyWalker { impulse_max, gain_max, ..ToyWalker::default() };
        let cost = walking_cost(GaussianBump { center, ..bump() });
        let x0 = V4::from([e[0], e[1], e[2], 0.0]);
        let j0 = rollout_cost(&walker, &cost, &x0, &[V6::zeros(); N]).unwrap();
        let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
        let sol = solver.solve(&x0, &[V6::zeros(); N], &walker, &cost).unwrap();
        let (lower, upper) = walker.control_bounds();
        for u in &sol.us {
            for i in 0..6 {
                prop_assert!(lower[i] <= u[i] && u[i] <= upper[i]);
            }
        }
        let mut previous = j0;
        for it in &sol.history {
            prop_assert!(it.cost <= previous);
            previous = it.cost;
        }
        prop_assert!(sol.status != Status::InitialRolloutFailed);
    }
}

// ---------------------------------------------------------------- cost

#[test]
fn walking_cost_expansion_matches_finite_differences_and_skips_stage_zero_terrain() {
    let settings = WalkingCostSettings {
        terrain_curvature_floor: f64::NEG_INFINITY, // the exact Gaussian expansion
        ..WalkingCostSettings::default()
    };
    let x_ref = V4::from([-0.2, 1.0, 0.4, 123.0]);
    let cost = WalkingCost::new(x_ref, bump(), settings).unwrap();
    let x = V4::from([-0.15, 1.1, 0.3, 2.0]);
    let u = V6::from([0.2, 0.1, 3.0, -2.0, 1.0, 0.5]);
    let e = cost.stage_expansion(3, &x, &u);
    assert_eq!(e.l, cost.stage_cost(3, &x, &u));
    let h = 1e-5;
    for i in 0..4 {
        let mut xp = x;
        let mut xm = x;
        xp[i] += h;
        xm[i] -= h;
        let d = (cost.stage_cost(3, &xp, &u) - cost.stage_cost(3, &xm, &u)) / (2.0 * h);
        assert!((d - e.l_x[i]).abs() < 1e-6, "l_x[{i}]: {d} vs {}", e.l_x[i]);
        let dd = (cost.stage_cost(3, &xp, &u) - 2.0 * e.l + cost.stage_cost(3, &xm, &u)) / (h * h);
        assert!(
            (dd - e.l_xx[(i, i)]).abs() < 1e-3 * (1.0 + dd.abs()),
            "l_xx[{i}]"
        );
    }
    for i in 0..6 {
        let mut up = u;
        let mut um = u;
        up[i] += h;
        um[i] -= h;
        let d = (cost.stage_cost(3, &x, &up) - cost.stage_cost(3, &x, &um)) / (2.0 * h);
        assert!((d - e.l_u[i]).abs() < 1e-6, "l_u[{i}]");
    }
    // The foothold is not penalised against x_ref: only the terrain sees p.
    assert_eq!(e.l_x[3], bump().local(2.0).slope);
    // Stage 0's foothold is already placed.
    assert_eq!(cost.stage_terrain_cost(0, &x, &u), 0.0);
    assert_eq!(cost.stage_expansion(0, &x, &u).l_x[3], 0.0);
    // Final cost: heavy quadratic plus the terrain at p_N.
    let f = cost.final_expansion(&x);
    assert_eq!(f.phi_xx[(0, 0)], 100.0 * 10.0);
    assert_eq!(f.phi, cost.final_cost(&x));
    assert_eq!(cost.final_terrain_cost(&x), bump().cost(2.0));
}

#[test]
fn effort_weights_make_one_newton_second_cost_like_a_gain_of_ten() {
    let cost = walking_cost(Flat);
    let x = V4::zeros();
    let impulse = cost.stage_cost(1, &x, &V6::from([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let gain = cost.stage_cost(1, &x, &V6::from([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]));
    assert!((impulse - gain).abs() < 1e-12);
}

#[test]
fn curvature_floor_drops_negative_terrain_curvature() {
    let cost = walking_cost(bump());
    let at_peak = V4::from([0.0, 0.0, 0.0, bump().center]);
    assert!(bump().local(bump().center).curvature < 0.0);
    assert_eq!(
        cost.stage_expansion(1, &at_peak, &V6::zeros()).l_xx[(3, 3)],
        0.0
    );
}

// ---------------------------------------------------------------- box QP

/// Brute force: every assignment of each variable to {lower, upper, free}; solve the free block;
/// keep the best feasible point.
fn brute_force_box_qp(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lower: &DVector<f64>,
    upper: &DVector<f64>,
) -> DVector<f64> {
    let n = g.len();
    let mut best: Option<(f64, DVector<f64>)> = None;
    for code in 0..3usize.pow(n as u32) {
        let mut x = DVector::zeros(n);
        let mut free = vec![];
        let mut c = code;
        let mut ok = true;
        for i in 0..n {
            match c % 3 {
                0 => free.push(i),
                1 => x[i] = lower[i],
                _ => x[i] = upper[i],
            }
            ok &= x[i].is_finite();
            c /= 3;
        }
        if !ok {
            continue;
        }
        if !free.is_empty() {
            let hf = DMatrix::from_fn(free.len(), free.len(), |a, b| h[(free[a], free[b])]);
            let rhs = DVector::from_fn(free.len(), |a, _| -(g[free[a]] + (h * &x)[free[a]]));
            let xf = hf.cholesky().unwrap().solve(&rhs);
            for (a, &i) in free.iter().enumerate() {
                x[i] = xf[a];
            }
        }
        if (0..n).any(|i| x[i] < lower[i] - 1e-12 || x[i] > upper[i] + 1e-12) {
            continue;
        }
        let v = 0.5 * x.dot(&(h * &x)) + g.dot(&x);
        if best.as_ref().is_none_or(|(bv, _)| v < *bv) {
            best = Some((v, x));
        }
    }
    best.unwrap().1
}

fn bound() -> impl Strategy<Value = f64> {
    prop_oneof![4 => -2.0..2.0f64, 1 => Just(f64::INFINITY)]
}

proptest! {
    #![proptest_config(ProptestConfig { rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]
    #[test]
    fn box_qp_agrees_with_brute_force(
        m in proptest::collection::vec(-1.0..1.0f64, 16),
        g in proptest::collection::vec(-3.0..3.0f64, 4),
        lo in proptest::collection::vec(bound(), 4),
        width in proptest::collection::vec(bound(), 4),
        x0 in proptest::collection::vec(-3.0..3.0f64, 4),
    ) {
        let m = SMatrix::<f64, 4, 4>::from_row_slice(&m);
        let h = m.transpose() * m + SMatrix::<f64, 4, 4>::identity() * 0.1;
        let g = SVector::<f64, 4>::from_row_slice(&g);
        // lower in [-2, 2] or -inf; upper = lower + width (width ≥ 0 or inf).
        let lower = SVector::<f64, 4>::from_fn(|i, _| -lo[i]);
        let upper = SVector::<f64, 4>::from_fn(|i, _| {
            let w = width[i].abs();
            if lower[i].is_infinite() { if w.is_infinite() { w } else { w - 1.0 } } else { lower[i] + w }
        });
        let x0 = SVector::<f64, 4>::from_row_slice(&x0);
        let qp = solve_box_qp(&h, &g, &lower, &upper, &x0, &BoxQpSettings::default()).unwrap();
        for i in 0..4 {
            prop_assert!(lower[i] <= qp.x[i] && qp.x[i] <= upper[i]);
        }
        let expected = brute_force_box_qp(
            &DMatrix::from_fn(4, 4, |i, j| h[(i, j)]),
            &DVector::from_row_slice(g.as_slice()),
            &DVector::from_row_slice(lower.as_slice()),
            &DVector::from_row_slice(upper.as_slice()),
        );
        for i in 0..4 {
            prop_assert!((qp.x[i] - expected[i]).abs() < 1e-6, "x = {:?}, brute force = {:?}", qp.x, expected);
        }
        // Feedback rows of clamped variables are zero.
        let rhs = SMatrix::<f64, 4, 3>::repeat(1.0);
        let k = qp.solve_free(&rhs);
        for i in 0..4 {
            if !qp.free[i] {
                prop_assert!(k.row(i).iter().all(|v| *v == 0.0));
            }
        }
    }
}

#[test]
fn box_qp_reports_an_indefinite_free_block() {
    let h = SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0);
    let g = SVector::from([1.0, 1.0]);
    let inf = SVector::repeat(f64::INFINITY);
    let r = solve_box_qp(
        &h,
        &g,
        &-inf,
        &inf,
        &SVector::zeros(),
        &BoxQpSettings::default(),
    );
    assert!(r.is_err());
}

// ---------------------------------------------------------------- bad setups

#[test]
fn bad_setups_are_typed_errors_with_the_numbers() {
    assert_eq!(
        Solver::<4, 6>::new(0, Settings::default()).unwrap_err(),
        SetupError::HorizonZero
    );
    assert_eq!(
        Solver::<4, 6>::new(MAX_HORIZON + 1, Settings::default()).unwrap_err(),
        SetupError::HorizonTooLong {
            horizon: MAX_HORIZON + 1,
            max: MAX_HORIZON
        }
    );
    let bad = Settings {
        step_factor: 1.5,
        ..Settings::default()
    };
    assert!(matches!(
        Solver::<4, 6>::new(N, bad).unwrap_err(),
        SetupError::InvalidSetting { field: "step_factor", value, .. } if value == 1.5
    ));

    let walker = ToyWalker::default();
    let cost = walking_cost(Flat);
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let x_nan = V4::from([0.0, f64::NAN, 0.0, 0.0]);
    assert!(matches!(
        solver
            .solve(&x_nan, &[V6::zeros(); N], &walker, &cost)
            .unwrap_err(),
        SetupError::NonFiniteInitialState { index: 1, .. }
    ));
    assert_eq!(
        solver
            .solve(&V4::zeros(), &[V6::zeros(); N - 1], &walker, &cost)
            .unwrap_err(),
        SetupError::GuessLength {
            expected: N,
            found: N - 1
        }
    );
    let mut guess = [V6::zeros(); N];
    guess[7][2] = f64::INFINITY;
    assert_eq!(
        solver
            .solve(&V4::zeros(), &guess, &walker, &cost)
            .unwrap_err(),
        SetupError::NonFiniteGuess {
            stage: 7,
            index: 2,
            value: f64::INFINITY
        }
    );
    let inverted = ToyWalker {
        gain_max: -1.0,
        ..ToyWalker::default()
    };
    assert_eq!(
        solver
            .solve(&V4::zeros(), &[V6::zeros(); N], &inverted, &cost)
            .unwrap_err(),
        SetupError::InvalidBounds {
            index: 2,
            lower: 1.0,
            upper: -1.0
        }
    );
    assert!(
        WalkingCost::new(
            V4::zeros(),
            Flat,
            WalkingCostSettings {
                r_kp: -1.0,
                ..WalkingCostSettings::default()
            }
        )
        .is_err()
    );
}

// ---------------------------------------------------------------- seeding a solve

/// The default walker's planner model and a 10-step problem with a patch on the passive
/// foothold 4, as the global foothold search sees it.
fn walker_problem() -> (
    stepwise::planner::WalkerDynamics,
    WalkingCost<GaussianBump>,
    V4,
) {
    let walker = stepwise::gait::Walker::default_walker().unwrap();
    let dynamics = stepwise::planner::WalkerDynamics::new(
        &walker,
        &stepwise::planner::PlannerSettings::default(),
    )
    .unwrap();
    let gait = walker.gait();
    let bump = GaussianBump {
        height: 3.0,
        center: 4.0 * gait.step_length,
        width: 0.08,
    };
    let cost = WalkingCost::new(gait.section, bump, WalkingCostSettings::default()).unwrap();
    (dynamics, cost, gait.section)
}

fn solution_bits(s: &Solution<4, 6>) -> Vec<u64> {
    let mut v = vec![
        s.cost.to_bits(),
        s.terrain_cost.to_bits(),
        s.iterations as u64,
    ];
    v.extend(s.xs.iter().flat_map(|x| x.iter().map(|e| e.to_bits())));
    v.extend(s.us.iter().flat_map(|x| x.iter().map(|e| e.to_bits())));
    v.extend(s.k_fb.iter().flat_map(|x| x.iter().map(|e| e.to_bits())));
    v
}

#[test]
fn a_plan_taken_over_from_another_solve_continues_as_if_its_controls_were_rolled_out_again() {
    let (dynamics, cost, x0) = walker_problem();
    // A first solve on another cost (the flat ground) whose plan pays the viability
    // penalty the model carries, so taking it over must carry that cost too.
    let flat = WalkingCost::new(x0, Flat, WalkingCostSettings::default()).unwrap();
    let guess = [V6::from([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]); N];
    // One short step from the guess, so the plan still pays it.
    let short = Settings {
        max_iterations: 1,
        step_initial: 1e-3,
        step_min: 1e-3,
        ..Settings::default()
    };
    let mut first = Solver::<4, 6>::new(N, short).unwrap();
    let plan = first.solve(&x0, &guess, &dynamics, &flat).unwrap().clone();
    assert_ne!(plan.status, Status::InitialRolloutFailed);
    let carried: f64 = (0..N)
        .map(|n| dynamics.step_with_cost(&plan.xs[n], &plan.us[n]).unwrap().1)
        .sum();
    assert!(
        carried > 0.0,
        "the premise: the plan pays a penalty ({carried})"
    );

    // With one short step the outcome turns on the plan's cost before it; with the default
    // settings on where the iterations lead.
    for settings in [short, Settings::default()] {
        let mut rolled = Solver::<4, 6>::new(N, settings).unwrap();
        let mut taken = rolled.clone();
        // From another state than the plan's its controls are rolled out again.
        for start in [x0, x0 + V4::from([0.002, 0.0, 0.0, 0.0])] {
            let a = rolled
                .solve(&start, &plan.us, &dynamics, &cost)
                .unwrap()
                .clone();
            let b = taken
                .solve_from_plan(&start, &first, &dynamics, &cost)
                .unwrap()
                .clone();
            assert_eq!(a.status, b.status);
            assert_eq!(solution_bits(&a), solution_bits(&b));
        }
    }
    // A shifted plan is not a rollout (its last state is repeated): taken over from its own
    // first state, its controls are rolled out again.
    first.shift(Tail::Zero);
    let (start, us) = (first.solution().xs[0], first.solution().us.clone());
    let mut rolled = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let mut taken = rolled.clone();
    let a = rolled.solve(&start, &us, &dynamics, &cost).unwrap().clone();
    let b = taken
        .solve_from_plan(&start, &first, &dynamics, &cost)
        .unwrap()
        .clone();
    assert_eq!(solution_bits(&a), solution_bits(&b));
}

#[test]
fn a_feedback_law_chooses_the_first_rollouts_controls_from_the_states_it_meets() {
    let (dynamics, cost, x0) = walker_problem();
    // A law with feedback on the stance leg's rate, and a gain beyond its bound (clamped).
    let law = |n: usize, x: &V4| {
        let kp2 = if n == 3 { 1e3 } else { 0.0 };
        V6::from([0.2 + 2.0 * (x0[1] - x[1]), 0.0, 0.0, kp2, 0.0, 0.0])
    };
    let (lower, upper) = dynamics.control_bounds();
    let mut us = Vec::new();
    let mut x = x0;
    for n in 0..N {
        let u = law(n, &x).zip_zip_map(&lower, &upper, |u, l, h| u.clamp(l, h));
        x = dynamics.step(&x, &u).unwrap();
        us.push(u);
    }
    let mut by_hand = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let mut by_law = by_hand.clone();
    let a = by_hand.solve(&x0, &us, &dynamics, &cost).unwrap().clone();
    let b = by_law
        .solve_from_law(&x0, &mut |n, x| law(n, x), &dynamics, &cost)
        .unwrap()
        .clone();
    assert_eq!(a.status, b.status);
    assert_eq!(solution_bits(&a), solution_bits(&b));

    let failed = by_law
        .solve_from_law(&x0, &mut |_, _| V6::repeat(f64::NAN), &dynamics, &cost)
        .unwrap();
    assert_eq!(failed.status, Status::InitialRolloutFailed);
}
