//! A time-indexed reference trajectory `qᵈ(t)` for the hip PD controller.
//!
//! The reference is a sampled trajectory (the passive gait) on a uniform time
//! grid, interpolated by quintic Hermite polynomials that use the sampled
//! state and its first and second time derivatives. The interpolant is
//! therefore C² in `t` across the knots (cubic Hermite, used before, was only
//! C¹, which kept DOP853 from reaching 1e-10 on controlled steps;
//! `docs/integrator.md`). With 256 intervals per step its interpolation
//! error is far below the integrator tolerance: at the interval midpoints it
//! is within 5e-13 of the passive flow from the left sample, which is the
//! sampling integration's own error (`tests/integrator.rs`). Evaluation is
//! O(1) and allocation-free, and it is generic over the scalar so dual
//! numbers (a dual event time) flow through it.
//!
//! Past the last sample the reference is held at its last value
//! (positions and velocities), so `qᵈ` is continuous but its time derivative
//! jumps there: models report that instant as a breakpoint.
//!
//! Symbols: `t` time since the impact [s], `dt` sample spacing [s],
//! `q` sampled states, `q_dot`/`q_ddot` their first/second time derivatives
//! (stored pre-scaled by `dt`/`dt²`).

use crate::hybrid::Real;
use nalgebra::SVector;

/// A uniformly sampled trajectory with quintic Hermite interpolation.
///
/// Each interval's quintic is stored in the monomial basis of the local
/// coordinate `s = (t − i·dt)/dt ∈ [0, 1]`, so an evaluation is one
/// multiplication for the interval index and a Horner scheme (five
/// multiply–adds per component): no Hermite basis to build, one table row
/// to read.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference<const N: usize> {
    dt: f64,
    /// `1 / dt`.
    inv_dt: f64,
    /// `dt · (number of intervals)`.
    duration: f64,
    /// Per interval, the coefficients `c0 … c5` of `Σ_j c_j s^j`.
    coeffs: Vec<[SVector<f64, N>; 6]>,
    /// The first and the last sample (held outside the covered times).
    first: SVector<f64, N>,
    last: SVector<f64, N>,
}

impl<const N: usize> Reference<N> {
    /// A reference that is identically zero (for walkers without PD control).
    pub fn zero() -> Self {
        let z = SVector::zeros();
        Reference::from_scaled(1.0, &[z, z], &[z, z], &[z, z])
    }

    /// Build from samples at `t = i·dt`, `i = 0..q.len()`, with their first
    /// (`q_dot`) and second (`q_ddot`) time derivatives.
    /// The three must have the same length ≥ 2 and `dt > 0`
    /// (checked by the caller that produced them).
    pub(crate) fn from_samples(
        dt: f64,
        q: Vec<SVector<f64, N>>,
        q_dot: Vec<SVector<f64, N>>,
        q_ddot: Vec<SVector<f64, N>>,
    ) -> Self {
        debug_assert!(
            q.len() >= 2 && q.len() == q_dot.len() && q.len() == q_ddot.len() && dt > 0.0
        );
        let d: Vec<_> = q_dot.into_iter().map(|d| d * dt).collect();
        let a: Vec<_> = q_ddot.into_iter().map(|a| a * (dt * dt)).collect();
        Reference::from_scaled(dt, &q, &d, &a)
    }

    /// From the samples `q`, `d = dt·q̇` and `a = dt²·q̈`: on each interval
    /// the quintic with value, slope and curvature `(q0, d0, a0)` at `s = 0`
    /// and `(q1, d1, a1)` at `s = 1`, in the monomial basis.
    fn from_scaled(
        dt: f64,
        q: &[SVector<f64, N>],
        d: &[SVector<f64, N>],
        a: &[SVector<f64, N>],
    ) -> Self {
        let coeffs = (0..q.len() - 1)
            .map(|i| {
                let (q0, q1, d0, d1, a0, a1) = (q[i], q[i + 1], d[i], d[i + 1], a[i], a[i + 1]);
                let dq = q1 - q0;
                [
                    q0,
                    d0,
                    a0 * 0.5,
                    dq * 10.0 - d0 * 6.0 - d1 * 4.0 - a0 * 1.5 + a1 * 0.5,
                    dq * -15.0 + d0 * 8.0 + d1 * 7.0 + a0 * 1.5 - a1,
                    dq * 6.0 - (d0 + d1) * 3.0 - a0 * 0.5 + a1 * 0.5,
                ]
            })
            .collect::<Vec<_>>();
        Reference {
            dt,
            inv_dt: 1.0 / dt,
            duration: dt * coeffs.len() as f64,
            coeffs,
            first: q[0],
            last: q[q.len() - 1],
        }
    }

    /// Duration covered by the samples [s].
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// `qᵈ(t)`; held at the end values for `t` past the duration and at the
    /// start values for negative `t`.
    #[inline]
    pub fn eval<T: Real>(&self, t: T) -> SVector<T, N> {
        let tr = t.re();
        if tr >= self.duration {
            return self.last.map(T::from);
        }
        if tr <= 0.0 {
            return self.first.map(T::from);
        }
        // `tr > 0` or NaN here: through `i64` (the cheaper saturating
        // conversion) the same index as directly to `usize`.
        let i = (((tr * self.inv_dt) as i64) as usize).min(self.coeffs.len() - 1);
        let c = &self.coeffs[i];
        let s = (t - i as f64 * self.dt) * self.inv_dt;
        SVector::from_fn(|k, _| {
            ((((s * c[5][k] + c[4][k]) * s + c[3][k]) * s + c[2][k]) * s + c[1][k]) * s + c[0][k]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// The monomial form is the quintic Hermite interpolant: it matches the
    /// Hermite-basis evaluation (values, slopes, curvatures at both ends)
    /// to round-off inside every interval and at the knots.
    #[test]
    fn monomial_form_is_the_quintic_hermite_interpolant() {
        let (dt, n) = (0.01, 40);
        let f = |t: f64| Vector2::new((3.0 * t).sin() + 0.2, (2.0 * t).cos() * t);
        let df = |t: f64| {
            Vector2::new(
                3.0 * (3.0 * t).cos(),
                (2.0 * t).cos() - 2.0 * t * (2.0 * t).sin(),
            )
        };
        let ddf = |t: f64| {
            Vector2::new(
                -9.0 * (3.0 * t).sin(),
                -4.0 * (2.0 * t).sin() - 4.0 * t * (2.0 * t).cos(),
            )
        };
        let ts: Vec<f64> = (0..=n).map(|i| i as f64 * dt).collect();
        let r = Reference::from_samples(
            dt,
            ts.iter().map(|&t| f(t)).collect(),
            ts.iter().map(|&t| df(t)).collect(),
            ts.iter().map(|&t| ddf(t)).collect(),
        );
        let mut worst: f64 = 0.0;
        for i in 0..n {
            // At a knot the index may round to the interval on its left.
            worst = worst.max((r.eval(ts[i]) - f(ts[i])).amax());
            for s in [1e-9, 0.1, 0.37, 0.5, 0.81, 1.0 - 1e-9] {
                let t = (i as f64 + s) * dt;
                let u = 1.0 - s;
                let (q0, q1) = (f(ts[i]), f(ts[i + 1]));
                let (d0, d1) = (df(ts[i]) * dt, df(ts[i + 1]) * dt);
                let (a0, a1) = (ddf(ts[i]) * (dt * dt), ddf(ts[i + 1]) * (dt * dt));
                let h01 = s.powi(3) * (s * (s * 6.0 - 15.0) + 10.0);
                let hermite = q0 * (1.0 - h01) + q1 * h01 + d0 * (s * u.powi(3) * (3.0 * s + 1.0))
                    - d1 * (s.powi(3) * u * (4.0 - 3.0 * s))
                    + a0 * (0.5 * s * s * u.powi(3))
                    + a1 * (0.5 * s.powi(3) * u * u);
                worst = worst.max((r.eval(t) - hermite).amax());
            }
        }
        assert!(worst < 1e-15, "{worst:e}");
    }
}
