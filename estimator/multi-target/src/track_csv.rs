//! The multi-target tracker over a detections CSV (feature `csv`): the one loop behind
//! `estimator track` and the Python package's `track_csv`, so that both write the same tracks
//! file bit for bit.
//!
//! [`TrackCsv::open`] checks the options ([`TrackOptions::check`]), opens the detections CSV
//! (`t,x_meas,y_meas`, `traffic::csv_io`), reads up to [`PERIOD_PROBE_SCANS`] scans ahead to
//! find the radar period (the median time between them; `rate_hz` overrides it) and builds the
//! tracker ([`crate::adapter::build_tracker`]). [`TrackCsv::run`] then tracks every scan and
//! writes the confirmed tracks of each as a tracks CSV (`t,track_id,x,y,v,psi`, then
//! [`EXTRA_COLUMNS`], NaN where the filter has no covariance) to the writer it is given, timing
//! each `Tracker::step` (reading and writing excluded). Where the output goes, whether it
//! appears only on success and what is printed are the caller's.

use std::io::{Read, Write};
use std::path::Path;
use std::time::Instant;

use traffic::csv_io::{CsvError, CsvScan, DetectionsReader, ScanWriter, TrackRow};

use crate::adapter::{AlgoFactory, BuildError, TrackerChoice};
use crate::filter::{Detection, StateSpread};
use crate::tracker::{RadarModel, Tracker, TrackerError};

/// The extra columns of the tracks CSV, after the six standard ones: the state's spread
/// ([`spread_values`]) and the probability that the track's target exists (NaN where the
/// association keeps none).
pub const EXTRA_COLUMNS: [&str; 6] = [
    "var_x",
    "var_y",
    "cov_xy",
    "v_sigma",
    "psi_sigma",
    "existence",
];

/// Scans read ahead to find the radar period.
pub const PERIOD_PROBE_SCANS: usize = 64;

/// The period used when the input's times give none (fewer than two scans, or no positive step).
pub const FALLBACK_PERIOD_S: f64 = 0.1;

/// The highest radar rate accepted, Hz.
pub const MAX_RATE_HZ: f64 = 1e4;

/// The most threads accepted.
pub const MAX_THREADS: usize = 256;

/// What the tracker is told about the sensor, and how it runs.
#[derive(Debug, Clone, Copy)]
pub struct TrackOptions {
    /// The track filter, the association and the field of view.
    pub choice: TrackerChoice,
    /// Per-axis position noise sigma of a detection, metres.
    pub meas_sigma_m: f64,
    /// Probability that a vehicle in view is detected in a scan.
    pub p_detect: f64,
    /// Mean number of false detections per scan.
    pub clutter_per_scan: f64,
    /// Radar scans per second (`None`: from the input's times).
    pub rate_hz: Option<f64>,
    /// Threads for prediction, gating and update.
    pub threads: usize,
}

/// An option [`TrackOptions::check`] refuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackArg {
    /// `--meas-sigma-m`.
    MeasSigma,
    /// `--p-detect`.
    PDetect,
    /// `--clutter-per-scan`.
    ClutterPerScan,
    /// `--rate-hz`.
    RateHz,
    /// `--threads`.
    Threads,
}

impl TrackArg {
    /// The `estimator track` flag of the option.
    pub fn flag(self) -> &'static str {
        match self {
            TrackArg::MeasSigma => "--meas-sigma-m",
            TrackArg::PDetect => "--p-detect",
            TrackArg::ClutterPerScan => "--clutter-per-scan",
            TrackArg::RateHz => "--rate-hz",
            TrackArg::Threads => "--threads",
        }
    }
}

/// An option out of its range: `{flag} {value} must be {rule}` (a caller with other names for
/// the options, e.g. Python's keywords, builds the same sentence from the fields).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} {value} must be {rule}", .arg.flag())]
pub struct BadArgument {
    /// The option.
    pub arg: TrackArg,
    /// The value as given (Rust's `Display`).
    pub value: String,
    /// What the value must be (`> 0`, `in (0, 1]`, ...).
    pub rule: &'static str,
}

impl TrackOptions {
    /// Refuses a sigma that is not finite and positive, a detection probability outside (0, 1],
    /// a negative or non-finite clutter rate, a rate outside (0, [`MAX_RATE_HZ`]] and threads
    /// outside 1..=[`MAX_THREADS`].
    pub fn check(&self) -> Result<(), BadArgument> {
        let bad = |arg, value: String, rule| Err(BadArgument { arg, value, rule });
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.meas_sigma_m) {
            return bad(
                TrackArg::MeasSigma,
                self.meas_sigma_m.to_string(),
                "finite and > 0",
            );
        }
        if !(self.p_detect > 0.0 && self.p_detect <= 1.0) {
            return bad(TrackArg::PDetect, self.p_detect.to_string(), "in (0, 1]");
        }
        if !(self.clutter_per_scan.is_finite() && self.clutter_per_scan >= 0.0) {
            return bad(
                TrackArg::ClutterPerScan,
                self.clutter_per_scan.to_string(),
                "finite and >= 0",
            );
        }
        if let Some(r) = self.rate_hz {
            if !(pos(r) && r <= MAX_RATE_HZ) {
                return bad(TrackArg::RateHz, r.to_string(), "in (0, 10000]");
            }
        }
        if !(1..=MAX_THREADS).contains(&self.threads) {
            return bad(TrackArg::Threads, self.threads.to_string(), "in 1..=256");
        }
        Ok(())
    }

    /// The radar model for a period found in the data (`rate_hz`, when given, wins).
    pub fn radar(&self, found_period_s: Option<f64>) -> RadarModel {
        let period_s = match self.rate_hz {
            Some(r) => 1.0 / r,
            None => found_period_s
                .filter(|&d| d > 0.0)
                .unwrap_or(FALLBACK_PERIOD_S),
        };
        RadarModel {
            period_s,
            meas_sigma_m: self.meas_sigma_m,
            p_detect: self.p_detect,
            clutter_per_scan: self.clutter_per_scan,
        }
    }

    /// The tracker for a period found in the data ([`TrackOptions::radar`]), options checked.
    pub fn build(
        &self,
        found_period_s: Option<f64>,
    ) -> Result<Tracker<AlgoFactory>, TrackCsvError> {
        self.check()?;
        let radar = self.radar(found_period_s);
        Ok(crate::adapter::build_tracker(
            &self.choice,
            &radar,
            self.threads,
        )?)
    }
}

/// Why a CSV run failed.
#[derive(Debug, thiserror::Error)]
pub enum TrackCsvError {
    /// An option out of its range.
    #[error(transparent)]
    BadArgument(#[from] BadArgument),
    /// Reading the detections or writing the tracks.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// The tracker could not be built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A scan the tracker refused (e.g. a time going backwards).
    #[error("{file}: scan at t = {t_s} s")]
    Step {
        /// The detections file, as named in messages.
        file: String,
        /// The scan's time, s.
        t_s: f64,
        /// The tracker's error.
        #[source]
        source: TrackerError,
    },
    /// The caller's `keep_going` said stop.
    #[error("stopped before the end of the input")]
    Stopped,
}

/// The median time between consecutive `times_s` (`None` for fewer than two): the radar period
/// a run is tuned for, robust to a few long gaps.
pub fn median_step_s(times_s: impl IntoIterator<Item = f64>) -> Option<f64> {
    let times: Vec<f64> = times_s.into_iter().collect();
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    Some(steps[steps.len() / 2])
}

/// Writes the confirmed tracks of `tracker` at `t_s` as tracks CSV rows; returns how many.
pub fn write_confirmed<W: Write, F: crate::FilterFactory>(
    writer: &mut ScanWriter<W>,
    t_s: f64,
    tracker: &Tracker<F>,
) -> Result<u64, CsvError> {
    let mut n = 0;
    for r in tracker.confirmed() {
        let s = r.state;
        let row = TrackRow {
            track_id: r.id,
            state: vehicle::State::new(s.x_m, s.y_m, s.v_mps, s.psi_rad),
        };
        let [a, b, c, d, e] = spread_values(r.spread);
        let existence = r.existence.unwrap_or(f64::NAN);
        writer.write_track(t_s, &row, &[a, b, c, d, e, existence])?;
        n += 1;
    }
    Ok(n)
}

/// The tracks CSV's extra column values of a track (NaN without a covariance).
pub fn spread_values(s: Option<StateSpread>) -> [f64; 5] {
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

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct TrackCsvSummary {
    /// Scans tracked.
    pub n_scans: usize,
    /// Detections read (clutter included).
    pub n_detections: u64,
    /// Detection rows skipped for an empty or NaN coordinate.
    pub nan_rows: u64,
    /// Tracks started (tentative ones included).
    pub tracks_started: u64,
    /// Rows written (one per confirmed track per scan).
    pub n_rows: u64,
    /// JPDA clusters too large to enumerate, solved by belief propagation.
    pub n_jpda_approximate: u64,
    /// MHT clusters kept open for a scan, of them revised, and too large for the k best.
    pub n_mht_open: u64,
    /// MHT clusters whose decision the next scan overturned.
    pub n_mht_revised: u64,
    /// MHT clusters too large for the k best.
    pub n_mht_decided_at_once: u64,
    /// The radar period the tracker was built for.
    pub period_s: f64,
    /// Wall time of each `Tracker::step`, in scan order, seconds.
    pub step_s: Vec<f64>,
    /// The detection sigma learnt from the innovations, when the tracker learns it.
    pub learnt_meas_sigma_m: Option<f64>,
    /// The detection probability and clutter per scan learnt from the scans, when it learns them.
    pub learnt_rates: Option<(f64, f64)>,
}

impl TrackCsvSummary {
    /// The `q`-quantile (nearest rank) of the step times, seconds (0 without a scan).
    pub fn step_quantile_s(&self, q: f64) -> f64 {
        step_quantile_s(&self.step_s, q)
    }

    /// The median step time (the upper median), seconds (0 without a scan).
    pub fn step_median_s(&self) -> f64 {
        step_median_s(&self.step_s)
    }
}

/// The upper median of step times, seconds (0 without a step).
pub fn step_median_s(step_s: &[f64]) -> f64 {
    if step_s.is_empty() {
        return 0.0;
    }
    let mut sorted = step_s.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[sorted.len() / 2]
}

/// The `q`-quantile (nearest rank) of step times, seconds (0 without a step).
pub fn step_quantile_s(step_s: &[f64], q: f64) -> f64 {
    if step_s.is_empty() {
        return 0.0;
    }
    let mut sorted = step_s.to_vec();
    sorted.sort_by(f64::total_cmp);
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

/// A detections CSV opened, its period found and its tracker built (module docs).
pub struct TrackCsv<R: Read> {
    reader: DetectionsReader<R>,
    ahead: Vec<CsvScan<traffic::Detection>>,
    tracker: Tracker<AlgoFactory>,
    origin: String,
    period_s: f64,
}

impl TrackCsv<std::io::BufReader<std::fs::File>> {
    /// Opens `path` (errors name it as given).
    pub fn open(path: &Path, options: &TrackOptions) -> Result<Self, TrackCsvError> {
        options.check()?;
        let reader = DetectionsReader::open(path)?;
        Self::new(reader, &path.display().to_string(), options)
    }
}

impl<R: Read> TrackCsv<R> {
    /// Over a reader already open; `origin` names the input in errors.
    pub fn new(
        mut reader: DetectionsReader<R>,
        origin: &str,
        options: &TrackOptions,
    ) -> Result<Self, TrackCsvError> {
        options.check()?;
        // Read ahead for the period (the scans are kept and tracked by `run`).
        let mut ahead: Vec<CsvScan<traffic::Detection>> = Vec::new();
        while ahead.len() < PERIOD_PROBE_SCANS {
            match reader.next_scan()? {
                Some(s) => ahead.push(s),
                None => break,
            }
        }
        let found = median_step_s(ahead.iter().map(|s| s.t_s));
        let period_s = options.radar(found).period_s;
        let tracker = options.build(found)?;
        Ok(Self {
            reader,
            ahead,
            tracker,
            origin: origin.to_string(),
            period_s,
        })
    }

    /// The tracker (its configuration, learnt noise and rates).
    pub fn tracker(&self) -> &Tracker<AlgoFactory> {
        &self.tracker
    }

    /// Tracks every scan and writes the tracks CSV to `out` (`out_name` names it in errors);
    /// `keep_going` is asked before the first scan and every 64 scans after it, and `false` stops
    /// the run ([`TrackCsvError::Stopped`]). Returns the writer (flushed) and the summary.
    pub fn run<W: Write>(
        mut self,
        out: W,
        out_name: &str,
        keep_going: &mut dyn FnMut() -> bool,
    ) -> Result<(W, TrackCsvSummary), TrackCsvError> {
        let mut writer = ScanWriter::tracks(out, out_name, &EXTRA_COLUMNS)?;
        let mut step_s: Vec<f64> = Vec::new();
        let (mut n_dets, mut n_rows, mut n_jpda_approximate) = (0u64, 0u64, 0u64);
        let (mut n_mht_open, mut n_mht_revised, mut n_mht_decided_at_once) = (0u64, 0u64, 0u64);
        let mut dets: Vec<Detection> = Vec::new();
        let mut ahead = std::mem::take(&mut self.ahead).into_iter();
        loop {
            let scan = match ahead.next() {
                Some(s) => s,
                None => match self.reader.next_scan()? {
                    Some(s) => s,
                    None => break,
                },
            };
            if step_s.len().is_multiple_of(64) && !keep_going() {
                return Err(TrackCsvError::Stopped);
            }
            dets.clear();
            dets.extend(scan.rows.iter().map(|d| Detection::new(d.x_m, d.y_m)));
            n_dets += dets.len() as u64;
            let t0 = Instant::now();
            self.tracker
                .step(scan.t_s, &dets)
                .map_err(|source| TrackCsvError::Step {
                    file: self.origin.clone(),
                    t_s: scan.t_s,
                    source,
                })?;
            step_s.push(t0.elapsed().as_secs_f64());
            let stats = self.tracker.stats();
            n_jpda_approximate += stats.n_jpda_approximate as u64;
            n_mht_open += stats.n_mht_open as u64;
            n_mht_revised += stats.n_mht_revised as u64;
            n_mht_decided_at_once += stats.n_mht_decided_at_once as u64;
            n_rows += write_confirmed(&mut writer, scan.t_s, &self.tracker)?;
        }
        let out = writer.into_inner()?;
        let tracker = &self.tracker;
        let summary = TrackCsvSummary {
            n_scans: step_s.len(),
            n_detections: n_dets,
            nan_rows: self.reader.nan_rows(),
            tracks_started: tracker.tracks_started(),
            n_rows,
            n_jpda_approximate,
            n_mht_open,
            n_mht_revised,
            n_mht_decided_at_once,
            period_s: self.period_s,
            step_s,
            learnt_meas_sigma_m: tracker
                .config()
                .learn_meas_noise
                .then(|| tracker.meas_sigma_m()),
            learnt_rates: tracker
                .sensor_rates()
                .filter(|_| tracker.config().learn_sensor_rates),
        };
        Ok((out, summary))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adapter::TrackAlgo;
    use crate::tracker::Association;

    fn options() -> TrackOptions {
        TrackOptions {
            choice: TrackerChoice::default(),
            meas_sigma_m: 0.5,
            p_detect: 0.9,
            clutter_per_scan: 0.0,
            rate_hz: None,
            threads: 1,
        }
    }

    /// Two vehicles at 10 Hz, seen at every scan.
    fn detections_csv(n_scans: usize) -> String {
        let mut s = String::from("t,x_meas,y_meas\n");
        for k in 0..n_scans {
            let t = k as f64 * 0.1;
            s.push_str(&format!("{t},{},0\n", 10.0 * t));
            s.push_str(&format!("{t},{},50\n", 100.0 - 8.0 * t));
        }
        s
    }

    fn run_csv(
        text: &str,
        options: &TrackOptions,
    ) -> Result<(String, TrackCsvSummary), TrackCsvError> {
        let reader = DetectionsReader::new(text.as_bytes(), "det.csv")?;
        let run = TrackCsv::new(reader, "det.csv", options)?;
        let (out, summary) = run.run(Vec::new(), "tracks.csv", &mut || true)?;
        Ok((String::from_utf8(out).expect("utf-8"), summary))
    }

    #[test]
    fn tracks_both_vehicles_and_counts_every_row() {
        let (out, summary) = run_csv(&detections_csv(30), &options()).expect("run");
        assert_eq!(summary.n_scans, 30);
        assert_eq!(summary.n_detections, 60);
        assert!(
            (summary.period_s - 0.1).abs() < 1e-9,
            "{}",
            summary.period_s
        );
        let rows: Vec<&str> = out.lines().skip(1).collect();
        assert_eq!(rows.len() as u64, summary.n_rows);
        let ids: std::collections::BTreeSet<&str> = rows
            .iter()
            .map(|r| r.split(',').nth(1).expect("id"))
            .collect();
        assert_eq!(ids.len(), 2, "{ids:?}");
        assert!(out
            .starts_with("t,track_id,x,y,v,psi,var_x,var_y,cov_xy,v_sigma,psi_sigma,existence\n"));
    }

    #[test]
    fn the_same_input_gives_the_same_bytes() {
        let o = TrackOptions {
            choice: TrackerChoice {
                algo: TrackAlgo::DEFAULT,
                association: Association::Gnn,
                fov: None,
            },
            ..options()
        };
        let a = run_csv(&detections_csv(20), &o).expect("run").0;
        let b = run_csv(&detections_csv(20), &o).expect("run").0;
        assert_eq!(a, b);
    }

    #[test]
    fn bad_options_name_the_flag() {
        let o = TrackOptions {
            p_detect: 1.5,
            ..options()
        };
        let e = run_csv(&detections_csv(3), &o).expect_err("p_detect 1.5");
        assert_eq!(e.to_string(), "--p-detect 1.5 must be in (0, 1]");
        let o = TrackOptions {
            meas_sigma_m: f64::NAN,
            ..options()
        };
        assert_eq!(
            o.check().expect_err("NaN").to_string(),
            "--meas-sigma-m NaN must be finite and > 0"
        );
    }

    #[test]
    fn stopping_writes_nothing_more() {
        let text = detections_csv(5);
        let reader = DetectionsReader::new(text.as_bytes(), "det.csv").expect("csv");
        let run = TrackCsv::new(reader, "det.csv", &options()).expect("open");
        let e = run
            .run(Vec::new(), "tracks.csv", &mut || false)
            .expect_err("stopped");
        assert!(matches!(e, TrackCsvError::Stopped), "{e}");
    }

    #[test]
    fn quantiles_of_no_scan_are_zero() {
        let (_, summary) = run_csv("t,x_meas,y_meas\n", &options()).expect("empty run");
        assert_eq!(summary.n_scans, 0);
        assert_eq!(summary.step_median_s(), 0.0);
        assert_eq!(summary.step_quantile_s(0.99), 0.0);
    }
}
