//! Reading user files with a size limit: `--scenario /dev/zero` (or a
//! mistyped path to a huge file) must end with an error, not read until the
//! memory runs out.

use std::io::{self, Read};
use std::path::Path;

/// Largest TOML file (scenario, terrain spec) read [bytes]: 16 MiB.
pub const MAX_TOML_BYTES: u64 = 16 << 20;
/// Largest CSV file (cost cloud, height profile) read [bytes]: 256 MiB,
/// about ten million points.
pub const MAX_CSV_BYTES: u64 = 256 << 20;

/// A reader that fails once more than `limit` bytes have come through.
pub struct Limited<R> {
    inner: R,
    left: u64,
    limit: u64,
}

impl<R: Read> Limited<R> {
    pub fn new(inner: R, limit: u64) -> Self {
        Limited {
            inner,
            left: limit,
            limit,
        }
    }
}

impl<R: Read> Read for Limited<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        // Ask for one byte beyond the limit, to tell "exactly the limit"
        // from "more".
        let want = buf
            .len()
            .min(usize::try_from(self.left + 1).unwrap_or(usize::MAX));
        let n = self.inner.read(&mut buf[..want])?;
        if n as u64 > self.left {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("larger than the limit of {} bytes", self.limit),
            ));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

/// Open `path` for reading at most `limit` bytes.
pub fn open(path: &Path, limit: u64) -> io::Result<Limited<std::fs::File>> {
    Ok(Limited::new(std::fs::File::open(path)?, limit))
}

/// The text of `path`, refused (`InvalidData`) above `limit` bytes.
pub fn read_text(path: &Path, limit: u64) -> io::Result<String> {
    let mut text = String::new();
    open(path, limit)?.read_to_string(&mut text)?;
    Ok(text)
}
