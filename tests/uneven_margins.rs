//! What the planner must see of uneven ground to walk it (issue 13): the
//! swing toe meets the ground between the feet, not the ramp, and a dip of
//! the toe below it between two of the fast integrator's steps is a fall in
//! the plant. Each recorded step below was accepted by the planner and
//! walked into a fall by the plant before the planner's margins followed
//! the height profile; the walks are the episodes those falls ended.

use std::path::Path;
use stepwise::hybrid::FallReason;
use stepwise::integrate::Settings;
use stepwise::models::compass_gait::{Controls, Section};
use stepwise::mpc::{ControllerKind, FootholdsFirst, FootholdsFirstSettings, WalkOutcome, walk};
use stepwise::planner::WalkerDynamics;
use stepwise::return_map::StepOutcome;
use stepwise::scenario::Scenario;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A scenario file of `scenarios/` with its lines `from` replaced by `to`.
fn edited(name: &str, edits: &[(&str, &str)]) -> Scenario {
    let path = root().join("scenarios").join(format!("{name}.toml"));
    let mut text = std::fs::read_to_string(&path).expect("scenario file");
    for (from, to) in edits {
        assert!(text.contains(from), "{name}: no line {from}");
        text = text.replace(from, to);
    }
    Scenario::from_str(&text, name, &root().join("scenarios")).expect("scenario")
}

/// `rough_ground.toml` (1 cm std, 0.3 m correlation) with ground seed 6
/// on the 560 m grid of `sweeps/mfpt_rough.toml` (the grid sets the
/// ground's normalisation), `steps` steps.
fn rough_seed_6(steps: usize) -> Scenario {
    let steps = format!("steps = {steps}");
    edited(
        "rough_ground",
        &[
            ("seed = 1\n", "seed = 6\n"),
            ("end = 24.0", "end = 560.0"),
            ("steps = 30", &steps),
        ],
    )
}

fn steps_walked(sc: &Scenario, kind: &ControllerKind) -> usize {
    let w = walk(&sc.setup, &sc.ground, kind, &mut |_| {}).expect("walk");
    match w.outcome {
        WalkOutcome::Completed { steps } => steps,
        WalkOutcome::Fell { step, .. } => step,
    }
}

fn fell(outcome: &StepOutcome<4, 4>) -> Option<FallReason> {
    match outcome {
        StepOutcome::Fell { reason, .. } => Some(*reason),
        _ => None,
    }
}

/// How the plant (the accurate integrator) falls in the step from `x` under `u`, if it does.
fn plant_fall(sc: &Scenario, x: &Section, u: &Controls) -> Option<FallReason> {
    let plant = sc.setup.walker.with_settings(Settings::accurate()).unwrap();
    fell(&plant.step(x, u).unwrap())
}

/// The plant's step, the fast integrator's bare step and the planner's.
fn three_views(sc: &Scenario, x: &Section, u: &Controls) -> [bool; 3] {
    let at = |s: Settings| {
        let w = sc.setup.walker.with_settings(s).expect("settings");
        w.step(x, u).expect("step")
    };
    let plant = at(Settings::accurate());
    let fast = at(Settings::fast());
    let planner = WalkerDynamics::new(&sc.setup.walker, &sc.setup.settings.planner)
        .expect("planner")
        .step_with_margins(x, u);
    [
        fell(&plant).is_none(),
        fast.impact().is_some(),
        planner.is_some(),
    ]
}

#[test]
fn legs_passing_over_ground_that_rises_ahead_of_the_stance_toe_is_a_fall_for_the_planner() {
    // Step 6 of the unified controller's walk on seed 6 before the fix: the
    // legs pass where the ground rises ahead of the stance toe, so the
    // witness's corner comes before the ramp's `θsw = γ`, and the swing leg
    // strikes the ground as the legs pass. The fast integrator steps over
    // the brief dip; the clearance read at the ramp's corner was 0.041 rad,
    // above its margin. Read at the real corner it is below it.
    let sc = rough_seed_6(30);
    let x = Section::from([
        0.19579461774646073,
        1.1577663865884134,
        1.388984138063906,
        2.652915923592077,
    ]);
    let u = Controls::from([
        0.7807857791185597,
        0.029796652970819355,
        1.904654386154,
        -4.845128086555427,
        -4.593770929775898,
        11.425309595293864,
    ]);
    assert_eq!(plant_fall(&sc, &x, &u), Some(FallReason::StrikeAtMidStance));
    assert_eq!(three_views(&sc, &x, &u), [false, true, false]);
}

#[test]
fn a_toe_that_passes_through_a_risers_edge_between_integrator_steps_is_a_fall_for_the_planner() {
    // Step 22 of a walk up `stairs_up.toml` (+2 cm): the toe clips the edge
    // of a riser inside one of the fast integrator's steps, which sees the
    // witness positive at both ends; the plant scuffs there.
    let sc = edited("stairs_up", &[]);
    let x = Section::from([
        0.3185032619900986,
        1.4181331170160636,
        0.7194800400286636,
        10.916794631066415,
    ]);
    let u = Controls::from([
        0.1997532335007893,
        1.6071619410292075,
        22.96471145385357,
        -34.48458508022249,
        -1.9614467133355802,
        6.830738490833203,
    ]);
    assert_eq!(plant_fall(&sc, &x, &u), Some(FallReason::ToeScuffed));
    assert_eq!(three_views(&sc, &x, &u), [false, true, false]);
}

#[test]
fn the_unified_controller_walks_the_rough_ground_where_its_planner_missed_a_strike() {
    // Before the margins followed the ground this episode fell at step 6
    // (the step of the first test); passive falls within a few steps.
    let sc = rough_seed_6(40);
    assert!(steps_walked(&sc, &ControllerKind::Passive) < 10);
    assert_eq!(steps_walked(&sc, &ControllerKind::Unified), 40);
}

#[test]
fn the_unified_controller_walks_30_steps_up_1_and_1_5_cm_risers() {
    // Before: 16 and 13 steps (a scuffed riser); passive falls at the first.
    for rise in ["0.01", "0.015"] {
        let line = format!("rise = {rise}     # [m] (up)");
        let sc = edited("stairs_up", &[("rise = 0.02     # [m] (up)", &line)]);
        assert!(steps_walked(&sc, &ControllerKind::Passive) < 10, "{rise}");
        assert_eq!(
            steps_walked(&sc, &ControllerKind::Unified),
            30,
            "rise {rise}"
        );
    }
}

#[test]
fn the_trackers_feedback_gain_is_its_linear_response_about_the_passive_gait() {
    // The estimate's margins are propagated through this gain: it must be
    // the tracker's own control law where no bound is active.
    let sc = Scenario::default_scenario().expect("default");
    let walker = &sc.setup.walker;
    let tracker = FootholdsFirst::new(
        walker,
        &sc.setup.settings,
        &FootholdsFirstSettings::default(),
    )
    .expect("tracker");
    let k = tracker.feedback_gain();
    let x_ref = walker.gait().section;
    let u0 = tracker.track(&x_ref, tracker.passive_step());
    assert!(u0.norm() < 1e-12, "{u0}");
    // Where a bound is active (the impulses are ≥ 0) the QP's answer is
    // not linear: along the directions of θst, θ̇st, θ̇sw in which both
    // impulses of `K δx` are the same small positive amount, none is.
    let (r0, r1) = (
        k.fixed_view::<1, 3>(0, 0).transpose(),
        k.fixed_view::<1, 3>(1, 0).transpose(),
    );
    let gram = nalgebra::Matrix2::new(r0.dot(&r0), r0.dot(&r1), r0.dot(&r1), r1.dot(&r1));
    let (lo, hi) = walker.model().bounds().vectors();
    for amount in [1e-3, 1e-2] {
        let ab = gram
            .lu()
            .solve(&nalgebra::Vector2::new(amount, amount))
            .expect("independent rows");
        let d3 = r0 * ab[0] + r1 * ab[1];
        let dx = Section::new(d3[0], d3[1], d3[2], 0.0);
        let lin = k * dx;
        assert!((lin[0] - amount).abs() < 1e-12 && (lin[1] - amount).abs() < 1e-12);
        assert!((0..6).all(|j| lin[j] >= lo[j] && lin[j] <= hi[j]), "{lin}");
        let u = tracker.track(&(x_ref + dx), tracker.passive_step());
        assert!(
            (u - lin).norm() < 1e-8 * lin.norm(),
            "along {dx}: {u} vs {lin}"
        );
    }
    // Along p the tracker does not act (the step length is its target).
    assert_eq!(k.column(3).norm(), 0.0);
}

#[test]
fn the_unified_controller_climbs_past_the_sixth_2_cm_riser() {
    // `stairs_up.toml`: risers 1 cm wide at 1.9 + 1.6 k m. The controller
    // fell by the fifth (8.3 m) when its warm repair offered the tracker
    // only at the passive step at the stage the shift leaves unplanned,
    // though the previous plan's look-ahead had passed at a longer one:
    // before every riser the repair then fell through to the cold search,
    // and five of those failed in a row by the fifth.
    let sc = edited("stairs_up", &[]);
    let w = walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).expect("walk");
    let sixth = 1.9 + 5.0 * 1.6 + 0.01;
    let furthest = w.steps.iter().map(|s| s.foothold).fold(f64::MIN, f64::max);
    assert!(furthest > sixth, "furthest foothold {furthest} m");
}

#[test]
fn the_unified_controller_walks_30_steps_up_2_cm_risers_every_2_m() {
    // Made-up stairs (risers every 2 m, ≈ 3.7 passive steps). With the toe's
    // height checked at 8 points per integrator step — about a 1 cm riser's
    // width of toe travel apart — the planner let steps clip riser edges and
    // the walk fell at step 10; sampled at most 2.5 mm of travel apart
    // (`viability::TOE_SPACING`) it walks all 30.
    let sc = edited("stairs_up", &[("run = 1.6 ", "run = 2.0 ")]);
    assert!(steps_walked(&sc, &ControllerKind::Passive) < 10);
    assert_eq!(steps_walked(&sc, &ControllerKind::Unified), 30);
}

#[test]
fn a_cold_search_restarted_with_fresh_candidates_finds_the_plans_up_2_cm_risers_every_1_4_m() {
    // Made-up stairs: +2 cm risers every 1.4 m (≈ 2.6 passive steps), the first
    // at 2.25 m. Searched in one pass (`search_restarts = 0`), no start survives
    // the horizon at the first riser and the walker falls there; with the
    // default restarts, a pass whose candidates are drawn afresh finds one.
    let stairs = |restarts: &str| {
        edited(
            "stairs_up",
            &[
                ("start = 1.9 ", "start = 2.25 "),
                ("run = 1.6 ", "run = 1.4 "),
                ("horizon = 10\n", restarts),
            ],
        )
    };
    let once = stairs("horizon = 10\nsearch_restarts = 0\n");
    assert!(steps_walked(&once, &ControllerKind::Unified) < 10);
    assert_eq!(
        steps_walked(&stairs("horizon = 10\n"), &ControllerKind::Unified),
        30
    );
}

#[test]
fn a_step_whose_toe_passes_a_riser_within_the_fast_integrators_error_is_not_committed() {
    // Made-up stairs, +1 cm every 1.2 m. Step 8 of the walk without the
    // check and with the planner's steps capped at 0.1 s only: the fast
    // integrator lands the step, the planner's margins pass it, and the
    // plant (the same model, integrated accurately) scuffs. (At the ground's
    // default cap, `planner.ground_h_max`, the planner's margins reject it
    // too.)
    let stairs = |robust: &str| {
        edited(
            "stairs_up",
            &[
                ("run = 1.6 ", "run = 1.2 "),
                ("rise = 0.02 ", "rise = 0.01 "),
                ("[cost]\n", &format!("{robust}[cost]\n")),
            ],
        )
    };
    let unchecked = stairs("[robust]\naccurate_step = false\n[planner]\nground_h_max = 0.1\n");
    let x = Section::from([
        0.32112215447456655,
        1.4645724045157846,
        1.5339035205622624,
        3.6660447593703385,
    ]);
    let u = Controls::from([
        0.0,
        0.0013350127607101377,
        -0.42496579345843755,
        -2.035940041933262,
        -1.2255546257952783,
        -5.780863630114314,
    ]);
    assert_eq!(plant_fall(&unchecked, &x, &u), Some(FallReason::ToeScuffed));
    assert_eq!(three_views(&unchecked, &x, &u), [false, true, true]);
    assert_eq!(steps_walked(&unchecked, &ControllerKind::Unified), 8);
    assert_eq!(steps_walked(&stairs(""), &ControllerKind::Unified), 30);
}

#[test]
fn a_riser_edge_touched_inside_one_long_planner_step_is_a_fall_for_the_planner() {
    // Made-up stairs, −2 cm every 1.3 m from 2.0 m, the plant exact and no
    // noise. With the planner's steps capped at `integrator.h_max` (0.1 s)
    // alone, DOP853's long steps passed over the swing toe's brief touch of
    // a tread's edge as the legs crossed: the planner's step landed, the
    // plant's struck at mid-stance, at step 4. Capped at the ground's
    // `ground_h_max` (0.05 s) the walk goes on.
    let stairs = |planner: &str| {
        edited(
            "stairs_down",
            &[
                ("start = 1.9 ", "start = 2.0 "),
                ("rise = -0.03 ", "rise = -0.02 "),
                ("run = 1.6 ", "run = 1.3 "),
                ("[cost]\n", &format!("{planner}[cost]\n")),
            ],
        )
    };
    let long = stairs("[planner]\nground_h_max = 0.1\n");
    assert_eq!(steps_walked(&long, &ControllerKind::Unified), 4);
    assert_eq!(steps_walked(&stairs(""), &ControllerKind::Unified), 30);
}
