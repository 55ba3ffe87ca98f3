//! The SLIP runner: Table I (one plain apex-to-apex step and each
//! lineariser, at both integrator settings; ratios to the plain step in one
//! run) and the footstep MPC's cold plan and warm replan on the default
//! SLIP scenario, with its look-ahead past the horizon (as `walk` plans) and
//! without. Run: `cargo bench --bench slip`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::Vector4;
use std::hint::black_box;
use stepwise::ilqr::{Solver, Tail};
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::model_dynamics::ModelDynamics;
use stepwise::models::slip::Controls;
use stepwise::models::slip::scenario::SlipScenario;
use stepwise::mpc::Ground;
use stepwise::return_map::ReturnMap;

fn bench(c: &mut Criterion) {
    let sc = SlipScenario::default_scenario().expect("default SLIP scenario");
    // Off the fixed point, with energy added, so no phase is trivial.
    let x = sc.x0 + Vector4::new(0.02, -0.1, 0.0, 0.0);
    let u = Controls::new(0.62, 0.05);
    for (label, settings) in [
        ("accurate", Settings::accurate()),
        ("fast", Settings::fast()),
    ] {
        let map = ReturnMap::new(&sc.slip, settings);
        let mut group = c.benchmark_group(format!("slip_return_map/{label}"));
        group.bench_function("step", |b| {
            b.iter(|| map.step::<6, 4, 2>(black_box(&x), black_box(&u)))
        });
        for method in Linearizer::ALL {
            group.bench_function(method.name(), |b| {
                b.iter(|| map.linearize::<6, 4, 2, 6>(method, black_box(&x), black_box(&u)))
            });
        }
        group.finish();
    }

    let p = &sc.problem;
    let dynamics = ModelDynamics::<_, 6, 6>::new(&sc.slip, p.planner_integration);
    let view = sc.ground.view(0, sc.x0[3]);
    let cost = p.cost(&view);
    let guess = vec![p.u_ref; p.horizon];
    let mut solver = Solver::<4, 2>::new(p.horizon, p.solver).unwrap();
    // As `walk` plans: with the scenario's look-ahead past the horizon.
    let k = stepwise::model_mpc::lqr_gain::<_, 6, 4, 2, 6>(&sc.slip, p).unwrap();
    let lookahead = stepwise::model_mpc::Lookahead::new(&dynamics, k, p);
    let mut group = c.benchmark_group("slip_mpc");
    group.bench_function("cold plan", |b| {
        b.iter(|| {
            black_box(
                solver
                    .solve(&sc.x0, &guess, &lookahead, &cost)
                    .unwrap()
                    .cost,
            )
        })
    });
    group.bench_function("cold plan, no look-ahead", |b| {
        b.iter(|| black_box(solver.solve(&sc.x0, &guess, &dynamics, &cost).unwrap().cost))
    });
    // Warm: the plan shifted by one step, replanned from its own x1.
    solver.solve(&sc.x0, &guess, &dynamics, &cost).unwrap();
    let x1 = solver.solution().xs[1];
    let mut shifted = solver.clone();
    shifted.shift(Tail::RepeatLast);
    group.bench_function("warm replan, no look-ahead", |b| {
        b.iter_batched_ref(
            || shifted.clone(),
            |s| black_box(s.solve_warm(&x1, &dynamics, &cost).unwrap().cost),
            BatchSize::SmallInput,
        )
    });
    group.bench_function("warm replan", |b| {
        b.iter_batched_ref(
            || shifted.clone(),
            |s| black_box(s.solve_warm(&x1, &lookahead, &cost).unwrap().cost),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
