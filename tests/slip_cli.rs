//! `--model slip` on the command line: the stable JSON keys, the
//! physics they report, one-line errors naming the flag, and the closed
//! loop of `walk` and `plan`.

mod common;
use common::stepwise;

fn json(args: &[&str]) -> serde_json::Value {
    let (code, stdout, stderr) = stepwise(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    serde_json::from_str(&stdout).expect("JSON on stdout")
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().expect("number")
}

#[test]
fn the_fixed_point_is_an_apex_with_one_unit_eigenvalue_and_one_inside_the_circle() {
    let v = json(&[
        "fixed-point",
        "--model",
        "slip",
        "--touchdown-angle",
        "0.6",
        "--energy",
        "2.1",
        "--json",
    ]);
    for key in ["x_apex", "period", "step_length", "eigenvalues"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    let (z, x_dot) = (f(&v["x_apex"][0]), f(&v["x_apex"][1]));
    // The apex carries the whole energy E = m g z + ½ m ẋ² = 2.1 m g r0.
    assert!(
        (9.81 * z + 0.5 * x_dot * x_dot - 2.1 * 9.81).abs() < 1e-9,
        "{v}"
    );
    let lambda: Vec<f64> = (0..2)
        .map(|i| f(&v["eigenvalues"][i][0]).hypot(f(&v["eigenvalues"][i][1])))
        .collect();
    assert!(
        (lambda[0] - 1.0).abs() < 1e-8,
        "energy eigenvalue {lambda:?}"
    );
    assert!(lambda[1] < 1.0, "stable: {lambda:?}");
    // One apex-to-apex step covers the step length at the mean speed.
    assert!(f(&v["step_length"]) > 0.0 && f(&v["period"]) > 0.0);
}

#[test]
fn a_step_from_the_fixed_point_returns_to_it_and_omitted_controls_are_neutral() {
    let fp = json(&["fixed-point", "--model", "slip", "--json"]);
    let state = format!("{},{}", fp["x_apex"][0], fp["x_apex"][1]);
    let v = json(&[
        "step",
        "--model",
        "slip",
        "--state",
        &state,
        "--controls",
        "0.6",
        "--json",
    ]);
    for key in ["x_next", "step_length", "foothold", "time", "outcome"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["outcome"], "impact");
    for i in 0..2 {
        assert!(
            (f(&v["x_next"][i]) - f(&fp["x_apex"][i])).abs() < 1e-8,
            "{v} vs {fp}"
        );
    }
    assert!((f(&v["step_length"]) - f(&fp["step_length"])).abs() < 1e-8);
    assert!((f(&v["time"]) - f(&fp["period"])).abs() < 1e-8);
    // The foothold lies between the two apexes.
    assert!(f(&v["foothold"]) > 0.0 && f(&v["foothold"]) < f(&v["step_length"]));
    let explicit = json(&[
        "step",
        "--model",
        "slip",
        "--state",
        &state,
        "--controls",
        "0.6,0",
        "--json",
    ]);
    assert_eq!(v, explicit);
}

#[test]
fn an_apex_too_low_to_place_the_leg_is_a_fall_with_exit_code_0() {
    let v = json(&["step", "--model", "slip", "--state", "0.5,5", "--json"]);
    assert!(v["outcome"].as_str().unwrap().starts_with("fell"), "{v}");
    assert!(v["x_next"].is_null() && v["foothold"].is_null());
}

#[test]
fn the_four_linearisers_agree_and_are_timed_in_one_run() {
    let v = json(&["linearize", "--model", "slip", "--method", "all", "--json"]);
    for m in ["analytic", "forward", "central", "dual"] {
        assert_eq!(v[m]["A"].as_array().unwrap().len(), 4);
        assert_eq!(v[m]["B"][0].as_array().unwrap().len(), 2);
    }
    assert!(f(&v["disagreement_vs_analytic"]["dual"]) < 1e-10, "{v}");
    assert!(f(&v["max_disagreement"]) < 1e-5, "{v}");
    let v = json(&[
        "linearize",
        "--model",
        "slip",
        "--bench",
        "--repeat",
        "3",
        "--fast",
        "--json",
    ]);
    assert_eq!(v["timings"]["methods"].as_array().unwrap().len(), 4);
}

#[test]
fn the_default_slip_walk_crosses_the_patches_and_survives_the_push() {
    let dir = std::env::temp_dir().join(format!("stepwise-slip-walk-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    let (code, stdout, stderr) = stepwise(&["walk", "--model", "slip", "--quiet", "--out", out]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("no fall"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["fell_at"].is_null(), "{summary}");
    assert_eq!(summary["steps"], 20);
    assert!(f(&summary["worst_foothold_cost"]) < 0.03, "{summary}");
    // The same run again gives the same bytes.
    let first = std::fs::read(dir.join("steps.csv")).unwrap();
    let (code, _, _) = stepwise(&["walk", "--model", "slip", "--quiet", "--out", out]);
    assert_eq!(code, 0);
    assert_eq!(first, std::fs::read(dir.join("steps.csv")).unwrap());
    let plan_dir = dir.join("plan");
    let (code, _, stderr) = stepwise(&[
        "plan",
        "--model",
        "slip",
        "--out",
        plan_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let footholds = std::fs::read_to_string(plan_dir.join("footholds.csv")).unwrap();
    assert_eq!(footholds.lines().count(), 21, "header and 20 steps");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_simulation_of_the_gait_repeats_its_apex_and_writes_the_steps() {
    let dir = std::env::temp_dir().join(format!("stepwise-slip-sim-{}", std::process::id()));
    let (code, _, stderr) = stepwise(&[
        "simulate",
        "--model",
        "slip",
        "--steps",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let steps = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    let rows: Vec<Vec<&str>> = steps
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 3, "{steps}");
    let z0: f64 = rows[0][1].parse().unwrap();
    for r in &rows {
        assert_eq!(r[6], "apex");
        assert!((r[1].parse::<f64>().unwrap() - z0).abs() < 1e-8, "{steps}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_slip_input_gives_one_line_naming_the_flag_and_a_non_zero_exit() {
    let cases: [(&[&str], &str); 7] = [
        (&["step", "--model", "slip", "--state", "1.0"], "--state"),
        (&["step", "--model", "slip", "--state", "-1,5"], "--state"),
        (&["step", "--model", "slip", "--controls", "3"], "theta"),
        (&["step", "--model", "slip", "--slope", "0.1"], "--slope"),
        (&["fixed-point", "--energy", "2.1"], "--energy"),
        (
            &["fixed-point", "--model", "slip", "--energy", "-1"],
            "energy",
        ),
        (
            &["walk", "--model", "slip", "--controllers", "unified"],
            "--controllers",
        ),
    ];
    for (args, needle) in cases {
        let (code, stdout, stderr) = stepwise(args);
        assert_ne!(code, 0, "{args:?}");
        assert!(stdout.is_empty(), "{args:?} printed {stdout}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

/// `walk --model slip --compare`: the MPC and its baselines on the same plant, a row each in
/// the table and in `summary.json`.
#[test]
fn walk_compare_runs_the_mpc_beside_the_lqr_and_the_open_loop() {
    let dir = std::env::temp_dir().join(format!("stepwise-slip-compare-{}", std::process::id()));
    let out = dir.to_string_lossy().to_string();
    let (code, stdout, stderr) = stepwise(&[
        "walk",
        "--model",
        "slip",
        "--compare",
        "--quiet",
        "--out",
        &out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    for name in ["mpc", "lqr", "neutral"] {
        assert!(stdout.lines().any(|l| l.starts_with(name)), "{stdout}");
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let rows = summary["compare"].as_array().unwrap();
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["controller"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["mpc", "lqr", "neutral"]);
    // The MPC's own row is the walk's summary.
    assert_eq!(
        rows[0]["total_foothold_cost"],
        summary["total_foothold_cost"]
    );
    assert!(
        rows[2]["fell_at"].is_u64(),
        "the open loop falls after the push"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_slip_push_after_the_last_step_is_reported_as_not_applied() {
    let dir = std::env::temp_dir().join(format!("stepwise-slip-late-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    let (code, stdout, stderr) = stepwise(&[
        "walk",
        "--model",
        "slip",
        "--quiet",
        "--set",
        "walk.steps=3",
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("not applied: the run ended after 3 steps"),
        "{stdout}"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["pushes_not_applied"].is_array(), "{summary}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_slip_walk_that_cannot_write_one_file_writes_none() {
    let dir = std::env::temp_dir().join(format!("stepwise-slip-set-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("summary.json")).unwrap();
    let out = dir.to_str().unwrap();
    let (code, _, stderr) = stepwise(&["walk", "--model", "slip", "--quiet", "--out", out]);
    assert_eq!(code, 1);
    assert!(stderr.contains("summary.json"), "{stderr}");
    assert!(!dir.join("steps.csv").exists(), "nothing else is written");
    std::fs::remove_dir_all(dir).ok();
}
