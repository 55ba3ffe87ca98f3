//! Online estimation of the walker's physical parameters from the
//! step-to-step transitions the controller observes, and the controller's
//! model rebuilt from the estimate.
//!
//! Symbols and units:
//! - `θ = [γ, l, b, mh, m]` [rad, m, m, kg, kg] (slope, leg length, hip →
//!   leg mass, hip mass, leg mass), `θ̂` its estimate, `θ₀` the nominal
//!   model's (the prior mean), `P` the estimate's covariance;
//! - `x_n` the measured section state at touchdown `n`, `u_n` the control
//!   applied in the step from it; `e = x_{n+1} − P(x_n, u_n; θ̂)` the
//!   innovation; `A`, `C = ∂P/∂θ` ([`crate::sensitivity`]);
//! - `N = diag(sensor_std²)` the assumed measurement noise, `R = A N Aᵀ + N`
//!   the innovation's noise (both ends of the transition are measured),
//!   `Q = diag(process_std²)` the parameters' random walk per step.
//!
//! The filter is an extended Kalman filter on `θ` (the state is measured):
//! `P ← P + Q`; `S = H P Hᵀ + R`, `K = P Hᵀ S⁻¹`, `θ̂ ← θ̂ + K e`,
//! `P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ` (Joseph form), with `H = C`
//! restricted to the estimated parameters. Guards against drift:
//! the covariance of each parameter is bounded by its prior variance (a
//! parameter the data do not excite cannot wind up its covariance, so a
//! late burst of data cannot throw it), each estimate stays within
//! `max_relative_change` of the nominal value (the slope within
//! `max_slope_change`; and `b < l`, `γ ≥ 0`), and a
//! transition whose normalised innovation `eᵀ S⁻¹ e` exceeds `gate` (a slip,
//! a push the controller missed) is not used. A step with a detected push is
//! not used either.
//!
//! The controller plans with `θ̂` while `θ̂` predicts the transitions it has
//! not yet seen better than the nominal model (by `adopt_ratio`), else with
//! the nominal model ([`Estimator::planning_theta`]). Its model
//! ([`Adaptation`]) is rebuilt from those parameters when they have
//! moved by more than `rebuild_tolerance` (relative) since the last
//! rebuild: its passive gait is found by Newton from the current one and the
//! PD reference re-sampled ([`Walker::with_params`]), between replans. The
//! new reference is the controller's command: the plant must track it
//! ([`crate::mpc`] hands it over with the control).

use crate::cost::{FootholdSpread, MAX_FOOTHOLD_SPREAD};
use crate::error::Error;
use crate::gait::Walker;
use crate::models::compass_gait::{CompassGait, Controls, PARAM_NAMES, Params, Section};
use crate::planner::WalkerDynamics;
use crate::return_map::ReturnMap;
use crate::sensitivity::ParamJacobians;
use crate::viability::Margins;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Parameter vector `θ = [γ, l, b, mh, m]`.
pub type Theta = SVector<f64, 5>;

/// Which parameters are estimated (the others stay at the model's value).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatedParameters {
    /// Slope γ. Default true.
    pub slope: bool,
    /// Leg length l. Default true.
    pub l: bool,
    /// Hip → leg mass distance b. Default true.
    pub b: bool,
    /// Hip mass mh. Default true.
    pub mh: bool,
    /// Leg mass m. Default true.
    pub m: bool,
}

impl Default for EstimatedParameters {
    fn default() -> Self {
        EstimatedParameters {
            slope: true,
            l: true,
            b: true,
            mh: true,
            m: true,
        }
    }
}

impl EstimatedParameters {
    /// 1 for an estimated parameter, 0 otherwise, in the order of `θ`.
    pub fn mask(&self) -> Theta {
        let f = |b: bool| if b { 1.0 } else { 0.0 };
        Theta::from([f(self.slope), f(self.l), f(self.b), f(self.mh), f(self.m)])
    }
}

/// Settings of the parameter estimator and of the margins for what it has
/// not yet pinned down.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSettings {
    /// Estimate the parameters and replan with the estimated model.
    /// Default true (`docs/mpc.md`, "Estimating the model").
    pub enabled: bool,
    /// Which parameters. Default all five.
    pub parameters: EstimatedParameters,
    /// Prior standard deviation of `[γ, l, b, mh, m]` about the model's
    /// values, also the bound on each one's covariance
    /// [rad, m, m, kg, kg]. Default [0.01, 0.05, 0.05, 1.0, 0.5].
    pub prior_std: [f64; 5],
    /// Random walk of the parameters per step [rad, m, m, kg, kg].
    /// Default [1e-4, 5e-4, 5e-4, 1e-2, 5e-3].
    pub process_std: [f64; 5],
    /// Assumed sensor noise of `[θst, θ̇st, θ̇sw, p]` [rad, rad/s, rad/s, m].
    /// Default [5e-4, 1e-3, 1e-3, 5e-4].
    pub sensor_std: [f64; 4],
    /// Each of `l, b, mh, m` stays within this fraction of the model's
    /// value [–]. Default 0.3.
    pub max_relative_change: f64,
    /// The slope estimate stays within this of the model's slope [rad], in
    /// (0, 0.5]. Default 0.05 (2.9°; a relative bound would pin a model on
    /// level ground at level ground).
    pub max_slope_change: f64,
    /// Rebuild the controller's model when some `|θ̂ᵢ − θᵢ(model)|` exceeds
    /// this fraction of its prior std [–]. Default 0.02.
    pub rebuild_tolerance: f64,
    /// Transitions whose normalised innovation `eᵀ S⁻¹ e` exceeds this are
    /// not used [–] (χ² with 4 degrees of freedom: 18.5 at 99.9 %).
    /// Default 100.
    pub gate: f64,
    /// Gauss–Newton iterations of the iterated EKF per transition (each one
    /// sensitivity pass) [–], in 1..=20. Default 4.
    pub iterations: usize,
    /// Tighten the planner's viability margins by this many standard
    /// deviations of each margin under the predicted state spread [–];
    /// 0 turns the margins off. Default 3: with the estimate it walks the
    /// 18 mismatch cases of `examples/mismatch.rs`; with sensor noise it
    /// fell once in 12 hard runs, as 1 did (`docs/mpc.md`).
    pub margin_sigmas: f64,
    /// Plan each foothold on the expected cost under this many standard
    /// deviations of its own predicted spread (the same propagation as the
    /// margins', component `p`): the spread `[cost] foothold_spread*` of
    /// every replan raised to it, fitted as `σ_n = σ_1 + growth (n − 1)`
    /// through the horizon's second and last footholds [–], in [0, 10];
    /// 0 turns it off. Default 0 (`docs/planner.md`).
    pub foothold_spread_sigmas: f64,
    /// Plan with `θ̂` only while it predicts the transitions it has not yet
    /// seen better than the nominal model: while the running mean of
    /// `eᵀN⁻¹e` of its predictions is at most this fraction of the nominal
    /// model's, else plan with the nominal model [–], in [0, 1]; 0 plans
    /// with `θ̂` always. Default 0.5 (`docs/mpc.md`, "Estimating the
    /// model": under large sensor noise `θ̂` wanders with the noise).
    pub adopt_ratio: f64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        EstimatorSettings {
            enabled: true,
            parameters: EstimatedParameters::default(),
            prior_std: [0.01, 0.05, 0.05, 1.0, 0.5],
            process_std: [1e-4, 5e-4, 5e-4, 1e-2, 5e-3],
            sensor_std: [5e-4, 1e-3, 1e-3, 5e-4],
            max_relative_change: 0.3,
            max_slope_change: 0.05,
            rebuild_tolerance: 0.02,
            gate: 100.0,
            iterations: 4,
            margin_sigmas: 3.0,
            foothold_spread_sigmas: 0.0,
            adopt_ratio: 0.5,
        }
    }
}

impl EstimatorSettings {
    /// Check ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value, reason| {
            Err(Error::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        for (i, &v) in self.prior_std.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return bad(
                    prior_field(i),
                    v,
                    "prior_std must be finite and > 0 for every parameter",
                );
            }
        }
        for &v in &self.process_std {
            if !(v.is_finite() && v >= 0.0) {
                return bad("process_std", v, "must be finite and >= 0");
            }
        }
        for &v in &self.sensor_std {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad("sensor_std", v, "must be in [0, 1]");
            }
        }
        if !(self.max_relative_change.is_finite()
            && self.max_relative_change > 0.0
            && self.max_relative_change < 0.9)
        {
            return bad(
                "max_relative_change",
                self.max_relative_change,
                "must be in (0, 0.9)",
            );
        }
        if !(self.max_slope_change.is_finite()
            && self.max_slope_change > 0.0
            && self.max_slope_change <= 0.5)
        {
            return bad(
                "max_slope_change",
                self.max_slope_change,
                "must be in (0, 0.5]",
            );
        }
        if !(self.rebuild_tolerance.is_finite() && self.rebuild_tolerance >= 0.0) {
            return bad(
                "rebuild_tolerance",
                self.rebuild_tolerance,
                "must be finite and >= 0",
            );
        }
        if !(self.gate.is_finite() && self.gate > 0.0) {
            return bad("gate", self.gate, "must be finite and > 0");
        }
        if !(1..=20).contains(&self.iterations) {
            return bad("iterations", self.iterations as f64, "must be in 1..=20");
        }
        if !(self.margin_sigmas.is_finite() && (0.0..=10.0).contains(&self.margin_sigmas)) {
            return bad("margin_sigmas", self.margin_sigmas, "must be in [0, 10]");
        }
        if !(self.adopt_ratio.is_finite() && (0.0..=1.0).contains(&self.adopt_ratio)) {
            return bad("adopt_ratio", self.adopt_ratio, "must be in [0, 1]");
        }
        let f = self.foothold_spread_sigmas;
        if !(f.is_finite() && (0.0..=10.0).contains(&f)) {
            return bad("foothold_spread_sigmas", f, "must be in [0, 10]");
        }
        Ok(())
    }
}

fn prior_field(i: usize) -> &'static str {
    [
        "prior_std[0]",
        "prior_std[1]",
        "prior_std[2]",
        "prior_std[3]",
        "prior_std[4]",
    ][i]
}

/// What one observed transition did to the estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    /// The transition was used (a regular predicted step, inside the gate).
    pub used: bool,
    /// `e = x_{n+1} − P(x_n, u_n; θ̂)` before the update (zero if the
    /// prediction fell).
    pub innovation: Section,
    /// `eᵀ S⁻¹ e` [–].
    pub nis: f64,
}

/// Halvings of a Gauss–Newton step of the iterated EKF before it gives up.
const MAX_HALVINGS: usize = 6;

/// Weight of the newest transition in the running means of
/// [`Estimator::planning_theta`] (about the last three transitions).
const ADOPT_WEIGHT: f64 = 0.3;

/// The prediction of one transition at some `θ`: innovation `e`, `H = C`
/// (estimated columns), `R` and `R⁻¹`.
#[derive(Clone, Copy, Debug)]
struct Linearized {
    e: Section,
    h: SMatrix<f64, 4, 5>,
    r: SMatrix<f64, 4, 4>,
    r_inv: Option<SMatrix<f64, 4, 4>>,
}

impl Linearized {
    fn s_inv(&self, cov: &SMatrix<f64, 5, 5>) -> Option<SMatrix<f64, 4, 4>> {
        (self.h * cov * self.h.transpose() + self.r).try_inverse()
    }

    /// `eᵀ S⁻¹ e`.
    fn nis(&self, cov: &SMatrix<f64, 5, 5>) -> Option<f64> {
        self.s_inv(cov)
            .map(|s_inv| (self.e.transpose() * s_inv * self.e)[(0, 0)])
    }

    /// `K = P Hᵀ S⁻¹`.
    fn gain(&self, cov: &SMatrix<f64, 5, 5>) -> Option<SMatrix<f64, 5, 4>> {
        self.s_inv(cov)
            .map(|s_inv| cov * self.h.transpose() * s_inv)
    }
}

/// The extended Kalman filter on `θ` (module docs).
#[derive(Clone, Debug)]
pub struct Estimator {
    settings: EstimatorSettings,
    nominal: Theta,
    theta: Theta,
    cov: SMatrix<f64, 5, 5>,
    mask: Theta,
    /// Running means of `eᵀN⁻¹e` of the predictions at `θ̂` (before each
    /// update) and at the nominal `θ₀`, over the transitions since `θ̂`
    /// first left `θ₀`; `None` before.
    prediction_errors: Option<(f64, f64)>,
    /// The model at `θ̂`, tracking the controller's PD reference.
    model: CompassGait,
    integrator: crate::integrate::Settings,
}

impl Estimator {
    /// A filter at the walker's parameters with the prior covariance,
    /// predicting with the walker's reference and integrator settings.
    pub fn new(walker: &Walker, settings: &EstimatorSettings) -> Result<Estimator, Error> {
        settings.validate()?;
        let mask = settings.parameters.mask();
        let nominal = walker.model().params().theta();
        let prior = Theta::from(settings.prior_std).component_mul(&mask);
        Ok(Estimator {
            settings: *settings,
            nominal,
            theta: nominal,
            cov: SMatrix::from_diagonal(&prior.component_mul(&prior)),
            mask,
            prediction_errors: None,
            model: walker.model().clone(),
            integrator: *walker.settings(),
        })
    }

    /// `θ̂`.
    pub fn theta(&self) -> &Theta {
        &self.theta
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &EstimatorSettings {
        &self.settings
    }

    /// `P`.
    pub fn covariance(&self) -> &SMatrix<f64, 5, 5> {
        &self.cov
    }

    /// The parameters the controller plans with: `θ̂` while its
    /// predictions of the transitions since it left `θ₀` beat the nominal
    /// model's by `adopt_ratio` (running means of `eᵀN⁻¹e`), else `θ₀`. A
    /// model error shows as a nominal prediction error that `θ̂` removes;
    /// sensor noise as errors of both, `θ̂`'s no smaller (it was fitted to
    /// earlier noise), and planning with `θ̂` then plans with a wrong model.
    pub fn planning_theta(&self) -> Theta {
        let ratio = self.settings.adopt_ratio;
        match self.prediction_errors {
            Some((j_est, j_nom)) if ratio > 0.0 && j_est > ratio * j_nom => self.nominal,
            _ => self.theta,
        }
    }

    /// Fold one transition's prediction errors at `θ̂` (`e`) and at `θ₀`
    /// into the running means (weight [`ADOPT_WEIGHT`] on the newest).
    fn compare_with_nominal(
        &mut self,
        x_prev: &Section,
        u: &Controls,
        x: &Section,
        e: &Section,
        n: &SMatrix<f64, 4, 4>,
    ) {
        if self.theta == self.nominal {
            return;
        }
        let Ok(()) = self
            .model
            .set_params(self.model.params().with_theta(&self.nominal))
        else {
            return;
        };
        let map = ReturnMap::new(&self.model, self.integrator);
        let outcome = map.step::<4, 4, 6>(x_prev, u);
        let Some(step) = outcome.impact() else {
            return;
        };
        let e_nom = x - step.x_next;
        let weighted = |e: &Section| {
            e.iter()
                .zip(n.diagonal().iter())
                .map(|(e, v)| e * e / v)
                .sum::<f64>()
        };
        let (j_est, j_nom) = (weighted(e), weighted(&e_nom));
        self.prediction_errors = Some(match self.prediction_errors {
            None => (j_est, j_nom),
            Some((a, b)) => (
                a + ADOPT_WEIGHT * (j_est - a),
                b + ADOPT_WEIGHT * (j_nom - b),
            ),
        });
    }

    /// The parameters at `θ̂`.
    pub fn params(&self) -> Params {
        self.model.params().with_theta(&self.theta)
    }

    /// Predict with `model`'s PD reference from now on (the controller's
    /// command changed).
    pub fn set_reference(&mut self, walker: &Walker) {
        self.model = walker.model().clone();
        // The walker's parameters are an earlier θ̂: keep the current one.
        let _ = self.model.set_params(self.params());
    }

    /// One transition `x_prev → x` under the applied control `u`, all
    /// measured or known to the controller.
    pub fn observe(&mut self, x_prev: &Section, u: &Controls, x: &Section) -> Update {
        let none = Update {
            used: false,
            innovation: Section::zeros(),
            nis: 0.0,
        };
        if !x_prev
            .iter()
            .chain(x.iter())
            .chain(u.iter())
            .all(|v| v.is_finite())
        {
            return none;
        }
        let q = Theta::from(self.settings.process_std).component_mul(&self.mask);
        self.cov += SMatrix::from_diagonal(&q.component_mul(&q));
        let std = Section::from(self.settings.sensor_std);
        // A floor for the model's own integration error and round-off.
        let n = SMatrix::<f64, 4, 4>::from_diagonal(&std.component_mul(&std).add_scalar(1e-14));
        let mask = SMatrix::<f64, 5, 5>::from_diagonal(&self.mask);
        let prior = self.theta;
        let Some(mut at) = self.linearize_at(&prior, x_prev, u, x, &n, &mask) else {
            let _ = self.model.set_params(self.params());
            return none;
        };
        let innovation = at.e;
        self.compare_with_nominal(x_prev, u, x, &innovation, &n);
        let Some(nis) = at.nis(&self.cov).filter(|nis| nis.is_finite()) else {
            let _ = self.model.set_params(self.params());
            return none;
        };
        if nis > self.settings.gate {
            let _ = self.model.set_params(self.params());
            return Update {
                used: false,
                innovation,
                nis,
            };
        }
        // Iterated EKF: Gauss–Newton on the MAP estimate of this step,
        // θᵢ₊₁ = θ̂ + Kᵢ (eᵢ − Hᵢ (θ̂ − θᵢ)), damped: a Gauss–Newton step
        // that does not lower the MAP objective (the return map is far from
        // linear in θ over a prior's width) is halved until it does, and
        // only iterates whose prediction was evaluated are kept.
        let estimated = self.mask;
        let p_inv = (self.cov + SMatrix::from_diagonal(&estimated.map(|m| 1.0 - m)))
            .try_inverse()
            .unwrap_or_else(SMatrix::zeros);
        // `R` held at its value at θ̂ (as the gain's is): the objective of
        // one least-squares problem, not of one per iterate.
        let r_inv = at.r_inv;
        let objective = |theta: &Theta, at: &Linearized| {
            let d = (theta - prior).component_mul(&estimated);
            r_inv.map(|r_inv| (d.transpose() * p_inv * d + at.e.transpose() * r_inv * at.e)[(0, 0)])
        };
        let mut theta_i = prior;
        let mut j_i = objective(&theta_i, &at).unwrap_or(f64::INFINITY);
        for _ in 0..self.settings.iterations {
            let Some(k) = at.gain(&self.cov) else {
                break;
            };
            let step = prior + k * (at.e - at.h * (prior - theta_i)) - theta_i;
            let mut accepted = None;
            let mut alpha = 1.0;
            for _ in 0..MAX_HALVINGS {
                let trial = theta_i + step * alpha;
                if let Some(next) = self.linearize_at(&trial, x_prev, u, x, &n, &mask)
                    && let next = (Linearized {
                        r: at.r,
                        r_inv,
                        ..next
                    })
                    && let Some(j) = objective(&trial, &next).filter(|j| *j < j_i)
                {
                    accepted = Some((trial, next, j));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((trial, next, j)) = accepted else {
                break;
            };
            let done = ((trial - theta_i).component_div(&Theta::from(self.settings.prior_std)))
                .amax()
                < 1e-6;
            (theta_i, at, j_i) = (trial, next, j);
            if done {
                break;
            }
        }
        // A transition no nearby θ explains (the step took another branch:
        // an early touchdown, a slip the controller missed) says nothing a
        // linearisation could use; folding it in would collapse `P` about a
        // wrong θ̂, and the gate would then refuse every later transition.
        let k = at.gain(&self.cov).filter(|_| j_i <= self.settings.gate);
        let Some(k) = k else {
            let _ = self.model.set_params(self.params());
            return Update {
                used: false,
                innovation,
                nis,
            };
        };
        let (h, r) = (at.h, at.r);
        let ikh = SMatrix::<f64, 5, 5>::identity() - k * h;
        self.theta = theta_i;
        self.cov = ikh * self.cov * ikh.transpose() + k * r * k.transpose();
        self.cov = (self.cov + self.cov.transpose()) * 0.5;
        self.bound();
        // Bounded above, θ̂ is a physical walker.
        let _ = self.model.set_params(self.params());
        Update {
            used: true,
            innovation,
            nis,
        }
    }

    /// The prediction of `x_prev → x` under `u` at `θ`: innovation and its
    /// Jacobians, or `None` when `θ` is not a walker or the step falls.
    fn linearize_at(
        &mut self,
        theta: &Theta,
        x_prev: &Section,
        u: &Controls,
        x: &Section,
        n: &SMatrix<f64, 4, 4>,
        mask: &SMatrix<f64, 5, 5>,
    ) -> Option<Linearized> {
        self.model
            .set_params(self.model.params().with_theta(theta))
            .ok()?;
        let map = ReturnMap::new(&self.model, self.integrator);
        // `A` and `C` (no `B`: the filter does not read it).
        let (outcome, jac) = map.linearize_state_params::<4, 4, 6, 5>(x_prev, u);
        let (step, (a, c)) = (outcome.impact()?, jac?);
        let r = a * n * a.transpose() + n;
        Some(Linearized {
            e: x - step.x_next,
            h: c * mask,
            r,
            r_inv: r.try_inverse(),
        })
    }

    /// Physical bounds on `θ̂` and the prior bound on each variance.
    fn bound(&mut self) {
        let rel = self.settings.max_relative_change;
        for i in 0..5 {
            let change = match i {
                0 => self.settings.max_slope_change,
                _ => rel * self.nominal[i].abs(),
            };
            let (lo, hi) = (self.nominal[i] - change, self.nominal[i] + change);
            self.theta[i] = self.theta[i].clamp(lo.max(0.0), hi);
            let var = (self.settings.prior_std[i] * self.mask[i]).powi(2);
            if self.cov[(i, i)] > var && var > 0.0 {
                let f = (var / self.cov[(i, i)]).sqrt();
                for j in 0..5 {
                    self.cov[(i, j)] *= f;
                    self.cov[(j, i)] *= f;
                }
            }
        }
        // The leg mass must lie on the leg.
        self.theta[2] = self.theta[2].min(0.95 * self.theta[1]);
    }
}

/// The controller's side: the estimator, the model the planner uses (rebuilt
/// from the estimate) and the last transition's start.
#[derive(Clone, Debug)]
pub struct Adaptation {
    estimator: Estimator,
    walker: Walker,
    last: Option<(Section, Controls)>,
    version: u64,
    rebuild_error: Option<Error>,
    /// At the model's passive gait: `A`, `B`, `C` and the gradients of the
    /// viability margins (computed once per model).
    gait_linearization: Option<(ParamJacobians<4, 6, 5>, Margins)>,
}

impl Adaptation {
    pub fn new(walker: &Walker, settings: &EstimatorSettings) -> Result<Adaptation, Error> {
        Ok(Adaptation {
            estimator: Estimator::new(walker, settings)?,
            walker: walker.clone(),
            last: None,
            version: 0,
            rebuild_error: None,
            gait_linearization: None,
        })
    }

    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// The controller's current model (estimated parameters, their passive
    /// gait and PD reference).
    pub fn walker(&self) -> &Walker {
        &self.walker
    }

    /// Counts the rebuilds of [`Adaptation::walker`].
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The last rebuild that failed (no passive gait for the estimate: the
    /// previous model is kept), if any.
    pub fn rebuild_error(&self) -> Option<&Error> {
        self.rebuild_error.as_ref()
    }

    /// The control `u` applied from the measured touchdown state `x`.
    pub fn record(&mut self, x: &Section, u: &Controls) {
        self.last = Some((*x, *u));
    }

    /// At the touchdown measured as `x`: update the estimate with the step
    /// just taken (unless `pushed`) and rebuild the model if the estimate
    /// moved enough. `true` when the model was rebuilt.
    pub fn observe(&mut self, x: &Section, pushed: bool) -> bool {
        let Some((x_prev, u)) = self.last.take() else {
            return false;
        };
        if pushed || !self.estimator.settings.enabled {
            return false;
        }
        self.estimator.observe(&x_prev, &u, x);
        let target = self.estimator.planning_theta();
        let s = &self.estimator.settings;
        let built = self.walker.model().params().theta();
        let moved =
            (0..5).any(|i| (target[i] - built[i]).abs() > s.rebuild_tolerance * s.prior_std[i]);
        if !moved {
            return false;
        }
        let params = self.estimator.model.params().with_theta(&target);
        match self.walker.with_params(params) {
            Ok(walker) => {
                self.walker = walker;
                self.gait_linearization = None;
                self.estimator.set_reference(&self.walker);
                self.version += 1;
                self.rebuild_error = None;
                true
            }
            Err(e) => {
                self.rebuild_error = Some(e);
                false
            }
        }
    }
}

impl Adaptation {
    /// How far to raise the planner's viability margins `(clearance [rad],
    /// stance speed [rad/s])` for what is still unknown: `κ σ` of each
    /// margin, `κ = margin_sigmas`, with `σ² = m_xᵀ Σₖ m_x` the largest over
    /// the horizon of the state spread predicted through the closed-loop
    /// linearisation at the model's passive gait,
    /// `[δx; δθ]ₖ₊₁ = [[A + B K, C], [0, I]] [δx; δθ]ₖ + [w; 0]`, from
    /// `Σ₀ = blkdiag(N, P)` with `W = N` (`N` the assumed sensor noise, `P`
    /// the estimate's covariance: a parameter error is a bias that persists
    /// over the horizon, not white noise). Each amount is capped at half the
    /// gap between the passive gait's margin and the hard margin `hard`, so
    /// that the passive gait stays feasible (it may enter the penalty's
    /// zone while the estimate is young: then the planner steers away from
    /// the passive gait's own margins). `(0, 0)` when the margins are off or
    /// the gait cannot be linearised.
    ///
    /// Also the foothold spread for what is still unknown
    /// ([`Unknowns::foothold_spread`]): `κ_f σ_p(n)`, `κ_f =
    /// foothold_spread_sigmas`, `σ_p(n)` the std of `p` after `n` steps of
    /// the same propagation, fitted linearly through `n = 2` and `n = N`.
    pub fn tightening(
        &mut self,
        dynamics: &WalkerDynamics,
        k: &SMatrix<f64, 6, 4>,
        horizon: usize,
        hard: (f64, f64),
    ) -> Unknowns {
        let kappa = self.estimator.settings.margin_sigmas;
        let kappa_f = self.estimator.settings.foothold_spread_sigmas;
        let none = Unknowns::default();
        if kappa == 0.0 && kappa_f == 0.0 {
            return none;
        }
        if self.gait_linearization.is_none() {
            let x = self.walker.gait().section;
            let u = Controls::zeros();
            let (_, jac) = self
                .walker
                .return_map()
                .linearize_params::<4, 4, 6, 5>(&x, &u);
            let margins = dynamics.linearize_with_margins(&x, &u).map(|m| m.2);
            self.gait_linearization = jac.zip(margins);
        }
        let Some((jac, margins)) = self.gait_linearization.as_ref() else {
            return none;
        };
        let a_cl = jac.a + jac.b * k;
        let std = Section::from(self.estimator.settings.sensor_std);
        let n = SMatrix::<f64, 4, 4>::from_diagonal(&std.component_mul(&std));
        let mut a_bar = SMatrix::<f64, 9, 9>::identity();
        a_bar.fixed_view_mut::<4, 4>(0, 0).copy_from(&a_cl);
        a_bar.fixed_view_mut::<4, 5>(0, 4).copy_from(&jac.c);
        let mut sigma = SMatrix::<f64, 9, 9>::zeros();
        sigma.fixed_view_mut::<4, 4>(0, 0).copy_from(&n);
        sigma
            .fixed_view_mut::<5, 5>(4, 4)
            .copy_from(&self.estimator.cov);
        let mut worst = [0.0f64; 2];
        let mut p_std = (0.0, 0.0);
        for step in 1..=horizon {
            sigma = a_bar * sigma * a_bar.transpose();
            let mut top = sigma.fixed_view_mut::<4, 4>(0, 0);
            top += n;
            let s_x: SMatrix<f64, 4, 4> = sigma.fixed_view::<4, 4>(0, 0).into();
            let std = s_x[(3, 3)].max(0.0).sqrt();
            if step == 2.min(horizon) {
                p_std.0 = std;
            }
            p_std.1 = std;
            for (w, m) in worst
                .iter_mut()
                .zip([margins.clearance, margins.stance_speed])
            {
                if let Some(m) = m {
                    *w = w.max((m.m_x.transpose() * s_x * m.m_x)[(0, 0)].max(0.0).sqrt());
                }
            }
        }
        let cap = |m: Option<crate::viability::Margin>, h: f64| {
            m.map_or(0.0, |m| (0.5 * (m.value - h)).max(0.0))
        };
        let (first, last) = (
            (kappa_f * p_std.0).min(MAX_FOOTHOLD_SPREAD),
            (kappa_f * p_std.1).min(MAX_FOOTHOLD_SPREAD),
        );
        let growth = if horizon > 2 {
            ((last - first) / (horizon - 2) as f64).max(0.0)
        } else {
            0.0
        };
        Unknowns {
            clearance: (kappa * worst[0]).min(cap(margins.clearance, hard.0)),
            stance_speed: (kappa * worst[1]).min(cap(margins.stance_speed, hard.1)),
            foothold_spread: FootholdSpread {
                first: (first - growth).max(0.0),
                growth,
                max: first.max(last),
            },
        }
    }
}

/// What the estimate still does not know, as the planner uses it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Unknowns {
    /// Raise of the clearance margin [rad].
    pub clearance: f64,
    /// Raise of the stance-speed margin [rad/s].
    pub stance_speed: f64,
    /// The footholds' spread (all zero when `foothold_spread_sigmas` is 0).
    pub foothold_spread: FootholdSpread,
}

/// Names of `θ`'s components, for outputs.
pub fn parameter_names() -> [&'static str; 5] {
    PARAM_NAMES
}
