//! Local quadratic foothold cost models (paper §III-C, eqs. 12–14).
//!
//! Symbols: `p` foothold position [m], `p0` expansion point (the nominal
//! foothold `x*_[n]`) [m], `w` fit half-width [m], `t = (s − p0)/w` scaled
//! offset [–], `h` the least-squares fit of the cost over `|s − p0| ≤ w`,
//! `zeta = h'(p0)` [1/m], `psi` slope amplification [–],
//! `H = sign(zeta) psi h(p0)` [–].
//!
//! Every model is returned as
//! `c(p) ≈ value + slope (p − p0) + ½ curvature (p − p0)²`.
//!
//! * [`LocalModelKind::PaperEq14`]: eq. 14 expanded about `p0` reads
//!   `p(x) = h(p0) + 2H (x − p0) + (x − p0)²`, so `value = h(p0)`,
//!   `slope = 2H`, `curvature = 2` (the unit leading coefficient). We use
//!   `max(h(p0), 0)` inside `H` (a cost is never negative; a fit can dip
//!   below zero on noisy data and would then flip the slope).
//! * [`LocalModelKind::ClampedLeastSquares`]: the least-squares quadratic
//!   itself, `value = h(p0)`, `slope = h'(p0)`,
//!   `curvature = max(h''(p0), min_curvature)`.
//! * [`LocalModelKind::ClampedExpansion`]: the interpolant's own
//!   second-order Taylor expansion, `value = c(p0)`, `slope = c'(p0)`,
//!   `curvature = max(c''(p0), min_curvature)`.
//!
//! Sparse data: the least-squares fits need `min_points` (≥ 3) points in the
//! window. With fewer, [`SparseFallback::Interpolant`] (default) uses the
//! interpolant's value, slope and curvature at `p0` in place of the fit's
//! `h(p0)`, `h'(p0)`, `h''(p0)`; [`SparseFallback::Error`] returns
//! [`TerrainError::TooFewPoints`]. Dense windows are subsampled with an even
//! stride to at most `max_points`, which keeps a fit `O(log n)` in the map
//! size.

use super::TerrainError;
use super::map::TerrainMap;
use serde::Deserialize;

/// `c(p) ≈ value + slope·(p − p0) + ½·curvature·(p − p0)²`
/// (`p`: ground distance along the slope [m]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalQuadratic {
    /// Expansion point [m].
    pub p0: f64,
    /// Model value at `p0` [–].
    pub value: f64,
    /// Model slope at `p0` [1/m].
    pub slope: f64,
    /// Model second derivative [1/m²], `> 0` for every kind.
    pub curvature: f64,
}

impl LocalQuadratic {
    /// Model value at `p` [–].
    #[inline]
    pub fn eval(&self, p: f64) -> f64 {
        let d = p - self.p0;
        self.value + self.slope * d + 0.5 * self.curvature * d * d
    }

    /// Model derivative at `p` [1/m].
    #[inline]
    pub fn gradient(&self, p: f64) -> f64 {
        self.slope + self.curvature * (p - self.p0)
    }
}

/// Which local model to build at a foothold.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LocalModelKind {
    /// Paper eq. 14 with slope amplification `psi > 0` (paper: 1).
    PaperEq14 {
        /// Slope amplification `ψ` [–]. Default 1.0.
        #[serde(default = "one")]
        psi: f64,
    },
    /// Least-squares quadratic with curvature clamped to `min_curvature`.
    ClampedLeastSquares,
    /// Exact second-order expansion of the interpolant, curvature clamped.
    ClampedExpansion,
}

fn one() -> f64 {
    1.0
}

/// The default is the exact expansion: the planner accepts a step on the
/// true cost `c(p)`, and only a model with the true slope makes its search
/// direction a descent direction of that cost (`docs/planner.md`). The
/// paper's eq. 14 stays available (`scenarios/paper.toml` uses it).
impl Default for LocalModelKind {
    fn default() -> Self {
        LocalModelKind::ClampedExpansion
    }
}

/// What to do when the fit window holds fewer than `min_points` points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SparseFallback {
    /// Use the interpolant's value, slope and curvature at `p0` in place of
    /// the fit (default).
    #[default]
    Interpolant,
    /// Return [`TerrainError::TooFewPoints`].
    Error,
}

/// Settings of the local foothold model. Defaults follow the paper, except
/// the kind (see [`LocalModelKind`]'s default).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocalModelSettings {
    /// Model kind. Default [`LocalModelKind::ClampedExpansion`].
    pub model: LocalModelKind,
    /// Nominal step length (ground distance) [m]. Default 0.535, the passive
    /// compass-gait step on a 3° slope (0.5354 m).
    pub nominal_step: f64,
    /// Fit half-width as a fraction of `nominal_step` [–]. Default 0.2
    /// (paper: ±20 %).
    pub fit_fraction: f64,
    /// Lower bound on the curvature of the clamped kinds [1/m²]. Default 2.0,
    /// the fixed curvature of eq. 14, so the kinds can be swapped without
    /// retuning.
    pub min_curvature: f64,
    /// Fewest points a least-squares fit accepts (≥ 3). Default 3.
    pub min_points: usize,
    /// Most points a fit uses; denser windows are subsampled with an even
    /// stride (≥ `min_points`). Default 512.
    pub max_points: usize,
    /// Behaviour when the window has fewer than `min_points` points.
    /// Default [`SparseFallback::Interpolant`].
    pub sparse: SparseFallback,
}

impl Default for LocalModelSettings {
    fn default() -> Self {
        LocalModelSettings {
            model: LocalModelKind::default(),
            nominal_step: 0.535,
            fit_fraction: 0.2,
            min_curvature: 2.0,
            min_points: 3,
            max_points: 512,
            sparse: SparseFallback::Interpolant,
        }
    }
}

impl LocalModelSettings {
    /// Settings with the given kind and all other fields at their defaults.
    pub fn with_kind(model: LocalModelKind) -> Self {
        LocalModelSettings {
            model,
            ..Self::default()
        }
    }

    /// Fit half-width `w = fit_fraction × nominal_step` [m].
    pub fn half_width(&self) -> f64 {
        self.fit_fraction * self.nominal_step
    }

    /// Check every field against its documented range.
    pub fn validate(&self) -> Result<(), TerrainError> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(TerrainError::param(field, v, "must be a finite number > 0"))
            }
        };
        if let LocalModelKind::PaperEq14 { psi } = self.model {
            positive("psi", psi)?;
        }
        positive("nominal_step", self.nominal_step)?;
        positive("fit_fraction", self.fit_fraction)?;
        positive("min_curvature", self.min_curvature)?;
        if self.min_points < 3 {
            return Err(TerrainError::param(
                "min_points",
                self.min_points as f64,
                "a quadratic fit needs at least 3 points",
            ));
        }
        if self.max_points < self.min_points {
            // Blame the one moved away from its default.
            let (field, value) = if self.min_points != LocalModelSettings::default().min_points {
                ("min_points", self.min_points)
            } else {
                ("max_points", self.max_points)
            };
            return Err(TerrainError::param(
                field,
                value as f64,
                "min_points must be at most max_points",
            ));
        }
        Ok(())
    }
}

/// What a local fit saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FitInfo {
    /// Points with `|s − p0| ≤ w`.
    pub points_in_window: usize,
    /// Points the least-squares fit used after subsampling (0 for
    /// `ClampedExpansion` and for the fallback).
    pub points_used: usize,
    /// Whether the sparse-data fallback replaced the fit.
    pub fallback: bool,
}

/// `(h(p0), h'(p0), h''(p0))` of a least-squares quadratic, or `None` when
/// the normal equations are singular.
fn least_squares(s: &[f64], c: &[f64], p0: f64, w: f64, stride: usize) -> Option<[f64; 3]> {
    // Moments in the scaled offset t = (s - p0)/w ∈ [-1, 1] keep the 3×3
    // normal matrix well conditioned whatever the map's extent.
    let mut m = [0.0f64; 5];
    let mut r = [0.0f64; 3];
    let mut i = 0;
    while i < s.len() {
        let t = (s[i] - p0) / w;
        let t2 = t * t;
        let ci = c[i];
        m[0] += 1.0;
        m[1] += t;
        m[2] += t2;
        m[3] += t2 * t;
        m[4] += t2 * t2;
        r[0] += ci;
        r[1] += ci * t;
        r[2] += ci * t2;
        i += stride;
    }
    let a = nalgebra::Matrix3::new(m[0], m[1], m[2], m[1], m[2], m[3], m[2], m[3], m[4]);
    let b = nalgebra::Vector3::new(r[0], r[1], r[2]);
    // Reject a numerically singular system (fewer than 3 distinct offsets).
    let det = a.determinant();
    if det.is_nan() || det.abs() <= 1e-12 * m[0].powi(3) {
        return None;
    }
    let x = a.lu().solve(&b)?;
    // h = x0 + x1 t + x2 t², t = (p − p0)/w.
    Some([x[0], x[1] / w, 2.0 * x[2] / (w * w)])
}

pub(crate) fn fit(
    map: &TerrainMap,
    p0: f64,
    settings: &LocalModelSettings,
) -> Result<(LocalQuadratic, FitInfo), TerrainError> {
    settings.validate()?;
    if !p0.is_finite() {
        return Err(TerrainError::param("p0", p0, "must be a finite number"));
    }
    let w = settings.half_width();
    let (lo, hi) = (p0 - w, p0 + w);
    let (i, j) = map.index_range(lo, hi);
    let k = j - i;
    let mut info = FitInfo {
        points_in_window: k,
        points_used: 0,
        fallback: false,
    };
    let finish = |value: f64, slope: f64, curvature: f64| LocalQuadratic {
        p0,
        value,
        slope,
        curvature,
    };
    let fit_or_fallback = |info: &mut FitInfo| -> Result<[f64; 3], TerrainError> {
        if k >= settings.min_points {
            let stride = k.div_ceil(settings.max_points);
            if let Some(x) = least_squares(&map.s()[i..j], &map.costs()[i..j], p0, w, stride) {
                info.points_used = k.div_ceil(stride);
                return Ok(x);
            }
        }
        match settings.sparse {
            SparseFallback::Error => Err(TerrainError::TooFewPoints {
                p0,
                lo,
                hi,
                found: k,
                needed: settings.min_points,
            }),
            SparseFallback::Interpolant => {
                info.fallback = true;
                let (c, dc, ddc) = map.derivatives(p0);
                Ok([c, dc, ddc])
            }
        }
    };
    let model = match settings.model {
        LocalModelKind::ClampedExpansion => {
            let (c, dc, ddc) = map.derivatives(p0);
            finish(c, dc, ddc.max(settings.min_curvature))
        }
        LocalModelKind::ClampedLeastSquares => {
            let [h, zeta, h2] = fit_or_fallback(&mut info)?;
            finish(h, zeta, h2.max(settings.min_curvature))
        }
        LocalModelKind::PaperEq14 { psi } => {
            let [h, zeta, _] = fit_or_fallback(&mut info)?;
            let sign = if zeta > 0.0 {
                1.0
            } else if zeta < 0.0 {
                -1.0
            } else {
                0.0
            };
            let big_h = sign * psi * h.max(0.0);
            finish(h, 2.0 * big_h, 2.0)
        }
    };
    Ok((model, info))
}
