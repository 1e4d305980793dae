//! Sharded trackers (`tracker-run --shard I/K`): their track lists arrive as `NAME.IofK`
//! ([`tracker_shard::parse_shard_name`]); [`ShardBook`] collects the K lists of each scan seq and
//! hands on one list under `NAME`, the union of the K without a repeated track id
//! ([`tracker_shard::union_by_id`]), which [`crate::multi`] then judges like any tracker's. Each
//! shard's process is tracked under its own wire name (CPU, memory); the group's CPU is the sum.
//!
//! The merged list's header: the scan's seq, time and radar times; `receive_ns` the earliest
//! shard's, `publish_ns` (and its CLOCK_REALTIME) the latest shard's, so the latency is the time
//! until the union was complete; `compute_ns` the largest shard's (the critical path); overflow and
//! refused detections summed; `pid` and host the lowest shard's.
//!
//! Bounds: at most [`crate::multi::MAX_TRACKERS`] groups, [`PENDING_SEQS`] incomplete seqs per
//! group (the oldest dropped first: that scan then lacks its list, counted as missing); a list
//! whose K differs from its group's first one is refused as a bad name.

use std::collections::BTreeMap;

use tracker_shard::{union_by_id, Merger, ShardSpec};
use wire::payload::{encode_name, TrackListHeader};

use crate::intake::DropKind;
use crate::multi::{TrackList, MAX_TRACKERS};

/// Incomplete scan seqs kept per sharded tracker.
pub const PENDING_SEQS: usize = 256;

/// The sharded trackers seen so far, by group name.
#[derive(Debug, Default)]
pub struct ShardBook {
    groups: BTreeMap<String, Merger<TrackList>>,
}

impl ShardBook {
    /// Offers shard `spec` of `group`'s list: `Ok(Some(union))` once every shard answered its
    /// seq, `Ok(None)` while some have not.
    pub fn offer(
        &mut self,
        group: &str,
        spec: ShardSpec,
        list: TrackList,
    ) -> Result<Option<Box<TrackList>>, DropKind> {
        if !self.groups.contains_key(group) && self.groups.len() >= MAX_TRACKERS {
            return Err(DropKind::TooManyNames);
        }
        let merger = self
            .groups
            .entry(group.to_string())
            .or_insert_with(|| Merger::new(spec.count, PENDING_SEQS));
        if merger.count() != spec.count {
            return Err(DropKind::BadName);
        }
        let seq = list.header.seq;
        let Some(parts) = merger.offer(spec.index, seq, list) else {
            return Ok(None);
        };
        Ok(Some(Box::new(merged(group, parts)?)))
    }

    /// Incomplete seqs dropped over all groups.
    pub fn dropped(&self) -> u64 {
        self.groups.values().map(Merger::dropped).sum()
    }
}

/// The union of one seq's lists, in shard order (module docs for the header).
fn merged(group: &str, parts: Vec<TrackList>) -> Result<TrackList, DropKind> {
    let first = parts.first().ok_or(DropKind::BadName)?.header;
    let mut header = TrackListHeader {
        name: encode_name(group).map_err(|_| DropKind::BadName)?,
        ..first
    };
    for p in &parts[1..] {
        let h = &p.header;
        header.times.receive_ns = header.times.receive_ns.min(h.times.receive_ns);
        if h.times.publish_ns > header.times.publish_ns {
            header.times.publish_ns = h.times.publish_ns;
            header.times.publish_realtime_ns = h.times.publish_realtime_ns;
        }
        header.compute_ns = header.compute_ns.max(h.compute_ns);
        header.overflow = header.overflow.saturating_add(h.overflow);
        header.refused_detections = header
            .refused_detections
            .saturating_add(h.refused_detections);
    }
    let tracks = union_by_id(parts.into_iter().map(|p| p.tracks), |e| e.track_id);
    Ok(TrackList { header, tracks })
}

/// The CPU % of a sharded tracker `group`: the sum of its shards' (`None` if none was
/// observed).
pub fn group_cpu_percent(
    group: &str,
    shard_cpu: impl IntoIterator<Item = (String, Option<f64>)>,
) -> Option<f64> {
    let mut sum = None;
    for (name, cpu) in shard_cpu {
        let ours = tracker_shard::parse_shard_name(&name).is_some_and(|(g, _)| g == group);
        if let (true, Some(c)) = (ours, cpu) {
            *sum.get_or_insert(0.0) += c;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::payload::TrackEntry;

    fn list(name: &str, seq: u64, ids: &[u64], publish_ns: u64) -> TrackList {
        let mut header = TrackListHeader {
            seq,
            name: encode_name(name).unwrap(),
            compute_ns: publish_ns,
            ..TrackListHeader::default()
        };
        header.times.publish_ns = publish_ns;
        header.times.receive_ns = publish_ns;
        let tracks = ids
            .iter()
            .map(|&id| TrackEntry {
                track_id: id,
                x_m: id as f64,
                y_m: 0.0,
                v_mps: 0.0,
                psi_rad: 0.0,
            })
            .collect();
        TrackList { header, tracks }
    }

    #[test]
    fn the_shards_lists_of_a_scan_become_one_list_without_repeated_ids() {
        let mut b = ShardBook::default();
        let s = |i| ShardSpec::new(i, 2).unwrap();
        assert_eq!(
            b.offer("imm", s(1), list("imm.1of2", 4, &[1, 3], 900)),
            Ok(None)
        );
        let m = b
            .offer("imm", s(0), list("imm.0of2", 4, &[0, 1], 500))
            .unwrap()
            .unwrap();
        let ids: Vec<u64> = m.tracks.iter().map(|e| e.track_id).collect();
        assert_eq!(ids, [0, 1, 3]);
        assert_eq!(wire::payload::decode_name(&m.header.name), "imm");
        assert_eq!((m.header.seq, m.header.times.publish_ns), (4, 900));
        assert_eq!((m.header.times.receive_ns, m.header.compute_ns), (500, 900));
        // Another K under the same group: a bad name.
        let other = ShardSpec::new(0, 3).unwrap();
        assert_eq!(
            b.offer("imm", other, list("imm.0of3", 5, &[], 1)),
            Err(DropKind::BadName)
        );
        let cpu = group_cpu_percent(
            "imm",
            [
                ("imm.0of2".to_string(), Some(10.0)),
                ("imm.1of2".to_string(), Some(12.5)),
                ("ekf.0of2".to_string(), Some(99.0)),
                ("imm".to_string(), Some(1.0)),
            ],
        );
        assert_eq!(cpu, Some(22.5));
    }
}
