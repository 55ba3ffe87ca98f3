//! The simulated robot — the sole owner of the true parameters. It may
//! differ from the controller's model (mismatch) and is integrated
//! accurately; the controller only ever sees what the sensors measure.
//!
//! Symbols: `x` section state, `q` full state, `u` controls (module
//! [`super`]); `τ` hip torque [N·m]; `∫ τ² dt` [N²·m²·s].

use super::disturbance::Push;
use crate::error::Error;
use crate::gait::Walker;
use crate::hybrid::HybridModel;
use crate::integrate::{Settings, StepRecord};
use crate::models::compass_gait::{CompassGait, ControlBounds, Controls, Params, Section, State};
use crate::return_map::{ReturnMap, StepOutcome, Swinging};

/// The simulated robot: its own parameters (mismatch), the planner's PD
/// reference (the controller's), accurate integration.
#[derive(Clone, Debug)]
pub struct Plant {
    model: CompassGait,
    settings: Settings,
}

/// One simulated plant step.
#[derive(Clone, Debug)]
pub struct PlantStep {
    /// How it ended (a fall is a value).
    pub outcome: StepOutcome<4, 4>,
    /// Full state just after the impact that started the step.
    pub q_plus: State,
    /// Time after the impact at which a push was applied [s], if one was.
    pub push_time: Option<f64>,
    /// `∫ τ² dt` over the swing [N²·m²·s] (Simpson on every integrator step).
    pub torque_sq: f64,
}

impl Plant {
    /// A plant with parameters `params` tracking the PD reference of
    /// `controller` (the planner's walker), integrated with `settings`.
    pub fn new(
        params: Params,
        bounds: ControlBounds,
        controller: &Walker,
        settings: Settings,
    ) -> Result<Plant, Error> {
        let model = CompassGait::new(params, bounds)?
            .with_reference(controller.model().reference().clone());
        // Reuse the walker's validation of integrator settings.
        controller.with_settings(settings)?;
        Ok(Plant { model, settings })
    }

    /// The same robot on the ground `h(s)` it really walks on (`None`: the
    /// nominal ramp).
    pub fn with_heights(mut self, heights: Option<crate::terrain::Heights>) -> Plant {
        self.model = self.model.with_heights(heights);
        self
    }

    /// Track the controller's new PD reference from the next step on (the
    /// reference is the controller's command, not a property of the robot).
    pub fn set_reference(&mut self, reference: &crate::reference::Reference<4>) {
        self.model = self.model.clone().with_reference(reference.clone());
    }

    /// The plant's model.
    pub fn model(&self) -> &CompassGait {
        &self.model
    }

    fn map(&self) -> ReturnMap<'_, CompassGait> {
        ReturnMap::new(&self.model, self.settings)
    }

    /// One step from `x` with `u`, a push if given; every accepted
    /// integrator step is pushed to `records` (cleared first).
    pub fn step(
        &self,
        x: &Section,
        u: &Controls,
        push: Option<&Push>,
        records: &mut Vec<StepRecord<State>>,
    ) -> PlantStep {
        records.clear();
        let q_plus = self.model.reset(&self.model.lift(x), u);
        let map = self.map();
        let mut observe = |r: &StepRecord<State>| records.push(*r);
        let t_pause = push.map_or(f64::INFINITY, |p| p.time);
        let mut push_time = None;
        let outcome = match map.swing::<4, 4, 6>(x, 0.0, &q_plus, u, t_pause, Some(&mut observe)) {
            Swinging::Ended(o) => o,
            Swinging::Paused { time, q } => {
                let p = push.map_or([0.0, 0.0], |p| [p.impulse, p.vertical]);
                let q_pushed = self.model.hip_impulse(&q, p);
                push_time = Some(time);
                match map.swing::<4, 4, 6>(x, time, &q_pushed, u, f64::INFINITY, Some(&mut observe))
                {
                    Swinging::Ended(o) => o,
                    Swinging::Paused { time, q } => StepOutcome::NoImpact { time, q },
                }
            }
        };
        let outcome = match outcome {
            StepOutcome::Impact(mut s) => {
                s.q_plus = q_plus;
                StepOutcome::Impact(s)
            }
            o => o,
        };
        let torque_sq = self.torque_sq(records, u, None);
        PlantStep {
            outcome,
            q_plus,
            push_time,
            torque_sq,
        }
    }

    /// `∫ τ² dt` over `records` (Simpson on every integrator step), with the
    /// controls `u` up to record `switch.0` and `switch.1` from it on.
    fn torque_sq(
        &self,
        records: &[StepRecord<State>],
        u: &Controls,
        switch: Option<(usize, Controls)>,
    ) -> f64 {
        records
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let u = match &switch {
                    Some((from, u_new)) if i >= *from => u_new,
                    _ => u,
                };
                let h = r.t1 - r.t0;
                let ym = r.interpolate(0.5);
                let f = |t: f64, y: &State| self.model.hip_torque(t, y, u).powi(2);
                h / 6.0 * (f(r.t0, &r.y0) + 4.0 * f(r.t0 + 0.5 * h, &ym) + f(r.t1, &r.y1))
            })
            .sum()
    }

    /// One step from `x` with `u` and the push `push`, with a controller
    /// that reacts within the step: the swing pauses at the push (the
    /// impulse is applied), then again `delay` [s] later, where `react` gets
    /// the time after the impact [s] and the true full state and returns
    /// the controls for the rest of the swing (only the gains matter: the
    /// impulses of the step were applied at its impact). A swing that ends
    /// before either pause ends as without it. [`PlantStep::torque_sq`] uses
    /// each part's gains.
    pub fn step_reacting(
        &self,
        x: &Section,
        u: &Controls,
        push: &Push,
        delay: f64,
        react: &mut dyn FnMut(f64, &State) -> Controls,
        records: &mut Vec<StepRecord<State>>,
    ) -> PlantStep {
        records.clear();
        let q_plus = self.model.reset(&self.model.lift(x), u);
        let map = self.map();
        let mut u_now = *u;
        let mut switch = None;
        let mut push_time = None;
        let (mut t, mut q) = (0.0, q_plus);
        let outcome = loop {
            let t_pause = match push_time {
                None => push.time,
                Some(tp) if switch.is_none() => tp + delay,
                Some(_) => f64::INFINITY,
            };
            let swung = {
                let mut observe = |r: &StepRecord<State>| records.push(*r);
                map.swing::<4, 4, 6>(x, t, &q, &u_now, t_pause, Some(&mut observe))
            };
            match swung {
                Swinging::Ended(o) => break o,
                Swinging::Paused { time, q: qp } if t_pause.is_finite() => {
                    t = time;
                    if push_time.is_none() {
                        q = self.model.hip_impulse(&qp, [push.impulse, push.vertical]);
                        push_time = Some(time);
                    } else {
                        q = qp;
                        let new = react(time, &qp);
                        let mut u_new = u_now;
                        for i in 2..6 {
                            u_new[i] = new[i];
                        }
                        switch = Some((records.len(), u_new));
                        u_now = u_new;
                    }
                }
                Swinging::Paused { time, q } => break StepOutcome::NoImpact { time, q },
            }
        };
        let outcome = match outcome {
            StepOutcome::Impact(mut s) => {
                s.q_plus = q_plus;
                StepOutcome::Impact(s)
            }
            o => o,
        };
        let torque_sq = self.torque_sq(records, u, switch);
        PlantStep {
            outcome,
            q_plus,
            push_time,
            torque_sq,
        }
    }
}
