//! Messages from the ingest thread to the analysis thread (payload copies, the publisher each
//! came from, plus the CLOCK_MONOTONIC time the monitor took them).

use shared_types::{EmulatorStatus, Estimate, RadarSample, TruthSample};

use crate::intake::Origin;

#[derive(Debug, Clone, Copy)]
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
    /// Periodic wake-up (about every 100 ms) so the analysis can sample /proc and decide the end.
    Tick { now_ns: u64 },
    /// The ingest thread stopped (signal or end of run): finish the report.
    Shutdown { now_ns: u64 },
}
