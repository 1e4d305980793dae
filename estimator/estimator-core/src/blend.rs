//! The bumpless-transfer weights of section 3.3: how much of each observer's output the YCOO
//! feeds to its model copy at a given estimated heading.
//!
//! Observer ranges (Table I): 1 on [-70, 70] deg, 2 on [50, 190], 3 on [170, 310]; adjacent ranges
//! overlap by 20 deg. Outside an overlap the one observer of that range has weight 1.
//!
//! * [`BlendKind::Paper`]: eqs 78-79 with the RMS values of Tables II-IV interpolated linearly in
//!   psi, exactly as printed. The weights jump at the overlap edges (at psi = 50 deg observer 1
//!   goes from 1 to 0.72, docs/errata.md): "bump-reduced", not bumpless.
//! * [`BlendKind::Smooth`]: inside an overlap `[a, b]` the incoming observer's weight is the
//!   smoothstep `3 t^2 - 2 t^3` of `t = (psi - a) / (b - a)`; the weights are continuous, with
//!   continuous slope, everywhere.

use vehicle::angle::wrap_360_deg;

/// Which bumpless-transfer weights the YCOO uses (see this module).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum BlendKind {
    /// Eqs 78-80 with Tables I-IV exactly as printed (the weights jump at the overlap edges).
    #[default]
    Paper,
    /// Weights continuous across every overlap.
    Smooth,
}

/// Width of every overlap of adjacent observer ranges (Table I).
const OVERLAP_DEG: f64 = 20.0;

/// One overlap: observers `(i, j)` (0-based), the range `[start_deg, start_deg +`
/// [`OVERLAP_DEG`]`]`, and the RMS of observer i and j at `psi = start + 5 k` deg (Tables II-IV).
struct Overlap {
    observers: (usize, usize),
    start_deg: f64,
    rms_i: [f64; 5],
    rms_j: [f64; 5],
}

impl Overlap {
    const fn new(observers: (usize, usize), start_deg: f64, rms: [[f64; 5]; 2]) -> Self {
        let [rms_i, rms_j] = rms;
        Self {
            observers,
            start_deg,
            rms_i,
            rms_j,
        }
    }

    fn end_deg(&self) -> f64 {
        self.start_deg + OVERLAP_DEG
    }
}

/// Tables II-IV: `(i, j)`, start of the overlap, RMS of observer i and of observer j.
#[rustfmt::skip]
const OVERLAPS: [Overlap; 3] = [
    Overlap::new((0, 1), 50.0, [[0.0023, 0.0026, 0.0029, 0.0031, 0.0033], [0.006, 0.0055, 0.0051, 0.0046, 0.0041]]),
    Overlap::new((1, 2), 170.0, [[0.0041, 0.0046, 0.0051, 0.0055, 0.006], [0.006, 0.0055, 0.0051, 0.0046, 0.0041]]),
    Overlap::new((2, 0), 290.0, [[0.0041, 0.0046, 0.0051, 0.0055, 0.006], [0.0033, 0.0031, 0.0029, 0.0026, 0.0023]]),
];

/// Linear interpolation in a 5-point table sampled every 5 deg from `start_deg`.
fn interpolate(table: &[f64; 5], start_deg: f64, psi_deg: f64) -> f64 {
    let x = ((psi_deg - start_deg) / 5.0).clamp(0.0, 4.0);
    let k = (x.floor() as usize).min(3);
    let f = x - k as f64;
    table[k] + f * (table[k + 1] - table[k])
}

/// Weights of observers 1-3 (summing to 1) at the estimated heading `psi_rad` (any value).
pub fn weights(kind: BlendKind, psi_rad: f64) -> [f64; 3] {
    let psi_deg = wrap_360_deg(psi_rad.to_degrees());
    for ov in &OVERLAPS {
        if psi_deg >= ov.start_deg && psi_deg <= ov.end_deg() {
            let (i, j) = ov.observers;
            let mut w = [0.0; 3];
            match kind {
                BlendKind::Paper => {
                    let ri = interpolate(&ov.rms_i, ov.start_deg, psi_deg);
                    let rj = interpolate(&ov.rms_j, ov.start_deg, psi_deg);
                    w[i] = rj / (ri + rj);
                    w[j] = ri / (ri + rj);
                }
                BlendKind::Smooth => {
                    let t = (psi_deg - ov.start_deg) / (ov.end_deg() - ov.start_deg);
                    let incoming = t * t * (3.0 - 2.0 * t);
                    w[i] = 1.0 - incoming;
                    w[j] = incoming;
                }
            }
            return w;
        }
    }
    let only = if !(50.0..310.0).contains(&psi_deg) {
        0
    } else if psi_deg < 170.0 {
        1
    } else {
        2
    };
    let mut w = [0.0; 3];
    w[only] = 1.0;
    w
}

/// The largest jump of any weight between two headings `step_deg` apart, scanned over a full turn
/// in steps of `step_deg`: the "bump" a blend puts into the input estimate per unit of observer
/// output disagreement.
pub fn largest_weight_jump(kind: BlendKind, step_deg: f64) -> (f64, f64) {
    let mut worst = (0.0, 0.0);
    let n = (360.0 / step_deg).round() as usize;
    let mut prev = weights(kind, 0.0);
    for k in 1..=n {
        let psi_deg = k as f64 * step_deg;
        let w = weights(kind, psi_deg.to_radians());
        let jump = (0..3).map(|o| (w[o] - prev[o]).abs()).fold(0.0, f64::max);
        if jump > worst.0 {
            worst = (jump, psi_deg);
        }
        prev = w;
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w_deg(kind: BlendKind, deg: f64) -> [f64; 3] {
        weights(kind, deg.to_radians())
    }

    #[test]
    fn paper_weights_follow_eqs_78_79_and_jump_at_the_edges() {
        let inside = w_deg(BlendKind::Paper, 50.0);
        assert!((inside[0] - 0.006 / 0.0083).abs() < 1e-12);
        assert!((inside[1] - 0.0023 / 0.0083).abs() < 1e-12);
        assert_eq!(w_deg(BlendKind::Paper, 49.9), [1.0, 0.0, 0.0]);
        let mid = w_deg(BlendKind::Paper, 180.0);
        assert!((mid[1] - 0.5).abs() < 1e-12 && (mid[2] - 0.5).abs() < 1e-12);
        // interpolated between table rows: psi = 302.5 between 300 and 305
        let w = w_deg(BlendKind::Paper, 302.5);
        let (r3, r1) = (0.0053, 0.00275);
        assert!((w[2] - r1 / (r1 + r3)).abs() < 1e-12);
        assert!((w[0] - r3 / (r1 + r3)).abs() < 1e-12);
        let (jump, at) = largest_weight_jump(BlendKind::Paper, 0.01);
        assert!(jump > 0.4, "the paper blend jumps by {jump} at {at} deg");
    }

    #[test]
    fn smooth_weights_are_continuous_and_sum_to_one() {
        for k in 0..36_000 {
            let w = w_deg(BlendKind::Smooth, k as f64 * 0.01);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
        let (jump, _) = largest_weight_jump(BlendKind::Smooth, 0.01);
        // smoothstep over 20 deg: the largest slope is 1.5 / 20 per deg, i.e. 0.00075 per 0.01 deg
        assert!(jump < 0.0008, "smooth blend jumps by {jump}");
        assert_eq!(w_deg(BlendKind::Smooth, 0.0), [1.0, 0.0, 0.0]);
        assert_eq!(w_deg(BlendKind::Smooth, 120.0), [0.0, 1.0, 0.0]);
        assert_eq!(w_deg(BlendKind::Smooth, 240.0), [0.0, 0.0, 1.0]);
        assert_eq!(w_deg(BlendKind::Smooth, -90.0), [0.0, 0.0, 1.0]);
    }
}
