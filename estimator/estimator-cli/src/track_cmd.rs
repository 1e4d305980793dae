//! `estimator track`: the multi-target tracker ([`multi_target::Tracker`]) over a detections CSV
//! (`t,x_meas,y_meas`, [`traffic::csv_io`]), with the traffic IMM (default) or one of the
//! project's estimators per track ([`multi_target::adapter`]) and the PMBM filter, GNN, JPDA
//! or MHT association, writing the confirmed tracks of every scan as a tracks CSV
//! (`t,track_id,x,y,v,psi`, then `var_x,var_y,cov_xy,v_sigma,psi_sigma`, NaN where the filter
//! has no covariance, and `existence`, NaN where the association keeps none). The output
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
//!
//! The loop itself (period probe, tracker, tracks CSV) is [`multi_target::track_csv`], which the
//! Python package's `track_csv` calls too; this command adds the flags, the output that appears
//! only on success, the stop on a signal and the summary.
//!
//! With `--sensors SENSORS.toml` the input is a polar detections CSV
//! (`t,sensor,range_m,azimuth_rad,range_rate_mps`) of the radars of that file, fused into one
//! set of tracks ([`multi_target::track_polar_csv`]); the radar flags (`--meas-sigma-m`,
//! `--p-detect`, `--clutter-per-scan`, `--rate-hz`, `--fov`) then come from the sensors file
//! and are refused.

use cli_support::exit::BadInput;
use cli_support::shutdown;
use multi_target::adapter::{TrackAlgo, TrackerChoice};
use multi_target::track_csv::{TrackCsv, TrackCsvError, TrackOptions};
use multi_target::{Association, Fov};

use crate::csv_run::CsvRun;

#[derive(clap::Args)]
pub struct Args {
    /// The filter of each track: traffic-imm (cruise, manoeuvre, turn and stopped modes), ekf,
    /// imm or ycoo-robust (ycoo and luenberger cannot start tracks).
    #[arg(long, default_value_t = TrackAlgo::DEFAULT)]
    algo: TrackAlgo,
    /// How tracks take the detections: pmbm (the Poisson multi-Bernoulli mixture filter:
    /// existence probabilities, births from a Poisson intensity, the k best global hypotheses
    /// per cluster), gnn (one each, optimal assignment), jpda (every gated detection by its
    /// joint association probability) or mht (the k best assignments of each cluster, the
    /// best revised with one scan of hindsight). Default: pmbm with the traffic IMM, jpda with
    /// the estimators and with --sensors.
    #[arg(long)]
    association: Option<Association>,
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
    /// A sensors file (one [[radar]] per polar radar): the input is then their polar detections
    /// (t,sensor,range_m,azimuth_rad,range_rate_mps), fused into one set of tracks.
    #[arg(long, conflicts_with_all = ["meas_sigma_m", "p_detect", "clutter_per_scan", "rate_hz", "fov"])]
    sensors: Option<std::path::PathBuf>,
    /// With --sensors: how long a radar's scan is held for scans of earlier times still to come,
    /// seconds (later ones are counted and dropped).
    #[arg(long, requires = "sensors", default_value_t = multi_target::track_polar_csv::DEFAULT_LAG_S)]
    lag_s: f64,
}

/// The library's error as the chain the command printed before the loop moved into the library
/// (the causes' types decide the exit code, `crate::is_input_error`).
fn cli_error(e: TrackCsvError) -> anyhow::Error {
    match e {
        TrackCsvError::BadArgument(e) => BadInput(e.to_string()).into(),
        TrackCsvError::Csv(e) => e.into(),
        TrackCsvError::Build(e) => e.into(),
        TrackCsvError::Step { file, t_s, source } => {
            anyhow::Error::new(source).context(format!("{file}: scan at t = {t_s} s"))
        }
        TrackCsvError::Stopped => shutdown::Interrupted.into(),
    }
}

impl Args {
    /// `--association`, or the algorithm's default.
    fn association(&self) -> Association {
        self.association
            .unwrap_or_else(|| self.algo.default_association())
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(path) = &args.sensors {
        return run_fused(&args, path);
    }
    let options = TrackOptions {
        choice: TrackerChoice {
            algo: args.algo,
            association: args.association(),
            fov: args.fov,
        },
        meas_sigma_m: args.meas_sigma_m,
        p_detect: args.p_detect,
        clutter_per_scan: args.clutter_per_scan,
        rate_hz: args.rate_hz,
        threads: args.threads,
    };
    options.check().map_err(|e| BadInput(e.to_string()))?;
    let files = &args.files;
    files.check_output()?;

    let run = TrackCsv::open(&files.input, &options).map_err(cli_error)?;
    let out = files.create_output()?;
    let (out, summary) = run
        .run(out, &files.output.display().to_string(), &mut || {
            shutdown::check().is_ok()
        })
        .map_err(cli_error)?;
    files.commit(out)?;
    let n_scans = summary.n_scans;
    let med_us = summary.step_median_s() * 1e6;
    let p99_us = summary.step_quantile_s(0.99) * 1e6;
    eprintln!(
        "{} with {}: {n_scans} scans, {} detections ({} NaN rows skipped), {} tracks \
         started, {} track rows -> {}",
        args.algo,
        args.association(),
        summary.n_detections,
        summary.nan_rows,
        summary.tracks_started,
        summary.n_rows,
        files.output.display()
    );
    eprintln!("time per scan: median {med_us:.1} us, p99 {p99_us:.1} us ({n_scans} scans)");
    if let Some(sigma_m) = summary.learnt_meas_sigma_m {
        eprintln!(
            "detection sigma: {sigma_m:.3} m learnt from the tracks' innovations ({} m stated)",
            args.meas_sigma_m
        );
    }
    if let Some((p_detect, clutter)) = summary.learnt_rates {
        eprintln!(
            "detection probability {p_detect:.3}, clutter {clutter:.2} per scan: learnt from the \
             scans ({} and {} stated)",
            args.p_detect, args.clutter_per_scan
        );
    }
    if summary.n_jpda_approximate > 0 {
        eprintln!(
            "jpda: {} clusters too large to enumerate, solved by belief propagation",
            summary.n_jpda_approximate
        );
    }
    if args.association() == Association::Pmbm {
        eprintln!(
            "pmbm: {} global hypotheses summed over the scans; {} cluster updates too large for the k best",
            summary.n_mht_open, summary.n_mht_decided_at_once
        );
    }
    if args.association() == Association::Mht {
        eprintln!(
            "mht: {} clusters kept open for a scan, {} of them revised; {} clusters too large \
             for the k best, decided at once",
            summary.n_mht_open, summary.n_mht_revised, summary.n_mht_decided_at_once
        );
    }
    Ok(())
}

/// `--sensors`: the polar radars of a sensors file fused (module docs).
fn run_fused(args: &Args, sensors_path: &std::path::Path) -> anyhow::Result<()> {
    use multi_target::track_csv::{step_median_s, step_quantile_s};
    use multi_target::track_polar_csv::{TrackPolarCsv, TrackPolarCsvError};
    if !(1..=multi_target::track_csv::MAX_THREADS).contains(&args.threads) {
        return Err(BadInput(format!("--threads {} must be in 1..=256", args.threads)).into());
    }
    let sensors = traffic::sensors::load(sensors_path).map_err(|e| BadInput(e.to_string()))?;
    let ids: Vec<String> = sensors.radars.iter().map(|r| r.id.clone()).collect();
    let files = &args.files;
    files.check_output()?;
    let choice = TrackerChoice {
        algo: args.algo,
        association: args
            .association
            .unwrap_or(TrackerChoice::for_fusion().association),
        fov: None,
    };
    let fused_error = |e: TrackPolarCsvError| -> anyhow::Error {
        match e {
            TrackPolarCsvError::Csv(e) => e.into(),
            TrackPolarCsvError::Build(e) => e.into(),
            TrackPolarCsvError::Step {
                file,
                t_s,
                sensor,
                source,
            } => anyhow::Error::new(source)
                .context(format!("{file}: scan at t = {t_s} s of radar '{sensor}'")),
            TrackPolarCsvError::Stopped => shutdown::Interrupted.into(),
        }
    };
    if !(args.lag_s.is_finite() && (0.0..=60.0).contains(&args.lag_s)) {
        return Err(BadInput(format!("--lag-s {} must be in [0, 60]", args.lag_s)).into());
    }
    let run = TrackPolarCsv::open(&files.input, sensors, &choice, args.threads)
        .map_err(fused_error)?
        .with_lag_s(args.lag_s);
    let out = files.create_output()?;
    let (out, summary) = run
        .run(out, &files.output.display().to_string(), &mut || {
            shutdown::check().is_ok()
        })
        .map_err(fused_error)?;
    files.commit(out)?;
    let per_radar: Vec<String> = ids
        .iter()
        .zip(&summary.scans_per_radar)
        .map(|(id, n)| format!("{id} {n}"))
        .collect();
    eprintln!(
        "{} with {}, {} radars fused: scans {}, {} detections ({} of unknown radars, {} outside \
         their view skipped), {} tracks started ({} ended leaving every view), {} track rows -> {}",
        args.algo,
        choice.association,
        ids.len(),
        per_radar.join(", "),
        summary.n_detections,
        summary.unknown_sensor,
        summary.outside_view,
        summary.tracks_started,
        summary.tracks_left_view,
        summary.n_rows,
        files.output.display()
    );
    eprintln!(
        "out of order: {} scans put in order within {} s, {} later scans dropped ({} detections)",
        summary.scans_reordered, args.lag_s, summary.scans_late, summary.detections_late
    );
    eprintln!(
        "time per radar scan: median {:.1} us, p99 {:.1} us ({} scans)",
        step_median_s(&summary.step_s) * 1e6,
        step_quantile_s(&summary.step_s, 0.99) * 1e6,
        summary.step_s.len()
    );
    Ok(())
}
