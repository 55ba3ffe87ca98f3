//! Numbers as a person reads them in messages: exponent notation for the
//! very large and very small (`1e308`, not 309 digits), and limits rounded
//! to quote. Below every module that prints a number into an error.

use std::fmt;

/// `v` for a message: as Rust prints it when `1e-5 ≤ |v| < 1e9` (or 0,
/// NaN, ±inf), in exponent notation otherwise (`1e308`, not 309 digits).
pub fn fmt_value(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-5..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `v > 0` rounded up to three significant digits (a limit to quote).
pub fn ceil_3_digits(v: f64) -> f64 {
    let unit = 10f64.powf(v.log10().floor() - 2.0);
    (v / unit).ceil() * unit
}

/// A number shown with [`fmt_value`] (for `{}` in messages).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Value(pub f64);

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&fmt_value(self.0))
    }
}
