//! The iceoryx2 shell of `tracker-run`: the node, the track-list publisher (created before the
//! scan subscriber, so that once the emulator sees this process subscribed, the monitor can
//! already receive its track lists), the wait loop and the publishing of each answer.
//!
//! Sharded (`--shard`): the shard also publishes and subscribes to the run's `handover` service;
//! before each scan's step it takes every hand-over list that arrived (its neighbours' are booked,
//! see [`crate::worker`]), after it it publishes its own (header: its wire name, the scan's seq
//! and time). A hand-over list that cannot be published is counted with the track lists'
//! publish failures.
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
use wire::payload::{decode_name, encode_name, Detection, ScanHeader, TrackEntry, TrackListHeader};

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
    pub sharding: Option<tracker_shard::Labeller>,
}

type Scans = SliceReceiver<Detection, ScanHeader>;
type Lists = SliceSender<TrackEntry, TrackListHeader>;

/// A shard's hand-over ports: its own lists out, everyone's in.
struct Handover {
    out: Lists,
    heard: SliceReceiver<TrackEntry, TrackListHeader>,
    group: String,
}

struct Shell {
    worker: Worker,
    lists: Lists,
    handover: Option<Handover>,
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
            self.hear_neighbours()?;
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
                Err(e) => self.publish_failed("track list", header.seq, &e),
            }
            self.send_handover(&header);
        }
    }

    fn publish_failed(&mut self, what: &str, seq: u64, e: &dyn std::fmt::Display) {
        if self.worker.counters.publish_failures == 0 {
            tracing::warn!("{}: publishing {what} {seq}: {e}", self.tag);
        }
        self.worker.counters.publish_failures += 1;
    }

    /// Sharded: books every hand-over list that arrived from a shard of this tracker.
    fn hear_neighbours(&mut self) -> anyhow::Result<()> {
        let Some(h) = &self.handover else {
            return Ok(());
        };
        let worker = &mut self.worker;
        while let Some(()) = h.heard.receive_with(|hdr, entries| {
            let name = decode_name(&hdr.name);
            if let Some((group, spec)) = tracker_shard::parse_shard_name(&name) {
                let ours = worker.shard_spec().map(|s| s.count);
                if group == h.group && ours == Some(spec.count) {
                    worker.hear(spec.index, hdr.t_sim_s, entries);
                }
            }
        })? {}
        Ok(())
    }

    /// Sharded: publishes the hand-over list of the list `header` answered.
    fn send_handover(&mut self, header: &TrackListHeader) {
        let Some(h) = &self.handover else {
            return;
        };
        let entries = self.worker.handover();
        let sent = h.out.send_with(entries.len(), |_| *header, |i| entries[i]);
        if let Err(e) = sent {
            self.publish_failed("hand-over list", header.seq, &e);
        }
    }
}

/// Sharded: the hand-over ports (created before the scan subscriber, like the track lists').
fn handover_ports(
    node: &iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    run_id: &RunId,
    name: &str,
) -> anyhow::Result<Handover> {
    let service = services::handover_service(node, run_id)?;
    let events = services::event_service(node, run_id, services::HANDOVER)?;
    let group = tracker_shard::parse_shard_name(name)
        .map(|(g, _)| g.to_string())
        .context("a shard's wire name")?;
    Ok(Handover {
        out: SliceSender::new(&service, &events)?,
        heard: SliceReceiver::new(&service, &events)?,
        group,
    })
}

pub fn serve(settings: Settings) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    let run_id = RunId::new(&settings.run_id).map_err(|e| BadInput(e.to_string()))?;
    let name = encode_name(&settings.name).map_err(|e| BadInput(format!("--name: {e}")))?;
    let tag = format!("tracker[{}]", settings.name);
    // Built before any port: a bad configuration is refused (exit 2) before the run sees us.
    let sharded = settings.sharding.is_some();
    let worker = Worker::new(
        settings.make,
        name,
        settings.algo_code,
        settings.threads,
        settings.sharding,
    )
    .context("--algo")?;
    for w in rt::prepare_thread(settings.cpu, settings.rt_priority) {
        tracing::warn!("{tag}: {w}");
    }
    let node = services::create_node(&run_id, &format!("tracker/{}", settings.name))?;
    let lists = SliceSender::new(
        &services::tracks_service(&node, &run_id)?,
        &services::event_service(&node, &run_id, services::TRACKS)?,
    )?;
    let handover = if sharded {
        Some(handover_ports(&node, &run_id, &settings.name)?)
    } else {
        None
    };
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
        handover,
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
