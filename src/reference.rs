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
#[derive(Clone, Debug, PartialEq)]
pub struct Reference<const N: usize> {
    dt: f64,
    q: Vec<SVector<f64, N>>,
    /// `dt · q̇` at the samples.
    q_dot: Vec<SVector<f64, N>>,
    /// `dt² · q̈` at the samples.
    q_ddot: Vec<SVector<f64, N>>,
}

impl<const N: usize> Reference<N> {
    /// A reference that is identically zero (for walkers without PD control).
    pub fn zero() -> Self {
        Reference {
            dt: 1.0,
            q: vec![SVector::zeros(); 2],
            q_dot: vec![SVector::zeros(); 2],
            q_ddot: vec![SVector::zeros(); 2],
        }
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
        Reference {
            dt,
            q,
            q_dot: q_dot.into_iter().map(|d| d * dt).collect(),
            q_ddot: q_ddot.into_iter().map(|a| a * (dt * dt)).collect(),
        }
    }

    /// Duration covered by the samples [s].
    pub fn duration(&self) -> f64 {
        self.dt * (self.q.len() - 1) as f64
    }

    /// `qᵈ(t)`; held at the end values for `t` past the duration and at the
    /// start values for negative `t`.
    #[inline]
    pub fn eval<T: Real>(&self, t: T) -> SVector<T, N> {
        let last = self.q.len() - 1;
        let tr = t.re();
        if tr >= self.duration() {
            return self.q[last].map(T::from);
        }
        if tr <= 0.0 {
            return self.q[0].map(T::from);
        }
        let i = ((tr / self.dt) as usize).min(last - 1);
        let s = (t - i as f64 * self.dt) / self.dt;
        let u = -s + 1.0;
        let s2 = s * s;
        let s3 = s2 * s;
        let u2 = u * u;
        let u3 = u2 * u;
        // Quintic Hermite basis on [0, 1]: value, slope and curvature at
        // each end.
        let h01 = s3 * (s * (s * 6.0 - 15.0) + 10.0);
        let h00 = -h01 + 1.0;
        let h10 = s * u3 * (s * 3.0 + 1.0);
        let h20 = s2 * u3 * 0.5;
        let h21 = s3 * u2 * 0.5;
        let h11 = -(s3 * u * (-s * 3.0 + 4.0));
        let (q0, q1, d0, d1, a0, a1) = (
            &self.q[i],
            &self.q[i + 1],
            &self.q_dot[i],
            &self.q_dot[i + 1],
            &self.q_ddot[i],
            &self.q_ddot[i + 1],
        );
        SVector::from_fn(|k, _| {
            h00 * q0[k] + h01 * q1[k] + h10 * d0[k] + h11 * d1[k] + h20 * a0[k] + h21 * a1[k]
        })
    }
}
