//! The smooth interpolant of the cost cloud: a natural cubic spline.
//!
//! Symbols: knots `s_i` [m] (strictly increasing), values `c_i` [–], knot
//! second derivatives `m_i = c''(s_i)` [1/m²], interval width
//! `h_i = s_{i+1} − s_i` [m].
//!
//! On `[s_i, s_{i+1}]`, with `A = (s_{i+1} − s)/h_i`, `B = 1 − A`:
//!
//! ```text
//! c(s)   = A c_i + B c_{i+1} + ((A³ − A) m_i + (B³ − B) m_{i+1}) h_i² / 6
//! c'(s)  = (c_{i+1} − c_i)/h_i − (3A² − 1) h_i m_i / 6 + (3B² − 1) h_i m_{i+1} / 6
//! c''(s) = A m_i + B m_{i+1}
//! ```
//!
//! The `m_i` solve the tridiagonal system of C² continuity with the natural
//! end conditions `m_0 = m_{n−1} = 0` (Thomas algorithm, `O(n)`; the matrix
//! is strictly diagonally dominant so no pivoting is needed).
//!
//! Outside `[s_0, s_{n−1}]` the cost is the end value, `c' = c'' = 0`.
//! Evaluation is a binary search (`O(log n)`) plus a few flops; it never
//! allocates.

/// Natural cubic spline through strictly increasing knots.
#[derive(Debug, Clone)]
pub(crate) struct NaturalCubic {
    s: Box<[f64]>,
    c: Box<[f64]>,
    m: Box<[f64]>,
}

impl NaturalCubic {
    /// Build from strictly increasing `s` and matching `c` (both non-empty,
    /// checked by the caller).
    pub(crate) fn new(s: Vec<f64>, c: Vec<f64>) -> Self {
        debug_assert_eq!(s.len(), c.len());
        let n = s.len();
        let mut m = vec![0.0; n];
        if n >= 3 {
            // Forward sweep of the Thomas algorithm. `m` holds the modified
            // right-hand side, `diag` the modified diagonal.
            let mut diag = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = s[i] - s[i - 1];
                let h1 = s[i + 1] - s[i];
                let rhs = 6.0 * ((c[i + 1] - c[i]) / h1 - (c[i] - c[i - 1]) / h0);
                let mut d = 2.0 * (h0 + h1);
                let mut r = rhs;
                if i > 1 {
                    let w = h0 / diag[i - 1];
                    d -= w * h0;
                    r -= w * m[i - 1];
                }
                diag[i] = d;
                m[i] = r;
            }
            // Back substitution (m[n-1] = 0 stays).
            for i in (1..n - 1).rev() {
                let h1 = s[i + 1] - s[i];
                let upper = if i + 1 < n - 1 { h1 * m[i + 1] } else { 0.0 };
                m[i] = (m[i] - upper) / diag[i];
            }
        }
        NaturalCubic {
            s: s.into_boxed_slice(),
            c: c.into_boxed_slice(),
            m: m.into_boxed_slice(),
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

    /// `(c, c', c'')` at `x`.
    #[inline]
    pub(crate) fn eval(&self, x: f64) -> (f64, f64, f64) {
        let n = self.s.len();
        if x.is_nan() {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        if x <= self.s[0] {
            return (self.c[0], 0.0, 0.0);
        }
        if x >= self.s[n - 1] {
            return (self.c[n - 1], 0.0, 0.0);
        }
        // n >= 2 here and s[0] < x < s[n-1]: 1 <= j <= n-1.
        let j = self.s.partition_point(|&v| v <= x);
        let i = j - 1;
        let (s0, s1) = (self.s[i], self.s[i + 1]);
        let (c0, c1) = (self.c[i], self.c[i + 1]);
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let h = s1 - s0;
        let a = (s1 - x) / h;
        let b = 1.0 - a;
        let value = a * c0 + b * c1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let slope =
            (c1 - c0) / h - (3.0 * a * a - 1.0) * h * m0 / 6.0 + (3.0 * b * b - 1.0) * h * m1 / 6.0;
        let curvature = a * m0 + b * m1;
        (value, slope, curvature)
    }
}
