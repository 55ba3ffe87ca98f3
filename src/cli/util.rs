//! Small helpers shared by the subcommands: the scenario source with its
//! `--set` keys, the output-folder check made before any work, and console
//! numbers without a minus sign on zero.

use super::gait::ModelKind;
use std::path::{Path, PathBuf};
use stepwise::input::{MAX_TOML_BYTES, read_text};
use stepwise::models::slip::scenario as slip;
use stepwise::overrides;
use stepwise::scenario::ScenarioError;

/// A scenario's text with the `--set` keys applied, the name errors give it and
/// the folder its relative paths resolve against.
pub struct Source {
    pub text: String,
    pub file: String,
    pub dir: PathBuf,
    overridden: bool,
}

impl Source {
    /// `walk`'s and `plan`'s `--scenario`, `--model` and `--set`: the source
    /// (the SLIP's embedded default for `--model slip`, else `compass`), and
    /// whether it is a SLIP scenario. Without `--model` the scenario's
    /// `[model] kind` decides; a `--model` that contradicts the scenario's
    /// kind is an error naming both.
    pub fn for_model(
        scenario: Option<&Path>,
        model: Option<ModelKind>,
        compass: (&str, &str),
        set: &[String],
    ) -> Result<(Source, bool), String> {
        let asked = model == Some(ModelKind::Slip);
        let default = match asked {
            true => (slip::DEFAULT, "<slip>"),
            false => compass,
        };
        let src = Source::read(scenario, default, set)?;
        let file_is_slip = slip::is_slip(&src.text);
        if let (Some(m), Some(path)) = (model, scenario) {
            let name = |k: ModelKind| match k {
                ModelKind::CompassGait => "compass-gait",
                ModelKind::Slip => "slip",
            };
            let file_kind = if file_is_slip {
                "[model] kind = \"slip\""
            } else {
                "a compass-gait scenario (no [model] kind = \"slip\")"
            };
            if (m == ModelKind::Slip) != file_is_slip {
                return Err(format!(
                    "--model {}: {} is {file_kind}; give --model {} or leave --model out",
                    name(m),
                    path.display(),
                    name(if file_is_slip {
                        ModelKind::Slip
                    } else {
                        ModelKind::CompassGait
                    })
                ));
            }
        }
        Ok((src, asked || file_is_slip))
    }

    /// The `--set` keys in `set` whose key is one of `ignored` or inside one
    /// of those tables (`pushes` covers `pushes[0].step`): the first as an
    /// error saying `command` does not read it.
    pub fn refuse_ignored_keys(
        set: &[String],
        ignored: &[&str],
        command: &str,
        why: &str,
    ) -> Result<(), String> {
        for arg in set {
            let (key, _) = overrides::parse(arg)?;
            let hit = ignored.iter().find(|&&k| {
                key == k
                    || key
                        .strip_prefix(k)
                        .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
            });
            if hit.is_some() {
                return Err(format!(
                    "--set {key}: `{command}` does not read this key ({why})"
                ));
            }
        }
        Ok(())
    }

    /// `--scenario FILE` (else `default`, the embedded default) and `--set`.
    /// Without `--set` the text is the file's own, so its errors keep their lines.
    pub fn read(
        scenario: Option<&Path>,
        default: (&str, &str),
        set: &[String],
    ) -> Result<Source, String> {
        let (text, file, dir) = match scenario {
            Some(p) => (
                read_text(p, MAX_TOML_BYTES).map_err(|err| format!("{}: {err}", p.display()))?,
                p.display().to_string(),
                p.parent()
                    .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
            ),
            None => (
                default.0.to_string(),
                default.1.to_string(),
                PathBuf::from("."),
            ),
        };
        if set.is_empty() {
            return Ok(Source {
                text,
                file,
                dir,
                overridden: false,
            });
        }
        let set = set
            .iter()
            .map(|s| overrides::parse(s))
            .collect::<Result<Vec<_>, _>>()?;
        let text = overrides::apply(&text, &set).map_err(|m| format!("{file}: {m}"))?;
        let keys: Vec<&str> = set.iter().map(|(k, _)| k.as_str()).collect();
        let file = format!("{file} with --set {}", keys.join(", "));
        Ok(Source {
            text,
            file,
            dir,
            overridden: true,
        })
    }

    /// A build error as the user's message (no line numbers after `--set`).
    pub fn error(&self, err: ScenarioError) -> String {
        match self.overridden {
            true => err.without_line().to_string(),
            false => err.to_string(),
        }
    }
}

/// Fails at once (before a walk or plan is computed) when `--out` cannot
/// become a folder: `path` exists and is not a folder, or one of its
/// parents is a file.
pub fn check_out_dir(path: &Path) -> Result<(), String> {
    for p in path.ancestors().filter(|p| !p.as_os_str().is_empty()) {
        if let Ok(meta) = std::fs::metadata(p) {
            if meta.is_dir() {
                return Ok(());
            }
            return Err(if p == path {
                format!("--out {}: exists and is not a folder", path.display())
            } else {
                format!(
                    "--out {}: {} exists and is not a folder",
                    path.display(),
                    p.display()
                )
            });
        }
    }
    Ok(())
}

/// `x` for a console table printed with `decimals` digits after the point:
/// 0 when it would round to zero (so `-0.00001` prints `0.0000`, not
/// `-0.0000`), otherwise unchanged. CSV files are written elsewhere, exactly.
pub fn z(x: f64, decimals: i32) -> f64 {
    if x.abs() < 0.5 * 10f64.powi(-decimals) {
        0.0
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_prints_without_sign() {
        assert_eq!(format!("{:.4}", z(-0.00001, 4)), "0.0000");
        assert_eq!(format!("{:.2}", z(-6.8e-81, 2)), "0.00");
        assert_eq!(format!("{:.2}", z(-0.005, 2)), "-0.01");
        assert_eq!(format!("{:.3}", z(1.25, 3)), "1.250");
        assert!(z(f64::NAN, 2).is_nan());
    }

    #[test]
    fn out_dir_that_is_a_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("stepwise-util-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a-file");
        std::fs::write(&file, b"x").unwrap();
        assert!(check_out_dir(&dir).is_ok());
        assert!(check_out_dir(&dir.join("new")).is_ok());
        let e = check_out_dir(&file).unwrap_err();
        assert!(e.contains("a-file") && e.contains("not a folder"), "{e}");
        assert!(check_out_dir(&file.join("sub")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
