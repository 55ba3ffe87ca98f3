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
//! touchdown in time) is `None`, which the solver treats as a rejected
//! rollout. Neither `step` nor `linearize` allocates.

use crate::error::Error;
use crate::gait::Walker;
use crate::ilqr::Dynamics;
use crate::integrate::Settings;
use crate::linearize::Linearizer;
use crate::models::compass_gait::{Controls, Section};
use nalgebra::SMatrix;

/// How the planner simulates and linearises one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerSettings {
    /// Integrator settings of the planner's model. Default [`Settings::fast`]
    /// (rtol = atol = 1e-8: next section state to ~1e-7).
    pub integrator: Settings,
    /// How `A` and `B` are computed. Default [`Linearizer::Analytic`].
    pub linearizer: Linearizer,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            integrator: Settings::fast(),
            linearizer: Linearizer::Analytic,
        }
    }
}

/// The planner's model of the walker.
#[derive(Clone, Debug)]
pub struct WalkerDynamics {
    walker: Walker,
    linearizer: Linearizer,
    lower: Controls,
    upper: Controls,
}

impl WalkerDynamics {
    /// The walker with the planner's integrator settings. `Err` for invalid
    /// integrator settings.
    pub fn new(walker: &Walker, settings: &PlannerSettings) -> Result<WalkerDynamics, Error> {
        let walker = walker.with_settings(settings.integrator)?;
        let (lower, upper) = walker.model().bounds().vectors();
        Ok(WalkerDynamics {
            walker,
            linearizer: settings.linearizer,
            lower,
            upper,
        })
    }

    /// The walker (planner accuracy).
    pub fn walker(&self) -> &Walker {
        &self.walker
    }

    /// The lineariser in use.
    pub fn linearizer(&self) -> Linearizer {
        self.linearizer
    }
}

impl Dynamics<4, 6> for WalkerDynamics {
    fn step(&self, x: &Section, u: &Controls) -> Option<Section> {
        if !x.iter().chain(u.iter()).all(|v| v.is_finite()) {
            return None;
        }
        self.walker
            .return_map()
            .step::<4, 4, 6>(x, u)
            .impact()
            .map(|s| s.x_next)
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
        Some((step.x_next, jac.a, jac.b))
    }

    fn control_bounds(&self) -> (Controls, Controls) {
        (self.lower, self.upper)
    }
}
