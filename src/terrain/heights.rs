//! Terrain heights (issue 13): the ground's height profile `h(s)` the walker
//! stands on, beside the foothold cost.
//!
//! Symbols and units: `s` ground distance along the nominal ramp, the same
//! `s` as the cost map [m]; `h(s)` height normal to the nominal ramp,
//! positive away from it (up) [m]; `h′ = dh/ds` [–], `h″` [1/m]. Feature
//! parameters: `rise` (signed stair height, negative = down), `run` (tread
//! length), `riser` (width over which a riser rises), `center`, `width`
//! (Gaussian standard deviation of a bump), `at`, `blend` [m]; `slope` (change
//! of `dh/ds` at a slope change) [–]; `std` (standard deviation of random
//! ground) and `correlation` (its correlation length `ℓ`) [m].
//!
//! Sources (TOML `[terrain.heights]`, exclusive):
//! - `csv = "FILE"`: columns `s,height` [m] (order free, `#` comments);
//! - `[[terrain.heights.features]]`, summed on the sample grid
//!   `start..=end` every `spacing` (defaults: the cost grid's extent, 2.5 mm):
//!
//! | kind | `h(s)` |
//! | --- | --- |
//! | `stairs` | `rise · Σ_{k<count} q((s − start − k·run)/riser)`, `q` the quintic smootherstep |
//! | `slope_change` | `slope · r(s − at)`, `r` the C¹ ramp: 0, `(d + b/2)²/(2b)` on `|d| < b/2`, `d` after (`b = blend`) |
//! | `bump` | `height · exp(−½ ((s − center)/width)²)` |
//! | `random` | `std · taper(s) · Z(s)/σ̂`, `Z(s) = Σ_k cos(ω_k s + φ_k)` over `modes` random Fourier modes |
//!
//! Random ground: `ω_k ~ N(0, 1/ℓ²)`, `φ_k ~ U[0, 2π)` drawn in order from
//! `ChaCha8Rng::seed_from_u64(seed)` (normals by Box–Muller), so `Z` has
//! the squared-exponential covariance `exp(−d²/(2ℓ²))` in expectation; `σ̂`
//! is `Z`'s sample standard deviation on the grid points of `[start, end]`,
//! so the generated ground has exactly the standard deviation `std` there
//! before the taper (one correlation length at each end, smootherstep).
//! Same seed → same bytes.
//!
//! The profile between the points is the PCHIP interpolant of
//! `terrain/interp.rs` (C¹, no overshoot, exact `h′`, `h″`), constant beyond
//! them (`h′ = 0`). Sizes are bounded before any work: at most
//! [`MAX_HEIGHT_POINTS`] points, [`MAX_MODES`] modes, [`MAX_STAIRS`] stairs.

use super::interp::Pchip;
use super::map::{read_two_columns, sort_and_merge};
use super::{TerrainError, finite, positive};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use serde::Deserialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Most points a height profile may have (grid or CSV).
pub const MAX_HEIGHT_POINTS: usize = 2_000_000;
/// Most Fourier modes of random ground.
pub const MAX_MODES: usize = 4096;
/// Most stairs of one `stairs` feature.
pub const MAX_STAIRS: usize = 100_000;

/// `[terrain.heights]` as it appears in TOML. Unknown keys are errors.
///
/// ```toml
/// [terrain.heights]
/// spacing = 0.0025
///
/// [[terrain.heights.features]]
/// kind = "stairs"
/// start = 2.0
/// rise = -0.03
/// run = 1.6
/// ```
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightsSpec {
    /// A CSV profile `s,height` (relative to the spec's folder). Exclusive
    /// with `features`.
    pub csv: Option<PathBuf>,
    /// First sample position of the features' grid [m]. Default: the cost
    /// map's first position.
    pub start: Option<f64>,
    /// Last sample position [m]. Default: the cost map's last position.
    pub end: Option<f64>,
    /// Sample spacing [m], > 0. Default 0.0025.
    pub spacing: Option<f64>,
    /// Height features, summed.
    #[serde(default)]
    pub features: Vec<HeightFeature>,
}

/// One additive height feature (TOML: a table with `kind = "..."`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum HeightFeature {
    /// Stairs: `count` risers of `rise` every `run`, the first at `start`.
    Stairs {
        /// Position of the first riser [m].
        start: f64,
        /// Signed riser height [m] (negative: stairs down).
        rise: f64,
        /// Tread length, riser to riser [m], > riser.
        run: f64,
        /// Number of risers (≤ 100 000). Default: up to the grid's end.
        count: Option<usize>,
        /// Width of a riser [m], > 0. Default 0.01.
        #[serde(default = "default_riser")]
        riser: f64,
    },
    /// A change of the ground's slope `dh/ds` by `slope` at `at`.
    SlopeChange {
        /// Position of the change [m].
        at: f64,
        /// Change of `dh/ds` [–] (negative: steeper downhill).
        slope: f64,
        /// Length over which the slope blends [m], > 0. Default 0.05.
        #[serde(default = "default_blend")]
        blend: f64,
    },
    /// A Gaussian bump (negative `height`: a dip).
    Bump {
        /// Centre [m].
        center: f64,
        /// Standard deviation [m], > 0.
        width: f64,
        /// Peak height [m].
        height: f64,
    },
    /// Smooth random ground of standard deviation `std` and correlation
    /// length `correlation`.
    Random {
        /// RNG seed.
        seed: u64,
        /// Standard deviation [m], ≥ 0.
        std: f64,
        /// Correlation length `ℓ` [m], > 0.
        correlation: f64,
        /// Start of the rough stretch [m]. Default: the grid's start.
        start: Option<f64>,
        /// End of the rough stretch [m]. Default: the grid's end.
        end: Option<f64>,
        /// Fourier modes (1..=4096). Default 64.
        #[serde(default = "default_modes")]
        modes: usize,
    },
}

fn default_riser() -> f64 {
    0.01
}
fn default_blend() -> f64 {
    0.05
}
fn default_modes() -> usize {
    64
}

/// The quintic smootherstep `f³(6f² − 15f + 10)` on `[0, 1]`, clamped (C²).
fn smootherstep(f: f64) -> f64 {
    let f = f.clamp(0.0, 1.0);
    f * f * f * (f * (6.0 * f - 15.0) + 10.0)
}

/// A feature ready to evaluate on the grid.
enum Compiled {
    Stairs {
        start: f64,
        rise: f64,
        run: f64,
        count: usize,
        riser: f64,
    },
    SlopeChange {
        at: f64,
        slope: f64,
        blend: f64,
    },
    Bump {
        center: f64,
        width: f64,
        height: f64,
    },
    Random {
        /// `(ω_k, φ_k)`.
        modes: Vec<(f64, f64)>,
        scale: f64,
        start: f64,
        end: f64,
        correlation: f64,
    },
}

/// `Σ_k cos(ω_k s + φ_k)`.
fn fourier(modes: &[(f64, f64)], s: f64) -> f64 {
    modes.iter().map(|&(w, phi)| (w * s + phi).cos()).sum()
}

impl Compiled {
    fn eval(&self, s: f64) -> f64 {
        match *self {
            Compiled::Stairs {
                start,
                rise,
                run,
                count,
                riser,
            } => {
                // Only the risers at or before `s` contribute; the ones
                // fully behind count `rise` each.
                let d = s - start;
                if d <= 0.0 || count == 0 {
                    return 0.0;
                }
                let k = ((d / run).floor() as usize).min(count - 1);
                rise * (k as f64 + smootherstep((d - k as f64 * run) / riser))
            }
            Compiled::SlopeChange { at, slope, blend } => {
                let d = s - at;
                let half = 0.5 * blend;
                slope
                    * if d <= -half {
                        0.0
                    } else if d >= half {
                        d
                    } else {
                        (d + half) * (d + half) / (2.0 * blend)
                    }
            }
            Compiled::Bump {
                center,
                width,
                height,
            } => {
                let u = (s - center) / width;
                height * (-0.5 * u * u).exp()
            }
            Compiled::Random {
                ref modes,
                scale,
                start,
                end,
                correlation,
            } => {
                if !(s >= start && s <= end) {
                    return 0.0;
                }
                let taper =
                    smootherstep((s - start) / correlation) * smootherstep((end - s) / correlation);
                scale * taper * fourier(modes, s)
            }
        }
    }
}

impl HeightFeature {
    /// Validate and prepare; `at` names the feature (`"heights.features[2]."`),
    /// `grid` is the sample grid (for defaults and the random ground's scale).
    fn compile(&self, at: &str, grid: &[f64]) -> Result<Compiled, TerrainError> {
        let f = |name: &str| format!("{at}{name}");
        let (lo, hi) = (grid[0], grid[grid.len() - 1]);
        Ok(match *self {
            HeightFeature::Stairs {
                start,
                rise,
                run,
                count,
                riser,
            } => {
                finite(&f("start"), start)?;
                finite(&f("rise"), rise)?;
                positive(&f("riser"), riser)?;
                positive(&f("run"), run)?;
                if run <= riser {
                    return Err(TerrainError::param(f("run"), run, "must exceed riser"));
                }
                let until_end = ((hi - start) / run).ceil().max(0.0);
                let count = match count {
                    Some(c) => c,
                    None if until_end <= MAX_STAIRS as f64 => until_end as usize,
                    None => MAX_STAIRS + 1,
                };
                if count > MAX_STAIRS {
                    return Err(TerrainError::param(
                        f("count"),
                        count as f64,
                        "must be at most 100 000 stairs",
                    ));
                }
                Compiled::Stairs {
                    start,
                    rise,
                    run,
                    count,
                    riser,
                }
            }
            HeightFeature::SlopeChange {
                at: s0,
                slope,
                blend,
            } => {
                finite(&f("at"), s0)?;
                finite(&f("slope"), slope)?;
                positive(&f("blend"), blend)?;
                Compiled::SlopeChange {
                    at: s0,
                    slope,
                    blend,
                }
            }
            HeightFeature::Bump {
                center,
                width,
                height,
            } => {
                finite(&f("center"), center)?;
                positive(&f("width"), width)?;
                finite(&f("height"), height)?;
                Compiled::Bump {
                    center,
                    width,
                    height,
                }
            }
            HeightFeature::Random {
                seed,
                std,
                correlation,
                start,
                end,
                modes,
            } => {
                if !(std.is_finite() && std >= 0.0) {
                    return Err(TerrainError::param(
                        f("std"),
                        std,
                        "must be a finite number >= 0",
                    ));
                }
                positive(&f("correlation"), correlation)?;
                if !(1..=MAX_MODES).contains(&modes) {
                    return Err(TerrainError::param(
                        f("modes"),
                        modes as f64,
                        "must lie in 1..=4096",
                    ));
                }
                let start = start.unwrap_or(lo);
                let end = end.unwrap_or(hi);
                finite(&f("start"), start)?;
                finite(&f("end"), end)?;
                if end < start {
                    return Err(TerrainError::param(f("end"), end, "must be at least start"));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut uniform =
                    || ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
                let table: Vec<(f64, f64)> = (0..modes)
                    .map(|_| {
                        let (u1, u2, u3) = (uniform(), uniform(), uniform());
                        // Box–Muller: a standard normal from two uniforms in (0, 1).
                        let normal = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                        (normal / correlation, std::f64::consts::TAU * u3)
                    })
                    .collect();
                // The sample standard deviation on the stretch's grid points.
                let (mut n, mut sum, mut sum2) = (0.0, 0.0, 0.0);
                for &s in grid.iter().filter(|&&s| s >= start && s <= end) {
                    let z = fourier(&table, s);
                    n += 1.0;
                    sum += z;
                    sum2 += z * z;
                }
                let var = if n > 1.0 {
                    (sum2 - sum * sum / n) / (n - 1.0)
                } else {
                    0.0
                };
                let scale = if var > 0.0 { std / var.sqrt() } else { 0.0 };
                Compiled::Random {
                    modes: table,
                    scale,
                    start,
                    end,
                    correlation,
                }
            }
        })
    }
}

/// Default `heights.spacing` [m].
const DEFAULT_SPACING: f64 = 0.0025;

impl HeightFeature {
    /// The feature on the grid `grid` of spacing `spacing`: each of its
    /// widths (a riser, a blend, a bump's σ, a correlation length) at least
    /// the spacing, and, when the user gave `heights.start` (`start_given`)
    /// or `heights.end` (`end_given`), the feature inside the grid (the
    /// profile is constant beyond it, so a part outside would be lost).
    fn check_on_grid(
        &self,
        k: usize,
        grid: &[f64],
        spacing: f64,
        start_given: bool,
        end_given: bool,
    ) -> Result<(), TerrainError> {
        let at = format!("heights.features[{k}].");
        let (lo, hi) = (grid[0], grid[grid.len() - 1]);
        let (field, width) = match *self {
            HeightFeature::Stairs { riser, .. } => ("riser", riser),
            HeightFeature::SlopeChange { blend, .. } => ("blend", blend),
            HeightFeature::Bump { width, .. } => ("width", width),
            HeightFeature::Random { correlation, .. } => ("correlation", correlation),
        };
        if grid.len() > 1 && width < spacing {
            return Err(TerrainError::TooNarrow {
                at,
                field,
                value: width,
                spacing: format!("heights.spacing = {}", super::fmt_spacing(spacing)),
            });
        }
        // (field, value, where the feature begins, where it ends).
        let (first, last) = match *self {
            HeightFeature::Stairs {
                start,
                run,
                count,
                riser,
                ..
            } => (
                ("start", start, start),
                match count {
                    Some(c) if c > 0 => {
                        let end = start + (c - 1) as f64 * run + riser;
                        ("count", c as f64, end)
                    }
                    _ => ("start", start, start),
                },
            ),
            HeightFeature::SlopeChange { at: s0, .. } => (("at", s0, s0), ("at", s0, s0)),
            HeightFeature::Bump { center, .. } => {
                (("center", center, center), ("center", center, center))
            }
            HeightFeature::Random { start, end, .. } => (
                ("start", start.unwrap_or(lo), start.unwrap_or(lo)),
                ("end", end.unwrap_or(hi), end.unwrap_or(hi)),
            ),
        };
        let at = at.trim_end_matches('.').to_string();
        if start_given && first.2 < lo {
            return Err(TerrainError::InvalidValue {
                at,
                field: first.0,
                value: first.1,
                reason: "puts the feature before heights.start: the grid must cover every feature (the profile is constant beyond it)",
            });
        }
        if end_given && last.2 > hi {
            return Err(TerrainError::InvalidValue {
                at,
                field: last.0,
                value: last.1,
                reason: "puts the feature after heights.end: the grid must cover every feature (the profile is constant beyond it)",
            });
        }
        Ok(())
    }
}

impl HeightsSpec {
    /// Build the profile. `extent` is the cost map's `(first, last)`
    /// position (the default grid range); relative paths resolve against
    /// `base_dir`. Errors name the key (`heights.features[k].field`) and value.
    pub fn build(&self, base_dir: &Path, extent: (f64, f64)) -> Result<Heights, TerrainError> {
        match (&self.csv, self.features.is_empty()) {
            (Some(_), false) => Err(TerrainError::Parse {
                at: "heights.csv".into(),
                message: "`csv` and `features` are exclusive: give one".into(),
            }),
            (Some(path), true) => {
                for (key, v) in [
                    ("start", self.start),
                    ("end", self.end),
                    ("spacing", self.spacing),
                ] {
                    if let Some(v) = v {
                        return Err(TerrainError::param(
                            format!("heights.{key}"),
                            v,
                            "applies to features only, not to a csv profile",
                        ));
                    }
                }
                Heights::from_csv_path(base_dir.join(path))
            }
            (None, _) => {
                let grid = self.grid(extent)?;
                let compiled = self
                    .features
                    .iter()
                    .enumerate()
                    .map(|(k, f)| f.compile(&format!("heights.features[{k}]."), &grid))
                    .collect::<Result<Vec<_>, _>>()?;
                let spacing = self.spacing.unwrap_or(DEFAULT_SPACING);
                for (k, f) in self.features.iter().enumerate() {
                    f.check_on_grid(k, &grid, spacing, self.start.is_some(), self.end.is_some())?;
                }
                let h: Vec<f64> = grid
                    .iter()
                    .map(|&s| compiled.iter().map(|c| c.eval(s)).sum())
                    .collect();
                if let Some((i, &v)) = h.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(TerrainError::InvalidValue {
                        at: format!("generated height at s = {} m", grid[i]),
                        field: "height",
                        value: v,
                        reason: "is not a finite number",
                    });
                }
                Ok(Heights::from_sorted_unchecked(grid, h))
            }
        }
    }

    /// The features' sample grid, bounded before it is allocated.
    fn grid(&self, extent: (f64, f64)) -> Result<Vec<f64>, TerrainError> {
        let start = self.start.unwrap_or(extent.0);
        let end = self.end.unwrap_or(extent.1);
        let spacing = self.spacing.unwrap_or(DEFAULT_SPACING);
        finite("heights.start", start)?;
        finite("heights.end", end)?;
        positive("heights.spacing", spacing)?;
        if end < start {
            return Err(TerrainError::param(
                "heights.end",
                end,
                "must be at least heights.start",
            ));
        }
        let steps = ((end - start) / spacing + 1e-9).floor();
        if steps + 1.0 > MAX_HEIGHT_POINTS as f64 {
            return Err(TerrainError::param(
                "heights.spacing",
                spacing,
                "gives more than 2 000 000 points between heights.start and heights.end",
            ));
        }
        let s: Vec<f64> = (0..steps as usize + 1)
            .map(|i| start + i as f64 * spacing)
            .collect();
        if !s.windows(2).all(|w| w[0] < w[1]) {
            return Err(TerrainError::param(
                "heights.spacing",
                spacing,
                "is too small to tell positions apart at this heights.start",
            ));
        }
        Ok(s)
    }
}

/// A height profile `h(s)`: immutable, `Send + Sync`, cheap to clone.
#[derive(Clone, Debug)]
pub struct Heights {
    interpolant: Arc<Pchip>,
}

impl PartialEq for Heights {
    fn eq(&self, other: &Self) -> bool {
        self.s() == other.s() && self.heights() == other.heights()
    }
}

/// `(s, value, tag)` records as read, the tag a line or an index.
type Records = Vec<(f64, f64, u64)>;

/// The `(s, height, line)` records of a CSV file with header `s,height`
/// (size-limited read), and the file's name for messages. Shared with the
/// cost features' height profile (`generate.rs`).
pub(super) fn height_csv_records(path: &Path) -> Result<(Records, String), TerrainError> {
    let name = path.display().to_string();
    let file =
        crate::input::open(path, crate::input::MAX_CSV_BYTES).map_err(|e| TerrainError::Io {
            path: name.clone(),
            message: e.to_string(),
        })?;
    let records = read_two_columns(std::io::BufReader::new(file), &name, "s", "height")?;
    Ok((records, name))
}

/// `(s, height, tag)` records, each finite, at least one: sorted and
/// merged ([`sort_and_merge`]). Shared with the cost features' height
/// profile (`generate.rs`).
pub(super) fn height_points(
    records: Vec<(f64, f64, u64)>,
    at: &dyn Fn(u64) -> String,
    name: &str,
) -> Result<(Vec<f64>, Vec<f64>), TerrainError> {
    for &(s, h, tag) in &records {
        for (field, v) in [("s", s), ("height", h)] {
            if !v.is_finite() {
                return Err(TerrainError::InvalidValue {
                    at: at(tag),
                    field,
                    value: v,
                    reason: "is not a finite number",
                });
            }
        }
    }
    if records.is_empty() {
        return Err(TerrainError::Empty {
            origin: name.to_string(),
            what: "height profile",
        });
    }
    sort_and_merge(records, at, "height")
}

impl Heights {
    /// Build from `(s, h)` pairs in any order (`s`, `h` finite; equal `s`
    /// with different `h` is an error naming both points).
    pub fn from_points(
        points: impl IntoIterator<Item = (f64, f64)>,
    ) -> Result<Heights, TerrainError> {
        let records: Vec<(f64, f64, u64)> = points
            .into_iter()
            .take(MAX_HEIGHT_POINTS + 1)
            .enumerate()
            .map(|(i, (s, h))| (s, h, i as u64))
            .collect();
        Self::from_records(records, &|i| format!("heights point {i}"), "heights")
    }

    /// Load a CSV file with header `s,height`.
    pub fn from_csv_path(path: impl AsRef<Path>) -> Result<Heights, TerrainError> {
        let (records, name) = height_csv_records(path.as_ref())?;
        Self::from_records(records, &|l| format!("{name} line {l}"), &name)
    }

    fn from_records(
        records: Vec<(f64, f64, u64)>,
        at: &dyn Fn(u64) -> String,
        name: &str,
    ) -> Result<Heights, TerrainError> {
        if records.len() > MAX_HEIGHT_POINTS {
            return Err(TerrainError::param(
                format!("{name}: points"),
                records.len() as f64,
                "more than 2 000 000 height points",
            ));
        }
        let (s, h) = height_points(records, at, name)?;
        Ok(Self::from_sorted_unchecked(s, h))
    }

    /// `s` strictly increasing and non-empty, `h` finite.
    fn from_sorted_unchecked(s: Vec<f64>, h: Vec<f64>) -> Heights {
        Heights {
            interpolant: Arc::new(Pchip::new(s, h)),
        }
    }

    /// Flat ground `h ≡ 0` on `[lo, hi]` (two points).
    pub fn flat(lo: f64, hi: f64) -> Result<Heights, TerrainError> {
        Self::from_points([(lo, 0.0), (hi, 0.0)])
    }

    /// Point positions [m], strictly increasing.
    pub fn s(&self) -> &[f64] {
        self.interpolant.s()
    }

    /// Point heights [m], matching [`Heights::s`].
    pub fn heights(&self) -> &[f64] {
        self.interpolant.c()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.s().len()
    }

    /// Always `false`: an empty profile cannot be built.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(s_first, s_last)` [m].
    pub fn range(&self) -> (f64, f64) {
        let s = self.s();
        (s[0], s[s.len() - 1])
    }

    /// `h(s)` [m]. `O(log n)`, allocation-free; constant beyond the points.
    #[inline]
    pub fn height(&self, s: f64) -> f64 {
        self.interpolant.value(s)
    }

    /// `(h, h′, h″)` at `s` [m, –, 1/m].
    #[inline]
    pub fn derivatives(&self, s: f64) -> (f64, f64, f64) {
        self.interpolant.eval(s)
    }

    /// `(min, max)` of the points' heights that bound `h` on `[lo, hi]`
    /// (`lo ≤ hi`, both finite): the PCHIP interpolant does not overshoot,
    /// so on each interval `h` lies between its two points' heights, and
    /// beyond the points it is the end height [m]. Allocation-free,
    /// `O(log n)` plus the points in the range.
    pub(crate) fn bounds_over(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (s, c) = (self.s(), self.heights());
        // The last point at or below `lo` (the first if none), the first at
        // or above `hi` (the last if none).
        let i = self.point_at_or_below(lo);
        let k = self.point_at_or_below(hi);
        let j = if s[k] < hi {
            (k + 1).min(s.len() - 1)
        } else {
            k
        };
        let (mut min, mut max) = (c[i], c[i]);
        for &v in &c[i..=j] {
            if v < min {
                min = v;
            }
            if v > max {
                max = v;
            }
        }
        (min, max)
    }

    /// The last point at or below `x` (the first if none; `x` not NaN).
    #[inline]
    fn point_at_or_below(&self, x: f64) -> usize {
        let s = self.s();
        let n = s.len();
        if x <= s[0] {
            0
        } else if x >= s[n - 1] {
            n - 1
        } else {
            // s[0] < x < s[n − 1]: a guess from the mean spacing (right at
            // once on the generators' even grids), else a binary search.
            let guess =
                ((((x - s[0]) * ((n - 1) as f64 / (s[n - 1] - s[0]))) as i64) as usize).min(n - 2);
            if s[guess] <= x && x < s[guess + 1] {
                guess
            } else {
                s.partition_point(|&v| v <= x) - 1
            }
        }
    }

    /// Largest `|h′|` at the points and midpoints (how steep the ground gets) [–].
    pub fn max_slope(&self) -> f64 {
        let s = self.s();
        let mut worst: f64 = 0.0;
        for (i, &si) in s.iter().enumerate() {
            worst = worst.max(self.derivatives(si).1.abs());
            if let Some(&next) = s.get(i + 1) {
                worst = worst.max(self.derivatives(0.5 * (si + next)).1.abs());
            }
        }
        worst
    }

    /// The profile as the planner knows it through a window: only the
    /// points with `lo ≤ s ≤ hi`, constant beyond them. `None` when no
    /// point lies in the range (nothing seen: the caller keeps what it had).
    pub fn restrict(&self, lo: f64, hi: f64) -> Option<Heights> {
        let s = self.s();
        let i = s.partition_point(|&v| v < lo);
        let j = s.partition_point(|&v| v <= hi).max(i);
        (j > i)
            .then(|| Self::from_sorted_unchecked(s[i..j].to_vec(), self.heights()[i..j].to_vec()))
    }

    /// Write the points as CSV `s,height` (shortest round-trip decimals).
    pub fn write_csv(&self, mut out: impl Write) -> std::io::Result<()> {
        out.write_all(b"s,height\n")?;
        let mut buf = String::with_capacity(64);
        for (s, h) in self.s().iter().zip(self.heights()) {
            use std::fmt::Write as _;
            buf.clear();
            let _ = writeln!(buf, "{s},{h}");
            out.write_all(buf.as_bytes())?;
        }
        out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> HeightsSpec {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn stairs_rise_by_the_riser_every_run_and_are_flat_on_the_treads() {
        let h = spec(
            "[[features]]\nkind = \"stairs\"\nstart = 1.0\nrise = -0.03\nrun = 0.5\ncount = 3\n",
        )
        .build(Path::new("."), (0.0, 4.0))
        .unwrap();
        for (s, want) in [
            (0.9, 0.0),
            (1.2, -0.03),
            (1.7, -0.06),
            (2.2, -0.09),
            (3.9, -0.09),
        ] {
            assert!(
                (h.height(s) - want).abs() < 1e-12,
                "h({s}) = {}",
                h.height(s)
            );
            assert!(h.derivatives(s).1.abs() < 1e-9);
        }
        // A riser's slope: 3 cm over 1 cm with the smootherstep's peak 15/8.
        assert!((h.max_slope() - 0.03 / 0.01 * 15.0 / 8.0).abs() < 0.2);
    }

    #[test]
    fn random_ground_has_the_requested_std_and_is_reproducible() {
        let text = "[[features]]\nkind = \"random\"\nseed = 7\nstd = 0.01\ncorrelation = 0.3\nstart = 0.0\nend = 60.0\n";
        let a = spec(text).build(Path::new("."), (0.0, 60.0)).unwrap();
        let b = spec(text).build(Path::new("."), (0.0, 60.0)).unwrap();
        assert_eq!(a, b);
        // Away from the tapers the field is the scaled sum itself.
        let inner: Vec<f64> = a
            .s()
            .iter()
            .zip(a.heights())
            .filter(|(s, _)| **s > 1.0 && **s < 59.0)
            .map(|(_, h)| *h)
            .collect();
        let n = inner.len() as f64;
        let mean = inner.iter().sum::<f64>() / n;
        let std = (inner.iter().map(|h| (h - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!((std - 0.01).abs() < 0.001, "std {std}");
        // Correlation at one correlation length ≈ exp(−1/2) for the
        // squared-exponential kernel (a 60 m sample: loose bound).
        let lag = (0.3 / 0.0025) as usize;
        let c: f64 = (0..inner.len() - lag)
            .map(|i| (inner[i] - mean) * (inner[i + lag] - mean))
            .sum::<f64>()
            / ((inner.len() - lag) as f64 * std * std);
        assert!((c - (-0.5f64).exp()).abs() < 0.2, "correlation {c}");
        let other = spec(&text.replace("seed = 7", "seed = 8"))
            .build(Path::new("."), (0.0, 60.0))
            .unwrap();
        assert_ne!(a, other);
    }

    #[test]
    fn slope_change_and_bump_have_their_closed_forms() {
        let h = spec(
            "[[features]]\nkind = \"slope_change\"\nat = 2.0\nslope = -0.05\n\n[[features]]\nkind = \"bump\"\ncenter = 5.0\nwidth = 0.1\nheight = 0.02\n",
        )
        .build(Path::new("."), (0.0, 8.0))
        .unwrap();
        assert!(h.height(1.0).abs() < 1e-15);
        assert!((h.derivatives(3.0).1 + 0.05).abs() < 1e-9);
        assert!((h.height(3.0) + 0.05).abs() < 1e-9);
        let bump = h.height(5.0) - h.height(4.0) - h.derivatives(4.0).1;
        assert!((bump - 0.02).abs() < 1e-6, "{bump}");
    }

    #[test]
    fn bad_features_are_errors_naming_key_and_value() {
        let err = |text: &str| {
            spec(text)
                .build(Path::new("."), (0.0, 4.0))
                .unwrap_err()
                .to_string()
        };
        let e = err("[[features]]\nkind = \"stairs\"\nstart = 1.0\nrise = 0.02\nrun = 0.005\n");
        assert!(
            e.contains("heights.features[0].run") && e.contains("0.005"),
            "{e}"
        );
        let e = err("[[features]]\nkind = \"random\"\nseed = 1\nstd = -1.0\ncorrelation = 0.3\n");
        assert!(
            e.contains("heights.features[0].std") && e.contains("-1"),
            "{e}"
        );
        let e = err(
            "[[features]]\nkind = \"random\"\nseed = 1\nstd = 0.01\ncorrelation = 0.3\nmodes = 100000\n",
        );
        assert!(e.contains("modes") && e.contains("100000"), "{e}");
        let e = err(
            "spacing = 1e-9\n[[features]]\nkind = \"bump\"\ncenter = 1.0\nwidth = 0.1\nheight = 0.01\n",
        );
        assert!(e.contains("heights.spacing"), "{e}");
        let e = err(
            "csv = \"x.csv\"\n[[features]]\nkind = \"bump\"\ncenter = 1.0\nwidth = 0.1\nheight = 0.01\n",
        );
        assert!(e.contains("exclusive"), "{e}");
        assert!(
            toml::from_str::<HeightsSpec>("[[features]]\nkind = \"stairs\"\nstep = 1\n").is_err()
        );
    }

    /// `bounds_over` contains the profile on the range (dense samples),
    /// inside, across and beyond the points, on even and uneven points.
    #[test]
    fn bounds_over_contains_the_profile() {
        let even = Heights::from_points((0..400).map(|i| {
            let s = 0.0025 * i as f64;
            (s, 0.01 * (37.0 * s).sin())
        }))
        .unwrap();
        let uneven = Heights::from_points((0..300).map(|i| {
            let s = (i as f64 * 0.004).powi(2);
            (
                s,
                0.02 * (11.0 * s).cos() + if i % 7 == 0 { 0.01 } else { 0.0 },
            )
        }))
        .unwrap();
        for h in [even, uneven] {
            let (lo, hi) = h.range();
            for k in 0..2000 {
                let a = lo - 0.1 + (hi - lo + 0.2) * ((k * 7919) % 2000) as f64 / 2000.0;
                let b = a + 0.05 * (k % 13) as f64 / 13.0;
                let (min, max) = h.bounds_over(a, b);
                for j in 0..=100 {
                    let v = h.height(a + (b - a) * j as f64 / 100.0);
                    assert!(
                        v >= min - 1e-15 && v <= max + 1e-15,
                        "{a} {b} {v} {min} {max}"
                    );
                }
            }
        }
    }

    #[test]
    fn points_are_validated_and_written_back_byte_for_byte() {
        let e = Heights::from_points([(0.0, 0.0), (1.0, f64::NAN)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("heights point 1") && e.contains("height"), "{e}");
        let e = Heights::from_points([(0.0, 0.0), (0.0, 0.1)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("point 1") && e.contains("point 0"), "{e}");
        let h = Heights::from_points([(1.0, 0.5), (0.0, 0.25), (2.0, -0.125)]).unwrap();
        let mut out = Vec::new();
        h.write_csv(&mut out).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "s,height\n0,0.25\n1,0.5\n2,-0.125\n"
        );
        let r = h.restrict(0.5, 3.0).unwrap();
        assert_eq!(r.s(), &[1.0, 2.0]);
        assert!(h.restrict(5.0, 6.0).is_none());
    }
}
