//! Recording, live viewing and reading back a pipeline run.
//!
//! The `recorder` binary joins a run like the monitor (an ordinary subscriber of radar, truth,
//! estimates, the emulator's status and the multi-target scans, truth scans and track lists),
//! copies each sample out of shared memory and hands it
//! over a bounded channel to a writer thread, which encodes JSON messages and the 3D scene's
//! protobuf messages (see [`channels`]) and
//! writes them to an MCAP file ([`sink::McapSink`], zstd chunks, atomic rename at the end) and/or
//! serves them live on a Foxglove WebSocket (`live::LiveSink`, feature `live`). The reading
//! functions ([`read`]) use only `mcap` and serde_json.
//!
//! | module | owns |
//! |---|---|
//! | [`records`] | the JSON message types (written and read back; their JSON Schemas are derived) |
//! | [`multi`] | the multi-target message types (scans, truth scans, track lists) |
//! | [`channels`] | topics, schema names and schemas of the channels |
//! | [`layout`] | the Foxglove layout of a run, from the channels it has |
//! | `scene` | the 3D scene of a run as Foxglove protobuf messages (feature `scene`) |
//! | [`ros2`] | ROS 2 message definitions and their CDR encoding |
//! | [`rosbag`] | a recording as a ROS 2 bag (`recorder-export rosbag2`) |
//! | [`writer`] | wire sample -> messages, fanned out to every sink |
//! | [`sink`] | the MCAP file sink and the sink trait |
//! | `live` | the Foxglove WebSocket sink (feature `live`) |
//! | `plot` | the figure of a recorded run (feature `plot`) |
//! | [`stats`] | received / missing / dropped counters of the subscriber loop |
//! | [`taps`] | the subscriptions to the scan, truth-scan and track-list slice services |
//! | [`read`] | bounded streaming readers: `read_radar_mcap`, `read_run_mcap`, estimates, truth, scans, track lists, metadata, channels, the salvaging reader of the plot |
//!
//! The `recorder-export` binary (`src/bin/export.rs`) writes a recording's radar samples or an
//! estimator's estimates as CSV at full precision, or draws the run (`recorder-export plot`).

#![warn(missing_docs)]

pub mod channels;
pub mod layout;
#[cfg(feature = "live")]
pub mod live;
pub mod multi;
#[cfg(feature = "plot")]
pub mod plot;
pub mod read;
pub mod records;
pub mod ros2;
pub mod rosbag;
#[cfg(feature = "scene")]
pub mod scene;
pub mod sink;
pub mod stats;
pub mod taps;
pub mod writer;

pub use multi::{RecordedScan, RecordedTrackList, RecordedTruthScan};
pub use read::{
    has_mcap_magic, read_channels_mcap, read_estimates_mcap, read_radar_mcap,
    read_recorder_metadata, read_run_mcap, read_salvaged_mcap, read_scans_mcap, read_status_mcap,
    read_track_lists_mcap, read_truth_mcap, read_truth_scans_mcap, ReadError, RecordedChannel,
    RecordedRun, SalvagedRun,
};
pub use records::{
    RecordedAnswerTimes, RecordedEstimate, RecordedEstimateError, RecordedPoint, RecordedPose,
    RecordedPublishStamp, RecordedRadar, RecordedState, RecordedStatus, RecordedTruth,
};

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The output file could not be created or committed.
    #[error(transparent)]
    Output(#[from] cli_support::atomic_file::AtomicFileError),
    /// Writing the MCAP file failed.
    #[error("writing MCAP '{path}': {source}")]
    Mcap {
        /// The file.
        path: std::path::PathBuf,
        /// The MCAP error.
        source: mcap::McapError,
    },
    /// A message could not be encoded.
    #[error("encoding a message: {0}")]
    Json(#[from] serde_json::Error),
    /// A protobuf message could not be encoded.
    #[error("encoding a protobuf message: {0}")]
    Protobuf(String),
    /// The live view failed.
    #[error("live view: {0}")]
    Live(String),
}

impl RecorderError {
    /// True when the user's choice of output path is at fault (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, RecorderError::Output(e) if e.is_bad_path())
    }
}
