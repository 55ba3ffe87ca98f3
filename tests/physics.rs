//! Invariants of the physics: energy in the passive swing, angular momentum
//! through the strike and the impulses, the guard's sign cases, falls.

mod common;

use common::walker;
use stepwise::hybrid::{FallReason, HybridModel};
use stepwise::integrate::{Settings, StepRecord};
use stepwise::models::compass_gait::{
    CompassGait, ControlBounds, Controls, Params, Section, State,
};
use stepwise::return_map::{StepOutcome, Swinging};

fn tight() -> Settings {
    Settings {
        rtol: 1e-13,
        atol: 1e-13,
        ..Settings::accurate()
    }
}

#[test]
fn energy_is_conserved_during_passive_swing() {
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let x = w.gait().section;
    let p = x[3] + model.step_length(&model.lift(&x));
    let mut energies = Vec::new();
    let mut record = |r: &StepRecord<State>| energies.push(model.energy(&r.y1, p));
    let outcome = w
        .return_map()
        .step_observed(&x, &Controls::zeros(), Some(&mut record));
    assert!(outcome.impact().is_some());
    let e0 = model.energy(&w.gait().x_plus, p);
    let drift = energies.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max) / e0.abs();
    assert!(energies.len() > 20);
    assert!(drift <= 1e-9, "relative energy drift {drift:e}");
}

#[test]
fn hip_torque_does_work_so_energy_changes_under_pd_control() {
    // The same check must fail when the swing is not conservative.
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let x = w.gait().section + Section::new(0.01, -0.05, 0.1, 0.0);
    let u = Controls::from([0.0, 0.0, 20.0, -10.0, 2.0, 1.0]);
    let q_plus = model.reset(&model.lift(&x), &u);
    let p = x[3] + model.step_length(&model.lift(&x));
    let e0 = model.energy(&q_plus, p);
    let step = *w.step(&x, &u).unwrap().impact().unwrap();
    let e1 = model.energy(&step.q_minus, p);
    assert!(((e1 - e0) / e0).abs() > 1e-6);
}

/// Angular momentum about a point given in the pre-impact frame (old stance toe at the origin).
fn momentum_after(model: &CompassGait, q_minus: &State, q_after: &State, o: [f64; 2]) -> f64 {
    // After the swap the new stance toe (the old swing toe) is the origin.
    let toe = model.swing_toe(q_minus);
    model.angular_momentum_about(q_after, [o[0] - toe[0], o[1] - toe[1]])
}

#[test]
fn angular_momentum_about_landing_toe_is_conserved_by_the_plastic_strike() {
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    for dx in [
        Section::zeros(),
        Section::new(0.02, -0.1, 0.3, 0.0),
        Section::new(-0.03, 0.2, -0.4, 0.0),
    ] {
        let q_minus = model.lift(&(w.gait().section + dx));
        let q_plus = model.reset(&q_minus, &Controls::zeros());
        let toe = model.swing_toe(&q_minus);
        let before = model.angular_momentum_about(&q_minus, toe);
        let after = momentum_after(model, &q_minus, &q_plus, toe);
        assert!(
            (before - after).abs() < 1e-12 * before.abs(),
            "{before} vs {after}"
        );
        // ... and kinetic energy is lost (plastic).
        assert!(model.kinetic_energy(&q_plus) < model.kinetic_energy(&q_minus));
    }
}

#[test]
fn the_strike_agrees_with_drakes_floating_base_reset() {
    use nalgebra::{Matrix4, SMatrix, Vector4};
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let Params { m, mh, l, b, .. } = *model.params();
    let a = l - b;
    let q = model.lift(&(w.gait().section + Section::new(0.01, 0.1, -0.2, 0.0)));
    let (cst, csw, sst, ssw, c) = (
        q[0].cos(),
        q[1].cos(),
        q[0].sin(),
        q[1].sin(),
        (q[1] - q[0]).cos(),
    );
    let k = m * a + m * l + mh * l;
    #[rustfmt::skip]
    let mm = Matrix4::new(
        2.0 * m + mh, 0.0, k * cst, -m * b * csw,
        0.0, 2.0 * m + mh, -k * sst, m * b * ssw,
        k * cst, -k * sst, m * a * a + (m + mh) * l * l, -m * l * b * c,
        -m * b * csw, m * b * ssw, -m * l * b * c, m * b * b,
    );
    let j = SMatrix::<f64, 2, 4>::new(1.0, 0.0, l * cst, -l * csw, 0.0, 1.0, -l * sst, l * ssw);
    let m_inv = mm.try_inverse().unwrap();
    let v_pre = Vector4::new(0.0, 0.0, q[2], q[3]);
    let v_post = v_pre
        - m_inv * j.transpose() * (j * m_inv * j.transpose()).try_inverse().unwrap() * j * v_pre;
    let q_plus = model.reset(&q, &Controls::zeros());
    assert!((q_plus[2] - v_post[3]).abs() < 1e-12 && (q_plus[3] - v_post[2]).abs() < 1e-12);
    assert_eq!((q_plus[0], q_plus[1]), (q[1], q[0]));
}

#[test]
fn rear_toe_impulse_changes_momentum_about_landing_toe_by_exactly_its_moment() {
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let l = model.params().l;
    let q_minus = model.lift(&w.gait().section);
    let iota = 0.7;
    let plain = model.reset(&q_minus, &Controls::zeros());
    let pushed = model.reset(&q_minus, &Controls::from([0.0, iota, 0.0, 0.0, 0.0, 0.0]));
    // In the post-impact frame: trailing toe at hip − l e(θsw⁺), impulse along toe → hip.
    let e = [plain[1].sin(), plain[1].cos()];
    let hip = [l * plain[0].sin(), l * plain[0].cos()];
    let trail_toe = [hip[0] - l * e[0], hip[1] - l * e[1]];
    let moment = trail_toe[0] * (iota * e[1]) - trail_toe[1] * (iota * e[0]);
    let dl = model.angular_momentum_about(&pushed, [0.0, 0.0])
        - model.angular_momentum_about(&plain, [0.0, 0.0]);
    assert!((dl - moment).abs() < 1e-12, "ΔL = {dl}, moment = {moment}");
    assert!(
        model.kinetic_energy(&pushed) > model.kinetic_energy(&plain),
        "push-off adds energy"
    );
}

#[test]
fn front_toe_impulse_changes_momentum_about_stance_toe_by_exactly_its_moment() {
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let l = model.params().l;
    let q_minus = model.lift(&w.gait().section);
    let iota = 0.4;
    // Only the front impulse: compare the walker just before the strike by
    // undoing nothing — apply it through the reset with the strike on both sides.
    let toe = model.swing_toe(&q_minus);
    let e = [q_minus[1].sin(), q_minus[1].cos()]; // swing toe → hip
    let moment = toe[0] * (iota * e[1]) - toe[1] * (iota * e[0]);
    // The pre-strike velocities after ι1 are recovered from the 2-DOF impulse law:
    // ΔL about the stance toe equals the moment, whatever the strike does next.
    let dv = {
        let mut with = q_minus;
        let r = l * (q_minus[1] - q_minus[0]).sin() * iota;
        let Params { m, mh, b, .. } = *model.params();
        let a = l - b;
        let c = (q_minus[0] - q_minus[1]).cos();
        let (m11, m12, m22) = (mh * l * l + m * (l * l + a * a), -m * l * b * c, m * b * b);
        let det = m11 * m22 - m12 * m12;
        with[2] += m22 * r / det;
        with[3] += -m12 * r / det;
        with
    };
    let dl = model.angular_momentum_about(&dv, [0.0, 0.0])
        - model.angular_momentum_about(&q_minus, [0.0, 0.0]);
    assert!((dl - moment).abs() < 1e-12, "ΔL = {dl}, moment = {moment}");
    // The model's reset applies the same impulse: strike of (q⁻ + Δ) = reset with ι1.
    let via_reset = model.reset(&q_minus, &Controls::from([iota, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let via_manual = model.reset(&dv, &Controls::zeros());
    assert!((via_reset - via_manual).amax() < 1e-12);
    assert!(
        model.kinetic_energy(&via_reset)
            < model.kinetic_energy(&model.reset(&q_minus, &Controls::zeros()))
    );
}

#[test]
fn the_guard_cannot_fire_right_after_an_impact() {
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let q_plus = w.gait().x_plus;
    let strike_branch = 2.0 * model.params().slope - q_plus[0] - q_plus[1];
    assert!(
        strike_branch.abs() < 1e-12,
        "the strike branch is zero at the impact"
    );
    assert!(
        model.guard(&q_plus) > 0.1,
        "but the witness is positive: the legs have not passed"
    );
    let step = *w
        .step(&w.gait().section, &Controls::zeros())
        .unwrap()
        .impact()
        .unwrap();
    assert!(step.time > 0.5, "the step ran its full swing");
}

#[test]
fn mid_stance_foot_scuff_is_ignored() {
    // The swing toe passes below the ramp while the legs swing past each
    // other; the step must go on to a regular strike.
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let slope = model.params().slope;
    let mut lowest: f64 = f64::INFINITY;
    let mut record = |r: &StepRecord<State>| {
        let toe = model.swing_toe(&r.y1);
        // Height of the swing toe above the ramp (normal direction).
        let h = toe[1] * slope.cos() + toe[0] * slope.sin();
        lowest = lowest.min(h);
    };
    let outcome =
        w.return_map()
            .step_observed(&w.gait().section, &Controls::zeros(), Some(&mut record));
    assert!(lowest < -1e-4, "the toe scuffs (lowest height {lowest})");
    let step = outcome.impact().expect("a regular strike after the scuff");
    assert!(
        step.q_minus[0] > step.q_minus[1],
        "legs have passed at the strike"
    );
}

/// The swing toe grazes the ramp as the legs pass each other (the corner of
/// Drake's witness, `θst ≈ θsw ≈ γ`). The property test of the linearisers
/// found this state: its toe meets the ramp 3 mm ahead of the stance toe.
/// That is the mid-stance scuff, not a step: within 3e-5 rad of it the
/// walker either strikes with its legs not yet passed or clears the ramp
/// and takes a full step.
#[test]
fn the_swing_toe_grazing_the_ramp_as_the_legs_pass_is_a_strike_at_mid_stance() {
    let w = walker(Params::default().slope, Settings::accurate());
    let model = w.model();
    let slope = model.params().slope;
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
    let StepOutcome::Fell { reason, time, q } = w.return_map().step(&x, &u) else {
        panic!("a legs-together touchdown must not be a step")
    };
    assert_eq!(reason, FallReason::StrikeAtMidStance);
    assert!((time - 0.30).abs() < 0.01, "at mid-stance, t = {time}");
    let hip_angle = q[0] - q[1];
    // Legs together to round-off (the located touchdown is the guard's
    // root, where the two legs are symmetric about the ramp normal).
    assert!(
        (-1e-12..CompassGait::MIN_STRIKE_HIP_ANGLE).contains(&hip_angle),
        "legs together: θst − θsw = {hip_angle}"
    );
    assert!(
        (q[0] - slope).abs() < 0.01 && (q[1] - slope).abs() < 0.01,
        "both legs at the ramp normal"
    );
    assert!(model.step_length(&q) < 0.005, "{} m", model.step_length(&q));
    // Its neighbours: a little less stance angle strikes before the legs
    // pass, a little more clears the ramp and steps a full stride.
    let nudged = |d: f64| {
        w.return_map()
            .step(&(x + Section::new(d, 0.0, 0.0, 0.0)), &u)
    };
    assert!(matches!(
        nudged(-3e-5),
        StepOutcome::Fell {
            reason: FallReason::StrikeAtMidStance,
            ..
        }
    ));
    let StepOutcome::Impact(full) = nudged(3e-5) else {
        panic!("the toe clears the ramp and the step goes on")
    };
    assert!(model.step_length(&full.q_minus) > 0.5);
}

#[test]
fn a_regular_strike_is_a_step_however_the_gains_shape_it() {
    // The floor on the inter-leg angle is far below a real strike: the
    // passive gait's legs are 0.54 rad apart at touchdown.
    let w = walker(Params::default().slope, Settings::accurate());
    let g = w.gait();
    assert!(g.x_minus[0] - g.x_minus[1] > 50.0 * CompassGait::MIN_STRIKE_HIP_ANGLE);
    assert!(
        w.return_map()
            .step(&g.section, &Controls::zeros())
            .impact()
            .is_some()
    );
}

#[test]
fn a_backward_step_is_never_a_strike() {
    // The swing leg is thrown backwards: its toe meets the ramp behind the
    // stance toe (strike branch crosses zero with the legs not passed). That
    // crossing must not end the step.
    let w = walker(Params::default().slope, tight());
    let model = w.model();
    let slope = model.params().slope;
    let q_start = State::new(-0.2, 0.2, 1.0, 3.0);
    assert!(2.0 * slope - q_start[0] - q_start[1] > 0.0 && q_start[1] > q_start[0]);
    let mut backward_crossing = None;
    let mut last_t = 0.0;
    let mut record = |r: &StepRecord<State>| {
        let phi = |q: &State| 2.0 * slope - q[0] - q[1];
        if phi(&r.y0) > 0.0 && phi(&r.y1) <= 0.0 && r.y1[1] > r.y1[0] && backward_crossing.is_none()
        {
            backward_crossing = Some(r.t1);
        }
        last_t = r.t1;
    };
    let ended = w.return_map().swing(
        &w.gait().section,
        0.0,
        &q_start,
        &Controls::zeros(),
        f64::INFINITY,
        Some(&mut record),
    );
    let Swinging::Ended(outcome) = ended else {
        panic!("not paused")
    };
    let t_back = backward_crossing.expect("the swing toe reaches the ramp behind the stance toe");
    assert!(
        last_t > t_back + 1e-3,
        "integration went on past the backward crossing"
    );
    if let StepOutcome::Impact(step) = outcome {
        assert!(
            step.q_minus[0] > step.q_minus[1],
            "an accepted strike has the legs passed"
        );
    }
}

#[test]
fn a_walker_too_slow_to_vault_falls_backwards() {
    let w = walker(Params::default().slope, tight());
    let x = Section::new(w.gait().section[0], 0.3, 0.3, 0.0);
    match w.step(&x, &Controls::zeros()).unwrap() {
        StepOutcome::Fell { reason, time, q } => {
            assert_eq!(reason, FallReason::FellBackward);
            assert!(q[0] < 0.0 && q[2] < 0.0 && time > 0.0);
        }
        other => panic!("expected a backward fall, got {other:?}"),
    }
}

#[test]
fn a_walker_thrown_forwards_with_its_swing_leg_back_falls_on_its_hip() {
    let w = walker(Params::default().slope, tight());
    let x = Section::new(w.gait().section[0], 5.0, -8.0, 0.0);
    match w.step(&x, &Controls::zeros()).unwrap() {
        StepOutcome::Fell { reason, q, .. } => {
            assert_eq!(reason, FallReason::HipBelowGround);
            assert!(w.model().hip_height(&q) <= 0.0);
        }
        other => panic!("expected a fall, got {other:?}"),
    }
}

#[test]
fn no_touchdown_within_the_time_limit_is_reported_as_such() {
    // A walker refuses such settings (no step could complete); the return
    // map itself reports the outcome.
    let w = walker(Params::default().slope, tight());
    let short = stepwise::return_map::ReturnMap::new(
        w.model(),
        Settings {
            t_max: 0.2,
            ..tight()
        },
    );
    match short.step(&w.gait().section, &Controls::zeros()) {
        StepOutcome::NoImpact { time, .. } => assert!((time - 0.2).abs() < 1e-12),
        other => panic!("expected no touchdown, got {other:?}"),
    }
}

#[test]
fn touchdown_time_is_located_to_1e_12_seconds() {
    let w = walker(Params::default().slope, tight());
    let step = *w
        .step(&w.gait().section, &Controls::zeros())
        .unwrap()
        .impact()
        .unwrap();
    let slope = w.model().params().slope;
    let phi = 2.0 * slope - step.q_minus[0] - step.q_minus[1];
    let rate = -(step.q_minus[2] + step.q_minus[3]);
    // |Δt| ≈ |φ / φ̇| at the located event.
    assert!(
        (phi / rate).abs() < 1e-12,
        "guard residual in time {:e} s",
        phi / rate
    );
}

#[test]
fn a_steeper_slope_has_its_own_passive_gait() {
    let bounds = ControlBounds::default();
    let steeper = stepwise::gait::Walker::new(
        Params {
            slope: 0.07,
            ..Params::default()
        },
        bounds,
        tight(),
    )
    .unwrap();
    let g = steeper.gait();
    assert!(g.residual < 1e-10 && g.step_length > 0.5);
    assert!(g.eigenvalues.iter().all(|l| l.norm() < 1.0));
}
