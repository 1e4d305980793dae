//! One track's bookkeeping: its stable id, its status, the M-of-N confirmation history and the
//! deletion rule. The filter lives beside it in the tracker.
//!
//! * A track is born **tentative** from two detections one scan apart; both count as hits, so
//!   its history holds 2 hits in 2 scans.
//! * Each later scan shifts a hit (assigned a detection) or a miss into the history.
//! * **Confirmation (M of N)**: a tentative track is confirmed as soon as its last `N` scans
//!   (its whole life while it is younger than `N`) hold at least `M` hits. With `M <= 2` it is
//!   confirmed at birth. Confirmation is for good: a confirmed track never goes back.
//! * **Deletion**: a tentative track is deleted once it is `N` scans old (or older) without
//!   being confirmed, or as soon as it can no longer reach `M` hits within its first `N` scans;
//!   a confirmed track after `K` consecutive misses. Either is deleted if its state stops being
//!   finite.

/// Confirmed or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackStatus {
    Tentative,
    Confirmed,
}

/// The M-of-N / K-misses rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrackRules {
    /// Hits needed (M).
    pub confirm_hits: u32,
    /// Window in scans (N), at most 64.
    pub confirm_window: u32,
    /// Consecutive misses that delete a confirmed track (K).
    pub delete_misses: u32,
}

/// One track's bookkeeping (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrackBook {
    pub id: u64,
    pub status: TrackStatus,
    /// Bit 0 = the last scan, set for a hit.
    history: u64,
    /// Scans since birth, counting the two of the two-point start.
    pub age_scans: u32,
    /// Total hits.
    pub hits: u32,
    pub consecutive_misses: u32,
}

impl TrackBook {
    /// A track born from a two-point start.
    pub fn new(id: u64, rules: &TrackRules) -> Self {
        let mut b = Self {
            id,
            status: TrackStatus::Tentative,
            history: 0b11,
            age_scans: 2,
            hits: 2,
            consecutive_misses: 0,
        };
        b.check_confirm(rules);
        b
    }

    fn window_hits(&self, rules: &TrackRules) -> u32 {
        let n = rules.confirm_window.min(64);
        let mask = if n >= 64 { u64::MAX } else { (1u64 << n) - 1 };
        (self.history & mask).count_ones()
    }

    fn check_confirm(&mut self, rules: &TrackRules) {
        if self.status == TrackStatus::Tentative && self.window_hits(rules) >= rules.confirm_hits {
            self.status = TrackStatus::Confirmed;
        }
    }

    /// Records one scan's outcome.
    pub fn record(&mut self, hit: bool, rules: &TrackRules) {
        self.history = (self.history << 1) | u64::from(hit);
        self.age_scans = self.age_scans.saturating_add(1);
        if hit {
            self.hits += 1;
            self.consecutive_misses = 0;
        } else {
            self.consecutive_misses += 1;
        }
        self.check_confirm(rules);
    }

    /// Whether the rules delete the track now (module docs).
    pub fn should_delete(&self, rules: &TrackRules) -> bool {
        match self.status {
            TrackStatus::Confirmed => self.consecutive_misses >= rules.delete_misses,
            TrackStatus::Tentative => {
                let left = rules.confirm_window.saturating_sub(self.age_scans);
                self.age_scans >= rules.confirm_window
                    || self.window_hits(rules) + left < rules.confirm_hits
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R34: TrackRules = TrackRules {
        confirm_hits: 3,
        confirm_window: 4,
        delete_misses: 3,
    };

    #[test]
    fn three_of_four_confirms_on_the_third_hit_within_four_scans() {
        let mut b = TrackBook::new(1, &R34);
        assert_eq!(b.status, TrackStatus::Tentative);
        b.record(false, &R34);
        assert!(!b.should_delete(&R34));
        b.record(true, &R34);
        assert_eq!(b.status, TrackStatus::Confirmed);
        b.record(false, &R34);
        b.record(false, &R34);
        assert!(!b.should_delete(&R34));
        b.record(false, &R34);
        assert!(b.should_delete(&R34));
    }

    #[test]
    fn a_tentative_track_that_cannot_reach_m_is_deleted_and_two_of_n_confirms_at_birth() {
        let mut b = TrackBook::new(1, &R34);
        b.record(false, &R34);
        b.record(false, &R34);
        assert_eq!(b.status, TrackStatus::Tentative);
        assert!(b.should_delete(&R34));
        let r2 = TrackRules {
            confirm_hits: 2,
            ..R34
        };
        assert_eq!(TrackBook::new(2, &r2).status, TrackStatus::Confirmed);
    }
}
