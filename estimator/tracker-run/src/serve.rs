//! The iceoryx2 shell of `tracker-run`: the node, the track-list publisher (created before the
//! scan subscriber, so that once the emulator sees this process subscribed, the monitor can
//! already receive its track lists), the wait loop and the publishing of each answer.
//!
//! Wait modes ([`crate::WaitMode`]): the wait loop of `pipeline_ipc::wait`, as in
//! `estimator-run`:
//! * `waitset`: sleep in a WaitSet on the scan event, with the `RESCUE_INTERVAL` safety net
//!   (iceoryx2 0.10 can lose a wake-up; the receiver is drained every interval anyway);
//! * `predictive`: learn the scan period from the scans' publish times; sleep (absolute
//!   deadline) to a margin before the next scan, poll until a window after it (spinning, not
//!   yielding), then fall back to one WaitSet wait.

use anyhow::Context;
use cli_support::exit::BadInput;
use pipeline_ipc::housekeeping::quiet_iceoryx_logs;
use pipeline_ipc::slices::{SliceReceiver, SliceSender};
use pipeline_ipc::wait::{self, Drained, PollPause};
use pipeline_ipc::{services, RunId};
use pipeline_rt as rt;
use pipeline_rt::clock::{monotonic_ns, publish_stamp_ns};
use wire::payload::{encode_name, Detection, ScanHeader, TrackEntry, TrackListHeader};

use crate::worker::{MakeTracker, Worker};
use crate::WaitMode;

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
                    (h.times.publish_ns, h.times.publish_realtime_ns) = publish_stamp_ns();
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
    for w in rt::prepare_thread(settings.cpu, settings.rt_priority) {
        tracing::warn!("{tag}: {w}");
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
    wait::serve(&scans, settings.wait.into(), PollPause::Spin, || {
        shell
            .drain(&scans)
            .map(Drained::from)
            .context("handling a scan")
    })?;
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
