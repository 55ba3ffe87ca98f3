//! Terrain map load time and query cost.
//!
//! `cargo bench --bench terrain` (or `-- load` / `-- query` for one group).
//! * `load/csv_1e6_{sorted,shuffled}`: read, validate, sort and build the
//!   spline of a 10⁶-row CSV file (≈ 24 MB).
//! * `query/*/n`: one `cost`, `derivatives` or `local_model` call at a
//!   pseudo-random position, on maps of 10³ and 10⁶ points: the time grows
//!   with `log n`, not `n`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use std::hint::black_box;
use std::io::Write;
use std::path::Path;
use std::time::Duration;
use stepwise::terrain::{LocalModelKind, LocalModelSettings, TerrainMap};

const LENGTH: f64 = 15.0;

fn cost_at(s: f64) -> f64 {
    1.5 + (4.0 * s).sin() + 0.3 * (37.0 * s).cos()
}

fn write_csv(path: &Path, n: usize, shuffled: bool) {
    let mut order: Vec<usize> = (0..n).collect();
    if shuffled {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for i in (1..n).rev() {
            order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
    }
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(f, "s,cost").unwrap();
    for i in order {
        let s = LENGTH * i as f64 / (n - 1) as f64;
        writeln!(f, "{s},{}", cost_at(s)).unwrap();
    }
}

fn map_of(n: usize) -> TerrainMap {
    TerrainMap::from_points((0..n).map(|i| {
        let s = LENGTH * i as f64 / (n - 1) as f64;
        (s, cost_at(s))
    }))
    .unwrap()
}

fn positions(count: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    (0..count)
        .map(|_| LENGTH * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
        .collect()
}

fn load(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("load");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(8));
    for shuffled in [false, true] {
        let name = if shuffled { "shuffled" } else { "sorted" };
        let path = dir.path().join(format!("{name}.csv"));
        write_csv(&path, 1_000_000, shuffled);
        group.bench_function(format!("csv_1e6_{name}"), |b| {
            b.iter(|| {
                let map = TerrainMap::from_csv_path(black_box(&path)).unwrap();
                assert_eq!(map.len(), 1_000_000);
                map
            })
        });
    }
    group.finish();
}

fn query(c: &mut Criterion) {
    let ps = positions(4096);
    let mut group = c.benchmark_group("query");
    for n in [1_000usize, 1_000_000] {
        let map = map_of(n);
        group.bench_with_input(BenchmarkId::new("cost", n), &map, |b, m| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) & 4095;
                m.cost(black_box(ps[k]))
            })
        });
        group.bench_with_input(BenchmarkId::new("derivatives", n), &map, |b, m| {
            let mut k = 0;
            b.iter(|| {
                k = (k + 1) & 4095;
                m.derivatives(black_box(ps[k]))
            })
        });
        for (name, kind) in [
            ("local_model_eq14", LocalModelKind::PaperEq14 { psi: 1.0 }),
            ("local_model_lsq", LocalModelKind::ClampedLeastSquares),
            ("local_model_expansion", LocalModelKind::ClampedExpansion),
        ] {
            let settings = LocalModelSettings::with_kind(kind);
            group.bench_with_input(BenchmarkId::new(name, n), &map, |b, m| {
                let mut k = 0;
                b.iter(|| {
                    k = (k + 1) & 4095;
                    m.local_model(black_box(ps[k]), &settings).unwrap()
                })
            });
        }
    }
    group.finish();
}

// Plots off: the crate graph enables plotters' `ab_glyph` feature, under
// which criterion's own plots would need a registered font.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = load, query
}
criterion_main!(benches);
