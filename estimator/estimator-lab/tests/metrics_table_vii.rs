//! Reproduces the paper's Table VII p-values with a Welch t-test computed from the printed
//! Table V means and Table VI standard deviations, n = 30 runs per method (docs/errata.md).
//!
//! Tolerance, from the printing itself: every input is printed with 4 decimals, i.e. known only
//! to +-0.00005 (the means of 0.0001 are known only to 50 %). A cell matches when the printed
//! p-value lies inside the range of p-values that inputs consistent with the printed ones give
//! (a 3-point grid over the four rounding intervals, 81 evaluations), widened by one unit of the
//! last printed digit of the p-value; a printed 0 is matched by any p < 1e-15. The test also
//! prints the p-value at the printed (central) inputs. The one cell that does not reproduce is
//! listed in `MISMATCHES` and asserted NOT to match, so the test documents it.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_lab::metrics::welch_t_test_from_stats;

const N: usize = 30;

/// (scenario, quantity, mean YCOO, mean NL, sd YCOO, sd NL, printed p)
const CELLS: [(&str, &str, f64, f64, f64, f64, f64); 15] = [
    (
        "fixed lane",
        "trajectory",
        0.0001,
        0.0001,
        0.0003,
        0.0005,
        1.0,
    ),
    (
        "fixed lane",
        "heading",
        0.0209,
        0.0599,
        0.0050,
        0.0209,
        2.37e-11,
    ),
    (
        "fixed lane",
        "speed",
        0.0048,
        0.0302,
        0.0048,
        0.0300,
        7.39e-5,
    ),
    (
        "lane change",
        "trajectory",
        0.0001,
        0.0002,
        0.0005,
        0.0012,
        0.6758,
    ),
    (
        "lane change",
        "heading",
        0.0207,
        0.0599,
        0.0005,
        0.0207,
        2.84e-11,
    ),
    (
        "lane change",
        "speed",
        0.0003,
        0.0005,
        0.0036,
        0.0048,
        0.007,
    ),
    (
        "double lane",
        "trajectory",
        0.0001,
        0.0022,
        0.0005,
        0.0013,
        5.92e-10,
    ),
    (
        "double lane",
        "heading",
        0.0277,
        0.0599,
        0.0050,
        0.0270,
        3.71e-7,
    ),
    (
        "double lane",
        "speed",
        0.0048,
        0.0155,
        0.0048,
        0.0151,
        7.43e-4,
    ),
    (
        "cross traffic",
        "trajectory",
        0.0001,
        0.0080,
        0.0002,
        0.0005,
        0.0,
    ),
    (
        "cross traffic",
        "heading",
        0.0528,
        0.0599,
        0.0126,
        0.0133,
        0.038,
    ),
    (
        "cross traffic",
        "speed",
        0.0048,
        0.0223,
        0.0121,
        0.0382,
        0.022,
    ),
    (
        "left turn",
        "trajectory",
        0.0001,
        0.0194,
        0.0005,
        0.0073,
        8.22e-15,
    ),
    (
        "left turn",
        "heading",
        0.0466,
        0.0627,
        0.0060,
        0.0420,
        0.046,
    ),
    ("left turn", "speed", 0.0051, 0.0097, 0.0054, 0.0108, 0.043),
];

/// Cells whose printed p-value the Welch test on the printed tables does not reproduce.
const MISMATCHES: [(&str, &str); 1] = [("lane change", "speed")];

/// One unit of the last printed digit of `p` (the values are printed with at most 4 significant
/// digits, as in the table: 0.6758, 0.007, 2.37e-11).
fn printed_ulp(p: f64) -> f64 {
    let digits: &[(f64, f64)] = &[
        (1.0, 1.0),
        (0.6758, 1e-4),
        (0.007, 1e-3),
        (0.038, 1e-3),
        (0.022, 1e-3),
        (0.046, 1e-3),
        (0.043, 1e-3),
    ];
    for &(v, u) in digits {
        if v == p {
            return u;
        }
    }
    // Scientific notation with 3 significant digits.
    10f64.powf(p.log10().floor() - 2.0)
}

/// Range of p over the rounding intervals of the four printed inputs.
fn p_range(m_y: f64, m_n: f64, s_y: f64, s_n: f64) -> (f64, f64) {
    let half = 0.00005;
    let grid = [-half, 0.0, half];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for a in grid {
        for b in grid {
            for c in grid {
                for d in grid {
                    let r = welch_t_test_from_stats(
                        m_y + a,
                        (s_y + c).max(0.0),
                        N,
                        m_n + b,
                        (s_n + d).max(0.0),
                        N,
                    )
                    .unwrap();
                    lo = lo.min(r.p_two_sided);
                    hi = hi.max(r.p_two_sided);
                }
            }
        }
    }
    (lo, hi)
}

fn agrees(range: (f64, f64), printed: f64) -> bool {
    if printed == 0.0 {
        return range.1 < 1e-15;
    }
    let u = printed_ulp(printed);
    printed >= range.0 - u && printed <= range.1 + u
}

#[test]
fn table_vii_is_a_welch_test_on_tables_v_and_vi() {
    let mut report = Vec::new();
    let mut matched = 0;
    for (scenario, quantity, m_y, m_n, s_y, s_n, printed) in CELLS {
        let r = welch_t_test_from_stats(m_y, s_y, N, m_n, s_n, N).unwrap();
        let range = p_range(m_y, m_n, s_y, s_n);
        let ok = agrees(range, printed);
        let expected_mismatch = MISMATCHES.contains(&(scenario, quantity));
        report.push(format!(
            "{scenario:>13} {quantity:>10}: t = {:8.3}, dof = {:5.2}, p = {:9.3e} \
             (range {:9.3e} .. {:9.3e}), printed {:9.3e} {}",
            r.t,
            r.dof,
            r.p_two_sided,
            range.0,
            range.1,
            printed,
            if ok { "match" } else { "MISMATCH" }
        ));
        assert_eq!(
            ok,
            !expected_mismatch,
            "{scenario} {quantity}: p = {:e}, printed {printed:e}\n{}",
            r.p_two_sided,
            report.join("\n")
        );
        matched += usize::from(ok);
    }
    println!("{}", report.join("\n"));
    assert_eq!(matched, CELLS.len() - MISMATCHES.len());
}
