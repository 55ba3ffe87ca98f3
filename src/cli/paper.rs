//! `stepwise paper --out DIR`: the paper's experiments regenerated, figures
//! and a Markdown summary with our numbers beside the paper's.

use clap::Args;
use std::path::{Path, PathBuf};
use stepwise::gait::Walker;
use stepwise::output::write_atomic;
use stepwise::paper::table_i;

#[derive(Args, Debug)]
pub struct PaperArgs {
    /// Output directory.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
    /// Repetitions per method for the Table I timings.
    #[arg(long, default_value_t = 200)]
    repeat: usize,
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), String> {
    let path = dir.join(name);
    write_atomic(&path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

pub fn run(args: PaperArgs) -> Result<(), String> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let walker = Walker::default_walker().map_err(|e| e.to_string())?;
    let table = table_i(&walker, args.repeat).map_err(|e| e.to_string())?;
    let json = serde_json::to_string_pretty(&table).map_err(|e| e.to_string())?;
    write(&args.out, "table_i.json", json.as_bytes())?;
    let mut summary = String::from(
        "# The paper's experiments, regenerated\n\n## Table I — linearisers of the return map\n\n",
    );
    summary.push_str(&table.markdown());
    write(&args.out, "summary.md", summary.as_bytes())?;
    print!("{summary}");
    println!("\nwrote {}", args.out.display());
    Ok(())
}
