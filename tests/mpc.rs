//! The receding-horizon loop on the real walker: passivity on flat ground,
//! the paper's foothold experiment, determinism, bounds, falls as outcomes,
//! disturbances, and no allocation inside a replan.

use stepwise::cost::{Flat, GaussianBump, WalkingCost, WalkingCostSettings};
use stepwise::hybrid::HybridModel;
use stepwise::ilqr::{Solver, Status, Tail};
use stepwise::models::compass_gait::Params;
use stepwise::mpc::{
    Controller, ControllerKind, EventKind, Ground, MpcSettings, Online, Plant, Push, SensorNoise,
    Slip, Static, Walk, WalkOutcome, WalkSetup, deviation, open_loop_plan, walk,
};
use stepwise::planner::WalkerDynamics;
use stepwise::scenario::Scenario;

mod common;
mod counting_alloc;
use counting_alloc::allocations;

fn short(steps: usize) -> MpcSettings {
    MpcSettings {
        steps,
        ..MpcSettings::default()
    }
}

fn run<G: Ground>(setup: &WalkSetup, ground: &G, kind: &ControllerKind) -> Walk {
    walk(setup, ground, kind, &mut |_| {}).unwrap()
}

fn default_short(steps: usize) -> Scenario {
    let mut sc = Scenario::default_scenario().unwrap();
    sc.setup.settings.steps = steps;
    sc
}

#[test]
fn flat_zero_cost_terrain_without_disturbance_stays_passive() {
    // The model is the plant: without the estimate's margins (which steer
    // away from the edges of a model not yet confirmed) nothing to correct.
    let settings = MpcSettings {
        estimator: stepwise::estimate::EstimatorSettings {
            enabled: false,
            margin_sigmas: 0.0,
            ..Default::default()
        },
        ..short(6)
    };
    let setup = WalkSetup::passive_start(settings).unwrap();
    let w = run(&setup, &Static(Flat), &ControllerKind::Unified);
    assert_eq!(w.outcome, WalkOutcome::Completed { steps: 6 });
    for s in &w.steps {
        assert!(
            s.u.amax() < 1e-6,
            "step {}: u = {}",
            s.step,
            s.u.transpose()
        );
        assert!(
            s.deviation < 1e-6,
            "step {}: deviation {}",
            s.step,
            s.deviation
        );
        assert_eq!(s.replan.as_ref().unwrap().status, Status::Converged);
    }
    assert!(w.final_deviation() < 1e-6);
}

#[test]
fn cost_patch_on_the_passive_fourth_foothold_moves_it_out_and_the_gait_is_passive_again_by_step_10()
{
    // The paper's experiment (scenarios/paper.toml): a Gaussian patch (height 3, width 0.08 m) on
    // the passive 4th foothold, paper eq. 14 local models, w_terrain = 10, N = 10. (At the top of
    // the patch the exact expansion has zero slope: eq. 14's sign(ζ)·h slope is what pushes.)
    let sc = Scenario::paper().unwrap();
    let setup = &sc.setup;
    let step = setup.walker.gait().step_length;
    let patch = GaussianBump {
        height: 3.0,
        center: 4.0 * step,
        width: 0.08,
    };
    assert!(
        (patch.center - 2.1416).abs() < 1e-3,
        "the scenario's patch is where this test expects it"
    );
    let plan = open_loop_plan(setup, &sc.ground).unwrap();
    let nominal = &plan.states[0];
    let best = plan.states.last().unwrap();
    // xs[n][3] is the stance toe of step n − 1; foothold 0 is at s = 0, so foothold 4 is xs[5][3].
    assert!(
        (nominal[5][3] - patch.center).abs() < 1e-3,
        "the passive 4th foothold is on the patch"
    );
    assert!(
        (best[5][3] - patch.center).abs() > 1.5 * patch.width,
        "4th foothold {} still within 1.5 widths of the patch at {}",
        best[5][3],
        patch.center
    );
    assert!(patch.height * (-0.5f64 * 1.5 * 1.5).exp() > sc.ground.cost(best[5][3]));
    // Passive again at the end of the horizon (step 10): within 1e-2 rad, rad/s.
    let x_ref = setup.walker.gait().section;
    assert!(
        deviation(&best[10], &x_ref) < 1e-2,
        "final deviation {}",
        deviation(&best[10], &x_ref)
    );
    // Cost never increases across iterations.
    for pair in plan.history.windows(2) {
        assert!(pair[1].cost <= pair[0].cost);
    }
}

#[test]
fn mpc_is_deterministic_for_a_seed_and_the_seed_matters() {
    let mut sc = default_short(8);
    sc.setup.disturbances.noise = Some(SensorNoise {
        seed: 3,
        std: [1e-3, 1e-3, 1e-3, 1e-3],
    });
    let a = common::without_times(run(&sc.setup, &sc.ground, &ControllerKind::Unified));
    let b = common::without_times(run(&sc.setup, &sc.ground, &ControllerKind::Unified));
    assert_eq!(a, b);
    sc.setup.disturbances.noise = Some(SensorNoise {
        seed: 4,
        std: [1e-3, 1e-3, 1e-3, 1e-3],
    });
    let c = common::without_times(run(&sc.setup, &sc.ground, &ControllerKind::Unified));
    assert_ne!(a.steps[0].x_measured, c.steps[0].x_measured);
    assert_eq!(
        a.steps[0].x, c.steps[0].x,
        "noise is on the measurement only"
    );
}

#[test]
fn applied_controls_stay_within_bounds_for_every_controller() {
    let mut sc = default_short(12);
    sc.setup.disturbances.pushes = vec![Push {
        step: 3,
        time: 0.2,
        impulse: 6.0,
        vertical: 0.0,
    }];
    let (lower, upper) = sc.setup.walker.model().bounds().vectors();
    for kind in [
        ControllerKind::Unified,
        ControllerKind::FootholdsFirst(sc.footholds_first),
        ControllerKind::Passive,
    ] {
        let w = run(&sc.setup, &sc.ground, &kind);
        for s in &w.steps {
            for i in 0..6 {
                assert!(
                    s.u[i] >= lower[i] && s.u[i] <= upper[i],
                    "{} step {} u[{i}] = {}",
                    w.controller,
                    s.step,
                    s.u[i]
                );
            }
        }
    }
}

#[test]
fn a_plant_fall_ends_the_walk_and_is_reported_not_a_panic() {
    let mut sc = default_short(10);
    sc.setup.disturbances.pushes = vec![Push {
        step: 2,
        time: 0.2,
        impulse: -40.0,
        vertical: 0.0,
    }];
    let w = run(&sc.setup, &sc.ground, &ControllerKind::Unified);
    let WalkOutcome::Fell { step, .. } = &w.outcome else {
        panic!("expected a fall, got {:?}", w.outcome)
    };
    assert_eq!(*step, 2);
    assert_eq!(w.steps.len(), 3);
    let summary = w.summary(&sc.setup.settings);
    assert!(summary.fell);
    assert_eq!(summary.steps_walked, 2);
    assert!(
        summary.outcome.starts_with("fell at step 2"),
        "{}",
        summary.outcome
    );
}

#[test]
fn disturbances_act_where_and_when_they_are_given() {
    let mut sc = default_short(6);
    sc.setup.disturbances.pushes = vec![Push {
        step: 2,
        time: 0.3,
        impulse: 1.0,
        vertical: 0.0,
    }];
    sc.setup.disturbances.slips = vec![Slip {
        step: 4,
        distance: 0.05,
    }];
    let w = run(&sc.setup, &sc.ground, &ControllerKind::Passive);
    let push = w.events.iter().find(|e| e.kind == EventKind::Push).unwrap();
    assert!((push.t - (w.steps[2].t_start + 0.3)).abs() < 1e-12);
    let slip = w.events.iter().find(|e| e.kind == EventKind::Slip).unwrap();
    assert_eq!(slip.step, 4);
    // Passive walker: before the push the steps repeat; after it they differ.
    let undisturbed = {
        let mut s = sc.clone();
        s.setup.disturbances = Default::default();
        run(&s.setup, &s.ground, &ControllerKind::Passive)
    };
    assert_eq!(w.steps[2].x, undisturbed.steps[2].x);
    assert_ne!(w.steps[3].x, undisturbed.steps[3].x);
    // The slip moves the stance toe of step 4 by its distance (angles unchanged by the slip itself).
    let d = w.steps[4].x[3] - (w.steps[3].foothold);
    let d_ref = undisturbed.steps[4].x[3] - undisturbed.steps[3].foothold;
    assert!((d - d_ref - 0.05).abs() < 1e-12);
    // Trajectory: time never decreases, and each step starts with its impact frame.
    assert!(w.samples.windows(2).all(|p| p[1].t >= p[0].t));
}

#[test]
fn a_push_timed_after_the_touchdown_is_reported_as_missed_not_dropped_silently() {
    let mut sc = default_short(5);
    sc.setup.disturbances.pushes = vec![Push {
        step: 2,
        time: 2.5,
        impulse: 1.0,
        vertical: 0.0,
    }];
    for kind in [ControllerKind::Passive, ControllerKind::Unified] {
        let w = run(&sc.setup, &sc.ground, &kind);
        assert!(!w.events.iter().any(|e| e.kind == EventKind::Push));
        let missed: Vec<_> = w
            .events
            .iter()
            .filter(|e| e.kind == EventKind::PushMissed)
            .collect();
        assert_eq!(missed.len(), 1, "{}", kind.name());
        assert_eq!(missed[0].step, 2);
        // Logged at the step's end, which comes before the push's time.
        assert!((missed[0].t - w.steps[3].t_start).abs() < 1e-12);
        assert!(missed[0].label.contains("not applied"));
        // The walk is the walk without the push.
        let mut s = sc.clone();
        s.setup.disturbances = Default::default();
        let undisturbed = run(&s.setup, &s.ground, &kind);
        let footholds = |w: &Walk| w.steps.iter().map(|s| s.foothold).collect::<Vec<_>>();
        assert_eq!(footholds(&w), footholds(&undisturbed));
    }
}

#[test]
fn a_mismatched_plant_is_still_walked_by_the_unified_controller() {
    let mut sc = default_short(10);
    let walker = sc.setup.walker.clone();
    let params = Params {
        mh: 10.3,
        ..*walker.model().params()
    };
    sc.setup.plant = Plant::new(
        params,
        *walker.model().bounds(),
        &walker,
        stepwise::integrate::Settings::accurate(),
    )
    .unwrap();
    let w = run(&sc.setup, &sc.ground, &ControllerKind::Unified);
    assert_eq!(w.outcome, WalkOutcome::Completed { steps: 10 });
}

#[test]
fn a_warm_replan_on_the_real_walker_and_terrain_does_not_allocate() {
    let sc = default_short(1);
    let s = &sc.setup.settings;
    let dynamics = WalkerDynamics::new(&sc.setup.walker, &s.planner).unwrap();
    let view = sc.ground.view(0, 0.0);
    let cost = WalkingCost::new(
        sc.setup.walker.gait().section,
        &view,
        WalkingCostSettings {
            w_terrain: 10.0,
            ..s.cost
        },
    )
    .unwrap();
    let mut solver = Solver::<4, 6>::new(s.horizon, s.solver).unwrap();
    let guess = vec![nalgebra::SVector::<f64, 6>::zeros(); s.horizon];
    let x0 = sc.setup.x0;
    let probe = allocations();
    drop(std::hint::black_box(vec![1u8; 8]));
    assert!(allocations() > probe);
    let before = allocations();
    let (iterations, x1) = {
        let sol = solver.solve(&x0, &guess, &dynamics, &cost).unwrap();
        (sol.iterations, sol.xs[1])
    };
    let cold = allocations() - before;
    let before = allocations();
    solver.shift(Tail::Zero);
    let status = solver.solve_warm(&x1, &dynamics, &cost).unwrap().status;
    let warm = allocations() - before;
    assert!(iterations > 1);
    assert_ne!(status, Status::InitialRolloutFailed);
    assert_eq!(cold, 0, "allocations in a cold solve");
    assert_eq!(warm, 0, "allocations in a warm replan");
}

#[test]
fn invalid_loop_settings_are_errors_naming_the_field() {
    let setup = WalkSetup::passive_start(MpcSettings {
        horizon: 0,
        ..short(3)
    })
    .unwrap();
    let err = walk(&setup, &Static(Flat), &ControllerKind::Unified, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("horizon"), "{err}");
}

/// The unified controller's fallback tracker never searches, so a long horizon is bounded by
/// the planner alone; the footholds-first search's tables at that horizon are refused, naming
/// its own `step_spacing`.
#[test]
fn a_horizon_past_the_footholds_first_search_limit_is_planned_by_the_unified_controller() {
    let setup = WalkSetup::passive_start(MpcSettings {
        horizon: 150,
        ..short(1)
    })
    .unwrap();
    let walked = run(&setup, &Static(Flat), &ControllerKind::Unified);
    assert_eq!(walked.steps.len(), 1);
    let ff = ControllerKind::FootholdsFirstIlqr(Default::default());
    let err = walk(&setup, &Static(Flat), &ff, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("step_spacing = 0.01"), "{err}");
}

/// A step the MPC once planned on the default scenario with exact terrain slopes: the
/// planner's fast integrator stepped over the brief dip of the mid-stance witness (min 5.6e-4
/// at an accepted step's end) and predicted a touchdown; the plant (rtol 1e-12) struck the
/// ground at mid-stance. With the clearance margin the planner rejects it.
#[test]
fn the_planner_rejects_a_step_that_grazes_the_ground_at_mid_stance() {
    use stepwise::hybrid::FallReason;
    use stepwise::ilqr::Dynamics;
    use stepwise::integrate::Settings;
    use stepwise::planner::PlannerSettings;
    use stepwise::return_map::StepOutcome;
    let (x, u) = common::grazing_step();
    let walker = stepwise::gait::Walker::default_walker().unwrap();
    let accurate = walker.with_settings(Settings::accurate()).unwrap();
    assert!(matches!(
        accurate.return_map().step::<4, 4, 6>(&x, &u),
        StepOutcome::Fell {
            reason: FallReason::StrikeAtMidStance,
            ..
        }
    ));
    let fast = walker.with_settings(Settings::fast()).unwrap();
    assert!(fast.return_map().step::<4, 4, 6>(&x, &u).impact().is_some());
    let planner = WalkerDynamics::new(&walker, &PlannerSettings::default()).unwrap();
    assert!(planner.step(&x, &u).is_none());
    // The passive gait (mid-stance clearance 0.089 rad) is unaffected.
    let x_passive = walker.gait().section;
    let next = planner
        .step(&x_passive, &nalgebra::SVector::zeros())
        .unwrap();
    assert!((next - x_passive).iter().take(3).all(|d| d.abs() < 1e-6));
    // Out-of-range margins are errors naming the field.
    let bad = PlannerSettings {
        clearance_margin: -1.0,
        ..PlannerSettings::default()
    };
    assert!(WalkerDynamics::new(&walker, &bad).is_err());
}

/// The default scenario's replans converge or stop in few iterations even without its
/// real-time cap of 3: the μ climb is bounded by the scale of `q_uu` (mu_min 1e-3 …
/// mu_max 1e4), not by 15 orders of magnitude.
#[test]
fn uncapped_replans_of_the_default_scenario_take_at_most_nine_iterations_on_average() {
    let mut sc = Scenario::default_scenario().unwrap();
    sc.setup.settings.solver.max_iterations = stepwise::ilqr::Settings::default().max_iterations;
    let w = run(&sc.setup, &sc.ground, &ControllerKind::Unified);
    assert!(
        matches!(w.outcome, WalkOutcome::Completed { .. }),
        "{:?}",
        w.outcome
    );
    let replans: Vec<_> = w.steps.iter().filter_map(|s| s.replan.as_ref()).collect();
    let mean = replans.iter().map(|r| r.iterations as f64).sum::<f64>() / replans.len() as f64;
    assert!(mean <= 9.0, "mean iterations {mean}");
    assert!(replans.iter().all(|r| r.iterations <= 25));
}

#[test]
fn the_model_error_estimate_moves_by_its_gain_times_the_prediction_error() {
    use stepwise::ilqr::Dynamics;
    use stepwise::integrate::Settings;
    use stepwise::models::compass_gait::{ControlBounds, Params};
    let model = common::walker(3f64.to_radians(), Settings::accurate());
    // The plant's legs are 5 % longer than the model's.
    let plant = stepwise::gait::Walker::new(
        Params {
            l: 1.05,
            ..*model.model().params()
        },
        ControlBounds::default(),
        Settings::accurate(),
    )
    .unwrap();
    let settings = MpcSettings {
        model_error_gain: 0.5,
        ..MpcSettings::default()
    };
    let mut unified = stepwise::mpc::Unified::new(&model, &settings).unwrap();
    let planner = WalkerDynamics::new(&model, &settings.planner).unwrap();
    let x0 = model.gait().section;
    let u0 = unified.decide(&x0, &Flat).unwrap().u;
    assert_eq!(*unified.model_error(), nalgebra::SVector::<f64, 4>::zeros());
    let x1 = plant
        .return_map()
        .step::<4, 4, 6>(&x0, &u0)
        .impact()
        .unwrap()
        .x_next;
    let predicted = planner.step(&x0, &u0).unwrap();
    unified.decide(&x1, &Flat).unwrap();
    let expected = (x1 - predicted) * 0.5;
    assert!(
        (unified.model_error() - expected).amax() < 1e-12,
        "{:?} vs {expected:?}",
        unified.model_error()
    );
    // The longer legs take a longer step: the estimate says so.
    assert!(unified.model_error()[3] > 1e-3);
}

#[test]
fn a_controller_driven_from_outside_decides_as_in_the_walk_loop() {
    // The caller's own loop: the library's plant stands in for a robot. With
    // no disturbance and no sensor noise it walks the walk's footholds exactly.
    let sc = default_short(8);
    let mut setup = sc.setup.clone();
    setup.disturbances = Default::default();
    let reference = run(&setup, &sc.ground, &ControllerKind::Unified);
    let mut online = Online::new(
        setup.walker.clone(),
        &setup.settings,
        sc.ground.clone(),
        &ControllerKind::Unified,
    )
    .unwrap();
    let mut plant = setup.plant.clone();
    let mut x = setup.x0;
    let mut records = Vec::new();
    for (n, logged) in reference.steps.iter().enumerate() {
        let d = online.decide(n, &x).unwrap();
        assert_eq!(d.u, logged.u, "step {n}");
        plant.set_reference(online.reference());
        let q = plant.model().reset(&plant.model().lift(&x), &d.u);
        assert_eq!(
            online.hip_torque(0.1, &q, &d.u),
            plant.model().hip_torque(0.1, &q, &d.u)
        );
        let step = plant.step(&x, &d.u, None, &mut records);
        x = step.outcome.impact().expect("a touchdown").x_next;
        assert_eq!(x[3], logged.foothold, "step {n}");
    }
}

#[test]
fn a_controller_driven_from_outside_reacts_to_a_push_as_in_the_walk_loop() {
    let sc = default_short(8);
    let w = run(&sc.setup, &sc.ground, &ControllerKind::Unified);
    let pushed = &w.steps[6];
    let logged = pushed
        .reaction
        .as_ref()
        .expect("the walk reacts to its push");
    let mut online = Online::new(
        sc.setup.walker.clone(),
        &sc.setup.settings,
        sc.ground.clone(),
        &ControllerKind::Unified,
    )
    .unwrap();
    assert!(
        online.react(0.1, &logged.q_measured).is_err(),
        "no step decided yet"
    );
    for s in &w.steps[..=6] {
        assert_eq!(
            online.decide(s.step, &s.x).unwrap().u,
            s.u,
            "step {}",
            s.step
        );
    }
    let r = online.react(logged.time, &logged.q_measured).unwrap();
    assert_eq!(r.map(|r| r.u), Some(logged.u));
    assert!(online.react(f64::NAN, &logged.q_measured).is_err());
}
