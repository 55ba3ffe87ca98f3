//! Issue 12, a new user's friction: output folders checked before any work,
//! console zeros without a sign, `fixed-point` on an unstable gait, terrain
//! commands that say what they wrote, `terrain show --scenario`, footholds
//! off the map named, and the report's data for the obstacle marker and the
//! reaction's gains.

use std::path::{Path, PathBuf};

mod common;
use common::stepwise;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("stepwise-friction-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn repo(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(p)
        .display()
        .to_string()
}

#[test]
fn an_out_path_that_is_a_file_fails_at_once() {
    let d = scratch("outfile");
    let file = d.join("taken");
    std::fs::write(&file, b"keep me").unwrap();
    let f = file.display().to_string();
    let below = file.join("sub").display().to_string();
    for args in [
        vec!["walk", "--out", &f],
        vec!["plan", "--out", &f],
        vec!["simulate", "--steps", "2", "--out", &f],
        vec!["paper", "--out", &f],
        vec!["walk", "--quiet", "--out", &below],
    ] {
        let (code, out, err) = stepwise(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        assert!(
            err.contains("taken") && err.contains("not a folder"),
            "{args:?}: {err}"
        );
        // The check comes first: no walk table, no plan printed.
        assert!(out.is_empty(), "{args:?} printed before failing:\n{out}");
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"keep me");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn fixed_point_says_when_the_gait_is_unstable() {
    let (code, out, err) = stepwise(&["fixed-point", "--slope", "0.0873"]);
    assert_eq!(code, 0, "{err}");
    let line = out.lines().find(|l| l.contains("UNSTABLE")).expect(&out);
    assert!(line.contains("|λ| = 1.54"), "{line}");
    let (_, out, _) = stepwise(&["fixed-point", "--slope", "0.0873", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["stable"], false);
    assert!((v["largest_eigenvalue_modulus"].as_f64().unwrap() - 1.54).abs() < 0.01);
    let (_, out, _) = stepwise(&["fixed-point", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["stable"], true);
    let (_, out, _) = stepwise(&["fixed-point"]);
    assert!(
        out.contains("stable: largest |λ|") && !out.contains("UNSTABLE"),
        "{out}"
    );
}

#[test]
fn terrain_commands_say_what_they_wrote_and_name_off_map_footholds() {
    let d = scratch("terrain");
    let csv = d.join("rocky.csv");
    let (code, out, err) = stepwise(&[
        "terrain",
        "generate",
        "--spec",
        &repo("examples/terrain/rocky.toml"),
        "--out",
        &csv.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    let n = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert!(
        out.contains("wrote") && out.contains(&format!("{n} points")),
        "{out}"
    );

    let png = d.join("fig.png");
    let (code, out, err) = stepwise(&[
        "terrain",
        "show",
        "--map",
        &csv.display().to_string(),
        "--footholds",
        "1,99.5,-7",
        "--out",
        &png.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(png.exists());
    assert!(out.contains("1 of 3 footholds drawn"), "{out}");
    let line = out.lines().find(|l| l.contains("not drawn")).expect(&out);
    assert!(
        line.contains("99.5") && line.contains("-7") && !line.contains(" 1,"),
        "{line}"
    );

    // A scenario instead of a map: its terrain and perception window.
    let svg = d.join("scenario.svg");
    let (code, out, err) = stepwise(&[
        "terrain",
        "show",
        "--scenario",
        &repo("scenarios/default.toml"),
        "--footholds",
        "3",
        "--out",
        &svg.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote"), "{out}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("perception window"),
        "the scenario's window is drawn"
    );
    assert!(text.contains("default.toml"));
    // --map and --scenario together are refused
    let (code, _, err) = stepwise(&[
        "terrain",
        "show",
        "--map",
        &csv.display().to_string(),
        "--scenario",
        &repo("scenarios/default.toml"),
        "--out",
        &svg.display().to_string(),
    ]);
    assert_eq!(code, 2, "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_default_walk_prints_no_negative_zero_and_places_the_obstacle() {
    let d = scratch("walk");
    let (code, out, err) = stepwise(&["walk", "--out", &d.display().to_string()]);
    assert_eq!(code, 0, "{err}");
    for cell in out.split_whitespace() {
        let neg_zero = cell.starts_with("-0") && cell.parse::<f64>().is_ok_and(|v| v == 0.0);
        assert!(!neg_zero, "a console cell reads {cell}:\n{out}");
    }
    let html = std::fs::read_to_string(d.join("report.html")).unwrap();
    // The obstacle marker has its place along the ground.
    let at = html
        .find("\"kind\":\"obstacle\"")
        .expect("an obstacle event");
    let ev = &html[at..at + html[at..].find('}').unwrap()];
    let s: f64 = ev.split("\"s\":").nth(1).expect(ev).parse().expect(ev);
    assert!(s > 0.0 && s < 30.0, "{ev}");
    // The reaction's gains are named, with units.
    assert!(html.contains("kp1") && html.contains("N·m/rad") && html.contains("N·m·s/rad"));
    std::fs::remove_dir_all(&d).unwrap();
}
