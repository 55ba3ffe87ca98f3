//! Bad input is a typed error naming the field and the value; never a panic.

use stepwise::Error;
use stepwise::gait::Walker;
use stepwise::integrate::Settings;
use stepwise::models::compass_gait::{ControlBounds, Controls, Params, Section};

fn build(params: Params) -> Result<Walker, Error> {
    Walker::new(params, ControlBounds::default(), Settings::accurate())
}

fn field_of(e: &Error) -> &'static str {
    match e {
        Error::InvalidParameter { field, .. } => field,
        Error::ControlOutOfBounds { name, .. } => name,
        other => panic!("unexpected error {other:?}"),
    }
}

#[test]
fn non_physical_parameters_are_rejected_by_name() {
    let d = Params::default();
    let cases = [
        (Params { m: 0.0, ..d }, "m"),
        (Params { m: -1.0, ..d }, "m"),
        (Params { mh: f64::NAN, ..d }, "mh"),
        (Params { l: 0.0, ..d }, "l"),
        (Params { b: -0.5, ..d }, "b"),
        (Params { b: 1.0, ..d }, "b"),
        (Params { b: 1.5, ..d }, "b"),
        (Params { g: 0.0, ..d }, "g"),
        (Params { slope: -0.01, ..d }, "slope"),
        (Params { slope: std::f64::consts::FRAC_PI_2, ..d }, "slope"),
        (Params { slope: f64::NAN, ..d }, "slope"),
        (Params { slope: f64::INFINITY, ..d }, "slope"),
    ];
    for (params, field) in cases {
        let err = build(params).expect_err("must be rejected");
        assert_eq!(field_of(&err), field, "{err}");
        assert!(err.to_string().contains(field), "the message names the field: {err}");
    }
}

#[test]
fn a_slope_with_no_passive_gait_is_an_error_not_a_panic() {
    let err = build(Params { slope: 1.2, ..Params::default() }).expect_err("no gait on a 69° slope");
    assert!(matches!(err, Error::Numerical { .. }), "{err}");
    assert!(err.to_string().contains("passive gait"));
}

#[test]
fn controls_outside_their_bounds_are_rejected_with_the_bounds() {
    let w = Walker::default_walker().unwrap();
    let x = w.gait().section;
    let cases = [
        ([-0.1, 0.0, 0.0, 0.0, 0.0, 0.0], "i1"),
        ([0.0, 3.5, 0.0, 0.0, 0.0, 0.0], "i2"),
        ([0.0, 0.0, 101.0, 0.0, 0.0, 0.0], "kp1"),
        ([0.0, 0.0, 0.0, -101.0, 0.0, 0.0], "kp2"),
        ([0.0, 0.0, 0.0, 0.0, 21.0, 0.0], "kd1"),
        ([0.0, 0.0, 0.0, 0.0, 0.0, f64::NAN], "kd2"),
    ];
    for (u, name) in cases {
        let err = w.step(&x, &Controls::from(u)).expect_err("out of bounds");
        assert_eq!(field_of(&err), name);
        assert!(matches!(err, Error::ControlOutOfBounds { lower, upper, .. } if lower < upper));
    }
}

#[test]
fn a_non_finite_state_is_rejected_by_name() {
    let w = Walker::default_walker().unwrap();
    let err = w.step(&Section::new(0.3, f64::NAN, 1.0, 0.0), &Controls::zeros()).unwrap_err();
    assert_eq!(field_of(&err), "dtheta_st");
}

#[test]
fn bad_integrator_settings_are_rejected_by_name() {
    let w = Walker::default_walker().unwrap();
    let err = w.with_settings(Settings { rtol: 0.0, ..Settings::accurate() }).unwrap_err();
    assert_eq!(field_of(&err), "rtol");
    let err = w.with_settings(Settings { t_max: f64::NAN, ..Settings::accurate() }).unwrap_err();
    assert_eq!(field_of(&err), "t_max");
}
