//! JPDA's marginals against a brute-force enumeration of every joint association event, on
//! random gated graphs: the exact per-cluster solver must agree to round-off, and the belief-
//! propagation fallback must stay close and sum to one per track.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use multi_target::jpda::{marginals, WeightedEdge, DEFAULT_MAX_NODES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random scan: `n_rows` tracks, `n_cols` detections, each pair gated with probability
/// `density`, weights over three decades, none-weights in [0.05, 1].
fn random_graph(
    rng: &mut ChaCha8Rng,
    n_rows: usize,
    n_cols: usize,
    density: f64,
) -> (Vec<WeightedEdge>, Vec<f64>) {
    let mut edges = Vec::new();
    for row in 0..n_rows as u32 {
        for col in 0..n_cols as u32 {
            if rng.random_bool(density) {
                let weight = 10f64.powf(rng.random_range(-1.5..1.5));
                edges.push(WeightedEdge { row, col, weight });
            }
        }
    }
    let none = (0..n_rows).map(|_| rng.random_range(0.05..1.0)).collect();
    (edges, none)
}

/// Every joint event (each track at most one edge, each detection at most one track), its
/// probability, summed into the marginals: `(none per row, per edge)`.
fn brute_force(
    n_rows: usize,
    n_cols: usize,
    edges: &[WeightedEdge],
    none: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let by_row: Vec<Vec<usize>> = (0..n_rows)
        .map(|r| {
            (0..edges.len())
                .filter(|&k| edges[k].row as usize == r)
                .collect()
        })
        .collect();
    let mut choice: Vec<Option<usize>> = vec![None; n_rows];
    let mut used = vec![false; n_cols];
    #[allow(clippy::too_many_arguments)]
    fn walk(
        r: usize,
        by_row: &[Vec<usize>],
        edges: &[WeightedEdge],
        none: &[f64],
        choice: &mut Vec<Option<usize>>,
        used: &mut Vec<bool>,
        weight: f64,
        acc: &mut (Vec<f64>, Vec<f64>, f64),
    ) {
        if r == by_row.len() {
            acc.2 += weight;
            for (row, c) in choice.iter().enumerate() {
                match c {
                    None => acc.0[row] += weight,
                    Some(k) => acc.1[*k] += weight,
                }
            }
            return;
        }
        choice[r] = None;
        walk(
            r + 1,
            by_row,
            edges,
            none,
            choice,
            used,
            weight * none[r],
            acc,
        );
        for &k in &by_row[r] {
            let col = edges[k].col as usize;
            if !used[col] {
                used[col] = true;
                choice[r] = Some(k);
                walk(
                    r + 1,
                    by_row,
                    edges,
                    none,
                    choice,
                    used,
                    weight * edges[k].weight,
                    acc,
                );
                used[col] = false;
            }
        }
        choice[r] = None;
    }
    let mut acc = (vec![0.0; n_rows], vec![0.0; edges.len()], 0.0);
    walk(
        0,
        &by_row,
        edges,
        none,
        &mut choice,
        &mut used,
        1.0,
        &mut acc,
    );
    let (none_sum, edge_sum, total) = acc;
    (
        none_sum.iter().map(|w| w / total).collect(),
        edge_sum.iter().map(|w| w / total).collect(),
    )
}

#[test]
fn exact_marginals_equal_brute_force_enumeration() {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    for case in 0..200 {
        let n_rows = rng.random_range(1..=7);
        let n_cols = rng.random_range(0..=7);
        let density = rng.random_range(0.2..0.9);
        let (edges, none) = random_graph(&mut rng, n_rows, n_cols, density);
        let m = marginals(n_rows, n_cols, &edges, &none, DEFAULT_MAX_NODES);
        let (bf_none, bf_edge) = brute_force(n_rows, n_cols, &edges, &none);
        assert_eq!(m.n_approximate, 0, "case {case}: small clusters are exact");
        for (r, (a, b)) in m.none.iter().zip(&bf_none).enumerate() {
            assert!(
                (a - b).abs() < 1e-12,
                "case {case} row {r}: none {a} against {b}"
            );
        }
        for (k, (a, b)) in m.edge.iter().zip(&bf_edge).enumerate() {
            assert!(
                (a - b).abs() < 1e-12,
                "case {case} edge {k}: {a} against {b}"
            );
        }
    }
}

#[test]
fn the_belief_propagation_fallback_stays_close_to_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let (mut worst, mut sum, mut n): (f64, f64, usize) = (0.0, 0.0, 0);
    for case in 0..100 {
        let n_rows = rng.random_range(2..=7);
        let n_cols = rng.random_range(1..=7);
        let density = rng.random_range(0.2..0.6);
        let (edges, none) = random_graph(&mut rng, n_rows, n_cols, density);
        // A budget of one node: every cluster with a choice goes to belief propagation.
        let m = marginals(n_rows, n_cols, &edges, &none, 1);
        let (bf_none, bf_edge) = brute_force(n_rows, n_cols, &edges, &none);
        for (r, (&none_r, &bf_none_r)) in m.none.iter().zip(&bf_none).enumerate() {
            let row_sum: f64 = none_r
                + edges
                    .iter()
                    .zip(&m.edge)
                    .filter(|(e, _)| e.row as usize == r)
                    .map(|(_, b)| b)
                    .sum::<f64>();
            assert!(
                (row_sum - 1.0).abs() < 1e-9,
                "case {case} row {r}: sums to {row_sum}"
            );
            let err = (none_r - bf_none_r).abs();
            (worst, sum, n) = (worst.max(err), sum + err, n + 1);
        }
        for (a, b) in m.edge.iter().zip(&bf_edge) {
            let err = (a - b).abs();
            (worst, sum, n) = (worst.max(err), sum + err, n + 1);
        }
    }
    // Loopy BP is approximate: on these graphs (up to 7 x 7, dense loops) its largest error
    // was 0.077 and its mean error well under 0.01 when this test was written; the bounds say
    // "a good approximation", not "exact".
    let mean = sum / n as f64;
    eprintln!("fallback error: largest {worst}, mean {mean}");
    assert!(worst < 0.1, "largest error of the fallback {worst}");
    assert!(mean < 0.01, "mean error of the fallback {mean}");
}
