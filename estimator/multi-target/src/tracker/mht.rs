//! The multi-hypothesis association ([`super::Association::Mht`]): a hypothesis-oriented MHT over the
//! clusters of confirmed tracks, with N-scan pruning at N = 1.
//!
//! The cost of a hypothesis is its negative log-likelihood ratio against "every detection is
//! clutter": a track taking detection `z` costs `-ln(P_D N(z; z_pred, S) / rho)` (rho the
//! clutter density), a track missed costs `-ln(1 - P_D P_G)`. Costs of successive scans add.
//!
//! At a scan:
//! 1. **Rank** ([`rank_clusters`]): each connected cluster of gated confirmed tracks and
//!    detections gets its [`MAX_HYPOTHESES`] best assignments (`kbest`, Murty's
//!    algorithm), pruned to those at least [`PRUNE_RATIO`] as likely as the best. The best is
//!    applied at once, like GNN's assignment. A cluster with alternatives left is *open*: its
//!    tracks before the update and its alternatives are kept for one scan ([`Family`]).
//!    Clusters of more than [`MAX_CLUSTER_ROWS`] tracks are decided at once (counted).
//! 2. **Revisit** (next scan, after the prediction): each open family's alternatives are
//!    replayed from the kept tracks and predicted to the new scan, and each hypothesis is
//!    scored by its own cost plus the best assignment cost of its tracks against the new scan's
//!    detections. When an alternative wins, its tracks replace the family's tracks (counted):
//!    the decision of the last scan is revised with one scan of hindsight, before the new
//!    scan is associated. Then the alternatives are dropped (N = 1).
//!
//! A family is dropped unrevised when one of its tracks was deleted since, or when a filter
//! cannot fork ([`TrackFilter::fork`]: the project's estimators; the traffic IMM forks). The
//! detections an alternative frees or takes were already left to initiation under the applied
//! hypothesis; a track born from one of them lives on as a tentative track.

use super::{Detection, GateConfig, Prediction, ScoreRules, Slot, TrackFilter};
use std::collections::HashMap;

use crate::assign::{self, by_component, Edge, LocalIndex};
use crate::gate::gated_pairs;
use crate::kbest::{self, Ranked};

/// Hypotheses ranked per cluster.
pub const MAX_HYPOTHESES: usize = 8;

/// An alternative less likely than this fraction of its cluster's best is pruned.
pub const PRUNE_RATIO: f64 = 1e-3;

/// Clusters with more confirmed tracks than this are decided at once by their best assignment.
pub const MAX_CLUSTER_ROWS: usize = 10;

/// The pairs' costs (module docs) from the gated pairs of `preds` and `dets`.
pub(super) fn pair_costs(
    edges: &[Edge],
    preds: &[Prediction],
    dets: &[Detection],
    sc: &ScoreRules,
    density: f64,
    gate: &GateConfig,
) -> Vec<Edge> {
    edges
        .iter()
        .map(|e| Edge {
            cost: -sc.p_detect.ln()
                - super::log_likelihood_ratio(
                    &preds[e.row as usize],
                    &dets[e.col as usize],
                    density,
                    gate,
                ),
            ..*e
        })
        .collect()
}

/// The cost of a missed track (module docs).
pub(super) fn miss_cost(sc: &ScoreRules, gate: &GateConfig) -> f64 {
    -super::miss_probability(sc, gate).ln()
}

/// A cluster with alternatives: its rows and columns (in the ranked problem's indices, then the
/// tracker's by [`OpenCluster::into_global`]) and its hypotheses, best first, in local indices.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct OpenCluster {
    pub rows: Vec<usize>,
    pub cols: Vec<u32>,
    pub hyps: Vec<Ranked>,
}

impl OpenCluster {
    /// The cluster with `rows` and `cols` mapped through the tracker's track and detection
    /// indices.
    pub fn into_global(self, rows: &[usize], cols: &[u32]) -> Self {
        Self {
            rows: self.rows.iter().map(|&r| rows[r]).collect(),
            cols: self.cols.iter().map(|&c| cols[c as usize]).collect(),
            hyps: self.hyps,
        }
    }
}

/// The ranked clusters of a scan.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct RankedScan {
    /// The best hypothesis of every cluster: the column of each row, if any.
    pub best: Vec<Option<u32>>,
    pub open: Vec<OpenCluster>,
    pub n_clusters: usize,
    pub n_too_large: usize,
    pub largest_cluster_rows: usize,
}

/// Step 1 of the module docs over the pairs `costs` of `n_rows` tracks and `n_cols`
/// detections.
pub(super) fn rank_clusters(
    n_rows: usize,
    n_cols: usize,
    costs: &[Edge],
    miss: &[f64],
) -> RankedScan {
    let mut out = RankedScan {
        best: vec![None; n_rows],
        ..RankedScan::default()
    };
    let by_root = by_component(n_rows, n_cols, costs, |e| {
        e.cost.is_finite().then_some((e.row, e.col))
    });
    let (mut rows, mut cols) = (LocalIndex::new(n_rows), LocalIndex::new(n_cols));
    let mut local: Vec<Edge> = Vec::new();
    for run in by_root.chunk_by(|a, b| a.0 == b.0) {
        rows.clear();
        cols.clear();
        local.clear();
        for &(_, i) in run {
            let e = costs[i as usize];
            let (r, c) = (rows.insert(e.row), cols.insert(e.col));
            local.push(Edge {
                row: r as u32,
                col: c as u32,
                cost: e.cost,
            });
        }
        let local_miss: Vec<f64> = (0..rows.len()).map(|r| miss[rows[r] as usize]).collect();
        out.n_clusters += 1;
        out.largest_cluster_rows = out.largest_cluster_rows.max(rows.len());
        let k = if rows.len() > MAX_CLUSTER_ROWS {
            out.n_too_large += 1;
            1
        } else {
            MAX_HYPOTHESES
        };
        let mut hyps = kbest::k_best(rows.len(), cols.len(), &local, &local_miss, k);
        let Some(best_cost) = hyps.first().map(|h| h.cost) else {
            continue;
        };
        for (r, c) in hyps[0].row_to_col.iter().enumerate() {
            out.best[rows[r] as usize] = c.map(|c| cols[c as usize]);
        }
        hyps.retain(|h| h.cost - best_cost <= -PRUNE_RATIO.ln());
        if hyps.len() > 1 {
            out.open.push(OpenCluster {
                rows: (0..rows.len()).map(|r| rows[r] as usize).collect(),
                cols: (0..cols.len()).map(|c| cols[c]).collect(),
                hyps,
            });
        }
    }
    out
}

/// An open cluster kept for one scan (module docs): its tracks before the update of the scan
/// at `t_s`, that scan's detections of the cluster, and the hypotheses (the first applied).
#[derive(Clone)]
pub(super) struct Family<F> {
    t_s: f64,
    ids: Vec<u64>,
    before: Vec<Slot<F>>,
    dets: Vec<Detection>,
    hyps: Vec<Ranked>,
}

/// The families of `open` (tracks forked from `tracks`, detections from `dets`), leaving out
/// those with a track whose filter cannot fork.
pub(super) fn families<F: TrackFilter>(
    t_s: f64,
    open: &[OpenCluster],
    tracks: &[Slot<F>],
    dets: &[Detection],
) -> Vec<Family<F>> {
    open.iter()
        .filter_map(|c| {
            let before: Option<Vec<Slot<F>>> = c.rows.iter().map(|&i| tracks[i].fork()).collect();
            Some(Family {
                t_s,
                ids: c.rows.iter().map(|&i| tracks[i].book.id).collect(),
                before: before?,
                dets: c.cols.iter().map(|&j| dets[j as usize]).collect(),
                hyps: c.hyps.clone(),
            })
        })
        .collect()
}

/// What a revisit needs of the new scan.
pub(super) struct Hindsight<'a> {
    pub t_s: f64,
    pub dets: &'a [Detection],
    pub score: &'a ScoreRules,
    pub density: f64,
    pub gate: &'a GateConfig,
    pub rules: super::TrackRules,
    /// The detection noise the tracks take now (`meas_noise`).
    pub meas_sigma_m: f64,
}

impl Hindsight<'_> {
    /// The best assignment cost of tracks predicted at `preds` against the new scan.
    fn cost_ahead(&self, preds: &[Prediction]) -> f64 {
        let edges = gated_pairs(preds, self.dets, self.gate, 1);
        let costs = pair_costs(
            &edges,
            preds,
            self.dets,
            self.score,
            self.density,
            self.gate,
        );
        let miss = vec![miss_cost(self.score, self.gate); preds.len()];
        assign::solve(preds.len(), self.dets.len(), &costs, &miss).total_cost
    }

    /// Step 2 of the module docs for one family over the current `tracks` (`by_id`: each
    /// track's index by its id): whether an alternative replaced the family's tracks.
    pub fn revisit<F: TrackFilter>(
        &self,
        family: Family<F>,
        by_id: &HashMap<u64, usize>,
        tracks: &mut [Slot<F>],
    ) -> bool {
        let Some(index) = family
            .ids
            .iter()
            .map(|id| by_id.get(id).copied())
            .collect::<Option<Vec<usize>>>()
        else {
            return false;
        };
        let current: Vec<Prediction> = index.iter().map(|&i| tracks[i].pred).collect();
        let mut best = (family.hyps[0].cost + self.cost_ahead(&current), None);
        for h in &family.hyps[1..] {
            let Some(alt) = self.replay(&family, h) else {
                continue;
            };
            let preds: Vec<Prediction> = alt.iter().map(|s| s.pred).collect();
            let total = h.cost + self.cost_ahead(&preds);
            if total < best.0 {
                best = (total, Some(alt));
            }
        }
        let Some(alt) = best.1 else {
            return false;
        };
        for (i, s) in index.into_iter().zip(alt) {
            tracks[i] = s;
        }
        true
    }

    /// The family's kept tracks updated with hypothesis `h` at its scan and predicted to the
    /// new one.
    fn replay<F: TrackFilter>(&self, family: &Family<F>, h: &Ranked) -> Option<Vec<Slot<F>>> {
        let scan = super::ScanContext {
            t_s: family.t_s,
            dets: &family.dets,
            density: Some(self.density),
            rules: self.rules,
            score: Some(*self.score),
            gate: *self.gate,
        };
        family
            .before
            .iter()
            .zip(&h.row_to_col)
            .map(|(s, c)| {
                let mut s = s.fork()?;
                s.apply(&super::Outcome::Hard(*c), &scan);
                s.filter.set_meas_sigma(self.meas_sigma_m);
                s.pred = s.filter.predict(self.t_s);
                Some(s)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(row: u32, col: u32, cost: f64) -> Edge {
        Edge { row, col, cost }
    }

    #[test]
    fn a_clear_cluster_is_decided_and_an_ambiguous_one_stays_open() {
        // Rows 0-1 with columns 0-1: two near-equal assignments. Row 2 with column 2 alone:
        // taking it is far likelier than missing it.
        let costs = [
            edge(0, 0, -5.0),
            edge(0, 1, -4.9),
            edge(1, 0, -4.9),
            edge(1, 1, -5.0),
            edge(2, 2, -9.0),
        ];
        let r = rank_clusters(3, 3, &costs, &[2.3; 3]);
        assert_eq!(r.best, vec![Some(0), Some(1), Some(2)]);
        assert_eq!(r.n_clusters, 2);
        assert_eq!(r.open.len(), 1);
        let open = &r.open[0];
        assert_eq!(open.rows, vec![0, 1]);
        // The swap is second; the hypotheses with a miss (cost -5 + 2.3 = -2.7 against -10)
        // are less likely than PRUNE_RATIO of the best and pruned.
        assert_eq!(open.hyps.len(), 2);
        assert_eq!(open.hyps[1].row_to_col, vec![Some(1), Some(0)]);
    }
}
