//! The unified controller's reaction within a pushed step and its recovery
//! guesses: what they survive, that they are deterministic, that turning
//! them off gives the walk they replaced, and that their scenario keys are
//! checked.

use std::path::Path;
use stepwise::hybrid::HybridModel;
use stepwise::mpc::{
    Controller, ControllerKind, EventKind, Ground, Plant, Push, ReactionSettings, SensorNoise,
    Unified, Walk, WalkOutcome, walk,
};
use stepwise::scenario::Scenario;

mod common;
mod counting_alloc;
use counting_alloc::allocations;

fn run(sc: &Scenario, kind: &ControllerKind) -> Walk {
    walk(&sc.setup, &sc.ground, kind, &mut |_| {}).unwrap()
}

/// The default scenario (30 steps, push at step 6, 0.25 s after the impact)
/// with its push set to `impulse` [N·s] and the reaction on or off.
fn pushed(impulse: f64, react: bool) -> Scenario {
    let mut sc = Scenario::default_scenario().unwrap();
    sc.setup.disturbances.pushes = vec![Push {
        step: 6,
        time: 0.25,
        impulse,
        vertical: 0.0,
    }];
    sc.setup.settings.reaction.enabled = react;
    sc
}

/// Two walks are the same, bit for bit (through `Debug`, so that the `NaN`
/// cost of a failed replan equals itself).
fn same(a: &Walk, b: &Walk) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// The sensor noise of the command-line tests [rad, rad/s, rad/s, m].
const NOISE: [f64; 4] = [0.0005, 0.001, 0.001, 0.0005];

fn completed(w: &Walk) -> bool {
    matches!(w.outcome, WalkOutcome::Completed { .. })
}

/// A 5 N·s forward push is beyond the limits of both baselines and of the
/// unified controller without the reaction (the limits: `EXPERIMENTS.md`,
/// push section).
#[test]
fn unified_controller_reacting_within_the_step_survives_a_push_that_fells_both_baselines() {
    let sc = pushed(5.0, true);
    for kind in [
        ControllerKind::Passive,
        ControllerKind::FootholdsFirst(sc.footholds_first),
    ] {
        let w = run(&sc, &kind);
        assert!(
            matches!(w.outcome, WalkOutcome::Fell { step: 7, .. }),
            "{}: {:?}",
            w.controller,
            w.outcome
        );
    }
    let without = run(&pushed(5.0, false), &ControllerKind::Unified);
    assert!(!completed(&without), "{:?}", without.outcome);
    let with = run(&sc, &ControllerKind::Unified);
    assert!(completed(&with), "{:?}", with.outcome);
    let summary = with.summary(&sc.setup.settings);
    assert_eq!(summary.reactions, 1);
    assert!(summary.recovery_steps.is_some(), "back to the passive gait");
}

#[test]
fn the_reaction_acts_at_push_time_plus_the_detection_delay_and_changes_only_the_gains() {
    let sc = pushed(5.0, true);
    let w = run(&sc, &ControllerKind::Unified);
    let delay = ReactionSettings::default().detection_delay;
    for s in &w.steps {
        assert_eq!(s.reaction.is_some(), s.step == 6, "step {}", s.step);
    }
    let step = &w.steps[6];
    let r = step.reaction.as_ref().unwrap();
    assert!((r.time - (0.25 + delay)).abs() < 1e-12, "{}", r.time);
    assert_eq!(r.u_before, step.u, "the touchdown's controls");
    assert_eq!(r.u[0], step.u[0], "this step's impulses are applied");
    assert_eq!(r.u[1], step.u[1]);
    assert!(r.changed());
    let (lower, upper) = sc.setup.walker.model().bounds().vectors();
    assert!((0..6).all(|i| r.u[i] >= lower[i] && r.u[i] <= upper[i]));
    // The planned gains fall in the planner's model; the chosen ones carry
    // the whole remaining plan.
    assert!(r.chosen.beats(&r.planned));
    assert_eq!(r.chosen.stages, sc.setup.settings.horizon);
    assert!(r.evaluations <= ReactionSettings::default().max_evaluations);
    let push = w.events.iter().find(|e| e.kind == EventKind::Push).unwrap();
    let reaction = w
        .events
        .iter()
        .find(|e| e.kind == EventKind::Reaction)
        .unwrap();
    assert!((reaction.t - push.t - delay).abs() < 1e-12);
}

#[test]
fn a_walk_with_the_reaction_is_deterministic_for_a_seed() {
    let mut sc = pushed(5.0, true);
    sc.setup.settings.steps = 12;
    sc.setup.disturbances.noise = Some(SensorNoise {
        seed: 11,
        std: NOISE,
    });
    let a = common::without_times(run(&sc, &ControllerKind::Unified));
    let b = common::without_times(run(&sc, &ControllerKind::Unified));
    assert!(a.steps[6].reaction.as_ref().is_some_and(|r| r.changed()));
    assert!(same(&a, &b), "two runs of the same seed differ");
    sc.setup.disturbances.noise = Some(SensorNoise {
        seed: 12,
        std: NOISE,
    });
    let c = common::without_times(run(&sc, &ControllerKind::Unified));
    assert!(!same(&a, &c), "the seed matters");
}

/// With the reaction off the default walk (push included) is the walk of a
/// controller that never learns of the push within the step: the same as
/// a detection delay longer than the step.
#[test]
fn with_the_reaction_off_the_default_walk_is_the_walk_that_never_detects_the_push() {
    let mut off = Scenario::default_scenario().unwrap();
    off.setup.settings.reaction.enabled = false;
    let mut never = Scenario::default_scenario().unwrap();
    never.setup.settings.reaction.detection_delay = 1.0;
    let (a, b) = (
        common::without_times(run(&off, &ControllerKind::Unified)),
        common::without_times(run(&never, &ControllerKind::Unified)),
    );
    let s = a.summary(&off.setup.settings);
    assert_eq!(s.steps_walked, 30);
    assert_eq!(s.reactions, 0);
    assert!(a.steps.iter().all(|s| s.reaction.is_none()));
    assert!(same(&a, &b), "the walks differ");
}

#[test]
fn a_push_detected_only_after_the_touchdown_leaves_the_walk_as_without_the_reaction() {
    let mut late = pushed(5.0, true);
    late.setup.settings.steps = 10;
    late.setup.settings.reaction.detection_delay = 1.0;
    let mut off = pushed(5.0, false);
    off.setup.settings.steps = 10;
    let (a, b) = (
        common::without_times(run(&late, &ControllerKind::Unified)),
        common::without_times(run(&off, &ControllerKind::Unified)),
    );
    assert!(a.steps.iter().all(|s| s.reaction.is_none()));
    assert!(same(&a, &b), "the walks differ");
}

#[test]
fn without_a_push_the_controller_never_reacts_and_walks_as_without_the_reaction() {
    let mut on = Scenario::default_scenario().unwrap();
    on.setup.settings.steps = 10;
    on.setup.disturbances.pushes.clear();
    let mut off = on.clone();
    off.setup.settings.reaction.enabled = false;
    let a = common::without_times(run(&on, &ControllerKind::Unified));
    assert!(a.steps.iter().all(|s| s.reaction.is_none()));
    assert!(same(
        &a,
        &common::without_times(run(&off, &ControllerKind::Unified))
    ));
}

/// With the reaction off, a 3.5 N·s backward push leaves the tracker's
/// rollout falling in the planner's model: the replan after it starts cold
/// from a searched surviving rollout (`mpc::survive`) and the walk goes on —
/// with or without the recovery guesses, which it no longer needs. (Before
/// the search ran on the ramp, this push felled the controller without the
/// guesses.)
/// A backward push early in a swing on the default walk without its cost
/// patches (both controllers in the same gait when pushed): every reaction
/// candidate survives the pushed swing and none the stored plan's policy
/// after it, so the candidates are compared by where the swing ends. Scored
/// without the final cost of that state, the cheapest first step won and
/// left a 9 cm step from which no start survived (a fall at step 4); the
/// one-step controller, whose score always had it, walked.
#[test]
fn after_a_backward_push_the_reaction_ends_the_swing_where_the_walk_can_go_on() {
    let set: Vec<_> = [
        "terrain.features=[]",
        "terrain.updates=[]",
        "pushes[0].step=3",
        "pushes[0].time=0.1",
        "pushes[0].impulse=-3.0",
    ]
    .iter()
    .map(|a| stepwise::overrides::parse(a).unwrap())
    .collect();
    let text = stepwise::overrides::apply(stepwise::scenario::DEFAULT, &set).unwrap();
    let sc = Scenario::from_str(&text, "pushed.toml", Path::new(".")).unwrap();
    let h1 = run(&sc, &ControllerKind::UnifiedH1);
    assert!(completed(&h1), "{:?}", h1.outcome);
    let w = run(&sc, &ControllerKind::Unified);
    assert!(completed(&w), "{:?}", w.outcome);
    assert!(w.steps[3].reaction.as_ref().is_some_and(|r| r.changed()));
    let pushed_step = w.steps[4].foothold - w.steps[3].foothold;
    let gait = sc.setup.walker.gait().step_length;
    assert!(pushed_step > 0.5 * gait, "the pushed step: {pushed_step} m");
    let status = w.steps[4].replan.as_ref().map(|r| r.status);
    assert_ne!(status, Some(stepwise::ilqr::Status::InitialRolloutFailed));
}

#[test]
fn a_replan_the_tracker_cannot_start_starts_from_a_searched_surviving_rollout() {
    let mut sc = pushed(-3.5, false);
    sc.setup.settings.reaction.recovery_guesses = false;
    let without = run(&sc, &ControllerKind::Unified);
    assert!(completed(&without), "{:?}", without.outcome);
    let restarted: Vec<_> = without
        .steps
        .iter()
        .filter(|s| s.replan.as_ref().is_some_and(|r| r.cold_restart))
        .map(|s| s.step)
        .collect();
    assert!(!restarted.is_empty(), "the push forced a cold restart");
    assert!(restarted.iter().all(|&n| n > 6), "after the push");
    sc.setup.settings.reaction.recovery_guesses = true;
    let with = run(&sc, &ControllerKind::Unified);
    assert!(same(
        &common::without_times(with),
        &common::without_times(without)
    ));
}

#[test]
fn an_in_step_reaction_does_not_allocate() {
    let sc = pushed(5.0, true);
    let setup = &sc.setup;
    let mut x = setup.x0;
    let mut unified = Unified::new(&setup.walker, &setup.settings).unwrap();
    let model = setup.walker.model();
    let plant: &Plant = &setup.plant;
    let mut records = Vec::with_capacity(4096);
    // Walk to the pushed step, then push it.
    for n in 0..=6 {
        let view = sc.ground.view(n, x[3] + model.step_length(&model.lift(&x)));
        let u = unified.decide(&x, &view).unwrap().u;
        if n < 6 {
            let ps = plant.step(&x, &u, None, &mut records);
            x = ps.outcome.impact().unwrap().x_next;
            continue;
        }
        let mut counted = None;
        let push = setup.disturbances.pushes[0];
        let mut react = |t: f64, q: &stepwise::models::compass_gait::State| {
            let before = allocations();
            let r = unified.react(t, q, &view).unwrap().unwrap();
            counted = Some((allocations() - before, r.evaluations));
            r.u
        };
        plant.step_reacting(&x, &u, &push, 0.02, &mut react, &mut records);
        let (allocated, evaluations) = counted.unwrap();
        assert!(evaluations > 10);
        assert_eq!(
            allocated, 0,
            "allocations in a reaction of {evaluations} evaluations"
        );
    }
}

fn parse(text: &str) -> Result<Scenario, stepwise::scenario::ScenarioError> {
    Scenario::from_str(text, "bad.toml", Path::new("."))
}

fn message(text: &str) -> String {
    parse(text).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn the_reaction_keys_are_read_from_the_reaction_table() {
    let sc = parse(
        "[reaction]\nenabled = false\ndetection_delay = 0.05\n\
         max_evaluations = 40\nrecovery_guesses = false\none_step_rescue = false\n\
         relax_margins = false\n",
    )
    .unwrap();
    assert_eq!(
        sc.setup.settings.reaction,
        ReactionSettings {
            enabled: false,
            detection_delay: 0.05,
            max_evaluations: 40,
            recovery_guesses: false,
            one_step_rescue: false,
            relax_margins: false,
        }
    );
    let d = parse("").unwrap();
    assert_eq!(d.setup.settings.reaction, ReactionSettings::default());
}

#[test]
fn invalid_reaction_keys_are_errors_naming_file_line_and_key() {
    assert_eq!(
        message("[reaction]\nenabled = true\ndetection_delay = -0.01\n"),
        "bad.toml line 3: reaction.detection_delay = -0.01: must be in [0, 1] s"
    );
    assert_eq!(
        message("[reaction]\ndetection_delay = 2.0\n"),
        "bad.toml line 2: reaction.detection_delay = 2: must be in [0, 1] s"
    );
    assert_eq!(
        message("[reaction]\nmax_evaluations = 0\n"),
        "bad.toml line 2: reaction.max_evaluations = 0: must be in 1..=10000"
    );
    let m = message("[reaction]\n\nenabled = \"yes\"\n");
    assert!(m.starts_with("bad.toml line 3: enabled"), "{m}");
    let m = message("[reaction]\nrecovery_guesses = 1\n");
    assert!(m.starts_with("bad.toml line 2: recovery_guesses"), "{m}");
    let m = message("[reaction]\nenabld = true\n");
    assert!(m.starts_with("bad.toml line 2: enabld"), "{m}");
    assert!(m.contains("unknown field"), "{m}");
    // The old place of these keys is refused, not ignored.
    let m = message("[walk]\nreact_within_step = false\n");
    assert!(m.contains("unknown field"), "{m}");
}

#[test]
fn invalid_reaction_settings_are_library_errors_naming_the_field() {
    let mut sc = Scenario::default_scenario().unwrap();
    sc.setup.settings.steps = 2;
    sc.setup.settings.reaction.detection_delay = f64::NAN;
    let err = walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("detection_delay"), "{err}");
    sc.setup.settings.reaction.detection_delay = 0.02;
    sc.setup.settings.reaction.max_evaluations = 0;
    assert!(Unified::new(&sc.setup.walker, &sc.setup.settings).is_err());
}
