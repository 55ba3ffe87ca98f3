//! The terrain interpolant is shape-preserving (PCHIP): between two data
//! points the cost stays within their range, whatever the spacing; it
//! reproduces the data; its c′ and c″ are the derivatives of its c.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use stepwise::terrain::TerrainMap;

/// Strictly increasing knots with gaps spread over six decades, and costs.
fn cloud() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    prop::collection::vec((-6.0f64..0.0, 0.0f64..10.0, any::<bool>()), 2..40).prop_map(|v| {
        let mut s = Vec::with_capacity(v.len());
        let mut x = -1.0;
        let mut c = Vec::with_capacity(v.len());
        for (log_gap, cost, spike) in v {
            s.push(x);
            x += 10f64.powf(log_gap);
            // Some sharp steps: a spike to 3× the range.
            c.push(if spike { 3.0 * cost } else { cost });
        }
        (s, c)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    #[test]
    fn the_cost_stays_within_the_neighbouring_data(
        (s, c) in cloud(),
        ts in prop::collection::vec(0.0f64..1.0, 8),
    ) {
        let map = TerrainMap::from_columns(&s, &c).unwrap();
        for i in 0..s.len() - 1 {
            let (lo, hi) = (c[i].min(c[i + 1]), c[i].max(c[i + 1]));
            let tol = 1e-12 * (1.0 + hi);
            for &t in &ts {
                let x = s[i] + t * (s[i + 1] - s[i]);
                let v = map.cost(x);
                prop_assert!(v >= lo - tol && v <= hi + tol,
                    "c({x}) = {v} outside [{lo}, {hi}] on interval {i}");
            }
        }
    }

    #[test]
    fn the_cost_reproduces_the_data((s, c) in cloud()) {
        let map = TerrainMap::from_columns(&s, &c).unwrap();
        for (si, ci) in s.iter().zip(&c) {
            let v = map.cost(*si);
            prop_assert!((v - ci).abs() <= 1e-12 * (1.0 + ci.abs()), "c({si}) = {v}, data {ci}");
        }
    }

    #[test]
    fn slope_and_curvature_match_finite_differences(
        (s, c) in cloud(),
        t in 0.2f64..0.8,
    ) {
        let map = TerrainMap::from_columns(&s, &c).unwrap();
        for i in 0..s.len() - 1 {
            let h = s[i + 1] - s[i];
            let x = s[i] + t * h;
            // Central differences inside the interval (the cubic there):
            // truncation c'''e²/6 ~ 1e-6 · 12 max c / h for c' (none for
            // c'', c' is quadratic) and round-off of x ~ ulp(x)/e ~ 1e-6.
            let e = 1e-3 * h;
            let (_, d1, d2) = map.derivatives(x);
            let fd1 = (map.cost(x + e) - map.cost(x - e)) / (2.0 * e);
            let fd2 = (map.derivatives(x + e).1 - map.derivatives(x - e).1) / (2.0 * e);
            let scale = 1.0 + c.iter().fold(0.0f64, |a, v| a.max(*v)) / h;
            let close = |a: f64, b: f64, abs: f64| (a - b).abs() <= 1e-4 * (a.abs() + b.abs()) + abs;
            prop_assert!(close(d1, fd1, 1e-5 * scale), "c' {d1} vs {fd1} at {x}");
            prop_assert!(close(d2, fd2, 1e-5 * scale / h), "c'' {d2} vs {fd2} at {x}");
        }
    }
}

/// Samples of the cost on a fine grid over `[a, b]`.
fn sampled(map: &TerrainMap, a: f64, b: f64) -> impl Iterator<Item = f64> + '_ {
    (0..=20_000).map(move |k| map.cost(a + (b - a) * k as f64 / 20_000.0))
}

#[test]
fn seven_unevenly_spaced_points_with_one_spike_give_costs_within_the_data() {
    // The cloud: the natural cubic spline gave 33–54 and −3.7.
    let s = [0.0, 1.0, 1.05, 1.06, 1.07, 1.08, 6.0];
    let c = [0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0];
    let map = TerrainMap::from_columns(&s, &c).unwrap();
    let (lo, hi) = sampled(&map, -1.0, 7.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    assert!(lo >= 0.0 && hi <= 3.0, "costs in [{lo}, {hi}]");
    assert_eq!(map.cost(1.06), 3.0);
    // Away from the spike the flat ground costs exactly nothing.
    assert_eq!(map.cost(3.0), 0.0);
    assert_eq!(map.cost(0.5), 0.0);
}

#[test]
fn points_a_femtometre_apart_do_not_blow_up() {
    // The natural spline gave 2.2e14 here.
    let s = [0.0, 1.0, 1.0 + 1e-15, 2.0, 3.0];
    let c = [0.0, 0.0, 1.0, 1.0, 0.0];
    let map = TerrainMap::from_columns(&s, &c).unwrap();
    for v in sampled(&map, -1.0, 4.0) {
        assert!((0.0..=1.0).contains(&v), "{v}");
    }
}

#[test]
fn a_sharp_no_go_edge_does_not_dip_below_the_free_ground() {
    // A cost wall from 0 to 5 over one sample spacing, on a 1 cm grid.
    let s: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
    let c: Vec<f64> = s
        .iter()
        .map(|&x| if x >= 1.5 { 5.0 } else { 0.0 })
        .collect();
    let map = TerrainMap::from_columns(&s, &c).unwrap();
    let lo = sampled(&map, 0.0, 3.0).fold(f64::INFINITY, f64::min);
    assert!(lo >= 0.0, "dips to {lo}");
}

#[test]
fn straight_lines_are_reproduced_exactly_between_uneven_points() {
    let s = [0.0, 0.1, 0.7, 0.71, 2.0];
    let c: Vec<f64> = s.iter().map(|x| 1.0 + 2.0 * x).collect();
    let map = TerrainMap::from_columns(&s, &c).unwrap();
    for x in [0.05, 0.4, 0.705, 1.5] {
        let (v, d1, d2) = map.derivatives(x);
        assert!((v - (1.0 + 2.0 * x)).abs() < 1e-12, "{x}: {v}");
        assert!((d1 - 2.0).abs() < 1e-9 && d2.abs() < 1e-6, "{x}: {d1} {d2}");
    }
}
