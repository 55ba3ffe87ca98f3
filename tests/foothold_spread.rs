//! Planning on the expected foothold cost under a landing spread (`[cost]
//! foothold_spread*`, issue 11's "cost smoothed at several scales with
//! continuation"): what the planner accepts on, what it reports, and what the
//! smoothed cost lets it see that the true cost's slope does not.

use nalgebra::SVector;
use std::path::Path;
use stepwise::cost::{
    Cost, FootholdCost, FootholdSpread, FootholdTerm, GaussianBump, WalkingCostSettings,
};
use stepwise::mpc::{ControllerKind, Walk, WalkOutcome, walk};
use stepwise::scenario::Scenario;

fn bump() -> GaussianBump {
    GaussianBump {
        height: 3.0,
        center: 1.0,
        width: 0.08,
    }
}

fn term(spread: FootholdSpread) -> FootholdTerm<GaussianBump> {
    FootholdTerm {
        foothold: bump(),
        index: 3,
        weight: 10.0,
        curvature_floor: 0.0,
        spread,
    }
}

fn at(p: f64) -> SVector<f64, 4> {
    SVector::from([0.0, 0.0, 0.0, p])
}

#[test]
fn without_a_spread_the_planned_cost_is_the_true_cost_bit_for_bit() {
    let t = term(FootholdSpread::default());
    let u = SVector::<f64, 6>::zeros();
    for p in [0.9, 0.97, 1.0, 1.04] {
        let x = at(p);
        assert_eq!(
            t.stage_cost(3, &x, &u).to_bits(),
            (10.0 * bump().cost(p)).to_bits()
        );
        let e = t.stage_expansion(3, &x, &u);
        let l = bump().local(p);
        assert_eq!(e.l_x[3].to_bits(), (10.0 * l.slope).to_bits());
        assert_eq!(Cost::<4, 6>::final_cost(&t, &x), 10.0 * bump().cost(p));
    }
}

/// A Gaussian patch of width w under a Gaussian spread σ is the patch of the same mass on
/// the width √(w² + σ²) (the convolution of two normals).
#[test]
fn the_planner_accepts_on_the_expected_cost_under_each_stages_spread_and_reports_the_true_one() {
    let spread = FootholdSpread {
        first: 0.01,
        growth: 0.02,
        max: 0.05,
    };
    let t = term(spread);
    let u = SVector::<f64, 6>::zeros();
    let x = at(1.03);
    let expected = |sigma: f64| {
        let w = 0.08f64.hypot(sigma);
        10.0 * 3.0 * 0.08 / w * (-0.5 * (0.03 / w).powi(2)).exp()
    };
    for (n, sigma) in [(1, 0.01), (2, 0.03), (3, 0.05), (9, 0.05)] {
        let v = t.stage_cost(n, &x, &u);
        assert!((v - expected(sigma)).abs() < 1e-12, "stage {n}: {v}");
        let e = t.stage_expansion(n, &x, &u);
        assert!(
            (e.l - v).abs() < 1e-12,
            "stage {n}: expansion value {} vs {v}",
            e.l
        );
        // Reported: the true cost, whatever the spread.
        let truth = 10.0 * bump().cost(1.03);
        assert_eq!(Cost::<4, 6>::stage_terrain_cost(&t, n, &x, &u), truth);
    }
    assert!((Cost::<4, 6>::final_cost(&t, &x) - expected(0.05)).abs() < 1e-12);
    // Stage 0's foothold is already placed.
    assert_eq!(t.stage_cost(0, &x, &u), 0.0);
}

#[test]
fn a_spread_setting_out_of_range_is_an_error_naming_it() {
    let bad = [
        (
            WalkingCostSettings {
                foothold_spread: -0.01,
                ..Default::default()
            },
            "foothold_spread",
        ),
        (
            WalkingCostSettings {
                foothold_spread: 0.02,
                foothold_spread_max: 0.01,
                ..Default::default()
            },
            "foothold_spread_max",
        ),
        (
            WalkingCostSettings {
                foothold_spread_growth: 0.01,
                ..Default::default()
            },
            "foothold_spread_max",
        ),
        (
            WalkingCostSettings {
                foothold_spread: 0.1,
                foothold_spread_max: 2.0,
                ..Default::default()
            },
            "foothold_spread_max",
        ),
    ];
    for (s, field) in bad {
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

fn scenario(name: &str, spread: (f64, f64, f64), global: bool) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let mut sc = Scenario::load(&path).unwrap();
    let c = &mut sc.setup.settings.cost;
    (
        c.foothold_spread,
        c.foothold_spread_growth,
        c.foothold_spread_max,
    ) = spread;
    sc.setup.settings.global.enabled = global;
    sc
}

fn unified(sc: &Scenario) -> Walk {
    walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).unwrap()
}

fn total_cost(w: &Walk) -> f64 {
    assert!(
        matches!(w.outcome, WalkOutcome::Completed { .. }),
        "{}",
        w.outcome.describe()
    );
    w.steps.iter().map(|s| s.foothold_cost).sum()
}

/// On a plateau (cost 1 on 4.2–4.35 m, flat on top) the true cost has no slope under the
/// planned foothold; the expected cost under a spread falls toward the plateau's nearer edge.
/// With the global layer off, the gradient alone then steps off it.
#[test]
fn a_spread_lets_the_gradient_alone_step_off_a_plateau() {
    let off = total_cost(&unified(&scenario("plateau.toml", (0.0, 0.0, 0.0), false)));
    let on = total_cost(&unified(&scenario(
        "plateau.toml",
        (0.01, 0.0, 0.01),
        false,
    )));
    assert!(
        off > 0.9,
        "without a spread the plan stays on the plateau: {off}"
    );
    assert!(on < 0.01, "with a 1 cm spread: {on}");
}

/// Continuation over the horizon: far footholds planned on the map blurred to 8 cm see the
/// 0.55 m band from afar, and its crossing is planned before the band is one step away —
/// without the global layer, which alone crosses it when the spread is off.
#[test]
fn a_spread_growing_over_the_horizon_crosses_a_band_the_true_slope_cannot_see() {
    let off = total_cost(&unified(&scenario("band_55.toml", (0.0, 0.0, 0.0), false)));
    let on = total_cost(&unified(&scenario(
        "band_55.toml",
        (0.01, 0.01, 0.08),
        false,
    )));
    assert!(
        off >= 10.0,
        "without a spread a foothold lands in the band: {off}"
    );
    assert!(on < 0.1, "continuation: {on}");
}
