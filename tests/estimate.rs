//! The unified controller's online parameter estimate on mismatched plants:
//! the default walk's terrain and controller (no push, margins off), the plant's
//! parameters differing from the model's, sensor noise as in
//! `examples/robustness.rs`.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use stepwise::estimate::Theta;
use stepwise::models::compass_gait::{PARAM_NAMES, Section};
use stepwise::mpc::{Controller, Ground, Unified};
use stepwise::scenario::{DEFAULT, Scenario};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let uniform = |rng: &mut ChaCha8Rng| (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let (u1, u2) = (uniform(rng).max(1e-300), uniform(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// `θ̂` after `transitions` observed steps of the default walk on a plant
/// set by the `[plant]` keys, with noise of std `noise` on every measurement.
fn estimate_after(plant_keys: &str, noise: [f64; 4], transitions: usize, seed: u64) -> Theta {
    estimate_and_model_after(plant_keys, noise, transitions, seed).0
}

/// `θ̂` and the parameters of the model the controller then plans with.
fn estimate_and_model_after(
    plant_keys: &str,
    noise: [f64; 4],
    transitions: usize,
    seed: u64,
) -> (Theta, Theta) {
    // The margins off: this is about the estimate (with them on, slope 0.060
    // and noise seed 3 falls at step 2: `docs/mpc.md`).
    let text = format!(
        "{DEFAULT}\n[plant]\n{plant_keys}\n[estimator]\nenabled = true\nmargin_sigmas = 0\n"
    );
    let sc = Scenario::from_str(&text, "mismatch", std::path::Path::new(".")).unwrap();
    let mut controller = Unified::new(&sc.setup.walker, &sc.setup.settings).unwrap();
    let mut plant = sc.setup.plant.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = sc.setup.x0;
    let mut records = Vec::new();
    for n in 0..=transitions {
        let x_meas = x + Section::from_fn(|i, _| noise[i] * normal(&mut rng));
        let model = controller.adaptation().unwrap().walker().model().clone();
        let foothold =
            x_meas[3] + model.step_length(&stepwise::hybrid::HybridModel::lift(&model, &x_meas));
        // The controller centres its view with its estimated model, not the plant's.
        assert_eq!(controller.next_foothold(&x_meas), Some(foothold));
        let decision = controller
            .decide(&x_meas, &sc.ground.view(n, foothold))
            .unwrap();
        if n == transitions {
            break;
        }
        // The plant tracks the controller's PD reference.
        plant.set_reference(controller.reference());
        let step = plant.step(&x, &decision.u, None, &mut records);
        x = step
            .outcome
            .impact()
            .unwrap_or_else(|| panic!("the plant walks, seed {seed}"))
            .x_next;
    }
    let adaptation = controller.adaptation().unwrap();
    (
        *adaptation.estimator().theta(),
        adaptation.walker().model().params().theta(),
    )
}

fn check(plant_keys: &str, index: usize, truth: f64, noise: [f64; 4]) {
    let seeds: &[u64] = if noise == [0.0; 4] { &[1] } else { &[1, 2, 3] };
    for &seed in seeds {
        let (theta, planned) = estimate_and_model_after(plant_keys, noise, 10, seed);
        let err = (theta[index] - truth).abs() / truth;
        // A model error the estimate removes is one the controller plans for.
        let planned_err = (planned[index] - truth).abs() / truth;
        assert!(planned_err < 0.01, "planned with {}", planned.transpose());
        println!(
            "{plant_keys}, noise {noise:?}, seed {seed}: {} = {:.5} (error {:.3} %), θ̂ = {}",
            PARAM_NAMES[index],
            theta[index],
            100.0 * err,
            theta.transpose()
        );
        assert!(
            err < 0.01,
            "{} off by {:.2} %",
            PARAM_NAMES[index],
            100.0 * err
        );
    }
}

/// Data that carry no model error do not move the estimate (no drift in
/// the directions the walk does not excite).
#[test]
fn the_estimate_stays_at_the_model_when_the_plant_is_the_model() {
    let sc = Scenario::default_scenario().unwrap();
    let nominal = sc.setup.walker.model().params().theta();
    let theta = estimate_after("", [0.0; 4], 10, 1);
    let rel = (theta - nominal).component_div(&nominal).amax();
    println!("relative drift {rel:e}");
    assert!(rel < 1e-5, "{}", theta.transpose());
}

const NOISE: [f64; 4] = [0.0005, 0.001, 0.001, 0.0005];

/// Sensor noise 10 times the assumed (`[estimator] sensor_std` at its
/// default) on a plant that is the model: `θ̂` follows the noise (by 4–19 %
/// of a parameter), predicts the next transitions no better than the
/// nominal model, and the controller plans with the nominal model
/// (planning with `θ̂` made 15 of 20 walks at 20× fall,
/// `sweeps/noise_large.toml`).
#[test]
fn an_estimate_that_only_follows_the_noise_is_not_planned_with() {
    let sc = Scenario::default_scenario().unwrap();
    let nominal = sc.setup.walker.model().params().theta();
    for seed in [1, 2, 3, 4, 5, 6] {
        let (theta, planned) = estimate_and_model_after("", NOISE.map(|v| 10.0 * v), 10, seed);
        let moved = (theta - nominal).component_div(&nominal).amax();
        println!("seed {seed}: θ̂ moved by up to {:.1} %", 100.0 * moved);
        assert!(moved > 1e-3, "the noise moved the estimate");
        assert_eq!(planned, nominal, "seed {seed}");
    }
}

#[test]
fn leg_length_of_a_short_legged_plant_is_within_one_percent_in_ten_steps() {
    check("l = 0.95", 1, 0.95, [0.0; 4]);
    check("l = 0.95", 1, 0.95, NOISE);
}

/// 4° against 3°: further than 30 % of the model's slope (a relative bound
/// would stop the estimate at 3.9°).
#[test]
fn a_slope_one_degree_steeper_is_within_one_percent_in_ten_steps() {
    check("slope = 0.0698", 0, 0.0698, [0.0; 4]);
}

#[test]
fn slope_of_a_steeper_ramp_is_within_one_percent_in_ten_steps() {
    check("slope = 0.060", 0, 0.060, [0.0; 4]);
    check("slope = 0.060", 0, 0.060, NOISE);
}

mod counting_alloc;

/// Between replans the estimate's update and the margins' spread allocate
/// nothing (only a model rebuild does, and it is rare: here it is kept off
/// by a large `rebuild_tolerance`).
#[test]
fn the_estimate_update_and_the_margins_do_not_allocate() {
    use stepwise::estimate::{Adaptation, EstimatorSettings};
    use stepwise::models::compass_gait::Controls;
    use stepwise::planner::{PlannerSettings, WalkerDynamics};
    let sc = Scenario::default_scenario().unwrap();
    let walker = &sc.setup.walker;
    let settings = EstimatorSettings {
        rebuild_tolerance: 1e9,
        ..EstimatorSettings::default()
    };
    let mut adaptation = Adaptation::new(walker, &settings).unwrap();
    let dynamics = WalkerDynamics::new(walker, &PlannerSettings::default()).unwrap();
    let x0 = walker.gait().section;
    let u = Controls::from([0.0, 0.3, 5.0, -2.0, 0.5, 0.0]);
    let x1 = walker.step(&x0, &u).unwrap().impact().unwrap().x_next;
    let k = nalgebra::SMatrix::<f64, 6, 4>::zeros();
    // First call: the gait's linearisation is cached (stack only, too).
    adaptation.tightening(&dynamics, &k, 10, (0.01, 0.2));
    adaptation.record(&x0, &u);
    let before = counting_alloc::allocations();
    let rebuilt = adaptation.observe(&x1, false);
    let t = adaptation.tightening(&dynamics, &k, 10, (0.01, 0.2));
    let (dc, ds) = (t.clearance, t.stance_speed);
    let allocated = counting_alloc::allocations() - before;
    assert!(!rebuilt);
    assert!(dc > 0.0 && ds > 0.0, "({dc}, {ds})");
    assert_eq!(allocated, 0);
}

/// A bad `[estimator]` value or key is a one-line error naming it.
#[test]
fn a_bad_estimator_setting_is_an_error_naming_the_key() {
    let load = |keys: &str| {
        let text = format!("{DEFAULT}\n[estimator]\n{keys}\n");
        Scenario::from_str(&text, "bad.toml", std::path::Path::new("."))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let gate = load("gate = -1.0");
    assert!(
        gate.contains("estimator.gate") && gate.contains("-1"),
        "{gate}"
    );
    let sigmas = load("margin_sigmas = 11");
    assert!(sigmas.contains("estimator.margin_sigmas"), "{sigmas}");
    let unknown = load("forgetting = 0.9");
    assert!(unknown.contains("forgetting"), "{unknown}");
}

/// The footholds' spread for what is still unknown (`foothold_spread_sigmas`): wide while the
/// estimate is the prior, wider for footholds further into the horizon (a parameter error is a
/// bias the steps accumulate), and narrower once transitions of the plant have been seen.
#[test]
fn the_footholds_spread_narrows_as_the_estimate_learns_the_plant() {
    use stepwise::estimate::{Adaptation, EstimatorSettings};
    use stepwise::models::compass_gait::Controls;
    use stepwise::planner::{PlannerSettings, WalkerDynamics};
    let sc = Scenario::default_scenario().unwrap();
    let walker = &sc.setup.walker;
    let settings = EstimatorSettings {
        foothold_spread_sigmas: 1.0,
        margin_sigmas: 0.0,
        ..EstimatorSettings::default()
    };
    let mut adaptation = Adaptation::new(walker, &settings).unwrap();
    let dynamics = WalkerDynamics::new(walker, &PlannerSettings::default()).unwrap();
    let k = nalgebra::SMatrix::<f64, 6, 4>::zeros();
    let hard = (0.01, 0.2);
    let prior = adaptation.tightening(&dynamics, &k, 10, hard);
    let s = prior.foothold_spread;
    assert_eq!(
        (prior.clearance, prior.stance_speed),
        (0.0, 0.0),
        "margins off"
    );
    assert!(s.growth > 0.0 && s.max > s.at(Some(2)), "{s:?}");
    // Transitions of the model itself, with a little excitation.
    let mut x = walker.gait().section;
    for i in 0..15 {
        let u = Controls::from([0.0, 0.1 * (i % 3) as f64, 2.0, -1.0, 0.0, 0.0]);
        adaptation.record(&x, &u);
        x = walker.step(&x, &u).unwrap().impact().unwrap().x_next;
        adaptation.observe(&x, false);
    }
    let learned = adaptation
        .tightening(&dynamics, &k, 10, hard)
        .foothold_spread;
    assert!(
        learned.max < 0.5 * s.max,
        "after 15 steps {learned:?}, prior {s:?}"
    );
    // Off: no spread.
    let mut off = Adaptation::new(walker, &EstimatorSettings::default()).unwrap();
    let t = off.tightening(&dynamics, &k, 10, hard);
    assert_eq!(t.foothold_spread, Default::default());
}
