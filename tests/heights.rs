//! The compass gait on uneven ground (issue 13): zero heights are the flat
//! ramp; the touchdown, the lift and the foothold follow the real ground;
//! the four linearisers agree on rough ground; energy and momentum behave;
//! a scuffed toe is a fall.

mod common;

use common::walker;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use std::path::Path;
use stepwise::gait::Walker;
use stepwise::hybrid::{FallReason, HybridModel};
use stepwise::integrate::{Settings, StepRecord};
use stepwise::linearize::{Linearizer, relative_disagreement};
use stepwise::models::compass_gait::{CompassGait, Controls, Params, Section, State};
use stepwise::return_map::{Jacobians, StepOutcome};
use stepwise::terrain::{Heights, HeightsSpec};

fn tight() -> Settings {
    Settings {
        rtol: 1e-13,
        atol: 1e-13,
        ..Settings::accurate()
    }
}

fn heights(toml_text: &str, extent: (f64, f64)) -> Heights {
    let spec: HeightsSpec = toml::from_str(toml_text).expect("heights spec");
    spec.build(Path::new("."), extent).expect("heights")
}

fn rough(seed: u64, std: f64) -> Heights {
    heights(
        &format!(
            "[[features]]\nkind = \"random\"\nseed = {seed}\nstd = {std}\ncorrelation = 0.3\nstart = -1.0\nend = 6.0\n"
        ),
        (-2.0, 8.0),
    )
}

fn jacobians(w: &Walker, method: Linearizer, x: &Section, u: &Controls) -> Option<Jacobians<4, 6>> {
    w.linearize(method, x, u).unwrap().1
}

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

/// World position of the ground point at ramp position `s` (x forward and
/// downhill, y up; the origin is the ramp point s = 0).
fn ground_point(model: &CompassGait, s: f64) -> [f64; 2] {
    let g = model.params().slope;
    let h = model.heights().map_or(0.0, |h| h.height(s));
    [s * g.cos() + h * g.sin(), -s * g.sin() + h * g.cos()]
}

fn cases() -> Vec<(Section, Controls)> {
    let w = walker(Params::default().slope, Settings::accurate());
    let x0 = w.gait().section;
    vec![
        (x0, Controls::zeros()),
        (
            x0 + Section::new(0.01, -0.05, 0.1, 0.7),
            Controls::from([0.2, 0.1, 8.0, -5.0, 1.0, -0.5]),
        ),
        (
            x0 + Section::new(-0.01, 0.05, -0.05, 2.3),
            Controls::from([0.0, 0.3, -2.0, 3.0, -0.5, 0.4]),
        ),
    ]
}

#[test]
fn zero_heights_reproduce_the_flat_ramp_to_1e_14() {
    // Through the heights code path (lift by Newton, guard with the chord
    // slope, stance from the toe offset) with h ≡ 0: every outcome and all
    // four linearisers' Jacobians are the flat code path's. They come out
    // bit for bit (D = 0 and the same operations), more than the 1e-14 asked.
    let flat = walker(Params::default().slope, Settings::accurate());
    let zero = flat.with_heights(Some(Heights::flat(-10.0, 50.0).unwrap()));
    let mut impacts = 0;
    for (x, u) in cases() {
        let a = flat.step(&x, &u).unwrap();
        let b = zero.step(&x, &u).unwrap();
        assert_eq!(a, b);
        let Some(step) = a.impact() else { continue };
        impacts += 1;
        let q = zero.model().lift(&x);
        assert!((q - flat.model().lift(&x)).amax() <= 1e-14);
        assert!(
            (zero.model().step_length(&step.q_minus) - flat.model().step_length(&step.q_minus))
                .abs()
                <= 1e-14
        );
        for method in Linearizer::ALL {
            let ja = jacobians(&flat, method, &x, &u).unwrap();
            let jb = jacobians(&zero, method, &x, &u).unwrap();
            let d = relative_disagreement(&ja, &jb);
            assert!(d <= 1e-14, "{}: {d:e}", method.name());
        }
    }
    assert!(impacts >= 3);
}

#[test]
fn the_lift_puts_the_swing_toe_on_the_real_ground() {
    let w = walker(Params::default().slope, tight()).with_heights(Some(rough(3, 0.01)));
    let model = w.model();
    for (x, _) in cases() {
        let q = model.lift(&x);
        // World positions from the angles alone (not the ramp-frame offsets).
        let stance = ground_point(model, x[3]);
        let toe = model.swing_toe(&q);
        let toe = [stance[0] + toe[0], stance[1] + toe[1]];
        let s_toe = x[3] + model.step_length(&q);
        let ground = ground_point(model, s_toe);
        assert!(
            (toe[0] - ground[0]).abs() < 1e-12 && (toe[1] - ground[1]).abs() < 1e-12,
            "{toe:?} vs {ground:?}"
        );
        // The ground really is uneven there.
        assert!(model.heights().unwrap().height(s_toe).abs() > 1e-4);
    }
}

#[test]
fn lift_projection_and_stance_jacobians_on_rough_ground_match_central_differences() {
    let w = walker(Params::default().slope, tight()).with_heights(Some(rough(5, 0.01)));
    let model = w.model();
    for (x, _) in cases() {
        let num = numerical_jacobian(|x| model.lift(x), &x, 1e-6);
        // 1e-7: the central differences straddle knots of the PCHIP, where
        // h″ jumps (an O(step) error of theirs, not of the Jacobian).
        assert!(
            (model.lift_jacobian(&x) - num).amax() < 1e-7,
            "{:e}",
            (model.lift_jacobian(&x) - num).amax()
        );
        let q_next = State::new(0.3, -0.2, 1.1, -0.4);
        let (d_q, d_x) = model.project_jacobians(&q_next, &x);
        assert!((d_q - numerical_jacobian(|q| model.project(q, &x), &q_next, 1e-6)).amax() < 1e-7);
        let num_x = numerical_jacobian(|x| model.project(&q_next, x), &x, 1e-6);
        assert!((d_x - num_x).amax() < 1e-7, "{:e}", (d_x - num_x).amax());
        let stance = numerical_jacobian(
            |x| SVector::<f64, 1>::new(model.stance_foothold(x)),
            &x,
            1e-6,
        );
        assert!((model.stance_foothold_gradient(&x).transpose() - stance).amax() < 1e-7);
        // The heights enter: the foothold row differs from the flat ramp's.
        let flat = walker(Params::default().slope, tight());
        let (_, flat_x) = flat.model().project_jacobians(&q_next, &x);
        assert!((flat_x - d_x).amax() > 1e-4);
    }
}

#[test]
fn the_four_linearisers_agree_on_stairs_and_on_a_slope_change() {
    for profile in [
        "[[features]]\nkind = \"stairs\"\nstart = 0.95\nrise = -0.03\nrun = 1.6\n",
        "[[features]]\nkind = \"slope_change\"\nat = 0.6\nslope = 0.04\nblend = 0.4\n",
    ] {
        let w = walker(Params::default().slope, Settings::accurate())
            .with_heights(Some(heights(profile, (-2.0, 8.0))));
        let x = w.gait().section;
        let u = Controls::from([0.1, 0.1, 3.0, -2.0, 0.5, -0.3]);
        let analytic = jacobians(&w, Linearizer::Analytic, &x, &u).unwrap();
        let dual = jacobians(&w, Linearizer::Dual, &x, &u).unwrap();
        let central = jacobians(&w, Linearizer::CentralDifference, &x, &u).unwrap();
        let forward = jacobians(&w, Linearizer::ForwardDifference, &x, &u).unwrap();
        assert!(
            relative_disagreement(&analytic, &dual) <= 1e-9,
            "dual {:e}",
            relative_disagreement(&analytic, &dual)
        );
        assert!(
            relative_disagreement(&analytic, &central) <= 1e-6,
            "central {:e}",
            relative_disagreement(&analytic, &central)
        );
        assert!(
            relative_disagreement(&analytic, &forward) <= 1e-4,
            "forward {:e}",
            relative_disagreement(&analytic, &forward)
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    /// Random rough profiles (1–2 cm, 0.3 m): the analytic Jacobian with h
    /// and h′ at the touchdown matches the dual and the central ones, away
    /// from the legs-together touchdown where the witness switches branch.
    #[test]
    fn linearisers_agree_on_random_rough_ground(
        seed in 0u64..1000, std in 0.005..0.02f64, p in 0.0..4.0f64,
        d0 in -0.01..0.01f64, d1 in -0.05..0.05f64,
        i1 in 0.0..0.3f64, i2 in 0.0..0.3f64, kp1 in -5.0..5.0f64, kd2 in -1.0..1.0f64,
    ) {
        let w = walker(Params::default().slope, Settings::accurate()).with_heights(Some(rough(seed, std)));
        let x = w.gait().section + Section::new(d0, d1, 0.0, p);
        let u = Controls::from([i1, i2, kp1, 0.0, 0.0, kd2]);
        let (outcome, analytic) = w.linearize(Linearizer::Analytic, &x, &u).unwrap();
        prop_assume!(analytic.is_some());
        let q_minus = outcome.impact().unwrap().q_minus;
        prop_assume!((q_minus[0] - q_minus[1]).abs() > 0.05);
        let analytic = analytic.unwrap();
        let dual = jacobians(&w, Linearizer::Dual, &x, &u).unwrap();
        let central = jacobians(&w, Linearizer::CentralDifference, &x, &u);
        prop_assume!(central.is_some());
        let central = central.unwrap();
        prop_assert!(relative_disagreement(&analytic, &dual) <= 1e-9, "dual {:e}", relative_disagreement(&analytic, &dual));
        // Central differences straddle knots of the PCHIP where h″ jumps
        // (every 2.5 mm; on 0.3 m rough ground the jumps are of the order of
        // h″ itself): their error is O(step · jump), up to ~1e-4 here. The
        // exact twin is the dual pass (1e-9 above); on smooth profiles the
        // central one agrees to 1e-6 (`the_four_linearisers_agree_on_stairs…`).
        prop_assert!(relative_disagreement(&analytic, &central) <= 3e-4, "central {:e}", relative_disagreement(&analytic, &central));
    }
}

#[test]
fn energy_is_conserved_in_a_passive_swing_over_rough_ground() {
    let w = walker(Params::default().slope, tight()).with_heights(Some(rough(11, 0.01)));
    let model = w.model();
    let x = w.gait().section + Section::new(0.0, 0.0, 0.0, 0.9);
    let stance = model.stance_foothold(&x);
    assert!(model.heights().unwrap().height(stance).abs() > 1e-3);
    let mut energies = Vec::new();
    let mut record = |r: &StepRecord<State>| energies.push(model.energy(&r.y1, stance));
    let outcome = w
        .return_map()
        .step_observed(&x, &Controls::zeros(), Some(&mut record));
    let step = *outcome.impact().expect("a touchdown");
    let e0 = model.energy(&step.q_plus, stance);
    let drift = energies.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max) / e0.abs();
    assert!(energies.len() > 20);
    assert!(drift <= 1e-9, "relative energy drift {drift:e}");
    // Just before the touchdown: the same configuration's energy from the
    // landing foot's height is the same number (contact on the real ground).
    let next = step.x_next;
    let landing = model.stance_foothold(&next);
    let q_next = model.lift(&next);
    assert!((q_next - step.q_minus).amax() < 1e-9);
    let e_swing_foot = {
        // Potential of the same masses computed from the landing toe:
        // swap the legs' roles (the impact map's relabelling), velocities 0.
        let swapped = State::new(step.q_minus[1], step.q_minus[0], 0.0, 0.0);
        model.potential_energy(&swapped, landing)
    };
    let e_stance_foot = model.potential_energy(
        &State::new(step.q_minus[0], step.q_minus[1], 0.0, 0.0),
        stance,
    );
    assert!(
        (e_swing_foot - e_stance_foot).abs() < 1e-9 * e_stance_foot.abs(),
        "{e_swing_foot} vs {e_stance_foot}"
    );
}

#[test]
fn the_plastic_strike_at_a_height_step_conserves_momentum_about_the_contact() {
    let w = walker(Params::default().slope, tight()).with_heights(Some(heights(
        "[[features]]\nkind = \"stairs\"\nstart = 0.95\nrise = -0.03\nrun = 1.6\ncount = 1\n",
        (-2.0, 8.0),
    )));
    let model = w.model();
    let x = w.gait().section;
    let step = *w
        .step(&x, &Controls::zeros())
        .unwrap()
        .impact()
        .expect("a touchdown");
    // The landing toe is on the lower tread.
    let landing = step.x_next[3] + model.step_length(&step.q_minus);
    assert!(
        (model.heights().unwrap().height(landing) + 0.03).abs() < 1e-9,
        "landed at {landing}"
    );
    let q_minus = step.q_minus;
    assert!((q_minus[1] - (2.0 * model.params().slope - q_minus[0])).abs() > 1e-3);
    let q_plus = model.reset(&q_minus, &Controls::zeros());
    let toe = model.swing_toe(&q_minus);
    let before = model.angular_momentum_about(&q_minus, toe);
    let after = model.angular_momentum_about(&q_plus, [0.0, 0.0]);
    assert!(
        (before - after).abs() < 1e-12 * before.abs(),
        "{before} vs {after}"
    );
    assert!(model.kinetic_energy(&q_plus) < model.kinetic_energy(&q_minus));
}

#[test]
fn a_step_down_gains_the_potential_energy_of_the_drop() {
    // The same passive swing from the same state: on a 3 cm step down the
    // walker swings on until its toe meets the lower tread; energy is
    // conserved, so the kinetic energy at touchdown exceeds the flat
    // touchdown's by the potential the masses lost in between.
    let drop = 0.03;
    let flat = walker(Params::default().slope, tight());
    let stairs = flat.with_heights(Some(heights(
        &format!(
            "[[features]]\nkind = \"stairs\"\nstart = 0.95\nrise = -{drop}\nrun = 1.6\ncount = 1\n"
        ),
        (-2.0, 8.0),
    )));
    let x = flat.gait().section;
    let a = *flat.step(&x, &Controls::zeros()).unwrap().impact().unwrap();
    let b = *stairs
        .step(&x, &Controls::zeros())
        .unwrap()
        .impact()
        .unwrap();
    let p = stairs.model().stance_foothold(&x);
    let (ma, mb) = (flat.model(), stairs.model());
    let gained = mb.kinetic_energy(&b.q_minus) - ma.kinetic_energy(&a.q_minus);
    let lost = ma.potential_energy(&a.q_minus, p) - mb.potential_energy(&b.q_minus, p);
    assert!(
        gained > 0.0 && (gained - lost).abs() < 1e-8 * gained,
        "{gained} vs {lost}"
    );
    // The drop of the landing toe is the riser (normal to the ramp), and the
    // swing lasts longer.
    let toe_a = ma.toe_offset(&a.q_minus).1;
    let toe_b = mb.toe_offset(&b.q_minus).1;
    assert!((toe_a - toe_b - drop).abs() < 1e-9, "{toe_a} {toe_b}");
    assert!(b.time > a.time);
}

#[test]
fn toe_scuffing_a_bump_is_a_fall() {
    let flat = walker(Params::default().slope, tight());
    let x = flat.gait().section;
    let stance = flat.model().stance_foothold(&x);
    let landing = stance + flat.gait().step_length;
    // A 2 cm bump 30 % of the way to where the toe would land: the toe,
    // just past the stance foot and still rising, runs into its flank.
    let bump = stance + 0.3 * (landing - stance);
    let w = flat.with_heights(Some(heights(
        &format!("[[features]]\nkind = \"bump\"\ncenter = {bump}\nwidth = 0.03\nheight = 0.02\n"),
        (-2.0, 8.0),
    )));
    match w.step(&x, &Controls::zeros()).unwrap() {
        StepOutcome::Fell { reason, .. } => assert_eq!(reason, FallReason::ToeScuffed),
        other => panic!("expected a scuff, got {}", other.label()),
    }
    // The same bump beyond the landing point is walked over.
    let w = flat.with_heights(Some(heights(
        &format!(
            "[[features]]\nkind = \"bump\"\ncenter = {}\nwidth = 0.03\nheight = 0.02\n",
            landing + 0.5
        ),
        (-2.0, 8.0),
    )));
    assert!(w.step(&x, &Controls::zeros()).unwrap().impact().is_some());
}

#[test]
fn a_toe_meeting_a_riser_up_is_a_fall() {
    // A 3 cm riser 30 % of the way to the flat landing point: the toe,
    // low and moving forward after the legs pass, meets its face. (Placed
    // near the landing point instead, the toe — coming down and back, as the
    // passive swing leg does at touchdown — lands on its tread.)
    let flat = walker(Params::default().slope, tight());
    let x = flat.gait().section;
    let stance = flat.model().stance_foothold(&x);
    let landing = stance + flat.gait().step_length;
    let riser = stance + 0.3 * (landing - stance);
    let w = flat.with_heights(Some(heights(
        &format!(
            "[[features]]\nkind = \"stairs\"\nstart = {riser}\nrise = 0.03\nrun = 1.6\ncount = 1\n"
        ),
        (-2.0, 8.0),
    )));
    match w.step(&x, &Controls::zeros()).unwrap() {
        StepOutcome::Fell { reason, .. } => assert_eq!(reason, FallReason::ToeScuffed),
        other => panic!("expected a scuff, got {}", other.label()),
    }
    let w = flat.with_heights(Some(heights(
        &format!(
            "[[features]]\nkind = \"stairs\"\nstart = {}\nrise = 0.03\nrun = 1.6\ncount = 1\n",
            landing - 0.1
        ),
        (-2.0, 8.0),
    )));
    let step = *w
        .step(&x, &Controls::zeros())
        .unwrap()
        .impact()
        .expect("onto the tread");
    let landed = stance + w.model().toe_offset(&step.q_minus).0;
    assert!((w.model().heights().unwrap().height(landed) - 0.03).abs() < 1e-9);
}

// ---------------------------------------------------------------------------
// Scenarios, the walk and the command line on uneven ground.

fn scenario(name: &str) -> stepwise::scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"));
    stepwise::scenario::Scenario::load(&path).expect("scenario")
}

#[test]
fn the_plant_and_the_planner_walk_the_scenarios_heights() {
    let sc = scenario("stairs_down");
    let truth = sc
        .setup
        .plant
        .model()
        .heights()
        .expect("plant on the stairs");
    assert!((truth.height(1.85)).abs() < 1e-12 && (truth.height(1.95) + 0.03).abs() < 1e-12);
    assert!((truth.height(3.6) + 0.06).abs() < 1e-12);
    assert_eq!(sc.setup.walker.model().heights(), Some(truth));
    // The flat scenarios stay on the nominal ramp.
    let flat = stepwise::scenario::Scenario::default_scenario().expect("default");
    assert!(flat.setup.plant.model().heights().is_none());
}

#[test]
fn a_bad_heights_table_is_an_error_naming_the_key_and_value() {
    let text = "[terrain.grid]\nstart = 0.0\nend = 5.0\nspacing = 0.01\n\n[[terrain.heights.features]]\nkind = \"stairs\"\nstart = 1.0\nrise = -0.03\nrun = -1.0\n";
    let err = stepwise::scenario::Scenario::from_str(text, "bad.toml", Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad.toml") && err.contains("heights.features[0].run") && err.contains("-1"),
        "{err}"
    );
}

/// Steps walked before the fall (all of them if none).
fn steps_walked(sc: &stepwise::scenario::Scenario, kind: &stepwise::mpc::ControllerKind) -> usize {
    use stepwise::mpc::{WalkOutcome, walk};
    let w = walk(&sc.setup, &sc.ground, kind, &mut |_| {}).expect("walk");
    match w.outcome {
        WalkOutcome::Completed { steps } => steps,
        WalkOutcome::Fell { step, .. } => step,
    }
}

#[test]
fn the_unified_controller_walks_30_steps_down_the_stairs_and_over_rough_ground() {
    use stepwise::mpc::ControllerKind;
    // Measured (EXPERIMENTS.md, "Uneven ground"): passive falls at step 4
    // (stairs) and 5 (rough ground); unified walks all 30 of both.
    for name in ["stairs_down", "rough_ground"] {
        let sc = scenario(name);
        assert!(
            steps_walked(&sc, &ControllerKind::Passive) < 10,
            "{name}: passive"
        );
        assert_eq!(
            steps_walked(&sc, &ControllerKind::Unified),
            30,
            "{name}: unified"
        );
    }
}

#[test]
fn cli_generate_writes_the_heights_and_show_draws_them() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("stairs.toml");
    std::fs::write(
        &spec,
        "[grid]\nstart = 0.0\nend = 4.0\nspacing = 0.01\n\n[heights]\nspacing = 0.005\n\n[[heights.features]]\nkind = \"stairs\"\nstart = 1.0\nrise = -0.03\nrun = 1.0\n",
    )
    .unwrap();
    let (cost, hts) = (dir.path().join("cost.csv"), dir.path().join("heights.csv"));
    let (code, out, err) = common::stepwise(&[
        "terrain",
        "generate",
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        cost.to_str().unwrap(),
        "--heights-out",
        hts.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("801 height points"), "{out}");
    let h = Heights::from_csv_path(&hts).unwrap();
    assert_eq!(h.len(), 801);
    assert!((h.height(3.5) + 0.09).abs() < 1e-12);
    let fig = dir.path().join("fig.svg");
    let (code, out, err) = common::stepwise(&[
        "terrain",
        "show",
        "--map",
        spec.to_str().unwrap(),
        "--footholds",
        "0.5,1.5",
        "--out",
        fig.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("801 height points"), "{out}");
    let svg = std::fs::read_to_string(&fig).unwrap();
    assert!(svg.contains("height h [cm]") && svg.contains("ground height h(s)"));
    // A spec without [heights] cannot write them.
    std::fs::write(&spec, "[grid]\nstart = 0.0\nend = 4.0\nspacing = 0.01\n").unwrap();
    let (code, _, err) = common::stepwise(&[
        "terrain",
        "generate",
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        cost.to_str().unwrap(),
        "--heights-out",
        hts.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--heights-out") && err.contains("no [heights]"),
        "{err}"
    );
}
