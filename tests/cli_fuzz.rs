//! Property test over the command line: random values from extreme ranges,
//! NaN and ±inf for `step`, `linearize`, `simulate`, `fixed-point` and a
//! small random `walk --scenario`. Every run ends within a fixed time, with
//! exit status 0 (done) or 1 (a one-line error), never a signal, a panic
//! or a hang.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a run may take before it counts as a hang.
const LIMIT: Duration = Duration::from_secs(20);

/// Numbers a user might type, and the ones that break arithmetic.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-300".to_string()),
        Just("0".to_string()),
        Just("3e7".to_string()),
        (-1e3f64..1e3).prop_map(|v| format!("{v}")),
        (-3.0f64..3.0).prop_map(|v| format!("{v}")),
        (-300i32..300).prop_map(|e| format!("1e{e}")),
    ]
}

fn list(n: usize) -> impl Strategy<Value = String> {
    prop::collection::vec(number(), n).prop_map(|v| v.join(","))
}

/// Runs `stepwise args` in `dir`; returns the exit code, or fails the case
/// on a signal or a run over [`LIMIT`].
fn run(args: &[String], dir: &std::path::Path) -> Result<i32, TestCaseError> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("run stepwise");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status
                .code()
                .ok_or_else(|| TestCaseError::fail(format!("{args:?}: ended by a signal")));
        }
        if start.elapsed() > LIMIT {
            child.kill().ok();
            child.wait().ok();
            return Err(TestCaseError::fail(format!(
                "{args:?}: still running after {LIMIT:?}"
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A command line: the subcommand and its arguments.
fn command() -> impl Strategy<Value = Vec<String>> {
    let slope = prop_oneof![
        number(),
        Just("0.0523".to_string()),
        (0.0f64..1.6).prop_map(|v| format!("{v}"))
    ];
    let fast = any::<bool>();
    prop_oneof![
        (slope.clone(), fast).prop_map(|(s, f)| {
            let mut v = vec!["fixed-point".into(), format!("--slope={s}")];
            if f {
                v.push("--fast".into());
            }
            v
        }),
        (list(3), list(6), fast).prop_map(|(x, u, f)| {
            let mut v = vec![
                "step".into(),
                format!("--state={x}"),
                format!("--controls={u}"),
            ];
            if f {
                v.push("--fast".into());
            }
            v
        }),
        (
            list(3),
            prop_oneof![Just("all"), Just("analytic"), Just("dual")]
        )
            .prop_map(|(x, m)| vec![
                "linearize".into(),
                format!("--state={x}"),
                format!("--method={m}")
            ]),
        (list(3), 0usize..4, number(), fast).prop_map(|(x, n, dt, f)| {
            let mut v = vec![
                "simulate".into(),
                format!("--state={x}"),
                format!("--steps={n}"),
                format!("--dt={dt}"),
                "--out=sim".into(),
            ];
            if f {
                v.push("--fast".into());
            }
            v
        }),
    ]
}

/// A small scenario with random start offsets, slope, push and solver
/// settings.
fn scenario() -> impl Strategy<Value = String> {
    (list(3), number(), number(), number(), 1usize..4, 0usize..60).prop_map(
        |(offset, slope, impulse, time, horizon, iterations)| {
            format!(
                "name = \"fuzz\"\nseed = 1\n[walk]\nsteps = 2\nhorizon = {horizon}\n\
                 [start]\noffset = [{offset}]\n[model]\nslope = {slope}\n\
                 [terrain.grid]\nstart = -1.0\nend = 4.0\nspacing = 0.05\n\
                 [[pushes]]\nstep = 1\ntime = {time}\nimpulse = {impulse}\n\
                 [solver]\nmax_iterations = {iterations}\n"
            )
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    #[test]
    fn every_command_ends_in_time_with_exit_0_or_1(args in command()) {
        let dir = tempfile::tempdir().unwrap();
        let code = run(&args, dir.path())?;
        prop_assert!(code == 0 || code == 1, "{args:?}: exit {code}");
    }

    #[test]
    fn every_walk_scenario_ends_in_time_with_exit_0_or_1(text in scenario()) {
        let dir = tempfile::tempdir().unwrap();
        // TOML spells NaN `nan` (inf and -inf as Rust does).
        let text = text.replace("NaN", "nan");
        std::fs::write(dir.path().join("s.toml"), &text).unwrap();
        let args: Vec<String> = ["walk", "--scenario", "s.toml", "--out", "out"]
            .iter().map(|s| s.to_string()).collect();
        let code = run(&args, dir.path())?;
        prop_assert!(code == 0 || code == 1, "{text}: exit {code}");
    }
}

fn stepwise_in(dir: &std::path::Path, args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run stepwise");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn simulate_with_zero_steps_errors_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = stepwise_in(dir.path(), &["simulate", "--steps", "0", "--out", "sim"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("steps = 0"), "{err}");
    assert!(!dir.path().join("sim").exists());
}

#[test]
fn timing_zero_or_a_billion_repeats_is_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    for (repeat, says) in [("0", "repeat = 0"), ("1000000000", "repeat = 1e9")] {
        let (code, err) = stepwise_in(dir.path(), &["linearize", "--bench", "--repeat", repeat]);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains(says), "{err}");
    }
}

#[test]
fn an_endless_scenario_file_ends_with_an_error() {
    if !std::path::Path::new("/dev/zero").exists() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    let (code, err) = stepwise_in(
        dir.path(),
        &["walk", "--scenario", "/dev/zero", "--out", "o"],
    );
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("larger than the limit"), "{err}");
    assert!(start.elapsed() < LIMIT);
}
