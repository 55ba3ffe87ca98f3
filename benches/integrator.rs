//! Time per step: our Dormand–Prince 5(4) and 8(5,3) (`Walker::step`) against
//! `differential-equations` DOP853 and DOPRI5 (with a bracket-keeping event
//! location on its dense output), on the passive and the controlled step of
//! `tests/integrator_crate.rs`, at rtol = atol ∈ {1e-6, 1e-8, 1e-10, 1e-12}.
//! `cargo bench --bench integrator`; the table is in `docs/integrator.md`.

#[path = "../tests/integrator_common/mod.rs"]
mod integrator_common;

use criterion::{Criterion, criterion_group, criterion_main};
use integrator_common::{Events, Method, OURS, TOLERANCES, cases, crate_step, settings};
use std::hint::black_box;
use stepwise::gait::Walker;

fn bench(c: &mut Criterion) {
    let walker = Walker::default_walker().expect("default walker");
    for case in cases(&walker) {
        let mut group = c.benchmark_group(format!("integrator/{}", case.name));
        for tol in TOLERANCES {
            for (name, ours) in OURS {
                let ours = walker.with_settings(settings(tol, ours)).expect("settings");
                let name = name.replace(' ', "_");
                group.bench_function(format!("{name}/{tol:.0e}"), |b| {
                    b.iter(|| ours.step(black_box(&case.x), black_box(&case.u)))
                });
            }
            for method in Method::ALL {
                group.bench_function(format!("{}/{tol:.0e}", method.name()), |b| {
                    b.iter(|| {
                        crate_step(
                            walker.model(),
                            black_box(&case),
                            method,
                            Events::Illinois,
                            tol,
                        )
                    })
                });
            }
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .measurement_time(std::time::Duration::from_secs(2))
        .warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
