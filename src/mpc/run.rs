//! The walk loop: at every touchdown the sensors measure the plant, the
//! controller decides from what it measures and sees, the plant takes the
//! step (pausing for a push, and for the controller's reaction to it), and
//! the step goes into the log. A fall of the plant ends the walk and is a
//! [`WalkOutcome::Fell`], never an error.

use super::baselines::{FootholdsFirstIlqr, UnifiedH1};
use super::controller::{Controller, Decision, Passive, Reaction};
use super::disturbance::{Disturbances, Push, Sensors};
use super::footholds_first::{FootholdsFirst, FootholdsFirstSettings};
use super::ground::Ground;
use super::log::{Event, EventKind, Sample, StepLog, Walk, WalkOutcome, deviation};
use super::plant::{Plant, PlantStep};
use super::settings::MpcSettings;
use super::unified::Unified;
use crate::cost::FootholdCost;
use crate::error::Error;
use crate::gait::Walker;
use crate::hybrid::HybridModel;
use crate::integrate::{Settings, StepRecord};
use crate::models::compass_gait::{Controls, Section, State};
use crate::return_map::StepOutcome;

/// The controllers compared by `stepwise walk --compare`.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerKind {
    /// The paper's: iLQR over footsteps chooses footholds, motion and gains
    /// together, replanned every step.
    Unified,
    /// `u = 0`.
    Passive,
    /// Footholds by a discrete search, then a fixed one-step LQR tracker
    /// ([`FootholdsFirst`]): `footholds-first-lqr`.
    FootholdsFirst(FootholdsFirstSettings),
    /// Footholds by the same search, tracked by the unified controller's
    /// box-iLQR over the same horizon ([`FootholdsFirstIlqr`]):
    /// `footholds-first`, the default hierarchical comparison.
    FootholdsFirstIlqr(FootholdsFirstSettings),
    /// The unified controller with a one-step horizon ([`UnifiedH1`]): `unified-h1`.
    UnifiedH1,
}

impl ControllerKind {
    /// `unified`, `unified-h1`, `footholds-first`, `footholds-first-lqr`, `passive`.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::Unified => "unified",
            ControllerKind::Passive => "passive",
            ControllerKind::FootholdsFirst(_) => "footholds-first-lqr",
            ControllerKind::FootholdsFirstIlqr(_) => "footholds-first",
            ControllerKind::UnifiedH1 => "unified-h1",
        }
    }

    /// Every name [`ControllerKind::from_name`] accepts.
    pub const NAMES: [&'static str; 5] = [
        "unified",
        "unified-h1",
        "footholds-first",
        "footholds-first-lqr",
        "passive",
    ];

    /// The kind called `name` (see [`ControllerKind::name`]); the
    /// footholds-first kinds with `settings`.
    pub fn from_name(name: &str, settings: FootholdsFirstSettings) -> Option<ControllerKind> {
        Some(match name {
            "unified" => ControllerKind::Unified,
            "unified-h1" => ControllerKind::UnifiedH1,
            "footholds-first" => ControllerKind::FootholdsFirstIlqr(settings),
            "footholds-first-lqr" => ControllerKind::FootholdsFirst(settings),
            "passive" => ControllerKind::Passive,
            _ => return None,
        })
    }

    /// The controller, set up for `walker` (the controller's model) and `settings`.
    pub fn build(
        &self,
        walker: &Walker,
        settings: &MpcSettings,
    ) -> Result<Box<dyn Controller>, Error> {
        Ok(match self {
            ControllerKind::Unified => Box::new(Unified::new(walker, settings)?),
            ControllerKind::Passive => Box::new(Passive),
            ControllerKind::FootholdsFirst(fs) => {
                Box::new(FootholdsFirst::new(walker, settings, fs)?)
            }
            ControllerKind::FootholdsFirstIlqr(fs) => {
                Box::new(FootholdsFirstIlqr::new(walker, settings, fs)?)
            }
            ControllerKind::UnifiedH1 => Box::new(UnifiedH1::new(walker, settings)?),
        })
    }
}

/// Everything a walk needs besides the ground and the controller.
#[derive(Clone, Debug)]
pub struct WalkSetup {
    /// The planner's walker (model, passive gait, PD reference).
    pub walker: Walker,
    /// The simulated robot.
    pub plant: Plant,
    /// Initial section state (true).
    pub x0: Section,
    pub settings: MpcSettings,
    pub disturbances: Disturbances,
}

impl WalkSetup {
    /// The default walker as both model and plant (accurate), from its
    /// passive gait with the first foothold at `s = 0`, no disturbances.
    pub fn passive_start(settings: MpcSettings) -> Result<WalkSetup, Error> {
        let walker = Walker::default_walker()?;
        let plant = Plant::new(
            *walker.model().params(),
            *walker.model().bounds(),
            &walker,
            Settings::accurate(),
        )?;
        let x0 = start_state(&walker, 0.0);
        Ok(WalkSetup {
            walker,
            plant,
            x0,
            settings,
            disturbances: Disturbances::default(),
        })
    }
}

/// The passive gait's section state whose step-0 foothold lies at `s` [m].
pub fn start_state(walker: &Walker, first_foothold: f64) -> Section {
    let mut x = walker.gait().section;
    x[3] = first_foothold - walker.gait().step_length;
    x
}

/// Walk `setup.settings.steps` steps on `ground` with the controller of
/// `kind`. `Err` only for an invalid setup; a fall is [`WalkOutcome::Fell`].
/// `progress` is called after every step with the step's log.
pub fn walk<G: Ground>(
    setup: &WalkSetup,
    ground: &G,
    kind: &ControllerKind,
    progress: &mut dyn FnMut(&StepLog),
) -> Result<Walk, Error> {
    setup.settings.validate()?;
    let mut controller = kind.build(&setup.walker, &setup.settings)?;
    walk_with(setup, ground, controller.as_mut(), progress)
}

/// [`walk`] with a controller of the caller's.
pub fn walk_with<G: Ground>(
    setup: &WalkSetup,
    ground: &G,
    controller: &mut dyn Controller,
    progress: &mut dyn FnMut(&StepLog),
) -> Result<Walk, Error> {
    setup.settings.validate()?;
    setup.disturbances.validate()?;
    let mut run = Run::new(setup, ground.reveals(), controller.name());
    for n in 0..setup.settings.steps {
        run.disturb_touchdown(n);
        let x_meas = run.sensors.section(&run.x);
        let view = ground.view(n, view_centre(controller, &setup.walker, &x_meas));
        let decision = controller.decide(&x_meas, &view)?;
        if let Some((version, reference)) = controller.reference()
            && version != run.reference_version
        {
            run.plant.set_reference(reference);
            run.reference_version = version;
        }
        if !decision.footholds.is_empty() {
            run.walk.plans.push((n, decision.footholds.clone()));
        }
        let (ps, reaction) = run.step_plant(n, &decision.u, controller, &view)?;
        let outcome = ps.outcome;
        let log = run.record(n, x_meas, decision, ps, reaction, ground);
        progress(&log);
        run.walk.steps.push(log);
        if !run.advance(n, &outcome) {
            break;
        }
    }
    run.unreached();
    Ok(run.walk)
}

/// Where the controller's view of the terrain is centred at a touchdown: the
/// stance foot of the coming step as the controller predicts it, else as the
/// set-up model does from the measured state.
pub(super) fn view_centre(controller: &dyn Controller, walker: &Walker, x_meas: &Section) -> f64 {
    controller.next_foothold(x_meas).unwrap_or_else(|| {
        let model = walker.model();
        x_meas[3] + model.step_length(&model.lift(x_meas))
    })
}

/// The state of a walk in progress.
struct Run<'a> {
    setup: &'a WalkSetup,
    reveals: Vec<(usize, String)>,
    sensors: Sensors,
    /// The integrator records of the step being taken (reused).
    records: Vec<StepRecord<State>>,
    /// The robot, tracking the controller's PD reference of version
    /// `reference_version` (0: the one it was built with).
    plant: Plant,
    reference_version: u64,
    /// True section state at the coming touchdown, and the time [s].
    x: Section,
    t: f64,
    walk: Walk,
}

impl<'a> Run<'a> {
    fn new(setup: &'a WalkSetup, reveals: Vec<(usize, String)>, controller: &str) -> Run<'a> {
        let steps = setup.settings.steps;
        Run {
            setup,
            reveals,
            sensors: Sensors::new(setup.disturbances.noise),
            records: Vec::with_capacity(4096),
            plant: setup.plant.clone(),
            reference_version: 0,
            x: setup.x0,
            t: 0.0,
            walk: Walk {
                controller: controller.to_string(),
                outcome: WalkOutcome::Completed { steps },
                steps: Vec::with_capacity(steps),
                samples: Vec::new(),
                plans: Vec::with_capacity(steps),
                events: Vec::new(),
                x_final: setup.x0,
                x_ref: setup.walker.gait().section,
            },
        }
    }

    fn event(&mut self, step: usize, t: f64, kind: EventKind, magnitude: f64, label: String) {
        self.walk.events.push(Event {
            step,
            t,
            kind,
            magnitude,
            label,
        });
    }

    /// After a walk that took every step: each push and slip scheduled at
    /// a step the walk never reached (`step ≥ steps`) is said, not dropped
    /// ([`EventKind::PushMissed`], [`EventKind::SlipMissed`], at the walk's
    /// end). After a fall, the steps after it are not reached by design.
    fn unreached(&mut self) {
        if matches!(self.walk.outcome, WalkOutcome::Fell { .. }) {
            return;
        }
        let d: &Disturbances = &self.setup.disturbances;
        let steps = self.setup.settings.steps;
        let t = self.t;
        let missed: Vec<_> = d
            .pushes
            .iter()
            .filter(|p| p.step >= steps)
            .map(|p| {
                let what = format!("push {:+.2} N·s", p.impulse);
                (p.step, EventKind::PushMissed, p.impulse, what)
            })
            .chain(d.slips.iter().filter(|sl| sl.step >= steps).map(|sl| {
                let what = format!("slip {:+.3} m", sl.distance);
                (sl.step, EventKind::SlipMissed, sl.distance, what)
            }))
            .collect();
        for (step, kind, magnitude, what) in missed {
            let label = format!(
                "{what} at step {step} not applied: the walk has {steps} steps (0..={})",
                steps - 1
            );
            self.event(step, t, kind, magnitude, label);
        }
    }

    /// At the touchdown starting step `n`: the stance toe slips, and the
    /// controller may learn of new terrain.
    fn disturb_touchdown(&mut self, n: usize) {
        let d: &Disturbances = &self.setup.disturbances;
        for slip in d.slips_at(n) {
            self.x[3] += slip.distance;
            let label = format!("slip {:+.3} m", slip.distance);
            self.event(n, self.t, EventKind::Slip, slip.distance, label);
        }
        let revealed: Vec<String> = self
            .reveals
            .iter()
            .filter(|(k, _)| *k == n)
            .map(|(_, l)| l.clone())
            .collect();
        for label in revealed {
            self.event(n, self.t, EventKind::Obstacle, 1.0, label);
        }
    }

    /// The next foothold from what the controller measured and the model it
    /// was set up with (the centre of its view unless the controller has a
    /// newer model of its own, [`Controller::next_foothold`]).
    /// The plant takes step `n` with `u`; a push during it pauses the swing,
    /// and a controller that reacts within the step gets the measured state
    /// after the detection delay.
    fn step_plant(
        &mut self,
        n: usize,
        u: &Controls,
        controller: &mut dyn Controller,
        view: &dyn FootholdCost,
    ) -> Result<(PlantStep, Option<Reaction>), Error> {
        let setup = self.setup;
        let plant = &self.plant;
        let push: Option<&Push> = setup.disturbances.push_at(n);
        let mut reaction: Option<Result<Option<Reaction>, Error>> = None;
        let ps = match push {
            Some(p) if controller.reacts_within_step() => {
                let sensors = &mut self.sensors;
                let mut react = |time: f64, q: &State| {
                    let r = controller.react(time, &sensors.full(q), view);
                    let applied = match &r {
                        Ok(Some(r)) => r.u,
                        _ => *u,
                    };
                    reaction = Some(r);
                    applied
                };
                let delay = setup.settings.reaction.detection_delay;
                plant.step_reacting(&self.x, u, p, delay, &mut react, &mut self.records)
            }
            _ => plant.step(&self.x, u, push, &mut self.records),
        };
        let reaction = reaction.transpose()?.flatten();
        match (push, ps.push_time) {
            (Some(p), Some(tp)) => {
                let label = format!("push {:+.2} N·s", p.impulse);
                self.event(n, self.t + tp, EventKind::Push, p.impulse, label);
            }
            // Said, not dropped: a push timed after the step's end never acts.
            (Some(p), None) => {
                let end = match &ps.outcome {
                    StepOutcome::Impact(s) => s.time,
                    StepOutcome::Fell { time, .. } | StepOutcome::NoImpact { time, .. } => *time,
                };
                let label = format!(
                    "push {:+.2} N·s at {} s not applied: the step ended at {end:.3} s",
                    p.impulse, p.time
                );
                self.event(n, self.t + end, EventKind::PushMissed, p.impulse, label);
            }
            (None, _) => {}
        }
        if let Some(r) = reaction.as_ref().filter(|r| r.changed()) {
            let label = format!(
                "in-step reaction: kp1 {:.1}, kp2 {:.1} N·m/rad, kd1 {:.1}, kd2 {:.1} N·m·s/rad",
                r.u[2], r.u[3], r.u[4], r.u[5]
            );
            self.event(n, self.t + r.time, EventKind::Reaction, 0.0, label);
        }
        Ok((ps, reaction))
    }

    /// Log step `n`: its trajectory samples and its [`StepLog`].
    fn record<G: Ground>(
        &mut self,
        n: usize,
        x_meas: Section,
        decision: Decision,
        ps: PlantStep,
        reaction: Option<Reaction>,
        ground: &G,
    ) -> StepLog {
        let model = self.setup.plant.model();
        let (x, x_ref) = (self.x, self.walk.x_ref);
        let q_minus = model.lift(&x);
        let foothold = x[3] + model.step_length(&q_minus);
        let energy = model.energy(&q_minus, x[3]);
        let mut x_ref_here = x_ref;
        x_ref_here[3] = x[3];
        let energy_ref = model.energy(&model.lift(&x_ref_here), x[3]);
        let (duration, end_q) = match &ps.outcome {
            StepOutcome::Impact(st) => (st.time, st.q_minus),
            StepOutcome::Fell { time, q, .. } | StepOutcome::NoImpact { time, q } => (*time, *q),
        };
        self.sample(n, foothold, &ps.q_plus, duration, &end_q);
        StepLog {
            step: n,
            t_start: self.t,
            duration,
            x,
            x_measured: x_meas,
            u: decision.u,
            u_planned: decision.u_planned,
            foothold,
            foothold_cost: ground.cost(foothold),
            energy,
            energy_deviation: energy - energy_ref,
            deviation: deviation(&x, &x_ref),
            torque_sq: ps.torque_sq,
            outcome: ps.outcome.label(),
            replan: decision.replan,
            reaction,
        }
    }

    /// Trajectory samples of step `n`: the exact post-impact frame, the
    /// fixed-rate grid, the exact end.
    fn sample(&mut self, n: usize, stance_toe: f64, q_plus: &State, duration: f64, end_q: &State) {
        let t = self.t;
        let samples = &mut self.walk.samples;
        let frame = |t, q| Sample {
            t,
            step: n,
            stance_toe,
            q,
        };
        samples.push(frame(t, *q_plus));
        let dt_frame = 1.0 / self.setup.settings.frame_rate;
        let mut next_grid = ((t / dt_frame).floor() + 1.0) * dt_frame;
        for r in &self.records {
            while next_grid < t + r.t1 {
                let local = next_grid - t;
                if local > r.t0 {
                    let sfrac = ((local - r.t0) / (r.t1 - r.t0)).clamp(0.0, 1.0);
                    samples.push(frame(next_grid, r.interpolate(sfrac)));
                }
                next_grid += dt_frame;
            }
        }
        samples.push(frame(t + duration, *end_q));
    }

    /// Move on to the next touchdown; `false` after a fall.
    fn advance(&mut self, n: usize, outcome: &StepOutcome<4, 4>) -> bool {
        let fell = |reason: String, time: f64| WalkOutcome::Fell {
            step: n,
            time,
            reason,
        };
        match outcome {
            StepOutcome::Impact(st) => {
                self.x = st.x_next;
                self.t += st.time;
                self.walk.x_final = self.x;
                true
            }
            StepOutcome::Fell { reason, time, .. } => {
                self.walk.outcome = fell(reason.describe().to_string(), self.t + time);
                false
            }
            StepOutcome::NoImpact { time, .. } => {
                let reason = "no touchdown within the time limit".to_string();
                self.walk.outcome = fell(reason, self.t + time);
                false
            }
        }
    }
}
