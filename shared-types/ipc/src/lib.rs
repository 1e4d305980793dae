//! The pipeline's iceoryx2 plumbing, shared by every process: service and node names of a run,
//! one builder per service (so that every side opens a service with the same settings), the
//! sender/receiver port pairs, the wait loop, termination requests and stale-resource cleanup.
//!
//! | module | owns |
//! |---|---|
//! | [`services`] | run-id service/node names and one builder per service |
//! | [`ports`] | publisher + notifier ([`ports::Sender`]) and subscriber + listener ([`ports::Receiver`]) pairs |
//! | [`slices`] | header + slice samples (scans, track lists) zero-copy, with a growing capacity |
//! | [`housekeeping`] | termination requests, the wait loop, stale-resource cleanup and listing of a run |

pub mod housekeeping;
pub mod ports;
pub mod services;
pub mod slices;

pub use services::RunId;

/// Why a service, port or node could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error("invalid run id '{given}': {reason}")]
    BadRunId { given: String, reason: &'static str },
    #[error(transparent)]
    BadName(#[from] shared_types::BadName),
    #[error("{action} '{target}' failed: {detail}")]
    Iceoryx {
        action: &'static str,
        target: String,
        detail: String,
    },
}

impl IpcError {
    /// True when the user's input (a run id or a name) is at fault.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, IpcError::BadRunId { .. } | IpcError::BadName(_))
    }

    pub(crate) fn ipc(action: &'static str, target: &str, err: impl std::fmt::Debug) -> Self {
        IpcError::Iceoryx {
            action,
            target: target.to_string(),
            detail: format!("{err:?}"),
        }
    }
}
