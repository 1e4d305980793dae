//! The generalised optimal sub-pattern assignment metric (GOSPA; Rahmathullah, Garcia-Fernandez
//! and Svensson, 2017) between the true positions and the estimated ones of one scan, with
//! `alpha = 2`, which splits it into localisation, missed-target and false-target parts:
//!
//! ```text
//! GOSPA^p = min over assignments gamma of
//!           sum over (i, j) in gamma of d(x_i, y_j)^p            (localisation)
//!         + c^p / 2 * (number of truths not in gamma)            (missed)
//!         + c^p / 2 * (number of estimates not in gamma)         (false)
//! ```
//!
//! where only pairs with `d < c` may be assigned (a pair at `d >= c` costs at least as much as
//! leaving both unassigned, so this is the same minimum as over all assignments with the cut-off
//! distance `min(d, c)`). The parameters the project reports with are `p = 1`, `c = 5 m` ([`GospaParams::default`]);
//! with `p = 1` the three parts add up to the distance.
//!
//! The minimum is found without an N x N problem: the pairs within `c` come from a spatial grid
//! of cell `c`, and each connected component of them is solved on its own by
//! [`crate::assign::solve`] (pair cost `d^p - c^p`, since assigning a pair removes one missed
//! and one false term).

use crate::assign::{self, Edge};
use crate::grid::Grid;

/// GOSPA's parameters (`alpha` is 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GospaParams {
    /// Cut-off distance.
    pub c_m: f64,
    /// Order, `>= 1`.
    pub p: f64,
}

impl Default for GospaParams {
    /// `c = 5 m`, `p = 1`.
    fn default() -> Self {
        Self { c_m: 5.0, p: 1.0 }
    }
}

/// One scan's GOSPA and its parts (module docs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Gospa {
    /// `(localisation + missed + false)^(1/p)`, m.
    pub distance_m: f64,
    /// Sum of `d^p` over the assigned pairs.
    pub localisation: f64,
    /// `c^p / 2` per missed truth.
    pub missed: f64,
    /// `c^p / 2` per false estimate.
    pub false_: f64,
    /// Pairs assigned (within the cut-off).
    pub n_assigned: usize,
    /// Truths left without an estimate.
    pub n_missed: usize,
    /// Estimates left without a truth.
    pub n_false: usize,
    /// The optimal assignment as (truth index, estimate index), sorted by truth index.
    pub pairs: Vec<(usize, usize)>,
}

/// GOSPA between `truth` and `estimates` (positions in m). Non-finite positions count as
/// missed (truth) or false (estimates).
pub fn gospa(truth: &[[f64; 2]], estimates: &[[f64; 2]], params: &GospaParams) -> Gospa {
    let (c, p) = (params.c_m, params.p);
    let cp = c.powf(p);
    let points: Vec<(f64, f64)> = estimates.iter().map(|e| (e[0], e[1])).collect();
    let grid = Grid::new(&points, c);
    let mut edges = Vec::new();
    for (i, t) in truth.iter().enumerate() {
        grid.for_each_near(t[0], t[1], c, |j| {
            let e = estimates[j as usize];
            let d = (e[0] - t[0]).hypot(e[1] - t[1]);
            if d < c {
                edges.push(Edge {
                    row: i as u32,
                    col: j,
                    cost: d.powf(p) - cp,
                });
            }
        });
    }
    let a = assign::solve(
        truth.len(),
        estimates.len(),
        &edges,
        &vec![0.0; truth.len()],
    );
    let mut out = Gospa::default();
    for (i, j) in a.row_to_col.iter().enumerate() {
        if let Some(j) = j {
            let (t, e) = (truth[i], estimates[*j as usize]);
            out.localisation += (e[0] - t[0]).hypot(e[1] - t[1]).powf(p);
            out.pairs.push((i, *j as usize));
        }
    }
    out.n_assigned = out.pairs.len();
    out.n_missed = truth.len() - out.n_assigned;
    out.n_false = estimates.len() - out.n_assigned;
    out.missed = 0.5 * cp * out.n_missed as f64;
    out.false_ = 0.5 * cp * out.n_false as f64;
    out.distance_m = (out.localisation + out.missed + out.false_).powf(1.0 / p);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cases() {
        let par = GospaParams::default();
        // Empty vs empty.
        assert_eq!(gospa(&[], &[], &par).distance_m, 0.0);
        // One truth, no estimate: c / 2.
        let g = gospa(&[[0.0, 0.0]], &[], &par);
        assert_eq!((g.distance_m, g.missed, g.n_missed), (2.5, 2.5, 1));
        // Pair at 3 m (< c): localisation 3.
        let g = gospa(&[[0.0, 0.0]], &[[3.0, 0.0]], &par);
        assert_eq!((g.distance_m, g.localisation, g.n_assigned), (3.0, 3.0, 1));
        // Pair at 6 m (> c): one missed and one false, 5.
        let g = gospa(&[[0.0, 0.0]], &[[6.0, 0.0]], &par);
        assert_eq!((g.distance_m, g.missed, g.false_), (5.0, 2.5, 2.5));
        // Two truths 4 m apart, estimates at 1 m beside each plus a far false one:
        // 1 + 1 + 2.5 = 4.5.
        let g = gospa(
            &[[0.0, 0.0], [4.0, 0.0]],
            &[[0.0, 1.0], [4.0, -1.0], [100.0, 0.0]],
            &par,
        );
        assert!((g.distance_m - 4.5).abs() < 1e-12, "{g:?}");
        assert_eq!(g.pairs, vec![(0, 0), (1, 1)]);
        assert_eq!(g.n_false, 1);
    }

    #[test]
    fn the_joint_optimum_beats_nearest_first() {
        // Truths at 0 and 4.5, estimates at 2.4 and 6.9 (both 2.4 right of a truth):
        // nearest-first pairs truth 4.5 with 2.4 (2.1) and leaves truth 0 and estimate 6.9
        // (2.1 + 5 = 7.1); the optimum pairs each truth with its own estimate (4.8).
        let g = gospa(
            &[[0.0, 0.0], [4.5, 0.0]],
            &[[2.4, 0.0], [6.9, 0.0]],
            &GospaParams::default(),
        );
        assert!((g.distance_m - 4.8).abs() < 1e-12, "{g:?}");
    }
}
