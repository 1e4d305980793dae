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

/// CPU time of computing one scan, microseconds.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
struct ComputeUs {
    p50: f64,
    p99: f64,
    max: f64,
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
    scan_compute_us: ComputeUs,
    /// Process CPU time over the publishing wall time, percent of one core.
    cpu_percent: f64,
    stopped_early: bool,
}

fn quantiles_us(h: &Histogram<u64>) -> ComputeUs {
    if h.is_empty() {
        return ComputeUs::default();
    }
    let us = |ns: u64| ns as f64 / 1e3;
    ComputeUs {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        max: us(h.max()),
    }
}

/// Runs the scene mode (module docs).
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

    let mut compute = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let (mut sent, mut detections, mut overflow, mut max_in_view) = (0u64, 0u64, 0u64, 0usize);
    let mut last_sent = None;
    let mut stopped_early = false;
    let mut dets: Vec<Detection> = Vec::new();
    let mut truth_rows: Vec<TruthVehicle> = Vec::new();
    let cpu_start_ns = thread_cpu_ns();
    let mut pacer = Pacer::new(period_ns, 2_000_000)?;
    let host_id = this_host_id();
    let wall_start_ns = monotonic_ns();
    for seq in 0..n_scans {
        // Computed before sleeping: the deadline-to-publish path is the copy only.
        let cpu0 = thread_cpu_ns();
        let Some(scan) = stream.next_scan() else {
            break;
        };
        let scan = scan.context("simulating the scene")?;
        dets.clear();
        dets.extend(scan.detections.iter().map(|d| Detection {
            x_m: d.x_m,
            y_m: d.y_m,
        }));
        truth_rows.clear();
        truth_rows.extend(scan.truth.iter().map(|t| TruthVehicle {
            id: t.id,
            x_m: t.state.x_m,
            y_m: t.state.y_m,
            v_mps: t.state.v_mps,
            psi_rad: t.state.psi_rad,
        }));
        compute.saturating_record(thread_cpu_ns().saturating_sub(cpu0).max(1));
        pacer.wait_until_offset(seq * period_ns);
        if termination_requested() {
            stopped_early = true;
            break;
        }
        let flags = if seq + 1 == n_scans { RADAR_LAST } else { 0 };
        let cut = |n: usize| u32::try_from(n.saturating_sub(MAX_SLICE_LEN)).unwrap_or(u32::MAX);
        let (n_det, n_truth) = (dets.len(), truth_rows.len());
        scans.send_with(
            n_det,
            |_| {
                let (publish_ns, publish_realtime_ns) = publish_stamp_ns();
                ScanHeader {
                    seq,
                    t_sim_s: scan.t_s,
                    publish_ns,
                    publish_realtime_ns,
                    host_id,
                    overflow: cut(n_det),
                    flags,
                }
            },
            |i| dets[i],
        )?;
        truth.send_with(
            n_truth,
            |_| TruthScanHeader {
                seq,
                t_sim_s: scan.t_s,
                overflow: cut(n_truth),
                _pad: 0,
            },
            |i| truth_rows[i],
        )?;
        sent += 1;
        last_sent = Some(seq);
        detections += n_det as u64;
        overflow += u64::from(cut(n_det));
        max_in_view = max_in_view.max(n_truth);
    }
    let wall_ns = monotonic_ns().saturating_sub(wall_start_ns).max(1);
    let cpu_percent = 100.0 * thread_cpu_ns().saturating_sub(cpu_start_ns) as f64 / wall_ns as f64;
    let lateness = pacer.lateness();
    status.send_finished(sent, last_sent, &lateness)?;
    let summary = SceneSummary {
        run_id: run_id.to_string(),
        scene: label,
        rate_hz,
        vehicles,
        scans: sent,
        detections,
        scan_overflow: overflow,
        max_vehicles_in_view: max_in_view,
        wake_lateness: lateness,
        scan_compute_us: quantiles_us(&compute),
        cpu_percent,
        stopped_early,
    };
    lifecycle::finish(&summary, a.feed.summary_out, a.feed.linger_ms)
}
