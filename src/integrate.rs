//! Adaptive explicit Runge–Kutta integration with event location.
//!
//! Two embedded pairs, chosen by value ([`Method`]), both with the standard
//! step-size controller:
//!
//! - [`Method::Dopri5`]: Dormand–Prince 5(4) (Hairer, Nørsett & Wanner,
//!   *Solving ODEs I*, §II.5, Table 5.2), 6 right-hand-side evaluations per
//!   step (first same as last).
//! - [`Method::Dop853`]: Dormand–Prince 8(5,3) (same book, §II.10, the
//!   coefficients of Hairer's `dop853.f`), 12 evaluations per step (the
//!   last, at the new state, is reused as the next step's first). Its error
//!   estimate combines the 5th- and the 3rd-order embedded estimators,
//!   `err = err5² / √(err5² + 0.01·err3²)` (*ibid.*, p. 255 and `dop853.f`).
//!
//! It is written here, generic over the scalar and over the state, because
//! the linearisers need three things from one integrator that no crate
//! offers together: sensitivities integrated on exactly the same steps as
//! the state (error control on the state only), dual numbers through every
//! stage including a dual event time, and allocation-free stepping. The
//! measured comparison with the `differential-equations` crate and between
//! the two methods is in `docs/integrator.md`.
//!
//! The event (touchdown) is the first downward zero crossing of the guard.
//! Once a step brackets it, the crossing is located by Newton's method on the
//! step size of a *re-taken* RK step from the step's start, so the event
//! time is consistent with the integrator's own solution to round-off
//! (~1e-15 s), not with an interpolant. A cubic Hermite model of the guard
//! only proposes the step sizes, so that few re-taken steps are needed
//! (`locate_event`). For a dual scalar one further Newton update in dual
//! arithmetic gives the implicit-function derivative of the event time.
//!
//! Symbols: `t` time [s], `h` step [s], `y` state, `k_i` stage slopes,
//! `rtol`/`atol` tolerances.

use crate::hybrid::{FallReason, Real, is_plain_f64};
use nalgebra::SVector;
use num_dual::DualStruct;

/// The Runge–Kutta pair of the integrator.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Dormand–Prince 5(4): 6 RHS evaluations per step.
    #[default]
    Dopri5,
    /// Dormand–Prince 8(5,3): 12 RHS evaluations per step, far fewer steps
    /// at tight tolerances.
    Dop853,
}

/// Integrator settings. Two presets: [`Settings::accurate`] (the default)
/// and [`Settings::fast`] for the planner.
///
/// Deserialising a `Settings` on its own fills the keys not given from
/// [`Settings::accurate`]. A table whose documented default is another
/// preset is read with [`Settings::over`] (serde `deserialize_with`, e.g.
/// [`fast_preset`]), so that a key left out keeps that preset's value.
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
    /// The Runge–Kutta pair. Default (and when absent from a serialised
    /// `Settings`) [`Method::Dopri5`]; [`Settings::fast`] uses
    /// [`Method::Dop853`].
    #[serde(default)]
    pub method: Method,
}

impl Default for Settings {
    fn default() -> Self {
        Settings::accurate()
    }
}

impl Settings {
    /// Next section state to ~1e-10 (checked in `tests/reference.rs`), with
    /// [`Method::Dopri5`]. With the C² PD reference, DOP853 at 1e-13 meets
    /// the accuracy with half the RHS evaluations, but its longer steps miss
    /// brief mid-stance strikes that DOPRI5 catches (`docs/integrator.md`).
    pub fn accurate() -> Self {
        Settings {
            rtol: 1e-12,
            atol: 1e-12,
            h_max: 0.1,
            max_steps: 100_000,
            t_max: 3.0,
            method: Method::Dopri5,
        }
    }

    /// Next section state to ~1e-7 (checked in `tests/reference.rs`), several
    /// times cheaper: for the planner. [`Method::Dop853`] at rtol = atol =
    /// 1e-7: 10–25 % less work than DOPRI5 at 1e-8, and more accurate
    /// (≤ 1e-8 measured; `docs/integrator.md`).
    pub fn fast() -> Self {
        Settings {
            rtol: 1e-7,
            atol: 1e-7,
            method: Method::Dop853,
            ..Settings::accurate()
        }
    }

    /// Check each tolerance, step and time limit is finite and > 0, each
    /// tolerance at most [`MAX_TOLERANCE`], and `max_steps ≥ 1`; the error
    /// names the field.
    pub fn validate(&self) -> Result<(), crate::error::Error> {
        for (field, value) in [
            ("rtol", self.rtol),
            ("atol", self.atol),
            ("h_max", self.h_max),
            ("t_max", self.t_max),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(crate::error::Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be a finite number > 0",
                });
            }
        }
        for (field, value) in [("rtol", self.rtol), ("atol", self.atol)] {
            if value > MAX_TOLERANCE {
                return Err(crate::error::Error::InvalidParameter {
                    field,
                    value,
                    reason: "must be at most 0.1 (a larger tolerance does not integrate the step)",
                });
            }
        }
        if self.max_steps == 0 {
            return Err(crate::error::Error::InvalidParameter {
                field: "max_steps",
                value: 0.0,
                reason: "must be ≥ 1",
            });
        }
        Ok(())
    }
}

/// Largest `rtol` and `atol` accepted: a local error of 10 % per step
/// leaves nothing of the step's dynamics (the presets use 1e-12 and 1e-7).
pub const MAX_TOLERANCE: f64 = 0.1;

/// The keys of a serialised [`Settings`], each optional.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialSettings {
    rtol: Option<f64>,
    atol: Option<f64>,
    h_max: Option<f64>,
    max_steps: Option<usize>,
    t_max: Option<f64>,
    method: Option<Method>,
}

impl Settings {
    /// Deserialise a (possibly partial) settings table: every key given
    /// replaces `preset`'s, every key left out keeps it.
    pub fn over<'de, D: serde::Deserializer<'de>>(
        preset: Settings,
        deserializer: D,
    ) -> Result<Settings, D::Error> {
        let p = <PartialSettings as serde::Deserialize>::deserialize(deserializer)?;
        Ok(Settings {
            rtol: p.rtol.unwrap_or(preset.rtol),
            atol: p.atol.unwrap_or(preset.atol),
            h_max: p.h_max.unwrap_or(preset.h_max),
            max_steps: p.max_steps.unwrap_or(preset.max_steps),
            t_max: p.t_max.unwrap_or(preset.t_max),
            method: p.method.unwrap_or(preset.method),
        })
    }
}

/// Serde `deserialize_with` for a settings table whose default is
/// [`Settings::fast`]: the keys left out are the fast preset's.
pub fn fast_preset<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Settings, D::Error> {
    Settings::over(Settings::fast(), deserializer)
}

/// Serde `deserialize_with` for a settings table whose default is
/// [`Settings::accurate`]: the keys left out are the accurate preset's.
pub fn accurate_preset<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<Settings>, D::Error> {
    Settings::over(Settings::accurate(), deserializer).map(Some)
}

/// A state the integrator can advance: a vector space over a [`Real`] with
/// an error measure on its primary components.
pub trait OdeState: Copy {
    type T: Real;
    fn zero() -> Self;
    /// `self += a·x`.
    fn axpy(&mut self, a: Self::T, x: &Self);
    /// `y + h Σ_j a_j k_j` (a Runge–Kutta stage). Override with a fused
    /// loop where it matters: it is the integrator's inner loop.
    #[inline(always)]
    fn combine(y: &Self, h: Self::T, a: &[f64], k: &[Self]) -> Self {
        let mut out = *y;
        for (aj, kj) in a.iter().zip(k) {
            if *aj != 0.0 {
                out.axpy(h * *aj, kj);
            }
        }
        out
    }
    /// [`OdeState::combine`] written into `out` (a large state is not
    /// copied once more).
    #[inline(always)]
    fn combine_into(out: &mut Self, y: &Self, h: Self::T, a: &[f64], k: &[Self]) {
        *out = Self::combine(y, h, a, k);
    }
    /// [`OdeState::combine_into`] on the primary components only (those of
    /// the error measure, the guard and its rate); the others of `out` are
    /// left as they are. For the event location's trial steps
    /// ([`Problem::PRIMARY_TRIALS`]). Default: the full sum.
    #[inline(always)]
    fn combine_primary_into(out: &mut Self, y: &Self, h: Self::T, a: &[f64], k: &[Self]) {
        Self::combine_into(out, y, h, a, k);
    }
    /// For each of the `R` local error estimates `est = h Σ_j e_rj k_j`,
    /// Hairer's scaled mean square `(1/n) Σ_i (est_i / sc_i)²` with
    /// `sc_i = atol + rtol·max(|y0_i|, |y1_i|)`, taken over the `n` primary
    /// components only (sensitivities ride on the same steps, so they need
    /// not be formed). The method turns these into its error norm.
    fn error_mean_squares<const S: usize, const R: usize>(
        k: &[Self; S],
        e: &[[f64; S]; R],
        h: f64,
        y0: &Self,
        y1: &Self,
        rtol: f64,
        atol: f64,
    ) -> [f64; R];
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
    fn error_mean_squares<const S: usize, const R: usize>(
        k: &[Self; S],
        e: &[[f64; S]; R],
        h: f64,
        y0: &Self,
        y1: &Self,
        rtol: f64,
        atol: f64,
    ) -> [f64; R] {
        let mut sums = [0.0; R];
        for i in 0..N {
            // A non-finite state has no error estimate (`f64::max` would
            // hide a NaN in the scale): the step is rejected as such.
            if !y1[i].re().is_finite() {
                return [f64::NAN; R];
            }
            let scale = atol + rtol * y0[i].re().abs().max(y1[i].re().abs());
            for (sum, er) in sums.iter_mut().zip(e) {
                // The weights are the method's constants: the zero ones
                // drop out at compile time.
                let err: f64 = k.iter().zip(er).map(|(kj, ej)| h * ej * kj[i].re()).sum();
                *sum += (err / scale).powi(2);
            }
        }
        sums.map(|s| s / N as f64)
    }
}

/// An initial-value problem with a terminating event.
pub trait Problem {
    type Y: OdeState;
    /// `ẏ = rhs(t, y)`.
    fn rhs(&self, t: <Self::Y as OdeState>::T, y: &Self::Y) -> Self::Y;
    /// [`Problem::rhs`] written into `out` (a large state is not copied
    /// once more).
    #[inline(always)]
    fn rhs_into(&self, t: <Self::Y as OdeState>::T, y: &Self::Y, out: &mut Self::Y) {
        *out = self.rhs(t, y);
    }
    /// Whether [`Problem::rhs_primary_into`] is cheaper than
    /// [`Problem::rhs_into`]: then the event location's re-taken steps
    /// carry the primary components only, and one full step at the root
    /// adds the rest. Default `false` (every re-taken step is full).
    const PRIMARY_TRIALS: bool = false;
    /// [`Problem::rhs_into`] on the primary components only (the others of
    /// `out` are left as they are), equal to its primary components to the
    /// bit. Default: the full right-hand side.
    #[inline(always)]
    fn rhs_primary_into(&self, t: <Self::Y as OdeState>::T, y: &Self::Y, out: &mut Self::Y) {
        self.rhs_into(t, y, out);
    }
    /// Event function; the integration ends at its first downward zero
    /// crossing. With [`Problem::PRIMARY_TRIALS`] it (and
    /// [`Problem::guard_rate`]) must read the primary components only.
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
    Event {
        t: Y::T,
        y: Y,
        y_dot: Y,
        steps: usize,
    },
    /// [`Problem::check`] reported a fall after the step ending at `t`.
    Fell { t: f64, y: Y, reason: FallReason },
    /// No event before `t_max` or `max_steps` (accepted and rejected
    /// steps together), or the step size fell below 1e-14 s.
    NoEvent { t: f64, y: Y, steps: usize },
    /// The solution left the finite numbers: every step from `(t, y)`,
    /// down to 1e-14 s, gave a non-finite state or error estimate (or `y`
    /// itself is not finite). No event was found.
    Diverged { t: f64, y: Y, steps: usize },
    /// Reached the requested pause time `t` with no event before it.
    Paused { t: f64, y: Y, steps: usize },
}

/// Receives every accepted step (dense output).
pub type Observer<'a, Y> = Option<&'a mut dyn FnMut(&StepRecord<Y>)>;

/// An [`Observer`] that may stop the integration: `false` after an accepted
/// step ends it there, reported as [`Ending::Paused`] at that step's end
/// (for a caller that knows the outcome already, e.g. a swing that broke a
/// hard margin).
pub type Watcher<'a, Y> = Option<&'a mut dyn FnMut(&StepRecord<Y>) -> bool>;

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

impl<Y: OdeState<T = f64>> StepRecord<Y> {
    /// The step's cubic Hermite interpolant at `s ∈ [0, 1]` (the dense
    /// output of every consumer: trajectory samples, quadratures, margins).
    pub fn interpolate(&self, s: f64) -> Y {
        // The value alone (the margins' toe checks call this thousands of
        // times a swing), the same sums as `interpolate_with_rate`'s.
        let h = self.t1 - self.t0;
        let (s2, s3) = (s * s, s * s * s);
        let mut y = Y::zero();
        y.axpy(2.0 * s3 - 3.0 * s2 + 1.0, &self.y0);
        y.axpy(h * (s3 - 2.0 * s2 + s), &self.f0);
        y.axpy(-2.0 * s3 + 3.0 * s2, &self.y1);
        y.axpy(h * (s3 - s2), &self.f1);
        y
    }

    /// The cubic Hermite interpolant at `s ∈ [0, 1]` and its time derivative.
    pub fn interpolate_with_rate(&self, s: f64) -> (Y, Y) {
        let h = self.t1 - self.t0;
        let s2 = s * s;
        let y = self.interpolate(s);
        let mut y_dot = Y::zero();
        if h > 0.0 {
            y_dot.axpy((6.0 * s2 - 6.0 * s) / h, &self.y0);
            y_dot.axpy(3.0 * s2 - 4.0 * s + 1.0, &self.f0);
            y_dot.axpy((-6.0 * s2 + 6.0 * s) / h, &self.y1);
            y_dot.axpy(3.0 * s2 - 2.0 * s, &self.f1);
        }
        (y, y_dot)
    }
}

/// An embedded explicit Runge–Kutta pair with `S` stages, the last of which
/// is `f(t + h, y1)` (reused as the next step's first), and `R` error
/// estimators.
trait Pair<const S: usize, const R: usize> {
    /// Nodes `c`; `C[S − 1] = 1`.
    const C: [f64; S];
    /// Stage coefficients `a` (row `s` uses its first `s` entries); the last
    /// row is the propagating solution's weights `b`, so its stage is
    /// `y1` itself.
    const A: [[f64; S]; S];
    /// Error estimator weights: estimate `r` is `h Σ_j E[r][j] k_j`.
    const E: [[f64; S]; R];
    /// Step-size exponent `1/(q + 1)`, `q` the order the error norm scales with.
    const EXPONENT: f64;
    /// Bounds of the step-size ratio.
    const FAC_MIN: f64;
    const FAC_MAX: f64;
    /// The error norm from the estimators' scaled mean squares.
    fn norm(mean_squares: [f64; R]) -> f64;
    /// `err^(−EXPONENT)`, the step-size factor before safety and bounds.
    #[inline]
    fn inverse_power(err: f64) -> f64 {
        err.powf(-Self::EXPONENT)
    }
}

/// Dormand–Prince 5(4) (Hairer, Nørsett & Wanner, Table II.5.2).
struct Dopri5;

impl Pair<7, 1> for Dopri5 {
    const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 7]; 7] = [
        [0.0; 7],
        [0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
            0.0,
        ],
    ];
    const E: [[f64; 7]; 1] = [[
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ]];
    const EXPONENT: f64 = 0.2;
    const FAC_MIN: f64 = 0.2;
    const FAC_MAX: f64 = 10.0;
    #[inline]
    fn norm([ms]: [f64; 1]) -> f64 {
        ms.sqrt()
    }
}

/// Dormand–Prince 8(5,3) (Hairer, Nørsett & Wanner, §II.10; coefficients
/// as published in Hairer's `dop853.f`). Stages 1–12 and the weights `b`;
/// stage 13 is `f(t + h, y1)`. The dense-output stages 14–16 are not needed.
struct Dop853;

// The coefficients are `dop853.f`'s 30-digit values, kept verbatim so that
// they can be compared with the source digit by digit.
#[allow(clippy::excessive_precision)]
const B853: [f64; 13] = [
    5.429_373_411_656_876_223_805_357_663_63e-2,
    0.0,
    0.0,
    0.0,
    0.0,
    4.450_312_892_752_408_881_441_139_505_66,
    1.891_517_899_314_500_383_042_815_990_44,
    -5.801_203_960_010_584_781_467_211_422_7,
    3.111_643_669_578_198_944_089_160_623_7e-1,
    -1.521_609_496_625_160_785_561_788_068_05e-1,
    2.013_654_008_040_303_483_747_765_375_01e-1,
    4.471_061_572_777_259_051_768_855_690_43e-2,
    0.0,
];
// The 3rd-order embedded solution's weights (`bhh` in `dop853.f`).
#[allow(clippy::excessive_precision)]
const BHH1: f64 = 0.244_094_488_188_976_377_952_755_905_512;
#[allow(clippy::excessive_precision)]
const BHH2: f64 = 0.733_846_688_281_611_857_341_361_741_547;
#[allow(clippy::excessive_precision)]
const BHH3: f64 = 0.220_588_235_294_117_647_058_823_529_412e-1;

#[allow(clippy::excessive_precision)]
impl Pair<13, 2> for Dop853 {
    const C: [f64; 13] = [
        0.0,
        0.526_001_519_587_677_318_785_587_544_488e-1,
        0.789_002_279_381_515_978_178_381_316_732e-1,
        0.118_350_341_907_227_396_726_757_197_510,
        0.281_649_658_092_772_603_273_242_802_490,
        1.0 / 3.0,
        0.25,
        4.0 / 13.0,
        127.0 / 195.0,
        0.6,
        6.0 / 7.0,
        1.0,
        1.0,
    ];
    const A: [[f64; 13]; 13] = {
        let mut a = [[0.0; 13]; 13];
        a[1][0] = 5.260_015_195_876_773_187_855_875_444_88e-2;
        a[2][0] = 1.972_505_698_453_789_945_445_953_291_83e-2;
        a[2][1] = 5.917_517_095_361_369_836_337_859_875_49e-2;
        a[3][0] = 2.958_758_547_680_684_918_168_929_937_75e-2;
        a[3][2] = 8.876_275_643_042_054_754_506_789_813_24e-2;
        a[4][0] = 2.413_651_341_592_666_855_023_697_986_65e-1;
        a[4][2] = -8.845_494_793_282_860_853_448_649_627_17e-1;
        a[4][3] = 9.248_340_032_617_920_031_157_379_665_43e-1;
        a[5][0] = 3.703_703_703_703_703_703_703_703_703_7e-2;
        a[5][3] = 1.708_286_087_294_738_712_796_044_821_73e-1;
        a[5][4] = 1.254_676_875_668_224_250_166_918_141_23e-1;
        a[6][0] = 3.710_937_5e-2;
        a[6][3] = 1.702_522_110_195_440_393_149_780_602_72e-1;
        a[6][4] = 6.021_653_898_045_596_068_502_193_972_83e-2;
        a[6][5] = -1.757_812_5e-2;
        a[7][0] = 3.709_200_011_850_479_271_087_793_198_36e-2;
        a[7][3] = 1.703_839_257_122_399_938_102_140_547_05e-1;
        a[7][4] = 1.072_620_304_463_732_846_518_091_991_68e-1;
        a[7][5] = -1.531_943_774_862_440_175_279_361_582_36e-2;
        a[7][6] = 8.273_789_163_814_022_887_584_737_660_02e-3;
        a[8][0] = 6.241_109_587_160_757_171_144_295_778_12e-1;
        a[8][3] = -3.360_892_629_446_941_294_068_571_098_25;
        a[8][4] = -8.682_193_468_417_260_068_181_898_914_53e-1;
        a[8][5] = 2.759_209_969_944_670_830_494_156_007_97e1;
        a[8][6] = 2.015_406_755_047_789_340_861_867_889_79e1;
        a[8][7] = -4.348_988_418_106_995_884_773_662_551_44e1;
        a[9][0] = 4.776_625_364_382_643_658_904_339_085_27e-1;
        a[9][3] = -2.488_114_619_971_667_641_926_425_864_68;
        a[9][4] = -5.902_908_268_368_429_963_714_464_757_43e-1;
        a[9][5] = 2.123_005_144_818_119_423_472_889_498_97e1;
        a[9][6] = 1.527_923_363_288_242_358_325_969_229_38e1;
        a[9][7] = -3.328_821_096_898_486_291_944_532_655_87e1;
        a[9][8] = -2.033_120_170_850_862_613_582_229_285_93e-2;
        a[10][0] = -9.371_424_300_859_873_257_170_402_165_8e-1;
        a[10][3] = 5.186_372_428_844_063_708_300_238_532_09;
        a[10][4] = 1.091_437_348_996_729_578_185_002_546_54;
        a[10][5] = -8.149_787_010_746_926_125_139_972_673_57;
        a[10][6] = -1.852_006_565_999_695_986_415_661_807_01e1;
        a[10][7] = 2.273_948_709_935_050_428_189_700_567_34e1;
        a[10][8] = 2.493_605_552_679_652_389_870_893_967_62;
        a[10][9] = -3.046_764_471_898_219_500_382_366_902_2;
        a[11][0] = 2.273_310_147_516_538_207_923_597_684_49;
        a[11][3] = -1.053_449_546_673_725_019_840_666_898_79e1;
        a[11][4] = -2.000_872_058_224_862_499_096_757_184_44;
        a[11][5] = -1.795_893_186_311_879_891_727_659_505_34e1;
        a[11][6] = 2.794_888_452_941_996_005_084_998_088_37e1;
        a[11][7] = -2.858_998_277_135_023_694_740_655_086_74;
        a[11][8] = -8.872_856_933_530_629_544_335_492_892_58;
        a[11][9] = 1.236_056_717_579_430_306_472_662_015_28e1;
        a[11][10] = 6.433_927_460_157_635_303_559_704_840_46e-1;
        a[12] = B853;
        a
    };
    const E: [[f64; 13]; 2] = [
        // 5th order: b − b̂ (`er` in `dop853.f`).
        [
            0.131_200_449_941_948_807_325_010_299_6e-1,
            0.0,
            0.0,
            0.0,
            0.0,
            -0.122_515_644_637_620_444_072_056_975_3e1,
            -0.495_758_949_657_250_191_521_407_995_2,
            0.166_437_718_245_498_653_696_153_041_5e1,
            -0.350_328_848_749_973_681_688_648_729_0,
            0.334_179_118_713_017_479_029_731_884_1,
            0.819_232_064_851_157_124_657_074_261_3e-1,
            -0.223_553_078_638_862_952_588_442_784_5e-1,
            0.0,
        ],
        // 3rd order: b − b̂h (`bhh` on stages 1, 9 and 12).
        [
            B853[0] - BHH1,
            0.0,
            0.0,
            0.0,
            0.0,
            B853[5],
            B853[6],
            B853[7],
            B853[8] - BHH2,
            B853[9],
            B853[10],
            B853[11] - BHH3,
            0.0,
        ],
    ];
    // err5²/√(err5² + 0.01 err3²) behaves like h⁸ (Hairer's `expo1 = 1/8`).
    const EXPONENT: f64 = 0.125;
    // Hairer's defaults (`fac1 = 0.333`, `fac2 = 6`).
    const FAC_MIN: f64 = 1.0 / 3.0;
    const FAC_MAX: f64 = 6.0;
    /// `err^(−1/8)` by three square roots (a few ulps from `powf`, at a
    /// tenth of its cost).
    #[inline]
    fn inverse_power(err: f64) -> f64 {
        1.0 / err.sqrt().sqrt().sqrt()
    }
    #[inline]
    fn norm([ms5, ms3]: [f64; 2]) -> f64 {
        let den = ms5 + 0.01 * ms3;
        if den > 0.0 {
            ms5 / den.sqrt()
        } else {
            ms5.sqrt()
        }
    }
}

/// One step from `(t, y)` with `k[0] = f(t, y)` given: fills the other
/// stage slopes `k` (`k[S − 1] = f(t + h, y1)`) and writes `y1` into `ys`
/// (whatever it holds is overwritten: a large state is not copied in and
/// out). With `FULL = false` a trial step on the primary components only (their values are those of the full step to the
/// bit; the other components of `ys` and of `k[1..]` are left stale).
#[inline(always)]
fn rk_step<P: Problem, M: Pair<S, R>, const S: usize, const R: usize, const FULL: bool>(
    p: &P,
    t: <P::Y as OdeState>::T,
    y: &P::Y,
    k: &mut [P::Y; S],
    h: <P::Y as OdeState>::T,
    ys: &mut P::Y,
) {
    // Unrolled at compile time: each stage's coefficients are constants,
    // so its sum has no loop and no zero terms.
    macro_rules! stages {
        ($($i:literal)*) => { $( stage::<P, M, S, R, $i, FULL>(p, t, y, k, h, ys); )* };
    }
    stages!(1 2 3 4 5 6 7 8 9 10 11 12);
    // The last stage is evaluated at y1 itself (FSAL).
}

/// Stage `I` of [`rk_step`] (nothing for `I ≥ S`): `ys = y + h Σ_j a_Ij k_j`,
/// `k_I = f(t + c_I h, ys)`.
#[inline(always)]
fn stage<
    P: Problem,
    M: Pair<S, R>,
    const S: usize,
    const R: usize,
    const I: usize,
    const FULL: bool,
>(
    p: &P,
    t: <P::Y as OdeState>::T,
    y: &P::Y,
    k: &mut [P::Y; S],
    h: <P::Y as OdeState>::T,
    ys: &mut P::Y,
) {
    let (Some(a), Some(c)) = (M::A.get(I), M::C.get(I)) else {
        return;
    };
    if FULL {
        P::Y::combine_into(ys, y, h, &a[..I], &k[..I]);
        p.rhs_into(t + h * *c, ys, &mut k[I]);
    } else {
        P::Y::combine_primary_into(ys, y, h, &a[..I], &k[..I]);
        p.rhs_primary_into(t + h * *c, ys, &mut k[I]);
    }
}

/// Integrate `p` from `t = 0`, `y0` until its event, a fall, or the limits.
/// `observer`, when given, sees every accepted step (dense output).
pub fn integrate<P: Problem>(
    p: &P,
    y0: P::Y,
    settings: &Settings,
    observer: Observer<'_, P::Y>,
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
    observer: Observer<'_, P::Y>,
) -> Ending<P::Y> {
    match observer {
        Some(observe) => {
            let mut go_on = |r: &StepRecord<P::Y>| {
                observe(r);
                true
            };
            integrate_span_watched(p, t0, y0, t_pause, settings, Some(&mut go_on))
        }
        None => integrate_span_watched(p, t0, y0, t_pause, settings, None),
    }
}

/// [`integrate_span`] with a [`Watcher`] that may stop it after any accepted step.
pub fn integrate_span_watched<P: Problem>(
    p: &P,
    t0: f64,
    y0: P::Y,
    t_pause: f64,
    settings: &Settings,
    watcher: Watcher<'_, P::Y>,
) -> Ending<P::Y> {
    // Only for large states (the analytic pass's 36 numbers): the plain
    // 4-number step took fewer instructions there but more time.
    #[cfg(target_arch = "x86_64")]
    if std::mem::size_of::<P::Y>() > 128 && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { span_avx2(p, t0, y0, t_pause, settings, watcher) };
    }
    span_by_method(p, t0, y0, t_pause, settings, watcher)
}

/// [`span_by_method`] compiled for AVX2 (the stage sums of the analytic
/// pass's 36-wide state then take 4 numbers per instruction with the load
/// folded in, instead of 2 and a separate load). The operations and their
/// order are the same (no FMA: Rust does not contract `a * b + c`), so the
/// results are those of the baseline build to the bit. Everything from the
/// step loop down to the stage sums is `#[inline(always)]` so that it is
/// compiled inside this function, with its features.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn span_avx2<P: Problem>(
    p: &P,
    t0: f64,
    y0: P::Y,
    t_pause: f64,
    settings: &Settings,
    watcher: Watcher<'_, P::Y>,
) -> Ending<P::Y> {
    span_by_method(p, t0, y0, t_pause, settings, watcher)
}

#[inline(always)]
fn span_by_method<P: Problem>(
    p: &P,
    t0: f64,
    y0: P::Y,
    t_pause: f64,
    settings: &Settings,
    watcher: Watcher<'_, P::Y>,
) -> Ending<P::Y> {
    match settings.method {
        Method::Dopri5 => span::<P, Dopri5, 7, 1>(p, t0, y0, t_pause, settings, watcher),
        Method::Dop853 => span::<P, Dop853, 13, 2>(p, t0, y0, t_pause, settings, watcher),
    }
}

#[inline(always)]
fn span<P: Problem, M: Pair<S, R>, const S: usize, const R: usize>(
    p: &P,
    t0: f64,
    y0: P::Y,
    t_pause: f64,
    settings: &Settings,
    mut observer: Watcher<'_, P::Y>,
) -> Ending<P::Y> {
    type T<P> = <<P as Problem>::Y as OdeState>::T;
    let real = |v: f64| T::<P>::from(v);
    let mut t = t0;
    let mut y = y0;
    let mut k = [p.rhs(real(t), &y); S];
    // The step's end, written in place by every attempt.
    let mut y1 = y;
    let mut h = (0.2 * settings.rtol.max(1e-15).powf(M::EXPONENT)).min(settings.h_max);
    let mut g_prev = p.guard(&y).re();
    let mut steps = 0;
    // Accepted and rejected steps: both count against `max_steps`, so a
    // run of rejections cannot go on forever.
    let mut attempts = 0;
    let mut rejected_last = false;
    let mut next_break = f64::NEG_INFINITY;
    while attempts < settings.max_steps && t < settings.t_max {
        attempts += 1;
        if t >= t_pause {
            return Ending::Paused { t, y, steps };
        }
        // `t` only grows: the next breakpoint changes only once it is passed.
        if next_break <= t + 1e-14 {
            next_break = p
                .breakpoints()
                .iter()
                .copied()
                .chain(std::iter::once(t_pause))
                .filter(|&b| b > t + 1e-14)
                .fold(f64::INFINITY, f64::min);
        }
        let (to_break, to_end) = (next_break - t, settings.t_max - t);
        let mut h_try = h.min(to_end).min(settings.h_max);
        // A step ending within 1e-14 of the next breakpoint or the pause
        // ends on it: it would be taken as passed and stepped across.
        if h_try >= to_break - 1e-14 {
            h_try = to_break;
        }
        rk_step::<P, M, S, R, true>(p, real(t), &y, &mut k, real(h_try), &mut y1);
        let err = M::norm(P::Y::error_mean_squares(
            &k,
            &M::E,
            h_try,
            &y,
            &y1,
            settings.rtol,
            settings.atol,
        ));
        if !err.is_finite() {
            // Overflow or NaN in a stage or in `y1`: shrink as much as the
            // method allows (the controller's factor would be NaN, and
            // `NaN.min(1.0)` is 1: the same step again, for ever).
            h = h_try * M::FAC_MIN;
            rejected_last = true;
            if h < 1e-14 {
                return Ending::Diverged { t, y, steps };
            }
            continue;
        }
        let fac = if err == 0.0 {
            M::FAC_MAX
        } else {
            (0.9 * M::inverse_power(err)).clamp(M::FAC_MIN, M::FAC_MAX)
        };
        if err > 1.0 {
            h = h_try * fac.min(1.0);
            rejected_last = true;
            if !h.is_finite() || h < 1e-14 {
                return Ending::NoEvent { t, y, steps };
            }
            continue;
        }
        steps += 1;
        // A step cut at a breakpoint, the pause or `t_max` ends exactly
        // there (`t + h_try` may miss it by an ulp and step across later).
        let t1 = if h_try == to_break {
            next_break
        } else if h_try == to_end {
            settings.t_max
        } else {
            t + h_try
        };
        let g1 = p.guard(&y1).re();
        if g_prev > 0.0 && g1 <= 0.0 {
            let start = GuardPoint {
                h: 0.0,
                g: g_prev,
                r: p.guard_rate(&y, &k[0]).re(),
            };
            let end = GuardPoint {
                h: h_try,
                g: g1,
                r: p.guard_rate(&y1, &k[S - 1]).re(),
            };
            let (tc, yc, fc) = locate_event::<P, M, S, R>(p, t, &y, &mut k, start, end);
            if let Some(obs) = observer.as_mut() {
                // The event ends the integration whatever the watcher says.
                let _ = obs(&StepRecord {
                    t0: t,
                    y0: y,
                    f0: k[0],
                    t1: tc.re(),
                    y1: yc,
                    f1: fc,
                });
            }
            return Ending::Event {
                t: tc,
                y: yc,
                y_dot: fc,
                steps,
            };
        }
        if let Some(obs) = observer.as_mut()
            && !obs(&StepRecord {
                t0: t,
                y0: y,
                f0: k[0],
                t1,
                y1,
                f1: k[S - 1],
            })
        {
            return Ending::Paused {
                t: t1,
                y: y1,
                steps,
            };
        }
        if let Some(reason) = p.check(&y1) {
            return Ending::Fell {
                t: t1,
                y: y1,
                reason,
            };
        }
        t = t1;
        y = y1;
        k[0] = k[S - 1];
        g_prev = g1;
        h = h_try * if rejected_last { fac.min(1.0) } else { fac };
        rejected_last = false;
    }
    Ending::NoEvent { t, y, steps }
}

/// A point of the guard along a re-taken step from the bracketing step's
/// start: the step length `h`, the guard `g` at its end and its rate `r`.
#[derive(Clone, Copy)]
struct GuardPoint {
    h: f64,
    g: f64,
    r: f64,
}

/// The root in `(lo, hi)` of the cubic Hermite interpolant of the guard
/// through the points `a` and `b` (values and rates), found by Newton on
/// the cubic from `start`, and the cubic's `|g''| / (2|g'|)` there (the
/// constant of Newton's quadratic convergence). `None` if Newton on the
/// cubic leaves the bracket or does not settle.
fn hermite_root(a: GuardPoint, b: GuardPoint, start: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    // p(s) = g_a + d_a s + c2 s² + c3 s³, s = (h − h_a)/(h_b − h_a).
    let w = b.h - a.h;
    let (da, db) = (w * a.r, w * b.r);
    let c2 = 3.0 * (b.g - a.g) - 2.0 * da - db;
    let c3 = 2.0 * (a.g - b.g) + da + db;
    let slope = |s: f64| da + s * (2.0 * c2 + s * 3.0 * c3);
    let mut s = (start - a.h) / w;
    for _ in 0..8 {
        let ps = a.g + s * (da + s * (c2 + s * c3));
        let next = s - ps / slope(s);
        let hn = a.h + next * w;
        if !(hn > lo && hn < hi) {
            return None;
        }
        let done = (next - s).abs() <= 1e-13 * (1.0 + s.abs());
        s = next;
        if done {
            let k = ((2.0 * c2 + 6.0 * s * c3) / (2.0 * slope(s) * w)).abs();
            return Some((hn, if k.is_finite() { k } else { 0.0 }));
        }
    }
    None
}

/// Newton on the length `hc` of a re-taken step from `(t, y)` so that the
/// guard vanishes at its end, inside the bracketing step `[0, h]` (`start`
/// and `end` are the guard there). `k` holds the bracketing step's stages
/// (`k[0] = f(t, y)` is kept; the others are overwritten).
///
/// Each re-taken step costs a full step of right-hand sides, so the
/// iteration spends as few as it can, without changing the root it
/// converges to (the re-taken step's own, to ~1e-15 s):
/// - every iterate is the root of the cubic Hermite model of the guard
///   through the newest point and the nearest other known one (values and
///   rates; the first through the bracketing step's two ends), falling back
///   to the plain Newton step and then to bisection;
/// - it stops at an iterate whose correction is below the tolerance (that
///   iterate is the root), or when the correction `Δ` just made predicts an
///   error `2K·Δ²` below it, with `K = |g''|/(2|g'|)` from the model or the
///   observed `|Δₙ|/|Δₙ₋₁|²`, whichever is larger (one more re-take, at the
///   corrected length, and no check of it).
///
/// For a dual scalar one more Newton update in dual arithmetic follows
/// (another re-take): it carries the implicit-function derivative of the
/// event time. For `f64` it would only move the root by round-off.
#[inline(always)]
fn locate_event<P: Problem, M: Pair<S, R>, const S: usize, const R: usize>(
    p: &P,
    t: f64,
    y: &P::Y,
    k: &mut [P::Y; S],
    start: GuardPoint,
    end: GuardPoint,
) -> (<P::Y as OdeState>::T, P::Y, P::Y) {
    type T<P> = <<P as Problem>::Y as OdeState>::T;
    let real = |v: f64| T::<P>::from(v);
    // The re-taken steps' end, written in place.
    let mut yc = *y;
    // Macros rather than closures: a closure would be compiled on its own,
    // outside `span_avx2` and without its target features.
    macro_rules! step {
        ($hc:expr) => {
            rk_step::<P, M, S, R, true>(p, real(t), y, k, $hc, &mut yc)
        };
    }
    // The iterates' steps need only the guard: with `PRIMARY_TRIALS` they
    // carry the primary components only, and the root's step is re-taken
    // in full (or taken in full at once when it is known to be the last).
    macro_rules! trial {
        ($hc:expr) => {
            if P::PRIMARY_TRIALS {
                rk_step::<P, M, S, R, false>(p, real(t), y, k, $hc, &mut yc)
            } else {
                step!($hc)
            }
        };
    }
    let mut full = !P::PRIMARY_TRIALS;
    let h = end.h;
    let tol = 1e-15 * (1.0 + t + h);
    let (mut lo, mut hi) = (0.0, h);
    let secant = h * start.g / (start.g - end.g);
    let (mut hc, mut curvature) = hermite_root(start, end, secant, lo, hi).unwrap_or((secant, 0.0));
    if !(hc > lo && hc < hi) {
        hc = 0.5 * h;
    }
    // The nearest known points below and above the root.
    let (mut below, mut above) = (start, end);
    let mut last_correction = f64::NAN;
    trial!(real(hc));
    for _ in 0..50 {
        let g = p.guard(&yc).re();
        if g == 0.0 {
            break;
        }
        let rate = p.guard_rate(&yc, &k[S - 1]).re();
        let here = GuardPoint { h: hc, g, r: rate };
        // The point this one replaces as the bound on its side, and the
        // bound on the other side: the model goes through the nearer.
        let (same, other) = if g > 0.0 {
            lo = hc;
            (std::mem::replace(&mut below, here), above)
        } else {
            hi = hc;
            (std::mem::replace(&mut above, here), below)
        };
        let nearest = if (same.h - hc).abs() < (other.h - hc).abs() {
            same
        } else {
            other
        };
        let newton = hc - g / rate;
        let mut next = match hermite_root(here, nearest, newton, lo, hi) {
            Some((root, k)) => {
                curvature = curvature.max(k);
                root
            }
            None => newton,
        };
        let bisected = !(next > lo && next < hi && next.is_finite());
        if bisected {
            next = 0.5 * (lo + hi);
        }
        let correction = (next - hc).abs();
        if correction <= tol || hi - lo <= tol {
            // `hc` is the root to the tolerance.
            break;
        }
        if last_correction.is_finite() {
            curvature = curvature.max(correction / (last_correction * last_correction));
        }
        // A bisection step is no Newton step: its error is not predicted
        // by the curvature (which may still be zero: a guard linear in time,
        // or a first model that failed), so the prediction would accept an
        // unconverged bisection point.
        let predicted_converged = !bisected && 2.0 * curvature * correction * correction <= tol;
        last_correction = correction;
        hc = next;
        if predicted_converged {
            step!(real(hc));
            full = true;
            break;
        }
        trial!(real(hc));
    }
    if !full {
        // The same primary components, now with the rest.
        step!(real(hc));
    }
    if is_plain_f64::<T<P>>() {
        return (real(hc + t), yc, k[S - 1]);
    }
    // Final update in the state's own arithmetic: for dual numbers this
    // carries dt_c = −(∇φ·S)/(∇φ·ẏ) (implicit function theorem).
    let hd = real(hc) - p.guard(&yc) / p.guard_rate(&yc, &k[S - 1]);
    step!(hd);
    (hd + t, yc, k[S - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row sums of `a` equal the nodes, and every estimator's weights sum
    /// to zero (both solutions are consistent): catches a mistyped digit.
    fn check<M: Pair<S, R>, const S: usize, const R: usize>() {
        for s in 0..S {
            let sum: f64 = M::A[s][..s].iter().sum();
            assert!(
                (sum - M::C[s]).abs() < 1e-14,
                "row {s}: {sum} vs {}",
                M::C[s]
            );
        }
        for (r, e) in M::E.iter().enumerate() {
            let sum: f64 = e.iter().sum();
            assert!(sum.abs() < 1e-14, "estimator {r}: {sum}");
        }
    }

    /// `method` is optional in serialised settings (DOPRI5 when absent) and
    /// named in snake case.
    #[test]
    fn method_deserialises_by_name_and_defaults_to_dopri5() {
        let old = r#"{"rtol": 1e-8, "atol": 1e-8, "h_max": 0.1, "max_steps": 10, "t_max": 3.0}"#;
        let s: Settings = serde_json::from_str(old).unwrap();
        assert_eq!(s.method, Method::Dopri5);
        let s: Settings = serde_json::from_str(r#"{"method": "dop853"}"#).unwrap();
        assert_eq!(s.method, Method::Dop853);
        assert_eq!(s.rtol, Settings::accurate().rtol);
    }

    /// A partial table read over a preset keeps the preset's other keys.
    #[test]
    fn a_partial_table_read_over_the_fast_preset_keeps_its_other_keys() {
        let mut de = serde_json::Deserializer::from_str(r#"{"max_steps": 10}"#);
        let s = fast_preset(&mut de).unwrap();
        assert_eq!(
            s,
            Settings {
                max_steps: 10,
                ..Settings::fast()
            }
        );
        let mut de = serde_json::Deserializer::from_str(r#"{"rtol": 1e-7, "oops": 1}"#);
        assert!(fast_preset(&mut de).is_err());
    }

    #[test]
    fn tableaus_are_consistent() {
        check::<Dopri5, 7, 1>();
        check::<Dop853, 13, 2>();
    }
}
