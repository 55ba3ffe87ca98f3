//! The global foothold search (issue 11) on its scenarios, against the
//! gradient alone (search off) and the baselines:
//! `cargo run --release --example global_search [-- budget_iterations [guide_iterations [trigger_cost [local_model_kind]]]]`
//! (`-` keeps a default; the kind is `clamped_expansion`, `clamped_least_squares` or
//! `paper_eq14`, set as the scenario's `[local_model] model`).
//! Prints per scenario and controller: Σ foothold cost, worst foothold cost,
//! the outcome, replans that triggered the search / where its plan won, the
//! most iterations the layer spent in one replan, and the largest replan
//! time (wall time: not deterministic).
use std::path::Path;
use stepwise::mpc::{ControllerKind, WalkOutcome, walk};
use stepwise::scenario::Scenario;

const SCENARIOS: [&str; 8] = [
    "band_55.toml",
    "late_band.toml",
    "band_65.toml",
    "band_75.toml",
    "plateau.toml",
    "late_centred.toml",
    "late_offset.toml",
    "default.toml",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).filter(|s| s.as_str() != "-");
    let budget: Option<usize> = arg(1).map(|s| s.parse()).transpose()?;
    let guide: Option<usize> = arg(2).map(|s| s.parse()).transpose()?;
    let trigger: Option<f64> = arg(3).map(|s| s.parse()).transpose()?;
    let kind = arg(4);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    println!(
        "{:<14} {:<19} {:>8} {:>8} {:>9} {:>4} {:>7} {:>7}  outcome",
        "scenario", "controller", "Σ cost", "worst", "triggered", "won", "max it", "max ms"
    );
    for name in SCENARIOS {
        let sc = match kind {
            None => Scenario::load(&dir.join(name))?,
            Some(k) => {
                let text = std::fs::read_to_string(dir.join(name))?
                    + &format!("\n[local_model]\nmodel = {{ kind = \"{k}\" }}\n");
                Scenario::from_str(&text, name, &dir)?
            }
        };
        let ff = sc.footholds_first;
        // The baselines as `stepwise walk --compare` runs them: with the scenario's `[global]`
        // (footholds-first tracks with the unified iLQR, its global layer included).
        let runs = [
            ("unified+global", ControllerKind::Unified, Some(true)),
            ("unified (off)", ControllerKind::Unified, Some(false)),
            (
                "footholds-first",
                ControllerKind::FootholdsFirstIlqr(ff),
                None,
            ),
            (
                "footholds-first-lqr",
                ControllerKind::FootholdsFirst(ff),
                None,
            ),
            ("unified-h1", ControllerKind::UnifiedH1, None),
            ("passive", ControllerKind::Passive, None),
        ];
        for (label, kind, on) in runs {
            let mut setup = sc.setup.clone();
            if let Some(on) = on {
                setup.settings.global.enabled = on;
            }
            if let Some(b) = budget {
                setup.settings.global.budget_iterations = b;
            }
            if let Some(g) = guide {
                setup.settings.global.guide_iterations = g;
            }
            if let Some(t) = trigger {
                setup.settings.global.trigger_cost = t;
            }
            let w = walk(&setup, &sc.ground, &kind, &mut |_| {})?;
            let total: f64 = w.steps.iter().map(|s| s.foothold_cost).sum();
            let worst = w.steps.iter().map(|s| s.foothold_cost).fold(0.0, f64::max);
            let replans: Vec<_> = w.steps.iter().filter_map(|s| s.replan.as_ref()).collect();
            let triggered = replans.iter().filter(|r| r.global.triggered).count();
            let won = replans.iter().filter(|r| r.global.won).count();
            let max_it = replans
                .iter()
                .map(|r| r.global.iterations)
                .max()
                .unwrap_or(0);
            let max_ms = replans.iter().map(|r| r.time_s).fold(0.0, f64::max) * 1e3;
            let outcome = match &w.outcome {
                WalkOutcome::Completed { steps } => format!("walked {steps}"),
                WalkOutcome::Fell { step, .. } => format!("FELL at step {step}"),
            };
            println!(
                "{:<14} {:<19} {total:8.4} {worst:8.4} {triggered:9} {won:4} {max_it:7} {max_ms:7.2}  {outcome}",
                name.trim_end_matches(".toml"),
                label
            );
        }
    }
    Ok(())
}
