//! The gateway's own header in front of every zenoh message, independent of the payload ABI:
//!
//! ```text
//! | Envelope (56 bytes, native byte order) | payload bytes: one wire struct, or a slice header + elements |
//! ```
//!
//! It carries what the two gateways need to account for every sample and to time the link:
//! which export instance sent it (`epoch`), the per-service message number of that instance
//! (`link_seq`, +1 per message put: a hole at the import is a message lost on the link), the
//! cumulative number of samples that instance could not forward (`export_dropped`), the export's
//! CLOCK_REALTIME and its host id. The payload ABI is untouched, so a later payload version that
//! carries realtime and host id itself changes nothing here.

use bytemuck::{Pod, Zeroable};

/// `b"YGW1"` read as a native u32: a foreign byte order or a foreign message fails this check.
pub const MAGIC: u32 = u32::from_ne_bytes(*b"YGW1");
/// Version of the envelope layout.
pub const VERSION: u16 = 1;
/// Bytes of the envelope.
pub const ENVELOPE_LEN: usize = std::mem::size_of::<Envelope>();

/// The header of one zenoh message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct Envelope {
    pub magic: u32,
    pub version: u16,
    /// `crate::service::Service::code` of the payload.
    pub service: u16,
    /// Slice services: bytes of the user header that precede the elements; 0 otherwise.
    pub header_len: u32,
    /// Slice services: number of elements; 1 otherwise.
    pub count: u32,
    /// Identifies one export process (changes when it restarts).
    pub epoch: u64,
    /// Message number of this export instance on this service (from 0, +1 per message put).
    pub link_seq: u64,
    /// CLOCK_REALTIME ns at the export, just before the put.
    pub export_realtime_ns: u64,
    /// Host id of the export ([`pipeline_rt::host::HostId`]).
    pub export_host: u64,
    /// Samples of this service this export instance could not forward so far.
    pub export_dropped: u64,
}

const _: () = assert!(ENVELOPE_LEN == 56);

/// Why a zenoh message was refused by the import.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EnvelopeError {
    #[error("message of {0} bytes is shorter than the envelope")]
    Short(usize),
    #[error("bad magic {0:#x} (not a gateway message, or another byte order)")]
    Magic(u32),
    #[error("envelope version {0}, this build reads {VERSION}")]
    Version(u16),
    #[error("service code {got} on the key of service code {want}")]
    Service { got: u16, want: u16 },
}

impl Envelope {
    /// Splits a message into its envelope and payload bytes, checking magic, version and service.
    pub fn split(message: &[u8], service: u16) -> Result<(Envelope, &[u8]), EnvelopeError> {
        if message.len() < ENVELOPE_LEN {
            return Err(EnvelopeError::Short(message.len()));
        }
        let (head, payload) = message.split_at(ENVELOPE_LEN);
        let env: Envelope = bytemuck::pod_read_unaligned(head);
        if env.magic != MAGIC {
            return Err(EnvelopeError::Magic(env.magic));
        }
        if env.version != VERSION {
            return Err(EnvelopeError::Version(env.version));
        }
        if env.service != service {
            return Err(EnvelopeError::Service {
                got: env.service,
                want: service,
            });
        }
        Ok((env, payload))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Envelope {
        Envelope {
            magic: MAGIC,
            version: VERSION,
            service: 1,
            header_len: 0,
            count: 1,
            epoch: 9,
            link_seq: 3,
            export_realtime_ns: 1_700_000_000_000_000_000,
            export_host: 0xfeed,
            export_dropped: 2,
        }
    }

    #[test]
    fn an_envelope_and_its_payload_split_back() {
        let mut msg = bytemuck::bytes_of(&env()).to_vec();
        msg.extend_from_slice(&[7u8; 48]);
        let (e, p) = Envelope::split(&msg, 1).expect("valid");
        assert_eq!(e, env());
        assert_eq!(p, &[7u8; 48]);
    }

    #[test]
    fn foreign_messages_are_refused() {
        assert_eq!(
            Envelope::split(&[0u8; 10], 1),
            Err(EnvelopeError::Short(10))
        );
        let mut bad = env();
        bad.magic = MAGIC.swap_bytes();
        let msg = bytemuck::bytes_of(&bad).to_vec();
        assert!(matches!(
            Envelope::split(&msg, 1),
            Err(EnvelopeError::Magic(_))
        ));
        let msg = bytemuck::bytes_of(&env()).to_vec();
        assert!(matches!(
            Envelope::split(&msg, 2),
            Err(EnvelopeError::Service { got: 1, want: 2 })
        ));
        let mut v2 = env();
        v2.version = 2;
        let msg = bytemuck::bytes_of(&v2).to_vec();
        assert_eq!(Envelope::split(&msg, 1), Err(EnvelopeError::Version(2)));
    }
}
