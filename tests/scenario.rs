//! Scenario files: the embedded ones build; bad ones are errors naming the
//! file, the line and the key.

use std::path::Path;
use stepwise::scenario::{Scenario, ScenarioError};

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_str(text, "bad.toml", Path::new("."))
}

fn message(text: &str) -> String {
    parse(text).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn embedded_default_and_paper_scenarios_build() {
    let d = Scenario::default_scenario().unwrap();
    assert_eq!(d.setup.settings.steps, 30);
    assert_eq!(d.setup.settings.horizon, 10);
    assert_eq!(d.setup.disturbances.pushes.len(), 1);
    assert!((d.setup.walker.model().params().slope - 3f64.to_radians()).abs() < 1e-15);
    let step = d.setup.walker.gait().step_length;
    // Bad patches lie on passive footholds (foothold n at n · step).
    for n in [4.0, 9.0, 14.0, 22.0] {
        assert!(
            stepwise::mpc::Ground::cost(&d.ground, n * step) > 2.9,
            "patch on passive foothold {n}"
        );
    }
    assert_eq!(
        stepwise::mpc::Ground::reveals(&d.ground).len(),
        1,
        "one late obstacle"
    );
    let p = Scenario::paper().unwrap();
    assert_eq!(p.setup.settings.horizon, 10);
    // The paper's experiment pins eq. 14; its default-planner twin does not.
    assert!(p.spec.local_model.is_some());
    let q = Scenario::paper_with_default_planner().unwrap();
    assert!(q.spec.local_model.is_none());
    assert_eq!(q.spec.terrain, p.spec.terrain);
}

#[test]
fn an_unknown_key_names_file_line_and_key() {
    let m = message("[walk]\nsteps = 5\nhorizn = 3\n");
    assert!(m.starts_with("bad.toml line 3: horizn"), "{m}");
    assert!(m.contains("unknown field"), "{m}");
    let m = message("seed = 1\nbogus = 2\n");
    assert!(m.starts_with("bad.toml line 2: bogus"), "{m}");
}

#[test]
fn a_wrong_type_names_the_line_and_key() {
    let m = message("[walk]\n\nhorizon = \"ten\"\n");
    assert!(m.starts_with("bad.toml line 3: horizon"), "{m}");
}

#[test]
fn horizon_zero_or_absurd_is_a_clear_error() {
    let m = message("[walk]\nsteps = 5\nhorizon = 0\n");
    assert_eq!(
        m,
        "bad.toml line 3: walk.horizon = 0: must be at least 1 step"
    );
    let m = message("[walk]\nhorizon = 5000\n");
    assert!(
        m.starts_with("bad.toml line 2: walk.horizon = 5000: exceeds the maximum of 1000"),
        "{m}"
    );
}

#[test]
fn out_of_range_values_name_their_key_and_line() {
    let m = message(
        "[[pushes]]\nstep = 1\ntime = 0.1\nimpulse = 1.0\n\n[[pushes]]\nstep = 2\ntime = -1.0\nimpulse = 1.0\n",
    );
    assert!(m.starts_with("bad.toml line 8: pushes[1].time = -1"), "{m}");
    let m = message("[model]\nslope = -0.1\n");
    assert!(m.starts_with("bad.toml line 2: model.slope = -0.1"), "{m}");
    let m = message("[cost]\nw_terrain = -1.0\n");
    assert!(m.starts_with("bad.toml line 2: cost.w_terrain = -1"), "{m}");
    let m = message("[walk]\nsteps = 0\n");
    assert!(m.starts_with("bad.toml line 2: walk.steps = 0"), "{m}");
}

#[test]
fn a_missing_terrain_file_is_a_clear_error() {
    let m = message("[terrain]\ncsv = \"no/such/terrain.csv\"\n");
    assert!(
        m.contains("terrain") && m.contains("no/such/terrain.csv"),
        "{m}"
    );
}

#[test]
fn a_missing_scenario_file_names_it() {
    let err = Scenario::load(Path::new("no/such/scenario.toml")).unwrap_err();
    assert!(
        err.to_string().starts_with("no/such/scenario.toml: "),
        "{err}"
    );
}

#[test]
fn plant_mismatch_and_noise_are_read() {
    let sc =
        parse("seed = 9\n[plant]\nmh = 10.5\n[noise]\nstd = [0.001, 0.0, 0.0, 0.0]\n").unwrap();
    assert_eq!(sc.setup.plant.model().params().mh, 10.5);
    assert_eq!(sc.setup.walker.model().params().mh, 10.0);
    assert_eq!(sc.setup.disturbances.noise.unwrap().seed, 9);
}

#[test]
fn viability_margins_are_range_checked_and_a_soft_margin_may_not_undercut_its_hard_one() {
    let m = message("[planner]\nstance_speed_margin = 3.0\n");
    assert!(
        m.starts_with("bad.toml line 2: planner.stance_speed_margin = 3"),
        "{m}"
    );
    let m = message("[planner]\nclearance_margin = 0.02\nclearance_soft_margin = 0.01\n");
    assert!(
        m.starts_with("bad.toml line 3: planner.clearance_soft_margin = 0.01")
            && m.contains("clearance_margin"),
        "{m}"
    );
    let m = message("[planner]\nviability_weight = -1\n");
    assert!(
        m.starts_with("bad.toml line 2: planner.viability_weight = -1"),
        "{m}"
    );
    let sc = parse("[planner]\nviability_weight = 0\nstance_speed_soft_margin = 0.5\n").unwrap();
    assert_eq!(sc.setup.settings.planner.viability_weight, 0.0);
    assert_eq!(sc.setup.settings.planner.stance_speed_soft_margin, 0.5);
}

#[test]
fn the_model_error_gain_is_read_and_range_checked() {
    let sc = parse("[walk]\nmodel_error_gain = 0.3\n").unwrap();
    assert_eq!(sc.setup.settings.model_error_gain, 0.3);
    let m = message("[walk]\nmodel_error_gain = 1.5\n");
    assert!(m.contains("model_error_gain"), "{m}");
}

#[test]
fn the_cold_search_budget_and_restarts_are_read_and_range_checked() {
    let sc = parse("[walk]\nsearch_budget = 500\nsearch_restarts = 0\n").unwrap();
    assert_eq!(
        (
            sc.setup.settings.search_budget,
            sc.setup.settings.search_restarts
        ),
        (500, 0)
    );
    for (text, key) in [
        ("[walk]\nsearch_budget = 0\n", "search_budget"),
        ("[walk]\nsearch_budget = 100001\n", "search_budget"),
        ("[walk]\nsearch_restarts = 11\n", "search_restarts"),
    ] {
        let m = message(text);
        assert!(m.contains(key), "{m}");
    }
}

#[test]
fn each_value_is_blamed_on_its_own_key_and_nothing_is_silently_dropped() {
    let m = message("[start]\nfirst_foothold = nan\n");
    assert!(
        m.starts_with("bad.toml line 2: start.first_foothold = NaN"),
        "{m}"
    );
    let m = message("[start]\noffset = [0.0, 0.0, 0.0, 0.1]\n");
    assert!(m.contains("expected 3 numbers, found 4"), "{m}");
    let m = message("[noise]\nstd = [0.0, 0.0, 0.0, 0.0, 0.1]\n");
    assert!(m.contains("expected 4 numbers, found 5"), "{m}");
    let m = message("walk = [1, 2]\n");
    assert!(
        m.starts_with("bad.toml line 1: walk: must be a table"),
        "{m}"
    );
    let m = message("[planner.integrator]\nrtol = -1.0\n");
    assert!(
        m.starts_with("bad.toml line 2: planner.integrator.rtol = -1"),
        "{m}"
    );
    let m = message("[bounds]\nkp_max = -5.0\n");
    assert!(m.starts_with("bad.toml line 2: bounds.kp_max = -5"), "{m}");
    let m = message("[[slips]]\nstep = 1\ndistance = 2.0\n");
    assert!(
        m.starts_with("bad.toml line 3: slips[0].distance = 2"),
        "{m}"
    );
}

#[test]
fn the_file_and_the_library_accept_the_same_values() {
    // Every table is the library's own settings type: a key the library has
    // is a key the file has, with the library's limit.
    let sc = parse("[solver]\nmu_factor = 2.0\n[solver.box_qp]\nmax_iterations = 50\n").unwrap();
    assert_eq!(sc.setup.settings.solver.mu_factor, 2.0);
    assert_eq!(sc.setup.settings.solver.box_qp.max_iterations, 50);
    let sc = parse("[walk]\nhorizon = 150\nsteps = 1\n").unwrap();
    assert_eq!(sc.setup.settings.horizon, 150);
    let max = stepwise::ilqr::MAX_HORIZON;
    let m = message(&format!("[walk]\nhorizon = {}\n", max + 1));
    assert!(m.contains("walk.horizon"), "{m}");
}

#[test]
fn a_bad_local_model_setting_names_its_line_and_key() {
    let m = message("seed = 1\n\n[local_model]\nmin_points = 100000\n");
    assert!(
        m.starts_with("bad.toml line 4: local_model.min_points = 100000"),
        "{m}"
    );
}
