//! Box-constrained quadratic program by projected Newton (Tassa, Mansard & Todorov 2014, Alg. 1):
//!
//! ```text
//! min_x ½ xᵀ H x + gᵀ x    s.t.  lower ≤ x ≤ upper        (H positive definite on the free set)
//! ```
//!
//! Symbols: `h` = H, `g`, `lower`, `upper`, `x`; `grad = g + H x`; a variable is *clamped* when it
//! sits on a bound and its gradient pushes outward, otherwise *free*; `h_ff` = H restricted to the
//! free set, Cholesky-factored.
//!
//! The free block is factored inside a full `N × N` matrix whose clamped rows and columns are
//! replaced by the identity: that matrix is positive definite exactly when `h_ff` is, a solve with a
//! right-hand side that is zero on the clamped rows returns zero there, and everything stays on the
//! stack (no variable-size matrices).

use nalgebra::{Cholesky, Const, SMatrix, SVector};

/// Settings of the projected-Newton iteration. The defaults are those of Tassa's `boxQP`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxQpSettings {
    /// Maximum Newton iterations. Default 100.
    pub max_iterations: usize,
    /// Stop when the free part of the gradient has a smaller norm. Default 1e-8.
    pub min_gradient: f64,
    /// Stop when a step improves the value by less than this, relative to |value|. Default 1e-8.
    pub min_relative_improvement: f64,
    /// Armijo constant of the projected line search. Default 0.1.
    pub armijo: f64,
    /// Step shrink factor of the projected line search. Default 0.6.
    pub step_factor: f64,
    /// Smallest step before the line search gives up. Default 1e-22.
    pub min_step: f64,
}

impl Default for BoxQpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            min_gradient: 1e-8,
            min_relative_improvement: 1e-8,
            armijo: 0.1,
            step_factor: 0.6,
            min_step: 1e-22,
        }
    }
}

/// Why the projected Newton iteration stopped (all of these return a usable, feasible `x`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxQpStatus {
    /// Free gradient below `min_gradient`.
    SmallGradient,
    /// Relative improvement below `min_relative_improvement`.
    SmallImprovement,
    /// Every variable is clamped.
    AllClamped,
    /// The Newton direction was not a descent direction (round-off at the optimum).
    NoDescent,
    /// The projected line search found no step.
    LineSearchFailed,
    /// `max_iterations` reached.
    MaxIterations,
}

/// The box QP cannot be solved as posed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxQpError {
    /// `h_ff` is not positive definite (the caller should regularise).
    NotPositiveDefinite,
    /// A non-finite entry in `h` or `g`, a NaN bound, or `lower > upper`.
    InvalidInput,
}

/// Result of [`solve_box_qp`].
#[derive(Clone, Copy, Debug)]
pub struct BoxQp<const N: usize> {
    /// The minimiser, inside the box (bounds hold exactly).
    pub x: SVector<f64, N>,
    /// Free set at `x` (`false` = clamped).
    pub free: [bool; N],
    /// Newton iterations taken.
    pub iterations: usize,
    pub status: BoxQpStatus,
    factor: Cholesky<f64, Const<N>>,
}

impl<const N: usize> BoxQp<N> {
    /// `h_ff⁻¹ rhs` on the free rows, zero on the clamped rows (used for the feedback gains).
    pub fn solve_free<const C: usize>(&self, rhs: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        let mut r = *rhs;
        for (i, &f) in self.free.iter().enumerate() {
            if !f {
                r.row_mut(i).fill(0.0);
            }
        }
        self.factor.solve(&r)
    }
}

fn value<const N: usize>(h: &SMatrix<f64, N, N>, g: &SVector<f64, N>, x: &SVector<f64, N>) -> f64 {
    0.5 * x.dot(&(h * x)) + g.dot(x)
}

/// `x` clamped to the box `[lower, upper]`, component by component.
pub fn clamp<const N: usize>(
    x: &SVector<f64, N>,
    lower: &SVector<f64, N>,
    upper: &SVector<f64, N>,
) -> SVector<f64, N> {
    x.zip_zip_map(lower, upper, |x, l, u| x.max(l).min(u))
}

/// Free set at `x`: clamped when on a bound with the gradient pointing out of the box.
fn free_set<const N: usize>(
    x: &SVector<f64, N>,
    grad: &SVector<f64, N>,
    lower: &SVector<f64, N>,
    upper: &SVector<f64, N>,
) -> [bool; N] {
    let mut free = [true; N];
    for (i, f) in free.iter_mut().enumerate() {
        *f = !((x[i] == lower[i] && grad[i] > 0.0) || (x[i] == upper[i] && grad[i] < 0.0));
    }
    free
}

fn factor_free<const N: usize>(
    h: &SMatrix<f64, N, N>,
    free: &[bool; N],
) -> Result<Cholesky<f64, Const<N>>, BoxQpError> {
    let mut m = SMatrix::<f64, N, N>::identity();
    for i in 0..N {
        for j in 0..N {
            if free[i] && free[j] {
                m[(i, j)] = h[(i, j)];
            }
        }
    }
    Cholesky::new(m).ok_or(BoxQpError::NotPositiveDefinite)
}

fn masked<const N: usize>(v: &SVector<f64, N>, keep: &[bool; N], want: bool) -> SVector<f64, N> {
    SVector::from_fn(|i, _| if keep[i] == want { v[i] } else { 0.0 })
}

/// Solves the box QP from the starting point `x0` (clamped into the box first; a non-finite
/// `x0` starts from the projection of zero). `h` is used as given (symmetrise it beforehand).
/// Infinite bounds are allowed. Allocation-free.
pub fn solve_box_qp<const N: usize>(
    h: &SMatrix<f64, N, N>,
    g: &SVector<f64, N>,
    lower: &SVector<f64, N>,
    upper: &SVector<f64, N>,
    x0: &SVector<f64, N>,
    settings: &BoxQpSettings,
) -> Result<BoxQp<N>, BoxQpError> {
    let bad_bounds = (0..N).any(|i| lower[i].is_nan() || upper[i].is_nan() || lower[i] > upper[i]);
    if bad_bounds || h.iter().any(|v| !v.is_finite()) || g.iter().any(|v| !v.is_finite()) {
        return Err(BoxQpError::InvalidInput);
    }
    let start = if x0.iter().all(|v| v.is_finite()) {
        *x0
    } else {
        SVector::zeros()
    };
    let mut x = clamp(&start, lower, upper);
    let mut val = value(h, g, &x);
    let mut free = [true; N];
    let mut factor: Option<Cholesky<f64, Const<N>>> = None;
    let mut status = BoxQpStatus::MaxIterations;
    let mut iterations = 0;

    for iter in 0..settings.max_iterations {
        iterations = iter + 1;
        let grad = g + h * x;
        let new_free = free_set(&x, &grad, lower, upper);
        if new_free.iter().all(|f| !f) {
            status = BoxQpStatus::AllClamped;
            break;
        }
        if factor.is_none() || new_free != free {
            free = new_free;
            factor = Some(factor_free(h, &free)?);
        }
        let Some(chol) = factor.as_ref() else {
            return Err(BoxQpError::NotPositiveDefinite);
        };
        if masked(&grad, &free, true).norm() < settings.min_gradient {
            status = BoxQpStatus::SmallGradient;
            break;
        }
        // Newton step on the free set with the clamped variables held where they are.
        let grad_clamped = g + h * masked(&x, &free, false);
        let search = -chol.solve(&masked(&grad_clamped, &free, true)) - masked(&x, &free, true);
        let sdotg = search.dot(&grad);
        if sdotg >= 0.0 {
            status = BoxQpStatus::NoDescent;
            break;
        }
        // Projected Armijo line search.
        let mut step = 1.0;
        let (x_c, val_c) = loop {
            let x_c = clamp(&(x + search * step), lower, upper);
            let val_c = value(h, g, &x_c);
            if (val_c - val) / (step * sdotg) >= settings.armijo {
                break (x_c, val_c);
            }
            step *= settings.step_factor;
            if step < settings.min_step {
                status = BoxQpStatus::LineSearchFailed;
                break (x, val);
            }
        };
        if status == BoxQpStatus::LineSearchFailed {
            break;
        }
        let improvement = val - val_c;
        x = x_c;
        val = val_c;
        if improvement < settings.min_relative_improvement * val.abs() {
            status = BoxQpStatus::SmallImprovement;
            break;
        }
    }

    // Factor at the final point so the feedback gains use the final active set.
    let grad = g + h * x;
    let final_free = free_set(&x, &grad, lower, upper);
    let factor = match factor {
        Some(f) if final_free == free => f,
        _ => factor_free(h, &final_free)?,
    };
    Ok(BoxQp {
        x,
        free: final_free,
        iterations,
        status,
        factor,
    })
}
