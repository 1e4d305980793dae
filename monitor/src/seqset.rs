//! A set of seqs kept as disjoint, sorted, inclusive ranges `[a, b]`.
//!
//! Memory and time depend on the number of ranges (the fragmentation of what arrived), never on
//! the values of the seqs: a run whose samples all arrived is one range, seq 2^64-1 costs what
//! seq 1 costs, and every count or gap scan over a window walks ranges, not seqs. The number of
//! ranges is capped ([`MAX_RANGES`]): an insert that would open a range beyond the cap is refused
//! ([`Insert::Full`]) and the caller counts it.

use std::collections::BTreeMap;

/// Most disjoint ranges one set holds (about 64 MiB at the cap; a legitimate run has one range
/// per gap plus one).
pub const MAX_RANGES: usize = 1 << 20;

/// What [`SeqSet::insert`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Insert {
    /// The seq was new and is now in the set.
    New,
    /// The seq was already in the set.
    Present,
    /// The seq was new but would have opened a range beyond [`MAX_RANGES`]: not inserted.
    Full,
}

/// Disjoint inclusive ranges `start -> end`, never adjacent (adjacent ranges are merged).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SeqSet {
    ranges: BTreeMap<u64, u64>,
    len: u64,
}

impl SeqSet {
    /// The range containing `seq`, as `(start, end)`.
    fn range_of(&self, seq: u64) -> Option<(u64, u64)> {
        self.ranges
            .range(..=seq)
            .next_back()
            .filter(|(_, &e)| e >= seq)
            .map(|(&s, &e)| (s, e))
    }

    /// Inserts `seq` (O(log ranges)).
    pub fn insert(&mut self, seq: u64) -> Insert {
        if self.range_of(seq).is_some() {
            return Insert::Present;
        }
        let below = seq
            .checked_sub(1)
            .and_then(|p| self.range_of(p))
            .map(|(s, _)| s);
        let above = seq
            .checked_add(1)
            .and_then(|n| self.ranges.get(&n).copied().map(|e| (n, e)));
        match (below, above) {
            (Some(s), Some((n, e))) => {
                self.ranges.remove(&n);
                self.ranges.insert(s, e);
            }
            (Some(s), None) => {
                self.ranges.insert(s, seq);
            }
            (None, Some((n, e))) => {
                self.ranges.remove(&n);
                self.ranges.insert(seq, e);
            }
            (None, None) => {
                if self.ranges.len() >= MAX_RANGES {
                    return Insert::Full;
                }
                self.ranges.insert(seq, seq);
            }
        }
        self.len += 1;
        Insert::New
    }

    /// Whether `seq` is in the set.
    pub fn contains(&self, seq: u64) -> bool {
        self.range_of(seq).is_some()
    }

    /// Seqs in the set.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Disjoint ranges held.
    pub fn range_count(&self) -> usize {
        self.ranges.len()
    }

    /// The ranges of the set clipped to `[first, last]`, in order.
    pub fn ranges_in(&self, first: u64, last: u64) -> Vec<[u64; 2]> {
        if last < first {
            return Vec::new();
        }
        let start = self.range_of(first).map_or(first, |(s, _)| s);
        self.ranges
            .range(start..=last)
            .map(|(&s, &e)| [s.max(first), e.min(last)])
            .collect()
    }

    /// Whether any seq of `[first, last]` is in the set (O(log ranges)).
    pub fn any_in(&self, first: u64, last: u64) -> bool {
        if last < first {
            return false;
        }
        self.range_of(first).is_some() || self.ranges.range(first..=last).next().is_some()
    }

    /// How many seqs of `[first, last]` are in the set.
    pub fn count_in(&self, first: u64, last: u64) -> u64 {
        self.ranges_in(first, last)
            .iter()
            .map(|r| r[1] - r[0] + 1)
            .sum()
    }

    /// How many seqs of `[first, last]` are absent (saturating at u64::MAX for the full range).
    pub fn missing_in(&self, first: u64, last: u64) -> u64 {
        if last < first {
            return 0;
        }
        span(first, last).saturating_sub(self.count_in(first, last))
    }

    /// The union of two sets' ranges clipped to `[first, last]`.
    pub fn union_in(&self, other: &SeqSet, first: u64, last: u64) -> Vec<[u64; 2]> {
        let mut all = self.ranges_in(first, last);
        all.extend(other.ranges_in(first, last));
        all.sort_unstable();
        let mut out: Vec<[u64; 2]> = Vec::with_capacity(all.len());
        for r in all {
            match out.last_mut() {
                Some(l) if r[0] <= l[1].saturating_add(1) => l[1] = l[1].max(r[1]),
                _ => out.push(r),
            }
        }
        out
    }
}

/// Number of seqs in `[a, b]` (`a <= b`), saturating.
pub fn span(a: u64, b: u64) -> u64 {
    (b - a).saturating_add(1)
}

/// The maximal ranges of `[first, last]` covered by `have` (sorted, disjoint) and not by `minus`.
pub fn difference(have: &[[u64; 2]], minus: &SeqSet, first: u64, last: u64) -> Vec<[u64; 2]> {
    let mut out = Vec::new();
    for &[a, b] in have {
        let (a, b) = (a.max(first), b.min(last));
        if b < a {
            continue;
        }
        let mut next = a;
        let mut open = true;
        for [s, e] in minus.ranges_in(a, b) {
            if s > next {
                out.push([next, s - 1]);
            }
            match e.checked_add(1) {
                Some(n) => next = n,
                None => open = false,
            }
        }
        if open && next <= b {
            out.push([next, b]);
        }
    }
    out
}

/// The maximal ranges of `[first, last]` covered by none of `have` (sorted, disjoint).
pub fn complement(have: &[[u64; 2]], first: u64, last: u64) -> Vec<[u64; 2]> {
    let mut out = Vec::new();
    if last < first {
        return out;
    }
    let mut next = first;
    for &[s, e] in have {
        if e < next || s > last {
            continue;
        }
        if s > next {
            out.push([next, s - 1]);
        }
        match e.checked_add(1) {
            Some(n) => next = n,
            None => return out,
        }
        if next > last {
            return out;
        }
    }
    out.push([next, last]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inserts_merge_neighbours_and_count() {
        let mut s = SeqSet::default();
        assert_eq!(s.insert(0), Insert::New);
        assert_eq!(s.insert(130), Insert::New);
        assert_eq!(s.insert(130), Insert::Present);
        assert_eq!((s.len(), s.range_count()), (2, 2));
        assert_eq!(s.missing_in(0, 130), 129);
        assert_eq!(s.missing_in(5, 4), 0);
        for q in 1..130 {
            s.insert(q);
        }
        assert_eq!((s.len(), s.range_count()), (131, 1));
        assert!(s.contains(77) && !s.contains(131));
        assert_eq!(s.ranges_in(10, 20), vec![[10, 20]]);
    }

    /// The extreme seqs cost one range each and every count stays exact (the old bitset tried
    /// to allocate 2^64 / 8 bytes for `u64::MAX`).
    #[test]
    fn extreme_seqs_are_cheap() {
        let mut s = SeqSet::default();
        for q in [0, 1, 2, u64::MAX, u64::MAX - 1, 1_000_000_000_000] {
            assert_eq!(s.insert(q), Insert::New);
        }
        assert_eq!(s.range_count(), 3);
        // 2^64 - 6 does not fit: the span of the full range saturates at u64::MAX.
        assert_eq!(s.missing_in(0, u64::MAX), u64::MAX - 6);
        assert!(s.any_in(3, u64::MAX));
        assert!(!s.any_in(3, 999_999_999_999));
        assert_eq!(s.count_in(u64::MAX - 1, u64::MAX), 2);
    }

    #[test]
    fn complement_and_difference_walk_ranges() {
        let mut a = SeqSet::default();
        for q in (0..10).chain(20..30) {
            a.insert(q);
        }
        let mut b = SeqSet::default();
        for q in (5..8).chain(25..=u64::MAX - 1) {
            if q > 40 {
                break;
            }
            b.insert(q);
        }
        let have = a.ranges_in(0, 35);
        assert_eq!(complement(&have, 0, 35), vec![[10, 19], [30, 35]]);
        assert_eq!(difference(&have, &b, 0, 35), vec![[0, 4], [8, 9], [20, 24]]);
        assert_eq!(a.union_in(&b, 0, 35), vec![[0, 9], [20, 35]]);
        // The whole u64 range in one step.
        assert_eq!(complement(&[], 0, u64::MAX), vec![[0, u64::MAX]]);
        assert!(complement(&[[0, u64::MAX]], 0, u64::MAX).is_empty());
    }

    #[test]
    fn the_range_count_is_capped() {
        let mut s = SeqSet::default();
        for i in 0..MAX_RANGES as u64 {
            assert_eq!(s.insert(2 * i), Insert::New);
        }
        assert_eq!(s.insert(u64::MAX), Insert::Full);
        // Filling a hole merges and is still accepted.
        assert_eq!(s.insert(1), Insert::New);
        assert_eq!(s.range_count(), MAX_RANGES - 1);
    }
}
