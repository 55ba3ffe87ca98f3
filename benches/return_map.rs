//! One plain step, each lineariser and the fixed-point solve, at both
//! integrator settings, and the planner's step and linearisation (with the
//! viability margins) at its fast setting. Ratios to one plain step are the
//! paper's Table I.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use stepwise::gait::{PassiveGait, Walker};
use stepwise::ilqr::Dynamics;
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::{Controls, Params, Section};
use stepwise::planner::{PlannerSettings, WalkerDynamics};

fn bench(c: &mut Criterion) {
    for (label, settings) in [
        ("accurate", Settings::accurate()),
        ("fast", Settings::fast()),
    ] {
        let walker = Walker::default_walker()
            .and_then(|w| w.with_settings(settings))
            .expect("default walker");
        let x = walker.gait().section + Section::new(0.01, -0.03, 0.05, 0.0);
        let u = Controls::from([0.3, 0.2, 8.0, -4.0, 1.5, 0.5]);
        let mut group = c.benchmark_group(format!("return_map/{label}"));
        group.bench_function("step", |b| {
            b.iter(|| walker.step(black_box(&x), black_box(&u)))
        });
        for method in Linearizer::ALL {
            group.bench_function(method.name(), |b| {
                b.iter(|| walker.linearize(method, black_box(&x), black_box(&u)))
            });
        }
        group.finish();
    }
    // The planner's view of one step at its (fast) setting: the plain step
    // plus the viability margins, and the linearisation plus the margins'
    // gradients and the penalty's expansion.
    let walker = Walker::default_walker().expect("default walker");
    let planner = WalkerDynamics::new(&walker, &PlannerSettings::default()).expect("planner");
    let x = walker.gait().section + Section::new(0.01, -0.03, 0.05, 0.0);
    let u = Controls::from([0.3, 0.2, 8.0, -4.0, 1.5, 0.5]);
    let mut group = c.benchmark_group("planner/fast");
    group.bench_function("step_with_cost", |b| {
        b.iter(|| planner.step_with_cost(black_box(&x), black_box(&u)))
    });
    group.bench_function("linearize_with_cost", |b| {
        b.iter(|| planner.linearize_with_cost(black_box(&x), black_box(&u)))
    });
    group.finish();
    c.bench_function("passive_gait/find", |b| {
        b.iter(|| PassiveGait::find(black_box(&Params::default()), &Settings::accurate()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
