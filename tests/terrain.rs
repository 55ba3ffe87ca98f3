//! Terrain cost maps and local foothold models (issue 3).

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::process::Command;
use stepwise::terrain::{
    HeightProfile, HeightProfileCost, LocalModelKind, LocalModelSettings, LocalQuadratic,
    MapUpdate, PerceptionWindow, SparseFallback, TerrainError, TerrainMap, TerrainSpec,
    TerrainTimeline,
};

// ---------------------------------------------------------------------------
// A counting allocator (per thread, so parallel tests do not disturb each
// other): number of allocations, current and peak live bytes.

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn on_alloc(size: usize) {
    let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    let _ = LIVE.try_with(|l| {
        let v = l.get() + size;
        l.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

fn on_free(size: usize) {
    let _ = LIVE.try_with(|l| l.set(l.get().saturating_sub(size)));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        on_alloc(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        on_free(layout.size());
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        on_free(layout.size());
        on_alloc(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|a| a.get())
}

/// Peak live heap bytes of this thread while running `f`, above the level at
/// the start.
fn peak_heap_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.with(|l| l.get());
    PEAK.with(|p| p.set(base));
    let out = f();
    (out, PEAK.with(|p| p.get()) - base)
}

// ---------------------------------------------------------------------------
// Helpers.

fn quadratic_map(n: usize, lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> TerrainMap {
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let s = lo + (hi - lo) * i as f64 / (n - 1) as f64;
            (s, f(s))
        })
        .collect();
    TerrainMap::from_points(pts).unwrap()
}

fn bump_map() -> TerrainMap {
    // A Gaussian bump of height 1 at s = 2 on a base of 0.1.
    quadratic_map(801, 0.0, 4.0, |s| {
        0.1 + (-0.5 * ((s - 2.0) / 0.15_f64).powi(2)).exp()
    })
}

fn settings(kind: LocalModelKind) -> LocalModelSettings {
    LocalModelSettings::with_kind(kind)
}

fn tmpdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/terrain")
}

fn stepwise(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

// ---------------------------------------------------------------------------
// Local models.

#[test]
fn fit_recovers_an_exact_quadratic() {
    let f = |s: f64| 0.5 + 0.3 * (s - 1.0) + 1.7 * (s - 1.0) * (s - 1.0);
    let map = quadratic_map(301, 0.0, 3.0, f);
    let p0 = 1.234;
    let q = map
        .local_model(p0, &settings(LocalModelKind::ClampedLeastSquares))
        .unwrap();
    assert!((q.value - f(p0)).abs() < 1e-10, "{q:?}");
    assert!((q.slope - (0.3 + 3.4 * (p0 - 1.0))).abs() < 1e-9, "{q:?}");
    assert!((q.curvature - 3.4).abs() < 1e-8, "{q:?}");
    assert_eq!(q.p0, p0);
}

#[test]
fn fit_recovers_an_exact_quadratic_from_a_dense_subsampled_window() {
    let f = |s: f64| 2.0 + 0.1 * s + 4.0 * (s - 7.0) * (s - 7.0);
    let map = quadratic_map(200_001, 0.0, 15.0, f);
    let (q, info) = map
        .local_model_with_info(7.1, &settings(LocalModelKind::ClampedLeastSquares))
        .unwrap();
    assert!(info.points_in_window > 2000);
    assert!(
        info.points_used <= 512 && info.points_used >= 256,
        "{info:?}"
    );
    assert!(!info.fallback);
    assert!((q.value - f(7.1)).abs() < 1e-8);
    assert!((q.slope - (0.1 + 8.0 * 0.1)).abs() < 1e-7);
    assert!((q.curvature - 8.0).abs() < 1e-6);
}

#[test]
fn eq14_model_is_the_papers_polynomial() {
    let map = bump_map();
    for psi in [1.0, 2.5] {
        let s = settings(LocalModelKind::PaperEq14 { psi });
        let x_star = 1.85;
        let fit = map
            .local_model(x_star, &settings(LocalModelKind::ClampedLeastSquares))
            .unwrap();
        let q = map.local_model(x_star, &s).unwrap();
        let h = fit.value;
        let big_h = fit.slope.signum() * psi * h;
        assert_eq!(q.value, h);
        assert!((q.slope - 2.0 * big_h).abs() < 1e-12);
        assert_eq!(q.curvature, 2.0);
        // p(x) = x² + 2(H − x*)x + (x* − 2H)x* + h(x*)   (eq. 14)
        for x in [1.7, 1.85, 2.0, 2.3] {
            let p = x * x + 2.0 * (big_h - x_star) * x + (x_star - 2.0 * big_h) * x_star + h;
            assert!((q.eval(x) - p).abs() < 1e-12, "x = {x}");
        }
    }
}

#[test]
fn eq14_slope_points_away_from_higher_cost() {
    let map = bump_map();
    let ramp = quadratic_map(301, 0.0, 3.0, |s| 0.2 + 0.5 * s);
    for psi in [1.0, 3.0] {
        let s = settings(LocalModelKind::PaperEq14 { psi });
        for (m, p0) in [
            (&map, 1.8),
            (&map, 2.2),
            (&map, 1.6),
            (&map, 2.45),
            (&ramp, 1.5),
        ] {
            let q = m.local_model(p0, &s).unwrap();
            let (_, dc, _) = m.derivatives(p0);
            assert_eq!(q.slope.signum(), dc.signum(), "p0 = {p0}");
            // A small step down the model's slope lowers the true cost.
            let step = 1e-3 * q.slope.signum();
            assert!(m.cost(p0 - step) < m.cost(p0), "p0 = {p0}");
            assert!(m.cost(p0 + step) > m.cost(p0), "p0 = {p0}");
        }
    }
}

#[test]
fn psi_scales_the_eq14_slope() {
    let map = bump_map();
    let q1 = map
        .local_model(1.8, &settings(LocalModelKind::PaperEq14 { psi: 1.0 }))
        .unwrap();
    let q3 = map
        .local_model(1.8, &settings(LocalModelKind::PaperEq14 { psi: 3.0 }))
        .unwrap();
    assert!((q3.slope - 3.0 * q1.slope).abs() < 1e-12);
    assert_eq!(q1.curvature, q3.curvature);
}

#[test]
fn every_model_keeps_a_positive_curvature_on_a_concave_top() {
    let map = bump_map();
    let (_, _, ddc) = map.derivatives(2.0);
    assert!(ddc < -10.0, "the bump top is concave: {ddc}");
    for kind in [
        LocalModelKind::PaperEq14 { psi: 1.0 },
        LocalModelKind::ClampedLeastSquares,
        LocalModelKind::ClampedExpansion,
    ] {
        let q = map.local_model(2.0, &settings(kind)).unwrap();
        assert!(q.curvature >= 2.0, "{kind:?}: {q:?}");
    }
}

#[test]
fn clamped_expansion_is_the_interpolants_taylor_expansion() {
    let map = bump_map();
    let p0 = 1.7; // convex flank: c'' > min_curvature
    let (c, dc, ddc) = map.derivatives(p0);
    assert!(ddc > 2.0);
    let q = map
        .local_model(p0, &settings(LocalModelKind::ClampedExpansion))
        .unwrap();
    assert_eq!(
        q,
        LocalQuadratic {
            p0,
            value: c,
            slope: dc,
            curvature: ddc
        }
    );
    assert!((q.gradient(p0 + 0.01) - (dc + ddc * 0.01)).abs() < 1e-12);
}

#[test]
fn sparse_window_is_an_error_when_asked_and_the_interpolant_otherwise() {
    // Points 0.5 m apart: the ±0.076 m window holds one point or none.
    let map = TerrainMap::from_points((0..10).map(|i| (0.5 * i as f64, (i % 3) as f64))).unwrap();
    let mut s = settings(LocalModelKind::ClampedLeastSquares);
    s.sparse = SparseFallback::Error;
    match map.local_model(1.02, &s) {
        Err(TerrainError::TooFewPoints { found, needed, .. }) => {
            assert_eq!((found, needed), (1, 3));
        }
        other => panic!("expected TooFewPoints, got {other:?}"),
    }
    s.sparse = SparseFallback::Interpolant;
    let (q, info) = map.local_model_with_info(1.02, &s).unwrap();
    assert!(info.fallback);
    let (c, dc, ddc) = map.derivatives(1.02);
    assert_eq!((q.value, q.slope, q.curvature), (c, dc, ddc.max(2.0)));
}

#[test]
fn invalid_settings_are_rejected_naming_the_field() {
    let map = bump_map();
    let cases: Vec<(LocalModelSettings, &str)> = vec![
        (settings(LocalModelKind::PaperEq14 { psi: 0.0 }), "psi"),
        (
            LocalModelSettings {
                fit_fraction: -0.1,
                ..Default::default()
            },
            "fit_fraction",
        ),
        (
            LocalModelSettings {
                nominal_step: f64::NAN,
                ..Default::default()
            },
            "nominal_step",
        ),
        (
            LocalModelSettings {
                min_points: 2,
                ..Default::default()
            },
            "min_points",
        ),
    ];
    for (s, name) in cases {
        match map.local_model(1.0, &s) {
            Err(TerrainError::InvalidParameter { field, .. }) => assert_eq!(field, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    assert!(matches!(
        map.local_model(f64::NAN, &LocalModelSettings::default()),
        Err(TerrainError::InvalidParameter { .. })
    ));
}

// ---------------------------------------------------------------------------
// The interpolant.

#[test]
fn interpolant_derivatives_agree_with_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    // Irregular spacing, smooth-ish values.
    let mut s = 0.0;
    let mut pts = Vec::new();
    for _ in 0..200 {
        s += 0.01 + 0.04 * u();
        pts.push((s, 1.0 + (3.0 * s).sin() + 0.05 * u()));
    }
    let map = TerrainMap::from_points(pts).unwrap();
    let (lo, hi) = map.range();
    let h = 1e-6;
    for k in 1..200 {
        let x = lo + (hi - lo) * k as f64 / 200.0 + 1.3e-4;
        let (_, dc, ddc) = map.derivatives(x);
        let fd1 = (map.cost(x + h) - map.cost(x - h)) / (2.0 * h);
        let fd2 = (map.derivatives(x + h).1 - map.derivatives(x - h).1) / (2.0 * h);
        assert!(
            (dc - fd1).abs() < 1e-5 * (1.0 + dc.abs()),
            "c' at {x}: {dc} vs {fd1}"
        );
        assert!(
            (ddc - fd2).abs() < 1e-4 * (1.0 + ddc.abs()),
            "c'' at {x}: {ddc} vs {fd2}"
        );
    }
}

#[test]
fn interpolant_passes_through_every_point_and_is_c1_at_knots() {
    let pts = [
        (0.0, 1.0),
        (0.3, 0.2),
        (0.35, 0.9),
        (1.0, 0.0),
        (1.7, 2.0),
        (2.0, 0.5),
    ];
    let map = TerrainMap::from_points(pts).unwrap();
    for &(s, c) in &pts {
        assert!((map.cost(s) - c).abs() < 1e-12);
    }
    for &(s, _) in &pts[1..pts.len() - 1] {
        // PCHIP is C¹: c'' jumps at the knots.
        let (_, d1l, _) = map.derivatives(s - 1e-11);
        let (_, d1r, _) = map.derivatives(s + 1e-11);
        assert!((d1l - d1r).abs() < 1e-6, "at {s}");
    }
}

#[test]
fn interpolant_reproduces_a_straight_line() {
    let map = TerrainMap::from_points((0..50).map(|i| {
        let s = (i as f64).powf(1.3) * 0.02;
        (s, 0.4 + 0.7 * s)
    }))
    .unwrap();
    for x in [0.01, 0.3, 1.1, 2.0] {
        let (c, dc, ddc) = map.derivatives(x);
        assert!((c - (0.4 + 0.7 * x)).abs() < 1e-12);
        assert!((dc - 0.7).abs() < 1e-12 && ddc.abs() < 1e-10);
    }
}

#[test]
fn beyond_the_data_the_cost_is_constant_and_queries_never_panic() {
    let map = TerrainMap::from_points([(1.0, 0.3), (2.0, 0.8), (3.0, 0.4)]).unwrap();
    assert_eq!(map.derivatives(-5.0), (0.3, 0.0, 0.0));
    assert_eq!(map.derivatives(1e9), (0.4, 0.0, 0.0));
    assert_eq!(map.derivatives(f64::INFINITY), (0.4, 0.0, 0.0));
    assert!(map.cost(f64::NAN).is_nan());
    let one = TerrainMap::from_points([(1.0, 0.3)]).unwrap();
    assert_eq!(one.derivatives(1.0), (0.3, 0.0, 0.0));
    // A fitted local model far off the map falls back to the constant extension.
    let (q, info) = map
        .local_model_with_info(
            50.0,
            &LocalModelSettings::with_kind(LocalModelKind::ClampedLeastSquares),
        )
        .unwrap();
    assert!(info.fallback && q.value == 0.4 && q.slope == 0.0);
}

#[test]
fn rows_in_any_order_give_the_same_map() {
    let sorted = "s,cost\n0,1\n0.5,2\n1,0.5\n1.5,0.25\n";
    let shuffled = "cost,s\n0.25,1.5\n1,0\n0.5,1\n2,0.5\n";
    let a = TerrainMap::from_csv_reader(sorted.as_bytes(), "a.csv").unwrap();
    let b = TerrainMap::from_csv_reader(shuffled.as_bytes(), "b.csv").unwrap();
    assert_eq!(a.s(), b.s());
    assert_eq!(a.costs(), b.costs());
    assert_eq!(a.derivatives(0.7), b.derivatives(0.7));
}

#[test]
fn queries_do_not_allocate() {
    let map = bump_map();
    let kinds = [
        settings(LocalModelKind::PaperEq14 { psi: 1.0 }),
        settings(LocalModelKind::ClampedLeastSquares),
        settings(LocalModelKind::ClampedExpansion),
    ];
    let window = PerceptionWindow::default();
    let before = allocations();
    let mut acc = 0.0;
    for k in 0..1000 {
        let p = -1.0 + 6.0 * k as f64 / 1000.0;
        acc += map.cost(p) + map.derivatives(p).2;
        for s in &kinds {
            acc += map.local_model(p, s).unwrap().eval(p + 0.01);
        }
        acc += window.visible(&map, p).s.len() as f64;
    }
    assert_eq!(allocations(), before, "queries allocated");
    assert!(acc.is_finite());
}

#[test]
fn terrain_map_is_send_sync_and_cheap_to_clone() {
    fn assert_send_sync<T: Send + Sync + Clone>() {}
    assert_send_sync::<TerrainMap>();
    assert_send_sync::<TerrainTimeline>();
    let map = bump_map();
    let before = allocations();
    let copy = map.clone();
    assert_eq!(allocations(), before);
    assert_eq!(copy.s().as_ptr(), map.s().as_ptr());
}

// ---------------------------------------------------------------------------
// Perception window and timed updates.

#[test]
fn window_holds_exactly_the_points_it_should() {
    let map = quadratic_map(1501, 0.0, 15.0, |s| 0.1 + 0.01 * s);
    let window = PerceptionWindow {
        look_ahead: 2.0,
        look_behind: 0.3,
    };
    for foothold in [0.0, 3.0, 3.005, 14.0, 20.0, -5.0] {
        let (lo, hi) = window.bounds(foothold);
        let expected: Vec<f64> = map
            .s()
            .iter()
            .copied()
            .filter(|&s| s >= lo && s <= hi)
            .collect();
        let seen = window.visible(&map, foothold);
        assert_eq!(seen.s, expected.as_slice(), "foothold {foothold}");
        assert_eq!(seen.s.len(), seen.cost.len());
        match window.view(&map, foothold) {
            Ok(view) => assert_eq!(view.s(), expected.as_slice()),
            Err(TerrainError::Empty { .. }) => assert!(expected.is_empty()),
            Err(e) => panic!("{e}"),
        }
    }
    // Both ends are included: footholds on grid points.
    let seen = window.visible(&map, 3.0);
    assert_eq!(seen.s.first(), Some(&map.s()[270]));
    assert_eq!(seen.s.last(), Some(&map.s()[500]));
}

#[test]
fn the_view_knows_nothing_beyond_the_window() {
    // An obstacle at 6 m is outside a 2 m window from 3 m.
    let map = quadratic_map(1501, 0.0, 15.0, |s| {
        0.1 + 5.0 * (-0.5 * ((s - 6.0) / 0.1_f64).powi(2)).exp()
    });
    let view = PerceptionWindow::new(2.0).unwrap().view(&map, 3.0).unwrap();
    assert_eq!(view.range(), (3.0, 5.0));
    assert!((view.cost(6.0) - map.cost(5.0)).abs() < 1e-12);
    assert!(map.cost(6.0) > 5.0);
}

#[test]
fn map_updates_appear_at_their_step() {
    let spec = TerrainSpec::from_toml_str(
        r#"
        grid = { start = 0.0, end = 10.0, spacing = 0.01 }
        [[features]]
        kind = "flat"
        cost = 0.1
        [[updates]]
        step = 6
        feature = { kind = "gaussian", center = 7.0, width = 0.1, height = 1.0 }
        [[updates]]
        step = 4
        feature = { kind = "no_go", start = 3.0, end = 3.2, edge = 0.01, height = 5.0 }
        "#,
        "spec",
    )
    .unwrap();
    let timeline = spec.timeline(Path::new(".")).unwrap();
    assert_eq!(timeline.update_steps().collect::<Vec<_>>(), vec![4, 6]);
    for step in 0..4 {
        assert!((timeline.at_step(step).cost(3.1) - 0.1).abs() < 1e-12);
    }
    assert!(timeline.at_step(4).cost(3.1) > 4.9);
    assert!((timeline.at_step(5).cost(7.0) - 0.1).abs() < 1e-9);
    assert!(timeline.at_step(6).cost(7.0) > 1.0);
    assert!(timeline.at_step(100).cost(3.1) > 4.9);
    assert!((timeline.base().cost(3.1) - 0.1).abs() < 1e-12);
}

#[test]
fn a_map_update_is_a_toml_table() {
    let u: MapUpdate = toml::from_str(
        "step = 3\nfeature = { kind = \"gaussian\", center = 1.0, width = 0.1, height = 2.0 }",
    )
    .unwrap();
    assert_eq!(u.step, 3);
    let bad = toml::from_str::<MapUpdate>(
        "step = 3\nwhen = 2\nfeature = { kind = \"flat\", cost = 1.0 }",
    );
    assert!(bad.unwrap_err().to_string().contains("when"));
}

// ---------------------------------------------------------------------------
// Generators.

fn generated_csv(text: &str) -> Vec<u8> {
    let spec = TerrainSpec::from_toml_str(text, "spec").unwrap();
    let map = spec.build(Path::new(".")).unwrap();
    let mut out = Vec::new();
    map.write_csv(&mut out).unwrap();
    out
}

const ROUGH: &str = r#"
grid = { start = 0.0, end = 5.0, spacing = 0.005 }
[[features]]
kind = "rough"
seed = SEED
amplitude = 0.5
correlation = 0.07
[[features]]
kind = "height_profile"
points = [[0.0, 0.0], [5.0, 0.2]]
noise = { seed = SEED, amplitude = 0.01 }
"#;

#[test]
fn generators_give_identical_output_for_the_same_seed() {
    let a = generated_csv(&ROUGH.replace("SEED", "42"));
    let b = generated_csv(&ROUGH.replace("SEED", "42"));
    let c = generated_csv(&ROUGH.replace("SEED", "43"));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(a.starts_with(b"s,cost\n"));
}

#[test]
fn rough_field_stays_within_zero_and_its_amplitude() {
    let spec = TerrainSpec::from_toml_str(
        "[[features]]\nkind = \"rough\"\nseed = 1\namplitude = 0.5\n",
        "spec",
    )
    .unwrap();
    let map = spec.build(Path::new(".")).unwrap();
    assert_eq!(map.range(), (0.0, 15.0)); // the default grid
    assert!(map.costs().iter().all(|&c| (0.0..=0.5).contains(&c)));
    assert!(map.costs().iter().any(|&c| c > 0.25));
}

#[test]
fn height_profile_cost_is_higher_on_steeper_ground() {
    // Slope 0.05 on [0, 5], 0.15 on [5, 10], 0.4 on [10, 15].
    let profile =
        HeightProfile::from_points(&[(0.0, 0.0), (5.0, 0.25), (10.0, 1.0), (15.0, 3.0)]).unwrap();
    let generator = HeightProfileCost::default();
    let (g1, r1) = generator.slope_and_roughness(&profile, 2.5);
    assert!((g1 - 0.05).abs() < 1e-12 && r1 < 1e-12);
    let c = |s| generator.cost(&profile, s);
    assert!(c(2.5) < c(7.5) && c(7.5) < c(12.5));
    assert!((c(7.5) - (0.15f64 / 0.2).powi(2)).abs() < 1e-9);
}

#[test]
fn height_profile_cost_is_higher_on_rougher_ground() {
    let zigzag = |amp: f64| {
        let pts: Vec<(f64, f64)> = (0..=400)
            .map(|i| (i as f64 * 0.0125, if i % 2 == 0 { amp } else { -amp }))
            .collect();
        HeightProfile::from_points(&pts).unwrap()
    };
    let generator = HeightProfileCost::default();
    let (smooth, rough, rougher) = (zigzag(0.0), zigzag(0.005), zigzag(0.02));
    let mean = |p: &HeightProfile| {
        (100..300)
            .map(|i| generator.cost(p, i as f64 * 0.01))
            .sum::<f64>()
    };
    assert_eq!(mean(&smooth), 0.0);
    assert!(mean(&rough) > 0.0);
    assert!(mean(&rougher) > 10.0 * mean(&rough));
    // Also with seeded noise: more amplitude, more roughness.
    let flat = HeightProfile::from_points(&[(0.0, 0.0), (5.0, 0.0)]).unwrap();
    let noisy = |a: f64| {
        flat.clone()
            .with_noise(
                &stepwise::terrain::HeightNoise {
                    seed: 9,
                    amplitude: a,
                    correlation: 0.03,
                },
                "",
            )
            .unwrap()
    };
    assert!(mean(&noisy(0.03)) > mean(&noisy(0.01)));
}

#[test]
fn gaussian_and_no_go_features_have_their_documented_shape() {
    let map = TerrainSpec::from_toml_str(
        r#"
        grid = { start = 0.0, end = 4.0, spacing = 0.01 }
        [[features]]
        kind = "gaussian"
        center = 1.0
        width = 0.1
        height = 2.0
        [[features]]
        kind = "no_go"
        start = 2.5
        end = 3.0
        "#,
        "spec",
    )
    .unwrap()
    .build(Path::new("."))
    .unwrap();
    assert!((map.cost(1.0) - 2.0).abs() < 1e-9);
    assert!((map.cost(1.1) - 2.0 * (-0.5f64).exp()).abs() < 1e-6);
    assert!((map.cost(2.75) - 10.0).abs() < 1e-6); // default height 10
    assert!((map.cost(2.5) - 5.0).abs() < 1e-3); // half height at the edge
    assert!(map.cost(2.0) < 1e-6);
}

#[test]
fn the_example_spec_builds() {
    let spec = TerrainSpec::load(examples().join("rocky.toml")).unwrap();
    let timeline = spec.timeline(&examples()).unwrap();
    assert_eq!(timeline.base().len(), 1501);
    assert!(timeline.at_step(4).cost(2.97) > timeline.base().cost(2.97) + 1.0);
    let small = TerrainMap::from_csv_path(examples().join("small.csv")).unwrap();
    assert_eq!(small.len(), 21);
}

#[test]
fn a_spec_can_reference_a_csv_by_relative_path() {
    let dir = tmpdir();
    write(
        dir.path(),
        "base.csv",
        "s,cost\n0,0.1\n1,0.1\n2,0.1\n3,0.1\n",
    );
    write(dir.path(), "heights.csv", "s,height\n0,0\n3,0.6\n");
    let spec = write(
        dir.path(),
        "spec.toml",
        "csv = \"base.csv\"\n[[features]]\nkind = \"height_profile\"\ncsv = \"heights.csv\"\n",
    );
    let map = TerrainSpec::load(&spec).unwrap().build(dir.path()).unwrap();
    assert_eq!(map.s(), &[0.0, 1.0, 2.0, 3.0]);
    // Base 0.1 plus (0.2 / 0.2)² = 1 from the slope away from the profile's ends.
    assert!((map.costs()[1] - 1.1).abs() < 1e-9, "{:?}", map.costs());
}

// ---------------------------------------------------------------------------
// Bad input: a clear error naming the line or field.

fn csv_err(text: &str) -> String {
    TerrainMap::from_csv_reader(text.as_bytes(), "map.csv")
        .unwrap_err()
        .to_string()
}

#[test]
fn nan_cost_is_rejected_naming_the_line() {
    let e = csv_err("s,cost\n0,1\n0.5,NaN\n");
    assert!(
        e.contains("map.csv line 3") && e.contains("cost = NaN"),
        "{e}"
    );
}

#[test]
fn negative_cost_is_rejected_naming_the_line() {
    let e = csv_err("s,cost\n# a comment\n0,1\n0.5,-0.2\n");
    assert!(e.contains("line 4") && e.contains("-0.2"), "{e}");
}

#[test]
fn a_non_numeric_cell_is_rejected_naming_the_line_and_column() {
    let e = csv_err("s,cost\n0,1\n0.5,high\n");
    assert!(
        e.contains("line 3") && e.contains("cost") && e.contains("high"),
        "{e}"
    );
    let e = csv_err("x,cost\n0,1\n");
    assert!(e.contains("line 1") && e.contains("`s`"), "{e}");
}

#[test]
fn conflicting_duplicate_s_is_rejected_naming_both_lines() {
    let e = csv_err("s,cost\n0,1\n0.5,2\n1,0\n0.5,3\n");
    assert!(
        e.contains("line 5") && e.contains("line 3") && e.contains("0.5"),
        "{e}"
    );
    // An exact repeat is merged.
    let map = TerrainMap::from_csv_reader("s,cost\n0,1\n0.5,2\n0.5,2\n".as_bytes(), "m").unwrap();
    assert_eq!(map.len(), 2);
}

#[test]
fn an_empty_map_is_rejected() {
    assert!(matches!(
        TerrainMap::from_csv_reader("s,cost\n".as_bytes(), "map.csv"),
        Err(TerrainError::Empty { .. })
    ));
    assert!(matches!(
        TerrainMap::from_points(Vec::new()),
        Err(TerrainError::Empty { .. })
    ));
}

#[test]
fn unknown_toml_keys_are_rejected_naming_the_key_and_line() {
    for (text, key, line) in [
        (
            "grid = { start = 0.0, end = 1.0 }\nfeatres = []\n",
            "featres",
            2,
        ),
        ("[grid]\nstart = 0.0\nstep = 0.1\n", "step", 3),
        (
            "[[features]]\nkind = \"gaussian\"\ncenter = 1.0\nwidth = 0.1\nheight = 1.0\nsigma = 2.0\n",
            "sigma",
            1,
        ),
        ("[[features]]\nkind = \"crater\"\n", "crater", 2),
        (
            "[[updates]]\nstep = 1\nfeature = { kind = \"flat\", cost = 1.0, colour = 2 }\n",
            "colour",
            3,
        ),
    ] {
        let e = TerrainSpec::from_toml_str(text, "spec.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{key}: {e}");
        assert!(e.contains(&format!("spec.toml line {line}")), "{key}: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
}

#[test]
fn bad_generator_values_are_rejected_naming_the_field() {
    for (text, field) in [
        (
            "[[features]]\nkind = \"gaussian\"\ncenter = 1.0\nwidth = 0.0\nheight = 1.0\n",
            "features[0].width",
        ),
        (
            "[[features]]\nkind = \"flat\"\ncost = 0.1\n[[features]]\nkind = \"no_go\"\nstart = 2.0\nend = 1.0\n",
            "features[1].end",
        ),
        ("[grid]\nspacing = -1.0\n", "grid.spacing"),
        (
            "[[features]]\nkind = \"height_profile\"\npoints = [[0.0, 0.0], [1.0, 1.0]]\nsamples = 2\n",
            "features[0].samples",
        ),
    ] {
        let e = TerrainSpec::from_toml_str(text, "spec")
            .unwrap()
            .build(Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    let e = TerrainSpec::from_toml_str("[[features]]\nkind = \"flat\"\ncost = -1.0\n", "spec")
        .unwrap()
        .build(Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("s = 0 m") && e.contains("-1"), "{e}");
}

#[test]
fn a_missing_file_is_an_error_naming_the_path() {
    let dir = tmpdir();
    let e = TerrainMap::from_csv_path(dir.path().join("nope.csv")).unwrap_err();
    assert!(
        matches!(&e, TerrainError::Io { path, .. } if path.ends_with("nope.csv")),
        "{e}"
    );
    let e = TerrainSpec::load(dir.path().join("nope.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.toml"), "{e}");
    let spec = TerrainSpec::from_toml_str("csv = \"gone.csv\"\n", "spec").unwrap();
    let e = spec.build(dir.path()).unwrap_err().to_string();
    assert!(e.contains("gone.csv"), "{e}");
}

// ---------------------------------------------------------------------------
// Large maps.

#[test]
fn a_large_map_loads_in_bounded_memory() {
    // 300 000 rows, shuffled, streamed from a file: the peak heap while
    // loading is a fixed number of bytes per row (records + sort + spline),
    // not the size of the file.
    let n = 300_000usize;
    let dir = tmpdir();
    let path = dir.path().join("big.csv");
    {
        use std::io::Write;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut idx: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            idx.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
        let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        writeln!(f, "s,cost").unwrap();
        for i in idx {
            let s = i as f64 * 15.0 / n as f64;
            writeln!(f, "{s},{}", 1.0 + (7.0 * s).sin()).unwrap();
        }
    }
    let file_bytes = std::fs::metadata(&path).unwrap().len() as usize;
    let (map, peak) = peak_heap_of(|| TerrainMap::from_csv_path(&path).unwrap());
    assert_eq!(map.len(), n);
    assert_eq!(map.heap_bytes(), 24 * n);
    let per_row = peak as f64 / n as f64;
    eprintln!("peak heap while loading: {peak} B = {per_row:.1} B/row");
    assert!(per_row < 100.0, "peak {peak} B = {per_row:.1} B/row");
    assert!(
        peak < 3 * file_bytes,
        "peak {peak} B vs file {file_bytes} B"
    );
}

// ---------------------------------------------------------------------------
// CLI.

#[test]
fn cli_generate_writes_the_same_bytes_for_the_same_spec() {
    let dir = tmpdir();
    let spec = examples().join("rocky.toml");
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    for out in [&a, &b] {
        let (ok, err) = stepwise(&[
            "terrain",
            "generate",
            "--spec",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let map = TerrainMap::from_csv_path(&a).unwrap();
    assert_eq!(map.len(), 1501);
}

#[test]
fn cli_show_draws_png_and_svg() {
    let dir = tmpdir();
    let map = examples().join("rocky.toml");
    for name in ["fig.png", "fig.svg"] {
        let out = dir.path().join(name);
        let (ok, err) = stepwise(&[
            "terrain",
            "show",
            "--map",
            map.to_str().unwrap(),
            "--footholds",
            "1.52,1.9,2.28",
            "--window",
            "4",
            "--from",
            "0",
            "--to",
            "6",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
        let bytes = std::fs::read(&out).unwrap();
        if name.ends_with("png") {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        } else {
            let text = String::from_utf8(bytes).unwrap();
            assert!(text.contains("<svg") && text.contains("interpolant"));
        }
    }
}

#[test]
fn cli_errors_are_one_line_and_write_nothing() {
    let dir = tmpdir();
    let d = dir.path();
    let nan = write(d, "nan.csv", "s,cost\n0,1\n1,NaN\n");
    let dup = write(d, "dup.csv", "s,cost\n0,1\n0,2\n");
    let empty = write(d, "empty.csv", "s,cost\n");
    let unknown = write(d, "unknown.toml", "[grid]\nstart = 0.0\nstride = 1\n");
    let sparse = write(d, "sparse.csv", "s,cost\n0,1\n1,2\n");
    let out_png = d.join("out.png");
    let out_csv = d.join("out.csv");
    let p = |x: &Path| x.to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "show".into(),
                "--map".into(),
                p(&nan),
                "--out".into(),
                p(&out_png),
            ],
            "line 3",
        ),
        (
            vec![
                "show".into(),
                "--map".into(),
                p(&dup),
                "--out".into(),
                p(&out_png),
            ],
            "line 3",
        ),
        (
            vec![
                "show".into(),
                "--map".into(),
                p(&empty),
                "--out".into(),
                p(&out_png),
            ],
            "no points",
        ),
        (
            vec![
                "show".into(),
                "--map".into(),
                p(&d.join("missing.csv")),
                "--out".into(),
                p(&out_png),
            ],
            "missing.csv",
        ),
        (
            vec![
                "show".into(),
                "--map".into(),
                p(&sparse),
                "--out".into(),
                p(&d.join("out.gif")),
            ],
            "svg",
        ),
        (
            vec![
                "show".into(),
                "--map".into(),
                p(&sparse),
                "--psi".into(),
                "-1".into(),
                "--out".into(),
                p(&out_png),
            ],
            "--psi",
        ),
        (
            vec![
                "generate".into(),
                "--spec".into(),
                p(&unknown),
                "--out".into(),
                p(&out_csv),
            ],
            "stride",
        ),
        (
            vec![
                "generate".into(),
                "--spec".into(),
                p(&d.join("missing.toml")),
                "--out".into(),
                p(&out_csv),
            ],
            "missing.toml",
        ),
    ];
    for (args, needle) in cases {
        let mut full = vec!["terrain".to_string()];
        full.extend(args);
        let refs: Vec<&str> = full.iter().map(|s| s.as_str()).collect();
        let (ok, err) = stepwise(&refs);
        assert!(!ok, "{refs:?} should fail");
        assert_eq!(err.trim_end().lines().count(), 1, "{refs:?}: {err}");
        assert!(err.contains(needle), "{refs:?}: {err}");
    }
    // Nothing was written, not even a temporary file.
    let mut left: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            "dup.csv",
            "empty.csv",
            "nan.csv",
            "sparse.csv",
            "unknown.toml"
        ]
    );
}

#[test]
fn settings_and_window_read_from_toml_with_defaults() {
    let s: LocalModelSettings =
        toml::from_str("model = { kind = \"paper_eq14\", psi = 2.0 }\nfit_fraction = 0.25\n")
            .unwrap();
    assert_eq!(s.model, LocalModelKind::PaperEq14 { psi: 2.0 });
    assert_eq!(
        (s.fit_fraction, s.nominal_step, s.min_points),
        (0.25, 0.535, 3)
    );
    let s: LocalModelSettings =
        toml::from_str("model = { kind = \"clamped_expansion\" }\nsparse = \"error\"\n").unwrap();
    assert_eq!(s.model, LocalModelKind::ClampedExpansion);
    assert_eq!(s.sparse, SparseFallback::Error);
    assert!(toml::from_str::<LocalModelSettings>("fit_fractoin = 0.3\n").is_err());
    let w: PerceptionWindow = toml::from_str("look_ahead = 3.0\n").unwrap();
    assert_eq!((w.look_ahead, w.look_behind), (3.0, 0.0));
    assert!(toml::from_str::<PerceptionWindow>("lookahead = 3.0\n").is_err());
}
