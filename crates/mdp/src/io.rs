//! Atomic file writes shared by every crate: readers (and a crash) see the old file or the new
//! one, never half of one.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::error::MdpError;

/// Writes `path` through a temporary file in the same folder that `fill` writes, which is then
/// synced and renamed over `path`. On any error the temporary file is removed and `path` is
/// untouched. The file gets the mode the process's umask gives (0644 under umask 022).
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&mut File>) -> io::Result<()>,
) -> Result<(), MdpError> {
    let dir = folder_of(path);
    let result = (|| {
        let mut builder = tempfile::Builder::new();
        builder.prefix(".fairl-").suffix(".tmp");
        // A temporary file is created 0600; the file it becomes gets the mode any other file of
        // the process gets (0666 less the umask), so that a shared folder stays readable.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let mut tmp = builder.tempfile_in(dir)?;
        {
            let mut w = BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
            fill(&mut w)?;
            w.flush()?;
        }
        tmp.as_file().sync_all()?;
        tmp.persist(path).map_err(|e| e.error)?;
        sync_dir(dir);
        Ok(())
    })();
    result.map_err(|e| MdpError::io(path, e))
}

/// Moves the finished file `tmp` (written by a library that writes only to a path, such as
/// burn's recorder) over `path` durably: its data is synced, it is renamed in the same folder,
/// and the folder entry is synced, so a power loss leaves the old file or the whole new one.
pub fn rename_synced(tmp: &Path, path: &Path) -> io::Result<()> {
    File::open(tmp)?.sync_all()?;
    std::fs::rename(tmp, path)?;
    sync_dir(folder_of(path));
    Ok(())
}

/// The folder a file lives in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Syncs a file's data (best effort), for files written in place before a folder is renamed.
pub fn sync_file(path: &Path) {
    if let Ok(f) = File::open(path) {
        let _ = f.sync_all();
    }
}

/// Syncs a folder's entries where the platform allows it (best effort: not every file system
/// can sync a directory).
pub fn sync_dir(dir: &Path) {
    if let Ok(f) = File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Writes `bytes` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), MdpError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}
