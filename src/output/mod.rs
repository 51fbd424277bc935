//! Writers: JSON summary, CSV profiles, VTK snapshots. Writers format what observers computed;
//! they never recompute physics. Every file is written to a temporary name and renamed, so a
//! crash never leaves a truncated file behind.

pub mod cells;
pub mod csv;
pub mod png;
pub mod summary;
pub mod vtk;

use std::io;
use std::path::Path;

/// Write `bytes` to `path` atomically: to `path.tmp`, then rename over `path`.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}
