//! The guide cost: the walking cost's quadratic part plus
//! `½ w (x_n[3] − f_n)²` on the stages with a target, which pulls the
//! planned footholds `x_n[3]` [m] onto searched (or measured-reach) targets
//! `f_n` [m] whatever the terrain's slope. `w` [1/m²].

use crate::cost::{Cost, FinalExpansion, QuadraticCost, StageExpansion};
use crate::models::compass_gait::Section;
use nalgebra::SVector;

/// The walking cost's quadratic part plus `½ w (x_n[3] − f_n)²` on the
/// stages with a target (`targets[n]` finite).
pub(super) struct Guided<'a> {
    pub(super) quadratic: &'a QuadraticCost<4, 6>,
    pub(super) targets: &'a [f64],
    pub(super) weight: f64,
}

impl Guided<'_> {
    fn term(&self, n: usize, x: &Section) -> (f64, f64) {
        match self.targets.get(n) {
            Some(&f) if f.is_finite() => {
                let d = x[3] - f;
                (0.5 * self.weight * d * d, self.weight * d)
            }
            _ => (0.0, 0.0),
        }
    }
}

impl Cost<4, 6> for Guided<'_> {
    fn stage_cost(&self, n: usize, x: &Section, u: &SVector<f64, 6>) -> f64 {
        self.quadratic.stage_cost(n, x, u) + self.term(n, x).0
    }
    fn stage_expansion(&self, n: usize, x: &Section, u: &SVector<f64, 6>) -> StageExpansion<4, 6> {
        let mut e = self.quadratic.stage_expansion(n, x, u);
        if self.targets.get(n).is_some_and(|f| f.is_finite()) {
            let (v, g) = self.term(n, x);
            e.l += v;
            e.l_x[3] += g;
            e.l_xx[(3, 3)] += self.weight;
        }
        e
    }
    fn final_cost(&self, x: &Section) -> f64 {
        self.quadratic.final_cost(x) + self.term(self.targets.len() - 1, x).0
    }
    fn final_expansion(&self, x: &Section) -> FinalExpansion<4> {
        let mut e = self.quadratic.final_expansion(x);
        let n = self.targets.len() - 1;
        if self.targets[n].is_finite() {
            let (v, g) = self.term(n, x);
            e.phi += v;
            e.phi_x[3] += g;
            e.phi_xx[(3, 3)] += self.weight;
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::compass_gait::Controls;

    /// The guide term's analytic expansion against central differences of its value.
    #[test]
    fn guide_expansion_matches_finite_differences() {
        let quadratic = QuadraticCost {
            x_ref: Section::new(0.3, 1.5, 1.8, 0.0),
            q: nalgebra::SMatrix::from_diagonal(&SVector::from([10.0, 1.0, 1.0, 0.0])),
            r: nalgebra::SMatrix::identity(),
            q_final: nalgebra::SMatrix::identity() * 100.0,
        };
        let targets = [f64::NAN, f64::NAN, 1.1, 1.6];
        let g = Guided {
            quadratic: &quadratic,
            targets: &targets,
            weight: 1e4,
        };
        let x = Section::new(0.31, 1.4, 1.9, 1.05);
        let u = Controls::from([0.1, 0.2, 1.0, -1.0, 0.5, 0.1]);
        let h = 1e-5;
        let dx = |f: &dyn Fn(&Section) -> f64, x: &Section| {
            let (mut a, mut b) = (*x, *x);
            a[3] += h;
            b[3] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        };
        for n in [1, 2] {
            let e = g.stage_expansion(n, &x, &u);
            let value = |x: &Section| g.stage_cost(n, x, &u);
            let slope = |x: &Section| g.stage_expansion(n, x, &u).l_x[3];
            assert!((e.l - value(&x)).abs() < 1e-12);
            assert!((e.l_x[3] - dx(&value, &x)).abs() < 1e-4 * (1.0 + e.l_x[3].abs()));
            assert!((e.l_xx[(3, 3)] - dx(&slope, &x)).abs() < 1e-4 * (1.0 + e.l_xx[(3, 3)]));
        }
        let e = g.final_expansion(&x);
        let value = |x: &Section| g.final_cost(x);
        let slope = |x: &Section| g.final_expansion(x).phi_x[3];
        assert!((e.phi - value(&x)).abs() < 1e-12);
        assert!((e.phi_x[3] - dx(&value, &x)).abs() < 1e-4 * (1.0 + e.phi_x[3].abs()));
        assert!((e.phi_xx[(3, 3)] - dx(&slope, &x)).abs() < 1e-4 * (1.0 + e.phi_xx[(3, 3)]));
    }
}
