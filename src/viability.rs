//! Viability of a planned swing: how close the continuous motion inside one
//! step comes to a fall, read off the integrator's dense output.
//!
//! A step of the return map is a whole simulated swing; whether it ends in a
//! regular touchdown is a cliff in the cost that no quadratic model sees. The
//! planner therefore (a) rejects a planned step whose margins fall below hard
//! margins (`HardMargins::violated`) and (b) pays a smooth penalty as it
//! approaches them ([`Penalty`]), so that its search directions turn away
//! from the cliff before the line search has to.
//!
//! Symbols (Drake's compass-gait convention): `q = [θst, θsw, θ̇st, θ̇sw]`
//! [rad, rad, rad/s, rad/s], slope `γ` [rad]; `z = (x, u)` the section state
//! and controls of the step, `S = ∂q/∂z` the sensitivities along the swing.
//!
//! Each margin is the smallest value of a linear function `v(q)` over a
//! phase of the swing that starts at the impact and ends at an event
//! `e(q) = 0` (e rising through zero):
//!
//! * `clearance = min (θsw − θst)` [rad] while the swing leg is behind the
//!   slope normal (`θsw > γ`): Drake's witness `max(2γ − θst − θsw,
//!   θsw − θst)` is on its legs'-crossing branch exactly then, so a value at
//!   or below zero is a strike at mid-stance. At the end of the phase it
//!   equals `γ − θst`. Passive gait: 0.0827, at the end.
//! * `stance_speed = min θ̇st` [rad/s] while the stance leg is behind the
//!   vertical (`θst < 0`). At or below zero the leg falls back. Passive
//!   gait: 0.4170, just before the vertical (an interior minimum, where the
//!   swing leg's reaction turns the slowing stance leg round).
//!
//! The minimum is read where it is: at the start, at an interior minimum of
//! `v` on an accepted step's cubic Hermite interpolant (a root of its
//! derivative, a quadratic), or at the end event, located on the
//! interpolant by safeguarded Newton. Interpolating the sensitivities the
//! same way gives the exact derivative of the interpolated value (the
//! interpolant is linear in its end values and slopes, whose derivatives
//! are `S` and `Ṡ`); at the end event add the event-time term
//! `∂t_e = −(∇e·S)/(∇e·q̇)`; at the start and at an interior minimum the
//! time's own dependence drops out (the start is fixed; `v̇ = 0` there).
//! Located exactly, the margins catch a brief dip of the witness that the
//! planner's fast integrator steps over (measured, `docs/planner.md`).

use crate::integrate::StepRecord;
use crate::linearize::{Sensitivity, Start};
use crate::models::compass_gait::{CompassGait, Section, State};
use crate::terrain::Heights;
use nalgebra::SVector;

/// Hard margins [rad, rad/s] (set from the planner's settings).
#[derive(Clone, Copy, Debug)]
pub(crate) struct HardMargins {
    pub slope: f64,
    pub clearance: f64,
    pub stance_speed: f64,
}

impl HardMargins {
    /// Is a margin of the swing below its hard margin?
    pub fn violated(&self, m: &Margins) -> bool {
        m.clearance.is_some_and(|c| c.value < self.clearance)
            || m.stance_speed.is_some_and(|v| v.value < self.stance_speed)
    }
}

/// One margin and its gradient `(∂m/∂x, ∂m/∂u)` (zero when only the value
/// was asked for).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margin {
    pub value: f64,
    pub m_x: SVector<f64, 4>,
    pub m_u: SVector<f64, 6>,
}

/// The margins of one swing; `None` when its phase did not occur (the swing
/// leg starts ahead of the slope normal, the stance leg ahead of the
/// vertical): then it does not constrain the step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Margins {
    pub clearance: Option<Margin>,
    pub stance_speed: Option<Margin>,
}

/// The ground between the feet of one swing on uneven ground: where the
/// witness's legs'-crossing branch stops being the active one. On a height
/// profile the swing toe meets the ground between the feet, not the ramp:
/// Drake's corner `θsw = γ` moves to `θsw = γ − atan D`, `D` the chord
/// slope from the stance toe to the ground under the swing toe
/// (`CompassGait::branch_gap`). Read at the flat corner, the clearance of a
/// swing over ground rising ahead of the stance toe missed the part of the
/// phase where the legs pass (measured: every fall of the unified
/// controller on 1 cm rough ground was such a strike, `EXPERIMENTS.md`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ground<'a> {
    model: &'a CompassGait,
    heights: &'a Heights,
    /// The stance toe of the swing [m] and its gradient in the section
    /// state the step starts from (zero for values only).
    stance: f64,
    stance_x: Section,
    /// `(h, h′, h″)` under the stance toe, read once for the swing.
    under_stance: (f64, f64, f64),
}

impl<'a> Ground<'a> {
    /// The ground of the step from `x` of `model` (`None` on the nominal
    /// ramp); with `gradient`, the stance toe's `∂/∂x` for the margins'
    /// gradients.
    pub fn of_step(model: &'a CompassGait, x: &Section, gradient: bool) -> Option<Ground<'a>> {
        use crate::hybrid::HybridModel;
        Self::of_lifted(model, x, &model.lift(x), gradient)
    }

    /// [`Ground::of_step`] from the lift `D⁻¹(x)` (the step's own: on
    /// uneven ground a Newton solve, taken once for both).
    pub fn of_lifted(
        model: &'a CompassGait,
        x: &Section,
        lifted: &State,
        gradient: bool,
    ) -> Option<Ground<'a>> {
        use crate::hybrid::HybridModel;
        let heights = model.heights()?;
        let stance = model.stance_foothold_lifted(x, lifted);
        Some(Ground {
            model,
            heights,
            stance,
            under_stance: heights.derivatives(stance),
            stance_x: if gradient {
                model.stance_foothold_gradient(x)
            } else {
                Section::zeros()
            },
        })
    }

    /// `e(q)`, `∂e/∂q`, `∂e/∂stance` of the branch gap.
    fn gap(&self, q: &State) -> (f64, State, f64) {
        self.model
            .branch_gap_from(self.heights, q, self.stance, self.under_stance)
    }

    /// `e(q)` alone.
    fn gap_value(&self, q: &State) -> f64 {
        self.model
            .branch_gap_value_from(self.heights, q, self.stance, self.under_stance.0)
    }
}

/// A margin's definition: `min v(q)` while `e(q) < 0`, `v(q) = ∇v·q`
/// linear, `e(q) = e0 + ∇e·q` affine — or, for the clearance on uneven
/// ground, the branch gap of [`Ground`].
#[derive(Clone, Copy)]
struct Phase<'a> {
    e0: f64,
    grad_e: State,
    grad_v: State,
    ground: Option<Ground<'a>>,
}

impl<'a> Phase<'a> {
    fn clearance(slope: f64, ground: Option<Ground<'a>>) -> Phase<'a> {
        Phase {
            e0: slope,
            grad_e: State::new(0.0, -1.0, 0.0, 0.0),
            grad_v: State::new(-1.0, 1.0, 0.0, 0.0),
            ground,
        }
    }

    fn stance_speed() -> Phase<'a> {
        Phase {
            e0: 0.0,
            grad_e: State::new(1.0, 0.0, 0.0, 0.0),
            grad_v: State::new(0.0, 0.0, 1.0, 0.0),
            ground: None,
        }
    }

    fn e(&self, q: &State) -> f64 {
        match &self.ground {
            Some(g) => g.gap_value(q),
            None => self.e0 + self.grad_e.dot(q),
        }
    }

    /// Where `e` rises through zero within the step (`crossing`), from
    /// `e` at its ends, `e0 = e(y0)` and `e1 = e(y1)`.
    fn end(&self, r: &StepRecord<State>, e0: f64, e1: f64) -> Option<f64> {
        match &self.ground {
            Some(g) => crossing_by(r, e0, e1, |q| {
                let (e, grad, _) = g.gap(q);
                (e, grad)
            }),
            None => crossing(r, e0, e1, |q| self.e(q)),
        }
    }
}

/// Where in a step a margin is read.
#[derive(Clone, Copy)]
enum Point {
    /// At the start or at an interior minimum: gradient `∇v·S` at that time.
    Fixed,
    /// At the phase's end event: gradient with the event-time term.
    End,
}

/// The running minimum of one phase.
#[derive(Clone, Copy, Debug, Default)]
struct PhaseMinimum {
    over: bool,
    min: Option<Margin>,
    /// The last step's end (its bits) and `e` there: the next step starts
    /// there, and on uneven ground `e` is the branch gap, not cheap.
    last_end: Option<([u64; 4], f64)>,
}

/// The bits of a state, to tell a repeated state without `==`'s `0 = −0`.
fn bits(q: &State) -> [u64; 4] {
    [
        q[0].to_bits(),
        q[1].to_bits(),
        q[2].to_bits(),
        q[3].to_bits(),
    ]
}

impl PhaseMinimum {
    /// Updates the minimum with the step `r` (primary state); `at(point, s)`
    /// reads the margin at `s ∈ [0, 1]`.
    fn scan(&mut self, phase: &Phase, r: &StepRecord<State>, at: impl Fn(Point, f64) -> Margin) {
        if self.over {
            return;
        }
        let e0 = match self.last_end {
            Some((end, e)) if end == bits(&r.y0) => e,
            _ => phase.e(&r.y0),
        };
        if e0 >= 0.0 {
            self.over = true;
            return;
        }
        let e1 = phase.e(&r.y1);
        if phase.ground.is_some() {
            // (An affine `e` is cheaper than the comparison.)
            self.last_end = Some((bits(&r.y1), e1));
        }
        let mut keep = |m: Margin| {
            if self.min.is_none_or(|b| m.value < b.value) {
                self.min = Some(m);
            }
        };
        if r.t0 == 0.0 {
            keep(at(Point::Fixed, 0.0));
        }
        let end = phase.end(r, e0, e1);
        for s in minima(r, &phase.grad_v) {
            if s < end.unwrap_or(1.0) {
                keep(at(Point::Fixed, s));
            }
        }
        if let Some(s) = end {
            keep(at(Point::End, s));
            self.over = true;
        }
    }
}

/// Fewest points per accepted integrator step at which the swing toe's
/// height above uneven ground is checked (`MarginTracker::toe_dipped`).
pub(crate) const TOE_SAMPLES: usize = 8;

/// Most toe samples in one integrator step.
pub(crate) const TOE_SAMPLES_MAX: usize = 64;

/// Largest travel of the toe along the ramp between two toe samples [m]
/// (up to [`TOE_SAMPLES_MAX`]): a quarter of the 1 cm risers of the
/// scenarios. With 8 samples a step the samples were ≈ 1 cm of toe travel
/// apart, the width of a riser, and a toe's clip of a riser's edge could
/// fall between two: on made-up stairs of 2 m runs unified fell at step 10
/// (+2 cm) and 15 (+1.5 cm) where it now walks 30 (`EXPERIMENTS.md`,
/// "Uneven ground").
pub(crate) const TOE_SPACING: f64 = 0.0025;

/// How often a piece of a step is halved before its toe samples are
/// evaluated one by one ([`Piece::dips`]).
const TOE_SPLITS: usize = 3;

/// Fewest toe samples in a piece worth certifying as a whole (a
/// certificate costs about two samples).
const TOE_CERTIFY_MIN: usize = 3;

/// A piece `[from, to]` of an accepted step (`s`, the step's own
/// parameter), with its angles `θst`, `θsw` as cubic Bézier curves.
struct Piece {
    st: [f64; 4],
    sw: [f64; 4],
    from: f64,
    to: f64,
}

impl Piece {
    /// The whole step: the interpolant's angles as cubic Bézier curves on
    /// `s ∈ [0, 1]`.
    fn of_step(r: &StepRecord<State>) -> Piece {
        let h = r.t1 - r.t0;
        let bezier = |j: usize| {
            [
                r.y0[j],
                r.y0[j] + h * r.f0[j] / 3.0,
                r.y1[j] - h * r.f1[j] / 3.0,
                r.y1[j],
            ]
        };
        Piece {
            st: bezier(0),
            sw: bezier(1),
            from: 0.0,
            to: 1.0,
        }
    }

    /// Halves by de Casteljau at the midpoint.
    fn split(&self) -> (Piece, Piece) {
        let half = |p: &[f64; 4]| {
            let (a, b, c) = (
                0.5 * (p[0] + p[1]),
                0.5 * (p[1] + p[2]),
                0.5 * (p[2] + p[3]),
            );
            let (d, e) = (0.5 * (a + b), 0.5 * (b + c));
            let m = 0.5 * (d + e);
            ([p[0], a, d, m], [m, e, c, p[3]])
        };
        let ((st_l, st_r), (sw_l, sw_r)) = (half(&self.st), half(&self.sw));
        let mid = 0.5 * (self.from + self.to);
        (
            Piece {
                st: st_l,
                sw: sw_l,
                from: self.from,
                to: mid,
            },
            Piece {
                st: st_r,
                sw: sw_r,
                from: mid,
                to: self.to,
            },
        )
    }

    /// Does one of the toe samples `k ∈ [k0, k1)` (at `s = k/samples`, all
    /// inside the piece) dip (`dips(k)`)? The whole piece is first offered
    /// to [`CompassGait::strike_positive_over`]: where it is certain the
    /// strike branch stays positive no sample there can dip, and the
    /// samples are not evaluated; else it is halved (`splits` more times)
    /// or its samples evaluated. The same answer as evaluating every sample.
    fn dips(
        &self,
        g: &Ground,
        k0: usize,
        k1: usize,
        samples: usize,
        splits: usize,
        dips: &impl Fn(usize) -> bool,
    ) -> bool {
        if k0 >= k1 {
            return false;
        }
        if k1 - k0 < TOE_CERTIFY_MIN {
            return (k0..k1).any(dips);
        }
        if g.model
            .strike_positive_over(g.heights, g.stance, g.under_stance.0, &self.st, &self.sw)
        {
            return false;
        }
        if splits == 0 {
            return (k0..k1).any(dips);
        }
        let (left, right) = self.split();
        // The samples at or before the midpoint (`mid · samples` is exact:
        // `mid` is dyadic, `samples` ≤ 64).
        let k_mid = ((left.to * samples as f64).floor() as usize + 1).clamp(k0, k1);
        left.dips(g, k0, k_mid, samples, splits - 1, dips)
            || right.dips(g, k_mid, k1, samples, splits - 1, dips)
    }
}

/// Collects the margins of a swing from its accepted steps, in order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MarginTracker<'a> {
    slope: f64,
    ground: Option<Ground<'a>>,
    /// The toe passed below the ground inside a step ([`MarginTracker::toe_dipped`]).
    dipped: bool,
    /// The last toe-checked step's end (its bits) and the swing toe's
    /// position there (the next step starts there).
    toe_last: Option<([u64; 4], f64)>,
    clearance: PhaseMinimum,
    stance_speed: PhaseMinimum,
}

impl<'a> MarginTracker<'a> {
    pub fn new(slope: f64) -> Self {
        MarginTracker {
            slope,
            ground: None,
            dipped: false,
            toe_last: None,
            clearance: PhaseMinimum::default(),
            stance_speed: PhaseMinimum::default(),
        }
    }

    /// On uneven ground: the clearance read until the witness's true corner
    /// over `ground` ([`Ground`]); `None` keeps the ramp's.
    pub fn on(self, ground: Option<Ground<'a>>) -> Self {
        MarginTracker { ground, ..self }
    }

    /// The margins found so far.
    pub fn margins(&self) -> Margins {
        Margins {
            clearance: self.clearance.min,
            stance_speed: self.stance_speed.min,
        }
    }

    /// Values only, from a plain swing.
    pub fn observe(&mut self, r: &StepRecord<State>) {
        // Before the clearance phase's scan: a step that ends it starts on
        // the legs' branch, where the witness cannot dip.
        if self.clearance.over {
            self.scan_toe(r);
        }
        for (tracker, phase) in [
            (
                &mut self.clearance,
                Phase::clearance(self.slope, self.ground),
            ),
            (&mut self.stance_speed, Phase::stance_speed()),
        ] {
            tracker.scan(&phase, r, |_, s| Margin {
                value: phase.grad_v.dot(&r.interpolate(s)),
                m_x: SVector::zeros(),
                m_u: SVector::zeros(),
            });
        }
    }

    /// On uneven ground, past the corner (the strike branch `2e + θsw − θst`
    /// is the witness): the swing toe below the ground at one of the points
    /// inside the step — at least [`TOE_SAMPLES`], at most [`TOE_SPACING`]
    /// of toe travel apart (up to [`TOE_SAMPLES_MAX`]) — a dip the integrator's
    /// event check, which sees the witness's sign only at the ends of its
    /// steps, steps over. The plant meets the ground there (a toe scuffing a
    /// riser's edge or a bump, or an earlier touchdown): a fall for the
    /// planner ([`MarginTracker::toe_dipped`]).
    fn scan_toe(&mut self, r: &StepRecord<State>) {
        let Some(g) = self.ground.as_ref() else {
            return;
        };
        if self.dipped {
            return;
        }
        let toe = |q: &State| g.model.swing_toe(q)[0];
        let toe0 = match self.toe_last {
            Some((end, x)) if end == bits(&r.y0) => x,
            _ => toe(&r.y0),
        };
        let toe1 = toe(&r.y1);
        self.toe_last = Some((bits(&r.y1), toe1));
        let travel = (toe1 - toe0).abs();
        let samples = ((travel / TOE_SPACING).ceil() as usize).clamp(TOE_SAMPLES, TOE_SAMPLES_MAX);
        let dips = |k: usize| {
            let q = r.interpolate(k as f64 / samples as f64);
            2.0 * g.gap_value(&q) + (q[1] - q[0]) < 0.0
        };
        self.dipped = Piece::of_step(r).dips(g, 1, samples, samples, TOE_SPLITS, &dips);
    }

    /// Did the swing toe pass below the ground between the integrator's
    /// steps (uneven ground only; values only, [`MarginTracker::observe`])?
    pub fn toe_dipped(&self) -> bool {
        self.dipped
    }

    /// Values and gradients, from a swing integrated with its
    /// sensitivities (in transition form; `start` is what they map from).
    pub fn observe_sensitivity(
        &mut self,
        r: &StepRecord<Sensitivity<4, 6, 0>>,
        start: &Start<4, 4, 6, 0>,
    ) {
        let primary = hermite_primary(r);
        for (tracker, phase) in [
            (
                &mut self.clearance,
                Phase::clearance(self.slope, self.ground),
            ),
            (&mut self.stance_speed, Phase::stance_speed()),
        ] {
            tracker.scan(&phase, &primary, |point, s| {
                let (y, y_dot) = r.interpolate_with_rate(s);
                let (s_x, s_u, _) = start.full(&y.s);
                // dm/dz = ∇v·S (+ (∇v·q̇) ∂t_e at the end event,
                // ∂t_e = −(∇e·S + e_p ∂p_st/∂z)/(∇e·q̇); e_p, the branch
                // gap's dependence on the stance toe, only on uneven ground).
                let (w, stance_term) = match (point, &phase.ground) {
                    (Point::Fixed, _) => (phase.grad_v, None),
                    (Point::End, None) => (
                        phase.grad_v
                            - phase.grad_e
                                * (phase.grad_v.dot(&y_dot.q) / phase.grad_e.dot(&y_dot.q)),
                        None,
                    ),
                    (Point::End, Some(g)) => {
                        let (_, grad_e, e_p) = g.gap(&y.q);
                        let rate = phase.grad_v.dot(&y_dot.q) / grad_e.dot(&y_dot.q);
                        (
                            phase.grad_v - grad_e * rate,
                            Some(g.stance_x * (-rate * e_p)),
                        )
                    }
                };
                let m_x = s_x.transpose() * w;
                Margin {
                    value: phase.grad_v.dot(&y.q),
                    m_x: match stance_term {
                        Some(t) => m_x + t,
                        None => m_x,
                    },
                    m_u: s_u.transpose() * w,
                }
            });
        }
    }
}

/// The primary-state part of a sensitivity step record.
fn hermite_primary(r: &StepRecord<Sensitivity<4, 6, 0>>) -> StepRecord<State> {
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
/// (`e(start) < 0 ≤ e(end)`)? Bisection-safeguarded Newton on the Hermite
/// interpolant, to ~1e-14 in `s`; `e0`, `e1` are `e` at the step's ends.
/// `e` must be affine in `q`.
fn crossing(r: &StepRecord<State>, e0: f64, e1: f64, e: impl Fn(&State) -> f64) -> Option<f64> {
    let h = r.t1 - r.t0;
    // e is affine in q: its rate along s is (e(q̇) − e(0))·h.
    newton_crossing(r, e0, e1, |q, q_dot| {
        (e(q), (e(q_dot) - e(&State::zeros())) * h)
    })
}

/// [`crossing`] for an `e` that is not affine in `q`: `e(q)` returns its
/// value and gradient, and Newton's rate along `s` is `∇e(q)·q̇ h`.
fn crossing_by(
    r: &StepRecord<State>,
    e0: f64,
    e1: f64,
    e: impl Fn(&State) -> (f64, State),
) -> Option<f64> {
    let h = r.t1 - r.t0;
    newton_crossing(r, e0, e1, |q, q_dot| {
        let (g, grad) = e(q);
        (g, grad.dot(q_dot) * h)
    })
}

/// The Newton iteration of [`crossing`] from the end values `e0`, `e1`;
/// `value_and_rate(q, q̇)` gives `e` and its rate along `s`.
fn newton_crossing(
    r: &StepRecord<State>,
    e0: f64,
    e1: f64,
    value_and_rate: impl Fn(&State, &State) -> (f64, f64),
) -> Option<f64> {
    if !(e0 < 0.0 && e1 >= 0.0) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut s = e0 / (e0 - e1);
    for _ in 0..60 {
        let (q, q_dot) = r.interpolate_with_rate(s);
        let (g, rate) = value_and_rate(&q, &q_dot);
        if g < 0.0 {
            lo = s;
        } else {
            hi = s;
        }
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

/// Local minima of `v(q(s)) = ∇v·q(s)` on the step's Hermite interpolant,
/// `s ∈ [0, 1]`: roots of its derivative, a quadratic in `s`, where the
/// curvature is positive.
fn minima(r: &StepRecord<State>, grad_v: &State) -> impl Iterator<Item = f64> {
    let h = r.t1 - r.t0;
    let (y0, y1) = (grad_v.dot(&r.y0), grad_v.dot(&r.y1));
    let (g0, g1) = (h * grad_v.dot(&r.f0), h * grad_v.dot(&r.f1));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::compass_gait::{ControlBounds, Params};

    /// A linear congruential generator's uniform numbers in `[lo, hi)`.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    /// Rough ground (1 cm) and stairs of ±2 cm risers 1 cm wide.
    fn grounds() -> Vec<Heights> {
        let rough = (0..2000).map(|i| {
            let s = -1.0 + 0.0025 * i as f64;
            (
                s,
                0.01 * (7.0 * s).sin() + 0.004 * (23.0 * s).cos() + 0.002 * (61.0 * s).sin(),
            )
        });
        let stairs = |rise: f64| {
            (0..2000).map(move |i| {
                let s = -1.0 + 0.0025 * i as f64;
                let k = ((s + 1.0) / 0.3).floor();
                let f = (((s + 1.0) - 0.3 * k) / 0.01).clamp(0.0, 1.0);
                (s, rise * (k + f * f * (3.0 - 2.0 * f)))
            })
        };
        vec![
            Heights::from_points(rough).unwrap(),
            Heights::from_points(stairs(0.02)).unwrap(),
            Heights::from_points(stairs(-0.02)).unwrap(),
        ]
    }

    /// Random steps of a swing past the legs' crossing or before it, the
    /// swing toe near the ground: the toe check with its certificates gives
    /// the answer of evaluating every sample, and wherever a piece is
    /// certified the strike branch is positive at every point of it.
    #[test]
    fn the_toe_checks_certificates_never_change_its_answer() {
        let mut rng = Lcg(42);
        let (mut certified, mut dipped, mut clear) = (0, 0, 0);
        for heights in grounds() {
            let model = CompassGait::new(Params::default(), ControlBounds::default())
                .unwrap()
                .with_heights(Some(heights.clone()));
            let gamma = model.params().slope;
            for _ in 0..4000 {
                let stance = rng.next(-0.5, 2.5);
                let th_st = rng.next(-0.35, 0.35);
                // The toe on the ramp: θsw = 2γ − θst, then moved.
                let th_sw = 2.0 * gamma - th_st + rng.next(-0.05, 0.05);
                let y0 = State::new(th_st, th_sw, rng.next(0.5, 2.0), rng.next(-2.0, 1.0));
                let f0 = State::new(y0[2], y0[3], rng.next(-3.0, 3.0), rng.next(-8.0, 8.0));
                let h = rng.next(0.001, 0.06);
                let mut y1 = y0 + f0 * h;
                y1[2] += rng.next(-0.1, 0.1);
                y1[3] += rng.next(-0.3, 0.3);
                let f1 = State::new(y1[2], y1[3], f0[2], f0[3] + rng.next(-1.0, 1.0));
                let r = StepRecord {
                    t0: 0.1,
                    y0,
                    f0,
                    t1: 0.1 + h,
                    y1,
                    f1,
                };
                let g = Ground {
                    model: &model,
                    heights: &heights,
                    stance,
                    stance_x: Section::zeros(),
                    under_stance: heights.derivatives(stance),
                };
                let strike = |q: &State| 2.0 * g.gap_value(q) + (q[1] - q[0]);
                let samples = 8 + (rng.next(0.0, 57.0) as usize);
                let dips = |k: usize| strike(&r.interpolate(k as f64 / samples as f64)) < 0.0;
                let every = (1..samples).any(dips);
                let piece = Piece::of_step(&r);
                assert_eq!(
                    piece.dips(&g, 1, samples, samples, TOE_SPLITS, &dips),
                    every,
                    "{r:?}"
                );
                if model.strike_positive_over(
                    &heights,
                    stance,
                    g.under_stance.0,
                    &piece.st,
                    &piece.sw,
                ) {
                    certified += 1;
                    for k in 0..=1000 {
                        let q = r.interpolate(k as f64 / 1000.0);
                        assert!(strike(&q) > 0.0, "{r:?} at {k}");
                    }
                }
                if every {
                    dipped += 1;
                } else {
                    clear += 1;
                }
            }
        }
        // Every kind occurred.
        assert!(
            certified > 500 && dipped > 500 && clear > 500,
            "{certified} {dipped} {clear}"
        );
    }
}
