//! The absolute-deadline pacer: every tick is due at `start + offset` on CLOCK_MONOTONIC (for a
//! fixed rate `offset = k * period`; for a CSV replay the offset of its time column), so a late
//! wake-up never shifts the following deadlines (no drift). It records how late each wake-up was.

use hdrhistogram::Histogram;
use pipeline_rt::clock::monotonic_ns;
use pipeline_rt::sleep_until_ns;

/// Wake-up lateness statistics in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Lateness {
    pub count: u64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    /// Wake-ups later than the following tick's deadline.
    pub overruns: u64,
}

pub struct Pacer {
    start_ns: u64,
    /// Nominal period: a wake-up this late or later is an overrun.
    period_ns: u64,
    lateness: Histogram<u64>,
    overruns: u64,
}

impl Pacer {
    /// The first tick is due `lead_ns` from now.
    pub fn new(period_ns: u64, lead_ns: u64) -> anyhow::Result<Self> {
        anyhow::ensure!(period_ns > 0, "pacing period must be positive");
        Ok(Self {
            start_ns: monotonic_ns() + lead_ns,
            period_ns,
            // 1 ns .. 60 s, 3 significant digits.
            lateness: Histogram::new_with_bounds(1, 60_000_000_000, 3)?,
            overruns: 0,
        })
    }

    #[cfg(test)]
    pub fn deadline_ns(&self, k: u64) -> u64 {
        self.start_ns + k * self.period_ns
    }

    /// Sleeps until tick `k` of the fixed-rate schedule is due (see [`Pacer::wait_until_offset`]).
    #[cfg(test)]
    pub fn wait_for(&mut self, k: u64) -> u64 {
        self.wait_until_offset(k * self.period_ns)
    }

    /// Sleeps until `start + offset_ns` and records the lateness; returns the wake-up time.
    pub fn wait_until_offset(&mut self, offset_ns: u64) -> u64 {
        let deadline = self.start_ns + offset_ns;
        sleep_until_ns(deadline, pipeline_ipc::housekeeping::termination_requested);
        let now = monotonic_ns();
        let late = now.saturating_sub(deadline);
        self.lateness.saturating_record(late.max(1));
        if late >= self.period_ns {
            self.overruns += 1;
        }
        now
    }

    pub fn lateness(&self) -> Lateness {
        let h = &self.lateness;
        if h.is_empty() {
            return Lateness::default();
        }
        Lateness {
            count: h.len(),
            p50_ns: h.value_at_quantile(0.5),
            p99_ns: h.value_at_quantile(0.99),
            p999_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
            overruns: self.overruns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute_and_wake_ups_never_early() {
        let mut p = Pacer::new(500_000, 100_000).unwrap();
        assert_eq!(p.deadline_ns(4) - p.deadline_ns(0), 2_000_000);
        for k in 0..5 {
            let woke = p.wait_for(k);
            assert!(woke >= p.deadline_ns(k));
        }
        let l = p.lateness();
        assert_eq!(l.count, 5);
        assert!(l.p50_ns <= l.p99_ns && l.p99_ns <= l.max_ns);
    }

    #[test]
    fn a_missed_tick_does_not_shift_the_schedule() {
        let mut p = Pacer::new(200_000, 0).unwrap();
        let d5 = p.deadline_ns(5);
        // Wake for tick 5 without waiting for 0-4: the deadline of 5 is unchanged.
        p.wait_for(5);
        assert_eq!(p.deadline_ns(5), d5);
        assert!(monotonic_ns() >= d5);
    }
}
