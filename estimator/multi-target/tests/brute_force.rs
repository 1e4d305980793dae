//! The sparse assignment and GOSPA against brute force on small random problems.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use multi_target::assign::{solve, Edge};
use multi_target::{gospa, GospaParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The minimum of the assignment objective over every partial matching (rows in order, each
/// taking an unused allowed column or none).
fn brute(
    n_rows: usize,
    cost: &[Vec<Option<f64>>],
    miss: &[f64],
    used: &mut Vec<bool>,
    r: usize,
) -> f64 {
    if r == n_rows {
        return 0.0;
    }
    let mut best = miss[r] + brute(n_rows, cost, miss, used, r + 1);
    for c in 0..used.len() {
        if let (false, Some(w)) = (used[c], cost[r][c]) {
            used[c] = true;
            best = best.min(w + brute(n_rows, cost, miss, used, r + 1));
            used[c] = false;
        }
    }
    best
}

#[test]
fn sparse_assignment_matches_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for case in 0..400 {
        let n_rows = rng.random_range(1..=6);
        let n_cols = rng.random_range(1..=6);
        let density = rng.random_range(0.2..1.0);
        let mut cost = vec![vec![None; n_cols]; n_rows];
        let mut edges = Vec::new();
        for (r, row) in cost.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                if rng.random::<f64>() < density {
                    // Some negative costs too (GOSPA's pairs are).
                    let w = rng.random_range(-3.0..10.0);
                    *cell = Some(w);
                    edges.push(Edge {
                        row: r as u32,
                        col: c as u32,
                        cost: w,
                    });
                }
            }
        }
        let miss: Vec<f64> = (0..n_rows).map(|_| rng.random_range(0.0..8.0)).collect();
        let a = solve(n_rows, n_cols, &edges, &miss);
        let want = brute(n_rows, &cost, &miss, &mut vec![false; n_cols], 0);
        assert!(
            (a.total_cost - want).abs() < 1e-9,
            "case {case}: {} vs {want}",
            a.total_cost
        );
        // The reported matching is consistent with its cost and uses allowed pairs only.
        let mut used = vec![false; n_cols];
        let mut recomputed = 0.0;
        for (r, c) in a.row_to_col.iter().enumerate() {
            match c {
                Some(c) => {
                    assert!(!used[*c as usize], "case {case}: column used twice");
                    used[*c as usize] = true;
                    recomputed += cost[r][*c as usize].expect("an allowed pair");
                }
                None => recomputed += miss[r],
            }
        }
        assert!((recomputed - a.total_cost).abs() < 1e-9, "case {case}");
    }
}

/// GOSPA by enumerating every partial matching (p = 1, alpha = 2).
fn gospa_brute(t: &[[f64; 2]], e: &[[f64; 2]], c: f64) -> f64 {
    fn rec(t: &[[f64; 2]], e: &[[f64; 2]], c: f64, i: usize, used: &mut Vec<bool>) -> f64 {
        if i == t.len() {
            let free = used.iter().filter(|u| !**u).count();
            return c / 2.0 * free as f64;
        }
        let mut best = c / 2.0 + rec(t, e, c, i + 1, used);
        for j in 0..e.len() {
            if !used[j] {
                let d = (t[i][0] - e[j][0]).hypot(t[i][1] - e[j][1]);
                used[j] = true;
                best = best.min(d.min(c) + rec(t, e, c, i + 1, used));
                used[j] = false;
            }
        }
        best
    }
    rec(t, e, c, 0, &mut vec![false; e.len()])
}

#[test]
fn gospa_matches_brute_force_and_its_parts_add_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let par = GospaParams::default();
    for case in 0..300 {
        let nt = rng.random_range(0..=6);
        let ne = rng.random_range(0..=6);
        let pt = |rng: &mut ChaCha8Rng| [rng.random_range(0.0..12.0), rng.random_range(0.0..12.0)];
        let t: Vec<[f64; 2]> = (0..nt).map(|_| pt(&mut rng)).collect();
        let e: Vec<[f64; 2]> = (0..ne).map(|_| pt(&mut rng)).collect();
        let g = gospa(&t, &e, &par);
        // A pair at d >= c costs c = (c/2) * 2 whether assigned or not: min(d, c) makes the
        // brute force the same metric.
        let want = gospa_brute(&t, &e, par.c_m);
        assert!(
            (g.distance_m - want).abs() < 1e-9,
            "case {case}: {} vs {want}",
            g.distance_m
        );
        assert!((g.localisation + g.missed + g.false_ - g.distance_m).abs() < 1e-9);
        assert_eq!(g.n_missed + g.n_assigned, nt);
        assert_eq!(g.n_false + g.n_assigned, ne);
    }
}
