//! A sweep's files from its rows (index order): `sweep.csv` (deterministic),
//! `timings.csv` (wall times), `summary.md`, heatmaps over the cases with
//! two single-key axes (PNG and SVG) and a self-contained `report.html`.

use super::run::{EpisodeResult, Status};
use super::spec::SweepPlan;
use crate::plot::{Draw, ImageFormat, render};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write;

/// What a sweep folder holds, written beside its episodes: merge and resume check it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub name: String,
    pub description: String,
    /// The spec's FNV-1a hash (hex) with its base scenarios'.
    pub hash: String,
    pub episodes: usize,
    /// The CSV's parameter columns.
    pub keys: Vec<String>,
    pub controllers: Vec<String>,
    pub push_limit: bool,
    /// Each case's name and crossed axes (keys of each).
    pub cases: Vec<(String, Vec<Vec<String>>)>,
}

impl Manifest {
    pub fn of(plan: &SweepPlan) -> Manifest {
        Manifest {
            name: plan.spec.name.clone(),
            description: plan.spec.description.clone(),
            hash: format!("{:016x}", plan.hash),
            episodes: plan.episodes.len(),
            keys: plan.keys.clone(),
            controllers: plan.spec.controllers.clone(),
            push_limit: plan.spec.push_limit.is_some(),
            cases: plan
                .cases
                .iter()
                .map(|c| (c.name.clone(), c.axes.clone()))
                .collect(),
        }
    }
}

/// The rendered files.
pub struct Outputs {
    pub csv: Vec<u8>,
    pub timings: Vec<u8>,
    pub summary: String,
    /// `(file name, bytes)` of every figure.
    pub figures: Vec<(String, Vec<u8>)>,
    pub html: String,
}

/// Shortest round-trip form, zero without a sign.
fn num(v: f64) -> String {
    format!("{:?}", crate::numbers::unsigned_zero(v))
}

fn opt<T: ToString>(v: &Option<T>) -> String {
    v.as_ref().map_or(String::new(), |v| v.to_string())
}

/// The CSV of `rows` (sorted by index), parameter columns `keys`.
fn csv(m: &Manifest, rows: &[EpisodeResult]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = vec!["episode".into(), "scenario".into(), "case".into()];
    header.extend(m.keys.iter().cloned());
    header.extend(
        [
            "controller",
            "status",
            "fell_step",
            "steps_walked",
            "foothold_cost_sum",
            "foothold_cost_worst",
            "impulse_sum_N_s",
            "torque_sq_sum_N2_m2_s",
            "effort_cost",
            "replans_not_converged",
            "reactions",
        ]
        .map(String::from),
    );
    if m.push_limit {
        header.extend(["direction", "push_limit_N_s", "reached_max", "walks"].map(String::from));
    }
    header.push("message".into());
    w.write_record(&header).map_err(|e| e.to_string())?;
    for r in rows {
        let mut rec = vec![r.index.to_string(), r.scenario.clone(), r.case.clone()];
        for k in &m.keys {
            rec.push(
                r.params
                    .iter()
                    .find(|(pk, _)| pk == k)
                    .map_or(String::new(), |(_, v)| v.clone()),
            );
        }
        rec.extend([
            r.controller.clone(),
            r.status.name().into(),
            opt(&r.fell_step),
            r.steps_walked.to_string(),
            num(r.cost_sum),
            num(r.cost_worst),
            num(r.impulse_sum),
            num(r.torque_sq_sum),
            num(r.effort_cost),
            r.replans_not_converged.to_string(),
            r.reactions.to_string(),
        ]);
        if m.push_limit {
            rec.extend([
                opt(&r.direction),
                opt(&r.push_limit),
                opt(&r.push_limit_reached_max),
                opt(&r.push_walks),
            ]);
        }
        rec.push(r.message.clone());
        w.write_record(&rec).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

fn timings(rows: &[EpisodeResult]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "episode",
        "controller",
        "replan_mean_s",
        "replan_max_s",
        "wall_s",
    ])
    .map_err(|e| e.to_string())?;
    for r in rows {
        w.write_record([
            r.index.to_string(),
            r.controller.clone(),
            opt(&r.timing.replan_mean_s),
            opt(&r.timing.replan_max_s),
            num(r.timing.wall_s),
        ])
        .map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// Median of `v` (mean of the middle two for an even count); `None` when empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// A case point: the rows of every controller on one scenario, case, parameter set, direction.
struct Point<'a> {
    label: String,
    rows: BTreeMap<&'a str, &'a EpisodeResult>,
}

fn points(rows: &[EpisodeResult]) -> Vec<Point<'_>> {
    let mut out: Vec<Point> = Vec::new();
    let mut at: BTreeMap<String, usize> = BTreeMap::new();
    for r in rows {
        let params: Vec<String> = r.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let mut label = format!("{} · {}", r.scenario, r.case);
        if !params.is_empty() {
            let _ = write!(label, " · {}", params.join(", "));
        }
        if let Some(d) = &r.direction {
            let _ = write!(label, " · {d}");
        }
        let i = *at.entry(label.clone()).or_insert_with(|| {
            out.push(Point {
                label,
                rows: BTreeMap::new(),
            });
            out.len() - 1
        });
        out[i].rows.insert(r.controller.as_str(), r);
    }
    out
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

fn cell(r: Option<&&EpisodeResult>, push: bool) -> String {
    match r {
        None => "".into(),
        Some(r) if r.status == Status::SetupError => "error".into(),
        Some(r) if push => match (r.push_limit, r.push_limit_reached_max) {
            (Some(l), Some(true)) => format!("≥ {l:.2}"),
            (Some(l), _) => format!("{l:.2}"),
            _ => "—".into(),
        },
        Some(r) if r.status == Status::Fell => format!("fell@{}", r.fell_step.unwrap_or(0)),
        Some(r) => format!("{:.3}", r.cost_sum),
    }
}

/// The markdown summary: per controller, falls where another walks, per point.
fn summary(m: &Manifest, rows: &[EpisodeResult]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Sweep `{}`\n", m.name);
    if !m.description.is_empty() {
        let _ = writeln!(s, "{}\n", m.description);
    }
    let pts = points(rows);
    let _ = writeln!(
        s,
        "{} episodes, {} case points × {} controllers (spec hash {}).\n",
        rows.len(),
        pts.len(),
        m.controllers.len(),
        m.hash
    );
    let walked = |r: &&EpisodeResult| r.status == Status::Walked;
    if m.push_limit {
        let _ = writeln!(s, "## Push limits per controller [N·s]\n");
        let _ = writeln!(
            s,
            "A scan of the push magnitude, then bisection; `≥` when the largest tried was walked.\n"
        );
        let _ = writeln!(s, "| controller | direction | median limit | min | max |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for c in &m.controllers {
            for d in ["forward", "backward"] {
                let v: Vec<f64> = rows
                    .iter()
                    .filter(|r| &r.controller == c && r.direction.as_deref() == Some(d))
                    .filter_map(|r| r.push_limit)
                    .collect();
                if v.is_empty() {
                    continue;
                }
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(0.0, f64::max);
                let _ = writeln!(
                    s,
                    "| {c} | {d} | {} | {lo:.2} | {hi:.2} |",
                    fmt_opt(median(v), 2)
                );
            }
        }
    } else {
        let common: Vec<&Point> = pts
            .iter()
            .filter(|p| p.rows.len() == m.controllers.len() && p.rows.values().all(walked))
            .collect();
        let _ = writeln!(s, "## Per controller\n");
        let _ = writeln!(
            s,
            "Σ cost: the true foothold cost summed over the walk. Medians over the episodes \
             walked, and over the {} case points every controller walked.\n",
            common.len()
        );
        let _ = writeln!(
            s,
            "| controller | episodes | walked | fell | setup errors | falls where another walks | \
             median Σ cost (walked) | median Σ cost (all walk) | median worst | median Σ ι [N·s] | \
             median Σ∫τ² [N²m²s] |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
        for c in &m.controllers {
            let mine: Vec<&EpisodeResult> = rows.iter().filter(|r| &r.controller == c).collect();
            let ok: Vec<&&EpisodeResult> = mine.iter().filter(|r| walked(r)).collect();
            let count = |st: Status| mine.iter().filter(|r| r.status == st).count();
            let lost = pts
                .iter()
                .filter(|p| {
                    p.rows
                        .get(c.as_str())
                        .is_some_and(|r| r.status == Status::Fell)
                        && p.rows.iter().any(|(k, r)| k != c && walked(r))
                })
                .count();
            let common_cost: Vec<f64> = common
                .iter()
                .filter_map(|p| p.rows.get(c.as_str()).map(|r| r.cost_sum))
                .collect();
            let _ = writeln!(
                s,
                "| {c} | {} | {} | {} | {} | {lost} | {} | {} | {} | {} | {} |",
                mine.len(),
                ok.len(),
                count(Status::Fell),
                count(Status::SetupError),
                fmt_opt(median(ok.iter().map(|r| r.cost_sum).collect()), 3),
                fmt_opt(median(common_cost), 3),
                fmt_opt(median(ok.iter().map(|r| r.cost_worst).collect()), 3),
                fmt_opt(median(ok.iter().map(|r| r.impulse_sum).collect()), 2),
                fmt_opt(median(ok.iter().map(|r| r.torque_sq_sum).collect()), 2),
            );
        }
        let _ = writeln!(s, "\n## Falls where another controller walks\n");
        for c in &m.controllers {
            let lost: Vec<String> = pts
                .iter()
                .filter(|p| {
                    p.rows
                        .get(c.as_str())
                        .is_some_and(|r| r.status == Status::Fell)
                        && p.rows.iter().any(|(k, r)| k != c && walked(r))
                })
                .map(|p| {
                    let who: Vec<&str> = p
                        .rows
                        .iter()
                        .filter(|(k, r)| *k != c && walked(r))
                        .map(|(k, _)| *k)
                        .collect();
                    format!("- {} (walked by {})", p.label, who.join(", "))
                })
                .collect();
            let _ = writeln!(s, "**{c}**: {} case points\n", lost.len());
            for l in lost {
                let _ = writeln!(s, "{l}");
            }
            let _ = writeln!(s);
        }
    }
    let _ = writeln!(
        s,
        "## Per case point\n\n{}\n",
        if m.push_limit {
            "Push limit [N·s]."
        } else {
            "Σ foothold cost, or the step of the fall."
        }
    );
    let _ = writeln!(s, "| case point | {} |", m.controllers.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(m.controllers.len()));
    for p in &pts {
        let cells: Vec<String> = m
            .controllers
            .iter()
            .map(|c| cell(p.rows.get(c.as_str()), m.push_limit))
            .collect();
        let _ = writeln!(s, "| {} | {} |", p.label, cells.join(" | "));
    }
    s
}

/// Heatmap cells `(ix, iy)` → label and cost (`None`: fell or error).
type Cells = BTreeMap<(usize, usize), (String, Option<f64>)>;

/// One heatmap: a case with two single-key axes, a panel per controller.
struct Heatmap {
    title: String,
    x_key: String,
    y_key: String,
    x: Vec<String>,
    y: Vec<String>,
    /// Per controller: cell `(ix, iy)` → its label and value (`None` = fell or error).
    panels: Vec<(String, Cells)>,
    max: f64,
}

impl Draw for Heatmap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let root = root
            .titled(&self.title, ("sans-serif", 18))
            .map_err(|x| e(&x))?;
        let areas = root.split_evenly((1, self.panels.len().max(1)));
        for (area, (name, cells)) in areas.iter().zip(&self.panels) {
            let (nx, ny) = (self.x.len(), self.y.len());
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 14))
                .margin(6)
                .x_label_area_size(36)
                .y_label_area_size(52)
                .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)
                .map_err(|x| e(&x))?;
            let (xs, ys) = (&self.x, &self.y);
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(nx * 2 + 1)
                .y_labels(ny * 2 + 1)
                .x_label_formatter(&|v| {
                    let i = (v - 0.5).round();
                    if (v - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
                        xs.get(i as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&|v| {
                    let i = (v - 0.5).round();
                    if (v - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
                        ys.get(i as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .x_desc(self.x_key.as_str())
                .y_desc(self.y_key.as_str())
                .label_style(("sans-serif", 11))
                .draw()
                .map_err(|x| e(&x))?;
            for (&(ix, iy), (label, value)) in cells {
                let colour = match value {
                    // Log scale of the cost, light yellow (cheap) to dark blue (costly).
                    Some(v) => {
                        let f = ((1.0 + v).ln() / (1.0 + self.max).ln().max(1e-9)).clamp(0.0, 1.0);
                        RGBColor(
                            (255.0 * (1.0 - 0.85 * f)) as u8,
                            (250.0 * (1.0 - 0.6 * f)) as u8,
                            (180.0 + 40.0 * f) as u8,
                        )
                    }
                    None => RGBColor(200, 40, 40),
                };
                let (x0, y0) = (ix as f64, iy as f64);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                        colour.filled(),
                    )))
                    .map_err(|x| e(&x))?;
                let style = ("sans-serif", 11).into_font().color(&BLACK).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                );
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (x0 + 0.5, y0 + 0.5),
                        style,
                    )))
                    .map_err(|x| e(&x))?;
            }
        }
        Ok(())
    }
}

fn heatmaps(m: &Manifest, rows: &[EpisodeResult]) -> Vec<(String, Heatmap)> {
    let mut out = Vec::new();
    let scenarios: Vec<&str> = {
        let mut v: Vec<&str> = Vec::new();
        for r in rows {
            if !v.contains(&r.scenario.as_str()) {
                v.push(&r.scenario);
            }
        }
        v
    };
    for (ci, (case, axes)) in m.cases.iter().enumerate() {
        if axes.len() != 2 || axes.iter().any(|a| a.len() != 1) || m.push_limit {
            continue;
        }
        let (xk, yk) = (&axes[0][0], &axes[1][0]);
        for sc in &scenarios {
            let mine: Vec<&EpisodeResult> = rows
                .iter()
                .filter(|r| &r.case == case && r.scenario == *sc)
                .collect();
            let value_of = |r: &EpisodeResult, k: &str| {
                r.params
                    .iter()
                    .find(|(pk, _)| pk == k)
                    .map(|(_, v)| v.clone())
                    .unwrap_or_default()
            };
            let mut xs: Vec<String> = Vec::new();
            let mut ys: Vec<String> = Vec::new();
            for r in &mine {
                let (x, y) = (value_of(r, xk), value_of(r, yk));
                if !xs.contains(&x) {
                    xs.push(x);
                }
                if !ys.contains(&y) {
                    ys.push(y);
                }
            }
            if xs.is_empty() {
                continue;
            }
            let mut max: f64 = 0.0;
            let panels = m
                .controllers
                .iter()
                .map(|c| {
                    let mut cells = BTreeMap::new();
                    for r in mine.iter().filter(|r| &r.controller == c) {
                        let ix = xs.iter().position(|x| *x == value_of(r, xk)).unwrap_or(0);
                        let iy = ys.iter().position(|y| *y == value_of(r, yk)).unwrap_or(0);
                        let v = (r.status == Status::Walked).then_some(r.cost_sum);
                        if let Some(v) = v {
                            max = max.max(v);
                        }
                        cells.insert((ix, iy), (cell(Some(r), false), v));
                    }
                    (c.clone(), cells)
                })
                .collect();
            out.push((
                format!("heatmap_{ci}_{sc}"),
                Heatmap {
                    title: format!("{} — {case} on {sc}: Σ foothold cost (red: fell)", m.name),
                    x_key: xk.clone(),
                    y_key: yk.clone(),
                    x: xs,
                    y: ys,
                    panels,
                    max,
                },
            ));
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Markdown (headings, paragraphs, lists, pipe tables) → HTML, enough for [`summary`].
fn html_of(markdown: &str, svgs: &[String]) -> String {
    let mut h = String::from(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>stepwise sweep</title>\n<style>\
         body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}\
         table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px}\
         svg{max-width:100%;height:auto}</style></head><body>\n",
    );
    let mut in_table = false;
    let mut in_list = false;
    for line in markdown.lines() {
        let t = line.trim();
        if !t.starts_with('|') && in_table {
            h.push_str("</table>\n");
            in_table = false;
        }
        if !t.starts_with("- ") && in_list {
            h.push_str("</ul>\n");
            in_list = false;
        }
        if let Some(rest) = t.strip_prefix("## ") {
            let _ = writeln!(h, "<h2>{}</h2>", escape(rest));
        } else if let Some(rest) = t.strip_prefix("# ") {
            let _ = writeln!(h, "<h1>{}</h1>", escape(rest).replace('`', ""));
        } else if t.starts_with("|---") {
            continue;
        } else if t.starts_with('|') {
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                h.push_str("<table>\n");
                in_table = true;
            }
            let cells: Vec<String> = t
                .trim_matches('|')
                .split('|')
                .map(|c| format!("<{tag}>{}</{tag}>", escape(c.trim())))
                .collect();
            let _ = writeln!(h, "<tr>{}</tr>", cells.concat());
        } else if let Some(rest) = t.strip_prefix("- ") {
            if !in_list {
                h.push_str("<ul>\n");
                in_list = true;
            }
            let _ = writeln!(h, "<li>{}</li>", escape(rest));
        } else if !t.is_empty() {
            let _ = writeln!(h, "<p>{}</p>", escape(t).replace("**", ""));
        }
    }
    if in_table {
        h.push_str("</table>\n");
    }
    if in_list {
        h.push_str("</ul>\n");
    }
    for svg in svgs {
        h.push_str(svg);
        h.push('\n');
    }
    h.push_str("</body></html>\n");
    h
}

/// Every file of a sweep from its rows (any order; sorted here by index).
pub fn outputs(m: &Manifest, rows: &[EpisodeResult]) -> Result<Outputs, String> {
    let mut rows = rows.to_vec();
    rows.sort_by_key(|r| r.index);
    let summary = summary(m, &rows);
    let mut figures = Vec::new();
    let mut svgs = Vec::new();
    for (name, fig) in heatmaps(m, &rows) {
        let size = (360 * fig.panels.len().max(1) as u32, 380);
        let svg = render(&fig, ImageFormat::Svg, size)?;
        svgs.push(String::from_utf8_lossy(&svg).into_owned());
        figures.push((format!("{name}.png"), render(&fig, ImageFormat::Png, size)?));
        figures.push((format!("{name}.svg"), svg));
    }
    Ok(Outputs {
        csv: csv(m, &rows)?,
        timings: timings(&rows)?,
        html: html_of(&summary, &svgs),
        summary,
        figures,
    })
}
