//! Sensitivities of the return map to the model's physical parameters,
//! `C = ∂P/∂θ`, from the same forward pass as `A = ∂P/∂x` and `B = ∂P/∂u`
//! (the derivation is in `docs/model.md`, "Parameter sensitivities").
//!
//! Symbols: `θ` the parameter vector (dimension `NP`; for the compass gait
//! `[γ, l, b, mh, m]` in [rad, m, m, kg, kg]), `S_θ = ∂q/∂θ` along the swing,
//! `F_θ = ∂f/∂θ`, `φ_θ = ∂φ/∂θ`, `D_θ = ∂D/∂θ`, `t_c` the impact time.
//!
//! One step, with the PD reference `qᵈ(t)` held fixed (it is the
//! controller's command to the robot, not a property of the robot):
//!
//! ```text
//! S_θ(0) = M_q D⁻¹_θ + M_θ            (lift and impact at fixed x, u)
//! Ṡ_θ   = F_q S_θ + F_θ
//! ∂t_c/∂θ = −(∇φ·S_θ + φ_θ) / (∇φ·q̇⁻)  (the guard 2γ − θst − θsw moves with γ)
//! C = D_q (S_θ + q̇⁻ ∂t_c/∂θ) + D_θ
//! ```
//!
//! This is a separate entry point ([`ReturnMap::linearize_params`]) on
//! the planner's `A`/`B` pass ([`crate::linearize`]): the same transition
//! form (`S_θ = Φ S_θ(0) + W_θ`, `Ẇ_θ = F_q W_θ + F_θ`) with `NP` more
//! columns, and the same touchdown sensitivity (`touchdown_jacobians`).

use crate::hybrid::HybridModel;
use crate::integrate::{self, Ending, Problem};
use crate::linearize::{Sensitivity, Start, Transition, touchdown_jacobians};
use crate::return_map::{ReturnMap, StepOutcome};
use nalgebra::{SMatrix, SVector};

/// A hybrid model whose flow, guard, reset, lift and projection depend on
/// `NP` physical parameters, with the partial derivatives the sensitivity
/// pass needs. Every method is at fixed state and controls.
pub trait ParametricModel<const NQ: usize, const NX: usize, const NU: usize, const NP: usize>:
    HybridModel<NQ, NX, NU>
{
    /// Names of the parameters, in order.
    fn param_names(&self) -> [&'static str; NP];

    /// The parameter vector `θ`.
    fn param_vector(&self) -> SVector<f64, NP>;

    /// `F_q S_θ + F_θ`, the variational right-hand side of the parameter
    /// columns.
    fn flow_param_sensitivity(
        &self,
        t: f64,
        q: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
        s_p: &SMatrix<f64, NQ, NP>,
    ) -> SMatrix<f64, NQ, NP>;

    /// The whole right-hand side of the pass written into `out`: `q̇`,
    /// `(Φ̇, Ẇ)` as [`HybridModel::flow_sensitivity_skipping_into`] (`W`'s
    /// `NV` columns are the controls' first ones, `NU` or none; the first
    /// `zero` of them are zero) and `Ẇ_θ` as
    /// [`ParametricModel::flow_param_sensitivity`], to the bit. A model may
    /// share the work of the two. Default: the two, one after the other.
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    fn flow_param_sensitivity_skipping_into<const NV: usize>(
        &self,
        t: f64,
        u: &SVector<f64, NU>,
        (q, phi, w, w_p): (
            &SVector<f64, NQ>,
            &SMatrix<f64, NQ, NQ>,
            &SMatrix<f64, NQ, NV>,
            &SMatrix<f64, NQ, NP>,
        ),
        zero: usize,
        (q_dot, d_phi, d_w, d_w_p): (
            &mut SVector<f64, NQ>,
            &mut SMatrix<f64, NQ, NQ>,
            &mut SMatrix<f64, NQ, NV>,
            &mut SMatrix<f64, NQ, NP>,
        ),
    ) {
        self.flow_sensitivity_skipping_into(0, t, u, (q, phi, w), zero, (q_dot, d_phi, d_w));
        *d_w_p = self.flow_param_sensitivity(t, q, u, w_p);
    }

    /// `S_θ(0) = ∂M(D⁻¹(x; θ), u; θ)/∂θ` at fixed `x`, `u`.
    fn initial_param_sensitivity(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> SMatrix<f64, NQ, NP>;

    /// `φ_θ`: the guard's (active branch's) explicit parameter derivative.
    fn guard_param_gradient(&self, q: &SVector<f64, NQ>) -> SVector<f64, NP>;

    /// `D_θ`: the projection's explicit parameter derivative.
    fn project_param_jacobian(
        &self,
        q_next: &SVector<f64, NQ>,
        x: &SVector<f64, NX>,
    ) -> SMatrix<f64, NX, NP>;
}

/// The step's Jacobians with respect to state, controls and parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamJacobians<const NX: usize, const NU: usize, const NP: usize> {
    /// `∂P/∂x`.
    pub a: SMatrix<f64, NX, NX>,
    /// `∂P/∂u`.
    pub b: SMatrix<f64, NX, NU>,
    /// `∂P/∂θ`.
    pub c: SMatrix<f64, NX, NP>,
}

/// The swing with the parameter columns `W_θ` beside `Φ` and `W` (the
/// A/B pass's [`Sensitivity`], `NP` columns wider).
/// `NV` is the number of control columns carried: `NU`, or 0 when `B` is
/// not wanted (the estimator's pass; `q`, `Φ` and `W_θ` do not depend on
/// `W`, and the steps are chosen on `q` alone: the same bits either way).
struct Variational<
    'a,
    M,
    const NQ: usize,
    const NX: usize,
    const NU: usize,
    const NP: usize,
    const NV: usize,
> {
    model: &'a M,
    u: SVector<f64, NU>,
    stance: f64,
}

impl<M, const NQ: usize, const NX: usize, const NU: usize, const NP: usize, const NV: usize> Problem
    for Variational<'_, M, NQ, NX, NU, NP, NV>
where
    M: ParametricModel<NQ, NX, NU, NP>,
{
    type Y = Sensitivity<NQ, NV, NP>;
    // As the A/B pass's: the event location's trial steps carry `q` alone
    // (the same `q`, the same root; the root's step is then taken in full).
    const PRIMARY_TRIALS: bool = true;
    #[inline(always)]
    fn rhs_primary_into(&self, t: f64, y: &Self::Y, out: &mut Self::Y) {
        out.q = self.model.flow_sensitivity_primary_in(0, t, &y.q, &self.u);
    }
    #[inline(always)]
    fn rhs_into(&self, t: f64, y: &Self::Y, out: &mut Self::Y) {
        let s = &y.s;
        let o = &mut out.s;
        self.model.flow_param_sensitivity_skipping_into(
            t,
            &self.u,
            (&y.q, &s.phi, &s.w, &s.w_p),
            s.skip,
            (&mut out.q, &mut o.phi, &mut o.w, &mut o.w_p),
        );
        o.skip = s.skip;
    }
    #[inline]
    fn rhs(&self, t: f64, y: &Self::Y) -> Self::Y {
        let mut out = *y;
        self.rhs_into(t, y, &mut out);
        out
    }
    fn guard(&self, y: &Self::Y) -> f64 {
        self.model.guard_on(&y.q, self.stance)
    }
    fn guard_rate(&self, y: &Self::Y, y_dot: &Self::Y) -> f64 {
        self.model.guard_rate_on(&y.q, &y_dot.q, self.stance)
    }
    fn check(&self, y: &Self::Y) -> Option<crate::hybrid::FallReason> {
        self.model.check_swing(&y.q)
    }
    fn breakpoints(&self) -> &[f64] {
        self.model.breakpoints()
    }
}

impl<M> ReturnMap<'_, M> {
    /// One step with `A = ∂P/∂x`, `B = ∂P/∂u` and `C = ∂P/∂θ` (module
    /// docs); the Jacobians are `None` unless the step is a regular
    /// touchdown. For one-phase models (the compass gait): a parametric
    /// model's phases would need `∂R_i/∂θ`, which the trait does not ask
    /// for.
    #[allow(clippy::type_complexity)]
    pub fn linearize_params<const NQ: usize, const NX: usize, const NU: usize, const NP: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (StepOutcome<NQ, NX>, Option<ParamJacobians<NX, NU, NP>>)
    where
        M: ParametricModel<NQ, NX, NU, NP>,
    {
        self.params_pass::<NQ, NX, NU, NP, NU>(x, u, |start, s| start.full(s))
    }

    /// [`ReturnMap::linearize_params`] without `B`: `(A, C)`, the same bits,
    /// for a quarter less work (the estimator's pass, which reads no `B`).
    #[allow(clippy::type_complexity)]
    pub(crate) fn linearize_state_params<
        const NQ: usize,
        const NX: usize,
        const NU: usize,
        const NP: usize,
    >(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (
        StepOutcome<NQ, NX>,
        Option<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NP>)>,
    )
    where
        M: ParametricModel<NQ, NX, NU, NP>,
    {
        // `S_x`, `S_θ` as `Start::full` forms them; `B`, from a zero `S_u`,
        // is dropped (`A` and `C` do not read it).
        let (outcome, jacobians) = self.params_pass::<NQ, NX, NU, NP, 0>(x, u, |start, s| {
            (
                s.phi * start.s_x,
                SMatrix::zeros(),
                s.phi * start.s_p + s.w_p,
            )
        });
        (outcome, jacobians.map(|j| (j.a, j.c)))
    }

    /// The pass carrying `NV` control columns; `full` gives `(S_x, S_u, S_θ)`
    /// at the touchdown from the start and the transition.
    #[allow(clippy::type_complexity)]
    fn params_pass<
        const NQ: usize,
        const NX: usize,
        const NU: usize,
        const NP: usize,
        const NV: usize,
    >(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        full: impl Fn(
            &Start<NQ, NX, NU, NP>,
            &Transition<NQ, NV, NP>,
        ) -> (
            SMatrix<f64, NQ, NX>,
            SMatrix<f64, NQ, NU>,
            SMatrix<f64, NQ, NP>,
        ),
    ) -> (StepOutcome<NQ, NX>, Option<ParamJacobians<NX, NU, NP>>)
    where
        M: ParametricModel<NQ, NX, NU, NP>,
    {
        let model = self.model;
        let q_minus = model.lift(x);
        let (m_q, m_u) = model.reset_jacobians(&q_minus, u);
        let q_plus = model.reset(&q_minus, u);
        let start = Start {
            s_x: m_q * model.lift_jacobian(x),
            s_u: m_u,
            s_p: model.initial_param_sensitivity(x, u),
        };
        let stance = model.stance_foothold_lifted(x, &q_minus);
        let problem = Variational::<M, NQ, NX, NU, NP, NV> {
            model,
            u: *u,
            stance,
        };
        let y0 = Sensitivity {
            q: q_plus,
            s: Transition::identity(M::RESET_CONTROLS),
        };
        let ending = integrate::integrate(&problem, y0, &self.settings, None);
        let jacobians = match &ending {
            Ending::Event { y, y_dot, .. } => {
                // On uneven ground `A` and `B` include the heights (as in
                // the planner's pass); `C` does not yet: the terrain's
                // dependence on γ and l through the lift and the guard is
                // left out (docs/model.md, "Uneven ground").
                let (s_x, s_u, s_p) = full(&start, &y.s);
                let (q, q_dot) = (y.q, y_dot.q);
                let (ab, event, d_q) =
                    touchdown_jacobians(model, 0, x, stance, &q, &q_dot, &s_x, &s_u);
                let dt_dp = -(event.grad.transpose() * s_p
                    + model.guard_param_gradient(&q).transpose())
                    / event.rate;
                Some(ParamJacobians {
                    a: ab.a,
                    b: ab.b,
                    c: d_q * (s_p + q_dot * dt_dp) + model.project_param_jacobian(&q, x),
                })
            }
            _ => None,
        };
        let outcome = self.finish_after::<NQ, NX, NU, _>(x, &q_minus, q_plus, ending, 0);
        let jacobians = if outcome.impact().is_some() {
            jacobians
        } else {
            None
        };
        (outcome, jacobians)
    }
}

#[cfg(test)]
mod tests {
    use crate::gait::Walker;
    use crate::integrate::Settings;
    use crate::models::compass_gait::{Controls, Section};
    use crate::return_map::ReturnMap;

    /// The estimator's pass, without `B`'s columns, gives the full pass's
    /// `A` and `C` to the bit (whose central-difference twins are in
    /// `tests/param_sensitivity.rs`), at the gait and off it with controls.
    #[test]
    fn the_pass_without_control_columns_gives_the_full_passs_a_and_c() {
        let w = Walker::default_walker().unwrap();
        let x0 = w.gait().section;
        let x1 = Section::new(x0[0] + 0.01, x0[1] - 0.05, x0[2] + 0.1, 0.3);
        let u1 = Controls::from([0.2, 0.4, 15.0, -8.0, 2.0, -1.0]);
        let map = ReturnMap::new(w.model(), Settings::accurate());
        for (x, u) in [(x0, Controls::zeros()), (x1, u1)] {
            let full = map.linearize_params::<4, 4, 6, 5>(&x, &u).1.unwrap();
            let (a, c) = map.linearize_state_params::<4, 4, 6, 5>(&x, &u).1.unwrap();
            assert_eq!(a, full.a);
            assert_eq!(c, full.c);
        }
    }
}
