//! Optimal sparse assignment: rows (tracks, truths) to columns (detections, estimates) through
//! the allowed pairs only (the gated ones), each row at most one column and each column at most
//! one row, minimising
//!
//! ```text
//! sum over assigned pairs (r, c) of cost(r, c)  +  sum over unassigned rows r of miss_cost(r)
//! ```
//!
//! (unassigned columns cost nothing; a caller with a column cost adds it to the pairs' costs
//! with the opposite sign, see [`crate::gospa()`]). A pair that is not listed can never be chosen.
//!
//! The allowed pairs form a bipartite graph; its connected components are independent
//! problems, found by union-find and solved one by one, so the cost grows with the sizes of the
//! components, not with rows x columns. A component with one row is solved by a scan of its
//! pairs; a larger one by Kuhn-Munkres (`pathfinding::kuhn_munkres::kuhn_munkres_min`, O(n^3))
//! on the `R x (C + R)` matrix with one dummy column per row:
//!
//! ```text
//! M[r][c]     = cost(r, c) - miss_cost(r)   for an allowed pair, BIG otherwise
//! M[r][C + r] = 0                           (r unassigned), BIG for the other dummies
//! ```
//!
//! which always has a finite perfect matching (every row to its dummy), so BIG is never chosen
//! and the minimum of the sum over M is the minimum above minus the sum of miss costs.
//! Kuhn-Munkres needs an exactly ordered type, so the matrix is scaled to `i64` with a
//! per-component scale that keeps every finite total below BIG / 4: costs are resolved to about
//! 1e-12 of the component's largest cost for components of tens of rows (1e-9 at a thousand),
//! far below any meaningful cost difference.

use pathfinding::kuhn_munkres::kuhn_munkres_min;
use pathfinding::matrix::Matrix;

/// An allowed pair and its cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Row (track) index.
    pub row: u32,
    /// Column (detection) index.
    pub col: u32,
    /// Cost of assigning the column to the row.
    pub cost: f64,
}

/// The optimal assignment: `row_to_col[r]` is the column of row `r`, if any.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Assignment {
    /// The column of each row, `None` for a row left unassigned.
    pub row_to_col: Vec<Option<u32>>,
    /// The minimised objective (module docs).
    pub total_cost: f64,
    /// Number of connected components with at least one pair.
    pub n_components: usize,
    /// Rows in the largest component.
    pub largest_component_rows: usize,
}

impl Assignment {
    /// `col_to_row[c]`, the row of column `c`, if any.
    pub fn col_to_row(&self, n_cols: usize) -> Vec<Option<u32>> {
        let mut out = vec![None; n_cols];
        for (r, c) in self.row_to_col.iter().enumerate() {
            if let Some(c) = c {
                out[*c as usize] = Some(r as u32);
            }
        }
        out
    }
}

/// Union-find over `n` nodes (path halving, union by size).
pub(crate) struct Dsu {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl Dsu {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    pub(crate) fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[x as usize];
            self.parent[x as usize] = self.parent[p as usize];
            x = self.parent[x as usize];
        }
        x
    }

    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a as usize] < self.size[b as usize] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b as usize] = a;
        self.size[a as usize] += self.size[b as usize];
    }
}

/// Solves the problem of the module docs. Edges with a row `>= n_rows`, a column `>= n_cols`
/// or a non-finite cost are ignored; `miss_cost` has one finite entry per row; duplicate
/// pairs keep the cheaper cost.
pub fn solve(n_rows: usize, n_cols: usize, edges: &[Edge], miss_cost: &[f64]) -> Assignment {
    assert_eq!(miss_cost.len(), n_rows, "one miss cost per row");
    let mut out = Assignment {
        row_to_col: vec![None; n_rows],
        total_cost: miss_cost.iter().sum(),
        n_components: 0,
        largest_component_rows: 0,
    };
    let by_root = by_component(n_rows, n_cols, edges, |e| {
        e.cost.is_finite().then_some((e.row, e.col))
    });
    let mut start = 0;
    let mut local = Component::new(n_rows, n_cols);
    while start < by_root.len() {
        let root = by_root[start].0;
        let mut end = start;
        while end < by_root.len() && by_root[end].0 == root {
            end += 1;
        }
        local.clear();
        for &(_, i) in &by_root[start..end] {
            local.push(edges[i as usize]);
        }
        out.n_components += 1;
        out.largest_component_rows = out.largest_component_rows.max(local.rows.len());
        local.solve(miss_cost, &mut out);
        start = end;
    }
    out
}

/// The edges of a bipartite graph (rows `0..n_rows`, columns `0..n_cols`) grouped by connected
/// component: `(component root, edge index)` sorted by root, so each component's edges are one
/// run. `pair` gives an edge's (row, column), or `None` to leave it out; pairs out of range are
/// left out too.
pub(crate) fn by_component<E>(
    n_rows: usize,
    n_cols: usize,
    edges: &[E],
    pair: impl Fn(&E) -> Option<(u32, u32)>,
) -> Vec<(u32, u32)> {
    let valid = |e: &E| pair(e).filter(|&(r, c)| (r as usize) < n_rows && (c as usize) < n_cols);
    // Nodes: rows 0..n_rows, columns n_rows..n_rows + n_cols.
    let mut dsu = Dsu::new(n_rows + n_cols);
    for (r, c) in edges.iter().filter_map(valid) {
        dsu.union(r, n_rows as u32 + c);
    }
    let mut by_root: Vec<(u32, u32)> = edges
        .iter()
        .enumerate()
        .filter_map(|(i, e)| valid(e).map(|(r, _)| (dsu.find(r), i as u32)))
        .collect();
    by_root.sort_unstable();
    by_root
}

/// Global indices (rows or columns) in the order first seen, and the map back to those local
/// indices; cleared in the time of its length, so it is reused between components.
pub(crate) struct LocalIndex {
    global: Vec<u32>,
    /// Global index -> local index (`u32::MAX`: not seen).
    local: Vec<u32>,
}

impl LocalIndex {
    pub(crate) fn new(n_global: usize) -> Self {
        Self {
            global: Vec::new(),
            local: vec![u32::MAX; n_global],
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.global.len()
    }

    pub(crate) fn clear(&mut self) {
        for &g in &self.global {
            self.local[g as usize] = u32::MAX;
        }
        self.global.clear();
    }

    /// The local index of `g`, the next one when `g` is new.
    pub(crate) fn insert(&mut self, g: u32) -> usize {
        match self.local[g as usize] {
            u32::MAX => {
                self.local[g as usize] = self.global.len() as u32;
                self.global.push(g);
                self.global.len() - 1
            }
            l => l as usize,
        }
    }
}

impl std::ops::Index<usize> for LocalIndex {
    type Output = u32;
    /// The global index of local index `l`.
    fn index(&self, l: usize) -> &u32 {
        &self.global[l]
    }
}

/// One component's rows, columns and pairs in local indices (reused between components).
struct Component {
    rows: LocalIndex,
    cols: LocalIndex,
    /// (local row, local col, cost)
    pairs: Vec<(usize, usize, f64)>,
}

impl Component {
    fn new(n_rows: usize, n_cols: usize) -> Self {
        Self {
            rows: LocalIndex::new(n_rows),
            cols: LocalIndex::new(n_cols),
            pairs: Vec::new(),
        }
    }

    fn clear(&mut self) {
        self.rows.clear();
        self.cols.clear();
        self.pairs.clear();
    }

    fn push(&mut self, e: Edge) {
        let r = self.rows.insert(e.row);
        let c = self.cols.insert(e.col);
        self.pairs.push((r, c, e.cost));
    }

    fn solve(&mut self, miss_cost: &[f64], out: &mut Assignment) {
        let (nr, nc) = (self.rows.len(), self.cols.len());
        if nr == 1 {
            let r = self.rows[0];
            let miss = miss_cost[r as usize];
            let best = self
                .pairs
                .iter()
                .filter(|p| p.2 < miss)
                .min_by(|a, b| a.2.total_cmp(&b.2));
            if let Some(&(_, c, cost)) = best {
                out.row_to_col[r as usize] = Some(self.cols[c]);
                out.total_cost += cost - miss;
            }
            return;
        }
        // Reduced costs (module docs).
        let ncols = nc + nr;
        let mut gain = vec![f64::INFINITY; nr * ncols];
        for &(r, c, cost) in &self.pairs {
            let g = cost - miss_cost[self.rows[r] as usize];
            if g < gain[r * ncols + c] {
                gain[r * ncols + c] = g;
            }
        }
        for r in 0..nr {
            gain[r * ncols + nc + r] = 0.0;
        }
        let Some(cols) = solve_dense(&gain, nr, ncols) else {
            return;
        };
        for (r, &c) in cols.iter().enumerate() {
            if c < nc {
                let row = self.rows[r];
                out.row_to_col[row as usize] = Some(self.cols[c]);
                out.total_cost += gain[r * ncols + c];
            }
        }
    }
}

/// The minimum-cost assignment of every row of the dense `n_rows x n_cols` matrix `cost`
/// (row-major, `n_rows <= n_cols`, `INFINITY` for a forbidden pair) to a distinct column, by
/// Kuhn-Munkres on the matrix scaled to `i64` (module docs); `None` when every assignment
/// takes a forbidden pair. `result[r]` is the column of row `r`.
pub(crate) fn solve_dense(cost: &[f64], n_rows: usize, n_cols: usize) -> Option<Vec<usize>> {
    debug_assert!(n_rows <= n_cols && cost.len() == n_rows * n_cols);
    let max_abs = cost
        .iter()
        .filter(|g| g.is_finite())
        .fold(0.0f64, |m, g| m.max(g.abs()));
    let n = (n_rows + n_cols + 1) as f64;
    let big = (i64::MAX as f64 / (8.0 * n)).min(1e18);
    let scale = if max_abs == 0.0 {
        1.0
    } else {
        big / (4.0 * max_abs * n).max(1.0)
    };
    let mut m = Matrix::new(n_rows, n_cols, big as i64);
    for r in 0..n_rows {
        for c in 0..n_cols {
            let g = cost[r * n_cols + c];
            if g.is_finite() {
                m[(r, c)] = (g * scale).round() as i64;
            }
        }
    }
    let (_, cols) = kuhn_munkres_min(&m);
    cols.iter()
        .enumerate()
        .all(|(r, &c)| cost[r * n_cols + c].is_finite())
        .then_some(cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefers_the_joint_optimum_over_the_greedy_choice() {
        // Greedy would give row 0 column 0 (cost 1) and leave row 1 unassigned (miss 10).
        let edges = [
            Edge {
                row: 0,
                col: 0,
                cost: 1.0,
            },
            Edge {
                row: 0,
                col: 1,
                cost: 2.0,
            },
            Edge {
                row: 1,
                col: 0,
                cost: 1.5,
            },
        ];
        let a = solve(2, 2, &edges, &[10.0, 10.0]);
        assert_eq!(a.row_to_col, vec![Some(1), Some(0)]);
        assert!((a.total_cost - 3.5).abs() < 1e-12);
        assert_eq!(a.n_components, 1);
    }

    #[test]
    fn a_pair_dearer_than_the_miss_is_not_taken_and_components_are_separate() {
        let edges = [
            Edge {
                row: 0,
                col: 0,
                cost: 5.0,
            },
            Edge {
                row: 1,
                col: 1,
                cost: 0.5,
            },
        ];
        let a = solve(3, 2, &edges, &[4.0, 4.0, 4.0]);
        assert_eq!(a.row_to_col, vec![None, Some(1), None]);
        assert!((a.total_cost - 8.5).abs() < 1e-12);
        assert_eq!(a.n_components, 2);
    }
}
