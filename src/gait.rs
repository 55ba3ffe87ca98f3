//! The passive gait (the fixed point of the return map with `u = 0`) and
//! [`Walker`], a compass gait bundled with its passive gait as PD reference —
//! the object the planner, the CLI and the benchmarks work with.
//!
//! Symbols: `x_minus`/`x_plus` full state just before/after the impact,
//! `section` the section state `[θst⁻, θ̇st⁻, θ̇sw⁻, p = 0]`, `period` [s],
//! `step_length` [m], `jacobian` the 3×3 Jacobian of the section map with the
//! foothold row and column left out, `eigenvalues` its eigenvalues.

use crate::error::Error;
use crate::hybrid::{FallReason, HybridModel};
use crate::integrate::{self, Ending, Problem, Settings};
use crate::linearize::Linearizer;
use crate::models::compass_gait::{CompassGait, ControlBounds, Controls, Params, Section, State};
use crate::reference::Reference;
use crate::return_map::{Jacobians, ReturnMap, StepOutcome};
use nalgebra::{Complex, Matrix3, Vector3};

/// The passive period-one gait of a compass gait walker.
#[derive(Clone, Debug, PartialEq)]
pub struct PassiveGait {
    /// Slope [rad].
    pub slope: f64,
    /// Section state at the fixed point (foothold `p = 0`).
    pub section: Section,
    /// Full state just before the impact.
    pub x_minus: State,
    /// Full state just after the impact.
    pub x_plus: State,
    /// Step period [s].
    pub period: f64,
    /// Step length along the ramp [m].
    pub step_length: f64,
    /// Jacobian of the 3-D section map (foothold row and column left out).
    pub jacobian: Matrix3<f64>,
    /// Its eigenvalues, sorted by real then imaginary part.
    pub eigenvalues: [Complex<f64>; 3],
    /// Newton residual `max|P(x) − x|` at the solution.
    pub residual: f64,
}

/// Post-impact state of the passive gait on a 3° slope with Drake's
/// parameters (Goswami, Espiau & Keramane 1996): the Newton start.
const GOSWAMI_3DEG_PLUS: [f64; 4] = [-0.2187, 0.3234, 1.0924, 0.3774];
const GOSWAMI_SLOPE: f64 = std::f64::consts::PI / 60.0;
/// Largest slope increment of the continuation from 3° [rad].
const CONTINUATION_STEP: f64 = 0.004;

impl PassiveGait {
    /// Find the passive gait by Newton's method on `P(x, 0) − x`, continued
    /// in slope from the published 3° gait. `Err` when there is none.
    pub fn find(params: &Params, settings: &Settings) -> Result<PassiveGait, Error> {
        params.validate()?;
        if params.slope <= 0.0 {
            // Gravity does no net work on a level or uphill ramp: nothing
            // makes up the impact's loss, and the only fixed point is the
            // degenerate legs-together one (a strike at mid-stance).
            return Err(no_gait(
                params.slope,
                "a passive gait needs a downhill slope (on a level or uphill ramp the only fixed point is the degenerate legs-together one)",
            ));
        }
        let start = CompassGait::new(
            Params {
                slope: GOSWAMI_SLOPE,
                ..*params
            },
            ControlBounds::default(),
        )?;
        let map = ReturnMap::new(&start, *settings);
        let guess_plus = State::from(GOSWAMI_3DEG_PLUS);
        let first = touchdown_from(&map, &guess_plus)
            .ok_or_else(|| no_gait(params.slope, "no touchdown from the 3° guess"))?;
        let mut z = Vector3::new(first[0], first[2], first[3]);
        let n = ((params.slope - GOSWAMI_SLOPE).abs() / CONTINUATION_STEP)
            .ceil()
            .max(1.0) as usize;
        let mut gait: Option<PassiveGait> = None;
        for i in 1..=n {
            let slope = GOSWAMI_SLOPE + (params.slope - GOSWAMI_SLOPE) * i as f64 / n as f64;
            let model = CompassGait::new(Params { slope, ..*params }, ControlBounds::default())?;
            let found = newton(&model, settings, z).ok_or_else(|| {
                // Name the slope asked for; the continuation's last success
                // says how far the gait family was followed.
                let reached = match &gait {
                    Some(g) => format!(", continued from 3° up to {:.4} rad", g.slope),
                    None => String::new(),
                };
                no_gait(
                    params.slope,
                    &format!("Newton on P(x) − x did not converge at {slope:.4} rad{reached}"),
                )
            })?;
            z = Vector3::new(found.section[0], found.section[1], found.section[2]);
            gait = Some(found);
        }
        let gait = gait.ok_or_else(|| no_gait(params.slope, "no continuation step"))?;
        gait.refuse_degenerate(params.l)?;
        Ok(gait)
    }

    /// Shortest step of a gait, as a fraction of the leg length: below it
    /// the fixed point is the legs-together one (at slope 0 Newton lands
    /// on a 0.07 mm step with an eigenvalue of modulus 1), not a gait.
    pub const MIN_STEP_FRACTION: f64 = 1e-3;

    /// `Err` for the degenerate legs-together fixed point.
    fn refuse_degenerate(&self, leg: f64) -> Result<(), Error> {
        if self.step_length >= Self::MIN_STEP_FRACTION * leg {
            return Ok(());
        }
        let largest = self
            .eigenvalues
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        Err(no_gait(
            self.slope,
            &format!(
                "the only fixed point is the degenerate legs-together one (step {:.2e} m, below {} of the leg length; largest |eigenvalue| {largest:.6}): a passive gait needs a downhill slope",
                self.step_length,
                Self::MIN_STEP_FRACTION
            ),
        ))
    }
}

fn no_gait(slope: f64, reason: &str) -> Error {
    Error::Numerical {
        what: "passive gait",
        reason: format!(
            "none found at slope {} rad: {reason}",
            crate::error::Value(slope)
        ),
    }
}

/// The full state at the first touchdown from a post-impact state, passive.
fn touchdown_from(map: &ReturnMap<CompassGait>, q_plus: &State) -> Option<State> {
    let swing = crate::return_map::Swing::<CompassGait, f64, 4, 4, 6> {
        model: map.model,
        u: Controls::zeros(),
        stance: 0.0,
        phase: 0,
    };
    match integrate::integrate(&swing, *q_plus, &map.settings, None) {
        Ending::Event { y, .. } => Some(y),
        _ => None,
    }
}

fn newton(model: &CompassGait, settings: &Settings, mut z: Vector3<f64>) -> Option<PassiveGait> {
    let map = ReturnMap::new(model, *settings);
    let u = Controls::zeros();
    let section = |z: &Vector3<f64>| Section::new(z[0], z[1], z[2], 0.0);
    let residual =
        |z: &Vector3<f64>| -> Option<(Vector3<f64>, Jacobians<4, 6>, StepOutcome<4, 4>)> {
            let (outcome, jac) = map
                .linearize::<4, 4, 6, 10>(Linearizer::Analytic, &section(z), &u)
                .ok()?;
            let step = outcome.impact()?;
            Some((step.x_next.fixed_rows::<3>(0) - z, jac?, outcome))
        };
    let tol = 10.0 * settings.rtol.max(1e-14);
    let (mut r, mut jac, mut outcome) = residual(&z)?;
    for _ in 0..40 {
        if r.amax() <= tol {
            break;
        }
        let j = jac.a.fixed_view::<3, 3>(0, 0) - Matrix3::identity();
        let dz = j.lu().solve(&(-r))?;
        // Damped: halve until the residual decreases and the step is a touchdown.
        let mut alpha = 1.0;
        loop {
            let trial = z + dz * alpha;
            if let Some((rt, jt, ot)) = residual(&trial)
                && rt.amax() < r.amax()
            {
                (z, r, jac, outcome) = (trial, rt, jt, ot);
                break;
            }
            alpha *= 0.5;
            if alpha < 1e-4 {
                return None;
            }
        }
    }
    if r.amax() > tol {
        return None;
    }
    let step = *outcome.impact()?;
    let jacobian: Matrix3<f64> = jac.a.fixed_view::<3, 3>(0, 0).into();
    let mut eigenvalues: Vec<Complex<f64>> =
        jacobian.complex_eigenvalues().iter().copied().collect();
    eigenvalues.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    Some(PassiveGait {
        slope: model.params().slope,
        section: section(&z),
        x_minus: model.lift(&section(&z)),
        x_plus: step.q_plus,
        period: step.time,
        step_length: model.step_length(&model.lift(&section(&z))),
        jacobian,
        eigenvalues: [eigenvalues[0], eigenvalues[1], eigenvalues[2]],
        residual: r.amax(),
    })
}

/// Samples the passive swing at exact times (integrator breakpoints).
struct Sampler<'a> {
    model: &'a CompassGait,
    times: Vec<f64>,
}

impl Problem for Sampler<'_> {
    type Y = State;
    fn rhs(&self, t: f64, y: &State) -> State {
        self.model.flow(t, y, &Controls::zeros())
    }
    fn guard(&self, _y: &State) -> f64 {
        1.0
    }
    fn guard_rate(&self, _y: &State, _y_dot: &State) -> f64 {
        0.0
    }
    fn check(&self, _y: &State) -> Option<FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        &self.times
    }
}

/// Number of quintic Hermite intervals of the PD reference over one period.
pub const REFERENCE_INTERVALS: usize = 256;

/// Sample the passive swing of `gait` (state, q̇ and q̈) into a quintic
/// Hermite reference.
fn passive_reference(model: &CompassGait, gait: &PassiveGait, settings: &Settings) -> Reference<4> {
    let dt = gait.period / REFERENCE_INTERVALS as f64;
    let times: Vec<f64> = (1..=REFERENCE_INTERVALS).map(|i| i as f64 * dt).collect();
    let sampler = Sampler { model, times };
    let mut q = vec![gait.x_plus];
    let mut next = 1;
    let mut record = |r: &integrate::StepRecord<State>| {
        if next <= REFERENCE_INTERVALS && (r.t1 - next as f64 * dt).abs() < 1e-12 {
            q.push(r.y1);
            next += 1;
        }
    };
    let limits = Settings {
        t_max: gait.period * (1.0 + 1e-12),
        ..*settings
    };
    integrate::integrate(&sampler, gait.x_plus, &limits, Some(&mut record));
    // The last sample is the touchdown state itself.
    q.truncate(REFERENCE_INTERVALS);
    q.push(gait.x_minus);
    // q̇ = f(q) and, along the autonomous passive flow, q̈ = F_q(q)·f(q).
    let (q_dot, q_ddot) = q
        .iter()
        .enumerate()
        .map(|(i, qi)| {
            let (f, f_q, _) = model.flow_jacobians(i as f64 * dt, qi, &Controls::zeros());
            (f, f_q * f)
        })
        .unzip();
    Reference::from_samples(dt, q, q_dot, q_ddot)
}

/// A compass gait walker tracking its passive gait: the model the planner
/// and the command line use.
#[derive(Clone, Debug)]
pub struct Walker {
    model: CompassGait,
    gait: PassiveGait,
    settings: Settings,
}

impl Walker {
    /// Validate the parameters, find the passive gait (accurate settings) and
    /// use it as the PD reference. Steps then use `settings`.
    pub fn new(params: Params, bounds: ControlBounds, settings: Settings) -> Result<Walker, Error> {
        let model = CompassGait::new(params, bounds)?;
        settings.validate()?;
        let accurate = Settings::accurate();
        let gait = PassiveGait::find(&params, &accurate)?;
        let reference = passive_reference(&model, &gait, &accurate);
        let walker = Walker {
            model: model.with_reference(reference),
            gait,
            settings,
        };
        walker.check_settings_complete_the_gait()?;
        Ok(walker)
    }

    /// Integrator settings under which the passive gait's own step does not
    /// end in a touchdown (`t_max` below the period, `max_steps` too few)
    /// would turn every step into a "fall": a configuration error, named.
    fn check_settings_complete_the_gait(&self) -> Result<(), Error> {
        let outcome = self
            .return_map()
            .step(&self.gait.section, &Controls::zeros());
        if outcome.impact().is_some() {
            return Ok(());
        }
        let s = &self.settings;
        Err(if s.t_max <= self.gait.period {
            Error::InvalidParameter {
                field: "t_max",
                value: s.t_max,
                reason: "is shorter than the passive gait's step: no step can complete",
            }
        } else {
            Error::InvalidParameter {
                field: "max_steps",
                value: s.max_steps as f64,
                reason: "is too few integration steps (with rtol, atol, h_max) for the passive gait's own step",
            }
        })
    }

    /// The same walker with other parameters: its passive gait found by
    /// Newton from this walker's gait (no slope continuation; the full
    /// continuation of [`Walker::new`] if that fails) and the PD reference
    /// re-sampled from it. For a controller that re-estimates its model.
    pub fn with_params(&self, params: Params) -> Result<Walker, Error> {
        let model = CompassGait::new(params, *self.model.bounds())?;
        let accurate = Settings::accurate();
        let s = &self.gait.section;
        let gait = match newton(&model, &accurate, Vector3::new(s[0], s[1], s[2])) {
            Some(gait) => gait,
            None => PassiveGait::find(&params, &accurate)?,
        };
        let reference = passive_reference(&model, &gait, &accurate);
        Ok(Walker {
            // The gait is the nominal ramp's; the ground stays what it was.
            model: model
                .with_reference(reference)
                .with_heights(self.model.heights().cloned()),
            gait,
            settings: self.settings,
        })
    }

    /// The default walker: Drake's parameters on a 3° slope, accurate steps.
    pub fn default_walker() -> Result<Walker, Error> {
        Walker::new(
            Params::default(),
            ControlBounds::default(),
            Settings::accurate(),
        )
    }

    /// The same walker on uneven ground `h(s)` (`None`: the nominal ramp).
    /// The passive gait and the PD reference stay the nominal ramp's: they
    /// are the walker's nominal motion, the heights what it walks on.
    pub fn with_heights(&self, heights: Option<crate::terrain::Heights>) -> Walker {
        Walker {
            model: self.model.clone().with_heights(heights),
            ..self.clone()
        }
    }

    /// Replace the ground's height profile in place (what the walker knows now).
    pub fn set_heights(&mut self, heights: Option<crate::terrain::Heights>) {
        self.model.set_heights(heights);
    }

    pub fn model(&self) -> &CompassGait {
        &self.model
    }

    pub fn gait(&self) -> &PassiveGait {
        &self.gait
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The same walker with other integrator settings.
    pub fn with_settings(&self, settings: Settings) -> Result<Walker, Error> {
        settings.validate()?;
        let walker = Walker {
            settings,
            ..self.clone()
        };
        walker.check_settings_complete_the_gait()?;
        Ok(walker)
    }

    pub fn return_map(&self) -> ReturnMap<'_, CompassGait> {
        ReturnMap::new(&self.model, self.settings)
    }

    /// One step `P(x, u)`; `Err` only for controls outside their bounds or
    /// a non-finite state.
    pub fn step(&self, x: &Section, u: &Controls) -> Result<StepOutcome<4, 4>, Error> {
        self.check_input(x, u)?;
        Ok(self.return_map().step(x, u))
    }

    /// One step and its Jacobians by `method`.
    pub fn linearize(
        &self,
        method: Linearizer,
        x: &Section,
        u: &Controls,
    ) -> Result<(StepOutcome<4, 4>, Option<Jacobians<4, 6>>), Error> {
        self.check_input(x, u)?;
        self.return_map().linearize::<4, 4, 6, 10>(method, x, u)
    }

    fn check_input(&self, x: &Section, u: &Controls) -> Result<(), Error> {
        const NAMES: [&str; 4] = ["theta_st", "dtheta_st", "dtheta_sw", "p"];
        if let Some(i) = (0..4).find(|&i| !x[i].is_finite()) {
            return Err(Error::InvalidParameter {
                field: NAMES[i],
                value: x[i],
                reason: "must be finite",
            });
        }
        self.model.check_controls(u)
    }
}
