//! The unified controller's safety filter: before a step is committed, its
//! control is tried on the models the parameter estimate still allows, and
//! backed off toward a safe control when one of them falls.
//!
//! The plan is optimal, and therefore sits near the viability edge, for one
//! model, `θ̂`. The margins ([`crate::estimate`]) tighten that edge by a
//! linearised spread; this filter checks it by simulation, as
//! scenario-based robust MPC does: `2r` sigma models
//! `θᵢ± = θ̂ ± κ √λᵢ vᵢ` (`λᵢ, vᵢ` the eigenpairs of the estimate's
//! covariance `P` whose std is still at least `min_prior_fraction` of the
//! prior's in some parameter, `κ = sigmas`) each take the step from the
//! measured state, then `depth − 1` more steps with the plan's feedback
//! policy `clamp(u_n + K_n (x_n − x_n*))` or, where that falls, the passive
//! tracker. A model survives when none of these steps falls. The same walk
//! in the planner's own model, within its margins, must survive too (the
//! next replan needs a start). The committed control is the first of
//! `u_α = (1 − α) u_plan + α u_safe`, `α = 0, 1/b, …, 1` (`b = blends`,
//! `u_safe` the footholds-first tracker aiming at the passive step), then
//! `u = 0`, that survives in the planner's model and every sigma model;
//! when none does, the best by planner's model first, then sigma models
//! survived, then steps survived summed over the sigma models — ties go to
//! the larger `α` on the ramp (`u = 0` only when strictly better; on uneven
//! ground to the plan): a plan that only ties with the tracker's control on
//! the checks is the one the model error can still push over (the held-out sweep `sweeps/mismatch_random.toml`:
//! 5 falls in 80 episodes with the plan kept on ties, 2 with this rule,
//! before the one-step rescue; `EXPERIMENTS.md`). While `P` is wide (the first steps,
//! before there is anything to estimate from) the filter trades foothold
//! cost for staying upright; once the estimate has narrowed no sigma model
//! is left and the plan passes untouched.
//!
//! Symbols: `x` measured section state, `u` controls (module [`super`]);
//! `θ = [γ, l, b, mh, m]` [rad, m, m, kg, kg].

use super::footholds_first::FootholdsFirst;
use crate::error::Error;
use crate::estimate::Estimator;
use crate::gait::Walker;
use crate::ilqr::{Dynamics, Solution, clamp};
use crate::integrate::Settings;
use crate::models::compass_gait::{CompassGait, Controls, Section};
use crate::planner::{PlannerSettings, WalkerDynamics};
use crate::return_map::ReturnMap;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Settings of the safety filter (scenario `[robust]`). Defaults in
/// [`Default`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobustSettings {
    /// Check the committed step on the sigma models (needs the estimator
    /// or the margins on: it uses the estimate's covariance). Default
    /// `true`.
    pub enabled: bool,
    /// `κ`: how many standard deviations out the sigma models sit [–], in
    /// [0, 10]. Default 2.
    pub sigmas: f64,
    /// Steps each sigma model takes, the committed one first, in 1..=5.
    /// Default 2: a step that survives but leaves no viable next step is
    /// what the first-step falls of the mismatch sweep were.
    pub depth: usize,
    /// `b`: blends tried between the plan's control and the safe one, in
    /// 1..=20. Default 4.
    pub blends: usize,
    /// A direction of `P` is checked only while its standard deviation is
    /// at least this fraction of the prior's in some parameter [–], in
    /// [0, 1]. Default 0.25: what the estimate has pinned down is left to
    /// the margins' linear spread; checking it too only finds knife edges
    /// of the planner's own integration (a long step over a no-go band
    /// fell in half of the sigma models 0.0002 rad of slope apart, and
    /// walked in the plant).
    pub min_prior_fraction: f64,
    /// Also check the step from the measured state moved this many of the
    /// estimator's assumed sensor standard deviations along each state axis,
    /// both ways (eight starts), in the estimated model, on the ramp [–], in
    /// [0, 10]; 0 turns it off. Default 0. At 2 it catches the long step
    /// over a band whose outcome the sensor noise decides (a 0.65–0.72 m
    /// step that landed 6–13 cm longer than planned and left no viable next
    /// step), but it also backs the nominal walker off the 0.65 m band's
    /// crossing at the edge of its reach, into the band (`docs/mpc.md`).
    pub state_sigmas: f64,
    /// On uneven ground, the committed step must also touch down when
    /// integrated at the plant's default accuracy ([`Settings::accurate`]) in
    /// the planner's model, not only at the planner's own. Default `true`.
    /// Where the swing toe passes a riser's edge or a bump within the fast
    /// integrator's error, that error decides the step: on made-up stairs
    /// (+1 cm every 1.2 m) the planner's step landed and the plant's scuffed,
    /// and unified fell at step 8; with the check it walks 30 (`docs/mpc.md`).
    /// Costs one accurate step per replan there (and one per blend tried
    /// when it fails). On the ramp the hard margins stand for that error.
    pub accurate_step: bool,
}

impl Default for RobustSettings {
    fn default() -> Self {
        RobustSettings {
            enabled: true,
            sigmas: 2.0,
            depth: 2,
            blends: 4,
            min_prior_fraction: 0.25,
            state_sigmas: 0.0,
            accurate_step: true,
        }
    }
}

/// Largest `depth` accepted.
pub const MAX_DEPTH: usize = 5;
/// Largest `blends` accepted.
pub const MAX_BLENDS: usize = 20;

impl RobustSettings {
    /// Check ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value, reason| {
            Err(Error::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        if !(self.sigmas.is_finite() && (0.0..=10.0).contains(&self.sigmas)) {
            return bad("robust.sigmas", self.sigmas, "must be in [0, 10]");
        }
        if !(1..=MAX_DEPTH).contains(&self.depth) {
            return bad("robust.depth", self.depth as f64, "must be in 1..=5");
        }
        if !(self.min_prior_fraction.is_finite() && (0.0..=1.0).contains(&self.min_prior_fraction))
        {
            return bad(
                "robust.min_prior_fraction",
                self.min_prior_fraction,
                "must be in [0, 1]",
            );
        }
        if !(self.state_sigmas.is_finite() && (0.0..=10.0).contains(&self.state_sigmas)) {
            return bad(
                "robust.state_sigmas",
                self.state_sigmas,
                "must be in [0, 10]",
            );
        }
        if !(1..=MAX_BLENDS).contains(&self.blends) {
            return bad("robust.blends", self.blends as f64, "must be in 1..=20");
        }
        Ok(())
    }
}

/// What the filter did at one touchdown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyCheck {
    /// Sigma models checked.
    pub models: usize,
    /// How many of them survived the plan's control.
    pub survived_plan: usize,
    /// How many survived the committed control.
    pub survived: usize,
    /// The blend committed: 0 the plan's control, 1 the safe control; `None`
    /// for `u = 0`.
    pub alpha: Option<f64>,
}

impl SafetyCheck {
    /// The filter changed the plan's control.
    pub fn backed_off(&self) -> bool {
        self.alpha != Some(0.0)
    }
}

/// The sigma models and their settings (set up once; updated in place).
#[derive(Clone, Debug)]
pub struct Robust {
    settings: RobustSettings,
    integrator: Settings,
    /// Sigma models (two per direction of the 5×5 `P`; `used` of them
    /// placed), tracking the controller's PD reference.
    models: Vec<CompassGait>,
    used: usize,
    /// Offsets of the measured state checked beside it (`state_sigmas`).
    offsets: Vec<Section>,
    /// The reference version the models were built with.
    reference_version: Option<u64>,
}

impl Robust {
    pub fn new(settings: &RobustSettings, planner: &PlannerSettings) -> Result<Robust, Error> {
        settings.validate()?;
        Ok(Robust {
            settings: *settings,
            integrator: planner.integrator,
            models: Vec::new(),
            used: 0,
            offsets: Vec::new(),
            reference_version: None,
        })
    }

    /// Place the sigma models about the estimate `θ̂` with covariance `P`,
    /// tracking `walker`'s PD reference (rebuilt only when `version`
    /// changes; otherwise allocation-free). Sigma models whose parameters
    /// are not physical (e.g. `b ≥ l`) are left out.
    pub fn update(&mut self, estimator: &Estimator, walker: &Walker, version: u64) {
        if self.reference_version != Some(version) {
            let model = walker.model().clone();
            self.models = vec![model; 2 * 5];
            self.reference_version = Some(version);
        }
        if self.offsets.is_empty() && self.settings.state_sigmas > 0.0 {
            let std = estimator.settings().sensor_std;
            for i in 0..4 {
                for sign in [1.0, -1.0] {
                    let mut d = Section::zeros();
                    d[i] = sign * self.settings.state_sigmas * std[i];
                    self.offsets.push(d);
                }
            }
        }
        let theta = estimator.theta();
        let eigen = nalgebra::SymmetricEigen::new(*estimator.covariance());
        let base = *walker.model().params();
        // Directions the estimate has already pinned down add nothing.
        let prior_std = SVector::<f64, 5>::from(estimator.settings().prior_std);
        self.used = 0;
        for (i, &lambda) in eigen.eigenvalues.iter().enumerate() {
            if !lambda.is_finite() || lambda <= 0.0 {
                continue;
            }
            let direction: SVector<f64, 5> = eigen.eigenvectors.column(i) * lambda.sqrt();
            if direction.component_div(&prior_std).amax() < self.settings.min_prior_fraction {
                continue;
            }
            let delta = direction * self.settings.sigmas;
            for sign in [1.0, -1.0] {
                let params = base.with_theta(&(theta + delta * sign));
                if self.models[self.used].set_params(params).is_ok() {
                    self.used += 1;
                }
            }
        }
    }

    /// The control to commit instead of `u_plan` (and what was checked):
    /// see the module docs. `plan` is the solver's plan from `x` (its
    /// policy continues each walk), `None` when the replan failed;
    /// `tracker` gives the safe control; `dynamics` is the planner's model,
    /// in which a candidate must also walk `depth` steps within the
    /// planner's margins (so that the next replan has somewhere to start).
    pub fn filter(
        &self,
        x: &Section,
        u_plan: &Controls,
        plan: Option<&Solution<4, 6>>,
        tracker: &FootholdsFirst,
        dynamics: &WalkerDynamics,
    ) -> (Controls, SafetyCheck) {
        let (lower, upper) = dynamics.walker().model().bounds().vectors();
        let flat = dynamics.walker().model().heights().is_none();
        let models = &self.models[..self.used];
        let walk = Continuation {
            plan,
            tracker,
            bounds: (&lower, &upper),
            depth: self.settings.depth,
        };
        // Lexicographic: walks in the planner's model, then sigma models
        // survived, then steps survived in all of them (a control that
        // falls later in the models that fall is further from the edge).
        let accurate = ReturnMap::new(dynamics.walker().model(), Settings::accurate());
        let lands = |u: &Controls| {
            flat || !self.settings.accurate_step
                || accurate.step::<4, 4, 6>(x, u).impact().is_some()
        };
        let score = |u: &Controls| {
            let nominal = walk.steps(&|x, u| dynamics.step(x, u), x, u) == walk.depth && lands(u);
            let (mut survived, mut steps) = (0, 0);
            for m in models {
                let n = walk.steps(&|x, u| self.step(m, x, u), x, u);
                survived += usize::from(n == walk.depth);
                steps += n;
            }
            let estimated = dynamics.walker().model();
            // On the ramp only (on uneven ground it made `stairs_up` fall sooner).
            let offsets = if flat { &self.offsets[..] } else { &[] };
            for d in offsets {
                let n = walk.steps(&|x, u| self.step(estimated, x, u), &(x + d), u);
                survived += usize::from(n == walk.depth);
                steps += n;
            }
            (nominal, survived, steps)
        };
        let planned = score(u_plan);
        let checks = models.len() + if flat { self.offsets.len() } else { 0 };
        let all = (true, checks, checks * walk.depth);
        let mut best = (*u_plan, planned, Some(0.0));
        if planned != all {
            let u_safe = tracker.track(x, tracker.passive_step());
            let blends = self.settings.blends;
            let candidates = (1..=blends)
                .map(|k| {
                    let alpha = k as f64 / blends as f64;
                    (u_plan * (1.0 - alpha) + u_safe * alpha, Some(alpha))
                })
                .chain(std::iter::once((Controls::zeros(), None)));
            for (u, alpha) in candidates {
                let u = clamp(&u, &lower, &upper);
                let scored = score(&u);
                // On the ramp ties go to the blend nearer the tracker: what
                // the checks cannot tell apart, the model error may. Not on
                // uneven ground, where the passive tracker is no safe
                // control (it falls within 5 steps of rough_ground.toml).
                let tie = scored == best.1 && alpha.is_some() && flat;
                if scored > best.1 || tie {
                    best = (u, scored, alpha);
                }
                if scored == all {
                    break;
                }
            }
        }
        (
            best.0,
            SafetyCheck {
                models: checks,
                survived_plan: planned.1,
                survived: best.1.1,
                alpha: best.2,
            },
        )
    }

    /// One step of `model`, or `None` for a fall. (No hard margins: they
    /// stand for the planner's integration error, which the plant does not
    /// have; the next steps of `depth` catch a step that survives into a
    /// state with no viable continuation.)
    fn step(&self, model: &CompassGait, x: &Section, u: &Controls) -> Option<Section> {
        ReturnMap::new(model, self.integrator)
            .step::<4, 4, 6>(x, u)
            .impact()
            .map(|s| s.x_next)
    }
}

/// How a checked walk goes on after its first step: the plan's feedback
/// policy, or the passive tracker where that falls. (Also accepting `u = 0`
/// or the recovery presets there, as a replan could fall back on them, let
/// through the first step of a 4° plant that left no viable second step.)
struct Continuation<'a> {
    plan: Option<&'a Solution<4, 6>>,
    tracker: &'a FootholdsFirst,
    bounds: (&'a Controls, &'a Controls),
    depth: usize,
}

impl Continuation<'_> {
    /// How many of `depth` steps from `x`, the first with `u`, `step`
    /// walks before a fall.
    fn steps(
        &self,
        step: &dyn Fn(&Section, &Controls) -> Option<Section>,
        x: &Section,
        u: &Controls,
    ) -> usize {
        let Some(mut xn) = step(x, u) else {
            return 0;
        };
        for n in 1..self.depth {
            let policy = self.plan.filter(|p| n < p.us.len()).map(|p| {
                clamp(
                    &(p.us[n] + p.k_fb[n] * (xn - p.xs[n])),
                    self.bounds.0,
                    self.bounds.1,
                )
            });
            let tracker = || self.tracker.track(&xn, self.tracker.passive_step());
            match policy
                .and_then(|u| step(&xn, &u))
                .or_else(|| step(&xn, &tracker()))
            {
                Some(next) => xn = next,
                None => return n,
            }
        }
        self.depth
    }
}
