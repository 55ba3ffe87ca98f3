//! Scenario input the audit of inputs no one had tried found mishandled: a
//! value the user gave keeps its meaning, the others keep their documented
//! defaults, nothing given is dropped without a word, and every error names
//! the key (and line) that is really at fault.

use std::path::Path;
use stepwise::integrate::Settings;
use stepwise::mpc::{ControllerKind, EventKind, walk};
use stepwise::scenario::{Scenario, ScenarioError};

fn build(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_str(text, "in.toml", Path::new("."))
}

fn message(text: &str) -> String {
    build(text).map(|_| ()).unwrap_err().to_string()
}

/// A scenario in a fresh folder with the CSV files `files` beside it.
fn message_with_files(text: &str, files: &[(&str, &str)]) -> String {
    let dir = tempfile::tempdir().unwrap();
    for (name, body) in files {
        std::fs::write(dir.path().join(name), body).unwrap();
    }
    Scenario::from_str(text, "in.toml", dir.path())
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

#[test]
fn a_partial_planner_integrator_table_keeps_the_fast_preset_for_the_keys_it_leaves_out() {
    let sc = build("[planner.integrator]\nmax_steps = 100000\n").unwrap();
    assert_eq!(sc.spec.planner.integrator, Settings::fast());
    let sc = build("[planner.integrator]\nrtol = 1e-8\n").unwrap();
    assert_eq!(
        sc.spec.planner.integrator,
        Settings {
            rtol: 1e-8,
            ..Settings::fast()
        }
    );
    let sc = build("[planner]\nintegrator = { method = \"dopri5\" }\n").unwrap();
    assert_eq!(sc.spec.planner.integrator.atol, Settings::fast().atol);
}

#[test]
fn a_partial_plant_integrator_table_keeps_the_accurate_preset_for_the_keys_it_leaves_out() {
    let sc = build("[plant.integrator]\nh_max = 0.05\n").unwrap();
    assert_eq!(
        sc.spec.plant.integrator,
        Some(Settings {
            h_max: 0.05,
            ..Settings::accurate()
        })
    );
}

#[test]
fn an_integrator_tolerance_above_a_tenth_is_an_error_naming_the_key() {
    let e = message("[plant]\nintegrator = { rtol = 0.5, atol = 0.5 }\n");
    assert!(e.contains("plant.integrator.rtol = 0.5"), "{e}");
    let e = message("[planner.integrator]\natol = 0.2\n");
    assert!(e.contains("planner.integrator.atol = 0.2"), "{e}");
}

#[test]
fn an_integrator_step_too_small_to_finish_a_step_names_h_max_and_its_table() {
    let e = message("[planner.integrator]\nh_max = 1e-9\n");
    assert!(
        e.starts_with("in.toml line 2: planner.integrator.h_max = 1e-9") && e.contains("max_steps"),
        "{e}"
    );
}

#[test]
fn ground_the_passive_step_cannot_cross_is_named_as_the_cause_not_an_integrator_key() {
    let e = message_with_files(
        "[terrain.heights]\ncsv = \"h.csv\"\n",
        &[("h.csv", "s,height\n0,0\n20,1e6\n")],
    );
    assert!(
        e.contains("terrain.heights") && e.contains("does not complete on this ground"),
        "{e}"
    );
    assert!(!e.contains("max_steps"), "{e}");
}

#[test]
fn a_robust_key_out_of_range_is_named_once_with_its_line() {
    let e = message("[walk]\nsteps = 3\n[robust]\ndepth = 100\n");
    assert!(e.starts_with("in.toml line 4: robust.depth = 100"), "{e}");
}

#[test]
fn a_bad_paper_model_psi_is_named_by_its_full_path_and_line() {
    let e = message("[local_model]\nmodel = { kind = \"paper_eq14\", psi = -1 }\n");
    assert!(
        e.starts_with("in.toml line 2: local_model.model.psi = -1"),
        "{e}"
    );
}

#[test]
fn a_table_given_twice_is_named() {
    let e = message("[walk]\nsteps = 3\n[walk]\nhorizon = 4\n");
    assert!(
        e.contains("line 3") && e.contains("[walk] is given twice"),
        "{e}"
    );
}

#[test]
fn two_pushes_at_one_step_are_an_error_not_one_dropped() {
    let e = message(
        "[[pushes]]\nstep = 2\ntime = 0.1\nimpulse = 1.0\n[[pushes]]\nstep = 2\ntime = 0.3\nimpulse = -1.0\n",
    );
    assert!(
        e.contains("pushes[1].step = 2") && e.contains("pushes[0]"),
        "{e}"
    );
}

#[test]
fn a_heights_csv_is_described_as_heights() {
    let text = "[terrain.heights]\ncsv = \"h.csv\"\n";
    let e = message_with_files(text, &[("h.csv", "s,height\n5,0.01\n5,0.02\n")]);
    assert!(e.contains("with height 0.01") && !e.contains("cost"), "{e}");
    let e = message_with_files(text, &[("h.csv", "s,height\n")]);
    assert!(e.contains("the height profile has no points"), "{e}");
}

#[test]
fn a_cost_feature_or_update_narrower_than_the_grid_spacing_is_an_error_naming_both() {
    let e = message(
        "[[terrain.features]]\nkind = \"gaussian\"\ncenter = 3.2\nwidth = 0.001\nheight = 3.0\n",
    );
    assert!(
        e.contains("features[0].width = 0.001 m is narrower than grid.spacing = 0.01 m"),
        "{e}"
    );
    let e = message(
        "[[terrain.updates]]\nstep = 2\nfeature = { kind = \"no_go\", start = 3.0, end = 3.004 }\n",
    );
    assert!(
        e.contains("updates[0].feature.end - start = 0.004") && e.contains("0.01 m"),
        "{e}"
    );
}

#[test]
fn a_height_feature_the_grid_cannot_resolve_or_cuts_off_is_an_error() {
    let stairs =
        "[[terrain.heights.features]]\nkind = \"stairs\"\nstart = 1.0\nrise = 0.01\nrun = 1.5\n";
    let e = message(&format!("[terrain.heights]\nspacing = 0.5\n{stairs}"));
    assert!(
        e.contains("heights.features[0].riser = 0.01 m is narrower than heights.spacing = 0.5 m"),
        "{e}"
    );
    let e = message(&format!(
        "[terrain.heights]\nstart = 5.0\nend = 6.0\n{stairs}"
    ));
    assert!(
        e.contains("heights.features[0]: start = 1") && e.contains("before heights.start"),
        "{e}"
    );
}

#[test]
fn a_push_or_slip_after_the_last_step_is_logged_as_missed() {
    let sc = build(
        "[walk]\nsteps = 2\n[[pushes]]\nstep = 5\ntime = 0.1\nimpulse = 1.0\n[[slips]]\nstep = 2\ndistance = 0.01\n",
    )
    .unwrap();
    let kind = ControllerKind::from_name("passive", sc.footholds_first).unwrap();
    let w = walk(&sc.setup, &sc.ground, &kind, &mut |_| {}).unwrap();
    let missed: Vec<(EventKind, usize)> = w
        .events
        .iter()
        .filter(|e| e.kind.missed())
        .map(|e| (e.kind, e.step))
        .collect();
    assert_eq!(
        missed,
        [(EventKind::PushMissed, 5), (EventKind::SlipMissed, 2)]
    );
    assert!(
        w.events
            .iter()
            .any(|e| e.label.contains("the walk has 2 steps"))
    );
}
