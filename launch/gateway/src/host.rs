//! Host identity and CLOCK_REALTIME.
//!
//! CLOCK_MONOTONIC (the payloads' `*_ns`) cannot be compared between hosts; the gateway stamps
//! each message with CLOCK_REALTIME at the export and reads it again at the import, so the link
//! latency it reports is only as good as the two hosts' clock synchronisation (PTP or chrony).

use std::time::{SystemTime, UNIX_EPOCH};

/// CLOCK_REALTIME in ns since the Unix epoch (0 before 1970, saturated after 2554).
pub fn realtime_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// A host's id: FNV-1a 64 of /etc/machine-id, the hostname and the operator's label.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostId {
    pub id: u64,
    /// What went into it (for the summary).
    pub label: String,
    pub hostname: String,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn read_trimmed(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

impl HostId {
    /// The id of this host; `label` tells apart two "hosts" that share a machine (network
    /// namespaces share /etc/machine-id and the hostname).
    pub fn detect(label: &str) -> Self {
        let machine = read_trimmed("/etc/machine-id");
        let hostname = read_trimmed("/proc/sys/kernel/hostname");
        let id = fnv1a(format!("{machine}/{hostname}/{label}").as_bytes());
        Self {
            id,
            label: label.to_string(),
            hostname,
        }
    }

    pub fn hex(id: u64) -> String {
        format!("{id:016x}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_tell_hosts_apart_and_the_clock_is_plausible() {
        assert_ne!(HostId::detect("a").id, HostId::detect("b").id);
        assert_eq!(HostId::detect("a"), HostId::detect("a"));
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert!(realtime_ns() > 1_600_000_000_000_000_000);
        assert_eq!(HostId::hex(255), "00000000000000ff");
    }
}
