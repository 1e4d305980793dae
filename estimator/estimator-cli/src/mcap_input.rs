//! `estimator replay --input FILE.mcap`: the radar samples of a recording (the `recorder`'s MCAP,
//! read with `recorder::read_run_mcap`, bounded against hostile files) as the replay's input.
//!
//! A file is taken as MCAP when it starts with the MCAP magic bytes (`\x89MCAP0\r\n`) or its name
//! ends in `.mcap` (then a file without the magic is an error naming it, not a CSV read).
//!
//! A recording is replayed the way the live `estimator-run` took the same stream, so the two give
//! the same bits: each sample goes through the library `SampleIntake`'s untrusted intake
//! (`Tracker::on_radar` with the recorded seq); a sample with flag bits the wire does not define is
//! skipped, a valid flag with a non-finite position is a coasted step, and what the intake refuses
//! (a duplicate, a reordered or backwards sample, an implausible jump or position) gets no output
//! row, as it gets no estimate live; both are counted on stderr. The radar period the filters are
//! tuned for is the recorded run's nominal one (its emulator's status: what the launcher gave the
//! live estimators as `--rate-hz`), not the median step of the times.

use std::path::Path;

use cli_support::exit::BadInput;
use estimator_core::estimate::Position;
use wire::payload::{RADAR_DROPOUT, RADAR_LAST, RADAR_VALID};

/// One radar sample of a recording, as an estimator takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedSample {
    pub seq: u64,
    pub t_s: f64,
    /// The measurement (`None`: a dropout, or a valid flag with a non-finite position).
    pub measurement: Option<Position>,
    /// Flag bits the wire does not define: the live estimators skip such a sample.
    pub unknown_flags: bool,
    /// Flagged valid but not finite: coasted.
    pub non_finite: bool,
}

/// The radar samples of a recording and its nominal rate.
#[derive(Debug, Clone, PartialEq)]
pub struct McapInput {
    pub samples: Vec<RecordedSample>,
    /// The recorded emulator's radar rate, if the file has its status.
    pub rate_hz: Option<f64>,
}

/// Whether `path` is to be read as MCAP (module docs).
pub fn is_mcap(path: &Path) -> bool {
    recorder::has_mcap_magic(path)
        || path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Reads the radar samples of `path`; a bad file is a [`BadInput`] naming it (and the message).
pub fn read(path: &Path) -> anyhow::Result<McapInput> {
    let run = recorder::read_run_mcap(path).map_err(|e| BadInput(e.to_string()))?;
    if run.radar.is_empty() {
        return Err(BadInput(format!(
            "{}: the recording holds no /radar messages",
            path.display()
        ))
        .into());
    }
    let known = RADAR_VALID | RADAR_DROPOUT | RADAR_LAST;
    let samples = run
        .radar
        .iter()
        .map(|r| {
            let valid = r.flags & RADAR_VALID != 0;
            let finite = r.position.x_m.is_finite() && r.position.y_m.is_finite();
            RecordedSample {
                seq: r.seq,
                t_s: r.t_sim_s,
                measurement: (valid && finite)
                    .then(|| Position::new(r.position.x_m, r.position.y_m)),
                unknown_flags: r.flags & !known != 0,
                non_finite: valid && !finite,
            }
        })
        .collect();
    Ok(McapInput {
        samples,
        rate_hz: run.rate_hz(),
    })
}
