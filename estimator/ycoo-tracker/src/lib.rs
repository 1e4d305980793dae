//! `ycoo_tracker._native`: the project's multi-target tracker (`multi_target`) as a Python
//! extension module. The Python package `ycoo_tracker` re-exports it (its `__init__.py`) and
//! adds the Stone Soup adapter (`ycoo_tracker.stonesoup`, pure Python).
//!
//! * [`Tracker`]: the streaming tracker, one scan per `step(t_s, detections)` with the
//!   detections an `(n, 2)` numpy array; returns the confirmed tracks as [`Tracks`] (numpy arrays).
//! * [`track_csv`]: `estimator track` over files, the same loop
//!   (`multi_target::track_csv`), so the same tracks file bit for bit.
//! * [`gospa`]: `multi_target::gospa` of one scan.
//!
//! The GIL is released while a scan is tracked (`Python::detach`); a panic inside the library
//! is caught and raised as `RuntimeError` (the tracker is then unusable). Bad input raises
//! `ValueError` (or `TypeError`, `OSError`) naming the argument, with the command line's text.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use cli_support::atomic_file::{check_output, AtomicFile, AtomicFileError};
use multi_target::adapter::{AlgoFactory, TrackAlgo, TrackerChoice};
use multi_target::track_csv::{BadArgument, TrackArg, TrackCsv, TrackCsvError, TrackOptions};
use multi_target::{Association, Detection, Fov, GospaParams, TrackerError};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{
    PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError, PyTypeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

type MtTracker = multi_target::Tracker<AlgoFactory>;

/// The Python keyword of an option [`TrackOptions::check`] refuses.
fn py_name(arg: TrackArg) -> &'static str {
    match arg {
        TrackArg::MeasSigma => "sigma_m",
        TrackArg::PDetect => "p_detect",
        TrackArg::ClutterPerScan => "clutter_per_scan",
        TrackArg::RateHz => "rate_hz",
        TrackArg::Threads => "threads",
    }
}

/// The command line's sentence with the Python keyword in place of the flag.
fn bad_argument(e: &BadArgument) -> PyErr {
    PyValueError::new_err(format!("{} {} must be {}", py_name(e.arg), e.value, e.rule))
}

/// The error and its causes as the command line prints them (`cli_support::exit::chain_text`).
fn chain_text<E>(e: E) -> String
where
    E: std::error::Error + Send + Sync + 'static,
{
    cli_support::exit::chain_text(&anyhow::Error::new(e))
}

fn io_error(kind: std::io::ErrorKind, text: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(text),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(text),
        _ => PyOSError::new_err(text),
    }
}

fn atomic_file_error(e: AtomicFileError) -> PyErr {
    if e.is_bad_path() {
        PyValueError::new_err(format!("tracks_csv: {}", chain_text(e)))
    } else {
        PyOSError::new_err(chain_text(e))
    }
}

fn track_csv_error(e: TrackCsvError) -> PyErr {
    match e {
        TrackCsvError::BadArgument(e) => bad_argument(&e),
        TrackCsvError::Csv(traffic::csv_io::CsvError::Io { file, source }) => {
            let kind = source.kind();
            io_error(
                kind,
                chain_text(traffic::csv_io::CsvError::Io { file, source }),
            )
        }
        TrackCsvError::Stopped => PyRuntimeError::new_err("stopped before the end of the input"),
        e => PyValueError::new_err(chain_text(e)),
    }
}

fn tracker_error(e: TrackerError) -> PyErr {
    match e {
        TrackerError::NonFiniteTime { .. } | TrackerError::TimeBackwards { .. } => {
            PyValueError::new_err(format!("t_s: {e}"))
        }
        TrackerError::Config { .. } => PyValueError::new_err(chain_text(e)),
        TrackerError::Filter(_) => PyRuntimeError::new_err(chain_text(e)),
    }
}

fn parse_choice(
    algo: &str,
    association: Option<&str>,
    fov: Option<(f64, f64, f64, f64)>,
) -> PyResult<TrackerChoice> {
    let algo: TrackAlgo = algo
        .parse()
        .map_err(|e: String| PyValueError::new_err(format!("algo: {e}")))?;
    let association = match association {
        Some(a) => a
            .parse::<Association>()
            .map_err(|e| PyValueError::new_err(format!("association: {e}")))?,
        None => algo.default_association(),
    };
    let fov = match fov {
        Some((x0, x1, y0, y1)) => {
            Some(Fov::new(x0, x1, y0, y1).map_err(|e| PyValueError::new_err(format!("fov: {e}")))?)
        }
        None => None,
    };
    Ok(TrackerChoice {
        algo,
        association,
        fov,
    })
}

/// The tracker's options from the Python arguments, checked as the CLI checks them.
fn track_options(
    choice: TrackerChoice,
    sigma_m: f64,
    p_detect: f64,
    clutter_per_scan: f64,
    rate_hz: Option<f64>,
    threads: usize,
) -> PyResult<TrackOptions> {
    let options = TrackOptions {
        choice,
        meas_sigma_m: sigma_m,
        p_detect,
        clutter_per_scan,
        rate_hz,
        threads,
    };
    options.check().map_err(|e| bad_argument(&e))?;
    Ok(options)
}

/// Points from an `(n, 2)` array (anything `numpy.asarray` makes one of; an empty array of any
/// shape is no point), every coordinate finite.
fn points_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let collect = |a: PyReadonlyArray2<'_, f64>| -> PyResult<Vec<[f64; 2]>> {
        let shape = a.shape();
        if shape[1] != 2 {
            return Err(PyValueError::new_err(format!(
                "{name}: expected an (n, 2) array of x, y in metres, got shape ({}, {})",
                shape[0], shape[1]
            )));
        }
        let view = a.as_array();
        let mut out = Vec::with_capacity(shape[0]);
        for (i, row) in view.outer_iter().enumerate() {
            let p = [row[0], row[1]];
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "{name}: row {i} is not finite: ({}, {})",
                    p[0], p[1]
                )));
            }
            out.push(p);
        }
        Ok(out)
    };
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, f64>>() {
        return collect(a);
    }
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", np.getattr("float64")?)?;
    let converted = np
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "{name}: expected an (n, 2) array of x, y in metres: {e}"
            ))
        })?;
    let arr = converted.cast_into::<PyArrayDyn<f64>>().map_err(|e| {
        PyTypeError::new_err(format!(
            "{name}: expected an (n, 2) array of x, y in metres: {e}"
        ))
    })?;
    if arr.len() == 0 {
        return Ok(Vec::new());
    }
    if arr.ndim() != 2 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected an (n, 2) array of x, y in metres, got shape {:?}",
            arr.shape()
        )));
    }
    let a2 = arr
        .cast_into::<numpy::PyArray2<f64>>()
        .map_err(|e| PyTypeError::new_err(format!("{name}: {e}")))?;
    collect(a2.readonly())
}

/// One confirmed track's values, gathered without the GIL.
struct Row {
    id: u64,
    x_m: f64,
    y_m: f64,
    v_mps: f64,
    psi_rad: f64,
    spread: [f64; 5],
}

fn confirmed_rows(tracker: &MtTracker) -> Vec<Row> {
    tracker
        .confirmed()
        .map(|r| Row {
            id: r.id,
            x_m: r.state.x_m,
            y_m: r.state.y_m,
            v_mps: r.state.v_mps,
            psi_rad: r.state.psi_rad,
            spread: multi_target::track_csv::spread_values(r.spread),
        })
        .collect()
}

/// The confirmed tracks of one scan, one numpy array per quantity, one element per track (in
/// the tracker's order: by id). The spread columns are NaN for a filter without a covariance
/// (the traffic IMM has one).
#[pyclass(module = "ycoo_tracker._native", frozen, get_all)]
pub struct Tracks {
    /// The scan's time, s.
    t_s: f64,
    /// Wall time of the library's `Tracker::step` for this scan, s (what `estimator track`
    /// reports per scan; the binding's own work is not in it).
    step_s: f64,
    /// Track ids (uint64), stable from scan to scan.
    id: Py<PyArray1<u64>>,
    x_m: Py<PyArray1<f64>>,
    y_m: Py<PyArray1<f64>>,
    /// Speed, m/s.
    v_mps: Py<PyArray1<f64>>,
    /// Heading, rad.
    psi_rad: Py<PyArray1<f64>>,
    var_x_m2: Py<PyArray1<f64>>,
    var_y_m2: Py<PyArray1<f64>>,
    cov_xy_m2: Py<PyArray1<f64>>,
    v_sigma_mps: Py<PyArray1<f64>>,
    psi_sigma_rad: Py<PyArray1<f64>>,
}

impl Tracks {
    fn new(py: Python<'_>, t_s: f64, step_s: f64, rows: &[Row]) -> Self {
        let col = |f: &dyn Fn(&Row) -> f64| -> Py<PyArray1<f64>> {
            PyArray1::from_iter(py, rows.iter().map(f)).unbind()
        };
        Tracks {
            t_s,
            step_s,
            id: PyArray1::from_iter(py, rows.iter().map(|r| r.id)).unbind(),
            x_m: col(&|r| r.x_m),
            y_m: col(&|r| r.y_m),
            v_mps: col(&|r| r.v_mps),
            psi_rad: col(&|r| r.psi_rad),
            var_x_m2: col(&|r| r.spread[0]),
            var_y_m2: col(&|r| r.spread[1]),
            cov_xy_m2: col(&|r| r.spread[2]),
            v_sigma_mps: col(&|r| r.spread[3]),
            psi_sigma_rad: col(&|r| r.spread[4]),
        }
    }
}

#[pymethods]
impl Tracks {
    fn __len__(&self, py: Python<'_>) -> usize {
        self.id.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Tracks(t_s={}, {} confirmed)",
            self.t_s,
            self.id.bind(py).len()
        )
    }
}

/// Before the first two scans of a tracker without a rate, the first scan is held: the period
/// is the time between them.
enum State {
    Pending(Option<(f64, Vec<Detection>)>),
    Running {
        tracker: Box<MtTracker>,
        period_s: f64,
    },
    /// A panic inside the library left the tracker in an unknown state.
    Broken,
}

/// The multi-target tracker, one scan per [`Tracker::step`].
#[pyclass(module = "ycoo_tracker._native", frozen)]
pub struct Tracker {
    options: TrackOptions,
    state: Mutex<State>,
}

impl Tracker {
    fn build(&self, found_period_s: Option<f64>) -> PyResult<MtTracker> {
        self.options.build(found_period_s).map_err(track_csv_error)
    }

    /// One scan (module docs) and the wall time of the library's steps; the GIL is not held.
    fn step_locked(
        &self,
        state: &mut State,
        t_s: f64,
        dets: Vec<Detection>,
    ) -> PyResult<(Vec<Row>, f64)> {
        match state {
            State::Running { tracker, .. } => {
                let t0 = Instant::now();
                tracker.step(t_s, &dets).map_err(tracker_error)?;
                let step_s = t0.elapsed().as_secs_f64();
                Ok((confirmed_rows(tracker), step_s))
            }
            State::Pending(None) => {
                *state = State::Pending(Some((t_s, dets)));
                Ok((Vec::new(), 0.0))
            }
            State::Pending(Some((t0_s, _))) if t_s < *t0_s => {
                Err(tracker_error(TrackerError::TimeBackwards {
                    t_s,
                    prev_t_s: *t0_s,
                }))
            }
            State::Pending(Some((t0_s, first))) => {
                let found_s = Some(t_s - *t0_s);
                let mut tracker = self.build(found_s)?;
                let t0 = Instant::now();
                tracker.step(*t0_s, first).map_err(tracker_error)?;
                tracker.step(t_s, &dets).map_err(tracker_error)?;
                let step_s = t0.elapsed().as_secs_f64();
                let rows = confirmed_rows(&tracker);
                *state = State::Running {
                    tracker: Box::new(tracker),
                    period_s: self.options.radar(found_s).period_s,
                };
                Ok((rows, step_s))
            }
            State::Broken => Err(PyRuntimeError::new_err(
                "the tracker failed inside an earlier step and cannot be used",
            )),
        }
    }
}

#[pymethods]
impl Tracker {
    /// See the stub (`_native.pyi`) for the arguments.
    #[new]
    #[pyo3(signature = (sigma_m, p_detect, clutter_per_scan, algo = "traffic-imm", association = None, fov = None, rate_hz = None, threads = 1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        sigma_m: f64,
        p_detect: f64,
        clutter_per_scan: f64,
        algo: &str,
        association: Option<&str>,
        fov: Option<(f64, f64, f64, f64)>,
        rate_hz: Option<f64>,
        threads: usize,
    ) -> PyResult<Self> {
        let options = track_options(
            parse_choice(algo, association, fov)?,
            sigma_m,
            p_detect,
            clutter_per_scan,
            rate_hz,
            threads,
        )?;
        let state = if rate_hz.is_some() {
            State::Running {
                tracker: Box::new(options.build(None).map_err(track_csv_error)?),
                period_s: options.radar(None).period_s,
            }
        } else {
            State::Pending(None)
        };
        Ok(Tracker {
            options,
            state: Mutex::new(state),
        })
    }

    /// Tracks one scan at `t_s` seconds (never before the previous one) and returns the
    /// confirmed tracks.
    fn step(&self, py: Python<'_>, t_s: f64, detections: &Bound<'_, PyAny>) -> PyResult<Tracks> {
        if !t_s.is_finite() {
            return Err(tracker_error(TrackerError::NonFiniteTime { t_s }));
        }
        let dets: Vec<Detection> = points_arg(py, detections, "detections")?
            .into_iter()
            .map(|[x, y]| Detection::new(x, y))
            .collect();
        let (rows, step_s) = py.detach(|| {
            let mut guard = match self.state.lock() {
                Ok(g) => g,
                // A panic while the lock was held: the state is `Broken` or unknown.
                Err(poisoned) => poisoned.into_inner(),
            };
            let state = &mut *guard;
            match catch_unwind(AssertUnwindSafe(|| self.step_locked(state, t_s, dets))) {
                Ok(r) => r,
                Err(panic) => {
                    *state = State::Broken;
                    let what = panic
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| panic.downcast_ref::<String>().cloned())
                        .unwrap_or_default();
                    Err(PyRuntimeError::new_err(format!(
                        "internal error in the tracker: {what}"
                    )))
                }
            }
        })?;
        Ok(Tracks::new(py, t_s, step_s, &rows))
    }

    /// Tracks started so far (tentative ones included).
    #[getter]
    fn tracks_started(&self) -> u64 {
        match &*self.lock() {
            State::Running { tracker, .. } => tracker.tracks_started(),
            _ => 0,
        }
    }

    /// The radar period the tracker was built for, s (`None` before its second scan when no
    /// `rate_hz` was given).
    #[getter]
    fn period_s(&self) -> Option<f64> {
        match &*self.lock() {
            State::Running { period_s, .. } => Some(*period_s),
            _ => None,
        }
    }

    /// The detection sigma in use, m: learnt from the innovations when the tracker learns it,
    /// else the stated `sigma_m`.
    #[getter]
    fn meas_sigma_m(&self) -> f64 {
        match &*self.lock() {
            State::Running { tracker, .. } => tracker.meas_sigma_m(),
            _ => self.options.meas_sigma_m,
        }
    }

    #[getter]
    fn algo(&self) -> &'static str {
        self.options.choice.algo.name()
    }

    #[getter]
    fn association(&self) -> &'static str {
        self.options.choice.association.name()
    }
}

impl Tracker {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        match self.state.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        }
    }
}

/// `estimator track` over files (see the stub); returns the run's summary as a dict.
#[pyfunction]
#[pyo3(signature = (detections_csv, tracks_csv, sigma_m, p_detect, clutter_per_scan, algo = "traffic-imm", association = None, fov = None, rate_hz = None, threads = 1))]
#[allow(clippy::too_many_arguments)]
fn track_csv<'py>(
    py: Python<'py>,
    detections_csv: PathBuf,
    tracks_csv: PathBuf,
    sigma_m: f64,
    p_detect: f64,
    clutter_per_scan: f64,
    algo: &str,
    association: Option<&str>,
    fov: Option<(f64, f64, f64, f64)>,
    rate_hz: Option<f64>,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let options = track_options(
        parse_choice(algo, association, fov)?,
        sigma_m,
        p_detect,
        clutter_per_scan,
        rate_hz,
        threads,
    )?;
    check_output(&tracks_csv, &[&detections_csv]).map_err(atomic_file_error)?;
    let mut signal: Option<PyErr> = None;
    let result = py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| -> PyResult<_> {
            let run = TrackCsv::open(&detections_csv, &options).map_err(track_csv_error)?;
            let out = AtomicFile::create_checked(&tracks_csv, &[&detections_csv])
                .map_err(atomic_file_error)?;
            let name = tracks_csv.display().to_string();
            let mut keep_going = || match Python::attach(|py| py.check_signals()) {
                Ok(()) => true,
                Err(e) => {
                    signal = Some(e);
                    false
                }
            };
            let (out, summary) = run
                .run(out, &name, &mut keep_going)
                .map_err(track_csv_error)?;
            out.commit().map_err(atomic_file_error)?;
            Ok(summary)
        }))
    });
    let summary = match result {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return Err(signal.take().unwrap_or(e)),
        Err(_) => {
            return Err(PyRuntimeError::new_err(
                "internal error in the tracker (nothing written)",
            ))
        }
    };
    let d = PyDict::new(py);
    d.set_item("algo", options.choice.algo.name())?;
    d.set_item("association", options.choice.association.name())?;
    d.set_item("n_scans", summary.n_scans)?;
    d.set_item("n_detections", summary.n_detections)?;
    d.set_item("nan_rows", summary.nan_rows)?;
    d.set_item("tracks_started", summary.tracks_started)?;
    d.set_item("n_rows", summary.n_rows)?;
    d.set_item("n_jpda_approximate", summary.n_jpda_approximate)?;
    d.set_item("period_s", summary.period_s)?;
    d.set_item("step_median_s", summary.step_median_s())?;
    d.set_item("step_p99_s", summary.step_quantile_s(0.99))?;
    d.set_item("learnt_meas_sigma_m", summary.learnt_meas_sigma_m)?;
    d.set_item("learnt_rates", summary.learnt_rates)?;
    Ok(d)
}

/// GOSPA of one scan (see the stub); returns a dict of its parts.
#[pyfunction]
#[pyo3(signature = (tracks, truth, c = 5.0, p = 1.0, alpha = 2.0))]
fn gospa<'py>(
    py: Python<'py>,
    tracks: &Bound<'py, PyAny>,
    truth: &Bound<'py, PyAny>,
    c: f64,
    p: f64,
    alpha: f64,
) -> PyResult<Bound<'py, PyDict>> {
    if !(c.is_finite() && c > 0.0) {
        return Err(PyValueError::new_err(format!(
            "c {c} must be finite and > 0"
        )));
    }
    if !(p.is_finite() && p >= 1.0) {
        return Err(PyValueError::new_err(format!(
            "p {p} must be finite and >= 1"
        )));
    }
    if alpha != 2.0 {
        return Err(PyValueError::new_err(format!(
            "alpha {alpha} must be 2 (the only GOSPA implemented: c^p / 2 per missed and per \
             false track)"
        )));
    }
    let est = points_arg(py, tracks, "tracks")?;
    let tru = points_arg(py, truth, "truth")?;
    let g = py.detach(|| multi_target::gospa(&tru, &est, &GospaParams { c_m: c, p }));
    let d = PyDict::new(py);
    d.set_item("distance", g.distance_m)?;
    d.set_item("localisation", g.localisation)?;
    d.set_item("missed", g.missed)?;
    d.set_item("false", g.false_)?;
    d.set_item("n_assigned", g.n_assigned)?;
    d.set_item("n_missed", g.n_missed)?;
    d.set_item("n_false", g.n_false)?;
    Ok(d)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Tracker>()?;
    m.add_class::<Tracks>()?;
    m.add_function(wrap_pyfunction!(track_csv, m)?)?;
    m.add_function(wrap_pyfunction!(gospa, m)?)?;
    let algos: Vec<&str> = TrackAlgo::ALL.iter().map(|a| a.name()).collect();
    m.add("ALGOS", algos)?;
    m.add("ASSOCIATIONS", Association::NAMES.to_vec())?;
    m.add("DEFAULT_ALGO", TrackAlgo::DEFAULT.name())?;
    m.add(
        "DEFAULT_ASSOCIATION",
        TrackerChoice::default().association.name(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
