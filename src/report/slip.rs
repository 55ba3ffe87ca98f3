//! The SLIP runner's report: the hopper animated from the plant's integrated
//! trajectory, on the same page and script as the compass gait's report
//! (`model.kind = "slip"` selects the hopper's drawing), and the walk's
//! `trajectory.csv`.
//!
//! Conventions (`models::slip`): `x` forward, `z` up, flat ground at
//! `z = 0`, positions [m], speeds [m/s]; a foothold's `s` is its `x`. The
//! leg as drawn goes from the body at `leg_angle_rad` from the vertical
//! (positive: foot ahead) with length `leg_length_m`: the state's leg in
//! descending flight (rest length, at the touchdown angle) and in stance
//! (compressed); in ascending flight, where the model's foot marks the
//! foothold, the massless leg at rest length, held at its lift-off angle.

use super::walk_files::{FilesError, terrain_profile};
use super::{
    Disturbance, Foothold, Page, Plan, ReportError, Series, TerrainProfile, finite, non_decreasing,
    validate_marks,
};
use crate::model_mpc::Episode;
use crate::models::slip::PHASE_NAMES;
use crate::models::slip::scenario::SlipScenario;
use crate::mpc::Ground;
use crate::output::csv_bytes;
use serde::{Deserialize, Serialize};

/// Everything the hopper's page shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlipReportData {
    /// Page title. Plain text.
    pub title: String,
    /// The runner; serialised with `"kind": "slip"`.
    pub model: SlipModelInfo,
    /// The terrain cost along the ground (`s` = horizontal position [m]).
    pub terrain: TerrainProfile,
    /// One entry per run (the footstep MPC: one).
    pub runs: Vec<SlipRunData>,
}

/// The runner's parameters (`models::slip::Params`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename = "slip")]
pub struct SlipModelInfo {
    /// Leg rest length `r0` [m], > 0; the page's length scale.
    pub rest_length_m: f64,
    /// Body mass `m` [kg] (text only).
    pub mass_kg: f64,
    /// Leg stiffness `k` [N/m] (text only).
    #[serde(rename = "stiffness_N_per_m")]
    pub stiffness: f64,
}

/// One run of the hopper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlipRunData {
    pub name: String,
    /// One line, e.g. `ran 20 steps`, `fell in step 9: body hit the ground`.
    pub outcome: String,
    pub fell: bool,
    /// The plant's trajectory, ≥ 1 frame, `t` and `step` non-decreasing.
    pub frames: Vec<SlipFrame>,
    /// Foothold `n`: where the foot touched down in step `n`; drawn from
    /// that touchdown on.
    pub footholds: Vec<Foothold>,
    /// The replan at the apex starting `step`: its predicted footholds of
    /// steps `step, step + 1, …`.
    pub plans: Vec<Plan>,
    /// Pushes at the apex (magnitude: the impulse [N·s], + forward).
    pub disturbances: Vec<Disturbance>,
    /// Per-step curves; a reference, when given, is drawn as a dashed line.
    pub series: Vec<ReferencedSeries>,
    pub summary: Vec<(String, String)>,
}

/// The hopper at one instant of the integrated trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlipFrame {
    /// Time since the start of the walk [s].
    pub t: f64,
    /// Step being taken (step `n` runs from apex `n` to apex `n + 1`).
    pub step: usize,
    /// 0 descending flight, 1 compression, 2 extension, 3 ascending flight.
    pub phase: usize,
    /// Body position [m] and velocity [m/s].
    pub x_m: f64,
    pub z_m: f64,
    pub xdot_m_per_s: f64,
    pub zdot_m_per_s: f64,
    /// The state's foot [m]: carried at the touchdown angle in descending
    /// flight, on the foothold from touchdown to the next apex.
    pub foot_x_m: f64,
    pub foot_z_m: f64,
    /// The leg as drawn: angle from the vertical [rad], foot ahead > 0.
    pub leg_angle_rad: f64,
    /// The leg as drawn: length [m] (`r0` in flight, shorter in stance).
    pub leg_length_m: f64,
}

/// A per-step curve and the value it tracks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferencedSeries {
    #[serde(flatten)]
    pub series: Series,
    /// The reference (the gait's value), omitted when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<f64>,
}

impl Page for SlipReportData {
    fn title(&self) -> &str {
        &self.title
    }

    fn validate(&self) -> Result<(), ReportError> {
        let m = &self.model;
        for (field, value) in [
            ("model.rest_length_m", m.rest_length_m),
            ("model.mass_kg", m.mass_kg),
            ("model.stiffness_N_per_m", m.stiffness),
        ] {
            finite(|| field.into(), value)?;
            if value <= 0.0 {
                return Err(ReportError::InvalidValue {
                    field: field.into(),
                    value,
                    reason: "must be positive",
                });
            }
        }
        self.terrain.validate()?;
        if self.runs.is_empty() {
            return Err(ReportError::Empty {
                field: "runs".into(),
            });
        }
        for (r, run) in self.runs.iter().enumerate() {
            run.validate(&format!("runs[{r}]"))?;
        }
        Ok(())
    }
}

impl SlipRunData {
    fn validate(&self, at: &str) -> Result<(), ReportError> {
        if self.frames.is_empty() {
            return Err(ReportError::Empty {
                field: format!("{at}.frames"),
            });
        }
        for (i, f) in self.frames.iter().enumerate() {
            let field = |name: &str| format!("{at}.frames[{i}].{name}");
            for (name, v) in [
                ("t", f.t),
                ("x_m", f.x_m),
                ("z_m", f.z_m),
                ("xdot_m_per_s", f.xdot_m_per_s),
                ("zdot_m_per_s", f.zdot_m_per_s),
                ("foot_x_m", f.foot_x_m),
                ("foot_z_m", f.foot_z_m),
                ("leg_angle_rad", f.leg_angle_rad),
                ("leg_length_m", f.leg_length_m),
            ] {
                finite(|| field(name), v)?;
            }
            if f.phase >= PHASE_NAMES.len() {
                return Err(ReportError::InvalidValue {
                    field: field("phase"),
                    value: f.phase as f64,
                    reason: "must be 0, 1, 2 or 3",
                });
            }
        }
        non_decreasing(
            |i| format!("{at}.frames[{i}].t"),
            self.frames.iter().map(|f| f.t),
        )?;
        non_decreasing(
            |i| format!("{at}.frames[{i}].step"),
            self.frames.iter().map(|f| f.step as f64),
        )?;
        validate_marks(
            at,
            &self.footholds,
            &self.plans,
            &self.disturbances,
            self.series.iter().map(|s| &s.series),
        )?;
        for (i, s) in self.series.iter().enumerate() {
            if let Some(v) = s.reference {
                finite(|| format!("{at}.series[{i}].reference"), v)?;
            }
        }
        Ok(())
    }
}

/// The frames of the episode's trajectory (see the module's leg convention).
pub fn frames(sc: &SlipScenario, episode: &Episode<6, 4, 2>) -> Vec<SlipFrame> {
    let r0 = sc.slip.params.r0;
    let mut lift_off_angle = 0.0;
    episode
        .trajectory
        .iter()
        .map(|s| {
            let q = &s.q;
            let (dx, dz) = (q[4] - q[0], q[1] - q[5]);
            let (leg_angle_rad, leg_length_m) = match s.phase {
                3 => (lift_off_angle, r0),
                _ => (dx.atan2(dz), dx.hypot(dz)),
            };
            if s.phase == 2 {
                // The last extension sample of a step is its lift-off.
                lift_off_angle = leg_angle_rad;
            }
            SlipFrame {
                t: s.t,
                step: s.step,
                phase: s.phase,
                x_m: q[0],
                z_m: q[1],
                xdot_m_per_s: q[2],
                zdot_m_per_s: q[3],
                foot_x_m: q[4],
                foot_z_m: q[5],
                leg_angle_rad,
                leg_length_m,
            }
        })
        .collect()
}

/// The report of a SLIP walk: the scenario's runner, terrain and pushes,
/// the episode's trajectory, footholds, plans and per-step values.
pub fn report_data(sc: &SlipScenario, episode: &Episode<6, 4, 2>) -> SlipReportData {
    let steps = &episode.steps;
    let mut frames = frames(sc, episode);
    if frames.is_empty() {
        // A walk of zero steps: the runner at its start apex.
        let x0 = &sc.x0;
        frames.push(SlipFrame {
            t: 0.0,
            step: 0,
            phase: 0,
            x_m: x0[2],
            z_m: x0[0],
            xdot_m_per_s: x0[1],
            zdot_m_per_s: 0.0,
            foot_x_m: x0[2] + sc.slip.params.r0 * sc.gait.u[0].sin(),
            foot_z_m: x0[0] - sc.slip.params.r0 * sc.gait.u[0].cos(),
            leg_angle_rad: sc.gait.u[0],
            leg_length_m: sc.slip.params.r0,
        });
    }
    let fell_at = episode.fell_at();
    // The touchdown of each step: the foot at the end of its descending flight
    // (also for a step that fell after touching down).
    let mut footholds: Vec<Foothold> = Vec::with_capacity(steps.len());
    for sample in episode.trajectory.iter().filter(|s| s.phase == 1) {
        if footholds.last().is_none_or(|f| f.step != sample.step) {
            let s = sample.q[4];
            footholds.push(Foothold {
                step: sample.step,
                s,
                cost: sc.ground.cost(s),
            });
        }
    }
    let plans = steps
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.planned_footholds.is_empty())
        .map(|(n, s)| Plan {
            step: n,
            footholds: s.planned_footholds.clone(),
        })
        .collect();
    let disturbances = sc
        .spec
        .pushes
        .iter()
        .filter_map(|p| {
            let step = steps.get(p.step)?;
            Some(Disturbance {
                step: p.step,
                t: step.t_start,
                kind: "push".into(),
                magnitude: p.impulse,
                label: format!("push {} N·s", crate::numbers::fmt_value(p.impulse)),
                s: None,
            })
        })
        .collect();
    let xs: Vec<f64> = (0..steps.len()).map(|n| n as f64).collect();
    let per_step = |name: &str, unit: &str, reference: Option<f64>, f: &dyn Fn(usize) -> f64| {
        ReferencedSeries {
            series: Series {
                name: name.into(),
                unit: unit.into(),
                x: xs.clone(),
                y: (0..steps.len()).map(f).collect(),
            },
            reference,
        }
    };
    let (u_ref, apex_ref) = (sc.problem.u_ref, sc.gait.x_apex);
    let reached: Vec<usize> = (0..steps.len())
        .filter(|&n| steps[n].x_next.is_some())
        .collect();
    let series = vec![
        per_step("apex height z", "m", Some(apex_ref[0]), &|n| steps[n].x[0]),
        per_step("apex forward speed ẋ", "m/s", Some(apex_ref[1]), &|n| {
            steps[n].x[1]
        }),
        per_step("touchdown angle θ", "rad", Some(u_ref[0]), &|n| {
            steps[n].u[0]
        }),
        per_step("energy control e", "1", Some(u_ref[1]), &|n| steps[n].u[1]),
        ReferencedSeries {
            series: Series {
                name: "foothold cost".into(),
                unit: "-".into(),
                x: reached.iter().map(|&n| n as f64).collect(),
                y: reached.iter().map(|&n| steps[n].foothold_cost).collect(),
            },
            reference: None,
        },
    ];
    let (total, worst) = episode.foothold_costs();
    let steps_run = steps.len() - usize::from(fell_at.is_some());
    let mean_iterations =
        steps.iter().map(|s| s.iterations as f64).sum::<f64>() / steps.len().max(1) as f64;
    let fmt = |v: f64| format!("{v:.4}");
    let summary = vec![
        ("steps run".into(), steps_run.to_string()),
        ("total foothold cost".into(), fmt(total)),
        ("worst foothold cost".into(), fmt(worst)),
        (
            "fell in step".into(),
            fell_at.map_or("—".into(), |k| k.to_string()),
        ),
        (
            "mean iLQR iterations".into(),
            format!("{mean_iterations:.2}"),
        ),
        ("horizon [steps]".into(), sc.problem.horizon.to_string()),
        (
            "gait apex z, ẋ [m, m/s]".into(),
            format!("{:.4}, {:.4}", apex_ref[0], apex_ref[1]),
        ),
        (
            "gait touchdown angle [rad]".into(),
            format!("{:.4}", u_ref[0]),
        ),
    ];
    let outcome = match fell_at {
        Some(k) => {
            let label = &steps[k].outcome;
            format!(
                "fell in step {k}: {}",
                label.strip_prefix("fell: ").unwrap_or(label)
            )
        }
        None => format!("ran {steps_run} steps"),
    };
    let p = &sc.slip.params;
    SlipReportData {
        title: format!(
            "stepwise walk — {} ({} steps)",
            sc.spec.name, sc.spec.walk.steps
        ),
        model: SlipModelInfo {
            rest_length_m: p.r0,
            mass_kg: p.m,
            stiffness: p.k(),
        },
        terrain: terrain_profile(sc.ground.truth()),
        runs: vec![SlipRunData {
            name: "footstep MPC".into(),
            outcome,
            fell: fell_at.is_some(),
            frames,
            footholds,
            plans,
            disturbances,
            series,
            summary,
        }],
    }
}

/// One row of the SLIP walk's `trajectory.csv`.
#[derive(Serialize)]
struct TrajRow {
    step: usize,
    phase: &'static str,
    t_s: f64,
    x_m: f64,
    z_m: f64,
    xdot_m_per_s: f64,
    zdot_m_per_s: f64,
    foot_x_m: f64,
    foot_z_m: f64,
}

/// `trajectory.csv` of a SLIP walk: the plant's trajectory as integrated
/// (the samples of [`Episode::trajectory`]), one row per sample.
pub fn trajectory_csv(episode: &Episode<6, 4, 2>) -> Result<Vec<u8>, FilesError> {
    Ok(csv_bytes(episode.trajectory.iter().map(|s| TrajRow {
        step: s.step,
        phase: PHASE_NAMES.get(s.phase).copied().unwrap_or("unknown"),
        t_s: s.t,
        x_m: s.q[0],
        z_m: s.q[1],
        xdot_m_per_s: s.q[2],
        zdot_m_per_s: s.q[3],
        foot_x_m: s.q[4],
        foot_z_m: s.q[5],
    }))?)
}
