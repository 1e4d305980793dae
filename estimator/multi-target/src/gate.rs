//! Gating: which detections may belong to which track, and at what cost.
//!
//! * A prediction with an innovation covariance `S` gates by chi-square: the detection `z` is in
//!   the gate when `d^2 = (z - z_pred)^T S^-1 (z - z_pred) <= chi2` (2 degrees of freedom:
//!   [`CHI2_2DOF_99`] = 9.21 keeps 99 % of true detections, [`CHI2_2DOF_999`] = 13.82 keeps
//!   99.9 %); the pair's cost is `d^2`.
//! * A prediction without one (or with one that is not positive definite) gates by distance:
//!   in the gate when `|z - z_pred| <= distance_m`, at the cost `chi2 (|z - z_pred| /
//!   distance_m)^2`, so both kinds meet the gate at the same cost and compete fairly in one
//!   assignment.
//!
//! Not assigning a track costs `chi2` (the gate's edge), the usual global-nearest-neighbour
//! choice: any gated detection is preferred to a miss, and the assignment minimises the sum of
//! normalised squared distances ([`crate::assign`]).
//!
//! A **polar** detection ([`Detection::polar`]) against a prediction with a Gaussian state is
//! gated in its own measurement space (range, azimuth, range rate: the Doppler takes part):
//! `d^2 = nu^T S^-1 nu` with `linear::polar_innovation`, against the 3-degree-of-freedom
//! quantile of the same gate probability ([`GateConfig::chi2_for`]); against a prediction without
//! one, by its converted position as above.
//!
//! Candidates come from a spatial hash grid (`grid::Grid`) of the detections with cells as large as
//! the largest gate radius: the chi-square ellipse fits in a circle of radius `sqrt(chi2 *
//! lambda_max(S))` (for polar detections `S` grows by the largest variance of their converted
//! positions). Radii are capped at `max_radius_m` (a track whose covariance has grown past it is
//! gated by the ellipse cut to that circle), which bounds both the cell size and the work per
//! track.

use crate::assign::Edge;
use crate::filter::{Detection, PredictedState, Prediction};
use crate::grid::Grid;
use crate::parallel;

/// Chi-square quantile, 2 degrees of freedom, 99 %.
pub const CHI2_2DOF_99: f64 = 9.210_340_371_976_18;
/// Chi-square quantile, 2 degrees of freedom, 99.9 %.
pub const CHI2_2DOF_999: f64 = 13.815_510_557_964_27;

/// Chi-square quantile, 3 degrees of freedom, 99.9 %.
pub const CHI2_3DOF_999: f64 = 16.266_236_196_238_13;

/// `P(chi-square with 3 degrees of freedom <= x)`: `erf(sqrt(x / 2)) - sqrt(2 x / pi)
/// exp(-x / 2)`, with erf by Abramowitz and Stegun 7.1.26 (error below 1.5e-7).
fn chi2_3dof_cdf(x: f64) -> f64 {
    let z = (0.5 * x).sqrt();
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    erf - (2.0 * x / std::f64::consts::PI).sqrt() * (-0.5 * x).exp()
}

/// The gate's parameters (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateConfig {
    /// Chi-square threshold on the squared Mahalanobis distance (2 degrees of freedom).
    pub chi2: f64,
    /// Gate radius for predictions without a covariance.
    pub distance_m: f64,
    /// Largest gate radius.
    pub max_radius_m: f64,
}

impl GateConfig {
    /// The gate probability of `chi2` (2 degrees of freedom: `1 - exp(-chi2 / 2)`).
    pub fn probability(&self) -> f64 {
        1.0 - (-0.5 * self.chi2).exp()
    }

    /// The gate's threshold for detections of `dim` measured values: `chi2` for positions
    /// (2), the 3-degree-of-freedom quantile of the same probability for polar detections (3;
    /// by bisection, to 1e-9).
    pub fn chi2_for(&self, dim: usize) -> f64 {
        if dim != 3 {
            return self.chi2;
        }
        if self.chi2 == CHI2_2DOF_999 {
            return CHI2_3DOF_999;
        }
        let p = self.probability();
        let (mut lo, mut hi) = (0.0, 200.0);
        while hi - lo > 1e-9 {
            let mid = 0.5 * (lo + hi);
            if chi2_3dof_cdf(mid) < p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// One prediction's gate, precomputed.
#[derive(Debug, Clone, Copy)]
struct Gate<'a> {
    x_m: f64,
    y_m: f64,
    /// `S^-1` as (a, b, c) of `[[a, b], [b, c]]`, or `None` for the distance gate.
    s_inv: Option<(f64, f64, f64)>,
    radius_m: f64,
    /// The predicted state, for polar detections (borrowed: most scans have none).
    state: Option<&'a PredictedState>,
}

/// What every gate of one scan shares: the threshold of polar detections
/// ([`GateConfig::chi2_for`], computed once per scan) and the largest variance of their
/// converted positions, which widens the gates' radii (0 for position detections).
#[derive(Debug, Clone, Copy)]
struct PolarScan {
    chi2: f64,
    extra_var_m2: f64,
}

impl<'a> Gate<'a> {
    /// The gate of `p`; a polar scan widens its radius for detections less precise than the
    /// prediction's innovation covariance assumes (polar detections far from their radar).
    fn new(p: &'a Prediction, cfg: &GateConfig, polar: &PolarScan) -> Self {
        let s_inv = p.innovation_cov_m2.and_then(|s| {
            let (a, b, c) = (s[0][0], 0.5 * (s[0][1] + s[1][0]), s[1][1]);
            let det = a * c - b * b;
            (a > 0.0 && det > 0.0 && det.is_finite()).then(|| (c / det, -b / det, a / det))
        });
        let radius_m = match (s_inv, p.innovation_cov_m2) {
            (Some(_), Some(s)) => {
                let (a, b, c) = (s[0][0], 0.5 * (s[0][1] + s[1][0]), s[1][1]);
                let lambda_max = 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
                if polar.extra_var_m2 > 0.0 {
                    (polar.chi2 * (lambda_max + polar.extra_var_m2)).sqrt()
                } else {
                    (cfg.chi2 * lambda_max).sqrt()
                }
            }
            _ => cfg.distance_m,
        };
        Self {
            x_m: p.x_m,
            y_m: p.y_m,
            s_inv,
            radius_m: radius_m.min(cfg.max_radius_m),
            state: p.state.as_ref(),
        }
    }

    /// The normalised squared distance if `d` is in the gate.
    #[inline]
    fn cost(&self, d: &Detection, cfg: &GateConfig, polar: &PolarScan) -> Option<f64> {
        let (dx, dy) = (d.x_m - self.x_m, d.y_m - self.y_m);
        if dx * dx + dy * dy > self.radius_m * self.radius_m {
            return None;
        }
        if let (Some(o), Some(g)) = (&d.polar, self.state) {
            let (nu, s) = crate::linear::polar_innovation(g, o)?;
            let d2 = nu.dot(&(s.try_inverse()? * nu));
            return (d2 <= polar.chi2).then_some(d2);
        }
        let d2 = match self.s_inv {
            Some((a, b, c)) => a * dx * dx + 2.0 * b * dx * dy + c * dy * dy,
            None => cfg.chi2 * (dx * dx + dy * dy) / (cfg.distance_m * cfg.distance_m),
        };
        (d2 <= cfg.chi2).then_some(d2)
    }
}

/// The gated pairs between `predictions` (rows) and `detections` (columns), in row order, with
/// their costs (module docs); non-finite predictions and detections gate nothing. Rows are
/// spread over `threads` threads.
pub fn gated_pairs(
    predictions: &[Prediction],
    detections: &[Detection],
    cfg: &GateConfig,
    threads: usize,
) -> Vec<Edge> {
    if predictions.is_empty() || detections.is_empty() {
        return Vec::new();
    }
    let extra_var_m2 = detections
        .iter()
        .filter(|d| d.polar.is_some())
        .map(|d| d.position_var_max_m2(0.0))
        .fold(0.0f64, f64::max);
    let polar = PolarScan {
        chi2: if extra_var_m2 > 0.0 {
            cfg.chi2_for(3)
        } else {
            cfg.chi2
        },
        extra_var_m2,
    };
    let gates: Vec<Gate> = predictions
        .iter()
        .map(|p| Gate::new(p, cfg, &polar))
        .collect();
    let cell_m = gates
        .iter()
        .map(|g| g.radius_m)
        .filter(|r| r.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let points: Vec<(f64, f64)> = detections.iter().map(|d| (d.x_m, d.y_m)).collect();
    let grid = Grid::new(&points, cell_m);
    // One edge list per thread's chunk of rows (not one per row: an allocation per track).
    let mut per_chunk = parallel::map_chunks(&gates, threads, |start, chunk| {
        let mut out = Vec::with_capacity(chunk.len());
        for (i, g) in chunk.iter().enumerate() {
            let row = (start + i) as u32;
            grid.for_each_near(g.x_m, g.y_m, g.radius_m, |col| {
                if let Some(cost) = g.cost(&detections[col as usize], cfg, &polar) {
                    out.push(Edge { row, col, cost });
                }
            });
        }
        out
    });
    if per_chunk.len() == 1 {
        return per_chunk.pop().unwrap_or_default();
    }
    per_chunk.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_square_gate_uses_the_covariance_and_distance_gate_the_radius() {
        let cfg = GateConfig {
            chi2: CHI2_2DOF_99,
            distance_m: 2.0,
            max_radius_m: 50.0,
        };
        // S = diag(4, 0.25): 5 m along X is d^2 = 6.25 (in), 2 m along Y is d^2 = 16 (out).
        let p = Prediction {
            x_m: 0.0,
            y_m: 0.0,
            innovation_cov_m2: Some([[4.0, 0.0], [0.0, 0.25]]),
            state: None,
        };
        let q = Prediction {
            x_m: 100.0,
            y_m: 0.0,
            innovation_cov_m2: None,
            state: None,
        };
        let dets = [
            Detection::new(5.0, 0.0),
            Detection::new(0.0, 2.0),
            Detection::new(101.0, 1.0),
            Detection::new(103.0, 0.0),
        ];
        let e = gated_pairs(&[p, q], &dets, &cfg, 1);
        assert_eq!(e.len(), 2, "{e:?}");
        assert_eq!((e[0].row, e[0].col), (0, 0));
        assert!((e[0].cost - 6.25).abs() < 1e-12);
        assert_eq!((e[1].row, e[1].col), (1, 2));
        assert!((e[1].cost - CHI2_2DOF_99 * 2.0 / 4.0).abs() < 1e-12);
    }

    #[test]
    fn the_polar_gate_keeps_the_probability_of_the_position_gate() {
        let at = |chi2| GateConfig {
            chi2,
            distance_m: 1.0,
            max_radius_m: 1.0,
        };
        assert!((chi2_3dof_cdf(CHI2_3DOF_999) - 0.999).abs() < 1e-6);
        // 99 % at 3 degrees of freedom: 11.3449.
        assert!((at(CHI2_2DOF_99).chi2_for(3) - 11.344_866_730_144_373).abs() < 1e-4);
        assert_eq!(at(CHI2_2DOF_999).chi2_for(3), CHI2_3DOF_999);
        assert_eq!(at(CHI2_2DOF_99).chi2_for(2), CHI2_2DOF_99);
    }
}
