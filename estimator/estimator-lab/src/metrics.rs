//! Error statistics used by the lab and the filter tests: RMS, mean, sample standard deviation,
//! maximum absolute value (one at a time, or all four in one pass: [`Moments`]), MATLAB's
//! `meanfreq` (a real-input FFT, [`MeanFreq`]), Welch's unequal-variance t-test (on samples and
//! on summary statistics, the way the paper's Table VII was computed), and the normalised
//! estimation error squared (NEES) with its chi-square acceptance band.
//!
//! Conventions: the scalar statistics take `&[f64]` and return `f64`; an empty slice gives NaN
//! (and [`std()`] of fewer than two samples gives NaN), any NaN in the input propagates to the
//! result, so a diverged run can never hide behind a finite number. Functions that can fail for
//! reasons a caller must handle (t-tests, mean frequency, NEES) return [`MetricsError`].

use std::cell::RefCell;
use std::sync::Arc;

use nalgebra::{SMatrix, SVector};
use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};
use statrs::distribution::{ChiSquared, ContinuousCDF, StudentsT};

/// Why a statistic could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// Too few values.
    #[error("sample '{which}' has {n} value(s); at least {needed} are needed")]
    TooFewSamples {
        /// The sample's name.
        which: &'static str,
        /// Values it has.
        n: usize,
        /// Values needed.
        needed: usize,
    },
    /// A value that is not finite.
    #[error("sample '{which}' contains a non-finite value at index {index}")]
    NonFinite {
        /// The sample's name.
        which: &'static str,
        /// Its index.
        index: usize,
    },
    /// A summary statistic that is not finite (or out of range).
    #[error("summary statistic '{which}' = {value} is invalid (must be finite{extra})")]
    BadStatistic {
        /// The statistic's name.
        which: &'static str,
        /// Its value.
        value: f64,
        /// What else it must be.
        extra: &'static str,
    },
    /// A sample rate that is not positive and finite, Hz.
    #[error("sample rate fs_hz = {0} must be positive and finite")]
    BadSampleRate(f64),
    /// The signal is zero throughout.
    #[error("the signal has zero power: its mean frequency is undefined")]
    ZeroPower,
    /// The FFT failed.
    #[error("FFT failed: {0}")]
    Fft(String),
    /// A covariance that is not positive definite.
    #[error("the covariance is not positive definite")]
    NotPositiveDefinite,
    /// A confidence not in (0, 1) or degrees of freedom not positive.
    #[error("chi-square band needs 0 < confidence < 1 and dof > 0 (got confidence {confidence}, dof {dof})")]
    BadBand {
        /// The confidence.
        confidence: f64,
        /// The degrees of freedom.
        dof: f64,
    },
}

/// Arithmetic mean; NaN for an empty slice.
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Root mean square, `sqrt(sum(x^2) / n)`; NaN for an empty slice.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Sample standard deviation with Bessel's correction (divides by `n - 1`, like MATLAB's `std`),
/// computed in two passes for accuracy. NaN for fewer than two samples.
pub fn std(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return f64::NAN;
    }
    let m = mean(x);
    let ss: f64 = x.iter().map(|v| (v - m) * (v - m)).sum();
    (ss / (x.len() - 1) as f64).sqrt()
}

/// Largest absolute value; NaN for an empty slice or if any element is NaN.
pub fn max_abs(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut best = 0.0_f64;
    for v in x {
        if v.is_nan() {
            return f64::NAN;
        }
        best = best.max(v.abs());
    }
    best
}

/// The scalar statistics of one error signal, from one pass over it plus one for the deviations.
///
/// Every field is bit-for-bit what the function of the same name returns ([`mean`], [`rms`],
/// [`std()`], [`max_abs`]): the sums run in the same order, only interleaved, so three dependency
/// chains overlap instead of running one after the other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// Mean.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// Standard deviation.
    pub std: f64,
    /// Largest absolute value.
    pub max_abs: f64,
}

impl Moments {
    const NAN: Moments = Moments {
        mean: f64::NAN,
        rms: f64::NAN,
        std: f64::NAN,
        max_abs: f64::NAN,
    };

    /// The statistics of `x` (NaN conventions as for the single functions).
    pub fn of(x: &[f64]) -> Moments {
        let [m] = Self::of_each([x]);
        m
    }

    /// The statistics of `N` signals of one length (a run's three error signals), each exactly
    /// as [`Moments::of`] gives it: walking the signals side by side keeps `2 N` independent
    /// sums in flight instead of one. Signals of different lengths are done one by one.
    // The index walks all N signals at once, which is the point: iterators would walk one.
    #[allow(clippy::needless_range_loop)]
    pub fn of_each<const N: usize>(signals: [&[f64]; N]) -> [Moments; N] {
        let n = signals.first().map_or(0, |x| x.len());
        if signals.iter().any(|x| x.len() != n) {
            return signals.map(|x| Self::of_each([x])[0]);
        }
        if n == 0 {
            return [Self::NAN; N];
        }
        // The sums start where `Iterator::sum` starts (-0.0), so that even signed zeros agree.
        let (mut sum, mut sum_sq, mut best) = ([-0.0_f64; N], [-0.0_f64; N], [0.0_f64; N]);
        let mut any_nan = [false; N];
        for k in 0..n {
            for i in 0..N {
                let v = signals[i][k];
                sum[i] += v;
                sum_sq[i] += v * v;
                any_nan[i] |= v.is_nan();
                // |v| is never NaN here unless v is, and then the result is NaN anyway; for the
                // others this is f64::max (abs never gives -0.0).
                let a = v.abs();
                if a > best[i] {
                    best[i] = a;
                }
            }
        }
        let len = n as f64;
        let mean = sum.map(|s| s / len);
        let mut ss = [-0.0_f64; N];
        if n >= 2 {
            for k in 0..n {
                for i in 0..N {
                    let d = signals[i][k] - mean[i];
                    ss[i] += d * d;
                }
            }
        }
        std::array::from_fn(|i| Moments {
            mean: mean[i],
            rms: (sum_sq[i] / len).sqrt(),
            std: if n < 2 {
                f64::NAN
            } else {
                (ss[i] / (len - 1.0)).sqrt()
            },
            max_abs: if any_nan[i] { f64::NAN } else { best[i] },
        })
    }
}

/// MATLAB `meanfreq(x, fs)` with a reusable real-input FFT plan and scratch buffers.
///
/// Definition (MathWorks documentation of `meanfreq`, "Algorithms"): the power spectrum is the
/// periodogram of `x` with a **rectangular** window and as many DFT points as samples; the mean
/// frequency is `sum(f .* P) / sum(P)` over the one-sided frequencies `f_k = k fs / n`,
/// `k = 0 ..= floor(n / 2)`. The mean of `x` is **not** removed (a DC offset pulls the result
/// toward 0 Hz). The one-sided periodogram doubles every bin except DC and (for even `n`) the
/// Nyquist bin; the `1 / (fs n)` scale and the uniform bin width cancel in the ratio.
/// (The Kaiser window with beta = 38 appears only in one of MATLAB's documentation examples,
/// where the periodogram is computed by hand; `meanfreq(x, fs)` itself does not use it.)
///
/// Only the `floor(n / 2) + 1` one-sided bins are needed, so the DFT is a real-to-complex one
/// (`realfft`: a complex FFT of half the length plus one twiddle pass), about half the work of
/// the complex FFT of `n` points. The bins agree with the complex FFT's to round-off.
pub struct MeanFreq {
    planner: RealFftPlanner<f64>,
    fft: Option<Arc<dyn RealToComplex<f64>>>,
    input: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Default for MeanFreq {
    fn default() -> Self {
        Self::new()
    }
}

impl MeanFreq {
    /// A planner with no FFT planned yet.
    pub fn new() -> Self {
        Self {
            planner: RealFftPlanner::new(),
            fft: None,
            input: Vec::new(),
            spectrum: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Mean frequency of `x` sampled at `fs_hz`, in Hz.
    pub fn compute(&mut self, x: &[f64], fs_hz: f64) -> Result<f64, MetricsError> {
        let mut input = std::mem::take(&mut self.input);
        input.clear();
        input.extend_from_slice(x);
        let out = self.compute_in_place(&mut input, fs_hz);
        self.input = input;
        out
    }

    /// [`MeanFreq::compute`] that uses `x` itself as the FFT's input buffer: `x` holds garbage
    /// afterwards. Saves a copy when the signal is not needed any more.
    pub fn compute_in_place(&mut self, x: &mut [f64], fs_hz: f64) -> Result<f64, MetricsError> {
        if !(fs_hz > 0.0 && fs_hz.is_finite()) {
            return Err(MetricsError::BadSampleRate(fs_hz));
        }
        let n = x.len();
        if n < 2 {
            return Err(MetricsError::TooFewSamples {
                which: "x",
                n,
                needed: 2,
            });
        }
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(MetricsError::NonFinite { which: "x", index });
        }
        let fft = match &self.fft {
            Some(fft) if fft.len() == n => Arc::clone(fft),
            _ => {
                let fft = self.planner.plan_fft_forward(n);
                self.fft = Some(Arc::clone(&fft));
                fft
            }
        };
        let half = n / 2;
        self.spectrum.clear();
        self.spectrum.resize(half + 1, Complex::new(0.0, 0.0));
        self.scratch
            .resize(fft.get_scratch_len(), Complex::new(0.0, 0.0));
        // The buffer lengths are the plan's own, so this does not fail in practice.
        fft.process_with_scratch(x, &mut self.spectrum, &mut self.scratch)
            .map_err(|e| MetricsError::Fft(e.to_string()))?;

        let df = fs_hz / n as f64;
        let (mut num, mut den) = (0.0_f64, 0.0_f64);
        for (k, c) in self.spectrum.iter().enumerate() {
            let p = c.norm_sqr();
            let doubled = k != 0 && !(n & 1 == 0 && k == half);
            let w = if doubled { 2.0 * p } else { p };
            num += w * (k as f64 * df);
            den += w;
        }
        if den <= 0.0 {
            return Err(MetricsError::ZeroPower);
        }
        Ok(num / den)
    }
}

thread_local! {
    static MEAN_FREQ: RefCell<MeanFreq> = RefCell::new(MeanFreq::new());
}

/// [`MeanFreq::compute`] with a per-thread cached planner (safe to call from rayon workers).
pub fn mean_freq_hz(x: &[f64], fs_hz: f64) -> Result<f64, MetricsError> {
    MEAN_FREQ.with(|mf| mf.borrow_mut().compute(x, fs_hz))
}

/// Result of a two-sided Welch t-test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TTest {
    /// `(mean_a - mean_b) / sqrt(var_a / n_a + var_b / n_b)`.
    pub t: f64,
    /// Welch-Satterthwaite degrees of freedom.
    pub dof: f64,
    /// `P(|T| >= |t|)` for Student's t with `dof` degrees of freedom.
    pub p_two_sided: f64,
}

/// Welch's unequal-variance t-test on two samples (each needs at least two finite values).
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Result<TTest, MetricsError> {
    for (which, s) in [("a", a), ("b", b)] {
        if s.len() < 2 {
            return Err(MetricsError::TooFewSamples {
                which,
                n: s.len(),
                needed: 2,
            });
        }
        if let Some(index) = s.iter().position(|v| !v.is_finite()) {
            return Err(MetricsError::NonFinite { which, index });
        }
    }
    welch_t_test_from_stats(mean(a), std(a), a.len(), mean(b), std(b), b.len())
}

/// Welch's t-test from summary statistics (means, sample standard deviations, sizes).
///
/// Edge case: if both standard deviations are zero the test is degenerate; we return
/// `p = 1, t = 0` when the means are equal and `p = 0, t = +-inf` otherwise, with
/// `dof = n_a + n_b - 2` (the pooled value, since Welch-Satterthwaite is 0/0 there).
pub fn welch_t_test_from_stats(
    mean_a: f64,
    sd_a: f64,
    n_a: usize,
    mean_b: f64,
    sd_b: f64,
    n_b: usize,
) -> Result<TTest, MetricsError> {
    for (which, n) in [("a", n_a), ("b", n_b)] {
        if n < 2 {
            return Err(MetricsError::TooFewSamples {
                which,
                n,
                needed: 2,
            });
        }
    }
    for (which, value) in [("mean_a", mean_a), ("mean_b", mean_b)] {
        if !value.is_finite() {
            return Err(MetricsError::BadStatistic {
                which,
                value,
                extra: "",
            });
        }
    }
    for (which, value) in [("sd_a", sd_a), ("sd_b", sd_b)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(MetricsError::BadStatistic {
                which,
                value,
                extra: " and >= 0",
            });
        }
    }
    let (na, nb) = (n_a as f64, n_b as f64);
    let (va, vb) = (sd_a * sd_a / na, sd_b * sd_b / nb);
    let diff = mean_a - mean_b;
    if va + vb == 0.0 {
        let dof = na + nb - 2.0;
        return Ok(if diff == 0.0 {
            TTest {
                t: 0.0,
                dof,
                p_two_sided: 1.0,
            }
        } else {
            TTest {
                t: diff.signum() * f64::INFINITY,
                dof,
                p_two_sided: 0.0,
            }
        });
    }
    let t = diff / (va + vb).sqrt();
    let dof = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let dist = StudentsT::new(0.0, 1.0, dof).map_err(|_| MetricsError::BadStatistic {
        which: "dof",
        value: dof,
        extra: " and > 0",
    })?;
    // sf is computed from the regularised incomplete beta directly, so tiny p-values keep their
    // relative precision (1 - cdf would round them to 0).
    let p = (2.0 * dist.sf(t.abs())).min(1.0);
    Ok(TTest {
        t,
        dof,
        p_two_sided: p,
    })
}

/// NEES `e' P^-1 e` of one error vector against its covariance (via Cholesky).
pub fn nees<const N: usize>(
    error: &[f64; N],
    covariance: &SMatrix<f64, N, N>,
) -> Result<f64, MetricsError> {
    let chol = covariance
        .cholesky()
        .ok_or(MetricsError::NotPositiveDefinite)?;
    let e = SVector::<f64, N>::from_column_slice(error);
    let y = chol.l().solve_lower_triangular(&e);
    match y {
        Some(y) if y.iter().all(|v| v.is_finite()) => Ok(y.norm_squared()),
        _ => Err(MetricsError::NotPositiveDefinite),
    }
}

/// NEES of a state whose covariance is given only by its diagonal (e.g. `StateEstimate.variance`).
pub fn nees_diagonal<const N: usize>(
    error: &[f64; N],
    variance: &[f64; N],
) -> Result<f64, MetricsError> {
    let mut s = 0.0;
    for (e, v) in error.iter().zip(variance) {
        if !(*v > 0.0 && v.is_finite()) {
            return Err(MetricsError::NotPositiveDefinite);
        }
        s += e * e / v;
    }
    Ok(s)
}

/// Average of NEES values; NaN for an empty slice.
pub fn average_nees(values: &[f64]) -> f64 {
    mean(values)
}

/// Two-sided acceptance band `[lo, hi]` for the average of `n_samples` independent NEES values of
/// a `dim`-dimensional consistent estimator: `n_samples * average ~ chi2(n_samples * dim)`, so
/// the band is the `(1 -+ confidence) / 2` quantiles of that chi-square divided by `n_samples`.
///
/// NEES values taken from one run at successive instants are correlated; for them pass the number
/// of *independent* runs: the variance of a time-average of equally distributed, correlated
/// run-averages never exceeds that of one instant's run-average, so the band stays honest
/// (conservative when the instants are nearly independent).
pub fn nees_band(
    dim: usize,
    n_samples: usize,
    confidence: f64,
) -> Result<(f64, f64), MetricsError> {
    let dof = (dim * n_samples) as f64;
    if !(confidence > 0.0 && confidence < 1.0 && dof > 0.0) {
        return Err(MetricsError::BadBand { confidence, dof });
    }
    let chi = ChiSquared::new(dof).map_err(|_| MetricsError::BadBand { confidence, dof })?;
    let alpha = 1.0 - confidence;
    let n = n_samples as f64;
    Ok((
        chi.inverse_cdf(alpha / 2.0) / n,
        chi.inverse_cdf(1.0 - alpha / 2.0) / n,
    ))
}

/// Chi-square quantile with `dof` degrees of freedom (e.g. innovation gates).
pub fn chi_square_quantile(dof: f64, probability: f64) -> Result<f64, MetricsError> {
    if !(probability > 0.0 && probability < 1.0 && dof > 0.0 && dof.is_finite()) {
        return Err(MetricsError::BadBand {
            confidence: probability,
            dof,
        });
    }
    let chi = ChiSquared::new(dof).map_err(|_| MetricsError::BadBand {
        confidence: probability,
        dof,
    })?;
    Ok(chi.inverse_cdf(probability))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn scalar_statistics() {
        let x = [1.0, -2.0, 3.0, -4.0];
        assert!((mean(&x) - (-0.5)).abs() < 1e-15);
        assert!((rms(&x) - (30.0_f64 / 4.0).sqrt()).abs() < 1e-15);
        // sum of squared deviations = 1.5^2 + 1.5^2 + 3.5^2 + 3.5^2 = 29; / 3
        assert!((std(&x) - (29.0_f64 / 3.0).sqrt()).abs() < 1e-14);
        assert_eq!(max_abs(&x), 4.0);
        assert!(mean(&[]).is_nan() && rms(&[]).is_nan() && max_abs(&[]).is_nan());
        assert!(std(&[1.0]).is_nan());
        assert!(max_abs(&[1.0, f64::NAN, 2.0]).is_nan());
        assert!(rms(&[1.0, f64::NAN]).is_nan());
    }

    #[test]
    fn moments_are_bit_for_bit_the_single_statistics() {
        let signals: [Vec<f64>; 3] = [
            (0..1001)
                .map(|k| (k as f64 * 0.37).sin() * 1e-3 + 2e-4)
                .collect(),
            (0..1001)
                .map(|k| -((k * 7919 % 113) as f64) * 0.01)
                .collect(),
            (0..1001).map(|k| 1e9 + (k % 2) as f64).collect(),
        ];
        let each = Moments::of_each([&signals[0][..], &signals[1][..], &signals[2][..]]);
        for (x, m) in signals.iter().zip(each) {
            let one = Moments::of(x);
            assert_eq!(m, one);
            assert_eq!(m.mean.to_bits(), mean(x).to_bits());
            assert_eq!(m.rms.to_bits(), rms(x).to_bits());
            assert_eq!(m.std.to_bits(), std(x).to_bits());
            assert_eq!(m.max_abs.to_bits(), max_abs(x).to_bits());
        }
        let nan = Moments::of(&[1.0, f64::NAN, -3.0]);
        assert!(nan.mean.is_nan() && nan.rms.is_nan() && nan.std.is_nan() && nan.max_abs.is_nan());
        let empty = Moments::of(&[]);
        assert!(empty.mean.is_nan() && empty.max_abs.is_nan());
        assert!(Moments::of(&[-0.0, -0.0]).mean.is_sign_negative());
        let single = Moments::of(&[-2.0]);
        assert_eq!((single.mean, single.rms, single.max_abs), (-2.0, 2.0, 2.0));
        assert!(single.std.is_nan());
        // Different lengths fall back to one at a time.
        let [a, b] = Moments::of_each([&[1.0, 2.0][..], &[3.0][..]]);
        assert_eq!((a.mean, b.mean), (1.5, 3.0));
    }

    #[test]
    fn std_is_accurate_with_a_large_offset() {
        let x: Vec<f64> = (0..1000).map(|i| 1e9 + (i % 2) as f64).collect();
        // values 1e9 and 1e9 + 1 alternating: sd = sqrt(0.25 * n / (n - 1))
        let expect = (0.25 * 1000.0 / 999.0_f64).sqrt();
        assert!((std(&x) - expect).abs() < 1e-9, "{}", std(&x));
    }

    fn sine(f0: f64, fs: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| (2.0 * PI * f0 * k as f64 / fs).sin())
            .collect()
    }

    #[test]
    fn mean_freq_of_an_on_bin_sinusoid_is_its_frequency() {
        let (fs, n) = (1000.0, 2000);
        let f0 = 37.5; // bin 75
        let f = mean_freq_hz(&sine(f0, fs, n), fs).unwrap();
        assert!((f - f0).abs() < 1e-9, "{f}");
    }

    #[test]
    fn mean_freq_of_an_off_bin_sinusoid_is_close() {
        // Rectangular-window leakage biases the mean; with 10 000 samples it is well under 1 %.
        let (fs, n) = (10_000.0, 10_000);
        let f0 = 123.37;
        let f = mean_freq_hz(&sine(f0, fs, n), fs).unwrap();
        assert!((f - f0).abs() / f0 < 0.01, "{f}");
    }

    #[test]
    fn mean_freq_keeps_the_mean() {
        let (fs, n) = (1000.0, 1000);
        let mut x = sine(100.0, fs, n);
        // DC of 1 has power n^2 at bin 0 (undoubled); the unit sine has 2 (n/2)^2 one-sided.
        for v in &mut x {
            *v += 1.0;
        }
        let f = mean_freq_hz(&x, fs).unwrap();
        let expect = 100.0 * 0.5 / (1.0 + 0.5);
        assert!((f - expect).abs() < 1e-9, "{f} vs {expect}");
    }

    #[test]
    fn mean_freq_of_white_noise_is_a_quarter_of_fs() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let fs = 1000.0;
        let x: Vec<f64> = (0..100_000).map(|_| normal.sample(&mut rng)).collect();
        let f = mean_freq_hz(&x, fs).unwrap();
        // Each of the ~5e4 bins has an exponential power; the relative spread of the ratio is
        // about sqrt(1/3 / 5e4) / (1/2) ~ 0.5 %; allow 2 %.
        assert!((f - fs / 4.0).abs() / (fs / 4.0) < 0.02, "{f}");
    }

    #[test]
    fn mean_freq_rejects_bad_input() {
        assert_eq!(
            mean_freq_hz(&[1.0, 2.0], 0.0),
            Err(MetricsError::BadSampleRate(0.0))
        );
        assert!(matches!(
            mean_freq_hz(&[1.0], 10.0),
            Err(MetricsError::TooFewSamples { .. })
        ));
        assert_eq!(
            mean_freq_hz(&[1.0, f64::NAN], 10.0),
            Err(MetricsError::NonFinite {
                which: "x",
                index: 1
            })
        );
        assert_eq!(mean_freq_hz(&[0.0; 8], 10.0), Err(MetricsError::ZeroPower));
    }

    /// `meanfreq` from a direct O(n^2) DFT, the definition itself.
    fn mean_freq_by_definition(x: &[f64], fs: f64) -> f64 {
        let n = x.len();
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..=n / 2 {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, v) in x.iter().enumerate() {
                let phase = -2.0 * PI * (k * j % n) as f64 / n as f64;
                re += v * phase.cos();
                im += v * phase.sin();
            }
            let p = re * re + im * im;
            let w = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                p
            } else {
                2.0 * p
            };
            num += w * k as f64 * fs / n as f64;
            den += w;
        }
        num / den
    }

    #[test]
    fn the_real_fft_matches_the_definition_for_even_and_odd_lengths() {
        for n in [2, 3, 8, 9, 250, 251, 1000, 1001] {
            let x: Vec<f64> = (0..n)
                .map(|k| 0.3 + (k as f64 * 0.7).sin() + ((k * 7919) % 31) as f64 * 0.01)
                .collect();
            let fast = mean_freq_hz(&x, 1000.0).unwrap();
            let slow = mean_freq_by_definition(&x, 1000.0);
            assert!(
                (fast - slow).abs() <= 1e-9 * slow.abs(),
                "n {n}: {fast} vs {slow}"
            );
            let mut y = x.clone();
            assert_eq!(
                MeanFreq::new().compute_in_place(&mut y, 1000.0).unwrap(),
                fast
            );
        }
    }

    #[test]
    fn mean_freq_reuses_and_replans_across_lengths() {
        let mut mf = MeanFreq::new();
        let a = mf.compute(&sine(50.0, 1000.0, 1000), 1000.0).unwrap();
        let b = mf.compute(&sine(50.0, 1000.0, 2000), 1000.0).unwrap();
        let c = mf.compute(&sine(50.0, 1000.0, 1000), 1000.0).unwrap();
        assert!((a - 50.0).abs() < 1e-9 && (b - 50.0).abs() < 1e-9 && a == c);
    }

    #[test]
    fn welch_matches_a_hand_computation() {
        // a: mean 2, var 2.5 (n 5); b: mean 5, var 1.0 (n 4)
        let a = [0.0, 1.0, 2.0, 3.0, 4.0];
        let b = [4.0, 4.5, 5.5, 6.0];
        let vb = std(&b).powi(2) / 4.0;
        let va = 2.5 / 5.0;
        let r = welch_t_test(&a, &b).unwrap();
        assert!((r.t - (2.0 - 5.0) / (va + vb).sqrt()).abs() < 1e-12);
        let dof = (va + vb).powi(2) / (va * va / 4.0 + vb * vb / 3.0);
        assert!((r.dof - dof).abs() < 1e-12);
        // symmetric in a and b
        let s = welch_t_test(&b, &a).unwrap();
        assert!((s.t + r.t).abs() < 1e-12 && (s.p_two_sided - r.p_two_sided).abs() < 1e-15);
        assert!(r.p_two_sided > 0.0 && r.p_two_sided < 0.05);
    }

    #[test]
    fn welch_p_value_against_known_student_t_quantiles() {
        // With equal sizes and variances dof = 2n - 2; t_{0.975}(18) = 2.100922
        let n = 10;
        let sd = 1.0;
        let se = (2.0 * sd * sd / n as f64).sqrt();
        let r = welch_t_test_from_stats(2.100922 * se, sd, n, 0.0, sd, n).unwrap();
        assert!((r.dof - 18.0).abs() < 1e-12);
        assert!((r.p_two_sided - 0.05).abs() < 1e-6, "{}", r.p_two_sided);
    }

    #[test]
    fn welch_edge_cases() {
        let same = welch_t_test_from_stats(1.0, 0.0, 5, 1.0, 0.0, 7).unwrap();
        assert_eq!((same.t, same.p_two_sided, same.dof), (0.0, 1.0, 10.0));
        let differ = welch_t_test_from_stats(1.0, 0.0, 5, 2.0, 0.0, 7).unwrap();
        assert_eq!(differ.p_two_sided, 0.0);
        assert_eq!(differ.t, f64::NEG_INFINITY);
        assert!(matches!(
            welch_t_test(&[1.0], &[1.0, 2.0]),
            Err(MetricsError::TooFewSamples {
                which: "a",
                n: 1,
                ..
            })
        ));
        assert!(matches!(
            welch_t_test_from_stats(0.0, 1.0, 3, 0.0, 1.0, 1),
            Err(MetricsError::TooFewSamples { which: "b", .. })
        ));
        assert!(matches!(
            welch_t_test_from_stats(0.0, -1.0, 3, 0.0, 1.0, 3),
            Err(MetricsError::BadStatistic { which: "sd_a", .. })
        ));
        assert!(matches!(
            welch_t_test(&[1.0, 2.0], &[1.0, f64::INFINITY]),
            Err(MetricsError::NonFinite {
                which: "b",
                index: 1
            })
        ));
    }

    #[test]
    fn tiny_p_values_keep_relative_precision() {
        let r = welch_t_test_from_stats(10.0, 1.0, 30, 0.0, 1.0, 30).unwrap();
        assert!(
            r.p_two_sided > 0.0 && r.p_two_sided < 1e-20,
            "{}",
            r.p_two_sided
        );
    }

    #[test]
    fn nees_full_and_diagonal() {
        let p = SMatrix::<f64, 2, 2>::new(4.0, 1.0, 1.0, 2.0);
        let e = [1.0, -1.0];
        // P^-1 = [2 -1; -1 4] / 7 -> e' P^-1 e = (2 + 2 + 4) / 7
        let v = nees(&e, &p).unwrap();
        assert!((v - 8.0 / 7.0).abs() < 1e-12, "{v}");
        let d = nees_diagonal(&e, &[4.0, 2.0]).unwrap();
        assert!((d - 0.75).abs() < 1e-15);
        let bad = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
        assert_eq!(nees(&e, &bad), Err(MetricsError::NotPositiveDefinite));
        assert_eq!(
            nees_diagonal(&e, &[1.0, 0.0]),
            Err(MetricsError::NotPositiveDefinite)
        );
        assert!((average_nees(&[1.0, 2.0, 3.0]) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn nees_band_and_gate_quantiles() {
        // chi2(2) 99.9 % quantile = -2 ln(0.001) = 13.8155
        let g = chi_square_quantile(2.0, 0.999).unwrap();
        assert!((g - (-2.0 * 0.001_f64.ln())).abs() < 1e-6, "{g}");
        let (lo, hi) = nees_band(4, 50, 0.95).unwrap();
        // chi2(200): 2.5 % = 162.728, 97.5 % = 241.058
        assert!((lo - 162.728 / 50.0).abs() < 1e-3, "{lo}");
        assert!((hi - 241.058 / 50.0).abs() < 1e-3, "{hi}");
        assert!(nees_band(4, 0, 0.95).is_err());
        assert!(nees_band(4, 10, 1.0).is_err());
    }
}
