//! The data behind the paper's figures and table, regenerated.

use stepwise::gait::Walker;
use stepwise::linearize::Linearizer;
use stepwise::mpc::Ground;
use stepwise::paper::{plan_experiment, table_i};
use stepwise::plot::{ImageFormat, render};
use stepwise::scenario::Scenario;

#[test]
fn table_i_analytic_and_dual_are_exact_and_finite_differences_are_not() {
    let walker = Walker::default_walker().unwrap();
    let table = table_i(&walker, 3).unwrap();
    let row = |m: Linearizer| table.rows.iter().find(|r| r.method == m).unwrap();
    for m in [Linearizer::Analytic, Linearizer::Dual] {
        assert!(
            row(m).error_a < 1e-9 && row(m).error_b < 1e-9,
            "{:?}",
            row(m)
        );
    }
    let (fwd, cen) = (
        row(Linearizer::ForwardDifference),
        row(Linearizer::CentralDifference),
    );
    assert!(
        cen.error_a < fwd.error_a,
        "central is more accurate than forward"
    );
    assert!(
        fwd.error_a > 1e-9,
        "forward differences carry their O(h) error"
    );
    assert_eq!(
        (fwd.steps_per_call, cen.steps_per_call),
        (Some(11), Some(21))
    );
    assert!(table.rows.iter().all(|r| r.median_s > 0.0));
    assert_eq!(row(Linearizer::Analytic).ratio_to_analytic, 1.0);
}

#[test]
fn fig7_optimised_footholds_leave_the_patch_and_fig8_recovers_the_gait() {
    let sc = Scenario::paper().unwrap();
    let ex = plan_experiment(&sc).unwrap();
    let last = ex.plan.states.len() - 1;
    // The patch lies on the passive 4th foothold (the costliest nominal one).
    let nominal = ex.footholds_of(0);
    let on_patch = nominal
        .iter()
        .max_by(|a, b| a.terrain_cost.total_cmp(&b.terrain_cost))
        .unwrap();
    assert!(
        on_patch.terrain_cost > 2.0,
        "the nominal foothold is on the patch"
    );
    let optimised = ex
        .footholds_of(last)
        .into_iter()
        .find(|f| f.step == on_patch.step)
        .unwrap();
    assert!(
        optimised.terrain_cost < 0.5 * on_patch.terrain_cost,
        "{optimised:?}"
    );
    assert!(
        (optimised.foothold - on_patch.foothold).abs() > 0.08,
        "moved by more than the patch width"
    );
    assert!(ex.optimised_terrain_cost < 0.5 * ex.nominal_terrain_cost);
    // Fig. 8a: the objective never increases across iterations.
    for w in ex.iterations.windows(2) {
        assert!(
            w[1].cost <= w[0].cost + 1e-12,
            "{} → {}",
            w[0].cost,
            w[1].cost
        );
    }
    // Fig. 8b: scaled deviation in [0, 1], the gait recovered at the horizon.
    assert!(
        ex.steps
            .iter()
            .all(|s| (0.0..=1.0).contains(&s.deviation_scaled))
    );
    assert!(
        ex.final_deviation < 1e-2,
        "deviation at step 10: {}",
        ex.final_deviation
    );
    // The reported foothold costs are the true terrain's.
    for f in &ex.footholds {
        assert_eq!(f.terrain_cost, sc.ground.cost(f.foothold));
    }
}

#[test]
fn figures_render_to_the_same_bytes_every_time() {
    let sc = Scenario::paper().unwrap();
    let ex = plan_experiment(&sc).unwrap();
    let fig = ex.fig8a();
    let a = render(&fig, ImageFormat::Png, (600, 400)).unwrap();
    let b = render(&fig, ImageFormat::Png, (600, 400)).unwrap();
    assert_eq!(a, b);
    assert_eq!(&a[..8], b"\x89PNG\r\n\x1a\n");
    let svg =
        String::from_utf8(render(&ex.fig7(&sc), ImageFormat::Svg, (800, 400)).unwrap()).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Fig. 7"));
}
