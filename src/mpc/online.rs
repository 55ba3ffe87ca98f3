//! A controller driven touchdown by touchdown from outside the walk loop: the
//! caller's own simulator or robot stands where [`super::walk`]'s plant does.
//! Steps 3–5 of the loop (`docs/mpc.md`): the view of the terrain, the
//! decision, and the in-step reaction to a push the caller detected.
//!
//! Symbols: `x` measured section state, `q` measured full state, `u`
//! controls, `t` time after the step's impact [s] (module [`super`]).

use super::controller::{Controller, Decision, Reaction};
use super::ground::Ground;
use super::run::{ControllerKind, view_centre};
use super::settings::MpcSettings;
use crate::error::Error;
use crate::gait::Walker;
use crate::models::compass_gait::{Controls, Section, State};

/// A controller driven touchdown by touchdown from outside — the caller's own
/// simulator or robot, in place of [`super::walk`]'s plant: at touchdown `n` it gets
/// the measured section state and decides with the view of `ground` that
/// [`super::walk`] would give it. The robot's hip tracks [`Online::reference`]
/// during the step with the decided gains (`τ = −[kp1 kp2 kd1 kd2]·(q − qᵈ(t))`,
/// [`Online::hip_torque`]) and takes the toe impulses at the touchdown. Pushes
/// are the caller's: when the robot detects one, [`Online::react`] gives the
/// gains for the rest of the swing (for a controller that reacts within a
/// step).
///
/// ```
/// use stepwise::mpc::{ControllerKind, Online};
/// use stepwise::scenario::Scenario;
///
/// let sc = Scenario::default_scenario()?;
/// let (walker, settings) = (sc.setup.walker.clone(), &sc.setup.settings);
/// let mut controller = Online::new(walker, settings, sc.ground.clone(), &ControllerKind::Unified)?;
/// // Your robot or simulator; here the library's plant stands in for it.
/// let (mut plant, mut x, mut records) = (sc.setup.plant.clone(), sc.setup.x0, Vec::new());
/// for n in 0..3 {
///     let decision = controller.decide(n, &x)?; // x: the measured state at touchdown n
///     plant.set_reference(controller.reference());
///     let step = plant.step(&x, &decision.u, None, &mut records);
///     x = step.outcome.impact().expect("a touchdown").x_next;
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Online<G: Ground> {
    controller: Box<dyn Controller>,
    walker: Walker,
    ground: G,
    /// The touchdown last decided at and the centre of its view.
    decided: Option<(usize, f64)>,
}

impl<G: Ground> Online<G> {
    /// The controller of `kind`, planning with `walker` over `ground`.
    pub fn new(
        walker: Walker,
        settings: &MpcSettings,
        ground: G,
        kind: &ControllerKind,
    ) -> Result<Online<G>, Error> {
        settings.validate()?;
        Ok(Online {
            controller: kind.build(&walker, settings)?,
            walker,
            ground,
            decided: None,
        })
    }

    /// The controls for the step that starts at touchdown `n` (which sets the
    /// map's timed updates) from the measured section state `x`.
    pub fn decide(&mut self, n: usize, x: &Section) -> Result<Decision, Error> {
        let centre = view_centre(self.controller.as_ref(), &self.walker, x);
        self.decided = Some((n, centre));
        self.controller.decide(x, &self.ground.view(n, centre))
    }

    /// A push was detected in the step last decided: `t` [s] after its impact
    /// the measured full state is `q`. The controls for the rest of the swing
    /// (same impulses, new gains), or `None` to keep the step's (and for a
    /// controller that does not react within a step).
    pub fn react(&mut self, t: f64, q: &State) -> Result<Option<Reaction>, Error> {
        let Some((n, centre)) = self.decided else {
            return Err(Error::InvalidParameter {
                field: "t",
                value: t,
                reason: "no step was decided to react within",
            });
        };
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::InvalidParameter {
                field: "t",
                value: t,
                reason: "must be a finite time >= 0 after the impact",
            });
        }
        if !self.controller.reacts_within_step() {
            return Ok(None);
        }
        self.controller.react(t, q, &self.ground.view(n, centre))
    }

    /// The PD reference `qᵈ(t)` the hip tracks in the coming step (the
    /// controller's, which an estimating controller re-finds, else the
    /// set-up walker's).
    pub fn reference(&self) -> &crate::reference::Reference<4> {
        self.controller
            .reference()
            .map_or_else(|| self.walker.model().reference(), |(_, r)| r)
    }

    /// The hip torque of the decided gains `u` at time `t` [s] after the
    /// impact, in full state `q` [N·m].
    pub fn hip_torque(&self, t: f64, q: &State, u: &Controls) -> f64 {
        crate::models::compass_gait::pd_torque(&self.reference().eval(t), q, u)
    }

    /// The controller's name (`unified`, …).
    pub fn name(&self) -> &'static str {
        self.controller.name()
    }
}
