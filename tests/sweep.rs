//! `stepwise sweep` end to end: the rows do not depend on `--jobs` or on
//! sharding, an interrupted sweep resumes to the same rows, a bad spec is one
//! line naming file, line and key, and the push-limit bisection brackets the
//! limit of an independent walk.

use std::path::{Path, PathBuf};
use std::process::Command;
use stepwise::mpc::{ControllerKind, WalkOutcome, walk};
use stepwise::scenario::{DEFAULT, Scenario};
use stepwise::sweep::{SweepError, SweepPlan, run_episode};

fn stepwise(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(args)
        .output()
        .unwrap()
}

/// 3 × 2 plants (a grid, one falling), a setup error, noise seeds; two cheap controllers.
const SPEC: &str = r#"
name = "small"
controllers = ["footholds-first-lqr", "passive"]
[set]
"walk.steps" = 9
[[cases]]
name = "grid"
[[cases.vary]]
"plant.l" = [0.9, 1.0, 1.05]
[[cases.vary]]
plant.slope = [0.05, 0.06]
[[cases]]
name = "bad value"
[[cases.vary]]
"plant.mh" = [-1.0]
[[cases]]
name = "noise"
[[cases.vary]]
"noise.std" = [[0.001, 0.002, 0.002, 0.001]]
seed = [3]
"pushes[0].impulse" = [1.0]
"#;

fn write_spec(dir: &Path, text: &str) -> String {
    let path = dir.join("spec.toml");
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

fn run_ok(args: &[&str]) {
    let o = stepwise(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn csv(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("sweep.csv")).unwrap()
}

#[test]
fn rows_are_byte_identical_for_any_jobs_and_any_sharding_and_resume_keeps_finished_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), SPEC);
    let dir = |n: &str| -> PathBuf { tmp.path().join(n) };
    let s = |p: PathBuf| p.display().to_string();
    run_ok(&[
        "sweep",
        &spec,
        "--out",
        &s(dir("j1")),
        "--jobs",
        "1",
        "--quiet",
    ]);
    run_ok(&[
        "sweep",
        &spec,
        "--out",
        &s(dir("j2")),
        "--jobs",
        "2",
        "--quiet",
    ]);
    let one = csv(&dir("j1"));
    assert_eq!(one, csv(&dir("j2")), "--jobs 1 and --jobs 2 differ");
    let text = String::from_utf8(one.clone()).unwrap();
    // 6 grid points + 1 bad + 1 noise, × 2 controllers, plus the header.
    assert_eq!(text.lines().count(), 1 + 8 * 2);
    assert!(text.contains("setup-error") && text.contains("plant.mh = -1"));
    assert!(text.contains(",fell,"), "the spec holds a falling plant");
    for shard in ["0/3", "1/3", "2/3"] {
        let out = dir(&format!("shard{}", &shard[..1]));
        run_ok(&[
            "sweep",
            &spec,
            "--out",
            &s(out),
            "--shard",
            shard,
            "--quiet",
        ]);
    }
    run_ok(&[
        "sweep",
        "merge",
        &s(dir("shard0")),
        &s(dir("shard1")),
        &s(dir("shard2")),
        "--out",
        &s(dir("merged")),
    ]);
    assert_eq!(
        one,
        csv(&dir("merged")),
        "merged shards differ from one run"
    );
    assert_eq!(
        std::fs::read(dir("j1").join("summary.md")).unwrap(),
        std::fs::read(dir("merged").join("summary.md")).unwrap()
    );
    // Merging an incomplete set is refused.
    let o = stepwise(&["sweep", "merge", &s(dir("shard0")), "--out", &s(dir("m2"))]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    // Interrupt: drop some finished rows and the joined files; rerunning needs --resume.
    let eps = dir("j1").join("episodes");
    for i in [0, 5, 11] {
        std::fs::remove_file(eps.join(format!("{i:06}.json"))).unwrap();
    }
    std::fs::remove_file(dir("j1").join("sweep.csv")).unwrap();
    let o = stepwise(&["sweep", &spec, "--out", &s(dir("j1")), "--quiet"]);
    assert!(!o.status.success(), "a second run must not overwrite rows");
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = stepwise(&[
        "sweep",
        &spec,
        "--out",
        &s(dir("j1")),
        "--resume",
        "--quiet",
    ]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("(3 run now, 13 kept)"));
    assert_eq!(one, csv(&dir("j1")), "resumed rows differ");
    // The heatmap of the grid case, in both formats, and the page embeds it.
    for ext in ["png", "svg"] {
        assert!(dir("j1").join(format!("heatmap_0_default.{ext}")).exists());
    }
    let html = std::fs::read_to_string(dir("j1").join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("<table>"));
}

#[test]
fn a_variation_of_a_key_the_scenario_does_not_accept_fails_up_front_with_file_line_and_key() {
    let spec = "name = \"x\"\n[[cases]]\nname = \"c\"\n[[cases.vary]]\n\"plant.leg\" = [1.0]\n";
    let err = SweepPlan::from_str(spec, "bad.toml", Path::new(".")).unwrap_err();
    let SweepError::Spec { line, key, .. } = &err else {
        panic!("{err}")
    };
    assert_eq!((*line, key.as_deref()), (Some(5), Some("plant.leg")));
    assert!(
        err.to_string().starts_with("bad.toml line 5: plant.leg: "),
        "{err}"
    );
    // A push the scenario does not have.
    let spec = "[[cases]]\nname = \"c\"\n[[cases.vary]]\n\"pushes[3].time\" = [0.1]\n";
    let err = SweepPlan::from_str(spec, "bad.toml", Path::new(".")).unwrap_err();
    assert!(err.to_string().contains("line 4: pushes[3].time"), "{err}");
    // An unknown controller, and zipped lists of different lengths.
    let spec = "controllers = [\"unified\", \"mpc\"]\n";
    let err = SweepPlan::from_str(spec, "bad.toml", Path::new(".")).unwrap_err();
    assert!(
        err.to_string()
            .contains("line 1: controllers: unknown controller `mpc`")
    );
    let spec =
        "[[cases]]\nname = \"c\"\n[[cases.vary]]\n\"plant.l\" = [1.0]\n\"plant.m\" = [5.0, 5.1]\n";
    let err = SweepPlan::from_str(spec, "bad.toml", Path::new(".")).unwrap_err();
    assert!(
        err.to_string().contains("line 5: plant.m: zipped lists"),
        "{err}"
    );
}

#[test]
fn every_size_is_bounded_before_any_episode_runs() {
    // 1000 × 1000 points: refused while expanding.
    let list: Vec<String> = (0..1000)
        .map(|i| format!("{}", 1.0 + i as f64 * 1e-4))
        .collect();
    let spec = format!(
        "[[cases]]\nname = \"big\"\n[[cases.vary]]\n\"plant.l\" = [{0}]\n[[cases.vary]]\n\"plant.m\" = [{0}]\n",
        list.join(", ")
    );
    let err = SweepPlan::from_str(&spec, "big.toml", Path::new(".")).unwrap_err();
    assert!(err.to_string().contains("100000"), "{err}");
    // Few episodes of very many steps: refused by the step budget.
    let spec = "controllers = [\"passive\"]\n[set]\n\"walk.steps\" = 100000\n[[cases]]\nname = \"c\"\n[[cases.vary]]\nseed = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63, 64, 65, 66, 67, 68, 69, 70, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80, 81, 82, 83, 84, 85, 86, 87, 88, 89, 90, 91, 92, 93, 94, 95, 96, 97, 98, 99, 100, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115, 116, 117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128, 129, 130, 131, 132, 133, 134, 135, 136, 137, 138, 139, 140, 141, 142, 143, 144, 145, 146, 147, 148, 149, 150, 151, 152, 153, 154, 155, 156, 157, 158, 159, 160, 161, 162, 163, 164, 165, 166, 167, 168, 169, 170, 171, 172, 173, 174, 175, 176, 177, 178, 179, 180, 181, 182, 183, 184, 185, 186, 187, 188, 189, 190, 191, 192, 193, 194, 195, 196, 197, 198, 199, 200, 201]\n";
    let err = SweepPlan::from_str(spec, "long.toml", Path::new(".")).unwrap_err();
    assert!(err.to_string().contains("simulated steps"), "{err}");
}

/// Whether the default walk (12 steps) survives its push at `impulse` [N·s] passively.
fn passive_survives(impulse: f64) -> bool {
    let text = DEFAULT.replace("steps = 30", "steps = 12").replace(
        "impulse = 2.0    # [N·s] forward",
        &format!("impulse = {impulse:?}"),
    );
    let sc = Scenario::from_str(&text, "check", Path::new(".")).unwrap();
    let w = walk(&sc.setup, &sc.ground, &ControllerKind::Passive, &mut |_| {}).unwrap();
    matches!(w.outcome, WalkOutcome::Completed { .. })
}

#[test]
fn push_limit_bisection_brackets_the_passive_walkers_limit_within_its_tolerance() {
    let spec = "controllers = [\"passive\"]\n[set]\n\"walk.steps\" = 12\n\
                [push_limit]\nmax = 8.0\ntolerance = 0.05\ndirections = [\"forward\", \"backward\"]\n";
    let plan = SweepPlan::from_str(spec, "push.toml", Path::new(".")).unwrap();
    assert_eq!(plan.episodes.len(), 2);
    for (i, sign) in [(0, 1.0), (1, -1.0)] {
        let row = run_episode(&plan, i);
        let limit = row.push_limit.unwrap();
        assert_eq!(row.push_limit_reached_max, Some(false));
        assert!(row.push_walks.unwrap() <= plan.spec.push_limit.as_ref().unwrap().max_walks());
        // Independent walks on each side of the bracket.
        assert!(passive_survives(sign * limit), "{sign}: {limit}");
        assert!(!passive_survives(sign * (limit + 0.05)), "{sign}: {limit}");
        assert!(
            limit > 0.5,
            "the passive walker survives small pushes: {limit}"
        );
    }
}

#[test]
fn a_push_timed_after_its_steps_end_is_named_in_the_episodes_message() {
    let spec = "controllers = [\"passive\"]\n[set]\n\"walk.steps\" = 8\n\
                [[cases]]\nname = \"push time\"\n[[cases.vary]]\n\"pushes[0].time\" = [0.2, 2.5]\n";
    let plan = SweepPlan::from_str(spec, "late.toml", Path::new(".")).unwrap();
    let (acted, missed) = (run_episode(&plan, 0), run_episode(&plan, 1));
    assert!(!acted.message.contains("not applied"), "{}", acted.message);
    assert!(
        missed
            .message
            .contains("push +2.00 N·s at 2.5 s not applied"),
        "{}",
        missed.message
    );
}

/// The CLI keeps every finished episode as JSON and makes `sweep.csv` from
/// those files; the numbers must survive that to the last bit (they did not
/// before serde_json's exact float parsing: `3.2676014002295907e-13` came
/// back as `…591e-13`).
#[test]
fn the_csv_holds_each_episodes_numbers_to_the_last_bit() {
    let seen: f64 = serde_json::from_str("3.2676014002295907e-13").unwrap();
    assert_eq!(seen, 3.2676014002295907e-13);
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), SPEC);
    let out = tmp.path().join("cli");
    run_ok(&[
        "sweep",
        &spec,
        "--out",
        &out.display().to_string(),
        "--quiet",
    ]);
    let plan = SweepPlan::load(Path::new(&spec)).unwrap();
    let rows: Vec<_> = (0..plan.episodes.len())
        .map(|i| run_episode(&plan, i))
        .collect();
    let direct = stepwise::sweep::outputs(&stepwise::sweep::Manifest::of(&plan), &rows).unwrap();
    assert_eq!(
        String::from_utf8(direct.csv).unwrap(),
        String::from_utf8(csv(&out)).unwrap()
    );
}

/// `--set` and `--controllers` act like the spec's own `[set]` and `controllers`: on every
/// episode, checked up front (an error names the flag, not a line), and part of the hash.
#[test]
fn an_override_sets_a_key_on_every_episode_and_is_checked_like_the_spec() {
    use stepwise::sweep::Overrides;
    let spec = "[[cases]]\nname = \"c\"\n[[cases.vary]]\n\"plant.l\" = [0.98, 1.02]\n";
    let dir = Path::new(".");
    let plain = SweepPlan::from_str(spec, "s.toml", dir).unwrap();
    let ov = Overrides {
        set: vec![stepwise::overrides::parse("cost.foothold_spread=0.01").unwrap()],
        controllers: Some(vec!["unified".into()]),
    };
    let over = SweepPlan::from_str_with(spec, "s.toml", dir, &ov).unwrap();
    assert_eq!(over.episodes.len(), 2, "one controller × two points");
    assert_ne!(plain.hash, over.hash);
    for e in &over.episodes {
        let t = over.table_of(e).unwrap();
        assert_eq!(t["cost"]["foothold_spread"].as_float(), Some(0.01));
        assert!(t["plant"]["l"].as_float().is_some(), "the variation stays");
    }
    // An indexed key sets the scenario's own list entry.
    let ov = Overrides {
        set: vec![stepwise::overrides::parse("pushes[0].impulse=-1.5").unwrap()],
        controllers: Some(vec!["passive".into()]),
    };
    let over = SweepPlan::from_str_with(spec, "s.toml", dir, &ov).unwrap();
    let t = over.table_of(&over.episodes[0]).unwrap();
    assert_eq!(t["pushes"][0]["impulse"].as_float(), Some(-1.5));
    let bad = Overrides {
        set: vec![stepwise::overrides::parse("pushes[5].impulse=1.0").unwrap()],
        ..Default::default()
    };
    let err = SweepPlan::from_str_with(spec, "s.toml", dir, &bad).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("s.toml: --set pushes[5].impulse: "),
        "{err}"
    );
    // A key the scenario does not accept, and an unknown controller.
    let bad = Overrides {
        set: vec![stepwise::overrides::parse("cost.spread=0.01").unwrap()],
        ..Default::default()
    };
    let err = SweepPlan::from_str_with(spec, "s.toml", dir, &bad).unwrap_err();
    assert!(
        err.to_string().starts_with("s.toml: --set cost.spread: "),
        "{err}"
    );
    let bad = Overrides {
        controllers: Some(vec!["mpc".into()]),
        ..Default::default()
    };
    let err = SweepPlan::from_str_with(spec, "s.toml", dir, &bad).unwrap_err();
    assert!(
        err.to_string()
            .contains("--controllers: unknown controller `mpc`"),
        "{err}"
    );
    // A value is TOML when it parses as TOML, else a string.
    assert_eq!(
        stepwise::overrides::parse("local_model.model.kind=paper_eq14")
            .unwrap()
            .1,
        toml::Value::String("paper_eq14".into())
    );
    assert!(stepwise::overrides::parse("cost.w_terrain").is_err());
}

#[test]
fn every_shipped_sweep_spec_is_a_valid_spec() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut specs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    specs.sort();
    assert!(specs.len() >= 8, "{specs:?}");
    for spec in &specs {
        let plan = SweepPlan::load(spec).unwrap_or_else(|e| panic!("{}: {e}", spec.display()));
        assert!(!plan.episodes.is_empty(), "{}", spec.display());
    }
}

/// Whether the default SLIP run under controller `name` survives its push at `impulse` [N·s].
fn runner_survives(name: &str, impulse: f64) -> bool {
    use stepwise::models::slip::scenario::{DEFAULT as SLIP, SlipScenario};
    let text = SLIP.replace(
        "impulse = -60.0   # [N·s] backward: ẋ drops by 0.75 m/s",
        &format!("impulse = {impulse:?}"),
    );
    assert_ne!(text, SLIP);
    let sc = SlipScenario::from_str(&text, "check", Path::new(".")).unwrap();
    let run = sc.run_named(name).unwrap().unwrap();
    run.fell_at().is_none()
}

/// A sweep of `scenarios/slip.toml` (written to `dir`) with `spec`.
fn slip_plan(dir: &Path, spec: &str) -> SweepPlan {
    std::fs::write(
        dir.join("slip.toml"),
        stepwise::models::slip::scenario::DEFAULT,
    )
    .unwrap();
    SweepPlan::from_str(spec, "slip_push.toml", dir).unwrap()
}

#[test]
fn a_sweep_of_slip_scenarios_runs_the_runners_controllers_and_brackets_their_push_limit() {
    let dir = tempfile::tempdir().unwrap();
    // No controllers named: a spec of SLIP scenarios runs the SLIP's three.
    let spec = "scenarios = [\"slip.toml\"]\n\
                [push_limit]\nmax = 100.0\ntolerance = 0.5\ndirections = [\"forward\", \"backward\"]\n";
    let plan = slip_plan(dir.path(), spec);
    let names: Vec<&str> = plan
        .episodes
        .iter()
        .map(|e| e.controller.as_str())
        .collect();
    assert_eq!(names, ["mpc", "mpc", "lqr", "lqr", "neutral", "neutral"]);
    for (i, sign) in [(4, 1.0), (5, -1.0)] {
        let row = run_episode(&plan, i);
        assert_eq!(row.push_limit_reached_max, Some(false), "{row:?}");
        let limit = row.push_limit.unwrap();
        // Independent runs on each side of the bracket.
        assert!(runner_survives("neutral", sign * limit), "{sign}: {limit}");
        assert!(
            !runner_survives("neutral", sign * (limit + 0.5)),
            "{sign}: {limit}"
        );
        assert!(row.message.contains("fell at step"), "{}", row.message);
    }
    // A compass-gait controller is not one of the runner's.
    let bad = "scenarios = [\"slip.toml\"]\ncontrollers = [\"unified\"]\n";
    let err = SweepPlan::from_str(bad, "bad.toml", dir.path()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "bad.toml line 2: controllers: unknown controller `unified` for scenario slip (one of mpc, lqr, neutral)"
    );
    // Nor is a compass-gait key one of its keys.
    let bad = "scenarios = [\"slip.toml\"]\n[set]\n\"plant.l\" = 0.9\n";
    let err = SweepPlan::from_str(bad, "bad.toml", dir.path()).unwrap_err();
    assert!(
        err.to_string().contains("not accepted by scenario slip"),
        "{err}"
    );
}

#[test]
fn a_push_limit_lies_below_every_scanned_push_that_falls_even_where_a_larger_one_walks() {
    // The SLIP's LQR baseline at the default gait falls after a backward
    // push of 100 N·s but walks one of 180: survival is not monotone in the
    // push, and a bisection from [0, 200] alone lands above 100.
    assert!(!runner_survives("lqr", -100.0));
    assert!(runner_survives("lqr", -180.0));
    let dir = tempfile::tempdir().unwrap();
    let spec = |scan: usize| {
        format!(
            "scenarios = [\"slip.toml\"]\ncontrollers = [\"lqr\"]\n\
             [push_limit]\nmax = 200.0\ntolerance = 1.0\nscan = {scan}\ndirections = [\"backward\"]\n"
        )
    };
    let limit = |scan: usize| {
        run_episode(&slip_plan(dir.path(), &spec(scan)), 0)
            .push_limit
            .unwrap()
    };
    let scanned = limit(4);
    assert!(scanned < 100.0, "{scanned}");
    assert!(runner_survives("lqr", -scanned));
    assert!(limit(1) > 100.0, "bisection alone");
}

/// A spec error's text, and its line and key.
fn spec_error(spec: &str) -> (String, Option<usize>, Option<String>) {
    spec_error_with(spec, &stepwise::sweep::Overrides::default())
}

fn spec_error_with(
    spec: &str,
    overrides: &stepwise::sweep::Overrides,
) -> (String, Option<usize>, Option<String>) {
    let err = SweepPlan::from_str_with(spec, "s.toml", Path::new("."), overrides).unwrap_err();
    let SweepError::Spec { line, key, .. } = &err else {
        panic!("{err}")
    };
    (err.to_string(), *line, key.clone())
}

/// Four cheap episodes (passive, 4 steps, two leg lengths × two controllers).
const CHEAP: &str = r#"
name = "cheap"
controllers = ["passive", "footholds-first-lqr"]
[set]
"walk.steps" = 4
[[cases]]
name = "l"
[[cases.vary]]
"plant.l" = [0.98, 1.02]
"#;

#[test]
fn merge_keeps_an_episode_run_twice_that_differs_only_in_wall_time_and_names_the_folders_of_one_that_differs_in_its_row()
 {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), CHEAP);
    let dir = |n: &str| tmp.path().join(n).display().to_string();
    run_ok(&["sweep", &spec, "--out", &dir("full"), "--quiet"]);
    for (out, shard) in [("s0", "0/2"), ("s1", "1/2"), ("s1b", "1/2")] {
        run_ok(&[
            "sweep",
            &spec,
            "--out",
            &dir(out),
            "--shard",
            shard,
            "--quiet",
        ]);
    }
    // The retried shard's episode 1 took another wall time (as a rerun does).
    let retried = tmp.path().join("s1b/episodes/000001.json");
    let mut row: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&retried).unwrap()).unwrap();
    row["timing"]["wall_s"] = serde_json::json!(123.0);
    std::fs::write(&retried, serde_json::to_vec(&row).unwrap()).unwrap();
    run_ok(&[
        "sweep",
        "merge",
        &dir("s0"),
        &dir("s1"),
        &dir("s1b"),
        "--out",
        &dir("merged"),
    ]);
    assert_eq!(
        csv(&tmp.path().join("full")),
        csv(&tmp.path().join("merged"))
    );
    // A full run merged with one of its shards.
    run_ok(&[
        "sweep",
        "merge",
        &dir("full"),
        &dir("s1b"),
        "--out",
        &dir("m2"),
    ]);
    assert_eq!(csv(&tmp.path().join("full")), csv(&tmp.path().join("m2")));
    // A row that differs in a result is refused, naming both folders.
    row["steps_walked"] = serde_json::json!(1);
    std::fs::write(&retried, serde_json::to_vec(&row).unwrap()).unwrap();
    let o = stepwise(&[
        "sweep",
        "merge",
        &dir("s0"),
        &dir("s1"),
        &dir("s1b"),
        "--out",
        &dir("m3"),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("episode 1 appears twice with different results")
            && e.contains(&dir("s1b"))
            && e.lines().count() == 1,
        "{e}"
    );
    assert!(!tmp.path().join("m3").exists(), "nothing is written");
}

#[test]
fn merge_into_one_of_its_input_folders_is_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = write_spec(tmp.path(), CHEAP);
    let dir = |n: &str| tmp.path().join(n).display().to_string();
    for (out, shard) in [("s0", "0/2"), ("s1", "1/2")] {
        run_ok(&[
            "sweep",
            &spec,
            "--out",
            &dir(out),
            "--shard",
            shard,
            "--quiet",
        ]);
    }
    let before = csv(&tmp.path().join("s0"));
    // The same folder, spelled another way.
    let again = tmp.path().join("s1/../s0").display().to_string();
    let o = stepwise(&["sweep", "merge", &dir("s0"), &dir("s1"), "--out", &again]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("is the input folder") && e.lines().count() == 1,
        "{e}"
    );
    assert_eq!(before, csv(&tmp.path().join("s0")), "s0 was rewritten");
    // A folder holding another sweep's episodes is refused too.
    let o = stepwise(&[
        "sweep",
        "merge",
        &dir("s0"),
        &dir("s1"),
        "--out",
        &dir("s1"),
    ]);
    assert!(!o.status.success());
    run_ok(&["sweep", "merge", &dir("s0"), &dir("s1"), "--out", &dir("m")]);
    // Merging again into the merged folder (it holds no episodes of its own) is fine.
    run_ok(&["sweep", "merge", &dir("s0"), &dir("s1"), "--out", &dir("m")]);
}

#[test]
fn a_point_listed_twice_in_one_case_is_an_error_naming_both() {
    let spec = "controllers = [\"passive\"]\n[[cases]]\nname = \"d\"\n\
                [[cases.vary]]\n\"plant.l\" = [0.98, 1.02, 0.98]\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!((line, key.as_deref()), (Some(5), Some("plant.l")), "{e}");
    assert!(e.contains("value 3 (0.98) repeats value 1"), "{e}");
    // Zipped lists: the point is the tuple, so a repeated value in one list is fine.
    let spec = "controllers = [\"passive\"]\n[[cases]]\nname = \"d\"\n\
                [[cases.vary]]\n\"plant.l\" = [0.98, 0.98]\n\"plant.m\" = [5.0, 5.5]\n";
    let plan = SweepPlan::from_str(spec, "s.toml", Path::new(".")).unwrap();
    assert_eq!(plan.episodes.len(), 2);
    let spec = "controllers = [\"passive\"]\n[[cases]]\nname = \"d\"\n\
                [[cases.vary]]\n\"plant.l\" = [0.98, 0.98]\n\"plant.m\" = [5.0, 5.0]\n";
    let (e, _, _) = spec_error(spec);
    assert!(e.contains("value 2 (0.98, 5.0) repeats value 1"), "{e}");
}

#[test]
fn a_key_varied_twice_in_one_case_is_an_error_naming_the_key_and_the_line_of_the_second() {
    // Two crossed tables.
    let spec = "controllers = [\"passive\"]\n[[cases]]\nname = \"d\"\n\
                [[cases.vary]]\n\"plant.l\" = [0.98, 1.02]\n\
                [[cases.vary]]\n\"plant.l\" = [0.9, 1.1]\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!((line, key.as_deref()), (Some(7), Some("plant.l")), "{e}");
    assert!(e.contains("varied twice in case \"d\" (line 5)"), "{e}");
    // One table, quoted and dotted: the line is the dotted key's, not `[set]`'s.
    let spec = "controllers = [\"passive\"]\n[set]\n\"walk.steps\" = 5\n\"plant.l\" = 0.9\n\
                [[cases]]\nname = \"d\"\n[[cases.vary]]\n\"plant.l\" = [0.98, 1.02]\nplant.l = [0.5]\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!((line, key.as_deref()), (Some(9), Some("plant.l")), "{e}");
    assert!(e.contains("varied twice"), "{e}");
    // A list and an entry of it.
    let spec = "controllers = [\"passive\"]\n[[cases]]\nname = \"d\"\n[[cases.vary]]\n\
                pushes = [[{ step = 3, time = 0.1, impulse = 1.0 }]]\n\
                [[cases.vary]]\n\"pushes[0].time\" = [0.1, 0.2]\n";
    let (e, line, _) = spec_error(spec);
    assert_eq!(line, Some(7), "{e}");
    assert!(e.contains("pushes[0].time: overlaps pushes"), "{e}");
    // The same key in two cases, and in `[set]` and a case, is a sweep as before.
    let spec = "controllers = [\"passive\"]\n[set]\n\"plant.l\" = 0.9\n\
                [[cases]]\nname = \"a\"\n[[cases.vary]]\n\"plant.l\" = [0.98]\n\
                [[cases]]\nname = \"b\"\n[[cases.vary]]\n\"plant.l\" = [1.02]\n";
    let plan = SweepPlan::from_str(spec, "s.toml", Path::new(".")).unwrap();
    assert_eq!(plan.keys, ["plant.l"]);
    assert_eq!(plan.episodes.len(), 2);
}

#[test]
fn an_error_in_a_varied_key_is_reported_at_its_line_in_the_case_not_at_set() {
    // `[set]` sets the key on line 3; the case varies it on line 8 (then 7).
    let spec = "controllers = [\"passive\"]\n[set]\n\"plant.m\" = 5.0\n\
                [[cases]]\nname = \"c\"\n[[cases.vary]]\n\"plant.l\" = [0.98]\n\"plant.m\" = [5.0, 5.1]\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!((line, key.as_deref()), (Some(8), Some("plant.m")), "{e}");
    assert!(e.contains("zipped lists"), "{e}");
    let spec = "controllers = [\"passive\"]\n[set]\n\"plant.l\" = 0.9\n\
                [[cases]]\nname = \"c\"\n[[cases.vary]]\n\"plant.l\" = [\"long\"]\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!((line, key.as_deref()), (Some(7), Some("plant.l")), "{e}");
    assert!(e.contains("not accepted by scenario default"), "{e}");
}

#[test]
fn a_key_set_twice_in_set_is_an_error_at_the_second() {
    let spec = "[set]\n\"plant.l\" = 0.9\nplant.l = 0.95\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!((line, key.as_deref()), (Some(3), Some("plant.l")), "{e}");
    assert!(e.contains("set twice in [set] (also line 2)"), "{e}");
}

#[test]
fn push_limit_mode_refuses_a_spec_that_sets_the_searched_impulse_itself() {
    use stepwise::sweep::Overrides;
    let pl = "[push_limit]\nmax = 2.0\nscan = 2\ntolerance = 1.0\n";
    // Varied in a case.
    let spec = format!(
        "controllers = [\"passive\"]\n{pl}[[cases]]\nname = \"v\"\n[[cases.vary]]\n\"pushes[0].impulse\" = [1, 2]\n"
    );
    let (e, line, key) = spec_error(&spec);
    assert_eq!(
        (line, key.as_deref()),
        (Some(9), Some("pushes[0].impulse")),
        "{e}"
    );
    assert!(
        e.contains("varied in case \"v\", but the push-limit search sets it"),
        "{e}"
    );
    // Set in `[set]`, directly or inside the list of pushes.
    let spec = format!("controllers = [\"passive\"]\n[set]\n\"pushes[0].impulse\" = 1.5\n{pl}");
    let (e, line, _) = spec_error(&spec);
    assert_eq!(line, Some(3), "{e}");
    assert!(e.contains("set in [set], but the push-limit search"), "{e}");
    let spec = format!(
        "controllers = [\"passive\"]\n[set]\npushes = [{{ step = 3, time = 0.1, impulse = 1.5 }}]\n{pl}"
    );
    let (e, _, key) = spec_error(&spec);
    assert_eq!(key.as_deref(), Some("pushes"), "{e}");
    // Set by `--set`.
    let ov = Overrides {
        set: vec![stepwise::overrides::parse("pushes[0].impulse=1.5").unwrap()],
        ..Default::default()
    };
    let (e, line, key) = spec_error_with(&format!("controllers = [\"passive\"]\n{pl}"), &ov);
    assert_eq!(
        (line, key.as_deref()),
        (None, Some("--set pushes[0].impulse")),
        "{e}"
    );
    // The push's other keys, and another push's impulse, may be varied.
    let spec = format!(
        "controllers = [\"passive\"]\n{pl}[[cases]]\nname = \"v\"\n[[cases.vary]]\n\"pushes[0].time\" = [0.1, 0.2]\n"
    );
    assert!(SweepPlan::from_str(&spec, "s.toml", Path::new(".")).is_ok());
}

#[test]
fn push_limit_key_must_be_a_pushs_impulse_and_its_errors_point_at_the_key_line() {
    for bad in ["plant.l", "pushes[0].time", "pushes[0]", "pushes.impulse"] {
        let spec = format!(
            "controllers = [\"passive\"]\n[set]\n\"walk.steps\" = 8\n[push_limit]\nmax = 2.0\nkey = \"{bad}\"\n"
        );
        let (e, line, key) = spec_error(&spec);
        assert_eq!(
            (line, key.as_deref()),
            (Some(6), Some("push_limit.key")),
            "{e}"
        );
        assert!(
            e.contains(&format!(
                "\"{bad}\": must be a push's impulse, pushes[N].impulse"
            )),
            "{e}"
        );
    }
    // A push the scenario does not have: the `key` line, not a `[set]` line.
    let spec = "controllers = [\"passive\"]\n[set]\n\"walk.steps\" = 8\n\
                [push_limit]\nmax = 2.0\nkey = \"pushes[3].impulse\"\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!(
        (line, key.as_deref()),
        (Some(6), Some("push_limit.key")),
        "{e}"
    );
    assert!(e.contains("\"pushes[3].impulse\": "), "{e}");
    // A bad field of `[push_limit]` is reported at its own line.
    let spec = "controllers = [\"passive\"]\n[push_limit]\nmax = 2.0\ntolerance = 5.0\n";
    let (e, line, _) = spec_error(spec);
    assert_eq!(line, Some(4), "{e}");
}

#[test]
fn an_entry_given_twice_is_an_error_naming_it() {
    use stepwise::sweep::Overrides;
    let (e, line, key) = spec_error("controllers = [\"unified\", \"passive\", \"unified\"]\n");
    assert_eq!(
        (line, key.as_deref()),
        (Some(1), Some("controllers")),
        "{e}"
    );
    assert!(e.ends_with("\"unified\" given twice"), "{e}");
    let (e, line, key) = spec_error("scenarios = [\n  \"default\",\n  \"default\",\n]\n");
    assert_eq!((line, key.as_deref()), (Some(3), Some("scenarios")), "{e}");
    assert!(e.ends_with("\"default\" given twice"), "{e}");
    let (e, line, key) = spec_error(
        "controllers = [\"passive\"]\n[push_limit]\ndirections = [\"forward\", \"forward\"]\n",
    );
    assert_eq!(
        (line, key.as_deref()),
        (Some(3), Some("push_limit.directions")),
        "{e}"
    );
    assert!(e.ends_with("\"forward\" given twice"), "{e}");
    let spec = "controllers = [\"passive\"]\n\
                [[cases]]\nname = \"l\"\n[[cases.vary]]\n\"plant.l\" = [0.98]\n\
                [[cases]]\nname = \"l\"\n[[cases.vary]]\n\"plant.l\" = [1.02]\n";
    let (e, line, key) = spec_error(spec);
    assert_eq!(
        (line, key.as_deref()),
        (Some(7), Some("cases[1].name")),
        "{e}"
    );
    assert!(
        e.contains("\"l\" given twice (also cases[0], line 3)"),
        "{e}"
    );
    // Two files that would share a label in the rows.
    let tmp = tempfile::tempdir().unwrap();
    for d in ["a", "b"] {
        std::fs::create_dir(tmp.path().join(d)).unwrap();
        std::fs::write(tmp.path().join(d).join("ground.toml"), DEFAULT).unwrap();
    }
    let spec = "scenarios = [\"a/ground.toml\", \"b/ground.toml\"]\ncontrollers = [\"passive\"]\n";
    let err = SweepPlan::from_str(spec, "s.toml", tmp.path()).unwrap_err();
    assert!(
        err.to_string()
            .contains("\"a/ground.toml\" and \"b/ground.toml\" would both be labelled \"ground\""),
        "{err}"
    );
    // `--controllers`, through the library and the command line.
    let ov = Overrides {
        controllers: Some(vec!["passive".into(), "passive".into()]),
        ..Default::default()
    };
    let (e, line, key) = spec_error_with("", &ov);
    assert_eq!((line, key.as_deref()), (None, Some("--controllers")), "{e}");
    let spec = write_spec(tmp.path(), CHEAP);
    let out = tmp.path().join("o").display().to_string();
    let o = stepwise(&[
        "sweep",
        &spec,
        "--controllers",
        "passive,passive",
        "--out",
        &out,
        "--quiet",
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--controllers: \"passive\" given twice") && e.lines().count() == 1,
        "{e}"
    );
}
