//! The services a gateway can carry, their zenoh keys and how a payload's sequence number is
//! found (to see samples that never arrived as holes in the seq).

use std::collections::HashMap;

use pipeline_ipc::services as svc;
use shared_types::payload::{
    Estimate, RadarSample, ScanHeader, TrackListHeader, TruthSample, TruthScanHeader,
};

use crate::bytes::read;

/// One service of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Service {
    Radar,
    Truth,
    Estimate,
    Status,
    Scan,
    TruthScan,
    Tracks,
}

/// Every service, in code order.
pub const ALL: [Service; 7] = [
    Service::Radar,
    Service::Truth,
    Service::Estimate,
    Service::Status,
    Service::Scan,
    Service::TruthScan,
    Service::Tracks,
];

impl Service {
    /// The local name (`radar`, `emulator-status`, ...), as in `pipeline_ipc::services`.
    pub fn name(self) -> &'static str {
        match self {
            Service::Radar => svc::RADAR,
            Service::Truth => svc::TRUTH,
            Service::Estimate => svc::ESTIMATE,
            Service::Status => svc::STATUS,
            Service::Scan => svc::SCAN,
            Service::TruthScan => svc::TRUTH_SCAN,
            Service::Tracks => svc::TRACKS,
        }
    }

    /// Code carried in the envelope (1-7).
    pub fn code(self) -> u16 {
        match self {
            Service::Radar => 1,
            Service::Truth => 2,
            Service::Estimate => 3,
            Service::Status => 4,
            Service::Scan => 5,
            Service::TruthScan => 6,
            Service::Tracks => 7,
        }
    }

    pub fn index(self) -> usize {
        usize::from(self.code() - 1)
    }

    pub fn parse(name: &str) -> Option<Service> {
        ALL.into_iter().find(|s| s.name() == name)
    }

    /// The zenoh key `ycoo/<key_run>/<service>`.
    pub fn key(self, key_run: &str) -> String {
        format!("{}/{key_run}/{}", svc::PREFIX, self.name())
    }

    /// One publisher, one stream of seqs from 0 with +1 per sample (the emulator's radar, truth,
    /// scans and truth scans): every hole in the seq is a sample lost upstream.
    pub fn single_stream(self) -> bool {
        matches!(
            self,
            Service::Radar | Service::Truth | Service::Scan | Service::TruthScan
        )
    }

    /// A header + slice service (scans, truth scans, track lists).
    pub fn is_slice(self) -> bool {
        matches!(self, Service::Scan | Service::TruthScan | Service::Tracks)
    }

    /// `(stream key, seq)` of a payload (for slices: of its header), if it has one. Estimates and
    /// track lists have one stream per publisher name; the status has no seq.
    pub fn seq_of(self, payload: &[u8]) -> Option<(u64, u64)> {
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
            let known: Vec<_> = ALL.iter().map(|s| s.name()).collect();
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
        for (i, s) in ALL.iter().enumerate() {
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
        let r = RadarSample {
            seq: 77,
            t_sim_s: 0.0,
            publish_ns: 0,
            x_m: 0.0,
            y_m: 0.0,
            flags: 0,
            _pad: 0,
        };
        let b = crate::bytes::bytes_of(&r);
        assert_eq!(Service::Radar.seq_of(b), Some((0, 77)));
        assert_eq!(Service::Radar.seq_of(&b[..10]), None);
        assert_eq!(Service::Status.seq_of(b), None);
    }
}
