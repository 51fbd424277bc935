//! Writers: JSON summary, CSV profiles, VTK snapshots. Writers format what observers computed;
//! they never recompute physics. Every file is written to a temporary name and renamed, so a
//! crash never leaves a truncated file behind.

pub mod animation;
pub mod cells;
pub mod checkpoint;
pub mod csv;
pub mod png;
pub mod summary;
pub mod vtk;

use std::io;
use std::path::{Path, PathBuf};

/// Write `bytes` to `path` atomically: to `path.tmp`, then rename over `path`. When either
/// fails, `path.tmp` is removed and `path` is as it was.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let written = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The files `rbcflow run` writes at the top of its output directory.
const RUN_FILES: [&str; 7] = [
    summary::SUMMARY_FILE,
    "profiles.csv",
    "cells.csv",
    "passages.csv",
    "cells_shape.csv",
    checkpoint::FILE_NAME,
    animation::FILE_NAME,
];

/// The number `N` of a VTK snapshot file a run writes, `fluid_N.vti` or `cells_N.vtp`.
pub(crate) fn vtk_snapshot_number(name: &str) -> Option<usize> {
    [("fluid_", ".vti"), ("cells_", ".vtp")]
        .iter()
        .find_map(|(p, e)| name.strip_prefix(p)?.strip_suffix(e))
        .filter(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
        .and_then(|k| k.parse().ok())
}

/// Whether `name` (in a run directory's `vtk/` or `snapshots/`, per `sub`) is a file that
/// `rbcflow run` writes there: `vtk/fluid_NNNNNN.vti`, `vtk/cells_NNNNNN.vtp`,
/// `vtk/series.pvd`, `snapshots/t_<digits>.<digits>ms.png`.
fn run_writes_in(sub: &str, name: &str) -> bool {
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    match sub {
        "vtk" => name == "series.pvd" || vtk_snapshot_number(name).is_some(),
        "snapshots" => name
            .strip_prefix("t_")
            .and_then(|r| r.strip_suffix("ms.png"))
            .and_then(|ms| ms.split_once('.'))
            .is_some_and(|(a, b)| digits(a) && digits(b)),
        _ => false,
    }
}

/// Remove `path` if it is there and is not a directory.
fn remove_output(path: &Path) -> io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => std::fs::remove_file(path),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// Remove from the run directory `dir` every file that `rbcflow run` writes there, so that a
/// new run into it leaves nothing of an earlier one beside its own results: `summary.json`,
/// `profiles.csv`, `cells.csv`, `checkpoint.bin`, `animation.gif`, the snapshots in `vtk/` (`fluid_*.vti`,
/// `cells_*.vtp`, `series.pvd`) and `snapshots/` (`t_*ms.png`), and the `.tmp` files of an
/// [`atomic_write`] of any of them cut short. `vtk/` and `snapshots/` go too once empty. Any
/// other file (a user's notes, say) stays, and so does a directory that holds one. A `dir`
/// that does not exist is already clear.
pub fn clear_run_outputs(dir: &Path) -> io::Result<()> {
    let with_tmp = |p: PathBuf| {
        let mut t = p.as_os_str().to_owned();
        t.push(".tmp");
        [p, PathBuf::from(t)]
    };
    for name in RUN_FILES {
        for p in with_tmp(dir.join(name)) {
            remove_output(&p)?;
        }
    }
    for sub in ["vtk", "snapshots"] {
        let d = dir.join(sub);
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::NotFound | io::ErrorKind::NotADirectory
                ) =>
            {
                continue;
            }
            Err(e) => return Err(e),
        };
        for entry in entries {
            let entry = entry?;
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if run_writes_in(sub, name.strip_suffix(".tmp").unwrap_or(name)) {
                remove_output(&entry.path())?;
            }
        }
        if std::fs::read_dir(&d)?.next().is_none() {
            std::fs::remove_dir(&d)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A write that cannot be renamed into place (a directory is in the way) fails and leaves
    /// no `.tmp` behind.
    #[test]
    fn a_failed_atomic_write_leaves_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("rbcflow_atomic_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let target = dir.join("ensemble.csv");
        std::fs::create_dir_all(&target).unwrap();
        assert!(atomic_write(&target, b"x").is_err());
        assert!(!dir.join("ensemble.csv.tmp").exists(), "the .tmp is left");
        assert!(target.is_dir());
        // The write itself fails (no such directory): nothing is left either.
        assert!(atomic_write(&dir.join("none/f.csv"), b"x").is_err());
        // And one that works leaves only its file.
        atomic_write(&dir.join("ok.csv"), b"y").unwrap();
        assert_eq!(std::fs::read(dir.join("ok.csv")).unwrap(), b"y");
        assert!(!dir.join("ok.csv.tmp").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Every file a run writes goes, with the `.tmp` of one cut short; a user's files stay,
    /// and so do the directories that hold them.
    #[test]
    fn clear_run_outputs_removes_what_a_run_writes_and_nothing_else() {
        let dir = std::env::temp_dir().join(format!("rbcflow_clear_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let ours = [
            "summary.json",
            "summary.json.tmp",
            "profiles.csv",
            "profiles.csv.tmp",
            "cells.csv",
            "passages.csv",
            "cells_shape.csv",
            "checkpoint.bin",
            "checkpoint.bin.tmp",
            "animation.gif",
            "animation.gif.tmp",
            "vtk/fluid_000000.vti",
            "vtk/fluid_000001.vti.tmp",
            "vtk/cells_000001.vtp",
            "vtk/series.pvd",
            "snapshots/t_000.1000ms.png",
        ];
        let theirs = [
            "notes.txt",
            "summary.json.bak",
            "snapshots/mine.png",
            "snapshots/t_atoms.png",
            "vtk2/x",
        ];
        for f in ours.iter().chain(&theirs) {
            let p = dir.join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, b"x").unwrap();
        }
        clear_run_outputs(&dir).unwrap();
        for f in ours {
            assert!(!dir.join(f).exists(), "{f} is left");
        }
        for f in theirs {
            assert!(dir.join(f).exists(), "{f} was removed");
        }
        assert!(!dir.join("vtk").exists(), "the emptied vtk/ is left");
        // Names a run would not write, though they look alike.
        for name in ["fluid_notes.vti", "cells_.vtp", "fluid_1.vtp"] {
            assert!(!run_writes_in("vtk", name), "{name}");
        }
        for name in ["t_.5ms.png", "t_1.ms.png", "t_1.5xms.png"] {
            assert!(!run_writes_in("snapshots", name), "{name}");
        }
        // Clearing again, or a directory that does not exist, is no error.
        clear_run_outputs(&dir).unwrap();
        clear_run_outputs(&dir.join("none")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
