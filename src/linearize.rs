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
use crate::integrate::{self, Ending, OdeState, Problem};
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

/// The state with its sensitivities, integrated together.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sensitivity<const NQ: usize, const NX: usize, const NU: usize> {
    pub(crate) q: SVector<f64, NQ>,
    pub(crate) s_x: SMatrix<f64, NQ, NX>,
    pub(crate) s_u: SMatrix<f64, NQ, NU>,
}

impl<const NQ: usize, const NX: usize, const NU: usize> OdeState for Sensitivity<NQ, NX, NU> {
    type T = f64;
    fn zero() -> Self {
        Sensitivity {
            q: SVector::zeros(),
            s_x: SMatrix::zeros(),
            s_u: SMatrix::zeros(),
        }
    }
    #[inline]
    fn axpy(&mut self, a: f64, x: &Self) {
        axpy_slice(self.q.as_mut_slice(), a, x.q.as_slice());
        axpy_slice(self.s_x.as_mut_slice(), a, x.s_x.as_slice());
        axpy_slice(self.s_u.as_mut_slice(), a, x.s_u.as_slice());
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

impl<const NQ: usize, const NX: usize, const NU: usize> Primary<NQ> for Sensitivity<NQ, NX, NU> {
    fn primary(&self) -> SVector<f64, NQ> {
        self.q
    }
}

/// `y += a·x` over two equally long slices (the sensitivity states' stage sums).
#[inline]
pub(crate) fn axpy_slice(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// The swing with its variational equations.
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
    type Y = Sensitivity<NQ, NX, NU>;
    #[inline]
    fn rhs(&self, t: f64, y: &Self::Y) -> Self::Y {
        let (q, s_x, s_u) = self
            .model
            .flow_sensitivity_in(self.phase, t, &y.q, &self.u, &y.s_x, &y.s_u);
        Sensitivity { q, s_x, s_u }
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
        observer: integrate::Observer<'_, Sensitivity<NQ, NX, NU>>,
    ) -> (StepOutcome<NQ, NX>, Option<Jacobians<NX, NU>>)
    where
        M: HybridModel<NQ, NX, NU>,
    {
        let model = self.model;
        let q_minus = model.lift(x);
        let (m_q, m_u) = model.reset_jacobians(&q_minus, u);
        let q_plus = model.reset(&q_minus, u);
        let y0 = Sensitivity {
            q: q_plus,
            s_x: m_q * model.lift_jacobian(x),
            s_u: m_u,
        };
        let stance = model.stance_foothold(x);
        let mut observer = observer;
        let last = model.phase_count() - 1;
        let (mut t, mut y0, mut steps_before) = (0.0, y0, 0);
        for phase in 0..last {
            let problem = Variational {
                model,
                u: *u,
                stance,
                phase,
            };
            let obs = observer.as_mut().map(|o| &mut **o as _);
            let ending =
                integrate::integrate_span(&problem, t, y0, f64::INFINITY, &self.settings, obs);
            let Ending::Event {
                t: tc,
                y,
                y_dot,
                steps,
            } = ending
            else {
                return (self.finish::<NQ, NX, NU, _>(x, q_plus, ending), None);
            };
            if let Some(reason) = model.check_end_of(phase, &y.q, stance) {
                let fell = StepOutcome::Fell {
                    reason,
                    time: tc,
                    q: y.q,
                };
                return (fell, None);
            }
            let (grad, grad_stance) = model.guard_gradient_in(phase, &y.q, stance);
            let rate = grad.dot(&y_dot.q);
            let mut guard_x = grad.transpose() * y.s_x;
            if grad_stance != 0.0 {
                guard_x += model.stance_foothold_gradient(x).transpose() * grad_stance;
            }
            let dt_dx = -guard_x / rate;
            let dt_du = -(grad.transpose() * y.s_u) / rate;
            let q_next = model.transition(phase, &y.q, u);
            let (r_q, r_u) = model.transition_jacobians(phase, &y.q, u);
            // The saltation: the state jumps by `R_q f⁻ − f⁺` per unit of
            // event-time shift.
            let jump = r_q * y_dot.q - model.flow_in(phase + 1, tc, &q_next, u);
            y0 = Sensitivity {
                q: q_next,
                s_x: r_q * y.s_x + jump * dt_dx,
                s_u: r_q * y.s_u + r_u + jump * dt_du,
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
        let ending =
            integrate::integrate_span(&problem, t, y0, f64::INFINITY, &self.settings, observer);
        let jacobians = match &ending {
            Ending::Event { y, y_dot, .. } => {
                let (grad, grad_stance) = model.guard_gradient_in(last, &y.q, stance);
                let rate = grad.dot(&y_dot.q);
                let mut guard_x = grad.transpose() * y.s_x;
                if grad_stance != 0.0 {
                    // On uneven ground the guard moves with the stance
                    // foot, itself a function of x (h, h′ under both feet).
                    guard_x += model.stance_foothold_gradient(x).transpose() * grad_stance;
                }
                let dt_dx = -guard_x / rate;
                let dt_du = -(grad.transpose() * y.s_u) / rate;
                let (d_q, d_x) = model.project_jacobians(&y.q, x);
                Some(Jacobians {
                    a: d_q * (y.s_x + y_dot.q * dt_dx) + d_x,
                    b: d_q * (y.s_u + y_dot.q * dt_du),
                })
            }
            _ => None,
        };
        let outcome = self.finish_after::<NQ, NX, NU, _>(x, q_plus, ending, steps_before);
        let jacobians = if outcome.impact().is_some() {
            jacobians
        } else {
            None
        };
        (outcome, jacobians)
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
                let outcome = self.finish::<NQ, NX, NU, _>(x, q_plus.map(|v| v.re()), ending);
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
        let outcome =
            self.finish_after::<NQ, NX, NU, _>(x, q_plus.map(|v| v.re()), ending, steps_before);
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
