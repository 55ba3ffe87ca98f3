//! The unified controller's online parameter estimate on mismatched plants:
//! the default walk's terrain and controller (no push), the plant's
//! parameters differing from the model's, sensor noise as in
//! `examples/robustness.rs`.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use stepwise::estimate::Theta;
use stepwise::models::compass_gait::{PARAM_NAMES, Section};
use stepwise::mpc::{Ground, Unified};
use stepwise::scenario::{DEFAULT, Scenario};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let uniform = |rng: &mut ChaCha8Rng| (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let (u1, u2) = (uniform(rng).max(1e-300), uniform(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// `θ̂` after `transitions` observed steps of the default walk on a plant
/// set by the `[plant]` keys, with noise of std `noise` on every measurement.
fn estimate_after(plant_keys: &str, noise: [f64; 4], transitions: usize, seed: u64) -> Theta {
    let text = format!("{DEFAULT}\n[plant]\n{plant_keys}\n[estimator]\nenabled = true\n");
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
        let decision = controller
            .decide(&x_meas, sc.ground.view(n, foothold))
            .unwrap();
        if n == transitions {
            break;
        }
        // The plant tracks the controller's PD reference.
        plant.set_reference(controller.reference());
        let step = plant.step(&x, &decision.u, None, &mut records);
        x = step.outcome.impact().expect("the plant walks").x_next;
    }
    *controller.adaptation().unwrap().estimator().theta()
}

fn check(plant_keys: &str, index: usize, truth: f64, noise: [f64; 4]) {
    let seeds: &[u64] = if noise == [0.0; 4] { &[1] } else { &[1, 2, 3] };
    for &seed in seeds {
        let theta = estimate_after(plant_keys, noise, 10, seed);
        let err = (theta[index] - truth).abs() / truth;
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

const NOISE: [f64; 4] = [0.0005, 0.001, 0.001, 0.0005];

#[test]
fn leg_length_of_a_short_legged_plant_is_within_one_percent_in_ten_steps() {
    check("l = 0.95", 1, 0.95, [0.0; 4]);
    check("l = 0.95", 1, 0.95, NOISE);
}

#[test]
fn slope_of_a_steeper_ramp_is_within_one_percent_in_ten_steps() {
    check("slope = 0.060", 0, 0.060, [0.0; 4]);
    check("slope = 0.060", 0, 0.060, NOISE);
}
