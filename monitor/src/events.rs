//! Messages from the ingest thread to the analysis thread (payload copies, the publisher each
//! came from, plus the CLOCK_MONOTONIC time the monitor took them).

use wire::payload::ScanHeader;
use wire::{EmulatorStatus, Estimate, RadarSample, TruthSample};

use crate::intake::Origin;
use crate::multi::{TrackList, TruthScan};

#[derive(Debug, Clone)]
pub enum Event {
    Radar {
        sample: RadarSample,
        recv_ns: u64,
        from: Origin,
    },
    Truth {
        sample: TruthSample,
        recv_ns: u64,
        from: Origin,
    },
    Estimate {
        sample: Estimate,
        recv_ns: u64,
        from: Origin,
    },
    Status {
        sample: EmulatorStatus,
        recv_ns: u64,
        from: Origin,
    },
    /// A multi-target scan: its header and how many detections its slice held (the detections
    /// themselves are not copied).
    Scan {
        header: ScanHeader,
        detections: usize,
        recv_ns: u64,
        from: Origin,
    },
    TruthScan {
        scan: Box<TruthScan>,
        recv_ns: u64,
        from: Origin,
    },
    TrackList {
        list: Box<TrackList>,
        recv_ns: u64,
        from: Origin,
    },
    /// Periodic wake-up (about every 100 ms) so the analysis can sample /proc and decide the end.
    Tick { now_ns: u64 },
    /// The ingest thread stopped (signal or end of run): finish the report.
    Shutdown { now_ns: u64 },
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
