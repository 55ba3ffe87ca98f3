//! Toy problems for the iLQR tests and benchmarks (shared by `tests/ilqr.rs`,
//! `tests/no_alloc.rs` and `benches/ilqr.rs`).
#![allow(dead_code)]

use std::cell::Cell;

use nalgebra::{SMatrix, SVector};
use stepwise::ilqr::Dynamics;

/// Central-difference Jacobians of a map (allocation-free).
pub fn central_jacobians<const NX: usize, const NU: usize>(
    f: impl Fn(&SVector<f64, NX>, &SVector<f64, NU>) -> Option<SVector<f64, NX>>,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> Option<(SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
    let h = 1e-6;
    let x_next = f(x, u)?;
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for j in 0..NX {
        let mut xp = *x;
        let mut xm = *x;
        xp[j] += h;
        xm[j] -= h;
        a.set_column(j, &((f(&xp, u)? - f(&xm, u)?) / (2.0 * h)));
    }
    for j in 0..NU {
        let mut up = *u;
        let mut um = *u;
        up[j] += h;
        um[j] -= h;
        b.set_column(j, &((f(x, &up)? - f(x, &um)?) / (2.0 * h)));
    }
    Some((x_next, a, b))
}

/// A linear map `x⁺ = A x + B u` (exact Jacobians), optionally bounded.
#[derive(Clone, Copy, Debug)]
pub struct Linear<const NX: usize, const NU: usize> {
    pub a: SMatrix<f64, NX, NX>,
    pub b: SMatrix<f64, NX, NU>,
    pub lower: SVector<f64, NU>,
    pub upper: SVector<f64, NU>,
}

impl<const NX: usize, const NU: usize> Linear<NX, NU> {
    pub fn unbounded(a: SMatrix<f64, NX, NX>, b: SMatrix<f64, NX, NU>) -> Self {
        Self {
            a,
            b,
            lower: SVector::repeat(f64::NEG_INFINITY),
            upper: SVector::repeat(f64::INFINITY),
        }
    }
}

impl<const NX: usize, const NU: usize> Dynamics<NX, NU> for Linear<NX, NU> {
    fn step(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Option<SVector<f64, NX>> {
        Some(self.a * x + self.b * u)
    }
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
        Some((self.a * x + self.b * u, self.a, self.b))
    }
    fn control_bounds(&self) -> (SVector<f64, NU>, SVector<f64, NU>) {
        (self.lower, self.upper)
    }
}

/// A walker-like nonlinear return map, NX = 4, NU = 6: `x = [e0, e1, e2, p]` with `e` the
/// deviation from a stable passive gait (fixed point `e = 0` at `u = 0`) and `p` the foothold,
/// advanced by a step length that the state and the controls modulate. It "falls" (returns
/// `None`) when `max |e_i|` exceeds `fall_limit`. Controls are shaped like the walker's:
/// two toe impulses in `[0, impulse_max]`, four gains in `[-gain_max, gain_max]`.
#[derive(Clone, Copy, Debug)]
pub struct ToyWalker {
    pub fall_limit: f64,
    pub impulse_max: f64,
    pub gain_max: f64,
    /// Passive step length [m].
    pub step_length: f64,
}

impl Default for ToyWalker {
    fn default() -> Self {
        Self {
            fall_limit: 1.0,
            impulse_max: 2.0,
            gain_max: 20.0,
            step_length: 0.5,
        }
    }
}

impl ToyWalker {
    pub fn map(&self, x: &SVector<f64, 4>, u: &SVector<f64, 6>) -> Option<SVector<f64, 4>> {
        let (e0, e1, e2, p) = (x[0], x[1], x[2], x[3]);
        let n0 = 0.4 * e0 - 0.2 * e1 + 0.1 * e2.sin() + 0.30 * u[0] - 0.20 * u[1] + 0.01 * u[2];
        let n1 = 0.1 * e0 + 0.3 * e1 + 0.2 * e0 * e2 - 0.05 * u[0] + 0.25 * u[1] + 0.02 * u[3];
        let n2 =
            0.1 * e0.tanh() - 0.2 * e1 + 0.2 * e2 + 0.01 * u[4] + 0.01 * u[5] + 0.1 * u[0] * u[1];
        let ell = self.step_length
            + 0.15 * (e0 - 0.6 * u[0] + 0.8 * u[1] + 0.02 * u[2] + 0.02 * u[4]).tanh()
            + 0.05 * e1;
        let next = SVector::from([n0, n1, n2, p + ell]);
        let worst = n0.abs().max(n1.abs()).max(n2.abs());
        (worst <= self.fall_limit).then_some(next)
    }
}

impl Dynamics<4, 6> for ToyWalker {
    fn step(&self, x: &SVector<f64, 4>, u: &SVector<f64, 6>) -> Option<SVector<f64, 4>> {
        self.map(x, u)
    }
    fn linearize(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 6>,
    ) -> Option<(SVector<f64, 4>, SMatrix<f64, 4, 4>, SMatrix<f64, 4, 6>)> {
        central_jacobians(|x, u| self.map(x, u), x, u)
    }
    fn control_bounds(&self) -> (SVector<f64, 6>, SVector<f64, 6>) {
        let g = self.gain_max;
        (
            SVector::from([0.0, 0.0, -g, -g, -g, -g]),
            SVector::from([self.impulse_max, self.impulse_max, g, g, g, g]),
        )
    }
}

/// `x⁺ = x + u` on a line with a cliff: stepping beyond `cliff` falls (`None`).
/// Counts the falls it reported.
#[derive(Debug, Default)]
pub struct Cliff {
    pub cliff: f64,
    pub falls: Cell<usize>,
}

impl Dynamics<1, 1> for Cliff {
    fn step(&self, x: &SVector<f64, 1>, u: &SVector<f64, 1>) -> Option<SVector<f64, 1>> {
        let next = x + u;
        if next[0] > self.cliff {
            self.falls.set(self.falls.get() + 1);
            None
        } else {
            Some(next)
        }
    }
    fn linearize(
        &self,
        x: &SVector<f64, 1>,
        u: &SVector<f64, 1>,
    ) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>)> {
        Some((self.step(x, u)?, SMatrix::identity(), SMatrix::identity()))
    }
    fn control_bounds(&self) -> (SVector<f64, 1>, SVector<f64, 1>) {
        (
            SVector::repeat(f64::NEG_INFINITY),
            SVector::repeat(f64::INFINITY),
        )
    }
}
