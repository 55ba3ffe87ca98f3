//! The cost a foothold expects when it lands with a spread: the map smoothed
//! by a Gaussian of standard deviation `sigma`.
//!
//! Symbols: knots `s_i` [m], values `c_i` [–]; `L` the piecewise-linear
//! interpolant of the knots, constant beyond them (the map's end values);
//! `d_i` the slope of `L` right of knot `i` [1/m] (`d_{−1} = d_{n−1} = 0`),
//! `Δd_i = d_i − d_{i−1}` its kink at knot `i`; `sigma` [m];
//! `z_i = (p − s_i)/sigma` [–]; `φ`, `Φ` the standard normal density and
//! distribution.
//!
//! `L = c_0 + Σ Δd_i (s − s_i)₊`, and a ramp smoothed by a Gaussian is
//! `E[(y + σZ)₊] = σ (zΦ(z) + φ(z))`, so
//!
//! ```text
//! c_σ(p)   = L(p)  + σ Σ Δd_i g(z_i),         g(z)  = φ(z) − |z| Φ(−|z|)
//! c_σ'(p)  = L'(p) + Σ Δd_i g'(z_i),          g'(z) = −sign(z) Φ(−|z|)
//! c_σ''(p) =         Σ Δd_i φ(z_i) / σ
//! ```
//!
//! exactly (no quadrature: a sum of shifted copies of a map with sharp edges
//! would be a staircase whose treads are as blind as the map), and `g`, `g'`
//! and `φ` decay like a Gaussian, so only the knots with `|z_i| ≤ 8` are
//! summed (the rest add below 1e-15 of a kink). The three values are exact
//! derivatives of one function, so a planner that accepts steps on `c_σ`
//! descends with `c_σ'`. The linear interpolant, not the PCHIP, is smoothed:
//! the two differ by at most the PCHIP's bulge within one knot interval,
//! which a spread of a knot spacing or more averages out.

use super::map::TerrainMap;

/// Knots farther than this many `sigma` from `p` are not summed.
const REACH: f64 = 8.0;

/// `1/√(2π)`.
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// `Φ(−|z|)`, accurate in the tail.
fn upper_tail(z: f64) -> f64 {
    0.5 * libm::erfc(z.abs() * std::f64::consts::FRAC_1_SQRT_2)
}

impl TerrainMap {
    /// `(c_σ, c_σ', c_σ'')` at `p` [–, 1/m, 1/m²]: the expected cost of a
    /// foothold at `p + sigma·Z`, `Z` standard normal, over the map's linear
    /// interpolant (module doc), and its two derivatives in `p`. `sigma = 0`
    /// gives the true cost's [`TerrainMap::derivatives`]. `O(log n + k)` for
    /// the `k` knots within `8 sigma`; allocation-free. A NaN or negative
    /// `sigma` gives NaN.
    pub fn smoothed(&self, p: f64, sigma: f64) -> (f64, f64, f64) {
        if sigma == 0.0 {
            return self.derivatives(p);
        }
        if !(sigma > 0.0 && sigma.is_finite() && p.is_finite()) {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        let (s, c) = (self.s(), self.costs());
        let n = s.len();
        // Slope of L right of knot i (0 past the ends).
        let slope = |i: usize| {
            if i + 1 < n {
                (c[i + 1] - c[i]) / (s[i + 1] - s[i])
            } else {
                0.0
            }
        };
        let kink = |i: usize| slope(i) - if i > 0 { slope(i - 1) } else { 0.0 };
        // L and L' at p: k is the number of knots at or left of p.
        let k = s.partition_point(|&v| v <= p);
        let (l, l1) = match k {
            0 => (c[0], 0.0),
            _ => {
                let d = slope(k - 1);
                (c[k - 1] + d * (p - s[k - 1]), d)
            }
        };
        let (i, j) = self.index_range(p - REACH * sigma, p + REACH * sigma);
        let (mut v, mut v1, mut v2) = (0.0, 0.0, 0.0);
        for (m, &s_m) in s.iter().enumerate().take(j).skip(i) {
            let dd = kink(m);
            if dd == 0.0 {
                continue;
            }
            let z = (p - s_m) / sigma;
            let density = INV_SQRT_2PI * (-0.5 * z * z).exp();
            let tail = upper_tail(z);
            v += dd * (density - z.abs() * tail);
            // Knots at or left of p (m < k) have z ≥ 0.
            v1 += if m < k { -dd * tail } else { dd * tail };
            v2 += dd * density;
        }
        (l + sigma * v, l1 + v1, v2 / sigma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn band() -> TerrainMap {
        // A 0.3 m band of height 10 with 1 cm edges, on a 1 cm grid.
        let s: Vec<f64> = (0..=200).map(|i| i as f64 * 0.01).collect();
        let c: Vec<f64> = (0..=200)
            .map(|i| if (85..=115).contains(&i) { 10.0 } else { 0.0 })
            .collect();
        TerrainMap::from_columns(&s, &c).unwrap()
    }

    /// Trapezoidal convolution of the linear interpolant on a fine grid: an
    /// independent integration of the same expectation.
    fn brute_force(map: &TerrainMap, p: f64, sigma: f64) -> f64 {
        let (s, c) = (map.s(), map.costs());
        let linear = |x: f64| {
            let k = s.partition_point(|&v| v <= x);
            if k == 0 {
                c[0]
            } else if k == s.len() {
                c[k - 1]
            } else {
                let t = (x - s[k - 1]) / (s[k] - s[k - 1]);
                c[k - 1] + t * (c[k] - c[k - 1])
            }
        };
        let h = sigma / 2000.0;
        let m = (10.0 * sigma / h) as i64;
        let mut sum = 0.0;
        for q in -m..=m {
            let y = q as f64 * h;
            let w = if q.abs() == m { 0.5 } else { 1.0 };
            let density = INV_SQRT_2PI / sigma * (-0.5 * (y / sigma).powi(2)).exp();
            sum += w * linear(p - y) * density * h;
        }
        sum
    }

    #[test]
    fn smoothed_cost_is_the_expectation_under_the_spread() {
        let map = band();
        for &sigma in &[0.005, 0.02, 0.08] {
            for &p in &[0.5, 0.8, 0.849, 0.86, 1.0, 1.2, -0.3, 2.4] {
                let (v, _, _) = map.smoothed(p, sigma);
                let r = brute_force(&map, p, sigma);
                assert!((v - r).abs() < 1e-6, "p {p} sigma {sigma}: {v} vs {r}");
            }
        }
    }

    #[test]
    fn smoothed_slope_and_curvature_are_the_derivatives_of_the_smoothed_cost() {
        let map = band();
        let h = 1e-6;
        for &sigma in &[0.01, 0.05] {
            for &p in &[0.7, 0.84, 0.85, 0.9, 1.0, 1.16, 1.3] {
                let (_, d1, d2) = map.smoothed(p, sigma);
                let fd1 = (map.smoothed(p + h, sigma).0 - map.smoothed(p - h, sigma).0) / (2.0 * h);
                let fd2 = (map.smoothed(p + h, sigma).1 - map.smoothed(p - h, sigma).1) / (2.0 * h);
                assert!(
                    (d1 - fd1).abs() < 1e-5 * (1.0 + d1.abs()),
                    "{p} {sigma}: {d1} {fd1}"
                );
                assert!(
                    (d2 - fd2).abs() < 1e-4 * (1.0 + d2.abs()),
                    "{p} {sigma}: {d2} {fd2}"
                );
            }
        }
    }

    #[test]
    fn a_gaussian_patch_smoothed_is_the_wider_gaussian_of_the_same_mass() {
        // N(0, w²) * N(0, σ²) = N(0, w² + σ²): height · w / √(w² + σ²).
        let (w, height, sigma) = (0.08, 3.0, 0.05);
        let s: Vec<f64> = (0..=4000).map(|i| -1.0 + i as f64 * 0.0005).collect();
        let c: Vec<f64> = s
            .iter()
            .map(|&x| height * (-0.5 * (x / w).powi(2)).exp())
            .collect();
        let map = TerrainMap::from_columns(&s, &c).unwrap();
        let v2 = w * w + sigma * sigma;
        for &p in &[0.0, 0.03, 0.1, 0.25] {
            let exact = height * w / v2.sqrt() * (-0.5 * p * p / v2).exp();
            let slope = -exact * p / v2;
            let (v, d1, _) = map.smoothed(p, sigma);
            // The linear interpolant's own error on the 0.5 mm grid: h² c''/8 ≈ 1.5e-5.
            assert!((v - exact).abs() < 2e-5, "{p}: {v} vs {exact}");
            assert!((d1 - slope).abs() < 2e-4, "{p}: {d1} vs {slope}");
        }
    }

    #[test]
    fn a_spread_sees_a_slope_inside_a_flat_band_and_none_at_its_centre() {
        let map = band();
        // Inside the band the true cost is flat; the expectation falls toward
        // the nearer edge.
        assert_eq!(map.derivatives(0.95).1, 0.0);
        let (_, left, _) = map.smoothed(0.95, 0.08);
        let (_, right, _) = map.smoothed(1.05, 0.08);
        assert!(left > 0.5 && right < -0.5, "{left} {right}");
        let centre = map.smoothed(1.0, 0.08).1;
        assert!(centre.abs() < 1e-9 * left, "{centre} {left}");
    }
}
