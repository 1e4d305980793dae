//! `pipeline-launch`: one run of the real-time pipeline (what `launch/run.sh` and
//! `bench/peers/live.sh` exec after their argument checks), started and stopped by
//! [`pipeline_ops::launcher`]: stale clean-up, monitor, estimators, extra peer, emulator waiting
//! for all of them; then the monitor's end, SIGTERM to the estimators, clean-up of the run's
//! iceoryx2 resources (also on failure or SIGINT/SIGTERM).
//!
//! Outputs in `--out` (default `out/pipeline/<run-id>`): report.json, samples.csv, summary.txt
//! (the monitor's), emulator.json, and per process `LABEL.log` + `LABEL.stdout`; with
//! `--record`, plot.png (the recording drawn as `recorder-export plot` draws it), and with
//! `--record DIR --record-format rosbag2` recording.mcap (the recorder's) and the ROS 2 bag DIR
//! written from it (`recorder::rosbag`). The monitor's summary is printed on stdout; everything
//! else is logged on stderr (`RUST_LOG`).
//!
//! Multi-target (`--scene S`): the emulator publishes the scene's scans at its radar rate and
//! `--trackers` (`tracker-run`, `--tracker-threads` each) track them, told the scene's radar
//! (rate, sigma, P_D, clutter per scan); no estimators run. The monitor adds `scans.csv`.
//!
//! The dashboard (`--tui`, or `tui = true` in the pipeline file's `[monitor]`): the monitor runs
//! `--tui` on this program's terminal (stdin, stdout and stderr inherited; every other process
//! logs to its files) and prints its summary there when the dashboard closes; this program's own
//! log lines go to `launcher.log` meanwhile and come back to the terminal once every process has
//! ended. `q` (or Ctrl-C) on the dashboard before the end of the emulator's feed stops the run
//! like SIGINT: the monitor writes its report, the emulator, estimators and recorder get SIGTERM,
//! the run's resources are removed, exit 1. Without a terminal on stdout `--tui` is refused
//! (exit 2): run without it to log the monitor to files.
//!
//! Every flag is checked before anything is created or started (clap's value parsers and
//! `checks`; a pipeline file's keys by pipeline_ops::pipeline_file): a bad one exits 2 with a
//! message naming it. `--check-only` stops there: it checks the flags and the input files and
//! exits 0 without creating or starting anything (the terminal of `--tui` is not checked).
//!
//! Exit codes: 0 every process ended cleanly and every radar seq has an estimate from every
//! estimator; 1 otherwise (also a run stopped by SIGINT/SIGTERM or by `q`); 2 bad arguments or
//! a bad input file (pipeline file, scenario, measurement CSV, scene: each is read before the
//! out directory is created or any process starts, and the error names its file and line).

// The flags' doc comments are their help text, where `<run-id>` is a placeholder, not HTML.
#![allow(rustdoc::invalid_html_tags)]

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use cli_support::exit::BadInput;
// How the estimators (and trackers) wait: the flag values of `estimator-run --wait`.
use pipeline_ipc::wait::WaitMode as Wait;
use pipeline_ipc::RunId;
use pipeline_ops::launcher::{
    estimator_start, install_stop_signals, recording_counts, services_left, Cpus, EstimatorSpec,
    Outcome, PeerSpec, Pipeline, PipelineSpec, RecorderSpec, TrackerSpec, EMULATOR, MONITOR,
    MONITOR_INCOMPLETE, PLOT_FILE, RECORDER,
};
use pipeline_ops::pipeline_file::{
    RecordFormat, MAX_DURATION_S, MAX_RATE_HZ, MAX_SCENE_RATE_HZ, MIN_RATE_HZ, MIN_SCENE_RATE_HZ,
};
use pipeline_ops::LaunchError;

mod checks;
use checks::f64_in;

/// The emulator's noise presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Noise {
    /// The paper's white noise, q = 1e-9 m^2 s (per-sample variance q / Ts).
    Paper,
    /// Exact positions.
    None,
}

/// Runs the pipeline once (monitor, estimators, emulator) and prints the monitor's summary.
///
/// A flag given twice takes its last value (`args_override_self`): that is how the flags after
/// `--config FILE` override the file (pipeline_ops::pipeline_file).
///
/// Every flag is checked before anything is created or started; a bad one exits 2.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "pipeline-launch",
    version,
    about,
    args_override_self = true,
    allow_negative_numbers = true
)]
struct Args {
    /// Check the flags and the input files (scenario, CSV, scene, pipeline file), then exit 0
    /// without creating or starting anything (the terminal of --tui is not checked).
    #[arg(long)]
    check_only: bool,
    /// A pipeline file (pipeline.toml: source, radar, estimators or trackers, scheduling,
    /// outputs); its settings stand where this flag stands: later flags override them.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Run id namespacing every service (1-32 of [A-Za-z0-9_-]); default run-UNIXTIME-PID.
    #[arg(long, value_parser = checks::run_id)]
    run_id: Option<String>,
    /// Output directory (created; not an existing file); default out/pipeline/<run-id>.
    #[arg(long, value_parser = checks::out_dir)]
    out: Option<PathBuf>,
    /// Directory of monitor, estimator-run and sensor-emulator; default: this program's.
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// A built-in scenario name, or FILE or FILE#NAME.
    #[arg(long, default_value = "lane_change")]
    scenario: String,
    /// Comma-separated ALGO or NAME=ALGO (ALGO: ycoo, ycoo-robust, luenberger, ekf, imm), at
    /// most 16; NAME 1-31 bytes of [A-Za-z0-9_.-] (no '..'), unique.
    #[arg(long, value_delimiter = ',', default_value = "ycoo,luenberger", value_parser = parse_estimator, action = clap::ArgAction::Set)]
    estimators: Vec<EstimatorSpec>,
    /// Seconds of the run, > 0 and <= 86400; default: the scenario's duration.
    #[arg(long, value_parser = f64_in(0.0, true, MAX_DURATION_S))]
    duration: Option<f64>,
    /// Radar rate of the emulator (and the nominal rate of monitor and estimators), 1..10000.
    #[arg(long, default_value_t = 1000.0, value_parser = f64_in(MIN_RATE_HZ, false, MAX_RATE_HZ))]
    rate_hz: f64,
    /// The emulator's noise preset (when no --noise-std).
    #[arg(long, value_enum, overrides_with = "noise_std")]
    noise: Option<Noise>,
    /// Per-sample noise sigma in metres, 0..100, instead of a preset (the later of the two
    /// wins).
    #[arg(long, overrides_with = "noise", value_parser = f64_in(0.0, false, 100.0))]
    noise_std: Option<f64>,
    /// Seed of the emulator's noise, 0..2^63-1.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(..=i64::MAX.unsigned_abs()))]
    seed: u64,
    /// How the estimators wait for radar samples.
    #[arg(long, value_enum, default_value_t = Wait::Waitset)]
    wait: Wait,
    /// Internal step of the estimators in seconds, 1e-6..1e-2.
    #[arg(long, default_value_t = 1e-4, value_parser = f64_in(1e-6, false, 1e-2))]
    dt: f64,
    /// Measurement sigma the estimators assume, in metres (default: estimator-run's).
    #[arg(long)]
    meas_sigma: Option<f64>,
    /// CPU of the emulator (every CPU index: 0..nproc-1).
    #[arg(long, default_value_t = 0, value_parser = checks::cpu)]
    cpu_emulator: usize,
    /// CPU of the monitor.
    #[arg(long, default_value_t = 0, value_parser = checks::cpu)]
    cpu_monitor: usize,
    /// CPU of the estimators; default 1 (or the highest CPU on a smaller machine).
    #[arg(long, value_parser = checks::cpu)]
    cpu_estimators: Option<usize>,
    /// CPU of the recorder (--record, --foxglove); default: the monitor's.
    #[arg(long, value_parser = checks::cpu)]
    cpu_recorder: Option<usize>,
    /// Pin nothing (ignores the --cpu-* flags).
    #[arg(long, overrides_with = "pin")]
    no_pin: bool,
    /// Pin as the --cpu-* flags say (the default; undoes an earlier --no-pin, e.g. a pipeline
    /// file's `pin = false`).
    #[arg(long, overrides_with = "no_pin")]
    pin: bool,
    /// SCHED_FIFO priority 1..99 of the emulator, the estimators and the monitor's ingest
    /// thread (needs root, CAP_SYS_NICE or an rtprio limit; else each process warns).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
    /// Replay this measurement CSV instead of the scenario (needs --init).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Initial state X,Y,V,PSI_RAD of the estimators instead of the scenario's.
    #[arg(long, value_parser = checks::init)]
    init: Option<String>,
    /// Passed to the monitor: a cyclictest-style latency histogram (radar publish -> estimate
    /// publish) in FILE and one HdrHistogram `.hgrm` per estimator beside it. Its directory
    /// must exist.
    #[arg(long, value_parser = checks::output_file)]
    histogram: Option<PathBuf>,
    /// Passed to the monitor: its deadline radar publish -> estimate publish in microseconds
    /// (default: the radar period).
    #[arg(long)]
    deadline_us: Option<f64>,
    /// Record the run as MCAP into this file (the `recorder`, counted as a subscriber; the file
    /// appears whole at the end). Its directory must exist. With --record-format rosbag2: the
    /// ROS 2 bag directory to create.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// What --record writes: the recorder's MCAP file, or a ROS 2 bag directory.
    #[arg(long, value_enum, default_value_t = RecordFormat::Mcap)]
    record_format: RecordFormat,
    /// Serve the run live to Foxglove (the `recorder`'s WebSocket on 127.0.0.1).
    #[arg(long, overrides_with = "no_foxglove")]
    foxglove: bool,
    /// No live Foxglove view (undoes an earlier --foxglove, e.g. a pipeline file's
    /// `foxglove = true`; its port is then ignored).
    #[arg(long, overrides_with = "foxglove")]
    no_foxglove: bool,
    /// With --foxglove: the port of the live view, 1..65535 [default: 8765].
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    foxglove_port: Option<u16>,
    /// Multi-target: publish the scans of this scene (a built-in: crossing, highway,
    /// intersection, stop-and-go, scale-N with N = 100..10000, or 1..100000 with
    /// --scene-rate-hz; or a scenes-v1 file) and run --trackers instead of the estimators.
    #[arg(long, conflicts_with_all = ["csv", "init", "peer"])]
    scene: Option<String>,
    /// With --scene: the radar rate instead of the scene's, 0.001..1000 Hz (scale-N is
    /// generated at it).
    #[arg(long, value_parser = f64_in(MIN_SCENE_RATE_HZ, false, MAX_SCENE_RATE_HZ))]
    scene_rate_hz: Option<f64>,
    /// With --scene: comma-separated ALGO or NAME=ALGO of the trackers (traffic-imm, ekf, imm,
    /// ycoo-robust); --tracker-algo is the same flag.
    #[arg(long, visible_alias = "tracker-algo", value_delimiter = ',', default_value = "traffic-imm", value_parser = parse_tracker, action = clap::ArgAction::Set)]
    trackers: Vec<TrackerSpec>,
    /// With --scene: the trackers' association (gnn, jpda, mht, pmbm; `tracker-run
    /// --association`); default: tracker-run's.
    #[arg(long)]
    tracker_association: Option<multi_target::Association>,
    /// With --scene: run each tracker as K shards (`tracker-run --shard I/K`), each owning one of
    /// K vertical stripes of the scene's x range; the monitor judges their union. 1..16.
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=16))]
    tracker_shards: usize,
    /// With --scene: threads of each tracker (prediction, gating, update), 1..256.
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=256))]
    tracker_threads: usize,
    /// The monitor's dashboard (`monitor --tui`) on this terminal instead of monitor.log; `q`
    /// stops the run. Needs a terminal on stdout.
    #[arg(long, overrides_with = "no_tui")]
    tui: bool,
    /// No dashboard: the monitor logs to monitor.log (undoes an earlier --tui, e.g. a pipeline
    /// file's `tui = true`).
    #[arg(long, overrides_with = "tui")]
    no_tui: bool,
    /// Seconds the monitor may take to end by itself after the emulator ended.
    #[arg(long, default_value_t = 30.0)]
    monitor_timeout_s: f64,
    /// Name on the wire of the extra peer process given after `--`.
    #[arg(long, requires = "peer")]
    peer_name: Option<String>,
    /// An extra estimator process speaking the wire ABI: PROGRAM ARGS... (after `--`).
    #[arg(last = true, requires = "peer_name")]
    peer: Vec<String>,
}

fn parse_estimator(entry: &str) -> Result<EstimatorSpec, LaunchError> {
    EstimatorSpec::parse(entry)
}

fn parse_tracker(entry: &str) -> Result<TrackerSpec, LaunchError> {
    TrackerSpec::parse(entry)
}

/// The scene's radar as `tracker-run` is told it: the scene loaded as the emulator loads it
/// ([`traffic::builtin::builtin_or_file`]).
fn scene_radar(scene: &str, rate_hz: Option<f64>) -> anyhow::Result<traffic::Radar> {
    use traffic::SceneError;
    match traffic::builtin::builtin_or_file(scene, rate_hz) {
        Ok(s) => Ok(s.radar),
        Err(e @ SceneError::UnknownScene { .. }) => {
            Err(BadInput(format!("--scene {scene}: {e}")).into())
        }
        Err(e @ SceneError::RateOverride { .. }) => Err(BadInput(e.to_string()).into()),
        // A scale-N scene generated at --scene-rate-hz with an N it cannot take.
        Err(e) if scene.starts_with("scale-") => {
            Err(BadInput(format!("--scene {scene} (scale-N): {e}")).into())
        }
        Err(e) => Err(e.into()),
    }
}

/// `--scene`: trackers instead of estimators, the scene's radar for the trackers, the monitor
/// and the emulator.
fn scene_spec(args: &Args, scene: &str, spec: &mut PipelineSpec) -> anyhow::Result<()> {
    let radar = scene_radar(scene, args.scene_rate_hz)?;
    if args.wait == Wait::Spin {
        return Err(
            BadInput("--wait spin: tracker-run waits with waitset or predictive".into()).into(),
        );
    }
    if !(1..=256).contains(&args.tracker_threads) {
        return Err(BadInput(format!(
            "--tracker-threads {} must be 1..=256",
            args.tracker_threads
        ))
        .into());
    }
    spec.estimators.clear();
    spec.estimator_args.clear();
    spec.trackers = sharded_trackers(&args.trackers, args.tracker_shards, &radar.fov);
    spec.rate_hz = Some(radar.rate_hz);
    spec.tracker_args = vec![
        "--meas-sigma-m".into(),
        radar.sigma_x_m.max(radar.sigma_y_m).to_string(),
        "--p-detect".into(),
        radar.p_detect.to_string(),
        "--clutter-per-scan".into(),
        radar.clutter_per_scan.to_string(),
        "--threads".into(),
        args.tracker_threads.to_string(),
        "--wait".into(),
        args.wait.name().to_string(),
    ];
    if let Some(a) = args.tracker_association {
        spec.tracker_args
            .extend(["--association".into(), a.name().to_string()]);
    }
    spec.emulator_args = vec![
        "--scene".into(),
        scene.to_string(),
        "--seed".into(),
        args.seed.to_string(),
    ];
    if let Some(r) = args.scene_rate_hz {
        spec.emulator_args
            .extend(["--scene-rate-hz".into(), r.to_string()]);
    }
    if let Some(d) = args.duration {
        spec.emulator_args
            .extend(["--duration".into(), d.to_string()]);
    }
    if let Some(recorder) = spec.recorder.as_mut() {
        recorder.args.extend(radar_fov_args(&radar.fov));
    }
    Ok(())
}

/// The trackers, each as `shards` processes over the x range of the field of view's outline
/// (unchanged for one shard).
fn sharded_trackers(
    trackers: &[TrackerSpec],
    shards: usize,
    fov: &traffic::fov::FieldOfView,
) -> Vec<TrackerSpec> {
    if shards <= 1 {
        return trackers.to_vec();
    }
    let xs = fov.outline(FOV_ARC_POINTS).into_iter().map(|(x, _)| x);
    let x_range = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    trackers
        .iter()
        .flat_map(|t| t.shards(shards, x_range))
        .collect()
}

/// Points on each arc of a sector's outline in the recorder's scene.
const FOV_ARC_POINTS: usize = 33;

/// The recorder's `--radar-fov` for the field of view `fov` (its outline, to draw in the scene).
fn radar_fov_args(fov: &traffic::fov::FieldOfView) -> [String; 2] {
    let xy: Vec<String> = fov
        .outline(FOV_ARC_POINTS)
        .into_iter()
        .flat_map(|(x, y)| [x.to_string(), y.to_string()])
        .collect();
    ["--radar-fov".into(), xy.join(",")]
}

fn main() -> ExitCode {
    // `run` says whether every process ended cleanly with every estimate (exit 0, else 1).
    cli_support::process::main("pipeline-launch", &is_input_error, run)
}

/// The input errors of the libraries (exit code 2).
fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
    cause
        .downcast_ref::<LaunchError>()
        .is_some_and(LaunchError::is_bad_input)
        || pipeline_ipc::IpcError::is_input_error(cause)
        // A scene the user named (a file or a built-in name) that cannot be loaded.
        || cause.is::<traffic::SceneError>()
}

/// `args` again with the pipeline file of `--config` expanded where the flag stands
/// (pipeline_ops::pipeline_file); `args` itself without `--config`. A bad file is bad input
/// (exit 2) before anything is created.
fn with_config(args: Args) -> anyhow::Result<Args> {
    if args.config.is_none() {
        return Ok(args);
    }
    let argv = pipeline_ops::pipeline_file::expand_config(std::env::args_os())
        .map_err(LaunchError::from)?;
    Ok(Args::parse_from(argv))
}

/// The run's summary line of the recording: where it is and what it holds (`no_scans`: a
/// multi-target run, whose scans the recorder does not subscribe to).
fn print_recording(file: &std::path::Path) {
    match recording_counts(file) {
        Ok(counts) => {
            let total: u64 = counts.values().sum();
            let count = |topic: &str| counts.get(topic).copied().unwrap_or(0);
            let under = |prefix: &str| -> u64 {
                counts
                    .iter()
                    .filter(|(t, _)| t.starts_with(prefix))
                    .map(|(_, n)| n)
                    .sum()
            };
            let scans = count("/scan");
            let what = if scans > 0 {
                format!("/scan {scans}, /tracks/* {}", under("/tracks/"))
            } else {
                format!(
                    "/radar {}, /estimate/* {}",
                    count("/radar"),
                    under("/estimate/")
                )
            };
            println!("recording: {} ({total} messages: {what})", file.display());
        }
        Err(e) => println!("recording: {} (not readable: {e})", file.display()),
    }
}

/// Draws the recording as `plot.png` in the run's output directory (`recorder-export plot`'s
/// figure); a failure is a warning, the run's outcome stays.
fn plot_recording(file: &std::path::Path, out: &std::path::Path) {
    let png = out.join(PLOT_FILE);
    match recorder::plot::plot_file(file, &png) {
        Ok(p) => println!(
            "plot: {} ({} curves in the plane)",
            png.display(),
            p.figure.plane.len()
        ),
        Err(e) => tracing::warn!("no {}: {e}", png.display()),
    }
}

/// `--record FILE`, absolute: not a directory, in an existing directory, not `-` (the run's
/// summary reads the recording back, so it cannot be standard output).
fn recording_path(path: &std::path::Path) -> anyhow::Result<PathBuf> {
    if path.as_os_str() == "-" {
        return Err(BadInput(
            "--record -: a recording needs a file (the run's summary reads it back)".into(),
        )
        .into());
    }
    let abs = std::path::absolute(path)
        .map_err(|e| BadInput(format!("--record {}: {e}", path.display())))?;
    let dir = abs.parent().unwrap_or(std::path::Path::new("/"));
    if abs.is_dir() || !dir.is_dir() {
        return Err(BadInput(format!(
            "--record {}: must be a file in an existing directory",
            path.display()
        ))
        .into());
    }
    Ok(abs)
}

/// The recorder's MCAP file in the output directory of a run recorded as a ROS 2 bag.
const BAG_RECORDING: &str = "recording.mcap";

/// With `--record-format rosbag2`: the bag directory `--record` names, absolute (it must not
/// exist; its directory must).
fn bag_target(args: &Args) -> anyhow::Result<Option<PathBuf>> {
    let (RecordFormat::Rosbag2, Some(path)) = (args.record_format, &args.record) else {
        return Ok(None);
    };
    let abs = std::path::absolute(path)
        .map_err(|e| BadInput(format!("--record {}: {e}", path.display())))?;
    let dir = abs.parent().unwrap_or(std::path::Path::new("/"));
    if abs.exists() || !dir.is_dir() {
        return Err(BadInput(format!(
            "--record {} --record-format rosbag2: must be a new directory in an existing one",
            path.display()
        ))
        .into());
    }
    Ok(Some(abs))
}

/// Writes the recording `file` as the ROS 2 bag `bag`; false (and the reason logged) if it
/// could not.
fn write_bag(file: &std::path::Path, bag: &std::path::Path) -> bool {
    match recorder::rosbag::write_bag(file, bag) {
        Ok(b) => {
            let total: u64 = b.topics.values().map(|(_, n)| n).sum();
            println!("rosbag2: {} ({total} messages)", bag.display());
            true
        }
        Err(e) => {
            tracing::error!("no ROS 2 bag {}: {e}", bag.display());
            false
        }
    }
}

/// The spec of `args`: run.sh's command lines, and its defaults.
fn spec_of(args: &Args) -> anyhow::Result<PipelineSpec> {
    let run = RunId::new(&run_id_of(args))?;
    check_flags(args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/pipeline").join(run.as_str()));
    let record = match bag_target(args)? {
        Some(_) => Some(
            std::path::absolute(out.join(BAG_RECORDING))
                .with_context(|| format!("--out {}", out.display()))?,
        ),
        None => args.record.as_deref().map(recording_path).transpose()?,
    };
    let bin_dir = match &args.bin_dir {
        Some(b) => b.clone(),
        None => std::env::current_exe()
            .context("locating this executable")?
            .parent()
            .context("executable without a directory")?
            .to_path_buf(),
    };
    let mut spec = PipelineSpec::new(run, out, bin_dir);
    spec.estimators = args.estimators.clone();
    spec.rate_hz = Some(args.rate_hz);
    spec.rt_priority = args.rt_priority;
    spec.tui = args.tui;
    spec.timeouts.monitor = Duration::from_secs_f64(args.monitor_timeout_s);
    if !args.no_pin {
        let highest = std::thread::available_parallelism().map_or(0, |n| n.get() - 1);
        spec.cpus = Cpus {
            emulator: Some(args.cpu_emulator),
            monitor: Some(args.cpu_monitor),
            estimators: Some(args.cpu_estimators.unwrap_or(highest.min(1))),
        };
    }
    set_estimator_args(args, &mut spec);
    if let Some(h) = &args.histogram {
        spec.monitor_args
            .extend(["--histogram".into(), h.display().to_string()]);
    }
    if let Some(d) = args.deadline_us {
        spec.monitor_args
            .extend(["--deadline-us".into(), d.to_string()]);
    }
    if let Some(recorder) = recorder_of(args, &spec.bin_dir, record)? {
        spec.recorder = Some(recorder);
    }
    spec.emulator_args = emulator_args(args);
    if let (Some(name), Some((program, rest))) = (&args.peer_name, args.peer.split_first()) {
        spec.peers.push(PeerSpec {
            name: name.clone(),
            program: PathBuf::from(program),
            args: rest.to_vec(),
            expected: true,
        });
    }
    if let Some(scene) = &args.scene {
        scene_spec(args, scene, &mut spec)?;
    }
    Ok(spec)
}

/// `--run-id`, else `run-<unix seconds>-<pid>`.
fn run_id_of(args: &Args) -> String {
    match &args.run_id {
        Some(r) => r.clone(),
        None => {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            format!("run-{secs}-{}", std::process::id())
        }
    }
}

/// Refuses, as bad input, flags that cannot run as given: a timeout or deadline that is not
/// positive, a flag without the one it needs, `--tui` without a terminal (names given twice and
/// the input files: [`checks::check_args`], before this).
fn check_flags(args: &Args) -> anyhow::Result<()> {
    if !(args.monitor_timeout_s.is_finite() && args.monitor_timeout_s > 0.0) {
        return Err(BadInput("--monitor-timeout-s must be positive".into()).into());
    }
    if args.record_format == RecordFormat::Rosbag2 && args.record.is_none() {
        return Err(BadInput("--record-format rosbag2 needs --record DIR".into()).into());
    }
    // Checked here, not by clap's `requires`, so that a pipeline file can give the other half.
    if args.csv.is_some() && args.init.is_none() {
        return Err(BadInput(
            "--csv needs --init X,Y,V,PSI_RAD (a CSV has no initial state)".into(),
        )
        .into());
    }
    if args.tracker_shards > 1 && args.scene.is_none() {
        return Err(BadInput("--tracker-shards needs --scene".into()).into());
    }
    if args.scene_rate_hz.is_some() && args.scene.is_none() {
        return Err(BadInput("--scene-rate-hz needs --scene".into()).into());
    }
    if args.foxglove_port.is_some() && !args.foxglove && !args.no_foxglove {
        return Err(BadInput("--foxglove-port needs --foxglove".into()).into());
    }
    if args.tui && !std::io::stdout().is_terminal() {
        return Err(BadInput(
            "--tui needs a terminal on stdout (the monitor's dashboard draws there); without one, run without --tui (the monitor logs to monitor.log)".into(),
        )
        .into());
    }
    if let Some(d) = args.deadline_us.filter(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(BadInput(format!("--deadline-us {d} must be positive")).into());
    }
    Ok(())
}

/// Every estimator starts from `--init` or the scenario's initial state; all of them share
/// `--dt`, `--wait` and `--meas-sigma`.
fn set_estimator_args(args: &Args, spec: &mut PipelineSpec) {
    let start = match &args.init {
        Some(init) => ["--init".to_string(), init.clone()],
        None => ["--scenario".to_string(), args.scenario.clone()],
    };
    for e in &mut spec.estimators {
        e.args.splice(0..0, estimator_start(e.algo, &start));
    }
    spec.estimator_args = vec![
        "--dt".into(),
        args.dt.to_string(),
        "--wait".into(),
        args.wait.name().to_string(),
    ];
    if let Some(sigma) = args.meas_sigma {
        spec.estimator_args
            .extend(["--meas-sigma".into(), sigma.to_string()]);
    }
}

/// The recorder of `--record` (the absolute path `record`) or `--foxglove`, if either is given;
/// an error if `bin_dir` has no recorder.
fn recorder_of(
    args: &Args,
    bin_dir: &std::path::Path,
    record: Option<PathBuf>,
) -> anyhow::Result<Option<RecorderSpec>> {
    if record.is_none() && !args.foxglove {
        return Ok(None);
    }
    let recorder = bin_dir.join("recorder");
    if !recorder.is_file() {
        anyhow::bail!(
            "--record/--foxglove need {} (cargo build --release -p recorder)",
            recorder.display()
        );
    }
    Ok(Some(RecorderSpec {
        output: record,
        foxglove_port: args.foxglove.then_some(args.foxglove_port.unwrap_or(8765)),
        cpu: args.cpu_recorder.filter(|_| !args.no_pin),
        args: Vec::new(),
    }))
}

/// The emulator's source: `--csv`, else the scenario with its noise and seed; then `--duration`.
fn emulator_args(args: &Args) -> Vec<String> {
    let mut emulator_args = match &args.csv {
        Some(csv) => vec!["--csv".into(), csv.display().to_string()],
        None => {
            let noise = match (args.noise, args.noise_std) {
                (_, Some(sigma)) => ["--noise-std".to_string(), sigma.to_string()],
                (Some(Noise::None), None) => ["--noise".into(), "none".into()],
                (Some(Noise::Paper) | None, None) => ["--noise".into(), "paper".into()],
            };
            let mut a = vec!["--scenario".to_string(), args.scenario.clone()];
            a.extend(noise);
            a.extend(["--seed".into(), args.seed.to_string()]);
            a
        }
    };
    if let Some(d) = args.duration {
        emulator_args.extend(["--duration".into(), d.to_string()]);
    }
    emulator_args
}

/// Logs why the run failed, with the log of every process that did not end well (the monitor's
/// not when it only found the run incomplete, nor under the dashboard, which showed it).
fn report_failures(outcome: &Outcome, pipeline: &Pipeline, tui: bool) {
    for why in outcome.failures() {
        tracing::error!("{why}");
    }
    for (label, status) in &outcome.estimators {
        if !status.success() {
            tracing::error!("{label}'s log:\n{}", pipeline.log(label));
        }
    }
    if !tui
        && outcome
            .monitor
            .is_some_and(|s| !s.success() && s.code() != Some(MONITOR_INCOMPLETE))
    {
        tracing::error!("monitor's log:\n{}", pipeline.log(MONITOR));
    }
    if outcome.emulator.is_some_and(|s| !s.success()) {
        tracing::error!("emulator's log:\n{}", pipeline.log(EMULATOR));
    }
    if outcome.recorder.is_some_and(|s| !s.success()) {
        tracing::error!("recorder's log:\n{}", pipeline.log(RECORDER));
    }
}

/// The recording's counts, and after a clean recording its figure in `out` and, if asked, its
/// ROS 2 bag; false when the bag could not be written.
fn finish_recording(
    file: &Path,
    out: &Path,
    recorder: Option<std::process::ExitStatus>,
    bag: Option<&Path>,
) -> bool {
    print_recording(file);
    if !recorder.is_some_and(|s| s.success()) {
        return true;
    }
    plot_recording(file, out);
    bag.is_none_or(|bag| write_bag(file, bag))
}

fn run(args: Args) -> anyhow::Result<bool> {
    let args = with_config(args)?;
    checks::check_args(&args)?;
    if args.check_only {
        // The terminal is the run's, not the check's (launch/tui-demo.sh checks its flags
        // before it opens the pane the dashboard draws on).
        let mut checked = args.clone();
        checked.tui = false;
        spec_of(&checked)?;
        tracing::info!("--check-only: the flags and input files are valid; nothing was started");
        return Ok(true);
    }
    let spec = spec_of(&args)?;
    let bag = bag_target(&args)?;
    let mut bag_ok = true;
    install_stop_signals();
    pipeline_ipc::housekeeping::quiet_iceoryx_logs();
    let feed = match (&args.scene, &args.csv) {
        (Some(scene), _) => format!("scene {scene}"),
        (None, Some(csv)) => format!("csv {}", csv.display()),
        (None, None) => format!("scenario {}", args.scenario),
    };
    let names: Vec<String> = spec
        .estimators
        .iter()
        .map(|e| format!("{}={}", e.name, e.algo.name()))
        .chain(spec.peers.iter().map(|p| p.name.clone()))
        .chain(
            spec.trackers
                .iter()
                .map(|t| format!("tracker {}={}", t.name, t.algo.name())),
        )
        .collect();
    tracing::info!(
        "run '{}', {feed}, estimators {}, wait {}, output {}",
        spec.run_id,
        names.join(","),
        args.wait.name(),
        spec.out_dir.display()
    );
    if let Some(port) = spec.recorder.as_ref().and_then(|r| r.foxglove_port) {
        tracing::info!(
            "live view on ws://127.0.0.1:{port} (Foxglove: Open connection -> Foxglove WebSocket)"
        );
    }
    let run = spec.run_id.clone();
    let out = spec.out_dir.clone();
    let tui = spec.tui;
    let mut pipeline = Pipeline::start(spec)?;
    let outcome = pipeline.finish();
    // On the terminal the monitor printed its summary itself (also in summary.txt).
    let monitor_stdout = out.join(format!("{MONITOR}.stdout"));
    if let (false, Ok(summary)) = (tui, std::fs::read_to_string(&monitor_stdout)) {
        print!("{summary}");
    }
    report_failures(&outcome, &pipeline, tui);
    if let Some(file) = pipeline
        .spec()
        .recorder
        .as_ref()
        .and_then(|r| r.output.clone())
    {
        bag_ok = finish_recording(&file, &out, outcome.recorder, bag.as_deref());
    }
    drop(pipeline); // stops whatever still runs and removes the run's resources
    let left = services_left(&run);
    if !left.is_empty() {
        tracing::warn!("services left behind: {}", left.join(" "));
    }
    tracing::info!(
        "report {}, samples {}, logs {}/*.log",
        out.join("report.json").display(),
        out.join("samples.csv").display(),
        out.display()
    );
    Ok(outcome.ok() && bag_ok)
}

#[cfg(test)]
mod record_format_tests {
    use super::*;

    fn args(extra: &[&str]) -> Args {
        let mut argv = vec!["pipeline-launch"];
        argv.extend_from_slice(extra);
        Args::parse_from(argv)
    }

    #[test]
    fn the_recorder_is_told_the_scenes_field_of_view() {
        let fov = traffic::fov::FieldOfView::rectangle_from_origin(100.0, 40.5);
        assert_eq!(
            radar_fov_args(&fov),
            ["--radar-fov", "0,0,100,0,100,40.5,0,40.5"]
        );
    }

    #[test]
    fn a_bag_is_a_new_directory_in_an_existing_one() {
        let dir = tempfile::tempdir().unwrap();
        let new = dir.path().join("bag");
        let new_arg = new.display().to_string();
        let a = args(&["--record", &new_arg, "--record-format", "rosbag2"]);
        assert_eq!(bag_target(&a).unwrap(), Some(new.clone()));
        assert_eq!(bag_target(&args(&["--record", &new_arg])).unwrap(), None);
        let existing = dir.path().display().to_string();
        let e = bag_target(&args(&[
            "--record",
            &existing,
            "--record-format",
            "rosbag2",
        ]))
        .unwrap_err()
        .to_string();
        assert!(e.contains("--record") && e.contains("new directory"), "{e}");
        let nowhere = dir.path().join("no/such/bag").display().to_string();
        assert!(bag_target(&args(&["--record", &nowhere, "--record-format", "rosbag2"])).is_err());
        let e = check_flags(&args(&["--record-format", "rosbag2"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("--record-format rosbag2 needs --record"), "{e}");
    }
}
