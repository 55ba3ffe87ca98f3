//! Shared by `tests/integrator_crate.rs` and `benches/integrator.rs`: the
//! two cases of the integrator comparison, the `differential-equations`
//! adapter (DOP853 and DOPRI5 with its event detection) and a model wrapper
//! that counts right-hand-side evaluations.
//!
//! Both integrators integrate exactly the same right-hand side
//! `model.flow(t, &q, &u)`, from the same post-impact state
//! `model.reset(&model.lift(&x), &u)`, until the same guard `model.guard(&q)`
//! crosses zero downward. The crate is also stopped at the model's
//! breakpoints (the end of the PD reference, where `f` has a kink in `t`),
//! as our integrator is: one `solve` per smooth piece.

#![allow(dead_code)]

use differential_equations::control::ControlFlag;
use differential_equations::interpolate::Interpolation;
use differential_equations::ode::ODE;
use differential_equations::prelude::{ExplicitRungeKutta, IVP, Status};
use differential_equations::solout::{
    CrossingDirection, Event, EventConfig, EventWrappedSolout, Solout,
};
use differential_equations::solution::Solution;
use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use std::sync::atomic::{AtomicUsize, Ordering};
use stepwise::gait::Walker;
use stepwise::hybrid::{FallReason, HybridModel, Real};
use stepwise::integrate::{self, Settings};
use stepwise::models::compass_gait::{CompassGait, Controls, Section, State};
use stepwise::return_map::{ReturnMap, StepOutcome};

/// The four tolerances of the comparison (rtol = atol).
pub const TOLERANCES: [f64; 4] = [1e-6, 1e-8, 1e-10, 1e-12];

/// Longest swing [s], as `Settings::accurate().t_max`.
pub const T_MAX: f64 = 3.0;

/// One step of the comparison and its independent reference.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    pub name: &'static str,
    pub x: Section,
    pub u: Controls,
    /// Reference touchdown state `[θst, θ̇st, θ̇sw]` (section rows 0–2).
    pub x_next: [f64; 3],
    /// Reference touchdown time [s].
    pub time: f64,
}

fn read_reference() -> Value {
    serde_json::from_str(stepwise::paper::REFERENCE_JSON).expect("reference JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|e| e.as_f64().expect("number"))
        .collect()
}

/// The passive step from the fixed point and the controlled step
/// (`perturbed_A` of the reference: x* + [0.01, −0.03, 0.05, 0],
/// u = [0.3, 0.2, 8, −4, 1.5, 0.5]).
///
/// Both start from the reference's own section state rather than from
/// `walker.gait().section + …`: our fixed point differs from the reference's
/// by ~1e-11 (see [`fixed_point_offset`]), and through the map's Jacobian
/// (entries up to ~60) that alone would put a ~1e-10 floor under every
/// error below. The start is the same for all integrators either way.
pub fn cases(walker: &Walker) -> [Case; 2] {
    let r = read_reference();
    let case = &r["cases"][0];
    let fp = &case["fixed_point"];
    let x_minus = floats(&fp["x_minus"]);
    let section = floats(&fp["section_x"]);
    let passive = Case {
        name: "passive",
        x: Section::from_column_slice(&section),
        u: Controls::zeros(),
        // q⁻ = [θst, θsw, θ̇st, θ̇sw] → section rows [θst, θ̇st, θ̇sw].
        x_next: [x_minus[0], x_minus[2], x_minus[3]],
        time: fp["period"].as_f64().expect("period"),
    };
    let jac = &case["jacobians"][1];
    assert_eq!(jac["label"], "perturbed_A");
    let x = Section::from_column_slice(&floats(&jac["x"]));
    let ours = walker.gait().section + Section::new(0.01, -0.03, 0.05, 0.0);
    assert!(
        (x - ours).amax() < 1e-10,
        "the reference's controlled x is x* + [0.01, −0.03, 0.05, 0]"
    );
    let u = Controls::from([0.3, 0.2, 8.0, -4.0, 1.5, 0.5]);
    assert_eq!(floats(&jac["u"]), u.as_slice());
    let xn = floats(&jac["x_next"]);
    let controlled = Case {
        name: "controlled",
        x,
        u,
        x_next: [xn[0], xn[1], xn[2]],
        time: jac["step_time"].as_f64().expect("step_time"),
    };
    [passive, controlled]
}

/// Largest difference between our passive fixed point and the reference's.
pub fn fixed_point_offset(walker: &Walker) -> f64 {
    let r = read_reference();
    let section = Section::from_column_slice(&floats(&r["cases"][0]["fixed_point"]["section_x"]));
    (walker.gait().section - section).amax()
}

/// Our two methods, as named in the tables.
pub const OURS: [(&str, integrate::Method); 2] = [
    ("ours DP5(4)", integrate::Method::Dopri5),
    ("ours DOP853", integrate::Method::Dop853),
];

/// Our settings at one tolerance with one of our methods.
pub fn settings(tol: f64, method: integrate::Method) -> Settings {
    Settings {
        rtol: tol,
        atol: tol,
        method,
        ..Settings::accurate()
    }
}

/// A touchdown: the section state's rows 0–2, the time and the cost.
#[derive(Clone, Copy, Debug)]
pub struct Touchdown {
    pub x_next: [f64; 3],
    pub time: f64,
    /// Right-hand-side evaluations.
    pub rhs: usize,
}

impl Touchdown {
    /// Largest absolute error of `[θst, θ̇st, θ̇sw]` at touchdown.
    pub fn state_error(&self, case: &Case) -> f64 {
        (0..3)
            .map(|i| (self.x_next[i] - case.x_next[i]).abs())
            .fold(0.0, f64::max)
    }
    /// Absolute error of the touchdown time [s].
    pub fn time_error(&self, case: &Case) -> f64 {
        (self.time - case.time).abs()
    }
}

/// The compass gait with a counter of `flow` evaluations (any scalar).
pub struct Counting<'a> {
    pub inner: &'a CompassGait,
    pub flows: AtomicUsize,
}

impl<'a> Counting<'a> {
    pub fn new(inner: &'a CompassGait) -> Self {
        Counting {
            inner,
            flows: AtomicUsize::new(0),
        }
    }
    pub fn take(&self) -> usize {
        self.flows.swap(0, Ordering::Relaxed)
    }
}

impl HybridModel<4, 4, 6> for Counting<'_> {
    fn control_names(&self) -> [&'static str; 6] {
        self.inner.control_names()
    }
    fn control_bounds(&self) -> (Controls, Controls) {
        self.inner.control_bounds()
    }
    fn flow<T: Real>(&self, t: T, q: &SVector<T, 4>, u: &SVector<T, 6>) -> SVector<T, 4> {
        self.flows.fetch_add(1, Ordering::Relaxed);
        self.inner.flow(t, q, u)
    }
    fn flow_jacobians(
        &self,
        t: f64,
        q: &State,
        u: &Controls,
    ) -> (State, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>) {
        self.inner.flow_jacobians(t, q, u)
    }
    fn guard<T: Real>(&self, q: &SVector<T, 4>) -> T {
        self.inner.guard(q)
    }
    fn guard_rate<T: Real>(&self, q: &SVector<T, 4>, q_dot: &SVector<T, 4>) -> T {
        self.inner.guard_rate(q, q_dot)
    }
    fn guard_gradient(&self, q: &State) -> State {
        self.inner.guard_gradient(q)
    }
    fn breakpoints(&self) -> &[f64] {
        self.inner.breakpoints()
    }
    fn check_swing(&self, q: &State) -> Option<FallReason> {
        self.inner.check_swing(q)
    }
    fn check_touchdown(&self, q_minus: &State) -> Option<FallReason> {
        self.inner.check_touchdown(q_minus)
    }
    fn reset<T: Real>(&self, q_minus: &SVector<T, 4>, u: &SVector<T, 6>) -> SVector<T, 4> {
        self.inner.reset(q_minus, u)
    }
    fn reset_jacobians(
        &self,
        q_minus: &State,
        u: &Controls,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>) {
        self.inner.reset_jacobians(q_minus, u)
    }
    fn lift<T: Real>(&self, x: &SVector<T, 4>) -> SVector<T, 4> {
        self.inner.lift(x)
    }
    fn lift_jacobian(&self, x: &Section) -> SMatrix<f64, 4, 4> {
        self.inner.lift_jacobian(x)
    }
    fn project<T: Real>(&self, q_next: &SVector<T, 4>, x: &SVector<T, 4>) -> SVector<T, 4> {
        self.inner.project(q_next, x)
    }
    fn project_jacobians(
        &self,
        q_next: &State,
        x: &Section,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 4>) {
        self.inner.project_jacobians(q_next, x)
    }
}

fn touchdown_of(outcome: StepOutcome<4, 4>, rhs: usize) -> Touchdown {
    let step = outcome
        .impact()
        .unwrap_or_else(|| panic!("no touchdown: {}", outcome.label()));
    Touchdown {
        x_next: [step.x_next[0], step.x_next[1], step.x_next[2]],
        time: step.time,
        rhs,
    }
}

/// Our integrator: `walker.with_settings(..).step(..)`.
pub fn ours(
    walker: &Walker,
    case: &Case,
    tol: f64,
    method: integrate::Method,
) -> StepOutcome<4, 4> {
    walker
        .with_settings(settings(tol, method))
        .expect("settings")
        .step(&case.x, &case.u)
        .expect("step")
}

/// Our integrator through the same return map, counting RHS evaluations.
pub fn ours_counted(
    walker: &Walker,
    case: &Case,
    tol: f64,
    method: integrate::Method,
) -> Touchdown {
    let counting = Counting::new(walker.model());
    let outcome = ReturnMap::new(&counting, settings(tol, method)).step(&case.x, &case.u);
    let counted = touchdown_of(outcome, counting.take());
    // The wrapper changes nothing but the count.
    assert_eq!(
        Some(outcome.impact()),
        Some(ours(walker, case, tol, method).impact())
    );
    counted
}

/// `differential-equations`' explicit Runge–Kutta methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Dop853,
    Dopri5,
}

impl Method {
    pub const ALL: [Method; 2] = [Method::Dop853, Method::Dopri5];
    pub fn name(self) -> &'static str {
        match self {
            Method::Dop853 => "dop853",
            Method::Dopri5 => "dopri5",
        }
    }
}

/// The swing as the crate's ODE.
pub struct SwingOde<'a, M> {
    pub model: &'a M,
    pub u: Controls,
}

impl<M: HybridModel<4, 4, 6>> ODE<f64, State> for SwingOde<'_, M> {
    #[inline]
    fn diff(&self, t: f64, y: &State, dydt: &mut State) {
        *dydt = self.model.flow(t, y, &self.u);
    }
}

/// The touchdown guard as the crate's terminal event (downward crossings).
pub struct Guard<'a, M> {
    pub model: &'a M,
}

impl<M: HybridModel<4, 4, 6>> Event<f64, State> for Guard<'_, M> {
    fn config(&self) -> EventConfig {
        EventConfig::new(CrossingDirection::Negative, Some(1))
    }
    fn event(&self, _t: f64, y: &State) -> f64 {
        self.model.guard(y)
    }
}

/// A solout that stores only the state at the end of the interval.
pub struct EndOnly {
    pub tf: f64,
}

impl Solout<f64, State> for EndOnly {
    fn solout<I>(
        &mut self,
        t_curr: f64,
        _t_prev: f64,
        y_curr: &State,
        _y_prev: &State,
        _interpolator: &mut I,
        solution: &mut Solution<f64, State>,
    ) -> ControlFlag<f64, State>
    where
        I: Interpolation<f64, State> + ?Sized,
    {
        if (self.tf - t_curr).abs() <= 1e-12 * self.tf.abs().max(1.0) {
            solution.push(t_curr, *y_curr);
        }
        ControlFlag::Continue
    }
}

/// How the crate locates the touchdown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Events {
    /// Its own `Event` detection (`EventWrappedSolout`, Brent–Dekker on the
    /// dense output), as shipped.
    Crate,
    /// Its stepping and dense output, with the crossing bracketed by the
    /// same sign test and located by a bracket-keeping Illinois iteration
    /// on the dense output ([`IllinoisTouchdown`]).
    Illinois,
}

/// A solout that stores the end of the interval, and at the first downward
/// crossing of the guard within an accepted step locates it on the dense
/// output by the Illinois method (regula falsi that keeps the bracket), to
/// |g| = 0 or a bracket of 1e-15 (1 + |t|), stores it and terminates.
pub struct IllinoisTouchdown<'a, M> {
    pub model: &'a M,
    pub tf: f64,
    pub g_prev: Option<f64>,
}

impl<M: HybridModel<4, 4, 6>> Solout<f64, State> for IllinoisTouchdown<'_, M> {
    fn solout<I>(
        &mut self,
        t_curr: f64,
        t_prev: f64,
        y_curr: &State,
        _y_prev: &State,
        interpolator: &mut I,
        solution: &mut Solution<f64, State>,
    ) -> ControlFlag<f64, State>
    where
        I: Interpolation<f64, State> + ?Sized,
    {
        let g1 = self.model.guard(y_curr);
        let g0 = self.g_prev.replace(g1);
        if let Some(g0) = g0
            && g0 > 0.0
            && g1 <= 0.0
        {
            let (mut a, mut fa, mut b, mut fb) = (t_prev, g0, t_curr, g1);
            let mut side = 0;
            let mut tc = b;
            for _ in 0..100 {
                tc = (a * fb - b * fa) / (fb - fa);
                if !(tc > a && tc < b) {
                    tc = 0.5 * (a + b);
                }
                let fc = self
                    .model
                    .guard(&interpolator.interpolate(tc).expect("interpolate"));
                if fc == 0.0 || b - a <= 1e-15 * (1.0 + tc.abs()) {
                    break;
                }
                if fc > 0.0 {
                    (a, fa) = (tc, fc);
                    if side == 1 {
                        fb *= 0.5;
                    }
                    side = 1;
                } else {
                    (b, fb) = (tc, fc);
                    if side == -1 {
                        fa *= 0.5;
                    }
                    side = -1;
                }
            }
            solution.push(tc, interpolator.interpolate(tc).expect("interpolate"));
            return ControlFlag::Terminate;
        }
        if (self.tf - t_curr).abs() <= 1e-12 * self.tf.abs().max(1.0) {
            solution.push(t_curr, *y_curr);
        }
        ControlFlag::Continue
    }
}

/// `solve` with one of the two methods (a macro: the problem types differ).
macro_rules! solve {
    ($problem:expr, $method:expr, $tol:expr) => {
        match $method {
            Method::Dop853 => $problem
                .method(ExplicitRungeKutta::dop853().rtol($tol).atol($tol))
                .solve(),
            Method::Dopri5 => $problem
                .method(ExplicitRungeKutta::dopri5().rtol($tol).atol($tol))
                .solve(),
        }
        .expect("crate solve")
    };
}

/// One step with the crate: the same impact, flow, guard and projection,
/// one `solve` per smooth piece between breakpoints. Returns the touchdown
/// and the crate's own count of function evaluations.
pub fn crate_step<M: HybridModel<4, 4, 6>>(
    model: &M,
    case: &Case,
    method: Method,
    events: Events,
    tol: f64,
) -> Touchdown {
    let q_plus = model.reset(&model.lift(&case.x), &case.u);
    let ode = SwingOde { model, u: case.u };
    let guard = Guard { model };
    // Allocation-free, so the allocation count is the crate's own.
    let bounds = model
        .breakpoints()
        .iter()
        .copied()
        .filter(|&b| b > 0.0 && b < T_MAX)
        .chain(std::iter::once(T_MAX));
    let (mut t0, mut y0, mut rhs) = (0.0, q_plus, 0);
    for tf in bounds {
        // Both solouts record only the end of the piece and the event point
        // (the default solout would also store every step).
        let solution = match events {
            Events::Crate => {
                let solout = EventWrappedSolout::new(EndOnly { tf }, &guard, t0, tf);
                solve!(IVP::ode(&ode, t0, tf, y0).solout(solout), method, tol)
            }
            Events::Illinois => {
                let solout = IllinoisTouchdown {
                    model,
                    tf,
                    g_prev: None,
                };
                solve!(IVP::ode(&ode, t0, tf, y0).solout(solout), method, tol)
            }
        };
        rhs += solution.evals.function;
        if let Status::Interrupted = solution.status {
            let (t, y) = (
                *solution.t.last().expect("t"),
                *solution.y.last().expect("y"),
            );
            let x_next = model.project(&y, &case.x);
            return Touchdown {
                x_next: [x_next[0], x_next[1], x_next[2]],
                time: t,
                rhs,
            };
        }
        // Not interrupted: the solver reached `tf`; continue from its end.
        (t0, y0) = (
            *solution.t.last().expect("t"),
            *solution.y.last().expect("y"),
        );
    }
    panic!("{}: no touchdown before {T_MAX} s", method.name());
}

/// The crate's step on the counting wrapper: its own count and ours agree.
pub fn crate_counted(
    walker: &Walker,
    case: &Case,
    method: Method,
    events: Events,
    tol: f64,
) -> Touchdown {
    let counting = Counting::new(walker.model());
    let td = crate_step(&counting, case, method, events, tol);
    let flows = counting.take();
    assert_eq!(td.rhs, flows, "the crate's evaluation count");
    td
}
