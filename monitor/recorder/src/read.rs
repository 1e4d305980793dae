//! Reading a recording back (for `estimator replay --input FILE.mcap`, `sensor-emulator --replay
//! FILE.mcap`, `recorder-export` and the tests): plain `mcap` (its sans-io linear reader) +
//! serde_json, no async runtime.
//!
//! A recording is untrusted input, so reading it is bounded whatever the file says: the file is
//! streamed (never read into memory whole; each read is at most `READ_BLOCK_BYTES`), no record
//! may be longer than `MAX_RECORD_BYTES` (the `mcap` reader's `record_length_limit`, which also
//! bounds what a chunk's decompression buffers), no message longer than `MAX_MESSAGE_BYTES`, at
//! most `MAX_CHANNELS` channels with topics of at most `MAX_TOPIC_BYTES`, and one read keeps at
//! most `MAX_MESSAGES` messages and `MAX_KEPT_BYTES` bytes of their JSON. Going past a limit is
//! a [`ReadError::Limit`] naming the file and the message index, never a panic or an allocation in
//! proportion to a length field. The CRCs the file carries (chunks, data section; a CRC of 0 means
//! none) are checked, so a corrupted recording is refused rather than replayed with other values.
//!
//! Messages are returned in publish order (their CLOCK_MONOTONIC stamp,
//! [`crate::records::Record::monotonic_ns`], stable for equal times), whatever order the file holds
//! them in. The log time (CLOCK_REALTIME) is not used for ordering: a step of the realtime clock
//! during a run would reorder by it, and recordings made before the log time was realtime had the
//! monotonic stamp there, so both kinds read the same. A message on a wanted topic that does not parse is an error naming the file,
//! the message's index in the file (0-based, in file order), its MCAP sequence number and topic;
//! other topics are skipped unparsed.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::channels::{
    ESTIMATE_TOPIC_PREFIX, RADAR_TOPIC, SCAN_TOPIC, STATUS_TOPIC, TRACKS_TOPIC_PREFIX,
    TRUTH_SCAN_TOPIC, TRUTH_TOPIC,
};
use crate::multi::{RecordedScan, RecordedTrackList, RecordedTruthScan};
use crate::records::{Record, RecordedEstimate, RecordedRadar, RecordedStatus, RecordedTruth};
use crate::sink::METADATA_NAME;

/// Longest record (the `mcap` reader's `record_length_limit`).
pub const MAX_RECORD_BYTES: usize = 64 << 20;
/// Longest message (a scan of `pipeline_ipc::slices::MAX_SLICE_LEN` detections is about 3 MB of
/// JSON).
pub const MAX_MESSAGE_BYTES: usize = 16 << 20;
/// Most messages one read keeps (2.8 h of radar at 1 kHz).
pub const MAX_MESSAGES: usize = 10_000_000;
/// Most bytes of JSON one read keeps (the parsed values take about as much).
pub const MAX_KEPT_BYTES: u64 = 2 << 30;
/// Most channels a file may define.
pub const MAX_CHANNELS: usize = 4096;
/// Longest topic.
pub const MAX_TOPIC_BYTES: usize = 1024;
/// Most bytes handed to the reader per read call.
pub const READ_BLOCK_BYTES: usize = 1 << 20;

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read '{path}': {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP reader failed.
    #[error("'{path}' is not a readable MCAP file (after {messages} messages): {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Messages read before the failure.
        messages: u64,
        /// The MCAP error.
        source: mcap::McapError,
    },
    #[error(
        "'{path}': message #{index} (MCAP sequence {sequence}) on '{topic}' is not a {schema}: {source}"
    )]
    /// A message that is not the JSON of its channel's type.
    Message {
        /// The file.
        path: PathBuf,
        /// 0-based index of the message in the file.
        index: u64,
        /// The channel's topic.
        topic: String,
        /// The message's MCAP sequence number.
        sequence: u32,
        /// The type expected.
        schema: &'static str,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// A limit of the reader was reached.
    #[error("'{path}': {what} (at message #{index})")]
    Limit {
        /// The file.
        path: PathBuf,
        /// The message's 0-based index.
        index: u64,
        /// Which limit.
        what: String,
    },
}

/// One message as the file holds it.
struct RawMessage<'a> {
    /// 0-based index in the file.
    index: u64,
    topic: &'a str,
    sequence: u32,
    data: &'a [u8],
}

/// What [`visit`] hands to its callback.
enum Visit<'a> {
    Message(RawMessage<'a>),
    Metadata(mcap::records::Metadata),
    Schema {
        id: u16,
        name: String,
        data: &'a [u8],
    },
    Channel {
        id: u16,
        topic: &'a str,
        schema_id: u16,
    },
}

/// Streams every message (with its topic) and metadata record of `path` to `on`, bounded as the
/// module docs say.
fn visit(
    path: &Path,
    mut on: impl FnMut(Visit<'_>) -> Result<(), ReadError>,
) -> Result<(), ReadError> {
    let mut visitor = Visitor {
        path,
        topics: HashMap::new(),
        index: 0,
    };
    let mut file = std::fs::File::open(path).map_err(|e| visitor.io_err(e))?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| visitor.mcap_err(e))? {
            LinearReadEvent::ReadRequest(need) => {
                let block = reader.insert(need.clamp(1, READ_BLOCK_BYTES));
                let n = read_some(&mut file, block).map_err(|e| visitor.io_err(e))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => visitor.record(opcode, data, &mut on)?,
        }
    }
    Ok(())
}

/// Reads what `file` has into `block` (at most its length; 0 at the end), retrying a read the
/// system interrupted.
fn read_some(file: &mut std::fs::File, block: &mut [u8]) -> std::io::Result<usize> {
    loop {
        match file.read(block) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

/// The state of one [`visit`]: the file, the channels defined so far (id to topic) and the index
/// of the next message.
struct Visitor<'p> {
    path: &'p Path,
    topics: HashMap<u16, String>,
    index: u64,
}

impl Visitor<'_> {
    fn io_err(&self, source: std::io::Error) -> ReadError {
        ReadError::Io {
            path: self.path.to_path_buf(),
            source,
        }
    }

    fn mcap_err(&self, source: mcap::McapError) -> ReadError {
        ReadError::Mcap {
            path: self.path.to_path_buf(),
            messages: self.index,
            source,
        }
    }

    fn limit(&self, what: String) -> ReadError {
        ReadError::Limit {
            path: self.path.to_path_buf(),
            index: self.index,
            what,
        }
    }

    /// Hands the record `data` (of type `opcode`) to `on` if it is a channel, schema, message or
    /// metadata record; other records are skipped unparsed.
    fn record(
        &mut self,
        opcode: u8,
        data: &[u8],
        on: &mut impl FnMut(Visit<'_>) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        if !matches!(
            opcode,
            op::CHANNEL | op::SCHEMA | op::MESSAGE | op::METADATA
        ) {
            return Ok(());
        }
        match mcap::parse_record(opcode, data).map_err(|e| self.mcap_err(e))? {
            mcap::records::Record::Channel(ch) => self.channel(ch, on),
            mcap::records::Record::Schema { header, data } => on(Visit::Schema {
                id: header.id,
                name: header.name,
                data: &data,
            }),
            mcap::records::Record::Message { header, data } => self.message(&header, &data, on),
            mcap::records::Record::Metadata(m) => on(Visit::Metadata(m)),
            _ => Ok(()),
        }
    }

    /// Checks the channel `ch` against the limits on topics and channels, hands it to `on` and
    /// keeps its topic.
    fn channel(
        &mut self,
        ch: mcap::records::Channel,
        on: &mut impl FnMut(Visit<'_>) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        if ch.topic.len() > MAX_TOPIC_BYTES {
            return Err(self.limit(format!(
                "channel {} has a topic of {} bytes (at most {MAX_TOPIC_BYTES})",
                ch.id,
                ch.topic.len()
            )));
        }
        if !self.topics.contains_key(&ch.id) && self.topics.len() >= MAX_CHANNELS {
            return Err(self.limit(format!("more than {MAX_CHANNELS} channels")));
        }
        on(Visit::Channel {
            id: ch.id,
            topic: &ch.topic,
            schema_id: ch.schema_id,
        })?;
        self.topics.insert(ch.id, ch.topic);
        Ok(())
    }

    /// Checks the message `data` (a channel defined before, at most [`MAX_MESSAGE_BYTES`]) and
    /// hands it to `on` with its topic and index.
    fn message(
        &mut self,
        header: &mcap::records::MessageHeader,
        data: &[u8],
        on: &mut impl FnMut(Visit<'_>) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        let Some(topic) = self.topics.get(&header.channel_id) else {
            return Err(self.limit(format!(
                "the message is on channel {}, which no Channel record defines",
                header.channel_id
            )));
        };
        if data.len() > MAX_MESSAGE_BYTES {
            return Err(self.limit(format!(
                "a message of {} bytes on '{topic}' (at most {MAX_MESSAGE_BYTES})",
                data.len()
            )));
        }
        on(Visit::Message(RawMessage {
            index: self.index,
            topic,
            sequence: header.sequence,
            data,
        }))?;
        self.index += 1;
        Ok(())
    }
}

/// Messages kept by one read, with the bounds of the module docs.
struct Kept<T> {
    items: Vec<(u64, T)>,
}

impl<T> Kept<T> {
    fn new() -> Self {
        Self { items: Vec::new() }
    }

    /// Parses `m` as `T` and keeps it.
    fn keep(&mut self, path: &Path, m: &RawMessage<'_>, total: &mut Budget) -> Result<(), ReadError>
    where
        T: Record,
    {
        total.take(path, m)?;
        let value = serde_json::from_slice::<T>(m.data).map_err(|source| ReadError::Message {
            path: path.to_path_buf(),
            index: m.index,
            topic: m.topic.to_string(),
            sequence: m.sequence,
            schema: T::SCHEMA_NAME,
            source,
        })?;
        self.items.push((value.monotonic_ns(), value));
        Ok(())
    }

    /// The values in publish order (monotonic stamp, stable).
    fn sorted(mut self) -> Vec<T> {
        self.items.sort_by_key(|(t, _)| *t);
        self.items.into_iter().map(|(_, v)| v).collect()
    }
}

/// What one read has kept so far, across topics.
#[derive(Default)]
struct Budget {
    messages: usize,
    bytes: u64,
}

impl Budget {
    fn take(&mut self, path: &Path, m: &RawMessage<'_>) -> Result<(), ReadError> {
        self.messages += 1;
        self.bytes += m.data.len() as u64;
        if self.messages > MAX_MESSAGES {
            return Err(ReadError::Limit {
                path: path.to_path_buf(),
                index: m.index,
                what: format!("more than {MAX_MESSAGES} messages to keep"),
            });
        }
        if self.bytes > MAX_KEPT_BYTES {
            return Err(ReadError::Limit {
                path: path.to_path_buf(),
                index: m.index,
                what: format!("more than {MAX_KEPT_BYTES} bytes of messages to keep"),
            });
        }
        Ok(())
    }
}

/// Every message whose topic `wanted` accepts, parsed as `T`, in publish order.
pub fn read_topic<T: Record>(
    path: &Path,
    wanted: impl Fn(&str) -> bool,
) -> Result<Vec<T>, ReadError> {
    let mut kept = Kept::<T>::new();
    let mut budget = Budget::default();
    visit(path, |v| match v {
        Visit::Message(m) if wanted(m.topic) => kept.keep(path, &m, &mut budget),
        _ => Ok(()),
    })?;
    Ok(kept.sorted())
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

/// The scans (`/scan`) in publish order.
pub fn read_scans_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedScan>, ReadError> {
    read_topic(path.as_ref(), |t| t == SCAN_TOPIC)
}

/// The truth scans (`/truth_scan`) in publish order.
pub fn read_truth_scans_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedTruthScan>, ReadError> {
    read_topic(path.as_ref(), |t| t == TRUTH_SCAN_TOPIC)
}

/// The track lists of every tracker (`/tracks/<name>`) in publish order; `name` tells them apart.
pub fn read_track_lists_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedTrackList>, ReadError> {
    read_topic(path.as_ref(), |t| t.starts_with(TRACKS_TOPIC_PREFIX))
}

/// What a replay needs from a recording, read in one pass: the radar samples, the truth and the
/// emulator's status messages, each in publish order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordedRun {
    /// The radar samples, in publish order.
    pub radar: Vec<RecordedRadar>,
    /// The truth samples, in publish order.
    pub truth: Vec<RecordedTruth>,
    /// The emulator's status messages, in publish order.
    pub status: Vec<RecordedStatus>,
}

impl RecordedRun {
    /// The radar rate of the recorded run (its emulator's status), if recorded and plausible
    /// (finite, in (0, 100000] Hz).
    pub fn rate_hz(&self) -> Option<f64> {
        self.status
            .iter()
            .map(|s| s.rate_hz)
            .find(|r| r.is_finite() && *r > 0.0 && *r <= 100_000.0)
    }

    /// The scenario name of the recorded run (its emulator's status), if recorded and not empty.
    pub fn scenario(&self) -> Option<&str> {
        self.status
            .iter()
            .map(|s| s.scenario.as_str())
            .find(|s| !s.is_empty())
    }
}

/// Reads `/radar`, `/truth` and `/emulator/status` of `path` in one pass.
pub fn read_run_mcap(path: impl AsRef<Path>) -> Result<RecordedRun, ReadError> {
    let path = path.as_ref();
    let mut radar = Kept::<RecordedRadar>::new();
    let mut truth = Kept::<RecordedTruth>::new();
    let mut status = Kept::<RecordedStatus>::new();
    let mut budget = Budget::default();
    visit(path, |v| match v {
        Visit::Message(m) if m.topic == RADAR_TOPIC => radar.keep(path, &m, &mut budget),
        Visit::Message(m) if m.topic == TRUTH_TOPIC => truth.keep(path, &m, &mut budget),
        Visit::Message(m) if m.topic == STATUS_TOPIC => status.keep(path, &m, &mut budget),
        _ => Ok(()),
    })?;
    Ok(RecordedRun {
        radar: radar.sorted(),
        truth: truth.sorted(),
        status: status.sorted(),
    })
}

/// The recorder's metadata record (`ycoo.recorder`: run id, counts received, dropped and
/// written), empty if the file has none.
pub fn read_recorder_metadata(
    path: impl AsRef<Path>,
) -> Result<BTreeMap<String, String>, ReadError> {
    let mut found = BTreeMap::new();
    visit(path.as_ref(), |v| {
        if let Visit::Metadata(m) = v {
            if m.name == METADATA_NAME {
                found = m.metadata;
            }
        }
        Ok(())
    })?;
    Ok(found)
}

/// One channel of a recording: its topic and its schema (name and text).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedChannel {
    /// The channel's topic.
    pub topic: String,
    /// Its schema's name.
    pub schema_name: String,
    /// Its schema (JSON Schema text, or Foxglove's).
    pub schema: Vec<u8>,
    /// Messages the file holds on it (those read, for a file that ends early).
    pub messages: u64,
}

/// Most bytes of schema text [`read_channels_mcap`] keeps.
pub const MAX_SCHEMA_BYTES: usize = 64 << 20;

/// The channels (topic, schema, message count) a recording defines, with or without messages,
/// sorted by topic.
pub fn read_channels_mcap(path: impl AsRef<Path>) -> Result<Vec<RecordedChannel>, ReadError> {
    let path = path.as_ref();
    let mut channels = Channels::default();
    visit(path, |v| channels.see(path, &v))?;
    Ok(channels.list())
}

/// The channels seen so far (schemas by id, topics by channel id).
#[derive(Default)]
struct Channels {
    schemas: HashMap<u16, (String, Vec<u8>)>,
    schema_bytes: usize,
    topics: BTreeMap<u16, (String, u16)>,
    messages: HashMap<String, u64>,
}

impl Channels {
    fn see(&mut self, path: &Path, v: &Visit<'_>) -> Result<(), ReadError> {
        match v {
            Visit::Schema { id, name, data } if !self.schemas.contains_key(id) => {
                self.schema_bytes += data.len() + name.len();
                if self.schema_bytes > MAX_SCHEMA_BYTES || self.schemas.len() >= MAX_CHANNELS {
                    return Err(ReadError::Limit {
                        path: path.to_path_buf(),
                        index: 0,
                        what: format!(
                            "more than {MAX_CHANNELS} schemas or {MAX_SCHEMA_BYTES} bytes of them"
                        ),
                    });
                }
                self.schemas.insert(*id, (name.clone(), data.to_vec()));
            }
            Visit::Channel {
                id,
                topic,
                schema_id,
            } => {
                self.topics.insert(*id, (topic.to_string(), *schema_id));
            }
            Visit::Message(m) => match self.messages.get_mut(m.topic) {
                Some(n) => *n += 1,
                None => {
                    self.messages.insert(m.topic.to_string(), 1);
                }
            },
            _ => {}
        }
        Ok(())
    }

    fn list(self) -> Vec<RecordedChannel> {
        let mut out: Vec<RecordedChannel> = self
            .topics
            .into_values()
            .map(|(topic, schema_id)| {
                let (schema_name, schema) =
                    self.schemas.get(&schema_id).cloned().unwrap_or_default();
                let messages = self.messages.get(&topic).copied().unwrap_or(0);
                RecordedChannel {
                    topic,
                    schema_name,
                    schema,
                    messages,
                }
            })
            .collect();
        out.sort_by(|a, b| a.topic.cmp(&b.topic));
        out.dedup_by(|a, b| a.topic == b.topic);
        out
    }
}

/// What a plot of a run needs, read in one pass that keeps what it read when the file ends early
/// (see [`read_salvaged_mcap`]).
#[derive(Debug, Default)]
pub struct SalvagedRun {
    /// The truth samples read.
    pub truth: Vec<RecordedTruth>,
    /// The estimates read, every estimator.
    pub estimates: Vec<RecordedEstimate>,
    /// The truth scans read.
    pub truth_scans: Vec<RecordedTruthScan>,
    /// The track lists read, every tracker.
    pub track_lists: Vec<RecordedTrackList>,
    /// Every channel of the file.
    pub channels: Vec<RecordedChannel>,
    /// Why reading stopped before the end of the file (a truncated or damaged file); everything
    /// read before that is kept.
    pub stopped_early: Option<ReadError>,
}

/// Reads `/truth`, `/estimate/*`, `/truth_scan` and `/tracks/*` of `path` and its channels, in
/// publish order, with the bounds of the module docs. A file that is cut short or damaged after
/// its first message is not an error: what was read is returned, with the error in
/// [`SalvagedRun::stopped_early`]. A file that cannot be opened, is not MCAP, fails before any
/// message, holds a malformed message or goes past a limit is an error.
pub fn read_salvaged_mcap(path: impl AsRef<Path>) -> Result<SalvagedRun, ReadError> {
    let path = path.as_ref();
    let mut truth = Kept::<RecordedTruth>::new();
    let mut estimates = Kept::<RecordedEstimate>::new();
    let mut truth_scans = Kept::<RecordedTruthScan>::new();
    let mut track_lists = Kept::<RecordedTrackList>::new();
    let mut channels = Channels::default();
    let mut budget = Budget::default();
    let result = visit(path, |v| {
        channels.see(path, &v)?;
        match v {
            Visit::Message(m) if m.topic == TRUTH_TOPIC => truth.keep(path, &m, &mut budget),
            Visit::Message(m) if m.topic.starts_with(ESTIMATE_TOPIC_PREFIX) => {
                estimates.keep(path, &m, &mut budget)
            }
            Visit::Message(m) if m.topic == TRUTH_SCAN_TOPIC => {
                truth_scans.keep(path, &m, &mut budget)
            }
            Visit::Message(m) if m.topic.starts_with(TRACKS_TOPIC_PREFIX) => {
                track_lists.keep(path, &m, &mut budget)
            }
            _ => Ok(()),
        }
    });
    let stopped_early = match result {
        Ok(()) => None,
        Err(e @ ReadError::Mcap { messages, .. }) if messages > 0 => Some(e),
        Err(e) => return Err(e),
    };
    Ok(SalvagedRun {
        truth: truth.sorted(),
        estimates: estimates.sorted(),
        truth_scans: truth_scans.sorted(),
        track_lists: track_lists.sorted(),
        channels: channels.list(),
        stopped_early,
    })
}

/// Whether the file at `path` starts with the MCAP magic bytes (`\x89MCAP0\r\n`); `false` for a
/// file that cannot be read or is shorter.
pub fn has_mcap_magic(path: impl AsRef<Path>) -> bool {
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head == mcap::MAGIC)
}
