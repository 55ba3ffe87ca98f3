//! Adaptive explicit Runge–Kutta integration with event location.
//!
//! The method is Dormand–Prince 5(4) (Hairer, Nørsett & Wanner, *Solving ODEs
//! I*, §II.5) with the standard step-size controller. It is written here,
//! generic over the scalar and over the state, because the linearisers need
//! three things from one integrator that no crate offers together:
//! sensitivities integrated on exactly the same steps as the state (error
//! control on the state only), dual numbers through every stage including a
//! dual event time, and allocation-free stepping. The measured comparison
//! with the `differential-equations` crate is in `docs/integrator.md`.
//!
//! The event (touchdown) is the first downward zero crossing of the guard.
//! Once a step brackets it, the crossing is located by Newton's method on the
//! step size of a *re-taken* RK step from the step's start, so the event
//! time is consistent with the integrator's own solution to round-off
//! (~1e-14 s), not with an interpolant. For a dual scalar one further Newton
//! update in dual arithmetic gives the implicit-function derivative of the
//! event time.
//!
//! Symbols: `t` time [s], `h` step [s], `y` state, `k_i` stage slopes,
//! `rtol`/`atol` tolerances.

use num_dual::DualStruct;
use crate::hybrid::{FallReason, Real};
use nalgebra::SVector;

/// Integrator settings. Two presets: [`Settings::accurate`] (the default)
/// and [`Settings::fast`] for the planner.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// Relative tolerance of the local error. Default 1e-12.
    pub rtol: f64,
    /// Absolute tolerance of the local error. Default 1e-12.
    pub atol: f64,
    /// Largest step [s]. Default 0.1.
    pub h_max: f64,
    /// Largest number of steps in one swing. Default 100 000.
    pub max_steps: usize,
    /// Longest swing [s]; past it the step ends with no touchdown. Default 3.0.
    pub t_max: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings::accurate()
    }
}

impl Settings {
    /// Next section state to ~1e-10 (measured in `tests/integrator.rs`).
    pub fn accurate() -> Self {
        Settings { rtol: 1e-12, atol: 1e-12, h_max: 0.1, max_steps: 100_000, t_max: 3.0 }
    }

    /// Next section state to ~1e-7, several times cheaper: for the planner.
    pub fn fast() -> Self {
        Settings { rtol: 1e-8, atol: 1e-8, ..Settings::accurate() }
    }

    fn initial_step(&self) -> f64 {
        (0.2 * self.rtol.max(1e-15).powf(0.2)).min(self.h_max)
    }
}

/// A state the integrator can advance: a vector space over a [`Real`] with
/// an error norm on its primary components.
pub trait OdeState: Copy {
    type T: Real;
    fn zero() -> Self;
    /// `self += a·x`.
    fn axpy(&mut self, a: Self::T, x: &Self);
    /// `y + h Σ_j a_j k_j` (a Runge–Kutta stage). Override with a fused
    /// loop where it matters: it is the integrator's inner loop.
    #[inline]
    fn combine(y: &Self, h: Self::T, a: &[f64], k: &[Self]) -> Self {
        let mut out = *y;
        for (aj, kj) in a.iter().zip(k) {
            if *aj != 0.0 {
                out.axpy(h * *aj, kj);
            }
        }
        out
    }
    /// Hairer's scaled RMS norm of the local error estimate `h Σ e_i k_i`,
    /// taken over the primary components only (sensitivities ride on the
    /// same steps, so they need not be formed).
    fn error_norm(k: &[Self; 7], e: &[f64; 7], h: f64, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64;
}

impl<T: Real, const N: usize> OdeState for SVector<T, N> {
    type T = T;
    fn zero() -> Self {
        SVector::from_element(T::from(0.0))
    }
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        for (yi, xi) in self.iter_mut().zip(x.iter()) {
            *yi += a * *xi;
        }
    }
    fn error_norm(k: &[Self; 7], e: &[f64; 7], h: f64, y0: &Self, y1: &Self, rtol: f64, atol: f64) -> f64 {
        let sum: f64 = (0..N)
            .map(|i| {
                let err: f64 = k.iter().zip(e).map(|(ki, ei)| h * ei * ki[i].re()).sum();
                let scale = atol + rtol * y0[i].re().abs().max(y1[i].re().abs());
                (err / scale).powi(2)
            })
            .sum();
        (sum / N as f64).sqrt()
    }
}

/// An initial-value problem with a terminating event.
pub trait Problem {
    type Y: OdeState;
    /// `ẏ = rhs(t, y)`.
    fn rhs(&self, t: <Self::Y as OdeState>::T, y: &Self::Y) -> Self::Y;
    /// Event function; the integration ends at its first downward zero crossing.
    fn guard(&self, y: &Self::Y) -> <Self::Y as OdeState>::T;
    /// Time derivative of the guard along `y_dot`.
    fn guard_rate(&self, y: &Self::Y, y_dot: &Self::Y) -> <Self::Y as OdeState>::T;
    /// Checked after each accepted step.
    fn check(&self, y: &Self::Y) -> Option<FallReason>;
    /// Times the integrator must not step across.
    fn breakpoints(&self) -> &[f64];
}

/// How an integration ended.
#[derive(Clone, Copy, Debug)]
pub enum Ending<Y: OdeState> {
    /// The guard crossed zero at `t` (a dual number for dual states).
    Event { t: Y::T, y: Y, y_dot: Y, steps: usize },
    /// [`Problem::check`] reported a fall after the step ending at `t`.
    Fell { t: f64, y: Y, reason: FallReason },
    /// No event before `t_max` or `max_steps`.
    NoEvent { t: f64, y: Y, steps: usize },
    /// Reached the requested pause time `t` with no event before it.
    Paused { t: f64, y: Y, steps: usize },
}

/// One accepted step, for dense output: cubic Hermite between the two ends.
#[derive(Clone, Copy, Debug)]
pub struct StepRecord<Y> {
    pub t0: f64,
    pub y0: Y,
    pub f0: Y,
    pub t1: f64,
    pub y1: Y,
    pub f1: Y,
}

// Dormand–Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// One Dormand–Prince step from `(t, y)` with `k[0] = f(t, y)` given:
/// fills the other stage slopes `k` (`k[6] = f(t + h, y1)`) and returns `y1`.
#[inline]
fn rk_step<P: Problem>(
    p: &P,
    t: <P::Y as OdeState>::T,
    y: &P::Y,
    k: &mut [P::Y; 7],
    h: <P::Y as OdeState>::T,
) -> P::Y {
    let mut ys = *y;
    for s in 1..7 {
        ys = P::Y::combine(y, h, &A[s][..s], &k[..s]);
        k[s] = p.rhs(t + h * C[s], &ys);
    }
    // The last stage is evaluated at y1 itself (FSAL).
    ys
}

/// Integrate `p` from `t = 0`, `y0` until its event, a fall, or the limits.
/// `observer`, when given, sees every accepted step (dense output).
pub fn integrate<P: Problem>(
    p: &P,
    y0: P::Y,
    settings: &Settings,
    observer: Option<&mut dyn FnMut(&StepRecord<P::Y>)>,
) -> Ending<P::Y> {
    integrate_span(p, 0.0, y0, f64::INFINITY, settings, observer)
}

/// Integrate `p` from `(t0, y0)` until its event, a fall, the limits, or
/// the pause time `t_pause` (reached exactly, e.g. to apply a disturbance).
pub fn integrate_span<P: Problem>(
    p: &P,
    t0: f64,
    y0: P::Y,
    t_pause: f64,
    settings: &Settings,
    mut observer: Option<&mut dyn FnMut(&StepRecord<P::Y>)>,
) -> Ending<P::Y> {
    type S<P> = <<P as Problem>::Y as OdeState>::T;
    let real = |v: f64| S::<P>::from(v);
    let mut t = t0;
    let mut y = y0;
    let mut k = [p.rhs(real(t), &y); 7];
    let mut h = settings.initial_step();
    let mut g_prev = p.guard(&y).re();
    let mut steps = 0;
    let mut rejected_last = false;
    while steps < settings.max_steps && t < settings.t_max {
        if t >= t_pause {
            return Ending::Paused { t, y, steps };
        }
        let next_break = p
            .breakpoints()
            .iter()
            .copied()
            .chain(std::iter::once(t_pause))
            .filter(|&b| b > t + 1e-14)
            .fold(f64::INFINITY, f64::min);
        let h_try = h.min(next_break - t).min(settings.t_max - t).min(settings.h_max);
        let y1 = rk_step(p, real(t), &y, &mut k, real(h_try));
        let err = P::Y::error_norm(&k, &E, h_try, &y, &y1, settings.rtol, settings.atol);
        let fac = if err == 0.0 { 10.0 } else { (0.9 * err.powf(-0.2)).clamp(0.2, 10.0) };
        if !(err <= 1.0) {
            h = h_try * fac.min(1.0);
            rejected_last = true;
            if !h.is_finite() || h < 1e-14 {
                return Ending::NoEvent { t, y, steps };
            }
            continue;
        }
        steps += 1;
        let t1 = t + h_try;
        let g1 = p.guard(&y1).re();
        if g_prev > 0.0 && g1 <= 0.0 {
            let (tc, yc, fc) = locate_event(p, t, &y, &k[0], h_try, g_prev, g1);
            if let Some(obs) = observer.as_mut() {
                obs(&StepRecord { t0: t, y0: y, f0: k[0], t1: tc.re(), y1: yc, f1: fc });
            }
            return Ending::Event { t: tc, y: yc, y_dot: fc, steps };
        }
        if let Some(obs) = observer.as_mut() {
            obs(&StepRecord { t0: t, y0: y, f0: k[0], t1, y1, f1: k[6] });
        }
        if let Some(reason) = p.check(&y1) {
            return Ending::Fell { t: t1, y: y1, reason };
        }
        t = t1;
        y = y1;
        k[0] = k[6];
        g_prev = g1;
        h = h_try * if rejected_last { fac.min(1.0) } else { fac };
        rejected_last = false;
    }
    Ending::NoEvent { t, y, steps }
}

/// Newton on the length `hc` of a re-taken step from `(t, y)` so that the
/// guard vanishes at its end; `(g0, g1)` bracket the root on `[0, h]`.
fn locate_event<P: Problem>(
    p: &P,
    t: f64,
    y: &P::Y,
    k1: &P::Y,
    h: f64,
    g0: f64,
    g1: f64,
) -> (<P::Y as OdeState>::T, P::Y, P::Y) {
    type S<P> = <<P as Problem>::Y as OdeState>::T;
    let real = |v: f64| S::<P>::from(v);
    let mut k = [*k1; 7];
    let (mut lo, mut hi) = (0.0, h);
    let mut hc = h * g0 / (g0 - g1);
    for _ in 0..50 {
        let yc = rk_step(p, real(t), y, &mut k, real(hc));
        let g = p.guard(&yc).re();
        if g > 0.0 { lo = hc } else { hi = hc }
        let rate = p.guard_rate(&yc, &k[6]).re();
        let mut next = hc - g / rate;
        if !(next > lo && next < hi) || !next.is_finite() {
            next = 0.5 * (lo + hi);
        }
        let done = (next - hc).abs() <= 1e-15 * (1.0 + t + h);
        hc = next;
        if done || hi - lo <= 1e-15 * (1.0 + t + h) {
            break;
        }
    }
    // Final update in the state's own arithmetic: for dual numbers this
    // carries dt_c = −(∇φ·S)/(∇φ·ẏ) (implicit function theorem).
    let yc = rk_step(p, real(t), y, &mut k, real(hc));
    let hd = real(hc) - p.guard(&yc) / p.guard_rate(&yc, &k[6]);
    let yc = rk_step(p, real(t), y, &mut k, hd);
    (hd + t, yc, k[6])
}
