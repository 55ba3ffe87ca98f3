//! What the controller does before its estimate knows the plant: the damped
//! iterated EKF on one transition, the transitions it must not use, and the
//! safety filter that tries the committed step on the sigma models.

use std::path::Path;
use stepwise::estimate::{Estimator, EstimatorSettings};
use stepwise::gait::Walker;
use stepwise::models::compass_gait::{Controls, Params};
use stepwise::mpc::{ControllerKind, RecoveryGuess, Walk, WalkOutcome, walk};
use stepwise::scenario::{DEFAULT, Scenario};

/// The default walk's aggressive first control (the unified plan's step 0).
fn first_control() -> Controls {
    Controls::from([0.0, 0.58, 1.12, 0.62, 5.05, 1.74])
}

/// The model's passive start, one step of a plant with `params` under `u`,
/// and an estimator at the model.
fn one_transition(
    params: Params,
    u: &Controls,
) -> (
    Estimator,
    stepwise::models::compass_gait::Section,
    stepwise::models::compass_gait::Section,
) {
    let model = Walker::default_walker().unwrap();
    let plant = model.with_params(params).unwrap();
    // The plant tracks the controller's reference, not its own gait's.
    let plant_model = plant
        .model()
        .clone()
        .with_reference(model.model().reference().clone());
    let x0 = model.gait().section;
    let map = stepwise::return_map::ReturnMap::new(&plant_model, *model.settings());
    let x1 = map.step::<4, 4, 6>(&x0, u).impact().unwrap().x_next;
    (
        Estimator::new(&model, &EstimatorSettings::default()).unwrap(),
        x0,
        x1,
    )
}

#[test]
fn one_aggressive_step_on_a_steeper_ramp_gives_its_slope_to_a_tenth_of_a_degree() {
    // 3.5° against the model's 3°: the step lands 0.66 rad/s off the
    // prediction, far outside where one Gauss–Newton step is accurate.
    let truth = 0.0611;
    let params = Params {
        slope: truth,
        ..*Walker::default_walker().unwrap().model().params()
    };
    let (mut estimator, x0, x1) = one_transition(params, &first_control());
    let update = estimator.observe(&x0, &first_control(), &x1);
    let slope = estimator.theta()[0];
    println!(
        "innovation {:.3}, slope {slope:.5}",
        update.innovation.norm()
    );
    assert!(update.used);
    assert!(update.innovation.norm() > 0.3);
    assert!((slope - truth).abs() < 0.0017, "slope {slope}");
}

#[test]
fn a_transition_no_nearby_model_explains_is_not_used() {
    let model = Walker::default_walker().unwrap();
    let (mut estimator, x0, mut x1) = one_transition(*model.model().params(), &Controls::zeros());
    // Touchdown 0.3 rad/s off in both rates and 5 cm further on: no
    // parameter within the prior produces that from the passive gait.
    x1[1] += 0.3;
    x1[2] -= 0.3;
    x1[3] += 0.05;
    let before = *estimator.covariance();
    let update = estimator.observe(&x0, &Controls::zeros(), &x1);
    assert!(!update.used, "nis {}", update.nis);
    // Only the parameters' random walk was added.
    let after = estimator.covariance();
    assert!((0..5).all(|i| after[(i, i)] >= before[(i, i)]), "{after}");
    assert_eq!(estimator.theta(), &model.model().params().theta());
}

/// The default scenario with `keys` (top-level keys first, then tables)
/// put before its own, whose top-level `seed` is dropped.
fn default_with(keys: &str) -> Scenario {
    let base: String = stepwise::scenario::DEFAULT
        .lines()
        .filter(|l| !l.starts_with("seed ="))
        .map(|l| format!("{l}\n"))
        .collect();
    let (top, tables) = keys.split_at(keys.find('[').unwrap_or(keys.len()));
    let text = format!("{top}{base}\n{tables}");
    Scenario::from_str(&text, "default", Path::new(".")).unwrap()
}

/// The unified controller on the default scenario with `keys`, and with
/// `keys` plus `off` (the feature under test switched off): the first walks
/// all 30 steps, the second falls. Returns the first walk.
fn walks_only_with(keys: &str, off: &str) -> Walk {
    let run = |sc: Scenario| walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {});
    let with = run(default_with(keys)).unwrap();
    let without = run(default_with(&format!("{keys}{off}"))).unwrap();
    assert_eq!(with.outcome, WalkOutcome::Completed { steps: 30 });
    assert!(
        matches!(without.outcome, WalkOutcome::Fell { .. }),
        "{}",
        without.outcome.describe()
    );
    with
}

#[test]
fn the_safety_filter_keeps_the_walker_up_where_the_plan_of_the_nominal_model_falls() {
    // Every parameter a little off (hip mass 7.5 % heavier, legs 5 %
    // lighter with their mass 4 mm nearer the hip, the ramp 0.54° steeper),
    // with sensor noise: a first step planned for the model, committed
    // unchecked, leaves the plant no viable second step (plant 3 of
    // `sweeps/mismatch_random.toml`; plant 2 was the case until the
    // estimate's margins were propagated through the tracker's fixed gain,
    // with which it walks without the filter too).
    let keys = "seed = 103\n[plant]\nl = 1.002\nb = 0.496\nm = 4.76\nmh = 10.75\nslope = 0.0618\n\
                [noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n";
    let with = walks_only_with(keys, "[robust]\nenabled = false\n");
    let checks: Vec<_> = with
        .steps
        .iter()
        .filter_map(|s| s.replan.as_ref()?.safety)
        .collect();
    let backed_off: Vec<_> = checks.iter().filter(|c| c.backed_off()).collect();
    assert!(!backed_off.is_empty(), "{checks:?}");
    assert!(
        backed_off.iter().all(|c| c.survived >= c.survived_plan),
        "{backed_off:?}"
    );
}

#[test]
fn where_no_ten_steps_survive_in_the_model_a_one_step_plan_keeps_the_walker_up() {
    // Legs 6 % shorter, hip and legs heavier, the ramp 0.06° steeper, with
    // sensor noise (plant 5 of `sweeps/mismatch_random.toml`): after the
    // first step no start survives the model's ten steps, and the control
    // chosen for a horizon that fell trips the plant.
    let keys = "seed = 105\n[plant]\nl = 0.936\nb = 0.515\nm = 5.43\nmh = 10.15\nslope = 0.0513\n\
                [noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n";
    // Without the rescue the relaxed margins alone also keep this plant up.
    let with = walks_only_with(
        keys,
        "[reaction]\none_step_rescue = false\nrelax_margins = false\n",
    );
    let rescued = with
        .steps
        .iter()
        .filter(|s| {
            s.replan.as_ref().and_then(|r| r.recovery_guess) == Some(RecoveryGuess::OneStep)
        })
        .count();
    assert!(rescued >= 1);
}

#[test]
fn where_the_margins_for_the_unknown_leave_no_room_a_control_viable_in_the_model_keeps_the_walker_up()
 {
    // Legs 7 % shorter, their mass lower, the ramp 0.6° shallower, with
    // sensor noise (plant 11 of `sweeps/mismatch_fresh.toml`): after the
    // first step the estimate is close, but the margins raised for what it
    // does not know yet leave no control that survives even one step, and
    // the control chosen from starts that all fell trips the plant.
    let keys = "seed = 211\n[plant]\nl = 0.926\nb = 0.484\nm = 5.01\nmh = 10.26\nslope = 0.0423\n\
                [noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n";
    walks_only_with(keys, "[reaction]\nrelax_margins = false\n");
}

#[test]
fn a_long_step_whose_landing_the_sensor_noise_decides_is_shortened_where_noisy_starts_fall() {
    // Every parameter off (plant 9 of `sweeps/mismatch_third.toml`), sensor
    // noise, the 0.55 m no-go band: the step over the band, planned on a
    // converged estimate, lands 13 cm longer than planned and leaves no
    // viable next step. Checked from the measured state moved two sensor
    // stds along each axis, one of the eight starts falls in the step
    // after; a quarter of the way back toward the tracker all survive, and
    // the shorter step still clears the band.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let base = std::fs::read_to_string(dir.join("band_55.toml"))
        .unwrap()
        .replace("seed = 7", "seed = 309");
    let plant = "\n[plant]\nl = 0.977\nb = 0.497\nmh = 9.71\nm = 5.28\nslope = 0.0457\n\
                 [noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n";
    let run = |robust: &str| {
        let text = format!("{base}{plant}{robust}");
        let sc = Scenario::from_str(&text, "band_55", &dir).unwrap();
        walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).unwrap()
    };
    let without = run("");
    assert!(
        matches!(without.outcome, WalkOutcome::Fell { .. }),
        "{}",
        without.outcome.describe()
    );
    let with = run("[robust]\nstate_sigmas = 2\n");
    assert_eq!(with.outcome, WalkOutcome::Completed { steps: 20 });
    let worst = with
        .steps
        .iter()
        .map(|s| s.foothold_cost)
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "a foothold in the band: {worst}");
    let checks: Vec<_> = with
        .steps
        .iter()
        .filter_map(|s| s.replan.as_ref()?.safety)
        .collect();
    // Once the estimate has converged only the eight noisy starts are left.
    assert!(checks[8..].iter().all(|c| c.models == 8), "{checks:?}");
    assert!(
        checks[8..]
            .iter()
            .any(|c| c.survived_plan < c.models && c.survived == c.models && c.backed_off()),
        "{checks:?}"
    );
}

#[test]
fn once_the_estimate_has_converged_the_filter_leaves_the_plan_alone() {
    let sc = Scenario::default_scenario().unwrap();
    let w = walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).unwrap();
    let checks: Vec<_> = w
        .steps
        .iter()
        .filter_map(|s| s.replan.as_ref()?.safety)
        .collect();
    assert_eq!(checks.len(), w.steps.len());
    // Late in the walk no direction of `P` is still wide: nothing to check.
    assert!(
        checks[20..]
            .iter()
            .all(|c| c.models == 0 && !c.backed_off()),
        "{checks:?}"
    );
    // Early on, while it is, the sigma models are walked.
    assert_eq!(checks[0].models, 10);
}

#[test]
fn a_bad_robust_setting_is_an_error_naming_the_key() {
    let load = |keys: &str| {
        let text = format!("{DEFAULT}\n[robust]\n{keys}\n");
        Scenario::from_str(&text, "bad.toml", Path::new("."))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let depth = load("depth = 0");
    assert!(
        depth.contains("robust.depth") && depth.contains('0'),
        "{depth}"
    );
    let sigmas = load("sigmas = -1");
    assert!(sigmas.contains("robust.sigmas"), "{sigmas}");
    let state = load("state_sigmas = 11");
    assert!(
        state.contains("robust.state_sigmas") && state.contains("11"),
        "{state}"
    );
    let unknown = load("samples = 3");
    assert!(unknown.contains("samples"), "{unknown}");
}
