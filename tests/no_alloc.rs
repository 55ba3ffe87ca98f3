//! No heap allocation inside a solve once the solver is set up (counting global allocator).

mod ilqr_toys;

use ilqr_toys::ToyWalker;
use nalgebra::SVector;
use stepwise::cost::{GaussianBump, WalkingCost, WalkingCostSettings};
use stepwise::ilqr::{Settings, Solver, Status, Tail};

mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn cold_and_warm_solves_do_not_allocate() {
    const N: usize = 10;
    let walker = ToyWalker::default();
    let bump = GaussianBump {
        height: 5.0,
        center: 2.03,
        width: 0.1,
    };
    let cost = WalkingCost::new(SVector::zeros(), bump, WalkingCostSettings::default()).unwrap();
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let guess = [SVector::<f64, 6>::zeros(); N];
    let x0 = SVector::<f64, 4>::zeros();

    // The counter sees allocations on this thread.
    let probe = allocations();
    drop(std::hint::black_box(vec![1u8; 8]));
    assert!(allocations() > probe);

    let before = allocations();
    let iterations = {
        let sol = solver.solve(&x0, &guess, &walker, &cost).unwrap();
        assert_eq!(sol.status, Status::Converged);
        sol.iterations
    };
    let cold = allocations() - before;

    let x1 = solver.solution().xs[1];
    let before = allocations();
    solver.shift(Tail::RepeatLast);
    let status = solver.solve_warm(&x1, &walker, &cost).unwrap().status;
    let warm = allocations() - before;

    assert!(iterations > 2, "a real solve, not a trivial one");
    assert_eq!(status, Status::Converged);
    assert_eq!(cold, 0, "allocations during a cold solve");
    assert_eq!(warm, 0, "allocations during a shifted warm solve");
}
