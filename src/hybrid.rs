//! The hybrid-model abstraction: everything the integrator, the return map
//! and the linearisers need from a walking model, and nothing more.
//!
//! A model has a full state `q` (dimension `NQ`), a section state `x`
//! (dimension `NX`, the Poincaré section just before touchdown, possibly
//! augmented with discrete states such as the foothold) and once-per-step
//! controls `u` (dimension `NU`). One step of the return map is
//!
//! ```text
//! q⁻ = D⁻¹(x)  →  q⁺ = M(q⁻, u)  →  q̇ = f(t, q, u) until the guard fires at t_c  →  x' = D(q(t_c), x)
//! ```
//!
//! Symbols: `f` flow, `φ` guard (positive during the swing, its downward zero
//! crossing is the touchdown), `M` reset (impact map with impulses), `D`
//! projection onto the section, `D⁻¹` lift. `t` is the time since the step's
//! impact [s]. Every map comes in a scalar-generic form (so that forward-mode
//! dual numbers can run through it) and with its exact Jacobians, following
//! the `calc`/`calcDiff` contract of Crocoddyl.

use nalgebra::{SMatrix, SVector};
use num_dual::DualNum;

/// A scalar the models and the integrator can compute with: `f64`, or a
/// forward-mode dual number over `f64` (num-dual).
pub trait Real: DualNum<Primitive = f64> + Copy + Send + Sync + 'static {}
impl<T: DualNum<Primitive = f64> + Copy + Send + Sync + 'static> Real for T {}

/// Why a swing phase ended in a fall instead of a regular touchdown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FallReason {
    /// The hip went below the ramp (stance leg past parallel to the ramp).
    HipBelowGround,
    /// The stance leg rotated backwards behind the vertical: gravity pulls it
    /// further back and the walker cannot vault over its stance toe.
    FellBackward,
    /// The swing toe struck the ground just as the legs passed each other
    /// (a zero-length step), which no gait survives.
    StrikeAtMidStance,
    /// On uneven ground: the swing toe met the ground from the side — still
    /// rising, or on a face steeper than 45° (a bump's flank, a riser) —
    /// instead of coming down onto it.
    ToeScuffed,
}

impl FallReason {
    /// A short human-readable description.
    pub fn describe(self) -> &'static str {
        match self {
            FallReason::HipBelowGround => "hip below the ground",
            FallReason::FellBackward => "stance leg fell backwards past the vertical",
            FallReason::StrikeAtMidStance => "swing toe struck the ground at mid-stance",
            FallReason::ToeScuffed => "swing toe scuffed the ground (a bump or a riser)",
        }
    }
}

/// A hybrid walking model with one continuous phase per step.
///
/// Adding a walker means implementing this trait; the integrator, the return
/// map and the linearisers are generic over it.
pub trait HybridModel<const NQ: usize, const NX: usize, const NU: usize>: Sync {
    /// Names of the controls, in order (used in errors and outputs).
    fn control_names(&self) -> [&'static str; NU];

    /// Lower and upper bounds of the controls.
    fn control_bounds(&self) -> (SVector<f64, NU>, SVector<f64, NU>);

    /// The flow `q̇ = f(t, q, u)`.
    fn flow<T: Real>(&self, t: T, q: &SVector<T, NQ>, u: &SVector<T, NU>) -> SVector<T, NQ>;

    /// `(f, ∂f/∂q, ∂f/∂u)` at `(t, q, u)`.
    #[allow(clippy::type_complexity)]
    fn flow_jacobians(
        &self,
        t: f64,
        q: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NQ>, SMatrix<f64, NQ, NQ>, SMatrix<f64, NQ, NU>);

    /// How many leading controls act only through the reset `M`: their
    /// columns of `∂f/∂u` vanish, so the analytic lineariser integrates no
    /// forced sensitivity for them (the compass gait's toe impulses: 2).
    /// Default 0, always correct.
    const RESET_CONTROLS: usize = 0;

    /// The variational right-hand side `(f, F_q S_x, F_q S_u + F_u)`.
    /// Override to exploit the structure of `F_q` (it is on the hot path of
    /// the analytic lineariser).
    #[allow(clippy::type_complexity)]
    fn flow_sensitivity<const NS: usize, const NV: usize>(
        &self,
        t: f64,
        q: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
        s_x: &SMatrix<f64, NQ, NS>,
        s_u: &SMatrix<f64, NQ, NV>,
    ) -> (SVector<f64, NQ>, SMatrix<f64, NQ, NS>, SMatrix<f64, NQ, NV>) {
        let (f, f_q, f_u) = self.flow_jacobians(t, q, u);
        let mut ds_u = f_q * s_u;
        for j in 0..NV.min(NU) {
            ds_u.set_column(j, &(ds_u.column(j) + f_u.column(j)));
        }
        (f, f_q * s_x, ds_u)
    }

    /// Touchdown witness: positive during the swing; the step ends at its
    /// first downward zero crossing.
    fn guard<T: Real>(&self, q: &SVector<T, NQ>) -> T;

    /// Time derivative of the guard, `∇φ(q)·q̇`, along `q_dot`.
    fn guard_rate<T: Real>(&self, q: &SVector<T, NQ>, q_dot: &SVector<T, NQ>) -> T;

    /// Gradient of the active branch of the guard at `q`.
    fn guard_gradient(&self, q: &SVector<f64, NQ>) -> SVector<f64, NQ>;

    /// Where the stance foot stands during the swing that follows the
    /// touchdown `x` (a position along the ground, for a model whose guard
    /// depends on the ground under it). Default 0 (a guard that does not).
    fn stance_foothold<T: Real>(&self, _x: &SVector<T, NX>) -> T {
        T::from(0.0)
    }

    /// `∂stance_foothold/∂x`. Default zero.
    fn stance_foothold_gradient(&self, _x: &SVector<f64, NX>) -> SVector<f64, NX> {
        SVector::zeros()
    }

    /// The guard with the stance foot at `stance` (on uneven ground the
    /// touchdown depends on the heights under both feet). Default
    /// [`HybridModel::guard`].
    fn guard_on<T: Real>(&self, q: &SVector<T, NQ>, _stance: T) -> T {
        self.guard(q)
    }

    /// [`HybridModel::guard_rate`] with the stance foot at `stance`.
    fn guard_rate_on<T: Real>(&self, q: &SVector<T, NQ>, q_dot: &SVector<T, NQ>, _stance: T) -> T {
        self.guard_rate(q, q_dot)
    }

    /// `(∂φ/∂q, ∂φ/∂stance)` of the active branch with the stance foot at
    /// `stance`. Default `(guard_gradient(q), 0)`.
    fn guard_gradient_on(&self, q: &SVector<f64, NQ>, _stance: f64) -> (SVector<f64, NQ>, f64) {
        (self.guard_gradient(q), 0.0)
    }

    /// [`HybridModel::check_touchdown`] with the stance foot at `stance`.
    fn check_touchdown_on(&self, q_minus: &SVector<f64, NQ>, _stance: f64) -> Option<FallReason> {
        self.check_touchdown(q_minus)
    }

    /// Times (since the impact) where `f` is not smooth in `t`; the integrator
    /// stops exactly there rather than stepping across.
    fn breakpoints(&self) -> &[f64];

    /// Checked after every accepted integration step: has the walker fallen?
    fn check_swing(&self, q: &SVector<f64, NQ>) -> Option<FallReason>;

    /// Checked at touchdown: is this a regular heel strike?
    fn check_touchdown(&self, q_minus: &SVector<f64, NQ>) -> Option<FallReason>;

    /// The impact map with impulses, `q⁺ = M(q⁻, u)`.
    fn reset<T: Real>(&self, q_minus: &SVector<T, NQ>, u: &SVector<T, NU>) -> SVector<T, NQ>;

    /// `(∂M/∂q⁻, ∂M/∂u)`.
    fn reset_jacobians(
        &self,
        q_minus: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
    ) -> (SMatrix<f64, NQ, NQ>, SMatrix<f64, NQ, NU>);

    /// The lift `q⁻ = D⁻¹(x)`.
    fn lift<T: Real>(&self, x: &SVector<T, NX>) -> SVector<T, NQ>;

    /// `∂D⁻¹/∂x`.
    fn lift_jacobian(&self, x: &SVector<f64, NX>) -> SMatrix<f64, NQ, NX>;

    /// The projection `x' = D(q⁻', x)`: the next section state from the
    /// state at the next touchdown and the current section state (which
    /// carries the discrete states, e.g. the foothold).
    fn project<T: Real>(&self, q_next: &SVector<T, NQ>, x: &SVector<T, NX>) -> SVector<T, NX>;

    /// `(∂D/∂q⁻', ∂D/∂x)`.
    fn project_jacobians(
        &self,
        q_next: &SVector<f64, NQ>,
        x: &SVector<f64, NX>,
    ) -> (SMatrix<f64, NX, NQ>, SMatrix<f64, NX, NX>);
}

/// Is `T` the plain `f64` (no derivative part to carry)? Decided at compile
/// time (the type ids are constants).
#[inline(always)]
pub(crate) fn is_plain_f64<T: Real>() -> bool {
    std::any::TypeId::of::<T>() == std::any::TypeId::of::<f64>()
}
