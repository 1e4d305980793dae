//! The pipeline's iceoryx2 plumbing, shared by every process: service and node names of a run,
//! one builder per service (so that every side opens a service with the same settings), the
//! sender/receiver port pairs, the wait loop, termination requests and stale-resource cleanup.
//!
//! | module | owns |
//! |---|---|
//! | [`services`] | run-id service/node names and one builder per service |
//! | [`ports`] | publisher + notifier ([`ports::Sender`]) and subscriber + listener ([`ports::Receiver`]) pairs |
//! | [`slices`] | header + slice samples (scans, track lists) zero-copy, with a growing capacity |
//! | [`housekeeping`] | termination requests, the WaitSet run loop, stale-resource cleanup and listing of a run |
//! | [`wait`] | the one wait loop of a reader (WaitSet with the rescue interval, spin, predictive) |

#![warn(missing_docs)]

pub mod housekeeping;
pub mod ports;
pub mod services;
pub mod slices;
pub mod wait;

pub use services::RunId;

/// Why a service, port or node could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// A run id that is not 1-32 characters of `[A-Za-z0-9_-]`.
    #[error("invalid run id '{given}': {reason}")]
    BadRunId {
        /// The id given.
        given: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A name that cannot be carried on the wire.
    #[error(transparent)]
    BadName(#[from] wire::BadName),
    /// An iceoryx2 call failed.
    #[error("{action} '{target}' failed: {detail}")]
    Iceoryx {
        /// What was being done (`create publisher`, `send`, ...).
        action: &'static str,
        /// The service, port or node it was done to.
        target: String,
        /// iceoryx2's error.
        detail: String,
    },
}

impl IpcError {
    /// True when the user's input (a run id or a name) is at fault.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, IpcError::BadRunId { .. } | IpcError::BadName(_))
    }

    /// True when `cause` (one link of an error chain) is an [`IpcError`] caused by the user's
    /// input: the predicate a binary passes to `cli_support` for its exit code.
    pub fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
        cause
            .downcast_ref::<IpcError>()
            .is_some_and(IpcError::is_bad_input)
    }

    pub(crate) fn ipc(action: &'static str, target: &str, err: impl std::fmt::Debug) -> Self {
        IpcError::Iceoryx {
            action,
            target: target.to_string(),
            detail: format!("{err:?}"),
        }
    }
}
