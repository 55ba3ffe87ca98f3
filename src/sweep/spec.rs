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
use std::collections::HashMap;
use std::hash::Hash;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue};
use toml::{Spanned, Table, Value};

/// Most episodes one sweep may hold.
pub const MAX_EPISODES: usize = 100_000;
/// Most simulated steps one sweep may hold (Σ over episodes of steps × walks).
pub const MAX_TOTAL_STEPS: u64 = 20_000_000;

/// `[push_limit]`: the push-limit search mode.
#[derive(Clone, Debug, Deserialize, PartialEq, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushLimitSpec {
    /// The scenario key of the searched magnitude [N·s]: a push's impulse,
    /// `pushes[N].impulse`, which nothing else in the spec may set. Default
    /// `"pushes[0].impulse"`.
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
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Hash, serde::Serialize)]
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

/// One step of a path into the spec document: a key or a list entry.
#[derive(Clone, Copy)]
enum At<'k> {
    Key(&'k str),
    Item(usize),
}
use At::{Item, Key};

/// Where the spec's keys and values are: 1-based lines from the parsed document's spans
/// (no lines when the document cannot be parsed that way).
struct Lines<'a> {
    text: &'a str,
    doc: Option<Spanned<DeTable<'a>>>,
}

fn entry<'t, 'i>(table: &'t DeTable<'i>, key: &str) -> Option<&'t Spanned<DeValue<'i>>> {
    table
        .iter()
        .find(|(k, _)| k.get_ref().as_ref() == key)
        .map(|(_, v)| v)
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Lines<'a> {
        Lines {
            text,
            doc: DeTable::parse(text).ok(),
        }
    }

    fn line(&self, pos: usize) -> usize {
        self.text[..pos.min(self.text.len())].matches('\n').count() + 1
    }

    /// The value at `path` (keys of tables, entries of lists).
    fn get(&self, path: &[At]) -> Option<&Spanned<DeValue<'a>>> {
        let (first, rest) = path.split_first()?;
        let Key(k) = first else { return None };
        let mut cur = entry(self.doc.as_ref()?.get_ref(), k)?;
        for step in rest {
            cur = match (step, cur.get_ref()) {
                (Key(k), DeValue::Table(t)) => entry(t, k)?,
                (Item(i), DeValue::Array(a)) => a.get(*i)?,
                _ => return None,
            };
        }
        Some(cur)
    }

    /// The line of the value at `path`.
    fn at(&self, path: &[At]) -> Option<usize> {
        self.get(path).map(|v| self.line(v.span().start))
    }

    /// The dotted keys of the table at `path` as [`flatten`] gives them, each with its line.
    fn leaves(&self, path: &[At]) -> Vec<(String, usize)> {
        fn walk(lines: &Lines, t: &DeTable, prefix: &str, out: &mut Vec<(String, usize)>) {
            for (k, v) in t.iter() {
                let name = match prefix {
                    "" => k.get_ref().to_string(),
                    p => format!("{p}.{}", k.get_ref()),
                };
                match v.get_ref() {
                    DeValue::Table(t) => walk(lines, t, &name, out),
                    _ => out.push((name, lines.line(v.span().start))),
                }
            }
        }
        let mut out = Vec::new();
        if let Some(DeValue::Table(t)) = self.get(path).map(|v| v.get_ref()) {
            walk(self, t, "", &mut out);
        }
        out
    }
}

/// The line of each of `items`' keys, in order, from `leaves` (the same table's keys
/// with their lines): a key's n-th occurrence gets its n-th line.
fn lines_of(items: &[(String, Value)], leaves: &[(String, usize)]) -> Vec<Option<usize>> {
    let mut used = vec![false; leaves.len()];
    items
        .iter()
        .map(|(k, _)| {
            let i = (0..leaves.len()).find(|&i| !used[i] && leaves[i].0 == *k)?;
            used[i] = true;
            Some(leaves[i].1)
        })
        .collect()
}

/// The first entry of `items` equal to an earlier one: `(its index, the earlier's)`.
fn first_duplicate<T: Hash + Eq>(items: &[T]) -> Option<(usize, usize)> {
    let mut seen: HashMap<&T, usize> = HashMap::new();
    items
        .iter()
        .enumerate()
        .find_map(|(j, x)| seen.insert(x, j).map(|i| (j, i)))
}

/// A parsed dotted path (`pushes[0].impulse` → `[("pushes", Some(0)), ("impulse", None)]`).
type KeyPath = Vec<(String, Option<usize>)>;

/// Whether setting the path `a` also sets (part of) the value at the path `b`: `a` is `b`
/// or a table or list above it.
fn covers(a: &KeyPath, b: &KeyPath) -> bool {
    let n = a.len();
    n >= 1
        && n <= b.len()
        && a[..n - 1] == b[..n - 1]
        && a[n - 1].0 == b[n - 1].0
        && (a[n - 1].1.is_none() || a[n - 1].1 == b[n - 1].1)
}

/// Whether setting `key` (parsed) to `value` gives a value to the path `target`: the
/// same key, or a table or list above it whose value holds `target`'s entry.
fn gives(key: &KeyPath, value: &Value, target: &KeyPath) -> bool {
    if !covers(key, target) {
        return false;
    }
    let n = key.len();
    let mut v = value;
    if key[n - 1].1.is_none()
        && let Some(i) = target[n - 1].1
    {
        let Some(x) = v.as_array().and_then(|a| a.get(i)) else {
            return false;
        };
        v = x;
    }
    for (name, index) in &target[n..] {
        let Some(x) = v.get(name.as_str()) else {
            return false;
        };
        v = x;
        if let Some(i) = index {
            let Some(x) = v.as_array().and_then(|a| a.get(*i)) else {
                return false;
            };
            v = x;
        }
    }
    true
}

/// `pushes[N].impulse`: the only keys a push-limit search may search.
fn is_push_impulse(path: &KeyPath) -> bool {
    matches!(path.as_slice(), [(p, Some(_)), (i, None)] if p == "pushes" && i == "impulse")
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
        let lines = Lines::new(text);
        // The line of a field (`path`), else of the first `name =` in the file.
        let line_at = |path: &[At], name: &str| lines.at(path).or_else(|| line_of_key(text, name));
        // Where the controllers come from: the file's line, or the flag.
        let controllers_at = |item: Option<usize>| -> (Option<usize>, String) {
            if overrides.controllers.is_some() {
                return (None, "--controllers".into());
            }
            let line = item.and_then(|i| lines.at(&[Key("controllers"), Item(i)]));
            (
                line.or_else(|| line_at(&[Key("controllers")], "controllers")),
                "controllers".into(),
            )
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
                line_at(&[Key("scenarios")], "scenarios"),
                Some("scenarios".into()),
                "must name at least one scenario".into(),
            ));
        }
        if let Some((j, _)) = first_duplicate(&spec.scenarios) {
            return Err(err(
                line_at(&[Key("scenarios"), Item(j)], "scenarios"),
                Some("scenarios".into()),
                format!("\"{}\" given twice", spec.scenarios[j]),
            ));
        }
        if spec.controllers.is_empty() {
            let (line, key) = controllers_at(None);
            return Err(err(
                line,
                Some(key),
                "must name at least one controller".into(),
            ));
        }
        if let Some((j, _)) = first_duplicate(&spec.controllers) {
            let (line, key) = controllers_at(Some(j));
            return Err(err(
                line,
                Some(key),
                format!("\"{}\" given twice", spec.controllers[j]),
            ));
        }
        if let Some((j, i)) =
            first_duplicate(&spec.cases.iter().map(|c| &c.name).collect::<Vec<_>>())
        {
            return Err(err(
                lines.at(&[Key("cases"), Item(j), Key("name")]),
                Some(format!("cases[{j}].name")),
                format!(
                    "\"{}\" given twice (also cases[{i}]{}): the rows of two cases must be told apart",
                    spec.cases[j].name,
                    lines
                        .at(&[Key("cases"), Item(i), Key("name")])
                        .map_or(String::new(), |l| format!(", line {l}"))
                ),
            ));
        }
        // The key a push-limit search sets (parsed): nothing else may set it.
        let mut searched: Option<KeyPath> = None;
        if let Some(p) = &spec.push_limit {
            let header = line_of_key(text, "[push_limit]");
            let line = |field: &str| lines.at(&[Key("push_limit"), Key(field)]).or(header);
            if !(p.max.is_finite() && p.max > 0.0 && p.max <= 1000.0) {
                return Err(err(
                    line("max"),
                    Some("push_limit.max".into()),
                    format!("{}: must be in (0, 1000] N·s", p.max),
                ));
            }
            if !(p.tolerance >= 1e-3 && p.tolerance <= p.max) {
                return Err(err(
                    line("tolerance"),
                    Some("push_limit.tolerance".into()),
                    format!("{}: must be in [0.001, max] N·s", p.tolerance),
                ));
            }
            if !(1..=100).contains(&p.scan) {
                return Err(err(
                    line("scan"),
                    Some("push_limit.scan".into()),
                    format!("{}: must be in 1..=100", p.scan),
                ));
            }
            if p.directions.is_empty() {
                return Err(err(
                    line("directions"),
                    Some("push_limit.directions".into()),
                    "must hold forward and/or backward".into(),
                ));
            }
            if let Some((j, _)) = first_duplicate(&p.directions) {
                return Err(err(
                    lines
                        .at(&[Key("push_limit"), Key("directions"), Item(j)])
                        .or(line("directions")),
                    Some("push_limit.directions".into()),
                    format!("\"{}\" given twice", p.directions[j].name()),
                ));
            }
            match segments(&p.key) {
                Ok(path) if is_push_impulse(&path) => searched = Some(path),
                _ => {
                    return Err(err(
                        line("key"),
                        Some("push_limit.key".into()),
                        format!(
                            "\"{}\": must be a push's impulse, pushes[N].impulse [N·s]",
                            p.key
                        ),
                    ));
                }
            }
        }
        // A key the push-limit search sets may not be set by the spec too: its value would be lost.
        let searched_by = |k: &str, values: &[&Value]| -> bool {
            match (&searched, segments(k)) {
                (Some(target), Ok(path)) => values.iter().any(|v| gives(&path, v, target)),
                _ => false,
            }
        };
        let search_note = |p: &PushLimitSpec| {
            format!(
                "the push-limit search sets it (push_limit.key = \"{}\"): leave it to the search",
                p.key
            )
        };
        // `[set]`, each key with its line: a key may be set there once.
        let set_items = flatten(&spec.set);
        let set_lines: Vec<Option<usize>> = lines_of(&set_items, &lines.leaves(&[Key("set")]))
            .into_iter()
            .zip(&set_items)
            .map(|(l, (k, _))| l.or_else(|| line_of_key(text, k)))
            .collect();
        if let Some((j, i)) = first_duplicate(&set_items.iter().map(|(k, _)| k).collect::<Vec<_>>())
        {
            // Reported at the later of the two lines, naming the earlier.
            let (j, i) = match (set_lines[j], set_lines[i]) {
                (Some(a), Some(b)) if b > a => (i, j),
                _ => (j, i),
            };
            return Err(err(
                set_lines[j],
                Some(set_items[j].0.clone()),
                format!(
                    "set twice in [set]{}",
                    set_lines[i].map_or(String::new(), |l| format!(" (also line {l})"))
                ),
            ));
        }
        if let Some(p) = &spec.push_limit {
            for ((k, v), line) in set_items.iter().zip(&set_lines) {
                if searched_by(k, &[v]) {
                    return Err(err(
                        *line,
                        Some(k.clone()),
                        format!("set in [set], but {}", search_note(p)),
                    ));
                }
            }
            for (k, v) in &overrides.set {
                if searched_by(k, &[v]) {
                    return Err(err(None, Some(format!("--set {k}")), search_note(p)));
                }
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
                            line_at(&[Key("scenarios")], "scenarios"),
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
        // The rows name their scenario by its label: two bases may not share one.
        if let Some((j, i)) = first_duplicate(&bases.iter().map(|b| &b.label).collect::<Vec<_>>()) {
            return Err(err(
                line_at(&[Key("scenarios"), Item(j)], "scenarios"),
                Some("scenarios".into()),
                format!(
                    "\"{}\" and \"{}\" would both be labelled \"{}\" in the rows: rename one file",
                    spec.scenarios[i], spec.scenarios[j], bases[j].label
                ),
            ));
        }
        // A spec of SLIP scenarios that names no controllers runs the SLIP's.
        let named = lines.at(&[Key("controllers")]).is_some()
            || line_of_key(text, "controllers").is_some()
            || overrides.controllers.is_some();
        if !named && bases.iter().all(|b| b.slip) {
            spec.controllers = slip::CONTROLLERS.iter().map(|c| c.to_string()).collect();
        }
        for base in &bases {
            if let Some(j) = spec.controllers.iter().position(|c| !base.runs(c)) {
                let (line, key) = controllers_at(Some(j));
                return Err(err(
                    line,
                    Some(key),
                    format!(
                        "unknown controller `{}` for scenario {} (one of {})",
                        spec.controllers[j],
                        base.label,
                        base.controller_names()
                    ),
                ));
            }
        }
        // Expand the cases; per case, the line of each varied key.
        let mut cases = Vec::new();
        let mut case_lines: Vec<HashMap<String, Option<usize>>> = Vec::new();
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
        for (ci, c) in case_specs.iter().enumerate() {
            let mut axes = Vec::new();
            let mut points: Vec<Point> = vec![Vec::new()];
            // The keys this case varies so far: parsed, with their lines.
            let mut varied: Vec<(String, KeyPath, Option<usize>)> = Vec::new();
            for (gi, group) in c.vary.iter().enumerate() {
                let mut len = None;
                let mut lists = Vec::new();
                let mut first_line = None;
                let items = flatten(group);
                let group_lines = lines_of(
                    &items,
                    &lines.leaves(&[Key("cases"), Item(ci), Key("vary"), Item(gi)]),
                );
                for ((k, v), line) in items.iter().zip(group_lines) {
                    let line = line.or_else(|| line_of_key(text, k));
                    let path = segments(k).map_err(|m| err(line, Some(k.clone()), m))?;
                    // One key varied twice (or a table and a key in it) would be
                    // labelled with one value and walked with the other.
                    if let Some((other, _, first)) = varied
                        .iter()
                        .find(|(_, p, _)| covers(p, &path) || covers(&path, p))
                    {
                        // Reported at the later of the two lines, naming the earlier.
                        let (mut here, mut there) = ((k, line), (other, *first));
                        if let (Some(a), Some(b)) = (here.1, there.1)
                            && b > a
                        {
                            (here, there) = (there, here);
                        }
                        let at = there.1.map_or(String::new(), |l| format!(" (line {l})"));
                        let what = match here.0 == there.0 {
                            true => format!("varied twice in case \"{}\"{at}", c.name),
                            false => {
                                format!("overlaps {}, varied in case \"{}\"{at}", there.0, c.name)
                            }
                        };
                        return Err(err(
                            here.1,
                            Some(here.0.clone()),
                            format!("{what}: a case may vary each key once"),
                        ));
                    }
                    varied.push((k.clone(), path, line));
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
                    if let Some(p) = &spec.push_limit
                        && searched_by(k, &list.iter().collect::<Vec<_>>())
                    {
                        return Err(err(
                            line,
                            Some(k.clone()),
                            format!("varied in case \"{}\", but {}", c.name, search_note(p)),
                        ));
                    }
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
                    first_line = first_line.or(line);
                    lists.push((k.clone(), list));
                }
                let Some(len) = len else { continue };
                // A point listed twice would run twice and count twice in every table.
                let tuples: Vec<String> = (0..len)
                    .map(|j| {
                        let values: Vec<String> =
                            lists.iter().map(|(_, l)| l[j].to_string()).collect();
                        values.join(", ")
                    })
                    .collect();
                if let Some((j, i)) = first_duplicate(&tuples) {
                    let (k, _) = &lists[0];
                    return Err(err(
                        first_line,
                        Some(k.clone()),
                        format!(
                            "value {} ({}) repeats value {} of the list in case \"{}\": each point once",
                            j + 1,
                            tuples[j],
                            i + 1,
                            c.name
                        ),
                    ));
                }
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
            case_lines.push(varied.into_iter().map(|(k, _, l)| (k, l)).collect());
            cases.push(Case {
                name: c.name.clone(),
                axes,
                points,
            });
        }
        // Every set key and every varied value must be a key of the scenario format.
        for base in &bases {
            let check = |k: &str,
                         v: &Value,
                         line: Option<usize>,
                         key: &str,
                         what: &str|
             -> Result<(), SweepError> {
                let mut t = base.table.clone();
                set_path(&mut t, k, v.clone())
                    .map_err(|m| err(line, Some(key.into()), format!("{what}{m}")))?;
                let s = toml::to_string(&t)
                    .map_err(|e| err(line, Some(key.into()), format!("{what}{e}")))?;
                let parsed = match base.slip {
                    true => toml::from_str::<SlipScenarioSpec>(&s).map(|_| ()),
                    false => toml::from_str::<ScenarioSpec>(&s).map(|_| ()),
                };
                parsed.map_err(|e| {
                    err(
                        line,
                        Some(key.into()),
                        format!(
                            "{what}not accepted by scenario {}: {}",
                            base.label,
                            e.message().trim().replace('\n', " ")
                        ),
                    )
                })
            };
            for ((k, v), line) in set_items.iter().zip(&set_lines) {
                check(k, v, *line, k, "")?;
            }
            for (k, v) in &overrides.set {
                check(k, v, None, &format!("--set {k}"), "")?;
            }
            for (c, at) in cases.iter().zip(&case_lines) {
                for p in &c.points {
                    for (k, v) in p {
                        check(k, v, at.get(k).copied().flatten(), k, "")?;
                    }
                }
            }
            if let Some(pl) = &spec.push_limit {
                let line = lines
                    .at(&[Key("push_limit"), Key("key")])
                    .or_else(|| line_of_key(text, "[push_limit]"));
                let what = format!("\"{}\": ", pl.key);
                check(
                    &pl.key,
                    &Value::Float(pl.max),
                    line,
                    "push_limit.key",
                    &what,
                )?;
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
