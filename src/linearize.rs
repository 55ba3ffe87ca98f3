//! Four ways to linearise the return map, chosen by value (paper eq. 9,
//! Table I): `A = ∂P/∂x`, `B = ∂P/∂u`, the foothold row included.
//!
//! - [`Linearizer::Analytic`]: one forward pass integrating the state with
//!   its sensitivities `S_x = ∂q/∂x`, `S_u = ∂q/∂u` on the same steps
//!   (`Ṡ_x = F_q S_x`, `Ṡ_u = F_q S_u + F_u`, from `S_x(0) = M_q D⁻¹_x`,
//!   `S_u(0) = M_u`), then the impact-time sensitivity
//!   `∂t_c = −(∇φ·S)/(∇φ·q̇⁻)` (paper eqs. 24–28) and
//!   `A = D_q (S_x + q̇⁻ ∂t_c/∂x) + D_x`, `B = D_q (S_u + q̇⁻ ∂t_c/∂u)`.
//!   The impact is already inside the initial condition, so `M_q` appears
//!   once (the paper's printed eqs. 29–30 apply it a second time).
//!   With several phases per step, each intermediate guard `φ_i` firing at
//!   `t_i` carries the sensitivities across its transition `R_i` by the
//!   saltation matrix: with `∂t_i = −(∇φ_i·S)/(∇φ_i·f_i⁻)`,
//!   `S⁺ = R_q S⁻ + (R_q f_i⁻ − f_{i+1}⁺) ∂t_i` (and `+ R_u` for `S_u`);
//!   the last phase ends as above. One phase: no saltation, the code above.
//!   The sensitivities are integrated in transition form (`Transition`):
//!   `Φ = ∂q/∂q_i⁺` from the phase's start and the forced columns `W`, so
//!   `S = Φ S(t_i⁺) + W`; each saltation gives the next phase's start
//!   `S(t_i⁺)` (`Start`) and the transition restarts from the identity.
//! - [`Linearizer::ForwardDifference`], [`Linearizer::CentralDifference`]:
//!   one plain step per perturbed coordinate, steps from theory:
//!   `h = √ε·max(|z|, 1)` and `h = ∛ε·max(|z|, 1)` with `ε` machine epsilon.
//!   The integrator's output is a smooth function of its inputs as long as
//!   the accepted step sequence changes smoothly (no rejected step flips),
//!   which holds for perturbations this small; the measured agreement with
//!   the analytic Jacobian is ~1e-6 (forward) and ~1e-8 (central) relative.
//! - [`Linearizer::Dual`]: forward-mode dual numbers (num-dual) through the
//!   whole step — lift, impact, every RK stage and the event location.

use crate::Error;
use crate::hybrid::HybridModel;
use crate::integrate::{self, Ending, OdeState, Problem, StepRecord};
use crate::return_map::{Jacobians, Primary, ReturnMap, StepOutcome, Swing};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;
use num_dual::DualStruct;

/// How to compute `(A, B)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Linearizer {
    Analytic,
    ForwardDifference,
    CentralDifference,
    Dual,
}

impl Linearizer {
    pub const ALL: [Linearizer; 4] = [
        Linearizer::Analytic,
        Linearizer::ForwardDifference,
        Linearizer::CentralDifference,
        Linearizer::Dual,
    ];

    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Linearizer::Analytic => "analytic",
            Linearizer::ForwardDifference => "forward",
            Linearizer::CentralDifference => "central",
            Linearizer::Dual => "dual",
        }
    }

    /// Plain steps of the return map one call takes for a map with `nx`
    /// states and `nu` controls: the nominal step, then one per perturbed
    /// coordinate (forward) or two (central); `None` for the one-pass methods.
    pub fn plain_steps_per_call(self, nx: usize, nu: usize) -> Option<usize> {
        match self {
            Linearizer::ForwardDifference => Some(1 + nx + nu),
            Linearizer::CentralDifference => Some(1 + 2 * (nx + nu)),
            Linearizer::Analytic | Linearizer::Dual => None,
        }
    }

    /// Parse a command-line name.
    pub fn from_name(name: &str) -> Option<Self> {
        Linearizer::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The sensitivities in transition form, integrated on the state's
/// accepted steps: `Φ = ∂q(t)/∂q⁺` (`Φ(0) = I`), the forced control columns
/// `W = ∂q(t)/∂u` at fixed `q⁺` (`W(0) = 0`, `Ẇ = F_q W + F_u`) and, for
/// the parameter pass, `W_θ` (`Ẇ_θ = F_q W_θ + F_θ`; `NP = 0` otherwise).
/// The section state and the impulses enter only through `q⁺`, so
/// [`Start::full`] gives every column by the chain rule; the first `skip`
/// columns of `W` (the model's [`HybridModel::RESET_CONTROLS`]) stay zero
/// and are neither integrated nor summed: 32 numbers for the compass gait
/// instead of the 40 of `∂q/∂(x, u)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Transition<const NQ: usize, const NU: usize, const NP: usize> {
    pub(crate) phi: SMatrix<f64, NQ, NQ>,
    pub(crate) w: SMatrix<f64, NQ, NU>,
    pub(crate) w_p: SMatrix<f64, NQ, NP>,
    /// The first `skip` columns of `W` (the reset controls') are zero
    /// throughout.
    pub(crate) skip: usize,
}

impl<const NQ: usize, const NU: usize, const NP: usize> Transition<NQ, NU, NP> {
    fn zero() -> Self {
        Transition {
            phi: SMatrix::zeros(),
            w: SMatrix::zeros(),
            w_p: SMatrix::zeros(),
            skip: 0,
        }
    }

    /// `Φ(0) = I`, `W(0) = 0`, `W_θ(0) = 0`.
    pub(crate) fn identity(skip: usize) -> Self {
        Transition {
            phi: SMatrix::identity(),
            w: SMatrix::zeros(),
            w_p: SMatrix::zeros(),
            skip: skip.min(NU),
        }
    }
}

/// `y += Σ_j w_j k_j` on one column of `N` numbers, in registers.
#[inline(always)]
fn fused_column<const N: usize, Y>(
    y: &mut [f64; N],
    column: impl Fn(&Y) -> &[f64; N],
    terms: &[(f64, &Y)],
) {
    let mut acc = *y;
    for (wj, kj) in terms {
        let kc = column(kj);
        for l in 0..N {
            acc[l] += wj * kc[l];
        }
    }
    *y = acc;
}

/// [`fused_column`] on the columns `from..C` of a matrix.
#[inline(always)]
fn fused_columns<const N: usize, const C: usize, Y>(
    y: &mut [[f64; N]; C],
    from: usize,
    columns: impl Fn(&Y) -> &[[f64; N]; C],
    terms: &[(f64, &Y)],
) {
    // A fixed trip count with a test (not `skip`): unrolled.
    for (c, yc) in y.iter_mut().enumerate() {
        if c >= from {
            fused_column(yc, |t| &columns(t)[c], terms);
        }
    }
}

/// The state with its sensitivities in transition form, integrated
/// together (error control on `q` only).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sensitivity<const NQ: usize, const NU: usize, const NP: usize> {
    pub(crate) q: SVector<f64, NQ>,
    pub(crate) s: Transition<NQ, NU, NP>,
}

impl<const NQ: usize, const NU: usize, const NP: usize> OdeState for Sensitivity<NQ, NU, NP> {
    type T = f64;
    fn zero() -> Self {
        Sensitivity {
            q: SVector::zeros(),
            s: Transition::zero(),
        }
    }
    /// The reset columns of `W`, zero throughout, are skipped.
    #[inline(always)]
    fn axpy(&mut self, a: f64, x: &Self) {
        let from = self.s.skip.max(x.s.skip);
        let terms = [(a, x)];
        fused_column(&mut self.q.data.0[0], |t| &t.q.data.0[0], &terms);
        fused_columns(&mut self.s.phi.data.0, 0, |t| &t.s.phi.data.0, &terms);
        fused_columns(&mut self.s.w.data.0, from, |t| &t.s.w.data.0, &terms);
        fused_columns(&mut self.s.w_p.data.0, 0, |t| &t.s.w_p.data.0, &terms);
    }
    /// The stage sums (the integrator's inner loop), fused: each column
    /// of 4 numbers stays in registers over all the stage's terms and is
    /// stored once. The terms are added in the order of the chain of
    /// `y += (h a_j) k_j`, so the sums are those of the axpys to the bit.
    /// The stage's coefficients are constants here (`rk_step` is
    /// unrolled): the zero terms drop out at compile time.
    #[inline(always)]
    fn combine(y: &Self, h: f64, a: &[f64], k: &[Self]) -> Self {
        let mut out = *y;
        Self::combine_into(&mut out, y, h, a, k);
        out
    }
    #[inline(always)]
    fn combine_into(out: &mut Self, y: &Self, h: f64, a: &[f64], k: &[Self]) {
        let (terms, n) = stage_terms(y, h, a, k);
        let terms = &terms[..n];
        out.q = y.q;
        fused_column(&mut out.q.data.0[0], |t| &t.q.data.0[0], terms);
        out.s.phi = y.s.phi;
        fused_columns(&mut out.s.phi.data.0, 0, |t| &t.s.phi.data.0, terms);
        out.s.w = y.s.w;
        fused_columns(&mut out.s.w.data.0, y.s.skip, |t| &t.s.w.data.0, terms);
        out.s.w_p = y.s.w_p;
        fused_columns(&mut out.s.w_p.data.0, 0, |t| &t.s.w_p.data.0, terms);
        out.s.skip = y.s.skip;
    }
    /// `q` alone, summed as in [`OdeState::combine_into`].
    #[inline(always)]
    fn combine_primary_into(out: &mut Self, y: &Self, h: f64, a: &[f64], k: &[Self]) {
        let (terms, n) = stage_terms(y, h, a, k);
        out.q = y.q;
        fused_column(&mut out.q.data.0[0], |t| &t.q.data.0[0], &terms[..n]);
    }
    fn error_mean_squares<const S: usize, const R: usize>(
        k: &[Self; S],
        e: &[[f64; S]; R],
        h: f64,
        y0: &Self,
        y1: &Self,
        rtol: f64,
        atol: f64,
    ) -> [f64; R] {
        let kq: [SVector<f64, NQ>; S] = std::array::from_fn(|j| k[j].q);
        <SVector<f64, NQ> as OdeState>::error_mean_squares(&kq, e, h, &y0.q, &y1.q, rtol, atol)
    }
}

/// The nonzero terms `(h a_j, k_j)` of one stage combination, in order (at
/// most 13, DOP853's stages), and how many there are.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn stage_terms<'a, const NQ: usize, const NU: usize, const NP: usize>(
    y: &'a Sensitivity<NQ, NU, NP>,
    h: f64,
    a: &[f64],
    k: &'a [Sensitivity<NQ, NU, NP>],
) -> ([(f64, &'a Sensitivity<NQ, NU, NP>); 13], usize) {
    let mut terms = [(0.0, y); 13];
    let mut n = 0;
    for (aj, kj) in a.iter().zip(k) {
        if *aj != 0.0 && n < 13 {
            terms[n] = (h * *aj, kj);
            n += 1;
        }
    }
    (terms, n)
}

impl<const NQ: usize, const NU: usize, const NP: usize> Primary<NQ> for Sensitivity<NQ, NU, NP> {
    fn primary(&self) -> SVector<f64, NQ> {
        self.q
    }
}

/// Where the sensitivities start, just after the impact:
/// `S_x(0) = M_q D⁻¹_x`, `S_u(0) = M_u`, `S_θ(0)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Start<const NQ: usize, const NX: usize, const NU: usize, const NP: usize> {
    pub(crate) s_x: SMatrix<f64, NQ, NX>,
    pub(crate) s_u: SMatrix<f64, NQ, NU>,
    pub(crate) s_p: SMatrix<f64, NQ, NP>,
}

impl<const NQ: usize, const NX: usize, const NU: usize, const NP: usize> Start<NQ, NX, NU, NP> {
    /// `(S_x, S_u, S_θ) = (Φ S_x(0), Φ S_u(0) + W, Φ S_θ(0) + W_θ)`.
    #[allow(clippy::type_complexity)]
    pub(crate) fn full(
        &self,
        s: &Transition<NQ, NU, NP>,
    ) -> (
        SMatrix<f64, NQ, NX>,
        SMatrix<f64, NQ, NU>,
        SMatrix<f64, NQ, NP>,
    ) {
        (
            s.phi * self.s_x,
            s.phi * self.s_u + s.w,
            s.phi * self.s_p + s.w_p,
        )
    }
}

/// The swing with its variational equations (`NP = 0`: the `A`/`B` pass).
struct Variational<'a, M, const NQ: usize, const NX: usize, const NU: usize> {
    model: &'a M,
    u: SVector<f64, NU>,
    stance: f64,
    phase: usize,
}

impl<M, const NQ: usize, const NX: usize, const NU: usize> Problem
    for Variational<'_, M, NQ, NX, NU>
where
    M: HybridModel<NQ, NX, NU>,
{
    type Y = Sensitivity<NQ, NU, 0>;
    const PRIMARY_TRIALS: bool = true;
    #[inline(always)]
    fn rhs_primary_into(&self, t: f64, y: &Self::Y, out: &mut Self::Y) {
        out.q = self
            .model
            .flow_sensitivity_primary_in(self.phase, t, &y.q, &self.u);
    }
    #[inline(always)]
    fn rhs_into(&self, t: f64, y: &Self::Y, out: &mut Self::Y) {
        // The reset columns of `W` are zero throughout (`Transition`).
        let o = &mut out.s;
        let ins = (&y.q, &y.s.phi, &y.s.w);
        let outs = (&mut out.q, &mut o.phi, &mut o.w);
        self.model
            .flow_sensitivity_skipping_into(self.phase, t, &self.u, ins, y.s.skip, outs);
        o.skip = y.s.skip;
    }
    #[inline]
    fn rhs(&self, t: f64, y: &Self::Y) -> Self::Y {
        let (q, phi, w) = self
            .model
            .flow_sensitivity_in(self.phase, t, &y.q, &self.u, &y.s.phi, &y.s.w);
        Sensitivity {
            q,
            s: Transition {
                phi,
                w,
                w_p: SMatrix::zeros(),
                skip: y.s.skip,
            },
        }
    }
    fn guard(&self, y: &Self::Y) -> f64 {
        self.model.guard_in(self.phase, &y.q, self.stance)
    }
    fn guard_rate(&self, y: &Self::Y, y_dot: &Self::Y) -> f64 {
        self.model
            .guard_rate_in(self.phase, &y.q, &y_dot.q, self.stance)
    }
    fn check(&self, y: &Self::Y) -> Option<crate::hybrid::FallReason> {
        self.model.check_in(self.phase, &y.q)
    }
    fn breakpoints(&self) -> &[f64] {
        self.model.breakpoints()
    }
}

/// How the time of a phase's event moves (paper eqs. 24–28):
/// `∂t = −(∇φ·S + φ_stance ∂stance)/(∇φ·q̇⁻)`, from the sensitivities
/// `S_x`, `S_u` at the event `(q⁻, q̇⁻)`.
pub(crate) struct EventTime<const NQ: usize, const NX: usize, const NU: usize> {
    pub(crate) dt_dx: SMatrix<f64, 1, NX>,
    pub(crate) dt_du: SMatrix<f64, 1, NU>,
    /// `∇φ`.
    pub(crate) grad: SVector<f64, NQ>,
    /// `∇φ·q̇⁻`.
    pub(crate) rate: f64,
}

impl<const NQ: usize, const NX: usize, const NU: usize> EventTime<NQ, NX, NU> {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn at<M: HybridModel<NQ, NX, NU>>(
        model: &M,
        phase: usize,
        x: &SVector<f64, NX>,
        stance: f64,
        q: &SVector<f64, NQ>,
        q_dot: &SVector<f64, NQ>,
        s_x: &SMatrix<f64, NQ, NX>,
        s_u: &SMatrix<f64, NQ, NU>,
    ) -> Self {
        let (grad, grad_stance) = model.guard_gradient_in(phase, q, stance);
        let rate = grad.dot(q_dot);
        let mut guard_x = grad.transpose() * s_x;
        if grad_stance != 0.0 {
            // On uneven ground the guard moves with the stance foot, itself a
            // function of x (h, h′ under both feet).
            guard_x += model.stance_foothold_gradient(x).transpose() * grad_stance;
        }
        EventTime {
            dt_dx: -guard_x / rate,
            dt_du: -(grad.transpose() * s_u) / rate,
            grad,
            rate,
        }
    }
}

/// The step's Jacobians from the sensitivities `S_x`, `S_u` at the
/// touchdown `(q⁻, q̇⁻)` ending the last phase:
/// `A = D_q (S_x + q̇⁻ ∂t_c/∂x) + D_x`, `B = D_q (S_u + q̇⁻ ∂t_c/∂u)`.
/// Also returns the touchdown's [`EventTime`] and `D_q` for further
/// columns (the parameter pass).
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
pub(crate) fn touchdown_jacobians<M, const NQ: usize, const NX: usize, const NU: usize>(
    model: &M,
    last: usize,
    x: &SVector<f64, NX>,
    stance: f64,
    q: &SVector<f64, NQ>,
    q_dot: &SVector<f64, NQ>,
    s_x: &SMatrix<f64, NQ, NX>,
    s_u: &SMatrix<f64, NQ, NU>,
) -> (
    Jacobians<NX, NU>,
    EventTime<NQ, NX, NU>,
    SMatrix<f64, NX, NQ>,
)
where
    M: HybridModel<NQ, NX, NU>,
{
    let event = EventTime::at(model, last, x, stance, q, q_dot, s_x, s_u);
    let (d_q, d_x) = model.project_jacobians(q, x);
    let jacobians = Jacobians {
        a: d_q * (s_x + q_dot * event.dt_dx) + d_x,
        b: d_q * (s_u + q_dot * event.dt_du),
    };
    (jacobians, event, d_q)
}

/// Every accepted step of the analytic pass (the state with its
/// sensitivities in transition form) and the start they map from.
pub(crate) type SensitivityObserver<'a, const NQ: usize, const NX: usize, const NU: usize> =
    Option<&'a mut dyn FnMut(&StepRecord<Sensitivity<NQ, NU, 0>>, &Start<NQ, NX, NU, 0>)>;

impl<M> ReturnMap<'_, M> {
    /// One step and its Jacobians. The Jacobians are `None` when the step
    /// (or, for finite differences, a perturbed step) is not a regular
    /// touchdown. `ND` must equal `NX + NU` (the number of dual directions;
    /// stable Rust cannot compute it from the other two).
    #[allow(clippy::type_complexity)]
    pub fn linearize<const NQ: usize, const NX: usize, const NU: usize, const ND: usize>(
        &self,
        method: Linearizer,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<(StepOutcome<NQ, NX>, Option<Jacobians<NX, NU>>), Error>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        if ND != NX + NU {
            return Err(Error::DimensionMismatch {
                what: "dual directions",
                expected: NX + NU,
                found: ND,
            });
        }
        Ok(match method {
            Linearizer::Analytic => self.analytic(x, u),
            Linearizer::ForwardDifference => self.finite_difference(x, u, false),
            Linearizer::CentralDifference => self.finite_difference(x, u, true),
            Linearizer::Dual => self.dual::<NQ, NX, NU, ND>(x, u),
        })
    }

    #[allow(clippy::type_complexity)]
    fn analytic<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (StepOutcome<NQ, NX>, Option<Jacobians<NX, NU>>)
    where
        M: HybridModel<NQ, NX, NU>,
    {
        self.analytic_observed(x, u, None)
    }

    /// [`Linearizer::Analytic`], reporting every accepted step of the state
    /// with its sensitivities to `observer` (dense output of `q` and of
    /// `∂q/∂(x, u)` along the swing).
    #[allow(clippy::type_complexity)]
    pub(crate) fn analytic_observed<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        observer: SensitivityObserver<'_, NQ, NX, NU>,
    ) -> (StepOutcome<NQ, NX>, Option<Jacobians<NX, NU>>)
    where
        M: HybridModel<NQ, NX, NU>,
    {
        let model = self.model;
        let q_minus = model.lift(x);
        let (m_q, m_u) = model.reset_jacobians(&q_minus, u);
        let q_plus = model.reset(&q_minus, u);
        let mut start = Start {
            s_x: m_q * model.lift_jacobian(x),
            s_u: m_u,
            s_p: SMatrix::<f64, NQ, 0>::zeros(),
        };
        let stance = model.stance_foothold_lifted(x, &q_minus);
        let mut observer = observer;
        let last = model.phase_count() - 1;
        let skip = M::RESET_CONTROLS;
        let mut y0 = Sensitivity {
            q: q_plus,
            s: Transition::identity(skip),
        };
        let (mut t, mut steps_before) = (0.0, 0);
        for phase in 0..last {
            let problem = Variational {
                model,
                u: *u,
                stance,
                phase,
            };
            let obs = observer.as_mut().map(|o| &mut **o as _);
            let ending = self.integrate_observed(&problem, t, y0, &start, obs);
            let Ending::Event {
                t: tc,
                y,
                y_dot,
                steps,
            } = ending
            else {
                return (
                    self.finish_after::<NQ, NX, NU, _>(x, &q_minus, q_plus, ending, 0),
                    None,
                );
            };
            if let Some(reason) = model.check_end_of(phase, &y.q, stance) {
                let fell = StepOutcome::Fell {
                    reason,
                    time: tc,
                    q: y.q,
                };
                return (fell, None);
            }
            let (s_x, s_u, _) = start.full(&y.s);
            let event = EventTime::at(model, phase, x, stance, &y.q, &y_dot.q, &s_x, &s_u);
            let q_next = model.transition(phase, &y.q, u);
            let (r_q, r_u) = model.transition_jacobians(phase, &y.q, u);
            // The saltation: the state jumps by `R_q f⁻ − f⁺` per unit of
            // event-time shift. The next phase's transition matrices start
            // afresh from the state after the jump, so the chain of every
            // phase's `Φ` and saltation is carried by `start`.
            let jump = r_q * y_dot.q - model.flow_in(phase + 1, tc, &q_next, u);
            start.s_x = r_q * s_x + jump * event.dt_dx;
            start.s_u = r_q * s_u + r_u + jump * event.dt_du;
            y0 = Sensitivity {
                q: q_next,
                s: Transition::identity(skip),
            };
            t = tc;
            steps_before += steps;
        }
        let problem = Variational {
            model,
            u: *u,
            stance,
            phase: last,
        };
        let ending = self.integrate_observed(&problem, t, y0, &start, observer);
        let jacobians = match &ending {
            Ending::Event { y, y_dot, .. } => {
                let (s_x, s_u, _) = start.full(&y.s);
                Some(touchdown_jacobians(model, last, x, stance, &y.q, &y_dot.q, &s_x, &s_u).0)
            }
            _ => None,
        };
        let outcome = self.finish_after::<NQ, NX, NU, _>(x, &q_minus, q_plus, ending, steps_before);
        let jacobians = if outcome.impact().is_some() {
            jacobians
        } else {
            None
        };
        (outcome, jacobians)
    }

    /// One phase of the analytic pass from `(t, y0)`, its steps shown to
    /// `observer` with the `start` its transition form maps from.
    fn integrate_observed<P, const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        problem: &P,
        t: f64,
        y0: Sensitivity<NQ, NU, 0>,
        start: &Start<NQ, NX, NU, 0>,
        observer: SensitivityObserver<'_, NQ, NX, NU>,
    ) -> Ending<Sensitivity<NQ, NU, 0>>
    where
        P: Problem<Y = Sensitivity<NQ, NU, 0>>,
    {
        let end = f64::INFINITY;
        match observer {
            Some(obs) => {
                let mut inner = |r: &StepRecord<_>| obs(r, start);
                integrate::integrate_span(problem, t, y0, end, &self.settings, Some(&mut inner))
            }
            None => integrate::integrate_span(problem, t, y0, end, &self.settings, None),
        }
    }

    #[allow(clippy::type_complexity)]
    fn finite_difference<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        central: bool,
    ) -> (StepOutcome<NQ, NX>, Option<Jacobians<NX, NU>>)
    where
        M: HybridModel<NQ, NX, NU>,
    {
        let outcome = self.step(x, u);
        let Some(nominal) = outcome.impact() else {
            return (outcome, None);
        };
        let eps = f64::EPSILON;
        let rel = if central { eps.cbrt() } else { eps.sqrt() };
        let next =
            |x: &SVector<f64, NX>, u: &SVector<f64, NU>| self.step(x, u).impact().map(|s| s.x_next);
        // Column of the Jacobian along one coordinate `z` with perturbation `dz`.
        let column = |z: f64,
                      perturb: &dyn Fn(f64) -> Option<SVector<f64, NX>>|
         -> Option<SVector<f64, NX>> {
            let h = rel * z.abs().max(1.0);
            if central {
                Some((perturb(h)? - perturb(-h)?) / (2.0 * h))
            } else {
                Some((perturb(h)? - nominal.x_next) / h)
            }
        };
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NU>::zeros();
        for j in 0..NX {
            let perturb = |h: f64| {
                let mut xp = *x;
                xp[j] += h;
                next(&xp, u)
            };
            match column(x[j], &perturb) {
                Some(c) => a.set_column(j, &c),
                None => return (outcome, None),
            }
        }
        for j in 0..NU {
            let perturb = |h: f64| {
                let mut up = *u;
                up[j] += h;
                next(x, &up)
            };
            match column(u[j], &perturb) {
                Some(c) => b.set_column(j, &c),
                None => return (outcome, None),
            }
        }
        (outcome, Some(Jacobians { a, b }))
    }

    #[allow(clippy::type_complexity)]
    fn dual<const NQ: usize, const NX: usize, const NU: usize, const ND: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (StepOutcome<NQ, NX>, Option<Jacobians<NX, NU>>)
    where
        M: HybridModel<NQ, NX, NU>,
    {
        type D<const N: usize> = DualSVec64<N>;
        let model = self.model;
        let xd: SVector<D<ND>, NX> = SVector::from_fn(|i, _| D::<ND>::from_re(x[i]).derivative(i));
        let ud: SVector<D<ND>, NU> =
            SVector::from_fn(|i, _| D::<ND>::from_re(u[i]).derivative(NX + i));
        let q_plus = model.reset(&model.lift(&xd), &ud);
        let stance = model.stance_foothold(&xd);
        let last = model.phase_count() - 1;
        let (mut t, mut q, mut steps_before) = (0.0, q_plus, 0);
        // The event times carry their derivatives into the states at the
        // events; the next phase starts from the real part of the time, so
        // a flow of a later phase must not depend on `t` (the SLIP's do not).
        for phase in 0..last {
            let swing = Swing::<M, D<ND>, NQ, NX, NU> {
                model,
                u: ud,
                stance,
                phase,
            };
            let ending =
                integrate::integrate_span(&swing, t, q, f64::INFINITY, &self.settings, None);
            let Ending::Event {
                t: tc, y, steps, ..
            } = ending
            else {
                let lifted = model.lift(x);
                let outcome = self.finish_after::<NQ, NX, NU, _>(
                    x,
                    &lifted,
                    q_plus.map(|v| v.re()),
                    ending,
                    0,
                );
                return (outcome, None);
            };
            let y_re = y.map(|v| v.re());
            if let Some(reason) = model.check_end_of(phase, &y_re, stance.re()) {
                let fell = StepOutcome::Fell {
                    reason,
                    time: tc.re(),
                    q: y_re,
                };
                return (fell, None);
            }
            q = model.transition(phase, &y, &ud);
            t = tc.re();
            steps_before += steps;
        }
        let swing = Swing::<M, D<ND>, NQ, NX, NU> {
            model,
            u: ud,
            stance,
            phase: last,
        };
        let ending = integrate::integrate_span(&swing, t, q, f64::INFINITY, &self.settings, None);
        let jacobians = match &ending {
            Ending::Event { y, .. } => {
                let x_next = model.project(y, &xd);
                let mut a = SMatrix::<f64, NX, NX>::zeros();
                let mut b = SMatrix::<f64, NX, NU>::zeros();
                for i in 0..NX {
                    let d = x_next[i].eps.unwrap_generic(Const::<ND>, U1);
                    for j in 0..NX {
                        a[(i, j)] = d[j];
                    }
                    for j in 0..NU {
                        b[(i, j)] = d[NX + j];
                    }
                }
                Some(Jacobians { a, b })
            }
            _ => None,
        };
        let lifted = model.lift(x);
        let outcome = self.finish_after::<NQ, NX, NU, _>(
            x,
            &lifted,
            q_plus.map(|v| v.re()),
            ending,
            steps_before,
        );
        let jacobians = if outcome.impact().is_some() {
            jacobians
        } else {
            None
        };
        (outcome, jacobians)
    }
}

/// Largest entry-wise disagreement between two linearisations, relative to
/// the largest entry of each matrix of the reference:
/// `max(max|ΔA|/max|A|, max|ΔB|/max|B|)`.
pub fn relative_disagreement<const NX: usize, const NU: usize>(
    reference: &Jacobians<NX, NU>,
    other: &Jacobians<NX, NU>,
) -> f64 {
    let rel = |delta: f64, scale: f64| delta / scale.max(f64::MIN_POSITIVE);
    rel((reference.a - other.a).amax(), reference.a.amax())
        .max(rel((reference.b - other.b).amax(), reference.b.amax()))
}
