//! The compass gait on uneven ground (issue 13): the terrain heights `h(s)`
//! in the touchdown guard, the lift and the projection (`docs/model.md`,
//! "Uneven ground").
//!
//! Symbols and units: `h(s)` height normal to the nominal ramp at ramp
//! position `s` [m], `h′` [–]; `α = (θst − θsw)/2` the half inter-leg angle
//! and `m = (θst + θsw)/2 − γ` the legs' bisector from the ramp normal
//! [rad]; the swing toe's offset from the stance toe along and normal to
//! the ramp, `ds = 2l sin α cos m`, `dn = −2l sin α sin m` [m]; `p` the
//! stance toe of the step ending at a touchdown (section `x[3]`),
//! `p_st = p + ds(q⁻)` the toe that lands there and stands during the next
//! swing [m]; `D = (h(p_st + ds) − h(p_st))/ds` the slope of the chord
//! between the two feet's ground points [–].
//!
//! - **Guard**: `φ = max(2γ − θst − θsw − 2 atan D, θsw − θst)`. Both toes
//!   are on the ground exactly when the chord between them is perpendicular
//!   to the legs' bisector, `m + atan D = 0` (the legs and the chord form an
//!   isosceles triangle); on flat ground `D = 0` and this is the flat
//!   witness, bit for bit. The second branch is the flat ground's
//!   convention (Drake's): the kneeless swing leg passes through the ground
//!   while it is behind the stance leg. Once it is ahead, the first contact
//!   is the touchdown, at the real contact point.
//! - **Section**: the stance foot's height is `h(p)`, a function of the
//!   foothold the section already carries — not a fifth state: it would be
//!   redundant (its row is `h′(p)` times `p`'s row), and the planner, the
//!   costs and the MPC keep their four-dimensional section. The swing angle
//!   at touchdown is no longer `2γ − θst` but the root of the strike branch
//!   near it (Newton; its derivatives by the implicit function theorem).
//! - **Falls**: a touchdown where the toe is still rising (`ṅ ≥ 0`) or the
//!   ground under it is steeper than 45° (`|h′| > 1`) is a scuff
//!   (`FallReason::ToeScuffed`); meeting the ground as the legs pass is the
//!   flat ground's `StrikeAtMidStance`.
//!
//! With `h ≡ 0` every quantity here equals the flat code path's (the same
//! operations, `D = 0`); without heights this module is not reached.

use super::*;
use crate::terrain::Heights;

/// `h(s)` at a model scalar, with the first derivative carried by the chain
/// rule `δh = h′(s) δs` (exact for first-order dual numbers).
#[inline]
fn h_at<T: Real>(heights: &Heights, s: T) -> T {
    if is_plain_f64::<T>() {
        // The height alone (the guard's, thousands of times a step).
        return T::from(heights.height(s.re()));
    }
    let (h, dh, _) = heights.derivatives(s.re());
    T::from(h) + (s - T::from(s.re())) * dh
}

/// Smallest `|ds|` [m] of a piece of swing [`CompassGait::strike_positive_over`]
/// certifies (well above [`SMALL_DS`]: the chord slope's rounding stays
/// below 1e-13).
const CERTIFY_MIN_DS: f64 = 1e-3;

/// How far apart toe and ground must be [m] for
/// [`CompassGait::strike_positive_over`] (the strike branch is then at
/// least ~1e-8 rad).
const CERTIFY_GAP: f64 = 1e-7;

/// Padding of the angles' bounds [rad] (the interpolant's rounding is
/// ~1e-15).
const CERTIFY_PAD: f64 = 1e-9;

/// Largest `|θ − γ|` [rad] of a piece [`CompassGait::strike_positive_over`]
/// certifies (sin monotone, cos positive, `|m| < π/2`).
const CERTIFY_MAX_ANGLE: f64 = 1.2;

/// Steepest ground (relative to the ramp) a toe can land on: 45°.
const MAX_FOOTHOLD_SLOPE: f64 = 1.0;

/// Below this toe offset along the ramp [m] the chord slope `D` is replaced
/// by its limit `h′` (the legs nearly together).
const SMALL_DS: f64 = 1e-6;

impl CompassGait {
    /// The swing toe's offset `(ds, dn)` from the stance toe, along and
    /// normal to the ramp [m]: `2l sin α (cos m, −sin m)`.
    #[inline]
    pub fn toe_offset<T: Real>(&self, q: &SVector<T, 4>) -> (T, T) {
        // The flat step length's own expression, so that `ds` is its bits on flat ground.
        let chord = ((q[0] - q[1]) * 0.5).sin() * (2.0 * self.params.l);
        let (s_m, c_m) = sin_cos((q[0] + q[1]) * 0.5 - self.params.slope);
        (chord * c_m, -(chord * s_m))
    }

    /// The chord slope `D` between the ground under the stance toe and
    /// under the swing toe, and `(∂D/∂ds, ∂D/∂stance)`.
    #[inline]
    fn chord_slope<T: Real>(heights: &Heights, stance: T, ds: T) -> T {
        if ds.re().abs() >= SMALL_DS {
            (h_at(heights, stance + ds) - h_at(heights, stance)) / ds
        } else {
            T::from(heights.derivatives(stance.re() + 0.5 * ds.re()).1)
        }
    }

    fn chord_slope_partials(heights: &Heights, stance: f64, ds: f64) -> (f64, f64, f64) {
        let under_stance = heights.derivatives(stance);
        let under_swing = heights.derivatives(stance + ds);
        Self::chord_slope_partials_from(ds, under_stance, under_swing)
    }

    /// [`CompassGait::chord_slope_partials`] from `(h, h′, h″)` under the
    /// stance toe and under the swing toe (`stance + ds`).
    #[inline]
    fn chord_slope_partials_from(
        ds: f64,
        (h0, dh0, ddh0): (f64, f64, f64),
        (h1, dh1, _): (f64, f64, f64),
    ) -> (f64, f64, f64) {
        if ds.abs() >= SMALL_DS {
            let d = (h1 - h0) / ds;
            (d, (dh1 - d) / ds, (dh1 - dh0) / ds)
        } else {
            (dh0, 0.5 * ddh0, ddh0)
        }
    }

    /// The strike branch on uneven ground, `2γ − θst − θsw − 2 atan D`.
    #[inline]
    fn strike_on<T: Real>(&self, heights: &Heights, q: &SVector<T, 4>, stance: T) -> T {
        let (one, zero) = (T::from(1.0), T::from(0.0));
        // The flat witness's strike branch, written as the flat code writes it.
        let flat = Vector4::new(-one, -one, zero, zero).dot(q) + 2.0 * self.params.slope;
        let (ds, _) = self.toe_offset(q);
        flat - Self::chord_slope(heights, stance, ds).atan() * 2.0
    }

    /// `(∂/∂θst, ∂/∂θsw, ∂/∂stance)` of the strike branch at a real state.
    fn strike_partials(&self, heights: &Heights, th_st: f64, th_sw: f64, stance: f64) -> [f64; 3] {
        let (ds, _) = self.toe_offset(&Vector4::new(th_st, th_sw, 0.0, 0.0));
        let chord = Self::chord_slope_partials(heights, stance, ds);
        self.strike_partials_from(th_st, th_sw, chord)
    }

    /// [`CompassGait::strike_partials`] from the chord slope's
    /// `(D, ∂D/∂ds, ∂D/∂stance)`.
    #[inline]
    fn strike_partials_from(
        &self,
        th_st: f64,
        th_sw: f64,
        (d, d_ds, d_p): (f64, f64, f64),
    ) -> [f64; 3] {
        let (l, gamma) = (self.params.l, self.params.slope);
        let k = 2.0 / (1.0 + d * d);
        let ds_st = l * sin_cos_f64(th_st - gamma).1;
        let ds_sw = -l * sin_cos_f64(th_sw - gamma).1;
        [-1.0 - k * d_ds * ds_st, -1.0 - k * d_ds * ds_sw, -(k * d_p)]
    }

    /// The swing angle at a touchdown with stance angle `th_st` and stance
    /// toe at `p`: the root of the strike branch from the flat ground's
    /// `2γ − θst` (safeguarded Newton, at most 40 iterations; no update once
    /// the residual is at round-off, so flat ground keeps the flat angle).
    fn touchdown_swing_angle(&self, heights: &Heights, th_st: f64, p: f64) -> f64 {
        let mut th = -th_st + 2.0 * self.params.slope;
        for _ in 0..40 {
            let r = self.strike_on(heights, &Vector4::new(th_st, th, 0.0, 0.0), p);
            if r.is_nan() || r.abs() <= 1e-15 {
                break;
            }
            let dr = self.strike_partials(heights, th_st, th, p)[1];
            if dr.is_nan() || dr == 0.0 {
                break;
            }
            th -= (r / dr).clamp(-0.1, 0.1);
        }
        th
    }

    /// The lift on uneven ground: `θsw⁻` the root of the strike branch; for
    /// dual numbers its derivative part `−φ_(θst, p)/φ_θsw` (the implicit
    /// function theorem) from one evaluation of the branch in the dual scalar.
    pub(super) fn lift_on<T: Real>(&self, heights: &Heights, x: &SVector<T, 4>) -> SVector<T, 4> {
        let th = self.touchdown_swing_angle(heights, x[0].re(), x[3].re());
        let th_sw = if is_plain_f64::<T>() {
            T::from(th)
        } else {
            let q = Vector4::new(x[0], T::from(th), T::from(0.0), T::from(0.0));
            let r = self.strike_on(heights, &q, x[3]);
            let dr = self.strike_partials(heights, x[0].re(), th, x[3].re())[1];
            T::from(th) - (r - T::from(r.re())) * dr.recip()
        };
        Vector4::new(x[0], th_sw, x[1], x[2])
    }

    /// `(θsw⁻, ∂θsw⁻/∂θst⁻, ∂θsw⁻/∂p)` of the lift on uneven ground.
    fn lift_swing_partials(&self, heights: &Heights, x: &Section) -> (f64, f64, f64) {
        let th = self.touchdown_swing_angle(heights, x[0], x[3]);
        let [r_st, r_sw, r_p] = self.strike_partials(heights, x[0], th, x[3]);
        (th, -r_st / r_sw, -r_p / r_sw)
    }

    pub(super) fn lift_jacobian_on(&self, heights: &Heights, x: &Section) -> SMatrix<f64, 4, 4> {
        let (_, d_st, d_p) = self.lift_swing_partials(heights, x);
        SMatrix::<f64, 4, 4>::from_row_slice(&[
            1.0, 0.0, 0.0, 0.0, //
            d_st, 0.0, 0.0, d_p, //
            0.0, 1.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, 0.0,
        ])
    }

    /// `∂p_st/∂x` for `p_st = p + ds(D⁻¹(x))` on uneven ground.
    pub(super) fn stance_gradient_on(&self, heights: &Heights, x: &Section) -> Section {
        let (th, d_st, d_p) = self.lift_swing_partials(heights, x);
        let (l, gamma) = (self.params.l, self.params.slope);
        let ds_st = l * sin_cos_f64(x[0] - gamma).1;
        let ds_sw = -l * sin_cos_f64(th - gamma).1;
        Vector4::new(ds_st + ds_sw * d_st, 0.0, 0.0, 1.0 + ds_sw * d_p)
    }

    /// Half the gap between the witness's two branches on uneven ground,
    /// `e = (strike − legs)/2 = γ − θsw − atan D`, with `∂e/∂q` and
    /// `∂e/∂stance`: the legs'-crossing branch is the active one while
    /// `e < 0`, and the swing leg's mid-stance clearance is read until `e`
    /// rises through zero (`crate::viability`). On flat ground (`D = 0`)
    /// `e = γ − θsw`, the flat phase's end. (The definition: the margins use
    /// [`CompassGait::branch_gap_from`], its bits for fewer evaluations of
    /// `h`, checked by a test.)
    #[cfg(test)]
    pub(crate) fn branch_gap(
        &self,
        heights: &Heights,
        q: &State,
        stance: f64,
    ) -> (f64, State, f64) {
        let strike = self.strike_on(heights, q, stance);
        let e = 0.5 * (strike - (q[1] - q[0]));
        let [r_st, r_sw, r_p] = self.strike_partials(heights, q[0], q[1], stance);
        (
            e,
            Vector4::new(0.5 * (r_st + 1.0), 0.5 * (r_sw - 1.0), 0.0, 0.0),
            0.5 * r_p,
        )
    }

    /// `CompassGait::branch_gap` from `under_stance = h.derivatives(stance)`,
    /// read once per swing by the caller (the stance toe stands still while
    /// the margins evaluate the gap thousands of times): one evaluation of
    /// the profile, under the swing toe, instead of four. The same
    /// operations on the same values as `branch_gap`, so the same bits.
    pub(crate) fn branch_gap_from(
        &self,
        heights: &Heights,
        q: &State,
        stance: f64,
        under_stance: (f64, f64, f64),
    ) -> (f64, State, f64) {
        let (ds, _) = self.toe_offset(q);
        let under_swing = heights.derivatives(stance + ds);
        let e = self.gap_value(heights, q, stance, ds, under_stance.0, under_swing.0);
        let [r_st, r_sw, r_p] = self.strike_partials_from(
            q[0],
            q[1],
            Self::chord_slope_partials_from(ds, under_stance, under_swing),
        );
        (
            e,
            Vector4::new(0.5 * (r_st + 1.0), 0.5 * (r_sw - 1.0), 0.0, 0.0),
            0.5 * r_p,
        )
    }

    /// The value of [`CompassGait::branch_gap_from`] alone (the toe checks
    /// and the phase's start need no gradient).
    pub(crate) fn branch_gap_value_from(
        &self,
        heights: &Heights,
        q: &State,
        stance: f64,
        h_stance: f64,
    ) -> f64 {
        let (ds, _) = self.toe_offset(q);
        let h_swing = if ds.abs() >= SMALL_DS {
            heights.height(stance + ds)
        } else {
            // Unread: the chord slope is then `h′` at the midpoint.
            0.0
        };
        self.gap_value(heights, q, stance, ds, h_stance, h_swing)
    }

    /// Is the strike branch `2γ − θst − θsw − 2 atan D`, as
    /// [`CompassGait::branch_gap_value_from`] computes it, positive at every
    /// point of a piece of swing whose angles are the cubic Bézier curves
    /// with control points `st` (θst) and `sw` (θsw)? `true` only when that
    /// is certain (the toe checks then need not evaluate it there); `false`
    /// when it may not be.
    ///
    /// The curves lie in their control points' hull, so `A = θst − γ` and
    /// `B = θsw − γ` lie in boxes, and with them the swing toe's offset
    /// `ds = l(sin A − sin B)`, `dn = l(cos A − cos B)` (the same as
    /// [`CompassGait::toe_offset`]'s). With `|A|, |B| < π/2` and `ds ≠ 0`,
    /// `strike > 0 ⟺ D < dn/ds`, i.e. the toe above the ground under it
    /// (`ds > 0`) or below it (`ds < 0`, behind the stance toe); the ground
    /// over the box's `ds` lies within the profile's knot values there
    /// ([`Heights::bounds_over`]). The box must be clear of the ground by
    /// [`CERTIFY_GAP`] and `|ds|` at least [`CERTIFY_MIN_DS`]: then the
    /// strike branch is at least ~1e-8 rad, far above its rounding errors
    /// (≲ 1e-13), so the computed value is positive too.
    pub(crate) fn strike_positive_over(
        &self,
        heights: &Heights,
        stance: f64,
        h_stance: f64,
        st: &[f64; 4],
        sw: &[f64; 4],
    ) -> bool {
        let (l, gamma) = (self.params.l, self.params.slope);
        let hull = |p: &[f64; 4]| {
            let lo = p[0].min(p[1]).min(p[2]).min(p[3]);
            let hi = p[0].max(p[1]).max(p[2]).max(p[3]);
            (lo - gamma - CERTIFY_PAD, hi - gamma + CERTIFY_PAD)
        };
        let ((a_lo, a_hi), (b_lo, b_hi)) = (hull(st), hull(sw));
        // Also false for NaN.
        let inside = |lo: f64, hi: f64| lo >= -CERTIFY_MAX_ANGLE && hi <= CERTIFY_MAX_ANGLE;
        if !(inside(a_lo, a_hi) && inside(b_lo, b_hi)) {
            return false;
        }
        let ((sa_lo, ca_lo), (sa_hi, ca_hi)) = (sin_cos_f64(a_lo), sin_cos_f64(a_hi));
        let ((sb_lo, cb_lo), (sb_hi, cb_hi)) = (sin_cos_f64(b_lo), sin_cos_f64(b_hi));
        // sin rises on (−π/2, π/2); cos peaks at 0.
        let cos_range = |lo: f64, hi: f64, c_lo: f64, c_hi: f64| {
            let top = if lo <= 0.0 && hi >= 0.0 {
                1.0
            } else {
                c_lo.max(c_hi)
            };
            (c_lo.min(c_hi), top)
        };
        let (ca_min, ca_max) = cos_range(a_lo, a_hi, ca_lo, ca_hi);
        let (cb_min, cb_max) = cos_range(b_lo, b_hi, cb_lo, cb_hi);
        let (ds_lo, ds_hi) = (l * (sa_lo - sb_hi), l * (sa_hi - sb_lo));
        let (dn_lo, dn_hi) = (l * (ca_min - cb_max), l * (ca_max - cb_min));
        if ds_lo >= CERTIFY_MIN_DS {
            let (_, ground_hi) = heights.bounds_over(stance + ds_lo, stance + ds_hi);
            dn_lo - (ground_hi - h_stance) >= CERTIFY_GAP
        } else if ds_hi <= -CERTIFY_MIN_DS {
            let (ground_lo, _) = heights.bounds_over(stance + ds_lo, stance + ds_hi);
            dn_hi - (ground_lo - h_stance) <= -CERTIFY_GAP
        } else {
            false
        }
    }

    /// `e = (strike − legs)/2` with the strike branch from the ground's
    /// heights under both toes, as [`CompassGait::strike_on`] computes it.
    #[inline]
    fn gap_value(
        &self,
        heights: &Heights,
        q: &State,
        stance: f64,
        ds: f64,
        h_stance: f64,
        h_swing: f64,
    ) -> f64 {
        let flat = Vector4::new(-1.0, -1.0, 0.0, 0.0).dot(q) + 2.0 * self.params.slope;
        let d = if ds.abs() >= SMALL_DS {
            (h_swing - h_stance) / ds
        } else {
            heights.derivatives(stance + 0.5 * ds).1
        };
        let strike = flat - d.atan() * 2.0;
        0.5 * (strike - (q[1] - q[0]))
    }

    /// Is the strike branch the active one of the witness on uneven ground?
    #[inline]
    fn strike_branch_on<T: Real>(&self, heights: &Heights, q: &SVector<T, 4>, stance: T) -> bool {
        let q = q.map(|v| v.re());
        self.strike_on(heights, &q, stance.re()) >= q[1] - q[0]
    }

    pub(super) fn guard_on_heights<T: Real>(
        &self,
        heights: &Heights,
        q: &SVector<T, 4>,
        stance: T,
    ) -> T {
        let strike = self.strike_on(heights, q, stance);
        let legs = q[1] - q[0];
        if strike.re() >= legs.re() {
            strike
        } else {
            legs
        }
    }

    pub(super) fn guard_rate_on_heights<T: Real>(
        &self,
        heights: &Heights,
        q: &SVector<T, 4>,
        q_dot: &SVector<T, 4>,
        stance: T,
    ) -> T {
        let (one, zero) = (T::from(1.0), T::from(0.0));
        let gradient = if self.strike_branch_on(heights, q, stance) {
            let [r_st, r_sw, _] = self.strike_partials(heights, q[0].re(), q[1].re(), stance.re());
            Vector4::new(T::from(r_st), T::from(r_sw), zero, zero)
        } else {
            Vector4::new(-one, one, zero, zero)
        };
        gradient.dot(q_dot)
    }

    pub(super) fn guard_gradient_on_heights(
        &self,
        heights: &Heights,
        q: &State,
        stance: f64,
    ) -> (State, f64) {
        if self.strike_branch_on(heights, q, stance) {
            let [r_st, r_sw, r_p] = self.strike_partials(heights, q[0], q[1], stance);
            (Vector4::new(r_st, r_sw, 0.0, 0.0), r_p)
        } else {
            (Vector4::new(-1.0, 1.0, 0.0, 0.0), 0.0)
        }
    }

    pub(super) fn check_touchdown_on_heights(
        &self,
        heights: &Heights,
        q: &State,
        stance: f64,
    ) -> Option<FallReason> {
        // As on flat ground: the legs-passing branch, or a strike with the
        // legs (nearly) together, is the scuff at mid-stance.
        let legs_together = q[0] - q[1] < Self::MIN_STRIKE_HIP_ANGLE;
        if !self.strike_branch_on(heights, q, stance) || legs_together {
            return Some(FallReason::StrikeAtMidStance);
        }
        let (l, gamma) = (self.params.l, self.params.slope);
        let (s1, _) = sin_cos_f64(q[0] - gamma);
        let (s2, _) = sin_cos_f64(q[1] - gamma);
        // ṅ of the toe relative to the stance toe (the ramp frame is fixed).
        let rising = -l * s1 * q[2] + l * s2 * q[3];
        let (ds, _) = self.toe_offset(q);
        let steep = heights.derivatives(stance + ds).1.abs() > MAX_FOOTHOLD_SLOPE;
        (rising >= 0.0 || steep).then_some(FallReason::ToeScuffed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The margins' branch gap from the stance toe's heights read once is
    /// the definition's to the bit: value, gradient and stance derivative,
    /// on rough ground, on a bump's flank and with the legs (nearly)
    /// together, where the chord slope is the midpoint's `h′`.
    #[test]
    fn branch_gap_from_the_stance_heights_is_the_definitions_bits() {
        let points = (0..400).map(|i| {
            let s = -0.5 + 0.005 * i as f64;
            (s, 0.01 * (7.0 * s).sin() + 0.004 * (23.0 * s).cos())
        });
        let heights = Heights::from_points(points).unwrap();
        let model = CompassGait::new(Params::default(), ControlBounds::default()).unwrap();
        let bits = |v: f64| v.to_bits();
        for i in 0..2000 {
            let t = i as f64;
            let th_st = 0.35 * (0.37 * t).sin();
            // Every tenth pair has the legs within 1e-7 rad of each other.
            let th_sw = if i % 10 == 0 {
                th_st - 1e-7 * (0.5 + 0.5 * (0.11 * t).cos())
            } else {
                0.4 * (0.23 * t).cos()
            };
            let q = Vector4::new(th_st, th_sw, (0.7 * t).sin(), -(0.3 * t).cos());
            let stance = 0.6 * (0.05 * t).sin();
            let (e, grad, e_p) = model.branch_gap(&heights, &q, stance);
            let under = heights.derivatives(stance);
            let (e2, grad2, e_p2) = model.branch_gap_from(&heights, &q, stance, under);
            let e3 = model.branch_gap_value_from(&heights, &q, stance, under.0);
            assert_eq!(bits(e), bits(e2), "{q:?} {stance}");
            assert_eq!(bits(e), bits(e3), "{q:?} {stance}");
            assert_eq!(bits(e_p), bits(e_p2), "{q:?} {stance}");
            for k in 0..4 {
                assert_eq!(bits(grad[k]), bits(grad2[k]), "{q:?} {stance}");
            }
        }
    }
}
