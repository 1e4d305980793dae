//! The shards on the wire and their union (crate docs, "The scheme", step 5).
//!
//! Shard I of K of a tracker named `NAME` publishes its lists as `NAME.IofK` ([`shard_name`]);
//! a reader recognises a shard by that name ([`parse_shard_name`]), collects the lists of one scan
//! seq from all K shards ([`Merger`]) and reports their union under `NAME` ([`union_by_id`]).

use std::collections::{BTreeMap, HashSet};

use crate::layout::{ShardSpec, MAX_SHARDS};

/// The wire name of shard `spec` of the tracker `group`: `group.IofK`.
pub fn shard_name(group: &str, spec: ShardSpec) -> String {
    format!("{group}.{}of{}", spec.index, spec.count)
}

/// The group and shard of a wire name written by [`shard_name`]; `None` for any other name.
pub fn parse_shard_name(name: &str) -> Option<(&str, ShardSpec)> {
    let (group, tail) = name.rsplit_once('.')?;
    let (i, k) = tail.split_once("of")?;
    let digits = |s: &str| !s.is_empty() && s.len() <= 2 && s.bytes().all(|b| b.is_ascii_digit());
    if group.is_empty() || !digits(i) || !digits(k) {
        return None;
    }
    let spec = ShardSpec::new(i.parse().ok()?, k.parse().ok()?).ok()?;
    Some((group, spec))
}

/// The union of the shards' lists of one scan, in shard order: an id already taken from a lower
/// shard is skipped.
pub fn union_by_id<T>(parts: impl IntoIterator<Item = Vec<T>>, id: impl Fn(&T) -> u64) -> Vec<T> {
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for part in parts {
        out.extend(part.into_iter().filter(|t| seen.insert(id(t))));
    }
    out
}

/// Collects the lists of each scan seq from the K shards of one tracker; at most `max_pending`
/// incomplete seqs are kept (the oldest is dropped first, counted in [`Merger::dropped`]).
#[derive(Debug, Clone)]
pub struct Merger<T> {
    count: usize,
    max_pending: usize,
    pending: BTreeMap<u64, Vec<Option<T>>>,
    dropped: u64,
    duplicates: u64,
}

impl<T> Merger<T> {
    /// A merger of `count` shards (1..=[`MAX_SHARDS`], clamped).
    pub fn new(count: usize, max_pending: usize) -> Self {
        Self {
            count: count.clamp(1, MAX_SHARDS),
            max_pending: max_pending.max(1),
            pending: BTreeMap::new(),
            dropped: 0,
            duplicates: 0,
        }
    }

    /// Shards merged.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Incomplete seqs dropped (a shard's list never came while newer ones did).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Lists of a shard and seq already offered (ignored).
    pub fn duplicates(&self) -> u64 {
        self.duplicates
    }

    /// Offers shard `index`'s list of `seq`; once every shard's list of `seq` is in, returns them
    /// in shard order. A shard index outside the count is ignored (`None`).
    pub fn offer(&mut self, index: usize, seq: u64, item: T) -> Option<Vec<T>> {
        if index >= self.count {
            return None;
        }
        let count = self.count;
        let slots = self
            .pending
            .entry(seq)
            .or_insert_with(|| (0..count).map(|_| None).collect());
        if slots[index].is_some() {
            self.duplicates += 1;
            return None;
        }
        slots[index] = Some(item);
        if slots.iter().all(Option::is_some) {
            let slots = self.pending.remove(&seq)?;
            return Some(slots.into_iter().flatten().collect());
        }
        while self.pending.len() > self.max_pending {
            self.pending.pop_first();
            self.dropped += 1;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_names_round_trip_and_other_names_are_not_shards() {
        let spec = ShardSpec::new(1, 4).unwrap();
        let name = shard_name("traffic-imm", spec);
        assert_eq!(name, "traffic-imm.1of4");
        assert_eq!(parse_shard_name(&name), Some(("traffic-imm", spec)));
        for other in [
            "imm", "a.b", "x.4of4", ".0of2", "x.0of", "x.of2", "x.1of17", "x.+1of2",
        ] {
            assert_eq!(parse_shard_name(other), None, "{other}");
        }
    }

    #[test]
    fn a_scan_is_merged_once_every_shard_answered_and_ids_are_kept_once() {
        let mut m = Merger::new(2, 2);
        assert!(m.offer(1, 5, vec![(3, 'b'), (7, 'c')]).is_none());
        assert!(m.offer(1, 5, vec![]).is_none());
        let parts = m.offer(0, 5, vec![(1, 'a'), (3, 'a')]).unwrap();
        let union = union_by_id(parts, |t| t.0);
        assert_eq!(union, [(1, 'a'), (3, 'a'), (7, 'c')]);
        assert_eq!(m.duplicates(), 1);
        // Incomplete seqs beyond the window are dropped, oldest first.
        for seq in 10..14 {
            assert!(m.offer(0, seq, vec![]).is_none());
        }
        assert_eq!(m.dropped(), 2);
        assert!(m.offer(1, 10, vec![]).is_none(), "seq 10 was dropped");
        assert!(m.offer(1, 13, vec![]).is_some());
        assert!(m.offer(2, 13, vec![]).is_none());
    }
}
