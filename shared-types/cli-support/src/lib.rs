//! What every binary of the project needs at its edge, written once.
//!
//! | module | owns |
//! |---|---|
//! | [`atomic_file`] | output files that appear whole or not at all (temp file, fsync, rename, fsync dir) |
//! | [`docs`] | shell completions and man pages generated from a binary's clap definition |
//! | [`exit`] | the one mapping of errors to exit codes: 2 for bad input, 1 for everything else |
//! | [`shutdown`] | SIGINT/SIGTERM as a flag that long offline loops poll, so they end through `Drop` |
//! | [`logging`] | `tracing` to stderr, filtered by `RUST_LOG` |
//! | [`process`] | the `main` of every binary: docs, flags, logging, run, exit code |

#![warn(missing_docs)]

/// Output files written atomically (a temporary file renamed into place).
pub mod atomic_file;
/// The `--docs` flag: man pages and shell completions of a binary.
pub mod docs;
/// The mapping of a binary's result to its exit code (2 = bad input).
pub mod exit;
/// Logging with `tracing` (`RUST_LOG`, no colours in files).
pub mod logging;
/// `process::main`: a binary's edge (docs flag, parsing, logging, exit code) and the shared process flags.
pub mod process;
/// SIGINT/SIGTERM for offline loops.
pub mod shutdown;
