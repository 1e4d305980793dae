//! `--replay FILE.mcap`: publishes a recorded radar stream again (a recording of the `recorder`,
//! read with `recorder::read_run_mcap`). Every `/radar` message is published in publish order with
//! its recorded `seq`, `t_sim_s`, `x_m`, `y_m` and `flags` (duplicates, reordered or backwards
//! samples of a fault-injected run included; only `publish_ns` is new), and the `/truth` of the
//! same seq right after the first radar sample of that seq, so the monitor computes errors as in
//! the recorded run. The status messages carry the recorded radar rate and scenario name.
//!
//! Pacing, one of:
//! * recorded pace (default): sample `i` is due `t_sim_s[i] - t_sim_s[0]` after the start, on the
//!   emulator's absolute-deadline pacer ([`crate::pacing::Pacer`]); a sample whose time is not
//!   after an earlier one's (a reordered or backwards sample) is due at once.
//! * `--as-fast-as-possible`: lock-step. Sample `k + 1` is published only once every estimator
//!   the run has has answered sample `k`, so no estimator can lose a sample whatever its speed
//!   (nothing queues: each subscriber buffer holds at most one radar sample). "Every estimator" is
//!   the number of publishers of the run's estimate service once the `--wait-for-subscribers`
//!   radar subscribers are connected: an `estimator-run` creates its estimate publisher before its
//!   radar subscriber, so each estimator the emulator waited for is counted. The emulator
//!   subscribes to the estimates itself (subscriber + listener; it sleeps on the estimate event,
//!   woken at least every [`ANSWER_POLL`] in case iceoryx2 loses a wake-up) and counts the distinct
//!   estimator names that answered seq `k`. No answer within `--answer-timeout-s` is an error
//!   (exit 1), never a silent skip. Chosen over a fixed slower rate or a credit window because it
//!   needs no tuning and its guarantee does not depend on timing: an estimator that stalls just
//!   stalls the replay. Its limits follow from it: the stream must be one the estimators answer
//!   sample by sample (seqs and times strictly increasing, in small steps, defined flag bits,
//!   positions on Earth: checked before anything is published, else exit 2 naming the message),
//!   estimators in standby (`--warmup-s`, `--seed-from-slot`) cannot pace it, and the monitor and
//!   the recorder are not waited for (their subscriber buffers hold 2048 radar samples; the
//!   recorder counts any gap).
//!
//! Bad files (not MCAP, a malformed message, no radar, a time beyond [`MAX_REPLAY_SPAN_S`] of the
//! first) exit 2 naming the file and the message, before any service is opened: nothing is
//! published.

use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use cli_support::exit::BadInput;
use hdrhistogram::Histogram;
use iceoryx2::prelude::PortFactory;
use pipeline_ipc::housekeeping::termination_requested;
use pipeline_ipc::ports::{Receiver, Sender};
use pipeline_ipc::{services, RunId};
use pipeline_rt::clock::{monotonic_ns, publish_stamp_ns};
use pipeline_rt::host::this_host_id;
use recorder::{RecordedRadar, RecordedRun};
use wire::payload::{
    encode_name, Estimate, RadarSample, TruthSample, NAME_LEN, RADAR_DROPOUT, RADAR_LAST,
    RADAR_VALID,
};

use crate::lifecycle;
use crate::pacing::{Lateness, Pacer};

/// Latest time of a replayed sample after the first one's, s (a day: a longer wait is a broken
/// or hostile file).
pub const MAX_REPLAY_SPAN_S: f64 = 86_400.0;
/// `--as-fast-as-possible`: largest seq step between consecutive samples (the estimators refuse
/// a jump beyond 100 000 until the next sample confirms it: it would never be answered).
pub const MAX_AFAP_SEQ_STEP: u64 = 1_000;
/// `--as-fast-as-possible`: largest time step between consecutive samples, s (the estimators
/// refuse a gap beyond 5 s likewise).
pub const MAX_AFAP_TIME_STEP_S: f64 = 1.0;
/// `--as-fast-as-possible`: largest |x|, |y| of a valid position, m (the estimators refuse
/// beyond 1e6 m).
pub const MAX_AFAP_POSITION_M: f64 = 1.0e5;
/// Longest sleep between two looks for answers.
pub const ANSWER_POLL: Duration = Duration::from_millis(1);

/// What the replay mode needs from the command line.
pub struct ReplayArgs<'a> {
    pub run_id: &'a str,
    pub path: &'a Path,
    pub as_fast_as_possible: bool,
    pub answer_timeout_s: f64,
    pub duration_s: Option<f64>,
    /// The rate of the status messages when the recording has no plausible one.
    pub fallback_rate_hz: f64,
    pub feed: lifecycle::FeedSettings<'a>,
}

/// One sample to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    radar: RadarSample,
    truth: Option<TruthSample>,
    /// Due this long after the start (recorded pace).
    offset_ns: u64,
}

/// The samples of a recording, checked, in publish order.
#[derive(Debug, Clone, PartialEq)]
struct Plan {
    steps: Vec<Step>,
    rate_hz: f64,
    scenario: String,
    /// Truth samples of the file with no radar sample of their seq (not published).
    truth_unpaired: usize,
}

/// Why a message cannot be replayed: names the file and the `/radar` message.
fn bad_message(path: &Path, i: usize, r: &RecordedRadar, what: String) -> anyhow::Error {
    BadInput(format!(
        "{}: /radar message #{i} (publish order, seq {}): {what}",
        path.display(),
        r.seq
    ))
    .into()
}

/// The median step of `times_s`, if there are two.
fn median_step_s(times_s: &[f64]) -> Option<f64> {
    let mut steps: Vec<f64> = times_s.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    Some(steps[steps.len() / 2])
}

impl Plan {
    /// Checks `rec` (from `path`) and lays out its samples (see the module docs).
    fn new(
        path: &Path,
        rec: &RecordedRun,
        duration_s: Option<f64>,
        lock_step: bool,
        fallback_rate_hz: f64,
    ) -> anyhow::Result<Self> {
        let Some(first) = rec.radar.first() else {
            return Err(BadInput(format!(
                "{}: the recording holds no /radar messages ({} on /truth, {} on /emulator/status)",
                path.display(),
                rec.truth.len(),
                rec.status.len()
            ))
            .into());
        };
        let t0 = first.t_sim_s;
        let limit_s = match duration_s {
            Some(d) if d.is_finite() && d >= 0.0 => d,
            Some(d) => return Err(BadInput(format!("--duration {d} must be >= 0")).into()),
            None => f64::INFINITY,
        };
        let mut truth: HashMap<u64, TruthSample> = HashMap::with_capacity(rec.truth.len());
        for t in &rec.truth {
            truth.entry(t.seq).or_insert_with(|| t.to_wire());
        }
        let mut steps = Vec::with_capacity(rec.radar.len());
        let mut prev: Option<&RecordedRadar> = None;
        for (i, r) in rec.radar.iter().enumerate() {
            let since_s = r.t_sim_s - t0;
            if !(r.t_sim_s.is_finite() && since_s.abs() <= MAX_REPLAY_SPAN_S) {
                return Err(bad_message(
                    path,
                    i,
                    r,
                    format!(
                        "t_sim_s {} is {since_s} s from the first sample's (at most {MAX_REPLAY_SPAN_S} s)",
                        r.t_sim_s
                    ),
                ));
            }
            if since_s > limit_s + 1e-9 {
                break;
            }
            if lock_step {
                check_lock_step(path, i, r, prev)?;
            }
            prev = Some(r);
            steps.push(Step {
                radar: r.to_wire(),
                truth: truth.remove(&r.seq),
                offset_ns: (since_s * 1e9).round().max(0.0) as u64,
            });
        }
        let times: Vec<f64> = rec.radar.iter().take(10_001).map(|r| r.t_sim_s).collect();
        let rate_hz = rec
            .rate_hz()
            .or_else(|| {
                median_step_s(&times)
                    .filter(|s| *s > 0.0)
                    .map(|s| 1.0 / s)
                    .filter(|r| r.is_finite() && *r <= 100_000.0)
            })
            .unwrap_or(fallback_rate_hz);
        let scenario = rec.scenario().map(str::to_string).unwrap_or_else(|| {
            path.file_stem()
                .map_or("replay".into(), |s| s.to_string_lossy().into_owned())
        });
        Ok(Self {
            steps,
            rate_hz,
            scenario,
            truth_unpaired: truth.len(),
        })
    }
}

/// The lock-step conditions of the module docs for `/radar` message `i` after `prev`.
fn check_lock_step(
    path: &Path,
    i: usize,
    r: &RecordedRadar,
    prev: Option<&RecordedRadar>,
) -> anyhow::Result<()> {
    let known = RADAR_VALID | RADAR_DROPOUT | RADAR_LAST;
    let why = if r.flags & !known != 0 {
        Some(format!(
            "flag bits {:#x} the wire does not define",
            r.flags & !known
        ))
    } else if r.flags & RADAR_VALID != 0
        && (r.position.x_m.abs() > MAX_AFAP_POSITION_M
            || r.position.y_m.abs() > MAX_AFAP_POSITION_M)
    {
        Some(format!(
            "position ({}, {}) beyond {MAX_AFAP_POSITION_M} m",
            r.position.x_m, r.position.y_m
        ))
    } else if let Some(p) = prev {
        if r.seq <= p.seq || r.seq - p.seq > MAX_AFAP_SEQ_STEP {
            Some(format!(
                "seq after {} is not 1..={MAX_AFAP_SEQ_STEP} higher",
                p.seq
            ))
        } else if !(r.t_sim_s > p.t_sim_s && r.t_sim_s - p.t_sim_s <= MAX_AFAP_TIME_STEP_S) {
            Some(format!(
                "t_sim_s {} is not 0..{MAX_AFAP_TIME_STEP_S} s after the previous {}",
                r.t_sim_s, p.t_sim_s
            ))
        } else {
            None
        }
    } else {
        None
    };
    match why {
        Some(what) => Err(bad_message(
            path,
            i,
            r,
            format!(
                "{what}: the estimators would not answer it, so --as-fast-as-possible cannot wait for it (replay it at the recorded pace)"
            ),
        )),
        None => Ok(()),
    }
}

/// Waits for the answers of every estimator to one seq (`--as-fast-as-possible`).
struct AnswerWaiter {
    estimates: Receiver<Estimate>,
    expected: usize,
    timeout: Duration,
    answered: Vec<[u8; NAME_LEN]>,
    wait_ns: Histogram<u64>,
}

impl AnswerWaiter {
    /// Waits on `estimates` for every estimator that publishes on `estimate_service` now, at
    /// most `answer_timeout_s` per seq; none is bad input (nothing would pace the replay).
    fn new(
        estimates: Receiver<Estimate>,
        estimate_service: &services::EstimateService,
        answer_timeout_s: f64,
    ) -> anyhow::Result<Self> {
        let expected = estimate_service.dynamic_config().number_of_publishers();
        if expected == 0 {
            return Err(BadInput(
                "--as-fast-as-possible: no estimator publishes on the run (nothing to pace the replay); start the estimators first and count them in --wait-for-subscribers".into(),
            )
            .into());
        }
        Ok(Self {
            estimates,
            expected,
            timeout: Duration::from_secs_f64(answer_timeout_s),
            answered: Vec::with_capacity(expected),
            wait_ns: Histogram::new_with_bounds(1, 600_000_000_000, 3)?,
        })
    }

    /// Returns `false` if termination was requested meanwhile.
    fn wait_for(&mut self, seq: u64) -> anyhow::Result<bool> {
        self.answered.clear();
        let since = Instant::now();
        let since_ns = monotonic_ns();
        loop {
            while let Some(e) = self.estimates.receive()? {
                if e.seq == seq && !self.answered.contains(&e.name) {
                    self.answered.push(e.name);
                }
            }
            if self.answered.len() >= self.expected {
                self.wait_ns
                    .saturating_record(monotonic_ns().saturating_sub(since_ns).max(1));
                return Ok(true);
            }
            if termination_requested() {
                return Ok(false);
            }
            if since.elapsed() > self.timeout {
                let names: Vec<String> = self
                    .answered
                    .iter()
                    .map(wire::payload::decode_name)
                    .collect();
                anyhow::bail!(
                    "--as-fast-as-possible: {} of {} estimators answered seq {seq} within {:?} (answered: {})",
                    self.answered.len(),
                    self.expected,
                    self.timeout,
                    if names.is_empty() { "none".into() } else { names.join(", ") }
                );
            }
            self.estimates
                .listener()
                .timed_wait(|_| {}, ANSWER_POLL)
                .map_err(|e| anyhow::anyhow!("waiting for estimates: {e:?}"))?;
        }
    }
}

/// The end-of-run summary of the replay mode.
#[derive(Debug, serde::Serialize)]
struct ReplaySummary {
    run_id: String,
    replay: String,
    scenario: String,
    rate_hz: f64,
    as_fast_as_possible: bool,
    samples: u64,
    truth_samples: u64,
    truth_unpaired: usize,
    dropouts: u64,
    first_seq: Option<u64>,
    last_seq: Option<u64>,
    /// Estimators waited for per sample (`--as-fast-as-possible`; 0 otherwise).
    answers_per_sample: usize,
    /// From the first publish to the last answer (or publish), s.
    wall_s: f64,
    samples_per_s: f64,
    /// `--as-fast-as-possible`: publish-to-last-answer time per sample.
    answer_wait_us: lifecycle::QuantilesUs,
    wake_lateness: Lateness,
    stopped_early: bool,
}

/// Runs the replay mode (module docs): checks the flags and the recording, opens the ports,
/// waits for the subscribers (and counts the estimators that pace a lock-step replay), publishes
/// the samples and ends with the summary.
pub fn run(a: ReplayArgs<'_>) -> anyhow::Result<()> {
    let run_id = RunId::new(a.run_id)?;
    let plan = checked_plan(&a)?;
    let label = a.path.display().to_string();
    let scenario_name = encode_name(match lifecycle::name_prefix(&plan.scenario) {
        "" => "replay",
        s => s,
    })?;
    let period_ns = (1e9 / plan.rate_hz).round().max(1.0) as u64;

    lifecycle::setup_realtime(a.feed.cpu, a.feed.rt_priority);
    let node = services::create_node(&run_id, "emulator")?;
    let estimate_service = services::estimate_service(&node, &run_id)?;
    let estimates = if a.as_fast_as_possible {
        Some(Receiver::new(
            &estimate_service,
            &services::event_service(&node, &run_id, services::ESTIMATE)?,
        )?)
    } else {
        None
    };
    let lifecycle::RadarPorts {
        radar_service,
        radar,
        truth,
        mut status,
    } = lifecycle::RadarPorts::open(&node, &run_id, plan.rate_hz, scenario_name)?;
    if !lifecycle::wait_for_subscribers(
        || radar_service.dynamic_config().number_of_subscribers(),
        a.feed.wait_for_subscribers,
        a.feed.wait_timeout_s,
        "radar",
    )? {
        return Ok(());
    }
    let mut waiter = estimates
        .map(|estimates| AnswerWaiter::new(estimates, &estimate_service, a.answer_timeout_s))
        .transpose()?;
    status.send_running()?;
    tracing::info!(
        "run '{run_id}', replaying {} ({} radar samples, {} with truth, scenario '{}', {} Hz), {}, {} radar subscriber(s)",
        label,
        plan.steps.len(),
        plan.steps.iter().filter(|s| s.truth.is_some()).count(),
        plan.scenario,
        plan.rate_hz,
        match &waiter {
            Some(w) => format!("as fast as {} estimator(s) answer", w.expected),
            None => "at the recorded pace".into(),
        },
        radar_service.dynamic_config().number_of_subscribers()
    );

    let mut pacer = Pacer::new(period_ns, 2_000_000)?;
    let replayed = publish_plan(&plan, &radar, &truth, &mut pacer, waiter.as_mut())?;
    let lateness = if waiter.is_some() {
        Lateness::default()
    } else {
        pacer.lateness()
    };
    status.send_finished(replayed.sent, replayed.last_seq, &lateness)?;
    let summary = ReplaySummary {
        run_id: run_id.to_string(),
        replay: label,
        scenario: plan.scenario.clone(),
        rate_hz: plan.rate_hz,
        as_fast_as_possible: waiter.is_some(),
        samples: replayed.sent,
        truth_samples: replayed.truth_sent,
        truth_unpaired: plan.truth_unpaired,
        dropouts: replayed.dropouts,
        first_seq: replayed.first_seq,
        last_seq: replayed.last_seq,
        answers_per_sample: waiter.as_ref().map_or(0, |w| w.expected),
        wall_s: replayed.wall_s,
        samples_per_s: if replayed.wall_s > 0.0 {
            replayed.sent as f64 / replayed.wall_s
        } else {
            0.0
        },
        answer_wait_us: waiter
            .as_ref()
            .map(|w| lifecycle::quantiles_us(&w.wait_ns))
            .unwrap_or_default(),
        wake_lateness: lateness,
        stopped_early: replayed.stopped_early,
    };
    lifecycle::finish(&summary, a.feed.summary_out, a.feed.linger_ms)
}

/// Checks the replay's flags, then reads the recording and lays out its samples: bad input is
/// refused before any service is opened.
fn checked_plan(a: &ReplayArgs<'_>) -> anyhow::Result<Plan> {
    if !(a.answer_timeout_s.is_finite() && a.answer_timeout_s > 0.0) {
        return Err(BadInput(format!(
            "--answer-timeout-s {} must be a positive number",
            a.answer_timeout_s
        ))
        .into());
    }
    lifecycle::check_rate_hz(a.fallback_rate_hz)?;
    let rec = recorder::read_run_mcap(a.path)?;
    Plan::new(
        a.path,
        &rec,
        a.duration_s,
        a.as_fast_as_possible,
        a.fallback_rate_hz,
    )
}

/// What the publishing loop of a replay did.
#[derive(Debug, Default)]
struct Replayed {
    sent: u64,
    truth_sent: u64,
    dropouts: u64,
    first_seq: Option<u64>,
    /// The highest seq published.
    last_seq: Option<u64>,
    /// From the first publish to the last answer (or publish), s.
    wall_s: f64,
    /// Termination was requested before the last sample.
    stopped_early: bool,
}

/// Publishes the steps of `plan` on `radar` and `truth`, stamped now: at the recorded pace on
/// `pacer`, or in lock-step with the estimators' answers when there is a `waiter`.
fn publish_plan(
    plan: &Plan,
    radar: &Sender<RadarSample>,
    truth: &Sender<TruthSample>,
    pacer: &mut Pacer,
    mut waiter: Option<&mut AnswerWaiter>,
) -> anyhow::Result<Replayed> {
    let mut replayed = Replayed::default();
    let mut started_ns = None;
    let host_id = this_host_id();
    for step in &plan.steps {
        if waiter.is_none() {
            pacer.wait_until_offset(step.offset_ns);
        }
        if termination_requested() {
            replayed.stopped_early = true;
            break;
        }
        let mut r = step.radar;
        (r.publish_ns, r.publish_realtime_ns) = publish_stamp_ns();
        r.host_id = host_id;
        started_ns.get_or_insert(r.publish_ns);
        radar.send(r).context("publishing a radar sample")?;
        if let Some(t) = step.truth {
            truth.send(t).context("publishing a truth sample")?;
            replayed.truth_sent += 1;
        }
        replayed.sent += 1;
        replayed.dropouts += u64::from(r.flags & RADAR_DROPOUT != 0);
        replayed.first_seq.get_or_insert(r.seq);
        replayed.last_seq = Some(replayed.last_seq.map_or(r.seq, |l| l.max(r.seq)));
        if let Some(w) = waiter.as_deref_mut() {
            if !w.wait_for(r.seq)? {
                replayed.stopped_early = true;
                break;
            }
        }
    }
    replayed.wall_s = started_ns.map_or(0.0, |s| monotonic_ns().saturating_sub(s) as f64 * 1e-9);
    Ok(replayed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn radar(seq: u64, t: f64, flags: u32) -> RecordedRadar {
        RecordedRadar {
            seq,
            t_sim_s: t,
            stamp: recorder::RecordedPublishStamp {
                publish_ns: 0,
                publish_realtime_ns: 0,
                host_id: 0,
            },
            position: recorder::RecordedPoint { x_m: 1.0, y_m: 2.0 },
            flags,
            valid: flags & RADAR_VALID != 0,
            dropout: flags & RADAR_DROPOUT != 0,
            last: false,
            recorded_ns: 0,
        }
    }

    fn run_of(radar: Vec<RecordedRadar>) -> RecordedRun {
        RecordedRun {
            radar,
            ..RecordedRun::default()
        }
    }

    #[test]
    fn samples_keep_their_recorded_fields_and_offsets_follow_the_recorded_times() {
        let mut rec = run_of(vec![
            radar(5, 1.0, RADAR_VALID),
            radar(6, 1.01, RADAR_VALID),
            radar(8, 1.03, RADAR_DROPOUT),
        ]);
        rec.radar[2].position.x_m = f64::NAN;
        rec.truth.push(recorder::RecordedTruth {
            seq: 6,
            t_sim_s: 1.01,
            radar_publish_ns: None,
            state: recorder::RecordedState {
                pose: recorder::RecordedPose::new(3.0, 4.0, 5.0, 0.1),
                delta_f_rad: 0.0,
                accel_mps2: 0.0,
            },
            recorded_ns: 0,
        });
        let plan = Plan::new(Path::new("r.mcap"), &rec, None, true, 1000.0).unwrap();
        assert_eq!(plan.steps.len(), 3);
        assert_eq!(plan.steps[0].offset_ns, 0);
        assert_eq!(plan.steps[2].offset_ns, 30_000_000);
        assert_eq!(plan.steps[2].radar.flags, RADAR_DROPOUT);
        assert!(plan.steps[2].radar.x_m.is_nan());
        assert_eq!(plan.steps[1].truth.map(|t| t.state.x_m), Some(3.0));
        assert!(plan.steps[0].truth.is_none());
        assert!((plan.rate_hz - 50.0).abs() < 1e-6, "median step 0.02 s");
        assert_eq!(plan.scenario, "r");
        let cut = Plan::new(Path::new("r.mcap"), &rec, Some(0.015), true, 1000.0).unwrap();
        assert_eq!(cut.steps.len(), 2);
    }

    #[test]
    fn a_stream_the_estimators_would_refuse_cannot_be_replayed_in_lock_step() {
        for (bad, what) in [
            (vec![radar(1, 0.0, 1), radar(1, 0.001, 1)], "seq after 1"),
            (vec![radar(1, 0.0, 1), radar(2, 0.0, 1)], "t_sim_s 0"),
            (vec![radar(1, 0.0, 1), radar(2, 3.0, 1)], "t_sim_s 3"),
            (vec![radar(1, 0.0, 1 << 7)], "flag bits 0x80"),
        ] {
            let rec = run_of(bad.clone());
            let err = Plan::new(Path::new("x.mcap"), &rec, None, true, 1000.0).unwrap_err();
            let text = format!("{err:#}");
            assert!(text.contains("x.mcap") && text.contains(what), "{text}");
            assert!(text.contains("/radar message #"), "{text}");
            // At the recorded pace they are published as recorded.
            assert_eq!(
                Plan::new(Path::new("x.mcap"), &rec, None, false, 1000.0)
                    .unwrap()
                    .steps
                    .len(),
                bad.len()
            );
        }
    }

    #[test]
    fn a_recording_without_radar_or_with_a_far_time_is_refused() {
        let err = Plan::new(Path::new("e.mcap"), &run_of(vec![]), None, false, 1.0).unwrap_err();
        assert!(format!("{err}").contains("no /radar"), "{err}");
        let far = run_of(vec![radar(0, 0.0, 1), radar(1, 1e9, 1)]);
        let err = Plan::new(Path::new("f.mcap"), &far, None, false, 1.0).unwrap_err();
        assert!(format!("{err}").contains("message #1"), "{err}");
    }
}
