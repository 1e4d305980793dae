//! Track-identity metrics over a run: ID switches and fragmentations, as the multi-target
//! tracking literature defines them (CLEAR MOT, Bernardin and Stiefelhagen 2008; MOT16, Milan et
//! al. 2016; counted the way py-motmetrics' `num_switches` and `num_fragmentations` count them).
//!
//! At each scan a truth is *tracked* if the scan's GOSPA assignment ([`crate::gospa()`], pairs
//! within `c`) gives it an estimate, and then it is matched to that estimate's track id. Only
//! scans where the truth is present (has a row) count; scans where it is absent change nothing.
//!
//! * **ID switch**: a truth is matched to track `j` at this scan, and the last scan at which it
//!   was matched (however long ago) it was matched to a different track `j'`.
//! * **Fragmentation**: a truth is tracked at this scan, was present and not tracked at its
//!   previous present scan, and was tracked at some earlier scan: each interruption of a
//!   trajectory's tracking that is later resumed counts once (py-motmetrics counts the same
//!   thing as transitions from tracked to missed between the first and the last tracked scan).
//!
//! The matching is the per-scan optimal one, without CLEAR MOT's rule that keeps last scan's
//! correspondence while it stays within the threshold; with well separated targets the two
//! agree, in crossings the optimal one can count a switch CLEAR MOT would not.

use std::collections::HashMap;

use crate::gospa::{gospa, Gospa, GospaParams};

/// What is remembered about one truth id.
#[derive(Debug, Clone, Copy, Default)]
struct TruthMemory {
    last_track: Option<u64>,
    /// Tracked at its previous present scan.
    tracked_last: bool,
}

/// Accumulates GOSPA, ID switches and fragmentations scan by scan (module docs).
#[derive(Debug, Clone, Default)]
pub struct IdentityMetrics {
    params: GospaParams,
    memory: HashMap<u64, TruthMemory>,
    /// Scans seen.
    pub scans: u64,
    /// ID switches so far.
    pub id_switches: u64,
    /// Fragmentations so far.
    pub fragmentations: u64,
    /// Sums over scans of the GOSPA distance and its parts.
    pub gospa_sum_m: f64,
    /// Sum over scans of the localisation part.
    pub localisation_sum: f64,
    /// Sum over scans of the missed part.
    pub missed_sum: f64,
    /// Sum over scans of the false part.
    pub false_sum: f64,
}

/// One scan's result.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanIdentity {
    /// The scan's GOSPA.
    pub gospa: Gospa,
    /// ID switches at this scan.
    pub id_switches: u64,
    /// Fragmentations at this scan.
    pub fragmentations: u64,
}

impl IdentityMetrics {
    /// No scan yet; GOSPA with `params`.
    pub fn new(params: GospaParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// Adds one scan: `truth` as (truth id, position), `tracks` as (track id, position). Ids are
    /// expected unique within a scan.
    pub fn add_scan(
        &mut self,
        truth: &[(u64, [f64; 2])],
        tracks: &[(u64, [f64; 2])],
    ) -> ScanIdentity {
        let tp: Vec<[f64; 2]> = truth.iter().map(|t| t.1).collect();
        let ep: Vec<[f64; 2]> = tracks.iter().map(|t| t.1).collect();
        let g = gospa(&tp, &ep, &self.params);
        let mut matched: Vec<Option<u64>> = vec![None; truth.len()];
        for &(i, j) in &g.pairs {
            matched[i] = Some(tracks[j].0);
        }
        let (mut sw, mut fr) = (0, 0);
        for (i, &(id, _)) in truth.iter().enumerate() {
            let m = self.memory.entry(id).or_default();
            match matched[i] {
                Some(track) => {
                    if let Some(prev) = m.last_track {
                        if prev != track {
                            sw += 1;
                        }
                        if !m.tracked_last {
                            fr += 1;
                        }
                    }
                    m.last_track = Some(track);
                    m.tracked_last = true;
                }
                None => m.tracked_last = false,
            }
        }
        self.scans += 1;
        self.id_switches += sw;
        self.fragmentations += fr;
        self.gospa_sum_m += g.distance_m;
        self.localisation_sum += g.localisation;
        self.missed_sum += g.missed;
        self.false_sum += g.false_;
        ScanIdentity {
            gospa: g,
            id_switches: sw,
            fragmentations: fr,
        }
    }

    /// Mean GOSPA distance per scan.
    pub fn mean_gospa_m(&self) -> f64 {
        if self.scans == 0 {
            0.0
        } else {
            self.gospa_sum_m / self.scans as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_switches_and_fragmentations() {
        let mut m = IdentityMetrics::new(GospaParams::default());
        let at = |x: f64| [x, 0.0];
        // Scan 0: truth 1 tracked by track 10.
        let s = m.add_scan(&[(1, at(0.0))], &[(10, at(0.5))]);
        assert_eq!((s.id_switches, s.fragmentations), (0, 0));
        // Scan 1: lost (no estimate).
        m.add_scan(&[(1, at(1.0))], &[]);
        // Scan 2: absent from the truth: nothing changes.
        m.add_scan(&[], &[(10, at(50.0))]);
        // Scan 3: tracked again, by track 11: one switch and one fragmentation.
        let s = m.add_scan(&[(1, at(3.0))], &[(11, at(3.2))]);
        assert_eq!((s.id_switches, s.fragmentations), (1, 1));
        // Scan 4: still 11: nothing.
        let s = m.add_scan(&[(1, at(4.0))], &[(11, at(4.1))]);
        assert_eq!((s.id_switches, s.fragmentations), (0, 0));
        // Scan 5: switched to 12 without a gap: a switch, no fragmentation.
        let s = m.add_scan(&[(1, at(5.0))], &[(12, at(5.1))]);
        assert_eq!((s.id_switches, s.fragmentations), (1, 0));
        assert_eq!((m.id_switches, m.fragmentations, m.scans), (2, 1, 6));
        // A truth first seen untracked, then tracked: neither.
        m.add_scan(&[(2, at(100.0))], &[]);
        let s = m.add_scan(&[(2, at(100.0))], &[(20, at(100.0))]);
        assert_eq!((s.id_switches, s.fragmentations), (0, 0));
    }
}
