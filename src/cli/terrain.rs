//! `stepwise terrain show|generate`: look at a terrain cost map and generate
//! one from a TOML spec. Outputs are written atomically (temporary file in
//! the target folder, then rename), so nothing is written on error.

use clap::{Args, Subcommand, ValueEnum};
use std::io::Write;
use std::path::{Path, PathBuf};
use stepwise::terrain::{
    Figure, LocalModelKind, LocalModelSettings, TerrainMap, TerrainSpec, image_format,
};

/// Terrain cost maps: draw them, generate them.
#[derive(Args)]
pub struct TerrainArgs {
    #[command(subcommand)]
    command: TerrainCommand,
}

#[derive(Subcommand)]
enum TerrainCommand {
    /// Draw the cost cloud, its interpolant and the local quadratics at the
    /// given footholds (the paper's Fig. 5).
    Show(ShowArgs),
    /// Generate a cost cloud (CSV `s,cost`) from a TOML terrain spec.
    Generate(GenerateArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum ModelArg {
    /// Paper eq. 14 (least-squares fit, slope 2·sign(ζ)·ψ·h, curvature 2).
    Paper,
    /// Least-squares quadratic with clamped curvature.
    Lsq,
    /// Second-order expansion of the interpolant with clamped curvature.
    Expansion,
}

#[derive(Args)]
struct ShowArgs {
    /// Terrain map: a CSV cloud (`s,cost`) or a TOML spec (`.toml`).
    #[arg(long, value_name = "FILE", required_unless_present = "scenario")]
    map: Option<PathBuf>,
    /// Instead of --map: a scenario file's terrain (every timed update
    /// applied) and its perception window (from the first foothold, or the
    /// map start; --window overrides it).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["map", "at_step"])]
    scenario: Option<PathBuf>,
    /// Footholds at which to draw the local quadratics [m], comma-separated.
    #[arg(
        long,
        value_name = "P1,P2,..",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    footholds: Vec<f64>,
    /// Output figure; the format follows the extension (.svg or .png).
    #[arg(long, value_name = "FIG.svg|FIG.png")]
    out: PathBuf,
    /// Local model kind.
    #[arg(long, value_enum, default_value = "paper")]
    model: ModelArg,
    /// Slope amplification ψ of eq. 14.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    psi: f64,
    /// Nominal step length [m].
    #[arg(long, default_value_t = 0.535, allow_hyphen_values = true)]
    step_length: f64,
    /// Fit half-width as a fraction of the nominal step length.
    #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
    fit_fraction: f64,
    /// Shade a perception window of this look-ahead [m] from the first
    /// foothold (or the map start).
    #[arg(long, value_name = "METRES", allow_hyphen_values = true)]
    window: Option<f64>,
    /// First position drawn [m] (default: the map's first point).
    #[arg(long, allow_hyphen_values = true)]
    from: Option<f64>,
    /// Last position drawn [m] (default: the map's last point).
    #[arg(long, allow_hyphen_values = true)]
    to: Option<f64>,
    /// Figure title (default: the map's file name).
    #[arg(long)]
    title: Option<String>,
    /// Draw the map known at this MPC step (a TOML spec's timed updates).
    #[arg(long, value_name = "N")]
    at_step: Option<usize>,
}

#[derive(Args)]
struct GenerateArgs {
    /// TOML terrain spec.
    #[arg(long, value_name = "FILE.toml")]
    spec: PathBuf,
    /// Output CSV (`s,cost`).
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
    /// Apply the spec's timed updates up to this MPC step.
    #[arg(long, value_name = "N")]
    at_step: Option<usize>,
    /// Also write the spec's height profile `[heights]` (CSV `s,height`).
    #[arg(long, value_name = "FILE.csv")]
    heights_out: Option<PathBuf>,
}

pub fn run(args: TerrainArgs) -> Result<(), String> {
    match args.command {
        TerrainCommand::Show(a) => show(a),
        TerrainCommand::Generate(a) => generate(a),
    }
}

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

fn load_map(path: &Path, at_step: Option<usize>) -> Result<TerrainMap, String> {
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    match (is_toml, at_step) {
        (true, None) => {
            let spec = TerrainSpec::load(path).map_err(|e| e.to_string())?;
            spec.build(folder_of(path)).map_err(|e| e.to_string())
        }
        (true, Some(step)) => {
            let spec = TerrainSpec::load(path).map_err(|e| e.to_string())?;
            let timeline = spec.timeline(folder_of(path)).map_err(|e| e.to_string())?;
            Ok(timeline.at_step(step).clone())
        }
        (false, None) => TerrainMap::from_csv_path(path).map_err(|e| e.to_string()),
        (false, Some(step)) => Err(format!(
            "--at-step {step}: timed updates need a TOML spec, {} is a CSV cloud",
            path.display()
        )),
    }
}

fn show(a: ShowArgs) -> Result<(), String> {
    let format = image_format(&a.out).map_err(|e| e.to_string())?;
    let (map, scenario_window, source, heights) = match (&a.scenario, &a.map) {
        (Some(path), _) => {
            let sc = stepwise::scenario::Scenario::load(path).map_err(|e| e.to_string())?;
            let window = sc.ground.window().copied();
            let heights = sc.setup.plant.model().heights().cloned();
            (sc.ground.truth().clone(), window, path.clone(), heights)
        }
        (None, Some(path)) => (
            load_map(path, a.at_step)?,
            None,
            path.clone(),
            load_heights(path)?,
        ),
        (None, None) => return Err("terrain show: give --map FILE or --scenario FILE".into()),
    };
    let model = match a.model {
        ModelArg::Paper => LocalModelKind::PaperEq14 { psi: a.psi },
        ModelArg::Lsq => LocalModelKind::ClampedLeastSquares,
        ModelArg::Expansion => LocalModelKind::ClampedExpansion,
    };
    let settings = LocalModelSettings {
        model,
        nominal_step: a.step_length,
        fit_fraction: a.fit_fraction,
        ..LocalModelSettings::default()
    };
    settings.validate().map_err(|e| match e {
        stepwise::terrain::TerrainError::InvalidParameter {
            field,
            value,
            reason,
        } => {
            let flag = match field.as_str() {
                "nominal_step" => "--step-length",
                "fit_fraction" => "--fit-fraction",
                "psi" => "--psi",
                other => other,
            };
            format!("{flag} {value}: {reason}")
        }
        other => other.to_string(),
    })?;
    if let Some(p) = a.footholds.iter().find(|p| !p.is_finite()) {
        return Err(format!("--footholds: {p} is not a finite position"));
    }
    let (lo, hi) = map.range();
    let range = match (a.from, a.to) {
        (None, None) => None,
        (f, t) => {
            let (f, t) = (f.unwrap_or(lo), t.unwrap_or(hi));
            if !(f.is_finite() && t.is_finite() && t > f) {
                return Err(format!(
                    "--from {f} / --to {t}: need finite values with from < to"
                ));
            }
            Some((f, t))
        }
    };
    let window = match a.window {
        None => scenario_window.map(|w| w.bounds(a.footholds.first().copied().unwrap_or(lo))),
        Some(l) if l.is_finite() && l > 0.0 => {
            let start = a.footholds.first().copied().unwrap_or(lo);
            Some((start, start + l))
        }
        Some(l) => return Err(format!("--window {l}: must be a finite look-ahead > 0 m")),
    };
    let mut fig = Figure::new(&map, &a.footholds, settings);
    fig.heights = heights.as_ref();
    fig.window = window;
    fig.range = range;
    fig.title = a.title.unwrap_or_else(|| {
        source
            .file_name()
            .map(|n| format!("Terrain cost: {}", n.to_string_lossy()))
            .unwrap_or_else(|| "Terrain cost".into())
    });
    let bytes = fig.render(format).map_err(|e| e.to_string())?;
    write_atomically(&a.out, |f| f.write_all(&bytes))?;
    let (x0, x1) = range.unwrap_or((lo, hi));
    let off: Vec<String> = a
        .footholds
        .iter()
        .filter(|&&p| p < x0 || p > x1)
        .map(|p| p.to_string())
        .collect();
    println!(
        "wrote {} ({} bytes): {} map points{}, {} of {} footholds drawn",
        a.out.display(),
        bytes.len(),
        map.len(),
        heights
            .as_ref()
            .map_or(String::new(), |h| format!(", {} height points", h.len())),
        a.footholds.len() - off.len(),
        a.footholds.len()
    );
    if !off.is_empty() {
        println!(
            "footholds outside the drawn range [{x0}, {x1}] m, not drawn: {}",
            off.join(", ")
        );
    }
    Ok(())
}

fn generate(a: GenerateArgs) -> Result<(), String> {
    let spec = TerrainSpec::load(&a.spec).map_err(|e| e.to_string())?;
    let base_dir = folder_of(&a.spec);
    let map = match a.at_step {
        None => spec.build(base_dir).map_err(|e| e.to_string())?,
        Some(step) => spec
            .timeline(base_dir)
            .map_err(|e| e.to_string())?
            .at_step(step)
            .clone(),
    };
    // Built before anything is written: an error in [heights] leaves no file.
    let heights = match &a.heights_out {
        Some(out) => match spec.build_heights(base_dir).map_err(|e| e.to_string())? {
            Some(h) => Some((out, h)),
            None => {
                return Err(format!(
                    "--heights-out {}: {} has no [heights] table",
                    out.display(),
                    a.spec.display()
                ));
            }
        },
        None => None,
    };
    write_atomically(&a.out, |f| map.write_csv(std::io::BufWriter::new(f)))?;
    let (lo, hi) = map.range();
    println!(
        "wrote {} ({} points, s from {lo} to {hi} m, {} bytes)",
        a.out.display(),
        map.len(),
        std::fs::metadata(&a.out).map_or(0, |m| m.len())
    );
    if let Some((out, h)) = heights {
        write_atomically(out, |f| h.write_csv(std::io::BufWriter::new(f)))?;
        let (lo, hi) = h.range();
        println!(
            "wrote {} ({} height points, s from {lo} to {hi} m, {} bytes)",
            out.display(),
            h.len(),
            std::fs::metadata(out).map_or(0, |m| m.len())
        );
    }
    Ok(())
}

/// A TOML spec's height profile, if it has `[heights]` (a CSV cloud has none).
fn load_heights(path: &Path) -> Result<Option<stepwise::terrain::Heights>, String> {
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        return Ok(None);
    }
    let spec = TerrainSpec::load(path).map_err(|e| e.to_string())?;
    spec.build_heights(folder_of(path))
        .map_err(|e| e.to_string())
}

/// Write through a temporary file in the target's folder, then rename.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> Result<(), String> {
    let shown = path.display();
    let mut tmp = tempfile::Builder::new()
        .prefix(".stepwise-")
        .suffix(".tmp")
        .tempfile_in(folder_of(path))
        .map_err(|e| format!("{shown}: cannot create a file in its folder: {e}"))?;
    // A temporary file is private (0600); the output is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(|e| format!("{shown}: {e}"))?;
    }
    write(tmp.as_file_mut()).map_err(|e| format!("{shown}: {e}"))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| format!("{shown}: {e}"))?;
    tmp.persist(path)
        .map_err(|e| format!("{shown}: {}", e.error))?;
    Ok(())
}
