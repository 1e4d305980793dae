//! `--scene`: the multi-target mode. A scene (built-in name or `scenes-v1` file,
//! [`traffic::builtin`], [`traffic::scene_json`]) is streamed scan by scan
//! ([`traffic::ScanStream`]: its memory does not grow with the duration) and each scan is
//! published as a `ScanHeader` + detections (service `scan`) and a `TruthScanHeader` + the
//! vehicles in view (service `truth-scan`), at the scene's radar rate, paced by absolute deadlines
//! like the single-target mode ([`crate::pacing::Pacer`]).
//!
//! Scan `k + 1` is computed right after scan `k` is out, so the deadline-to-publish path is only
//! the copy into shared memory. A slice holds at most `pipeline_ipc::slices::MAX_SLICE_LEN`
//! elements; the rest is counted in the header's `overflow`. `--wait-for-subscribers N` waits
//! for N *scan* subscribers (every tracker plus the monitor).
//!
//! The summary (stdout, `--summary-out`) adds to the pacing lateness the CPU time of computing
//! one scan (p50/p99/max) and the process's CPU share over the run, so whether the emulator keeps
//! up at a scale is measured, not assumed.

use anyhow::Context;
use cli_support::exit::BadInput;
use hdrhistogram::Histogram;
use iceoryx2::prelude::PortFactory;
use pipeline_ipc::housekeeping::termination_requested;
use pipeline_ipc::slices::{SliceSender, MAX_SLICE_LEN};
use pipeline_ipc::{services, RunId};
use pipeline_rt::clock::{monotonic_ns, publish_stamp_ns, thread_cpu_ns};
use pipeline_rt::host::this_host_id;
use wire::payload::{
    encode_name, Detection, ScanHeader, TruthScanHeader, TruthVehicle, RADAR_LAST,
};

use crate::lifecycle;
use crate::pacing::{Lateness, Pacer};

/// What the scene mode needs from the command line.
pub struct SceneArgs<'a> {
    pub run_id: &'a str,
    pub scene: &'a str,
    pub scene_rate_hz: Option<f64>,
    pub seed: u64,
    pub duration_s: Option<f64>,
    pub feed: lifecycle::FeedSettings<'a>,
}

/// The end-of-run summary of the scene mode.
#[derive(Debug, serde::Serialize)]
struct SceneSummary {
    run_id: String,
    scene: String,
    rate_hz: f64,
    vehicles: usize,
    scans: u64,
    detections: u64,
    scan_overflow: u64,
    max_vehicles_in_view: usize,
    wake_lateness: Lateness,
    scan_compute_us: lifecycle::QuantilesUs,
    /// Process CPU time over the publishing wall time, percent of one core.
    cpu_percent: f64,
    stopped_early: bool,
}

/// Runs the scene mode (module docs): opens the scene and its ports, waits for the scan
/// subscribers, publishes every scan at its deadline and ends with the summary.
pub fn run(a: SceneArgs<'_>) -> anyhow::Result<()> {
    let run_id = RunId::new(a.run_id)?;
    let scene = traffic::builtin::builtin_or_file(a.scene, a.scene_rate_hz)?;
    let rate_hz = scene.radar.rate_hz;
    let period_ns = (1e9 / rate_hz).round() as u64;
    let mut n_scans = scene.n_scans();
    if let Some(d) = a.duration_s {
        if !(d.is_finite() && d >= 0.0) {
            return Err(BadInput(format!("--duration {d} must be >= 0")).into());
        }
        n_scans = n_scans.min((d * rate_hz + 1e-6).floor() as u64 + 1);
    }
    let label = scene.name.clone();
    let vehicles = scene.vehicles.len();
    let cut = lifecycle::name_prefix(&label);
    let scene_name = encode_name(if cut.is_empty() { "scene" } else { cut })?;
    let mut stream = traffic::ScanStream::new(scene, a.seed).context("starting the scan stream")?;

    lifecycle::setup_realtime(a.feed.cpu, a.feed.rt_priority);
    let node = services::create_node(&run_id, "emulator")?;
    let scan_service = services::scan_service(&node, &run_id)?;
    let scans = SliceSender::new(
        &scan_service,
        &services::event_service(&node, &run_id, services::SCAN)?,
    )?;
    let truth = SliceSender::new(
        &services::truth_scan_service(&node, &run_id)?,
        &services::event_service(&node, &run_id, services::TRUTH_SCAN)?,
    )?;
    let mut status = lifecycle::StatusPublisher::new(&node, &run_id, rate_hz, scene_name)?;
    if !lifecycle::wait_for_subscribers(
        || scan_service.dynamic_config().number_of_subscribers(),
        a.feed.wait_for_subscribers,
        a.feed.wait_timeout_s,
        "scan",
    )? {
        return Ok(());
    }
    status.send_running()?;
    tracing::info!(
        "run '{run_id}', scene '{label}' ({vehicles} vehicles), {n_scans} scans at {rate_hz} Hz, seed {}, {} scan subscriber(s)",
        a.seed,
        scan_service.dynamic_config().number_of_subscribers()
    );

    let mut feed = ScanFeed::new(scans, truth, this_host_id())?;
    let cpu_start_ns = thread_cpu_ns();
    let mut pacer = Pacer::new(period_ns, 2_000_000)?;
    let wall_start_ns = monotonic_ns();
    for seq in 0..n_scans {
        // Computed before sleeping: the deadline-to-publish path is the copy only.
        let Some(t_s) = feed.compute_next(&mut stream)? else {
            break;
        };
        pacer.wait_until_offset(seq * period_ns);
        if termination_requested() {
            feed.stopped_early = true;
            break;
        }
        feed.publish(seq, t_s, seq + 1 == n_scans)?;
    }
    let wall_ns = monotonic_ns().saturating_sub(wall_start_ns).max(1);
    let cpu_percent = 100.0 * thread_cpu_ns().saturating_sub(cpu_start_ns) as f64 / wall_ns as f64;
    let lateness = pacer.lateness();
    status.send_finished(feed.sent, feed.last_sent, &lateness)?;
    let summary = SceneSummary {
        run_id: run_id.to_string(),
        scene: label,
        rate_hz,
        vehicles,
        scans: feed.sent,
        detections: feed.detections,
        scan_overflow: feed.overflow,
        max_vehicles_in_view: feed.max_in_view,
        wake_lateness: lateness,
        scan_compute_us: lifecycle::quantiles_us(&feed.compute),
        cpu_percent,
        stopped_early: feed.stopped_early,
    };
    lifecycle::finish(&summary, a.feed.summary_out, a.feed.linger_ms)
}

/// The publishing loop's state: the ports, the wire rows of the scan about to go out, the CPU
/// time of computing each scan and what was published.
struct ScanFeed {
    scans: SliceSender<Detection, ScanHeader>,
    truth: SliceSender<TruthVehicle, TruthScanHeader>,
    /// The publisher's `host_id`, in every scan header.
    host_id: u64,
    dets: Vec<Detection>,
    truth_rows: Vec<TruthVehicle>,
    /// CPU time of computing one scan, ns.
    compute: Histogram<u64>,
    sent: u64,
    last_sent: Option<u64>,
    detections: u64,
    overflow: u64,
    max_in_view: usize,
    /// Termination was requested before the last scan.
    stopped_early: bool,
}

impl ScanFeed {
    /// Nothing published yet on `scans` and `truth` by `host_id`.
    fn new(
        scans: SliceSender<Detection, ScanHeader>,
        truth: SliceSender<TruthVehicle, TruthScanHeader>,
        host_id: u64,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            scans,
            truth,
            host_id,
            dets: Vec::new(),
            truth_rows: Vec::new(),
            compute: Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?,
            sent: 0,
            last_sent: None,
            detections: 0,
            overflow: 0,
            max_in_view: 0,
            stopped_early: false,
        })
    }

    /// Simulates the next scan of `stream` into the wire rows, recording its CPU time; its time
    /// in s, `None` after the last.
    fn compute_next(&mut self, stream: &mut traffic::ScanStream) -> anyhow::Result<Option<f64>> {
        let cpu0 = thread_cpu_ns();
        let Some(scan) = stream.next_scan() else {
            return Ok(None);
        };
        let scan = scan.context("simulating the scene")?;
        self.dets.clear();
        self.dets.extend(scan.detections.iter().map(|d| Detection {
            x_m: d.x_m,
            y_m: d.y_m,
        }));
        self.truth_rows.clear();
        self.truth_rows
            .extend(scan.truth.iter().map(|t| TruthVehicle {
                id: t.id,
                x_m: t.state.x_m,
                y_m: t.state.y_m,
                v_mps: t.state.v_mps,
                psi_rad: t.state.psi_rad,
            }));
        self.compute
            .saturating_record(thread_cpu_ns().saturating_sub(cpu0).max(1));
        Ok(Some(scan.t_s))
    }

    /// Publishes the computed scan as scan `seq` at `t_sim_s` (`last`: the run's last), its
    /// truth after it, and counts it.
    fn publish(&mut self, seq: u64, t_sim_s: f64, last: bool) -> anyhow::Result<()> {
        let flags = if last { RADAR_LAST } else { 0 };
        let cut = |n: usize| u32::try_from(n.saturating_sub(MAX_SLICE_LEN)).unwrap_or(u32::MAX);
        let (n_det, n_truth) = (self.dets.len(), self.truth_rows.len());
        let host_id = self.host_id;
        self.scans.send_with(
            n_det,
            |_| {
                let (publish_ns, publish_realtime_ns) = publish_stamp_ns();
                ScanHeader {
                    seq,
                    t_sim_s,
                    publish_ns,
                    publish_realtime_ns,
                    host_id,
                    overflow: cut(n_det),
                    flags,
                }
            },
            |i| self.dets[i],
        )?;
        self.truth.send_with(
            n_truth,
            |_| TruthScanHeader {
                seq,
                t_sim_s,
                overflow: cut(n_truth),
                _pad: 0,
            },
            |i| self.truth_rows[i],
        )?;
        self.sent += 1;
        self.last_sent = Some(seq);
        self.detections += n_det as u64;
        self.overflow += u64::from(cut(n_det));
        self.max_in_view = self.max_in_view.max(n_truth);
        Ok(())
    }
}
