//! The SLIP walk's report (issue 14): the page carries the plant's
//! integrated trajectory of every step and phase, whose states agree with
//! the walk's apexes and footholds and obey the model's phase guards; the
//! push and a fall are on it; `walk --model slip --out` writes it, refuses
//! a bad folder, and the same run gives the same bytes.

mod common;
use common::stepwise;
use stepwise::models::slip::scenario::{DEFAULT, SlipScenario};
use stepwise::report::render_html;
use stepwise::report::slip::{SlipFrame, SlipReportData, report_data};

const DATA_OPEN: &str = "<script type=\"application/json\" id=\"report-data\">\n";

/// The data embedded in a page, parsed back.
fn embedded(page: &str) -> SlipReportData {
    let start = page.find(DATA_OPEN).expect("data script") + DATA_OPEN.len();
    let len = page[start..].find("</script>").expect("closed");
    serde_json::from_str(&page[start..start + len]).expect("the page's data is SLIP report data")
}

fn frames_of(frames: &[SlipFrame], step: usize, phase: usize) -> Vec<SlipFrame> {
    frames
        .iter()
        .filter(|f| f.step == step && f.phase == phase)
        .copied()
        .collect()
}

fn leg(f: &SlipFrame) -> f64 {
    (f.x_m - f.foot_x_m).hypot(f.z_m - f.foot_z_m)
}

#[test]
fn the_page_animates_every_step_from_the_integrated_trajectory_of_the_walk() {
    let sc = SlipScenario::default_scenario().unwrap();
    let episode = sc.run().unwrap();
    assert_eq!(episode.fell_at(), None);
    let page = render_html(&report_data(&sc, &episode)).unwrap();
    assert!(page.contains("\"kind\":\"slip\""));
    let data = embedded(&page);
    let run = &data.runs[0];
    let r0 = sc.slip.params.r0;
    assert_eq!(data.model.rest_length_m, r0);
    assert!(!run.fell);
    assert_eq!(run.footholds.len(), episode.steps.len());
    for (n, step) in episode.steps.iter().enumerate() {
        let x_next = step.x_next.unwrap();
        let phases: Vec<Vec<SlipFrame>> = (0..4).map(|i| frames_of(&run.frames, n, i)).collect();
        for (i, p) in phases.iter().enumerate() {
            // the exact ends of the phase and the 100 Hz grid between them
            assert!(p.len() >= 2, "step {n} phase {i}: {} frames", p.len());
            for w in p.windows(2) {
                assert!(w[1].t - w[0].t <= 0.01 + 1e-9, "step {n} phase {i}: gap");
            }
        }
        // The apex the step starts from (after any push): body, speed, and the
        // leg placed at the step's touchdown angle.
        let apex = phases[0][0];
        assert_eq!(apex.t, step.t_start);
        assert_eq!(
            [apex.z_m, apex.xdot_m_per_s, apex.x_m],
            [step.x[0], step.x[1], step.x[2]]
        );
        assert!((apex.leg_angle_rad - step.u[0]).abs() < 1e-12);
        assert!((leg(&apex) - r0).abs() < 1e-12);
        // Touchdown: the foot on the ground at rest length, where the step's
        // foothold is.
        let touchdown = phases[1][0];
        assert!(
            touchdown.foot_z_m.abs() < 1e-9,
            "step {n}: foot at {}",
            touchdown.foot_z_m
        );
        assert!(
            (leg(&touchdown) - r0).abs() < 1e-9,
            "step {n}: leg {}",
            leg(&touchdown)
        );
        assert_eq!(touchdown.foot_x_m, x_next[3]);
        assert_eq!(run.footholds[n].s, x_next[3]);
        assert_eq!(
            run.footholds[n].cost.to_bits(),
            step.foothold_cost.to_bits()
        );
        // The spring compresses in stance and is back at rest length at lift-off.
        let shortest = phases[1].last().unwrap();
        assert!(
            shortest.leg_length_m < r0 - 0.05,
            "step {n}: {}",
            shortest.leg_length_m
        );
        assert!(
            phases[1]
                .iter()
                .all(|f| (f.foot_x_m - x_next[3]).abs() < 1e-12)
        );
        let lift_off = phases[2].last().unwrap();
        assert!((leg(lift_off) - r0).abs() < 1e-9);
        // In ascending flight the drawn leg is held at rest length and its
        // lift-off angle.
        for f in &phases[3] {
            assert_eq!(
                (f.leg_length_m, f.leg_angle_rad),
                (r0, lift_off.leg_angle_rad)
            );
        }
        // The next apex: vertical speed zero, the state the walk logged.
        let next = phases[3].last().unwrap();
        assert!(
            next.zdot_m_per_s.abs() < 1e-9,
            "step {n}: ż = {}",
            next.zdot_m_per_s
        );
        assert_eq!(
            [next.z_m, next.xdot_m_per_s, next.x_m],
            [x_next[0], x_next[1], x_next[2]]
        );
        assert!((next.t - (step.t_start + step.duration)).abs() < 1e-12);
    }
    // The push: at the apex of its step, with the scenario's impulse.
    let push = &sc.spec.pushes[0];
    let d = &run.disturbances[0];
    assert_eq!(
        (d.kind.as_str(), d.step, d.magnitude),
        ("push", push.step, push.impulse)
    );
    assert_eq!(d.t, episode.steps[push.step].t_start);
    // The per-step plots: apexes and controls against the gait.
    let series = |name: &str| run.series.iter().find(|s| s.series.name == name).unwrap();
    let z = series("apex height z");
    assert_eq!(z.reference, Some(sc.gait.x_apex[0]));
    let z_logged: Vec<f64> = episode.steps.iter().map(|s| s.x[0]).collect();
    assert_eq!(z.series.y, z_logged);
    let speed = series("apex forward speed ẋ");
    let before = episode.steps[push.step - 1].x_next.unwrap()[1];
    let jump = speed.series.y[push.step] - before;
    assert!(
        (jump - push.impulse / sc.slip.params.m).abs() < 1e-12,
        "ẋ jump {jump}"
    );
    assert_eq!(
        series("touchdown angle θ").series.y[3],
        episode.steps[3].u[0]
    );
    assert_eq!(
        series("energy control e").series.y[3],
        episode.steps[3].u[1]
    );
    assert_eq!(series("foothold cost").series.y.len(), episode.steps.len());
    // Each replan's ghosts: its planned footholds, the first one this step's.
    assert_eq!(run.plans.len(), episode.steps.len());
    assert_eq!(run.plans[5].footholds.len(), sc.problem.horizon);
    assert!((run.plans[5].footholds[0] - run.footholds[5].s).abs() < 0.05);
}

#[test]
fn a_fall_ends_the_animation_where_the_plant_fell() {
    let text = DEFAULT.replace("impulse = -60.0", "impulse = -300.0");
    let sc = SlipScenario::from_str(&text, "fall.toml", std::path::Path::new(".")).unwrap();
    let episode = sc.run().unwrap();
    let k = episode.fell_at().expect("a 300 N·s push is a fall");
    let data = embedded(&render_html(&report_data(&sc, &episode)).unwrap());
    let run = &data.runs[0];
    assert!(run.fell);
    let reason = episode.steps[k].outcome.strip_prefix("fell: ").unwrap();
    assert_eq!(run.outcome, format!("fell in step {k}: {reason}"));
    let last = run.frames.last().unwrap();
    assert_eq!(last.step, k);
    let fallen = &episode.steps[k];
    assert!((last.t - (fallen.t_start + fallen.duration)).abs() < 1e-12);
    // the steps before it are drawn whole, the fallen one up to the fall
    assert!(run.frames.iter().any(|f| f.step == k - 1 && f.phase == 3));
    assert!(!run.frames.iter().any(|f| f.step > k));
    assert_eq!(run.series[0].series.y.len(), k + 1);
    assert_eq!(
        run.series[4].series.y.len(),
        k,
        "no foothold cost for the fall"
    );
}

#[test]
fn bad_report_data_is_an_error_naming_the_field() {
    let sc = SlipScenario::default_scenario().unwrap();
    let episode = sc.run().unwrap();
    let mut data = report_data(&sc, &episode);
    data.runs[0].frames[7].z_m = f64::NAN;
    let err = render_html(&data).unwrap_err().to_string();
    assert_eq!(err, "runs[0].frames[7].z_m is not finite (NaN)");
    let mut data = report_data(&sc, &episode);
    data.runs[0].frames[3].phase = 4;
    let err = render_html(&data).unwrap_err().to_string();
    assert!(
        err.starts_with("invalid runs[0].frames[3].phase = 4"),
        "{err}"
    );
    let mut data = report_data(&sc, &episode);
    data.runs[0].series[0].reference = Some(f64::INFINITY);
    let err = render_html(&data).unwrap_err().to_string();
    assert_eq!(err, "runs[0].series[0].reference is not finite (inf)");
}

#[test]
fn walk_model_slip_writes_the_report_and_refuses_a_bad_out() {
    let dir = std::env::temp_dir().join(format!("stepwise-slip-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    let (code, stdout, stderr) = stepwise(&["walk", "--model", "slip", "--quiet", "--out", out_s]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("report.html"), "{stdout}");
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    let data = embedded(&page);
    assert_eq!(data.runs[0].footholds.len(), 20);
    // trajectory.csv: the frames' states, one row per frame
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("step,phase,t_s,x_m,z_m,xdot_m_per_s,zdot_m_per_s,foot_x_m,foot_z_m")
    );
    assert_eq!(lines.count(), data.runs[0].frames.len());
    // the same run, the same bytes
    let (code, _, _) = stepwise(&["walk", "--model", "slip", "--quiet", "--out", out_s]);
    assert_eq!(code, 0);
    assert_eq!(
        page,
        std::fs::read_to_string(out.join("report.html")).unwrap()
    );
    // --out naming a file, or a folder under a file: one line, nothing written
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    for bad in [file.clone(), file.join("sub")] {
        let (code, stdout, stderr) =
            stepwise(&["walk", "--model", "slip", "--out", bad.to_str().unwrap()]);
        assert_ne!(code, 0);
        assert!(stdout.is_empty(), "{stdout}");
        assert!(
            stderr.contains("--out")
                && stderr.contains("a-file")
                && stderr.contains("not a folder"),
            "{stderr}"
        );
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    std::fs::remove_dir_all(dir).ok();
}
