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

/// Planned on the expected cost under a growing foothold spread, over a real cost map (its
/// exact smoothing sums the knots near each foothold): cold and warm solves still allocate nothing.
#[test]
fn solves_on_the_cost_under_a_foothold_spread_do_not_allocate() {
    use stepwise::mpc::TerrainView;
    use stepwise::terrain::{LocalModelSettings, TerrainMap};
    const N: usize = 10;
    let walker = ToyWalker::default();
    let s: Vec<f64> = (0..=400).map(|i| i as f64 * 0.01).collect();
    let c: Vec<f64> = s
        .iter()
        .map(|&x| 5.0 * (-0.5 * ((x - 2.03) / 0.1).powi(2)).exp())
        .collect();
    let map = TerrainMap::from_columns(&s, &c).unwrap();
    let view = TerrainView::Full(&map, LocalModelSettings::default());
    let settings = WalkingCostSettings {
        foothold_spread: 0.01,
        foothold_spread_growth: 0.01,
        foothold_spread_max: 0.08,
        ..WalkingCostSettings::default()
    };
    let cost = WalkingCost::new(SVector::zeros(), &view, settings).unwrap();
    let mut solver = Solver::<4, 6>::new(N, Settings::default()).unwrap();
    let guess = [SVector::<f64, 6>::zeros(); N];
    let x0 = SVector::<f64, 4>::zeros();
    let before = allocations();
    let iterations = solver
        .solve(&x0, &guess, &walker, &cost)
        .unwrap()
        .iterations;
    let x1 = solver.solution().xs[1];
    solver.shift(Tail::RepeatLast);
    solver.solve_warm(&x1, &walker, &cost).unwrap();
    let inside = allocations() - before;
    assert!(iterations > 1, "a real solve");
    assert_eq!(inside, 0, "allocations during the solves");
}

/// The global foothold search, triggered (a patch centred on a planned foothold, where the
/// slope is zero), runs its search, guide solve and extra full solve without allocating.
#[test]
fn a_triggered_global_search_does_not_allocate() {
    use stepwise::foothold_search::{GlobalSearch, GlobalSearchSettings};
    use stepwise::gait::Walker;
    use stepwise::models::compass_gait::{ControlBounds, Params};
    use stepwise::planner::{PlannerSettings, WalkerDynamics};
    const N: usize = 10;
    let params = Params {
        slope: 3f64.to_radians(),
        ..Params::default()
    };
    let walker = Walker::new(
        params,
        ControlBounds::default(),
        stepwise::integrate::Settings::accurate(),
    )
    .unwrap();
    let dynamics = WalkerDynamics::new(&walker, &PlannerSettings::default()).unwrap();
    let mut x0 = walker.gait().section;
    x0[3] = 0.0;
    let l = walker.gait().step_length;
    let bump = GaussianBump {
        height: 3.0,
        center: 4.0 * l,
        width: 0.08,
    };
    let settings = Settings {
        max_iterations: 3,
        ..Settings::default()
    };
    let cost_settings = WalkingCostSettings {
        w_terrain: 10.0,
        ..WalkingCostSettings::default()
    };
    let cost = WalkingCost::new(walker.gait().section, bump, cost_settings).unwrap();
    let mut solver = Solver::<4, 6>::new(N, settings).unwrap();
    let mut global = GlobalSearch::new(
        &dynamics,
        &walker.gait().section,
        N,
        settings,
        &cost_settings,
        &GlobalSearchSettings::default(),
        &stepwise::estimate::EstimatorSettings::default().sensor_std,
    )
    .unwrap();
    let status = solver
        .solve(&x0, &[SVector::zeros(); N], &dynamics, &cost)
        .unwrap()
        .status;
    let on_peak = solver.solution().xs[4][3];
    assert!(
        (on_peak - 4.0 * l).abs() < 1e-3,
        "the gradient keeps the foothold on the peak"
    );

    let mpc = stepwise::mpc::MpcSettings::default();
    let tracker = stepwise::mpc::FootholdsFirst::new(
        &walker,
        &mpc,
        &stepwise::mpc::FootholdsFirstSettings::default(),
    )
    .unwrap();
    let track = |x: &stepwise::models::compass_gait::Section, l: f64| tracker.track(x, l);
    let before = allocations();
    let (outcome, status) = global
        .improve(&x0, &mut solver, status, &dynamics, &cost, &track)
        .unwrap();
    let inside = allocations() - before;
    assert!(
        outcome.triggered && outcome.starts == 1 && outcome.won,
        "{outcome:?}"
    );
    assert_ne!(status, Status::InitialRolloutFailed);
    assert!(
        (solver.solution().xs[4][3] - 4.0 * l).abs() > 0.1,
        "moved off the peak"
    );
    assert_eq!(inside, 0, "allocations in a triggered global search");
}

/// On uneven ground the unified controller's replan (the warm repair of the surviving start,
/// the look-ahead, the solve and its fallbacks, the estimate, the safety filter) allocates
/// nothing beyond the record it returns: at each of touchdowns 1..10 of walks over
/// `scenarios/rough_ground.toml` (warm repairs) and `scenarios/stairs_up.toml` (cold searches
/// at its risers), `decide` allocates exactly as often as cloning its decision. The first
/// replan is left out: it sets up what the controller keeps (measured: 13 allocations against
/// the record's 2).
#[test]
fn a_replan_on_rough_ground_allocates_only_the_record_it_returns() {
    use stepwise::mpc::{Controller, Ground, Unified};
    use stepwise::scenario::Scenario;
    let (mut repaired, mut searched) = (0, 0);
    for name in ["rough_ground", "stairs_up"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(format!("{name}.toml"));
        let sc = Scenario::load(&path).unwrap();
        let mut controller = Unified::new(&sc.setup.walker, &sc.setup.settings).unwrap();
        let mut x = sc.setup.x0;
        for n in 0..10 {
            let centre = controller.next_foothold(&x).unwrap();
            let view = sc.ground.view(n, centre);
            let before = allocations();
            let decision = controller.decide(&x, &view).unwrap();
            let inside = allocations() - before;
            let before = allocations();
            let record = std::hint::black_box(decision.clone());
            let of_record = allocations() - before;
            drop(record);
            let replan = decision.replan.as_ref().unwrap();
            if n >= 1 {
                assert_eq!(inside, of_record, "{name}, touchdown {n}: {replan:?}");
                repaired += usize::from(!replan.cold_restart);
                searched += usize::from(replan.cold_restart);
            }
            x = sc
                .setup
                .walker
                .step(&x, &decision.u)
                .unwrap()
                .impact()
                .unwrap()
                .x_next;
        }
    }
    assert!(
        repaired > 0 && searched > 0,
        "warm and cold replans were measured"
    );
}
