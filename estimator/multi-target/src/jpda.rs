//! Joint probabilistic data association: the marginal probability `beta_ij` that detection `j`
//! is track `i`'s target, and `beta_i0` that none is, over every joint association event
//! (each track takes at most one gated detection, each detection at most one track):
//!
//! ```text
//! P(event) ∝ prod over tracks i of  w_i0            if i takes no detection
//!                                   w_ij            if i takes detection j
//! w_ij = P_D N(z_j; z_i, S_i) / lambda,   w_i0 = 1 - P_D P_G
//! ```
//!
//! (Bar-Shalom, Daum and Huang 2009; `lambda` the clutter density per m^2, `P_G` the gate's
//! probability). The gated pairs form a bipartite graph whose connected components (the
//! *clusters*) are independent, so each is solved alone:
//!
//! * **Exact** by depth-first enumeration of the cluster's events, while the enumeration
//!   visits at most `max_nodes` nodes (each a partial event). Each track's weights are first
//!   scaled by their largest, which leaves the marginals unchanged and keeps the products
//!   within `[0, 1]`.
//! * **Fallback** for a cluster too large for that budget: loopy belief propagation on the
//!   association graph (Williams and Lau, "Approximate evaluation of marginal association
//!   probabilities with belief propagation", IEEE TAES 2014), whose messages are
//!
//! ```text
//! mu_ij = w_ij / (w_i0 + sum_{j' != j} w_ij' nu_j'i)      (track to detection)
//! nu_ji = 1 / (1 + sum_{i' != i} mu_i'j)                  (detection to track)
//! beta_ij ∝ w_ij nu_ji,   beta_i0 ∝ w_i0
//! ```
//!
//!   iterated until no message moves by more than 1e-9 (at most [`LBP_MAX_ITERATIONS`]); it
//!   costs linear time in the pairs per iteration and converges on these graphs. The fallback
//!   is counted ([`Marginals::n_approximate`]); its time and memory are bounded whatever the
//!   cluster.

use crate::assign::{by_component, LocalIndex};

/// Nodes of the exact enumeration per cluster before it falls back to belief propagation.
pub const DEFAULT_MAX_NODES: usize = 100_000;

/// Iterations of loopy belief propagation at most.
pub const LBP_MAX_ITERATIONS: usize = 200;

/// A gated pair and its weight `w_ij` (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightedEdge {
    /// Row (track) index.
    pub row: u32,
    /// Column (detection) index.
    pub col: u32,
    /// The weight `w_ij`.
    pub weight: f64,
}

/// The marginal association probabilities of one scan.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Marginals {
    /// `beta_i0` per row.
    pub none: Vec<f64>,
    /// `beta_ij` per edge, in the order of the edges given.
    pub edge: Vec<f64>,
    /// Clusters with at least one pair.
    pub n_clusters: usize,
    /// Clusters solved by belief propagation instead of exactly.
    pub n_approximate: usize,
    /// Rows in the largest cluster.
    pub largest_cluster_rows: usize,
}

/// The marginals of the module docs for `n_rows` tracks with `none_weight[i] = w_i0 > 0` and
/// the gated `edges` (a pair listed twice counts as two choices; edges with a row or column
/// out of range or a weight that is not finite and > 0 get probability 0).
pub fn marginals(
    n_rows: usize,
    n_cols: usize,
    edges: &[WeightedEdge],
    none_weight: &[f64],
    max_nodes: usize,
) -> Marginals {
    assert_eq!(none_weight.len(), n_rows, "one none-weight per row");
    let mut out = Marginals {
        none: vec![1.0; n_rows],
        edge: vec![0.0; edges.len()],
        ..Marginals::default()
    };
    let by_root = by_component(n_rows, n_cols, edges, |e| {
        (e.weight.is_finite() && e.weight > 0.0).then_some((e.row, e.col))
    });
    let (mut rows, mut cols) = (LocalIndex::new(n_rows), LocalIndex::new(n_cols));
    // One cluster's buffers, refilled for every cluster (most clusters are one track and one
    // detection: allocating per cluster cost more than solving it).
    let mut cluster = Cluster::default();
    let mut work = Work::default();
    let mut ids: Vec<u32> = Vec::new();
    for group in by_root.chunk_by(|a, b| a.0 == b.0) {
        ids.clear();
        ids.extend(group.iter().map(|&(_, i)| i));
        cluster.fill(edges, &ids, none_weight, &mut rows, &mut cols);
        out.n_clusters += 1;
        out.largest_cluster_rows = out.largest_cluster_rows.max(cluster.rows.len());
        if !cluster.exact(max_nodes, &mut work) {
            out.n_approximate += 1;
            cluster.belief_propagation(&mut work);
        }
        for (r, &row) in cluster.rows.iter().enumerate() {
            out.none[row as usize] = work.none[r];
        }
        for (k, &e) in cluster.edge_ids.iter().enumerate() {
            out.edge[e as usize] = work.edge[k];
        }
    }
    out
}

/// One cluster in local indices: rows with their scaled none-weight and choices.
#[derive(Default)]
struct Cluster {
    /// Global row of each local row.
    rows: Vec<u32>,
    /// Global edge index of each local edge.
    edge_ids: Vec<u32>,
    /// Scaled `w_i0` per local row.
    none: Vec<f64>,
    /// The choices (local edge, local column, scaled weight), row by row: local row `r`'s are
    /// `choices[choice_start[r]..choice_start[r + 1]]`, in the order of the edges.
    choices: Vec<(usize, usize, f64)>,
    choice_start: Vec<usize>,
    n_cols: usize,
    /// Scratch of [`Cluster::fill`]: each edge's local row, local column and weight, and each
    /// row's next free place in `choices`.
    unsorted: Vec<(usize, usize, f64)>,
    next: Vec<usize>,
}

/// A cluster's marginals in local indices, and the scratch that computes them (reused).
#[derive(Default)]
struct Work {
    none: Vec<f64>,
    edge: Vec<f64>,
    used: Vec<bool>,
    path: Vec<Option<usize>>,
    mu: Vec<f64>,
    nu: Vec<f64>,
    col_of: Vec<usize>,
    col_sum: Vec<f64>,
}

/// `v` cleared and filled with `n` copies of `x` (its allocation kept).
fn refill<T: Clone>(v: &mut Vec<T>, n: usize, x: T) {
    v.clear();
    v.resize(n, x);
}

impl Cluster {
    /// The cluster of edges `ids`; `rows` and `cols` are scratch maps to local indices (left
    /// cleared).
    fn fill(
        &mut self,
        edges: &[WeightedEdge],
        ids: &[u32],
        none_weight: &[f64],
        rows: &mut LocalIndex,
        cols: &mut LocalIndex,
    ) {
        self.unsorted.clear();
        for &i in ids {
            let e = edges[i as usize];
            let r = rows.insert(e.row);
            let c = cols.insert(e.col);
            self.unsorted.push((r, c, e.weight));
        }
        let n_rows = rows.len();
        // Counting sort of the choices by row, each row's in the order of the edges.
        refill(&mut self.choice_start, n_rows + 1, 0);
        for &(r, _, _) in &self.unsorted {
            self.choice_start[r + 1] += 1;
        }
        for r in 0..n_rows {
            self.choice_start[r + 1] += self.choice_start[r];
        }
        self.next.clear();
        self.next.extend_from_slice(&self.choice_start[..n_rows]);
        refill(&mut self.choices, self.unsorted.len(), (0, 0, 0.0));
        for (k, &(r, c, w)) in self.unsorted.iter().enumerate() {
            self.choices[self.next[r]] = (k, c, w);
            self.next[r] += 1;
        }
        self.rows.clear();
        self.rows.extend((0..n_rows).map(|l| rows[l]));
        self.n_cols = cols.len();
        rows.clear();
        cols.clear();
        self.none.clear();
        self.none
            .extend(self.rows.iter().map(|&r| none_weight[r as usize]));
        for r in 0..n_rows {
            let ch = &mut self.choices[self.choice_start[r]..self.choice_start[r + 1]];
            let scale = ch.iter().map(|c| c.2).fold(self.none[r], f64::max);
            self.none[r] /= scale;
            ch.iter_mut().for_each(|c| c.2 /= scale);
        }
        self.edge_ids.clear();
        self.edge_ids.extend_from_slice(ids);
    }

    /// Local row `r`'s choices.
    fn row_choices(&self, r: usize) -> &[(usize, usize, f64)] {
        &self.choices[self.choice_start[r]..self.choice_start[r + 1]]
    }

    /// Exact marginals by enumeration into `work.none` and `work.edge`; false past `max_nodes`
    /// nodes (or without a positive total), `work`'s marginals then unset.
    fn exact(&self, max_nodes: usize, work: &mut Work) -> bool {
        refill(&mut work.used, self.n_cols, false);
        work.path.clear();
        refill(&mut work.none, self.rows.len(), 0.0);
        refill(&mut work.edge, self.edge_ids.len(), 0.0);
        let mut e = Enumeration {
            cluster: self,
            used: &mut work.used,
            path: &mut work.path,
            none: &mut work.none,
            edge: &mut work.edge,
            total: 0.0,
            nodes: 0,
            max_nodes,
        };
        // A total that is not > 0 (0 or NaN) has no normalised marginals.
        if !e.visit(0, 1.0) || e.total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        let t = e.total;
        work.none.iter_mut().for_each(|v| *v /= t);
        work.edge.iter_mut().for_each(|v| *v /= t);
        true
    }

    /// Marginals by loopy belief propagation (module docs) into `work.none` and `work.edge`.
    fn belief_propagation(&self, work: &mut Work) {
        let n_edges = self.edge_ids.len();
        let Work {
            none,
            edge,
            mu,
            nu,
            col_of,
            col_sum,
            ..
        } = work;
        refill(mu, n_edges, 0.0);
        refill(nu, n_edges, 1.0);
        refill(col_of, n_edges, 0);
        for &(k, c, _) in &self.choices {
            col_of[k] = c;
        }
        refill(col_sum, self.n_cols, 0.0);
        let n_rows = self.rows.len();
        for _ in 0..LBP_MAX_ITERATIONS {
            for r in 0..n_rows {
                let ch = self.row_choices(r);
                let s: f64 = self.none[r] + ch.iter().map(|&(k, _, w)| w * nu[k]).sum::<f64>();
                for &(k, _, w) in ch {
                    mu[k] = w / (s - w * nu[k]).max(1e-300);
                }
            }
            col_sum.iter_mut().for_each(|v| *v = 0.0);
            for k in 0..n_edges {
                col_sum[col_of[k]] += mu[k];
            }
            let mut change: f64 = 0.0;
            for k in 0..n_edges {
                let new = 1.0 / (1.0 + col_sum[col_of[k]] - mu[k]);
                change = change.max((new - nu[k]).abs());
                nu[k] = new;
            }
            if change < 1e-9 {
                break;
            }
        }
        none.clear();
        refill(edge, n_edges, 0.0);
        for (r, &w0) in self.none.iter().enumerate() {
            let ch = self.row_choices(r);
            let s: f64 = w0 + ch.iter().map(|&(k, _, w)| w * nu[k]).sum::<f64>();
            none.push(w0 / s);
            for &(k, _, w) in ch {
                edge[k] = w * nu[k] / s;
            }
        }
    }
}

/// The depth-first enumeration of a cluster's joint events.
struct Enumeration<'a> {
    cluster: &'a Cluster,
    used: &'a mut Vec<bool>,
    /// The choice of each row so far: a local edge, or `None`.
    path: &'a mut Vec<Option<usize>>,
    none: &'a mut Vec<f64>,
    edge: &'a mut Vec<f64>,
    total: f64,
    nodes: usize,
    max_nodes: usize,
}

impl Enumeration<'_> {
    /// Extends the event of rows `..r` with weight `w`; false when over budget.
    fn visit(&mut self, r: usize, w: f64) -> bool {
        self.nodes += 1;
        if self.nodes > self.max_nodes {
            return false;
        }
        if r == self.cluster.rows.len() {
            self.total += w;
            for (row, choice) in self.path.iter().enumerate() {
                match choice {
                    Some(k) => self.edge[*k] += w,
                    None => self.none[row] += w,
                }
            }
            return true;
        }
        self.path.push(None);
        if !self.visit(r + 1, w * self.cluster.none[r]) {
            return false;
        }
        let cluster = self.cluster;
        for &(k, c, wk) in cluster.row_choices(r) {
            if self.used[c] {
                continue;
            }
            self.used[c] = true;
            self.path[r] = Some(k);
            let ok = self.visit(r + 1, w * wk);
            self.used[c] = false;
            if !ok {
                return false;
            }
        }
        self.path.pop();
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(row: u32, col: u32, weight: f64) -> WeightedEdge {
        WeightedEdge { row, col, weight }
    }

    #[test]
    fn one_track_is_the_pda_weights() {
        let m = marginals(
            1,
            2,
            &[e(0, 0, 3.0), e(0, 1, 1.0)],
            &[1.0],
            DEFAULT_MAX_NODES,
        );
        assert!((m.none[0] - 0.2).abs() < 1e-12);
        assert!((m.edge[0] - 0.6).abs() < 1e-12 && (m.edge[1] - 0.2).abs() < 1e-12);
        assert_eq!((m.n_clusters, m.n_approximate), (1, 0));
    }

    #[test]
    fn two_tracks_sharing_a_detection_exclude_each_other() {
        // Events: (0,0): w0 w1 = 1; (A,0): 4; (0,A): 2; A cannot be taken by both.
        let m = marginals(
            2,
            1,
            &[e(0, 0, 4.0), e(1, 0, 2.0)],
            &[1.0, 1.0],
            DEFAULT_MAX_NODES,
        );
        assert!((m.edge[0] - 4.0 / 7.0).abs() < 1e-12);
        assert!((m.edge[1] - 2.0 / 7.0).abs() < 1e-12);
        assert!((m.none[0] - 3.0 / 7.0).abs() < 1e-12);
    }

    #[test]
    fn a_budget_of_one_node_falls_back_to_belief_propagation() {
        let edges = [e(0, 0, 4.0), e(1, 0, 2.0)];
        let m = marginals(2, 1, &edges, &[1.0, 1.0], 1);
        assert_eq!(m.n_approximate, 1);
        let sum0 = m.none[0] + m.edge[0];
        assert!((sum0 - 1.0).abs() < 1e-12);
        assert!((m.edge[0] - 4.0 / 7.0).abs() < 0.05, "{m:?}");
    }
}
