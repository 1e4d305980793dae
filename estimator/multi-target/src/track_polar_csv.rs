//! Several polar radars fused into one set of tracks, over a polar detections CSV (feature
//! `csv`): the loop behind `estimator track --sensors SENSORS.toml`.
//!
//! The radars come from a sensors file (`traffic::sensors`: pose, field of view, rate, polar
//! noise, P_D, clutter). Each `t` of the CSV (`t,sensor,range_m,azimuth_rad,range_rate_mps`,
//! `traffic::csv_io`) holds the scans of the radars that scanned then; each radar's scan is one
//! [`Tracker::step_sensor`], in the order the radars first appear at that `t`, with its own
//! measurement model (range, azimuth and range rate through the filters' EKF update,
//! `linear`), detection probability and clutter density, so tracks outside its view
//! are neither updated nor missed by it. After the last radar of a `t`, the confirmed tracks
//! are written once, as by [`crate::track_csv`].
//!
//! The tracker is [`crate::adapter::build_tracker_with`] for the fused radar model
//! ([`fused_radar`]), with the detection noise and the sensor rates not learnt (the sensors
//! file states them per radar), no exit deletion (the views are sectors, not the detections'
//! extent) and tracks ended after [`fused_max_coast_s`] without a hit (a track nobody sees any
//! more is missed by no radar). A track whose state, after a time's scans, lies outside every
//! radar's view (by more than three sigma in range or azimuth, the rule that skips detections)
//! has left the watched area and ends at once (`tracks_left_view`): coasting on for the half
//! second of the coast limit, it was reported where no vehicle is watched, most of the fused
//! tracks' false part.
//!
//! **Out-of-order scans.** A radar's scan may come late (after scans of later times in the
//! file, as scans from several hosts do). The scans are held for a lag window
//! ([`TrackPolarCsv::with_lag_s`], default [`DEFAULT_LAG_S`]) and tracked in time order; a scan
//! older than the last one tracked, by more than the window, is counted (`scans_late`) and
//! dropped. The tracks of a time are written once all its scans are in.
//!
//! Counted and skipped: detections of a radar the sensors file does not have, and detections
//! outside their radar's view by more than three sigma in range or azimuth.

use std::io::{Read, Write};
use std::path::Path;
use std::time::Instant;

use traffic::csv_io::{CsvError, PolarDetectionsReader, ScanWriter, SensorDetection};
use traffic::sensors::{PolarMeasurement, PolarRadar, Sensors};

use crate::adapter::{build_tracker_with, AlgoFactory, BuildError, TrackerChoice};
use crate::filter::{Detection, PolarObs};
use crate::track_csv::{write_confirmed, EXTRA_COLUMNS};
use crate::tracker::{RadarModel, SensorScan, Tracker, TrackerError, MIN_COAST_S};

/// How long a scan is held for scans of earlier times that may still arrive, seconds.
pub const DEFAULT_LAG_S: f64 = 0.25;

/// Why a fused run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrackPolarCsvError {
    /// Reading the detections or writing the tracks.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// The tracker could not be built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A scan the tracker refused.
    #[error("{file}: scan at t = {t_s} s of radar '{sensor}'")]
    Step {
        /// The detections file, as named in messages.
        file: String,
        /// The scan's time, s.
        t_s: f64,
        /// The radar's id.
        sensor: String,
        /// The tracker's error.
        #[source]
        source: TrackerError,
    },
    /// The run was stopped (SIGINT/SIGTERM) before the end of the input.
    #[error("stopped before the end of the input")]
    Stopped,
}

/// What a fused run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackPolarSummary {
    /// Radar scans tracked, per radar (sensors file order).
    pub scans_per_radar: Vec<u64>,
    /// Detections read.
    pub n_detections: u64,
    /// Detections of a radar the sensors file does not have.
    pub unknown_sensor: u64,
    /// Detections outside their radar's view (module docs).
    pub outside_view: u64,
    /// Scans that came later than the lag window and were dropped, and their detections.
    pub scans_late: u64,
    /// Detections of the late scans.
    pub detections_late: u64,
    /// Scans that came out of order within the lag window and were put in order.
    pub scans_reordered: u64,
    /// Tracks started (tentative ones included).
    pub tracks_started: u64,
    /// Tracks ended because they left every radar's view (module docs).
    pub tracks_left_view: u64,
    /// Rows written (one per confirmed track per scan).
    pub n_rows: u64,
    /// Wall time of each `Tracker::step_sensor`, seconds.
    pub step_s: Vec<f64>,
}

/// The radar model the fused tracker's rules are made for: the fastest radar's period (the
/// most scans that can miss a track), the lowest detection probability (at any range), the
/// widest converted position sigma (range, or cross-range at mid-range), and the clutter of
/// all radars per scan.
pub fn fused_radar(sensors: &Sensors) -> RadarModel {
    let rs = &sensors.radars;
    RadarModel {
        period_s: rs
            .iter()
            .map(PolarRadar::period_s)
            .fold(f64::INFINITY, f64::min),
        meas_sigma_m: rs
            .iter()
            .map(|r| {
                r.sigma_range_m
                    .max(0.5 * r.range_max_m * r.sigma_azimuth_rad)
            })
            .fold(0.0, f64::max),
        p_detect: rs
            .iter()
            .map(|r| r.p_detect.min(r.p_detect_at_range_max))
            .fold(1.0, f64::min),
        clutter_per_scan: rs.iter().map(|r| r.clutter_per_scan).sum::<f64>() / rs.len() as f64,
    }
}

/// How long a fused track coasts without a hit before it ends: the deletion rule's misses of
/// the slowest radar's period, at least [`MIN_COAST_S`].
pub fn fused_max_coast_s(sensors: &Sensors, radar: &RadarModel) -> f64 {
    let slowest_s = sensors
        .radars
        .iter()
        .map(PolarRadar::period_s)
        .fold(0.0, f64::max);
    (radar.delete_misses() as f64 * slowest_s).max(MIN_COAST_S)
}

/// A fused run over one polar detections CSV (module docs).
pub struct TrackPolarCsv<R: Read> {
    reader: PolarDetectionsReader<R>,
    origin: String,
    sensors: Sensors,
    tracker: Tracker<AlgoFactory>,
    lag_s: f64,
}

/// Scans read and not tracked yet: `(t_s, rows)` in arrival order.
type Pending = Vec<(f64, Vec<SensorDetection>)>;

impl TrackPolarCsv<std::io::BufReader<std::fs::File>> {
    /// Opens the CSV at `path` and builds the tracker of `choice` for `sensors`.
    pub fn open(
        path: &Path,
        sensors: Sensors,
        choice: &TrackerChoice,
        threads: usize,
    ) -> Result<Self, TrackPolarCsvError> {
        let reader = PolarDetectionsReader::open(path)?;
        Self::new(
            reader,
            &path.display().to_string(),
            sensors,
            choice,
            threads,
        )
    }
}

impl<R: Read> TrackPolarCsv<R> {
    /// A run over `reader` (named `origin` in errors).
    pub fn new(
        reader: PolarDetectionsReader<R>,
        origin: &str,
        sensors: Sensors,
        choice: &TrackerChoice,
        threads: usize,
    ) -> Result<Self, TrackPolarCsvError> {
        let radar = fused_radar(&sensors);
        let max_coast_s = fused_max_coast_s(&sensors, &radar);
        let tracker = build_tracker_with(choice, &radar, threads, |cfg| {
            cfg.learn_meas_noise = false;
            cfg.learn_sensor_rates = false;
            cfg.exit_deletion = false;
            cfg.max_coast_s = Some(max_coast_s);
        })?;
        Ok(Self {
            reader,
            origin: origin.to_string(),
            sensors,
            tracker,
            lag_s: DEFAULT_LAG_S,
        })
    }

    /// The run with a lag window of `lag_s` (module docs; 0: scans must come in time order).
    pub fn with_lag_s(mut self, lag_s: f64) -> Self {
        self.lag_s = if lag_s.is_finite() {
            lag_s.max(0.0)
        } else {
            DEFAULT_LAG_S
        };
        self
    }

    /// The tracker, as the run leaves it.
    pub fn tracker(&self) -> &Tracker<AlgoFactory> {
        &self.tracker
    }

    /// Tracks every scan, writing the tracks CSV to `out` (named `out_name` in errors);
    /// `keep_going` is asked every 64 times and stops the run when it says no.
    pub fn run<W: Write>(
        mut self,
        out: W,
        out_name: &str,
        keep_going: &mut dyn FnMut() -> bool,
    ) -> Result<(W, TrackPolarSummary), TrackPolarCsvError> {
        let mut writer = ScanWriter::tracks(out, out_name, &EXTRA_COLUMNS)?;
        let mut sum = TrackPolarSummary {
            scans_per_radar: vec![0; self.sensors.radars.len()],
            ..TrackPolarSummary::default()
        };
        let mut n_read = 0u64;
        let mut pending: Pending = Vec::new();
        let (mut newest_t_s, mut done_t_s) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        while let Some(scan) = self.reader.next_scan()? {
            if n_read.is_multiple_of(64) && !keep_going() {
                return Err(TrackPolarCsvError::Stopped);
            }
            n_read += 1;
            if scan.t_s <= done_t_s {
                sum.scans_late += by_radar(&scan.rows).len() as u64;
                sum.detections_late +=
                    scan.rows.iter().filter(|r| r.measurement.is_some()).count() as u64;
                continue;
            }
            if scan.t_s < newest_t_s {
                sum.scans_reordered += by_radar(&scan.rows).len() as u64;
            }
            newest_t_s = newest_t_s.max(scan.t_s);
            pending.push((scan.t_s, scan.rows));
            let due_t_s = newest_t_s - self.lag_s;
            done_t_s =
                done_t_s.max(self.track_due(&mut pending, due_t_s, &mut writer, &mut sum)?);
        }
        self.track_due(&mut pending, f64::INFINITY, &mut writer, &mut sum)?;
        sum.tracks_started = self.tracker.tracks_started();
        Ok((writer.into_inner()?, sum))
    }

    /// Tracks the pending scans of times up to `due_t_s`, in time order (the radars of one time
    /// in their order of arrival), writing the tracks after each time; returns the last time
    /// tracked (`-inf` for none).
    fn track_due<W: Write>(
        &mut self,
        pending: &mut Pending,
        due_t_s: f64,
        writer: &mut ScanWriter<W>,
        sum: &mut TrackPolarSummary,
    ) -> Result<f64, TrackPolarCsvError> {
        pending.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n_due = pending.partition_point(|p| p.0 <= due_t_s);
        let mut last_t_s = f64::NEG_INFINITY;
        let due: Pending = pending.drain(..n_due).collect();
        for same_t in due.chunk_by(|a, b| a.0 == b.0) {
            let t_s = same_t[0].0;
            let rows: Vec<SensorDetection> =
                same_t.iter().flat_map(|p| p.1.iter().cloned()).collect();
            for (sensor, rows) in by_radar(&rows) {
                let Some(i) = self.sensors.index_of(sensor) else {
                    sum.unknown_sensor += rows.iter().filter(|m| m.is_some()).count() as u64;
                    continue;
                };
                self.step_radar(t_s, i, &rows, sum)?;
            }
            let radars = &self.sensors.radars;
            sum.tracks_left_view += self.tracker.end_tracks_where(|s| {
                !radars
                    .iter()
                    .any(|r| near_view(r, &r.measure(s.x_m, s.y_m, 0.0, 0.0)))
            }) as u64;
            sum.n_rows += write_confirmed(writer, t_s, &self.tracker)?;
            last_t_s = t_s;
        }
        Ok(last_t_s)
    }

    /// Radar `i`'s scan at `t_s` (its rows: `None` for an empty scan's row).
    fn step_radar(
        &mut self,
        t_s: f64,
        i: usize,
        rows: &[Option<PolarMeasurement>],
        sum: &mut TrackPolarSummary,
    ) -> Result<(), TrackPolarCsvError> {
        let radar = &self.sensors.radars[i];
        let mut dets = Vec::with_capacity(rows.len());
        for m in rows.iter().flatten() {
            sum.n_detections += 1;
            if !near_view(radar, m) {
                sum.outside_view += 1;
                continue;
            }
            dets.push(detection(radar, m));
        }
        let in_view = |x: f64, y: f64| radar.contains(x, y);
        let sector_m2 = radar.azimuth_half_rad * radar.range_max_m * radar.range_max_m;
        let scan = SensorScan {
            sensor: i,
            p_detect: 0.5 * (radar.p_detect + radar.p_detect_at_range_max),
            clutter_density: radar.clutter_density(),
            clutter_density_m2: radar.clutter_per_scan / sector_m2,
            in_view: &in_view,
        };
        let t0 = Instant::now();
        self.tracker
            .step_sensor(t_s, &dets, &scan)
            .map_err(|source| TrackPolarCsvError::Step {
                file: self.origin.clone(),
                t_s,
                sensor: radar.id.clone(),
                source,
            })?;
        sum.step_s.push(t0.elapsed().as_secs_f64());
        sum.scans_per_radar[i] += 1;
        Ok(())
    }
}

/// The rows of one `t` grouped by radar, radars in the order they first appear.
fn by_radar(rows: &[SensorDetection]) -> Vec<(&str, Vec<Option<PolarMeasurement>>)> {
    let mut out: Vec<(&str, Vec<Option<PolarMeasurement>>)> = Vec::new();
    for r in rows {
        match out.iter_mut().find(|(s, _)| *s == r.sensor) {
            Some((_, v)) => v.push(r.measurement),
            None => out.push((r.sensor.as_str(), vec![r.measurement])),
        }
    }
    out
}

/// Whether `m` lies in `radar`'s view, or outside it by at most three sigma.
fn near_view(radar: &PolarRadar, m: &PolarMeasurement) -> bool {
    m.range_m >= 0.0
        && m.range_m <= radar.range_max_m + 3.0 * radar.sigma_range_m
        && m.azimuth_rad.abs() <= radar.azimuth_half_rad + 3.0 * radar.sigma_azimuth_rad
}

/// The tracker's detection of `radar`'s measurement `m` (its azimuth turned to the world frame).
pub fn detection(radar: &PolarRadar, m: &PolarMeasurement) -> Detection {
    Detection::polar(PolarObs {
        sensor_x_m: radar.x_m,
        sensor_y_m: radar.y_m,
        range_m: m.range_m,
        azimuth_rad: radar.yaw_rad + m.azimuth_rad,
        range_rate_mps: m.range_rate_mps,
        sigma_range_m: radar.sigma_range_m,
        sigma_azimuth_rad: radar.sigma_azimuth_rad,
        sigma_range_rate_mps: radar.sigma_range_rate_mps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use traffic::polar::PolarScans;

    const SENSORS: &str = include_str!("../../../launch/sensors/intersection-4.toml");

    /// The intersection's first 10 s seen by the four radars, as polar CSV records (one line per
    /// detection, or one NaN line per empty scan), in time order.
    fn scans() -> (Sensors, Vec<(f64, Vec<String>)>) {
        scans_for(10.0)
    }

    /// [`scans`] for the first `duration_s`.
    fn scans_for(duration_s: f64) -> (Sensors, Vec<(f64, Vec<String>)>) {
        let sensors = traffic::sensors::parse(SENSORS, Path::new("s.toml")).expect("valid");
        let scene = traffic::intersection::intersection().expect("built in");
        let mut out = Vec::new();
        for scan in PolarScans::new(&scene, &sensors, 1).expect("scans") {
            let scan = scan.expect("a scan");
            if scan.t_s > duration_s {
                break;
            }
            let id = &sensors.radars[scan.sensor].id;
            let mut lines: Vec<String> = scan
                .detections
                .iter()
                .map(|m| {
                    format!(
                        "{:?},{id},{:?},{:?},{:?}",
                        scan.t_s, m.range_m, m.azimuth_rad, m.range_rate_mps
                    )
                })
                .collect();
            if lines.is_empty() {
                lines.push(format!("{:?},{id},NaN,NaN,NaN", scan.t_s));
            }
            out.push((scan.t_s, lines));
        }
        (sensors, out)
    }

    fn run(
        sensors: &Sensors,
        scans: &[(f64, Vec<String>)],
        lag_s: f64,
    ) -> (Vec<u8>, TrackPolarSummary) {
        let mut text = String::from("t,sensor,range_m,azimuth_rad,range_rate_mps\n");
        for (_, lines) in scans {
            for l in lines {
                text.push_str(l);
                text.push('\n');
            }
        }
        let bytes = text.into_bytes();
        let reader = PolarDetectionsReader::new(bytes.as_slice(), "mem").expect("header");
        let choice = TrackerChoice::default();
        TrackPolarCsv::new(reader, "mem", sensors.clone(), &choice, 1)
            .expect("a run")
            .with_lag_s(lag_s)
            .run(Vec::new(), "out", &mut || true)
            .expect("tracked")
    }

    #[test]
    fn scans_out_of_order_within_the_lag_give_the_tracks_of_the_ordered_file() {
        let (sensors, ordered) = scans();
        let (want, _) = run(&sensors, &ordered, DEFAULT_LAG_S);
        // Every fifth scan arrives three scans late (about 40 ms).
        let mut shuffled = ordered.clone();
        for i in (0..shuffled.len().saturating_sub(4)).step_by(5) {
            let late = shuffled.remove(i);
            shuffled.insert(i + 3, late);
        }
        let (got, sum) = run(&sensors, &shuffled, DEFAULT_LAG_S);
        assert!(sum.scans_reordered > 10, "{sum:?}");
        assert_eq!(sum.scans_late, 0);
        assert!(got == want, "the same tracks, bit for bit");
        // Without a lag window the late scans are dropped and counted.
        let (_, sum) = run(&sensors, &shuffled, 0.0);
        assert!(sum.scans_late > 10 && sum.detections_late > 0, "{sum:?}");
    }

    #[test]
    fn a_track_that_leaves_every_view_ends_there() {
        // In 40 s of the intersection, vehicles drive out along the arms, past the radars' range.
        let (sensors, ordered) = scans_for(40.0);
        let (out, sum) = run(&sensors, &ordered, DEFAULT_LAG_S);
        assert!(sum.tracks_left_view >= 3, "{sum:?}");
        // No confirmed track is ever reported where no radar looks (beyond three sigma).
        let text = String::from_utf8(out).expect("utf-8");
        let mut rows = 0;
        for line in text.lines().skip(1) {
            let f: Vec<f64> = line
                .split(',')
                .map(|v| v.parse().expect("a number"))
                .collect();
            let (x, y) = (f[2], f[3]);
            let watched = sensors
                .radars
                .iter()
                .any(|r| near_view(r, &r.measure(x, y, 0.0, 0.0)));
            assert!(watched, "reported outside every view: {line}");
            rows += 1;
        }
        assert!(rows > 1000, "{rows} rows");
    }
}
