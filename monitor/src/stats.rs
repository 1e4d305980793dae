//! HDR histograms (values in nanoseconds) with their percentile summaries, and RMS/max
//! accumulators for estimation errors. A statistic of nothing (a percentile of an empty
//! histogram, an RMS without samples) is `None`, never a made-up 0 or a NaN: report.json must
//! read back into the same [`crate::report::Report`].

use hdrhistogram::Histogram;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `Some(v)` for a finite `v`, else `None` (NaN and infinities cannot be written as JSON).
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// A histogram of nanosecond values from 1 ns to 60 s with 3 significant digits.
#[derive(Debug, Clone)]
pub struct NsHistogram(Histogram<u64>);

impl Default for NsHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl NsHistogram {
    /// An empty histogram, 1 ns to 60 s at 3 significant digits.
    pub fn new() -> Self {
        // The bounds are constants that hdrhistogram accepts (low >= 1, high >= 2 * low, 3 digits).
        match Histogram::new_with_bounds(1, 60_000_000_000, 3) {
            Ok(h) => Self(h),
            Err(_) => unreachable!("constant histogram bounds are valid"),
        }
    }

    /// Records `value_ns` (clamped into the histogram's range).
    pub fn record(&mut self, value_ns: u64) {
        self.0.saturating_record(value_ns.max(1));
    }

    /// Values recorded.
    pub fn len(&self) -> u64 {
        self.0.len()
    }

    /// The underlying HdrHistogram (values in ns).
    pub fn hdr(&self) -> &Histogram<u64> {
        &self.0
    }

    /// Forgets every value.
    pub fn reset(&mut self) {
        self.0.reset();
    }

    /// Whether no value was recorded.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The value at quantile `q` (None when empty).
    pub fn quantile_ns(&self, q: f64) -> Option<u64> {
        (!self.0.is_empty()).then(|| self.0.value_at_quantile(q))
    }

    /// The largest value (None when empty).
    pub fn max_ns(&self) -> Option<u64> {
        (!self.0.is_empty()).then(|| self.0.max())
    }

    /// p50/p90/p99/p99.9/max in microseconds.
    pub fn latency_us(&self) -> LatencyUs {
        let us = |ns: Option<u64>| ns.map(|ns| ns as f64 / 1000.0);
        LatencyUs {
            samples: self.len(),
            p50: us(self.quantile_ns(0.5)),
            p90: us(self.quantile_ns(0.9)),
            p99: us(self.quantile_ns(0.99)),
            p999: us(self.quantile_ns(0.999)),
            max: us(self.max_ns()),
        }
    }

    /// p50/p99/max in nanoseconds.
    pub fn summary_ns(&self) -> PercentilesNs {
        PercentilesNs {
            p50: self.quantile_ns(0.5),
            p99: self.quantile_ns(0.99),
            max: self.max_ns(),
        }
    }
}

/// Latency percentiles in microseconds (each `None` without samples).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LatencyUs {
    /// Values recorded.
    pub samples: u64,
    /// Median, us.
    pub p50: Option<f64>,
    /// 90th percentile, us.
    pub p90: Option<f64>,
    /// 99th percentile, us.
    pub p99: Option<f64>,
    /// 99.9th percentile, us.
    pub p999: Option<f64>,
    /// Largest, us.
    pub max: Option<f64>,
}

/// Percentiles in nanoseconds (each `None` without samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct PercentilesNs {
    /// Median, ns.
    pub p50: Option<u64>,
    /// 99th percentile, ns.
    pub p99: Option<u64>,
    /// Largest, ns.
    pub max: Option<u64>,
}

/// Root mean square and maximum of |error|.
#[derive(Debug, Clone, Copy, Default)]
pub struct ErrorAcc {
    n: u64,
    non_finite: u64,
    sum_sq: f64,
    max_abs: f64,
}

impl ErrorAcc {
    /// Adds one error (a non-finite one is counted apart).
    pub fn add(&mut self, err: f64) {
        self.n += 1;
        if err.is_finite() {
            self.sum_sq += err * err;
            self.max_abs = self.max_abs.max(err.abs());
        } else {
            self.non_finite += 1;
        }
    }

    /// Errors added, finite or not.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Errors that were NaN or infinite (a diverged estimate).
    pub fn non_finite(&self) -> u64 {
        self.non_finite
    }

    /// RMS; `None` without samples, and `None` once any error was not finite (a non-finite
    /// estimate makes the statistic undefined, which must show: see [`Self::non_finite`]).
    pub fn rms(&self) -> Option<f64> {
        (self.n > 0 && self.non_finite == 0).then(|| (self.sum_sq / self.n as f64).sqrt())
    }

    /// Largest |error|; `None` like [`Self::rms`].
    pub fn max(&self) -> Option<f64> {
        (self.n > 0 && self.non_finite == 0).then_some(self.max_abs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = NsHistogram::new();
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let l = h.latency_us();
        assert_eq!(l.samples, 1000);
        // 3 significant digits: within 0.1 %.
        let (p50, p90, p99, p999, max) = (
            l.p50.unwrap_or(f64::NAN),
            l.p90.unwrap_or(f64::NAN),
            l.p99.unwrap_or(f64::NAN),
            l.p999.unwrap_or(f64::NAN),
            l.max.unwrap_or(f64::NAN),
        );
        assert!((p50 - 500.0).abs() <= 0.6, "{l:?}");
        assert!((p99 - 990.0).abs() <= 1.0, "{l:?}");
        assert!((max - 1000.0).abs() <= 1.0, "{l:?}");
        assert!(p50 <= p90 && p90 <= p99 && p99 <= p999 && p999 <= max);
        let empty = NsHistogram::new();
        assert_eq!(empty.latency_us().max, None);
        assert_eq!(empty.summary_ns().p50, None);
    }

    #[test]
    fn rms_and_max() {
        let mut a = ErrorAcc::default();
        assert_eq!(a.rms(), None);
        for e in [3.0, -4.0] {
            a.add(e);
        }
        assert!((a.rms().unwrap_or(f64::NAN) - (12.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(a.max(), Some(4.0));
        a.add(f64::NAN);
        assert_eq!(
            (a.rms(), a.max(), a.non_finite(), a.count()),
            (None, None, 1, 3)
        );
    }
}
