//! Atomic file writes shared by every crate: readers (and a crash) see the old file or the new
//! one, never half of one.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::error::MdpError;

/// Writes `path` through a temporary file in the same folder that `fill` writes, which is then
/// synced and renamed over `path`. On any error the temporary file is removed and `path` is
/// untouched.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&mut File>) -> io::Result<()>,
) -> Result<(), MdpError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let result = (|| {
        let mut tmp = tempfile::Builder::new()
            .prefix(".fairl-")
            .suffix(".tmp")
            .tempfile_in(dir)?;
        {
            let mut w = BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
            fill(&mut w)?;
            w.flush()?;
        }
        tmp.as_file().sync_all()?;
        tmp.persist(path).map_err(|e| e.error)?;
        Ok(())
    })();
    result.map_err(|e| MdpError::io(path, e))
}

/// Writes `bytes` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), MdpError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}
