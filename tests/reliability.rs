//! Issue 12: bad or extreme inputs end quickly with an outcome or a typed
//! error — no hang, no abort, no silently wrong answer.

mod common;

use nalgebra::Vector2;
use std::cell::Cell;
use stepwise::gait::Walker;
use stepwise::hybrid::FallReason;
use stepwise::integrate::{self, Ending, Method, Problem, Settings};
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::{Controls, Section};
use stepwise::return_map::StepOutcome;

/// `ẏ = f(t, y)` given by a closure, no event; counts right-hand sides.
struct Ode<F: Fn(f64, &Vector2<f64>) -> Vector2<f64>> {
    f: F,
    calls: Cell<usize>,
}

impl<F: Fn(f64, &Vector2<f64>) -> Vector2<f64>> Problem for Ode<F> {
    type Y = Vector2<f64>;
    fn rhs(&self, t: f64, y: &Self::Y) -> Self::Y {
        self.calls.set(self.calls.get() + 1);
        (self.f)(t, y)
    }
    fn guard(&self, _y: &Self::Y) -> f64 {
        1.0
    }
    fn guard_rate(&self, _y: &Self::Y, _y_dot: &Self::Y) -> f64 {
        0.0
    }
    fn check(&self, _y: &Self::Y) -> Option<FallReason> {
        None
    }
    fn breakpoints(&self) -> &[f64] {
        &[]
    }
}

fn ode<F: Fn(f64, &Vector2<f64>) -> Vector2<f64>>(f: F) -> Ode<F> {
    Ode {
        f,
        calls: Cell::new(0),
    }
}

fn settings(method: Method) -> Settings {
    Settings {
        method,
        ..Settings::accurate()
    }
}

#[test]
fn a_right_hand_side_that_turns_nan_ends_the_integration_as_diverged() {
    for method in [Method::Dopri5, Method::Dop853] {
        let p = ode(|t, y| {
            if t > 0.1 {
                Vector2::repeat(f64::NAN)
            } else {
                -*y
            }
        });
        match integrate::integrate(&p, Vector2::new(1.0, 2.0), &settings(method), None) {
            Ending::Diverged { t, .. } => assert!(t <= 0.1 + 1e-12, "{method:?}: t = {t}"),
            other => panic!("{method:?}: {other:?}"),
        }
        // The NaN region is met, then the step shrinks to 1e-14 s at most
        // 5× per try: some tens of tries, not an endless loop.
        assert!(
            p.calls.get() < 20_000,
            "{method:?}: {} calls",
            p.calls.get()
        );
    }
}

#[test]
fn a_finite_time_blow_up_ends_the_integration() {
    // ẏ = y², y(0) = 1: y = 1/(1 − t) overflows at t = 1.
    for method in [Method::Dopri5, Method::Dop853] {
        let p = ode(|_t, y| Vector2::new(y[0] * y[0], 0.0));
        let ending = integrate::integrate(&p, Vector2::new(1.0, 0.0), &settings(method), None);
        let t = match ending {
            Ending::Diverged { t, .. } | Ending::NoEvent { t, .. } => t,
            other => panic!("{method:?}: {other:?}"),
        };
        assert!(t > 0.99 && t < 1.0 + 1e-9, "{method:?}: ended at {t}");
    }
}

#[test]
fn a_non_finite_start_ends_at_once() {
    let p = ode(|_t, y| *y);
    let ending = integrate::integrate(
        &p,
        Vector2::new(f64::INFINITY, 0.0),
        &Settings::accurate(),
        None,
    );
    assert!(
        matches!(
            ending,
            Ending::Diverged {
                t: 0.0,
                steps: 0,
                ..
            }
        ),
        "{ending:?}"
    );
}

#[test]
fn rejected_steps_count_against_max_steps() {
    // A right-hand side of discontinuous noise: the error estimate stays
    // above 1 down to steps far below 1e-14 s, so every step is rejected.
    let noise = |t: f64, _y: &Vector2<f64>| {
        let bits = (t.to_bits() ^ 0x9e37_79b9_7f4a_7c15).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        Vector2::new(1e9 * ((bits >> 11) as f64 / (1u64 << 53) as f64 - 0.5), 0.0)
    };
    for method in [Method::Dopri5, Method::Dop853] {
        let stages = if method == Method::Dopri5 { 6 } else { 12 };
        let p = ode(noise);
        let s = Settings {
            max_steps: 7,
            ..settings(method)
        };
        let ending = integrate::integrate(&p, Vector2::zeros(), &s, None);
        assert!(matches!(ending, Ending::NoEvent { .. }), "{ending:?}");
        assert!(
            p.calls.get() <= 1 + 7 * stages,
            "{method:?}: {} right-hand sides for 7 steps",
            p.calls.get()
        );
    }
}

fn walker() -> Walker {
    common::walker(std::f64::consts::PI / 60.0, Settings::accurate())
}

/// The triggers: states whose swing overflows. Each step ends, as a
/// fall or as no impact, and the linearisers give no Jacobian.
#[test]
fn steps_from_overflowing_states_end_with_an_outcome() {
    let walker = walker();
    let u = Controls::zeros();
    for x in [
        Section::new(0.3, 1.5, 3e7, 0.0),
        Section::new(1e308, 1e308, 1e308, 0.0),
        Section::new(0.3, 1e154, -1e154, 0.0),
    ] {
        let outcome = walker.step(&x, &u).unwrap();
        assert!(outcome.impact().is_none(), "{x:?}: {outcome:?}");
        for method in Linearizer::ALL {
            let (outcome, jac) = walker.linearize(method, &x, &u).unwrap();
            assert!(
                jac.is_none() && !matches!(outcome, StepOutcome::Impact(_)),
                "{method:?} at {x:?}: {outcome:?}"
            );
        }
    }
}

#[test]
fn an_iteration_history_beyond_the_memory_limit_is_refused_naming_what_fits() {
    use stepwise::error::TooLarge;
    use stepwise::ilqr::{Settings, SetupError};
    let s = Settings {
        max_iterations: 1_000_000_000,
        ..Settings::default()
    };
    let Err(SetupError::TooLarge(TooLarge { field, fits, .. })) = s.validate() else {
        panic!("{:?}", s.validate());
    };
    assert_eq!(field, "max_iterations");
    let at = |n: f64| Settings {
        max_iterations: n as usize,
        ..Settings::default()
    };
    assert!(at(fits).validate().is_ok());
    assert!(at(fits + 1.0).validate().is_err());
    let msg = s.validate().unwrap_err().to_string();
    assert!(msg.contains("max_iterations = 1e9"), "{msg}");
}

#[test]
fn a_largest_regularisation_below_the_initial_one_is_refused() {
    let s = stepwise::ilqr::Settings {
        mu_init: 10.0,
        mu_max: 1.0,
        ..Default::default()
    };
    let msg = s.validate().unwrap_err().to_string();
    assert!(msg.contains("mu_max") && msg.contains("mu_init"), "{msg}");
}

#[test]
fn simulate_refuses_zero_steps_and_outputs_beyond_the_memory_limit() {
    use stepwise::simulate::simulate;
    let walker = walker();
    let (x, u) = (walker.gait().section, Controls::zeros());
    let field = |r: Result<_, stepwise::Error>| match r {
        Err(stepwise::Error::InvalidParameter { field, .. }) => (field, f64::NAN),
        Err(stepwise::Error::TooLarge(e)) => (e.field, e.fits),
        other => panic!("{other:?}"),
    };
    assert_eq!(field(simulate(&walker, &x, &u, 0, 0.01)).0, "steps");
    assert_eq!(
        field(simulate(&walker, &x, &u, 1_000_000_000, 0.01)).0,
        "steps"
    );
    let (name, dt_fits) = field(simulate(&walker, &x, &u, 10, 1e-9));
    assert_eq!(name, "dt");
    // The spacing named fits (the check comes before any stepping: it is
    // the second of two steps that would take long at 1e-9).
    assert!(dt_fits > 1e-9 && dt_fits < 1e-4, "{dt_fits}");
    assert!(simulate(&walker, &x, &u, 1, dt_fits).is_ok());
}

#[test]
fn linearizer_timing_refuses_zero_and_too_many_repeats() {
    use stepwise::paper::check_repeat;
    assert!(
        check_repeat(0)
            .unwrap_err()
            .to_string()
            .contains("repeat = 0")
    );
    let msg = check_repeat(1_000_000_000).unwrap_err().to_string();
    assert!(
        msg.contains("repeat = 1e9") && msg.contains("repeat = 100000 fits"),
        "{msg}"
    );
    assert!(check_repeat(100_000).is_ok() && check_repeat(200).is_ok());
}

#[test]
fn a_footholds_first_search_too_large_for_memory_or_time_is_refused_naming_the_finest_spacing() {
    use stepwise::mpc::FootholdsFirstSettings;
    let step = walker().gait().step_length;
    let fine = FootholdsFirstSettings {
        step_spacing: 0.001,
        ..Default::default()
    };
    for horizon in [10, 100] {
        let Err(stepwise::Error::TooLarge(e)) = fine.check_search_size(step, horizon) else {
            panic!("horizon {horizon} accepted");
        };
        assert_eq!(e.field, "step_spacing");
        let at = |d: f64| FootholdsFirstSettings {
            step_spacing: d,
            ..fine
        };
        assert!(at(e.fits).check_search_size(step, horizon).is_ok());
        assert!(at(e.fits * 0.98).check_search_size(step, horizon).is_err());
    }
    // The default search fits at the horizons the scenarios use, and at 100.
    for horizon in [1, 10, 30, 100] {
        assert!(
            FootholdsFirstSettings::default()
                .check_search_size(step, horizon)
                .is_ok()
        );
    }
}

#[test]
fn terrain_figures_of_unbounded_or_unresolvable_spans_are_refused_at_once() {
    use stepwise::terrain::{Figure, ImageFormat, LocalModelSettings, TerrainMap};
    let settings = LocalModelSettings::default();
    let map = TerrainMap::from_columns(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
    for range in [(-1e308, 1e308), (1e15, 1e15 + 0.25)] {
        let mut fig = Figure::new(&map, &[], settings);
        fig.range = Some(range);
        assert!(fig.render(ImageFormat::Svg).is_err(), "{range:?}");
    }
    let huge = TerrainMap::from_columns(&[0.0, 1.0, 2.0], &[0.0, 1.7e308, 0.0]).unwrap();
    let msg = Figure::new(&huge, &[], settings)
        .render(ImageFormat::Svg)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("cannot be drawn"), "{msg}");
    // A finite wide span and large but drawable costs still draw.
    let mut fig = Figure::new(&map, &[], settings);
    fig.range = Some((-1e300, 1e300));
    assert!(fig.render(ImageFormat::Svg).is_ok());
    let large = TerrainMap::from_columns(&[0.0, 1.0, 2.0], &[0.0, 1e300, 0.0]).unwrap();
    assert!(
        Figure::new(&large, &[], settings)
            .render(ImageFormat::Svg)
            .is_ok()
    );
}

#[test]
fn reading_stops_with_an_error_one_byte_past_the_limit() {
    use std::io::Read;
    use stepwise::input::Limited;
    let mut exact = Vec::new();
    Limited::new(&[7u8; 10][..], 10)
        .read_to_end(&mut exact)
        .unwrap();
    assert_eq!(exact.len(), 10);
    let err = Limited::new(std::io::repeat(0), 10)
        .read_to_end(&mut Vec::new())
        .unwrap_err();
    assert!(err.to_string().contains("limit of 10 bytes"), "{err}");
}

#[cfg(unix)]
#[test]
fn an_endless_scenario_or_terrain_file_is_refused() {
    let zero = std::path::Path::new("/dev/zero");
    let msg = stepwise::scenario::Scenario::load(zero)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("larger than the limit"), "{msg}");
    let msg = stepwise::terrain::TerrainSpec::load(zero)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("larger than the limit"), "{msg}");
}

#[test]
fn the_legs_together_fixed_point_of_a_level_ramp_is_not_a_gait() {
    use stepwise::gait::PassiveGait;
    use stepwise::models::compass_gait::Params;
    let level = Params {
        slope: 0.0,
        ..Params::default()
    };
    let msg = PassiveGait::find(&level, &Settings::accurate())
        .unwrap_err()
        .to_string();
    // The legs-together point is a strike at mid-stance in the return map
    // (`CompassGait::MIN_STRIKE_HIP_ANGLE`), and the message says why there
    // is no gait at all.
    assert!(msg.contains("none found at slope 0 rad"), "{msg}");
    assert!(msg.contains("needs a downhill slope"), "{msg}");
    assert!(msg.contains("legs-together"), "{msg}");
    // A gentle but real downhill slope still has its gait (a 14 cm step).
    let gentle = Params {
        slope: 0.001,
        ..Params::default()
    };
    let gait = PassiveGait::find(&gentle, &Settings::accurate()).unwrap();
    assert!(gait.step_length > 0.1, "{}", gait.step_length);
}

#[test]
fn a_failed_continuation_names_the_slope_asked_for() {
    use stepwise::gait::PassiveGait;
    use stepwise::models::compass_gait::Params;
    let steep = Params {
        slope: 1.5,
        ..Params::default()
    };
    let msg = PassiveGait::find(&steep, &Settings::accurate())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("none found at slope 1.5 rad"), "{msg}");
}

#[test]
fn integrator_settings_under_which_no_step_can_complete_are_a_setup_error() {
    let pi60 = std::f64::consts::PI / 60.0;
    for (settings, field) in [
        (
            Settings {
                max_steps: 1,
                ..Settings::accurate()
            },
            "max_steps",
        ),
        (
            Settings {
                t_max: 0.001,
                ..Settings::fast()
            },
            "t_max",
        ),
    ] {
        let params = stepwise::models::compass_gait::Params {
            slope: pi60,
            ..Default::default()
        };
        let bounds = stepwise::models::compass_gait::ControlBounds::default();
        match Walker::new(params, bounds, settings) {
            Err(stepwise::Error::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
        assert!(walker().with_settings(settings).is_err(), "{field}");
    }
}

#[test]
fn a_minimum_fit_size_above_the_maximum_blames_the_minimum() {
    use stepwise::terrain::LocalModelSettings;
    let s = LocalModelSettings {
        min_points: 100_000,
        ..Default::default()
    };
    let msg = s.validate().unwrap_err().to_string();
    assert!(msg.contains("min_points = 100000"), "{msg}");
    let s = LocalModelSettings {
        max_points: 2,
        ..Default::default()
    };
    let msg = s.validate().unwrap_err().to_string();
    assert!(msg.contains("max_points = 2"), "{msg}");
}

#[test]
fn large_values_in_error_messages_are_in_exponent_notation() {
    use stepwise::error::fmt_value;
    assert_eq!(fmt_value(1e300), "1e300");
    assert_eq!(fmt_value(-1.5e-300), "-1.5e-300");
    assert_eq!(fmt_value(0.25), "0.25");
    assert_eq!(fmt_value(123456.0), "123456");
    let err = stepwise::Error::InvalidParameter {
        field: "offset",
        value: 1e300,
        reason: "too large",
    };
    assert_eq!(err.to_string(), "invalid offset = 1e300: too large");
}
