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

pub mod atomic_file;
pub mod docs;
pub mod exit;
pub mod logging;
pub mod process;
pub mod shutdown;
