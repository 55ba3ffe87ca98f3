//! The unified controller on variants of the default walk: sensor noise and
//! a plant whose parameters differ from the planner's model, with and
//! without the model-error estimate (`[walk] model_error_gain`), and with
//! and without the viability penalty (`[planner] viability_weight`). Prints
//! steps walked and the total foothold cost (`docs/mpc.md`,
//! `docs/planner.md`).
//!
//! `cargo run --release --example robustness`

use stepwise::mpc::{ControllerKind, walk};
use stepwise::scenario::{DEFAULT, Scenario};

const VARIANTS: [(&str, &str); 12] = [
    ("as the model", ""),
    (
        "noise [0.5 mrad, 1 mrad/s, 1 mrad/s, 0.5 mm]",
        "[noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]",
    ),
    ("twice that", "[noise]\nstd = [0.001, 0.002, 0.002, 0.001]"),
    (
        "noise 1e-3 on every component",
        "[noise]\nstd = [0.001, 0.001, 0.001, 0.001]",
    ),
    ("hip mass 11 kg (model 10)", "[plant]\nmh = 11.0"),
    ("hip mass 9 kg", "[plant]\nmh = 9.0"),
    ("leg mass 5.5 kg (model 5)", "[plant]\nm = 5.5"),
    ("leg mass 4.5 kg", "[plant]\nm = 4.5"),
    ("leg length 1.05 m (model 1)", "[plant]\nl = 1.05"),
    ("leg length 0.95 m", "[plant]\nl = 0.95"),
    ("slope 0.06 rad (model 0.0524)", "[plant]\nslope = 0.06"),
    ("slope 0.045 rad", "[plant]\nslope = 0.045"),
];

fn run(variant: &str, walk_keys: &str, planner_keys: &str) -> Result<String, String> {
    let text = DEFAULT.replacen("[walk]\n", &format!("[walk]\n{walk_keys}\n"), 1);
    let text = format!("{text}\n{variant}\n[planner]\n{planner_keys}\n");
    let sc = Scenario::from_str(&text, "variant", std::path::Path::new("."))
        .map_err(|e| e.to_string())?;
    let w = walk(&sc.setup, &sc.ground, &ControllerKind::Unified, &mut |_| {})
        .map_err(|e| e.to_string())?;
    let s = w.summary(&sc.setup.settings, &sc.setup.disturbances);
    Ok(if s.fell {
        format!("falls at step {}", s.steps_walked)
    } else {
        format!("{}, {:.3}", s.steps_walked, s.total_foothold_cost)
    })
}

fn main() -> Result<(), String> {
    println!(
        "| plant / noise | default | model_error_gain = 0.3 | viability_weight = 0 |\n|---|---|---|---|"
    );
    for (name, variant) in VARIANTS {
        println!(
            "| {name} | {} | {} | {} |",
            run(variant, "", "")?,
            run(variant, "model_error_gain = 0.3", "")?,
            run(variant, "", "viability_weight = 0")?,
        );
    }
    Ok(())
}
