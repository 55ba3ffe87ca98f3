//! A time-indexed reference trajectory `qᵈ(t)` for the hip PD controller.
//!
//! The reference is a sampled trajectory (the passive gait) on a uniform time
//! grid, interpolated by cubic Hermite polynomials that use the sampled state
//! and its time derivative. With a few hundred samples per step the
//! interpolation error is far below the integrator tolerance (see the tests),
//! evaluation is O(1) and allocation-free, and it is generic over the scalar
//! so dual numbers (a dual event time) flow through it.
//!
//! Past the last sample the reference is held at its last value
//! (positions and velocities), so `qᵈ` is continuous but its time derivative
//! jumps there: models report that instant as a breakpoint.
//!
//! Symbols: `t` time since the impact [s], `dt` sample spacing [s],
//! `q` sampled states, `q_dot` their time derivatives.

use crate::hybrid::Real;
use nalgebra::SVector;

/// A uniformly sampled trajectory with Hermite interpolation.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference<const N: usize> {
    dt: f64,
    q: Vec<SVector<f64, N>>,
    q_dot: Vec<SVector<f64, N>>,
}

impl<const N: usize> Reference<N> {
    /// A reference that is identically zero (for walkers without PD control).
    pub fn zero() -> Self {
        Reference {
            dt: 1.0,
            q: vec![SVector::zeros(); 2],
            q_dot: vec![SVector::zeros(); 2],
        }
    }

    /// Build from samples at `t = i·dt`, `i = 0..q.len()`.
    /// `q` and `q_dot` must have the same length ≥ 2 and `dt > 0`
    /// (checked by the caller that produced them).
    pub(crate) fn from_samples(
        dt: f64,
        q: Vec<SVector<f64, N>>,
        q_dot: Vec<SVector<f64, N>>,
    ) -> Self {
        debug_assert!(q.len() >= 2 && q.len() == q_dot.len() && dt > 0.0);
        Reference { dt, q, q_dot }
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
        let s2 = s * s;
        let s3 = s2 * s;
        let h00 = s3 * 2.0 - s2 * 3.0 + 1.0;
        let h10 = s3 - s2 * 2.0 + s;
        let h01 = -s3 * 2.0 + s2 * 3.0;
        let h11 = s3 - s2;
        let (q0, q1, d0, d1) = (
            &self.q[i],
            &self.q[i + 1],
            &self.q_dot[i],
            &self.q_dot[i + 1],
        );
        SVector::from_fn(|k, _| {
            h00 * q0[k] + h10 * (d0[k] * self.dt) + h01 * q1[k] + h11 * (d1[k] * self.dt)
        })
    }
}
