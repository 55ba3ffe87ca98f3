//! Viability of a planned swing: how close the continuous motion inside one
//! step comes to a fall, read off the integrator's dense output.
//!
//! A step of the return map is a whole simulated swing; whether it ends in a
//! regular touchdown is a cliff in the cost that no quadratic model sees. The
//! planner therefore (a) rejects a planned step that comes within a hard
//! margin of a fall ([`near_fall`]) and (b) pays a smooth penalty as it
//! approaches the margins ([`Penalty`]), so that its search directions turn
//! away from the cliff before the line search has to.
//!
//! Symbols (Drake's compass-gait convention): `q = [θst, θsw, θ̇st, θ̇sw]`
//! [rad, rad, rad/s, rad/s], slope `γ` [rad]; `z = (x, u)` the section state
//! and controls of the step, `S = ∂q/∂z` the sensitivities along the swing.
//!
//! The two margins, each the value of a smooth function at an event of the
//! motion (so smooth in `z`):
//!
//! * `clearance = γ − θst` [rad] when the swing leg passes the slope normal
//!   (`θsw` falls through `γ`). Drake's witness `max(2γ − θst − θsw,
//!   θsw − θst)` switches there from the legs' crossing to the toe height,
//!   both equal to `γ − θst`: a negative value means the witness reached zero
//!   on the crossing branch, a strike at mid-stance. Passive gait: 0.0827.
//! * `stance_speed = min θ̇st` [rad/s] while the stance leg is behind the
//!   vertical, from the impact until it passes the vertical (`θst` rises
//!   through 0): read at the start, at interior minima (`θ̈st = 0`, where
//!   the hip torque turns the slowing leg round) or at the vertical. At or
//!   below zero the leg falls back. Passive gait: 0.4170, just before the
//!   vertical.
//!
//! Event times and states come from the cubic Hermite interpolant of each
//! accepted integrator step. Interpolating the sensitivities the same way
//! gives the exact derivative of the interpolated value (the interpolant is
//! linear in its end values and slopes, whose derivatives are `S` and `Ṡ`),
//! plus the event-time term `∂t_e = −(∇e·S)/(∇e·q̇)`.

use crate::integrate::{OdeState, StepRecord};
use crate::linearize::Sensitivity;
use crate::models::compass_gait::State;
use nalgebra::SVector;

/// Hermite samples per accepted step for the hard checks: at the fast
/// setting an accepted step moves the witness by ≲ 0.06 rad, so 16 samples
/// resolve it to ≲ 0.004 rad.
const SAMPLES: usize = 16;

/// Hard margins [rad, rad/s] (see [`crate::planner::PlannerSettings`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct HardMargins {
    pub slope: f64,
    pub clearance: f64,
    pub stance_speed: f64,
}

impl HardMargins {
    /// Is a located margin below its hard margin? The events are found
    /// exactly on the dense output, so this catches a brief dip of the
    /// witness between the samples of [`near_fall`] (a strike the fast
    /// integrator stepped over: measured, `docs/planner.md`).
    pub fn violated(&self, m: &Margins) -> bool {
        m.clearance.is_some_and(|c| c.value < self.clearance)
            || m.stance_speed.is_some_and(|v| v.value < self.stance_speed)
    }
}

/// Does the swing on `r` come within a hard margin of a fall the planner's
/// fast integrator may not resolve the way the plant's accurate one does?
/// Checked on [`SAMPLES`] Hermite samples of the step:
///
/// * mid-stance strike: while the crossing branch `b = θsw − θst` of the
///   witness is active (`b > a`, `a = 2γ − θst − θsw`), `b < clearance`;
/// * falling back: behind the vertical (`θst < 0`), `θ̇st < stance_speed`.
pub(crate) fn near_fall(r: &StepRecord<State>, m: &HardMargins) -> bool {
    (0..=SAMPLES).any(|i| {
        let (q, _) = hermite(r, i as f64 / SAMPLES as f64);
        let a = 2.0 * m.slope - q[0] - q[1];
        let b = q[1] - q[0];
        (b > a && b < m.clearance) || (q[0] < 0.0 && q[2] < m.stance_speed)
    })
}

/// One margin and its gradient `(∂m/∂x, ∂m/∂u)` (zero when only the value
/// was asked for).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margin {
    pub value: f64,
    pub m_x: SVector<f64, 4>,
    pub m_u: SVector<f64, 6>,
}

/// The margins of one swing; `None` when its event did not occur before the
/// touchdown (then it does not constrain the step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Margins {
    pub clearance: Option<Margin>,
    pub stance_speed: Option<Margin>,
}

/// The two events, as `e(q)` rising through zero, and the value read there.
#[derive(Clone, Copy)]
enum Event {
    /// `e = γ − θsw`, value `γ − θst`.
    SwingPassesNormal,
    /// `e = θst`, value `θ̇st`.
    StancePassesVertical,
}

impl Event {
    fn e(self, q: &State, slope: f64) -> f64 {
        match self {
            Event::SwingPassesNormal => slope - q[1],
            Event::StancePassesVertical => q[0],
        }
    }
    /// `∇e` and `∇v` (constant: both are linear in `q`).
    fn gradients(self) -> (State, State) {
        match self {
            Event::SwingPassesNormal => (
                State::new(0.0, -1.0, 0.0, 0.0),
                State::new(-1.0, 0.0, 0.0, 0.0),
            ),
            Event::StancePassesVertical => (
                State::new(1.0, 0.0, 0.0, 0.0),
                State::new(0.0, 0.0, 1.0, 0.0),
            ),
        }
    }
    fn value(self, q: &State, slope: f64) -> f64 {
        match self {
            Event::SwingPassesNormal => slope - q[0],
            Event::StancePassesVertical => q[2],
        }
    }
}

/// Where in a step a margin is read.
#[derive(Clone, Copy)]
enum Point {
    /// At an event: value and gradient with the event-time term.
    Event(Event),
    /// At a time where `θ̇st` is smallest (the start of the step, or a
    /// minimum inside it): value `θ̇st`, gradient `∂θ̇st/∂z` at that time (the
    /// time's own dependence drops out: `θ̈st = 0` there, or the start is
    /// fixed).
    SpeedMinimum,
}

/// Collects the margins of a swing from its accepted steps, in order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MarginTracker {
    slope: f64,
    /// The stance leg has passed the vertical (its phase behind it is over).
    passed_vertical: bool,
    pub margins: Margins,
}

impl MarginTracker {
    pub fn new(slope: f64) -> Self {
        MarginTracker {
            slope,
            passed_vertical: false,
            margins: Margins::default(),
        }
    }

    /// Values only, from a plain swing.
    pub fn observe(&mut self, r: &StepRecord<State>) {
        let slope = self.slope;
        self.scan(r, |point, s| {
            let (q, _) = hermite(r, s);
            Margin {
                value: match point {
                    Point::Event(event) => event.value(&q, slope),
                    Point::SpeedMinimum => q[2],
                },
                m_x: SVector::zeros(),
                m_u: SVector::zeros(),
            }
        });
    }

    /// Values and gradients, from a swing integrated with its sensitivities.
    pub fn observe_sensitivity(&mut self, r: &StepRecord<Sensitivity<4, 4, 6>>) {
        let slope = self.slope;
        self.scan(&hermite_primary(r), |point, s| {
            let (y, y_dot) = hermite(r, s);
            match point {
                Point::Event(event) => {
                    let (grad_e, grad_v) = event.gradients();
                    // dm/dz = ∇v·S + (∇v·q̇) ∂t_e,  ∂t_e = −(∇e·S)/(∇e·q̇).
                    let w = grad_v - grad_e * (grad_v.dot(&y_dot.q) / grad_e.dot(&y_dot.q));
                    Margin {
                        value: event.value(&y.q, slope),
                        m_x: y.s_x.transpose() * w,
                        m_u: y.s_u.transpose() * w,
                    }
                }
                Point::SpeedMinimum => Margin {
                    value: y.q[2],
                    m_x: y.s_x.row(2).transpose(),
                    m_u: y.s_u.row(2).transpose(),
                },
            }
        });
    }

    /// Finds the margins' points in the step `r` (primary state) and reads
    /// them with `at(point, s)`.
    fn scan(&mut self, r: &StepRecord<State>, at: impl Fn(Point, f64) -> Margin) {
        let slope = self.slope;
        if self.margins.clearance.is_none() {
            self.margins.clearance = crossing(r, |q| Event::SwingPassesNormal.e(q, slope))
                .map(|s| at(Point::Event(Event::SwingPassesNormal), s));
        }
        // stance_speed: min of θ̇st while the stance leg is behind the
        // vertical, from the start of the step to its passing the vertical.
        if self.passed_vertical || r.y0[0] >= 0.0 {
            self.passed_vertical = true;
            return;
        }
        let mut keep = |m: Margin| {
            if self.margins.stance_speed.is_none_or(|b| m.value < b.value) {
                self.margins.stance_speed = Some(m);
            }
        };
        if r.t0 == 0.0 {
            keep(at(Point::SpeedMinimum, 0.0));
        }
        let pass = crossing(r, |q| Event::StancePassesVertical.e(q, slope));
        let end = pass.unwrap_or(1.0);
        for s in speed_minima(r) {
            if s < end {
                keep(at(Point::SpeedMinimum, s));
            }
        }
        if let Some(s) = pass {
            keep(at(Point::Event(Event::StancePassesVertical), s));
            self.passed_vertical = true;
        }
    }
}

/// Local minima of `θ̇st` on the step's Hermite interpolant, `s ∈ [0, 1]`:
/// roots of its derivative, a quadratic in `s`, where the curvature is
/// positive.
fn speed_minima(r: &StepRecord<State>) -> impl Iterator<Item = f64> {
    let h = r.t1 - r.t0;
    let (y0, y1, g0, g1) = (r.y0[2], r.y1[2], h * r.f0[2], h * r.f1[2]);
    // d/ds of y0 h00 + g0 h10 + y1 h01 + g1 h11 = a s² + b s + c.
    let a = 6.0 * y0 + 3.0 * g0 - 6.0 * y1 + 3.0 * g1;
    let b = -6.0 * y0 - 4.0 * g0 + 6.0 * y1 - 2.0 * g1;
    let c = g0;
    let roots = if a.abs() < 1e-300 {
        [(b != 0.0).then(|| -c / b), None]
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            [None, None]
        } else {
            // Stable quadratic roots.
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            [Some(q / a), (q != 0.0).then(|| c / q)]
        }
    };
    roots
        .into_iter()
        .flatten()
        .filter(move |&s| (0.0..=1.0).contains(&s) && 2.0 * a * s + b > 0.0)
}

/// The primary-state part of a sensitivity step record.
fn hermite_primary(r: &StepRecord<Sensitivity<4, 4, 6>>) -> StepRecord<State> {
    StepRecord {
        t0: r.t0,
        y0: r.y0.q,
        f0: r.f0.q,
        t1: r.t1,
        y1: r.y1.q,
        f1: r.f1.q,
    }
}

/// Where on `[0, 1]` does `e(q(s))` rise through zero within the step
/// (`e(start) < 0 ≤ e(end)`)? Bisection safeguarded Newton on the Hermite
/// interpolant, to ~1e-13 in `s`.
fn crossing(r: &StepRecord<State>, e: impl Fn(&State) -> f64) -> Option<f64> {
    let (e0, e1) = (e(&r.y0), e(&r.y1));
    if !(e0 < 0.0 && e1 >= 0.0) {
        return None;
    }
    let h = r.t1 - r.t0;
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut s = e0 / (e0 - e1);
    for _ in 0..60 {
        let (q, q_dot) = hermite(r, s);
        let g = e(&q);
        if g < 0.0 {
            lo = s;
        } else {
            hi = s;
        }
        // e is linear in q: its rate along s is e(q̇)·h − e(0).
        let rate = (e(&q_dot) - e(&State::zeros())) * h;
        let mut next = s - g / rate;
        if !(next > lo && next < hi && next.is_finite()) {
            next = 0.5 * (lo + hi);
        }
        let done = (next - s).abs() < 1e-14 || hi - lo < 1e-14;
        s = next;
        if done {
            break;
        }
    }
    Some(s)
}

/// The cubic Hermite interpolant of an accepted step at `s ∈ [0, 1]` and its
/// time derivative.
fn hermite<Y: OdeState<T = f64>>(r: &StepRecord<Y>, s: f64) -> (Y, Y) {
    let h = r.t1 - r.t0;
    let (s2, s3) = (s * s, s * s * s);
    let mut y = Y::zero();
    y.axpy(2.0 * s3 - 3.0 * s2 + 1.0, &r.y0);
    y.axpy(h * (s3 - 2.0 * s2 + s), &r.f0);
    y.axpy(-2.0 * s3 + 3.0 * s2, &r.y1);
    y.axpy(h * (s3 - s2), &r.f1);
    let mut y_dot = Y::zero();
    if h > 0.0 {
        y_dot.axpy((6.0 * s2 - 6.0 * s) / h, &r.y0);
        y_dot.axpy(3.0 * s2 - 4.0 * s + 1.0, &r.f0);
        y_dot.axpy((-6.0 * s2 + 6.0 * s) / h, &r.y1);
        y_dot.axpy(3.0 * s2 - 2.0 * s, &r.f1);
    }
    (y, y_dot)
}

/// The soft part: `½ w ((s − m)/(s − h))²` for each margin `m` below its
/// soft threshold `s` (`h` its hard margin, where the penalty reaches
/// `½ w`), with its Gauss–Newton expansion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Penalty {
    /// Weight `w` [–]: the penalty at a hard margin is `½ w`.
    pub weight: f64,
    /// Hard and soft clearance [rad].
    pub clearance: (f64, f64),
    /// Hard and soft stance speed [rad/s].
    pub stance_speed: (f64, f64),
}

impl Penalty {
    fn terms(&self, m: &Margins) -> impl Iterator<Item = (Margin, f64, f64)> {
        let pair = |margin: Option<Margin>, (hard, soft): (f64, f64)| {
            margin
                .filter(|mg| self.weight > 0.0 && soft > hard && mg.value < soft)
                .map(|mg| (mg, (soft - mg.value) / (soft - hard), soft - hard))
        };
        [
            pair(m.clearance, self.clearance),
            pair(m.stance_speed, self.stance_speed),
        ]
        .into_iter()
        .flatten()
    }

    /// The penalty's value.
    pub fn value(&self, m: &Margins) -> f64 {
        self.terms(m)
            .map(|(_, r, _)| 0.5 * self.weight * r * r)
            .sum()
    }

    /// Value and Gauss–Newton expansion in `(x, u)`.
    pub fn expansion(&self, m: &Margins) -> crate::cost::StageExpansion<4, 6> {
        let mut e = crate::cost::StageExpansion::zero();
        for (mg, r, width) in self.terms(m) {
            let w = self.weight;
            let d = -w * r / width;
            let c = w / (width * width);
            e.l += 0.5 * w * r * r;
            e.l_x += mg.m_x * d;
            e.l_u += mg.m_u * d;
            e.l_xx += mg.m_x * mg.m_x.transpose() * c;
            e.l_uu += mg.m_u * mg.m_u.transpose() * c;
            e.l_ux += mg.m_u * mg.m_x.transpose() * c;
        }
        e
    }
}
