//! Seeded additive white Gaussian radar noise on the measured X and Y, its presets, and the
//! seeding scheme that makes every Monte Carlo run reproducible on its own.
//!
//! Presets (docs/errata.md, "Noise and statistics"):
//! - `paper` ([`NoiseSpec::Paper`]): a white-noise *intensity* `q` \[m^2 s\], default
//!   [`PAPER_NOISE_INTENSITY_M2S`] = 1e-9 m^2 s, sampled at the radar period `Ts` with per-sample
//!   variance `q / Ts` (1e-5 m^2, sigma 3.16 mm, at Ts = 1e-4 s; sigma 0.316 mm at 10 ms).
//! - `--noise-std SIGMA` ([`NoiseSpec::Sigma`]): a per-sample standard deviation in metres,
//!   whatever the radar period (a realistic radar is sigma ~ 0.1 m).
//! - `none` ([`NoiseSpec::None`]).
//!
//! Draw order: each [`RadarNoise::sample`] draws X then Y from one `ChaCha8Rng` stream seeded with
//! `seed_from_u64(seed)`, so the same seed gives the same numbers on every platform.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The paper preset: white-noise intensity \[m^2 s\] (docs/errata.md: variance q / Ts per sample).
pub const PAPER_NOISE_INTENSITY_M2S: f64 = 1e-9;

/// Bad noise settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NoiseError {
    /// Both a preset and a sigma were given.
    #[error("--noise and --noise-std are exclusive: give one of them")]
    BothGiven,
    /// A preset name that is neither `paper` nor `none`.
    #[error("--noise: unknown preset '{0}' (expected 'paper' or 'none'; use --noise-std SIGMA for a per-sample sigma in metres)")]
    UnknownPreset(String),
    /// A sigma that is negative or not finite, m.
    #[error("noise sigma must be finite and >= 0 m, got {0}")]
    BadSigma(f64),
    /// An intensity that is negative or not finite, m^2 s.
    #[error("noise intensity must be finite and >= 0 m^2 s, got {0}")]
    BadIntensity(f64),
    /// A radar period that is not positive and finite, s.
    #[error("radar period must be finite and > 0 s, got {0}")]
    BadPeriod(f64),
}

/// Which noise the radar adds to X and Y (independently, same sigma).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum NoiseSpec {
    /// No noise.
    #[default]
    None,
    /// White noise of intensity `q` \[m^2 s\]: per-sample variance `q / Ts`.
    Paper {
        /// The intensity `q`, m^2 s.
        intensity_m2s: f64,
    },
    /// Per-sample standard deviation \[m\].
    Sigma {
        /// The standard deviation, m.
        sigma_m: f64,
    },
}

impl NoiseSpec {
    /// The paper preset with q = 1e-9 m^2 s.
    pub const fn paper() -> Self {
        NoiseSpec::Paper {
            intensity_m2s: PAPER_NOISE_INTENSITY_M2S,
        }
    }

    /// From the command line: `--noise paper|none` or `--noise-std SIGMA` (not both; neither is
    /// no noise).
    pub fn from_cli(noise: Option<&str>, noise_std: Option<f64>) -> Result<NoiseSpec, NoiseError> {
        let spec = match (noise, noise_std) {
            (Some(_), Some(_)) => return Err(NoiseError::BothGiven),
            (None, None) => NoiseSpec::None,
            (None, Some(sigma_m)) => NoiseSpec::Sigma { sigma_m },
            (Some(name), None) => match name.trim().to_ascii_lowercase().as_str() {
                "paper" => NoiseSpec::paper(),
                "none" => NoiseSpec::None,
                _ => return Err(NoiseError::UnknownPreset(name.to_string())),
            },
        };
        spec.validate()?;
        Ok(spec)
    }

    /// Checks the numbers (finite, non-negative).
    pub fn validate(&self) -> Result<(), NoiseError> {
        match *self {
            NoiseSpec::None => Ok(()),
            NoiseSpec::Paper { intensity_m2s: q } if !(q.is_finite() && q >= 0.0) => {
                Err(NoiseError::BadIntensity(q))
            }
            NoiseSpec::Sigma { sigma_m: s } if !(s.is_finite() && s >= 0.0) => {
                Err(NoiseError::BadSigma(s))
            }
            _ => Ok(()),
        }
    }

    /// Per-sample standard deviation \[m\] at radar period `radar_period_s`.
    pub fn per_sample_sigma_m(&self, radar_period_s: f64) -> Result<f64, NoiseError> {
        self.validate()?;
        if !(radar_period_s.is_finite() && radar_period_s > 0.0) {
            return Err(NoiseError::BadPeriod(radar_period_s));
        }
        Ok(match *self {
            NoiseSpec::None => 0.0,
            NoiseSpec::Paper { intensity_m2s } => (intensity_m2s / radar_period_s).sqrt(),
            NoiseSpec::Sigma { sigma_m } => sigma_m,
        })
    }

    /// Short label for reports and file names: `none`, `paper`, `paper(q=...)`, `sigma=0.1m`.
    pub fn label(&self) -> String {
        match *self {
            NoiseSpec::None => "none".into(),
            NoiseSpec::Paper { intensity_m2s } if intensity_m2s == PAPER_NOISE_INTENSITY_M2S => {
                "paper".into()
            }
            NoiseSpec::Paper { intensity_m2s } => format!("paper(q={intensity_m2s:e}m2s)"),
            NoiseSpec::Sigma { sigma_m } => format!("sigma={sigma_m}m"),
        }
    }
}

impl std::fmt::Display for NoiseSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.label())
    }
}

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix.
const fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of Monte Carlo run `run_index` of scenario `scenario_index` (indices from 0):
/// `splitmix64(splitmix64(splitmix64(base_seed) ^ scenario_index) ^ run_index)`.
///
/// Any single run is reproduced by `RadarNoise::new(spec, Ts, seed_for_run(base, i, j))`; runs
/// and scenarios get unrelated streams, and the mapping is a bijection in each index.
pub const fn seed_for_run(base_seed: u64, scenario_index: u64, run_index: u64) -> u64 {
    splitmix64(splitmix64(splitmix64(base_seed) ^ scenario_index) ^ run_index)
}

/// A reproducible stream of (dx, dy) radar errors.
#[derive(Debug, Clone)]
pub struct RadarNoise {
    rng: ChaCha8Rng,
    /// `None` when sigma is 0: `sample` then returns zeros without drawing.
    normal: Option<Normal<f64>>,
    sigma_m: f64,
    seed: u64,
}

impl RadarNoise {
    /// Noise of `spec` at radar period `radar_period_s`, seeded with `seed`.
    pub fn new(spec: NoiseSpec, radar_period_s: f64, seed: u64) -> Result<Self, NoiseError> {
        let sigma_m = spec.per_sample_sigma_m(radar_period_s)?;
        Self::with_sigma(sigma_m, seed)
    }

    /// Noise with a per-sample sigma \[m\].
    pub fn with_sigma(sigma_m: f64, seed: u64) -> Result<Self, NoiseError> {
        if !(sigma_m.is_finite() && sigma_m >= 0.0) {
            return Err(NoiseError::BadSigma(sigma_m));
        }
        let normal = if sigma_m > 0.0 {
            Some(Normal::new(0.0, sigma_m).map_err(|_| NoiseError::BadSigma(sigma_m))?)
        } else {
            None
        };
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            normal,
            sigma_m,
            seed,
        })
    }

    /// The next (dx, dy) in metres.
    #[inline]
    pub fn sample(&mut self) -> (f64, f64) {
        match &self.normal {
            Some(n) => {
                let dx = n.sample(&mut self.rng);
                let dy = n.sample(&mut self.rng);
                (dx, dy)
            }
            None => (0.0, 0.0),
        }
    }

    /// The noisy measurement of the true position `(x_m, y_m)`, or `None` in a dropout.
    ///
    /// Convention: one (dx, dy) pair is drawn for **every** radar instant, dropouts included,
    /// so the noise on sample j depends only on the seed and j, not on the dropout windows
    /// (the emulator, the lab and CSV exports then produce the same numbers).
    #[inline]
    pub fn measure(&mut self, x_m: f64, y_m: f64, dropout: bool) -> Option<(f64, f64)> {
        let (dx, dy) = self.sample();
        (!dropout).then_some((x_m + dx, y_m + dy))
    }

    /// The per-sample standard deviation on each axis, m.
    pub fn sigma_m(&self) -> f64 {
        self.sigma_m
    }

    /// The seed of the noise generator.
    pub fn seed(&self) -> u64 {
        self.seed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_preset_is_1e_minus_5_m2_per_sample_at_1e_minus_4_s() {
        let sigma = NoiseSpec::paper().per_sample_sigma_m(1e-4).unwrap();
        assert!(
            (sigma * sigma - 1e-5).abs() < 1e-18,
            "variance {}",
            sigma * sigma
        );
        let sigma_100hz = NoiseSpec::paper().per_sample_sigma_m(1e-2).unwrap();
        assert!((sigma_100hz * sigma_100hz - 1e-7).abs() < 1e-20);
    }

    #[test]
    fn cli_parsing() {
        assert_eq!(NoiseSpec::from_cli(None, None), Ok(NoiseSpec::None));
        assert_eq!(NoiseSpec::from_cli(Some("none"), None), Ok(NoiseSpec::None));
        assert_eq!(
            NoiseSpec::from_cli(Some("paper"), None),
            Ok(NoiseSpec::paper())
        );
        assert_eq!(
            NoiseSpec::from_cli(None, Some(0.1)),
            Ok(NoiseSpec::Sigma { sigma_m: 0.1 })
        );
        assert_eq!(
            NoiseSpec::from_cli(Some("paper"), Some(0.1)),
            Err(NoiseError::BothGiven)
        );
        assert!(matches!(
            NoiseSpec::from_cli(Some("loud"), None),
            Err(NoiseError::UnknownPreset(_))
        ));
        assert_eq!(
            NoiseSpec::from_cli(None, Some(-1.0)),
            Err(NoiseError::BadSigma(-1.0))
        );
        assert!(NoiseSpec::from_cli(None, Some(f64::NAN)).is_err());
    }

    #[test]
    fn seeds_differ_across_runs_and_scenarios() {
        let mut seen = std::collections::HashSet::new();
        for s in 0..5 {
            for r in 0..30 {
                assert!(seen.insert(seed_for_run(42, s, r)));
            }
        }
        assert_ne!(seed_for_run(1, 0, 0), seed_for_run(2, 0, 0));
    }
}
