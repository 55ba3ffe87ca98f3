//! Our Dormand–Prince 5(4) and 8(5,3) against `differential-equations`
//! (DOP853, DOPRI5) on one passive and one controlled step of the default
//! walker, checked against the independent scipy reference. The claims of
//! `docs/integrator.md` are asserted here. Print the table with
//! `cargo test --release --test integrator_crate -- --nocapture work_precision`.

mod integrator_common;

use integrator_common::{
    Case, Events, Method, OURS, TOLERANCES, Touchdown, cases, crate_counted, crate_step,
    ours_counted,
};
use stepwise::gait::Walker;
use stepwise::hybrid::HybridModel;

mod common;
mod counting_alloc;
use counting_alloc::allocations_in;

fn walker() -> Walker {
    Walker::default_walker().expect("default walker")
}

/// All four integrators on one case at one tolerance: our two methods and
/// the crate's two with our event location (the fair comparison of the
/// integrators).
fn run(walker: &Walker, case: &Case, tol: f64) -> [(&'static str, Touchdown); 4] {
    let [(dp5, m5), (dp8, m8)] = OURS;
    [
        (dp5, ours_counted(walker, case, tol, m5)),
        (dp8, ours_counted(walker, case, tol, m8)),
        (
            "dop853",
            crate_counted(walker, case, Method::Dop853, Events::Illinois, tol),
        ),
        (
            "dopri5",
            crate_counted(walker, case, Method::Dopri5, Events::Illinois, tol),
        ),
    ]
}

/// The work-precision table of `docs/integrator.md` (printed with
/// `--nocapture`), and what makes it a work-precision diagram: for every
/// integrator on every case, tightening the tolerance from 1e-6 to 1e-12
/// costs more right-hand-side evaluations at every step of the table and
/// ends more accurate than it started.
#[test]
fn work_precision() {
    let walker = walker();
    println!(
        "our fixed point − reference's: {:.1e}",
        integrator_common::fixed_point_offset(&walker)
    );
    println!("| case | tol | integrator | RHS evals | state error | time error [s] |");
    println!("|---|---|---|---:|---:|---:|");
    for case in cases(&walker) {
        let mut columns: Vec<Vec<(&str, Touchdown)>> = Vec::new();
        for tol in TOLERANCES {
            let shipped = Method::ALL.map(|m| {
                let name = if m == Method::Dop853 {
                    "dop853 (crate events)"
                } else {
                    "dopri5 (crate events)"
                };
                (name, crate_counted(&walker, &case, m, Events::Crate, tol))
            });
            let row: Vec<_> = run(&walker, &case, tol)
                .into_iter()
                .chain(shipped)
                .collect();
            for (name, td) in &row {
                println!(
                    "| {} | {tol:.0e} | {name} | {} | {:.1e} | {:.1e} |",
                    case.name,
                    td.rhs,
                    td.state_error(&case),
                    td.time_error(&case)
                );
            }
            columns.push(row);
        }
        for i in 0..columns[0].len() {
            let name = columns[0][i].0;
            let rhs: Vec<_> = columns.iter().map(|c| c[i].1.rhs).collect();
            assert!(
                rhs.windows(2).all(|w| w[0] < w[1]),
                "{}: {name}: RHS evaluations {rhs:?} do not grow as the tolerance tightens",
                case.name
            );
            let (loose, tight) = (&columns[0][i].1, &columns[columns.len() - 1][i].1);
            assert!(
                tight.state_error(&case) < loose.state_error(&case),
                "{}: {name}: no more accurate at 1e-12 than at 1e-6",
                case.name
            );
        }
    }
}

/// At rtol = atol = 1e-12 our two methods and the crate's DOPRI5 (with a
/// bracket-keeping event location) reach the reference to 1e-9 in the
/// touchdown state and time on both steps; the crate's DOP853 only on the
/// passive one (see
/// `dop853_dense_output_is_off_at_the_controlled_touchdown`).
#[test]
fn reach_the_reference_at_1e12() {
    let walker = walker();
    for case in cases(&walker) {
        for (name, td) in run(&walker, &case, 1e-12) {
            let (state, time) = (td.state_error(&case), td.time_error(&case));
            assert!(time < 1e-9, "{} {name}: time {time:.1e}", case.name);
            if name == "dop853" && case.name == "controlled" {
                assert!(
                    state > 1e-8,
                    "DOP853's controlled touchdown state improved: {state:.1e}"
                );
            } else {
                assert!(state < 1e-9, "{} {name}: state {state:.1e}", case.name);
            }
        }
    }
}

/// Our two methods and the crate's DOPRI5 meet the tolerance at every
/// tolerance of the comparison: touchdown state and time errors below
/// 100 × tol. (Our DOP853 on the controlled step at 1e-12 used to be the
/// exception, stalling near 1e-10 at the knots of the cubic PD reference;
/// `our_dop853_no_longer_stalls_at_the_reference_knots`.)
#[test]
fn errors_scale_with_the_tolerance() {
    let walker = walker();
    for case in cases(&walker) {
        for tol in TOLERANCES {
            for (name, td) in run(&walker, &case, tol)
                .into_iter()
                .filter(|(n, _)| *n != "dop853")
            {
                let err = td.state_error(&case).max(td.time_error(&case));
                assert!(
                    err < 100.0 * tol,
                    "{} {name} at {tol:.0e}: {err:.1e}",
                    case.name
                );
            }
        }
    }
}

/// At equal tolerance the crate's DOP853 needs fewer RHS evaluations than
/// our DP5(4) from 1e-8 down (under 0.5× at 1e-12), our DOP853 from 1e-10
/// down (about as many at 1e-8, where its steps are capped by `h_max`), and
/// the crate's DOPRI5 about as many as ours (within 20 %): the same method,
/// a slightly different controller.
#[test]
fn rhs_evaluation_counts() {
    let walker = walker();
    for case in cases(&walker) {
        for tol in [1e-8, 1e-10, 1e-12] {
            let [(_, ours), (_, ours8), (_, dop853), (_, dopri5)] = run(&walker, &case, tol);
            assert!(dop853.rhs < ours.rhs, "{} {tol:.0e}", case.name);
            let ratio8 = ours8.rhs as f64 / ours.rhs as f64;
            assert!(
                ratio8 < if tol < 1e-9 { 0.8 } else { 1.1 },
                "{} {tol:.0e}: our dop853/dp5 = {ratio8:.2}",
                case.name
            );
            let ratio = dopri5.rhs as f64 / ours.rhs as f64;
            assert!(
                (0.8..1.2).contains(&ratio),
                "{} {tol:.0e}: dopri5/ours = {ratio:.2}",
                case.name
            );
        }
        let [(_, ours), (_, ours8), (_, dop853), _] = run(&walker, &case, 1e-12);
        assert!((dop853.rhs as f64) < 0.5 * ours.rhs as f64, "{}", case.name);
        assert!((ours8.rhs as f64) < 0.5 * ours.rhs as f64, "{}", case.name);
    }
}

/// The crate's own event detection (`Event` + Brent–Dekker in
/// `solout/event.rs`) stops before the root: on the controlled step the
/// touchdown time is off by > 1e-7 s at every tolerance (up to 5e-4 s),
/// while the same steps with a bracket-keeping root finder are right.
#[test]
fn crate_event_location_stops_early() {
    let walker = walker();
    let [_, controlled] = cases(&walker);
    for tol in TOLERANCES {
        for method in Method::ALL {
            let shipped = crate_counted(&walker, &controlled, method, Events::Crate, tol);
            assert!(
                shipped.time_error(&controlled) > 1e-7,
                "{} at {tol:.0e}",
                method.name()
            );
        }
    }
}

/// The same defect on the simplest problem: ẏ = 1 (integrated exactly) and
/// a smooth monotone event function with its root at t = r.
#[test]
fn crate_event_location_stops_early_on_a_clock() {
    use differential_equations::prelude::*;
    struct Clock;
    impl ODE<f64, f64> for Clock {
        fn diff(&self, _t: f64, _y: &f64, dydt: &mut f64) {
            *dydt = 1.0;
        }
    }
    struct RootAt(f64);
    impl Event<f64, f64> for RootAt {
        fn config(&self) -> EventConfig {
            EventConfig::new(CrossingDirection::Negative, Some(1))
        }
        fn event(&self, _t: f64, y: &f64) -> f64 {
            let d = self.0 - y;
            d.tanh() + 0.3 * d * d.abs()
        }
    }
    for root in [0.3, 0.7, 1.3, 2.2] {
        let event = RootAt(root);
        let method = ExplicitRungeKutta::dop853().rtol(1e-12).atol(1e-12);
        let solution = IVP::ode(&Clock, 0.0, 3.0, 0.0)
            .event(&event)
            .method(method)
            .solve()
            .expect("solve");
        let t = *solution.t.last().expect("event");
        assert!((t - root).abs() > 1e-4, "root {root}: found {t}");
    }
}

/// DOP853 on the controlled step: its steps are accurate (integrating to
/// the located touchdown time lands within 1e-9 of the reference), but its
/// dense output at that time is off by > 1e-8.
#[test]
fn dop853_dense_output_is_off_at_the_controlled_touchdown() {
    use differential_equations::prelude::*;
    let walker = walker();
    let model = walker.model();
    let [_, case] = cases(&walker);
    let td = crate_step(model, &case, Method::Dop853, Events::Illinois, 1e-12);
    let ode = integrator_common::SwingOde { model, u: case.u };
    let q_plus = model.reset(&model.lift(&case.x), &case.u);
    let bp = model.breakpoints()[0];
    let dop853 = || ExplicitRungeKutta::dop853().rtol(1e-12).atol(1e-12);
    let to_bp = IVP::ode(&ode, 0.0, bp, q_plus)
        .method(dop853())
        .solve()
        .expect("solve");
    let y_bp = *to_bp.y.last().expect("end");
    let direct = IVP::ode(&ode, bp, td.time, y_bp)
        .method(dop853())
        .solve()
        .expect("solve");
    let y = direct.y.last().expect("end");
    let direct_err = (0..3)
        .map(|i| (y[[0, 2, 3][i]] - case.x_next[i]).abs())
        .fold(0.0, f64::max);
    assert!(direct_err < 1e-9, "direct {direct_err:.1e}");
    assert!(
        td.state_error(&case) > 1e-8,
        "dense {:.1e}",
        td.state_error(&case)
    );
}

/// The swing with the PD reference's Hermite knots as breakpoints (as
/// `HybridModel::breakpoints` would list them), so that no step straddles a
/// knot.
struct Knotted<'a> {
    model: &'a stepwise::models::compass_gait::CompassGait,
    u: stepwise::models::compass_gait::Controls,
    knots: Vec<f64>,
}

impl stepwise::integrate::Problem for Knotted<'_> {
    type Y = stepwise::models::compass_gait::State;
    fn rhs(&self, t: f64, y: &Self::Y) -> Self::Y {
        self.model.flow(t, y, &self.u)
    }
    fn guard(&self, y: &Self::Y) -> f64 {
        self.model.guard(y)
    }
    fn guard_rate(&self, y: &Self::Y, y_dot: &Self::Y) -> f64 {
        self.model.guard_rate(y, y_dot)
    }
    fn check(&self, _y: &Self::Y) -> Option<stepwise::hybrid::FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        &self.knots
    }
}

/// Our DOP853 on the controlled step, now that the PD reference is C²
/// (quintic Hermite): its error falls with the tolerance to 1e-12 and
/// below, under DP5(4)'s at 1e-12, with under half the RHS evaluations.
/// With the cubic (C¹) reference it stalled at 1.2e-10–3.6e-10 whatever the
/// tolerance: its ~0.02 s steps straddle several knots and its error
/// estimate did not see the error made there. Passing the knots as
/// breakpoints changes nothing any more. On the passive step (no PD torque)
/// it is 10× more accurate than DP5(4) at 1e-12.
#[test]
fn our_dop853_no_longer_stalls_at_the_reference_knots() {
    use stepwise::integrate::{self, Ending, Method, Settings};
    let walker = walker();
    let [passive, controlled] = cases(&walker);
    let model = walker.model();
    let dp5 = ours_counted(&walker, &controlled, 1e-12, Method::Dopri5);
    for (tol, bound) in [(1e-11, 1e-11), (1e-12, 5e-12), (1e-13, 5e-12)] {
        let dp8 = ours_counted(&walker, &controlled, tol, Method::Dop853);
        println!(
            "controlled, ours DOP853 {tol:.0e}: {} RHS, {:.1e} (DP5(4) 1e-12: {} RHS, {:.1e})",
            dp8.rhs,
            dp8.state_error(&controlled),
            dp5.rhs,
            dp5.state_error(&controlled)
        );
        assert!(dp8.state_error(&controlled) < bound, "{tol:.0e}");
        assert!(2 * dp8.rhs < dp5.rhs, "{tol:.0e}: {} RHS", dp8.rhs);
    }
    assert!(dp5.state_error(&controlled) < 1e-11);
    let duration = model.reference().duration();
    let n = stepwise::gait::REFERENCE_INTERVALS;
    let knotted = Knotted {
        model,
        u: controlled.u,
        knots: (1..=n).map(|i| i as f64 * duration / n as f64).collect(),
    };
    for tol in [1e-11, 1e-12, 1e-13] {
        let settings = Settings {
            rtol: tol,
            atol: tol,
            method: Method::Dop853,
            ..Settings::accurate()
        };
        let q_plus = model.reset(&model.lift(&controlled.x), &controlled.u);
        let Ending::Event { t, y, .. } = integrate::integrate(&knotted, q_plus, &settings, None)
        else {
            panic!("no touchdown")
        };
        let x = model.project(&y, &controlled.x);
        let err = (0..3)
            .map(|i| (x[i] - controlled.x_next[i]).abs())
            .fold(0.0, f64::max);
        let plain =
            ours_counted(&walker, &controlled, tol, Method::Dop853).state_error(&controlled);
        println!("knots as breakpoints at {tol:.0e}: {err:.1e} (without: {plain:.1e})");
        assert!(err < 1e-11, "knots as breakpoints at {tol:.0e}: {err:.1e}");
        assert!((t - controlled.time).abs() < 1e-12);
    }
    let dp8 = ours_counted(&walker, &passive, 1e-12, Method::Dop853);
    let dp5 = ours_counted(&walker, &passive, 1e-12, Method::Dopri5);
    assert!(dp8.state_error(&passive) < 0.1 * dp5.state_error(&passive));
}

/// Why `accurate` stays DOPRI5 although DOP853 now meets its accuracy
/// claims with half the work: fall detection. A mid-stance strike is seen
/// only if an accepted step ends inside the brief dip of the witness, and
/// DOP853's ~4× longer steps step over dips that DOPRI5 at 1e-12 catches.
/// On the grazing step of `tests/mpc.rs` DOP853 at 1e-13 reports a
/// touchdown; it sees the strike only at 1e-14 or with `h_max` ≤ 0.02,
/// where it costs as much as DOPRI5 does.
#[test]
fn our_dop853_steps_over_a_mid_stance_graze() {
    use stepwise::hybrid::FallReason;
    use stepwise::integrate::{Method, Settings};
    use stepwise::return_map::StepOutcome;
    let (x, u) = common::grazing_step();
    let walker = walker();
    let outcome = |method, tol, h_max| {
        let settings = Settings {
            rtol: tol,
            atol: tol,
            method,
            h_max,
            ..Settings::accurate()
        };
        walker
            .with_settings(settings)
            .unwrap()
            .return_map()
            .step::<4, 4, 6>(&x, &u)
    };
    let strike = |o: &StepOutcome<4, 4>| {
        matches!(
            o,
            StepOutcome::Fell {
                reason: FallReason::StrikeAtMidStance,
                ..
            }
        )
    };
    assert!(strike(&outcome(Method::Dopri5, 1e-12, 0.1)));
    assert!(outcome(Method::Dop853, 1e-13, 0.1).impact().is_some());
    assert!(strike(&outcome(Method::Dop853, 1e-14, 0.1)));
    assert!(strike(&outcome(Method::Dop853, 1e-13, 0.02)));
}

/// Allocation per step: ours none, with either method; the crate some (its
/// `Solution` vectors and method set-up), whatever the method.
#[test]
fn allocations_per_step() {
    let walker = walker();
    let model = walker.model();
    for case in cases(&walker) {
        for (name, method) in OURS {
            let fast = walker
                .with_settings(integrator_common::settings(1e-8, method))
                .expect("settings");
            let ours = allocations_in(|| {
                std::hint::black_box(fast.step(&case.x, &case.u).expect("step"));
            });
            assert_eq!(ours, 0, "{}: {name} allocated", case.name);
        }
        for method in Method::ALL {
            let theirs = allocations_in(|| {
                std::hint::black_box(crate_step(model, &case, method, Events::Illinois, 1e-8));
            });
            println!(
                "{} {}: {theirs} allocations per step",
                case.name,
                method.name()
            );
            assert!(
                theirs > 0,
                "{} {}: expected the crate to allocate",
                case.name,
                method.name()
            );
        }
    }
}
