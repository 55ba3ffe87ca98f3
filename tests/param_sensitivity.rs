//! `C = ∂P/∂θ` of the return map, θ = (γ, l, b, mh, m), against central
//! differences of independently built walkers (same PD reference, each
//! parameter perturbed), and `A`, `B` of the parameter pass against the
//! planner's analytic pass.

use stepwise::gait::Walker;
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::{
    CompassGait, ControlBounds, Controls, PARAM_NAMES, Params, Section,
};
use stepwise::return_map::ReturnMap;

fn walker() -> Walker {
    Walker::new(
        Params::default(),
        ControlBounds::default(),
        Settings::accurate(),
    )
    .unwrap()
}

/// A plant-like model: parameters `params`, the walker's PD reference.
fn model_with(w: &Walker, params: Params) -> CompassGait {
    CompassGait::new(params, ControlBounds::default())
        .unwrap()
        .with_reference(w.model().reference().clone())
}

fn next(w: &Walker, params: Params, x: &Section, u: &Controls) -> Section {
    let model = model_with(w, params);
    let map = ReturnMap::new(&model, Settings::accurate());
    map.step::<4, 4, 6>(x, u)
        .impact()
        .expect("a regular step")
        .x_next
}

/// Cases: the passive gait passive, and a controlled step off the gait.
fn cases(w: &Walker) -> [(Section, Controls); 2] {
    let x0 = w.gait().section;
    let x1 = Section::new(x0[0] + 0.01, x0[1] - 0.05, x0[2] + 0.1, 0.3);
    [
        (x0, Controls::zeros()),
        (x1, Controls::from([0.2, 0.4, 15.0, -8.0, 2.0, -1.0])),
    ]
}

#[test]
fn parameter_sensitivities_match_central_differences_for_every_parameter() {
    let w = walker();
    let params = *w.model().params();
    let theta = params.theta();
    for (x, u) in cases(&w) {
        let model = model_with(&w, params);
        let map = ReturnMap::new(&model, Settings::accurate());
        let (_, jac) = map.linearize_params::<4, 4, 6, 5>(&x, &u);
        let c = jac.expect("a regular step").c;
        for (j, name) in PARAM_NAMES.iter().enumerate() {
            let h = 1e-5 * theta[j].abs().max(0.05);
            let (mut tp, mut tm) = (theta, theta);
            tp[j] += h;
            tm[j] -= h;
            let num = (next(&w, params.with_theta(&tp), &x, &u)
                - next(&w, params.with_theta(&tm), &x, &u))
                / (2.0 * h);
            let err = (c.column(j) - num).amax();
            let scale = num.amax().max(1e-3);
            println!(
                "{name}: analytic {} numerical {}",
                c.column(j).transpose(),
                num.transpose()
            );
            assert!(
                err < 1e-6 * scale,
                "∂P/∂{name}: error {err:e} against scale {scale:e}"
            );
            // The column is not trivially zero where physics says it moves the step.
            assert!(num.amax() > 1e-3, "∂P/∂{name} should not vanish");
        }
    }
}

#[test]
fn the_parameter_pass_gives_the_same_a_and_b_as_the_planner_pass() {
    let w = walker();
    for (x, u) in cases(&w) {
        let (_, ab) = w.linearize(Linearizer::Analytic, &x, &u).unwrap();
        let ab = ab.unwrap();
        let (_, abc) = w.return_map().linearize_params::<4, 4, 6, 5>(&x, &u);
        let abc = abc.unwrap();
        assert!((ab.a - abc.a).amax() < 1e-12 * ab.a.amax());
        assert!((ab.b - abc.b).amax() < 1e-12 * ab.b.amax());
    }
}

/// The slope moves the guard: on a steeper ramp the swing toe meets the
/// ground later, so the step is longer — the sensitivity's foothold row is
/// positive (through the impact time and the projection together).
#[test]
fn a_steeper_ramp_lengthens_the_next_step() {
    let w = walker();
    let x = w.gait().section;
    let (_, jac) = w
        .return_map()
        .linearize_params::<4, 4, 6, 5>(&x, &Controls::zeros());
    let c = jac.unwrap().c;
    // p' − p = 2 l sin(x0 − γ) is the current step; x'[0] grows with γ.
    assert!(c[(0, 0)] > 0.0, "{c}");
}

/// Without the controls the walker feels no force that is not
/// proportional to its masses: scaling both masses leaves the passive step
/// unchanged, so `mh ∂P/∂mh + m ∂P/∂m = 0` (Euler's theorem for a function
/// homogeneous of degree 0) — and not once an impulse acts.
#[test]
fn the_passive_step_does_not_depend_on_the_mass_scale() {
    let w = walker();
    let p = *w.model().params();
    let [(x0, u0), (x1, u1)] = cases(&w);
    let (_, jac) = w.return_map().linearize_params::<4, 4, 6, 5>(&x0, &u0);
    let c = jac.unwrap().c;
    let euler = c.column(3) * p.mh + c.column(4) * p.m;
    assert!(euler.amax() < 1e-9 * c.column(3).amax() * p.mh, "{euler}");
    let (_, jac) = w.return_map().linearize_params::<4, 4, 6, 5>(&x1, &u1);
    let c = jac.unwrap().c;
    let euler = c.column(3) * p.mh + c.column(4) * p.m;
    assert!(euler.amax() > 1e-3, "{euler}");
}
