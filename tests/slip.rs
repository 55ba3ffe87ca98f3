//! The SLIP runner against a reference we did not write (an independent
//! scipy integration: closed-form flights, stance in polar coordinates,
//! Jacobians by Richardson-extrapolated differences;
//! `data/slip_reference.json`, made by `tools/reference/slip_reference.py`),
//! against physics (energy), and every analytic derivative against its
//! dual-number twin.

use nalgebra::{SMatrix, SVector, Vector2};
use num_dual::{DualSVec64, DualStruct};
use serde_json::Value;
use stepwise::hybrid::{FallReason, HybridModel};
use stepwise::integrate::Settings;
use stepwise::linearize::{Linearizer, relative_disagreement};
use stepwise::models::slip::{Params, Section, Slip, State};
use stepwise::return_map::{ReturnMap, StepOutcome};

fn reference() -> Value {
    serde_json::from_str(include_str!("../data/slip_reference.json")).expect("reference JSON")
}

fn vector<const N: usize>(v: &Value) -> SVector<f64, N> {
    let a = v.as_array().expect("array");
    assert_eq!(a.len(), N);
    SVector::from_fn(|i, _| a[i].as_f64().expect("number"))
}

fn matrix<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let rows = v.as_array().expect("rows");
    SMatrix::from_fn(|i, j| rows[i][j].as_f64().expect("number"))
}

fn runner() -> Slip {
    Slip::new(Params::default()).unwrap()
}

#[test]
fn apex_map_matches_the_independent_reference_to_1e_10() {
    let slip = runner();
    let map = ReturnMap::new(&slip, Settings::accurate());
    for case in reference()["cases"].as_array().unwrap() {
        let x: Section = vector(&case["x"]);
        let u: Vector2<f64> = vector(&case["u"]);
        let step = *map.step(&x, &u).impact().expect("a regular apex");
        let x_next: Section = vector(&case["x_next"]);
        let err = (step.x_next - x_next).amax();
        assert!(err < 1e-10, "{}: x_next off by {err:e}", case["label"]);
        let dt = (step.time - case["time"].as_f64().unwrap()).abs();
        assert!(dt < 1e-10, "{}: time off by {dt:e}", case["label"]);
    }
}

#[test]
fn analytic_jacobian_matches_the_independent_reference_to_1e_8() {
    let slip = runner();
    let map = ReturnMap::new(&slip, Settings::accurate());
    for case in reference()["cases"].as_array().unwrap() {
        let x: Section = vector(&case["x"]);
        let u: Vector2<f64> = vector(&case["u"]);
        let (_, jac) = map
            .linearize::<6, 4, 2, 6>(Linearizer::Analytic, &x, &u)
            .unwrap();
        let jac = jac.expect("jacobians");
        let a: SMatrix<f64, 4, 4> = matrix(&case["A"]);
        let b: SMatrix<f64, 4, 2> = matrix(&case["B"]);
        let (ea, eb) = ((jac.a - a).amax(), (jac.b - b).amax());
        assert!(
            ea < 1e-8 && eb < 1e-8,
            "{}: |ΔA| {ea:e}, |ΔB| {eb:e}",
            case["label"]
        );
    }
}

#[test]
fn four_linearisers_agree_across_the_phase_transitions() {
    let slip = runner();
    let map = ReturnMap::new(&slip, Settings::accurate());
    for case in reference()["cases"].as_array().unwrap() {
        let x: Section = vector(&case["x"]);
        let u: Vector2<f64> = vector(&case["u"]);
        let jac = |m| {
            map.linearize::<6, 4, 2, 6>(m, &x, &u)
                .unwrap()
                .1
                .expect("jacobians")
        };
        let analytic = jac(Linearizer::Analytic);
        for (method, tol) in [
            (Linearizer::Dual, 1e-10),
            (Linearizer::CentralDifference, 1e-7),
            (Linearizer::ForwardDifference, 1e-5),
        ] {
            let d = relative_disagreement(&analytic, &jac(method));
            assert!(d < tol, "{}: {} off by {d:e}", case["label"], method.name());
        }
    }
}

#[test]
fn neutral_energy_control_conserves_energy_through_all_four_phases() {
    let slip = runner();
    let map = ReturnMap::new(&slip, Settings::accurate());
    let x = Slip::apex(0.9, 4.5);
    let u = Vector2::new(0.6, 0.0);
    let e0 = slip.energy(0, &slip.lift(&x), 0.0);
    let mut worst = 0.0_f64;
    let mut phase = 0;
    let mut last_z_f = f64::NAN;
    let mut observe = |rec: &stepwise::integrate::StepRecord<State>| {
        // The phase follows from the foot: moving with the body (descent),
        // fixed on the ground (stance), or fixed after lift-off.
        let q = rec.y1;
        if phase == 0 && rec.f1[5] == 0.0 {
            phase = 1;
        }
        if (1..=2).contains(&phase) {
            let r = (q[0] - q[4]).hypot(q[1] - q[5]);
            if r >= slip.params.r0 - 1e-12 && rec.f1[2] == 0.0 {
                phase = 3;
            }
        }
        let e = slip.energy(if phase == 3 { 3 } else { phase }, &q, 0.0);
        worst = worst.max((e - e0).abs());
        last_z_f = q[5];
    };
    let step = *map
        .step_observed(&x, &u, Some(&mut observe))
        .impact()
        .expect("a regular apex");
    let e1 = slip.apex_energy(step.x_next[0], step.x_next[1]) * slip.params.m * slip.params.g;
    assert!((e1 - e0).abs() < 1e-9 * e0, "apex energy {e0} → {e1}");
    assert!(
        worst < 1e-9 * e0,
        "energy drifts by {worst} J within the step"
    );
    assert!(
        last_z_f.abs() < 1e-12,
        "the foot stays on the ground after lift-off"
    );
}

#[test]
fn stiffening_at_maximum_compression_adds_half_k_e_delta_squared() {
    let slip = runner();
    let map = ReturnMap::new(&slip, Settings::accurate());
    for case in reference()["cases"].as_array().unwrap() {
        let x: Section = vector(&case["x"]);
        let u: Vector2<f64> = vector(&case["u"]);
        let step = *map.step(&x, &u).impact().unwrap();
        let p = &slip.params;
        let before = p.m * p.g * p.r0 * slip.apex_energy(x[0], x[1]);
        let after = p.m * p.g * p.r0 * slip.apex_energy(step.x_next[0], step.x_next[1]);
        let delta = case["delta_max"].as_f64().unwrap();
        let predicted = 0.5 * p.k() * u[1] * delta * delta;
        assert!(
            (after - before - predicted).abs() < 1e-8,
            "{}: ΔE {} J, ½·k·e·δ² {predicted} J",
            case["label"],
            after - before
        );
    }
}

#[test]
fn stable_running_gait_matches_the_reference_and_has_a_unit_eigenvalue() {
    let slip = runner();
    let data = reference();
    let gait = &data["gait"];
    let theta = gait["touchdown_angle"].as_f64().unwrap();
    let energy = gait["energy"].as_f64().unwrap();
    let fp = slip
        .fixed_point(theta, energy, &Settings::accurate())
        .unwrap();
    let stable = gait["fixed_points"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| {
            let l = &f["eigenvalues"][1];
            l[0].as_f64().unwrap().hypot(l[1].as_f64().unwrap()) < 1.0
        })
        .unwrap();
    let x_apex: Vector2<f64> = vector(&stable["x_apex"]);
    assert!(
        (fp.x_apex - x_apex).amax() < 1e-9,
        "{} vs {x_apex}",
        fp.x_apex
    );
    assert!((fp.period - stable["period"].as_f64().unwrap()).abs() < 1e-9);
    assert!(
        (fp.eigenvalues[0][0] - 1.0).abs() < 1e-8,
        "{:?}",
        fp.eigenvalues
    );
    let l: Vector2<f64> = vector(&stable["eigenvalues"][1]);
    assert!(
        (fp.eigenvalues[1][0] - l[0]).abs() < 1e-7,
        "{:?} vs {l}",
        fp.eigenvalues
    );
    assert!(fp.eigenvalues[1][0].hypot(fp.eigenvalues[1][1]) < 1.0);
}

#[test]
fn the_falls_are_outcomes() {
    let slip = runner();
    let map = ReturnMap::new(&slip, Settings::accurate());
    let fell = |x: Section, u: Vector2<f64>| match map.step(&x, &u) {
        StepOutcome::Fell { reason, .. } => Some(reason),
        _ => None,
    };
    // An apex below the leg's touchdown height cannot place the foot.
    assert_eq!(
        fell(Slip::apex(0.7, 4.0), Vector2::new(0.3, 0.0)),
        Some(FallReason::FootBelowGround)
    );
    // Slow, with the foot far ahead: the spring throws the body back.
    assert_eq!(
        fell(Slip::apex(1.0, 1.0), Vector2::new(0.6, 0.0)),
        Some(FallReason::RanBackward)
    );
    // Fast, with the leg nearly vertical: the body vaults over the foot
    // and the leg is back at rest length while it still descends.
    assert_eq!(
        fell(Slip::apex(1.0, 5.0), Vector2::new(0.35, 0.0)),
        Some(FallReason::NoLiftOff)
    );
    // A soft leg, a high drop, a flat angle: the spring bottoms out.
    assert_eq!(
        fell(Slip::apex(3.0, 1.0), Vector2::new(1.1, -0.5)),
        Some(FallReason::BodyHitGround)
    );
}

type D = DualSVec64<8>;

fn seed<const N: usize>(v: &SVector<f64, N>, offset: usize) -> SVector<D, N> {
    SVector::from_fn(|i, _| D::from_re(v[i]).derivative(offset + i))
}

fn dual_part<const N: usize, const C: usize>(
    y: &SVector<D, N>,
    offset: usize,
) -> SMatrix<f64, N, C> {
    SMatrix::from_fn(|i, j| y[i].eps.unwrap_generic(nalgebra::Const::<8>, nalgebra::U1)[offset + j])
}

fn stance_state() -> State {
    SVector::from([0.1, 0.9, 4.0, -0.6, 0.45, 0.0])
}

#[test]
fn flow_jacobians_of_every_phase_match_dual_numbers() {
    let slip = runner();
    let q = stance_state();
    let u = Vector2::new(0.6, 0.2);
    for phase in 0..4 {
        let f = slip.flow_in(phase, D::from_re(0.0), &seed(&q, 0), &seed(&u, 6));
        let (f_re, f_q, f_u) = slip.flow_jacobians_in(phase, &q, &u);
        assert!((f.map(|v| v.re()) - f_re).amax() < 1e-14);
        assert!(
            (dual_part::<6, 6>(&f, 0) - f_q).amax() < 1e-12,
            "phase {phase}: F_q"
        );
        assert!(
            (dual_part::<6, 2>(&f, 6) - f_u).amax() < 1e-12,
            "phase {phase}: F_u"
        );
    }
}

#[test]
fn guard_gradients_and_rates_of_every_phase_match_dual_numbers() {
    let slip = runner();
    let q = stance_state();
    let u = Vector2::new(0.6, 0.2);
    for phase in 0..4 {
        let g = slip.guard_in(phase, &seed(&q, 0), D::from_re(0.0));
        let (grad, _) = slip.guard_gradient_in(phase, &q, 0.0);
        let dual: SMatrix<f64, 1, 6> =
            SMatrix::from_fn(|_, j| g.eps.unwrap_generic(nalgebra::Const::<8>, nalgebra::U1)[j]);
        assert!(
            (dual.transpose() - grad).amax() < 1e-12,
            "phase {phase}: ∇φ"
        );
        let q_dot = slip.flow_in(phase, 0.0, &q, &u);
        let rate = slip.guard_rate_in(phase, &q, &q_dot, 0.0);
        assert!((rate - grad.dot(&q_dot)).abs() < 1e-12, "phase {phase}: φ̇");
    }
}

#[test]
fn reset_lift_and_projection_jacobians_match_dual_numbers() {
    let slip = runner();
    let q = stance_state();
    let u = Vector2::new(0.6, 0.2);
    let m = slip.reset(&seed(&q, 0), &seed(&u, 6));
    let (m_q, m_u) = slip.reset_jacobians(&q, &u);
    assert!((dual_part::<6, 6>(&m, 0) - m_q).amax() < 1e-14);
    assert!((dual_part::<6, 2>(&m, 6) - m_u).amax() < 1e-14);
    let x = Section::new(0.9, 4.0, 1.0, 0.3);
    let l = slip.lift(&seed(&x, 0));
    assert!((dual_part::<6, 4>(&l, 0) - slip.lift_jacobian(&x)).amax() < 1e-14);
    let p = slip.project(&seed(&q, 0), &x.map(D::from_re));
    let (d_q, _) = slip.project_jacobians(&q, &x);
    assert!((dual_part::<4, 6>(&p, 0) - d_q).amax() < 1e-14);
}

#[test]
fn bad_parameters_are_typed_errors_naming_the_field() {
    for (params, field) in [
        (
            Params {
                m: 0.0,
                ..Params::default()
            },
            "m",
        ),
        (
            Params {
                r0: f64::NAN,
                ..Params::default()
            },
            "r0",
        ),
        (
            Params {
                k_dimensionless: -1.0,
                ..Params::default()
            },
            "k_dimensionless",
        ),
    ] {
        let err = Slip::new(params).unwrap_err().to_string();
        assert!(err.contains(field), "{err}");
    }
    let slip = runner();
    let err = slip
        .fixed_point(0.6, 0.5, &Settings::accurate())
        .unwrap_err()
        .to_string();
    assert!(err.contains("energy"), "{err}");
    let err = slip
        .fixed_point(-0.1, 2.1, &Settings::accurate())
        .unwrap_err()
        .to_string();
    assert!(err.contains("touchdown_angle"), "{err}");
}

/// A ballistic flight `[z, ż]` ending at its apex `ż = 0`: a guard that is
/// linear in time (zero curvature), which the event location must still
/// converge on rather than stop at a bisection point.
struct Ballistic;

impl stepwise::integrate::Problem for Ballistic {
    type Y = SVector<f64, 2>;
    fn rhs(&self, _t: f64, y: &Self::Y) -> Self::Y {
        SVector::from([y[1], -9.81])
    }
    fn guard(&self, y: &Self::Y) -> f64 {
        y[1]
    }
    fn guard_rate(&self, _y: &Self::Y, y_dot: &Self::Y) -> f64 {
        y_dot[1]
    }
    fn check(&self, _y: &Self::Y) -> Option<FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
}

#[test]
fn the_apex_of_a_ballistic_flight_is_located_to_round_off() {
    use stepwise::integrate::{Ending, Method, integrate_span};
    for method in [Method::Dopri5, Method::Dop853] {
        for (t0, z_dot) in [(0.35915, 1.044128037342309), (0.0, 0.3), (1.2, 3.0)] {
            let settings = Settings {
                method,
                ..Settings::accurate()
            };
            let y0 = SVector::from([0.82, z_dot]);
            let Ending::Event { t, y, .. } =
                integrate_span(&Ballistic, t0, y0, f64::INFINITY, &settings, None)
            else {
                panic!("no apex");
            };
            let t_apex = t0 + z_dot / 9.81;
            assert!(
                (t - t_apex).abs() < 1e-14,
                "{method:?}: apex at {t}, not {t_apex}"
            );
            let z_apex = 0.82 + z_dot * z_dot / (2.0 * 9.81);
            assert!(
                (y[0] - z_apex).abs() < 1e-14,
                "{method:?}: apex height {}",
                y[0]
            );
        }
    }
}
