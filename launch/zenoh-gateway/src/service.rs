//! The services a gateway can carry, their zenoh keys and how a payload's sequence number is
//! found (to see samples that never arrived as holes in the seq).

use std::collections::HashMap;

use pipeline_ipc::services as svc;
use wire::payload::{
    Estimate, RadarSample, ScanHeader, TrackListHeader, TruthSample, TruthScanHeader,
};

use crate::bytes::read;

/// One service of a run (the list, local names and order are `pipeline_ipc`'s).
pub use pipeline_ipc::services::ServiceKind as Service;

/// What the gateway adds to a service: its code in the envelope, its zenoh key and how its seqs
/// are counted.
pub trait Carried {
    /// Code carried in the envelope (1-7).
    fn code(self) -> u16;
    /// The zenoh key `ycoo/<key_run>/<service>`.
    fn key(self, key_run: &str) -> String;
    /// One publisher, one stream of seqs from 0 with +1 per sample (the emulator's radar, truth,
    /// scans and truth scans): every hole in the seq is a sample lost upstream.
    fn single_stream(self) -> bool;
    /// `(stream key, seq)` of a payload (for slices: of its header), if it has one. Estimates and
    /// track lists have one stream per publisher name; the status has no seq.
    fn seq_of(self, payload: &[u8]) -> Option<(u64, u64)>;
}

impl Carried for Service {
    fn code(self) -> u16 {
        self as u16 + 1
    }

    fn key(self, key_run: &str) -> String {
        format!("{}/{key_run}/{}", svc::PREFIX, self.name())
    }

    fn single_stream(self) -> bool {
        matches!(
            self,
            Service::Radar | Service::Truth | Service::Scan | Service::TruthScan
        )
    }

    fn seq_of(self, payload: &[u8]) -> Option<(u64, u64)> {
        fn head<T>(payload: &[u8]) -> Option<T>
        where
            crate::bytes::Wire<T>: bytemuck::Pod,
        {
            read::<T>(payload.get(..std::mem::size_of::<T>())?).ok()
        }
        match self {
            Service::Radar => head::<RadarSample>(payload).map(|r| (0, r.seq)),
            Service::Truth => head::<TruthSample>(payload).map(|t| (0, t.seq)),
            Service::Scan => head::<ScanHeader>(payload).map(|h| (0, h.seq)),
            Service::TruthScan => head::<TruthScanHeader>(payload).map(|h| (0, h.seq)),
            Service::Estimate => head::<Estimate>(payload).map(|e| (name_key(&e.name), e.seq)),
            Service::Tracks => head::<TrackListHeader>(payload).map(|h| (name_key(&h.name), h.seq)),
            Service::Status => None,
        }
    }
}

fn name_key(name: &[u8]) -> u64 {
    name.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Parses a `--services` list (names of [`Service::name`], no repeats).
pub fn parse_list(list: &[String]) -> Result<Vec<Service>, String> {
    let mut out = Vec::new();
    for name in list {
        let s = Service::parse(name).ok_or_else(|| {
            let known: Vec<_> = Service::ALL.iter().map(|s| s.name()).collect();
            format!("unknown service '{name}' (known: {})", known.join(", "))
        })?;
        if out.contains(&s) {
            return Err(format!("service '{name}' is given twice"));
        }
        out.push(s);
    }
    if out.is_empty() {
        return Err("--services needs at least one service".into());
    }
    Ok(out)
}

/// What one more seq of a stream says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqStep {
    /// The stream's first sample.
    First,
    /// +1 after the previous one.
    Next,
    /// This many seqs are missing before this one.
    Gap(u64),
    /// Not above the previous one (duplicate, reordered, or the publisher restarted).
    Backwards,
}

/// The last seq of every stream.
#[derive(Debug, Default, Clone)]
pub struct SeqTracker {
    last: HashMap<u64, u64>,
}

impl SeqTracker {
    pub fn observe(&mut self, key: u64, seq: u64) -> SeqStep {
        match self.last.insert(key, seq) {
            None => SeqStep::First,
            Some(prev) if seq == prev.wrapping_add(1) => SeqStep::Next,
            Some(prev) if seq > prev => SeqStep::Gap(seq - prev - 1),
            Some(prev) => {
                self.last.insert(key, prev);
                SeqStep::Backwards
            }
        }
    }

    /// The last seq of the single stream (key 0).
    pub fn last_single(&self) -> Option<u64> {
        self.last.get(&0).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_keys_and_codes() {
        let l = parse_list(&["radar".into(), "emulator-status".into()]).expect("valid");
        assert_eq!(l, vec![Service::Radar, Service::Status]);
        assert!(parse_list(&["radar".into(), "radar".into()]).is_err());
        assert!(parse_list(&["lidar".into()]).is_err());
        assert!(parse_list(&[]).is_err());
        assert_eq!(Service::Radar.key("R"), "ycoo/R/radar");
        for (i, s) in Service::ALL.iter().enumerate() {
            assert_eq!(s.index(), i);
        }
    }

    #[test]
    fn seq_steps() {
        let mut t = SeqTracker::default();
        assert_eq!(t.observe(0, 5), SeqStep::First);
        assert_eq!(t.observe(0, 6), SeqStep::Next);
        assert_eq!(t.observe(0, 10), SeqStep::Gap(3));
        assert_eq!(t.observe(0, 9), SeqStep::Backwards);
        assert_eq!(t.last_single(), Some(10));
        assert_eq!(t.observe(1, 0), SeqStep::First);
    }

    #[test]
    fn seqs_come_from_the_payload_bytes() {
        let bytes = crate::bytes::radar_bytes(77);
        let b = bytes.as_slice();
        assert_eq!(Service::Radar.seq_of(b), Some((0, 77)));
        assert_eq!(Service::Radar.seq_of(&b[..10]), None);
        assert_eq!(Service::Status.seq_of(b), None);
    }
}
