//! The live view: the recording's channels served on a Foxglove WebSocket
//! (`foxglove.websocket.v1`, the Foxglove SDK's server) bound to 127.0.0.1. Foxglove opens it
//! with "Open connection" -> "Foxglove WebSocket" -> `ws://127.0.0.1:PORT`. Logging never
//! blocks: the SDK queues each message per client and drops for a client that cannot keep up.

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

use crate::channels::ChannelSpec;
use crate::sink::{Message, Sink};
use crate::RecorderError;

/// The address the server binds.
pub const HOST: &str = "127.0.0.1";

/// A running WebSocket server and its channels.
pub struct LiveSink {
    context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    channels: Vec<Arc<RawChannel>>,
    port: u16,
}

impl LiveSink {
    /// Starts the server on `port` (0: any free port; [`LiveSink::port`] tells which).
    pub fn start(port: u16) -> Result<Self, RecorderError> {
        let context = Context::new();
        let server = WebSocketServer::new()
            .name("ycoo recorder")
            .context(&context)
            .bind(HOST, port)
            .start_blocking()
            .map_err(|e| {
                RecorderError::Live(format!("starting the server on {HOST}:{port}: {e}"))
            })?;
        let port = server.port();
        Ok(Self {
            context,
            server: Some(server),
            channels: Vec::new(),
            port,
        })
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.port
    }
}

impl Sink for LiveSink {
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<u32, RecorderError> {
        let channel = self
            .context
            .channel_builder(spec.topic.clone())
            .message_encoding(spec.message_encoding)
            .schema(Schema::new(
                spec.schema_name.clone(),
                spec.schema_encoding,
                spec.schema.to_vec(),
            ))
            .build_raw()
            .map_err(|e| RecorderError::Live(format!("channel {}: {e}", spec.topic)))?;
        self.channels.push(channel);
        Ok((self.channels.len() - 1) as u32)
    }

    fn log(&mut self, message: Message<'_>) -> Result<(), RecorderError> {
        if let Some(channel) = self.channels.get(message.channel_id as usize) {
            channel.log_with_meta(
                message.data,
                PartialMetadata {
                    log_time: Some(message.log_time_ns),
                },
            );
        }
        Ok(())
    }

    fn finish(mut self: Box<Self>, _: &BTreeMap<String, String>) -> Result<(), RecorderError> {
        if let Some(server) = self.server.take() {
            server.stop().wait_blocking();
        }
        Ok(())
    }
}
