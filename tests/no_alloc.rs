//! No heap allocation inside a solve once the solver is set up (counting global allocator).

mod ilqr_toys;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use ilqr_toys::ToyWalker;
use nalgebra::SVector;
use stepwise::cost::{GaussianBump, WalkingCost, WalkingCostSettings};
use stepwise::ilqr::{Settings, Solver, Status, Tail};

struct Counting;

thread_local! {
    // Per thread, so the test harness's own threads do not count.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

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
