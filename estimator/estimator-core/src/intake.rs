//! Running an estimator over a sequence of radar samples that did not come from our own truth: a
//! measurement CSV (`estimator replay`) or the live radar stream (`estimator-run`). Both go
//! through [`SampleIntake`], which owns start-up (the initial state) and input sanity (time order,
//! non-finite samples), so that offline and live results come from the same code path.
//!
//! Start-up ([`InitPolicy`]):
//! * `Given(state)`: the estimator starts from `state` at the first sample's time.
//! * `FromMeasurements { span_s }`: the first valid sample sets the position; the estimator then
//!   waits until valid samples span at least `span_s` seconds and starts from a least-squares
//!   straight-line fit of those samples: position at the last one, heading = direction of the
//!   fitted velocity, speed = its magnitude. Until then it reports the latest measured position
//!   with the fitted heading and speed so far (zero before two samples) and the `ACQUIRING` flag.
//!
//! Input gate ([`SampleIntake::with_gate`]): a measurement farther than `gate_m` from the position the
//! last estimate predicts for its time (straight-line extrapolation with the estimated speed and
//! heading) is not given to the estimator, which coasts through it (`GATED`). It protects the
//! paper's observers, which have no gate of their own: one 50 m outlier makes both diverge.
//! After [`MAX_CONSECUTIVE_GATED`] refused samples in a row the gate reopens (the target really
//! is elsewhere).
//!
//! Bounded intake: no sample can cost more than stepping the estimator over [`MAX_GAP_S`].
//! * A trusted sequence ([`SampleIntake::on_sample`]: a file, the lab) must not go back in time; a gap
//!   longer than [`MAX_GAP_S`] is not integrated: the tracker re-acquires after it (heading and
//!   speed from a line fit of the samples after the gap; the estimate carries `REACQUIRED`).
//! * An untrusted stream ([`SampleIntake::on_radar`]: the live radar service, which any process of the
//!   user may publish on) also carries a sequence number. A duplicate, an older seq or an older
//!   time is refused. A sample whose seq jumps by more than [`MAX_SEQ_JUMP`] or whose time jumps
//!   by more than [`MAX_GAP_S`] is implausible: it is refused and never becomes the reference, so
//!   the next legitimate sample is answered as if it had not come. Only when the next sample
//!   continues from the implausible one (the stream really moved on, e.g. a restarted emulator far
//!   ahead, with time advancing) does the tracker accept the new reference and re-acquire there.
//!   A position beyond any road (|x| or |y| over 1e6 m) is refused too. What this cannot stop:
//!   a forged sample that looks legitimate (the next seq, a plausible time) takes that seq, and a
//!   peer that forges a whole consistent stream ahead of the real one moves the reference; only
//!   the publisher's identity can tell those apart.

use vehicle::State;

use crate::estimate::{EstimateStatus, Estimator, Position, StateEstimate, RUNAWAY_POSITION_M};
use crate::line_fit::LineFit;

/// How the estimator gets its initial state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitPolicy {
    /// Start from this state at the first sample's time.
    Given(State),
    /// Start from a line fit of the first valid samples (module docs).
    FromMeasurements {
        /// The least time the samples must span, s.
        span_s: f64,
    },
}

/// Consecutive refused samples after which the gate reopens.
pub const MAX_CONSECUTIVE_GATED: u32 = 100;

/// Default gate for replay and live processes, metres.
pub const DEFAULT_GATE_M: f64 = 20.0;

/// Default span of samples used to acquire heading and speed.
pub const DEFAULT_ACQUISITION_SPAN_S: f64 = 0.1;

/// Most samples kept while acquiring (10 s at 1 kHz); older ones are dropped beyond it.
pub const MAX_ACQUISITION_SAMPLES: usize = 10_000;

/// Longest gap between two samples an estimator is stepped over (simulated seconds). A longer
/// gap re-acquires instead, so that no sample costs more than this much integration.
pub const MAX_GAP_S: f64 = 5.0;

/// Largest forward jump of the sequence number that continues a stream (a 5 s outage at 10 kHz
/// is 50 000 seqs).
pub const MAX_SEQ_JUMP: u64 = 100_000;

/// A sample the tracker refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntakeError {
    /// A sample older than the last one.
    #[error("time went backwards: sample at t = {t_s} s after one at t = {previous_s} s")]
    TimeWentBackwards {
        /// The sample's time, s.
        t_s: f64,
        /// The last sample's time, s.
        previous_s: f64,
    },
    /// A sample time that is not finite.
    #[error("sample time {0} is not finite")]
    NonFiniteTime(f64),
    /// The seq of the last sample again.
    #[error("seq {seq} repeats the last one")]
    DuplicateSeq {
        /// The seq.
        seq: u64,
    },
    /// A seq older than the last one.
    #[error("seq {seq} is older than the last one, {last_seq}")]
    OutOfOrderSeq {
        /// The seq.
        seq: u64,
        /// The last seq.
        last_seq: u64,
    },
    /// A position beyond any road.
    #[error("position ({x_m}, {y_m}) m is beyond any road (|x|, |y| <= 1e6 m)")]
    ImplausiblePosition {
        /// X, m.
        x_m: f64,
        /// Y, m.
        y_m: f64,
    },
    /// A seq or a time that jumps too far from the last sample (module docs).
    #[error("seq {seq} at t = {t_s} s jumps too far from seq {last_seq} at t = {last_t_s} s")]
    Implausible {
        /// The sample's seq.
        seq: u64,
        /// The sample's time, s.
        t_s: f64,
        /// The last accepted seq.
        last_seq: u64,
        /// The last accepted time, s.
        last_t_s: f64,
    },
}

/// Why a sample was refused, as a counter name (for reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Refusal {
    /// [`IntakeError::NonFiniteTime`].
    NonFiniteTime,
    /// [`IntakeError::TimeWentBackwards`].
    TimeBackwards,
    /// [`IntakeError::DuplicateSeq`].
    DuplicateSeq,
    /// [`IntakeError::OutOfOrderSeq`].
    OutOfOrderSeq,
    /// [`IntakeError::Implausible`].
    Implausible,
    /// [`IntakeError::ImplausiblePosition`].
    ImplausiblePosition,
}

impl IntakeError {
    /// The counter this error counts under.
    pub fn refusal(&self) -> Refusal {
        match self {
            IntakeError::TimeWentBackwards { .. } => Refusal::TimeBackwards,
            IntakeError::NonFiniteTime(_) => Refusal::NonFiniteTime,
            IntakeError::DuplicateSeq { .. } => Refusal::DuplicateSeq,
            IntakeError::OutOfOrderSeq { .. } => Refusal::OutOfOrderSeq,
            IntakeError::Implausible { .. } => Refusal::Implausible,
            IntakeError::ImplausiblePosition { .. } => Refusal::ImplausiblePosition,
        }
    }
}

/// A sample of a stream as its seq and time: the reference a new sample is judged against (the
/// last accepted one), or a candidate for it. The monitor judges the radar stream with the same
/// marks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamMark {
    /// The sample's seq.
    pub seq: u64,
    /// The sample's time, s.
    pub t_s: f64,
}

impl StreamMark {
    /// Whether `next` plausibly continues the stream after `self`: seq forward by at most
    /// [`MAX_SEQ_JUMP`], time not backwards and forward by at most [`MAX_GAP_S`].
    pub fn continued_by(&self, next: StreamMark) -> bool {
        next.seq > self.seq
            && next.seq - self.seq <= MAX_SEQ_JUMP
            && next.t_s >= self.t_s
            && next.t_s - self.t_s <= MAX_GAP_S
    }

    /// Whether `next` confirms `self`, an implausible sample kept as a candidate: it continues
    /// it with time advancing too (two copies of one forged instant do not move the stream).
    pub fn confirmed_by(&self, next: StreamMark) -> bool {
        self.continued_by(next) && next.t_s > self.t_s
    }
}

/// The last accepted sample of a stream, and the rules that judge the next one (see the module
/// doc): the single-target [`SampleIntake`] holds one, and so does any other consumer of an untrusted
/// stream (a multi-target tracker's scans), so the rules exist once.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StreamIntake {
    last: Option<StreamMark>,
    /// An implausible sample, kept only to see whether the next one continues from it.
    candidate: Option<StreamMark>,
}

/// What [`StreamIntake::judge`] decided about an accepted sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accepted {
    /// It continues the stream.
    Continues,
    /// It starts the stream anew after a long jump: state built on the old stream is stale.
    Restarts,
}

impl StreamIntake {
    /// Judges sample `(seq, t_s)`. `untrusted`: duplicates and older seqs are refused, and a long
    /// jump is refused unless the previous refused sample is continued by this one; trusted
    /// (a file): seqs are not checked and a long jump restarts at once.
    pub fn judge(&mut self, seq: u64, t_s: f64, untrusted: bool) -> Result<Accepted, IntakeError> {
        let next = StreamMark { seq, t_s };
        if !next.t_s.is_finite() {
            return Err(IntakeError::NonFiniteTime(next.t_s));
        }
        let Some(last) = self.last else {
            self.last = Some(next);
            return Ok(Accepted::Continues);
        };
        if untrusted && next.seq == last.seq {
            return Err(IntakeError::DuplicateSeq { seq: next.seq });
        }
        if untrusted && next.seq < last.seq {
            return Err(IntakeError::OutOfOrderSeq {
                seq: next.seq,
                last_seq: last.seq,
            });
        }
        if next.t_s < last.t_s {
            return Err(IntakeError::TimeWentBackwards {
                t_s: next.t_s,
                previous_s: last.t_s,
            });
        }
        let mut accepted = Accepted::Continues;
        if !last.continued_by(next) {
            let confirmed = self.candidate.is_some_and(|c| c.confirmed_by(next));
            if untrusted && !confirmed {
                self.candidate = Some(next);
                return Err(IntakeError::Implausible {
                    seq: next.seq,
                    t_s: next.t_s,
                    last_seq: last.seq,
                    last_t_s: last.t_s,
                });
            }
            accepted = Accepted::Restarts;
        }
        self.candidate = None;
        self.last = Some(next);
        Ok(accepted)
    }

    /// The seq after the last accepted one (for a trusted stream without seqs).
    pub fn next_seq(&self) -> u64 {
        self.last.map_or(0, |m| m.seq.saturating_add(1))
    }
}

/// An estimator plus its start-up and input checks.
pub struct SampleIntake {
    estimator: Box<dyn Estimator>,
    policy: InitPolicy,
    started: bool,
    intake: StreamIntake,
    reacquire_pending: bool,
    acquisition: Vec<(f64, Position)>,
    gate_m: Option<f64>,
    last_estimate: Option<StateEstimate>,
    consecutive_gated: u32,
    gated_total: u64,
}

impl SampleIntake {
    /// An intake of `estimator`, started by `policy`, with no gate ([`SampleIntake::with_gate`]).
    pub fn new(estimator: Box<dyn Estimator>, policy: InitPolicy) -> Self {
        Self {
            estimator,
            policy,
            started: false,
            intake: StreamIntake::default(),
            reacquire_pending: false,
            acquisition: Vec::new(),
            gate_m: None,
            last_estimate: None,
            consecutive_gated: 0,
            gated_total: 0,
        }
    }

    /// Refuses measurements farther than `gate_m` from the predicted position (`None` or a
    /// non-positive value: no gate).
    pub fn with_gate(mut self, gate_m: Option<f64>) -> Self {
        self.gate_m = gate_m.filter(|g| *g > 0.0 && g.is_finite());
        self
    }

    /// Measurements refused by the gate so far.
    pub fn gated_total(&self) -> u64 {
        self.gated_total
    }

    /// Applies the gate to a valid measurement at `t_s`: `None` if refused.
    fn gate(&mut self, t_s: f64, m: Position) -> Option<Position> {
        let (Some(gate_m), Some(last)) = (self.gate_m, self.last_estimate) else {
            return Some(m);
        };
        if !last.state.is_finite() {
            return Some(m);
        }
        let dt = (t_s - last.t_sim_s).max(0.0);
        let (sin, cos) = last.state.psi_rad.sin_cos();
        let px = last.state.x_m + last.state.v_mps * cos * dt;
        let py = last.state.y_m + last.state.v_mps * sin * dt;
        let (dx, dy) = (m.x_m - px, m.y_m - py);
        if (dx * dx + dy * dy).sqrt() > gate_m && self.consecutive_gated < MAX_CONSECUTIVE_GATED {
            self.consecutive_gated += 1;
            self.gated_total += 1;
            None
        } else {
            self.consecutive_gated = 0;
            Some(m)
        }
    }

    /// Whether the estimator has its initial state.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Feeds one sample of a trusted sequence (a file): time must not go backwards; a gap longer
    /// than [`MAX_GAP_S`] re-acquires. `None` or a non-finite position = no detection.
    pub fn on_sample(
        &mut self,
        t_s: f64,
        measurement: Option<Position>,
    ) -> Result<StateEstimate, IntakeError> {
        let seq = self.intake.next_seq();
        self.admit(seq, t_s, false)?;
        self.step(t_s, measurement)
    }

    /// Feeds one sample of an untrusted stream (the live radar service): see the module doc.
    pub fn on_radar(
        &mut self,
        seq: u64,
        t_s: f64,
        measurement: Option<Position>,
    ) -> Result<StateEstimate, IntakeError> {
        if let Some(m) = measurement.filter(Position::is_finite) {
            if m.x_m.abs() > RUNAWAY_POSITION_M || m.y_m.abs() > RUNAWAY_POSITION_M {
                return Err(IntakeError::ImplausiblePosition {
                    x_m: m.x_m,
                    y_m: m.y_m,
                });
            }
        }
        self.admit(seq, t_s, true)?;
        self.step(t_s, measurement)
    }

    /// Judges the sample; a long jump that is accepted (a trusted gap, or an untrusted one that
    /// the next sample confirmed) restarts the estimator by re-acquisition.
    fn admit(&mut self, seq: u64, t_s: f64, untrusted: bool) -> Result<(), IntakeError> {
        if self.intake.judge(seq, t_s, untrusted)? == Accepted::Restarts {
            self.restart();
        }
        Ok(())
    }

    /// Forgets the estimator's state: it re-acquires from the samples that follow.
    fn restart(&mut self) {
        self.started = false;
        self.policy = InitPolicy::FromMeasurements {
            span_s: match self.policy {
                InitPolicy::FromMeasurements { span_s } => span_s,
                InitPolicy::Given(_) => DEFAULT_ACQUISITION_SPAN_S,
            },
        };
        self.acquisition.clear();
        self.last_estimate = None;
        self.consecutive_gated = 0;
        self.reacquire_pending = true;
    }

    fn step(
        &mut self,
        t_s: f64,
        measurement: Option<Position>,
    ) -> Result<StateEstimate, IntakeError> {
        let mut est = self.step_estimator(t_s, measurement)?;
        if self.reacquire_pending && self.started {
            est.status.set(EstimateStatus::REACQUIRED);
            self.reacquire_pending = false;
        }
        Ok(est)
    }

    fn step_estimator(
        &mut self,
        t_s: f64,
        measurement: Option<Position>,
    ) -> Result<StateEstimate, IntakeError> {
        let valid = measurement.filter(Position::is_finite);
        if self.started {
            let used = valid.and_then(|m| self.gate(t_s, m));
            let mut est = self.estimator.step_to(t_s, used);
            if valid.is_some() && used.is_none() {
                est.status.set(EstimateStatus::GATED);
            }
            self.last_estimate = Some(est);
            return Ok(est);
        }
        match self.policy {
            InitPolicy::Given(init) => {
                self.estimator.reset(&init, t_s);
                self.started = true;
                let est = self.estimator.step_to(t_s, valid);
                self.last_estimate = Some(est);
                Ok(est)
            }
            InitPolicy::FromMeasurements { span_s } => {
                if let Some(m) = valid {
                    if self.acquisition.len() >= MAX_ACQUISITION_SAMPLES {
                        // bounded memory whatever span was asked for: keep the newer half
                        self.acquisition.drain(..MAX_ACQUISITION_SAMPLES / 2);
                    }
                    self.acquisition.push((t_s, m));
                }
                let fit = fit_line(&self.acquisition);
                let span = match (self.acquisition.first(), self.acquisition.last()) {
                    (Some(a), Some(b)) => b.0 - a.0,
                    _ => 0.0,
                };
                if span >= span_s && self.acquisition.len() >= 2 {
                    if let Some(init) = fit {
                        self.estimator.reset(&init, t_s);
                        self.started = true;
                        self.acquisition.clear();
                        let est = self.estimator.step_to(t_s, valid);
                        self.last_estimate = Some(est);
                        return Ok(est);
                    }
                }
                let mut status = EstimateStatus::default();
                status.set(EstimateStatus::ACQUIRING);
                status.set(if valid.is_some() {
                    EstimateStatus::MEASUREMENT_USED
                } else {
                    EstimateStatus::COASTING
                });
                let state = fit.unwrap_or_else(|| match self.acquisition.last() {
                    Some(&(_, m)) => State::new(m.x_m, m.y_m, 0.0, 0.0),
                    None => State::new(f64::NAN, f64::NAN, f64::NAN, f64::NAN),
                });
                Ok(StateEstimate {
                    t_sim_s: t_s,
                    state,
                    inputs: Default::default(),
                    weights: [0.0; 3],
                    variance: [f64::NAN; 4],
                    status,
                })
            }
        }
    }
}

/// Least-squares line through `(t, x)` and `(t, y)`: the state at the last sample.
fn fit_line(samples: &[(f64, Position)]) -> Option<State> {
    let fit = LineFit::of(samples)?;
    let t_last = samples[samples.len() - 1].0;
    let (x_m, y_m) = fit.at(t_last);
    Some(State::new(x_m, y_m, fit.speed_mps(), fit.heading_rad()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::{build, EstimatorConfig};

    #[test]
    fn acquires_heading_and_speed_from_a_straight_track() -> Result<(), IntakeError> {
        let est = build(
            crate::estimate::Algo::Luenberger,
            &EstimatorConfig::default(),
        )
        .map_err(|_| IntakeError::NonFiniteTime(0.0))?;
        let mut tracker = SampleIntake::new(est, InitPolicy::FromMeasurements { span_s: 0.1 });
        let (v, psi) = (12.0_f64, 2.0_f64);
        let mut last = None;
        for k in 0..=200 {
            let t = k as f64 * 1e-3;
            let p = Position::new(5.0 + v * psi.cos() * t, -3.0 + v * psi.sin() * t);
            let e = tracker.on_sample(t, Some(p))?;
            if k < 100 {
                assert!(e.status.has(EstimateStatus::ACQUIRING), "k = {k}");
            }
            last = Some(e);
        }
        let last = last.ok_or(IntakeError::NonFiniteTime(0.0))?;
        assert!(tracker.started());
        assert!((last.state.v_mps - v).abs() < 1e-6);
        assert!((last.state.psi_rad - psi).abs() < 1e-6);
        Ok(())
    }

    #[test]
    fn every_estimator_survives_a_single_50_m_outlier_behind_the_gate() {
        use crate::estimate::Algo;
        let model = vehicle::KinematicBicycle::paper();
        for algo in Algo::ALL {
            let cfg = EstimatorConfig {
                radar: crate::estimate::RadarHints::new(1e-3, 1e-3),
                ..EstimatorConfig::default()
            };
            let Ok(est) = build(algo, &cfg) else {
                panic!("{algo} builds")
            };
            let init = State::new(0.0, 0.0, 10.0, 0.2);
            let mut tracker =
                SampleIntake::new(est, InitPolicy::Given(init)).with_gate(Some(DEFAULT_GATE_M));
            let mut truth = init;
            let mut worst: f64 = 0.0;
            for k in 0..=3000 {
                let t = k as f64 * 1e-3;
                if k > 0 {
                    truth = model.rk4_step(&truth, &vehicle::Inputs::ZERO, 1e-3);
                }
                let mut m = Position::new(truth.x_m, truth.y_m);
                if k == 1000 {
                    m.x_m += 50.0;
                }
                let Ok(e) = tracker.on_sample(t, Some(m)) else {
                    panic!("{algo}: sample refused")
                };
                assert!(
                    !e.status.has(EstimateStatus::DIVERGED),
                    "{algo} diverged at {t}"
                );
                if k == 1000 {
                    assert!(
                        e.status.has(EstimateStatus::GATED),
                        "{algo}: outlier not gated"
                    );
                }
                if k > 1500 {
                    worst = worst.max((e.state.x_m - truth.x_m).hypot(e.state.y_m - truth.y_m));
                }
            }
            assert_eq!(tracker.gated_total(), 1, "{algo}");
            assert!(
                worst < 0.05,
                "{algo}: position error {worst} m after the outlier"
            );
        }
    }

    #[test]
    fn the_gate_reopens_when_the_target_really_moved() {
        let est = build(
            crate::estimate::Algo::Luenberger,
            &EstimatorConfig::default(),
        );
        let Ok(est) = est else {
            panic!("luenberger builds")
        };
        let mut tracker = SampleIntake::new(est, InitPolicy::Given(State::new(0.0, 0.0, 0.0, 0.0)))
            .with_gate(Some(5.0));
        let mut last = None;
        for k in 0..=1000 {
            let t = k as f64 * 1e-3;
            let x = if k == 0 { 0.0 } else { 100.0 };
            last = tracker.on_sample(t, Some(Position::new(x, 0.0))).ok();
        }
        assert!(tracker.gated_total() >= u64::from(MAX_CONSECUTIVE_GATED));
        let x = last.map_or(f64::NAN, |e| e.state.x_m);
        assert!(
            (x - 100.0).abs() < 0.1,
            "the tracker did not follow the move: x = {x}"
        );
    }

    #[test]
    fn refuses_time_going_backwards() {
        let est = build(
            crate::estimate::Algo::Luenberger,
            &EstimatorConfig::default(),
        );
        let Ok(est) = est else {
            panic!("luenberger builds")
        };
        let mut tracker = SampleIntake::new(est, InitPolicy::Given(State::default()));
        assert!(tracker
            .on_sample(1.0, Some(Position::new(0.0, 0.0)))
            .is_ok());
        assert_eq!(
            tracker.on_sample(0.5, Some(Position::new(0.0, 0.0))),
            Err(IntakeError::TimeWentBackwards {
                t_s: 0.5,
                previous_s: 1.0
            })
        );
        assert!(tracker.on_sample(f64::NAN, None).is_err());
    }
}
