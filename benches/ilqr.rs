//! Cold and warm 10-stage iLQR solves on the walker-like toy map (NX = 4, NU = 6) with a Gaussian
//! foothold bump. Run: `cargo bench --bench ilqr`.

#[path = "../tests/ilqr_toys/mod.rs"]
mod ilqr_toys;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use ilqr_toys::ToyWalker;
use nalgebra::SVector;
use stepwise::cost::{GaussianBump, WalkingCost, WalkingCostSettings};
use stepwise::ilqr::{Settings, Solver, Tail};

const N: usize = 10;

fn bench(c: &mut Criterion) {
    let walker = ToyWalker::default();
    let bump = GaussianBump {
        height: 5.0,
        center: 2.03,
        width: 0.1,
    };
    let cost = WalkingCost::new(SVector::zeros(), bump, WalkingCostSettings::default()).unwrap();
    let x0 = SVector::<f64, 4>::zeros();
    let passive = [SVector::<f64, 6>::zeros(); N];
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();

    c.bench_function("ilqr cold 10-step solve (toy 4x6)", |b| {
        b.iter(|| {
            let sol = solver.solve(&x0, &passive, &walker, &cost).unwrap();
            std::hint::black_box(sol.cost)
        })
    });

    // Warm: the previous plan shifted by one step, replanned from the state it predicted.
    solver.solve(&x0, &passive, &walker, &cost).unwrap();
    let x1 = solver.solution().xs[1];
    let mut shifted = solver.clone();
    shifted.shift(Tail::RepeatLast);
    c.bench_function("ilqr warm 10-step replan (toy 4x6)", |b| {
        b.iter_batched_ref(
            || shifted.clone(),
            |s| std::hint::black_box(s.solve_warm(&x1, &walker, &cost).unwrap().cost),
            BatchSize::SmallInput,
        )
    });
}

// No plots: they need system fonts, and the numbers are what matters.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
