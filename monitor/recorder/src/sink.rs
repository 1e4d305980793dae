//! Where the writer's messages go: the MCAP file ([`McapSink`]) and, with the feature `live`,
//! the Foxglove WebSocket server (`crate::live::LiveSink`). Each message is encoded once and
//! handed to every sink.
//!
//! The MCAP file appears whole: it is written into an [`AtomicFile`] (a temporary file beside
//! the target, renamed over it by [`Sink::finish`]; dropped unfinished, it is removed). The
//! temporary file is written as a stream ([`NoSeek`] with seeking disabled: each chunk is
//! compressed in memory before it is written, so `AtomicFile`'s buffered writer needs no seek).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cli_support::atomic_file::AtomicFile;
use mcap::records::{MessageHeader, Metadata};
use mcap::write::{NoSeek, WriteOptions, Writer};

use crate::channels::{ChannelSpec, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::RecorderError;

/// The name of the MCAP metadata record the recorder writes at the end (counts and drops).
pub const METADATA_NAME: &str = "ycoo.recorder";

/// One encoded message, as the writer hands it to each sink.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    /// The sink's id of the channel ([`Sink::add_channel`]).
    pub channel_id: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    /// The encoded message (JSON).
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

/// An MCAP file being written (zstd chunks, with summary, statistics and message indexes).
pub struct McapSink {
    path: PathBuf,
    writer: Writer<NoSeek<AtomicFile>>,
    sequence: u32,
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
        })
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
            .add_schema(&spec.schema_name, SCHEMA_ENCODING, &spec.schema)
            .map_err(|e| self.err(e))?;
        let id = self
            .writer
            .add_channel(schema, &spec.topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        Ok(u32::from(id))
    }

    fn log(&mut self, message: Message<'_>) -> Result<(), RecorderError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: u16::try_from(message.channel_id).unwrap_or(u16::MAX),
            sequence: self.sequence,
            log_time: message.log_time_ns,
            publish_time: message.publish_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, message.data)
            .map_err(|e| self.err(e))
    }

    fn finish(
        mut self: Box<Self>,
        metadata: &BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        let record = Metadata {
            name: METADATA_NAME.to_string(),
            metadata: metadata.clone(),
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
