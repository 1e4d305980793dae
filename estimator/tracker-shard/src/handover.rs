//! The ids one shard reports: [`Labeller`] maps its tracker's local track ids to global ids
//! (crate docs, "The scheme", steps 2-4). Per scan, in named stages:
//!
//! 1. [`Labeller::forget_except`]: labels of tracks the tracker ended are dropped;
//! 2. the confirmed tracks in the report zone are the candidates;
//! 3. the neighbours' latest hand-over lists (at most [`HandoverParams::max_age_s`] old), each
//!    track predicted to the scan's time, are paired with the candidates, nearest pairs first,
//!    within [`HandoverParams::gate_m`], each track at most once;
//! 4. a paired candidate without an id adopts its neighbour's; a paired candidate with a larger id
//!    than its neighbour's takes the smaller one (two fresh ids for one vehicle converge); an id
//!    this shard already uses for another track is never taken;
//! 5. an unpaired candidate without an id in the core gets a fresh one, `local * K + I`; one in
//!    the band only stays unreported (the neighbour reports it);
//! 6. the labelled candidates are the report; [`Labeller::handover`] picks from it the list for
//!    the neighbours.

use std::collections::{BTreeMap, HashMap, HashSet};

use crate::layout::Layout;
use crate::Track;

/// How shards pair their tracks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandoverParams {
    /// Largest distance between a track and a neighbour's predicted track of the same vehicle, m.
    pub gate_m: f64,
    /// A neighbour's hand-over list older than this (against the scan's time) is not used, s.
    pub max_age_s: f64,
}

impl HandoverParams {
    /// The gate for detection noise `meas_sigma_m` (`max(2 m, 6 sigma)`: two trackers' estimates
    /// of one vehicle lie well within it, lanes 3.5 m apart rarely) and lists of up to 5 periods.
    pub fn for_radar(meas_sigma_m: f64, period_s: f64) -> Self {
        Self {
            gate_m: (6.0 * meas_sigma_m).max(2.0),
            max_age_s: 5.0 * period_s,
        }
    }
}

/// A neighbour's latest hand-over list.
#[derive(Debug, Clone)]
struct Heard {
    t_s: f64,
    tracks: Vec<Track>,
}

/// The local-to-global id map of one shard and the neighbours' latest hand-over lists.
#[derive(Debug, Clone)]
pub struct Labeller {
    layout: Layout,
    params: HandoverParams,
    /// Local track id -> global id.
    labels: HashMap<u64, u64>,
    /// Global ids in use (the values of `labels`).
    used: HashSet<u64>,
    /// Fresh ids drawn so far (the next is `next_local * K + I`).
    next_local: u64,
    heard: BTreeMap<usize, Heard>,
}

impl Labeller {
    /// A labeller for `layout`.
    pub fn new(layout: Layout, params: HandoverParams) -> Self {
        Self {
            layout,
            params,
            labels: HashMap::new(),
            used: HashSet::new(),
            next_local: 0,
            heard: BTreeMap::new(),
        }
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Forgets every label (a restarted tracker's ids are new) and the neighbours' lists (of the
    /// old stream's times); fresh ids continue, so none is reused.
    pub fn reset(&mut self) {
        self.labels.clear();
        self.used.clear();
        self.heard.clear();
    }

    /// Books shard `from`'s hand-over list of time `t_s`; lists of other shards than the
    /// neighbours, and lists older than the one kept, are ignored.
    pub fn hear(&mut self, from: usize, t_s: f64, tracks: impl IntoIterator<Item = Track>) {
        if !self.layout.is_neighbour(from) || !t_s.is_finite() {
            return;
        }
        if self.heard.get(&from).is_some_and(|h| h.t_s > t_s) {
            return;
        }
        let tracks = tracks
            .into_iter()
            .filter(|t| t.x_m.is_finite() && t.y_m.is_finite())
            .collect();
        self.heard.insert(from, Heard { t_s, tracks });
    }

    /// Stage 1: drops the labels of local ids not in `alive` (the tracker's current tracks).
    pub fn forget_except(&mut self, alive: impl IntoIterator<Item = u64>) {
        let alive: HashSet<u64> = alive.into_iter().collect();
        let used = &mut self.used;
        self.labels.retain(|local, global| {
            let keep = alive.contains(local);
            if !keep {
                used.remove(global);
            }
            keep
        });
    }

    /// Stages 2-6 for the confirmed tracks (local ids) of the scan at `t_s`: the tracks this
    /// shard reports, with their global ids, in the order given.
    pub fn label(&mut self, t_s: f64, confirmed: &[Track]) -> Vec<Track> {
        let candidates: Vec<&Track> = confirmed
            .iter()
            .filter(|t| self.layout.in_report_zone(t.x_m))
            .collect();
        let theirs = self.neighbour_tracks(t_s);
        for (mine, their_id) in self.pairs(&candidates, &theirs) {
            self.take_neighbours_id(mine, their_id);
        }
        for t in &candidates {
            if !self.labels.contains_key(&t.id) && self.layout.in_core(t.x_m) {
                let fresh = self.fresh_id();
                self.set_label(t.id, fresh);
            }
        }
        candidates
            .iter()
            .filter_map(|t| self.labels.get(&t.id).map(|&id| Track { id, ..**t }))
            .collect()
    }

    /// Stage 6: the reported tracks the neighbours need (within the margin of a border).
    pub fn handover<'a>(&'a self, reported: &'a [Track]) -> impl Iterator<Item = &'a Track> + 'a {
        reported
            .iter()
            .filter(|t| self.layout.in_handover_zone(t.x_m))
    }

    /// The neighbours' tracks of fresh enough lists as `(id, x_m, y_m)` at `t_s`.
    fn neighbour_tracks(&self, t_s: f64) -> Vec<(u64, f64, f64)> {
        let fresh = |h: &&Heard| t_s - h.t_s <= self.params.max_age_s && h.t_s <= t_s;
        self.heard
            .values()
            .filter(fresh)
            .flat_map(|h| {
                h.tracks.iter().map(move |t| {
                    let (x, y) = t.predicted(t_s - h.t_s);
                    (t.id, x, y)
                })
            })
            .collect()
    }

    /// Stage 3: (local id, neighbour's id) pairs within the gate, nearest first, each once.
    fn pairs(&self, mine: &[&Track], theirs: &[(u64, f64, f64)]) -> Vec<(u64, u64)> {
        let gate2 = self.params.gate_m * self.params.gate_m;
        let mut close = Vec::new();
        for (i, m) in mine.iter().enumerate() {
            for (j, &(_, x, y)) in theirs.iter().enumerate() {
                let d2 = (m.x_m - x).powi(2) + (m.y_m - y).powi(2);
                if d2 <= gate2 {
                    close.push((d2, i, j));
                }
            }
        }
        close.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut mine_used, mut theirs_used) = (HashSet::new(), HashSet::new());
        let mut out = Vec::new();
        for (_, i, j) in close {
            if mine_used.contains(&i) || theirs_used.contains(&j) {
                continue;
            }
            mine_used.insert(i);
            theirs_used.insert(j);
            out.push((mine[i].id, theirs[j].0));
        }
        out
    }

    /// Stage 4 for one pair.
    fn take_neighbours_id(&mut self, local: u64, theirs: u64) {
        let current = self.labels.get(&local).copied();
        if current == Some(theirs) || self.used.contains(&theirs) {
            return;
        }
        if current.is_none_or(|c| theirs < c) {
            self.set_label(local, theirs);
        }
    }

    fn set_label(&mut self, local: u64, global: u64) {
        if let Some(old) = self.labels.insert(local, global) {
            self.used.remove(&old);
        }
        self.used.insert(global);
    }

    /// A fresh id of this shard's space, never one in use.
    fn fresh_id(&mut self) -> u64 {
        loop {
            let k = self.layout.spec.count as u64;
            let id = self.next_local * k + self.layout.spec.index as u64;
            self.next_local += 1;
            if !self.used.contains(&id) {
                return id;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::ShardSpec;

    fn layout(i: usize) -> Layout {
        Layout::new(ShardSpec::new(i, 2).unwrap(), (0.0, 200.0), 30.0, 3.0).unwrap()
    }

    fn params() -> HandoverParams {
        HandoverParams::for_radar(0.5, 0.1)
    }

    fn track(id: u64, x_m: f64) -> Track {
        Track {
            id,
            x_m,
            y_m: 10.0,
            v_mps: 10.0,
            psi_rad: 0.0,
        }
    }

    #[test]
    fn fresh_ids_are_in_the_shards_space_and_only_in_the_core() {
        let mut l = Labeller::new(layout(1), params());
        let out = l.label(0.0, &[track(1, 150.0), track(2, 98.0), track(3, 50.0)]);
        // 150 is in the core (id 0 * 2 + 1); 98 is in the band with nobody to adopt from; 50 is
        // outside the report zone.
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].x_m, out[0].id), (150.0, 1));
        let out = l.label(0.1, &[track(1, 151.0), track(4, 160.0)]);
        assert_eq!(out.iter().map(|t| t.id).collect::<Vec<_>>(), [1, 3]);
    }

    #[test]
    fn a_neighbours_id_is_adopted_once_and_the_smaller_of_two_fresh_ids_wins() {
        let mut l = Labeller::new(layout(1), params());
        // Shard 0's list of scan 0 holds id 4 at 99 m, moving +x at 10 m/s.
        l.hear(0, 0.0, [track(4, 99.0)]);
        let out = l.label(0.1, &[track(7, 100.1)]);
        assert_eq!(out[0].id, 4, "adopted");
        // A second track near the same place cannot take id 4 again.
        l.hear(0, 0.1, [track(4, 100.0)]);
        let out = l.label(0.1, &[track(7, 100.1), track(8, 101.0)]);
        let ids: Vec<u64> = out.iter().map(|t| t.id).collect();
        assert_eq!(ids[0], 4);
        assert_ne!(ids[1], 4);
        // Two fresh ids for one vehicle: shard 1 gave 5, shard 0 reports 2: 2 wins.
        let mut l = Labeller::new(layout(1), params());
        l.label(0.0, &[track(1, 100.5)]);
        l.label(0.0, &[track(1, 100.5), track(2, 150.0)]);
        l.hear(0, 0.1, [track(0, 101.5)]);
        let out = l.label(0.1, &[track(1, 101.5), track(2, 151.0)]);
        assert_eq!(out[0].id, 0);
        // Stale lists and non-neighbours are not used.
        let mut l = Labeller::new(layout(1), params());
        l.hear(0, 0.0, [track(6, 100.0)]);
        let out = l.label(10.0, &[track(1, 100.5)]);
        assert_eq!(out[0].id, 1);
    }

    #[test]
    fn labels_of_ended_tracks_are_forgotten() {
        let mut l = Labeller::new(layout(0), params());
        assert_eq!(l.label(0.0, &[track(1, 10.0)])[0].id, 0);
        l.forget_except([]);
        assert_eq!(l.label(0.1, &[track(1, 10.0)])[0].id, 2);
        l.hear(1, 50.0, [track(9, 99.0)]);
        l.reset();
        assert_eq!(l.label(0.2, &[track(1, 10.0)])[0].id, 4);
        // After a reset a neighbour's list of an earlier time than the old one's is heard.
        l.hear(1, 0.2, [track(9, 99.0)]);
        assert_eq!(l.label(0.2, &[track(2, 99.5)])[0].id, 9);
        let reported = [track(4, 10.0), track(6, 95.0)];
        let h: Vec<u64> = l.handover(&reported).map(|t| t.id).collect();
        assert_eq!(h, [6]);
    }
}
