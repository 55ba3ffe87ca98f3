//! The largest hip push each controller survives on a scenario (default: the
//! embedded default scenario), searched on a grid of magnitudes, forward and
//! backward, with the push of the scenario's first `[[pushes]]` entry
//! (step and time kept, magnitude varied). A magnitude counts as survived
//! when the walk completes every step; the reported value is the largest grid
//! magnitude below the first failure, followed by how that first failure
//! fell. Prints foothold costs at the largest push survived.
//!
//! Every controller is run with the in-step reaction off and on
//! (`[reaction] enabled`; only the unified controller reacts, so the
//! baselines must come out the same), and the unified controller also with
//! the recovery guesses off (`[walk] recovery_guesses`), so that each
//! change's effect shows separately. The scenario's other `[walk]` settings
//! (detection delay, evaluation budget) are kept.
//!
//! ```text
//! cargo run --release --example push_search -- [SCENARIO.toml] [--grid N·s]
//!     [--delay s] [--time s] [--noise a,b,c,d] [--controller unified|passive|footholds-first]
//! ```
//!
//! `--grid` the magnitude grid (default 0.25 N·s), `--delay` overrides
//! `[reaction] detection_delay`, `--time` the push's time after the impact,
//! `--noise` sets `[noise] std` (θst, θ̇st, θ̇sw [rad, rad/s], p [m]; seed:
//! the scenario's), `--controller` runs that controller only.

use stepwise::mpc::{ControllerKind, Push, SensorNoise, WalkOutcome, walk};
use stepwise::scenario::Scenario;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| -> Result<Option<&str>, String> {
        match args.iter().position(|a| a == name) {
            Some(i) => args
                .get(i + 1)
                .map(|v| Some(v.as_str()))
                .ok_or_else(|| format!("{name} needs a value")),
            None => Ok(None),
        }
    };
    let number = |name: &str| -> Result<Option<f64>, String> {
        flag(name)?
            .map(|v| v.parse::<f64>().map_err(|e| format!("{name} {v}: {e}")))
            .transpose()
    };
    let mut sc = match args.iter().find(|a| a.ends_with(".toml")) {
        Some(p) => Scenario::load(std::path::Path::new(p)),
        None => Scenario::default_scenario(),
    }
    .map_err(|e| e.to_string())?;
    let grid = number("--grid")?.unwrap_or(0.25);
    if let Some(d) = number("--delay")? {
        sc.setup.settings.reaction.detection_delay = d;
    }
    if let Some(v) = flag("--noise")? {
        let std: Vec<f64> = v
            .split(',')
            .map(|c| {
                c.trim()
                    .parse::<f64>()
                    .map_err(|e| format!("--noise {v}: {e}"))
            })
            .collect::<Result<_, _>>()?;
        let std: [f64; 4] = std
            .try_into()
            .map_err(|_| format!("--noise {v}: four values"))?;
        sc.setup.disturbances.noise = Some(SensorNoise {
            seed: sc.spec.seed,
            std,
        });
    }
    let only = flag("--controller")?;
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
    let base = Push {
        time: number("--time")?.unwrap_or(base.time),
        ..base
    };
    let r = sc.setup.settings.reaction;
    println!(
        "push at step {} t = {} s after impact; grid {grid} N·s; {} steps; \
         detection delay {} s, {} evaluations per reaction; noise {:?}",
        base.step,
        base.time,
        sc.setup.settings.steps,
        r.detection_delay,
        r.max_evaluations,
        sc.setup.disturbances.noise.map(|n| n.std)
    );
    // (controller, react_within_step, recovery_guesses)
    let runs = [
        (ControllerKind::Passive, false, true),
        (ControllerKind::Passive, true, true),
        (
            ControllerKind::FootholdsFirst(sc.footholds_first),
            false,
            true,
        ),
        (
            ControllerKind::FootholdsFirst(sc.footholds_first),
            true,
            true,
        ),
        (ControllerKind::Unified, false, false),
        (ControllerKind::Unified, false, true),
        (ControllerKind::Unified, true, false),
        (ControllerKind::Unified, true, true),
    ];
    for (kind, react, recovery) in runs
        .iter()
        .filter(|(k, _, _)| only.is_none_or(|o| o == k.name()))
    {
        let variant = format!(
            "reaction {:<3} recovery guesses {:<3}",
            if *react { "on" } else { "off" },
            if *recovery { "on" } else { "off" }
        );
        for sign in [1.0, -1.0] {
            let mut last_ok = None;
            let mut first_fail = None;
            let mut k = 0;
            loop {
                let magnitude = k as f64 * grid;
                let mut setup = sc.setup.clone();
                setup.settings.reaction.enabled = *react;
                setup.settings.reaction.recovery_guesses = *recovery;
                setup.disturbances.pushes = vec![Push {
                    impulse: sign * magnitude,
                    ..base
                }];
                let w = walk(&setup, &sc.ground, kind, &mut |_| {}).map_err(|e| e.to_string())?;
                if let WalkOutcome::Fell { step, reason, .. } = &w.outcome {
                    first_fail = Some(format!("{magnitude:.2}: step {step}, {reason}"));
                    break;
                }
                last_ok = Some((magnitude, w.summary(&setup.settings, &setup.disturbances)));
                k += 1;
                if magnitude > 40.0 {
                    break;
                }
            }
            let direction = if sign > 0.0 { "forward" } else { "backward" };
            match last_ok {
                Some((m, s)) => println!(
                    "{:<16} {variant} {direction:>8} largest survived {m:>6.2} N·s  \
                     Σ foothold cost {:>8.4}  worst {:>7.4}  recovery {:>4}  reactions {}  \
                     first fall {}",
                    kind.name(),
                    s.total_foothold_cost,
                    s.worst_foothold_cost,
                    s.recovery_steps.map_or("—".into(), |r| r.to_string()),
                    s.reactions,
                    first_fail.as_deref().unwrap_or("—"),
                ),
                None => println!(
                    "{:<16} {variant} {direction:>8} falls even without a push",
                    kind.name()
                ),
            }
        }
    }
    Ok(())
}
