//! Import: subscribe to zenoh keys `ycoo/<key-run>/<service>` and republish every sample into
//! this host's iceoryx2 services of `--run-id` (with the project's builders, like any publisher),
//! so that estimators and the monitor here see the services as if the emulator were local.
//!
//! zenoh calls back on its own threads: the callback stamps CLOCK_REALTIME, checks the envelope,
//! books the sample ([`ImportAccount`]: seq holes, link latency, staleness) and queues it; this
//! thread owns the iceoryx2 ports (they are single-threaded) and republishes. With
//! `--wait-for-subscribers N` the zenoh subscribers are declared only once N local radar
//! subscribers are connected, so the export (which waits for a match) and behind it the emulator
//! start only when the estimators and the monitor here are ready.
//!
//! `--local-latency` also subscribes to this host's estimates and reports, per estimator, the
//! time from this gateway's republish of a radar sample to the estimate's publish (both
//! CLOCK_MONOTONIC of this host): the local pipeline's latency, beside the link's.

use std::collections::BTreeMap;
use std::fmt::Debug;
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use bytemuck::Pod;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use pipeline_ipc::housekeeping::termination_requested;
use pipeline_ipc::ports::{Poller, Sender};
use pipeline_ipc::services::{self, RadarService};
use pipeline_ipc::slices::{SliceSender, MAX_SLICE_LEN};
use pipeline_ipc::RunId;
use serde::Serialize;
use wire::payload::{
    decode_name, Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader, TrackEntry,
    TrackListHeader, TruthSample, TruthScanHeader, TruthVehicle, PHASE_FINISHED,
};
use zenoh::Wait;

use crate::account::{new_histogram, record, ImportAccount, ImportCounts, LatencyUs, Verdict};
use crate::bytes::{read, Wire};
use crate::envelope::Envelope;
use crate::procs::{CpuSummary, ProcSampler};
use crate::service::{Carried, Service};
use crate::{HostJson, SUMMARY_FORMAT};
use pipeline_rt::clock::realtime_ns;
use pipeline_rt::host::HostId;

/// Radar seqs remembered for `--local-latency` (8 s at 1 kHz).
const RING: usize = 8192;

/// What an import needs.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    pub run: RunId,
    pub key_run: String,
    pub services: Vec<Service>,
    pub host: HostId,
    pub proc_interval: Duration,
    /// Local radar subscribers to wait for before subscribing on zenoh (0: none).
    pub wait_for_subscribers: usize,
    pub wait_timeout: Duration,
    /// Samples older than this on arrival are not republished (0: no limit).
    pub max_age_ns: u64,
    pub queue_len: usize,
    pub local_latency: bool,
}

/// One service in the import's summary.
#[derive(Debug, Serialize)]
pub struct ImportServiceSummary {
    #[serde(flatten)]
    pub counts: ImportCounts,
    /// Link latency (import realtime - export realtime) of the republished samples.
    pub link_latency_us: LatencyUs,
}

/// The emulator's final figures, as they crossed the link.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
pub struct EmulatorEnd {
    pub samples: u64,
    pub last_seq: u64,
}

/// The import's summary (`--summary-out`).
#[derive(Debug, Serialize)]
pub struct ImportSummary {
    pub format: &'static str,
    pub direction: crate::Direction,
    pub run_id: String,
    pub key_run: String,
    pub host: HostJson,
    /// Host ids (hex) of the exports heard from.
    pub peer_hosts: Vec<String>,
    pub duration_s: f64,
    /// Seconds from start until the local subscribers were there and zenoh was subscribed.
    pub subscribed_after_s: Option<f64>,
    pub forwarded: u64,
    pub dropped_by_gateway: u64,
    pub services: BTreeMap<String, ImportServiceSummary>,
    /// Every service's republished samples: import realtime - export realtime. Only as good as
    /// the two hosts' clock synchronisation.
    pub link_latency_us: LatencyUs,
    /// The same over every received sample, the stale ones included.
    pub link_latency_all_us: LatencyUs,
    /// Samples stamped at the import before the export's stamp (clocks out of sync).
    pub negative_latency: u64,
    /// Republish of a radar sample -> estimate publish, per estimator (`--local-latency`).
    pub local_latency_us: BTreeMap<String, LatencyUs>,
    pub emulator: Option<EmulatorEnd>,
    pub cpu: CpuSummary,
}

/// This host's iceoryx2 publishers.
#[derive(Debug, Default)]
struct Publishers {
    radar_service: Option<RadarService>,
    radar: Option<Sender<RadarSample>>,
    truth: Option<Sender<TruthSample>>,
    estimate: Option<Sender<Estimate>>,
    status: Option<Sender<EmulatorStatus>>,
    scan: Option<SliceSender<Detection, ScanHeader>>,
    truth_scan: Option<SliceSender<TruthVehicle, TruthScanHeader>>,
    tracks: Option<SliceSender<TrackEntry, TrackListHeader>>,
}

/// Why a sample could not be republished.
#[derive(Debug, thiserror::Error)]
enum RepublishError {
    #[error("payload does not decode: {0:?}")]
    Decode(bytemuck::PodCastError),
    #[error("slice of {count} elements with a {header_len}-byte header in {len} bytes")]
    SliceShape {
        count: usize,
        header_len: usize,
        len: usize,
    },
    #[error(transparent)]
    Ipc(#[from] pipeline_ipc::IpcError),
    #[error("service not opened")]
    NotOpen,
}

fn send_plain<T>(tx: &Option<Sender<T>>, payload: &[u8]) -> Result<(), RepublishError>
where
    T: ZeroCopySend + Debug + Copy + 'static,
    Wire<T>: Pod,
{
    let tx = tx.as_ref().ok_or(RepublishError::NotOpen)?;
    let v: T = read(payload).map_err(RepublishError::Decode)?;
    tx.send(v)?;
    Ok(())
}

fn send_slice<T, H>(
    tx: &Option<SliceSender<T, H>>,
    env: &Envelope,
    payload: &[u8],
) -> Result<(), RepublishError>
where
    T: ZeroCopySend + Debug + Copy + 'static,
    H: ZeroCopySend + Debug + Copy + Default + 'static,
    Wire<T>: Pod,
    Wire<H>: Pod,
{
    let tx = tx.as_ref().ok_or(RepublishError::NotOpen)?;
    let (h_len, e_len) = (std::mem::size_of::<H>(), std::mem::size_of::<T>());
    let count = env.count as usize;
    let shape_ok = env.header_len as usize == h_len
        && count <= MAX_SLICE_LEN
        && payload.len() == h_len + count * e_len;
    if !shape_ok {
        return Err(RepublishError::SliceShape {
            count,
            header_len: env.header_len as usize,
            len: payload.len(),
        });
    }
    let header: H = read(&payload[..h_len]).map_err(RepublishError::Decode)?;
    let items = &payload[h_len..];
    tx.send_with(
        count,
        |_| header,
        // The length was checked above, so every chunk has exactly one element's bytes.
        |i| bytemuck::pod_read_unaligned::<Wire<T>>(&items[i * e_len..(i + 1) * e_len]).0,
    )?;
    Ok(())
}

impl Publishers {
    fn open(node: &Node<ipc::Service>, run: &RunId, list: &[Service]) -> anyhow::Result<Self> {
        let mut p = Publishers::default();
        for &service in list {
            let events = services::event_service(node, run, service.name())?;
            match service {
                Service::Radar => {
                    let radar = services::radar_service(node, run)?;
                    p.radar = Some(Sender::new(&radar, &events)?);
                    p.radar_service = Some(radar);
                }
                Service::Truth => {
                    p.truth = Some(Sender::new(&services::truth_service(node, run)?, &events)?)
                }
                Service::Estimate => {
                    p.estimate = Some(Sender::new(
                        &services::estimate_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Status => {
                    p.status = Some(Sender::new(&services::status_service(node, run)?, &events)?)
                }
                Service::Scan => {
                    p.scan = Some(SliceSender::new(
                        &services::scan_service(node, run)?,
                        &events,
                    )?)
                }
                Service::TruthScan => {
                    p.truth_scan = Some(SliceSender::new(
                        &services::truth_scan_service(node, run)?,
                        &events,
                    )?)
                }
                Service::Tracks => {
                    p.tracks = Some(SliceSender::new(
                        &services::tracks_service(node, run)?,
                        &events,
                    )?)
                }
            }
        }
        Ok(p)
    }

    fn republish(
        &self,
        service: Service,
        env: &Envelope,
        payload: &[u8],
    ) -> Result<(), RepublishError> {
        match service {
            Service::Radar => send_plain(&self.radar, payload),
            Service::Truth => send_plain(&self.truth, payload),
            Service::Estimate => send_plain(&self.estimate, payload),
            Service::Status => send_plain(&self.status, payload),
            Service::Scan => send_slice(&self.scan, env, payload),
            Service::TruthScan => send_slice(&self.truth_scan, env, payload),
            Service::Tracks => send_slice(&self.tracks, env, payload),
        }
    }

    fn radar_subscribers(&self) -> usize {
        self.radar_service
            .as_ref()
            .map_or(0, |s| s.dynamic_config().number_of_subscribers())
    }
}

type Queued = (Service, zenoh::bytes::ZBytes);

/// State shared with the zenoh callbacks.
struct Shared {
    accounts: Vec<Mutex<ImportAccount>>,
    emulator: Mutex<Option<EmulatorEnd>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panicking callback must not take the counts with it.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn on_sample(
    shared: &Shared,
    service: Service,
    tx: &SyncSender<Queued>,
    max_age_ns: u64,
    sample: zenoh::sample::Sample,
) {
    let now = realtime_ns();
    let bytes = sample.payload().to_bytes();
    let account = &shared.accounts[service.index()];
    let (env, payload) = match Envelope::split(&bytes, service.code()) {
        Ok(v) => v,
        Err(e) => {
            let mut a = lock(account);
            a.counts.bad_messages += 1;
            if a.counts.bad_messages == 1 {
                tracing::warn!(service = service.name(), "refused a message: {e}");
            }
            return;
        }
    };
    if service == Service::Status {
        if let Ok(s) = read::<EmulatorStatus>(payload) {
            if s.phase == PHASE_FINISHED {
                *lock(&shared.emulator) = Some(EmulatorEnd {
                    samples: s.samples,
                    last_seq: s.last_seq,
                });
            }
        }
    }
    let verdict = lock(account).on_message(&env, payload, bytes.len(), now, max_age_ns);
    if verdict == Verdict::Forward {
        match tx.try_send((service, sample.payload().clone())) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => lock(account).counts.queue_full += 1,
            Err(TrySendError::Disconnected(_)) => {}
        }
    }
}

/// Runs the import until SIGINT/SIGTERM; returns its summary. Opens the local services, waits
/// for the local radar subscribers, subscribes on zenoh, republishes what the callbacks queue,
/// then stops the callbacks, republishes the rest and sums up.
pub fn run(
    opts: &ImportOptions,
    session: &zenoh::Session,
    node: &Node<ipc::Service>,
) -> anyhow::Result<ImportSummary> {
    let started = Instant::now();
    let publishers =
        Publishers::open(node, &opts.run, &opts.services).context("opening the local services")?;
    let estimates = if opts.local_latency {
        Some(Poller::new(&services::estimate_service(node, &opts.run)?)?)
    } else {
        None
    };
    let mut sampler = ProcSampler::new(opts.run.clone());
    sampler.sample();
    // Local subscribers first: the export waits for our zenoh subscribers, the emulator for it.
    wait_for_local_subscribers(opts, &publishers, started)?;
    let shared = Arc::new(Shared {
        accounts: Service::ALL
            .iter()
            .map(|&s| Mutex::new(ImportAccount::new(s)))
            .collect(),
        emulator: Mutex::new(None),
    });
    let (tx, rx) = mpsc::sync_channel::<Queued>(opts.queue_len);
    let subscribers = subscribe(opts, session, &shared, tx)?;
    let subscribed_after_s = Some(started.elapsed().as_secs_f64());
    tracing::info!(run = %opts.run, key_run = %opts.key_run, "import running");

    let mut next_proc = Instant::now() + opts.proc_interval;
    let mut relay = Relay::new(&publishers, estimates);
    while !termination_requested() {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(m) => {
                relay.handle(m);
                while let Ok(m) = rx.try_recv() {
                    relay.handle(m);
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        relay.drain_estimates();
        if Instant::now() >= next_proc {
            sampler.sample();
            next_proc += opts.proc_interval;
        }
    }
    // Stop the callbacks, then republish what is still queued.
    for s in subscribers {
        if let Err(e) = s.undeclare().wait() {
            tracing::debug!("undeclaring a subscriber: {e}");
        }
    }
    while let Ok(m) = rx.try_recv() {
        relay.handle(m);
    }
    std::thread::sleep(Duration::from_millis(20));
    relay.drain_estimates();
    sampler.sample();
    Ok(summary(
        opts,
        &shared,
        &relay,
        started,
        subscribed_after_s,
        &sampler,
    ))
}

/// With `--wait-for-subscribers N`: waits until N local radar subscribers are connected (or
/// termination is requested); an error after the wait timeout, counted from `started`.
fn wait_for_local_subscribers(
    opts: &ImportOptions,
    publishers: &Publishers,
    started: Instant,
) -> anyhow::Result<()> {
    if opts.wait_for_subscribers == 0 {
        return Ok(());
    }
    loop {
        let n = publishers.radar_subscribers();
        if n >= opts.wait_for_subscribers || termination_requested() {
            return Ok(());
        }
        if started.elapsed() >= opts.wait_timeout {
            anyhow::bail!(
                "only {n} of {} local radar subscribers after {:?}",
                opts.wait_for_subscribers,
                opts.wait_timeout
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Declares a zenoh subscriber per service, each calling back [`on_sample`] to queue on `tx`
/// (dropped here, so the queue disconnects once every subscriber is gone).
fn subscribe(
    opts: &ImportOptions,
    session: &zenoh::Session,
    shared: &Arc<Shared>,
    tx: SyncSender<Queued>,
) -> anyhow::Result<Vec<zenoh::pubsub::Subscriber<()>>> {
    let mut subscribers = Vec::new();
    for &service in &opts.services {
        let key = service.key(&opts.key_run);
        let (shared, tx, max_age) = (Arc::clone(shared), tx.clone(), opts.max_age_ns);
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| on_sample(&shared, service, &tx, max_age, sample))
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the zenoh subscriber {key}: {e}"))?;
        subscribers.push(sub);
    }
    drop(tx);
    Ok(subscribers)
}

/// The republishing thread's state: the local publishers, what was republished and what
/// failed per service, and for `--local-latency` the estimates, the republish times of recent
/// radar seqs and the latency per estimator.
struct Relay<'a> {
    publishers: &'a Publishers,
    estimates: Option<Poller<Estimate>>,
    forwarded: [u64; 7],
    failed: [u64; 7],
    /// `(seq, republish CLOCK_MONOTONIC ns)` of the radar samples, by `seq % RING`.
    ring: Vec<(u64, u64)>,
    local: BTreeMap<String, Histogram<u64>>,
    /// When a failed republish was last warned about (at most one warning a second).
    last_warn: Option<Instant>,
}

impl<'a> Relay<'a> {
    /// Nothing republished yet through `publishers`.
    fn new(publishers: &'a Publishers, estimates: Option<Poller<Estimate>>) -> Self {
        Self {
            publishers,
            estimates,
            forwarded: [0; 7],
            failed: [0; 7],
            ring: vec![(u64::MAX, 0u64); RING],
            local: BTreeMap::new(),
            last_warn: None,
        }
    }

    /// Republishes one queued message and counts it; a failure is counted and warned about.
    fn handle(&mut self, (service, zbytes): Queued) {
        let bytes = zbytes.to_bytes();
        let result = Envelope::split(&bytes, service.code())
            .map_err(|e| anyhow::anyhow!("{e}"))
            .and_then(|(env, payload)| {
                self.publishers
                    .republish(service, &env, payload)
                    .map_err(anyhow::Error::from)
                    .map(|()| payload)
            });
        match result {
            Ok(payload) => {
                self.forwarded[service.index()] += 1;
                if service == Service::Radar {
                    if let Some((_, seq)) = service.seq_of(payload) {
                        self.ring[(seq % RING as u64) as usize] =
                            (seq, pipeline_rt::clock::monotonic_ns());
                    }
                }
            }
            Err(e) => {
                self.failed[service.index()] += 1;
                if self
                    .last_warn
                    .is_none_or(|t| t.elapsed() > Duration::from_secs(1))
                {
                    tracing::warn!(
                        service = service.name(),
                        "republish failed: {}",
                        cli_support::exit::chain_text(&e)
                    );
                    self.last_warn = Some(Instant::now());
                }
            }
        }
    }

    /// `--local-latency`: records, per estimator, republish -> estimate publish of every
    /// estimate received whose radar seq is still in the ring.
    fn drain_estimates(&mut self) {
        let Some(p) = &self.estimates else { return };
        while let Ok(Some(e)) = p.receive() {
            let (seq, t) = self.ring[(e.seq % RING as u64) as usize];
            if seq == e.seq {
                let h = self
                    .local
                    .entry(decode_name(&e.name))
                    .or_insert_with(new_histogram);
                record(h, e.times.publish_ns.saturating_sub(t));
            }
        }
    }
}

/// The import's summary: per service the accounts of the callbacks in `shared` with the
/// relay's counts, the link latency over every service, the local latency, the emulator's end.
fn summary(
    opts: &ImportOptions,
    shared: &Shared,
    relay: &Relay<'_>,
    started: Instant,
    subscribed_after_s: Option<f64>,
    sampler: &ProcSampler,
) -> ImportSummary {
    let emulator = *lock(&shared.emulator);
    let mut services_out = BTreeMap::new();
    let mut fresh = new_histogram();
    let mut all = new_histogram();
    let mut negative = 0;
    let mut peers = std::collections::BTreeSet::new();
    for &service in &opts.services {
        let a = lock(&shared.accounts[service.index()]);
        let counts = a.finish(
            relay.forwarded[service.index()],
            relay.failed[service.index()],
            emulator.map(|e| e.last_seq).filter(|&l| l != u64::MAX),
        );
        let _ = fresh.add(&a.latency_fresh);
        let _ = all.add(&a.latency_all);
        negative += a.negative_latency;
        peers.extend(a.peer_hosts.iter().copied());
        services_out.insert(
            service.name().to_string(),
            ImportServiceSummary {
                counts,
                link_latency_us: LatencyUs::of(&a.latency_fresh),
            },
        );
    }
    ImportSummary {
        format: SUMMARY_FORMAT,
        direction: crate::Direction::Import,
        run_id: opts.run.to_string(),
        key_run: opts.key_run.clone(),
        host: HostJson::of(&opts.host),
        peer_hosts: peers.into_iter().map(HostId::hex).collect(),
        duration_s: started.elapsed().as_secs_f64(),
        subscribed_after_s,
        forwarded: services_out.values().map(|s| s.counts.forwarded).sum(),
        dropped_by_gateway: services_out
            .values()
            .map(|s| s.counts.dropped_by_gateway)
            .sum(),
        services: services_out,
        link_latency_us: LatencyUs::of(&fresh),
        link_latency_all_us: LatencyUs::of(&all),
        negative_latency: negative,
        local_latency_us: relay
            .local
            .iter()
            .map(|(n, h)| (n.clone(), LatencyUs::of(h)))
            .collect(),
        emulator,
        cpu: sampler.summary(),
    }
}
