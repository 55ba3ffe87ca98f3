//! The command line: stable JSON keys, one-line errors, non-zero exits.

mod common;
use common::stepwise;

fn json(args: &[&str]) -> serde_json::Value {
    let (code, stdout, stderr) = stepwise(args);
    assert_eq!(code, 0, "{stderr}");
    serde_json::from_str(&stdout).expect("JSON on stdout")
}

#[test]
fn fixed_point_json_has_the_documented_keys() {
    let v = json(&["fixed-point", "--json"]);
    for key in [
        "slope",
        "x_minus",
        "x_plus",
        "period",
        "step_length",
        "eigenvalues",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["x_minus"].as_array().unwrap().len(), 4);
    assert_eq!(v["eigenvalues"].as_array().unwrap().len(), 3);
    assert!((v["period"].as_f64().unwrap() - 0.7343).abs() < 1e-3);
    let v = json(&["fixed-point", "--json", "--slope", "0.0525"]);
    assert_eq!(v["slope"].as_f64().unwrap(), 0.0525);
}

#[test]
fn step_json_reports_the_next_section_state_or_the_fall() {
    let v = json(&["step", "--json"]);
    for key in ["x_next", "q_minus", "time", "step_length", "outcome"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["outcome"], "impact");
    assert_eq!(v["x_next"].as_array().unwrap().len(), 3);
    // A fall is an outcome with exit code 0.
    let v = json(&["step", "--json", "--state", "0.32,0.3,0.3"]);
    assert!(v["outcome"].as_str().unwrap().starts_with("fell"), "{v}");
    assert!(v["x_next"].is_null());
}

#[test]
fn linearize_all_reports_every_method_and_their_disagreement() {
    let v = json(&["linearize", "--method", "all", "--json"]);
    for m in ["analytic", "forward", "central", "dual"] {
        assert_eq!(v[m]["A"].as_array().unwrap().len(), 4);
        assert_eq!(
            v[m]["B"].as_array().unwrap()[0].as_array().unwrap().len(),
            6
        );
    }
    assert!(v["max_disagreement"].as_f64().unwrap() < 1e-4);
}

#[test]
fn linearize_bench_times_every_method_in_one_run() {
    let v = json(&["linearize", "--bench", "--repeat", "5", "--fast", "--json"]);
    let t = &v["timings"];
    assert!(t["analytic_over_step"].as_f64().unwrap() > 0.0);
    assert_eq!(t["methods"].as_array().unwrap().len(), 4);
}

#[test]
fn simulate_writes_the_trajectory_and_the_steps() {
    let dir = std::env::temp_dir().join(format!("stepwise-sim-{}", std::process::id()));
    let (code, _, stderr) = stepwise(&["simulate", "--steps", "3", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let steps = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    assert_eq!(
        steps.lines().count(),
        5,
        "header, 3 steps and the touchdown the last one ended in"
    );
    let traj = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(traj.lines().count() > 200, "3 × 0.73 s at 10 ms");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_input_gives_one_line_naming_the_field_and_a_non_zero_exit() {
    let cases: [(&[&str], &str); 6] = [
        (&["step", "--state", "0.3,1.4"], "--state"),
        (&["step", "--state", "0.3,abc,1.8"], "abc"),
        (&["step", "--controls", "5,0,0,0,0,0"], "i1"),
        (&["step", "--controls", "0,0,0"], "--controls"),
        (&["fixed-point", "--slope", "2"], "slope"),
        (&["linearize", "--method", "magic"], "magic"),
    ];
    for (args, needle) in cases {
        let (code, stdout, stderr) = stepwise(args);
        assert_ne!(code, 0, "{args:?}");
        assert!(stdout.is_empty(), "{args:?} printed {stdout}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

#[test]
fn a_reader_that_stops_early_gets_one_line_and_exit_1_not_a_panic() {
    use std::process::{Command, Stdio};
    // `stepwise linearize --method all | head -0`: the pipe is closed before
    // the first line is printed.
    let mut child = Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(["linearize", "--method", "all"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("standard output was closed"), "{stderr}");
}
