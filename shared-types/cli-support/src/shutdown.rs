//! Shutdown in one place for the offline commands and the launchers (`pipeline-launch`,
//! `soak`): SIGINT and SIGTERM set a flag instead of killing the process, and long loops poll
//! [`requested`] and return an error (or stop their run), so that every `Drop` runs (an
//! uncommitted [`crate::atomic_file::AtomicFile`] removes its temporary file). The pipeline
//! processes use iceoryx2's own signal handling instead (`pipeline-ipc`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::sync::OnceLock;

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Installs the handlers (idempotent). A failure to install is returned as a message; the
/// process then simply dies on a signal as before.
pub fn install() -> Result<(), String> {
    let flag = FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(flag))
            .map_err(|e| format!("installing the handler of signal {signal}: {e}"))?;
    }
    Ok(())
}

/// True once SIGINT or SIGTERM arrived after [`install`].
pub fn requested() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// The error a loop returns when it stops for a signal.
#[derive(Debug, thiserror::Error)]
#[error("interrupted by a signal: stopped, nothing written")]
pub struct Interrupted;

/// `Err(Interrupted)` once a signal arrived.
pub fn check() -> Result<(), Interrupted> {
    if requested() {
        Err(Interrupted)
    } else {
        Ok(())
    }
}
