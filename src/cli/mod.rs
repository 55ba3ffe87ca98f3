//! Subcommands. Each lives in its own file; this one only dispatches and
//! turns an error into one line on stderr and a non-zero exit code.

mod terrain;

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
    /// Terrain cost maps: draw (`show`) and generate (`generate`).
    Terrain(terrain::TerrainArgs),
}

pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<(), String> = match cli.command {
        Command::Terrain(args) => terrain::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
