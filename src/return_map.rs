//! The step-to-step return map `x[n+1] = P(x[n], u[n])` (paper eq. 7).
//!
//! `x` is the section state just before a touchdown, `u` the once-per-step
//! controls. One step lifts `x` to the full state (`D⁻¹`), applies the impact
//! with impulses (`M`), integrates the controlled swing until the guard
//! fires, and projects the touchdown state back (`D`). The outcome is a
//! value: a regular touchdown, a fall (with where and why), or no touchdown
//! within the time limit.
//!
//! A model with several phases per step ([`HybridModel::phase_count`]) is
//! integrated phase after phase: each phase to its guard, its end checked,
//! its transition applied, the next phase continued from the same time.
//! With one phase this is exactly the one-phase step (the loop over the
//! intermediate phases is empty).
//!
//! Symbols: `q_minus` full state just before the next touchdown (the section
//! after the last phase), `q_plus` just after this step's impact, `time` the
//! step's duration [s], all phases together.

use crate::hybrid::{FallReason, HybridModel, Real};
use crate::integrate::{self, Ending, Observer, OdeState, Problem, Settings, StepRecord, Watcher};
use nalgebra::{SMatrix, SVector};
use num_dual::DualStruct;

/// A completed step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step<const NQ: usize, const NX: usize> {
    /// The next section state `x[n+1]`.
    pub x_next: SVector<f64, NX>,
    /// Full state just after this step's impact.
    pub q_plus: SVector<f64, NQ>,
    /// Full state at the touchdown ending the step.
    pub q_minus: SVector<f64, NQ>,
    /// Duration of the swing [s].
    pub time: f64,
    /// Number of accepted integration steps.
    pub integrator_steps: usize,
}

/// What one step of the return map did. A fall is an outcome, not an error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepOutcome<const NQ: usize, const NX: usize> {
    /// A regular touchdown.
    Impact(Step<NQ, NX>),
    /// The walker fell at `time` [s] after the impact, in state `q`.
    Fell {
        reason: FallReason,
        time: f64,
        q: SVector<f64, NQ>,
    },
    /// No touchdown within the time or step limit.
    NoImpact { time: f64, q: SVector<f64, NQ> },
}

impl<const NQ: usize, const NX: usize> StepOutcome<NQ, NX> {
    /// The completed step, if there was one.
    pub fn impact(&self) -> Option<&Step<NQ, NX>> {
        match self {
            StepOutcome::Impact(step) => Some(step),
            _ => None,
        }
    }

    /// A short label: `impact`, `fell: <reason>` or `no_impact`.
    pub fn label(&self) -> String {
        match self {
            StepOutcome::Impact(_) => "impact".into(),
            StepOutcome::Fell { reason, .. } => format!("fell: {}", reason.describe()),
            StepOutcome::NoImpact { .. } => "no_impact".into(),
        }
    }
}

/// A swing continued with [`ReturnMap::swing`]. In `Ended`, the outcome's
/// `q_plus` is the state the swing was continued from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Swinging<const NQ: usize, const NX: usize> {
    /// Paused at `time` in state `q`.
    Paused { time: f64, q: SVector<f64, NQ> },
    /// The step ended.
    Ended(StepOutcome<NQ, NX>),
}

/// The swing phase as an initial-value problem over any scalar.
pub(crate) struct Swing<'a, M, T: Real, const NQ: usize, const NX: usize, const NU: usize> {
    pub model: &'a M,
    pub u: SVector<T, NU>,
    /// Where the stance foot stands ([`HybridModel::stance_foothold`]).
    pub stance: T,
    /// Which phase of the step is integrated.
    pub phase: usize,
}

impl<M, T, const NQ: usize, const NX: usize, const NU: usize> Problem
    for Swing<'_, M, T, NQ, NX, NU>
where
    M: HybridModel<NQ, NX, NU>,
    T: Real,
{
    type Y = SVector<T, NQ>;
    #[inline]
    fn rhs(&self, t: T, y: &Self::Y) -> Self::Y {
        self.model.flow_in(self.phase, t, y, &self.u)
    }
    fn guard(&self, y: &Self::Y) -> T {
        self.model.guard_in(self.phase, y, self.stance)
    }
    fn guard_rate(&self, y: &Self::Y, y_dot: &Self::Y) -> T {
        self.model.guard_rate_in(self.phase, y, y_dot, self.stance)
    }
    fn check(&self, y: &Self::Y) -> Option<FallReason> {
        self.model.check_in(self.phase, &y.map(|v| v.re()))
    }
    fn breakpoints(&self) -> &[f64] {
        self.model.breakpoints()
    }
}

/// Receives every accepted integration step of a step with its phase index.
pub type PhaseObserver<'a, Y> = Option<&'a mut dyn FnMut(usize, &StepRecord<Y>)>;

/// A [`PhaseObserver`] that may stop the swing: `false` ends it after that record.
type PhaseWatcher<'a, Y> = Option<&'a mut dyn FnMut(usize, &StepRecord<Y>) -> bool>;

/// The return map of a model at a given integrator accuracy.
#[derive(Clone, Copy, Debug)]
pub struct ReturnMap<'a, M> {
    pub model: &'a M,
    pub settings: Settings,
}

impl<'a, M> ReturnMap<'a, M> {
    pub fn new(model: &'a M, settings: Settings) -> Self {
        ReturnMap { model, settings }
    }

    /// One step `P(x, u)`.
    pub fn step<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        self.step_observed(x, u, None)
    }

    /// One step, reporting every accepted integration step to `observer`
    /// (for dense output of the continuous trajectory).
    pub fn step_observed<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        observer: Observer<'_, SVector<f64, NQ>>,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        match observer {
            Some(o) => self.step_core(
                x,
                &self.model.lift(x),
                u,
                Some(&mut |_, r| {
                    o(r);
                    true
                }),
            ),
            None => self.step_core(x, &self.model.lift(x), u, None),
        }
    }

    /// One step, reporting every accepted integration step with the index
    /// of the phase it belongs to ([`HybridModel::phase_count`]); a phase's
    /// last record ends at its guard, before the transition to the next.
    pub fn step_phased<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        observer: PhaseObserver<'_, SVector<f64, NQ>>,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        match observer {
            Some(o) => self.step_core(
                x,
                &self.model.lift(x),
                u,
                Some(&mut |phase, r| {
                    o(phase, r);
                    true
                }),
            ),
            None => self.step_core(x, &self.model.lift(x), u, None),
        }
    }

    /// One step whose `watcher` may stop the swing after any accepted
    /// integration step (the outcome is then [`StepOutcome::NoImpact`] there).
    pub fn step_watched<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        watcher: Watcher<'_, SVector<f64, NQ>>,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        self.step_watched_lifted(x, &self.model.lift(x), u, watcher)
    }

    /// [`ReturnMap::step_watched`] from the lift `D⁻¹(x)` the caller has
    /// (on uneven ground a Newton solve the planner's margins need too).
    pub(crate) fn step_watched_lifted<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        lifted: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
        watcher: Watcher<'_, SVector<f64, NQ>>,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        match watcher {
            Some(w) => self.step_core(x, lifted, u, Some(&mut |_, r| w(r))),
            None => self.step_core(x, lifted, u, None),
        }
    }

    /// The step of the three above: `watcher` is told each accepted
    /// integration step with its phase, and `false` stops the swing there.
    fn step_core<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        lifted: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
        mut watcher: PhaseWatcher<'_, SVector<f64, NQ>>,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        // One lift per step (on uneven ground a Newton solve): the reset, the
        // stance foot and the projection all take it.
        let q_plus = self.model.reset(lifted, u);
        let stance = self.model.stance_foothold_lifted(x, lifted);
        let last = self.model.phase_count() - 1;
        let mut phase_from = |phase: usize, t: f64, q: SVector<f64, NQ>| {
            let swing = Swing::<M, f64, NQ, NX, NU> {
                model: self.model,
                u: *u,
                stance,
                phase,
            };
            let settings = &self.settings;
            match watcher.as_mut() {
                Some(w) => {
                    let mut in_phase = |r: &StepRecord<SVector<f64, NQ>>| w(phase, r);
                    integrate::integrate_span_watched(
                        &swing,
                        t,
                        q,
                        f64::INFINITY,
                        settings,
                        Some(&mut in_phase),
                    )
                }
                None => {
                    integrate::integrate_span_watched(&swing, t, q, f64::INFINITY, settings, None)
                }
            }
        };
        let (mut t, mut q, mut steps_before) = (0.0, q_plus, 0);
        for phase in 0..last {
            match phase_from(phase, t, q) {
                Ending::Event {
                    t: tc, y, steps, ..
                } => {
                    if let Some(reason) = self.model.check_end_of(phase, &y, stance) {
                        return StepOutcome::Fell {
                            reason,
                            time: tc,
                            q: y,
                        };
                    }
                    q = self.model.transition(phase, &y, u);
                    t = tc;
                    steps_before += steps;
                }
                ending => return self.finish_after(x, lifted, q_plus, ending, 0),
            }
        }
        let ending = phase_from(last, t, q);
        self.finish_after(x, lifted, q_plus, ending, steps_before)
    }

    /// Continue a swing from `(t0, q)` (time since the impact) with gains
    /// `u` until the touchdown, a fall, the limits, or `t_pause` — for a plant
    /// that disturbs the walker mid-swing. `x` is the section state the step
    /// started from (it carries the foothold).
    /// Only for one-phase models: a model with several phases is
    /// continued within its last phase.
    pub fn swing<const NQ: usize, const NX: usize, const NU: usize>(
        &self,
        x: &SVector<f64, NX>,
        t0: f64,
        q: &SVector<f64, NQ>,
        u: &SVector<f64, NU>,
        t_pause: f64,
        observer: Observer<'_, SVector<f64, NQ>>,
    ) -> Swinging<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
    {
        let lifted = self.model.lift(x);
        let swing = Swing::<M, f64, NQ, NX, NU> {
            model: self.model,
            u: *u,
            stance: self.model.stance_foothold_lifted(x, &lifted),
            phase: self.model.phase_count() - 1,
        };
        match integrate::integrate_span(&swing, t0, *q, t_pause, &self.settings, observer) {
            Ending::Paused { t, y, .. } => Swinging::Paused { time: t, q: y },
            ending => {
                Swinging::Ended(self.finish_after::<NQ, NX, NU, _>(x, &lifted, *q, ending, 0))
            }
        }
    }

    /// The step's outcome from how its last phase ended, after
    /// `steps_before` accepted steps in the phases before it; `lifted` is
    /// `lift(x)`.
    pub(crate) fn finish_after<const NQ: usize, const NX: usize, const NU: usize, Y>(
        &self,
        x: &SVector<f64, NX>,
        lifted: &SVector<f64, NQ>,
        q_plus: SVector<f64, NQ>,
        ending: Ending<Y>,
        steps_before: usize,
    ) -> StepOutcome<NQ, NX>
    where
        M: HybridModel<NQ, NX, NU>,
        Y: OdeState + Primary<NQ>,
    {
        match ending {
            Ending::Event { t, y, steps, .. } => {
                let q_minus = y.primary();
                let stance = self.model.stance_foothold_lifted(x, lifted);
                let last = self.model.phase_count() - 1;
                if let Some(reason) = self.model.check_end_of(last, &q_minus, stance) {
                    return StepOutcome::Fell {
                        reason,
                        time: t.re(),
                        q: q_minus,
                    };
                }
                StepOutcome::Impact(Step {
                    x_next: self.model.project_lifted(&q_minus, x, lifted),
                    q_plus,
                    q_minus,
                    time: t.re(),
                    integrator_steps: steps_before + steps,
                })
            }
            Ending::Fell { t, y, reason } => StepOutcome::Fell {
                reason,
                time: t,
                q: y.primary(),
            },
            // A diverged swing (the state left the finite numbers) found no
            // touchdown either: it is reported as what happened, no impact.
            Ending::NoEvent { t, y, .. }
            | Ending::Paused { t, y, .. }
            | Ending::Diverged { t, y, .. } => StepOutcome::NoImpact {
                time: t,
                q: y.primary(),
            },
        }
    }
}

/// The full state (real part) carried by an integrator state.
pub(crate) trait Primary<const NQ: usize> {
    fn primary(&self) -> SVector<f64, NQ>;
}

impl<T: Real, const NQ: usize> Primary<NQ> for SVector<T, NQ> {
    fn primary(&self) -> SVector<f64, NQ> {
        self.map(|v| v.re())
    }
}

/// Jacobians of one step of the return map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jacobians<const NX: usize, const NU: usize> {
    /// `∂P/∂x`.
    pub a: SMatrix<f64, NX, NX>,
    /// `∂P/∂u`.
    pub b: SMatrix<f64, NX, NU>,
}
