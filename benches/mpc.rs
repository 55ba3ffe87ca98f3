//! MPC on the real walker (analytic lineariser, planner integrator DOP853 at rtol 1e-7):
//! a cold 10-step plan of the paper's experiment and a warm replan from the
//! shifted plan, each with the default planner and with the paper's eq. 14
//! terrain model, and ten whole MPC steps of the default scenario (replan +
//! plant step at rtol 1e-12 + logging). Run: `cargo bench --bench mpc`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use stepwise::cost::WalkingCost;
use stepwise::estimate::{Adaptation, EstimatorSettings};
use stepwise::ilqr::{Solver, Tail};
use stepwise::models::compass_gait::Params;
use stepwise::mpc::Controller as _;
use stepwise::mpc::{ControllerKind, Ground, walk};
use stepwise::planner::WalkerDynamics;
use stepwise::scenario::Scenario;

/// The paper's experiment (10-step plan around a cost patch on the passive
/// 4th foothold) with its local terrain model (eq. 14), and the same with
/// the library's default planner (exact-slope local model).
fn experiments() -> [(&'static str, Scenario); 2] {
    let default_planner = Scenario::paper_with_default_planner().unwrap();
    [
        ("default planner", default_planner),
        ("eq. 14", Scenario::paper().unwrap()),
    ]
}

fn bench(c: &mut Criterion) {
    for (label, sc) in experiments() {
        let s = &sc.setup.settings;
        let dynamics = WalkerDynamics::new(&sc.setup.walker, &s.planner).unwrap();
        let view = sc.ground.view(0, 0.0);
        let cost = WalkingCost::new(sc.setup.walker.gait().section, &view, s.cost).unwrap();
        let x0 = sc.setup.x0;
        let guess = vec![SVector::<f64, 6>::zeros(); s.horizon];
        let mut solver = Solver::<4, 6>::new(s.horizon, s.solver).unwrap();

        c.bench_function(
            &format!("mpc cold 10-step plan, paper experiment, {label}"),
            |b| {
                b.iter(|| {
                    std::hint::black_box(solver.solve(&x0, &guess, &dynamics, &cost).unwrap().cost)
                })
            },
        );

        // Warm: the plan shifted by one step, replanned from its own x1 (nothing new).
        solver.solve(&x0, &guess, &dynamics, &cost).unwrap();
        let x1 = solver.solution().xs[1];
        let mut shifted = solver.clone();
        shifted.shift(Tail::Zero);
        c.bench_function(&format!("mpc warm 10-step replan, {label}"), |b| {
            b.iter_batched_ref(
                || shifted.clone(),
                |s| std::hint::black_box(s.solve_warm(&x1, &dynamics, &cost).unwrap().cost),
                BatchSize::SmallInput,
            )
        });
    }

    // The estimator and the margins on: the planner's model rebuilt from an
    // estimate (leg 0.98 m) and its viability margins tightened by the
    // prior's spread (the largest tightening, as at the first step).
    {
        let sc = Scenario::paper_with_default_planner().unwrap();
        let s = &sc.setup.settings;
        let walker = &sc.setup.walker;
        let estimated = walker
            .with_params(Params {
                l: 0.98,
                ..*walker.model().params()
            })
            .unwrap();
        let mut dynamics = WalkerDynamics::new(&estimated, &s.planner).unwrap();
        let no_rebuild = EstimatorSettings {
            rebuild_tolerance: 1e9,
            ..EstimatorSettings::default()
        };
        let mut adaptation = Adaptation::new(&estimated, &no_rebuild).unwrap();
        let hard = (s.planner.clearance_margin, s.planner.stance_speed_margin);
        let k = SMatrix::<f64, 6, 4>::zeros();
        let t = adaptation.tightening(&dynamics, &k, s.horizon, hard);
        dynamics
            .set_tightening(t.clearance, t.stance_speed)
            .unwrap();
        let view = sc.ground.view(0, 0.0);
        let cost = WalkingCost::new(estimated.gait().section, &view, s.cost).unwrap();
        let x0 = sc.setup.x0;
        let guess = vec![SVector::<f64, 6>::zeros(); s.horizon];
        let mut solver = Solver::<4, 6>::new(s.horizon, s.solver).unwrap();
        solver.solve(&x0, &guess, &dynamics, &cost).unwrap();
        let x1 = solver.solution().xs[1];
        let mut shifted = solver.clone();
        shifted.shift(Tail::Zero);
        c.bench_function(
            "mpc warm 10-step replan, default planner, estimated model + margins",
            |b| {
                b.iter_batched_ref(
                    || shifted.clone(),
                    |s| std::hint::black_box(s.solve_warm(&x1, &dynamics, &cost).unwrap().cost),
                    BatchSize::SmallInput,
                )
            },
        );
        let u = solver.solution().us[0];
        let x1_plant = walker.step(&x0, &u).unwrap().impact().unwrap().x_next;
        c.bench_function(
            "estimate update between replans (iterated EKF) + margins' spread",
            |b| {
                b.iter(|| {
                    adaptation.record(&x0, &u);
                    std::hint::black_box(adaptation.observe(&x1_plant, false));
                    std::hint::black_box(adaptation.tightening(&dynamics, &k, s.horizon, hard))
                })
            },
        );
        c.bench_function(
            "model rebuild from the estimate (passive gait by Newton + reference)",
            |b| {
                b.iter(|| {
                    std::hint::black_box(
                        estimated
                            .with_params(Params {
                                l: 0.97,
                                ..*estimated.model().params()
                            })
                            .unwrap(),
                    )
                })
            },
        );
    }
    global_search(c);
    replans_in_a_walk(c);

    // One MPC step: per-step cost of a 10-step walk of the default scenario.
    let mut d = Scenario::default_scenario().unwrap();
    d.setup.settings.steps = 10;
    d.setup.disturbances = Default::default();
    let mut group = c.benchmark_group("mpc walk");
    group.sample_size(10);
    group.bench_function(
        "10 MPC steps on the real walker (default scenario, no push)",
        |b| {
            b.iter(|| {
                std::hint::black_box(
                    walk(&d.setup, &d.ground, &ControllerKind::Unified, &mut |_| {}).unwrap(),
                )
            })
        },
    );
    let mut off = d.clone();
    off.setup.settings.global.enabled = false;
    group.bench_function(
        "10 MPC steps on the real walker (default scenario, no push), global search off",
        |b| {
            b.iter(|| {
                std::hint::black_box(
                    walk(
                        &off.setup,
                        &off.ground,
                        &ControllerKind::Unified,
                        &mut |_| {},
                    )
                    .unwrap(),
                )
            })
        },
    );
    // The safety filter's share (`mpc::robust`), and a walk on uneven ground
    // (`scenarios/rough_ground.toml`: 1 cm random ground, issue 13).
    let mut unfiltered = d.clone();
    unfiltered.setup.settings.robust.enabled = false;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/rough_ground.toml");
    let mut rough = Scenario::load(&path).unwrap();
    rough.setup.settings.steps = 10;
    for (name, sc) in [
        (
            "10 MPC steps on the real walker (default scenario, no push), safety filter off",
            &unfiltered,
        ),
        (
            "10 MPC steps on rough ground (rough_ground.toml, 1 cm std)",
            &rough,
        ),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                std::hint::black_box(
                    walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {}).unwrap(),
                )
            })
        });
    }
    group.finish();
}

/// The unified controller as the walk leaves it at touchdowns `from..from + COUNT`, with the
/// measured state there: captured by walking the scenario (plant, estimator, filter, global layer
/// and all) with a controller that keeps a copy of itself before each of those replans.
struct Captured {
    inner: stepwise::mpc::Unified,
    n: usize,
    from: usize,
    saved: Vec<(
        stepwise::mpc::Unified,
        usize,
        stepwise::models::compass_gait::Section,
        f64,
    )>,
}

const FROM: usize = 5;
/// Where `rough_ground.toml`'s replans are warm repairs only.
const WARM_FROM: usize = 15;
const COUNT: usize = 10;

impl stepwise::mpc::Controller for Captured {
    fn name(&self) -> &'static str {
        "unified"
    }
    fn decide(
        &mut self,
        x: &stepwise::models::compass_gait::Section,
        view: &dyn stepwise::cost::FootholdCost,
    ) -> Result<stepwise::mpc::Decision, stepwise::error::Error> {
        if (self.from..self.from + COUNT).contains(&self.n) {
            let centre = self.inner.next_foothold(x).unwrap();
            self.saved.push((self.inner.clone(), self.n, *x, centre));
        }
        self.n += 1;
        self.inner.decide(x, view)
    }
    fn next_foothold(&self, x: &stepwise::models::compass_gait::Section) -> Option<f64> {
        self.inner.next_foothold(x)
    }
    fn reference(&self) -> Option<(u64, &stepwise::reference::Reference<4>)> {
        stepwise::mpc::Controller::reference(&self.inner)
    }
}

/// The unified controller's replan (`Controller::decide`: the estimate's update, the warm solve
/// and its fallbacks, the global layer, the safety filter) at ten consecutive touchdowns of a
/// walk, each from the controller and measured state the walk had there: on the default
/// scenario (no push) and on the uneven-ground scenarios (issue 13). One iteration is the ten
/// replans; the time per replan is a tenth. Touchdowns 5–14 of `rough_ground.toml` include one
/// replan whose warm repair fails (touchdown 5: a cold search of ~2500 model steps); touchdowns
/// 15–24 are warm repairs only (the target's warm replan).
fn replans_in_a_walk(c: &mut Criterion) {
    use stepwise::mpc::{Ground, Unified, walk_with};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut flat = Scenario::default_scenario().unwrap();
    flat.setup.disturbances = Default::default();
    let load = |name: &str| Scenario::load(&dir.join(name)).unwrap();
    // The same walk planned on the expected cost under a foothold spread (`[cost]
    // foothold_spread*`, 1 cm growing by 0.5 cm a step to 5 cm).
    let mut spread = flat.clone();
    let cost = &mut spread.setup.settings.cost;
    (
        cost.foothold_spread,
        cost.foothold_spread_growth,
        cost.foothold_spread_max,
    ) = (0.01, 0.005, 0.05);
    let cases = [
        ("default scenario, no push", FROM, flat),
        ("default scenario, no push, foothold spread", FROM, spread),
        ("rough_ground.toml", FROM, load("rough_ground.toml")),
        ("rough_ground.toml", WARM_FROM, load("rough_ground.toml")),
        ("stairs_down.toml", FROM, load("stairs_down.toml")),
        ("stairs_up.toml", FROM, load("stairs_up.toml")),
    ];
    let mut group = c.benchmark_group("mpc replans in a walk");
    group.sample_size(10);
    for (label, from, mut sc) in cases {
        sc.setup.settings.steps = from + COUNT;
        let mut captured = Captured {
            inner: Unified::new(&sc.setup.walker, &sc.setup.settings).unwrap(),
            n: 0,
            from,
            saved: Vec::new(),
        };
        let walked = walk_with(&sc.setup, &sc.ground, &mut captured, &mut |_| {}).unwrap();
        assert_eq!(walked.steps.len(), from + COUNT, "{label}: the walk fell");
        let ground = &sc.ground;
        group.bench_function(
            format!("{COUNT} replans of the unified controller at touchdowns {from}.., {label}"),
            |b| {
                b.iter_batched_ref(
                    || captured.saved.clone(),
                    |saved| {
                        for (controller, n, x, centre) in saved.iter_mut() {
                            let view = ground.view(*n, *centre);
                            std::hint::black_box(controller.decide(x, &view).unwrap().u);
                        }
                    },
                    BatchSize::SmallInput,
                )
            },
        );
    }
    group.finish();
}

/// The replan with the global foothold search triggered: the default scenario's settings
/// (3 iterations per replan) with a patch (height 3) centred on the passive foothold 4, where
/// the slope is zero. Cold: solve from `u = 0` + the layer; warm: shifted replan + the layer,
/// at the default budget (`[global] budget_iterations` 3, `guide_iterations` 2) and at the
/// previous session's fixed work (13, 10).
fn global_search(c: &mut Criterion) {
    use stepwise::cost::GaussianBump;
    use stepwise::foothold_search::{GlobalSearch, GlobalSearchSettings};
    use stepwise::mpc::{FootholdsFirst, FootholdsFirstSettings};
    let sc = Scenario::default_scenario().unwrap();
    let s = &sc.setup.settings;
    let walker = &sc.setup.walker;
    let dynamics = WalkerDynamics::new(walker, &s.planner).unwrap();
    let x_ref = walker.gait().section;
    let bump = GaussianBump {
        height: 3.0,
        center: 4.0 * walker.gait().step_length,
        width: 0.08,
    };
    let cost = WalkingCost::new(x_ref, bump, s.cost).unwrap();
    let tracker = FootholdsFirst::new(walker, s, &FootholdsFirstSettings::default()).unwrap();
    let track = |x: &stepwise::models::compass_gait::Section, l: f64| tracker.track(x, l);
    let x0 = sc.setup.x0;
    let guess = vec![SVector::<f64, 6>::zeros(); s.horizon];
    let mut solver = Solver::<4, 6>::new(s.horizon, s.solver).unwrap();
    let layer = |g: &GlobalSearchSettings| {
        GlobalSearch::new(
            &dynamics,
            &x_ref,
            s.horizon,
            s.solver,
            &s.cost,
            g,
            &s.estimator.sensor_std,
        )
        .unwrap()
    };
    let mut global = layer(&s.global);
    let big = layer(&GlobalSearchSettings {
        budget_iterations: 13,
        guide_iterations: 10,
        ..s.global
    });
    c.bench_function("mpc cold 10-step plan on the peak, no search", |b| {
        b.iter(|| std::hint::black_box(solver.solve(&x0, &guess, &dynamics, &cost).unwrap().cost))
    });
    c.bench_function("mpc cold 10-step plan + global search (triggered)", |b| {
        b.iter_batched_ref(
            || global.clone(),
            |g| {
                let status = solver.solve(&x0, &guess, &dynamics, &cost).unwrap().status;
                let (outcome, _) = g
                    .improve(&x0, &mut solver, status, &dynamics, &cost, &track)
                    .unwrap();
                assert!(outcome.triggered);
                std::hint::black_box(solver.solution().cost)
            },
            BatchSize::SmallInput,
        )
    });
    // Warm, triggered: the shifted plan that still stands on the peak (the slope there is 0).
    let status = solver.solve(&x0, &guess, &dynamics, &cost).unwrap().status;
    let x1 = solver.solution().xs[1];
    let mut shifted = solver.clone();
    shifted.shift(Tail::Zero);
    c.bench_function("mpc warm 10-step replan on the peak, no search", |b| {
        b.iter_batched_ref(
            || shifted.clone(),
            |sv| std::hint::black_box(sv.solve_warm(&x1, &dynamics, &cost).unwrap().cost),
            BatchSize::SmallInput,
        )
    });
    for (label, g0) in [("", &global), (", budget 13", &big)] {
        c.bench_function(
            &format!("mpc warm 10-step replan + global search (triggered{label})"),
            |b| {
                b.iter_batched_ref(
                    || (shifted.clone(), g0.clone()),
                    |(sv, g)| {
                        let status = sv.solve_warm(&x1, &dynamics, &cost).unwrap().status;
                        let (outcome, _) = g
                            .improve(&x1, sv, status, &dynamics, &cost, &track)
                            .unwrap();
                        assert!(outcome.triggered);
                        std::hint::black_box(sv.solution().cost)
                    },
                    BatchSize::SmallInput,
                )
            },
        );
    }
    // Warm, not triggered: after the layer moved the plan off the peak (at
    // the larger budget: at the default one this replan's candidate does not
    // win, and the layer tries again at the next replan).
    let (outcome, _) = big
        .clone()
        .improve(&x0, &mut solver, status, &dynamics, &cost, &track)
        .unwrap();
    assert!(outcome.won, "{outcome:?}");
    global
        .improve(&x0, &mut solver.clone(), status, &dynamics, &cost, &track)
        .unwrap();
    let x1 = solver.solution().xs[1];
    let mut shifted = solver.clone();
    shifted.shift(Tail::Zero);
    c.bench_function("mpc warm 10-step replan off the peak, no search", |b| {
        b.iter_batched_ref(
            || shifted.clone(),
            |sv| std::hint::black_box(sv.solve_warm(&x1, &dynamics, &cost).unwrap().cost),
            BatchSize::SmallInput,
        )
    });
    c.bench_function(
        "mpc warm 10-step replan + global search (not triggered)",
        |b| {
            b.iter_batched_ref(
                || (shifted.clone(), global.clone()),
                |(sv, g)| {
                    let status = sv.solve_warm(&x1, &dynamics, &cost).unwrap().status;
                    let (outcome, _) = g
                        .improve(&x1, sv, status, &dynamics, &cost, &track)
                        .unwrap();
                    assert!(!outcome.triggered, "{outcome:?}");
                    std::hint::black_box(sv.solution().cost)
                },
                BatchSize::SmallInput,
            )
        },
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots().measurement_time(std::time::Duration::from_secs(4)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
