//! The global foothold search (issue 11): obstacles whose cost has no slope
//! where the plan stands — a no-go band wider than a step, a patch revealed
//! exactly on a planned foothold — and the reach that bounds the search.

use std::path::Path;
use stepwise::foothold_search::{GlobalSearchSettings, Reachability};
use stepwise::mpc::{ControllerKind, Walk, WalkOutcome, walk};
use stepwise::planner::WalkerDynamics;
use stepwise::scenario::Scenario;

fn scenario(name: &str, global: bool) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let mut sc = Scenario::load(&path).unwrap();
    sc.setup.settings.global.enabled = global;
    sc
}

fn unified(sc: &Scenario, steps: usize) -> Walk {
    let mut setup = sc.setup.clone();
    setup.settings.steps = steps;
    walk(&setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).unwrap()
}

/// Bands of no slope inside, height 10, one long step wide, seen ahead or
/// revealed four steps before (`late_band`), at the default real-time budget.
#[test]
fn a_band_wider_than_a_step_is_crossed_in_one_long_step_only_with_the_global_search() {
    for (name, (start, end)) in [
        ("band_55.toml", (5.0, 5.55)),
        ("band_65.toml", (5.0, 5.65)),
        ("late_band.toml", (5.0, 5.55)),
    ] {
        let sc = scenario(name, true);
        let with = unified(&sc, 13);
        assert!(
            matches!(with.outcome, WalkOutcome::Completed { .. }),
            "{name}: {}",
            with.outcome.describe()
        );
        let footholds: Vec<f64> = with.steps.iter().map(|s| s.foothold).collect();
        assert!(
            footholds.iter().all(|&f| !(start..=end).contains(&f)),
            "{name}: {footholds:?}"
        );
        assert!(
            footholds.iter().any(|&f| f > end),
            "{name}: got past the band"
        );
        assert!(with.steps.iter().all(|s| s.foothold_cost < 0.5), "{name}");
        // The layer never spends more than its budget in a replan.
        let b = sc.setup.settings.global.budget_iterations;
        assert!(
            with.steps
                .iter()
                .filter_map(|s| s.replan.as_ref())
                .all(|r| r.global.iterations <= b),
            "{name}: over the budget"
        );
        // A plan that won keeps the controller's own iteration limit.
        let limit = sc.setup.settings.solver.max_iterations;
        assert!(
            with.steps
                .iter()
                .filter_map(|s| s.replan.as_ref())
                .all(|r| r.iterations <= limit),
            "{name}: the incumbent's limit changed"
        );
        // The gradient alone keeps the passive footholds and steps into the band.
        let without = unified(&scenario(name, false), 13);
        assert!(
            without.steps.iter().any(|s| s.foothold_cost > 9.0),
            "{name}: without the global layer the band is not crossed"
        );
    }
}

/// The 0.55 m band under the default sensor noise, three seeds: the layer
/// still finds and lands the crossing (the 0.65 m band it does not, nor does
/// any baseline: `sweeps/band_widths.toml`, `EXPERIMENTS.md`).
#[test]
fn a_band_within_the_reach_is_crossed_under_sensor_noise() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let text = std::fs::read_to_string(dir.join("band_55.toml")).unwrap();
    for seed in [1, 2, 3] {
        let noisy = format!(
            "{}\n[noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n",
            text.replace("seed = 7", &format!("seed = {seed}"))
        );
        let sc = Scenario::from_str(&noisy, "band_55 with noise", &dir).unwrap();
        let w = unified(&sc, 13);
        assert!(
            matches!(w.outcome, WalkOutcome::Completed { .. }),
            "seed {seed}: {}",
            w.outcome.describe()
        );
        let footholds: Vec<f64> = w.steps.iter().map(|s| s.foothold).collect();
        assert!(
            footholds.iter().any(|&f| f > 5.55),
            "seed {seed}: {footholds:?}"
        );
        assert!(
            w.steps.iter().all(|s| s.foothold_cost < 0.5),
            "seed {seed}: {footholds:?}"
        );
    }
}

/// A 0.62 m band with the sensor noise of seed 2: a candidate crossing at
/// the edge of the reach leaves its stance-speed margin 1.5 std of the
/// noise propagated along it above the hard margin. Taken, it lands long
/// and the walker falls backwards in the next step; refused, the walker
/// walks on (a foothold on the band's edge is the price). With the model
/// planned from every move of the estimate (`adopt_ratio = 0`, as before
/// session 12): at the default the estimate's noise-driven moves are not
/// planned with, and the crossing taken unchecked walks (`EXPERIMENTS.md`,
/// "Large sensor noise").
#[test]
fn a_crossing_the_sensor_noise_could_topple_is_not_taken() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let text = std::fs::read_to_string(dir.join("band_65.toml"))
        .unwrap()
        .replace("seed = 7", "seed = 2")
        .replace("end = 5.65", "end = 5.62");
    let run = |kappa: f64| {
        let noisy = format!(
            "{text}\n[noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n\n[global]\nnoise_sigmas = {kappa:?}\n\n[estimator]\nadopt_ratio = 0.0\n"
        );
        unified(&Scenario::from_str(&noisy, "band 0.62", &dir).unwrap(), 14)
    };
    let checked = run(GlobalSearchSettings::default().noise_sigmas);
    assert!(
        matches!(checked.outcome, WalkOutcome::Completed { .. }),
        "{}",
        checked.outcome.describe()
    );
    let unchecked = run(0.0);
    assert!(
        matches!(unchecked.outcome, WalkOutcome::Fell { .. }),
        "{}",
        unchecked.outcome.describe()
    );
}

/// The layer runs only where a planned foothold is costly: never on the
/// default walk, whose patches the gradient sees (its plan is the same bit
/// for bit with the layer off), and within its budget where it does.
#[test]
fn the_layer_stays_out_where_the_gradient_sees_the_cost() {
    let with = unified(&scenario("default.toml", true), 30);
    let without = unified(&scenario("default.toml", false), 30);
    assert!(with.steps.iter().all(|s| {
        let g = s.replan.as_ref().unwrap().global;
        !g.triggered && g.iterations == 0
    }));
    let footholds = |w: &Walk| w.steps.iter().map(|s| s.foothold).collect::<Vec<_>>();
    assert_eq!(footholds(&with), footholds(&without));
    // Beyond the reach (0.75 m) it tries every replan the band is ahead,
    // each time within the budget, and the walker steps in, as without it.
    let w = unified(&scenario("band_75.toml", true), 20);
    let b = GlobalSearchSettings::default().budget_iterations;
    assert!(w.steps.iter().any(|s| s.foothold_cost > 9.0));
    assert!(
        w.steps
            .iter()
            .all(|s| s.replan.as_ref().unwrap().global.iterations <= b)
    );
    assert!(matches!(w.outcome, WalkOutcome::Completed { .. }));
}

/// `late_centred.toml` with its patch (height 3, revealed at step 10) moved
/// to `center` [m].
fn late_patch_at(center: f64, global: bool, estimator: bool) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/late_centred.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("center = 6.4253", &format!("center = {center}"));
    let mut sc = Scenario::from_str(&text, "late_centred.toml", Path::new(".")).unwrap();
    sc.setup.settings.global.enabled = global;
    if !estimator {
        sc.setup.settings.estimator.enabled = false;
        sc.setup.settings.estimator.margin_sigmas = 0.0;
    }
    sc
}

#[test]
fn a_late_patch_centred_on_a_planned_foothold_is_avoided_with_one_step_to_react() {
    // Where the controller itself plans foothold 12 at step 9 (the patch far
    // off the map), so that the revealed patch's slope there is zero. With
    // a fixed model (no estimate, no margins) the plan stays exactly there,
    // so the gradient alone sees nothing; the global layer steps off.
    let peak = 3.0;
    let worst = |w: &Walk| w.steps.iter().map(|s| s.foothold_cost).fold(0.0, f64::max);
    for estimator in [false, true] {
        let blind = unified(&late_patch_at(100.0, false, estimator), 10);
        let (_, plan) = blind.plans.iter().find(|(n, _)| *n == 9).unwrap();
        let center = plan[12 - 9];
        let with = unified(&late_patch_at(center, true, estimator), 14);
        assert!(matches!(with.outcome, WalkOutcome::Completed { .. }));
        assert!(
            worst(&with) < 0.5 * peak,
            "worst foothold cost {}",
            worst(&with)
        );
        if !estimator {
            let without = unified(&late_patch_at(center, false, estimator), 14);
            assert!(
                worst(&without) > 0.5 * peak,
                "on the peak the slope is zero: {}",
                worst(&without)
            );
        }
    }
}

#[test]
fn the_walker_reaches_a_longer_single_step_than_it_can_sustain() {
    let sc = Scenario::default_scenario().unwrap();
    let s = &sc.setup.settings;
    let dynamics = WalkerDynamics::new(&sc.setup.walker, &s.planner).unwrap();
    let x_ref = sc.setup.walker.gait().section;
    let r = Reachability::measure(&dynamics, &x_ref, &s.cost, s.solver).unwrap();
    let l = r.passive;
    assert!(r.one_step.0 < 0.8 * l && r.one_step.1 > 1.25 * l, "{r:?}");
    assert!(r.sustained.1 < r.one_step.1 && r.sustained.1 > l, "{r:?}");
    // Every reached length was reached on a feasible plan: a target inside
    // the reach is hit to within 1 cm.
    let (t, one, _) = r.table[4];
    assert!(
        (t - 1.2 * l).abs() < 1e-12 && (one - t).abs() < 0.01,
        "{:?}",
        r.table[4]
    );
}

#[test]
fn bad_global_settings_name_the_field() {
    let bad = GlobalSearchSettings {
        trigger_cost: -1.0,
        ..GlobalSearchSettings::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("trigger_cost") && e.contains("-1"), "{e}");
    let bad = GlobalSearchSettings {
        noise_sigmas: 11.0,
        ..GlobalSearchSettings::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("noise_sigmas") && e.contains("11"), "{e}");
    let text = format!(
        "{}\n[global]\nguide_iterations = 0\n",
        stepwise::scenario::DEFAULT
    );
    let e = Scenario::from_str(&text, "t.toml", Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("guide_iterations"), "{e}");
    let bad = GlobalSearchSettings {
        guide_iterations: 3,
        ..GlobalSearchSettings::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(
        e.contains("guide_iterations") && e.contains("budget_iterations"),
        "{e}"
    );
    let text = format!(
        "{}\n[global]\nbudget_iterations = 1\n",
        stepwise::scenario::DEFAULT
    );
    let e = Scenario::from_str(&text, "t.toml", Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("budget_iterations"), "{e}");
    let text = format!("{}\n[global]\nmax_start = 1\n", stepwise::scenario::DEFAULT);
    let e = Scenario::from_str(&text, "t.toml", Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_start"), "{e}");
}
