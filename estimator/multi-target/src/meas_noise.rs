//! The radar's detection noise, learnt from the tracks' innovations: a robust innovation-based
//! estimate, so that a sigma stated wrongly on the command line (or a radar noisier than its
//! data sheet) does not make the gates too tight or the filters too trusting.
//!
//! A sample is one confirmed track's innovation `nu = z - z_pred` at a scan where the track and
//! the detection gated only each other (no clutter or other vehicle near), with the track's
//! predicted position variance `p` (the innovation covariance less the noise variance the
//! prediction assumed), both per axis: `nu2 = |nu|^2 / 2`, `p = (S_xx + S_yy) / 2 - r_assumed`.
//! If the detections' per-axis variance is `r`, `nu2 / (p + r)` is distributed as half a
//! chi-square with two degrees of freedom, an exponential of mean 1 and median `ln 2`. The
//! estimate is the `r` for which the **median** of `nu2_i / (p_i + r)` over the last
//! [`WINDOW`] samples is `ln 2` (found by bisection; the median is monotone in `r`). The median
//! ignores the minority of samples spoilt by a manoeuvre the motion model did not expect, a
//! detection of the wrong vehicle or the gate's truncation.

use std::collections::VecDeque;

/// Samples the estimate is taken over (the most recent ones).
pub const WINDOW: usize = 1000;
/// Samples needed before the first estimate replaces the stated sigma.
pub const MIN_SAMPLES: usize = 50;
/// The estimate is refreshed after this many new samples.
pub const REFRESH_SAMPLES: usize = 50;
/// The estimate stays within this factor of the stated sigma (either way).
pub const MAX_FACTOR: f64 = 10.0;

/// The robust innovation-based estimate of the per-axis detection noise (module docs).
#[derive(Debug, Clone)]
pub struct MeasNoiseEstimator {
    stated_sigma_m: f64,
    sigma_m: f64,
    samples: VecDeque<(f64, f64)>,
    since_refresh: usize,
}

impl MeasNoiseEstimator {
    /// Starts at the stated per-axis sigma (finite and > 0, checked by the tracker's config).
    pub fn new(stated_sigma_m: f64) -> Self {
        Self {
            stated_sigma_m,
            sigma_m: stated_sigma_m,
            samples: VecDeque::with_capacity(WINDOW),
            since_refresh: 0,
        }
    }

    /// The current per-axis sigma: the stated one until [`MIN_SAMPLES`] samples are in.
    pub fn sigma_m(&self) -> f64 {
        self.sigma_m
    }

    /// Samples held.
    #[cfg(test)]
    pub fn n_samples(&self) -> usize {
        self.samples.len()
    }

    /// Adds one sample: the innovation `nu_m` and the innovation covariance `s_m2` of a
    /// prediction made with per-axis noise variance `r_assumed_m2`. Non-finite samples are
    /// ignored.
    pub fn add(&mut self, nu_m: [f64; 2], s_m2: [[f64; 2]; 2], r_assumed_m2: f64) {
        let nu2 = 0.5 * (nu_m[0] * nu_m[0] + nu_m[1] * nu_m[1]);
        let p = (0.5 * (s_m2[0][0] + s_m2[1][1]) - r_assumed_m2).max(0.0);
        if !(nu2.is_finite() && p.is_finite()) {
            return;
        }
        if self.samples.len() == WINDOW {
            self.samples.pop_front();
        }
        self.samples.push_back((nu2, p));
        self.since_refresh += 1;
    }

    /// Re-estimates when [`REFRESH_SAMPLES`] new samples have come in since the last estimate
    /// (and at least [`MIN_SAMPLES`] are held); returns whether the sigma changed.
    pub fn refresh(&mut self) -> bool {
        if self.samples.len() < MIN_SAMPLES || self.since_refresh < REFRESH_SAMPLES {
            return false;
        }
        self.since_refresh = 0;
        let lo = self.stated_sigma_m / MAX_FACTOR;
        let hi = self.stated_sigma_m * MAX_FACTOR;
        let sigma = self.solve(lo * lo, hi * hi).sqrt();
        let changed = sigma != self.sigma_m;
        self.sigma_m = sigma;
        changed
    }

    /// The variance in `[lo, hi]` at which the median normalised innovation is `ln 2`
    /// (geometric bisection; the median falls as the variance grows).
    fn solve(&self, mut lo: f64, mut hi: f64) -> f64 {
        for _ in 0..40 {
            let mid = (lo * hi).sqrt();
            if self.median_ratio_above_ln2(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo * hi).sqrt()
    }

    /// Whether the median of `nu2 / (p + r_m2)` over the samples (the one of rank `len / 2`)
    /// exceeds `ln 2`: counted, not selected, as it exceeds it exactly when at most `len / 2`
    /// of the ratios are at or below `ln 2` (one pass, no sort per bisection step).
    fn median_ratio_above_ln2(&self, r_m2: f64) -> bool {
        let at_or_below = self
            .samples
            .iter()
            .filter(|&&(nu2, p)| nu2 / (p + r_m2) <= std::f64::consts::LN_2)
            .count();
        at_or_below <= self.samples.len() / 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Feeds `n` innovations of true per-axis noise `sigma_true` on top of a prediction of
    /// variance `p`, a share `outliers` of them replaced by innovations 5x wider, then refreshes.
    fn feed_n(
        est: &mut MeasNoiseEstimator,
        rng: &mut ChaCha8Rng,
        n: usize,
        sigma_true: f64,
        outliers: f64,
    ) {
        let p = 0.02;
        let r_assumed = est.sigma_m().powi(2);
        for _ in 0..n {
            let wide = rng.random_bool(outliers);
            let s = (p + sigma_true * sigma_true).sqrt() * if wide { 5.0 } else { 1.0 };
            let n = Normal::new(0.0, s).unwrap();
            let nu = [n.sample(rng), n.sample(rng)];
            est.add(nu, [[p + r_assumed, 0.0], [0.0, p + r_assumed]], r_assumed);
        }
        est.refresh();
    }

    #[test]
    fn the_counted_median_test_agrees_with_the_selected_median() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [51, 400, WINDOW + 37] {
            let mut est = MeasNoiseEstimator::new(0.5);
            for _ in 0..n {
                let nu = [rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)];
                let s = rng.random_range(0.25..0.6);
                est.add(nu, [[s, 0.0], [0.0, s]], 0.25);
            }
            for r_m2 in [0.01, 0.1, 0.2, 0.25, 0.3, 0.5, 1.0, 3.0] {
                let mut ratios: Vec<f64> = est
                    .samples
                    .iter()
                    .map(|&(nu2, p)| nu2 / (p + r_m2))
                    .collect();
                let mid = ratios.len() / 2;
                let (_, m, _) = ratios.select_nth_unstable_by(mid, f64::total_cmp);
                let selected = *m > std::f64::consts::LN_2;
                assert_eq!(
                    est.median_ratio_above_ln2(r_m2),
                    selected,
                    "n {n}, r {r_m2}"
                );
            }
        }
    }

    /// [`feed_n`] with [`REFRESH_SAMPLES`] innovations.
    fn feed(est: &mut MeasNoiseEstimator, rng: &mut ChaCha8Rng, sigma_true: f64, outliers: f64) {
        feed_n(est, rng, REFRESH_SAMPLES, sigma_true, outliers);
    }

    #[test]
    fn the_stated_sigma_holds_until_enough_samples() {
        let mut est = MeasNoiseEstimator::new(0.5);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        feed_n(&mut est, &mut rng, MIN_SAMPLES - 1, 1.0, 0.0);
        assert_eq!(est.sigma_m(), 0.5);
        assert_eq!(est.n_samples(), MIN_SAMPLES - 1);
        feed_n(&mut est, &mut rng, 1, 1.0, 0.0);
        assert!(est.sigma_m() > 0.8, "{}", est.sigma_m());
    }

    #[test]
    fn a_wrong_sigma_is_corrected_either_way_despite_outliers() {
        for (stated, truth) in [(0.25, 0.5), (1.0, 0.5), (0.5, 0.5)] {
            let mut est = MeasNoiseEstimator::new(stated);
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            // Two windows of samples, refreshed on the way.
            for _ in 0..2 * WINDOW / REFRESH_SAMPLES {
                feed(&mut est, &mut rng, truth, 0.15);
            }
            let rel = est.sigma_m() / truth;
            assert!(
                (0.93..1.12).contains(&rel),
                "stated {stated}: {} against {truth}",
                est.sigma_m()
            );
        }
    }

    #[test]
    fn the_estimate_stays_within_the_factor_of_the_stated_sigma() {
        let mut est = MeasNoiseEstimator::new(0.01);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..5 {
            feed(&mut est, &mut rng, 1.0, 0.0);
        }
        assert!((est.sigma_m() - 0.1).abs() < 1e-9, "{}", est.sigma_m());
        let mut est = MeasNoiseEstimator::new(0.5);
        for _ in 0..3 {
            est.add([f64::NAN, 0.0], [[1.0, 0.0], [0.0, 1.0]], 0.25);
        }
        assert_eq!(est.n_samples(), 0);
    }
}
