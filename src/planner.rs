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
use crate::integrate::StepRecord;
use crate::linearize::Linearizer;
use crate::models::compass_gait::State;
use crate::models::compass_gait::{Controls, Section};
use nalgebra::SMatrix;

/// Samples per accepted integrator step for the clearance check (cubic
/// Hermite dense output): at the fast setting an accepted step moves the
/// witness by ≲ 0.06 rad, so 16 samples resolve it to ≲ 0.004 rad.
const CLEARANCE_SAMPLES: usize = 16;

/// The planner's viability margins, checked on the dense output of every
/// accepted integrator step of a planned swing.
#[derive(Clone, Copy, Debug)]
struct Margins {
    slope: f64,
    clearance: f64,
    stance_speed: f64,
}

/// Does the swing on `r` (cubic Hermite between its ends) come within a
/// margin of a fall the planner's fast integrator may not resolve the way
/// the plant's accurate one does?
///
/// * Mid-stance strike: Drake's witness is `max(a, b)`, `a = 2γ − θst − θsw`
///   (toe height, the strike branch), `b = θsw − θst` (the legs' crossing).
///   While `b > a`, a zero of the witness is a strike at mid-stance;
///   `b < clearance` there is a step that may fall in the plant although the
///   fast integrator steps over the brief dip of the witness.
/// * Falling backwards: behind the vertical (`θst < 0`) the stance leg must
///   keep rotating forwards; `θ̇st < stance_speed` there is a step that
///   barely passes the vertical, a cliff in the cost the quadratic model
///   cannot see and the plant may resolve the other way.
fn near_fall(r: &StepRecord<State>, m: &Margins) -> bool {
    let h = r.t1 - r.t0;
    (0..=CLEARANCE_SAMPLES).any(|i| {
        let s = i as f64 / CLEARANCE_SAMPLES as f64;
        let (s2, s3) = (s * s, s * s * s);
        let q = r.y0 * (2.0 * s3 - 3.0 * s2 + 1.0)
            + r.f0 * (h * (s3 - 2.0 * s2 + s))
            + r.y1 * (-2.0 * s3 + 3.0 * s2)
            + r.f1 * (h * (s3 - s2));
        let a = 2.0 * m.slope - q[0] - q[1];
        let b = q[1] - q[0];
        (b > a && b < m.clearance) || (q[0] < 0.0 && q[2] < m.stance_speed)
    })
}

/// How the planner simulates and linearises one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerSettings {
    /// Integrator settings of the planner's model. Default [`Settings::fast`]
    /// (DOP853 at rtol = atol = 1e-7: next section state to ~1e-8).
    pub integrator: Settings,
    /// How `A` and `B` are computed. Default [`Linearizer::Analytic`].
    pub linearizer: Linearizer,
    /// Smallest mid-stance clearance the planner accepts [rad]: a planned
    /// step whose mid-stance witness `θsw − θst` (while it is the active
    /// branch of Drake's guard, i.e. before the swing toe is ahead of the
    /// stance toe's mirror) comes within this of zero is treated as a fall.
    /// Default 0.01 (the passive gait has 0.089). See [`WalkerDynamics`].
    pub clearance_margin: f64,
    /// Smallest forward rate of the stance leg behind the vertical the
    /// planner accepts [rad/s]: a planned step whose stance leg, while
    /// behind the vertical (`θst < 0`), rotates forwards slower than this is
    /// treated as a fall. Default 0.2 (the passive gait has 0.417).
    pub stance_speed_margin: f64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            integrator: Settings::fast(),
            linearizer: Linearizer::Analytic,
            clearance_margin: 0.01,
            stance_speed_margin: 0.2,
        }
    }
}

/// The planner's model of the walker.
#[derive(Clone, Debug)]
pub struct WalkerDynamics {
    walker: Walker,
    linearizer: Linearizer,
    margins: Margins,
    lower: Controls,
    upper: Controls,
}

impl WalkerDynamics {
    /// The walker with the planner's integrator settings. `Err` for invalid
    /// integrator settings.
    pub fn new(walker: &Walker, settings: &PlannerSettings) -> Result<WalkerDynamics, Error> {
        for (field, value) in [
            ("clearance_margin", settings.clearance_margin),
            ("stance_speed_margin", settings.stance_speed_margin),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite and >= 0",
                });
            }
        }
        let walker = walker.with_settings(settings.integrator)?;
        let (lower, upper) = walker.model().bounds().vectors();
        let slope = walker.model().params().slope;
        Ok(WalkerDynamics {
            walker,
            linearizer: settings.linearizer,
            margins: Margins {
                slope,
                clearance: settings.clearance_margin,
                stance_speed: settings.stance_speed_margin,
            },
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
        let mut grazed = false;
        let mut observe = |r: &StepRecord<State>| {
            grazed = grazed || near_fall(r, &self.margins);
        };
        let outcome = self
            .walker
            .return_map()
            .step_observed::<4, 4, 6>(x, u, Some(&mut observe));
        if grazed {
            return None;
        }
        outcome.impact().map(|s| s.x_next)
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
