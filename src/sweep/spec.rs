//! Sweep specs: base scenarios × cases (lists, grids, zipped lists of
//! variations) × controllers, and the episode list they expand to.
//!
//! A variation sets a scenario key by its dotted path (`plant.l`, `seed`,
//! `pushes[0].impulse`, `terrain.features[2].center`) on the parsed TOML
//! document before the scenario is built, so every scenario key can be
//! swept. Within one `[[cases.vary]]` table the keys are zipped (lists of
//! equal length); the tables of a case are crossed (a grid).

use super::SweepError;
use crate::models::slip::scenario::{self as slip, SlipScenarioSpec};
use crate::mpc::ControllerKind;
use crate::overrides::{flatten, segments, set_path};
use crate::scenario::{DEFAULT, PAPER, ScenarioSpec};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// Most episodes one sweep may hold.
pub const MAX_EPISODES: usize = 100_000;
/// Most simulated steps one sweep may hold (Σ over episodes of steps × walks).
pub const MAX_TOTAL_STEPS: u64 = 20_000_000;

/// `[push_limit]`: the push-limit search mode.
#[derive(Clone, Debug, Deserialize, PartialEq, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushLimitSpec {
    /// The scenario key of the searched magnitude [N·s]. Default `"pushes[0].impulse"`.
    pub key: String,
    /// Largest magnitude tried [N·s], in (0, 1000]. Default 10.
    pub max: f64,
    /// Bisection stops when the bracket is this narrow [N·s], in [1e-3, max]. Default 0.05.
    pub tolerance: f64,
    /// Magnitudes `max · i / scan`, `i = 1 … scan`, walked in order before the
    /// bisection, which then refines between the last walked and the first
    /// that fell (a controller's survival need not be monotone in the push:
    /// a bisection alone can report a limit above a push that falls). In
    /// 1..=100. Default 8.
    pub scan: usize,
    /// `"forward"` (positive impulse) and/or `"backward"`. Default both.
    pub directions: Vec<Direction>,
}

impl Default for PushLimitSpec {
    fn default() -> Self {
        PushLimitSpec {
            key: "pushes[0].impulse".into(),
            max: 10.0,
            tolerance: 0.05,
            scan: 8,
            directions: vec![Direction::Forward, Direction::Backward],
        }
    }
}

impl PushLimitSpec {
    /// Walks one search makes at most: the scan, the push of 0 and the bisection.
    pub fn max_walks(&self) -> usize {
        let bracket = self.max / self.scan.max(1) as f64;
        self.scan + 1 + (bracket / self.tolerance).log2().ceil().max(0.0) as usize
    }
}

/// Direction of a searched push.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Forward,
    Backward,
}

impl Direction {
    pub fn name(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Backward => "backward",
        }
    }
    /// The sign of the impulse.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Backward => -1.0,
        }
    }
}

/// `[[cases]]`: one family of variations.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Shown in tables. Required.
    pub name: String,
    /// Crossed tables of zipped lists; none = the base scenario alone.
    #[serde(default)]
    pub vary: Vec<Table>,
}

/// A sweep file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Shown in titles. Default "sweep".
    #[serde(default = "default_name")]
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Base scenarios: `"default"`, `"paper"` (embedded) or TOML paths
    /// relative to the spec's folder. Default `["default"]`.
    #[serde(default = "default_scenarios")]
    pub scenarios: Vec<String>,
    /// Controller names ([`ControllerKind::NAMES`]; for SLIP scenarios
    /// [`slip::CONTROLLERS`]). Default all five (all three when every base
    /// scenario is a SLIP one).
    #[serde(default = "default_controllers")]
    pub controllers: Vec<String>,
    /// Keys set on every episode before the variations (dotted paths).
    #[serde(default)]
    pub set: Table,
    /// Variations; none = one case, the base scenario.
    #[serde(default)]
    pub cases: Vec<CaseSpec>,
    /// The push-limit search mode (absent: every episode is one walk).
    pub push_limit: Option<PushLimitSpec>,
}

fn default_name() -> String {
    "sweep".into()
}
fn default_scenarios() -> Vec<String> {
    vec!["default".into()]
}
fn default_controllers() -> Vec<String> {
    ControllerKind::NAMES
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// A base scenario: its label, text and folder.
#[derive(Clone, Debug)]
pub struct Base {
    pub label: String,
    pub text: String,
    pub dir: PathBuf,
    pub table: Table,
    /// A SLIP scenario (`[model] kind = "slip"`): its controllers are
    /// [`slip::CONTROLLERS`], its keys those of [`SlipScenarioSpec`].
    pub slip: bool,
}

impl Base {
    /// Whether `name` is one of this base's controllers.
    fn runs(&self, name: &str) -> bool {
        match self.slip {
            true => slip::CONTROLLERS.contains(&name),
            false => ControllerKind::from_name(name, Default::default()).is_some(),
        }
    }

    /// The controller names this base accepts.
    fn controller_names(&self) -> String {
        match self.slip {
            true => slip::CONTROLLERS.join(", "),
            false => ControllerKind::NAMES.join(", "),
        }
    }
}

/// One point of one case: `(key, value)` pairs in the spec's order.
pub type Point = Vec<(String, Value)>;

/// A case expanded: its name, its axes (each a zipped group of keys) and points.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    /// Keys of each crossed axis.
    pub axes: Vec<Vec<String>>,
    pub points: Vec<Point>,
}

/// One episode: which base, case, point, controller (and push direction).
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    pub index: usize,
    pub base: usize,
    pub case: usize,
    pub point: usize,
    pub controller: String,
    pub direction: Option<Direction>,
}

/// A spec loaded, checked and expanded.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    pub spec: SweepSpec,
    pub file: String,
    pub bases: Vec<Base>,
    pub cases: Vec<Case>,
    pub episodes: Vec<Episode>,
    /// Every varied key, in first-appearance order (the CSV's parameter columns).
    pub keys: Vec<String>,
    /// FNV-1a of the spec and base texts: shards and resumed runs must agree.
    pub hash: u64,
    /// `--set` keys, applied after the spec's `[set]` in every episode.
    pub overrides: Vec<(String, Value)>,
}

/// 64-bit FNV-1a.
pub fn fnv1a(parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain(std::iter::once(0xff)) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The line of the first `"key"` or `key =` in `text` (1-based).
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let quoted = format!("\"{key}\"");
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            t.starts_with(&quoted) || t.split('=').next().is_some_and(|k| k.trim() == key)
        })
        .map(|i| i + 1)
}

/// A value as a CSV cell: strings without quotes.
pub fn cell(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Changes to a spec from outside its file (the CLI's `--set` and
/// `--controllers`): applied after parsing, checked like the file's own keys,
/// and part of the spec hash.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Dotted scenario keys set on every episode after the spec's `[set]`.
    pub set: Vec<(String, Value)>,
    /// Replaces the spec's `controllers`.
    pub controllers: Option<Vec<String>>,
}

impl Overrides {
    /// The overrides as text, for the spec hash.
    fn text(&self) -> String {
        let mut s = String::new();
        for (k, v) in &self.set {
            s += &format!("--set {k}={v}\n");
        }
        if let Some(c) = &self.controllers {
            s += &format!("--controllers {}\n", c.join(","));
        }
        s
    }
}

impl SweepPlan {
    /// Read and expand a spec file.
    pub fn load(path: &Path) -> Result<SweepPlan, SweepError> {
        SweepPlan::load_with(path, &Overrides::default())
    }

    /// Read a spec file, apply `overrides`, expand.
    pub fn load_with(path: &Path, overrides: &Overrides) -> Result<SweepPlan, SweepError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SweepError::Spec {
            file: file.clone(),
            line: None,
            key: None,
            message: e.to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        SweepPlan::from_str_with(&text, &file, &dir, overrides)
    }

    /// Parse, check every key and value type against the scenario format, expand, bound.
    pub fn from_str(text: &str, file: &str, dir: &Path) -> Result<SweepPlan, SweepError> {
        SweepPlan::from_str_with(text, file, dir, &Overrides::default())
    }

    /// [`SweepPlan::from_str`] with `overrides` applied after parsing; an error in one names
    /// it (`--set KEY`, `--controllers`) instead of a line.
    pub fn from_str_with(
        text: &str,
        file: &str,
        dir: &Path,
        overrides: &Overrides,
    ) -> Result<SweepPlan, SweepError> {
        let err = |line: Option<usize>, key: Option<String>, message: String| SweepError::Spec {
            file: file.into(),
            line,
            key,
            message,
        };
        let mut spec: SweepSpec = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start].matches('\n').count() + 1);
            err(line, None, e.message().trim().replace('\n', " "))
        })?;
        // Where a key comes from: the file's line, or the override's flag.
        let overridden = |k: &str| overrides.set.iter().any(|(o, _)| o == k);
        let origin = |k: &str| -> (Option<usize>, String) {
            if overridden(k) {
                (None, format!("--set {k}"))
            } else if k == "controllers" && overrides.controllers.is_some() {
                (None, "--controllers".into())
            } else {
                (line_of_key(text, k), k.into())
            }
        };
        if let Some(c) = &overrides.controllers {
            spec.controllers = c.clone();
        }
        // Applied after the spec's `[set]` in every episode (an indexed key
        // such as `pushes[0].step` needs the scenario's list, not `[set]`'s).
        for (k, _) in &overrides.set {
            segments(k).map_err(|m| err(None, Some(format!("--set {k}")), m))?;
        }
        if spec.scenarios.is_empty() {
            return Err(err(
                line_of_key(text, "scenarios"),
                Some("scenarios".into()),
                "must name at least one scenario".into(),
            ));
        }
        if spec.controllers.is_empty() {
            let (line, key) = origin("controllers");
            return Err(err(
                line,
                Some(key),
                "must name at least one controller".into(),
            ));
        }
        if let Some(p) = &spec.push_limit {
            let line = line_of_key(text, "[push_limit]");
            if !(p.max.is_finite() && p.max > 0.0 && p.max <= 1000.0) {
                return Err(err(
                    line,
                    Some("push_limit.max".into()),
                    format!("{}: must be in (0, 1000] N·s", p.max),
                ));
            }
            if !(p.tolerance >= 1e-3 && p.tolerance <= p.max) {
                return Err(err(
                    line,
                    Some("push_limit.tolerance".into()),
                    format!("{}: must be in [0.001, max] N·s", p.tolerance),
                ));
            }
            if !(1..=100).contains(&p.scan) {
                return Err(err(
                    line,
                    Some("push_limit.scan".into()),
                    format!("{}: must be in 1..=100", p.scan),
                ));
            }
            if p.directions.is_empty() {
                return Err(err(
                    line,
                    Some("push_limit.directions".into()),
                    "must hold forward and/or backward".into(),
                ));
            }
        }
        let mut bases = Vec::new();
        for s in &spec.scenarios {
            let (label, text_b, dir_b) = match s.as_str() {
                "default" => (
                    "default".to_string(),
                    DEFAULT.to_string(),
                    dir.to_path_buf(),
                ),
                "paper" => ("paper".to_string(), PAPER.to_string(), dir.to_path_buf()),
                p => {
                    let path = dir.join(p);
                    let t = std::fs::read_to_string(&path).map_err(|e| {
                        err(
                            line_of_key(text, "scenarios"),
                            Some("scenarios".into()),
                            format!("{p}: {e}"),
                        )
                    })?;
                    let d = path.parent().unwrap_or(Path::new(".")).to_path_buf();
                    let label = Path::new(p)
                        .file_stem()
                        .map_or(p.to_string(), |f| f.to_string_lossy().into_owned());
                    (label, t, d)
                }
            };
            let table: Table = toml::from_str(&text_b)
                .map_err(|e| err(None, Some("scenarios".into()), format!("{s}: {e}")))?;
            bases.push(Base {
                label,
                slip: slip::is_slip(&text_b),
                text: text_b,
                dir: dir_b,
                table,
            });
        }
        // A spec of SLIP scenarios that names no controllers runs the SLIP's.
        let named = line_of_key(text, "controllers").is_some() || overrides.controllers.is_some();
        if !named && bases.iter().all(|b| b.slip) {
            spec.controllers = slip::CONTROLLERS.iter().map(|c| c.to_string()).collect();
        }
        for base in &bases {
            if let Some(c) = spec.controllers.iter().find(|c| !base.runs(c)) {
                let (line, key) = origin("controllers");
                return Err(err(
                    line,
                    Some(key),
                    format!(
                        "unknown controller `{c}` for scenario {} (one of {})",
                        base.label,
                        base.controller_names()
                    ),
                ));
            }
        }
        // Expand the cases.
        let mut cases = Vec::new();
        let mut keys: Vec<String> = Vec::new();
        let none: Vec<CaseSpec> = vec![CaseSpec {
            name: "base".into(),
            vary: Vec::new(),
        }];
        let case_specs = if spec.cases.is_empty() {
            &none
        } else {
            &spec.cases
        };
        for c in case_specs {
            let mut axes = Vec::new();
            let mut points: Vec<Point> = vec![Vec::new()];
            for group in &c.vary {
                let mut len = None;
                let mut lists = Vec::new();
                for (k, v) in &flatten(group) {
                    let line = line_of_key(text, k);
                    let list = match v {
                        Value::Array(a) => a.clone(),
                        _ => {
                            return Err(err(
                                line,
                                Some(k.clone()),
                                "a variation must be a list of values".into(),
                            ));
                        }
                    };
                    if list.is_empty() || len.is_some_and(|l| l != list.len()) {
                        return Err(err(
                            line,
                            Some(k.clone()),
                            format!(
                                "zipped lists must be non-empty and of one length ({} here, {} before)",
                                list.len(),
                                len.unwrap_or(0)
                            ),
                        ));
                    }
                    len = Some(list.len());
                    if !keys.contains(k) {
                        keys.push(k.clone());
                    }
                    lists.push((k.clone(), list));
                }
                let Some(len) = len else { continue };
                if points.len().saturating_mul(len) > MAX_EPISODES {
                    return Err(err(
                        None,
                        Some(format!("cases.{}", c.name)),
                        format!("more than {MAX_EPISODES} points"),
                    ));
                }
                axes.push(lists.iter().map(|(k, _)| k.clone()).collect());
                points = points
                    .iter()
                    .flat_map(|p| {
                        (0..len).map(|j| {
                            let mut q = p.clone();
                            q.extend(lists.iter().map(|(k, l)| (k.clone(), l[j].clone())));
                            q
                        })
                    })
                    .collect();
            }
            cases.push(Case {
                name: c.name.clone(),
                axes,
                points,
            });
        }
        // Every set key and every varied value must be a key of the scenario format.
        for base in &bases {
            let check = |k: &str, v: &Value| -> Result<(), SweepError> {
                let (line, key) = origin(k);
                let mut t = base.table.clone();
                set_path(&mut t, k, v.clone()).map_err(|m| err(line, Some(key.clone()), m))?;
                let s =
                    toml::to_string(&t).map_err(|e| err(line, Some(key.clone()), e.to_string()))?;
                let parsed = match base.slip {
                    true => toml::from_str::<SlipScenarioSpec>(&s).map(|_| ()),
                    false => toml::from_str::<ScenarioSpec>(&s).map(|_| ()),
                };
                parsed.map_err(|e| {
                    err(
                        line,
                        Some(key.clone()),
                        format!(
                            "not accepted by scenario {}: {}",
                            base.label,
                            e.message().trim().replace('\n', " ")
                        ),
                    )
                })
            };
            for (k, v) in flatten(&spec.set).iter().chain(&overrides.set) {
                check(k, v)?;
            }
            for c in &cases {
                for p in &c.points {
                    for (k, v) in p {
                        check(k, v)?;
                    }
                }
            }
            if let Some(pl) = &spec.push_limit {
                check(&pl.key, &Value::Float(pl.max))?;
            }
        }
        let directions: Vec<Option<Direction>> = match &spec.push_limit {
            Some(p) => p.directions.iter().map(|d| Some(*d)).collect(),
            None => vec![None],
        };
        let total = bases.len() as u128
            * cases.iter().map(|c| c.points.len() as u128).sum::<u128>()
            * spec.controllers.len() as u128
            * directions.len() as u128;
        if total > MAX_EPISODES as u128 {
            return Err(err(
                None,
                Some("cases".into()),
                format!("{total} episodes: at most {MAX_EPISODES}"),
            ));
        }
        let mut episodes = Vec::with_capacity(total as usize);
        for b in 0..bases.len() {
            for (ci, c) in cases.iter().enumerate() {
                for p in 0..c.points.len() {
                    for k in &spec.controllers {
                        for d in &directions {
                            episodes.push(Episode {
                                index: episodes.len(),
                                base: b,
                                case: ci,
                                point: p,
                                controller: k.clone(),
                                direction: *d,
                            });
                        }
                    }
                }
            }
        }
        let overrides_text = overrides.text();
        let mut parts: Vec<&str> = vec![text];
        parts.extend(bases.iter().map(|b| b.text.as_str()));
        // A spec without overrides keeps the hash it had before they existed.
        if !overrides_text.is_empty() {
            parts.push(&overrides_text);
        }
        let plan = SweepPlan {
            hash: fnv1a(&parts),
            overrides: overrides.set.clone(),
            spec,
            file: file.into(),
            bases,
            cases,
            episodes,
            keys,
        };
        let walks = plan.spec.push_limit.as_ref().map_or(1, |p| p.max_walks()) as u64;
        let steps: u64 = plan.episodes.iter().map(|e| plan.steps_of(e) * walks).sum();
        if steps > MAX_TOTAL_STEPS {
            return Err(err(
                None,
                Some("walk.steps".into()),
                format!("{steps} simulated steps in all: at most {MAX_TOTAL_STEPS}"),
            ));
        }
        Ok(plan)
    }

    /// The scenario document of episode `e`: base, then `set`, then the point.
    pub fn table_of(&self, e: &Episode) -> Result<Table, String> {
        let mut t = self.bases[e.base].table.clone();
        for (k, v) in flatten(&self.spec.set) {
            set_path(&mut t, &k, v)?;
        }
        for (k, v) in &self.overrides {
            set_path(&mut t, k, v.clone())?;
        }
        for (k, v) in &self.cases[e.case].points[e.point] {
            set_path(&mut t, k, v.clone())?;
        }
        Ok(t)
    }

    /// Steps episode `e` walks (`walk.steps`, default 30) — for the bound.
    fn steps_of(&self, e: &Episode) -> u64 {
        let default = match self.bases[e.base].slip {
            true => slip::WalkSpec::default().steps,
            false => crate::mpc::MpcSettings::default().steps,
        } as u64;
        let lookup = |t: &Table| {
            t.get("walk")
                .and_then(|w| w.get("steps"))
                .and_then(Value::as_integer)
        };
        let varied = self.cases[e.case].points[e.point]
            .iter()
            .find(|(k, _)| k == "walk.steps")
            .and_then(|(_, v)| v.as_integer());
        let set = self
            .overrides
            .iter()
            .rev()
            .cloned()
            .chain(flatten(&self.spec.set))
            .find(|(k, _)| k == "walk.steps")
            .and_then(|(_, v)| v.as_integer());
        varied
            .or(set)
            .or_else(|| lookup(&self.bases[e.base].table))
            .map_or(default, |s| s.max(0) as u64)
    }
}
