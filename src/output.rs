//! Writing results: every file is written atomically (a temporary file
//! beside the target, synced, then renamed over it), so a reader never sees
//! half a file and a failed run leaves nothing half-written.
//!
//! CSV and JSON are made here so that every file follows one convention:
//! a zero is written without a sign (`0.0`, never `-0.0`; numbers are
//! otherwise the shortest round-trip form), and a CSV column with a unit
//! names it as a suffix (`docs/report.md`, "Files and columns").

use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let file_name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file")
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A file of a set that could not be written: its path and why.
#[derive(Debug)]
pub struct SetWriteError {
    pub path: std::path::PathBuf,
    pub source: std::io::Error,
}

impl std::fmt::Display for SetWriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.source)
    }
}

impl std::error::Error for SetWriteError {}

/// Write every `(name, bytes)` of `files` into folder `dir` (created if
/// missing), all or nothing: each file is first written in full to a
/// temporary file in `dir` and synced; a target that exists and is not a
/// regular file is refused; only then are the temporary files renamed over
/// their targets. On any failure the temporary files are removed and the
/// targets renamed so far get their old contents back (or are removed if
/// they were new), so `dir` holds either the whole new set or what it held
/// before. The error names the file.
pub fn write_set_atomic<N: AsRef<str>>(
    dir: &Path,
    files: &[(N, Vec<u8>)],
) -> Result<(), SetWriteError> {
    let at = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SetWriteError { path, source }
    };
    std::fs::create_dir_all(dir).map_err(at(dir))?;
    let tag = std::process::id();
    let side = |name: &str, what: &str| dir.join(format!(".{name}.{tag}.{what}"));
    let targets: Vec<std::path::PathBuf> =
        files.iter().map(|(n, _)| dir.join(n.as_ref())).collect();
    let temps: Vec<std::path::PathBuf> =
        files.iter().map(|(n, _)| side(n.as_ref(), "tmp")).collect();
    let backups: Vec<std::path::PathBuf> =
        files.iter().map(|(n, _)| side(n.as_ref(), "old")).collect();
    let remove_temps = || {
        for t in &temps {
            let _ = std::fs::remove_file(t);
        }
    };
    // 1. Every file in full beside its target, and every target replaceable.
    let prepared = (|| {
        for ((_, bytes), tmp) in files.iter().zip(&temps) {
            let mut file = std::fs::File::create(tmp).map_err(at(tmp))?;
            file.write_all(bytes).map_err(at(tmp))?;
            file.sync_all().map_err(at(tmp))?;
        }
        for target in &targets {
            match std::fs::symlink_metadata(target) {
                Ok(meta) if !meta.file_type().is_file() => {
                    return Err(SetWriteError {
                        path: target.clone(),
                        source: std::io::Error::other(
                            "exists and is not a file (nothing was written)",
                        ),
                    });
                }
                _ => {}
            }
        }
        Ok(())
    })();
    if let Err(e) = prepared {
        remove_temps();
        return Err(e);
    }
    // 2. Old targets set aside, new ones renamed in; undone on a failure.
    let mut set_aside: Vec<usize> = Vec::new();
    let mut renamed: Vec<usize> = Vec::new();
    let mut result = Ok(());
    for (i, target) in targets.iter().enumerate() {
        if target.exists() {
            if let Err(source) = std::fs::rename(target, &backups[i]) {
                result = Err(SetWriteError {
                    path: target.clone(),
                    source,
                });
                break;
            }
            set_aside.push(i);
        }
        if let Err(source) = std::fs::rename(&temps[i], target) {
            result = Err(SetWriteError {
                path: target.clone(),
                source,
            });
            break;
        }
        renamed.push(i);
    }
    match result {
        Ok(()) => {
            for &i in &set_aside {
                let _ = std::fs::remove_file(&backups[i]);
            }
            Ok(())
        }
        Err(e) => {
            for &i in &renamed {
                let _ = std::fs::remove_file(&targets[i]);
            }
            for &i in &set_aside {
                let _ = std::fs::rename(&backups[i], &targets[i]);
            }
            remove_temps();
            Err(e)
        }
    }
}

/// Render rows as CSV (header first) into memory, zeros without a sign.
pub fn csv_bytes<R: serde::Serialize>(
    rows: impl IntoIterator<Item = R>,
) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row)?;
    }
    let bytes = writer
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))?;
    // serde offers no hook on a float alone, so a `-0.0` is mended as a cell.
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(bytes.as_slice());
    let mut mended = csv::Writer::from_writer(Vec::with_capacity(bytes.len()));
    let mut record = csv::StringRecord::new();
    while reader.read_record(&mut record)? {
        mended.write_record(record.iter().map(unsigned_zero_cell))?;
    }
    mended
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))
}

/// A cell that is a negative zero as its positive twin (`-0.0` → `0.0`,
/// `-0` → `0`); every other cell as it is.
pub fn unsigned_zero_cell(cell: &str) -> &str {
    match cell {
        "-0.0" => "0.0",
        "-0" => "0",
        other => other,
    }
}

/// `value` as pretty JSON, every negative zero made positive (keys in
/// serde_json's map order, i.e. sorted).
pub fn json_bytes<T: serde::Serialize>(value: &T) -> Result<Vec<u8>, serde_json::Error> {
    let mut v = serde_json::to_value(value)?;
    unsigned_zeros(&mut v);
    serde_json::to_vec_pretty(&v)
}

fn unsigned_zeros(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Number(n) if n.as_f64() == Some(0.0) && n.is_f64() => {
            *v = serde_json::Value::from(0.0);
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(unsigned_zeros),
        serde_json::Value::Object(map) => map.values_mut().for_each(unsigned_zeros),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Row {
        name: &'static str,
        x_m: f64,
        y: Option<f64>,
    }

    #[test]
    fn a_negative_zero_is_written_as_zero_and_nothing_else_changes() {
        let rows = [
            Row {
                name: "x",
                x_m: -0.0,
                y: Some(-0.0),
            },
            Row {
                name: "a,b",
                x_m: -1e-300,
                y: None,
            },
        ];
        let text = String::from_utf8(csv_bytes(rows).unwrap()).unwrap();
        assert_eq!(text, "name,x_m,y\nx,0.0,0.0\n\"a,b\",-1e-300,\n");
        let json = json_bytes(&serde_json::json!({"a": [-0.0, -2.0], "b": {"c": -0.0}})).unwrap();
        let text = String::from_utf8(json).unwrap();
        assert!(!text.contains("-0.0") && text.contains("-2.0"), "{text}");
    }
}
