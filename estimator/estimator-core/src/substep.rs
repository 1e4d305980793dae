//! Splitting the interval between two radar instants into internal observer steps of at most
//! `dt_s`, so that the last step lands exactly on the radar instant.

/// The step lengths that cover `[t_from_s, t_to_s]` with steps no longer than `dt_max_s`:
/// `n = ceil(span / dt_max)` equal steps (with a 1e-9 relative tolerance so that an exact multiple
/// does not gain a sliver step).
#[derive(Debug, Clone, Copy)]
pub struct Substeps {
    /// Number of steps (0 for an empty or non-finite interval).
    pub count: usize,
    /// Length of each step, s.
    pub dt_s: f64,
}

impl Substeps {
    /// The steps that cover `[t_from_s, t_to_s]` with steps no longer than `dt_max_s` (type docs).
    pub fn covering(t_from_s: f64, t_to_s: f64, dt_max_s: f64) -> Substeps {
        let span = t_to_s - t_from_s;
        if span <= 0.0 || !span.is_finite() {
            return Substeps {
                count: 0,
                dt_s: 0.0,
            };
        }
        let ratio = span / dt_max_s;
        let count = ((ratio - 1e-9 * ratio.max(1.0)).ceil() as usize).max(1);
        Substeps {
            count,
            dt_s: span / count as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_multiples_do_not_gain_a_step() {
        let s = Substeps::covering(0.0, 1e-3, 1e-4);
        assert_eq!(s.count, 10);
        assert!((s.dt_s - 1e-4).abs() < 1e-18);
        let s = Substeps::covering(0.1, 0.1 + 1e-4, 1e-4);
        assert_eq!(s.count, 1);
    }

    #[test]
    fn uneven_spans_use_equal_shorter_steps() {
        let s = Substeps::covering(0.0, 2.5e-4, 1e-4);
        assert_eq!(s.count, 3);
        assert!((s.dt_s * 3.0 - 2.5e-4).abs() < 1e-18);
        assert_eq!(Substeps::covering(1.0, 1.0, 1e-4).count, 0);
        assert_eq!(Substeps::covering(1.0, 0.5, 1e-4).count, 0);
    }
}

use crate::estimate::{EstimateStatus, Inputs, Position, State, StateEstimate};

/// How a continuous-time observer sees the measurement between two radar instants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum MeasurementHold {
    /// First-order hold: the line from the previous measurement to the current one. For a smooth
    /// trajectory this removes the `V * dt / 2` position bias a zero-order hold leaves.
    #[default]
    Linear,
    /// Zero-order hold: the current measurement over the whole interval that ends at it.
    Zero,
}

impl std::str::FromStr for MeasurementHold {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "linear" => Ok(MeasurementHold::Linear),
            "zero" => Ok(MeasurementHold::Zero),
            other => Err(format!("unknown measurement hold '{other}' (linear, zero)")),
        }
    }
}

/// The measurement signal over one interval `[t0_s, t1_s]` that ends at a radar instant.
#[derive(Debug, Clone, Copy)]
pub struct MeasurementPath {
    /// Start of the interval, s.
    pub t0_s: f64,
    /// End of the interval (the radar instant), s.
    pub t1_s: f64,
    /// The measurement at `t0_s`, if there was a valid one.
    pub start: Option<Position>,
    /// The measurement at `t1_s`; `None` means a dropout: the observer coasts.
    pub end: Option<Position>,
    /// How the measurement is held between `t0_s` and `t1_s`.
    pub hold: MeasurementHold,
}

impl MeasurementPath {
    /// The measurement the observer uses at time `t_s` inside the interval.
    #[inline]
    pub fn at(&self, t_s: f64) -> Option<Position> {
        let end = self.end?;
        match (self.hold, self.start) {
            (MeasurementHold::Linear, Some(start)) if self.t1_s > self.t0_s => {
                let f = ((t_s - self.t0_s) / (self.t1_s - self.t0_s)).clamp(0.0, 1.0);
                Some(Position::new(
                    start.x_m + f * (end.x_m - start.x_m),
                    start.y_m + f * (end.y_m - start.y_m),
                ))
            }
            _ => Some(end),
        }
    }
}

#[cfg(test)]
mod path_tests {
    use super::*;

    #[test]
    fn linear_hold_interpolates_and_falls_back_to_the_end_value() {
        let p = MeasurementPath {
            t0_s: 1.0,
            t1_s: 2.0,
            start: Some(Position::new(0.0, 10.0)),
            end: Some(Position::new(2.0, 20.0)),
            hold: MeasurementHold::Linear,
        };
        assert_eq!(p.at(1.5), Some(Position::new(1.0, 15.0)));
        assert_eq!(p.at(2.0), Some(Position::new(2.0, 20.0)));
        let zoh = MeasurementPath {
            hold: MeasurementHold::Zero,
            ..p
        };
        assert_eq!(zoh.at(1.0), Some(Position::new(2.0, 20.0)));
        let after_dropout = MeasurementPath { start: None, ..p };
        assert_eq!(after_dropout.at(1.2), Some(Position::new(2.0, 20.0)));
        let dropout = MeasurementPath { end: None, ..p };
        assert_eq!(dropout.at(1.5), None);
    }
}

/// The time keeping every continuous-time observer shares: its current time, the last valid
/// measurement, and how one call of `step_to` is cut into internal steps.
#[derive(Debug, Clone, Copy)]
pub struct ObserverClock {
    /// Longest internal step, s.
    pub dt_s: f64,
    /// How the measurement is held between radar instants.
    pub hold: MeasurementHold,
    t_s: f64,
    last_measurement: Option<Position>,
}

/// One interval between radar instants, ready to be integrated.
#[derive(Debug, Clone, Copy)]
pub struct Interval {
    /// Start of the interval, s.
    pub t0_s: f64,
    /// The internal steps.
    pub steps: Substeps,
    /// The measurement over the interval.
    pub path: MeasurementPath,
}

impl Interval {
    /// Start time of internal step `k`.
    #[inline]
    pub fn step_start_s(&self, k: usize) -> f64 {
        self.t0_s + k as f64 * self.steps.dt_s
    }

    /// Whether a measurement ends the interval (else the observer coasts).
    pub fn has_measurement(&self) -> bool {
        self.path.end.is_some()
    }

    /// Calls `step(start_s, dt_s, path)` for every internal step, in order.
    #[inline]
    pub fn for_each_step(&self, mut step: impl FnMut(f64, f64, &MeasurementPath)) {
        for k in 0..self.steps.count {
            step(self.step_start_s(k), self.steps.dt_s, &self.path);
        }
    }

    /// A continuous-time observer's estimate at the end of the interval, `t_sim_s`: no
    /// covariance (NaN), `MEASUREMENT_USED` or `COASTING` by whether a measurement ended the
    /// interval, plus `DIVERGED` when `diverged`.
    pub fn estimate(
        &self,
        t_sim_s: f64,
        state: State,
        inputs: Inputs,
        weights: [f64; 3],
        diverged: bool,
    ) -> StateEstimate {
        StateEstimate {
            t_sim_s,
            state,
            inputs,
            weights,
            variance: [f64::NAN; 4],
            status: EstimateStatus::of_step(self.has_measurement(), diverged),
        }
    }
}

impl ObserverClock {
    /// A clock at time 0 with internal steps of at most `dt_s` (s).
    pub fn new(dt_s: f64, hold: MeasurementHold) -> Self {
        Self {
            dt_s,
            hold,
            t_s: 0.0,
            last_measurement: None,
        }
    }

    /// The observer's current time, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Sets the time to `t_s` (s) and forgets the last measurement.
    pub fn reset(&mut self, t_s: f64) {
        self.t_s = t_s;
        self.last_measurement = None;
    }

    /// The interval from the current time to `t_sim_s` ending with `measurement` (a non-finite
    /// one counts as none); the clock moves to `t_sim_s` (if later).
    pub fn interval_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> Interval {
        let valid = measurement.filter(Position::is_finite);
        let interval = Interval {
            t0_s: self.t_s,
            steps: Substeps::covering(self.t_s, t_sim_s, self.dt_s),
            path: MeasurementPath {
                t0_s: self.t_s,
                t1_s: t_sim_s,
                start: self.last_measurement,
                end: valid,
                hold: self.hold,
            },
        };
        if interval.steps.count > 0 {
            self.t_s = t_sim_s;
        }
        self.last_measurement = valid;
        interval
    }
}
