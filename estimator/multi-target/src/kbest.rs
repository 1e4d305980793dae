//! The `k` best assignments of one small problem, by Murty's algorithm (K. G. Murty, "An
//! algorithm for ranking all the assignments in order of increasing cost", Operations
//! Research 16, 1968).
//!
//! The problem is [`crate::assign`]'s: rows (tracks) to columns (detections) through the
//! allowed pairs only, each row at most one column and each column at most one row, at the cost
//!
//! ```text
//! sum over assigned pairs (r, c) of cost(r, c)  +  sum over unassigned rows r of miss_cost(r)
//! ```
//!
//! Each row's miss is a column of its own (the `R x (C + R)` matrix of [`crate::assign`]), so an
//! assignment is a perfect matching of the rows. Murty's partition: the best matching `S =
//! {(r_0, c_0), .., (r_{n-1}, c_{n-1})}` of a subproblem splits the rest of its solutions into
//! `n` disjoint subproblems, the `i`-th with `(r_0, c_0) .. (r_{i-1}, c_{i-1})` forced and
//! `(r_i, c_i)` forbidden. The subproblems wait in a heap by their best cost; the `k` cheapest
//! popped are the `k` best assignments, in order of increasing cost. Each subproblem is solved
//! from scratch by Kuhn-Munkres, `O(k R (R + C)^3)` in all: meant for the small clusters of
//! gated tracks and detections (the tracker caps them, [`crate::tracker`]).

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use crate::assign::{solve_dense, Dsu, Edge};

/// One assignment: `row_to_col[r]` is the column of row `r`, if any, and `cost` its total
/// (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Ranked {
    /// The column of each row, `None` for a row left unassigned.
    pub row_to_col: Vec<Option<u32>>,
    /// The assignment's total cost.
    pub cost: f64,
}

/// A subproblem: the matrix with its forced and forbidden pairs applied, and its best matching.
struct Node {
    cost: f64,
    /// The matrix of the subproblem, row-major `n_rows x (n_cols + n_rows)`.
    matrix: Vec<f64>,
    /// Rows whose column is forced in this subproblem.
    forced: Vec<bool>,
    /// Its best matching, row -> matrix column.
    matching: Vec<usize>,
}

impl PartialEq for Node {
    fn eq(&self, other: &Self) -> bool {
        self.cost.total_cmp(&other.cost) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Node {
    /// Reversed: the cheapest node is the greatest, on top of `BinaryHeap`.
    fn cmp(&self, other: &Self) -> Ordering {
        other.cost.total_cmp(&self.cost)
    }
}

/// The `k` best assignments (module docs), cheapest first; fewer when the problem has fewer.
/// Edges out of range or with a non-finite cost are ignored, duplicates keep the cheaper cost;
/// `miss_cost` has one finite entry per row.
pub fn k_best(
    n_rows: usize,
    n_cols: usize,
    edges: &[Edge],
    miss_cost: &[f64],
    k: usize,
) -> Vec<Ranked> {
    assert_eq!(miss_cost.len(), n_rows, "one miss cost per row");
    if k == 0 {
        return Vec::new();
    }
    let width = n_cols + n_rows;
    let mut matrix = vec![f64::INFINITY; n_rows * width];
    for e in edges {
        let (r, c) = (e.row as usize, e.col as usize);
        if r < n_rows && c < n_cols && e.cost.is_finite() {
            let m = &mut matrix[r * width + c];
            *m = m.min(e.cost);
        }
    }
    for (r, &miss) in miss_cost.iter().enumerate() {
        matrix[r * width + n_cols + r] = miss;
    }
    let mut heap = BinaryHeap::new();
    if let Some(root) = solved(matrix, vec![false; n_rows], n_rows, width) {
        heap.push(root);
    }
    let mut out = Vec::with_capacity(k);
    while let Some(node) = heap.pop() {
        out.push(Ranked {
            row_to_col: node
                .matching
                .iter()
                .map(|&c| (c < n_cols).then_some(c as u32))
                .collect(),
            cost: node.cost,
        });
        if out.len() == k {
            break;
        }
        partition(&node, n_rows, width, &mut heap);
    }
    out
}

/// The rows and columns of one connected component of a problem's allowed pairs (the
/// problem's indices).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Component {
    /// Its rows.
    pub rows: Vec<u32>,
    /// Its columns.
    pub cols: Vec<u32>,
}

/// The `k` best assignments of [`k_best`]'s problem, ranked per connected component of the
/// allowed pairs and combined: the `k` best sums of one assignment per component (exact: the
/// `k` best of a sum of independent problems are among the sums of each one's `k` best, and
/// the combination keeps the `k` best after each component). A component of more than
/// `max_rows` rows contributes its best assignment only (counted in the third value). Rows with
/// no allowed pair miss. Also returns the components.
pub fn k_best_by_component(
    n_rows: usize,
    n_cols: usize,
    edges: &[Edge],
    miss_cost: &[f64],
    k: usize,
    max_rows: usize,
) -> (Vec<Ranked>, Vec<Component>, usize) {
    assert_eq!(miss_cost.len(), n_rows, "one miss cost per row");
    if k == 0 {
        return (Vec::new(), Vec::new(), 0);
    }
    let valid =
        |e: &&Edge| (e.row as usize) < n_rows && (e.col as usize) < n_cols && e.cost.is_finite();
    let mut dsu = Dsu::new(n_rows + n_cols);
    for e in edges.iter().filter(valid) {
        dsu.union(e.row, (n_rows + e.col as usize) as u32);
    }
    let mut comp_of_root: HashMap<u32, usize> = HashMap::new();
    let mut comps: Vec<Component> = Vec::new();
    let mut local_edges: Vec<Vec<Edge>> = Vec::new();
    let (mut row_at, mut col_at) = (vec![u32::MAX; n_rows], vec![u32::MAX; n_cols]);
    for e in edges.iter().filter(valid) {
        let root = dsu.find(e.row);
        let c = *comp_of_root.entry(root).or_insert_with(|| {
            comps.push(Component::default());
            local_edges.push(Vec::new());
            comps.len() - 1
        });
        let comp = &mut comps[c];
        let (r, col) = (e.row as usize, e.col as usize);
        if row_at[r] == u32::MAX {
            row_at[r] = comp.rows.len() as u32;
            comp.rows.push(e.row);
        }
        if col_at[col] == u32::MAX {
            col_at[col] = comp.cols.len() as u32;
            comp.cols.push(e.col);
        }
        local_edges[c].push(Edge {
            row: row_at[r],
            col: col_at[col],
            cost: e.cost,
        });
    }
    let base: f64 = (0..n_rows)
        .filter(|&r| row_at[r] == u32::MAX)
        .map(|r| miss_cost[r])
        .sum();
    // The combination so far: cost and each finished component's choice.
    let mut acc: Vec<(f64, Vec<u32>)> = vec![(base, Vec::new())];
    let mut ranked_per_comp = Vec::with_capacity(comps.len());
    let mut n_capped = 0;
    for (comp, local) in comps.iter().zip(&local_edges) {
        let miss: Vec<f64> = comp.rows.iter().map(|&r| miss_cost[r as usize]).collect();
        let kk = if comp.rows.len() > max_rows {
            n_capped += 1;
            1
        } else {
            k
        };
        let ranked = k_best(comp.rows.len(), comp.cols.len(), local, &miss, kk);
        let mut next = Vec::with_capacity(acc.len() * ranked.len());
        for (cost, choice) in &acc {
            for (i, r) in ranked.iter().enumerate() {
                let mut ch = choice.clone();
                ch.push(i as u32);
                next.push((cost + r.cost, ch));
            }
        }
        next.sort_by(|a, b| a.0.total_cmp(&b.0));
        next.truncate(k);
        acc = next;
        ranked_per_comp.push(ranked);
    }
    let out = acc
        .into_iter()
        .map(|(cost, choice)| {
            let mut row_to_col = vec![None; n_rows];
            for (c, &i) in choice.iter().enumerate() {
                let comp = &comps[c];
                for (lr, col) in ranked_per_comp[c][i as usize].row_to_col.iter().enumerate() {
                    row_to_col[comp.rows[lr] as usize] = col.map(|lc| comp.cols[lc as usize]);
                }
            }
            Ranked { row_to_col, cost }
        })
        .collect();
    (out, comps, n_capped)
}

/// The subproblems that together hold every solution of `node` but its best (module docs),
/// each pushed with its best matching when it has one.
fn partition(node: &Node, n_rows: usize, width: usize, heap: &mut BinaryHeap<Node>) {
    let mut matrix = node.matrix.clone();
    let mut forced = node.forced.clone();
    for r in 0..n_rows {
        if forced[r] {
            continue;
        }
        let c = node.matching[r];
        // Forbid (r, c) on top of the pairs forced so far.
        let mut child = matrix.clone();
        child[r * width + c] = f64::INFINITY;
        if let Some(n) = solved(child, forced.clone(), n_rows, width) {
            heap.push(n);
        }
        // Force (r, c) for the next subproblems: row r and column c take nothing else.
        for cc in 0..width {
            if cc != c {
                matrix[r * width + cc] = f64::INFINITY;
            }
        }
        for rr in 0..n_rows {
            if rr != r {
                matrix[rr * width + c] = f64::INFINITY;
            }
        }
        forced[r] = true;
    }
}

/// The subproblem of `matrix` with its best matching, or `None` when it has none.
fn solved(matrix: Vec<f64>, forced: Vec<bool>, n_rows: usize, width: usize) -> Option<Node> {
    let matching = solve_dense(&matrix, n_rows, width)?;
    let cost = matching
        .iter()
        .enumerate()
        .map(|(r, &c)| matrix[r * width + c])
        .sum();
    Some(Node {
        cost,
        matrix,
        forced,
        matching,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every assignment's cost, by enumeration: each row takes one of its allowed columns not
    /// taken yet, or misses.
    fn brute_force(n_cols: usize, edges: &[Edge], miss: &[f64]) -> Vec<f64> {
        fn go(
            r: usize,
            used: &mut Vec<bool>,
            acc: f64,
            edges: &[Edge],
            miss: &[f64],
            out: &mut Vec<f64>,
        ) {
            if r == miss.len() {
                out.push(acc);
                return;
            }
            go(r + 1, used, acc + miss[r], edges, miss, out);
            for e in edges.iter().filter(|e| e.row as usize == r) {
                if !used[e.col as usize] {
                    used[e.col as usize] = true;
                    go(r + 1, used, acc + e.cost, edges, miss, out);
                    used[e.col as usize] = false;
                }
            }
        }
        let mut out = Vec::new();
        go(0, &mut vec![false; n_cols], 0.0, edges, miss, &mut out);
        out.sort_by(f64::total_cmp);
        out
    }

    /// The assignment `h` (rank `i` of `case`) takes each column once and costs what it says.
    fn assert_valid(
        h: &Ranked,
        n_cols: usize,
        edges: &[Edge],
        miss: &[f64],
        case: usize,
        i: usize,
    ) {
        let mut used = vec![false; n_cols];
        let mut cost = 0.0;
        for (r, c) in h.row_to_col.iter().enumerate() {
            match c {
                None => cost += miss[r],
                Some(c) => {
                    assert!(!used[*c as usize], "case {case}: column {c} twice");
                    used[*c as usize] = true;
                    cost += edges
                        .iter()
                        .filter(|e| e.row as usize == r && e.col == *c)
                        .map(|e| e.cost)
                        .fold(f64::INFINITY, f64::min);
                }
            }
        }
        assert!((cost - h.cost).abs() < 1e-9, "case {case}: rank {i}");
    }

    /// xorshift64*, uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn the_k_best_costs_are_the_k_smallest_of_every_assignment() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for case in 0..300 {
            let n_rows = 1 + (rng.next() * 5.0) as usize;
            let n_cols = (rng.next() * 6.0) as usize;
            let mut edges = Vec::new();
            for r in 0..n_rows {
                for c in 0..n_cols {
                    if rng.next() < 0.6 {
                        edges.push(Edge {
                            row: r as u32,
                            col: c as u32,
                            cost: rng.next() * 10.0 - 2.0,
                        });
                    }
                }
            }
            let miss: Vec<f64> = (0..n_rows).map(|_| rng.next() * 8.0).collect();
            let all = brute_force(n_cols, &edges, &miss);
            let k = 1 + (rng.next() * 40.0) as usize;
            let ranked = k_best(n_rows, n_cols, &edges, &miss, k);
            assert_eq!(ranked.len(), k.min(all.len()), "case {case}");
            for (i, h) in ranked.iter().enumerate() {
                assert!(
                    (h.cost - all[i]).abs() < 1e-9,
                    "case {case}: rank {i} costs {} by Murty, {} by enumeration",
                    h.cost,
                    all[i]
                );
                assert_valid(h, n_cols, &edges, &miss, case, i);
            }
            // No assignment is listed twice.
            for i in 0..ranked.len() {
                for j in 0..i {
                    assert_ne!(ranked[i].row_to_col, ranked[j].row_to_col, "case {case}");
                }
            }
        }
    }

    #[test]
    fn the_k_best_by_component_are_the_k_best_of_the_whole_problem() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        for case in 0..300 {
            // Sparse pairs over up to 7 rows and columns: several components, some rows alone.
            let n_rows = 1 + (rng.next() * 7.0) as usize;
            let n_cols = (rng.next() * 7.0) as usize;
            let mut edges = Vec::new();
            for r in 0..n_rows {
                for c in 0..n_cols {
                    if rng.next() < 0.25 {
                        edges.push(Edge {
                            row: r as u32,
                            col: c as u32,
                            cost: rng.next() * 10.0 - 4.0,
                        });
                    }
                }
            }
            let miss: Vec<f64> = (0..n_rows).map(|_| rng.next() * 6.0).collect();
            let all = brute_force(n_cols, &edges, &miss);
            let k = 1 + (rng.next() * 30.0) as usize;
            let (ranked, comps, capped) =
                k_best_by_component(n_rows, n_cols, &edges, &miss, k, usize::MAX);
            assert_eq!(capped, 0);
            assert_eq!(ranked.len(), k.min(all.len()), "case {case}");
            for (i, h) in ranked.iter().enumerate() {
                assert!((h.cost - all[i]).abs() < 1e-9, "case {case}: rank {i}");
                assert_valid(h, n_cols, &edges, &miss, case, i);
            }
            // Every pair lies inside one component, and no row or column is in two.
            let (mut row_seen, mut col_seen) = (vec![0; n_rows], vec![0; n_cols]);
            for comp in &comps {
                comp.rows.iter().for_each(|&r| row_seen[r as usize] += 1);
                comp.cols.iter().for_each(|&c| col_seen[c as usize] += 1);
            }
            assert!(
                row_seen.iter().chain(&col_seen).all(|&n| n <= 1),
                "case {case}"
            );
            for e in &edges {
                let comp = comps
                    .iter()
                    .find(|c| c.rows.contains(&e.row))
                    .expect("its component");
                assert!(comp.cols.contains(&e.col), "case {case}");
            }
        }
    }

    #[test]
    fn a_problem_without_pairs_has_one_assignment_every_row_missed() {
        let r = k_best(3, 2, &[], &[1.0, 2.0, 3.0], 5);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].row_to_col, vec![None, None, None]);
        assert!((r[0].cost - 6.0).abs() < 1e-12);
        assert!(k_best(2, 2, &[], &[1.0, 1.0], 0).is_empty());
    }
}
