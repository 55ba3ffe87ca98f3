//! Numbers as a person reads them in messages: exponent notation for the
//! very large and very small (`1e308`, not 309 digits), and limits rounded
//! to quote; zero always without a sign (`0`, never `-0`), in messages and,
//! through [`unsigned_zero`], in the CSV and JSON files (`crate::output`).
//! Below every module that prints a number into an error.

use std::fmt;

/// `v` with a negative zero made positive (every other value, NaN
/// included, unchanged): `-0.0` is what `−x` or a product with a negative
/// factor gives for an exact zero, and it would print as `-0`.
pub fn unsigned_zero(v: f64) -> f64 {
    if v == 0.0 { 0.0 } else { v }
}

/// `v` for a message: as Rust prints it when `1e-5 ≤ |v| < 1e9` (or 0,
/// NaN, ±inf), in exponent notation otherwise (`1e308`, not 309 digits);
/// zero as `0`, never `-0`.
pub fn fmt_value(v: f64) -> String {
    let v = unsigned_zero(v);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_is_written_without_a_sign() {
        assert_eq!(fmt_value(-0.0), "0");
        assert_eq!(fmt_value(0.0), "0");
        assert_eq!(unsigned_zero(-0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(fmt_value(-2.5), "-2.5");
        assert_eq!(fmt_value(-1e-300), "-1e-300");
        assert!(unsigned_zero(f64::NAN).is_nan());
    }
}
