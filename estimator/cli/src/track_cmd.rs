//! `estimator track`: the multi-target tracker ([`multi_target::Tracker`]) over a detections CSV
//! (`t,x_meas,y_meas`, [`traffic::csv_io`]), with the traffic IMM (default) or one of the
//! project's estimators per track ([`multi_target::adapter`]) and GNN or JPDA association,
//! writing the confirmed tracks of every scan as a tracks CSV (`t,track_id,x,y,v,psi`, then
//! `var_x,var_y,cov_xy,v_sigma,psi_sigma`, NaN where the filter has no covariance). The output
//! appears only when the whole run succeeded.
//!
//! The radar flags are what the tracker is told about the sensor (like `RadarHints` for one
//! estimator): `--meas-sigma-m` tunes the filters and the innovation covariance; `--rate-hz`
//! (default: the median time between the first scans) tunes the estimators' substeps;
//! `--p-detect` and `--clutter-per-scan` set the deletion rule, the track score and JPDA's
//! weights ([`multi_target::tracker::TrackerConfig::for_radar`]); `--fov` makes the clutter
//! density exact (without it, the clutter is spread over the detections' extent).
//!
//! Prints on stderr the scans, detections (and NaN rows skipped), tracks started, and the wall
//! time of one `Tracker::step` per scan (median and 99th percentile; reading and writing the
//! files are not included).

use std::time::Instant;

use anyhow::Context;
use cli_support::exit::BadInput;
use cli_support::shutdown;
use multi_target::adapter::{TrackAlgo, TrackerChoice};
use multi_target::tracker::RadarModel;
use multi_target::{Association, Detection, Fov, StateSpread};
use traffic::csv_io::{CsvScan, DetectionsReader, ScanWriter, TrackRow};

use crate::csv_run::{median_step_s, CsvRun};

/// The extra columns of the tracks CSV, after the six standard ones.
pub const SPREAD_COLUMNS: [&str; 5] = ["var_x", "var_y", "cov_xy", "v_sigma", "psi_sigma"];

#[derive(clap::Args)]
pub struct Args {
    /// The filter of each track: traffic-imm (cruise, manoeuvre, turn and stopped modes), ekf,
    /// imm or ycoo-robust (ycoo and luenberger cannot start tracks).
    #[arg(long, default_value_t = TrackAlgo::DEFAULT)]
    algo: TrackAlgo,
    /// How confirmed tracks take the detections: gnn (one each, optimal assignment), jpda
    /// (every gated detection by its joint association probability) or mht (the k best
    /// assignments of each cluster, the best revised with one scan of hindsight).
    #[arg(long, default_value_t = TrackerChoice::default().association)]
    association: Association,
    /// The radar's field of view XMIN,XMAX,YMIN,YMAX in metres: the clutter density is then
    /// exact (without it, the clutter is spread over the detections' extent).
    #[arg(long, allow_hyphen_values = true)]
    fov: Option<Fov>,
    #[command(flatten)]
    files: CsvRun,
    /// Per-axis position noise sigma of a detection, metres.
    #[arg(long, default_value_t = 0.5)]
    meas_sigma_m: f64,
    /// Probability that a vehicle in view is detected in a scan.
    #[arg(long, default_value_t = 0.9)]
    p_detect: f64,
    /// Mean number of false detections per scan.
    #[arg(long, default_value_t = 0.0)]
    clutter_per_scan: f64,
    /// Radar scans per second (default: from the median time between the first scans).
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Threads for prediction, gating and update.
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

/// The extra column values of a track (NaN without a covariance).
fn spread_values(s: Option<StateSpread>) -> [f64; 5] {
    s.map_or([f64::NAN; 5], |s| {
        [
            s.var_x_m2,
            s.var_y_m2,
            s.cov_xy_m2,
            s.v_sigma_mps,
            s.psi_sigma_rad,
        ]
    })
}

/// Scans read ahead to find the radar period.
const PERIOD_PROBE_SCANS: usize = 64;

fn median(sorted: &[f64]) -> f64 {
    sorted[sorted.len() / 2]
}

/// The `q`-quantile (nearest rank) of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if !pos(args.meas_sigma_m) {
        return Err(BadInput(format!(
            "--meas-sigma-m {} must be finite and > 0",
            args.meas_sigma_m
        ))
        .into());
    }
    if !(args.p_detect > 0.0 && args.p_detect <= 1.0) {
        return Err(BadInput(format!("--p-detect {} must be in (0, 1]", args.p_detect)).into());
    }
    if !(args.clutter_per_scan.is_finite() && args.clutter_per_scan >= 0.0) {
        return Err(BadInput(format!(
            "--clutter-per-scan {} must be finite and >= 0",
            args.clutter_per_scan
        ))
        .into());
    }
    if let Some(r) = args.rate_hz {
        if !(pos(r) && r <= 1e4) {
            return Err(BadInput(format!("--rate-hz {r} must be in (0, 10000]")).into());
        }
    }
    if !(1..=256).contains(&args.threads) {
        return Err(BadInput(format!("--threads {} must be in 1..=256", args.threads)).into());
    }
    let files = &args.files;
    files.check_output()?;

    let mut reader = DetectionsReader::open(&files.input)?;
    // Read ahead for the period (the scans are kept and tracked below).
    let mut ahead: Vec<CsvScan<traffic::Detection>> = Vec::new();
    while ahead.len() < PERIOD_PROBE_SCANS {
        match reader.next_scan()? {
            Some(s) => ahead.push(s),
            None => break,
        }
    }
    let period_s = match args.rate_hz {
        Some(r) => 1.0 / r,
        None => median_step_s(ahead.iter().map(|s| s.t_s))
            .filter(|&d| d > 0.0)
            .unwrap_or(0.1),
    };
    let radar = RadarModel {
        period_s,
        meas_sigma_m: args.meas_sigma_m,
        p_detect: args.p_detect,
        clutter_per_scan: args.clutter_per_scan,
    };
    let choice = TrackerChoice {
        algo: args.algo,
        association: args.association,
        fov: args.fov,
    };
    let mut tracker = multi_target::adapter::build_tracker(&choice, &radar, args.threads)?;

    let out = files.create_output()?;
    let mut writer = ScanWriter::tracks(out, &files.output.display().to_string(), &SPREAD_COLUMNS)?;
    let mut times_s: Vec<f64> = Vec::new();
    let (mut n_dets, mut n_rows, mut n_jpda_approximate) = (0u64, 0u64, 0u64);
    let (mut n_mht_open, mut n_mht_revised, mut n_mht_at_once) = (0u64, 0u64, 0u64);
    let mut dets: Vec<Detection> = Vec::new();
    let mut ahead = ahead.into_iter();
    loop {
        let scan = match ahead.next() {
            Some(s) => s,
            None => match reader.next_scan()? {
                Some(s) => s,
                None => break,
            },
        };
        if times_s.len().is_multiple_of(64) {
            shutdown::check()?;
        }
        dets.clear();
        dets.extend(scan.rows.iter().map(|d| Detection::new(d.x_m, d.y_m)));
        n_dets += dets.len() as u64;
        let t0 = Instant::now();
        tracker
            .step(scan.t_s, &dets)
            .with_context(|| format!("{}: scan at t = {} s", files.input.display(), scan.t_s))?;
        times_s.push(t0.elapsed().as_secs_f64());
        let stats = tracker.stats();
        n_jpda_approximate += stats.n_jpda_approximate as u64;
        n_mht_open += stats.n_mht_open as u64;
        n_mht_revised += stats.n_mht_revised as u64;
        n_mht_at_once += stats.n_mht_decided_at_once as u64;
        for r in tracker.confirmed() {
            let s = r.state;
            let row = TrackRow {
                track_id: r.id,
                state: vehicle::State::new(s.x_m, s.y_m, s.v_mps, s.psi_rad),
            };
            writer.write_track(scan.t_s, &row, &spread_values(r.spread))?;
            n_rows += 1;
        }
    }
    files.commit(writer.into_inner()?)?;
    let n_scans = times_s.len();
    times_s.sort_by(f64::total_cmp);
    let (med_us, p99_us) = if n_scans == 0 {
        (0.0, 0.0)
    } else {
        (median(&times_s) * 1e6, quantile(&times_s, 0.99) * 1e6)
    };
    eprintln!(
        "{} with {}: {n_scans} scans, {n_dets} detections ({} NaN rows skipped), {} tracks \
         started, {n_rows} track rows -> {}",
        args.algo,
        args.association,
        reader.nan_rows(),
        tracker.tracks_started(),
        files.output.display()
    );
    eprintln!("time per scan: median {med_us:.1} us, p99 {p99_us:.1} us ({n_scans} scans)");
    if tracker.config().learn_meas_noise {
        eprintln!(
            "detection sigma: {:.3} m learnt from the tracks' innovations ({} m stated)",
            tracker.meas_sigma_m(),
            args.meas_sigma_m
        );
    }
    if let Some((p_detect, clutter)) = tracker
        .sensor_rates()
        .filter(|_| tracker.config().learn_sensor_rates)
    {
        eprintln!(
            "detection probability {p_detect:.3}, clutter {clutter:.2} per scan: learnt from the \
             scans ({} and {} stated)",
            args.p_detect, args.clutter_per_scan
        );
    }
    if n_jpda_approximate > 0 {
        eprintln!(
            "jpda: {n_jpda_approximate} clusters too large to enumerate, solved by belief \
             propagation"
        );
    }
    if args.association == Association::Mht {
        eprintln!(
            "mht: {n_mht_open} clusters kept open for a scan, {n_mht_revised} of them revised; \
             {n_mht_at_once} clusters too large for the k best, decided at once"
        );
    }
    Ok(())
}
