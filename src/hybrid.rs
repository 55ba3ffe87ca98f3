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
//! A model may have several continuous phases per step (a runner's flight
//! and stance): a cyclic sequence of `phase_count()` phases `i = 0, 1, …`,
//! each with its own flow `f_i`, guard `φ_i` and checks, joined by the
//! transitions `R_i` (`q ← R_i(q, u)` when `φ_i` fires, `i` not the last);
//! the section follows the last phase's guard. The `*_in` methods take the
//! phase and default to the one-phase methods, so the compass gait (one
//! phase) implements only those and runs exactly the one-phase code.
//! Time runs on across the phases (`t` since the step's start).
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
    /// SLIP: the body came down to the ground (the leg folded past
    /// horizontal) before the leg lifted off.
    BodyHitGround,
    /// SLIP: the leg could not push the body up: it reached its rest length
    /// with the body still descending, so no apex follows.
    NoLiftOff,
    /// SLIP: the body moved backwards (forward speed ≤ 0 at lift-off or at
    /// the apex).
    RanBackward,
    /// SLIP: at the apex the body is too low to swing the leg to its
    /// touchdown angle (the foot would be below the ground).
    FootBelowGround,
}

impl FallReason {
    /// A short human-readable description.
    pub fn describe(self) -> &'static str {
        match self {
            FallReason::HipBelowGround => "hip below the ground",
            FallReason::FellBackward => "stance leg fell backwards past the vertical",
            FallReason::StrikeAtMidStance => "swing toe struck the ground at mid-stance",
            FallReason::ToeScuffed => "swing toe scuffed the ground (a bump or a riser)",
            FallReason::BodyHitGround => "body came down to the ground in stance",
            FallReason::NoLiftOff => "leg reached rest length with the body descending",
            FallReason::RanBackward => "body moved backwards",
            FallReason::FootBelowGround => "apex too low to place the leg",
        }
    }
}

/// A hybrid walking model: one continuous phase per step unless it
/// overrides [`HybridModel::phase_count`] and the `*_in` methods.
///
/// Adding a walker means implementing this trait; the integrator, the return
/// map and the linearisers are generic over it.
pub trait HybridModel<const NQ: usize, const NX: usize, const NU: usize>: Sync {
    /// Number of continuous phases per step. Default 1.
    fn phase_count(&self) -> usize {
        1
    }

    /// The flow of `phase`. Default [`HybridModel::flow`].
    #[inline(always)]
    fn flow_in<T: Real>(
        &self,
        _phase: usize,
        t: T,
        q: &SVector<T, NQ>,
        u: &SVector<T, NU>,
    ) -> SVector<T, NQ> {
        self.flow(t, q, u)
    }

    /// The variational right-hand side of `phase`. Default
    /// [`HybridModel::flow_sensitivity`].
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    fn flow_sensitivity_in<const NS: usize, const NV: usize>(
        &self,
        _phase: usize,
        t: f64,
        q: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
        s_x: &SMatrix<f64, NQ, NS>,
        s_u: &SMatrix<f64, NQ, NV>,
    ) -> (SVector<f64, NQ>, SMatrix<f64, NQ, NS>, SMatrix<f64, NQ, NV>) {
        self.flow_sensitivity(t, q, u, s_x, s_u)
    }

    /// [`HybridModel::flow_sensitivity_in`] of `(q, s_x, s_u)` written into
    /// `(q̇, ṡ_x, ṡ_u)`, for an `s_u` whose first `zero` columns are zero
    /// (the reset controls' columns of the transition form, which act only
    /// through the reset): those columns of `ṡ_u` are zero too, and a model
    /// may skip them unread. Default: the plain one, copied.
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    fn flow_sensitivity_skipping_into<const NS: usize, const NV: usize>(
        &self,
        phase: usize,
        t: f64,
        u: &SVector<f64, NU>,
        (q, s_x, s_u): (
            &SVector<f64, NQ>,
            &SMatrix<f64, NQ, NS>,
            &SMatrix<f64, NQ, NV>,
        ),
        zero: usize,
        out: (
            &mut SVector<f64, NQ>,
            &mut SMatrix<f64, NQ, NS>,
            &mut SMatrix<f64, NQ, NV>,
        ),
    ) {
        let _ = zero;
        (*out.0, *out.1, *out.2) = self.flow_sensitivity_in(phase, t, q, u, s_x, s_u);
    }

    /// The state rate of [`HybridModel::flow_sensitivity_in`] alone, equal
    /// to its first output to the bit (the event location's trial steps
    /// need only the state). Default: that function with no columns.
    #[inline(always)]
    fn flow_sensitivity_primary_in(
        &self,
        phase: usize,
        t: f64,
        q: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
    ) -> SVector<f64, NQ> {
        let none = SMatrix::<f64, NQ, 0>::zeros();
        self.flow_sensitivity_in::<0, 0>(phase, t, q, u, &none, &none)
            .0
    }

    /// The guard of `phase` (positive during it; the phase ends at its first
    /// downward zero crossing). Default [`HybridModel::guard_on`].
    #[inline(always)]
    fn guard_in<T: Real>(&self, _phase: usize, q: &SVector<T, NQ>, stance: T) -> T {
        self.guard_on(q, stance)
    }

    /// The guard's rate in `phase`. Default [`HybridModel::guard_rate_on`].
    #[inline(always)]
    fn guard_rate_in<T: Real>(
        &self,
        _phase: usize,
        q: &SVector<T, NQ>,
        q_dot: &SVector<T, NQ>,
        stance: T,
    ) -> T {
        self.guard_rate_on(q, q_dot, stance)
    }

    /// `(∂φ/∂q, ∂φ/∂stance)` in `phase`. Default
    /// [`HybridModel::guard_gradient_on`].
    fn guard_gradient_in(
        &self,
        _phase: usize,
        q: &SVector<f64, NQ>,
        stance: f64,
    ) -> (SVector<f64, NQ>, f64) {
        self.guard_gradient_on(q, stance)
    }

    /// Checked after every accepted integration step of `phase`. Default
    /// [`HybridModel::check_swing`].
    #[inline(always)]
    fn check_in(&self, _phase: usize, q: &SVector<f64, NQ>) -> Option<FallReason> {
        self.check_swing(q)
    }

    /// Checked when the guard of `phase` fires (before its transition, or
    /// at the section after the last phase). Default
    /// [`HybridModel::check_touchdown_on`].
    fn check_end_of(&self, _phase: usize, q: &SVector<f64, NQ>, stance: f64) -> Option<FallReason> {
        self.check_touchdown_on(q, stance)
    }

    /// The transition `R_i` from `phase` to `phase + 1` (not called after
    /// the last phase). Default: the identity.
    fn transition<T: Real>(
        &self,
        _phase: usize,
        q: &SVector<T, NQ>,
        _u: &SVector<T, NU>,
    ) -> SVector<T, NQ> {
        *q
    }

    /// `(∂R_i/∂q, ∂R_i/∂u)`. Default `(I, 0)`.
    fn transition_jacobians(
        &self,
        _phase: usize,
        _q: &SVector<f64, NQ>,
        _u: &SVector<f64, NU>,
    ) -> (SMatrix<f64, NQ, NQ>, SMatrix<f64, NQ, NU>) {
        (SMatrix::identity(), SMatrix::zeros())
    }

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

    /// How many leading controls act only through the reset `M` and the
    /// transitions `R_i`: their columns of `∂f_i/∂u` vanish in every phase,
    /// so the analytic lineariser integrates no forced sensitivity for them
    /// (the compass gait's toe impulses: 2). Default 0, always correct.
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

    /// [`HybridModel::stance_foothold`] given `q_minus = lift(x)`, for a
    /// caller that lifted `x` already (the compass gait's lift on uneven
    /// ground is a Newton solve). Default: `stance_foothold(x)`.
    fn stance_foothold_lifted<T: Real>(&self, x: &SVector<T, NX>, _q_minus: &SVector<T, NQ>) -> T {
        self.stance_foothold(x)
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

    /// [`HybridModel::project`] given `q_minus = lift(x)` (as
    /// [`HybridModel::stance_foothold_lifted`]). Default: `project(q_next, x)`.
    fn project_lifted<T: Real>(
        &self,
        q_next: &SVector<T, NQ>,
        x: &SVector<T, NX>,
        _q_minus: &SVector<T, NQ>,
    ) -> SVector<T, NX> {
        self.project(q_next, x)
    }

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
