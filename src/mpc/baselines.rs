//! The strong baselines beside [`super::footholds_first`]'s one-step LQR
//! tracker (`footholds-first-lqr`) and [`super::controller::Passive`]:
//!
//! - [`UnifiedH1`], `unified-h1`: the unified controller with a one-step
//!   horizon, the once-per-step policy of the compass-gait-on-rough-terrain
//!   literature.
//! - [`FootholdsFirstIlqr`], `footholds-first`: the same discrete
//!   foothold search as [`FootholdsFirst`], then the **same box-iLQR over the
//!   same horizon** as the unified controller, all six controls, with the
//!   terrain cost replaced by a foothold-tracking cost on the searched
//!   footholds. Hierarchical (the footholds are fixed before the motion is
//!   planned), but tracked with the best controller the library can build:
//!   warm-started replans, gains as controls, the in-step reaction.
//!
//! Tracking cost on a planned foothold `p` [m]:
//! `c(p) = q_foothold · min_k (p − f_k)²` with `f_k` the searched footholds
//! [m] and `q_foothold` [1/m²] ([`Q_FOOTHOLD`]); the walking cost
//! multiplies it by `w_terrain` as it would the terrain. Between two targets
//! the nearest one counts, so a plan keeps the search's order of footholds.

use super::controller::{Controller, Decision, Reaction};
use super::footholds_first::{FootholdsFirst, FootholdsFirstSettings};
use super::settings::MpcSettings;
use super::unified::Unified;
use crate::cost::FootholdCost;
use crate::error::Error;
use crate::gait::Walker;
use crate::models::compass_gait::{Section, State};
use crate::terrain::LocalQuadratic;

/// The unified controller planning one step ahead.
pub struct UnifiedH1(Unified);

impl UnifiedH1 {
    /// [`Unified::new`] with `horizon = 1`, every other setting of `mpc`.
    pub fn new(walker: &Walker, mpc: &MpcSettings) -> Result<UnifiedH1, Error> {
        Ok(UnifiedH1(Unified::new(
            walker,
            &MpcSettings { horizon: 1, ..*mpc },
        )?))
    }
}

impl Controller for UnifiedH1 {
    fn name(&self) -> &'static str {
        "unified-h1"
    }
    fn decide(&mut self, x: &Section, view: &dyn FootholdCost) -> Result<Decision, Error> {
        self.0.decide(x, view)
    }
    fn reacts_within_step(&self) -> bool {
        self.0.reacts_within_step()
    }
    fn react(
        &mut self,
        t: f64,
        q: &State,
        view: &dyn FootholdCost,
    ) -> Result<Option<Reaction>, Error> {
        self.0.react(t, q, view)
    }
}

/// Weight of the foothold-tracking cost `q_foothold` [1/m²]: with the
/// default `w_terrain = 10` of the default scenario, 2 cm off a target costs
/// as much as 1 N·s of toe impulse (`½ r_impulse ι²`, `r_impulse = 1`).
pub const Q_FOOTHOLD: f64 = 125.0;

/// The searched footholds as a cost: `q · (p − nearest f_k)²`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FootholdTargets {
    /// Targets `f_0 … f_N` [m], ascending.
    pub targets: Vec<f64>,
    /// `q_foothold` [1/m²].
    pub q: f64,
}

impl FootholdTargets {
    fn nearest(&self, p: f64) -> f64 {
        self.targets
            .iter()
            .copied()
            .min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()))
            .unwrap_or(p)
    }
}

impl FootholdCost for FootholdTargets {
    fn cost(&self, p: f64) -> f64 {
        self.q * (p - self.nearest(p)).powi(2)
    }
    fn local(&self, p0: f64) -> LocalQuadratic {
        let d = p0 - self.nearest(p0);
        LocalQuadratic {
            p0,
            value: self.q * d * d,
            slope: 2.0 * self.q * d,
            curvature: 2.0 * self.q,
        }
    }
    /// A quadratic's expectation: `+ q σ²`, same slope and curvature (exact while the next
    /// target is many `σ` away).
    fn smoothed(&self, p0: f64, sigma: f64) -> LocalQuadratic {
        let l = self.local(p0);
        LocalQuadratic {
            value: l.value + self.q * sigma * sigma,
            ..l
        }
    }
}

/// Footholds by search, tracked by the unified controller's iLQR.
pub struct FootholdsFirstIlqr {
    search: FootholdsFirst,
    planner: Unified,
    targets: FootholdTargets,
}

impl FootholdsFirstIlqr {
    /// The search of `settings` and an iLQR planner of `mpc`'s horizon, solver and weights.
    pub fn new(
        walker: &Walker,
        mpc: &MpcSettings,
        settings: &FootholdsFirstSettings,
    ) -> Result<FootholdsFirstIlqr, Error> {
        Ok(FootholdsFirstIlqr {
            search: FootholdsFirst::new(walker, mpc, settings)?,
            planner: Unified::new(walker, mpc)?,
            targets: FootholdTargets {
                targets: Vec::with_capacity(mpc.horizon + 1),
                q: Q_FOOTHOLD,
            },
        })
    }

    /// The footholds being tracked.
    pub fn targets(&self) -> &[f64] {
        &self.targets.targets
    }
}

impl Controller for FootholdsFirstIlqr {
    fn name(&self) -> &'static str {
        "footholds-first"
    }
    /// Search the footholds on `view` from the measured `x`, then plan to track them.
    fn decide(&mut self, x: &Section, view: &dyn FootholdCost) -> Result<Decision, Error> {
        self.targets.targets = self.search.search(x, &view);
        self.planner.decide(x, &self.targets)
    }
    fn reacts_within_step(&self) -> bool {
        self.planner.reacts_within_step()
    }
    /// The unified controller's in-step reaction, scored on the tracking cost.
    fn react(
        &mut self,
        t: f64,
        q: &State,
        _view: &dyn FootholdCost,
    ) -> Result<Option<Reaction>, Error> {
        self.planner.react(t, q, &self.targets)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_cost_is_zero_on_every_target_and_its_local_model_matches_finite_differences() {
        let c = FootholdTargets {
            targets: vec![0.0, 0.53, 1.07],
            q: Q_FOOTHOLD,
        };
        for &f in &c.targets {
            assert_eq!(c.cost(f), 0.0);
        }
        for p in [0.1, 0.4, 0.6, 0.9, 1.3] {
            let h = 1e-6;
            let l = c.local(p);
            let slope = (c.cost(p + h) - c.cost(p - h)) / (2.0 * h);
            let curv = (c.cost(p + h) - 2.0 * c.cost(p) + c.cost(p - h)) / (h * h);
            assert!((l.value - c.cost(p)).abs() < 1e-12);
            assert!(
                (l.slope - slope).abs() < 1e-5,
                "{p}: {} vs {slope}",
                l.slope
            );
            assert!(
                (l.curvature - curv).abs() < 1e-2,
                "{p}: {} vs {curv}",
                l.curvature
            );
        }
    }
}
