//! The unified controller with and without the online parameter estimate
//! and the margins for what it has not yet pinned down
//! (`[estimator] enabled`, `margin_sigmas`), against footholds-first and
//! passive, on plants whose parameters differ from the model's (issue 10's
//! table), on the default terrain and on a second one. Prints Σ foothold
//! cost, or the step of the fall (`docs/mpc.md`).
//!
//! `cargo run --release --example mismatch [-- MARGIN_SIGMAS]`

use stepwise::mpc::{ControllerKind, walk};
use stepwise::scenario::{DEFAULT, Scenario};

const PLANTS: [(&str, &str); 9] = [
    ("as the model", ""),
    ("leg length 0.95 m", "l = 0.95"),
    ("leg length 1.05 m", "l = 1.05"),
    ("slope 0.060 rad", "slope = 0.060"),
    ("slope 0.045 rad", "slope = 0.045"),
    ("hip mass 9 kg", "mh = 9.0"),
    ("leg mass 6 kg", "m = 6.0"),
    ("b 0.45 m", "b = 0.45"),
    (
        "mh 10.5, m 5.2, l 1.02, slope 0.055",
        "mh = 10.5\nm = 5.2\nl = 1.02\nslope = 0.055",
    ),
];

/// The default terrain with its patches (and the late obstacle) moved.
fn second_terrain() -> String {
    DEFAULT
        .replace("center = 2.1416", "center = 1.7")
        .replace("center = 4.8186", "center = 3.95")
        .replace("center = 7.4956", "center = 6.3")
        .replace("center = 11.7788", "center = 10.6")
        .replace("center = 9.6372", "center = 8.6")
}

fn run(base: &str, plant: &str, estimator: &str, kind: &str) -> Result<String, String> {
    let text = format!("{base}\n[plant]\n{plant}\n[estimator]\n{estimator}\n");
    let sc = Scenario::from_str(&text, "variant", std::path::Path::new("."))
        .map_err(|e| e.to_string())?;
    let kind = match kind {
        "passive" => ControllerKind::Passive,
        "footholds-first" => ControllerKind::FootholdsFirst(sc.footholds_first),
        _ => ControllerKind::Unified,
    };
    let w = walk(&sc.setup, &sc.ground, &kind, &mut |_| {}).map_err(|e| e.to_string())?;
    let s = w.summary(&sc.setup.settings);
    Ok(if s.fell {
        format!("falls at {}", s.steps_walked)
    } else {
        format!("{:.2}", s.total_foothold_cost)
    })
}

fn main() -> Result<(), String> {
    let kappa: f64 = std::env::args()
        .nth(1)
        .map_or(Ok(3.0), |a| a.parse())
        .map_err(|e| format!("MARGIN_SIGMAS: {e}"))?;
    let variants = [
        (
            "off",
            "enabled = false\nmargin_sigmas = 0".to_string(),
            "unified",
        ),
        (
            "estimator",
            "enabled = true\nmargin_sigmas = 0".to_string(),
            "unified",
        ),
        (
            "margins",
            format!("enabled = false\nmargin_sigmas = {kappa}"),
            "unified",
        ),
        (
            "both",
            format!("enabled = true\nmargin_sigmas = {kappa}"),
            "unified",
        ),
        ("footholds-first", String::new(), "footholds-first"),
        ("passive", String::new(), "passive"),
    ];
    for (terrain, base) in [
        ("default", DEFAULT.to_string()),
        ("second", second_terrain()),
    ] {
        println!("\nterrain: {terrain}, margin_sigmas = {kappa}\n");
        print!("| plant |");
        for (name, _, _) in &variants {
            print!(" {name} |");
        }
        println!("\n|---|---|---|---|---|---|---|");
        for (name, plant) in PLANTS {
            print!("| {name} |");
            for (_, est, kind) in &variants {
                print!(" {} |", run(&base, plant, est, kind)?);
            }
            println!();
        }
    }
    Ok(())
}
