//! The files the command line writes follow one convention: a column with a
//! unit names it as a suffix, step `n` begins at touchdown `n` in every
//! file, `foothold_m` of step `n` is its stance toe and `p_m` the trailing
//! toe just before touchdown `n` (the foothold of step `n − 1`), and no
//! cell is a negative zero.

mod common;
use common::stepwise;
use std::collections::BTreeMap;
use std::path::Path;

/// Columns without a unit: counts, labels, costs (dimensionless), and the
/// deviation, a maximum over rad and rad/s alike.
const UNITLESS: [&str; 38] = [
    "controller",
    "step",
    "k",
    "iteration",
    "iterations",
    "outcome",
    "status",
    "cold_restart",
    "safety_models",
    "safety_survived_plan",
    "safety_survived",
    "safety_alpha",
    "global_triggered",
    "global_won",
    "global_iterations",
    "plan_cost",
    "cost",
    "terrain_cost",
    "foothold_cost",
    "step_size",
    "mu",
    "expected_reduction",
    "deviation",
    "deviation_scaled",
    "episode",
    "message",
    "scenario",
    "case",
    "fell_step",
    "steps_walked",
    "foothold_cost_sum",
    "foothold_cost_worst",
    "effort_cost",
    "replans_not_converged",
    "reactions",
    "direction",
    "reached_max",
    "walks",
];

const UNITS: [&str; 9] = [
    "_rad",
    "_rad_per_s",
    "_m",
    "_s",
    "_J",
    "_N_s",
    "_N_m_per_rad",
    "_N_m_s_per_rad",
    "_N2_m2_s",
];

type Table = (Vec<String>, Vec<BTreeMap<String, String>>);

fn read(path: &Path) -> Table {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| {
            header
                .iter()
                .cloned()
                .zip(rec.unwrap().iter().map(String::from))
                .collect()
        })
        .collect();
    (header, rows)
}

fn num(row: &BTreeMap<String, String>, col: &str) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|_| panic!("{col} = '{}' is not a number", row[col]))
}

fn run(args: &[&str]) {
    let (code, _, stderr) = stepwise(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
}

/// `walk`, `plan` and `simulate` on their defaults, into `dir`.
fn outputs(dir: &Path) {
    let d = |s: &str| dir.join(s).display().to_string();
    run(&["walk", "--quiet", "--out", &d("walk")]);
    run(&["plan", "--out", &d("plan")]);
    run(&["simulate", "--steps", "4", "--out", &d("simulate")]);
}

/// A two-point sweep of two controllers, into `dir/sweep`.
fn sweep(dir: &Path) {
    let spec = dir.join("spec.toml");
    std::fs::write(
        &spec,
        "controllers = [\"passive\", \"footholds-first-lqr\"]\n[set]\n\"walk.steps\" = 3\n\
         [[cases]]\nname = \"leg\"\n[[cases.vary]]\n\"plant.l\" = [0.98, 1.02]\n",
    )
    .unwrap();
    let out = dir.join("sweep").display().to_string();
    run(&["sweep", spec.to_str().unwrap(), "--out", &out, "--quiet"]);
}

#[test]
fn every_column_with_a_unit_names_it_and_no_cell_is_a_negative_zero() {
    let tmp = tempfile::tempdir().unwrap();
    outputs(tmp.path());
    sweep(tmp.path());
    let paper = tmp.path().join("paper").display().to_string();
    run(&["paper", "--repeat", "3", "--out", &paper]);
    let mut files = 0;
    for sub in ["walk", "plan", "simulate", "sweep", "paper"] {
        for entry in std::fs::read_dir(tmp.path().join(sub)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "csv") {
                continue;
            }
            files += 1;
            let (header, rows) = read(&path);
            for col in &header {
                // A sweep's varied keys keep their scenario names.
                let unit = UNITS.iter().any(|u| col.ends_with(u)) || col.contains('.');
                assert!(
                    unit || UNITLESS.contains(&col.as_str()),
                    "{}: column {col} names no unit",
                    path.display()
                );
            }
            for row in &rows {
                for (col, cell) in row {
                    assert!(
                        cell != "-0.0" && cell != "-0",
                        "{}: {col} = {cell}",
                        path.display()
                    );
                }
            }
        }
    }
    assert_eq!(files, 5 + 3 + 2 + 2 + 3);
}

#[test]
fn a_negative_zero_in_the_input_is_written_as_zero() {
    // θ̇st = −0 is a valid start (the walker falls back at once); its row
    // in steps.csv holds that state.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sim");
    run(&[
        "simulate",
        "--steps",
        "1",
        "--state",
        "0.3,-0,1.8",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (_, rows) = read(&out.join("steps.csv"));
    assert_eq!(rows[0]["dtheta_st_rad_per_s"], "0.0");
}

/// In a file of steps: the foothold of step `n` is the trailing toe `p` of
/// step `n + 1`, one step length ahead of step `n`'s own `p`.
fn footholds_chain(rows: &[BTreeMap<String, String>], what: &str) {
    for w in rows.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert_eq!(
            num(b, "step"),
            num(a, "step") + 1.0,
            "{what}: steps in order"
        );
        assert_eq!(
            a["foothold_m"], b["p_m"],
            "{what}: foothold of step {} is the trailing toe of the next",
            a["step"]
        );
        let stride = num(a, "foothold_m") - num(a, "p_m");
        assert!(
            stride > 0.3 && stride < 0.8,
            "{what}: step {}: foothold − p = {stride} m is a step length",
            a["step"]
        );
    }
}

#[test]
fn walk_plan_and_simulate_number_steps_alike_and_foothold_is_the_stance_toe() {
    let tmp = tempfile::tempdir().unwrap();
    outputs(tmp.path());
    let dir = |s: &str| tmp.path().join(s);

    // walk: steps, trajectory and plans agree on the stance toe of step n.
    let (_, steps) = read(&dir("walk").join("steps.csv"));
    footholds_chain(&steps, "walk steps.csv");
    assert_eq!(steps[0]["step"], "0");
    assert_eq!(
        num(&steps[0], "t_start_s"),
        0.0,
        "step 0 begins at touchdown 0, at t = 0"
    );
    let (_, traj) = read(&dir("walk").join("trajectory.csv"));
    for s in &traj {
        let n: usize = s["step"].parse().unwrap();
        assert_eq!(
            s["foothold_m"], steps[n]["foothold_m"],
            "walk trajectory at t = {}",
            s["t_s"]
        );
    }
    let (_, plans) = read(&dir("walk").join("plans.csv"));
    for p in plans.iter().filter(|p| p["k"] == "0") {
        let n: usize = p["step"].parse().unwrap();
        assert_eq!(
            p["foothold_m"], steps[n]["foothold_m"],
            "plan made at step {n}, k = 0"
        );
    }

    // simulate: the same chain, the same trajectory column.
    let (_, sim) = read(&dir("simulate").join("steps.csv"));
    footholds_chain(&sim, "simulate steps.csv");
    assert_eq!(
        sim.len(),
        4 + 1,
        "4 steps and the touchdown the last one ended in"
    );
    assert_eq!(sim[4]["outcome"], "");
    for w in sim.windows(2) {
        let end = num(&w[0], "t_start_s") + num(&w[0], "duration_s");
        assert!(
            (end - num(&w[1], "t_start_s")).abs() < 1e-12,
            "step n + 1 begins where step n ends"
        );
    }
    let (_, traj) = read(&dir("simulate").join("trajectory.csv"));
    for s in &traj {
        let n: usize = s["step"].parse().unwrap();
        assert_eq!(
            s["foothold_m"], sim[n]["foothold_m"],
            "simulate trajectory at t = {}",
            s["t_s"]
        );
    }

    // plan: footholds.csv's step n is steps.csv's foothold of step n, and
    // the paper scenario's first foothold is walk's (both at s = 0).
    let (_, plan) = read(&dir("plan").join("steps.csv"));
    footholds_chain(&plan, "plan steps.csv");
    let (_, feet) = read(&dir("plan").join("footholds.csv"));
    let last = feet.iter().map(|f| num(f, "iteration")).fold(0.0, f64::max);
    let optimised: Vec<_> = feet
        .iter()
        .filter(|f| num(f, "iteration") == last)
        .collect();
    assert_eq!(optimised.len(), plan.len() - 1);
    for (f, s) in optimised.iter().zip(&plan) {
        assert_eq!(f["step"], s["step"]);
        assert_eq!(f["foothold_m"], s["foothold_m"], "plan step {}", s["step"]);
    }
    assert_eq!(optimised[0]["step"], "0");
    assert_eq!(
        num(optimised[0], "foothold_m"),
        num(&steps[0], "foothold_m")
    );
}
