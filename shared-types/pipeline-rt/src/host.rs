//! Which host a process runs on: the `host_id` every payload that can cross hosts carries
//! (`wire::payload::HOST_ID_DOC`), so that a monitor knows whether an estimate's
//! CLOCK_MONOTONIC times are comparable with the radar sample's (same host) or only their
//! CLOCK_REALTIME times are (another host, as well as the clocks are synchronised).

use std::sync::OnceLock;

/// The environment variable that names this "host" when several share a machine (network
/// namespaces share /etc/machine-id and the hostname); `launch/two-hosts.sh` sets it per side.
pub const HOST_LABEL_ENV: &str = "YCOO_HOST_LABEL";

/// A host's id: FNV-1a 64 of /etc/machine-id, the hostname and the operator's label.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostId {
    /// FNV-1a 64 of `<machine-id>/<hostname>/<label>` (0 is the wire's "unknown").
    pub id: u64,
    /// What went into it (for summaries).
    pub label: String,
    /// The hostname (for summaries).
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
    /// The id of this host with the label `label`.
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

    /// The id of this process's host: the label is `$YCOO_HOST_LABEL` (empty if unset).
    pub fn of_this_process() -> Self {
        Self::detect(&std::env::var(HOST_LABEL_ENV).unwrap_or_default())
    }

    /// `id` as 16 lowercase hex digits, as summaries print it.
    pub fn hex(id: u64) -> String {
        format!("{id:016x}")
    }
}

/// This process's host id ([`HostId::of_this_process`]), read once (call it before a real-time
/// loop, so the loop never reads a file).
pub fn this_host_id() -> u64 {
    static ID: OnceLock<u64> = OnceLock::new();
    *ID.get_or_init(|| HostId::of_this_process().id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_tell_hosts_apart() {
        assert_ne!(HostId::detect("a").id, HostId::detect("b").id);
        assert_eq!(HostId::detect("a"), HostId::detect("a"));
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(HostId::hex(255), "00000000000000ff");
    }
}
