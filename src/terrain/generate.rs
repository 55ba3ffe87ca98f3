//! Terrain specs (TOML) and cost generators.
//!
//! Symbols and units: `s` [m]; costs [–]; `center`, `start`, `end`, `width`
//! (Gaussian standard deviation), `edge` (no-go softness), `correlation`
//! (rough-field lattice spacing), `half_width` (foot half-length) [m];
//! height `z` and `amplitude` of height noise [m]; `g = dz/ds` terrain slope
//! [–]; `rho` height roughness (RMS residual about the local line) [m].
//!
//! Features add up (`c(s) = Σ_k f_k(s)`) on the sample positions of a grid or
//! of a CSV cloud; the total must be `≥ 0` everywhere.
//!
//! | kind | `f(s)` |
//! | --- | --- |
//! | `flat` | `cost` |
//! | `gaussian` | `height · exp(−½ ((s − center)/width)²)` |
//! | `no_go` | `height · σ((s − start)/edge) · σ((end − s)/edge)`, `σ(x) = 1/(1 + e^(−x))` |
//! | `rough` | `amplitude · taper(s) · V(s)`, `V` seeded value noise in `[0, 1]` |
//! | `height_profile` | `slope_weight (g/slope_ref)² + roughness_weight (rho/roughness_ref)²` |
//!
//! Value noise: lattice values `v_j ∈ [0, 1)` drawn in order from
//! `ChaCha8Rng::seed_from_u64(seed)` (`v = (u64 >> 11) · 2⁻⁵³`) at nodes
//! `start + j · correlation`, blended with the quintic smootherstep
//! `q(f) = f³(6f² − 15f + 10)` (C²); `taper` fades the field in and out over
//! one correlation length with the same `q`. Same seed → same values → same
//! bytes.
//!
//! Height-profile cost at `s`: sample the profile at `samples` evenly spaced
//! points over `[s − half_width, s + half_width]`, fit a line by least
//! squares, `g` is its slope and `rho` the RMS of the residuals.

use super::map::TerrainMap;
use super::{TerrainError, finite, positive};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Most sample points a grid or a rough-field lattice may have.
const MAX_POINTS: usize = 20_000_000;

/// A terrain spec as it appears in TOML (alone or as a table of a larger
/// scenario file). Unknown keys are errors.
///
/// ```toml
/// [grid]
/// start = 0.0
/// end = 15.0
/// spacing = 0.01
///
/// [[features]]
/// kind = "gaussian"
/// center = 2.0
/// width = 0.1
/// height = 1.0
///
/// [[updates]]
/// step = 4
/// feature = { kind = "no_go", start = 5.0, end = 5.2 }
/// ```
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainSpec {
    /// Sample positions; default `0..15 m` every `0.01 m` when neither
    /// `grid` nor `csv` is given.
    pub grid: Option<Grid>,
    /// A CSV point cloud (`s,cost`) used as the base cost and as the sample
    /// positions (path relative to the spec's folder). Exclusive with `grid`.
    pub csv: Option<PathBuf>,
    /// Cost features added on the sample positions.
    #[serde(default)]
    pub features: Vec<Feature>,
    /// Timed map updates for the MPC loop (not part of the base map).
    #[serde(default)]
    pub updates: Vec<MapUpdate>,
    /// The ground's height profile `[heights]` (module `terrain::heights`);
    /// none: the nominal ramp.
    pub heights: Option<super::HeightsSpec>,
}

/// Evenly spaced sample positions `s_i = start + i · spacing ≤ end`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Grid {
    /// First position [m]. Default 0.0.
    pub start: f64,
    /// Last position [m]. Default 15.0.
    pub end: f64,
    /// Spacing [m]. Default 0.01.
    pub spacing: f64,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            start: 0.0,
            end: 15.0,
            spacing: 0.01,
        }
    }
}

impl Grid {
    /// The sample positions, validated.
    pub fn positions(&self) -> Result<Vec<f64>, TerrainError> {
        finite("grid.start", self.start)?;
        finite("grid.end", self.end)?;
        positive("grid.spacing", self.spacing)?;
        if self.end < self.start {
            return Err(TerrainError::param(
                "grid.end",
                self.end,
                "must be at least grid.start",
            ));
        }
        let steps = ((self.end - self.start) / self.spacing + 1e-9).floor();
        if steps + 1.0 > MAX_POINTS as f64 {
            return Err(TerrainError::param(
                "grid.spacing",
                self.spacing,
                "gives more than 20 000 000 points between grid.start and grid.end",
            ));
        }
        let n = steps as usize + 1;
        let s: Vec<f64> = (0..n)
            .map(|i| self.start + i as f64 * self.spacing)
            .collect();
        if !s.windows(2).all(|w| w[0] < w[1]) {
            return Err(TerrainError::param(
                "grid.spacing",
                self.spacing,
                "is too small to tell positions apart at this grid.start",
            ));
        }
        Ok(s)
    }
}

/// Seeded height noise added to a height profile: zero-mean value noise in
/// `[−amplitude, amplitude]`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightNoise {
    /// RNG seed.
    pub seed: u64,
    /// Peak height deviation [m].
    pub amplitude: f64,
    /// Lattice spacing [m]. Default 0.05.
    #[serde(default = "default_height_correlation")]
    pub correlation: f64,
}

fn default_height_correlation() -> f64 {
    0.05
}

fn default_edge() -> f64 {
    0.01
}

fn default_no_go_height() -> f64 {
    10.0
}

fn default_correlation() -> f64 {
    0.1
}

fn default_half_width() -> f64 {
    HeightProfileCost::default().half_width
}

fn default_samples() -> usize {
    HeightProfileCost::default().samples
}

fn default_one() -> f64 {
    1.0
}

fn default_slope_ref() -> f64 {
    HeightProfileCost::default().slope_ref
}

fn default_roughness_ref() -> f64 {
    HeightProfileCost::default().roughness_ref
}

/// One additive cost feature (TOML: a table with `kind = "..."`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Feature {
    /// Constant cost everywhere.
    Flat {
        /// Cost level [–].
        cost: f64,
    },
    /// A Gaussian patch (negative `height` lowers the cost, e.g. a good
    /// foothold on a costly base, as long as the total stays ≥ 0).
    Gaussian {
        /// Centre [m].
        center: f64,
        /// Standard deviation [m], > 0.
        width: f64,
        /// Peak cost [–].
        height: f64,
    },
    /// A soft-edged band of high cost on `[start, end]`.
    NoGo {
        /// Band start [m].
        start: f64,
        /// Band end [m], > start.
        end: f64,
        /// Edge softness (logistic scale) [m], > 0. Default 0.01.
        #[serde(default = "default_edge")]
        edge: f64,
        /// Cost inside the band [–], ≥ 0. Default 10.0.
        #[serde(default = "default_no_go_height")]
        height: f64,
    },
    /// A seeded random rough field with values in `[0, amplitude]`.
    Rough {
        /// RNG seed.
        seed: u64,
        /// Peak cost [–], ≥ 0.
        amplitude: f64,
        /// Lattice spacing [m], > 0. Default 0.1.
        #[serde(default = "default_correlation")]
        correlation: f64,
        /// Field start [m]. Default: the map's first point.
        start: Option<f64>,
        /// Field end [m]. Default: the map's last point.
        end: Option<f64>,
    },
    /// Cost from the slope and roughness of a height profile.
    HeightProfile {
        /// CSV file with header `s,height` (relative to the spec's folder).
        csv: Option<PathBuf>,
        /// Inline profile `[[s, z], ...]`, linearly interpolated.
        points: Option<Vec<[f64; 2]>>,
        /// Optional seeded height noise.
        noise: Option<HeightNoise>,
        /// Foot half-length over which slope and roughness are measured [m].
        /// Default 0.05.
        #[serde(default = "default_half_width")]
        half_width: f64,
        /// Samples across the foot (≥ 3). Default 11.
        #[serde(default = "default_samples")]
        samples: usize,
        /// Weight of the slope term [–]. Default 1.0.
        #[serde(default = "default_one")]
        slope_weight: f64,
        /// Slope that costs `slope_weight` [–]. Default 0.2.
        #[serde(default = "default_slope_ref")]
        slope_ref: f64,
        /// Weight of the roughness term [–]. Default 1.0.
        #[serde(default = "default_one")]
        roughness_weight: f64,
        /// Roughness that costs `roughness_weight` [m]. Default 0.01.
        #[serde(default = "default_roughness_ref")]
        roughness_ref: f64,
    },
}

/// Parameters of the height-profile → cost generator:
/// `c = slope_weight (g/slope_ref)² + roughness_weight (rho/roughness_ref)²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeightProfileCost {
    /// Foot half-length [m]. Default 0.05.
    pub half_width: f64,
    /// Samples across the foot (≥ 3). Default 11.
    pub samples: usize,
    /// Weight of the slope term [–]. Default 1.0.
    pub slope_weight: f64,
    /// Reference slope `dz/ds` [–]. Default 0.2 (≈ 11°).
    pub slope_ref: f64,
    /// Weight of the roughness term [–]. Default 1.0.
    pub roughness_weight: f64,
    /// Reference roughness [m]. Default 0.01.
    pub roughness_ref: f64,
}

impl Default for HeightProfileCost {
    fn default() -> Self {
        HeightProfileCost {
            half_width: 0.05,
            samples: 11,
            slope_weight: 1.0,
            slope_ref: 0.2,
            roughness_weight: 1.0,
            roughness_ref: 0.01,
        }
    }
}

impl HeightProfileCost {
    /// Check the fields; `at` prefixes the field names in errors.
    pub fn validate(&self, at: &str) -> Result<(), TerrainError> {
        positive(&format!("{at}half_width"), self.half_width)?;
        if self.samples < 3 {
            return Err(TerrainError::param(
                format!("{at}samples"),
                self.samples as f64,
                "must be at least 3",
            ));
        }
        non_negative(&format!("{at}slope_weight"), self.slope_weight)?;
        positive(&format!("{at}slope_ref"), self.slope_ref)?;
        non_negative(&format!("{at}roughness_weight"), self.roughness_weight)?;
        positive(&format!("{at}roughness_ref"), self.roughness_ref)?;
        Ok(())
    }

    /// `(g, rho)`: least-squares slope `dz/ds` [–] and RMS residual [m] of the
    /// profile over `[s − half_width, s + half_width]`.
    pub fn slope_and_roughness(&self, profile: &HeightProfile, s: f64) -> (f64, f64) {
        let m = self.samples.max(3);
        let r = self.half_width;
        let offset = |k: usize| r * (2.0 * k as f64 / (m - 1) as f64 - 1.0);
        let mut sum_z = 0.0;
        let mut sum_uz = 0.0;
        let mut sum_uu = 0.0;
        for k in 0..m {
            let u = offset(k);
            let z = profile.height(s + u);
            sum_z += z;
            sum_uz += u * z;
            sum_uu += u * u;
        }
        let mean = sum_z / m as f64;
        // Offsets are symmetric about 0, so the line's slope decouples.
        let g = sum_uz / sum_uu;
        let mut sse = 0.0;
        for k in 0..m {
            let u = offset(k);
            let e = profile.height(s + u) - mean - g * u;
            sse += e * e;
        }
        (g, (sse / m as f64).sqrt())
    }

    /// Terrain cost at `s` [–].
    pub fn cost(&self, profile: &HeightProfile, s: f64) -> f64 {
        let (g, rho) = self.slope_and_roughness(profile, s);
        self.slope_weight * (g / self.slope_ref).powi(2)
            + self.roughness_weight * (rho / self.roughness_ref).powi(2)
    }
}

/// A height profile `z(s)`: piecewise linear through its points (constant
/// beyond them), plus optional seeded noise.
#[derive(Clone, Debug)]
pub struct HeightProfile {
    s: Vec<f64>,
    z: Vec<f64>,
    noise: Option<ValueNoise>,
}

impl HeightProfile {
    /// From `(s, z)` points in any order; `s` and `z` finite, equal `s` with
    /// different `z` is an error.
    pub fn from_points(points: &[(f64, f64)]) -> Result<HeightProfile, TerrainError> {
        let records = points
            .iter()
            .enumerate()
            .map(|(i, &(s, z))| (s, z, i as u64))
            .collect();
        Self::from_records(
            records,
            |i| format!("height profile point {i}"),
            "height profile",
        )
    }

    /// From a CSV file with header `s,height`.
    pub fn from_csv_path(path: impl AsRef<Path>) -> Result<HeightProfile, TerrainError> {
        let (records, name) = super::heights::height_csv_records(path.as_ref())?;
        Self::from_records(records, |l| format!("{name} line {l}"), &name)
    }

    fn from_records(
        records: Vec<(f64, f64, u64)>,
        at: impl Fn(u64) -> String,
        name: &str,
    ) -> Result<HeightProfile, TerrainError> {
        let (s, z) = super::heights::height_points(records, &at, name)?;
        Ok(HeightProfile { s, z, noise: None })
    }

    /// Add zero-mean seeded noise over the profile's extent.
    pub fn with_noise(mut self, noise: &HeightNoise, at: &str) -> Result<Self, TerrainError> {
        non_negative(&format!("{at}noise.amplitude"), noise.amplitude)?;
        positive(&format!("{at}noise.correlation"), noise.correlation)?;
        let (lo, hi) = (self.s[0], self.s[self.s.len() - 1]);
        self.noise = Some(ValueNoise::new(
            noise.seed,
            noise.amplitude,
            noise.correlation,
            lo,
            hi,
            true,
            &format!("{at}noise.correlation"),
        )?);
        Ok(self)
    }

    /// Height `z(s)` [m].
    pub fn height(&self, s: f64) -> f64 {
        let n = self.s.len();
        let base = if s <= self.s[0] {
            self.z[0]
        } else if s >= self.s[n - 1] {
            self.z[n - 1]
        } else {
            let j = self.s.partition_point(|&v| v <= s);
            let (s0, s1, z0, z1) = (self.s[j - 1], self.s[j], self.z[j - 1], self.z[j]);
            z0 + (z1 - z0) * (s - s0) / (s1 - s0)
        };
        base + self.noise.as_ref().map_or(0.0, |n| n.eval(s))
    }
}

/// Seeded value noise on `[start, end]`, faded in and out over one lattice
/// spacing; zero outside. `centered`: values in `[−amplitude, amplitude]`,
/// else `[0, amplitude]`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ValueNoise {
    lattice: Vec<f64>,
    start: f64,
    end: f64,
    spacing: f64,
    amplitude: f64,
    centered: bool,
}

fn smootherstep(f: f64) -> f64 {
    let f = f.clamp(0.0, 1.0);
    f * f * f * (f * (6.0 * f - 15.0) + 10.0)
}

impl ValueNoise {
    fn new(
        seed: u64,
        amplitude: f64,
        spacing: f64,
        start: f64,
        end: f64,
        centered: bool,
        field: &str,
    ) -> Result<Self, TerrainError> {
        let nodes = ((end - start) / spacing).ceil() + 2.0;
        if nodes.is_nan() || nodes > MAX_POINTS as f64 {
            return Err(TerrainError::param(
                field,
                spacing,
                "gives more than 20 000 000 lattice nodes",
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let lattice = (0..nodes as usize)
            .map(|_| (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64))
            .collect();
        Ok(ValueNoise {
            lattice,
            start,
            end,
            spacing,
            amplitude,
            centered,
        })
    }

    fn eval(&self, s: f64) -> f64 {
        if !(s >= self.start && s <= self.end) {
            return 0.0;
        }
        let x = (s - self.start) / self.spacing;
        let j = (x.floor() as usize).min(self.lattice.len() - 2);
        let q = smootherstep(x - j as f64);
        let v = self.lattice[j] * (1.0 - q) + self.lattice[j + 1] * q;
        let v = if self.centered { 2.0 * v - 1.0 } else { v };
        let taper = smootherstep((s - self.start) / self.spacing)
            * smootherstep((self.end - s) / self.spacing);
        self.amplitude * taper * v
    }
}

/// A feature ready to evaluate: `f(s)` [–].
#[derive(Clone, Debug)]
pub struct FeatureField(FieldKind);

#[derive(Clone, Debug)]
enum FieldKind {
    Flat(f64),
    Gaussian {
        center: f64,
        width: f64,
        height: f64,
    },
    NoGo {
        start: f64,
        end: f64,
        edge: f64,
        height: f64,
    },
    Rough(ValueNoise),
    Height(Box<(HeightProfile, HeightProfileCost)>),
}

fn logistic(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

impl FeatureField {
    /// `f(s)`.
    pub fn eval(&self, s: f64) -> f64 {
        match &self.0 {
            FieldKind::Flat(c) => *c,
            FieldKind::Gaussian {
                center,
                width,
                height,
            } => {
                let u = (s - center) / width;
                height * (-0.5 * u * u).exp()
            }
            FieldKind::NoGo {
                start,
                end,
                edge,
                height,
            } => height * logistic((s - start) / edge) * logistic((end - s) / edge),
            FieldKind::Rough(noise) => noise.eval(s),
            FieldKind::Height(b) => b.1.cost(&b.0, s),
        }
    }
}

/// The spacing of the sorted positions `s` where they hold `x`: the length
/// of the interval containing `x` (`None` outside `s` or with one point).
fn gap_at(s: &[f64], x: f64) -> Option<f64> {
    let n = s.len();
    if n < 2 || !(x >= s[0] && x <= s[n - 1]) {
        return None;
    }
    let i = s.partition_point(|&v| v <= x).clamp(1, n - 1);
    Some(s[i] - s[i - 1])
}

impl Feature {
    /// A feature sampled at positions `s` must be wider than their spacing
    /// where it lies (`docs/terrain.md`): a Gaussian's `width`, a no-go
    /// band's `end − start`. `at` names the feature, `spacing_of` what sets
    /// the spacing (`grid.spacing`, the CSV's points).
    pub(super) fn check_resolved(
        &self,
        at: &str,
        s: &[f64],
        spacing_of: &str,
    ) -> Result<(), TerrainError> {
        let (field, width, x) = match *self {
            Feature::Gaussian { center, width, .. } => ("width", width, center),
            Feature::NoGo { start, end, .. } => ("end - start", end - start, 0.5 * (start + end)),
            _ => return Ok(()),
        };
        match gap_at(s, x) {
            Some(gap) if width < gap => Err(TerrainError::TooNarrow {
                at: at.to_string(),
                field,
                value: width,
                spacing: format!("{spacing_of} = {}", super::fmt_spacing(gap)),
            }),
            _ => Ok(()),
        }
    }

    /// Validate and prepare for evaluation. `at` names the feature in errors
    /// (e.g. `"features[2]."`), `base_dir` resolves relative paths, `extent`
    /// is the map's `(first, last)` position (default range of a rough
    /// field).
    pub fn compile(
        &self,
        at: &str,
        base_dir: &Path,
        extent: (f64, f64),
    ) -> Result<FeatureField, TerrainError> {
        let f = |name: &str| format!("{at}{name}");
        let kind = match self {
            Feature::Flat { cost } => {
                finite(&f("cost"), *cost)?;
                FieldKind::Flat(*cost)
            }
            Feature::Gaussian {
                center,
                width,
                height,
            } => {
                finite(&f("center"), *center)?;
                positive(&f("width"), *width)?;
                finite(&f("height"), *height)?;
                FieldKind::Gaussian {
                    center: *center,
                    width: *width,
                    height: *height,
                }
            }
            Feature::NoGo {
                start,
                end,
                edge,
                height,
            } => {
                finite(&f("start"), *start)?;
                finite(&f("end"), *end)?;
                if end <= start {
                    return Err(TerrainError::param(f("end"), *end, "must exceed start"));
                }
                positive(&f("edge"), *edge)?;
                non_negative(&f("height"), *height)?;
                FieldKind::NoGo {
                    start: *start,
                    end: *end,
                    edge: *edge,
                    height: *height,
                }
            }
            Feature::Rough {
                seed,
                amplitude,
                correlation,
                start,
                end,
            } => {
                non_negative(&f("amplitude"), *amplitude)?;
                positive(&f("correlation"), *correlation)?;
                let lo = start.unwrap_or(extent.0);
                let hi = end.unwrap_or(extent.1);
                finite(&f("start"), lo)?;
                finite(&f("end"), hi)?;
                if hi < lo {
                    return Err(TerrainError::param(f("end"), hi, "must be at least start"));
                }
                FieldKind::Rough(ValueNoise::new(
                    *seed,
                    *amplitude,
                    *correlation,
                    lo,
                    hi,
                    false,
                    &f("correlation"),
                )?)
            }
            Feature::HeightProfile {
                csv,
                points,
                noise,
                half_width,
                samples,
                slope_weight,
                slope_ref,
                roughness_weight,
                roughness_ref,
            } => {
                let params = HeightProfileCost {
                    half_width: *half_width,
                    samples: *samples,
                    slope_weight: *slope_weight,
                    slope_ref: *slope_ref,
                    roughness_weight: *roughness_weight,
                    roughness_ref: *roughness_ref,
                };
                params.validate(at)?;
                let mut profile = match (csv, points) {
                    (Some(path), None) => HeightProfile::from_csv_path(base_dir.join(path))?,
                    (None, Some(pts)) => {
                        let pts: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], p[1])).collect();
                        HeightProfile::from_points(&pts).map_err(|e| match e {
                            TerrainError::Empty { .. } => TerrainError::Parse {
                                at: f("points"),
                                message: "the height profile has no points".into(),
                            },
                            other => other,
                        })?
                    }
                    _ => {
                        return Err(TerrainError::Parse {
                            at: at.trim_end_matches('.').to_string(),
                            message: "a height_profile needs exactly one of `csv` or `points`"
                                .into(),
                        });
                    }
                };
                if let Some(n) = noise {
                    profile = profile.with_noise(n, at)?;
                }
                FieldKind::Height(Box::new((profile, params)))
            }
        };
        Ok(FeatureField(kind))
    }
}

impl TerrainSpec {
    /// Parse a TOML document; `name` is used in errors (`name line L: ...`).
    pub fn from_toml_str(text: &str, name: &str) -> Result<TerrainSpec, TerrainError> {
        toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|sp| text[..sp.start.min(text.len())].matches('\n').count() + 1);
            TerrainError::Parse {
                at: match line {
                    Some(l) => format!("{name} line {l}"),
                    None => name.to_string(),
                },
                message: e.message().trim().replace('\n', " "),
            }
        })
    }

    /// Read and parse a TOML file.
    pub fn load(path: impl AsRef<Path>) -> Result<TerrainSpec, TerrainError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let text = crate::input::read_text(path, crate::input::MAX_TOML_BYTES).map_err(|e| {
            TerrainError::Io {
                path: name.clone(),
                message: e.to_string(),
            }
        })?;
        Self::from_toml_str(&text, &name)
    }

    /// Build the base map (updates are not applied; see
    /// [`TerrainSpec::timeline`]). Relative paths resolve against `base_dir`.
    pub fn build(&self, base_dir: &Path) -> Result<TerrainMap, TerrainError> {
        let (s, mut c) = match (&self.grid, &self.csv) {
            (Some(_), Some(_)) => {
                return Err(TerrainError::Parse {
                    at: "csv".into(),
                    message: "`grid` and `csv` are exclusive: give one".into(),
                });
            }
            (None, Some(path)) => {
                let base = TerrainMap::from_csv_path(base_dir.join(path))?;
                (base.s().to_vec(), base.costs().to_vec())
            }
            (grid, None) => {
                let s = grid.unwrap_or_default().positions()?;
                let n = s.len();
                (s, vec![0.0; n])
            }
        };
        let extent = (s[0], s[s.len() - 1]);
        let spacing_of = match &self.csv {
            Some(path) => format!("the spacing of {}'s points", path.display()),
            None => "grid.spacing".to_string(),
        };
        for (k, feature) in self.features.iter().enumerate() {
            let at = format!("features[{k}].");
            let field = feature.compile(&at, base_dir, extent)?;
            feature.check_resolved(&at, &s, &spacing_of)?;
            for (ci, &si) in c.iter_mut().zip(&s) {
                *ci += field.eval(si);
            }
        }
        for (&si, &ci) in s.iter().zip(&c) {
            if !ci.is_finite() || ci < 0.0 {
                return Err(TerrainError::InvalidValue {
                    at: format!("generated cost at s = {si} m"),
                    field: "cost",
                    value: ci,
                    reason: "must be a finite number >= 0 (features sum below zero?)",
                });
            }
        }
        // Positions are strictly increasing (grid or validated CSV).
        Ok(TerrainMap::from_sorted_unchecked(s, c))
    }

    /// The height profile, if `[heights]` is given, on the cost map's extent
    /// by default. Relative paths resolve against `base_dir`.
    pub fn build_heights(&self, base_dir: &Path) -> Result<Option<super::Heights>, TerrainError> {
        let Some(spec) = &self.heights else {
            return Ok(None);
        };
        let extent = match (&self.grid, &self.csv) {
            (None, Some(path)) => TerrainMap::from_csv_path(base_dir.join(path))?.range(),
            (grid, _) => {
                let g = grid.unwrap_or_default();
                (g.start, g.end)
            }
        };
        spec.build(base_dir, extent).map(Some)
    }
}

/// A cost feature that becomes known at MPC step `step`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapUpdate {
    /// MPC step at which the update is known (0 = before the first plan).
    pub step: usize,
    /// The cost added to the map from then on.
    pub feature: Feature,
}

fn non_negative(field: &str, v: f64) -> Result<(), TerrainError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(TerrainError::param(
            field,
            v,
            "must be a finite number >= 0",
        ))
    }
}
