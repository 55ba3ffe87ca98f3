//! Viability margins of a planned swing: their values on the passive gait,
//! read independently off a densely sampled accurate swing; their gradients
//! against central differences; and the penalty they drive.

use nalgebra::SVector;
use stepwise::ilqr::Dynamics;
use stepwise::integrate::Settings;
use stepwise::planner::{PlannerSettings, WalkerDynamics};
use stepwise::viability::{Margin, Margins};

mod common;

const SLOPE: f64 = 0.05235987755982988;

fn planner(settings: PlannerSettings) -> WalkerDynamics {
    let walker = common::walker(SLOPE, Settings::accurate());
    WalkerDynamics::new(&walker, &settings).unwrap()
}

fn passive() -> (SVector<f64, 4>, SVector<f64, 6>) {
    let walker = common::walker(SLOPE, Settings::accurate());
    (walker.gait().section, SVector::zeros())
}

/// A controlled step that moves both margins well off the passive values.
fn controlled() -> (SVector<f64, 4>, SVector<f64, 6>) {
    let (x, _) = passive();
    let u = SVector::<f64, 6>::from([0.3, 0.6, 4.0, -3.0, 0.5, 0.8]);
    (x, u)
}

#[test]
fn passive_gait_clears_mid_stance_and_passes_the_vertical_with_the_documented_margins() {
    let (x, u) = passive();
    let d = planner(PlannerSettings {
        integrator: Settings::accurate(),
        ..PlannerSettings::default()
    });
    let (_, m) = d.step_with_margins(&x, &u).unwrap();
    let (clearance, speed) = (m.clearance.unwrap().value, m.stance_speed.unwrap().value);

    // Independent reading of the events: the accurate swing sampled every
    // 0.1 ms, events by linear interpolation between samples.
    let walker = common::walker(SLOPE, Settings::accurate());
    let sim = stepwise::simulate::simulate(&walker, &x, &u, 1, 1e-4).unwrap();
    let samples: Vec<(f64, [f64; 4])> = sim
        .samples
        .iter()
        .map(|s| (s.t, [s.theta_st, s.theta_sw, s.dtheta_st, s.dtheta_sw]))
        .collect();
    let event = |e: &dyn Fn(&[f64; 4]) -> f64, v: &dyn Fn(&[f64; 4]) -> f64| {
        samples
            .windows(2)
            .find_map(|w| {
                let (e0, e1) = (e(&w[0].1), e(&w[1].1));
                (e0 < 0.0 && e1 >= 0.0).then(|| {
                    let s = e0 / (e0 - e1);
                    v(&w[0].1) * (1.0 - s) + v(&w[1].1) * s
                })
            })
            .unwrap()
    };
    let clearance_ref = event(&|q| SLOPE - q[1], &|q| SLOPE - q[0]);
    // The slowest forward rate of the stance leg before it passes the vertical.
    let speed_ref = samples
        .iter()
        .take_while(|(_, q)| q[0] < 0.0)
        .map(|(_, q)| q[2])
        .fold(f64::INFINITY, f64::min);
    assert!(
        (clearance - clearance_ref).abs() < 1e-6,
        "{clearance} vs {clearance_ref}"
    );
    assert!((speed - speed_ref).abs() < 1e-7, "{speed} vs {speed_ref}");
    // The values quoted in the docs.
    assert!((clearance - 0.0827).abs() < 1e-4 && (speed - 0.4170).abs() < 1e-4);
    // The passive gait is well inside both soft margins: no penalty.
    assert_eq!(d.penalty().value(&m), 0.0);
}

fn margin_values(m: &Margins) -> [f64; 2] {
    [m.clearance.unwrap().value, m.stance_speed.unwrap().value]
}

#[test]
fn margin_gradients_match_central_differences() {
    for integrator in [Settings::accurate(), Settings::fast()] {
        let d = planner(PlannerSettings {
            integrator,
            ..PlannerSettings::default()
        });
        for (x, u) in [passive(), controlled()] {
            let (_, _, m) = d.linearize_with_margins(&x, &u).unwrap();
            let analytic: [&Margin; 2] = [
                m.clearance.as_ref().unwrap(),
                m.stance_speed.as_ref().unwrap(),
            ];
            for j in 0..10 {
                let (mut xp, mut up, mut xm, mut um) = (x, u, x, u);
                let h = 1e-5;
                if j < 4 {
                    xp[j] += h;
                    xm[j] -= h;
                } else {
                    up[j - 4] += h;
                    um[j - 4] -= h;
                }
                let vp = margin_values(&d.step_with_margins(&xp, &up).unwrap().1);
                let vm = margin_values(&d.step_with_margins(&xm, &um).unwrap().1);
                for (k, a) in analytic.iter().enumerate() {
                    let fd = (vp[k] - vm[k]) / (2.0 * h);
                    let an = if j < 4 { a.m_x[j] } else { a.m_u[j - 4] };
                    let tol = 1e-5 * (1.0 + an.abs())
                        + if integrator == Settings::fast() {
                            1e-3
                        } else {
                            0.0
                        };
                    assert!(
                        (fd - an).abs() < tol,
                        "margin {k}, coordinate {j}: {an} vs {fd}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_penalty_grows_quadratically_into_the_soft_zone_and_its_expansion_is_consistent() {
    let d = planner(PlannerSettings {
        integrator: Settings::accurate(),
        // Soft zones that contain the controlled step's margins.
        clearance_soft_margin: 0.5,
        stance_speed_soft_margin: 1.5,
        ..PlannerSettings::default()
    });
    let (x, u) = controlled();
    let (_, value) = d.step_with_cost(&x, &u).unwrap();
    let (_, _, _, e) = d.linearize_with_cost(&x, &u).unwrap();
    assert!(value > 0.0);
    assert!((e.l - value).abs() < 1e-9 * value, "{} vs {value}", e.l);
    // The gradient of the penalty against central differences of its value.
    let h = 1e-5;
    for j in 0..6 {
        let (mut up, mut um) = (u, u);
        up[j] += h;
        um[j] -= h;
        let fd = (d.step_with_cost(&x, &up).unwrap().1 - d.step_with_cost(&x, &um).unwrap().1)
            / (2.0 * h);
        assert!(
            (fd - e.l_u[j]).abs() < 1e-5 * (1.0 + fd.abs()),
            "u{j}: {} vs {fd}",
            e.l_u[j]
        );
    }
    // Gauss–Newton curvature is positive semi-definite.
    assert!(e.l_uu.symmetric_eigenvalues().iter().all(|&v| v > -1e-12));
}

#[test]
fn soft_margins_below_their_hard_margins_are_rejected() {
    let walker = common::walker(SLOPE, Settings::fast());
    for bad in [
        PlannerSettings {
            clearance_soft_margin: 0.0,
            ..PlannerSettings::default()
        },
        PlannerSettings {
            stance_speed_soft_margin: 0.1,
            ..PlannerSettings::default()
        },
        PlannerSettings {
            viability_weight: -1.0,
            ..PlannerSettings::default()
        },
    ] {
        assert!(WalkerDynamics::new(&walker, &bad).is_err());
    }
}

fn paper_with_default_planner() -> stepwise::scenario::Scenario {
    stepwise::scenario::Scenario::paper_with_default_planner().unwrap()
}

#[test]
fn with_the_viability_penalty_the_paper_plan_converges_off_the_patch_and_clear_of_falls() {
    let sc = paper_with_default_planner();
    let plan = stepwise::mpc::open_loop_plan(&sc.setup, &sc.ground).unwrap();
    assert_eq!(plan.status, stepwise::ilqr::Status::Converged);
    let (xs, us) = (plan.states.last().unwrap(), plan.controls.last().unwrap());
    // The 4th foothold (stance toe of step 4 = xs[5][3]) leaves the patch.
    let centre = 2.1416;
    assert!((xs[5][3] - centre).abs() > 1.5 * 0.08, "{}", xs[5][3]);
    // Every planned step keeps its margins, with room to spare: noise or a
    // mismatched plant do not tip it over (hard margins 0.01 rad, 0.2 rad/s).
    let d = WalkerDynamics::new(&sc.setup.walker, &sc.setup.settings.planner).unwrap();
    for (x, u) in xs.iter().zip(us) {
        let (_, m) = d.step_with_margins(x, u).unwrap();
        assert!(m.clearance.unwrap().value > 0.03, "{m:?}");
        assert!(m.stance_speed.unwrap().value > 0.25, "{m:?}");
    }
}

#[test]
fn the_penalty_turns_the_search_away_from_the_hard_margins_before_the_line_search_must() {
    let with = paper_with_default_planner();
    let mut without = paper_with_default_planner();
    without.setup.settings.planner.viability_weight = 0.0;
    let rejected =
        |p: &stepwise::mpc::OpenLoopPlan| p.history.iter().filter(|h| h.step_size == 0.0).count();
    let p_with = stepwise::mpc::open_loop_plan(&with.setup, &with.ground).unwrap();
    let p_without = stepwise::mpc::open_loop_plan(&without.setup, &without.ground).unwrap();
    // Without it, whole line searches fail (every rollout crosses a hard
    // margin) and the plan ends at a higher cost; with it, none fails.
    assert_eq!(rejected(&p_with), 0);
    assert!(rejected(&p_without) >= 3, "{}", rejected(&p_without));
    let cost = |p: &stepwise::mpc::OpenLoopPlan| p.history.last().unwrap().cost;
    // 5.745 vs 5.919 with the PCHIP terrain interpolant (issue 12); the
    // natural spline gave a gap above 3 %.
    assert!(
        cost(&p_with) < 0.98 * cost(&p_without),
        "{} vs {}",
        cost(&p_with),
        cost(&p_without)
    );
}

#[test]
fn a_strike_between_the_samples_that_the_fast_integrator_steps_over_is_a_fall_for_the_planner() {
    // Recorded in a walk: the accurate plant strikes at mid-stance, the
    // planner's fast integrator steps over the brief dip of the witness and
    // the 16-sample check misses it; the located clearance (−0.004 rad) is
    // below its hard margin.
    let x = SVector::<f64, 4>::from([
        0.3047072523094622,
        1.4638629017726408,
        0.7252123704335037,
        3.3985222737052,
    ]);
    let u = SVector::<f64, 6>::from([
        0.008561557297913849,
        0.0,
        -0.01359911803774994,
        1.035818101810364,
        0.8490254185766709,
        2.893758116962191,
    ]);
    let plant = common::walker(SLOPE, Settings::accurate());
    assert!(
        plant
            .return_map()
            .step::<4, 4, 6>(&x, &u)
            .impact()
            .is_none()
    );
    let d = planner(PlannerSettings::default());
    assert!(d.step_with_margins(&x, &u).is_none());
    assert!(d.step(&x, &u).is_none());
}
