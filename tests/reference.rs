//! The walker against references we did not write: Goswami, Espiau &
//! Keramane's published 3° gait, and an independent scipy integration
//! (`data/compass_gait_reference.json`, made by
//! `tools/reference/compass_gait_reference.py`).

mod common;

use common::{matrix, reference, vector, walker};
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::{Controls, Section, State};

#[test]
fn passive_gait_at_three_degrees_matches_goswami_published_values() {
    let w = walker(std::f64::consts::PI / 60.0, Settings::accurate());
    let g = w.gait();
    let published = [-0.2187, 0.3234, 1.0924, 0.3774];
    for (ours, theirs) in g.x_plus.iter().zip(published) {
        assert!((ours - theirs).abs() < 1e-4, "{ours} vs {theirs}");
    }
    assert!((g.period - 0.734).abs() < 1e-3, "period {}", g.period);
    let expected = [(-0.20, -0.54), (-0.20, 0.54), (0.13, 0.0)];
    for (l, (re, im)) in g.eigenvalues.iter().zip(expected) {
        assert!((l.re - re).abs() < 0.01 && (l.im - im).abs() < 0.01, "{l}");
    }
}

#[test]
fn passive_gait_is_a_stable_fixed_point_to_1e_10_at_both_slopes() {
    let data = reference();
    for case in data["cases"].as_array().unwrap() {
        let slope = case["slope"].as_f64().unwrap();
        let w = walker(slope, Settings::accurate());
        let g = w.gait();
        let fp = &case["fixed_point"];
        let x_minus: State = vector(&fp["x_minus"]);
        let x_plus: State = vector(&fp["x_plus"]);
        assert!(
            (g.x_minus - x_minus).amax() < 1e-10,
            "slope {slope}: x_minus {}",
            (g.x_minus - x_minus).amax()
        );
        assert!((g.x_plus - x_plus).amax() < 1e-10, "slope {slope}: x_plus");
        assert!(
            (g.period - fp["period"].as_f64().unwrap()).abs() < 1e-10,
            "slope {slope}: period"
        );
        assert!((g.step_length - fp["step_length"].as_f64().unwrap()).abs() < 1e-10);
        // A fixed point of our own map, to 1e-10.
        let step = *w
            .step(&g.section, &Controls::zeros())
            .unwrap()
            .impact()
            .unwrap();
        assert!((step.x_next.fixed_rows::<3>(0) - g.section.fixed_rows::<3>(0)).amax() < 1e-10);
        // Stable, and the same eigenvalues as the independent integration.
        let mut theirs: Vec<(f64, f64)> = fp["eigenvalues"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        theirs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        for (ours, (re, im)) in g.eigenvalues.iter().zip(theirs) {
            assert!(ours.norm() < 1.0, "unstable eigenvalue {ours}");
            assert!(
                (ours.re - re).abs() < 1e-8 && (ours.im - im).abs() < 1e-8,
                "{ours} vs {re}+{im}i"
            );
        }
    }
}

#[test]
fn one_step_matches_the_independent_integration_to_1e_10() {
    let data = reference();
    for case in data["cases"].as_array().unwrap() {
        let w = walker(case["slope"].as_f64().unwrap(), Settings::accurate());
        for point in case["jacobians"].as_array().unwrap() {
            let x: Section = vector(&point["x"]);
            let u: Controls = vector(&point["u"]);
            let step = *w.step(&x, &u).unwrap().impact().expect("a touchdown");
            let x_next: Section = vector(&point["x_next"]);
            assert!(
                (step.x_next - x_next).amax() < 1e-10,
                "{}: {:e}",
                point["label"],
                (step.x_next - x_next).amax()
            );
            let t = point["step_time"].as_f64().unwrap();
            assert!(
                (step.time - t).abs() < 1e-10,
                "{}: touchdown time off by {:e}",
                point["label"],
                step.time - t
            );
        }
    }
}

#[test]
fn every_lineariser_matches_the_independent_variational_jacobians() {
    let data = reference();
    // (method, relative tolerance) — finite differences are limited by their step.
    let tolerances = [
        (Linearizer::Analytic, 1e-9),
        (Linearizer::Dual, 1e-9),
        (Linearizer::CentralDifference, 1e-7),
        (Linearizer::ForwardDifference, 1e-5),
    ];
    for case in data["cases"].as_array().unwrap() {
        let w = walker(case["slope"].as_f64().unwrap(), Settings::accurate());
        for point in case["jacobians"].as_array().unwrap() {
            let x: Section = vector(&point["x"]);
            let u: Controls = vector(&point["u"]);
            let a_ref = matrix::<4, 4>(&point["A"]);
            let b_ref = matrix::<4, 6>(&point["B"]);
            for (method, tol) in tolerances {
                let (_, jac) = w.linearize(method, &x, &u).unwrap();
                let jac = jac.expect("Jacobians");
                let rel_a = (jac.a - a_ref).amax() / a_ref.amax();
                let rel_b = (jac.b - b_ref).amax() / b_ref.amax();
                assert!(
                    rel_a < tol && rel_b < tol,
                    "{} at {}: A off by {rel_a:e}, B off by {rel_b:e}",
                    method.name(),
                    point["label"]
                );
            }
        }
    }
}

#[test]
fn fast_setting_is_accurate_to_1e_7() {
    let data = reference();
    let case = &data["cases"][0];
    let w = walker(case["slope"].as_f64().unwrap(), Settings::fast());
    for point in case["jacobians"].as_array().unwrap() {
        let step = *w
            .step(&vector(&point["x"]), &vector(&point["u"]))
            .unwrap()
            .impact()
            .unwrap();
        let x_next: Section = vector(&point["x_next"]);
        assert!(
            (step.x_next - x_next).amax() < 1e-7,
            "{:e}",
            (step.x_next - x_next).amax()
        );
    }
}
