//! The largest hip push each controller survives on a scenario (default: the
//! embedded default scenario), searched on a grid of magnitudes, forward and
//! backward, with the push of the scenario's first `[[pushes]]` entry
//! (step and time kept, magnitude varied). A magnitude counts as survived
//! when the walk completes every step; the reported value is the largest grid
//! magnitude below the first failure. Prints foothold costs at that push.
//!
//! `cargo run --release --example push_search [-- SCENARIO.toml [STEP_NS]]`

use stepwise::mpc::{ControllerKind, Push, WalkOutcome, walk};
use stepwise::scenario::Scenario;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let sc = match args.get(1) {
        Some(p) => Scenario::load(std::path::Path::new(p)),
        None => Scenario::default_scenario(),
    }
    .map_err(|e| e.to_string())?;
    let grid: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.25);
    let base = sc
        .setup
        .disturbances
        .pushes
        .first()
        .copied()
        .unwrap_or(Push {
            step: 6,
            time: 0.25,
            impulse: 1.0,
            vertical: 0.0,
        });
    println!(
        "push at step {} t = {} s after impact; grid {grid} N·s; {} steps",
        base.step, base.time, sc.setup.settings.steps
    );
    let kinds = [
        ControllerKind::Passive,
        ControllerKind::FootholdsFirst(sc.footholds_first),
        ControllerKind::Unified,
    ];
    for kind in &kinds {
        for sign in [1.0, -1.0] {
            let mut last_ok = None;
            let mut k = 0;
            loop {
                let magnitude = k as f64 * grid;
                let mut setup = sc.setup.clone();
                setup.disturbances.pushes = vec![Push {
                    impulse: sign * magnitude,
                    ..base
                }];
                let w = walk(&setup, &sc.ground, kind, &mut |_| {}).map_err(|e| e.to_string())?;
                if !matches!(w.outcome, WalkOutcome::Completed { .. }) {
                    break;
                }
                last_ok = Some((magnitude, w.summary(&setup.settings, &setup.disturbances)));
                k += 1;
                if magnitude > 40.0 {
                    break;
                }
            }
            match last_ok {
                Some((m, s)) => println!(
                    "{:<16} {:>8} largest survived {:>6.2} N·s  Σ foothold cost {:>8.4}  worst {:>7.4}  recovery {:>4}",
                    kind.name(),
                    if sign > 0.0 { "forward" } else { "backward" },
                    m,
                    s.total_foothold_cost,
                    s.worst_foothold_cost,
                    s.recovery_steps.map_or("—".into(), |r| r.to_string())
                ),
                None => println!("{:<16} falls even without a push", kind.name()),
            }
        }
    }
    Ok(())
}
