//! One pipeline file: a `pipeline.toml` names a whole run of `pipeline-launch` (and so of
//! `launch/run.sh --config FILE`), validated before anything is created or started.
//!
//! ```toml
//! [source]                 # exactly one of scenario, scene, csv
//! scenario = "lane_change" # built-in name, FILE or FILE#NAME
//! # scene = "highway"      # multi-target: crossing, highway, scale-N or a scenes-v1 FILE
//! # csv = "meas.csv"       # replay t,x_meas,y_meas (needs init)
//! # init = [0.0, 0.0, 10.0, 0.0]  # X_m, Y_m, V_mps, PSI_rad of the estimators
//! duration_s = 10.0
//!
//! [radar]
//! rate_hz = 1000.0         # with a scene: its radar rate instead of the scene's (<= 1000)
//! noise = "paper"          # "paper" or "none"; or noise_sigma_m = 0.1 (not with a scene)
//! seed = 1
//!
//! [[estimator]]            # repeated; name defaults to the algorithm's
//! name = "ycoo"
//! algo = "ycoo"            # ycoo, ycoo-robust, luenberger, ekf, imm
//!
//! [estimator_options]
//! dt_s = 1e-4
//! meas_sigma_m = 0.1
//! wait = "waitset"         # waitset, spin, predictive
//!
//! [[tracker]]              # scenes only: traffic-imm, ekf, imm, ycoo-robust
//! algo = "imm"
//!
//! [tracker_options]
//! threads = 1
//! wait = "waitset"         # waitset, predictive
//!
//! [scheduling]
//! cpu_emulator = 0
//! cpu_monitor = 0
//! cpu_estimators = 1
//! cpu_recorder = 0         # default: the monitor's
//! pin = true               # false: pin nothing
//! rt_priority = 80         # SCHED_FIFO 1..99
//!
//! [monitor]
//! deadline_us = 1000.0     # default: the radar period
//! timeout_s = 30.0         # for the monitor to end after the emulator
//! tui = true               # its dashboard on this terminal (pipeline-launch --tui)
//!
//! [outputs]
//! out_dir = "out/run"
//! histogram = "latency.txt"
//! record = "run.mcap"
//! record_format = "mcap"   # or "rosbag2": record is then the ROS 2 bag directory to create
//! foxglove = true
//! foxglove_port = 8765
//! ```
//!
//! Relative paths (scenario, scene and CSV files, every output) are taken relative to the
//! directory of the pipeline file, so a file works from any current directory.
//!
//! **Errors.** The file is read with serde (`deny_unknown_fields` on every table, typed fields)
//! through `serde_path_to_error` (the key of a serde error) and every value is a
//! [`toml::Spanned`] (the place of a checked value), so every error, from a TOML syntax error to an
//! unknown key, a wrong type or an impossible value (a rate below 1 Hz or above 10 000 Hz, a negative
//! duration, an unknown algorithm, duplicate or bad names, a CPU beyond this machine, a priority
//! outside 1..99, port 0, a missing input file, an output directory that does not exist), is one
//! [`PipelineFileError::Invalid`] printed as `FILE:LINE:COLUMN: key: message`. It is bad input:
//! `pipeline-launch` exits 2 with nothing created or started.
//!
//! **Command line over the file.** A valid file becomes `pipeline-launch` arguments
//! ([`PipelineFile::to_args`]) that [`expand_config`] puts where `--config FILE` stands, and
//! `pipeline-launch` parses the result with clap's `args_override_self`: the last occurrence of
//! a flag wins, so a flag after `--config` overrides the file and one before it is overridden by
//! it (`launch/run.sh` passes its run id and default out directory before `--config` and what
//! the user typed after it). Chosen over merging with clap's `value_source` because the file then
//! goes through exactly the flag checks a command line goes through, and there is one list of
//! defaults (pipeline-launch's), not two. A flag the file turns on is turned off by its pair
//! after `--config` (`--pin` after `pin = false`, `--no-foxglove`, `--no-tui`; clap's
//! `overrides_with`). What this cannot do: switch the kind of source (`--csv` after a file with
//! a scenario is refused by clap as a conflict, or is ignored where pipeline-launch prefers one).
//!
//! Not supported: an MCAP recording as the source (no key; `sensor-emulator --replay FILE.mcap`
//! replays one, started by hand beside a monitor and estimators), and per-estimator options
//! (pipeline-launch passes one set to every estimator).

use std::ffi::OsString;
use std::ops::Range;
use std::path::{Path, PathBuf};

use estimator_core::estimate::Algo;
use multi_target::adapter::TrackAlgo;
use pipeline_ipc::wait::WaitMode;
use serde::Deserialize;
use toml::Spanned;
use traffic::toml_place::{PlacedError, TomlText};

/// The flag of `pipeline-launch` that names a pipeline file.
pub const CONFIG_FLAG: &str = "--config";
/// Lowest radar rate of a scenario or CSV run, Hz (`radar.rate_hz`, `pipeline-launch --rate-hz`).
pub const MIN_RATE_HZ: f64 = 1.0;
/// Highest radar rate of a scenario or CSV run, Hz.
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Lowest radar rate of a scene, Hz (`radar.rate_hz` with a scene, `--scene-rate-hz`).
pub const MIN_SCENE_RATE_HZ: f64 = 1e-3;
/// Highest radar rate of a scene, Hz (traffic's limit).
pub const MAX_SCENE_RATE_HZ: f64 = 1_000.0;
/// Longest run, s (as `launch/run.sh --duration`).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Longest estimator or tracker name (the wire's `char[32]` with its NUL).
pub const NAME_MAX: usize = 31;

/// Why a pipeline file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PipelineFileError {
    /// The file could not be read.
    #[error("{}: cannot read the pipeline file: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A syntax error, an unknown key, a wrong type or an impossible value, at its place.
    #[error("{file}:{line}:{column}: {key}: {message}")]
    Invalid {
        /// The file, as named in messages.
        file: String,
        /// 1-based.
        line: usize,
        /// 1-based, in characters.
        column: usize,
        /// Dotted path of the key (`radar.rate_hz`, `estimator[1].name`).
        key: String,
        /// What is wrong.
        message: String,
    },
    /// `--config` was given without a file.
    #[error("{CONFIG_FLAG} needs a FILE.toml")]
    MissingPath,
}

impl From<PlacedError> for PipelineFileError {
    fn from(e: PlacedError) -> Self {
        PipelineFileError::Invalid {
            file: e.file,
            line: e.line,
            column: e.column,
            key: e.key,
            message: e.message,
        }
    }
}

impl PipelineFileError {
    /// The key at fault (`None` for an unreadable file).
    pub fn key(&self) -> Option<&str> {
        match self {
            PipelineFileError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }

    /// The 1-based line and column (`None` for an unreadable file).
    pub fn location(&self) -> Option<(usize, usize)> {
        match self {
            PipelineFileError::Invalid { line, column, .. } => Some((*line, *column)),
            _ => None,
        }
    }
}

// ---- the file as written (every table closed to unknown keys, every value spanned) ----

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    source: Option<Spanned<RawSource>>,
    radar: Option<Spanned<RawRadar>>,
    #[serde(default)]
    estimator: Vec<Spanned<RawEntry>>,
    estimator_options: Option<Spanned<RawEstimatorOptions>>,
    #[serde(default)]
    tracker: Vec<Spanned<RawEntry>>,
    tracker_options: Option<Spanned<RawTrackerOptions>>,
    scheduling: Option<Spanned<RawScheduling>>,
    monitor: Option<Spanned<RawMonitor>>,
    outputs: Option<Spanned<RawOutputs>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSource {
    scenario: Option<Spanned<String>>,
    scene: Option<Spanned<String>>,
    csv: Option<Spanned<String>>,
    init: Option<Spanned<Vec<f64>>>,
    duration_s: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRadar {
    rate_hz: Option<Spanned<f64>>,
    noise: Option<Spanned<NoisePreset>>,
    noise_sigma_m: Option<Spanned<f64>>,
    seed: Option<Spanned<u64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    name: Option<Spanned<String>>,
    algo: Spanned<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEstimatorOptions {
    dt_s: Option<Spanned<f64>>,
    meas_sigma_m: Option<Spanned<f64>>,
    wait: Option<Spanned<WaitMode>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrackerOptions {
    threads: Option<Spanned<i64>>,
    wait: Option<Spanned<WaitMode>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScheduling {
    cpu_emulator: Option<Spanned<i64>>,
    cpu_monitor: Option<Spanned<i64>>,
    cpu_estimators: Option<Spanned<i64>>,
    cpu_recorder: Option<Spanned<i64>>,
    pin: Option<Spanned<bool>>,
    rt_priority: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMonitor {
    deadline_us: Option<Spanned<f64>>,
    timeout_s: Option<Spanned<f64>>,
    tui: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutputs {
    out_dir: Option<Spanned<String>>,
    histogram: Option<Spanned<String>>,
    record: Option<Spanned<String>>,
    record_format: Option<Spanned<RecordFormat>>,
    foxglove: Option<Spanned<bool>>,
    foxglove_port: Option<Spanned<i64>>,
}

/// The emulator's noise presets (`radar.noise`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoisePreset {
    /// The paper's noise.
    Paper,
    /// No noise.
    None,
}

/// What a recording (`--record PATH`, `outputs.record`) writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RecordFormat {
    /// The recorder's MCAP file at PATH.
    Mcap,
    /// A ROS 2 bag, the new directory PATH (metadata.yaml and an MCAP of CDR messages), written
    /// from the recorder's MCAP, which stays in the run's output directory as recording.mcap.
    Rosbag2,
}

impl RecordFormat {
    /// The name the flag and the file take (`mcap`, `rosbag2`).
    pub fn name(self) -> String {
        clap::ValueEnum::to_possible_value(&self)
            .map(|v| v.get_name().to_string())
            .unwrap_or_default()
    }
}

// ---- the validated file ----

/// Where the radar samples come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A built-in scenario name, or FILE / FILE#NAME (FILE resolved).
    Scenario(String),
    /// A multi-target scene: a built-in name or a scenes-v1 FILE (resolved).
    Scene(String),
    /// A measurement CSV (resolved).
    Csv(PathBuf),
}

/// The radar noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Noise {
    /// A preset.
    Preset(NoisePreset),
    /// A per-sample sigma, m.
    SigmaM(f64),
}

/// A validated pipeline file; `None` leaves pipeline-launch's default.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineFile {
    /// The file it was read from.
    pub path: PathBuf,
    /// What the emulator plays: a scenario, a scene, a CSV or an MCAP replay.
    pub source: Source,
    /// X_m, Y_m, V_mps, PSI_rad the estimators start from.
    pub init: Option<[f64; 4]>,
    /// How long the emulator runs, s.
    pub duration_s: Option<f64>,
    /// Radar rate, Hz.
    pub rate_hz: Option<f64>,
    /// The radar's noise.
    pub noise: Option<Noise>,
    /// Seed of the noise.
    pub seed: Option<u64>,
    /// (name, algorithm) of every estimator; empty: pipeline-launch's default.
    pub estimators: Vec<(String, Algo)>,
    /// The estimators' internal observer step, s.
    pub dt_s: Option<f64>,
    /// Per-axis noise sigma the estimators and trackers are told, m.
    pub meas_sigma_m: Option<f64>,
    /// Of the estimators, or of the trackers of a scene.
    pub wait: Option<WaitMode>,
    /// (name, algorithm) of every tracker of a scene; empty: pipeline-launch's default.
    pub trackers: Vec<(String, TrackAlgo)>,
    /// Worker threads of each tracker.
    pub tracker_threads: Option<usize>,
    /// The emulator's CPU.
    pub cpu_emulator: Option<usize>,
    /// The monitor's CPU.
    pub cpu_monitor: Option<usize>,
    /// The CPU of every estimator and tracker.
    pub cpu_estimators: Option<usize>,
    /// The recorder's CPU.
    pub cpu_recorder: Option<usize>,
    /// `Some(false)`: pin nothing.
    pub pin: Option<bool>,
    /// SCHED_FIFO priority of the pipeline's processes.
    pub rt_priority: Option<i32>,
    /// Deadline of an answer, us.
    pub deadline_us: Option<f64>,
    /// Longest wait for the monitor to end after the emulator, s.
    pub monitor_timeout_s: Option<f64>,
    /// The monitor's dashboard on the terminal (`--tui`).
    pub tui: bool,
    /// Where the report and the logs go.
    pub out_dir: Option<PathBuf>,
    /// Where the monitor writes its latency histograms.
    pub histogram: Option<PathBuf>,
    /// The MCAP file to record the run into (or the ROS 2 bag directory, by `record_format`).
    pub record: Option<PathBuf>,
    /// What `record` is.
    pub record_format: Option<RecordFormat>,
    /// Serve the live Foxglove view.
    pub foxglove: bool,
    /// Its port (0: any free port).
    pub foxglove_port: Option<u16>,
}

/// Reads and validates the pipeline file at `path`.
pub fn load(path: &Path) -> Result<PipelineFile, PipelineFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| PipelineFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

/// Validates `text`, read from `path` (named in errors; relative paths inside are taken relative
/// to its directory).
pub fn parse(text: &str, path: &Path) -> Result<PipelineFile, PipelineFileError> {
    let cx = Cx { text, path };
    let raw: RawFile = cx.placed().deserialize()?;
    cx.validate(raw)
}

/// `args` (a whole command line, program first) with every `--config FILE` (or
/// `--config=FILE`) before a `--` followed by the arguments of that file
/// ([`PipelineFile::to_args`]); `--config FILE` itself stays, so the program sees which file it
/// ran. The file is validated here: an error means nothing may start.
pub fn expand_config(
    args: impl IntoIterator<Item = OsString>,
) -> Result<Vec<OsString>, PipelineFileError> {
    let mut out = Vec::new();
    let mut it = args.into_iter();
    while let Some(arg) = it.next() {
        if arg == "--" {
            out.push(arg);
            out.extend(it);
            break;
        }
        let path = if arg == CONFIG_FLAG {
            match it.next() {
                Some(p) if !p.is_empty() && !p.to_string_lossy().starts_with("--") => {
                    PathBuf::from(p)
                }
                _ => return Err(PipelineFileError::MissingPath),
            }
        } else if let Some(p) = arg
            .to_str()
            .and_then(|a| a.strip_prefix(CONFIG_FLAG)?.strip_prefix('='))
        {
            if p.is_empty() {
                return Err(PipelineFileError::MissingPath);
            }
            PathBuf::from(p)
        } else {
            out.push(arg);
            continue;
        };
        let file = load(&path)?;
        out.push(CONFIG_FLAG.into());
        out.push(path.into_os_string());
        out.extend(file.to_args().into_iter().map(OsString::from));
    }
    Ok(out)
}

impl PipelineFile {
    /// The `pipeline-launch` arguments this file stands for (only the keys it sets).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = ArgList::default();
        self.source_args(&mut a);
        self.process_args(&mut a);
        self.placement_args(&mut a);
        self.output_args(&mut a);
        a.0
    }

    /// The feed: its source, initial state, duration, rate, noise and seed.
    fn source_args(&self, a: &mut ArgList) {
        let scene = matches!(self.source, Source::Scene(_));
        match &self.source {
            Source::Scenario(s) => a.push("--scenario", s.clone()),
            Source::Scene(s) => a.push("--scene", s.clone()),
            Source::Csv(p) => a.push("--csv", path_arg(p)),
        }
        if let Some([x, y, v, psi]) = self.init {
            a.push("--init", format!("{x},{y},{v},{psi}"));
        }
        if let Some(d) = self.duration_s {
            a.push("--duration", d.to_string());
        }
        if let Some(r) = self.rate_hz {
            a.push(
                if scene {
                    "--scene-rate-hz"
                } else {
                    "--rate-hz"
                },
                r.to_string(),
            );
        }
        match self.noise {
            Some(Noise::Preset(NoisePreset::Paper)) => a.push("--noise", "paper".into()),
            Some(Noise::Preset(NoisePreset::None)) => a.push("--noise", "none".into()),
            Some(Noise::SigmaM(s)) => a.push("--noise-std", s.to_string()),
            None => {}
        }
        if let Some(s) = self.seed {
            a.push("--seed", s.to_string());
        }
    }

    /// The estimators and trackers, and the options they share.
    fn process_args(&self, a: &mut ArgList) {
        fn entries<A: Copy>(list: &[(String, A)], name: fn(A) -> &'static str) -> String {
            list.iter()
                .map(|(n, a)| format!("{n}={}", name(*a)))
                .collect::<Vec<_>>()
                .join(",")
        }
        if !self.estimators.is_empty() {
            a.push("--estimators", entries(&self.estimators, Algo::name));
        }
        if !self.trackers.is_empty() {
            a.push("--trackers", entries(&self.trackers, TrackAlgo::name));
        }
        if let Some(t) = self.tracker_threads {
            a.push("--tracker-threads", t.to_string());
        }
        if let Some(dt) = self.dt_s {
            a.push("--dt", dt.to_string());
        }
        if let Some(s) = self.meas_sigma_m {
            a.push("--meas-sigma", s.to_string());
        }
        if let Some(w) = self.wait {
            a.push("--wait", w.name().into());
        }
    }

    /// Where and how the processes run: their CPUs, the real-time priority, the deadline and
    /// the monitor's timeout.
    fn placement_args(&self, a: &mut ArgList) {
        for (flag, cpu) in [
            ("--cpu-emulator", self.cpu_emulator),
            ("--cpu-monitor", self.cpu_monitor),
            ("--cpu-estimators", self.cpu_estimators),
            ("--cpu-recorder", self.cpu_recorder),
        ] {
            if let Some(c) = cpu {
                a.push(flag, c.to_string());
            }
        }
        if let Some(p) = self.rt_priority {
            a.push("--rt-priority", p.to_string());
        }
        if let Some(d) = self.deadline_us {
            a.push("--deadline-us", d.to_string());
        }
        if let Some(t) = self.monitor_timeout_s {
            a.push("--monitor-timeout-s", t.to_string());
        }
    }

    /// What the run leaves: its directory, histogram, recording and Foxglove port, then the
    /// switches (no pinning, Foxglove, the dashboard).
    fn output_args(&self, a: &mut ArgList) {
        if let Some(o) = &self.out_dir {
            a.push("--out", path_arg(o));
        }
        if let Some(h) = &self.histogram {
            a.push("--histogram", path_arg(h));
        }
        if let Some(r) = &self.record {
            a.push("--record", path_arg(r));
        }
        if let Some(f) = self.record_format {
            a.push("--record-format", f.name());
        }
        if let Some(p) = self.foxglove_port {
            a.push("--foxglove-port", p.to_string());
        }
        if self.pin == Some(false) {
            a.0.push("--no-pin".into());
        }
        if self.foxglove {
            a.0.push("--foxglove".into());
        }
        if self.tui {
            a.0.push("--tui".into());
        }
    }
}

/// A command line being built by [`PipelineFile::to_args`].
#[derive(Default)]
struct ArgList(Vec<String>);

impl ArgList {
    /// Appends `flag` and its `value`.
    fn push(&mut self, flag: &str, value: String) {
        self.0.push(flag.to_string());
        self.0.push(value);
    }
}

/// A path as an argument.
fn path_arg(p: &Path) -> String {
    p.display().to_string()
}

/// The file being validated: its text (for locations) and path (for messages and relative
/// paths).
struct Cx<'a> {
    text: &'a str,
    path: &'a Path,
}

type Res<T> = Result<T, PipelineFileError>;

/// The processes a file asks for, and their options ([`Cx::processes`]).
struct Processes {
    estimators: Vec<(String, Algo)>,
    trackers: Vec<(String, TrackAlgo)>,
    dt_s: Option<f64>,
    meas_sigma_m: Option<f64>,
    wait: Option<WaitMode>,
    tracker_threads: Option<usize>,
}

impl Cx<'_> {
    fn placed(&self) -> TomlText<'_> {
        TomlText {
            text: self.text,
            path: self.path,
        }
    }

    fn error(
        &self,
        span: Range<usize>,
        key: &str,
        message: impl Into<String>,
    ) -> PipelineFileError {
        self.placed().error(span, key, message).into()
    }

    fn base(&self) -> PathBuf {
        match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    fn resolve(&self, p: &str) -> PathBuf {
        self.base().join(p)
    }

    fn range_f64(&self, v: &Spanned<f64>, key: &str, lo: f64, lo_open: bool, hi: f64) -> Res<f64> {
        let x = *v.get_ref();
        let above = if lo_open { x > lo } else { x >= lo };
        if x.is_finite() && above && x <= hi {
            Ok(x)
        } else {
            let open = if lo_open { "(" } else { "[" };
            Err(self.error(
                v.span(),
                key,
                format!("{x} is out of range {open}{lo}, {hi}]"),
            ))
        }
    }

    fn range_int(&self, v: &Spanned<i64>, key: &str, lo: i64, hi: i64) -> Res<i64> {
        let x = *v.get_ref();
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.error(v.span(), key, format!("{x} is out of range [{lo}, {hi}]")))
        }
    }

    fn cpu(&self, v: &Option<Spanned<i64>>, key: &str) -> Res<Option<usize>> {
        let Some(v) = v else { return Ok(None) };
        let n = std::thread::available_parallelism().map_or(1, |n| n.get());
        let max = i64::try_from(n).unwrap_or(i64::MAX) - 1;
        let x = *v.get_ref();
        if (0..=max).contains(&x) {
            Ok(usize::try_from(x).ok())
        } else {
            Err(self.error(
                v.span(),
                key,
                format!("CPU {x} does not exist on this machine (0..={max})"),
            ))
        }
    }

    fn name(&self, v: &Spanned<String>, key: &str) -> Res<String> {
        let s = v.get_ref();
        let ok_chars = s
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-'));
        let why = if s.is_empty() || s.len() > NAME_MAX {
            Some(format!("a name has 1..={NAME_MAX} bytes (got {})", s.len()))
        } else if !ok_chars {
            Some("a name may contain only letters, digits, '_', '.' and '-'".to_string())
        } else if s == "." || s.contains("..") {
            Some("a name must not be '.' or contain '..'".to_string())
        } else {
            None
        };
        match why {
            Some(why) => Err(self.error(v.span(), key, format!("'{s}': {why}"))),
            None => Ok(s.clone()),
        }
    }

    fn output_file(&self, v: &Spanned<String>, key: &str) -> Res<PathBuf> {
        let p = self.resolve(v.get_ref());
        if v.get_ref().is_empty() || p.is_dir() {
            return Err(self.error(v.span(), key, format!("'{}' is a directory", p.display())));
        }
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(self.error(
                v.span(),
                key,
                format!("directory '{}' does not exist", dir.display()),
            ));
        }
        Ok(p)
    }

    fn input_file(&self, v: &Spanned<String>, key: &str) -> Res<PathBuf> {
        let p = self.resolve(v.get_ref());
        if p.is_file() {
            Ok(p)
        } else {
            Err(self.error(
                v.span(),
                key,
                format!("'{}' is not an existing file", p.display()),
            ))
        }
    }

    /// `source.csv`: an existing measurement file whose rows all parse (read as the emulator
    /// reads it).
    fn csv(&self, v: &Spanned<String>) -> Res<PathBuf> {
        let key = "source.csv";
        let p = self.input_file(v, key)?;
        vehicle::radar_csv::read_radar_csv(&p)
            .map(|_| p)
            .map_err(|e| self.error(v.span(), key, e.to_string()))
    }

    fn scenario(&self, v: &Spanned<String>) -> Res<String> {
        let key = "source.scenario";
        let s = v.get_ref();
        let builtin = vehicle::scenario::ScenarioSet::builtin();
        let resolved = if builtin.get(s).is_ok() {
            s.clone()
        } else {
            let (file, pick) = match s.rsplit_once('#') {
                Some((f, n)) if !n.is_empty() => (f, Some(n)),
                _ => (s.as_str(), None),
            };
            let path = self.resolve(file);
            if !path.is_file() {
                return Err(self.error(
                    v.span(),
                    key,
                    format!(
                        "unknown scenario '{s}' (built-in: {}; or FILE or FILE#NAME)",
                        builtin.names().join(", ")
                    ),
                ));
            }
            let path = path.display().to_string();
            pick.map_or(path.clone(), |n| format!("{path}#{n}"))
        };
        vehicle::scenario::ScenarioSet::one_from_cli(&resolved)
            .map(|_| resolved)
            .map_err(|e| self.error(v.span(), key, e.to_string()))
    }

    fn scene(&self, v: &Spanned<String>) -> Res<String> {
        let s = v.get_ref();
        let scale_n = s
            .strip_prefix("scale-")
            .and_then(|n| n.parse::<u64>().ok())
            .is_some_and(|n| (1..=100_000).contains(&n));
        if s == "crossing" || s == "highway" || scale_n {
            return Ok(s.clone());
        }
        let p = self.resolve(s);
        if p.is_file() {
            Ok(p.display().to_string())
        } else {
            Err(self.error(
                v.span(),
                "source.scene",
                format!(
                    "unknown scene '{s}' (built-in: crossing, highway, scale-N with N = 1..100000; or a scenes-v1 FILE)"
                ),
            ))
        }
    }

    /// `[[estimator]]` or `[[tracker]]` entries: names valid and unique, algorithms known to
    /// `algo` (which says why one is not), a missing name the algorithm's `name`.
    fn entries<A: Copy>(
        &self,
        list: &[Spanned<RawEntry>],
        table: &str,
        algo: impl Fn(&str) -> Result<A, String>,
        name: fn(A) -> &'static str,
    ) -> Res<Vec<(String, A)>> {
        let mut out: Vec<(String, A)> = Vec::new();
        for (i, e) in list.iter().enumerate() {
            let e = e.get_ref();
            let algo_key = format!("{table}[{i}].algo");
            let a = algo(e.algo.get_ref())
                .map_err(|message| self.error(e.algo.span(), &algo_key, message))?;
            let name_key = format!("{table}[{i}].name");
            let (name, span) = match &e.name {
                Some(n) => (self.name(n, &name_key)?, n.span()),
                None => (name(a).to_string(), e.algo.span()),
            };
            if out.iter().any(|(n, _)| *n == name) {
                return Err(self.error(
                    span,
                    &name_key,
                    format!("the name '{name}' is given twice (names must be unique)"),
                ));
            }
            out.push((name, a));
        }
        Ok(out)
    }

    /// The whole file checked, stage by stage: the source, the radar, the processes (estimators
    /// or trackers and their options), then scheduling, the monitor and the outputs.
    fn validate(&self, raw: RawFile) -> Res<PipelineFile> {
        let (source, init, duration_s) = self.source(&raw)?;
        let scene = matches!(source, Source::Scene(_));
        let (rate_hz, noise, seed) = self.radar(&raw, scene)?;
        let procs = self.processes(&raw, scene)?;
        let mut file = PipelineFile {
            path: self.path.to_path_buf(),
            source,
            init,
            duration_s,
            rate_hz,
            noise,
            seed,
            estimators: procs.estimators,
            dt_s: procs.dt_s,
            meas_sigma_m: procs.meas_sigma_m,
            wait: procs.wait,
            trackers: procs.trackers,
            tracker_threads: procs.tracker_threads,
            cpu_emulator: None,
            cpu_monitor: None,
            cpu_estimators: None,
            cpu_recorder: None,
            pin: None,
            rt_priority: None,
            deadline_us: None,
            monitor_timeout_s: None,
            tui: false,
            out_dir: None,
            histogram: None,
            record: None,
            record_format: None,
            foxglove: false,
            foxglove_port: None,
        };
        self.scheduling(&raw, &mut file)?;
        self.monitor(&raw, &mut file)?;
        self.outputs(&raw, &mut file)?;
        Ok(file)
    }

    /// `[source]`: exactly one of scenario, scene, csv; its init and duration.
    fn source(&self, raw: &RawFile) -> Res<(Source, Option<[f64; 4]>, Option<f64>)> {
        let Some(source) = &raw.source else {
            return Err(self.error(
                0..0,
                "source",
                "a [source] table is needed (scenario, scene or csv)",
            ));
        };
        let src_span = source.span();
        let src = source.get_ref();
        let given: Vec<&str> = [
            ("scenario", src.scenario.is_some()),
            ("scene", src.scene.is_some()),
            ("csv", src.csv.is_some()),
        ]
        .iter()
        .filter(|(_, g)| *g)
        .map(|(k, _)| *k)
        .collect();
        if given.len() != 1 {
            let span = [&src.scenario, &src.scene, &src.csv]
                .into_iter()
                .flatten()
                .nth(1)
                .map_or(src_span, Spanned::span);
            return Err(self.error(
                span,
                "source",
                format!(
                    "give exactly one of scenario, scene, csv (got {})",
                    if given.is_empty() {
                        "none".to_string()
                    } else {
                        given.join(", ")
                    }
                ),
            ));
        }
        let source = if let Some(s) = &src.scenario {
            Source::Scenario(self.scenario(s)?)
        } else if let Some(s) = &src.scene {
            Source::Scene(self.scene(s)?)
        } else if let Some(c) = &src.csv {
            Source::Csv(self.csv(c)?)
        } else {
            unreachable!("exactly one source is given")
        };
        let scene = matches!(source, Source::Scene(_));
        let init = match &src.init {
            Some(v) => {
                if scene {
                    return Err(self.error(
                        v.span(),
                        "source.init",
                        "a scene has no initial state to give (its trackers start their own tracks)",
                    ));
                }
                let xs = v.get_ref();
                if xs.len() != 4 || xs.iter().any(|x| !(x.is_finite() && x.abs() <= 1e9)) {
                    return Err(self.error(
                        v.span(),
                        "source.init",
                        "must be [X_m, Y_m, V_mps, PSI_rad]: four finite numbers within +-1e9",
                    ));
                }
                Some([xs[0], xs[1], xs[2], xs[3]])
            }
            None => None,
        };
        if let (Source::Csv(_), None) = (&source, &init) {
            let span = src.csv.as_ref().map_or(src_span, Spanned::span);
            return Err(self.error(
                span,
                "source.init",
                "a csv source needs init = [X_m, Y_m, V_mps, PSI_rad] (a CSV has no initial state)",
            ));
        }
        let duration_s = src
            .duration_s
            .as_ref()
            .map(|d| self.range_f64(d, "source.duration_s", 0.0, true, MAX_DURATION_S))
            .transpose()?;

        Ok((source, init, duration_s))
    }

    /// `[radar]`: rate, noise and seed (a scene brings its own noise).
    fn radar(&self, raw: &RawFile, scene: bool) -> Res<(Option<f64>, Option<Noise>, Option<u64>)> {
        let (mut rate_hz, mut noise, mut seed) = (None, None, None);
        if let Some(radar) = &raw.radar {
            let r = radar.get_ref();
            if let Some(v) = &r.rate_hz {
                let (lo, hi) = if scene {
                    (MIN_SCENE_RATE_HZ, MAX_SCENE_RATE_HZ)
                } else {
                    (MIN_RATE_HZ, MAX_RATE_HZ)
                };
                rate_hz = Some(self.range_f64(v, "radar.rate_hz", lo, false, hi)?);
            }
            noise = match (&r.noise, &r.noise_sigma_m) {
                (Some(_), Some(s)) => {
                    return Err(self.error(
                        s.span(),
                        "radar.noise_sigma_m",
                        "give noise or noise_sigma_m, not both",
                    ))
                }
                (Some(n), None) => Some((n.span(), Noise::Preset(*n.get_ref()), "radar.noise")),
                (None, Some(s)) => Some((
                    s.span(),
                    Noise::SigmaM(self.range_f64(s, "radar.noise_sigma_m", 0.0, false, 100.0)?),
                    "radar.noise_sigma_m",
                )),
                (None, None) => None,
            }
            .map(|(span, n, key)| {
                if scene {
                    Err(self.error(
                        span,
                        key,
                        "a scene has its own radar noise (its sigma, P_D and clutter)",
                    ))
                } else {
                    Ok(n)
                }
            })
            .transpose()?;
            seed = r.seed.as_ref().map(|s| *s.get_ref());
        }

        Ok((rate_hz, noise, seed))
    }

    /// `[[estimator]]`, `[estimator_options]`, `[[tracker]]`, `[tracker_options]` (trackers on a
    /// scene only, estimators elsewhere).
    fn processes(&self, raw: &RawFile, scene: bool) -> Res<Processes> {
        if scene {
            if let Some(e) = raw.estimator.first() {
                return Err(self.error(
                    e.span(),
                    "estimator",
                    "a scene runs trackers ([[tracker]]), not estimators",
                ));
            }
            if let Some(o) = &raw.estimator_options {
                return Err(self.error(
                    o.span(),
                    "estimator_options",
                    "a scene runs trackers: use [tracker_options]",
                ));
            }
        } else {
            if let Some(t) = raw.tracker.first() {
                return Err(self.error(
                    t.span(),
                    "tracker",
                    "trackers run on a scene only (source.scene)",
                ));
            }
            if let Some(o) = &raw.tracker_options {
                return Err(self.error(
                    o.span(),
                    "tracker_options",
                    "trackers run on a scene only (source.scene)",
                ));
            }
        }
        let estimators = self.entries(
            &raw.estimator,
            "estimator",
            |a| a.parse::<Algo>().map_err(|e| e.to_string()),
            Algo::name,
        )?;
        let max = pipeline_ipc::services::MAX_ESTIMATORS;
        if estimators.len() > max {
            return Err(self.error(
                raw.estimator[max].span(),
                "estimator",
                format!("at most {max} estimators (got {})", estimators.len()),
            ));
        }
        let trackers = self.entries(&raw.tracker, "tracker", |a| a.parse(), TrackAlgo::name)?;
        let (mut dt_s, mut meas_sigma_m, mut wait, mut tracker_threads) = (None, None, None, None);
        if let Some(o) = &raw.estimator_options {
            let o = o.get_ref();
            if let Some(v) = &o.dt_s {
                dt_s = Some(self.range_f64(v, "estimator_options.dt_s", 1e-6, false, 1e-2)?);
            }
            if let Some(v) = &o.meas_sigma_m {
                meas_sigma_m =
                    Some(self.range_f64(v, "estimator_options.meas_sigma_m", 0.0, true, 100.0)?);
            }
            wait = o.wait.as_ref().map(|w| *w.get_ref());
        }
        if let Some(o) = &raw.tracker_options {
            let o = o.get_ref();
            if let Some(v) = &o.threads {
                let t = self.range_int(v, "tracker_options.threads", 1, 256)?;
                tracker_threads = usize::try_from(t).ok();
            }
            if let Some(w) = &o.wait {
                if *w.get_ref() == WaitMode::Spin {
                    return Err(self.error(
                        w.span(),
                        "tracker_options.wait",
                        "tracker-run waits with waitset or predictive",
                    ));
                }
                wait = Some(*w.get_ref());
            }
        }

        Ok(Processes {
            estimators,
            trackers,
            dt_s,
            meas_sigma_m,
            wait,
            tracker_threads,
        })
    }

    /// `[scheduling]`: CPUs, pinning, real-time priority.
    fn scheduling(&self, raw: &RawFile, file: &mut PipelineFile) -> Res<()> {
        if let Some(s) = &raw.scheduling {
            let s = s.get_ref();
            file.cpu_emulator = self.cpu(&s.cpu_emulator, "scheduling.cpu_emulator")?;
            file.cpu_monitor = self.cpu(&s.cpu_monitor, "scheduling.cpu_monitor")?;
            file.cpu_estimators = self.cpu(&s.cpu_estimators, "scheduling.cpu_estimators")?;
            file.cpu_recorder = self.cpu(&s.cpu_recorder, "scheduling.cpu_recorder")?;
            file.pin = s.pin.as_ref().map(|p| *p.get_ref());
            if let Some(p) = &s.rt_priority {
                let p = self.range_int(p, "scheduling.rt_priority", 1, 99)?;
                file.rt_priority = i32::try_from(p).ok();
            }
        }

        Ok(())
    }

    /// `[monitor]`: deadline, timeout, dashboard.
    fn monitor(&self, raw: &RawFile, file: &mut PipelineFile) -> Res<()> {
        if let Some(m) = &raw.monitor {
            let m = m.get_ref();
            if let Some(v) = &m.deadline_us {
                file.deadline_us =
                    Some(self.range_f64(v, "monitor.deadline_us", 0.0, true, 1e9)?);
            }
            if let Some(v) = &m.timeout_s {
                file.monitor_timeout_s =
                    Some(self.range_f64(v, "monitor.timeout_s", 0.0, true, MAX_DURATION_S)?);
            }
            file.tui = m.tui.as_ref().is_some_and(|t| *t.get_ref());
        }

        Ok(())
    }

    /// `[outputs]`: out_dir, histogram, record, the live view.
    fn outputs(&self, raw: &RawFile, file: &mut PipelineFile) -> Res<()> {
        if let Some(o) = &raw.outputs {
            let o = o.get_ref();
            if let Some(v) = &o.out_dir {
                let p = self.resolve(v.get_ref());
                if v.get_ref().is_empty() || (p.exists() && !p.is_dir()) {
                    return Err(self.error(
                        v.span(),
                        "outputs.out_dir",
                        format!("'{}' exists and is not a directory", p.display()),
                    ));
                }
                file.out_dir = Some(p);
            }
            if let Some(v) = &o.histogram {
                file.histogram = Some(self.output_file(v, "outputs.histogram")?);
            }
            if let Some(v) = &o.record {
                file.record = Some(self.output_file(v, "outputs.record")?);
            }
            if let Some(v) = &o.record_format {
                if file.record.is_none() {
                    return Err(self.error(
                        v.span(),
                        "outputs.record_format",
                        "needs outputs.record",
                    ));
                }
                file.record_format = Some(*v.get_ref());
            }
            file.foxglove = o.foxglove.as_ref().is_some_and(|f| *f.get_ref());
            if let Some(v) = &o.foxglove_port {
                let p = self.range_int(v, "outputs.foxglove_port", 1, 65_535)?;
                if !file.foxglove {
                    return Err(self.error(
                        v.span(),
                        "outputs.foxglove_port",
                        "needs foxglove = true",
                    ));
                }
                file.foxglove_port = u16::try_from(p).ok();
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../pipelines/paper.toml");
    /// Every example of launch/pipelines/.
    const EXAMPLES: [&str; 3] = [
        PAPER,
        include_str!("../../pipelines/realistic-radar.toml"),
        include_str!("../../pipelines/highway.toml"),
    ];

    #[test]
    fn every_example_is_valid() {
        for text in EXAMPLES {
            let f = parse(text, Path::new("launch/pipelines/x.toml"))
                .unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert!(!f.to_args().is_empty());
        }
    }

    fn err(text: &str) -> PipelineFileError {
        match parse(text, Path::new("/nowhere/p.toml")) {
            Ok(f) => panic!("accepted: {f:?}"),
            Err(e) => e,
        }
    }

    /// The error's (line, key) and that its text has the FILE:LINE:COLUMN: key: form.
    fn at(text: &str) -> (usize, String) {
        let e = err(text);
        let (line, column) = e.location().expect("located");
        let key = e.key().expect("key").to_string();
        let shown = e.to_string();
        assert!(
            shown.starts_with(&format!("/nowhere/p.toml:{line}:{column}: {key}: ")),
            "{shown}"
        );
        (line, key)
    }

    #[test]
    fn the_paper_example_is_the_default_run() {
        let f = parse(PAPER, Path::new("launch/pipelines/paper.toml")).expect("valid");
        assert_eq!(f.source, Source::Scenario("lane_change".into()));
        assert_eq!(
            f.estimators,
            vec![
                ("ycoo".to_string(), Algo::Ycoo),
                ("luenberger".to_string(), Algo::Luenberger)
            ]
        );
        assert_eq!(f.rate_hz, Some(1000.0));
        assert_eq!(f.noise, Some(Noise::Preset(NoisePreset::Paper)));
        let args = f.to_args();
        for pair in [
            ["--scenario", "lane_change"],
            ["--estimators", "ycoo=ycoo,luenberger=luenberger"],
            ["--rate-hz", "1000"],
            ["--noise", "paper"],
        ] {
            assert!(args.windows(2).any(|w| w == pair), "{pair:?} in {args:?}");
        }
    }

    #[test]
    fn a_syntax_error_names_its_line() {
        let (line, key) = at("[source]\nscenario = \"lane_change\"\nduration_s = = 3\n");
        assert_eq!((line, key.as_str()), (3, "(syntax)"));
    }

    #[test]
    fn an_unknown_key_names_its_line_and_key() {
        let (line, key) = at("[source]\nscenario = \"lane_change\"\n\n[radar]\nrate = 100\n");
        assert_eq!((line, key.as_str()), (5, "radar.rate"));
        let (line, key) = at("[source]\nscenario = \"lane_change\"\n[radr]\n");
        assert_eq!((line, key.as_str()), (3, "radr"));
        let (line, key) = at(
            "[source]\nscenario = \"lane_change\"\n[[estimator]]\nalgo = \"ekf\"\n\
             [[estimator]]\nalgo = \"imm\"\nnmae = \"x\"\n",
        );
        assert_eq!((line, key.as_str()), (7, "estimator[1].nmae"));
    }

    #[test]
    fn a_wrong_type_names_its_line_and_key() {
        let (line, key) = at("[source]\nscenario = \"lane_change\"\n[radar]\nrate_hz = \"fast\"\n");
        assert_eq!((line, key.as_str()), (4, "radar.rate_hz"));
        let (line, key) = at("[source]\nscenario = 3\n");
        assert_eq!((line, key.as_str()), (2, "source.scenario"));
        let (line, key) =
            at("[source]\nscenario = \"lane_change\"\n[outputs]\nfoxglove = \"yes\"\n");
        assert_eq!((line, key.as_str()), (4, "outputs.foxglove"));
        let (line, key) = at("[source]\nscenario = \"lane_change\"\n[radar]\nseed = -1\n");
        assert_eq!((line, key.as_str()), (4, "radar.seed"));
    }

    #[test]
    fn impossible_values_name_their_line_and_key() {
        let head = "[source]\nscenario = \"lane_change\"\n";
        for (body, line, key) in [
            ("[radar]\nrate_hz = 0\n", 4, "radar.rate_hz"),
            ("[radar]\nrate_hz = 10001\n", 4, "radar.rate_hz"),
            ("[radar]\nrate_hz = -5.0\n", 4, "radar.rate_hz"),
            ("[radar]\nrate_hz = nan\n", 4, "radar.rate_hz"),
            ("duration_s = -1\n", 3, "source.duration_s"),
            ("duration_s = 0\n", 3, "source.duration_s"),
            ("[[estimator]]\nalgo = \"kalman\"\n", 4, "estimator[0].algo"),
            (
                "[[estimator]]\nalgo = \"ekf\"\n[[estimator]]\nname = \"ekf\"\nalgo = \"imm\"\n",
                6,
                "estimator[1].name",
            ),
            (
                "[[estimator]]\nname = \"a b\"\nalgo = \"ekf\"\n",
                4,
                "estimator[0].name",
            ),
            (
                "[[estimator]]\nname = \"..\"\nalgo = \"ekf\"\n",
                4,
                "estimator[0].name",
            ),
            (
                "[[estimator]]\nname = \"abcdefghijklmnopqrstuvwxyz0123456\"\nalgo = \"ekf\"\n",
                4,
                "estimator[0].name",
            ),
            (
                "[scheduling]\ncpu_monitor = 100000\n",
                4,
                "scheduling.cpu_monitor",
            ),
            (
                "[scheduling]\ncpu_estimators = -1\n",
                4,
                "scheduling.cpu_estimators",
            ),
            (
                "[scheduling]\nrt_priority = 0\n",
                4,
                "scheduling.rt_priority",
            ),
            (
                "[scheduling]\nrt_priority = 100\n",
                4,
                "scheduling.rt_priority",
            ),
            (
                "[outputs]\nfoxglove = true\nfoxglove_port = 0\n",
                5,
                "outputs.foxglove_port",
            ),
            (
                "[outputs]\nfoxglove_port = 8765\n",
                4,
                "outputs.foxglove_port",
            ),
            (
                "[outputs]\nrecord = \"/no/such/dir/run.mcap\"\n",
                4,
                "outputs.record",
            ),
            (
                "[estimator_options]\ndt_s = 1.0\n",
                4,
                "estimator_options.dt_s",
            ),
            ("[radar]\nnoise = \"loud\"\n", 4, "radar.noise"),
            (
                "[outputs]\nrecord = \"bag\"\nrecord_format = \"zip\"\n",
                5,
                "outputs.record_format",
            ),
            (
                "[outputs]\nrecord_format = \"rosbag2\"\n",
                4,
                "outputs.record_format",
            ),
            (
                "[radar]\nnoise = \"paper\"\nnoise_sigma_m = 0.1\n",
                5,
                "radar.noise_sigma_m",
            ),
            ("[[tracker]]\nalgo = \"imm\"\n", 3, "tracker"),
        ] {
            let text = format!("{head}{body}");
            let (l, k) = at(&text);
            assert_eq!((l, k.as_str()), (line, key), "{text}");
        }
    }

    #[test]
    fn a_recording_format_is_handed_to_the_launcher() {
        let dir = tempfile::tempdir().expect("tempdir");
        let text = "[source]\nscenario = \"lane_change\"\n[outputs]\nrecord = \"bag\"\n\
                    record_format = \"rosbag2\"\n";
        let f = parse(text, &dir.path().join("p.toml")).expect("valid");
        assert_eq!(f.record_format, Some(RecordFormat::Rosbag2));
        let args = f.to_args();
        let at = args
            .iter()
            .position(|a| a == "--record-format")
            .expect("the flag");
        assert_eq!(args[at + 1], "rosbag2");
        assert_eq!(RecordFormat::Mcap.name(), "mcap");
    }

    #[test]
    fn sources_are_exactly_one_and_checked() {
        assert_eq!(at("[radar]\nrate_hz = 10\n").1, "source");
        let (line, key) = at("[source]\nscenario = \"lane_change\"\nscene = \"highway\"\n");
        assert_eq!((line, key.as_str()), (3, "source"));
        let (line, key) = at("[source]\nscenario = \"no_such_scenario\"\n");
        assert_eq!((line, key.as_str()), (2, "source.scenario"));
        let (line, key) = at("[source]\ncsv = \"missing.csv\"\ninit = [0, 0, 1, 0]\n");
        assert_eq!((line, key.as_str()), (2, "source.csv"));
        let (line, key) = at("[source]\nscene = \"highway\"\n[radar]\nrate_hz = 2000\n");
        assert_eq!((line, key.as_str()), (4, "radar.rate_hz"));
        let (line, key) = at("[source]\nscene = \"highway\"\n[[estimator]]\nalgo = \"ekf\"\n");
        assert_eq!((line, key.as_str()), (3, "estimator"));
        let (line, key) = at("[source]\nscene = \"highway\"\n[[tracker]]\nalgo = \"ycoo\"\n");
        assert_eq!((line, key.as_str()), (4, "tracker[0].algo"));
        let (line, key) = at("[source]\nscenario = \"lane_change\"\ninit = [1, 2]\n");
        assert_eq!((line, key.as_str()), (3, "source.init"));
    }

    #[test]
    fn csv_sources_and_relative_paths_resolve_against_the_file() {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(
            dir.path().join("m.csv"),
            "t,x_meas,y_meas\n0,0,0\n0.01,0.1,0\n",
        )
        .expect("csv");
        std::fs::create_dir(dir.path().join("rec")).expect("rec dir");
        let file = dir.path().join("p.toml");
        let text = "[source]\ncsv = \"m.csv\"\ninit = [0, 0, 10, 0.5]\n\
                    [outputs]\nrecord = \"rec/run.mcap\"\nfoxglove = true\nfoxglove_port = 9000\n";
        let f = parse(text, &file).expect("valid");
        assert_eq!(f.source, Source::Csv(dir.path().join("m.csv")));
        assert_eq!(f.record, Some(dir.path().join("rec/run.mcap")));
        let args = f.to_args();
        assert!(args.windows(2).any(|w| w == ["--init", "0,0,10,0.5"]));
        assert!(args.iter().any(|a| a == "--foxglove"));
        // Without init, a CSV source is refused.
        let e = parse("[source]\ncsv = \"m.csv\"\n", &file).expect_err("no init");
        assert_eq!(e.key(), Some("source.init"));
    }

    #[test]
    fn the_monitor_tui_key_becomes_the_tui_flag() {
        let head = "[source]\nscenario = \"lane_change\"\n[monitor]\n";
        let f = parse(&format!("{head}tui = true\n"), Path::new("/p.toml")).expect("valid");
        assert!(f.tui);
        assert!(f.to_args().iter().any(|a| a == "--tui"));
        let f = parse(&format!("{head}tui = false\n"), Path::new("/p.toml")).expect("valid");
        assert!(!f.to_args().iter().any(|a| a == "--tui"));
        let (line, key) = at(&format!("{head}tui = \"yes\"\n"));
        assert_eq!((line, key.as_str()), (4, "monitor.tui"));
        let (line, key) = at(&format!("{head}dashboard = true\n"));
        assert_eq!((line, key.as_str()), (4, "monitor.dashboard"));
    }

    #[test]
    fn expand_config_puts_the_file_where_the_flag_stands() {
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("p.toml");
        std::fs::write(
            &file,
            "[source]\nscenario = \"lane_change\"\nduration_s = 3\n",
        )
        .expect("file");
        let argv: Vec<OsString> = ["pl", "--seed", "4", "--config"]
            .into_iter()
            .map(OsString::from)
            .chain([file.clone().into_os_string()])
            .chain(["--duration", "1", "--", "--config", "x"].map(OsString::from))
            .collect();
        let out: Vec<String> = expand_config(argv)
            .expect("expanded")
            .into_iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        let file = file.display().to_string();
        let want = [
            "pl",
            "--seed",
            "4",
            "--config",
            &file,
            "--scenario",
            "lane_change",
            "--duration",
            "3",
            "--duration",
            "1",
            "--",
            "--config",
            "x",
        ];
        assert_eq!(out, want);
        assert!(matches!(
            expand_config(["pl", "--config"].map(OsString::from)),
            Err(PipelineFileError::MissingPath)
        ));
        let e = expand_config(["pl", "--config=/no/such.toml"].map(OsString::from))
            .expect_err("missing file");
        assert!(matches!(e, PipelineFileError::Read { .. }), "{e}");
    }

    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        /// Characters TOML text is made of, more often than not.
        fn toml_char() -> impl Strategy<Value = char> {
            prop_oneof![
                3 => prop::sample::select(
                    "[]=\"'#.,-_ \n\t{}0123456789eE+abcdefghijklmnopqrstuvwxyz".chars().collect::<Vec<_>>()
                ),
                1 => any::<char>(),
            ]
        }

        #[derive(Debug, Clone)]
        enum Edit {
            Insert(usize, String),
            Delete(usize, usize),
            DuplicateLine(usize),
            SwapLines(usize, usize),
        }

        fn edit() -> impl Strategy<Value = Edit> {
            prop_oneof![
                (any::<usize>(), prop::collection::vec(toml_char(), 1..12))
                    .prop_map(|(i, cs)| Edit::Insert(i, cs.into_iter().collect())),
                (any::<usize>(), 1usize..20).prop_map(|(i, n)| Edit::Delete(i, n)),
                any::<usize>().prop_map(Edit::DuplicateLine),
                (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::SwapLines(a, b)),
            ]
        }

        fn apply(text: &str, e: &Edit) -> String {
            let chars: Vec<char> = text.chars().collect();
            match e {
                Edit::Insert(i, s) => {
                    let i = i % (chars.len() + 1);
                    let mut out: String = chars[..i].iter().collect();
                    out.push_str(s);
                    out.extend(&chars[i..]);
                    out
                }
                Edit::Delete(i, n) => {
                    let i = i % (chars.len() + 1);
                    let end = (i + n).min(chars.len());
                    chars[..i].iter().chain(&chars[end..]).collect()
                }
                Edit::DuplicateLine(i) | Edit::SwapLines(i, _) => {
                    let mut lines: Vec<&str> = text.lines().collect();
                    if lines.is_empty() {
                        return text.to_string();
                    }
                    let a = i % lines.len();
                    if let Edit::SwapLines(_, j) = e {
                        let b = j % lines.len();
                        lines.swap(a, b);
                    } else {
                        lines.insert(a, lines[a]);
                    }
                    lines.join("\n")
                }
            }
        }

        /// Parses or gives a located error within the text.
        fn check(text: &str) -> Result<(), TestCaseError> {
            match parse(text, Path::new("/nowhere/p.toml")) {
                Ok(_) => Ok(()),
                Err(e) => {
                    let (line, column) = e
                        .location()
                        .ok_or_else(|| TestCaseError::fail(format!("unlocated: {e}")))?;
                    let lines = text.lines().count().max(1) + 1;
                    prop_assert!(line >= 1 && line <= lines, "{e} (of {lines} lines)");
                    prop_assert!(column >= 1, "{e}");
                    prop_assert!(e.key().is_some_and(|k| !k.is_empty()), "{e}");
                    prop_assert!(e.to_string().starts_with("/nowhere/p.toml:"), "{e}");
                    Ok(())
                }
            }
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(512))]

            #[test]
            fn mutated_examples_parse_or_give_a_located_error(
                example in prop::sample::select(EXAMPLES.to_vec()),
                edits in prop::collection::vec(edit(), 1..6)
            ) {
                let mut text = example.to_string();
                for e in &edits {
                    text = apply(&text, e);
                }
                check(&text)?;
            }

            #[test]
            fn random_text_parses_or_gives_a_located_error(
                cs in prop::collection::vec(toml_char(), 0..200)
            ) {
                let text: String = cs.into_iter().collect();
                check(&text)?;
            }
        }
    }
}
