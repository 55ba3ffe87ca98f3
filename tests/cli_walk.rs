//! `stepwise walk` and `stepwise plan` end to end: outputs, determinism,
//! errors that write nothing, falls in the summary.

use std::path::Path;
use std::process::Command;

const BYTE_COMPARED: [&str; 6] = [
    "steps.csv",
    "trajectory.csv",
    "plans.csv",
    "iterations.csv",
    "summary.json",
    "report.html",
];

fn stepwise(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(args)
        .output()
        .unwrap()
}

/// The default scenario shortened to `steps`, with sensor noise, written to `dir`.
fn short_scenario(dir: &Path, steps: usize, extra: &str) -> String {
    let text = stepwise::scenario::DEFAULT.replace("steps = 30", &format!("steps = {steps}"));
    let text = format!("{text}\n[noise]\nstd = [0.0005, 0.001, 0.001, 0.0005]\n{extra}");
    let path = dir.join("short.toml");
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

#[test]
fn walk_writes_every_file_and_the_same_scenario_gives_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_scenario(tmp.path(), 8, "");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for out in [&a, &b] {
        let o = stepwise(&[
            "walk",
            "--scenario",
            &scenario,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--compare",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for name in BYTE_COMPARED {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(!x.is_empty(), "{name} is empty");
        assert!(
            x == y,
            "{name} differs between two runs of the same scenario"
        );
    }
    // Timings are the one non-deterministic file; they exist but are not compared.
    assert!(a.join("timings.csv").exists());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    let runs = summary["runs"].as_array().unwrap();
    let names: Vec<&str> = runs
        .iter()
        .map(|r| r["controller"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "unified",
            "unified-h1",
            "footholds-first",
            "footholds-first-lqr",
            "passive"
        ]
    );
    let steps = std::fs::read_to_string(a.join("steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 1 + 5 * 8);
    // No temporary files left behind.
    for entry in std::fs::read_dir(&a).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        assert!(!name.ends_with(".tmp"), "left over {name}");
    }
}

/// `stepwise walk --scenario <dir>/<name> --out <dir>/out` on a scenario
/// with the given text; returns the output and the out folder.
fn walk_scenario(dir: &Path, name: &str, text: &str) -> (std::process::Output, std::path::PathBuf) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out");
    let o = stepwise(&[
        "walk",
        "--scenario",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    (o, out)
}

#[test]
fn a_bad_scenario_fails_naming_file_line_and_key_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (o, out) = walk_scenario(tmp.path(), "bad.toml", "[walk]\nsteps = 5\nhorizon = 0\n");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml line 3: walk.horizon = 0"), "{err}");
    assert!(!out.exists(), "nothing may be written on error");
}

#[test]
fn a_missing_terrain_file_fails_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (o, out) = walk_scenario(tmp.path(), "s.toml", "[terrain]\ncsv = \"missing.csv\"\n");
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.csv"));
    assert!(!out.exists());
}

#[test]
fn a_plant_fall_is_reported_in_the_summary_not_a_crash() {
    let tmp = tempfile::tempdir().unwrap();
    let text = stepwise::scenario::DEFAULT
        .replace("steps = 30", "steps = 6")
        .replace("step = 6\ntime = 0.25", "step = 2\ntime = 0.25")
        .replace("impulse = 2.0", "impulse = -40.0");
    let (o, out) = walk_scenario(tmp.path(), "fall.toml", &text);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let run = &summary["runs"][0];
    assert_eq!(run["fell"], true);
    assert_eq!(run["steps_walked"], 2);
    assert!(
        run["outcome"]
            .as_str()
            .unwrap()
            .starts_with("fell at step 2")
    );
    assert!(out.join("report.html").exists());
}

#[test]
fn plan_writes_the_paper_experiment() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("plan");
    let o = stepwise(&["plan", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("plan.json")).unwrap()).unwrap();
    assert!(
        plan["optimised_terrain_cost"].as_f64().unwrap()
            < 0.5 * plan["nominal_terrain_cost"].as_f64().unwrap()
    );
    for name in ["footholds.csv", "iterations.csv", "steps.csv"] {
        assert!(std::fs::read(out.join(name)).unwrap().len() > 10);
    }
}

/// Margins no planned step can keep (the passive gait's clearance is 0.083
/// rad): every start of every replan falls in the planner's model, so the
/// walk is the fallback tracker's, and the run says so and exits 1.
#[test]
fn a_walk_whose_planner_never_produced_a_plan_says_so_and_fails() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_scenario(
        tmp.path(),
        3,
        "[planner]\nclearance_margin = 0.5\nclearance_soft_margin = 0.5\n",
    );
    let out = tmp.path().join("out");
    let o = stepwise(&[
        "walk",
        "--quiet",
        "--scenario",
        &scenario,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("produced no plan in any of its 3 replans"),
        "{stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let outcome = summary["runs"][0]["outcome"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(outcome.contains("never produced a plan"), "{summary}");
}

#[test]
fn a_key_set_on_the_command_line_walks_as_the_same_key_written_in_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = short_scenario(tmp.path(), 6, "");
    let edited = tmp.path().join("edited.toml");
    let text = std::fs::read_to_string(&plain).unwrap();
    let text = text.replace("impulse = 2.0", "impulse = -1.5");
    std::fs::write(&edited, format!("{text}\n[plant]\nl = 0.96\n")).unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let run = |scenario: &Path, out: &Path, set: &[&str]| {
        let mut args = vec![
            "walk",
            "--scenario",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--controllers",
            "unified,passive",
        ];
        for s in set {
            args.extend(["--set", s]);
        }
        let o = stepwise(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&edited, &a, &[]);
    run(
        Path::new(&plain),
        &b,
        &["plant.l=0.96", "pushes[0].impulse=-1.5"],
    );
    for name in ["steps.csv", "trajectory.csv", "plans.csv"] {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(x == y, "{name}: --set walked another walk than the file");
    }
}

#[test]
fn a_bad_key_set_on_the_command_line_fails_naming_it_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (set, named) in [
        ("plant.leg=0.95", "plant.leg"),
        ("walk.horizon=0", "walk.horizon = 0"),
        ("pushes[4].impulse=1", "pushes[4].impulse"),
        ("noise.std=[0.1, 0.1]", "noise.std"),
        ("l0.95", "expected KEY=VALUE"),
    ] {
        let o = stepwise(&["walk", "--set", set, "--out", out.to_str().unwrap()]);
        assert!(!o.status.success(), "--set {set} was accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(named), "--set {set}: {err}");
        assert!(
            !err.contains(" line "),
            "--set {set}: a line of no file: {err}"
        );
        assert!(!out.exists(), "nothing may be written on error");
    }
}

/// `walk --quiet --out <out> --controllers unified --set walk.steps=3` plus `set`.
fn walk_set(out: &Path, set: &[&str]) -> std::process::Output {
    let mut args = vec![
        "walk",
        "--quiet",
        "--controllers",
        "unified",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "walk.steps=3",
    ];
    for s in set {
        args.extend(["--set", s]);
    }
    stepwise(&args)
}

#[test]
fn a_planner_integrator_key_set_to_its_documented_default_changes_no_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("base");
    let o = walk_set(&base, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for set in [
        "planner.integrator.max_steps=100000",
        "planner.integrator.rtol=1e-7",
        "planner.integrator.method=\"dop853\"",
    ] {
        let out = tmp.path().join("set");
        let o = walk_set(&out, &[set]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for name in ["steps.csv", "plans.csv", "trajectory.csv", "iterations.csv"] {
            assert!(
                std::fs::read(base.join(name)).unwrap() == std::fs::read(out.join(name)).unwrap(),
                "--set {set}: {name} differs from the default's"
            );
        }
        // The summary names the --set keys in `file`; every number is the same.
        let summary = |dir: &Path| {
            let mut v: serde_json::Value =
                serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
            v.as_object_mut().unwrap().remove("file");
            v
        };
        assert_eq!(summary(&base), summary(&out), "--set {set}: summary.json");
    }
}

#[test]
fn a_walk_that_cannot_write_one_file_writes_none_and_leaves_no_temporary() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    std::fs::create_dir_all(out.join("summary.json")).unwrap();
    let o = walk_set(&out, &[]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("summary.json"), "{err}");
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["summary.json"], "only what was there before");
    assert!(out.join("summary.json").is_dir());
}

#[test]
fn a_walk_into_a_folder_that_holds_an_old_run_replaces_every_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("steps.csv"), "old").unwrap();
    let o = walk_set(&out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(std::fs::read(out.join("steps.csv")).unwrap(), b"old");
    let hidden = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .count();
    assert_eq!(hidden, 0, "no temporary or backup file is left");
}

#[test]
fn a_push_or_slip_after_the_last_step_is_printed_as_not_applied() {
    let tmp = tempfile::tempdir().unwrap();
    let o = walk_set(
        &tmp.path().join("out"),
        &["pushes[0].step=20", "slips=[{step=300,distance=0.05}]"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("push +2.00 N·s at step 20 not applied: the walk has 3 steps"),
        "{stdout}"
    );
    assert!(
        stdout.contains("slip +0.050 m at step 300 not applied"),
        "{stdout}"
    );
}

#[test]
fn a_model_that_contradicts_the_scenario_kind_is_an_error_naming_both() {
    let tmp = tempfile::tempdir().unwrap();
    let slip = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/slip.toml");
    let out = tmp.path().join("out");
    let o = stepwise(&[
        "walk",
        "--model",
        "compass-gait",
        "--scenario",
        slip.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--model compass-gait") && err.contains("kind = \"slip\""),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_controller_named_twice_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = stepwise(&[
        "walk",
        "--controllers",
        "unified,passive,unified",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unified is given twice"), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_set_value_that_would_be_changed_or_ignored_is_an_error_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = stepwise(&[
        "walk",
        "--set",
        "seed=18446744073709551615",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("seed=18446744073709551615") && err.contains("64-bit"),
        "{err}"
    );
    let o = stepwise(&[
        "plan",
        "--set",
        "walk.steps=1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--set walk.steps: `plan` does not read this key"),
        "{err}"
    );
    assert!(!out.exists());
}
