//! `stepwise sweep SPEC.toml [--out DIR] [--jobs N] [--shard I/N] [--resume]
//! [--set KEY=VALUE]... [--controllers A,B]`
//! and `stepwise sweep merge DIR... --out DIR`.
//!
//! Every finished episode is written at once, atomically, to
//! `DIR/episodes/NNNNNN.json` (so an interrupted sweep keeps it and
//! `--resume` skips it); at the end the rows are joined in index order into
//! `sweep.csv` (byte-identical for any `--jobs` and any sharding),
//! `timings.csv` (wall times), `summary.md`, the heatmaps and `report.html`.
//! `sweep.json` (the manifest: spec hash, episode count, columns) lets merge
//! and resume check that results belong together.

use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use stepwise::output::write_atomic;
use stepwise::sweep::{EpisodeResult, Manifest, Overrides, SweepPlan, outputs, run_episode};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// The sweep spec (TOML; `docs/sweep.md`).
    spec: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Episodes run at once. Default: one per core.
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only shard I of N (0-based): the episodes whose index is I mod N.
    #[arg(long)]
    shard: Option<String>,
    /// Keep the finished episodes in --out and run only the rest.
    #[arg(long)]
    resume: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Set a scenario key on every episode, after the spec's `[set]` (repeatable):
    /// `--set cost.foothold_spread=0.01`. The value is read as TOML, else as a string.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Run these controllers instead of the spec's (comma-separated).
    #[arg(long, value_delimiter = ',')]
    controllers: Option<Vec<String>>,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the episodes of sharded runs (each DIR one shard's --out) into one sweep.
    Merge {
        /// The shards' output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder of the merged sweep.
        #[arg(long)]
        out: PathBuf,
    },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard {s}: expected I/N with 0 <= I < N <= 100000");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n) = (
        i.trim().parse::<usize>().map_err(|_| bad())?,
        n.trim().parse::<usize>().map_err(|_| bad())?,
    );
    if n == 0 || i >= n || n > 100_000 {
        return Err(bad());
    }
    Ok((i, n))
}

fn read_manifest(dir: &Path) -> Result<Option<Manifest>, String> {
    let path = dir.join("sweep.json");
    if !path.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(&path).map_err(io(&path))?;
    serde_json::from_slice(&bytes)
        .map(Some)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The finished episodes in `dir/episodes`, by index.
fn read_episodes(dir: &Path) -> Result<Vec<EpisodeResult>, String> {
    let folder = dir.join("episodes");
    if !folder.exists() {
        return Ok(Vec::new());
    }
    let mut rows = Vec::new();
    for entry in std::fs::read_dir(&folder).map_err(io(&folder))? {
        let path = entry.map_err(io(&folder))?.path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let bytes = std::fs::read(&path).map_err(io(&path))?;
        let row: EpisodeResult =
            serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        rows.push(row);
    }
    rows.sort_by_key(|r| r.index);
    Ok(rows)
}

fn write_all(out: &Path, m: &Manifest, rows: &[EpisodeResult]) -> Result<(), String> {
    let o = outputs(m, rows)?;
    let write = |name: &str, bytes: &[u8]| {
        let path = out.join(name);
        write_atomic(&path, bytes).map_err(io(&path))
    };
    write("sweep.csv", &o.csv)?;
    write("timings.csv", &o.timings)?;
    write("summary.md", o.summary.as_bytes())?;
    for (name, bytes) in &o.figures {
        write(name, bytes)?;
    }
    write("report.html", o.html.as_bytes())?;
    Ok(())
}

pub fn run(args: SweepArgs) -> Result<(), String> {
    if let Some(SweepCommand::Merge { dirs, out }) = args.command {
        return merge(&dirs, &out);
    }
    let spec = args
        .spec
        .ok_or("sweep needs a SPEC.toml (or `sweep merge DIR... --out DIR`)")?;
    let overrides = Overrides {
        set: args
            .set
            .iter()
            .map(|s| stepwise::overrides::parse(s))
            .collect::<Result<_, _>>()?,
        controllers: args.controllers,
    };
    let plan = SweepPlan::load_with(&spec, &overrides).map_err(|e| e.to_string())?;
    let (shard, shards) = args
        .shard
        .as_deref()
        .map(parse_shard)
        .transpose()?
        .unwrap_or((0, 1));
    let jobs = match args.jobs {
        Some(0) | Some(1025..) => {
            return Err(format!(
                "--jobs {}: must be in 1..=1024",
                args.jobs.unwrap_or(0)
            ));
        }
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let manifest = Manifest::of(&plan);
    let out = &args.out;
    let episodes_dir = out.join("episodes");
    std::fs::create_dir_all(&episodes_dir).map_err(io(&episodes_dir))?;
    let done = read_episodes(out)?;
    if !done.is_empty() && !args.resume {
        return Err(format!(
            "{} already holds {} finished episodes: pass --resume to keep them, or choose another --out",
            out.display(),
            done.len()
        ));
    }
    if let Some(old) = read_manifest(out)?
        && old.hash != manifest.hash
    {
        return Err(format!(
            "{}: holds sweep {} (spec hash {}), not this spec (hash {}): choose another --out",
            out.display(),
            old.name,
            old.hash,
            manifest.hash
        ));
    }
    let manifest_bytes = serde_json::to_vec_pretty(&manifest).map_err(|e| e.to_string())?;
    write_atomic(&out.join("sweep.json"), &manifest_bytes).map_err(io(out))?;
    let mine: Vec<usize> = (0..plan.episodes.len())
        .filter(|i| i % shards == shard)
        .collect();
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|i| done.binary_search_by_key(i, |r| r.index).is_err())
        .collect();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b =
            ProgressBar::with_draw_target(Some(todo.len() as u64), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} episodes, {elapsed} elapsed, ETA {eta}",
            )
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
        );
        b.set_prefix(plan.spec.name.clone());
        b
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| e.to_string())?;
    let written: Result<Vec<()>, String> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                let row = run_episode(&plan, i);
                let path = episodes_dir.join(format!("{i:06}.json"));
                let bytes = serde_json::to_vec(&row).map_err(|e| e.to_string())?;
                write_atomic(&path, &bytes).map_err(io(&path))?;
                bar.inc(1);
                Ok(())
            })
            .collect()
    });
    bar.finish_and_clear();
    written?;
    let rows: Vec<EpisodeResult> = read_episodes(out)?
        .into_iter()
        .filter(|r| r.index % shards == shard)
        .collect();
    write_all(out, &manifest, &rows)?;
    println!(
        "{} episodes ({} run now, {} kept) of {}; wrote {}/{{sweep,timings}}.csv, summary.md, report.html",
        rows.len(),
        todo.len(),
        rows.len() - todo.len(),
        plan.episodes.len(),
        out.display()
    );
    Ok(())
}

/// Whether `a` and `b` are one folder (both must exist to be told apart from a new one).
fn same_folder(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

fn merge(dirs: &[PathBuf], out: &Path) -> Result<(), String> {
    // The merged files beside one input's own episodes would not match them.
    if let Some(d) = dirs.iter().find(|d| same_folder(d, out)) {
        return Err(format!(
            "--out {}: is the input folder {}: choose a new folder for the merged sweep",
            out.display(),
            d.display()
        ));
    }
    let kept = read_episodes(out)?;
    if !kept.is_empty() {
        return Err(format!(
            "--out {}: already holds {} finished episodes of a sweep: choose a new folder for the merged sweep",
            out.display(),
            kept.len()
        ));
    }
    let mut manifest: Option<Manifest> = None;
    // Each row with the folder it came from.
    let mut rows: Vec<(EpisodeResult, &Path)> = Vec::new();
    for d in dirs {
        let m = read_manifest(d)?.ok_or_else(|| format!("{}: no sweep.json", d.display()))?;
        if let Some(first) = &manifest
            && first.hash != m.hash
        {
            return Err(format!(
                "{}: spec hash {} differs from the first folder's {}",
                d.display(),
                m.hash,
                first.hash
            ));
        }
        manifest.get_or_insert(m);
        rows.extend(read_episodes(d)?.into_iter().map(|r| (r, d.as_path())));
    }
    let m = manifest.ok_or("sweep merge needs at least one folder")?;
    rows.sort_by_key(|(r, _)| r.index);
    // An episode run twice (a retried shard) is kept once; its wall times may differ.
    if let Some(w) = rows
        .windows(2)
        .find(|w| w[0].0.index == w[1].0.index && !w[0].0.same_result(&w[1].0))
    {
        return Err(format!(
            "episode {} appears twice with different results ({} and {})",
            w[0].0.index,
            w[0].1.display(),
            w[1].1.display()
        ));
    }
    let mut rows: Vec<EpisodeResult> = rows.into_iter().map(|(r, _)| r).collect();
    rows.dedup_by_key(|r| r.index);
    if let Some(r) = rows.iter().find(|r| r.index >= m.episodes) {
        return Err(format!(
            "episode {} is not one of the sweep's {} episodes",
            r.index, m.episodes
        ));
    }
    if rows.len() != m.episodes {
        let missing = m.episodes - rows.len().min(m.episodes);
        return Err(format!(
            "{missing} of {} episodes missing from the folders given",
            m.episodes
        ));
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let bytes = serde_json::to_vec_pretty(&m).map_err(|e| e.to_string())?;
    write_atomic(&out.join("sweep.json"), &bytes).map_err(io(out))?;
    write_all(out, &m, &rows)?;
    println!(
        "merged {} episodes from {} folders into {}",
        rows.len(),
        dirs.len(),
        out.display()
    );
    Ok(())
}
