//! The walker as an iLQR [`Dynamics`]: the planner's model of one step,
//! `x[n+1] = P(x[n], u[n])`, with its Jacobians `A = ∂P/∂x`, `B = ∂P/∂u`.
//!
//! Symbols: `x = [θst⁻, θ̇st⁻, θ̇sw⁻, p]` the section state just before a
//! touchdown [rad, rad/s, rad/s, m], `u = [ι1, ι2, kp1, kp2, kd1, kd2]` the
//! once-per-step controls [N·s, N·s, N·m/rad, N·m/rad, N·m·s/rad, N·m·s/rad].
//!
//! [`WalkerDynamics`] owns a [`Walker`] set to the planner's integrator
//! accuracy ([`PlannerSettings::integrator`], default [`Settings::fast`],
//! ~1e-7 on the next section state) and linearises with
//! [`PlannerSettings::linearizer`] (default [`Linearizer::Analytic`], paper
//! §VI-C). Any step that does not end in a regular touchdown (a fall, no
//! touchdown in time), or whose swing comes within a hard margin of a fall
//! (`crate::viability`), is `None`, which the solver treats as a rejected
//! rollout. The viability penalty near the margins is the stage cost this
//! dynamics carries (`step_with_cost`, `linearize_with_cost`), and a
//! model-error offset `d` may be added to every step (offset-free MPC).
//! Nothing here allocates.

use crate::cost::StageExpansion;
use crate::error::Error;
use crate::gait::Walker;
use crate::ilqr::Dynamics;
use crate::integrate::Settings;
use crate::integrate::StepRecord;
use crate::linearize::Linearizer;
use crate::models::compass_gait::State;
use crate::models::compass_gait::{Controls, Section};
use crate::return_map::{StepOutcome, Swinging};
use crate::viability::{Ground, HardMargins, MarginTracker, Penalty};
use nalgebra::SMatrix;

/// How the planner simulates and linearises one step.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Integrator settings of the planner's model. Default [`Settings::fast`]
    /// (DOP853 at rtol = atol = 1e-7: next section state to ~1e-8); a
    /// partial table keeps the fast preset's values for the keys it leaves
    /// out.
    #[serde(deserialize_with = "crate::integrate::fast_preset")]
    pub integrator: Settings,
    /// Largest step of the planner's integrator on uneven ground [s]: the
    /// smaller of this and `integrator.h_max` there (the ramp keeps
    /// `integrator.h_max`). Default 0.05. DOP853 at 1e-7 takes steps of up
    /// to 0.1 s over smooth stretches of a swing, and a brief touch of the
    /// ground — the toe clipping a riser's edge as the legs pass — can lie
    /// inside one of them, so the planner accepted steps the plant fell in
    /// (measured: the unified controller walks 62 of the stairs sweeps' 86
    /// staircases instead of 46, `EXPERIMENTS.md`, "Uneven ground").
    pub ground_h_max: f64,
    /// How `A` and `B` are computed. Default [`Linearizer::Analytic`].
    pub linearizer: Linearizer,
    /// Smallest mid-stance clearance the planner accepts [rad]: a planned
    /// step whose witness `θsw − θst`, while it is the active branch of
    /// Drake's guard (the swing leg behind the slope normal), comes within
    /// this of zero is treated as a fall (`crate::viability`). Default 0.01
    /// (the passive gait has 0.083).
    pub clearance_margin: f64,
    /// Smallest forward rate of the stance leg behind the vertical the
    /// planner accepts [rad/s]: a planned step whose stance leg, while
    /// behind the vertical (`θst < 0`), rotates forwards slower than this is
    /// treated as a fall. Default 0.2 (the passive gait has 0.417).
    pub stance_speed_margin: f64,
    /// Clearance below which the planner starts paying the viability
    /// penalty [rad] (passive gait 0.083). Default 0.05; equal to
    /// `clearance_margin` turns this part off.
    pub clearance_soft_margin: f64,
    /// Slowest stance-leg speed behind the vertical below which the planner starts
    /// paying the viability penalty [rad/s] (passive gait 0.417). Default
    /// 0.35; equal to `stance_speed_margin` turns this part off.
    pub stance_speed_soft_margin: f64,
    /// Weight `w` of the viability penalty `½ w r²`, `r` = how far a margin
    /// is into its soft zone (1 at the hard margin) [–]. Default 10, a third
    /// of the terrain cost of a full-height patch in the default scenario;
    /// 0 turns the penalty off.
    pub viability_weight: f64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            integrator: Settings::fast(),
            ground_h_max: 0.05,
            linearizer: Linearizer::Analytic,
            clearance_margin: 0.01,
            stance_speed_margin: 0.2,
            clearance_soft_margin: 0.05,
            stance_speed_soft_margin: 0.35,
            viability_weight: 10.0,
        }
    }
}

impl PlannerSettings {
    /// Check the margins and the weight: each finite and in `[0, max]`
    /// (0.5 rad, 2 rad/s, 10⁶), each soft margin at least its hard one.
    /// The integrator settings are checked where the walker takes them
    /// ([`Walker::with_settings`]).
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.ground_h_max.is_finite() && self.ground_h_max > 0.0 && self.ground_h_max <= 1.0) {
            return Err(Error::InvalidParameter {
                field: "ground_h_max",
                value: self.ground_h_max,
                reason: "must be in (0, 1] s",
            });
        }
        for (field, value, max, reason) in [
            (
                "clearance_margin",
                self.clearance_margin,
                0.5,
                "must be in [0, 0.5] rad",
            ),
            (
                "stance_speed_margin",
                self.stance_speed_margin,
                2.0,
                "must be in [0, 2] rad/s",
            ),
            (
                "clearance_soft_margin",
                self.clearance_soft_margin,
                0.5,
                "must be in [0, 0.5] rad",
            ),
            (
                "stance_speed_soft_margin",
                self.stance_speed_soft_margin,
                2.0,
                "must be in [0, 2] rad/s",
            ),
            (
                "viability_weight",
                self.viability_weight,
                1e6,
                "must be in [0, 1e6]",
            ),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason,
                });
            }
        }
        for (field, value, hard, reason) in [
            (
                "clearance_soft_margin",
                self.clearance_soft_margin,
                self.clearance_margin,
                "must be at least its hard margin, clearance_margin",
            ),
            (
                "stance_speed_soft_margin",
                self.stance_speed_soft_margin,
                self.stance_speed_margin,
                "must be at least its hard margin, stance_speed_margin",
            ),
        ] {
            if value < hard {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason,
                });
            }
        }
        Ok(())
    }
}

/// The planner's model of the walker.
#[derive(Clone, Debug)]
pub struct WalkerDynamics {
    walker: Walker,
    linearizer: Linearizer,
    margins: HardMargins,
    penalty: Penalty,
    /// The margins and penalty of the settings, before any tightening.
    base: (HardMargins, Penalty),
    offset: Section,
    lower: Controls,
    upper: Controls,
}

impl WalkerDynamics {
    /// The walker with the planner's integrator settings. `Err` for invalid
    /// integrator settings.
    pub fn new(walker: &Walker, settings: &PlannerSettings) -> Result<WalkerDynamics, Error> {
        settings.validate()?;
        let mut integrator = settings.integrator;
        if walker.model().heights().is_some() {
            integrator.h_max = integrator.h_max.min(settings.ground_h_max);
        }
        let walker = walker.with_settings(integrator)?;
        let (lower, upper) = walker.model().bounds().vectors();
        let slope = walker.model().params().slope;
        let margins = HardMargins {
            slope,
            clearance: settings.clearance_margin,
            stance_speed: settings.stance_speed_margin,
        };
        let penalty = Penalty {
            weight: settings.viability_weight,
            clearance: (settings.clearance_margin, settings.clearance_soft_margin),
            stance_speed: (
                settings.stance_speed_margin,
                settings.stance_speed_soft_margin,
            ),
        };
        Ok(WalkerDynamics {
            walker,
            linearizer: settings.linearizer,
            margins,
            penalty,
            base: (margins, penalty),
            offset: Section::zeros(),
            lower,
            upper,
        })
    }

    /// Replace the planner's model (an estimated one), keeping the
    /// integrator settings, lineariser, margins and offset.
    pub fn set_walker(&mut self, walker: &Walker) -> Result<(), Error> {
        self.walker = walker.with_settings(*self.walker.settings())?;
        self.margins.slope = walker.model().params().slope;
        self.base.0.slope = self.margins.slope;
        Ok(())
    }

    /// The settings' hard margins, before any tightening: `(clearance [rad],
    /// stance_speed [rad/s])`.
    pub fn base_margins(&self) -> (f64, f64) {
        (self.base.0.clearance, self.base.0.stance_speed)
    }

    /// The amounts the margins are raised by ([`WalkerDynamics::set_tightening`]):
    /// `(clearance [rad], stance_speed [rad/s])`.
    pub fn tightening(&self) -> (f64, f64) {
        let base = &self.base.0;
        (
            self.margins.clearance - base.clearance,
            self.margins.stance_speed - base.stance_speed,
        )
    }

    /// Raise the hard and soft viability margins by `clearance` [rad] and
    /// `stance_speed` [rad/s] above their settings' values (margins for
    /// what the model does not know; `crate::estimate`). Negative or
    /// non-finite amounts are an `Err`.
    pub fn set_tightening(&mut self, clearance: f64, stance_speed: f64) -> Result<(), Error> {
        for (field, value) in [
            ("tightening.clearance", clearance),
            ("tightening.stance_speed", stance_speed),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite and >= 0",
                });
            }
        }
        let (base_margins, base_penalty) = self.base;
        self.margins.clearance = base_margins.clearance + clearance;
        self.margins.stance_speed = base_margins.stance_speed + stance_speed;
        self.penalty.clearance = (
            base_penalty.clearance.0 + clearance,
            base_penalty.clearance.1 + clearance,
        );
        self.penalty.stance_speed = (
            base_penalty.stance_speed.0 + stance_speed,
            base_penalty.stance_speed.1 + stance_speed,
        );
        Ok(())
    }

    /// The walker (planner accuracy).
    pub fn walker(&self) -> &Walker {
        &self.walker
    }

    /// The lineariser in use.
    pub fn linearizer(&self) -> Linearizer {
        self.linearizer
    }

    /// The model-error estimate `d` added to every predicted step,
    /// `x_{n+1} = P(x_n, u_n) + d` (offset-free MPC: the loop estimates `d`
    /// from its one-step prediction errors; `A` and `B` do not change).
    /// Default zero.
    pub fn offset(&self) -> &Section {
        &self.offset
    }

    /// Sets the model-error estimate (see [`offset`](Self::offset)); `Err`
    /// if a component is not finite.
    pub fn set_offset(&mut self, d: Section) -> Result<(), Error> {
        if let Some(&value) = d.iter().find(|v| !v.is_finite()) {
            return Err(Error::InvalidParameter {
                field: "offset",
                value,
                reason: "must be finite",
            });
        }
        self.offset = d;
        Ok(())
    }
}

impl WalkerDynamics {
    /// The viability penalty's weights and margins.
    pub fn penalty(&self) -> &Penalty {
        &self.penalty
    }

    /// One planned step with the margins of its swing (values only); `None`
    /// for a fall or a step within a hard margin of one.
    pub fn step_with_margins(
        &self,
        x: &Section,
        u: &Controls,
    ) -> Option<(Section, crate::viability::Margins)> {
        if !x.iter().chain(u.iter()).all(|v| v.is_finite()) {
            return None;
        }
        use crate::hybrid::HybridModel;
        let model = self.walker.model();
        let lifted = model.lift(x);
        let ground = Ground::of_lifted(model, x, &lifted, false);
        let mut tracker = MarginTracker::new(self.margins.slope).on(ground);
        // A swing that breaks a hard margin is stopped there: the margins
        // only fall, so it is rejected whatever follows (the same result for
        // less integration; a quarter of the planner's swings on rough ground).
        let hard = &self.margins;
        let mut go_on = |r: &StepRecord<State>| {
            tracker.observe(r);
            !(hard.violated(&tracker.margins()) || tracker.toe_dipped())
        };
        let outcome = self.walker.return_map().step_watched_lifted::<4, 4, 6>(
            x,
            &lifted,
            u,
            Some(&mut go_on),
        );
        let margins = tracker.margins();
        if self.margins.violated(&margins) || tracker.toe_dipped() {
            return None;
        }
        outcome.impact().map(|s| (s.x_next + self.offset, margins))
    }

    /// The rest of a planned swing from `(t, q)` (time since the impact,
    /// full state) with controls `u` through the planner's model, for a
    /// controller that re-plans within a step; `x` is the section state the
    /// step started from (it carries the foothold). The next section state
    /// (with the model-error offset) and the viability penalty of the rest of
    /// the swing, or `None` for a fall. The hard margins are not applied:
    /// after a disturbance the state is what it is, and the conservative
    /// margins reject swings the plant survives (measured: `docs/mpc.md`).
    pub fn finish_swing(
        &self,
        x: &Section,
        t: f64,
        q: &State,
        u: &Controls,
    ) -> Option<(Section, f64)> {
        let ground = Ground::of_step(self.walker.model(), x, false);
        let mut tracker = MarginTracker::new(self.margins.slope).on(ground);
        let mut observe = |r: &StepRecord<State>| tracker.observe(r);
        let out = self.walker.return_map().swing::<4, 4, 6>(
            x,
            t,
            q,
            u,
            f64::INFINITY,
            Some(&mut observe),
        );
        match out {
            Swinging::Ended(StepOutcome::Impact(s)) => Some((
                s.x_next + self.offset,
                self.penalty.value(&tracker.margins()),
            )),
            _ => None,
        }
    }

    /// The margins of the step at `(x, u)` with their gradients (one pass
    /// with sensitivities, whatever the lineariser), and the step's
    /// Jacobians when the lineariser is [`Linearizer::Analytic`].
    #[allow(clippy::type_complexity)]
    pub fn linearize_with_margins(
        &self,
        x: &Section,
        u: &Controls,
    ) -> Option<(
        Section,
        crate::return_map::Jacobians<4, 6>,
        crate::viability::Margins,
    )> {
        if !x.iter().chain(u.iter()).all(|v| v.is_finite()) {
            return None;
        }
        let ground = Ground::of_step(self.walker.model(), x, true);
        let mut tracker = MarginTracker::new(self.margins.slope).on(ground);
        let mut observe = |r: &StepRecord<_>, start: &_| tracker.observe_sensitivity(r, start);
        let (outcome, jac) =
            self.walker
                .return_map()
                .analytic_observed::<4, 4, 6>(x, u, Some(&mut observe));
        let step = outcome.impact()?;
        Some((step.x_next + self.offset, jac?, tracker.margins()))
    }
}

impl Dynamics<4, 6> for WalkerDynamics {
    fn step(&self, x: &Section, u: &Controls) -> Option<Section> {
        self.step_with_margins(x, u).map(|(x_next, _)| x_next)
    }

    fn step_with_cost(&self, x: &Section, u: &Controls) -> Option<(Section, f64)> {
        self.step_with_margins(x, u)
            .map(|(x_next, m)| (x_next, self.penalty.value(&m)))
    }

    fn linearize(
        &self,
        x: &Section,
        u: &Controls,
    ) -> Option<(Section, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>)> {
        if !x.iter().chain(u.iter()).all(|v| v.is_finite()) {
            return None;
        }
        let (outcome, jac) = self
            .walker
            .return_map()
            .linearize::<4, 4, 6, 10>(self.linearizer, x, u)
            .ok()?;
        let step = outcome.impact()?;
        let jac = jac?;
        Some((step.x_next + self.offset, jac.a, jac.b))
    }

    fn linearize_with_cost(
        &self,
        x: &Section,
        u: &Controls,
    ) -> Option<(
        Section,
        SMatrix<f64, 4, 4>,
        SMatrix<f64, 4, 6>,
        StageExpansion<4, 6>,
    )> {
        let (x_next, jac, margins) = self.linearize_with_margins(x, u)?;
        let penalty = self.penalty.expansion(&margins);
        if self.linearizer == Linearizer::Analytic {
            return Some((x_next, jac.a, jac.b, penalty));
        }
        let (x_next, a, b) = self.linearize(x, u)?;
        Some((x_next, a, b, penalty))
    }

    fn control_bounds(&self) -> (Controls, Controls) {
        (self.lower, self.upper)
    }
}
