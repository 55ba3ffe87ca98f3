//! The SLIP's periodic running gaits: apex fixed points `P(x*, u) = x*` at
//! a touchdown angle `θ` and a dimensionless energy `E/(m·g·r0)`, neutral
//! energy control (`e = 0`, so the energy is conserved and the apex map
//! restricted to it is one-dimensional).
//!
//! The fixed points are the zeros of `z ↦ z'(z) − z` on the energy level
//! (`ẋ` from the energy): bracketed on a grid of apex heights between the
//! lowest apex that can place the leg (`r0·cos θ`) and the highest the
//! energy reaches (`E·r0`), refined by bisection to round-off. The stable
//! one is the one whose second eigenvalue (the first is 1, the conserved
//! energy) lies inside the unit circle.
//!
//! Symbols: `z` apex height [m], `x_dot` apex speed [m/s], `period` [s],
//! `step_length` [m] apex to apex, `foothold` [m] touchdown point from the
//! starting apex, `eigenvalues` of `∂[z', ẋ']/∂[z, ẋ]`.

use super::{Controls, Slip};
use crate::error::{Error, Value};
use crate::integrate::Settings;
use crate::linearize::Linearizer;
use crate::return_map::{ReturnMap, StepOutcome};
use nalgebra::{SMatrix, Vector2};

/// Apex heights tried when bracketing the fixed points.
const GRID: usize = 400;

/// A periodic running gait.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedPoint {
    /// The apex `[z, ẋ]` [m, m/s].
    pub x_apex: Vector2<f64>,
    /// The controls `[θ, 0]`.
    pub u: Controls,
    /// Apex to apex [s].
    pub period: f64,
    /// Horizontal distance the body travels in one step [m].
    pub step_length: f64,
    /// The touchdown point relative to the starting apex [m].
    pub foothold: f64,
    /// `[re, im]` of the two eigenvalues of the apex map's 2×2 Jacobian.
    pub eigenvalues: [[f64; 2]; 2],
}

/// The eigenvalues `[re, im]` of a 2×2 matrix, the one nearer to 1 first
/// (for an energy-conserving apex map: the conserved direction, then the
/// one that decides stability).
pub fn eigenvalues_2x2(a: &SMatrix<f64, 2, 2>) -> [[f64; 2]; 2] {
    let half_trace = 0.5 * (a[(0, 0)] + a[(1, 1)]);
    let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
    let disc = half_trace * half_trace - det;
    if disc >= 0.0 {
        let s = disc.sqrt();
        let (a, b) = (half_trace + s, half_trace - s);
        if (a - 1.0).abs() <= (b - 1.0).abs() {
            [[a, 0.0], [b, 0.0]]
        } else {
            [[b, 0.0], [a, 0.0]]
        }
    } else {
        let s = (-disc).sqrt();
        [[half_trace, s], [half_trace, -s]]
    }
}

impl Slip {
    /// The stable apex fixed point at touchdown angle `theta` [rad] and
    /// dimensionless energy `energy`, neutral energy control. `Err` names
    /// the input when it is out of range or when no stable gait exists.
    pub fn fixed_point(
        &self,
        theta: f64,
        energy: f64,
        settings: &Settings,
    ) -> Result<FixedPoint, Error> {
        settings.validate()?;
        let (lo, hi) = crate::hybrid::HybridModel::control_bounds(self);
        if !(theta.is_finite() && theta > lo[0] && theta <= hi[0]) {
            return Err(Error::InvalidParameter {
                field: "touchdown_angle",
                value: theta,
                reason: "must be in (0, 1.2] rad",
            });
        }
        let r0 = self.params.r0;
        let z_lo = r0 * theta.cos();
        if !(energy.is_finite() && energy * r0 > z_lo && energy <= 100.0) {
            return Err(Error::InvalidParameter {
                field: "energy",
                value: energy,
                reason: "must exceed cos(touchdown_angle) (an apex that can place the leg) and be ≤ 100",
            });
        }
        let map = ReturnMap::new(self, *settings);
        let u = Vector2::new(theta, 0.0);
        // z'(z) − z on the energy level, `None` after a fall.
        let residual = |z: f64| -> Option<f64> {
            let x_dot = self.apex_speed(z, energy)?;
            match map.step(&Slip::apex(z, x_dot), &u) {
                StepOutcome::Impact(s) => Some(s.x_next[0] - z),
                _ => None,
            }
        };
        let z_hi = energy * r0;
        let grid: Vec<(f64, Option<f64>)> = (1..GRID)
            .map(|i| {
                let z = z_lo + (z_hi - z_lo) * i as f64 / GRID as f64;
                (z, residual(z))
            })
            .collect();
        let mut best: Option<FixedPoint> = None;
        for w in grid.windows(2) {
            let ((mut a, Some(mut ra)), (mut b, Some(rb))) = (w[0], w[1]) else {
                continue;
            };
            if ra.signum() == rb.signum() && ra != 0.0 {
                continue;
            }
            // Bisection to round-off: the residual is smooth inside a
            // bracket of surviving steps.
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                let Some(rm) = residual(m) else { break };
                if rm.signum() == ra.signum() {
                    (a, ra) = (m, rm);
                } else {
                    b = m;
                }
            }
            let z = 0.5 * (a + b);
            if let Some(fp) = self.gait_at(&map, z, energy, &u)? {
                let stable = fp.eigenvalues[1][0].hypot(fp.eigenvalues[1][1]) < 1.0;
                if stable && best.is_none() {
                    best = Some(fp);
                }
            }
        }
        best.ok_or_else(|| Error::Numerical {
            what: "SLIP fixed point",
            reason: format!(
                "no stable apex fixed point at touchdown_angle = {} rad, energy = {}",
                Value(theta),
                Value(energy)
            ),
        })
    }

    fn gait_at(
        &self,
        map: &ReturnMap<'_, Slip>,
        z: f64,
        energy: f64,
        u: &Controls,
    ) -> Result<Option<FixedPoint>, Error> {
        let Some(x_dot) = self.apex_speed(z, energy) else {
            return Ok(None);
        };
        let x = Slip::apex(z, x_dot);
        let (outcome, jac) = map.linearize::<6, 4, 2, 6>(Linearizer::Analytic, &x, u)?;
        let (Some(step), Some(jac)) = (outcome.impact(), jac) else {
            return Ok(None);
        };
        let a2 = jac.a.fixed_view::<2, 2>(0, 0).into_owned();
        Ok(Some(FixedPoint {
            x_apex: Vector2::new(z, x_dot),
            u: *u,
            period: step.time,
            step_length: step.x_next[2] - x[2],
            foothold: step.x_next[3] - x[2],
            eigenvalues: eigenvalues_2x2(&a2),
        }))
    }
}
