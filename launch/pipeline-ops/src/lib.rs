//! Operating the pipeline, written once for every launcher of the project.
//!
//! | module | owns |
//! |---|---|
//! | [`launcher`] | [`launcher::PipelineSpec`] and the [`launcher::Pipeline`] guard: the start order, the stop order and the clean-up of a run (used by `pipeline-launch`, the soak supervisor and the tests) |
//! | [`pipeline_file`] | `pipeline.toml`: one file naming a whole run (source, radar, estimators or trackers, scheduling, outputs), validated with every error located, turned into `pipeline-launch` arguments |
//! | [`process`] | one child process: log files, signals, SIGTERM-then-SIGKILL stop |
//! | [`python_abi`] | `launch/ycoo_wire.py` generated from the wire ABI (`pipeline-tool python-abi`) |
//!
//! The binaries: `pipeline-launch` (one pipeline run, behind `launch/run.sh` and
//! `bench/peers/live.sh`), `soak` (the soak supervisor, behind `launch/soak.sh`) and
//! `pipeline-tool` (housekeeping, benchmarks, the ABI tables).

#![warn(missing_docs)]

pub mod launcher;
pub mod pipeline_file;
pub mod process;
pub mod python_abi;

use std::path::PathBuf;
use std::time::Duration;

/// Why a process of a pipeline could not be started, found or waited for.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// A process could not be started.
    #[error("cannot start {label} ({program}): {source}")]
    Spawn {
        /// Its label.
        label: String,
        /// Its program.
        program: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A log file could not be created.
    #[error("cannot create {path}: {source}")]
    Log {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A process did not exit in time.
    #[error("{label} did not exit within {after:?}; its log:\n{log}")]
    Timeout {
        /// Its label.
        label: String,
        /// How long it was waited for.
        after: Duration,
        /// Its log so far.
        log: String,
    },
    /// No process has this label.
    #[error("no process labelled '{0}'")]
    NoSuchProcess(String),
    /// A process has this label already.
    #[error("a process labelled '{0}' exists already")]
    DuplicateLabel(String),
    /// An estimator or tracker entry (`ALGO` or `NAME=ALGO`) that is refused.
    #[error("estimator entry '{entry}': {reason}")]
    BadEstimator {
        /// The entry.
        entry: String,
        /// Why.
        reason: String,
    },
    /// The recording to replay could not be read.
    #[error("reading the recording: {source}")]
    Recording {
        /// The recording.
        path: PathBuf,
        /// The reader's error.
        source: recorder::ReadError,
    },
    /// The pipeline file is refused.
    #[error(transparent)]
    PipelineFile(#[from] pipeline_file::PipelineFileError),
    /// The run's scenario cannot be played (checked before anything starts).
    #[error(transparent)]
    Scenario(#[from] vehicle::scenario::ScenarioError),
    /// The run's measurement CSV cannot be replayed (checked before anything starts).
    #[error(transparent)]
    Csv(#[from] vehicle::radar_csv::RadarCsvError),
    /// A service or node could not be set up.
    #[error(transparent)]
    Ipc(#[from] pipeline_ipc::IpcError),
}

impl LaunchError {
    /// True when the user's input is at fault (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        match self {
            LaunchError::BadEstimator { .. }
            | LaunchError::PipelineFile(_)
            | LaunchError::Scenario(_)
            | LaunchError::Csv(_) => true,
            LaunchError::Ipc(e) => e.is_bad_input(),
            _ => false,
        }
    }
}
