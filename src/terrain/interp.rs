//! The interpolant of the cost cloud: a monotone piecewise cubic Hermite
//! interpolant (PCHIP; Fritsch & Carlson 1980, with the knot slopes of
//! Fritsch & Butland 1984 — the ones of MATLAB's `pchip` and SciPy's
//! `PchipInterpolator`).
//!
//! Symbols: knots `s_i` [m] (strictly increasing), values `c_i` [–], knot
//! slopes `d_i = c'(s_i)` [1/m], interval width `h_i = s_{i+1} − s_i` [m],
//! secant `δ_i = (c_{i+1} − c_i)/h_i` [1/m].
//!
//! Knot slopes: `d_i = 0` where the data turn (`δ_{i−1} δ_i ≤ 0`), else the
//! weighted harmonic mean
//! `d_i = (w_1 + w_2)/(w_1/δ_{i−1} + w_2/δ_i)`, `w_1 = 2h_i + h_{i−1}`,
//! `w_2 = h_i + 2h_{i−1}`, which lies between the secants and below
//! `3·min(|δ_{i−1}|, |δ_i|)`. Ends: the one-sided three-point formula,
//! set to 0 if its sign differs from `δ`, limited to `3δ` where the data
//! turn. On every interval both slopes then have the secant's sign (or are
//! 0) and are at most three times it, the Fritsch–Carlson condition for a
//! monotone cubic: **`c` stays within `[min(c_i, c_{i+1}), max(c_i,
//! c_{i+1})]` on `[s_i, s_{i+1}]`** — no overshoot, whatever the spacing.
//!
//! On `[s_i, s_{i+1}]`, `t = (s − s_i)/h_i`:
//!
//! ```text
//! c(s)   = (2t³ − 3t² + 1) c_i + (t³ − 2t² + t) h d_i + (−2t³ + 3t²) c_{i+1} + (t³ − t²) h d_{i+1}
//! c'(s)  = 6(t² − t)(c_i − c_{i+1})/h + (3t² − 4t + 1) d_i + (3t² − 2t) d_{i+1}
//! c''(s) = (12t − 6)(c_i − c_{i+1})/h² + ((6t − 4) d_i + (6t − 2) d_{i+1})/h
//! ```
//!
//! `c` is C¹; `c''` is the exact second derivative inside each interval
//! and jumps at the knots (there the interval to the right is used).
//!
//! Outside `[s_0, s_{n−1}]` the cost is the end value, `c' = c'' = 0`.
//! Evaluation finds the interval by one guess from the mean knot spacing
//! (right at once on the evenly spaced grids the generators write, where
//! the walker's guard evaluates heights thousands of times a step), checked
//! against its knots and else a binary search (`O(log n)`): the interval is
//! the same either way, so are the bits. It never allocates.

/// Monotone piecewise cubic Hermite interpolant through strictly increasing
/// knots.
#[derive(Debug, Clone)]
pub(crate) struct Pchip {
    s: Box<[f64]>,
    c: Box<[f64]>,
    d: Box<[f64]>,
    /// `(n − 1)/(s_{n−1} − s_0)`: the reciprocal mean spacing, for the
    /// interval guess [1/m].
    inv_spacing: f64,
}

/// Where an abscissa lies: NaN, at or beyond an end knot (the value
/// there), or inside interval `i` at `t = (x − s_i)/h_i`.
enum Place {
    Nan,
    End(f64),
    Inside(usize, f64),
}

/// The one-sided end slope from the two end intervals (`h0`, `delta0` the
/// end one), shape-preserving (SciPy's `_edge_case`).
fn end_slope(h0: f64, h1: f64, delta0: f64, delta1: f64) -> f64 {
    let d = ((2.0 * h0 + h1) * delta0 - h0 * delta1) / (h0 + h1);
    if d.signum() != delta0.signum() || delta0 == 0.0 {
        0.0
    } else if delta0.signum() != delta1.signum() && d.abs() > 3.0 * delta0.abs() {
        3.0 * delta0
    } else {
        d
    }
}

impl Pchip {
    /// Build from strictly increasing `s` and matching `c` (both non-empty,
    /// checked by the caller).
    pub(crate) fn new(s: Vec<f64>, c: Vec<f64>) -> Self {
        debug_assert_eq!(s.len(), c.len());
        let n = s.len();
        let mut d = vec![0.0; n];
        if n == 2 {
            let delta = (c[1] - c[0]) / (s[1] - s[0]);
            d = vec![delta, delta];
        } else if n >= 3 {
            let h = |i: usize| s[i + 1] - s[i];
            let delta = |i: usize| (c[i + 1] - c[i]) / h(i);
            for (i, di) in d.iter_mut().enumerate().take(n - 1).skip(1) {
                let (d0, d1) = (delta(i - 1), delta(i));
                if d0 * d1 > 0.0 {
                    let (w1, w2) = (2.0 * h(i) + h(i - 1), h(i) + 2.0 * h(i - 1));
                    *di = (w1 + w2) / (w1 / d0 + w2 / d1);
                }
            }
            d[0] = end_slope(h(0), h(1), delta(0), delta(1));
            d[n - 1] = end_slope(h(n - 2), h(n - 3), delta(n - 2), delta(n - 3));
        }
        let inv_spacing = match n {
            0 | 1 => 0.0,
            _ => (n - 1) as f64 / (s[n - 1] - s[0]),
        };
        Pchip {
            inv_spacing,
            s: s.into_boxed_slice(),
            c: c.into_boxed_slice(),
            d: d.into_boxed_slice(),
        }
    }

    pub(crate) fn s(&self) -> &[f64] {
        &self.s
    }

    pub(crate) fn c(&self) -> &[f64] {
        &self.c
    }

    pub(crate) fn heap_bytes(&self) -> usize {
        3 * self.s.len() * std::mem::size_of::<f64>()
    }

    /// The `i` with `s_i ≤ x < s_{i+1}`, for `s_0 < x < s_{n−1}`.
    #[inline(always)]
    fn interval(&self, x: f64) -> usize {
        let n = self.s.len();
        // `x − s_0 > 0`: through `i64` (the cheaper saturating conversion)
        // the same index as directly to `usize`.
        let guess = ((((x - self.s[0]) * self.inv_spacing) as i64) as usize).min(n - 2);
        if self.s[guess] <= x && x < self.s[guess + 1] {
            return guess;
        }
        // n >= 2 here and s[0] < x < s[n-1]: 1 <= j <= n-1.
        self.s.partition_point(|&v| v <= x) - 1
    }

    /// Where `x` lies.
    #[inline(always)]
    fn locate(&self, x: f64) -> Place {
        let n = self.s.len();
        if x.is_nan() {
            return Place::Nan;
        }
        if x <= self.s[0] {
            return Place::End(self.c[0]);
        }
        if x >= self.s[n - 1] {
            return Place::End(self.c[n - 1]);
        }
        let i = self.interval(x);
        let (s0, s1) = (self.s[i], self.s[i + 1]);
        let t = ((x - s0) / (s1 - s0)).clamp(0.0, 1.0);
        Place::Inside(i, t)
    }

    /// `c` on interval `i` at `t`.
    #[inline(always)]
    fn value_at(&self, i: usize, t: f64) -> f64 {
        let (c0, c1) = (self.c[i], self.c[i + 1]);
        let (d0, d1) = (self.d[i], self.d[i + 1]);
        let h = self.s[i + 1] - self.s[i];
        let (t2, t3) = (t * t, t * t * t);
        // The value as a convex combination of c0, c1 plus the slope terms
        // (both basis weights in [0, 1]: no cancellation of large values).
        let w1 = 3.0 * t2 - 2.0 * t3;
        (1.0 - w1) * c0 + w1 * c1 + h * ((t3 - 2.0 * t2 + t) * d0 + (t3 - t2) * d1)
    }

    /// `c` at `x`, as [`Pchip::eval`]'s first component (the walker's guard
    /// and toe checks need the height alone, thousands of times a step).
    #[inline]
    pub(crate) fn value(&self, x: f64) -> f64 {
        match self.locate(x) {
            Place::Inside(i, t) => self.value_at(i, t),
            Place::End(c) => c,
            Place::Nan => f64::NAN,
        }
    }

    /// `(c, c', c'')` at `x`.
    #[inline]
    pub(crate) fn eval(&self, x: f64) -> (f64, f64, f64) {
        let (i, t) = match self.locate(x) {
            Place::Inside(i, t) => (i, t),
            Place::End(c) => return (c, 0.0, 0.0),
            Place::Nan => return (f64::NAN, f64::NAN, f64::NAN),
        };
        let value = self.value_at(i, t);
        let (c0, c1) = (self.c[i], self.c[i + 1]);
        let (d0, d1) = (self.d[i], self.d[i + 1]);
        let h = self.s[i + 1] - self.s[i];
        let t2 = t * t;
        let jump = c0 - c1;
        let slope = 6.0 * (t2 - t) * (jump / h)
            + (3.0 * t2 - 4.0 * t + 1.0) * d0
            + (3.0 * t2 - 2.0 * t) * d1;
        let curvature =
            ((12.0 * t - 6.0) * (jump / h) + (6.0 * t - 4.0) * d0 + (6.0 * t - 2.0) * d1) / h;
        (value, slope, curvature)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interval guess from the mean spacing is only a shortcut: on even,
    /// uneven and clustered knots every point (knots themselves included,
    /// where rounding could put the guess one off) lies in the interval the
    /// binary search finds.
    #[test]
    fn the_interval_guess_finds_the_binary_searchs_interval() {
        let even: Vec<f64> = (0..2501).map(|i| -1.0 + 0.01 * i as f64).collect();
        let uneven: Vec<f64> = (0..300).map(|i| (i as f64 * 0.05).powi(2)).collect();
        let clustered = vec![0.0, 1e-6, 2e-6, 0.5, 10.0, 10.000001];
        for s in [even, uneven, clustered] {
            let c: Vec<f64> = s.iter().map(|v| (3.0 * v).sin()).collect();
            let p = Pchip::new(s.clone(), c);
            let (lo, hi) = (s[0], s[s.len() - 1]);
            let mut points: Vec<f64> = s[1..s.len() - 1].to_vec();
            points.extend((1..5000).map(|k| lo + (hi - lo) * k as f64 / 5000.0));
            for x in points {
                let expected = s.partition_point(|&v| v <= x) - 1;
                assert_eq!(p.interval(x), expected, "x = {x}");
            }
        }
    }

    /// The value alone is `eval`'s value to the bit, inside, at the knots,
    /// beyond both ends and for NaN.
    #[test]
    fn value_is_evals_value() {
        let s: Vec<f64> = (0..300).map(|i| (i as f64 * 0.05).powi(2)).collect();
        let c: Vec<f64> = s.iter().map(|v| (3.0 * v).sin()).collect();
        let p = Pchip::new(s.clone(), c);
        let (lo, hi) = (s[0], s[s.len() - 1]);
        let mut points: Vec<f64> = s.clone();
        points.extend((0..=5000).map(|k| lo - 1.0 + (hi - lo + 2.0) * k as f64 / 5000.0));
        points.push(f64::NAN);
        for x in points {
            assert_eq!(p.value(x).to_bits(), p.eval(x).0.to_bits(), "x = {x}");
        }
    }
}
