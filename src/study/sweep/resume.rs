//! Resuming a sweep: whether a point's earlier run is finished and of the point's case and
//! this build, so that the sweep may reuse it instead of running the point again.

use super::points::{Point, summary};
use std::path::Path;

/// What a sweep that runs again does with a point's earlier run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Earlier {
    /// Finished, from this point's case, by a build from the same source: reused. Finished
    /// means completed, or stopped as diverged at one of the case's own checks: such a
    /// divergence is a result of the case and the code (runs do not depend on the thread
    /// count), so running it again repeats it.
    Reusable,
    /// No run, or one that did not finish (interrupted, half-written, unreadable), or one
    /// that a check made only for a checkpoint or an interruption found diverged
    /// (`divergence.scheduled` false in its summary).
    NotFinished,
    /// Finished, but from another case: the spec, the base case or an override changed.
    OtherCase,
    /// Finished, but by a build from other source, or by one too old to record its case and
    /// source, or resumed from a checkpoint by another build than the one that started it.
    OtherBuild,
}

/// Whether a summary is of a finished run that a sweep may reuse: completed, or diverged at
/// one of the case's own checks (`divergence.scheduled`). A divergence found by the extra
/// check before a checkpoint or on an interruption (a Ctrl-C on a sweep reaches every
/// point's process) is found at a step that a run without them does not check, so it is run
/// again; so is one from a build too old to say.
fn finished(v: &serde_json::Value) -> bool {
    match v["status"].as_str() {
        Some("completed") => true,
        Some("diverged" | "over_stretched") => v["divergence"]["scheduled"] == true,
        _ => false,
    }
}

/// Classify a point's earlier run in `dir` by its summary.json. A finished run is reused only
/// when it ran this point's case ([`Case::digest`](crate::case::Case::digest)) with a build from the same source
/// ([`crate::SOURCE_DIGEST`]), so resuming a sweep never mixes results of different cases or
/// code into one table.
pub fn earlier(p: &Point, dir: &Path) -> Earlier {
    let Some(v) = summary(p, dir).filter(finished) else {
        return Earlier::NotFinished;
    };
    if v.get("case_digest").is_none() {
        Earlier::OtherBuild
    } else if v["case_digest"] != p.case.digest().as_str() {
        Earlier::OtherCase
    } else if v["source_digest"] != crate::SOURCE_DIGEST {
        Earlier::OtherBuild
    } else {
        Earlier::Reusable
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only a divergence that one of the case's own checks found is reused: not one found on
    /// an interruption or before a checkpoint, nor one whose summary predates the flag.
    #[test]
    fn only_scheduled_divergences_are_finished() {
        let v = |t: &str| serde_json::from_str::<serde_json::Value>(t).unwrap();
        assert!(finished(&v(r#"{"status": "completed"}"#)));
        assert!(finished(&v(
            r#"{"status": "diverged", "divergence": {"step": 9, "scheduled": true}}"#
        )));
        assert!(!finished(&v(
            r#"{"status": "diverged", "divergence": {"step": 9, "scheduled": false}}"#
        )));
        assert!(!finished(&v(
            r#"{"status": "diverged", "divergence": {"step": 9}}"#
        )));
        assert!(!finished(&v(r#"{"status": "interrupted"}"#)));
        assert!(!finished(&v(r#"{}"#)));
    }
}
