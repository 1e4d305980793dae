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
//!
//! With [`ScoreRules`] (what [`crate::TrackerConfig::for_radar`] sets) the tracker confirms and
//! drops tentative tracks by a **track score** instead of M of N (Blackman and Popoli 1999,
//! section 6.2; the sequential probability ratio test of Wald): the log-likelihood ratio `L` of
//! "a target" against "clutter" over the track's detections,
//!
//! ```text
//! at birth (two-point start): L = ln(P_D / (rho * pi r^2))
//! a hit with innovation nu:   L += ln(P_D * N(nu; 0, S) / rho)
//! a miss:                     L += ln(1 - P_D)
//! ```
//!
//! `rho` the clutter density per m^2 (the radar's clutter per scan over the area the
//! detections come from, [`Extent`]), `r` the two-point start's radius (the new target's
//! second detection is taken as uniform over that disk; the first detection's likelihoods
//! are taken as equal, no birth density being known). The track is confirmed when
//! `L >= ln((1 - beta) / alpha)` and it has at least `M` hits, and dropped when
//! `L <= ln(beta / (1 - alpha))` or it has been tentative for `max_tentative_scans`, `alpha`
//! the accepted probability of confirming a clutter track and `beta` of dropping a target.
//! A clutter pair confirmed by a third clutter hit under M of N now needs detections that
//! fit a target better than the clutter density explains; with sparse clutter a target
//! still confirms on its third hit.

/// Confirmed or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackStatus {
    /// Not yet confirmed: not reported as a target.
    Tentative,
    /// Confirmed: a target.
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

/// Smallest clutter density used by the score, per m^2 (no clutter: the score is large and
/// only the `M` hits and the drop rule decide).
pub const MIN_CLUTTER_DENSITY_PER_M2: f64 = 1e-12;

/// The track-score rules (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreRules {
    /// Probability that a target in view is detected in a scan.
    pub p_detect: f64,
    /// Mean false detections per scan (spread over the [`Extent`]).
    pub clutter_per_scan: f64,
    /// Accepted probability that a clutter track is confirmed (alpha).
    pub false_confirm_prob: f64,
    /// Accepted probability that a target's tentative track is dropped (beta).
    pub real_drop_prob: f64,
    /// A track still tentative after this many scans is dropped.
    pub max_tentative_scans: u32,
}

impl ScoreRules {
    /// `ln((1 - beta) / alpha)`.
    pub fn confirm_threshold(&self) -> f64 {
        ((1.0 - self.real_drop_prob) / self.false_confirm_prob).ln()
    }

    /// `ln(beta / (1 - alpha))`.
    pub fn drop_threshold(&self) -> f64 {
        (self.real_drop_prob / (1.0 - self.false_confirm_prob)).ln()
    }

    /// The clutter density per m^2 over `area_m2`, at least [`MIN_CLUTTER_DENSITY_PER_M2`].
    pub fn clutter_density(&self, area_m2: f64) -> f64 {
        let d = self.clutter_per_scan / area_m2;
        if d.is_finite() {
            d.max(MIN_CLUTTER_DENSITY_PER_M2)
        } else {
            MIN_CLUTTER_DENSITY_PER_M2
        }
    }

    /// The score of a two-point start whose second detection was searched for within
    /// `radius_m`.
    pub fn birth_score(&self, density_per_m2: f64, radius_m: f64) -> f64 {
        let area = std::f64::consts::PI * radius_m * radius_m;
        (self.p_detect / (density_per_m2 * area)).ln()
    }

    /// The increment of a hit whose log-likelihood under the track is `log_likelihood`
    /// (`ln N(nu; 0, S)`, per m^2).
    pub fn hit_increment(&self, density_per_m2: f64, log_likelihood: f64) -> f64 {
        self.p_detect.ln() + log_likelihood - density_per_m2.ln()
    }

    /// The increment of a miss, `ln(1 - P_D)` (at least `ln 1e-12`).
    pub fn miss_increment(&self) -> f64 {
        (1.0 - self.p_detect).max(1e-12).ln()
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let p = |v: f64| v > 0.0 && v < 1.0;
        if !(self.p_detect > 0.0 && self.p_detect <= 1.0) {
            return Err(format!("p_detect must be in (0, 1], got {}", self.p_detect));
        }
        if !(self.clutter_per_scan.is_finite() && self.clutter_per_scan >= 0.0) {
            return Err(format!(
                "clutter_per_scan must be finite and >= 0, got {}",
                self.clutter_per_scan
            ));
        }
        if !p(self.false_confirm_prob) || !p(self.real_drop_prob) {
            return Err(format!(
                "false_confirm_prob and real_drop_prob must be in (0, 1), got {} and {}",
                self.false_confirm_prob, self.real_drop_prob
            ));
        }
        if self.false_confirm_prob + self.real_drop_prob >= 1.0 {
            return Err("false_confirm_prob + real_drop_prob must be < 1".into());
        }
        if self.max_tentative_scans < 3 {
            return Err(format!(
                "max_tentative_scans must be >= 3, got {}",
                self.max_tentative_scans
            ));
        }
        Ok(())
    }
}

/// The region the detections come from, learned from them: the bounding box of every finite
/// detection so far, and for each of its four sides the scan at which it last grew by more
/// than `settle_m` (from where it stood then).
///
/// With clutter the box is the field of view within a few scans; without, it is where the
/// targets have been seen. A side is **settled** once it has not grown by more than
/// `settle_m` for `settle_scans` scans: a target leaving across a settled side is leaving
/// the radar's view, while one moving the box's edge outwards scan after scan is exploring a
/// part of the view not seen yet (the tracker deletes only the first,
/// [`crate::TrackerConfig::exit_deletion`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Extent {
    lo: [f64; 2],
    hi: [f64; 2],
    anchor_lo: [f64; 2],
    anchor_hi: [f64; 2],
    moved_lo: [u64; 2],
    moved_hi: [u64; 2],
    scans: u64,
    settle_m: f64,
    settle_scans: u64,
}

impl Extent {
    /// An empty extent.
    pub fn new(settle_m: f64, settle_scans: u32) -> Self {
        Self {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            anchor_lo: [f64::INFINITY; 2],
            anchor_hi: [f64::NEG_INFINITY; 2],
            moved_lo: [0; 2],
            moved_hi: [0; 2],
            scans: 0,
            settle_m,
            settle_scans: u64::from(settle_scans),
        }
    }

    /// Adds one scan's detections (non-finite ones are ignored).
    pub fn add_scan(&mut self, points: impl IntoIterator<Item = (f64, f64)>) {
        self.scans += 1;
        for (x, y) in points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            for (a, v) in [x, y].into_iter().enumerate() {
                if v < self.lo[a] {
                    self.lo[a] = v;
                    if self.anchor_lo[a].is_infinite() || self.anchor_lo[a] - v > self.settle_m {
                        self.anchor_lo[a] = v;
                        self.moved_lo[a] = self.scans;
                    }
                }
                if v > self.hi[a] {
                    self.hi[a] = v;
                    if self.anchor_hi[a].is_infinite() || v - self.anchor_hi[a] > self.settle_m {
                        self.anchor_hi[a] = v;
                        self.moved_hi[a] = self.scans;
                    }
                }
            }
        }
    }

    /// The box's area, m^2 (0 while empty).
    pub fn area_m2(&self) -> f64 {
        let (w, h) = (self.hi[0] - self.lo[0], self.hi[1] - self.lo[1]);
        if w.is_finite() && h.is_finite() {
            w.max(0.0) * h.max(0.0)
        } else {
            0.0
        }
    }

    /// Whether `(x, y)` lies beyond a settled side by more than `(margin_x, margin_y)`.
    pub fn beyond_settled_side(&self, x: f64, y: f64, margin: [f64; 2]) -> bool {
        let settled = |moved: u64| self.scans >= moved + self.settle_scans;
        [x, y].into_iter().enumerate().any(|(a, v)| {
            (v < self.lo[a] - margin[a] && settled(self.moved_lo[a]))
                || (v > self.hi[a] + margin[a] && settled(self.moved_hi[a]))
        })
    }
}

/// One track's bookkeeping (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrackBook {
    /// The track's id (from 1, never reused).
    pub id: u64,
    /// Tentative or confirmed.
    pub status: TrackStatus,
    /// Bit 0 = the last scan, set for a hit.
    history: u64,
    /// Scans since birth, counting the two of the two-point start.
    pub age_scans: u32,
    /// Total hits.
    pub hits: u32,
    /// Misses since the last hit.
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
        self.record_scan(hit);
        self.check_confirm(rules);
    }

    /// Records one scan's outcome without the M-of-N confirmation (the track score decides,
    /// [`ScoreRules`]).
    pub fn record_scan(&mut self, hit: bool) {
        self.history = (self.history << 1) | u64::from(hit);
        self.age_scans = self.age_scans.saturating_add(1);
        if hit {
            self.hits += 1;
            self.consecutive_misses = 0;
        } else {
            self.consecutive_misses += 1;
        }
    }

    /// Confirms a tentative track (for good).
    pub fn confirm(&mut self) {
        self.status = TrackStatus::Confirmed;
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

#[cfg(test)]
mod score_tests {
    use super::*;

    const SCORE: ScoreRules = ScoreRules {
        p_detect: 0.95,
        clutter_per_scan: 20.0,
        false_confirm_prob: 1e-3,
        real_drop_prob: 1e-3,
        max_tentative_scans: 8,
    };

    #[test]
    fn thresholds_and_increments_follow_the_likelihood_ratio() {
        assert!((SCORE.confirm_threshold() - (0.999f64 / 1e-3).ln()).abs() < 1e-12);
        assert!((SCORE.drop_threshold() - (1e-3f64 / 0.999).ln()).abs() < 1e-12);
        assert!((SCORE.miss_increment() - 0.05f64.ln()).abs() < 1e-12);
        // 20 clutter over 1000 m x 20 m: 1e-3 per m^2.
        let rho = SCORE.clutter_density(20_000.0);
        assert!((rho - 1e-3).abs() < 1e-15);
        // A detection whose likelihood equals the clutter density (per P_D) adds nothing.
        assert!(SCORE.hit_increment(rho, (rho / 0.95).ln()).abs() < 1e-12);
        // No clutter or no area: the floor, never infinite.
        let none = ScoreRules {
            clutter_per_scan: 0.0,
            ..SCORE
        };
        assert_eq!(none.clutter_density(0.0), MIN_CLUTTER_DENSITY_PER_M2);
        assert_eq!(SCORE.clutter_density(0.0), MIN_CLUTTER_DENSITY_PER_M2);
        assert!(none.birth_score(none.clutter_density(1e4), 7.0) > SCORE.confirm_threshold());
        // Dense clutter: a two-point start is barely evidence (the disk holds ~0.15 clutter).
        let b = SCORE.birth_score(rho, 7.0);
        assert!(b > 0.0 && b < 2.0, "{b}");
        assert!(SCORE.validate().is_ok());
        for bad in [
            ScoreRules {
                p_detect: 0.0,
                ..SCORE
            },
            ScoreRules {
                false_confirm_prob: 1.0,
                ..SCORE
            },
            ScoreRules {
                clutter_per_scan: f64::NAN,
                ..SCORE
            },
            ScoreRules {
                max_tentative_scans: 2,
                ..SCORE
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn extent_sides_settle_only_when_they_stop_growing() {
        let mut e = Extent::new(1.5, 3);
        assert_eq!(e.area_m2(), 0.0);
        assert!(!e.beyond_settled_side(1e9, 0.0, [0.0; 2]));
        e.add_scan([(0.0, 0.0), (100.0, 20.0)]);
        assert_eq!(e.area_m2(), 2000.0);
        // Not settled yet: 1 scan since the sides were set.
        assert!(!e.beyond_settled_side(110.0, 10.0, [1.0, 1.0]));
        e.add_scan([(50.0, 10.0)]);
        e.add_scan([(100.5, 10.0)]); // within settle_m: no move
        assert!(!e.beyond_settled_side(110.0, 10.0, [1.0, 1.0]));
        e.add_scan([]);
        // 3 scans without growth: settled; beyond by more than the margin only.
        assert!(e.beyond_settled_side(110.0, 10.0, [1.0, 1.0]));
        assert!(!e.beyond_settled_side(101.0, 10.0, [1.0, 1.0]));
        assert!(e.beyond_settled_side(50.0, -1.5, [1.0, 1.0]));
        // A side pushed outwards (an exploring target) is unsettled again.
        e.add_scan([(103.0, 10.0)]);
        assert!(!e.beyond_settled_side(110.0, 10.0, [1.0, 1.0]));
        assert!(e.beyond_settled_side(50.0, 25.0, [1.0, 1.0]));
    }

    #[test]
    fn record_scan_leaves_confirmation_to_the_caller() {
        let rules = TrackRules {
            confirm_hits: 3,
            confirm_window: 4,
            delete_misses: 3,
        };
        let mut b = TrackBook::new(1, &rules);
        b.record_scan(true);
        b.record_scan(true);
        assert_eq!(
            (b.status, b.hits, b.age_scans),
            (TrackStatus::Tentative, 4, 4)
        );
        b.confirm();
        assert_eq!(b.status, TrackStatus::Confirmed);
    }
}
