//! When to wake up for the next sample of a periodic stream, so that a process neither waits for
//! the OS scheduler after the sample is published (the WaitSet hop, ~80 us here) nor burns a
//! core polling (`--wait spin`).
//!
//! The stream carries its publish time (CLOCK_MONOTONIC, the same clock on one host). From the
//! publish times the waiter learns the period (median of the recent intervals) and the publisher's
//! *grid*: a publisher paced by absolute deadlines publishes at `anchor + k * period` plus its own
//! wake-up lateness, so the grid follows the earliest publishes (an earlier one moves it back at
//! once, later ones pull it forward by 1/64 of their offset, which follows clock drift) and the
//! next publish is predicted on the grid, never later than it will come. Predicting from the last
//! publish instead would add the jitter of two publishes. It asks to be woken a margin before the
//! prediction, and to poll until a window after it:
//!
//! * margin = p90 of this process's own wake-up lateness + p99 of how early samples came against
//!   the prediction + a guard (p90, not p99: every microsecond of margin is polled at every
//!   sample, while a late wake-up only costs that sample the lateness);
//! * window = p99 of how late samples came + a guard.
//!
//! Both percentiles are taken over the last [`HISTORY`] observations, so they follow the machine.
//! Past the window the caller falls back to its WaitSet: a stopped or stalled publisher costs no
//! CPU. After a gap (no sample for more than 1.5 periods) the interval is not learned from; when
//! the intervals settle on another value (a change of rate) the period is re-learned (a catch-up burst
//! after a stall looks like one, and costs a few samples on the WaitSet). Until the
//! period is known ([`MIN_INTERVALS`] consistent intervals) the waiter gives no wake time.
//!
//! Pure arithmetic on nanoseconds: the caller sleeps, polls and reports.

/// Observations kept for each percentile.
pub const HISTORY: usize = 256;
/// Intervals needed before the period is trusted.
pub const MIN_INTERVALS: usize = 8;
/// Added to the margin and the window, ns.
pub const GUARD_NS: i64 = 15_000;

/// A ring of the last [`HISTORY`] values with cached 90th and 99th percentiles.
#[derive(Debug, Clone)]
struct Window {
    values: Vec<i64>,
    next: usize,
    p90: i64,
    p99: i64,
    since_update: usize,
}

impl Window {
    fn new() -> Self {
        Self {
            values: Vec::with_capacity(HISTORY),
            next: 0,
            p90: 0,
            p99: 0,
            since_update: 0,
        }
    }

    fn push(&mut self, v: i64) {
        if self.values.len() < HISTORY {
            self.values.push(v);
        } else {
            self.values[self.next] = v;
            self.next = (self.next + 1) % HISTORY;
        }
        self.since_update += 1;
        // Re-sort a copy now and then: 256 values every 32 samples.
        if self.since_update >= 32 || self.values.len() <= 32 {
            self.since_update = 0;
            let mut sorted = self.values.clone();
            sorted.sort_unstable();
            let at = |q: f64| {
                let k = ((sorted.len() as f64) * q).ceil() as usize;
                sorted[k.clamp(1, sorted.len()) - 1]
            };
            self.p90 = at(0.90);
            self.p99 = at(0.99);
        }
    }

    fn p90(&self) -> i64 {
        self.p90
    }

    fn p99(&self) -> i64 {
        self.p99
    }

    fn clear(&mut self) {
        self.values.clear();
        self.next = 0;
        self.p90 = 0;
        self.p99 = 0;
        self.since_update = 0;
    }
}

/// The learning waiter (see the module doc).
#[derive(Debug, Clone)]
pub struct PredictiveWaiter {
    last_publish_ns: Option<u64>,
    /// The publisher's grid point of the last sample (its nominal publish time), ns.
    grid_ns: Option<u64>,
    intervals: Vec<u64>,
    period_ns: Option<u64>,
    off_period_streak: u32,
    /// This process's wake-up lateness (actual - requested), ns.
    lateness: Window,
    /// Publish time minus predicted publish time, when early (stored positive), ns.
    early: Window,
    /// Publish time minus predicted publish time, when late, ns.
    late: Window,
    /// The prediction the last wake was for.
    predicted_ns: Option<u64>,
}

impl Default for PredictiveWaiter {
    fn default() -> Self {
        Self::new()
    }
}

impl PredictiveWaiter {
    /// A waiter that knows nothing of the stream yet: it plans nothing until it has learnt
    /// the period.
    pub fn new() -> Self {
        Self {
            last_publish_ns: None,
            grid_ns: None,
            intervals: Vec::with_capacity(16),
            period_ns: None,
            off_period_streak: 0,
            lateness: Window::new(),
            early: Window::new(),
            late: Window::new(),
            predicted_ns: None,
        }
    }

    /// The learned period, if any.
    pub fn period_ns(&self) -> Option<u64> {
        self.period_ns
    }

    /// The margin before the predicted publish at which to wake, ns.
    pub fn margin_ns(&self) -> i64 {
        let m = self.lateness.p90().max(0) + self.early.p99().max(0) + GUARD_NS;
        match self.period_ns {
            Some(p) => m.min(p as i64 / 2),
            None => m,
        }
    }

    /// How long after the predicted publish to keep polling, ns.
    pub fn window_ns(&self) -> i64 {
        let w = self.late.p99().max(0) + GUARD_NS;
        match self.period_ns {
            Some(p) => w.min(p as i64 / 2),
            None => w,
        }
    }

    /// The next predicted publish time, if the period is known.
    pub fn predicted_publish_ns(&self) -> Option<u64> {
        let grid = self.grid_ns.or(self.last_publish_ns)?;
        Some(grid + self.period_ns?)
    }

    /// Moves the grid to the sample published at `publish_ns` (see the module doc).
    fn follow_grid(&mut self, publish_ns: u64) {
        let (Some(grid), Some(p)) = (self.grid_ns, self.period_ns) else {
            self.grid_ns = Some(publish_ns);
            return;
        };
        let p = p as i64;
        let d = publish_ns as i64 - grid as i64;
        // The grid point nearest to this publish (a gap skips whole periods).
        let k = (d + p / 2).div_euclid(p);
        let nominal = grid as i64 + k * p;
        let offset = publish_ns as i64 - nominal;
        // Earlier than the grid: the grid was late, move it back at once; far earlier is a
        // catch-up burst after a stall (published late, close together), not a phase.
        self.grid_ns = Some(if offset < -(p / 4) {
            nominal as u64
        } else if offset < 0 {
            publish_ns
        } else {
            (nominal + offset / 64) as u64
        });
    }

    /// When to wake: `(wake_at_ns, poll_until_ns)`, or `None` (wait on the WaitSet instead).
    pub fn plan(&mut self) -> Option<(u64, u64)> {
        let predicted = self.predicted_publish_ns()?;
        self.predicted_ns = Some(predicted);
        let wake = predicted.saturating_sub(self.margin_ns().max(0) as u64);
        let until = predicted.saturating_add(self.window_ns().max(0) as u64);
        Some((wake, until))
    }

    /// Reports that the process asked to wake at `requested_ns` and woke at `actual_ns`.
    pub fn on_wake(&mut self, requested_ns: u64, actual_ns: u64) {
        self.lateness.push(actual_ns as i64 - requested_ns as i64);
    }

    /// Reports a received sample's publish time (the newest of a burst).
    pub fn on_sample(&mut self, publish_ns: u64) {
        if let Some(predicted) = self.predicted_ns.take() {
            let d = publish_ns as i64 - predicted as i64;
            // Only samples near the prediction teach the margin: a gap is not jitter.
            if let Some(p) = self.period_ns {
                if d.unsigned_abs() < p / 2 {
                    if d < 0 {
                        self.early.push(-d);
                    } else {
                        self.late.push(d);
                    }
                }
            }
        }
        let Some(last) = self.last_publish_ns.replace(publish_ns) else {
            self.grid_ns = Some(publish_ns);
            return;
        };
        if publish_ns > last {
            self.follow_grid(publish_ns);
        }
        let Some(interval) = publish_ns.checked_sub(last).filter(|&i| i > 0) else {
            return; // reordered or repeated: nothing to learn
        };
        match self.period_ns {
            // A gap (missed samples, a stalled publisher) or another rate: not learned from,
            // unless three in a row say the rate changed.
            Some(p) if interval.abs_diff(p) > p / 4 => {
                self.off_period_streak += 1;
                if self.off_period_streak >= 3 {
                    self.relearn();
                    self.intervals.push(interval);
                }
            }
            _ => {
                self.off_period_streak = 0;
                if self.intervals.len() == 16 {
                    self.intervals.remove(0);
                }
                self.intervals.push(interval);
                if self.intervals.len() >= MIN_INTERVALS {
                    let mut sorted = self.intervals.clone();
                    sorted.sort_unstable();
                    self.period_ns = Some(sorted[sorted.len() / 2]);
                }
            }
        }
    }

    /// Reports that the poll window passed without a sample.
    pub fn on_miss(&mut self) {
        self.predicted_ns = None;
    }

    /// Forgets the period (a change of rate): the waiter waits on the WaitSet until it is
    /// learned again.
    pub fn relearn(&mut self) {
        self.grid_ns = self.last_publish_ns;
        self.intervals.clear();
        self.period_ns = None;
        self.off_period_streak = 0;
        self.early.clear();
        self.late.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn feed(w: &mut PredictiveWaiter, start: u64, n: u64, period: u64) -> u64 {
        for k in 0..n {
            let _ = w.plan();
            w.on_sample(start + k * period);
        }
        start + (n - 1) * period
    }

    #[test]
    fn learns_the_period_and_wakes_before_the_next_publish() {
        let mut w = PredictiveWaiter::new();
        assert!(w.plan().is_none(), "no plan before the period is known");
        let last = feed(&mut w, 10 * MS, 20, MS);
        assert_eq!(w.period_ns(), Some(MS));
        let (wake, until) = w.plan().expect("a plan");
        assert!(wake < last + MS && until > last + MS);
        assert!(last + MS - wake >= GUARD_NS as u64);
    }

    #[test]
    fn the_margin_grows_with_the_observed_wake_up_lateness() {
        let mut w = PredictiveWaiter::new();
        feed(&mut w, 0, 20, MS);
        let before = w.margin_ns();
        for _ in 0..100 {
            w.on_wake(1_000, 1_000 + 150_000);
        }
        assert!(w.margin_ns() >= before + 140_000);
        // never more than half a period
        for _ in 0..100 {
            w.on_wake(0, 5 * MS);
        }
        assert_eq!(w.margin_ns(), (MS / 2) as i64);
    }

    #[test]
    fn a_gap_is_not_learned_and_a_new_rate_is() {
        let mut w = PredictiveWaiter::new();
        let last = feed(&mut w, 0, 20, MS);
        // a 2 s outage: the period stays
        w.on_sample(last + 2_000 * MS);
        assert_eq!(w.period_ns(), Some(MS));
        // the rate changes to 100 Hz: re-learned after a few intervals
        let start = last + 3_000 * MS;
        feed(&mut w, start, 30, 10 * MS);
        assert_eq!(w.period_ns(), Some(10 * MS));
    }

    #[test]
    fn after_a_catch_up_burst_the_period_is_learned_again() {
        let mut w = PredictiveWaiter::new();
        let last = feed(&mut w, 0, 20, MS);
        let mut t = last + 100 * MS;
        for _ in 0..50 {
            t += 10_000;
            w.on_sample(t);
        }
        feed(&mut w, t + MS, 20, MS);
        assert_eq!(w.period_ns(), Some(MS));
    }

    #[test]
    fn the_prediction_follows_the_grid_not_the_last_late_publish() {
        let mut w = PredictiveWaiter::new();
        let last = feed(&mut w, 0, 40, MS);
        // a publish 300 us late: the next prediction stays on the grid
        let _ = w.plan();
        w.on_sample(last + MS + 300_000);
        let predicted = w.predicted_publish_ns().expect("a prediction");
        assert!(predicted.abs_diff(last + 2 * MS) < 10_000, "{predicted}");
        // an early publish moves the grid back at once
        let _ = w.plan();
        w.on_sample(last + 2 * MS - 50_000);
        let predicted = w.predicted_publish_ns().expect("a prediction");
        assert_eq!(predicted, last + 3 * MS - 50_000);
    }

    #[test]
    fn reordered_or_repeated_publish_times_teach_nothing() {
        let mut w = PredictiveWaiter::new();
        let last = feed(&mut w, 0, 20, MS);
        w.on_sample(last);
        w.on_sample(last - 5 * MS);
        assert_eq!(w.period_ns(), Some(MS));
    }
}
