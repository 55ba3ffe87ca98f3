//! The compass gait's physical parameters `θ = [γ, l, b, mh, m]` [rad, m,
//! m, kg, kg] as a vector, and the partial derivatives of its flow, impact,
//! lift, guard and projection with respect to them
//! ([`crate::sensitivity::ParametricModel`]; `docs/model.md` §6.7).

use super::*;

/// Names of the estimable parameters `θ`, in order (see [`Params::theta`]).
pub const PARAM_NAMES: [&str; 5] = ["slope", "l", "b", "mh", "m"];

impl Params {
    /// `θ = [γ, l, b, mh, m]` [rad, m, m, kg, kg].
    pub fn theta(&self) -> SVector<f64, 5> {
        SVector::from([self.slope, self.l, self.b, self.mh, self.m])
    }

    /// These parameters with `θ` replaced (gravity kept).
    pub fn with_theta(&self, theta: &SVector<f64, 5>) -> Params {
        Params {
            slope: theta[0],
            l: theta[1],
            b: theta[2],
            mh: theta[3],
            m: theta[4],
            g: self.g,
        }
    }
}

impl CompassGait {
    /// `∂q̈/∂θ` at fixed `(t, q, u)` and fixed PD reference, rows `θ̈st`,
    /// `θ̈sw`: `M⁻¹ (∂r/∂k − (∂M/∂k) q̈)` for the five coefficients
    /// `k = (m11, m22, mlb, g1, g2)` of [`Coefficients`], chained with
    /// `∂k/∂θ`. The slope does not enter the flow (angles are from the true
    /// vertical).
    /// From the flow's partials at the same `(t, q, u)`, whose torque and
    /// leg sines it shares (the same values: `τ` is
    /// [`CompassGait::hip_torque`]'s sum, the sines `sin_cos_f64`'s).
    #[inline(always)]
    fn accel_param_partials(&self, p: &AccelPartials, q: &State) -> [[f64; 5]; 2] {
        let Coefficients {
            m11,
            m22,
            mlb,
            g1,
            g2,
        } = self.coefficients;
        let Params { m, mh, l, b, g, .. } = self.params;
        let a = l - b;
        let (tau, s_st, s_sw) = (p.tau, p.s_st, p.s_sw);
        let (s, c) = (q[0] - q[1]).sin_cos();
        let m12 = -mlb * c;
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        let (i11, i12, i22) = (m22 * inv_det, -m12 * inv_det, m11 * inv_det);
        let (v_st2, v_sw2) = (q[2] * q[2], q[3] * q[3]);
        let r0 = -tau + mlb * s * v_sw2 + g1 * s_st;
        let r1 = tau - mlb * s * v_st2 - g2 * s_sw;
        let acc = [i11 * r0 + i12 * r1, i12 * r0 + i22 * r1];
        // ∂r/∂k − (∂M/∂k) q̈ for k = m11, m22, mlb, g1, g2.
        let rhs = [
            [-acc[0], 0.0],
            [0.0, -acc[1]],
            [s * v_sw2 + c * acc[1], -s * v_st2 + c * acc[0]],
            [s_st, 0.0],
            [0.0, -s_sw],
        ];
        let d_k: [[f64; 2]; 5] = rhs.map(|r| [i11 * r[0] + i12 * r[1], i12 * r[0] + i22 * r[1]]);
        // ∂k/∂θ, θ = (γ, l, b, mh, m); rows k.
        let k_theta = [
            [
                0.0,
                2.0 * mh * l + 2.0 * m * (l + a),
                -2.0 * m * a,
                l * l,
                l * l + a * a,
            ],
            [0.0, 0.0, 2.0 * m * b, 0.0, b * b],
            [0.0, m * b, m * l, 0.0, l * b],
            [0.0, (mh + 2.0 * m) * g, -m * g, l * g, (a + l) * g],
            [0.0, 0.0, m * g, 0.0, b * g],
        ];
        let mut out = [[0.0; 5]; 2];
        for (row, o) in out.iter_mut().enumerate() {
            for (j, oj) in o.iter_mut().enumerate() {
                *oj = (0..5).map(|k| d_k[k][row] * k_theta[k][j]).sum();
            }
        }
        out
    }

    /// `ds += F_θ`, the rows of `q̈`.
    #[inline(always)]
    fn add_param_partials(&self, p: &AccelPartials, q: &State, ds: &mut SMatrix<f64, 4, 5>) {
        let f_p = self.accel_param_partials(p, q);
        for j in 0..5 {
            ds[(2, j)] += f_p[0][j];
            ds[(3, j)] += f_p[1][j];
        }
    }
}

impl crate::sensitivity::ParametricModel<4, 4, 6, 5> for CompassGait {
    fn param_names(&self) -> [&'static str; 5] {
        PARAM_NAMES
    }

    fn param_vector(&self) -> SVector<f64, 5> {
        self.params.theta()
    }

    fn flow_param_sensitivity(
        &self,
        t: f64,
        q: &State,
        u: &Controls,
        s_p: &SMatrix<f64, 4, 5>,
    ) -> SMatrix<f64, 4, 5> {
        let p = self.accel_partials(t, q, u);
        let mut ds = propagate_sensitivity(&p, s_p, false);
        self.add_param_partials(&p, q, &mut ds);
        ds
    }

    /// One evaluation of the flow's partials for `Φ`, `W` and `W_θ` (they
    /// were evaluated twice, once for each part, and the parameter partials
    /// computed the torque and the sines once more).
    #[inline(always)]
    fn flow_param_sensitivity_skipping_into<const NV: usize>(
        &self,
        t: f64,
        u: &Controls,
        (q, phi, w, w_p): (
            &State,
            &SMatrix<f64, 4, 4>,
            &SMatrix<f64, 4, NV>,
            &SMatrix<f64, 4, 5>,
        ),
        zero: usize,
        (q_dot, d_phi, d_w, d_w_p): (
            &mut State,
            &mut SMatrix<f64, 4, 4>,
            &mut SMatrix<f64, 4, NV>,
            &mut SMatrix<f64, 4, 5>,
        ),
    ) {
        let p = self.accel_partials(t, q, u);
        *q_dot = Vector4::new(q[2], q[3], p.acc[0], p.acc[1]);
        propagate_sensitivity_into(&p, phi, false, 0, d_phi);
        propagate_sensitivity_into(&p, w, true, zero.min(2), d_w);
        propagate_sensitivity_into(&p, w_p, false, 0, d_w_p);
        self.add_param_partials(&p, q, d_w_p);
    }

    /// The lift `[x0, 2γ − x0, x1, x2]` and the impact map with `θ` as
    /// dual directions (the map is closed-form algebra).
    fn initial_param_sensitivity(&self, x: &Section, u: &Controls) -> SMatrix<f64, 4, 5> {
        type D5 = DualSVec64<5>;
        let theta = self.params.theta();
        let th: [D5; 5] = std::array::from_fn(|i| D5::from_re(theta[i]).derivative(i));
        let phys = Phys {
            l: th[1],
            b: th[2],
            mh: th[3],
            m: th[4],
        };
        let c = |v: f64| D5::from_re(v);
        let q_minus = Vector4::new(c(x[0]), th[0] * 2.0 - x[0], c(x[1]), c(x[2]));
        let q = toe_impulse(&phys, &q_minus, c(u[0]));
        let q = heel_strike(&phys, &q);
        let q_plus = toe_impulse(&phys, &q, c(u[1]));
        let mut s = SMatrix::<f64, 4, 5>::zeros();
        for i in 0..4 {
            let d = q_plus[i]
                .eps
                .unwrap_generic(nalgebra::Const::<5>, nalgebra::U1);
            for j in 0..5 {
                s[(i, j)] = d[j];
            }
        }
        s
    }

    /// The strike branch `2γ − θst − θsw` moves with the slope; the
    /// legs-passing branch does not depend on `θ`.
    fn guard_param_gradient(&self, q: &State) -> SVector<f64, 5> {
        let mut g = SVector::<f64, 5>::zeros();
        if self.strike_branch(q) {
            g[0] = 2.0;
        }
        g
    }

    /// `p' = p + 2 l sin(x0 − γ)`.
    fn project_param_jacobian(&self, _q_next: &State, x: &Section) -> SMatrix<f64, 4, 5> {
        let (s, c) = (x[0] - self.params.slope).sin_cos();
        let mut d = SMatrix::<f64, 4, 5>::zeros();
        d[(3, 0)] = -2.0 * self.params.l * c;
        d[(3, 1)] = 2.0 * s;
        d
    }
}
