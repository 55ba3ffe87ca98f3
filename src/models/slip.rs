//! The spring-loaded inverted pendulum (SLIP) runner: a point mass on a
//! massless spring leg, four phases per step, the section at the apex
//! (Geyer, Seyfarth & Blickhan 2005; the SLIP of Underactuated Robotics).
//!
//! Symbols and units:
//! - `m` body mass [kg], `r0` leg rest length [m], `g` [m/s²],
//!   `k_dimensionless = k·r0/(m·g)` the leg stiffness relative to the body
//!   weight, so `k` [N/m] (default 10.7: `k` = 8.40 kN/m);
//! - full state `q = [x, z, ẋ, ż, x_f, z_f]`: body position [m] (`x`
//!   forward, `z` up, ground at `z = 0`), velocity [m/s], and the foot
//!   position [m] — carried by the body at the touchdown angle in flight,
//!   fixed on the ground in stance, so that the touchdown guard is the foot
//!   height and the foothold is a state;
//! - section state `x = [z, ẋ, s, p]` at the apex (`ż = 0`): height [m],
//!   forward speed [m/s], the body's horizontal position `s` [m], and `p`
//!   the foothold [m] (the touchdown point of the step ending at this apex);
//! - controls `u = [theta, e]`: the touchdown angle `θ` [rad] of the leg
//!   from the vertical, foot ahead of the body, set at the apex and held in
//!   flight; `e` [1] the relative change of the stiffness at maximum
//!   compression (`k → k·(1 + e)` for the extension), which adds
//!   `½·k·e·δ²` [J] of energy, `δ = r0 − r` the compression at that instant;
//!   `e = 0` conserves energy.
//!
//! The phases of one step (`t` since the apex, runs on across them):
//!
//! | `i` | phase | flow | guard `φ_i` (ends at its downward zero) |
//! |---|---|---|---|
//! | 0 | descending flight | ballistic, the foot moves with the body | `z_f`: the foot reaches the ground |
//! | 1 | compression | spring about the fixed foot | `−d·v`: maximum compression (`ṙ = 0`) |
//! | 2 | extension | spring with `k·(1 + e)` | `r0 − r`: lift-off at rest length |
//! | 3 | ascending flight | ballistic, the foot stays at the foothold | `ż`: the next apex |
//!
//! `d = (x − x_f, z − z_f)` is the leg vector, `r = |d|`, `v = (ẋ, ż)`.
//! Every transition is the identity on `q` (only the flow changes); the
//! reset at the apex places the foot, `x_f = x + r0·sin θ`,
//! `z_f = z − r0·cos θ`. Falls: the apex too low to place the leg
//! (`FootBelowGround`), the body at the foot's height in stance
//! (`BodyHitGround`), the leg at rest length with the body descending
//! (`NoLiftOff`), the body moving backwards at lift-off or at the apex
//! (`RanBackward`). The model has no friction cone (a point foot that does
//! not slip).

pub mod fixed_point;
pub mod scenario;

use crate::error::Error;
use crate::hybrid::{FallReason, HybridModel, Real};
use nalgebra::{SMatrix, SVector, Vector2, Vector4};
use serde::{Deserialize, Serialize};

/// Full state `[x, z, ẋ, ż, x_f, z_f]`.
pub type State = SVector<f64, 6>;
/// Section state `[z, ẋ, s, p]` at the apex.
pub type Section = SVector<f64, 4>;
/// Controls `[theta, e]`.
pub type Controls = SVector<f64, 2>;

/// Names of the controls, in order.
pub const CONTROL_NAMES: [&str; 2] = ["theta", "e"];
/// Names of the phases, in order.
pub const PHASE_NAMES: [&str; 4] = ["flight_down", "compression", "extension", "flight_up"];

const FLIGHT_DOWN: usize = 0;
const COMPRESSION: usize = 1;
const EXTENSION: usize = 2;
const FLIGHT_UP: usize = 3;

/// Physical parameters. Defaults: the SLIP of Geyer et al. (2005).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Body mass [kg]. Default 80.
    pub m: f64,
    /// Leg rest length [m]. Default 1.
    pub r0: f64,
    /// Gravity [m/s²]. Default 9.81.
    pub g: f64,
    /// Leg stiffness relative to the body weight, `k·r0/(m·g)` [1].
    /// Default 10.7.
    pub k_dimensionless: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            m: 80.0,
            r0: 1.0,
            g: 9.81,
            k_dimensionless: 10.7,
        }
    }
}

impl Params {
    /// Every parameter must be a finite number > 0.
    pub fn validate(&self) -> Result<(), Error> {
        for (field, value) in [
            ("m", self.m),
            ("r0", self.r0),
            ("g", self.g),
            ("k_dimensionless", self.k_dimensionless),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be a finite number > 0",
                });
            }
        }
        Ok(())
    }

    /// The leg stiffness `k` [N/m].
    pub fn k(&self) -> f64 {
        self.k_dimensionless * self.m * self.g / self.r0
    }
}

/// The SLIP runner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slip {
    pub params: Params,
    /// `k/m` [1/s²].
    omega2: f64,
}

impl Slip {
    /// A runner with validated parameters.
    pub fn new(params: Params) -> Result<Self, Error> {
        params.validate()?;
        Ok(Slip {
            params,
            omega2: params.k() / params.m,
        })
    }

    /// Total mechanical energy [J] of the state `q` in `phase` (the spring
    /// term only in stance, with the extension's stiffness `k·(1 + e)`).
    pub fn energy(&self, phase: usize, q: &State, e: f64) -> f64 {
        let p = &self.params;
        let kinetic = 0.5 * p.m * (q[2] * q[2] + q[3] * q[3]);
        let spring = match phase {
            COMPRESSION | EXTENSION => {
                let k = p.k() * if phase == EXTENSION { 1.0 + e } else { 1.0 };
                let r = (q[0] - q[4]).hypot(q[1] - q[5]);
                0.5 * k * (p.r0 - r).powi(2)
            }
            _ => 0.0,
        };
        kinetic + p.m * p.g * q[1] + spring
    }

    /// The dimensionless energy `E/(m·g·r0)` of an apex `[z, ẋ]`.
    pub fn apex_energy(&self, z: f64, x_dot: f64) -> f64 {
        let p = &self.params;
        (0.5 * x_dot * x_dot + p.g * z) / (p.g * p.r0)
    }

    /// The apex speed `ẋ ≥ 0` with dimensionless energy `energy` at height
    /// `z`, `None` when `z` is above the energy's reach.
    pub fn apex_speed(&self, z: f64, energy: f64) -> Option<f64> {
        let p = &self.params;
        let v2 = 2.0 * p.g * (energy * p.r0 - z);
        (v2 >= 0.0).then(|| v2.sqrt())
    }

    /// The section state of an apex `[z, ẋ]` with the body at `s = 0` and
    /// the foothold `p = 0`.
    pub fn apex(z: f64, x_dot: f64) -> Section {
        Vector4::new(z, x_dot, 0.0, 0.0)
    }

    /// Acceleration of the body in stance with stiffness ratio `k/m = w2`.
    #[inline]
    fn stance_accel<T: Real>(&self, q: &SVector<T, 6>, w2: T) -> Vector2<T> {
        let (dx, dz) = (q[0] - q[4], q[1] - q[5]);
        let r = (dx * dx + dz * dz).sqrt();
        let s = w2 * (T::from(self.params.r0) / r - T::from(1.0));
        Vector2::new(s * dx, s * dz - T::from(self.params.g))
    }

    /// `k/m` of `phase` (the extension's changed by `e`).
    #[inline]
    fn w2<T: Real>(&self, phase: usize, u: &SVector<T, 2>) -> T {
        if phase == EXTENSION {
            (u[1] + T::from(1.0)) * T::from(self.omega2)
        } else {
            T::from(self.omega2)
        }
    }

    /// `(f, ∂f/∂q, ∂f/∂u)` of `phase`.
    #[allow(clippy::type_complexity)]
    pub fn flow_jacobians_in(
        &self,
        phase: usize,
        q: &State,
        u: &Controls,
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>) {
        let f = self.flow_in(phase, 0.0, q, u);
        let mut f_q = SMatrix::<f64, 6, 6>::zeros();
        let mut f_u = SMatrix::<f64, 6, 2>::zeros();
        f_q[(0, 2)] = 1.0;
        f_q[(1, 3)] = 1.0;
        match phase {
            FLIGHT_DOWN => {
                f_q[(4, 2)] = 1.0;
                f_q[(5, 3)] = 1.0;
            }
            COMPRESSION | EXTENSION => {
                let w2 = self.w2(phase, u);
                let d = Vector2::new(q[0] - q[4], q[1] - q[5]);
                let r = d.norm();
                let r0 = self.params.r0;
                // ∂a/∂d = w2·[(r0/r − 1)·I − r0·d·dᵀ/r³]
                let j = (SMatrix::<f64, 2, 2>::identity() * (r0 / r - 1.0)
                    - d * d.transpose() * (r0 / (r * r * r)))
                    * w2;
                for a in 0..2 {
                    for b in 0..2 {
                        f_q[(2 + a, b)] = j[(a, b)];
                        f_q[(2 + a, 4 + b)] = -j[(a, b)];
                    }
                }
                if phase == EXTENSION {
                    let s = self.omega2 * (r0 / r - 1.0);
                    f_u[(2, 1)] = s * d[0];
                    f_u[(3, 1)] = s * d[1];
                }
            }
            _ => {}
        }
        (f, f_q, f_u)
    }
}

impl HybridModel<6, 4, 2> for Slip {
    fn control_names(&self) -> [&'static str; 2] {
        CONTROL_NAMES
    }

    /// `θ ∈ [0, 1.2]` rad (vertical to 69°), `e ∈ [−0.5, 1]`.
    fn control_bounds(&self) -> (Controls, Controls) {
        (Vector2::new(0.0, -0.5), Vector2::new(1.2, 1.0))
    }

    fn phase_count(&self) -> usize {
        4
    }

    #[inline]
    fn flow_in<T: Real>(
        &self,
        phase: usize,
        _t: T,
        q: &SVector<T, 6>,
        u: &SVector<T, 2>,
    ) -> SVector<T, 6> {
        let zero = T::from(0.0);
        match phase {
            FLIGHT_DOWN => SVector::from([q[2], q[3], zero, -T::from(self.params.g), q[2], q[3]]),
            COMPRESSION | EXTENSION => {
                let a = self.stance_accel(q, self.w2(phase, u));
                SVector::from([q[2], q[3], a[0], a[1], zero, zero])
            }
            _ => SVector::from([q[2], q[3], zero, -T::from(self.params.g), zero, zero]),
        }
    }

    fn flow_sensitivity_in<const NS: usize, const NV: usize>(
        &self,
        phase: usize,
        _t: f64,
        q: &State,
        u: &Controls,
        s_x: &SMatrix<f64, 6, NS>,
        s_u: &SMatrix<f64, 6, NV>,
    ) -> (State, SMatrix<f64, 6, NS>, SMatrix<f64, 6, NV>) {
        let (f, f_q, f_u) = self.flow_jacobians_in(phase, q, u);
        let mut ds_u = f_q * s_u;
        for j in 0..NV.min(2) {
            ds_u.set_column(j, &(ds_u.column(j) + f_u.column(j)));
        }
        (f, f_q * s_x, ds_u)
    }

    #[inline]
    fn guard_in<T: Real>(&self, phase: usize, q: &SVector<T, 6>, _stance: T) -> T {
        let (dx, dz) = (q[0] - q[4], q[1] - q[5]);
        match phase {
            FLIGHT_DOWN => q[5],
            COMPRESSION => -(dx * q[2] + dz * q[3]),
            EXTENSION => T::from(self.params.r0) - (dx * dx + dz * dz).sqrt(),
            _ => q[3],
        }
    }

    #[inline]
    fn guard_rate_in<T: Real>(
        &self,
        phase: usize,
        q: &SVector<T, 6>,
        q_dot: &SVector<T, 6>,
        _stance: T,
    ) -> T {
        let (dx, dz) = (q[0] - q[4], q[1] - q[5]);
        let (ddx, ddz) = (q_dot[0] - q_dot[4], q_dot[1] - q_dot[5]);
        match phase {
            FLIGHT_DOWN => q_dot[5],
            COMPRESSION => -(ddx * q[2] + ddz * q[3] + dx * q_dot[2] + dz * q_dot[3]),
            EXTENSION => -(dx * ddx + dz * ddz) / (dx * dx + dz * dz).sqrt(),
            _ => q_dot[3],
        }
    }

    fn guard_gradient_in(&self, phase: usize, q: &State, _stance: f64) -> (State, f64) {
        let (dx, dz) = (q[0] - q[4], q[1] - q[5]);
        let grad = match phase {
            FLIGHT_DOWN => SVector::from([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
            COMPRESSION => SVector::from([-q[2], -q[3], -dx, -dz, q[2], q[3]]),
            EXTENSION => {
                let r = dx.hypot(dz);
                SVector::from([-dx / r, -dz / r, 0.0, 0.0, dx / r, dz / r])
            }
            _ => SVector::from([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        };
        (grad, 0.0)
    }

    fn check_in(&self, phase: usize, q: &State) -> Option<FallReason> {
        match phase {
            // The guard fires at the first downward crossing of the foot
            // height; a foot below the ground after a step that is not
            // that crossing was below it at the apex.
            FLIGHT_DOWN if q[5] < 0.0 => Some(FallReason::FootBelowGround),
            COMPRESSION | EXTENSION if q[1] - q[5] <= 0.0 => Some(FallReason::BodyHitGround),
            _ => None,
        }
    }

    fn check_end_of(&self, phase: usize, q: &State, _stance: f64) -> Option<FallReason> {
        match phase {
            EXTENSION if q[2] <= 0.0 => Some(FallReason::RanBackward),
            EXTENSION if q[3] <= 0.0 => Some(FallReason::NoLiftOff),
            FLIGHT_UP if q[2] <= 0.0 => Some(FallReason::RanBackward),
            _ => None,
        }
    }

    fn flow<T: Real>(&self, t: T, q: &SVector<T, 6>, u: &SVector<T, 2>) -> SVector<T, 6> {
        self.flow_in(FLIGHT_DOWN, t, q, u)
    }

    fn flow_jacobians(
        &self,
        _t: f64,
        q: &State,
        u: &Controls,
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>) {
        self.flow_jacobians_in(FLIGHT_DOWN, q, u)
    }

    fn guard<T: Real>(&self, q: &SVector<T, 6>) -> T {
        self.guard_in(FLIGHT_UP, q, T::from(0.0))
    }

    fn guard_rate<T: Real>(&self, q: &SVector<T, 6>, q_dot: &SVector<T, 6>) -> T {
        self.guard_rate_in(FLIGHT_UP, q, q_dot, T::from(0.0))
    }

    fn guard_gradient(&self, q: &State) -> State {
        self.guard_gradient_in(FLIGHT_UP, q, 0.0).0
    }

    fn breakpoints(&self) -> &[f64] {
        &[]
    }

    fn check_swing(&self, q: &State) -> Option<FallReason> {
        self.check_in(FLIGHT_DOWN, q)
    }

    fn check_touchdown(&self, q_minus: &State) -> Option<FallReason> {
        self.check_end_of(FLIGHT_UP, q_minus, 0.0)
    }

    /// At the apex the leg swings to `θ`: the foot is placed at
    /// `(x + r0·sin θ, z − r0·cos θ)`; the body is unchanged.
    fn reset<T: Real>(&self, q_minus: &SVector<T, 6>, u: &SVector<T, 2>) -> SVector<T, 6> {
        let r0 = T::from(self.params.r0);
        let mut q = *q_minus;
        q[4] = q_minus[0] + r0 * u[0].sin();
        q[5] = q_minus[1] - r0 * u[0].cos();
        q
    }

    fn reset_jacobians(
        &self,
        _q_minus: &State,
        u: &Controls,
    ) -> (SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>) {
        let r0 = self.params.r0;
        let mut m_q = SMatrix::<f64, 6, 6>::identity();
        m_q[(4, 4)] = 0.0;
        m_q[(5, 5)] = 0.0;
        m_q[(4, 0)] = 1.0;
        m_q[(5, 1)] = 1.0;
        let mut m_u = SMatrix::<f64, 6, 2>::zeros();
        m_u[(4, 0)] = r0 * u[0].cos();
        m_u[(5, 0)] = r0 * u[0].sin();
        (m_q, m_u)
    }

    /// The apex `[z, ẋ, s, p]` as the full state `[s, z, ẋ, 0, p, 0]`.
    fn lift<T: Real>(&self, x: &SVector<T, 4>) -> SVector<T, 6> {
        let zero = T::from(0.0);
        SVector::from([x[2], x[0], x[1], zero, x[3], zero])
    }

    fn lift_jacobian(&self, _x: &Section) -> SMatrix<f64, 6, 4> {
        let mut j = SMatrix::<f64, 6, 4>::zeros();
        j[(0, 2)] = 1.0;
        j[(1, 0)] = 1.0;
        j[(2, 1)] = 1.0;
        j[(4, 3)] = 1.0;
        j
    }

    /// The next apex `[z, ẋ, x, x_f]`: the foot still marks the touchdown.
    fn project<T: Real>(&self, q_next: &SVector<T, 6>, _x: &SVector<T, 4>) -> SVector<T, 4> {
        Vector4::new(q_next[1], q_next[2], q_next[0], q_next[4])
    }

    fn project_jacobians(
        &self,
        _q_next: &State,
        _x: &Section,
    ) -> (SMatrix<f64, 4, 6>, SMatrix<f64, 4, 4>) {
        let mut d_q = SMatrix::<f64, 4, 6>::zeros();
        d_q[(0, 1)] = 1.0;
        d_q[(1, 2)] = 1.0;
        d_q[(2, 0)] = 1.0;
        d_q[(3, 4)] = 1.0;
        (d_q, SMatrix::zeros())
    }
}
