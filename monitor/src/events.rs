//! Messages from the ingest thread to the analysis thread (payload copies, the publisher each
//! came from, plus the CLOCK_MONOTONIC time the monitor took them).

use wire::payload::ScanHeader;
use wire::{EmulatorStatus, Estimate, RadarSample, TruthSample};

use crate::intake::Origin;
use crate::multi::{TrackList, TruthScan};

/// One message of the ingest thread: a payload copy, the publisher it came from ([`Origin`])
/// and when the monitor took it (`recv_ns`, CLOCK_MONOTONIC), or a tick or the end.
#[derive(Debug, Clone)]
pub enum Event {
    /// A radar sample.
    Radar {
        /// The payload.
        sample: RadarSample,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// A truth sample.
    Truth {
        /// The payload.
        sample: TruthSample,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// An estimate.
    Estimate {
        /// The payload.
        sample: Estimate,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// An emulator status.
    Status {
        /// The payload.
        sample: EmulatorStatus,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// A multi-target scan: its header and how many detections its slice held (the detections
    /// themselves are not copied).
    Scan {
        /// The scan's header.
        header: ScanHeader,
        /// Detections the slice held.
        detections: usize,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// A multi-target truth scan.
    TruthScan {
        /// The truth scan.
        scan: Box<TruthScan>,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// A track list.
    TrackList {
        /// The track list.
        list: Box<TrackList>,
        /// When the monitor took it, ns CLOCK_MONOTONIC.
        recv_ns: u64,
        /// The publisher it came from.
        from: Origin,
    },
    /// Periodic wake-up (about every 100 ms) so the analysis can sample /proc and decide the end.
    Tick {
        /// The time of the tick, ns CLOCK_MONOTONIC.
        now_ns: u64,
    },
    /// The ingest thread stopped (signal or end of run): finish the report.
    Shutdown {
        /// The time of the stop, ns CLOCK_MONOTONIC.
        now_ns: u64,
    },
}

impl Event {
    /// Slice elements the event holds (what the ingest's element budget counts).
    pub fn elements(&self) -> usize {
        match self {
            Event::TruthScan { scan, .. } => scan.vehicles.len(),
            Event::TrackList { list, .. } => list.tracks.len(),
            _ => 0,
        }
    }
}
