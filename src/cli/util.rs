//! Small helpers shared by the subcommands: the output-folder check made
//! before any work, and console numbers without a minus sign on zero.

use std::path::Path;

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
