//! The terrain cost map: a validated point cloud `{(s_i, c_i)}` and its
//! interpolant.
//!
//! Symbols: `s` ground distance along the slope [m], `c` cost [–] (`c ≥ 0`),
//! `n` number of distinct points.
//!
//! Validation (each failure is a [`TerrainError`] naming the line or point):
//! `s` finite; `c` finite and `≥ 0`; points with equal `s` and equal `c` are
//! merged, equal `s` with different `c` is an error; at least one point.
//! Rows may come in any order. Memory: three `f64` per point once built;
//! while loading, one `(s, c, line)` record per row (the file itself is
//! streamed, never held whole).

use super::TerrainError;
use super::interp::Pchip;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;

/// Where a point came from, for error messages.
#[derive(Clone, Copy)]
pub(crate) enum Origin<'a> {
    /// A CSV file: `(name, line)` with 1-based line numbers.
    Csv(&'a str),
    /// An in-memory list: 0-based index.
    List(&'a str),
}

impl Origin<'_> {
    fn name(&self) -> &str {
        match self {
            Origin::Csv(n) | Origin::List(n) => n,
        }
    }

    fn at(&self, tag: u64) -> String {
        match self {
            Origin::Csv(name) => format!("{name} line {tag}"),
            Origin::List(name) => format!("{name} point {tag}"),
        }
    }
}

/// A terrain cost map: immutable, `Send + Sync`, cheap to clone (shared
/// `Arc`).
///
/// ```
/// use stepwise::terrain::{TerrainMap, LocalModelSettings};
/// let map = TerrainMap::from_points([(0.0, 0.0), (1.0, 1.0), (2.0, 4.0)]).unwrap();
/// let (c, dc, ddc) = map.derivatives(1.0);
/// assert!((c - 1.0).abs() < 1e-12 && dc > 0.0 && ddc > 0.0);
/// let model = map.local_model(1.0, &LocalModelSettings::default()).unwrap();
/// assert!(model.slope > 0.0);
/// ```
#[derive(Clone, Debug)]
pub struct TerrainMap {
    interpolant: Arc<Pchip>,
}

/// `(s, value, tag)` records (values checked by the caller) sorted by `s`
/// — the first occurrence first — with exact duplicates merged; the same
/// `s` with two values is an error naming both records (`at(tag)`).
pub(super) fn sort_and_merge(
    mut records: Vec<(f64, f64, u64)>,
    at: &dyn Fn(u64) -> String,
    what: &'static str,
) -> Result<(Vec<f64>, Vec<f64>), TerrainError> {
    if !records.is_sorted_by(|a, b| a.0 <= b.0) {
        // Stable on the tag so the first occurrence stays first.
        records.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
    }
    let mut s = Vec::with_capacity(records.len());
    let mut v = Vec::with_capacity(records.len());
    let mut last_tag = 0u64;
    for &(si, vi, tag) in &records {
        if let (Some(&prev), Some(&prev_v)) = (s.last(), v.last())
            && si == prev
        {
            if vi != prev_v {
                return Err(TerrainError::ConflictingDuplicate {
                    at: at(tag),
                    what,
                    first_at: at(last_tag),
                    s: si,
                    first: prev_v,
                    second: vi,
                });
            }
            continue;
        }
        s.push(si);
        v.push(vi);
        last_tag = tag;
    }
    Ok((s, v))
}

impl TerrainMap {
    /// Build a map from `(s, cost)` pairs in any order.
    pub fn from_points(
        points: impl IntoIterator<Item = (f64, f64)>,
    ) -> Result<TerrainMap, TerrainError> {
        let records = points
            .into_iter()
            .enumerate()
            .map(|(i, (s, c))| (s, c, i as u64))
            .collect();
        Self::from_records(records, Origin::List("map"))
    }

    /// Build from `s` and `cost` columns of equal length.
    pub fn from_columns(s: &[f64], cost: &[f64]) -> Result<TerrainMap, TerrainError> {
        if s.len() != cost.len() {
            return Err(TerrainError::param(
                "cost.len",
                cost.len() as f64,
                "must equal s.len",
            ));
        }
        Self::from_points(s.iter().copied().zip(cost.iter().copied()))
    }

    /// Load a CSV file with header `s,cost` (column order free, extra columns
    /// ignored, `#` comment lines and surrounding blanks allowed).
    pub fn from_csv_path(path: impl AsRef<Path>) -> Result<TerrainMap, TerrainError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let file = crate::input::open(path, crate::input::MAX_CSV_BYTES).map_err(|e| {
            TerrainError::Io {
                path: name.clone(),
                message: e.to_string(),
            }
        })?;
        Self::from_csv_reader(std::io::BufReader::with_capacity(1 << 16, file), &name)
    }

    /// Load CSV from any reader; `name` is used in error messages.
    pub fn from_csv_reader(reader: impl Read, name: &str) -> Result<TerrainMap, TerrainError> {
        let records = read_two_columns(reader, name, "s", "cost")?;
        Self::from_records(records, Origin::Csv(name))
    }

    /// Validate, sort, merge duplicates and build the interpolant.
    pub(crate) fn from_records(
        records: Vec<(f64, f64, u64)>,
        origin: Origin<'_>,
    ) -> Result<TerrainMap, TerrainError> {
        for &(s, c, tag) in &records {
            if !s.is_finite() {
                return Err(TerrainError::InvalidValue {
                    at: origin.at(tag),
                    field: "s",
                    value: s,
                    reason: "is not a finite number",
                });
            }
            if !c.is_finite() || c < 0.0 {
                return Err(TerrainError::InvalidValue {
                    at: origin.at(tag),
                    field: "cost",
                    value: c,
                    reason: "must be a finite number >= 0",
                });
            }
        }
        if records.is_empty() {
            return Err(TerrainError::Empty {
                origin: origin.name().to_string(),
                what: "terrain map",
            });
        }
        let (s, c) = sort_and_merge(records, &|tag| origin.at(tag), "cost")?;
        Ok(Self::from_sorted_unchecked(s, c))
    }

    /// `s` strictly increasing, costs valid, non-empty.
    pub(crate) fn from_sorted_unchecked(s: Vec<f64>, c: Vec<f64>) -> TerrainMap {
        TerrainMap {
            interpolant: Arc::new(Pchip::new(s, c)),
        }
    }

    /// Number of distinct points.
    pub fn len(&self) -> usize {
        self.interpolant.s().len()
    }

    /// Always `false`: an empty map cannot be built.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point positions `s_i` [m], strictly increasing.
    pub fn s(&self) -> &[f64] {
        self.interpolant.s()
    }

    /// Point costs `c_i`, matching [`TerrainMap::s`].
    pub fn costs(&self) -> &[f64] {
        self.interpolant.c()
    }

    /// `(s_first, s_last)` [m].
    pub fn range(&self) -> (f64, f64) {
        let s = self.s();
        (s[0], s[s.len() - 1])
    }

    /// Heap memory held by the map [bytes]: exactly three `f64` per point.
    pub fn heap_bytes(&self) -> usize {
        self.interpolant.heap_bytes()
    }

    /// The points with `lo ≤ s ≤ hi`, borrowed (no copy), `O(log n)`.
    pub fn points_in(&self, lo: f64, hi: f64) -> (&[f64], &[f64]) {
        let (i, j) = self.index_range(lo, hi);
        (&self.s()[i..j], &self.costs()[i..j])
    }

    /// Index range `[i, j)` of the points with `lo ≤ s ≤ hi`.
    pub(crate) fn index_range(&self, lo: f64, hi: f64) -> (usize, usize) {
        let s = self.s();
        let i = s.partition_point(|&v| v < lo);
        let j = s.partition_point(|&v| v <= hi).max(i);
        (i, j)
    }

    /// A new map from only the points with `lo ≤ s ≤ hi` (its own interpolant,
    /// constant beyond them). Errors with [`TerrainError::Empty`] when no
    /// point lies in the range.
    pub fn restrict(&self, lo: f64, hi: f64) -> Result<TerrainMap, TerrainError> {
        let (s, c) = self.points_in(lo, hi);
        if s.is_empty() {
            return Err(TerrainError::Empty {
                origin: format!("window [{lo}, {hi}] m"),
                what: "terrain map",
            });
        }
        Ok(Self::from_sorted_unchecked(s.to_vec(), c.to_vec()))
    }

    /// A new map with `field(s_i)` added to every point's cost. The field is
    /// sampled at the existing `s_i`; a negative total is an error naming the
    /// point.
    pub fn with_added(
        &self,
        field: &super::FeatureField,
        origin: &str,
    ) -> Result<TerrainMap, TerrainError> {
        let s = self.s().to_vec();
        let mut c = Vec::with_capacity(s.len());
        for (i, (&si, &ci)) in s.iter().zip(self.costs()).enumerate() {
            let v = ci + field.eval(si);
            if !v.is_finite() || v < 0.0 {
                return Err(TerrainError::InvalidValue {
                    at: format!("{origin} point {i} (s = {si} m)"),
                    field: "cost",
                    value: v,
                    reason: "must be a finite number >= 0",
                });
            }
            c.push(v);
        }
        Ok(Self::from_sorted_unchecked(s, c))
    }

    /// True cost `c(s)` from the interpolant. `O(log n)`, allocation-free.
    /// Constant beyond the data range; NaN for a NaN `s`.
    #[inline]
    pub fn cost(&self, s: f64) -> f64 {
        self.interpolant.value(s)
    }

    /// `(c, c', c'')` at `s` [–, 1/m, 1/m²]. `O(log n)`, allocation-free.
    /// Beyond the data range: `(end value, 0, 0)`.
    #[inline]
    pub fn derivatives(&self, s: f64) -> (f64, f64, f64) {
        self.interpolant.eval(s)
    }

    /// Write the points as CSV with header `s,cost` (shortest round-trip
    /// decimal form, so the same map gives the same bytes).
    pub fn write_csv(&self, mut out: impl Write) -> std::io::Result<()> {
        let mut buf = String::with_capacity(64);
        out.write_all(b"s,cost\n")?;
        for (s, c) in self.s().iter().zip(self.costs()) {
            use std::fmt::Write as _;
            buf.clear();
            let _ = writeln!(buf, "{s},{c}");
            out.write_all(buf.as_bytes())?;
        }
        out.flush()
    }
}

/// Stream a CSV with (at least) the two named columns into
/// `(x, y, line)` records.
pub(crate) fn read_two_columns(
    reader: impl Read,
    name: &str,
    x_col: &str,
    y_col: &str,
) -> Result<Vec<(f64, f64, u64)>, TerrainError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .buffer_capacity(1 << 16)
        .from_reader(reader);
    let csv_err = |e: csv::Error| {
        let line = e.position().map(|p| p.line()).unwrap_or(0);
        TerrainError::Parse {
            at: if line > 0 {
                format!("{name} line {line}")
            } else {
                name.to_string()
            },
            message: match e.kind() {
                csv::ErrorKind::Io(io) => io.to_string(),
                csv::ErrorKind::UnequalLengths {
                    expected_len, len, ..
                } => format!("expected {expected_len} fields, found {len}"),
                csv::ErrorKind::Utf8 { .. } => "invalid UTF-8".to_string(),
                _ => e.to_string(),
            },
        }
    };
    let headers = rdr.byte_headers().map_err(csv_err)?.clone();
    let find = |col: &str| headers.iter().position(|h| h == col.as_bytes());
    let (Some(ix), Some(iy)) = (find(x_col), find(y_col)) else {
        let found: String = headers
            .iter()
            .map(|h| String::from_utf8_lossy(h).into_owned())
            .collect::<Vec<_>>()
            .join(",")
            .chars()
            .take(80)
            .collect();
        return Err(TerrainError::Parse {
            at: format!("{name} line 1"),
            message: format!(
                "header must name the columns `{x_col}` and `{y_col}`, found {found:?}"
            ),
        });
    };
    let mut out = Vec::new();
    let mut record = csv::ByteRecord::new();
    loop {
        match rdr.read_byte_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(csv_err(e)),
        }
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        let field = |i: usize, col: &str| -> Result<f64, TerrainError> {
            let raw = record.get(i).unwrap_or(b"");
            let text = std::str::from_utf8(raw).map_err(|_| TerrainError::Parse {
                at: format!("{name} line {line}"),
                message: format!("column `{col}` is not valid UTF-8"),
            })?;
            text.parse::<f64>().map_err(|_| TerrainError::Parse {
                at: format!("{name} line {line}"),
                message: format!("column `{col}` = {text:?} is not a number"),
            })
        };
        let x = field(ix, x_col)?;
        let y = field(iy, y_col)?;
        out.push((x, y, line));
    }
    Ok(out)
}
