//! The strong baselines: `footholds-first` (the searched footholds tracked
//! by the unified controller's iLQR), `footholds-first-lqr` (tracked by the
//! fixed one-step LQR) and `unified-h1` (one step of look-ahead).

use std::path::Path;
use stepwise::mpc::{ControllerKind, Walk, WalkOutcome, walk};
use stepwise::scenario::{DEFAULT, Scenario};

fn scenario(steps: usize, impulse: f64) -> Scenario {
    let text = DEFAULT
        .replace("steps = 30", &format!("steps = {steps}"))
        .replace(
            "impulse = 2.0    # [N·s] forward",
            &format!("impulse = {impulse:?}"),
        );
    Scenario::from_str(&text, "test", Path::new(".")).unwrap()
}

fn run(sc: &Scenario, name: &str) -> Walk {
    let kind = ControllerKind::from_name(name, sc.footholds_first).unwrap();
    assert_eq!(kind.name(), name);
    walk(&sc.setup, &sc.ground, &kind, &mut |_| {}).unwrap()
}

fn cost(w: &Walk) -> f64 {
    w.steps.iter().map(|s| s.foothold_cost).sum()
}

#[test]
fn tracking_the_searched_footholds_with_ilqr_lands_on_cheaper_footholds_than_the_one_step_lqr() {
    // Twelve steps cross the patches on passive footholds 4 and 9.
    let sc = scenario(12, 2.0);
    let ilqr = run(&sc, "footholds-first");
    let lqr = run(&sc, "footholds-first-lqr");
    for w in [&ilqr, &lqr] {
        assert!(
            matches!(w.outcome, WalkOutcome::Completed { .. }),
            "{:?}",
            w.outcome
        );
    }
    assert!(
        cost(&ilqr) < 0.5 * cost(&lqr),
        "iLQR tracker {} vs LQR {}",
        cost(&ilqr),
        cost(&lqr)
    );
    // Only the iLQR tracker plans (and uses the gains).
    assert!(ilqr.steps.iter().all(|s| s.replan.is_some()));
    assert!(lqr.steps.iter().all(|s| s.replan.is_none()));
    assert!(ilqr.steps.iter().any(|s| s.u[2] != 0.0 || s.u[4] != 0.0));
}

#[test]
fn unified_h1_plans_one_footstep_ahead_and_the_unified_controller_ten() {
    let sc = scenario(4, 2.0);
    let h1 = run(&sc, "unified-h1");
    let h10 = run(&sc, "unified");
    assert!(h1.plans.iter().all(|(_, f)| f.len() == 1), "{:?}", h1.plans);
    assert!(h10.plans.iter().all(|(_, f)| f.len() == 10));
}

#[test]
fn the_ilqr_tracked_baseline_reacts_within_a_pushed_step_and_the_lqr_tracker_does_not() {
    let sc = scenario(9, 5.0);
    let ilqr = run(&sc, "footholds-first");
    let lqr = run(&sc, "footholds-first-lqr");
    assert!(ilqr.steps.iter().any(|s| s.reaction.is_some()));
    assert!(lqr.steps.iter().all(|s| s.reaction.is_none()));
}
