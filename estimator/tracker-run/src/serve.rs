//! The iceoryx2 shell of `tracker-run`: the node, the track-list publisher (created before the
//! scan subscriber, so that once the emulator sees this process subscribed, the monitor can
//! already receive its track lists), the wait loop and the publishing of each answer.
//!
//! Wait modes ([`crate::WaitMode`]), as in `estimator-run`:
//! * `waitset`: sleep in a WaitSet on the scan event, with a [`RESCUE_INTERVAL`] safety net
//!   (iceoryx2 0.10 can lose a wake-up; the receiver is drained every interval anyway);
//! * `predictive`: `pipeline_rt::predictive::PredictiveWaiter` learns the scan period from the
//!   scans' publish times; sleep (absolute deadline) to its margin before the next scan, poll
//!   until its window after it, then fall back to one WaitSet wait.

use std::cell::Cell;

use anyhow::Context;
use cli_support::exit::BadInput;
use iceoryx2::prelude::*;
use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, run_waitset, termination_requested};
use pipeline_ipc::slices::{SliceReceiver, SliceSender};
use pipeline_ipc::{services, RunId};
use pipeline_rt as rt;
use pipeline_rt::clock::monotonic_ns;
use pipeline_rt::predictive::PredictiveWaiter;
use shared_types::payload::{encode_name, Detection, ScanHeader, TrackEntry, TrackListHeader};

use crate::worker::{MakeTracker, Worker};
use crate::WaitMode;

/// Safety-net wake-up of the WaitSet (see `estimator-run`'s `RESCUE_INTERVAL`).
pub const RESCUE_INTERVAL: std::time::Duration = std::time::Duration::from_millis(10);

pub struct Settings {
    pub run_id: String,
    pub name: String,
    pub algo_code: u32,
    pub threads: usize,
    pub wait: WaitMode,
    pub cpu: Option<usize>,
    pub rt_priority: Option<i32>,
    pub make: MakeTracker,
}

type Scans = SliceReceiver<Detection, ScanHeader>;
type Lists = SliceSender<TrackEntry, TrackListHeader>;

struct Shell {
    worker: Worker,
    lists: Lists,
    tag: String,
}

impl Shell {
    /// Handles every pending scan; returns the publish time of the newest, if any.
    fn drain(&mut self, scans: &Scans) -> anyhow::Result<Option<u64>> {
        let mut newest = None;
        loop {
            let worker = &mut self.worker;
            let got =
                scans.receive_with(|h, d| (h.publish_ns, worker.take(h, d, monotonic_ns())))?;
            let Some((publish_ns, taken)) = got else {
                return Ok(newest);
            };
            newest = Some(publish_ns);
            let Some(taken) = taken else {
                continue;
            };
            let (header, entries) = self.worker.step(&taken)?;
            let sent = self.lists.send_with(
                entries.len(),
                |_| {
                    let mut h: TrackListHeader = header;
                    h.publish_ns = monotonic_ns();
                    h
                },
                |i| entries[i],
            );
            match sent {
                Ok(()) => self.worker.counters.answered += 1,
                Err(e) => {
                    if self.worker.counters.publish_failures == 0 {
                        tracing::warn!("{}: publishing track list {}: {e}", self.tag, header.seq);
                    }
                    self.worker.counters.publish_failures += 1;
                }
            }
        }
    }
}

pub fn serve(settings: Settings) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    let run_id = RunId::new(&settings.run_id).map_err(|e| BadInput(e.to_string()))?;
    let name = encode_name(&settings.name).map_err(|e| BadInput(format!("--name: {e}")))?;
    let tag = format!("tracker[{}]", settings.name);
    // Built before any port: a bad configuration is refused (exit 2) before the run sees us.
    let worker =
        Worker::new(settings.make, name, settings.algo_code, settings.threads).context("--algo")?;
    if let Err(w) = rt::set_timer_slack_ns(1) {
        tracing::warn!("{tag}: {w}");
    }
    if let Some(cpu) = settings.cpu {
        if let Err(w) = rt::pin_to_cpu(cpu) {
            tracing::warn!("{tag}: {w}");
        }
    }
    if let Some(prio) = settings.rt_priority {
        for w in rt::make_realtime(prio) {
            tracing::warn!("{tag}: {w} (continuing without it)");
        }
    }
    let node = services::create_node(&run_id, &format!("tracker/{}", settings.name))?;
    let lists = SliceSender::new(
        &services::tracks_service(&node, &run_id)?,
        &services::event_service(&node, &run_id, services::TRACKS)?,
    )?;
    let scans = SliceReceiver::new(
        &services::scan_service(&node, &run_id)?,
        &services::event_service(&node, &run_id, services::SCAN)?,
    )?;
    tracing::info!(
        "{tag}: run '{run_id}', algo code {}, {} thread(s), waiting ({:?})",
        settings.algo_code,
        settings.threads,
        settings.wait
    );
    let mut shell = Shell {
        worker,
        lists,
        tag: tag.clone(),
    };
    match settings.wait {
        WaitMode::Waitset => serve_waitset(&scans, &mut shell)?,
        WaitMode::Predictive => serve_predictive(&scans, &mut shell)?,
    }
    let c = &shell.worker.counters;
    eprintln!(
        "{tag}: stopping: {} track lists published, {} refused scans skipped, {} detections skipped",
        c.answered,
        c.refused(),
        c.non_finite_detections + c.implausible_detections
    );
    eprintln!("{tag}: stats {}", serde_json::to_string(c)?);
    Ok(())
}

fn serve_waitset(scans: &Scans, shell: &mut Shell) -> anyhow::Result<()> {
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("create waitset: {e:?}"))?;
    let guard = waitset
        .attach_notification(scans)
        .map_err(|e| anyhow::anyhow!("attach scan listener: {e:?}"))?;
    let rescue = waitset
        .attach_interval(RESCUE_INTERVAL)
        .map_err(|e| anyhow::anyhow!("attach rescue interval: {e:?}"))?;
    let failure: Cell<Option<anyhow::Error>> = Cell::new(None);
    let on_event = |id: WaitSetAttachmentId<ipc::Service>| {
        if id.has_event_from(&guard) || id.has_event_from(&rescue) {
            let result = scans
                .clear_events()
                .map_err(anyhow::Error::from)
                .and_then(|()| shell.drain(scans).map(|_| ()));
            if let Err(e) = result {
                failure.set(Some(e));
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    };
    run_waitset(&waitset, on_event)?;
    match failure.into_inner() {
        Some(e) => Err(e).context("handling a scan"),
        None => Ok(()),
    }
}

fn serve_predictive(scans: &Scans, shell: &mut Shell) -> anyhow::Result<()> {
    use iceoryx2::waitset::WaitSetRunResult;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("create waitset: {e:?}"))?;
    let guard = waitset
        .attach_notification(scans)
        .map_err(|e| anyhow::anyhow!("attach scan listener: {e:?}"))?;
    let mut waiter = PredictiveWaiter::new();
    loop {
        if termination_requested() {
            return Ok(());
        }
        if let Some((wake_ns, until_ns)) = waiter.plan() {
            if wake_ns > monotonic_ns() {
                rt::sleep_until_ns(wake_ns, termination_requested);
                waiter.on_wake(wake_ns, monotonic_ns());
            }
            let mut newest = None;
            loop {
                if let Some(p) = shell.drain(scans)? {
                    newest = Some(p);
                    break;
                }
                if monotonic_ns() > until_ns {
                    break;
                }
                std::hint::spin_loop();
            }
            match newest {
                Some(publish_ns) => {
                    scans.clear_events()?;
                    waiter.on_sample(publish_ns);
                    continue;
                }
                None => waiter.on_miss(),
            }
        }
        let mut failure: Option<anyhow::Error> = None;
        let result = waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        if let Err(e) = scans.clear_events() {
                            failure = Some(e.into());
                            return CallbackProgression::Stop;
                        }
                    }
                    CallbackProgression::Continue
                },
                RESCUE_INTERVAL,
            )
            .map_err(|e| anyhow::anyhow!("wait: {e:?}"))?;
        if let Some(e) = failure {
            return Err(e).context("handling a scan");
        }
        if let Some(p) = shell.drain(scans)? {
            waiter.on_sample(p);
        }
        if matches!(result, WaitSetRunResult::TerminationRequest) {
            return Ok(());
        }
    }
}
