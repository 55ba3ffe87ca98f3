//! Subcommands. Each lives in its own file; this one only dispatches and
//! turns an error into one line on stderr and a non-zero exit code.

mod gait;
mod paper;
mod plan;
mod slip;
mod sweep;
mod terrain;
mod util;
mod walk;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "stepwise",
    version,
    about = "Plan and control a legged robot one footstep at a time"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The passive gait: fixed point of the return map, period, eigenvalues.
    FixedPoint(gait::FixedPointArgs),
    /// One step of the return map from a pre-impact section state.
    Step(gait::StepArgs),
    /// Several steps with fixed controls: continuous trajectory and per-step table as CSV.
    Simulate(gait::SimulateArgs),
    /// Jacobians (A, B) of the return map by one or all four linearisers; --bench times them.
    Linearize(gait::LinearizeArgs),
    /// Regenerate the paper's experiments (Table I, Fig. 5, 7, 8) as figures and a Markdown summary.
    Paper(paper::PaperArgs),
    /// Terrain cost maps: draw (`show`) and generate (`generate`).
    Terrain(terrain::TerrainArgs),
    /// Walk a scenario with the unified MPC (and, with --compare, the baselines).
    Walk(walk::WalkArgs),
    /// One open-loop plan (the paper's 10-step experiment, Fig. 7-8).
    Plan(plan::PlanArgs),
    /// Batch runs: a scenario × variations × controllers (or push-limit searches), one CSV row each.
    Sweep(sweep::SweepArgs),
}

/// A reader that closes our standard output early (`stepwise … | head`)
/// makes `println!` panic; end with one line and exit 1 instead of a
/// backtrace (what was asked for may not have been written in full).
fn exit_quietly_on_a_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            eprintln!("error: standard output was closed before stepwise finished writing to it");
            std::process::exit(1);
        }
        default(info);
    }));
}

pub fn run() -> ExitCode {
    exit_quietly_on_a_closed_stdout();
    let cli = Cli::parse();
    let result: Result<(), String> = match cli.command {
        Command::FixedPoint(args) => gait::fixed_point(args),
        Command::Step(args) => gait::step(args),
        Command::Simulate(args) => gait::simulate_cmd(args),
        Command::Linearize(args) => gait::linearize(args),
        Command::Paper(args) => paper::run(args),
        Command::Terrain(args) => terrain::run(args),
        Command::Walk(args) => walk::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Sweep(args) => sweep::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
