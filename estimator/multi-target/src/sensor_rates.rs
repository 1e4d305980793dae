//! The radar's detection probability and clutter rate, learnt from the scans with the stated
//! values as priors, so that a P_D or a clutter rate stated wrongly on the command line (users
//! rarely know either) does not skew the track scores and the association weights for long.
//!
//! * **Detection probability.** Evidence: the confirmed tracks' hits, and the misses that a
//!   later hit showed to be misses of a target still there (a run of misses that ends in the
//!   track's deletion is not counted: the target may have left). Estimate: the mean of the beta
//!   posterior, with the stated P_D as a prior worth [`PRIOR_TRACK_SCANS`] track-scans.
//! * **Clutter rate.** Evidence: the detections that gated with no track at all, per scan.
//!   Estimate: the mean of the gamma posterior, with the stated clutter per scan as a prior worth
//!   [`PRIOR_SCANS`] scans. This slightly overcounts (a vehicle's first detections, before it
//!   has a track) and slightly undercounts (clutter inside the tracks' gates, a small fraction
//!   of the view); both are small next to a rate stated a factor of 2 off.
//! * **Memory.** Both counts fade with a factor `1 - 1 / MEMORY_SCANS` per scan, so the estimates
//!   follow a radar whose conditions change (rain, a new mounting) within about a minute.

/// Weight of the stated P_D, in track-scans.
pub const PRIOR_TRACK_SCANS: f64 = 200.0;
/// Weight of the stated clutter rate, in scans.
pub const PRIOR_SCANS: f64 = 50.0;
/// Scans over which old evidence fades (a factor `1/e` after this many).
pub const MEMORY_SCANS: f64 = 600.0;
/// The learnt P_D stays within these bounds.
pub const P_DETECT_RANGE: (f64, f64) = (0.05, 0.999);

/// The online estimate of P_D and clutter per scan (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorRateEstimator {
    stated_p_detect: f64,
    stated_clutter_per_scan: f64,
    hits: f64,
    misses: f64,
    unexplained: f64,
    scans: f64,
}

impl SensorRateEstimator {
    /// Starts at the stated values (P_D in (0, 1], clutter finite and >= 0; checked by the
    /// tracker's config).
    pub fn new(stated_p_detect: f64, stated_clutter_per_scan: f64) -> Self {
        Self {
            stated_p_detect,
            stated_clutter_per_scan,
            hits: 0.0,
            misses: 0.0,
            unexplained: 0.0,
            scans: 0.0,
        }
    }

    /// One scan's evidence: confirmed tracks' `hits`, the `misses` a hit has just confirmed, and
    /// the detections that gated with no track (`unexplained`).
    pub fn add_scan(&mut self, hits: u64, misses: u64, unexplained: usize) {
        let keep = 1.0 - 1.0 / MEMORY_SCANS;
        self.hits = keep * self.hits + hits as f64;
        self.misses = keep * self.misses + misses as f64;
        self.unexplained = keep * self.unexplained + unexplained as f64;
        self.scans = keep * self.scans + 1.0;
    }

    /// The posterior mean of P_D (module docs), within [`P_DETECT_RANGE`].
    pub fn p_detect(&self) -> f64 {
        let a = PRIOR_TRACK_SCANS * self.stated_p_detect + self.hits;
        let b = PRIOR_TRACK_SCANS * (1.0 - self.stated_p_detect) + self.misses;
        (a / (a + b)).clamp(P_DETECT_RANGE.0, P_DETECT_RANGE.1)
    }

    /// The posterior mean of the clutter per scan (module docs).
    pub fn clutter_per_scan(&self) -> f64 {
        (PRIOR_SCANS * self.stated_clutter_per_scan + self.unexplained) / (PRIOR_SCANS + self.scans)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (xorshift), for Bernoulli and Poisson draws.
    struct Rng(u64);

    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }

        fn poisson(&mut self, mean: f64) -> usize {
            let (limit, mut k, mut p) = ((-mean).exp(), 0, 1.0);
            loop {
                p *= self.uniform();
                if p <= limit {
                    return k;
                }
                k += 1;
            }
        }
    }

    #[test]
    fn starts_at_the_stated_values() {
        let e = SensorRateEstimator::new(0.9, 10.0);
        assert!((e.p_detect() - 0.9).abs() < 1e-12);
        assert!((e.clutter_per_scan() - 10.0).abs() < 1e-12);
    }

    #[test]
    fn finds_the_true_rates_from_wrong_statements() {
        let (true_pd, true_clutter) = (0.8, 20.0);
        for (stated_pd, stated_clutter) in [(0.45, 10.0), (0.99, 30.0), (0.8, 20.0)] {
            let mut e = SensorRateEstimator::new(stated_pd, stated_clutter);
            let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
            // 40 confirmed tracks over 1200 scans (two minutes at 10 Hz)
            for _ in 0..1200 {
                let hits = (0..40).filter(|_| rng.uniform() < true_pd).count() as u64;
                e.add_scan(hits, 40 - hits, rng.poisson(true_clutter));
            }
            assert!(
                (e.p_detect() - true_pd).abs() < 0.01,
                "P_D {}",
                e.p_detect()
            );
            let c = e.clutter_per_scan();
            assert!((c / true_clutter - 1.0).abs() < 0.05, "clutter {c}");
        }
    }

    #[test]
    fn stays_in_range_without_hits() {
        let mut e = SensorRateEstimator::new(0.9, 0.0);
        for _ in 0..5000 {
            e.add_scan(0, 50, 0);
        }
        assert_eq!(e.p_detect(), P_DETECT_RANGE.0);
        assert_eq!(e.clutter_per_scan(), 0.0);
    }
}
