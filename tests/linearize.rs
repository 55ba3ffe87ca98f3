//! The four linearisers agree with each other, and every analytic
//! derivative of the model has a numerical twin.

mod common;

use common::walker;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use stepwise::gait::Walker;
use stepwise::hybrid::HybridModel;
use stepwise::integrate::Settings;
use stepwise::linearize::{Linearizer, relative_disagreement};
use stepwise::models::compass_gait::{Controls, Params, Section, State};
use stepwise::return_map::Jacobians;

/// Central differences of `f` at `z`, step `h` per coordinate.
fn numerical_jacobian<const N: usize, const M: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, M>,
    z: &SVector<f64, N>,
    h: f64,
) -> SMatrix<f64, M, N> {
    let mut j = SMatrix::<f64, M, N>::zeros();
    for k in 0..N {
        let (mut zp, mut zm) = (*z, *z);
        zp[k] += h;
        zm[k] -= h;
        j.set_column(k, &((f(&zp) - f(&zm)) / (2.0 * h)));
    }
    j
}

fn default_walker() -> Walker {
    walker(Params::default().slope, Settings::accurate())
}

fn jacobians(w: &Walker, method: Linearizer, x: &Section, u: &Controls) -> Option<Jacobians<4, 6>> {
    w.linearize(method, x, u).unwrap().1
}

#[test]
fn flow_jacobians_match_central_differences_of_the_flow() {
    let w = default_walker();
    let model = w.model();
    let q = State::new(0.1, -0.05, 1.2, -0.8);
    let u = Controls::from([0.0, 0.0, 12.0, -7.0, 1.5, -0.7]);
    for t in [0.05, 0.4, 0.9] {
        let (f, f_q, f_u) = model.flow_jacobians(t, &q, &u);
        assert!((f - model.flow(t, &q, &u)).amax() < 1e-14);
        let num_q = numerical_jacobian(|q| model.flow(t, q, &u), &q, 1e-6);
        let num_u = numerical_jacobian(|u| model.flow(t, &q, u), &u, 1e-6);
        assert!(
            (f_q - num_q).amax() < 1e-7 * f_q.amax(),
            "F_q at t = {t}: {:e}",
            (f_q - num_q).amax()
        );
        assert!(
            (f_u - num_u).amax() < 1e-7 * f_u.amax().max(1e-3),
            "F_u at t = {t}"
        );
    }
}

#[test]
fn structured_variational_rhs_equals_the_generic_product() {
    let w = default_walker();
    let model = w.model();
    let q = State::new(0.1, -0.05, 1.2, -0.8);
    let u = Controls::from([0.3, 0.1, 12.0, -7.0, 1.5, -0.7]);
    let s_x = SMatrix::<f64, 4, 4>::from_fn(|i, j| (i as f64 + 1.0) * 0.3 - j as f64 * 0.7);
    let s_u = SMatrix::<f64, 4, 6>::from_fn(|i, j| (i * j) as f64 * 0.1 - 0.2);
    let (f, f_q, f_u) = model.flow_jacobians(0.3, &q, &u);
    let (g, ds_x, ds_u) = model.flow_sensitivity(0.3, &q, &u, &s_x, &s_u);
    assert_eq!(f, g);
    assert!((ds_x - f_q * s_x).amax() < 1e-12);
    assert!((ds_u - (f_q * s_u + f_u)).amax() < 1e-12);
}

#[test]
fn reset_jacobians_match_central_differences_of_the_impact_map() {
    let w = default_walker();
    let model = w.model();
    let q = model.lift(&(w.gait().section + Section::new(0.01, 0.1, -0.1, 0.0)));
    let u = Controls::from([0.4, 0.6, 3.0, 1.0, 0.5, 0.2]);
    let (m_q, m_u) = model.reset_jacobians(&q, &u);
    let num_q = numerical_jacobian(|q| model.reset(q, &u), &q, 1e-6);
    let num_u = numerical_jacobian(|u| model.reset(&q, u), &u, 1e-6);
    assert!(
        (m_q - num_q).amax() < 1e-8,
        "M_q {:e}",
        (m_q - num_q).amax()
    );
    assert!(
        (m_u - num_u).amax() < 1e-8,
        "M_u {:e}",
        (m_u - num_u).amax()
    );
    assert!(
        m_u.columns(2, 4).amax() == 0.0,
        "gains do not enter the impact"
    );
}

#[test]
fn lift_and_projection_jacobians_match_central_differences() {
    let w = default_walker();
    let model = w.model();
    let x = w.gait().section + Section::new(0.02, 0.1, -0.1, 1.3);
    let num = numerical_jacobian(|x| model.lift(x), &x, 1e-6);
    assert!((model.lift_jacobian(&x) - num).amax() < 1e-9);
    let q_next = State::new(0.3, -0.2, 1.4, 1.7);
    let (d_q, d_x) = model.project_jacobians(&q_next, &x);
    assert!((d_q - numerical_jacobian(|q| model.project(q, &x), &q_next, 1e-6)).amax() < 1e-9);
    assert!((d_x - numerical_jacobian(|x| model.project(&q_next, x), &x, 1e-6)).amax() < 1e-9);
}

#[test]
fn the_four_linearisers_agree_at_the_fixed_point() {
    let w = default_walker();
    let (x, u) = (w.gait().section, Controls::zeros());
    let analytic = jacobians(&w, Linearizer::Analytic, &x, &u).unwrap();
    let dual = jacobians(&w, Linearizer::Dual, &x, &u).unwrap();
    let central = jacobians(&w, Linearizer::CentralDifference, &x, &u).unwrap();
    let forward = jacobians(&w, Linearizer::ForwardDifference, &x, &u).unwrap();
    assert!(relative_disagreement(&analytic, &dual) <= 1e-9);
    assert!(relative_disagreement(&analytic, &central) <= 1e-6);
    assert!(relative_disagreement(&analytic, &forward) <= 1e-4);
    // Gains cannot act on the passive gait: it is its own reference.
    assert!(analytic.b.columns(2, 4).amax() < 1e-9);
    // The foothold row: p' = p + 2 l sin(θst − γ).
    assert_eq!(analytic.a[(3, 3)], 1.0);
}

#[test]
fn the_return_map_jacobian_is_not_the_monodromy_matrix() {
    // The monodromy matrix has an eigenvalue 1 along the flow; the 3-D
    // section map's Jacobian has none near 1 (all |λ| < 0.6 here).
    let w = default_walker();
    assert!(
        w.gait()
            .eigenvalues
            .iter()
            .all(|l| (l - nalgebra::Complex::new(1.0, 0.0)).norm() > 0.3)
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    #[test]
    fn linearisers_agree_at_random_states_and_controls_in_the_basin(
        d0 in -0.02..0.02f64, d1 in -0.1..0.1f64, d2 in -0.2..0.2f64, p in -1.0..1.0f64,
        i1 in 0.0..0.5f64, i2 in 0.0..0.5f64,
        kp1 in -10.0..10.0f64, kp2 in -10.0..10.0f64, kd1 in -2.0..2.0f64, kd2 in -2.0..2.0f64,
    ) {
        let w = default_walker();
        let x = w.gait().section + Section::new(d0, d1, d2, p);
        let u = Controls::from([i1, i2, kp1, kp2, kd1, kd2]);
        let (outcome, analytic) = w.linearize(Linearizer::Analytic, &x, &u).unwrap();
        prop_assume!(analytic.is_some()); // a fall has no Jacobian
        let analytic = analytic.unwrap();
        // A touchdown with the legs nearly together is where Drake's witness
        // switches branch (legs crossing ↔ toe on the ramp): the map is not
        // differentiable there, and the linearisers differentiate different
        // branches (found: legs 3 mm apart after 0.30 s, gains near ±6; that
        // one is now a fall, below `CompassGait::MIN_STRIKE_HIP_ANGLE`). The
        // margin kept here (0.05 rad) is wider than that floor; whether the
        // linearisers agree on strikes between the two was not measured.
        let q_minus = outcome.impact().unwrap().q_minus;
        prop_assume!((q_minus[0] - q_minus[1]).abs() > 0.05);
        let dual = jacobians(&w, Linearizer::Dual, &x, &u).unwrap();
        let central = jacobians(&w, Linearizer::CentralDifference, &x, &u).unwrap();
        prop_assert!(relative_disagreement(&analytic, &dual) <= 1e-9, "dual {:e}", relative_disagreement(&analytic, &dual));
        prop_assert!(relative_disagreement(&analytic, &central) <= 1e-6, "central {:e}", relative_disagreement(&analytic, &central));
    }
}

#[test]
fn the_analytic_jacobian_predicts_a_nearby_step() {
    // A linearisation is only useful if P(x + δx, u + δu) ≈ P(x, u) + A δx + B δu.
    let w = default_walker();
    let (x, u) = (
        w.gait().section,
        Controls::from([0.2, 0.2, 5.0, 0.0, 0.5, 0.0]),
    );
    let (outcome, jac) = w.linearize(Linearizer::Analytic, &x, &u).unwrap();
    let jac = jac.unwrap();
    let dx = Section::new(1e-4, -2e-4, 3e-4, 0.0);
    let du = Controls::from([1e-3, 0.0, 0.05, -0.05, 0.0, 0.01]);
    let predicted = outcome.impact().unwrap().x_next + jac.a * dx + jac.b * du;
    let actual = w
        .step(&(x + dx), &(u + du))
        .unwrap()
        .impact()
        .unwrap()
        .x_next;
    assert!(
        (predicted - actual).amax() < 1e-5,
        "{:e}",
        (predicted - actual).amax()
    );
}

/// The case the property test found (a touchdown 3 mm from legs-together)
/// is where the map stops being differentiable. It is the mid-stance scuff,
/// a fall (`tests/physics.rs`), so no lineariser offers a Jacobian there.
#[test]
fn a_touchdown_with_the_legs_together_is_a_fall_without_a_jacobian() {
    let w = default_walker();
    let x = w.gait().section
        + Section::new(
            -0.015680686550190878,
            0.09087739178235285,
            -0.155568007465778,
            0.0,
        );
    let u = Controls::from([
        0.21955360047977604,
        0.05770263946007441,
        6.545700631457062,
        -5.783923109938279,
        -1.6674424300795903,
        1.7922071550009588,
    ]);
    for method in [Linearizer::Analytic, Linearizer::Dual] {
        let (outcome, jac) = w.linearize(method, &x, &u).unwrap();
        assert!(outcome.impact().is_none() && jac.is_none(), "{method:?}");
    }
}
