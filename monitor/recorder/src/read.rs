//! Reading a recording back (for `estimator replay --input FILE.mcap`, `sensor-emulator --replay
//! FILE.mcap` and the tests): plain `mcap` + serde_json, no async runtime. The file is read into
//! memory whole (a 10 s run at 1 kHz with two estimators is a few MB of zstd chunks).
//!
//! Messages are returned in publish order (log time, stable for equal times), whatever order the
//! file holds them in. A message on a known topic that does not parse is an error naming the
//! file, topic and MCAP sequence number; other topics are ignored.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::channels::{ESTIMATE_TOPIC_PREFIX, RADAR_TOPIC, STATUS_TOPIC, TRUTH_TOPIC};
use crate::records::{Record, RecordedEstimate, RecordedRadar, RecordedStatus, RecordedTruth};
use crate::sink::METADATA_NAME;

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read '{path}': {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("'{path}' is not a readable MCAP file: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("'{path}': message {sequence} on '{topic}' is not a {schema}: {source}")]
    Message {
        path: PathBuf,
        topic: String,
        sequence: u32,
        schema: &'static str,
        source: serde_json::Error,
    },
}

/// The whole file.
fn load(path: &Path) -> Result<Vec<u8>, ReadError> {
    std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Every message whose topic `wanted` accepts, parsed as `T`, in publish order.
pub fn read_topic<T: Record>(
    path: &Path,
    wanted: impl Fn(&str) -> bool,
) -> Result<Vec<T>, ReadError> {
    let bytes = load(path)?;
    let mcap_err = |source| ReadError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut out: Vec<(u64, T)> = Vec::new();
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let message = message.map_err(mcap_err)?;
        if !wanted(&message.channel.topic) {
            continue;
        }
        let value =
            serde_json::from_slice::<T>(&message.data).map_err(|source| ReadError::Message {
                path: path.to_path_buf(),
                topic: message.channel.topic.clone(),
                sequence: message.sequence,
                schema: T::SCHEMA_NAME,
                source,
            })?;
        out.push((message.log_time, value));
    }
    out.sort_by_key(|(t, _)| *t);
    Ok(out.into_iter().map(|(_, v)| v).collect())
}

/// The radar samples (`/radar`) in publish order.
pub fn read_radar_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedRadar>, ReadError> {
    read_topic(path.as_ref(), |t| t == RADAR_TOPIC)
}

/// The estimates of every estimator (`/estimate/<name>`) in publish order; `name` tells them
/// apart.
pub fn read_estimates_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedEstimate>, ReadError> {
    read_topic(path.as_ref(), |t| t.starts_with(ESTIMATE_TOPIC_PREFIX))
}

/// The truth samples (`/truth`) in publish order.
pub fn read_truth_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedTruth>, ReadError> {
    read_topic(path.as_ref(), |t| t == TRUTH_TOPIC)
}

/// The emulator's status messages (`/emulator/status`) in the order received.
pub fn read_status_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedStatus>, ReadError> {
    read_topic(path.as_ref(), |t| t == STATUS_TOPIC)
}

/// The recorder's metadata record (`ycoo.recorder`: run id, counts received, dropped and
/// written), empty if the file has none.
pub fn read_recorder_metadata(
    path: impl AsRef<Path>,
) -> Result<BTreeMap<String, String>, ReadError> {
    let path = path.as_ref();
    let bytes = load(path)?;
    let mcap_err = |source| ReadError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let Some(summary) = mcap::Summary::read(&bytes).map_err(mcap_err)? else {
        return Ok(BTreeMap::new());
    };
    for index in summary.metadata_indexes.iter() {
        if index.name == METADATA_NAME {
            let record = mcap::read::metadata(&bytes, index).map_err(mcap_err)?;
            return Ok(record.metadata);
        }
    }
    Ok(BTreeMap::new())
}
