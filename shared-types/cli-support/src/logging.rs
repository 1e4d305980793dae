//! Logging for every process: `tracing` events to stderr, filtered by `RUST_LOG` (default
//! `info`); each process of a pipeline logs to its own file. A process's final summary is the only output that bypasses it.
//! Colours (ANSI escapes) only when stderr is a terminal, so log files stay plain text.

use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;

/// Installs the subscriber once; later calls (tests that start several processes in one binary)
/// are ignored.
pub fn init(program: &'static str) {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .without_time()
        .try_init();
    tracing::debug!(program, "logging initialised");
}
