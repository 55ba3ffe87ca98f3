//! Footstep MPC of the SLIP runner through the generic model layer: the
//! default scenario's patches and push, what happens without the
//! controller, reproducibility, scenario errors, and the control cost's
//! derivatives.

use nalgebra::{Vector2, Vector4};
use stepwise::cost::{ControlTracking, Cost};
use stepwise::integrate::Settings;
use stepwise::model_mpc::{self, MAX_STEPS};
use stepwise::models::slip::scenario::SlipScenario;
use stepwise::mpc::Ground;
use stepwise::return_map::ReturnMap;

/// The plant at the gait's controls every step (no controller), with the
/// scenario's kicks: the footholds' costs and where it fell.
fn open_loop(sc: &SlipScenario) -> (Vec<f64>, Option<usize>) {
    let map = ReturnMap::new(&sc.slip, Settings::accurate());
    let mut x = sc.x0;
    let mut costs = Vec::new();
    for n in 0..sc.spec.walk.steps {
        for (_, dx) in sc.kicks.iter().filter(|(k, _)| *k == n) {
            x += dx;
        }
        match map.step::<6, 4, 2>(&x, &sc.problem.u_ref).impact() {
            Some(s) => {
                x = s.x_next;
                costs.push(sc.ground.cost(x[3]));
            }
            None => return (costs, Some(n)),
        }
    }
    (costs, None)
}

#[test]
fn without_control_the_runner_lands_on_the_patches_and_the_push_makes_it_fall() {
    let sc = SlipScenario::default_scenario().unwrap();
    let (costs, fell) = open_loop(&sc);
    let worst = costs.iter().copied().fold(0.0, f64::max);
    assert!(
        worst > 2.9,
        "the patches sit on the passive touchdowns: {costs:?}"
    );
    assert!(fell.is_some(), "the push alone is a fall");
}

#[test]
fn the_mpc_crosses_every_patch_off_its_peak_and_survives_the_push() {
    let sc = SlipScenario::default_scenario().unwrap();
    let episode = sc.run().unwrap();
    assert_eq!(episode.fell_at(), None);
    assert_eq!(episode.steps.len(), sc.spec.walk.steps);
    let (_, worst) = episode.foothold_costs();
    assert!(worst < 0.03, "worst foothold cost {worst} (peak 3)");
    // It ends back near the gait: the push's energy is restored.
    let last = episode.steps.last().unwrap().x_next.unwrap();
    let energy = sc.slip.apex_energy(last[0], last[1]);
    assert!((energy - sc.spec.model.energy).abs() < 0.01, "E = {energy}");
}

#[test]
fn the_same_scenario_gives_the_same_episode_bit_for_bit() {
    let sc = SlipScenario::default_scenario().unwrap();
    let strip = |e: model_mpc::Episode<6, 4, 2>| {
        e.steps
            .into_iter()
            .map(|s| (s.x, s.u, s.x_next, s.foothold_cost.to_bits(), s.iterations))
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(sc.run().unwrap()), strip(sc.run().unwrap()));
}

#[test]
fn too_many_steps_is_a_typed_error_before_any_work() {
    let sc = SlipScenario::default_scenario().unwrap();
    let err = model_mpc::run::<_, _, 6, 4, 2, 6>(
        &sc.slip,
        &sc.ground,
        &sc.problem,
        &sc.x0,
        MAX_STEPS + 1,
        &[],
        &model_mpc::Policy::Mpc,
    )
    .unwrap_err();
    assert!(err.to_string().contains("steps"), "{err}");
}

#[test]
fn a_bad_scenario_names_the_file_line_and_key() {
    let text = stepwise::models::slip::scenario::DEFAULT.replace("horizon = 4", "horizon = 0");
    let err = SlipScenario::from_str(&text, "bad.toml", std::path::Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("bad.toml line 16: walk.horizon = 0"),
        "{err}"
    );
    let text = stepwise::models::slip::scenario::DEFAULT
        .replace("horizon = 4", "horizon = 4\nlookahead = 101");
    let err = SlipScenario::from_str(&text, "bad.toml", std::path::Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("bad.toml line 17: walk.lookahead = 101"),
        "{err}"
    );
    let text = stepwise::models::slip::scenario::DEFAULT.replace("energy = 2.1", "energy = 0.5");
    let err = SlipScenario::from_str(&text, "bad.toml", std::path::Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(err.contains("energy"), "{err}");
}

#[test]
fn the_control_cost_expansion_matches_central_differences() {
    let c = ControlTracking {
        u_ref: Vector2::new(0.6, 0.0),
        r: Vector2::new(2.0, 0.5),
    };
    let x = Vector4::zeros();
    let u = Vector2::new(0.7, -0.2);
    let e = <ControlTracking<2> as Cost<4, 2>>::stage_expansion(&c, 1, &x, &u);
    let l = |u: Vector2<f64>| <ControlTracking<2> as Cost<4, 2>>::stage_cost(&c, 1, &x, &u);
    assert_eq!(e.l, l(u));
    let h = 1e-5;
    for i in 0..2 {
        let d = Vector2::ith(i, h);
        let g = (l(u + d) - l(u - d)) / (2.0 * h);
        assert!((e.l_u[i] - g).abs() < 1e-8, "l_u[{i}]");
        for j in 0..2 {
            let dj = Vector2::ith(j, h);
            let hess =
                (l(u + d + dj) - l(u + d - dj) - l(u - d + dj) + l(u - d - dj)) / (4.0 * h * h);
            assert!((e.l_uu[(i, j)] - hess).abs() < 1e-4, "l_uu[{i},{j}]");
        }
    }
    assert_eq!(e.l_x, Vector4::zeros());
}

/// `walk --compare`'s `neutral` baseline is the plant at the gait's controls: the same
/// footholds and the same fall as the independent loop above.
#[test]
fn the_neutral_baseline_is_the_runner_at_the_gaits_controls() {
    let sc = SlipScenario::default_scenario().unwrap();
    let [_, (name, neutral)] = sc.baselines().unwrap();
    assert_eq!(name, "neutral");
    let episode = sc.run_with(&neutral).unwrap();
    let (costs, fell) = open_loop(&sc);
    assert_eq!(episode.fell_at(), fell);
    let walked: Vec<f64> = episode
        .steps
        .iter()
        .filter(|s| s.x_next.is_some())
        .map(|s| s.foothold_cost)
        .collect();
    assert_eq!(walked, costs);
}

/// The LQR on the apex map: with the energy control it turns the eigenvalue energy
/// conservation puts at 1 into a contracting one, so the gait is asymptotically stable.
#[test]
fn the_lqr_gain_makes_the_gait_of_the_apex_map_contract() {
    use stepwise::ilqr::Dynamics;
    let sc = SlipScenario::default_scenario().unwrap();
    let k = model_mpc::lqr_gain::<_, 6, 4, 2, 6>(&sc.slip, &sc.problem).unwrap();
    let d = stepwise::model_dynamics::ModelDynamics::<_, 6, 6>::new(&sc.slip, Settings::accurate());
    let (_, a, b) = d.linearize(&sc.problem.x_ref, &sc.problem.u_ref).unwrap();
    let apex = |m: nalgebra::Matrix4<f64>| {
        let m2 = m.fixed_view::<2, 2>(0, 0).into_owned();
        m2.complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max)
    };
    let open = apex(a);
    let closed = apex(a + b * k);
    assert!((open - 1.0).abs() < 1e-6, "open loop |λ|max = {open}");
    assert!(closed < 0.9, "closed loop |λ|max = {closed}");
}

/// The baselines on the default scenario (patches on the passive touchdowns, a backward push
/// at step 8): the LQR keeps the gait through the push, which the open loop falls from, but
/// sees no terrain and lands on the patches; the MPC does neither.
#[test]
fn the_lqr_baseline_survives_the_push_but_lands_on_the_patches_the_mpc_avoids() {
    let sc = SlipScenario::default_scenario().unwrap();
    let [(_, lqr), (_, neutral)] = sc.baselines().unwrap();
    let lqr = sc.run_with(&lqr).unwrap();
    let neutral = sc.run_with(&neutral).unwrap();
    let mpc = sc.run().unwrap();
    assert_eq!(lqr.fell_at(), None);
    assert!(neutral.fell_at().is_some());
    assert!(lqr.foothold_costs().1 > 2.9, "{:?}", lqr.foothold_costs());
    assert!(mpc.foothold_costs().0 < 0.01 * lqr.foothold_costs().0);
}

/// The default scenario with its push set to `impulse` [N·s] and `[walk] lookahead = n`.
fn pushed(impulse: f64, lookahead: usize) -> SlipScenario {
    let text = stepwise::models::slip::scenario::DEFAULT
        .replace(
            "impulse = -60.0   # [N·s] backward: ẋ drops by 0.75 m/s",
            &format!("impulse = {impulse:?}"),
        )
        .replace(
            "horizon = 4   # steps planned ahead (8 m)",
            &format!("horizon = 4\nlookahead = {lookahead}"),
        );
    SlipScenario::from_str(&text, "pushed", std::path::Path::new(".")).unwrap()
}

#[test]
fn plans_that_leave_the_feedback_law_a_surviving_step_carry_the_runner_through_a_larger_push() {
    // +300 N·s at the apex before step 8 (ẋ + 3.75 m/s): every plan of four
    // steps survives its horizon in the model, yet without the look-ahead the
    // receding horizon walks into a state from which no step survives.
    let without = pushed(300.0, 0).run().unwrap();
    let with = pushed(300.0, 1).run().unwrap();
    assert!(without.fell_at().is_some());
    assert_eq!(with.fell_at(), None);
    assert_eq!(with.steps.len(), 20);
    // Where the plans were viable anyway (the default push), nothing changes.
    let a = pushed(-60.0, 0).run().unwrap();
    let b = pushed(-60.0, 1).run().unwrap();
    let footholds = |e: &model_mpc::Episode<6, 4, 2>| -> Vec<f64> {
        e.steps.iter().map(|s| s.x_next.unwrap()[3]).collect()
    };
    assert_eq!(footholds(&a), footholds(&b));
}
