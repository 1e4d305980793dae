//! Where the writer's messages go: the MCAP file (`McapSink`) and, with the feature `live`,
//! the Foxglove WebSocket server (`crate::live::LiveSink`). Each message is encoded once and
//! handed to every sink.
//!
//! The MCAP file appears whole: it is written into an `AtomicFile` (a temporary file beside
//! the target, renamed over it by `Sink::finish`; dropped unfinished, it is removed). The
//! temporary file is written as a stream (`NoSeek` with seeking disabled: each chunk is
//! compressed in memory before it is written, so `AtomicFile`'s buffered writer needs no seek).
//!
//! Messages are written in log-time order across channels. They do not arrive in that order: the
//! intake drains one service after the other (a poll's radar samples before the estimates that
//! answered them), and a truth sample may wait for its radar sample. So `McapSink` holds each
//! message in a reorder buffer and writes it once a message `REORDER_WINDOW_NS` newer has come
//! (or the buffer holds more than `REORDER_MAX_BYTES`, or at the end), smallest log time first.
//! A message older than one already written (it arrived later than the window) is still written
//! and counted: `reorder.late_messages` in the metadata record. The live view gets every message
//! at once, unordered.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::path::{Path, PathBuf};

use cli_support::atomic_file::AtomicFile;
use mcap::records::{MessageHeader, Metadata};
use mcap::write::{NoSeek, WriteOptions, Writer};

use crate::channels::ChannelSpec;
use crate::RecorderError;

/// The name of the MCAP metadata record the recorder writes at the end (counts and drops).
pub const METADATA_NAME: &str = "ycoo.recorder";

/// One encoded message, as the writer hands it to each sink.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    /// The sink's id of the channel ([`Sink::add_channel`]).
    pub channel_id: u32,
    /// The message's log time, ns CLOCK_REALTIME.
    pub log_time_ns: u64,
    /// The message's publish time, ns CLOCK_REALTIME.
    pub publish_time_ns: u64,
    /// The encoded message (JSON or protobuf, as its channel says).
    pub data: &'a [u8],
}

/// A destination of the recording's messages.
pub trait Sink: Send {
    /// Registers `spec`; returns the sink's id for it.
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<u32, RecorderError>;
    /// Logs one encoded message.
    fn log(&mut self, message: Message<'_>) -> Result<(), RecorderError>;
    /// Ends the sink; `metadata` is the run's summary (the MCAP metadata record).
    fn finish(self: Box<Self>, metadata: &BTreeMap<String, String>) -> Result<(), RecorderError>;
}

/// How much newer than a held message the newest message must be before the held one is
/// written (ns).
pub const REORDER_WINDOW_NS: u64 = 1_000_000_000;
/// Most bytes of messages the reorder buffer holds (beyond it the oldest go out early).
pub const REORDER_MAX_BYTES: usize = 256 << 20;

/// A message in the reorder buffer, ordered by log time, then arrival.
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Held {
    log_time_ns: u64,
    arrival: u64,
    channel_id: u16,
    publish_time_ns: u64,
    data: Vec<u8>,
}

/// An MCAP file being written (zstd chunks, with summary, statistics and message indexes).
pub struct McapSink {
    path: PathBuf,
    writer: Writer<NoSeek<AtomicFile>>,
    sequence: u32,
    held: BinaryHeap<Reverse<Held>>,
    held_bytes: usize,
    arrivals: u64,
    newest_log_time_ns: u64,
    last_written_ns: u64,
    late: u64,
}

impl McapSink {
    /// Starts writing `path` (a directory is refused before anything is written).
    pub fn create(path: &Path) -> Result<Self, RecorderError> {
        let file = AtomicFile::create(path)?;
        let writer = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(concat!("ycoo-recorder ", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true)
            .create(NoSeek::new(file))
            .map_err(|source| RecorderError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            sequence: 0,
            held: BinaryHeap::new(),
            held_bytes: 0,
            arrivals: 0,
            newest_log_time_ns: 0,
            last_written_ns: 0,
            late: 0,
        })
    }

    /// Writes held messages, oldest first, while `all`, or while they are older than the window
    /// or the buffer is over its bytes.
    fn release(&mut self, all: bool) -> Result<(), RecorderError> {
        while let Some(Reverse(top)) = self.held.peek() {
            let due = all
                || top.log_time_ns.saturating_add(REORDER_WINDOW_NS) <= self.newest_log_time_ns
                || self.held_bytes > REORDER_MAX_BYTES;
            if !due {
                break;
            }
            let Some(Reverse(m)) = self.held.pop() else {
                break;
            };
            self.held_bytes -= m.data.len();
            if m.log_time_ns < self.last_written_ns {
                self.late += 1;
            }
            self.last_written_ns = self.last_written_ns.max(m.log_time_ns);
            self.sequence = self.sequence.wrapping_add(1);
            let header = MessageHeader {
                channel_id: m.channel_id,
                sequence: self.sequence,
                log_time: m.log_time_ns,
                publish_time: m.publish_time_ns,
            };
            self.writer
                .write_to_known_channel(&header, &m.data)
                .map_err(|e| self.err(e))?;
        }
        Ok(())
    }

    fn err(&self, source: mcap::McapError) -> RecorderError {
        RecorderError::Mcap {
            path: self.path.clone(),
            source,
        }
    }
}

impl Sink for McapSink {
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<u32, RecorderError> {
        let schema = self
            .writer
            .add_schema(&spec.schema_name, spec.schema_encoding, &spec.schema)
            .map_err(|e| self.err(e))?;
        let id = self
            .writer
            .add_channel(schema, &spec.topic, spec.message_encoding, &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        Ok(u32::from(id))
    }

    fn log(&mut self, message: Message<'_>) -> Result<(), RecorderError> {
        self.arrivals += 1;
        self.held_bytes += message.data.len();
        self.newest_log_time_ns = self.newest_log_time_ns.max(message.log_time_ns);
        self.held.push(Reverse(Held {
            log_time_ns: message.log_time_ns,
            arrival: self.arrivals,
            channel_id: u16::try_from(message.channel_id).unwrap_or(u16::MAX),
            publish_time_ns: message.publish_time_ns,
            data: message.data.to_vec(),
        }));
        self.release(false)
    }

    fn finish(
        mut self: Box<Self>,
        metadata: &BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        self.release(true)?;
        let mut metadata = metadata.clone();
        metadata.insert("reorder.window_ns".into(), REORDER_WINDOW_NS.to_string());
        metadata.insert("reorder.late_messages".into(), self.late.to_string());
        let record = Metadata {
            name: METADATA_NAME.to_string(),
            metadata,
        };
        self.writer
            .write_metadata(&record)
            .map_err(|e| self.err(e))?;
        self.writer.finish().map_err(|e| self.err(e))?;
        let McapSink { writer, .. } = *self;
        writer.into_inner().into_inner().commit()?;
        Ok(())
    }
}
