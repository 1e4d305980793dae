//! The newest values by seq in a fixed ring: [`SeqRing`] holds the value of each of the last
//! `capacity` seqs (behind the newest one inserted) in memory allocated and written once, when
//! it is made, so a monitor that runs for days keeps the resident set it had after its first
//! second (a map of the same window grew until it was full, and its nodes fragmented the heap).

/// The values of the seqs `newest - capacity + 1 ..= newest`, each at `seq % capacity`.
#[derive(Debug, Clone)]
pub struct SeqRing<T: Copy> {
    slots: Vec<Option<(u64, T)>>,
    newest: Option<u64>,
}

impl<T: Copy> SeqRing<T> {
    /// A ring of `capacity` (at least 1) seqs, every slot written now (resident from the start).
    pub fn new(capacity: usize) -> Self {
        Self {
            slots: vec![None; capacity.max(1)],
            newest: None,
        }
    }

    /// Seqs the ring holds at most.
    pub fn capacity(&self) -> usize {
        self.slots.len()
    }

    fn index(&self, seq: u64) -> usize {
        // The remainder is below the capacity, a usize.
        (seq % self.slots.len() as u64) as usize
    }

    /// Whether `seq` is older than the window (nothing of it can be kept).
    fn too_old(&self, seq: u64) -> bool {
        self.newest
            .is_some_and(|n| n.saturating_sub(seq) >= self.slots.len() as u64)
    }

    /// Keeps `value` for `seq` unless `seq` is behind the window; a newer seq pushes the window
    /// on, forgetting the seqs it leaves.
    pub fn insert(&mut self, seq: u64, value: T) {
        if self.too_old(seq) {
            return;
        }
        self.newest = Some(self.newest.map_or(seq, |n| n.max(seq)));
        let i = self.index(seq);
        self.slots[i] = Some((seq, value));
    }

    /// The value of `seq`, if it is inside the window and was inserted.
    pub fn get(&self, seq: u64) -> Option<T> {
        if self.too_old(seq) {
            return None;
        }
        match self.slots[self.index(seq)] {
            Some((s, v)) if s == seq => Some(v),
            _ => None,
        }
    }

    /// Whether `seq` is held.
    pub fn contains(&self, seq: u64) -> bool {
        self.get(seq).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_last_capacity_seqs() {
        let mut r = SeqRing::new(4);
        for seq in 0..10u64 {
            r.insert(seq, seq * 10);
        }
        assert_eq!(
            (0..10).filter(|&s| r.contains(s)).collect::<Vec<_>>(),
            [6, 7, 8, 9]
        );
        assert_eq!(r.get(7), Some(70));
        // An old seq arriving late cannot replace a newer one in its slot.
        r.insert(3, 999);
        assert_eq!(r.get(3), None);
        assert_eq!(r.get(7), Some(70));
        // A hole stays a hole; a late seq inside the window is kept.
        let mut h = SeqRing::new(8);
        h.insert(10, 1);
        h.insert(12, 2);
        assert_eq!(h.get(11), None);
        h.insert(11, 3);
        assert_eq!(h.get(11), Some(3));
        assert_eq!(h.get(u64::MAX), None);
    }

    #[test]
    fn a_jump_forgets_everything_behind_the_new_window() {
        let mut r = SeqRing::new(100);
        r.insert(5, 'a');
        r.insert(1_000_000, 'b');
        assert_eq!(r.get(5), None);
        assert_eq!(r.get(1_000_000), Some('b'));
        // seq 5 + 100 * k shares the slot of 5: only the stored seq answers.
        assert_eq!(r.get(1_000_005), None);
        assert_eq!(r.capacity(), 100);
        assert_eq!(SeqRing::<u8>::new(0).capacity(), 1);
    }
}
