//! The walk report page: deterministic bytes, embedded data that round-trips,
//! escaping, size, and validation errors that name the field.

use stepwise::report::{
    Disturbance, Foothold, Frame, ModelInfo, Plan, ReportData, ReportError, RunData, Series,
    TerrainProfile, downsample_frames, render_html, write_html,
};

const DATA_OPEN: &str = "<script type=\"application/json\" id=\"report-data\">\n";

/// A synthetic walk: `steps` steps of 0.734 s sampled at 60 Hz, a 10-step plan
/// per step, one push, three per-step series, for each of `names`.
fn synthetic(steps: usize, names: &[&str]) -> ReportData {
    let gamma: f64 = 0.0523599;
    let period = 0.734;
    let stride = 0.535;
    let runs = names
        .iter()
        .enumerate()
        .map(|(r, name)| {
            let mut frames = Vec::new();
            for n in 0..steps {
                let samples = (period * 60.0_f64).ceil() as usize;
                for k in 0..=samples {
                    let tau = (k as f64 / 60.0).min(period);
                    let u = tau / period;
                    frames.push(Frame {
                        t: n as f64 * period + tau,
                        step: n,
                        stance_toe_s: 0.5 + n as f64 * stride,
                        theta_st: -0.2187 + 0.5421 * u,
                        theta_sw: 0.3234 - 0.5421 * (1.0 - (std::f64::consts::PI * u).cos()) / 2.0
                            + 0.001 * r as f64,
                    });
                }
            }
            let step_x: Vec<f64> = (0..steps).map(|n| n as f64).collect();
            RunData {
                name: name.to_string(),
                outcome: format!("walked {steps} steps"),
                fell: false,
                frames,
                footholds: (0..=steps)
                    .map(|n| Foothold {
                        step: n,
                        s: 0.5 + n as f64 * stride,
                        cost: 0.05 + 0.3 * (n as f64).sin().abs(),
                    })
                    .collect(),
                plans: (0..steps)
                    .map(|n| Plan {
                        step: n,
                        footholds: (1..=10)
                            .map(|k| 0.5 + (n + k) as f64 * stride + 0.01 * k as f64)
                            .collect(),
                    })
                    .collect(),
                disturbances: vec![Disturbance {
                    step: 10,
                    t: 10.0 * period + 0.3,
                    kind: "push".into(),
                    magnitude: 4.0,
                    label: "push 4 N·s".into(),
                    s: None,
                }],
                series: ["foothold cost", "deviation", "energy"]
                    .iter()
                    .map(|s| Series {
                        name: s.to_string(),
                        unit: "-".into(),
                        x: step_x.clone(),
                        y: step_x.iter().map(|x| (x * 0.7).cos() / (1.0 + x)).collect(),
                    })
                    .collect(),
                summary: vec![
                    ("steps".into(), steps.to_string()),
                    ("total cost".into(), "4.2".into()),
                ],
            }
        })
        .collect();
    let s: Vec<f64> = (0..=400).map(|i| i as f64 * 0.05).collect();
    ReportData {
        title: "synthetic walk".into(),
        model: ModelInfo {
            leg_length_m: 1.0,
            slope_rad: gamma,
            hip_mass_kg: 10.0,
            leg_mass_kg: 5.0,
            leg_mass_from_hip_m: 0.5,
        },
        terrain: TerrainProfile {
            cost: s
                .iter()
                .map(|s| 0.05 + (-(s - 3.0f64).powi(2) * 8.0).exp())
                .collect(),
            s,
        },
        runs,
    }
}

fn small() -> ReportData {
    synthetic(3, &["unified", "passive"])
}

/// The JSON text between the data script's tags.
fn embedded_json(page: &str) -> &str {
    let start = page.find(DATA_OPEN).expect("data script present") + DATA_OPEN.len();
    let len = page[start..].find("</script>").expect("data script closed");
    &page[start..start + len]
}

#[test]
fn rendering_is_deterministic() {
    let data = synthetic(30, &["unified", "footholds-first", "passive"]);
    let a = render_html(&data).unwrap();
    let b = render_html(&data.clone()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn embedded_json_round_trips() {
    let data = synthetic(30, &["unified", "passive"]);
    let page = render_html(&data).unwrap();
    let back: ReportData = serde_json::from_str(embedded_json(&page)).unwrap();
    assert_eq!(back.runs.len(), data.runs.len());
    assert_eq!(back.title, data.title);
    assert_eq!(back.runs[1].summary, data.runs[1].summary);
    assert_eq!(back.runs[0].frames.len(), data.runs[0].frames.len());
    // serde_json's default float parser may differ from the shortest printed
    // form by one ulp (browsers parse exactly); allow that, nothing more.
    let close = |a: f64, b: f64| (a - b).abs() <= 2.0 * f64::EPSILON * a.abs().max(b.abs());
    for (fa, fb) in back.runs[0].frames.iter().zip(&data.runs[0].frames) {
        assert_eq!(fa.step, fb.step);
        assert!(close(fa.t, fb.t) && close(fa.theta_st, fb.theta_st));
        assert!(close(fa.theta_sw, fb.theta_sw) && close(fa.stance_toe_s, fb.stance_toe_s));
    }
    assert_eq!(back.runs[0].plans.len(), data.runs[0].plans.len());
    assert_eq!(back.runs[0].disturbances[0].label, "push 4 N·s");
}

#[test]
fn script_end_tag_in_strings_cannot_break_out() {
    let evil = "</script><script>alert(1)</script><!-- & \u{2028}";
    let mut data = small();
    data.title = evil.into();
    data.runs[0].name = evil.into();
    data.runs[0].outcome = "</SCRIPT >".into();
    data.runs[1].summary.push((evil.into(), evil.into()));
    let page = render_html(&data).unwrap();
    let clean = render_html(&small()).unwrap();
    let count = |p: &str| p.to_ascii_lowercase().matches("</script").count();
    assert_eq!(count(&page), count(&clean), "no extra script end tag");
    assert_eq!(
        page.matches("<script").count(),
        clean.matches("<script").count()
    );
    let json = embedded_json(&page);
    assert!(!json.contains('<') && !json.contains('>'));
    let back: ReportData = serde_json::from_str(json).unwrap();
    assert_eq!(back.title, evil);
    assert_eq!(back.runs[0].name, evil);
    assert_eq!(back.runs[0].outcome, "</SCRIPT >");
    assert!(page.contains("<title>&lt;/script&gt;&lt;script&gt;alert(1)"));
}

#[test]
fn thirty_step_compare_walk_stays_well_under_two_megabytes() {
    let data = synthetic(30, &["unified", "footholds-first", "passive"]);
    let frames: usize = data.runs.iter().map(|r| r.frames.len()).sum();
    assert!(
        frames > 3 * 30 * 44,
        "the test walk is realistically sampled"
    );
    let page = render_html(&data).unwrap();
    assert!(page.len() < 1_000_000, "page is {} bytes", page.len());
}

#[test]
fn page_is_self_contained() {
    let page = render_html(&small()).unwrap();
    let lower = page.to_ascii_lowercase();
    for needle in ["http://", "https://", "src=", "<link", "@import", "url("] {
        assert!(!lower.contains(needle), "page contains {needle:?}");
    }
    assert!(lower.contains("content-security-policy"));
}

fn field_of(err: ReportError) -> String {
    match err {
        ReportError::NonFinite { field, .. }
        | ReportError::LengthMismatch { field, .. }
        | ReportError::Decreasing { field, .. }
        | ReportError::Empty { field }
        | ReportError::InvalidValue { field, .. } => field,
        other => panic!("unexpected error {other}"),
    }
}

#[test]
fn nan_in_a_frame_names_the_field() {
    let mut data = small();
    data.runs[1].frames[5].theta_sw = f64::NAN;
    let err = render_html(&data).unwrap_err();
    assert!(
        err.to_string().contains("runs[1].frames[5].theta_sw"),
        "{err}"
    );
    assert!(matches!(err, ReportError::NonFinite { .. }));
    let mut data = small();
    data.runs[0].frames[2].t = f64::INFINITY;
    assert_eq!(
        field_of(render_html(&data).unwrap_err()),
        "runs[0].frames[2].t"
    );
}

#[test]
fn mismatched_series_lengths_name_the_field() {
    let mut data = small();
    data.runs[0].series[1].y.pop();
    let err = render_html(&data).unwrap_err();
    assert!(err.to_string().contains("runs[0].series[1].y"), "{err}");
    match err {
        ReportError::LengthMismatch {
            expected, found, ..
        } => assert_eq!((expected, found), (3, 2)),
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn other_invalid_data_is_rejected_with_its_field() {
    type Breaker = Box<dyn Fn(&mut ReportData)>;
    let cases: Vec<(Breaker, &str)> = vec![
        (Box::new(|d| d.runs.clear()), "runs"),
        (Box::new(|d| d.runs[0].frames.clear()), "runs[0].frames"),
        (
            Box::new(|d| d.model.leg_length_m = 0.0),
            "model.leg_length_m",
        ),
        (Box::new(|d| d.model.slope_rad = 1.0), "model.slope_rad"),
        (
            Box::new(|d| d.terrain.cost.pop().map(|_| ()).unwrap()),
            "terrain.cost",
        ),
        (Box::new(|d| d.terrain.s[3] = -1.0), "terrain.s[3]"),
        (
            Box::new(|d| d.runs[1].frames[4].t = -1.0),
            "runs[1].frames[4].t",
        ),
        (
            Box::new(|d| d.runs[0].footholds[1].cost = f64::NAN),
            "runs[0].footholds[1].cost",
        ),
        (
            Box::new(|d| d.runs[0].plans[0].footholds[2] = f64::NAN),
            "runs[0].plans[0].footholds[2]",
        ),
        (
            Box::new(|d| d.runs[1].disturbances[0].t = f64::NAN),
            "runs[1].disturbances[0].t",
        ),
    ];
    for (break_it, field) in cases {
        let mut data = small();
        break_it(&mut data);
        assert_eq!(field_of(render_html(&data).unwrap_err()), field);
    }
}

#[test]
fn write_html_writes_atomically_and_reports_the_path() {
    let dir = std::env::temp_dir().join(format!("stepwise-report-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("report.html");
    std::fs::write(&path, "old").unwrap();
    write_html(&small(), &path).unwrap();
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        render_html(&small()).unwrap()
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left behind");

    let missing = dir.join("no-such-dir").join("report.html");
    match write_html(&small(), &missing).unwrap_err() {
        ReportError::Io { path, .. } => assert_eq!(path, missing),
        other => panic!("unexpected {other}"),
    }
    // invalid data never touches the file
    let mut bad = small();
    bad.runs[0].frames[0].theta_st = f64::NAN;
    assert!(write_html(&bad, &path).is_err());
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        render_html(&small()).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn downsampling_keeps_every_step_boundary() {
    let fine: Vec<Frame> = (0..2000)
        .map(|i| Frame {
            t: i as f64 * 1e-3,
            step: i / 700,
            stance_toe_s: (i / 700) as f64 * 0.5,
            theta_st: i as f64 * 1e-4,
            theta_sw: 0.0,
        })
        .collect();
    let thin = downsample_frames(&fine, 1.0 / 60.0);
    assert!(thin.len() < 140, "{} frames", thin.len());
    for boundary in [0, 699, 700, 1399, 1400, 1999] {
        assert!(thin.contains(&fine[boundary]), "frame {boundary} kept");
    }
    assert!(thin.windows(2).all(|w| w[0].t <= w[1].t));
    assert_eq!(downsample_frames(&fine, 0.0).len(), fine.len());
}

#[test]
fn a_disturbance_place_along_the_ground_is_optional_and_checked() {
    // Without `s` the JSON has no such key (older pages and data unchanged).
    let data = small();
    let page = render_html(&data).unwrap();
    let json: serde_json::Value = serde_json::from_str(embedded_json(&page)).unwrap();
    let d = &json["runs"][0]["disturbances"][0];
    assert!(d.is_object() && d.get("s").is_none(), "{d}");
    // With it, it is embedded for the page to draw the marker there.
    let mut data = small();
    data.runs[0].disturbances[0].kind = "obstacle".into();
    data.runs[0].disturbances[0].s = Some(7.25);
    let page = render_html(&data).unwrap();
    let json: serde_json::Value = serde_json::from_str(embedded_json(&page)).unwrap();
    assert_eq!(json["runs"][0]["disturbances"][0]["s"], 7.25);
    // And it must be finite.
    data.runs[0].disturbances[0].s = Some(f64::NAN);
    assert_eq!(
        field_of(render_html(&data).unwrap_err()),
        "runs[0].disturbances[0].s"
    );
}
