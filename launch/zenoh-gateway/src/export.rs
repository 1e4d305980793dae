//! Export: subscribe to the run's iceoryx2 services (with the project's builders, like any
//! subscriber) and put every sample on zenoh key `ycoo/<key-run>/<service>`, behind an
//! [`Envelope`]. The iceoryx2 subscribers are created only once every zenoh publisher has a
//! matching remote subscriber (or `--wait-match-s` ran out), so an emulator started with
//! `--wait-for-subscribers` publishes its first sample only when the other host listens.
//!
//! The thread sleeps in an iceoryx2 WaitSet on the services' events (plus a 10 ms safety-net
//! interval against iceoryx2 0.10's lost wake-ups, and the /proc sampling interval); a wake-up
//! drains every subscriber. zenoh puts are express (no batching delay) with congestion control
//! `Drop`: the real-time loop never blocks on the network; what zenoh drops shows up as holes in
//! `link_seq` at the import.

use std::collections::BTreeMap;
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use bytemuck::Pod;
use iceoryx2::prelude::*;
use pipeline_ipc::housekeeping::{run_waitset, termination_requested};
use pipeline_ipc::ports::Receiver;
use pipeline_ipc::services;
use pipeline_ipc::slices::SliceReceiver;
use pipeline_ipc::wait::RESCUE_INTERVAL;
use pipeline_ipc::RunId;
use serde::Serialize;
use wire::payload::{
    Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader, TrackEntry, TrackListHeader,
    TruthSample, TruthScanHeader, TruthVehicle,
};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::account::ExportCounts;
use crate::bytes::{bytes_of, slice_bytes, Wire};
use crate::envelope::{Envelope, ENVELOPE_LEN, MAGIC, VERSION};
use crate::procs::{CpuSummary, ProcSampler};
use crate::service::{Carried, SeqStep, SeqTracker, Service};
use crate::{HostJson, SUMMARY_FORMAT};
use pipeline_rt::clock::realtime_ns;
use pipeline_rt::host::HostId;

/// What an export needs.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// The local iceoryx2 run whose services are carried.
    pub run: RunId,
    /// The run's name in the zenoh keys (`ycoo/<key_run>/<service>`), shared by both sides.
    pub key_run: String,
    /// The services to carry.
    pub services: Vec<Service>,
    /// How long to wait for a remote subscriber of every key before going on.
    pub wait_match: Duration,
    /// This host (its id goes into every envelope).
    pub host: HostId,
    /// Interval of the /proc CPU and RSS sampling.
    pub proc_interval: Duration,
}

/// The export's summary (`--summary-out`).
#[derive(Debug, Serialize)]
pub struct ExportSummary {
    /// `SUMMARY_FORMAT`: the version of this file's shape.
    pub format: &'static str,
    /// Always `export`.
    pub direction: crate::Direction,
    /// The local iceoryx2 run id.
    pub run_id: String,
    /// The run's name in the zenoh keys.
    pub key_run: String,
    /// This host.
    pub host: HostJson,
    /// This instance's epoch (hex), as carried in every envelope.
    pub epoch: String,
    pub duration_s: f64,
    /// Seconds from start until every publisher matched a remote subscriber (`None`: never).
    pub matched_after_s: Option<f64>,
    pub forwarded: u64,
    pub dropped_by_gateway: u64,
    pub services: BTreeMap<String, ExportCounts>,
    pub cpu: CpuSummary,
}

/// One service's zenoh side.
struct Lane {
    service: Service,
    // Dropped before the publisher it listens on.
    _listener: zenoh::matching::MatchingListener<()>,
    publisher: zenoh::pubsub::Publisher<'static>,
    matching: Arc<AtomicBool>,
    seqs: SeqTracker,
    counts: ExportCounts,
    link_seq: u64,
    epoch: u64,
    host: u64,
    last_warn: Option<Instant>,
}

impl Lane {
    fn new(
        session: &zenoh::Session,
        service: Service,
        key_run: &str,
        epoch: u64,
        host: u64,
    ) -> anyhow::Result<Self> {
        let key = service.key(key_run);
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Drop)
            .express(true)
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the zenoh publisher {key}: {e}"))?;
        let matching = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&matching);
        let listener = publisher
            .matching_listener()
            .callback(move |status| flag.store(status.matching(), Ordering::Release))
            .wait()
            .map_err(|e| anyhow::anyhow!("matching listener of {key}: {e}"))?;
        if let Ok(status) = publisher.matching_status().wait() {
            matching.fetch_or(status.matching(), Ordering::AcqRel);
        }
        Ok(Self {
            service,
            publisher,
            matching,
            _listener: listener,
            seqs: SeqTracker::default(),
            counts: ExportCounts::default(),
            link_seq: 0,
            epoch,
            host,
            last_warn: None,
        })
    }

    fn matched(&self) -> bool {
        self.matching.load(Ordering::Acquire)
    }

    /// Forwards one sample whose payload is `head` followed by `items` (a slice's elements).
    fn forward(&mut self, head: &[u8], items: &[u8], count: usize) {
        if let Some((key, seq)) = self.service.seq_of(head) {
            if let SeqStep::Gap(n) = self.seqs.observe(key, seq) {
                self.counts.iceoryx_gaps += n;
                self.counts.dropped_by_gateway += n;
            }
        }
        if !self.matched() {
            self.counts.no_remote_subscriber += 1;
            self.counts.dropped_by_gateway += 1;
            return;
        }
        let sliced = self.service.is_slice();
        let env = Envelope {
            magic: MAGIC,
            version: VERSION,
            service: self.service.code(),
            header_len: if sliced { head.len() as u32 } else { 0 },
            count: if sliced { count as u32 } else { 1 },
            epoch: self.epoch,
            link_seq: self.link_seq,
            export_realtime_ns: 0,
            export_host: self.host,
            export_dropped: self.counts.dropped_by_gateway,
        };
        let mut message = Vec::with_capacity(ENVELOPE_LEN + head.len() + items.len());
        message.extend_from_slice(bytemuck::bytes_of(&env));
        message.extend_from_slice(head);
        message.extend_from_slice(items);
        // The realtime stamp as late as possible: just before the put.
        let stamp = realtime_ns().to_ne_bytes();
        let at = std::mem::offset_of!(Envelope, export_realtime_ns);
        message[at..at + 8].copy_from_slice(&stamp);
        let len = message.len() as u64;
        match self.publisher.put(message).wait() {
            Ok(()) => {
                self.link_seq += 1;
                self.counts.forwarded += 1;
                self.counts.bytes += len;
            }
            Err(e) => {
                self.counts.put_errors += 1;
                self.counts.dropped_by_gateway += 1;
                if self
                    .last_warn
                    .is_none_or(|t| t.elapsed() > Duration::from_secs(1))
                {
                    tracing::warn!(service = self.service.name(), "zenoh put failed: {e}");
                    self.last_warn = Some(Instant::now());
                }
            }
        }
    }
}

/// The iceoryx2 subscribers (borrowed by the WaitSet while the lanes are mutated).
#[derive(Debug, Default)]
struct Subscribers {
    radar: Option<Receiver<RadarSample>>,
    truth: Option<Receiver<TruthSample>>,
    estimate: Option<Receiver<Estimate>>,
    status: Option<Receiver<EmulatorStatus>>,
    scan: Option<SliceReceiver<Detection, ScanHeader>>,
    truth_scan: Option<SliceReceiver<TruthVehicle, TruthScanHeader>>,
    tracks: Option<SliceReceiver<TrackEntry, TrackListHeader>>,
}

fn drain_plain<T>(rx: &Option<Receiver<T>>, lane: Option<&mut Lane>) -> anyhow::Result<()>
where
    T: ZeroCopySend + Debug + Copy + 'static,
    Wire<T>: Pod,
{
    let (Some(rx), Some(lane)) = (rx, lane) else {
        return Ok(());
    };
    rx.clear_events()?;
    while let Some(v) = rx.receive()? {
        lane.forward(bytes_of(&v), &[], 1);
    }
    Ok(())
}

fn drain_slice<T, H>(
    rx: &Option<SliceReceiver<T, H>>,
    lane: Option<&mut Lane>,
) -> anyhow::Result<()>
where
    T: ZeroCopySend + Debug + Copy + 'static,
    H: ZeroCopySend + Debug + Copy + 'static,
    Wire<T>: Pod,
    Wire<H>: Pod,
{
    let (Some(rx), Some(lane)) = (rx, lane) else {
        return Ok(());
    };
    rx.clear_events()?;
    while rx
        .receive_with(|h, items| lane.forward(bytes_of(h), slice_bytes(items), items.len()))?
        .is_some()
    {}
    Ok(())
}

impl Subscribers {
    fn open(node: &Node<ipc::Service>, run: &RunId, list: &[Service]) -> anyhow::Result<Self> {
        let mut s = Subscribers::default();
        for &service in list {
            let events = services::event_service(node, run, service.name())?;
            match service {
                Service::Radar => {
                    s.radar = Some(Receiver::new(
                        &services::radar_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Truth => {
                    s.truth = Some(Receiver::new(
                        &services::truth_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Estimate => {
                    s.estimate = Some(Receiver::new(
                        &services::estimate_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Status => {
                    s.status = Some(Receiver::new(
                        &services::status_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Scan => {
                    s.scan = Some(SliceReceiver::new(
                        &services::scan_service(node, run)?,
                        &events,
                    )?)
                }
                Service::TruthScan => {
                    s.truth_scan = Some(SliceReceiver::new(
                        &services::truth_scan_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Tracks => {
                    s.tracks = Some(SliceReceiver::new(
                        &services::tracks_service(node, run)?,
                        &events,
                    )?)
                }
            }
        }
        Ok(s)
    }

    fn attach<'w>(
        &'w self,
        ws: &'w WaitSet<ipc::Service>,
    ) -> anyhow::Result<Vec<WaitSetGuard<'w, 'w, ipc::Service>>> {
        let err = |e| anyhow::anyhow!("attaching a subscriber to the waitset: {e:?}");
        let mut g = Vec::new();
        if let Some(r) = &self.radar {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        if let Some(r) = &self.truth {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        if let Some(r) = &self.estimate {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        if let Some(r) = &self.status {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        if let Some(r) = &self.scan {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        if let Some(r) = &self.truth_scan {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        if let Some(r) = &self.tracks {
            g.push(ws.attach_notification(r).map_err(err)?);
        }
        Ok(g)
    }

    fn drain(&self, lanes: &mut [Option<Lane>; 7]) -> anyhow::Result<()> {
        let [radar, truth, estimate, status, scan, truth_scan, tracks] = lanes;
        drain_plain(&self.radar, radar.as_mut())?;
        drain_plain(&self.truth, truth.as_mut())?;
        drain_plain(&self.estimate, estimate.as_mut())?;
        drain_plain(&self.status, status.as_mut())?;
        drain_slice(&self.scan, scan.as_mut())?;
        drain_slice(&self.truth_scan, truth_scan.as_mut())?;
        drain_slice(&self.tracks, tracks.as_mut())?;
        Ok(())
    }
}

/// An epoch that differs between two starts of the export (time and pid mixed).
fn new_epoch() -> u64 {
    let t = realtime_ns();
    let pid = u64::from(std::process::id());
    (t ^ pid.rotate_left(40)).wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1
}

/// Runs the export until SIGINT/SIGTERM; returns its summary.
pub fn run(
    opts: &ExportOptions,
    session: &zenoh::Session,
    node: &Node<ipc::Service>,
) -> anyhow::Result<ExportSummary> {
    let started = Instant::now();
    let epoch = new_epoch();
    let mut lanes: [Option<Lane>; 7] = Default::default();
    for &s in &opts.services {
        lanes[s.index()] = Some(Lane::new(session, s, &opts.key_run, epoch, opts.host.id)?);
    }
    let mut sampler = ProcSampler::new(opts.run.clone());
    sampler.sample();
    // Subscribe locally only once the other side listens (or the wait ran out).
    let all_matched = |lanes: &[Option<Lane>; 7]| lanes.iter().flatten().all(Lane::matched);
    let mut matched_after_s = None;
    while !termination_requested() {
        if all_matched(&lanes) {
            matched_after_s = Some(started.elapsed().as_secs_f64());
            break;
        }
        if started.elapsed() >= opts.wait_match {
            tracing::warn!(
                "no remote subscriber for every service after {:?}: forwarding anyway (unmatched samples are counted as dropped)",
                opts.wait_match
            );
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if let Some(s) = matched_after_s {
        tracing::info!("every service matched a remote subscriber after {s:.3} s");
    }
    let subscribers = Subscribers::open(node, &opts.run, &opts.services)
        .context("subscribing to the run's services")?;
    tracing::info!(
        run = %opts.run,
        key_run = %opts.key_run,
        epoch = %HostId::hex(epoch),
        "export running"
    );
    let ws = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("create waitset: {e:?}"))?;
    let _guards = subscribers.attach(&ws)?;
    let rescue = ws
        .attach_interval(RESCUE_INTERVAL)
        .map_err(|e| anyhow::anyhow!("attach interval: {e:?}"))?;
    let tick = ws
        .attach_interval(opts.proc_interval)
        .map_err(|e| anyhow::anyhow!("attach interval: {e:?}"))?;
    let mut failure = None;
    if !termination_requested() {
        run_waitset(&ws, |id| {
            let _ = id.has_event_from(&rescue);
            if let Err(e) = subscribers.drain(&mut lanes) {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
            if id.has_event_from(&tick) {
                sampler.sample();
            }
            CallbackProgression::Continue
        })?;
    }
    if let Some(e) = failure {
        return Err(e).context("forwarding");
    }
    // What arrived before the stop.
    subscribers.drain(&mut lanes)?;
    sampler.sample();
    let services: BTreeMap<String, ExportCounts> = lanes
        .iter()
        .flatten()
        .map(|l| (l.service.name().to_string(), l.counts))
        .collect();
    Ok(ExportSummary {
        format: SUMMARY_FORMAT,
        direction: crate::Direction::Export,
        run_id: opts.run.to_string(),
        key_run: opts.key_run.clone(),
        host: HostJson::of(&opts.host),
        epoch: HostId::hex(epoch),
        duration_s: started.elapsed().as_secs_f64(),
        matched_after_s,
        forwarded: services.values().map(|c| c.forwarded).sum(),
        dropped_by_gateway: services.values().map(|c| c.dropped_by_gateway).sum(),
        services,
        cpu: sampler.summary(),
    })
}
