//! `profiles.csv`: velocity profiles at the stations, one row per fluid node per output time.

use crate::observe::ProfileRow;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

pub const PROFILE_HEADER: &str = "time_s,station,x_m,y_m,ux_m_s,uy_m_s";

/// Accumulates profile blocks and rewrites the file atomically after each block.
pub struct ProfileCsv {
    path: PathBuf,
    text: String,
}

impl ProfileCsv {
    pub fn new(path: &Path) -> Self {
        ProfileCsv {
            path: path.to_path_buf(),
            text: format!("{PROFILE_HEADER}\n"),
        }
    }

    /// Continue a file whose text so far is `text` (header included), from a checkpoint.
    /// Puts the file back as it was then at once (absent if no rows had been written): rows
    /// the run wrote after the checkpoint (its end-of-run profile, for one) go, however the
    /// resumed run ends.
    pub fn resume(path: &Path, text: String) -> io::Result<Self> {
        if text.lines().nth(1).is_some() {
            super::atomic_write(path, text.as_bytes())?;
        } else if path.exists() {
            std::fs::remove_file(path)?;
        }
        Ok(ProfileCsv {
            path: path.to_path_buf(),
            text,
        })
    }

    /// Everything written so far, header included.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Append rows and write the file.
    pub fn append(&mut self, rows: &[ProfileRow]) -> io::Result<()> {
        for r in rows {
            // Rust's `{}` for f64 is the shortest string that reads back to the same value.
            let _ = writeln!(
                self.text,
                "{:e},{},{:e},{:e},{:e},{:e}",
                r.time_s, r.station, r.x_m, r.y_m, r.ux_m_s, r.uy_m_s
            );
        }
        super::atomic_write(&self.path, self.text.as_bytes())
    }
}
