//! Checkpoints (`DIR/checkpoint.bin`).
//!
//! # File format
//!
//! ```text
//! bytes 0..8    magic "RBCFCKPT"
//! bytes 8..12   format version, u32 little-endian (FORMAT_VERSION)
//! bytes 12..20  payload length in bytes, u64 little-endian
//! bytes 20..28  FNV-1a 64 hash of the payload, u64 little-endian
//! bytes 28..    payload: a postcard-encoded [`Checkpoint`]
//! ```
//!
//! The payload holds everything the run needs to continue bit for bit: the effective case (as
//! RON, overrides applied), the step, the populations in their storage precision, every
//! membrane's state and passage records, and the state of the observers and output writers
//! (steady-state monitor, cell-free-layer samples, the profile rows and VTK series written so
//! far). The run has no random number generator after placement (the seeded perturbation is
//! applied once, at t = 0), so there is no RNG state to carry.
//!
//! A file that is truncated, corrupt, of another format version or written by another rbcflow
//! version is refused with a message saying which.

use crate::lattice::Storage;
#[cfg(test)]
use crate::sim::Populations;
use crate::sim::{SimState, Simulation};
use serde::{Deserialize, Serialize};

pub const MAGIC: &[u8; 8] = b"RBCFCKPT";
/// Bump when the payload layout changes (2: `LoopState::source_digest`; 3:
/// `CellState::max_stretch`; 4: `CellState::passages_upper`, `LoopState::partition_samples`).
pub const FORMAT_VERSION: u32 = 4;
const HEADER: usize = 28;

/// The checkpoint's file name inside a run directory.
pub const FILE_NAME: &str = "checkpoint.bin";

/// The run loop's observers and writers.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
pub struct LoopState {
    pub monitor_prev: Option<(Vec<f64>, Vec<f64>, f64)>,
    pub residual: Option<f64>,
    pub cfl_samples: Vec<(f64, f64)>,
    /// The steady partition's samples so far ([`crate::observe::partition`]).
    pub partition_samples: Vec<crate::observe::partition::PartitionSample>,
    /// The cells' shape series so far ([`crate::observe::shape`]).
    pub shape_samples: Vec<crate::observe::shape::ShapeSample>,
    /// Wall time of the run so far (summed over resumes).
    pub wall_s: f64,
    pub profiles_text: String,
    pub vtk_entries: Vec<(f64, u32, String)>,
    pub vtk_snapshots: usize,
    pub last_vtk_step: Option<u64>,
    pub last_profile_step: Option<u64>,
    /// [`crate::SOURCE_DIGEST`] of the build that ran this run so far; when a resume changed
    /// builds, their digests in order, joined by `+` (see [`continue_sources`]).
    pub source_digest: String,
}

/// The `source_digest` of a run that `earlier` ran so far and this build continues: the same
/// digest when the build is the same, else both, joined by `+`. A sweep reuses only runs whose
/// digest is exactly this build's, so a run that changed builds half-way is never taken for
/// one of this build.
pub fn continue_sources(earlier: &str) -> String {
    let ours = crate::SOURCE_DIGEST;
    match earlier.rsplit('+').next() {
        _ if earlier.is_empty() => ours.into(),
        Some(last) if last == ours => earlier.into(),
        _ => format!("{earlier}+{ours}"),
    }
}

/// Everything needed to continue a run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Checkpoint {
    /// The rbcflow version that wrote it.
    pub crate_version: String,
    /// The effective case (overrides applied), as RON.
    pub case_ron: String,
    /// The simulation's own state: step, initial mass, populations, membranes.
    pub state: SimState,
    pub run: LoopState,
}

use crate::fnv::Fnv64;

impl Checkpoint {
    /// The checkpoint of `sim` now, with the run loop's state `run`.
    pub fn of<T: Storage>(sim: &Simulation<T>, run: LoopState) -> Checkpoint {
        Checkpoint {
            crate_version: env!("CARGO_PKG_VERSION").into(),
            case_ron: ron::to_string(&sim.scene().case).expect("a case serialises"),
            state: sim.state(),
            run,
        }
    }
}

/// Serialise a checkpoint with its header.
pub fn encode(c: &Checkpoint) -> Vec<u8> {
    let payload = postcard::to_allocvec(c).expect("checkpoint serialises");
    let mut h = Fnv64::default();
    h.bytes(&payload);
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&h.finish().to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Read a checkpoint, checking its header, length, checksum and version.
pub fn decode(bytes: &[u8]) -> Result<Checkpoint, String> {
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err("not an rbcflow checkpoint (bad magic or shorter than its header)".into());
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(format!(
            "checkpoint format version {version}; this rbcflow reads version {FORMAT_VERSION}"
        ));
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    let have = (bytes.len() - HEADER) as u64;
    if have != len {
        return Err(format!(
            "checkpoint truncated or padded: the header says {len} payload bytes, the file has {have}"
        ));
    }
    let want = u64::from_le_bytes(bytes[20..28].try_into().unwrap());
    let mut h = Fnv64::default();
    h.bytes(&bytes[HEADER..]);
    if h.finish() != want {
        return Err("checkpoint corrupt: checksum mismatch".into());
    }
    let c: Checkpoint = postcard::from_bytes(&bytes[HEADER..])
        .map_err(|e| format!("checkpoint payload unreadable: {e}"))?;
    let ours = env!("CARGO_PKG_VERSION");
    if c.crate_version != ours {
        return Err(format!(
            "checkpoint written by rbcflow {}; this is rbcflow {ours}",
            c.crate_version
        ));
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        Checkpoint {
            crate_version: env!("CARGO_PKG_VERSION").into(),
            case_ron: "Case()".into(),
            state: SimState {
                step: 42,
                mass0: 1.5,
                populations: Populations::F32(vec![0.25, -1.0, 3.5]),
                cells: vec![],
            },
            run: LoopState {
                profiles_text: "time_s\n".into(),
                ..Default::default()
            },
        }
    }

    #[test]
    fn a_change_of_build_is_kept_in_the_source_digest() {
        let ours = crate::SOURCE_DIGEST;
        assert_eq!(continue_sources(""), ours);
        assert_eq!(continue_sources(ours), ours);
        let mixed = format!("0123456789abcdef+{ours}");
        assert_eq!(continue_sources("0123456789abcdef"), mixed);
        assert_eq!(continue_sources(&mixed), mixed);
        assert_eq!(
            continue_sources(&format!("{ours}+0123456789abcdef")),
            format!("{ours}+0123456789abcdef+{ours}")
        );
    }

    #[test]
    fn checkpoints_round_trip_and_damage_is_refused() {
        let c = sample();
        let b = encode(&c);
        assert_eq!(decode(&b).unwrap(), c);
        // Truncated.
        let e = decode(&b[..b.len() - 1]).unwrap_err();
        assert!(e.contains("truncated"), "{e}");
        // One flipped payload bit.
        let mut bad = b.clone();
        let last = bad.len() - 1;
        bad[last] ^= 1;
        assert!(decode(&bad).unwrap_err().contains("checksum"));
        // Another format version.
        let mut other = b.clone();
        other[8] = 99;
        assert!(decode(&other).unwrap_err().contains("format version 99"));
        // Another rbcflow version.
        let mut old = c.clone();
        old.crate_version = "0.0.0-old".into();
        assert!(
            decode(&encode(&old))
                .unwrap_err()
                .contains("rbcflow 0.0.0-old")
        );
        // Not a checkpoint at all.
        assert!(
            decode(b"hello")
                .unwrap_err()
                .contains("not an rbcflow checkpoint")
        );
    }
}
