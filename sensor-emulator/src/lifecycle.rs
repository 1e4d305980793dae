//! What both modes (radar samples in `main`, scans in [`crate::scene_feed`]) do around their
//! publishing loop: the real-time setup, the wait for subscribers, the status messages (running,
//! then finished with the pacing lateness) and the end of a run (the summary on stdout and in
//! `--summary-out`, then the linger).

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use cli_support::atomic_file::write_atomic;
use cli_support::exit::BadInput;
use hdrhistogram::Histogram;
use iceoryx2::prelude::{ipc, Node};
use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, termination_requested};
use pipeline_ipc::ports::Sender;
use pipeline_ipc::{services, RunId};
use pipeline_rt as rt;
use pipeline_rt::host::this_host_id;
use wire::payload::{EmulatorStatus, NAME_LEN, PHASE_FINISHED, PHASE_RUNNING};
use wire::{RadarSample, TruthSample};

use crate::pacing::Lateness;

/// Quiets iceoryx2's logs, then asks for a 1 ns timer slack, the CPU `cpu` and SCHED_FIFO at
/// `rt_priority`; a refusal is a warning.
pub fn setup_realtime(cpu: Option<usize>, rt_priority: Option<i32>) {
    quiet_iceoryx_logs();
    if let Err(w) = rt::set_timer_slack_ns(1) {
        tracing::warn!("{w}");
    }
    if let Some(cpu) = cpu {
        if let Err(w) = rt::pin_to_cpu(cpu) {
            tracing::warn!("{w}");
        }
    }
    if let Some(prio) = rt_priority {
        for w in rt::make_realtime(prio) {
            tracing::warn!("{w} (continuing without it)");
        }
    }
}

/// Refuses a radar rate `--rate-hz` outside (0, 100000] Hz (bad input).
pub fn check_rate_hz(rate_hz: f64) -> anyhow::Result<()> {
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0) {
        return Err(BadInput(format!("--rate-hz {rate_hz} must be in (0, 100000]")).into());
    }
    Ok(())
}

/// Quantiles of a duration histogram, microseconds.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct QuantilesUs {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// The quantiles of `h` (recorded in ns); zeros when it is empty.
pub fn quantiles_us(h: &Histogram<u64>) -> QuantilesUs {
    if h.is_empty() {
        return QuantilesUs::default();
    }
    let us = |ns: u64| ns as f64 / 1e3;
    QuantilesUs {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        max: us(h.max()),
    }
}

/// How every feed (scenario, scene, recording) is scheduled, starts and ends: the emulator's
/// own flags, the same for all.
#[derive(Debug, Clone, Copy)]
pub struct FeedSettings<'a> {
    pub cpu: Option<usize>,
    pub rt_priority: Option<i32>,
    pub wait_for_subscribers: usize,
    pub wait_timeout_s: f64,
    pub linger_ms: u64,
    pub summary_out: Option<&'a Path>,
}

/// The ports of a radar feed (a scenario, a CSV or a recording): radar and truth samples with
/// their events, and the status.
pub struct RadarPorts {
    pub radar_service: services::RadarService,
    pub radar: Sender<RadarSample>,
    pub truth: Sender<TruthSample>,
    pub status: StatusPublisher,
}

impl RadarPorts {
    /// Opens them on `node` for `run_id`; the status names `scenario` at `rate_hz`.
    pub fn open(
        node: &Node<ipc::Service>,
        run_id: &RunId,
        rate_hz: f64,
        scenario: [u8; NAME_LEN],
    ) -> anyhow::Result<Self> {
        let radar_service = services::radar_service(node, run_id)?;
        let radar = Sender::new(
            &radar_service,
            &services::event_service(node, run_id, services::RADAR)?,
        )?;
        let truth = Sender::new(
            &services::truth_service(node, run_id)?,
            &services::event_service(node, run_id, services::TRUTH)?,
        )?;
        let status = StatusPublisher::new(node, run_id, rate_hz, scenario)?;
        Ok(Self {
            radar_service,
            radar,
            truth,
            status,
        })
    }
}

/// Waits until `connected()` (the subscribers of the `what` service) reaches `want`; `false` if
/// termination was requested meanwhile, an error after `timeout_s`.
pub fn wait_for_subscribers(
    connected: impl Fn() -> usize,
    want: usize,
    timeout_s: f64,
    what: &str,
) -> anyhow::Result<bool> {
    let waited_since = Instant::now();
    while connected() < want {
        if termination_requested() {
            tracing::info!("stopped while waiting for subscribers");
            return Ok(false);
        }
        if waited_since.elapsed() > Duration::from_secs_f64(timeout_s.max(0.0)) {
            anyhow::bail!(
                "only {} of {} {what} subscribers connected after {} s",
                connected(),
                want,
                timeout_s
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(true)
}

/// The longest prefix of `label` that fits a wire name (at most [`NAME_LEN`] bytes, cut at a
/// character boundary).
pub fn name_prefix(label: &str) -> &str {
    let mut cut = label.len().min(NAME_LEN);
    while !label.is_char_boundary(cut) {
        cut -= 1;
    }
    &label[..cut]
}

/// The emulator's status service and the message it last sent.
pub struct StatusPublisher {
    sender: Sender<EmulatorStatus>,
    msg: EmulatorStatus,
}

impl StatusPublisher {
    /// Opens the status service of `run_id`; the message says `running` at `rate_hz`, nothing
    /// published yet, under `name`.
    pub fn new(
        node: &Node<ipc::Service>,
        run_id: &RunId,
        rate_hz: f64,
        name: [u8; NAME_LEN],
    ) -> anyhow::Result<Self> {
        let sender = Sender::new(
            &services::status_service(node, run_id)?,
            &services::event_service(node, run_id, services::STATUS)?,
        )?;
        Ok(Self {
            sender,
            msg: EmulatorStatus {
                phase: PHASE_RUNNING,
                pid: std::process::id(),
                rate_hz,
                samples: 0,
                last_seq: u64::MAX,
                wake_lateness_p50_ns: 0,
                wake_lateness_p99_ns: 0,
                wake_lateness_max_ns: 0,
                overruns: 0,
                scenario: name,
                host_id: this_host_id(),
            },
        })
    }

    /// Sends the running status (once the subscribers are there: iceoryx2 delivers history only
    /// when the publisher next updates its connections, so an early status could reach a late
    /// monitor at the end).
    pub fn send_running(&self) -> anyhow::Result<()> {
        Ok(self.sender.send(self.msg)?)
    }

    /// Sends the finished status: `sent` published, the last one `last_sent`, and the pacing
    /// lateness.
    pub fn send_finished(
        &mut self,
        sent: u64,
        last_sent: Option<u64>,
        lateness: &Lateness,
    ) -> anyhow::Result<()> {
        self.msg.phase = PHASE_FINISHED;
        self.msg.samples = sent;
        self.msg.last_seq = last_sent.unwrap_or(u64::MAX);
        self.msg.wake_lateness_p50_ns = lateness.p50_ns;
        self.msg.wake_lateness_p99_ns = lateness.p99_ns;
        self.msg.wake_lateness_max_ns = lateness.max_ns;
        self.msg.overruns = lateness.overruns;
        Ok(self.sender.send(self.msg)?)
    }
}

/// Prints `summary` as the one JSON line on stdout, writes it to `summary_out`, then lingers
/// `linger_ms` so that readers drain the last samples while the publishers still exist.
pub fn finish<S: serde::Serialize>(
    summary: &S,
    summary_out: Option<&Path>,
    linger_ms: u64,
) -> anyhow::Result<()> {
    let json = serde_json::to_string(summary)?;
    println!("{json}");
    if let Some(path) = summary_out {
        write_atomic(path, json.as_bytes())
            .with_context(|| format!("writing --summary-out {}", path.display()))?;
    }
    let until = Instant::now() + Duration::from_millis(linger_ms);
    while Instant::now() < until && !termination_requested() {
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_cut_at_a_character_boundary() {
        assert_eq!(name_prefix("lane_change"), "lane_change");
        let long = "é".repeat(NAME_LEN);
        let cut = name_prefix(&long);
        assert!(cut.len() <= NAME_LEN && cut.len() >= NAME_LEN - 1);
        assert!(cut.chars().all(|c| c == 'é'));
    }
}
