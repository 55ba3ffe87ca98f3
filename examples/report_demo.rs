//! Writes a demo `report.html` from synthetic data: the kinematics of a simple
//! periodic compass gait (linear stance sweep, cosine leg swing) on a ramp with
//! high-cost patches, for two runs — a "unified" run that nudges its steps
//! off the patches and recovers from a push, and a "passive" run that takes
//! the same push and falls. Nothing here is simulated; it only exercises the
//! page (and the browser check) until `stepwise walk` writes real reports.
//!
//! Usage: `cargo run --example report_demo -- [--minimal] OUT.html`
//! (`--minimal`: one run, one frame, no terrain or plots — the page's edge cases).

use stepwise::report::{
    Disturbance, Foothold, Frame, ModelInfo, Plan, ReportData, RunData, Series, TerrainProfile,
    write_html,
};

const GAMMA: f64 = 0.0523599; // slope [rad]
const L: f64 = 1.0; // leg length [m]
const T_NOM: f64 = 0.734; // passive step period [s]
const TH_ST0: f64 = -0.2187; // stance angle just after impact [rad]
const RATE_HZ: f64 = 60.0;
const STEPS: usize = 30;
const PUSH_STEP: usize = 10;
const HORIZON: usize = 10;

/// Terrain cost: a low floor with four Gaussian patches.
fn cost(s: f64) -> f64 {
    let patches = [
        (3.2, 1.0, 0.22),
        (6.9, 0.8, 0.28),
        (10.4, 1.0, 0.2),
        (13.5, 0.7, 0.3),
    ];
    0.05 + patches
        .iter()
        .map(|&(c, h, w)| h * (-((s - c) / w).powi(2) / 2.0).exp())
        .sum::<f64>()
}

/// Ramp distance gained by one step that starts at `th_st0` and ends with
/// stance angle `th_end` (the swing toe lands where the guard says).
fn step_advance(th_end: f64) -> f64 {
    let th_sw_end = 2.0 * GAMMA - th_end;
    L * (th_end.sin() - th_sw_end.sin()) / GAMMA.cos()
}

struct Walk {
    frames: Vec<Frame>,
    footholds: Vec<Foothold>,
    plans: Vec<Plan>,
    deviation: Vec<f64>,
    steps_done: usize,
}

/// Builds one run. `choose` picks the end-of-step stance-angle offset `δ` for
/// step `n` from the stance-toe position and the inherited deviation, which
/// is multiplied by `growth` from one step to the next.
fn walk(
    choose: &dyn Fn(usize, f64, f64) -> f64,
    growth: f64,
    fall_at: Option<usize>,
    slip: Option<(usize, f64)>,
) -> Walk {
    let th_end_nom = 2.0 * GAMMA - TH_ST0;
    let mut frames = Vec::new();
    let mut footholds = vec![Foothold {
        step: 0,
        s: 0.5,
        cost: cost(0.5),
    }];
    let mut plans = Vec::new();
    let mut deviation = Vec::new();
    let (mut t0, mut toe, mut th_st, mut th_sw) = (0.0, 0.5, TH_ST0, th_end_nom);
    let mut inherited = 0.0;
    let mut steps_done = 0;
    for n in 0..STEPS {
        let push = if n == PUSH_STEP { 0.07 } else { 0.0 };
        let delta = choose(n, toe, inherited + push);
        let th_end = th_end_nom + delta;
        let period = T_NOM * (1.0 + 0.9 * delta);
        let falls = fall_at == Some(n);
        let duration = if falls { 0.62 } else { period };
        // each replan predicts the next footholds (small, growing error)
        if fall_at.is_none() {
            let mut s = toe;
            let mut predicted = Vec::new();
            for k in 1..=HORIZON {
                s += step_advance(th_end_nom + if k == 1 { delta } else { 0.0 });
                predicted.push(s + 0.012 * k as f64 * (1.7 * n as f64 + 2.3 * k as f64).sin());
            }
            plans.push(Plan {
                step: n,
                footholds: predicted,
            });
        }
        let samples = (duration * RATE_HZ).ceil() as usize;
        for k in 0..=samples {
            let tau = (k as f64 / RATE_HZ).min(duration);
            let u = tau / period;
            let mut toe_now = toe;
            if let Some((slip_step, ds)) = slip
                && slip_step == n
                && u > 0.4
            {
                toe_now += ds;
            }
            let (a, b) = if falls {
                // toppling forward: the stance leg accelerates towards the ground
                let a = th_st + (1.45 - th_st) * (tau / duration).powi(2);
                (a, th_sw + (1.62 - th_sw) * (tau / duration).powi(2))
            } else {
                (
                    th_st + (th_end - th_st) * u,
                    th_sw
                        + ((2.0 * GAMMA - th_end) - th_sw)
                            * (1.0 - (std::f64::consts::PI * u).cos())
                            / 2.0,
                )
            };
            frames.push(Frame {
                t: t0 + tau,
                step: n,
                stance_toe_s: toe_now,
                theta_st: a,
                theta_sw: b,
            });
            if tau >= duration {
                break;
            }
        }
        deviation.push(delta.abs() + push);
        if falls {
            break;
        }
        if let Some((slip_step, ds)) = slip
            && slip_step == n
        {
            toe += ds;
        }
        toe += step_advance(th_end);
        footholds.push(Foothold {
            step: n + 1,
            s: toe,
            cost: cost(toe),
        });
        t0 += period;
        th_st = 2.0 * GAMMA - th_end;
        th_sw = th_end;
        inherited = growth * (inherited + push);
        steps_done = n + 1;
    }
    Walk {
        frames,
        footholds,
        plans,
        deviation,
        steps_done,
    }
}

fn run_data(name: &str, w: Walk, fell: Option<&str>, disturbances: Vec<Disturbance>) -> RunData {
    let per_step: Vec<f64> = (0..w.deviation.len()).map(|n| n as f64).collect();
    let landed: Vec<&Foothold> = w.footholds.iter().skip(1).collect();
    let total_cost: f64 = landed.iter().map(|f| f.cost).sum();
    let outcome = match fell {
        Some(why) => format!("fell at step {}: {why}", w.steps_done),
        None => format!("walked {} steps", w.steps_done),
    };
    RunData {
        name: name.into(),
        outcome,
        fell: fell.is_some(),
        series: vec![
            Series {
                name: "foothold cost".into(),
                unit: "-".into(),
                x: landed.iter().map(|f| (f.step - 1) as f64).collect(),
                y: landed.iter().map(|f| f.cost).collect(),
            },
            Series {
                name: "deviation from the passive gait".into(),
                unit: "rad".into(),
                x: per_step.clone(),
                y: w.deviation.clone(),
            },
            Series {
                name: "energy deviation".into(),
                unit: "J".into(),
                x: per_step,
                y: w.deviation.iter().map(|d| 25.0 * d * d + 6.0 * d).collect(),
            },
        ],
        summary: vec![
            ("steps taken".into(), w.steps_done.to_string()),
            ("total foothold cost".into(), format!("{total_cost:.3}")),
            (
                "max deviation [rad]".into(),
                format!("{:.3}", w.deviation.iter().cloned().fold(0.0, f64::max)),
            ),
            ("frames (60 Hz)".into(), w.frames.len().to_string()),
        ],
        frames: w.frames,
        footholds: w.footholds,
        plans: w.plans,
        disturbances,
    }
}

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (minimal, out) = match args.as_slice() {
        [flag, out] if flag == "--minimal" => (true, out.clone()),
        [out] => (false, out.clone()),
        _ => {
            eprintln!("usage: report_demo [--minimal] OUT.html");
            return std::process::ExitCode::from(2);
        }
    };
    if minimal {
        return write(&minimal_data(), &out);
    }
    // unified: shift the landing off the patches; damp inherited deviation
    let unified = walk(
        &|_, toe, inherited| {
            let mut best = (f64::INFINITY, 0.0);
            for i in -20..=20 {
                let d = 0.004 * i as f64 + 0.45 * inherited;
                let j = 4.0 * cost(toe + step_advance(2.0 * GAMMA - TH_ST0 + d)) + 60.0 * d * d;
                if j < best.0 {
                    best = (j, d);
                }
            }
            best.1
        },
        0.45,
        None,
        Some((20, 0.03)),
    );
    let passive = walk(&|_, _, inherited| inherited, 1.7, Some(12), None);
    let push_t = |w: &Walk| {
        w.frames
            .iter()
            .find(|f| f.step == PUSH_STEP)
            .map_or(0.0, |f| f.t + 0.3)
    };
    let push = |t| Disturbance {
        step: PUSH_STEP,
        t,
        kind: "push".into(),
        magnitude: 4.0,
        label: "push +4 N\u{b7}s".into(),
        s: None,
    };
    let (tu, tp) = (push_t(&unified), push_t(&passive));
    let slip_t = unified
        .frames
        .iter()
        .find(|f| f.step == 20)
        .map_or(0.0, |f| f.t + 0.4 * T_NOM);
    let slip = Disturbance {
        step: 20,
        t: slip_t,
        kind: "slip".into(),
        magnitude: 0.03,
        label: "slip 3 cm".into(),
        s: None,
    };
    let s: Vec<f64> = (0..=400).map(|i| i as f64 * 0.05).collect();
    let data = ReportData {
        title: "stepwise report demo \u{2014} synthetic kinematics, not a simulation".into(),
        model: ModelInfo {
            leg_length_m: L,
            slope_rad: GAMMA,
            hip_mass_kg: 10.0,
            leg_mass_kg: 5.0,
            leg_mass_from_hip_m: 0.5,
        },
        terrain: TerrainProfile {
            cost: s.iter().map(|&s| cost(s)).collect(),
            s,
        },
        runs: vec![
            run_data("unified", unified, None, vec![push(tu), slip]),
            run_data("passive", passive, Some("hip below ground"), vec![push(tp)]),
        ],
    };
    write(&data, &out)
}

fn write(data: &ReportData, out: &str) -> std::process::ExitCode {
    match write_html(data, out) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Edge cases for the page: one run that fell at once (a single frame), no
/// terrain samples, no footholds, plans, disturbances, series or summary.
fn minimal_data() -> ReportData {
    ReportData {
        title: "stepwise report demo \u{2014} minimal edge case".into(),
        model: ModelInfo {
            leg_length_m: L,
            slope_rad: GAMMA,
            hip_mass_kg: 10.0,
            leg_mass_kg: 5.0,
            leg_mass_from_hip_m: 0.5,
        },
        terrain: TerrainProfile::default(),
        runs: vec![RunData {
            name: "passive".into(),
            outcome: "fell at step 0: no gait".into(),
            fell: true,
            frames: vec![Frame {
                t: 0.0,
                step: 0,
                stance_toe_s: 0.0,
                theta_st: TH_ST0,
                theta_sw: 2.0 * GAMMA - TH_ST0,
            }],
            footholds: vec![],
            plans: vec![],
            disturbances: vec![],
            series: vec![],
            summary: vec![],
        }],
    }
}
