//! The compass gait walker on a slope, with hip PD control and toe impulses
//! (paper §IV, Fig. 6; parameters and conventions of Drake's
//! `examples/compass_gait`).
//!
//! Symbols and units:
//! - `m` leg mass [kg], `mh` hip mass [kg], `l` leg length [m],
//!   `b` hip → leg mass [m], `a = l − b` toe → leg mass [m], `g` [m/s²],
//!   `gamma` slope γ [rad];
//! - `q = [θst, θsw, θ̇st, θ̇sw]`, angles measured from the true vertical,
//!   positive leaning forward (hip ahead of the stance toe); world `x`
//!   forward and downhill, `y` up;
//! - section state `x = [θst⁻, θ̇st⁻, θ̇sw⁻, p]` just before touchdown, with
//!   `θsw⁻ = 2γ − θst⁻` implied by the guard and `p` the position along the
//!   ramp of the stance toe [m] during the step ending at this touchdown;
//! - controls `u = [ι1, ι2, kp1, kp2, kd1, kd2]`: front-toe impulse just
//!   before touchdown and rear-toe impulse just after it [N·s] (along the leg,
//!   toe → hip), and the hip PD gains for the following swing
//!   [N·m/rad, N·m·s/rad]: `τ = −(kp1 θ̄st + kp2 θ̄sw + kd1 θ̄̇st + kd2 θ̄̇sw)`,
//!   `θ̄ = θ − θᵈ(t)`, `qᵈ(t)` the passive gait since the impact.
//!
//! The derivation is in `docs/model.md`.

use crate::error::Error;
use crate::hybrid::{FallReason, HybridModel, Real, is_plain_f64};
use crate::reference::Reference;
use nalgebra::{SMatrix, SVector, Vector2, Vector4};
use num_dual::DualSVec64;
use serde::{Deserialize, Serialize};

/// Full state `[θst, θsw, θ̇st, θ̇sw]`.
pub type State = SVector<f64, 4>;
/// Section state `[θst⁻, θ̇st⁻, θ̇sw⁻, p]`.
pub type Section = SVector<f64, 4>;
/// Controls `[ι1, ι2, kp1, kp2, kd1, kd2]`.
pub type Controls = SVector<f64, 6>;

/// Names of the controls, in order.
pub const CONTROL_NAMES: [&str; 6] = ["i1", "i2", "kp1", "kp2", "kd1", "kd2"];

/// Physical parameters. Defaults are Drake's compass gait on a 3° slope.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Leg mass [kg]. Default 5.0.
    pub m: f64,
    /// Hip mass [kg]. Default 10.0.
    pub mh: f64,
    /// Leg length [m]. Default 1.0.
    pub l: f64,
    /// Distance from the hip to the leg mass [m]. Default 0.5.
    pub b: f64,
    /// Gravity [m/s²]. Default 9.81.
    pub g: f64,
    /// Slope of the ramp [rad], in [0, π/2). Default 3° = π/60.
    pub slope: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            m: 5.0,
            mh: 10.0,
            l: 1.0,
            b: 0.5,
            g: 9.81,
            slope: std::f64::consts::PI / 60.0,
        }
    }
}

impl Params {
    /// Toe → leg mass distance `a = l − b` [m].
    pub fn a(&self) -> f64 {
        self.l - self.b
    }

    /// Check that the parameters describe a physical walker.
    pub fn validate(&self) -> Result<(), Error> {
        let positive = |field, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be a finite number > 0",
                })
            }
        };
        positive("m", self.m)?;
        positive("mh", self.mh)?;
        positive("l", self.l)?;
        positive("b", self.b)?;
        positive("g", self.g)?;
        if self.b >= self.l {
            return Err(Error::InvalidParameter {
                field: "b",
                value: self.b,
                reason: "the leg mass must lie on the leg: need b < l",
            });
        }
        if !(self.slope.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&self.slope)) {
            return Err(Error::InvalidParameter {
                field: "slope",
                value: self.slope,
                reason: "must lie in [0, π/2) rad",
            });
        }
        Ok(())
    }
}

/// Bounds of the once-per-step controls. A toe can only push; gains are
/// limited to a range where the hip torque stays moderate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlBounds {
    /// Largest toe impulse [N·s] (both toes; the lower bound is 0). Default 3.0.
    pub impulse_max: f64,
    /// Proportional gains lie in [-kp_max, kp_max] [N·m/rad]. Default 100.0.
    pub kp_max: f64,
    /// Derivative gains lie in [-kd_max, kd_max] [N·m·s/rad]. Default 20.0.
    pub kd_max: f64,
}

impl Default for ControlBounds {
    fn default() -> Self {
        ControlBounds {
            impulse_max: 3.0,
            kp_max: 100.0,
            kd_max: 20.0,
        }
    }
}

impl ControlBounds {
    /// Check each bound is finite and ≥ 0; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        for (field, value) in [
            ("impulse_max", self.impulse_max),
            ("kp_max", self.kp_max),
            ("kd_max", self.kd_max),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be a finite number ≥ 0",
                });
            }
        }
        Ok(())
    }

    /// `(lower, upper)`.
    pub fn vectors(&self) -> (Controls, Controls) {
        let lower = Controls::from([
            0.0,
            0.0,
            -self.kp_max,
            -self.kp_max,
            -self.kd_max,
            -self.kd_max,
        ]);
        let upper = Controls::from([
            self.impulse_max,
            self.impulse_max,
            self.kp_max,
            self.kp_max,
            self.kd_max,
            self.kd_max,
        ]);
        (lower, upper)
    }
}

/// `[[0, I], [acc_q]] · s` for a second-order system, plus `f_u` on the
/// gain columns `2..6` (`f_u = [0, 0, acc_tau]ᵀ · tau_k`) where `s` has them.
#[inline(always)]
fn propagate_sensitivity<const C: usize>(
    p: &AccelPartials,
    s: &SMatrix<f64, 4, C>,
    gain_columns: bool,
) -> SMatrix<f64, 4, C> {
    let mut ds = SMatrix::<f64, 4, C>::zeros();
    propagate_sensitivity_into(p, s, gain_columns, 0, &mut ds);
    ds
}

/// [`propagate_sensitivity`] written into `ds` (every entry). The first
/// `zero` columns of `s` are known to be zero (impulse columns `< 2`
/// only): their results are zero, unread.
#[inline(always)]
fn propagate_sensitivity_into<const C: usize>(
    p: &AccelPartials,
    s: &SMatrix<f64, 4, C>,
    gain_columns: bool,
    zero: usize,
    ds: &mut SMatrix<f64, 4, C>,
) {
    let [a0, a1] = p.acc_q;
    // The two rows of ∂q̈/∂q by column, as pairs: both accelerations of
    // a column in one pass (the same sums, in the same order).
    let rows: [[f64; 2]; 4] = std::array::from_fn(|i| [a0[i], a1[i]]);
    for (c, (d, col)) in ds.data.0.iter_mut().zip(&s.data.0).enumerate() {
        // A zero column of `S_u` (the impulses' in the transition form)
        // has `F_q·0 = 0`; `F_u` is added below. (A test, not `skip`: the
        // loop is unrolled.)
        if c < zero || (gain_columns && *col == [0.0; 4]) {
            *d = [0.0; 4];
            continue;
        }
        let acc: [f64; 2] = std::array::from_fn(|r| {
            rows[0][r] * col[0] + rows[1][r] * col[1] + rows[2][r] * col[2] + rows[3][r] * col[3]
        });
        *d = [col[2], col[3], acc[0], acc[1]];
    }
    if gain_columns {
        // The impulse columns 0, 1 obey the homogeneous equation: the
        // impulses act only through the impact (`S_u(0) = M_u`).
        for j in 0..4.min(C.saturating_sub(2)) {
            ds[(2, 2 + j)] += p.acc_tau[0] * p.tau_k[j];
            ds[(3, 2 + j)] += p.acc_tau[1] * p.tau_k[j];
        }
    }
}

/// `q̈`, the rows of `∂q̈/∂q`, `∂q̈/∂τ` and `∂τ/∂[kp1, kp2, kd1, kd2]`.
struct AccelPartials {
    acc: [f64; 2],
    acc_q: [[f64; 4]; 2],
    acc_tau: [f64; 2],
    tau_k: [f64; 4],
    /// The hip torque and `sin θst`, `sin θsw` (for the parameter partials).
    tau: f64,
    s_st: f64,
    s_sw: f64,
}

/// Constants of the swing dynamics, computed once from the parameters.
#[derive(Clone, Copy, Debug)]
struct Coefficients {
    /// Mass matrix `[[m11, −mlb cos δ], [−mlb cos δ, m22]]`, `δ = θst − θsw`:
    /// `m11 = mh l² + m (l² + a²)`, `m22 = m b²`, `mlb = m l b`.
    m11: f64,
    m22: f64,
    mlb: f64,
    /// Gravity torque coefficients: `(mh l + m (a + l)) g` on the stance
    /// leg and `m b g` on the swing leg.
    g1: f64,
    g2: f64,
}

impl Coefficients {
    fn new(params: &Params) -> Self {
        let Params { m, mh, l, b, g, .. } = *params;
        let a = params.a();
        Coefficients {
            m11: mh * l * l + m * (l * l + a * a),
            m22: m * b * b,
            mlb: m * l * b,
            g1: (mh * l + m * (a + l)) * g,
            g2: m * b * g,
        }
    }
}

/// `(sin x, cos x)` for `|x| < π/4` by the fdlibm (FreeBSD msun) kernels
/// `__kernel_sin` / `__kernel_cos` (minimax polynomials, error < 1 ulp);
/// `f64::sin_cos` (the C library's) elsewhere. The walker's angles stay
/// within π/4 of the vertical on regular steps, and there this needs no
/// range reduction: two short polynomials in `x²`.
// The coefficients are fdlibm's 21-digit values, kept verbatim so that
// they can be compared with the source digit by digit.
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn sin_cos_f64(x: f64) -> (f64, f64) {
    // Also NaN.
    if x.abs().partial_cmp(&std::f64::consts::FRAC_PI_4) != Some(std::cmp::Ordering::Less) {
        return x.sin_cos();
    }
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    // __kernel_sin(x, 0, 0).
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let sin = x + z * x * (S1 + z * r);
    // __kernel_cos(x, 0).
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cos = w + (((1.0 - w) - hz) + z * r);
    (sin, cos)
}

/// `sin_cos` of a model scalar: [`sin_cos_f64`] for `f64`, the scalar's own
/// (with its derivatives) for dual numbers.
#[inline(always)]
fn sin_cos<T: Real>(x: T) -> (T, T) {
    if is_plain_f64::<T>() {
        let (s, c) = sin_cos_f64(x.re());
        (T::from(s), T::from(c))
    } else {
        x.sin_cos()
    }
}

/// Hip torque of the PD law `τ = −[kp1 kp2 kd1 kd2]·(q − qᵈ)` at the reference
/// value `qd` [N·m].
#[inline]
pub fn pd_torque<T: Real>(qd: &SVector<T, 4>, q: &SVector<T, 4>, u: &SVector<T, 6>) -> T {
    -(u[2] * (q[0] - qd[0]) + u[3] * (q[1] - qd[1]) + u[4] * (q[2] - qd[2]) + u[5] * (q[3] - qd[3]))
}

/// The compass gait walker: parameters, control bounds and the PD reference.
#[derive(Clone, Debug)]
pub struct CompassGait {
    params: Params,
    coefficients: Coefficients,
    bounds: ControlBounds,
    reference: Reference<4>,
    breakpoints: [f64; 1],
    /// The ground's height profile (`None`: the nominal ramp).
    heights: Option<crate::terrain::Heights>,
}

impl CompassGait {
    /// Smallest inter-leg angle `θst − θsw` of a touchdown that is a heel
    /// strike [rad] (a 1 cm step on a 1 m leg). With equal legs and point
    /// feet the swing toe is level with the ramp when the legs pass each
    /// other at `θ = γ` (the corner of Drake's witness); a strike closer
    /// than this is that scuff at mid-stance, not a step: a state 3e-5 rad
    /// away either falls there or takes a full 0.53 m step instead
    /// (`tests/physics.rs`).
    pub const MIN_STRIKE_HIP_ANGLE: f64 = 0.01;

    /// A walker with a zero PD reference. Use the passive gait (`gait::PassiveGait`)
    /// to find its passive gait and [`CompassGait::with_reference`] to track it.
    pub fn new(params: Params, bounds: ControlBounds) -> Result<Self, Error> {
        params.validate()?;
        bounds.validate()?;
        Ok(CompassGait {
            params,
            coefficients: Coefficients::new(&params),
            bounds,
            reference: Reference::zero(),
            breakpoints: [f64::INFINITY],
            heights: None,
        })
    }

    /// Replace the physical parameters, keeping the bounds and the PD
    /// reference (a model whose parameters are being estimated).
    pub fn set_params(&mut self, params: Params) -> Result<(), Error> {
        params.validate()?;
        self.params = params;
        self.coefficients = Coefficients::new(&params);
        Ok(())
    }

    /// The same walker with the PD reference `qᵈ(t)`.
    pub fn with_reference(mut self, reference: Reference<4>) -> Self {
        self.breakpoints = [reference.duration()];
        self.reference = reference;
        self
    }

    /// The same walker on uneven ground `h(s)` (`None`: the nominal ramp,
    /// whose code path is the flat one, bit for bit). Module `ground`.
    pub fn with_heights(mut self, heights: Option<crate::terrain::Heights>) -> Self {
        self.heights = heights;
        self
    }

    /// Replace the ground's height profile (what the walker now knows of it).
    pub fn set_heights(&mut self, heights: Option<crate::terrain::Heights>) {
        self.heights = heights;
    }

    /// The ground's height profile, if the walker is on uneven ground.
    pub fn heights(&self) -> Option<&crate::terrain::Heights> {
        self.heights.as_ref()
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    pub fn bounds(&self) -> &ControlBounds {
        &self.bounds
    }

    pub fn reference(&self) -> &Reference<4> {
        &self.reference
    }

    /// Check that every control lies within its bounds.
    pub fn check_controls(&self, u: &Controls) -> Result<(), Error> {
        let (lower, upper) = self.bounds.vectors();
        for i in 0..6 {
            if !(u[i] >= lower[i] && u[i] <= upper[i]) {
                return Err(Error::ControlOutOfBounds {
                    name: CONTROL_NAMES[i],
                    value: u[i],
                    lower: lower[i],
                    upper: upper[i],
                });
            }
        }
        Ok(())
    }

    /// The mass and length parameters as model scalars (constants for
    /// `f64`, dual directions for the parameter sensitivities).
    #[inline(always)]
    fn phys<T: Real>(&self) -> Phys<T> {
        let Params { m, mh, l, b, .. } = self.params;
        Phys {
            m: T::from(m),
            mh: T::from(mh),
            l: T::from(l),
            b: T::from(b),
        }
    }

    /// `M⁻¹ r` for the swing mass matrix, in closed form.
    fn solve_mass<T: Real>(&self, q: &SVector<T, 4>, r: &Vector2<T>) -> Vector2<T> {
        solve_mass(&self.phys(), q, r)
    }

    /// Hip torque of the PD law `τ = −[kp1 kp2 kd1 kd2]·(q − qᵈ(t))` [N·m].
    #[inline]
    pub fn hip_torque<T: Real>(&self, t: T, q: &SVector<T, 4>, u: &SVector<T, 6>) -> T {
        pd_torque(&self.reference.eval(t), q, u)
    }

    /// Accelerations `q̈ = M⁻¹ (Bτ − bias)`, with `sin`/`cos` of the leg
    /// difference from those of the legs (two `sin_cos` per call).
    #[inline]
    fn accel<T: Real>(&self, q: &SVector<T, 4>, tau: T) -> Vector2<T> {
        let Coefficients {
            m11,
            m22,
            mlb,
            g1,
            g2,
        } = self.coefficients;
        let (s_st, c_st) = sin_cos(q[0]);
        let (s_sw, c_sw) = sin_cos(q[1]);
        let s = s_st * c_sw - c_st * s_sw;
        let c = c_st * c_sw + s_st * s_sw;
        let r0 = -tau + s * q[3] * q[3] * mlb + s_st * g1;
        let r1 = tau - s * q[2] * q[2] * mlb - s_sw * g2;
        let m12 = c * (-mlb);
        // 1/det depends on the angles only: it is computed while r waits
        // for the torque and the velocities.
        let inv_det = (m12 * m12 * -1.0 + m11 * m22).recip();
        Vector2::new(
            (r0 * m22 - m12 * r1) * inv_det,
            (r1 * m11 - m12 * r0) * inv_det,
        )
    }

    /// Accelerations and their partial derivatives, sharing one evaluation
    /// of the trigonometric terms:
    /// `∂q̈/∂q = M⁻¹ (∂r/∂q − (∂M/∂q) q̈)`, `∂q̈/∂k = M⁻¹ B ∂τ/∂k`.
    #[inline(always)]
    fn accel_partials(&self, t: f64, q: &State, u: &Controls) -> AccelPartials {
        let Coefficients {
            m11,
            m22,
            mlb,
            g1,
            g2,
        } = self.coefficients;
        let qd = self.reference.eval(t);
        let dev = [q[0] - qd[0], q[1] - qd[1], q[2] - qd[2], q[3] - qd[3]];
        let k = [u[2], u[3], u[4], u[5]];
        let tau = -(k[0] * dev[0] + k[1] * dev[1] + k[2] * dev[2] + k[3] * dev[3]);
        let (s_st, c_st) = sin_cos_f64(q[0]);
        let (s_sw, c_sw) = sin_cos_f64(q[1]);
        let s = s_st * c_sw - c_st * s_sw;
        let c = c_st * c_sw + s_st * s_sw;
        let m12 = -mlb * c;
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        // M⁻¹ = [[i11, i12], [i12, i22]].
        let (i11, i12, i22) = (m22 * inv_det, -m12 * inv_det, m11 * inv_det);
        let (v_st2, v_sw2) = (q[2] * q[2], q[3] * q[3]);
        let r0 = -tau + mlb * s * v_sw2 + g1 * s_st;
        let r1 = tau - mlb * s * v_st2 - g2 * s_sw;
        let acc = [i11 * r0 + i12 * r1, i12 * r0 + i22 * r1];
        // r = [−τ, τ] + (τ-free part); ∂τ/∂q = −[kp1, kp2, kd1, kd2].
        // ∂M/∂θst = mlb s [[0, 1], [1, 0]] = −∂M/∂θsw.
        let (m_acc0, m_acc1) = (mlb * s * acc[1], mlb * s * acc[0]);
        let r_q = [
            [
                k[0] + (mlb * c * v_sw2 + g1 * c_st - m_acc0),
                k[1] + (-mlb * c * v_sw2 + m_acc0),
                k[2],
                k[3] + 2.0 * mlb * s * q[3],
            ],
            [
                -k[0] + (-mlb * c * v_st2 - m_acc1),
                -k[1] + (mlb * c * v_st2 - g2 * c_sw + m_acc1),
                -k[2] + -2.0 * mlb * s * q[2],
                -k[3],
            ],
        ];
        let acc_q = [
            std::array::from_fn(|j| i11 * r_q[0][j] + i12 * r_q[1][j]),
            std::array::from_fn(|j| i12 * r_q[0][j] + i22 * r_q[1][j]),
        ];
        AccelPartials {
            acc,
            acc_q,
            acc_tau: [i12 - i11, i22 - i12],
            tau_k: dev.map(|d| -d),
            tau,
            s_st,
            s_sw,
        }
    }

    /// Is the strike branch `2γ − θst − θsw` the active one of the witness
    /// (rather than the legs-passing branch `θsw − θst`)?
    #[inline]
    fn strike_branch<T: Real>(&self, q: &SVector<T, 4>) -> bool {
        2.0 * self.params.slope - q[0].re() - q[1].re() >= q[1].re() - q[0].re()
    }

    /// Gradient of the active branch of the witness (both are linear in the angles).
    #[inline]
    fn witness_gradient<T: Real>(&self, q: &SVector<T, 4>) -> SVector<T, 4> {
        let (one, zero) = (T::from(1.0), T::from(0.0));
        let sw = if self.strike_branch(q) { -one } else { one };
        Vector4::new(-one, sw, zero, zero)
    }

    /// Kinetic energy [J].
    pub fn kinetic_energy(&self, q: &State) -> f64 {
        let Params { m, mh, l, b, .. } = self.params;
        let a = self.params.a();
        0.5 * (mh * l * l + m * a * a) * q[2] * q[2]
            + 0.5 * m * (l * l * q[2] * q[2] + b * b * q[3] * q[3])
            - m * l * b * q[2] * q[3] * (q[1] - q[0]).cos()
    }

    /// Potential energy [J] with the stance toe at ramp position `p` [m].
    pub fn potential_energy(&self, q: &State, p: f64) -> f64 {
        let Params {
            m,
            mh,
            l,
            b,
            g,
            slope,
        } = self.params;
        let a = self.params.a();
        let y_toe = match &self.heights {
            // The stance toe stands at height h(p) normal to the ramp.
            Some(h) => -p * slope.sin() + h.height(p) * slope.cos(),
            None => -p * slope.sin(),
        };
        let y_hip = y_toe + l * q[0].cos();
        m * g * (y_toe + a * q[0].cos()) + mh * g * y_hip + m * g * (y_hip - b * q[1].cos())
    }

    /// Total mechanical energy [J].
    pub fn energy(&self, q: &State, p: f64) -> f64 {
        self.kinetic_energy(q) + self.potential_energy(q, p)
    }

    /// Angular momentum of the whole walker about a point `o` of the plane
    /// [kg·m²/s], with the stance toe at the origin.
    pub fn angular_momentum_about(&self, q: &State, o: [f64; 2]) -> f64 {
        self.point_masses(q)
            .iter()
            .map(|(mass, r, v)| mass * ((r[0] - o[0]) * v[1] - (r[1] - o[1]) * v[0]))
            .sum()
    }

    /// `(mass, position, velocity)` of the three point masses, stance toe at the origin.
    fn point_masses(&self, q: &State) -> [(f64, [f64; 2], [f64; 2]); 3] {
        let Params { m, mh, l, b, .. } = self.params;
        let a = self.params.a();
        let e = |th: f64| [th.sin(), th.cos()];
        let de = |th: f64, w: f64| [w * th.cos(), -w * th.sin()];
        let (est, esw) = (e(q[0]), e(q[1]));
        let (dst, dsw) = (de(q[0], q[2]), de(q[1], q[3]));
        let hip = [l * est[0], l * est[1]];
        let v_hip = [l * dst[0], l * dst[1]];
        [
            (m, [a * est[0], a * est[1]], [a * dst[0], a * dst[1]]),
            (mh, hip, v_hip),
            (
                m,
                [hip[0] - b * esw[0], hip[1] - b * esw[1]],
                [v_hip[0] - b * dsw[0], v_hip[1] - b * dsw[1]],
            ),
        ]
    }

    /// Position of the swing toe relative to the stance toe [m].
    pub fn swing_toe(&self, q: &State) -> [f64; 2] {
        let l = self.params.l;
        [l * (q[0].sin() - q[1].sin()), l * (q[0].cos() - q[1].cos())]
    }

    /// The state after an impulse `[px, py]` [N·s] on the hip (world frame,
    /// x forward, y up) with the stance toe held: `Δq̇ = M⁻¹ J_hipᵀ p`, and
    /// the hip's Jacobian only involves the stance angle.
    pub fn hip_impulse(&self, q: &State, impulse: [f64; 2]) -> State {
        let l = self.params.l;
        let r = Vector2::new(l * (q[0].cos() * impulse[0] - q[0].sin() * impulse[1]), 0.0);
        let dv = self.solve_mass(q, &r);
        Vector4::new(q[0], q[1], q[2] + dv[0], q[3] + dv[1])
    }

    /// Height of the hip above the ramp [m].
    pub fn hip_height(&self, q: &State) -> f64 {
        self.params.l * sin_cos_f64(q[0] - self.params.slope).1
    }

    /// Distance along the ramp between the toes when both are on it [m]:
    /// `2 l sin α`, `α = (θst − θsw)/2` the half inter-leg angle.
    /// On uneven ground: the offset `ds` along the ramp of the landing toe
    /// (module `ground`).
    pub fn step_length<T: Real>(&self, q_minus: &SVector<T, 4>) -> T {
        if self.heights.is_some() {
            return self.toe_offset(q_minus).0;
        }
        ((q_minus[0] - q_minus[1]) * 0.5).sin() * (2.0 * self.params.l)
    }
}

/// Leg mass, hip mass, leg length and hip → leg mass distance as model
/// scalars: the impact map is written once, generic over them, so that its
/// parameter derivatives come from dual numbers like its state derivatives.
#[derive(Clone, Copy)]
struct Phys<T> {
    m: T,
    mh: T,
    l: T,
    b: T,
}

/// `M⁻¹ r` for the swing mass matrix, in closed form.
#[inline]
fn solve_mass<T: Real>(p: &Phys<T>, q: &SVector<T, 4>, r: &Vector2<T>) -> Vector2<T> {
    let Phys { m, mh, l, b } = *p;
    let a = l - b;
    let c = (q[0] - q[1]).cos();
    let m11 = mh * l * l + m * (l * l + a * a);
    let m22 = m * b * b;
    let m12 = c * (-m * l * b);
    let det = m11 * m22 - m12 * m12;
    Vector2::new(
        (m22 * r[0] - m12 * r[1]) / det,
        (m11 * r[1] - m12 * r[0]) / det,
    )
}

/// Generalised impulse of a toe impulse `iota` directed along the leg
/// from the toe to the hip: `Jᵀ e ι = [l sin(θsw − θst) ι, 0]` for the
/// swing toe (the force passes through the hip, so only the stance
/// coordinate feels it).
#[inline]
fn toe_impulse<T: Real>(p: &Phys<T>, q: &SVector<T, 4>, iota: T) -> SVector<T, 4> {
    let r = Vector2::new((q[1] - q[0]).sin() * iota * p.l, T::from(0.0));
    let dv = solve_mass(p, q, &r);
    Vector4::new(q[0], q[1], q[2] + dv[0], q[3] + dv[1])
}

/// Plastic heel strike with the legs swapped: angular momentum of the
/// whole walker about the landing toe, and of the trailing leg about the
/// hip, are conserved (`Q⁺ v⁺ = Q⁻ v⁻`).
fn heel_strike<T: Real>(p: &Phys<T>, q: &SVector<T, 4>) -> SVector<T, 4> {
    let Phys { m, mh, l, b } = *p;
    let a = l - b;
    let (st, sw) = (q[0], q[1]);
    let e = |th: T| [th.sin(), th.cos()];
    let de = |th: T| [th.cos(), -th.sin()];
    let cross = |r: [T; 2], v: [T; 2]| r[0] * v[1] - r[1] * v[0];
    let sub = |p: [T; 2], r: [T; 2]| [p[0] - r[0], p[1] - r[1]];
    let (est, esw, dst, dsw) = (e(st), e(sw), de(st), de(sw));
    // Positions, stance toe at the origin; the landing toe is `land`.
    let hip = [est[0] * l, est[1] * l];
    let trail_mass = [est[0] * a, est[1] * a];
    let land_mass = [hip[0] - esw[0] * b, hip[1] - esw[1] * b];
    let land = [hip[0] - esw[0] * l, hip[1] - esw[1] * l];
    // Momenta before: rates (θ̇st, θ̇sw) of the stance toe-pinned chain.
    let before = |w_st: T, w_sw: T| {
        let v_hip = [dst[0] * w_st * l, dst[1] * w_st * l];
        let v_trail = [dst[0] * w_st * a, dst[1] * w_st * a];
        let v_land = [v_hip[0] - dsw[0] * w_sw * b, v_hip[1] - dsw[1] * w_sw * b];
        let about_toe = cross(sub(trail_mass, land), v_trail) * m
            + cross(sub(hip, land), v_hip) * mh
            + cross(sub(land_mass, land), v_land) * m;
        let trail_about_hip = cross(sub(trail_mass, hip), v_trail) * m;
        [about_toe, trail_about_hip]
    };
    // Momenta after: rates (ω_st of the landing leg about its toe, ω_sw of the trailing leg).
    let after = |w_st: T, w_sw: T| {
        let v_hip = [dsw[0] * w_st * l, dsw[1] * w_st * l];
        let v_land = [dsw[0] * w_st * a, dsw[1] * w_st * a];
        let v_trail = [v_hip[0] - dst[0] * w_sw * b, v_hip[1] - dst[1] * w_sw * b];
        let about_toe = cross(sub(trail_mass, land), v_trail) * m
            + cross(sub(hip, land), v_hip) * mh
            + cross(sub(land_mass, land), v_land) * m;
        let trail_about_hip = cross(sub(trail_mass, hip), v_trail) * m;
        [about_toe, trail_about_hip]
    };
    let (zero, one) = (T::from(0.0), T::from(1.0));
    let h_minus = before(q[2], q[3]);
    let (c0, c1) = (after(one, zero), after(zero, one));
    let det = c0[0] * c1[1] - c1[0] * c0[1];
    let w_st = (h_minus[0] * c1[1] - c1[0] * h_minus[1]) / det;
    let w_sw = (c0[0] * h_minus[1] - h_minus[0] * c0[1]) / det;
    Vector4::new(sw, st, w_st, w_sw)
}

impl HybridModel<4, 4, 6> for CompassGait {
    /// The toe impulses `ι1`, `ι2` act through the strike only.
    const RESET_CONTROLS: usize = 2;

    fn control_names(&self) -> [&'static str; 6] {
        CONTROL_NAMES
    }

    fn control_bounds(&self) -> (Controls, Controls) {
        self.bounds.vectors()
    }

    #[inline]
    fn flow<T: Real>(&self, t: T, q: &SVector<T, 4>, u: &SVector<T, 6>) -> SVector<T, 4> {
        let acc = self.accel(q, self.hip_torque(t, q, u));
        Vector4::new(q[2], q[3], acc[0], acc[1])
    }

    fn flow_jacobians(
        &self,
        t: f64,
        q: &State,
        u: &Controls,
    ) -> (State, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>) {
        let p = self.accel_partials(t, q, u);
        let mut f_q = SMatrix::<f64, 4, 4>::zeros();
        f_q[(0, 2)] = 1.0;
        f_q[(1, 3)] = 1.0;
        for j in 0..4 {
            f_q[(2, j)] = p.acc_q[0][j];
            f_q[(3, j)] = p.acc_q[1][j];
        }
        let mut f_u = SMatrix::<f64, 4, 6>::zeros();
        for j in 0..4 {
            f_u[(2, 2 + j)] = p.acc_tau[0] * p.tau_k[j];
            f_u[(3, 2 + j)] = p.acc_tau[1] * p.tau_k[j];
        }
        (Vector4::new(q[2], q[3], p.acc[0], p.acc[1]), f_q, f_u)
    }

    /// `F_q = [[0, I], [∂q̈/∂q]]`: the top rows of `F_q S` are the bottom rows
    /// of `S`, and `F_u` only has the gain block.
    #[inline(always)]
    fn flow_sensitivity<const NS: usize, const NV: usize>(
        &self,
        t: f64,
        q: &State,
        u: &Controls,
        s_x: &SMatrix<f64, 4, NS>,
        s_u: &SMatrix<f64, 4, NV>,
    ) -> (State, SMatrix<f64, 4, NS>, SMatrix<f64, 4, NV>) {
        let p = self.accel_partials(t, q, u);
        (
            Vector4::new(q[2], q[3], p.acc[0], p.acc[1]),
            propagate_sensitivity(&p, s_x, false),
            propagate_sensitivity(&p, s_u, true),
        )
    }

    /// The impulse columns `< zero` of `s_u` are skipped unread (zero in,
    /// zero out); the gain columns are never skipped.
    #[inline(always)]
    fn flow_sensitivity_skipping_into<const NS: usize, const NV: usize>(
        &self,
        _phase: usize,
        t: f64,
        u: &Controls,
        (q, s_x, s_u): (&State, &SMatrix<f64, 4, NS>, &SMatrix<f64, 4, NV>),
        zero: usize,
        (q_dot, ds_x, ds_u): (
            &mut State,
            &mut SMatrix<f64, 4, NS>,
            &mut SMatrix<f64, 4, NV>,
        ),
    ) {
        let p = self.accel_partials(t, q, u);
        *q_dot = Vector4::new(q[2], q[3], p.acc[0], p.acc[1]);
        propagate_sensitivity_into(&p, s_x, false, 0, ds_x);
        propagate_sensitivity_into(&p, s_u, true, zero.min(2), ds_u);
    }

    /// Drake's witness `max(2γ − θst − θsw, θsw − θst)`: the toe may pass
    /// below the ramp while the legs swing past each other (mid-stance scuff,
    /// ignored), and a touchdown behind the stance toe is never a strike.
    #[inline]
    fn guard<T: Real>(&self, q: &SVector<T, 4>) -> T {
        self.witness_gradient(q).dot(q)
            + if self.strike_branch(q) {
                2.0 * self.params.slope
            } else {
                0.0
            }
    }

    #[inline]
    fn guard_rate<T: Real>(&self, q: &SVector<T, 4>, q_dot: &SVector<T, 4>) -> T {
        self.witness_gradient(q).dot(q_dot)
    }

    fn guard_gradient(&self, q: &State) -> State {
        self.witness_gradient(q)
    }

    /// `p_st = p + ds(D⁻¹(x))`, the toe that lands at `x` and stands next.
    #[inline]
    fn stance_foothold<T: Real>(&self, x: &SVector<T, 4>) -> T {
        self.stance_foothold_lifted(x, &self.lift(x))
    }

    #[inline]
    fn stance_foothold_lifted<T: Real>(&self, x: &SVector<T, 4>, q_minus: &SVector<T, 4>) -> T {
        x[3] + self.step_length(q_minus)
    }

    fn stance_foothold_gradient(&self, x: &Section) -> Section {
        match &self.heights {
            Some(h) => self.stance_gradient_on(h, x),
            None => Vector4::new(
                2.0 * self.params.l * (x[0] - self.params.slope).cos(),
                0.0,
                0.0,
                1.0,
            ),
        }
    }

    #[inline]
    fn guard_on<T: Real>(&self, q: &SVector<T, 4>, stance: T) -> T {
        match &self.heights {
            Some(h) => self.guard_on_heights(h, q, stance),
            None => self.guard(q),
        }
    }

    #[inline]
    fn guard_rate_on<T: Real>(&self, q: &SVector<T, 4>, q_dot: &SVector<T, 4>, stance: T) -> T {
        match &self.heights {
            Some(h) => self.guard_rate_on_heights(h, q, q_dot, stance),
            None => self.guard_rate(q, q_dot),
        }
    }

    fn guard_gradient_on(&self, q: &State, stance: f64) -> (State, f64) {
        match &self.heights {
            Some(h) => self.guard_gradient_on_heights(h, q, stance),
            None => (self.guard_gradient(q), 0.0),
        }
    }

    fn check_touchdown_on(&self, q_minus: &State, stance: f64) -> Option<FallReason> {
        match &self.heights {
            Some(h) => self.check_touchdown_on_heights(h, q_minus, stance),
            None => self.check_touchdown(q_minus),
        }
    }

    fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    /// A fall is declared when the hip goes below the ramp, or when the
    /// stance leg is behind the vertical and rotating backwards (gravity then
    /// only pulls it further back).
    fn check_swing(&self, q: &State) -> Option<FallReason> {
        if self.hip_height(q) <= 0.0 {
            Some(FallReason::HipBelowGround)
        } else if q[0] < 0.0 && q[2] < 0.0 {
            Some(FallReason::FellBackward)
        } else {
            None
        }
    }

    fn check_touchdown(&self, q_minus: &State) -> Option<FallReason> {
        let legs_together = q_minus[0] - q_minus[1] < Self::MIN_STRIKE_HIP_ANGLE;
        (!self.strike_branch(q_minus) || legs_together).then_some(FallReason::StrikeAtMidStance)
    }

    fn reset<T: Real>(&self, q_minus: &SVector<T, 4>, u: &SVector<T, 6>) -> SVector<T, 4> {
        let p = self.phys();
        let q = toe_impulse(&p, q_minus, u[0]);
        let q = heel_strike(&p, &q);
        toe_impulse(&p, &q, u[1])
    }

    fn reset_jacobians(
        &self,
        q_minus: &State,
        u: &Controls,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>) {
        // The reset is closed-form algebra; forward-mode AD of it is exact
        // (to round-off) and cheaper to keep right than a hand expansion of
        // the nested 2×2 solves.
        type D6 = DualSVec64<6>;
        let q: SVector<D6, 4> = SVector::from_fn(|i, _| D6::from_re(q_minus[i]).derivative(i));
        let uu: SVector<D6, 6> = SVector::from_fn(|i, _| match i {
            0 | 1 => D6::from_re(u[i]).derivative(4 + i),
            _ => D6::from_re(u[i]),
        });
        let q_plus = self.reset(&q, &uu);
        let mut m_q = SMatrix::<f64, 4, 4>::zeros();
        let mut m_u = SMatrix::<f64, 4, 6>::zeros();
        for i in 0..4 {
            let d = q_plus[i]
                .eps
                .unwrap_generic(nalgebra::Const::<6>, nalgebra::U1);
            for j in 0..4 {
                m_q[(i, j)] = d[j];
            }
            m_u[(i, 0)] = d[4];
            m_u[(i, 1)] = d[5];
        }
        (m_q, m_u)
    }

    #[inline]
    fn lift<T: Real>(&self, x: &SVector<T, 4>) -> SVector<T, 4> {
        if let Some(h) = &self.heights {
            return self.lift_on(h, x);
        }
        Vector4::new(x[0], -x[0] + 2.0 * self.params.slope, x[1], x[2])
    }

    fn lift_jacobian(&self, x: &Section) -> SMatrix<f64, 4, 4> {
        if let Some(h) = &self.heights {
            return self.lift_jacobian_on(h, x);
        }
        SMatrix::<f64, 4, 4>::from_row_slice(&[
            1.0, 0.0, 0.0, 0.0, //
            -1.0, 0.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, 0.0,
        ])
    }

    #[inline]
    fn project<T: Real>(&self, q_next: &SVector<T, 4>, x: &SVector<T, 4>) -> SVector<T, 4> {
        self.project_lifted(q_next, x, &self.lift(x))
    }

    fn project_lifted<T: Real>(
        &self,
        q_next: &SVector<T, 4>,
        x: &SVector<T, 4>,
        q_minus: &SVector<T, 4>,
    ) -> SVector<T, 4> {
        Vector4::new(
            q_next[0],
            q_next[2],
            q_next[3],
            self.stance_foothold_lifted(x, q_minus),
        )
    }

    fn project_jacobians(
        &self,
        _q_next: &State,
        x: &Section,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 4>) {
        let d_q = SMatrix::<f64, 4, 4>::from_row_slice(&[
            1.0, 0.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            0.0, 0.0, 0.0, 0.0,
        ]);
        // p' = p + 2 l sin(θst − γ) since α = (θst − θsw)/2 = θst − γ on the section.
        let mut d_x = SMatrix::<f64, 4, 4>::zeros();
        if let Some(h) = &self.heights {
            d_x.set_row(3, &self.stance_gradient_on(h, x).transpose());
            return (d_q, d_x);
        }
        d_x[(3, 0)] = 2.0 * self.params.l * (x[0] - self.params.slope).cos();
        d_x[(3, 3)] = 1.0;
        (d_q, d_x)
    }
}

mod ground;
mod params;
pub use params::PARAM_NAMES;

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0; // ±0 included
        }
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// The polynomial `sin_cos` is within one ulp of the C library's on
    /// `|x| < π/4` (two million points, both signs, tiny arguments
    /// included) and is the C library's from π/4 on.
    #[test]
    fn polynomial_sin_cos_is_within_an_ulp_of_the_c_library() {
        let quarter = std::f64::consts::FRAC_PI_4;
        let n = 1_000_000;
        let mut worst = (0, 0);
        let mut differ = 0;
        let xs = (0..=n).map(|i| quarter * i as f64 / n as f64).chain([
            1e-300,
            1e-20,
            1e-9,
            1e-5,
            quarter,
            f64::MIN_POSITIVE,
        ]);
        for x in xs {
            for x in [x, -x] {
                let (s, c) = sin_cos_f64(x);
                let (s_ref, c_ref) = x.sin_cos();
                let (ds, dc) = (ulps(s, s_ref), ulps(c, c_ref));
                worst = (worst.0.max(ds), worst.1.max(dc));
                differ += usize::from(ds + dc > 0);
            }
        }
        println!(
            "worst ulps (sin, cos): {worst:?}; {differ} of {} points differ",
            2 * (n + 7)
        );
        assert!(worst.0 <= 1 && worst.1 <= 1, "{worst:?}");
        for x in [0.8, -1.3, 3.0, 1e6, f64::NAN, f64::INFINITY] {
            let (s, c) = sin_cos_f64(x);
            let (s_ref, c_ref) = x.sin_cos();
            assert!(s.to_bits() == s_ref.to_bits() && c.to_bits() == c_ref.to_bits());
        }
    }
}
