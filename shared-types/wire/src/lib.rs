//! The wire ABI of the pipeline: the `#[repr(C)]` zero-copy payloads, their versioned type
//! names, the status bits and the algorithm codes. Nothing else: the iceoryx2 plumbing is in
//! `pipeline-ipc`, the real-time helpers in `pipeline-rt`.
//!
//! | module | owns |
//! |---|---|
//! | [`payload`] | the payloads, their field tables, name encoding, flag bits and algorithm codes |
//!
//! Every process that speaks this ABI (Rust here, or C/C++/Python through iceoryx2's bindings)
//! must use the same type names, sizes, alignments and service settings; see the field tables in
//! docs/wire-abi.md. A layout change must bump the `.vN` suffix of the type name.

#![warn(missing_docs)]

pub mod payload;

pub use payload::{EmulatorStatus, Estimate, RadarSample, TruthSample, NAME_LEN};

/// A name that cannot be carried on the wire.
#[derive(Debug, thiserror::Error)]
#[error("invalid name '{given}': {reason}")]
pub struct BadName {
    /// The name refused.
    pub given: String,
    /// Why.
    pub reason: &'static str,
}
