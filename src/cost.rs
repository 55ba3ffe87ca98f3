//! Costs of the footstep problem (paper eq. 15 with the terrain term of §III-C).
//!
//! ```text
//! J = Φ(x_N) + Σ_{n=0}^{N-1} L_n(x_n, u_n)
//! L_n = ½ (x_n − x_ref)ᵀ Q (x_n − x_ref) + ½ u_nᵀ R u_n + w_terrain · c(p_n)   (terrain for n ≥ 1)
//! Φ   = ½ (x_N − x_ref)ᵀ Q_N (x_N − x_ref)               + w_terrain · c(p_N)
//! ```
//!
//! Symbols (each used once here, with the paper's names in snake_case):
//! - `l`, `l_x`, `l_u`, `l_xx`, `l_uu`, `l_ux`: a stage cost and its derivatives at `(x_n, u_n)`.
//! - `phi`, `phi_x`, `phi_xx`: the final cost and its derivatives at `x_N`.
//! - `x_ref`: the passive gait's section state; `q`, `r`, `q_final`: the weight matrices.
//! - `p` = `x[3]`: the stance-toe foothold along the ramp [m]; `c(p)`: the terrain cost there.
//! - `LocalQuadratic { p0, value, slope, curvature }`: `c(p) ≈ value + slope·(p−p0) + ½ curvature·(p−p0)²`.
//!
//! Expansions are plain values that add up (`quadratic + terrain`), so a cost is a sum of small terms:
//! a pair `(A, B)` of costs is itself a cost. The terrain enters the expansion only through the
//! local quadratic model at the nominal foothold; the cost *value* always uses the true `c(p)`,
//! which is what the solver's line search accepts on.

use std::ops::{Add, AddAssign};

use nalgebra::{SMatrix, SVector};

use crate::error::Error;

/// Second-order expansion of one stage cost at `(x, u)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageExpansion<const NX: usize, const NU: usize> {
    /// Value `l(x, u)`.
    pub l: f64,
    pub l_x: SVector<f64, NX>,
    pub l_u: SVector<f64, NU>,
    pub l_xx: SMatrix<f64, NX, NX>,
    pub l_uu: SMatrix<f64, NU, NU>,
    pub l_ux: SMatrix<f64, NU, NX>,
}

impl<const NX: usize, const NU: usize> StageExpansion<NX, NU> {
    /// The expansion of a zero cost.
    pub fn zero() -> Self {
        Self {
            l: 0.0,
            l_x: SVector::zeros(),
            l_u: SVector::zeros(),
            l_xx: SMatrix::zeros(),
            l_uu: SMatrix::zeros(),
            l_ux: SMatrix::zeros(),
        }
    }
}

impl<const NX: usize, const NU: usize> Default for StageExpansion<NX, NU> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const NX: usize, const NU: usize> AddAssign for StageExpansion<NX, NU> {
    fn add_assign(&mut self, o: Self) {
        self.l += o.l;
        self.l_x += o.l_x;
        self.l_u += o.l_u;
        self.l_xx += o.l_xx;
        self.l_uu += o.l_uu;
        self.l_ux += o.l_ux;
    }
}

impl<const NX: usize, const NU: usize> Add for StageExpansion<NX, NU> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self += o;
        self
    }
}

/// Second-order expansion of the final cost at `x_N`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FinalExpansion<const NX: usize> {
    /// Value `phi(x_N)`.
    pub phi: f64,
    pub phi_x: SVector<f64, NX>,
    pub phi_xx: SMatrix<f64, NX, NX>,
}

impl<const NX: usize> FinalExpansion<NX> {
    /// The expansion of a zero cost.
    pub fn zero() -> Self {
        Self {
            phi: 0.0,
            phi_x: SVector::zeros(),
            phi_xx: SMatrix::zeros(),
        }
    }
}

impl<const NX: usize> Default for FinalExpansion<NX> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const NX: usize> AddAssign for FinalExpansion<NX> {
    fn add_assign(&mut self, o: Self) {
        self.phi += o.phi;
        self.phi_x += o.phi_x;
        self.phi_xx += o.phi_xx;
    }
}

impl<const NX: usize> Add for FinalExpansion<NX> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self += o;
        self
    }
}

/// A cost `Φ(x_N) + Σ L_n(x_n, u_n)` with its second-order expansions.
///
/// Contract: `stage_expansion(n, x, u).l == stage_cost(n, x, u)` and
/// `final_expansion(x).phi == final_cost(x)`; the derivatives may be a model (Gauss–Newton,
/// a local fit of the terrain), the values must be the true cost. Implementations must not
/// allocate (the solver promises an allocation-free solve).
pub trait Cost<const NX: usize, const NU: usize> {
    /// `L_n(x, u)`, stage `n = 0..N-1`.
    fn stage_cost(&self, n: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64;
    /// Value and second-order expansion of `L_n` at `(x, u)`.
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> StageExpansion<NX, NU>;
    /// `Φ(x_N)`.
    fn final_cost(&self, x: &SVector<f64, NX>) -> f64;
    /// Value and second-order expansion of `Φ` at `x_N`.
    fn final_expansion(&self, x: &SVector<f64, NX>) -> FinalExpansion<NX>;
    /// The terrain part of `L_n` (reported in the iteration history). Default 0.
    fn stage_terrain_cost(&self, _n: usize, _x: &SVector<f64, NX>, _u: &SVector<f64, NU>) -> f64 {
        0.0
    }
    /// The terrain part of `Φ`. Default 0.
    fn final_terrain_cost(&self, _x: &SVector<f64, NX>) -> f64 {
        0.0
    }
}

impl<const NX: usize, const NU: usize, C: Cost<NX, NU> + ?Sized> Cost<NX, NU> for &C {
    fn stage_cost(&self, n: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        (**self).stage_cost(n, x, u)
    }
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> StageExpansion<NX, NU> {
        (**self).stage_expansion(n, x, u)
    }
    fn final_cost(&self, x: &SVector<f64, NX>) -> f64 {
        (**self).final_cost(x)
    }
    fn final_expansion(&self, x: &SVector<f64, NX>) -> FinalExpansion<NX> {
        (**self).final_expansion(x)
    }
    fn stage_terrain_cost(&self, n: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        (**self).stage_terrain_cost(n, x, u)
    }
    fn final_terrain_cost(&self, x: &SVector<f64, NX>) -> f64 {
        (**self).final_terrain_cost(x)
    }
}

/// The sum of two costs is a cost: values, expansions and terrain parts add.
impl<const NX: usize, const NU: usize, A: Cost<NX, NU>, B: Cost<NX, NU>> Cost<NX, NU> for (A, B) {
    fn stage_cost(&self, n: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.0.stage_cost(n, x, u) + self.1.stage_cost(n, x, u)
    }
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> StageExpansion<NX, NU> {
        self.0.stage_expansion(n, x, u) + self.1.stage_expansion(n, x, u)
    }
    fn final_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.0.final_cost(x) + self.1.final_cost(x)
    }
    fn final_expansion(&self, x: &SVector<f64, NX>) -> FinalExpansion<NX> {
        self.0.final_expansion(x) + self.1.final_expansion(x)
    }
    fn stage_terrain_cost(&self, n: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.0.stage_terrain_cost(n, x, u) + self.1.stage_terrain_cost(n, x, u)
    }
    fn final_terrain_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.0.final_terrain_cost(x) + self.1.final_terrain_cost(x)
    }
}

/// `L = ½ (x−x_ref)ᵀ Q (x−x_ref) + ½ uᵀ R u`, `Φ = ½ (x−x_ref)ᵀ Q_N (x−x_ref)`.
///
/// Only the symmetric parts of `q`, `r`, `q_final` matter (the expansion symmetrises them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadraticCost<const NX: usize, const NU: usize> {
    pub x_ref: SVector<f64, NX>,
    pub q: SMatrix<f64, NX, NX>,
    pub r: SMatrix<f64, NU, NU>,
    pub q_final: SMatrix<f64, NX, NX>,
}

impl<const NX: usize, const NU: usize> QuadraticCost<NX, NU> {
    fn sym<const D: usize>(m: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
        (m + m.transpose()) * 0.5
    }
}

impl<const NX: usize, const NU: usize> Cost<NX, NU> for QuadraticCost<NX, NU> {
    fn stage_cost(&self, _n: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        let dx = x - self.x_ref;
        0.5 * dx.dot(&(self.q * dx)) + 0.5 * u.dot(&(self.r * u))
    }
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> StageExpansion<NX, NU> {
        let q = Self::sym(&self.q);
        let r = Self::sym(&self.r);
        let dx = x - self.x_ref;
        StageExpansion {
            l: self.stage_cost(n, x, u),
            l_x: q * dx,
            l_u: r * u,
            l_xx: q,
            l_uu: r,
            l_ux: SMatrix::zeros(),
        }
    }
    fn final_cost(&self, x: &SVector<f64, NX>) -> f64 {
        let dx = x - self.x_ref;
        0.5 * dx.dot(&(self.q_final * dx))
    }
    fn final_expansion(&self, x: &SVector<f64, NX>) -> FinalExpansion<NX> {
        let q_final = Self::sym(&self.q_final);
        FinalExpansion {
            phi: self.final_cost(x),
            phi_x: q_final * (x - self.x_ref),
            phi_xx: q_final,
        }
    }
}

/// Local model of the foothold cost around `p0` (defined with the terrain maps).
pub use crate::terrain::LocalQuadratic;

/// Cost of placing a foot at `p` along the ground, and its local quadratic model.
///
/// `local(p0).value` must equal `cost(p0)`. Must not allocate.
pub trait FootholdCost {
    /// The true cost `c(p)`.
    fn cost(&self, p: f64) -> f64;
    /// A local quadratic model of `c` around `p0`.
    fn local(&self, p0: f64) -> LocalQuadratic;
    /// The exact second-order expansion at `p0` of the expected cost
    /// `c_σ(p) = E[c(p + σZ)]`, `Z` standard normal, `sigma` ≥ 0 [m]: the
    /// cost of a foothold planned at `p` that lands with a spread `sigma`
    /// (`sigma = 0`: the true cost's own expansion).
    fn smoothed(&self, p0: f64, sigma: f64) -> LocalQuadratic;
}

impl<F: FootholdCost + ?Sized> FootholdCost for &F {
    fn cost(&self, p: f64) -> f64 {
        (**self).cost(p)
    }
    fn local(&self, p0: f64) -> LocalQuadratic {
        (**self).local(p0)
    }
    fn smoothed(&self, p0: f64, sigma: f64) -> LocalQuadratic {
        (**self).smoothed(p0, sigma)
    }
}

/// Zero terrain cost everywhere.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flat;

impl FootholdCost for Flat {
    fn cost(&self, _p: f64) -> f64 {
        0.0
    }
    fn local(&self, p0: f64) -> LocalQuadratic {
        LocalQuadratic {
            p0,
            value: 0.0,
            slope: 0.0,
            curvature: 0.0,
        }
    }
    fn smoothed(&self, p0: f64, _sigma: f64) -> LocalQuadratic {
        self.local(p0)
    }
}

/// A Gaussian patch `c(p) = height · exp(−(p − center)² / (2 width²))` with its exact expansion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianBump {
    /// Peak cost [-].
    pub height: f64,
    /// Centre [m].
    pub center: f64,
    /// Standard deviation [m], > 0.
    pub width: f64,
}

impl FootholdCost for GaussianBump {
    fn cost(&self, p: f64) -> f64 {
        let d = (p - self.center) / self.width;
        self.height * (-0.5 * d * d).exp()
    }
    fn local(&self, p0: f64) -> LocalQuadratic {
        let s2 = self.width * self.width;
        let d = p0 - self.center;
        let value = self.cost(p0);
        LocalQuadratic {
            p0,
            value,
            slope: -value * d / s2,
            curvature: value * (d * d / s2 - 1.0) / s2,
        }
    }
    /// A Gaussian smoothed by a Gaussian: the same mass on the width
    /// `√(width² + σ²)`.
    fn smoothed(&self, p0: f64, sigma: f64) -> LocalQuadratic {
        let width = self.width.hypot(sigma);
        GaussianBump {
            height: self.height * self.width / width,
            center: self.center,
            width,
        }
        .local(p0)
    }
}

/// `w_terrain · c(x[index])` on the footholds `x_1 … x_N` (the foothold of `x_0` is already placed,
/// so stage 0 carries no terrain term).
///
/// The expansion is the local model at the nominal foothold, with its curvature raised to at
/// least `curvature_floor`. An `index` outside the state makes every value NaN, which the solver
/// rejects (it never panics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootholdTerm<F> {
    pub foothold: F,
    /// Which state component is the foothold.
    pub index: usize,
    /// `w_terrain` [-], ≥ 0.
    pub weight: f64,
    /// Lower bound on the modelled curvature [1/m²]; see [`WalkingCostSettings::terrain_curvature_floor`].
    pub curvature_floor: f64,
    /// The spread each planned foothold is expected to land with; the term is then the expected
    /// cost under it ([`FootholdCost::smoothed`]).
    pub spread: FootholdSpread,
}

/// The spread `σ_n` [m] with which planned foothold `x_n[index]` is expected to land:
/// `σ_n = min(max, first + growth · (n − 1))` for `n ≥ 1`, the final foothold at the limit
/// `n → ∞` (`max` when `growth > 0`, else `min(max, first)`). All zero: the true cost, bit for bit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FootholdSpread {
    /// `σ_1` [m].
    pub first: f64,
    /// Added per step further into the horizon [m].
    pub growth: f64,
    /// Largest spread [m].
    pub max: f64,
}

impl FootholdSpread {
    /// The wider of the two in each of `first`, `growth` and `max`.
    pub fn widest(self, other: FootholdSpread) -> FootholdSpread {
        FootholdSpread {
            first: self.first.max(other.first),
            growth: self.growth.max(other.growth),
            max: self.max.max(other.max),
        }
    }

    /// `σ_n` of stage `n`; `None` is the final foothold.
    pub fn at(&self, n: Option<usize>) -> f64 {
        match n {
            Some(n) => self
                .max
                .min(self.first + self.growth * n.saturating_sub(1) as f64),
            None if self.growth > 0.0 => self.max,
            None => self.max.min(self.first),
        }
    }
}

impl<F: FootholdCost> FootholdTerm<F> {
    /// The cost the solver accepts on: the expectation under the stage's spread (`n = None`:
    /// the final foothold).
    fn value<const NX: usize>(&self, n: Option<usize>, x: &SVector<f64, NX>) -> f64 {
        let Some(&p) = x.get(self.index) else {
            return f64::NAN;
        };
        match self.spread.at(n) {
            0.0 => self.weight * self.foothold.cost(p),
            sigma => self.weight * self.foothold.smoothed(p, sigma).value,
        }
    }

    /// The true cost, whatever the spread (what a plan reports).
    fn true_value<const NX: usize>(&self, x: &SVector<f64, NX>) -> f64 {
        match x.get(self.index) {
            Some(&p) => self.weight * self.foothold.cost(p),
            None => f64::NAN,
        }
    }

    fn expansion<const NX: usize>(
        &self,
        n: Option<usize>,
        x: &SVector<f64, NX>,
    ) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        let mut g = SVector::zeros();
        let mut h = SMatrix::zeros();
        let Some(&p) = x.get(self.index) else {
            return (f64::NAN, g, h);
        };
        let local = match self.spread.at(n) {
            0.0 => self.foothold.local(p),
            sigma => self.foothold.smoothed(p, sigma),
        };
        g[self.index] = self.weight * local.slope;
        h[(self.index, self.index)] = self.weight * local.curvature.max(self.curvature_floor);
        (self.weight * local.value, g, h)
    }
}

impl<const NX: usize, const NU: usize, F: FootholdCost> Cost<NX, NU> for FootholdTerm<F> {
    fn stage_cost(&self, n: usize, x: &SVector<f64, NX>, _u: &SVector<f64, NU>) -> f64 {
        if n == 0 { 0.0 } else { self.value(Some(n), x) }
    }
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, NX>,
        _u: &SVector<f64, NU>,
    ) -> StageExpansion<NX, NU> {
        let mut e = StageExpansion::zero();
        if n > 0 {
            (e.l, e.l_x, e.l_xx) = self.expansion(Some(n), x);
        }
        e
    }
    fn final_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.value(None, x)
    }
    fn final_expansion(&self, x: &SVector<f64, NX>) -> FinalExpansion<NX> {
        let (phi, phi_x, phi_xx) = self.expansion(None, x);
        FinalExpansion { phi, phi_x, phi_xx }
    }
    fn stage_terrain_cost(&self, n: usize, x: &SVector<f64, NX>, _u: &SVector<f64, NU>) -> f64 {
        if n == 0 { 0.0 } else { self.true_value(x) }
    }
    fn final_terrain_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.true_value(x)
    }
}

/// Number of section states of the walker, `x = [θst, θ̇st, θ̇sw, p]`.
pub const WALKER_NX: usize = 4;
/// Number of once-per-step controls, `u = [ι1, ι2, kp1, kp2, kd1, kd2]`.
pub const WALKER_NU: usize = 6;
/// Index of the foothold `p` in the walker's state.
pub const FOOTHOLD_INDEX: usize = 3;

/// Weights of the walker's cost. All must be finite and ≥ 0 (the curvature floor: any value < +inf).
///
/// The quadratic costs carry a factor ½ (`½ q_θ (θst − θst_ref)² + …`), the usual convention,
/// so the Hessian of a term is its weight.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WalkingCostSettings {
    /// Stage weight on the stance-angle deviation `θst − θst_ref` [1/rad²]. Default 10.0.
    pub q_theta_st: f64,
    /// Stage weight on the stance angular-velocity deviation [s²/rad²]. Default 1.0.
    pub q_theta_dot_st: f64,
    /// Stage weight on the swing angular-velocity deviation [s²/rad²]. Default 1.0.
    pub q_theta_dot_sw: f64,
    /// Weight on each toe impulse `ι1, ι2` [1/(N·s)²]. Default 1.0.
    pub r_impulse: f64,
    /// Weight on the proportional gains `kp1, kp2` [1/(N·m/rad)²]. Default 0.01, so a gain of 10
    /// costs as much as an impulse of 1 N·s.
    pub r_kp: f64,
    /// Weight on the derivative gains `kd1, kd2` [1/(N·m·s/rad)²]. Default 0.01 (same reasoning).
    pub r_kd: f64,
    /// `w_terrain`: weight of the terrain cost on every foothold `p_1 … p_N` [-]. Default 1.0.
    pub w_terrain: f64,
    /// Final weights = `final_weight` × stage weights on the deviation from the passive gait.
    /// Default 100.0: the paper found a heavy final cost essential (it frees the intermediate
    /// steps to deviate and still asks for the passive gait at the end of the horizon).
    pub final_weight: f64,
    /// Lower bound on the curvature of the terrain's local model [1/m²]. Default 0.0: negative
    /// curvature (the top of a cost patch) is dropped, which keeps `l_xx` positive semidefinite so
    /// the regularisation is not spent on the terrain; the slope still pushes the foot away.
    /// The paper's eq. 14 fit always has curvature 2 > 0 and is unaffected. `-inf` = no floor.
    pub terrain_curvature_floor: f64,
    /// `σ_1`: the spread [m] with which the next planned foothold is expected to land; the
    /// terrain term of foothold `n` is then the expected cost `E[c(p + σ_n Z)]`
    /// ([`FootholdSpread`]), which keeps footholds off sharp edges by about `2σ` and gives flat
    /// bands and plateaus a slope toward their nearer edge. Default 0.0 (the true cost).
    pub foothold_spread: f64,
    /// Added to the spread per step further into the horizon [m/step]: far footholds are planned
    /// on a blurred map and sharpened as they come closer (continuation over the receding
    /// horizon). Default 0.0.
    pub foothold_spread_growth: f64,
    /// Largest spread [m], in `[foothold_spread, 0.5]` (the work of one evaluation grows with
    /// the spread over the map's spacing). Default 0.0.
    pub foothold_spread_max: f64,
}

impl Default for WalkingCostSettings {
    fn default() -> Self {
        Self {
            q_theta_st: 10.0,
            q_theta_dot_st: 1.0,
            q_theta_dot_sw: 1.0,
            r_impulse: 1.0,
            r_kp: 0.01,
            r_kd: 0.01,
            w_terrain: 1.0,
            final_weight: 100.0,
            terrain_curvature_floor: 0.0,
            foothold_spread: 0.0,
            foothold_spread_growth: 0.0,
            foothold_spread_max: 0.0,
        }
    }
}

impl WalkingCostSettings {
    /// Checks every weight is finite and ≥ 0.
    pub fn validate(&self) -> Result<(), Error> {
        let fields = [
            ("q_theta_st", self.q_theta_st),
            ("q_theta_dot_st", self.q_theta_dot_st),
            ("q_theta_dot_sw", self.q_theta_dot_sw),
            ("r_impulse", self.r_impulse),
            ("r_kp", self.r_kp),
            ("r_kd", self.r_kd),
            ("w_terrain", self.w_terrain),
            ("final_weight", self.final_weight),
            ("foothold_spread", self.foothold_spread),
            ("foothold_spread_growth", self.foothold_spread_growth),
            ("foothold_spread_max", self.foothold_spread_max),
        ];
        for (field, value) in fields {
            if !value.is_finite() || value < 0.0 {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite and >= 0",
                });
            }
        }
        let floor = self.terrain_curvature_floor;
        if floor.is_nan() || floor == f64::INFINITY {
            return Err(Error::InvalidParameter {
                field: "terrain_curvature_floor",
                value: floor,
                reason: "must be < +inf (-inf = no floor)",
            });
        }
        let spread_set = self.foothold_spread > 0.0 || self.foothold_spread_growth > 0.0;
        let max = self.foothold_spread_max;
        if max > MAX_FOOTHOLD_SPREAD
            || (spread_set && max < self.foothold_spread.max(f64::MIN_POSITIVE))
        {
            return Err(Error::InvalidParameter {
                field: "foothold_spread_max",
                value: max,
                reason: "must be in [foothold_spread, 0.5] m and > 0 when a spread is set",
            });
        }
        Ok(())
    }

    /// The spreads of the footholds, from the three `foothold_spread*` fields.
    pub fn spread(&self) -> FootholdSpread {
        FootholdSpread {
            first: self.foothold_spread,
            growth: self.foothold_spread_growth,
            max: self.foothold_spread_max,
        }
    }

    /// These settings with the three `foothold_spread*` fields from `s`.
    pub fn with_spread(self, s: FootholdSpread) -> WalkingCostSettings {
        WalkingCostSettings {
            foothold_spread: s.first,
            foothold_spread_growth: s.growth,
            foothold_spread_max: s.max,
            ..self
        }
    }
}

/// Largest `foothold_spread_max` [m].
pub const MAX_FOOTHOLD_SPREAD: f64 = 0.5;

/// The walker's cost: quadratic on the deviation from the passive gait's section state
/// `x_ref` (components 0..3; the foothold is left to the terrain) and on effort, plus
/// `w_terrain · c(p_n)` on every foothold, plus a heavy final cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkingCost<F> {
    pub settings: WalkingCostSettings,
    pub quadratic: QuadraticCost<WALKER_NX, WALKER_NU>,
    pub terrain: FootholdTerm<F>,
}

impl<F: FootholdCost> WalkingCost<F> {
    /// `x_ref` is the passive gait's section state; its foothold component is ignored.
    pub fn new(
        x_ref: SVector<f64, WALKER_NX>,
        foothold: F,
        settings: WalkingCostSettings,
    ) -> Result<Self, Error> {
        settings.validate()?;
        for i in 0..FOOTHOLD_INDEX {
            if !x_ref[i].is_finite() {
                return Err(Error::InvalidParameter {
                    field: "x_ref",
                    value: x_ref[i],
                    reason: "must be finite",
                });
            }
        }
        let s = &settings;
        let q = SMatrix::<f64, WALKER_NX, WALKER_NX>::from_diagonal(&SVector::from([
            s.q_theta_st,
            s.q_theta_dot_st,
            s.q_theta_dot_sw,
            0.0,
        ]));
        let r = SMatrix::<f64, WALKER_NU, WALKER_NU>::from_diagonal(&SVector::from([
            s.r_impulse,
            s.r_impulse,
            s.r_kp,
            s.r_kp,
            s.r_kd,
            s.r_kd,
        ]));
        let mut x_ref = x_ref;
        x_ref[FOOTHOLD_INDEX] = 0.0; // unweighted; zero keeps the arithmetic finite
        Ok(Self {
            settings,
            quadratic: QuadraticCost {
                x_ref,
                q,
                r,
                q_final: q * s.final_weight,
            },
            terrain: FootholdTerm {
                foothold,
                index: FOOTHOLD_INDEX,
                weight: s.w_terrain,
                curvature_floor: s.terrain_curvature_floor,
                spread: s.spread(),
            },
        })
    }
}

/// The sum of the quadratic part and the terrain term (the pair's [`Cost`]).
impl<F: FootholdCost> Cost<WALKER_NX, WALKER_NU> for WalkingCost<F> {
    fn stage_cost(
        &self,
        n: usize,
        x: &SVector<f64, WALKER_NX>,
        u: &SVector<f64, WALKER_NU>,
    ) -> f64 {
        self.parts().stage_cost(n, x, u)
    }
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, WALKER_NX>,
        u: &SVector<f64, WALKER_NU>,
    ) -> StageExpansion<WALKER_NX, WALKER_NU> {
        self.parts().stage_expansion(n, x, u)
    }
    fn final_cost(&self, x: &SVector<f64, WALKER_NX>) -> f64 {
        self.parts().final_cost(x)
    }
    fn final_expansion(&self, x: &SVector<f64, WALKER_NX>) -> FinalExpansion<WALKER_NX> {
        self.parts().final_expansion(x)
    }
    fn stage_terrain_cost(
        &self,
        n: usize,
        x: &SVector<f64, WALKER_NX>,
        u: &SVector<f64, WALKER_NU>,
    ) -> f64 {
        self.parts().stage_terrain_cost(n, x, u)
    }
    fn final_terrain_cost(&self, x: &SVector<f64, WALKER_NX>) -> f64 {
        self.parts().final_terrain_cost(x)
    }
}

impl<F: FootholdCost> WalkingCost<F> {
    /// The two parts as a pair of costs.
    fn parts(&self) -> (&QuadraticCost<WALKER_NX, WALKER_NU>, &FootholdTerm<F>) {
        (&self.quadratic, &self.terrain)
    }
}

/// `L = ½ (u − u_ref)ᵀ diag(r) (u − u_ref)`, no final term: a control cost
/// about controls whose neutral value is not zero (the SLIP's touchdown
/// angle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlTracking<const NU: usize> {
    pub u_ref: SVector<f64, NU>,
    /// Diagonal weights, ≥ 0.
    pub r: SVector<f64, NU>,
}

impl<const NX: usize, const NU: usize> Cost<NX, NU> for ControlTracking<NU> {
    fn stage_cost(&self, _n: usize, _x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        let du = u - self.u_ref;
        0.5 * du.dot(&self.r.component_mul(&du))
    }
    fn stage_expansion(
        &self,
        n: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> StageExpansion<NX, NU> {
        StageExpansion {
            l: <Self as Cost<NX, NU>>::stage_cost(self, n, x, u),
            l_u: self.r.component_mul(&(u - self.u_ref)),
            l_uu: SMatrix::from_diagonal(&self.r),
            ..StageExpansion::zero()
        }
    }
    fn final_cost(&self, _x: &SVector<f64, NX>) -> f64 {
        0.0
    }
    fn final_expansion(&self, _x: &SVector<f64, NX>) -> FinalExpansion<NX> {
        FinalExpansion::zero()
    }
}
