//! `pipeline-launch`: one run of the real-time pipeline (what `launch/run.sh` and
//! `bench/peers/live.sh` exec after their argument checks), started and stopped by
//! [`pipeline_ops::launcher`]: stale clean-up, monitor, estimators, extra peer, emulator waiting
//! for all of them; then the monitor's end, SIGTERM to the estimators, clean-up of the run's
//! iceoryx2 resources (also on failure or SIGINT/SIGTERM).
//!
//! Outputs in `--out` (default `out/pipeline/<run-id>`): report.json, samples.csv, summary.txt
//! (the monitor's), emulator.json, and per process `LABEL.log` + `LABEL.stdout`. The monitor's
//! summary is printed on stdout; everything else is logged on stderr (`RUST_LOG`).
//!
//! Multi-target (`--scene S`): the emulator publishes the scene's scans at its radar rate and
//! `--trackers` (`tracker-run`, `--tracker-threads` each) track them, told the scene's radar
//! (rate, sigma, P_D, clutter per scan); no estimators run. The monitor adds `scans.csv`.
//!
//! Exit codes: 0 every process ended cleanly and every radar seq has an estimate from every
//! estimator; 1 otherwise; 2 bad arguments.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use cli_support::exit::{exit_code_for, BadInput};
use pipeline_ipc::RunId;
use pipeline_ops::launcher::{
    install_stop_signals, services_left, Cpus, EstimatorSpec, PeerSpec, Pipeline, PipelineSpec,
    TrackerSpec, EMULATOR, MONITOR, MONITOR_INCOMPLETE,
};
use pipeline_ops::LaunchError;

/// The emulator's noise presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Noise {
    /// The paper's white noise, q = 1e-9 m^2 s (per-sample variance q / Ts).
    Paper,
    /// Exact positions.
    None,
}

/// How the estimators wait for radar samples (`estimator-run --wait`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Wait {
    /// Sleep in an iceoryx2 WaitSet.
    Waitset,
    /// Busy-poll (a whole core each).
    Spin,
    /// Sleep to a learned margin before the next sample, poll a learned window, then the WaitSet.
    Predictive,
}

impl Wait {
    fn name(self) -> &'static str {
        match self {
            Wait::Waitset => "waitset",
            Wait::Spin => "spin",
            Wait::Predictive => "predictive",
        }
    }
}

/// Runs the pipeline once (monitor, estimators, emulator) and prints the monitor's summary.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Run id namespacing every service (1-32 of [A-Za-z0-9_-]); default run-UNIXTIME-PID.
    #[arg(long)]
    run_id: Option<String>,
    /// Output directory (created); default out/pipeline/<run-id>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Directory of monitor, estimator-run and sensor-emulator; default: this program's.
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// A built-in scenario name, or FILE or FILE#NAME.
    #[arg(long, default_value = "lane_change")]
    scenario: String,
    /// Comma-separated ALGO or NAME=ALGO (ALGO: ycoo, ycoo-robust, luenberger, ekf, imm).
    #[arg(long, value_delimiter = ',', default_value = "ycoo,luenberger", value_parser = parse_estimator)]
    estimators: Vec<EstimatorSpec>,
    /// Seconds of the run; default: the scenario's duration.
    #[arg(long)]
    duration: Option<f64>,
    /// Radar rate of the emulator (and the nominal rate of monitor and estimators).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// The emulator's noise preset (when no --noise-std).
    #[arg(long, value_enum, conflicts_with = "noise_std")]
    noise: Option<Noise>,
    /// Per-sample noise sigma in metres instead of a preset.
    #[arg(long)]
    noise_std: Option<f64>,
    /// Seed of the emulator's noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// How the estimators wait for radar samples.
    #[arg(long, value_enum, default_value_t = Wait::Waitset)]
    wait: Wait,
    /// Internal step of the estimators in seconds.
    #[arg(long, default_value_t = 1e-4)]
    dt: f64,
    /// Measurement sigma the estimators assume, in metres (default: estimator-run's).
    #[arg(long)]
    meas_sigma: Option<f64>,
    /// CPU of the emulator.
    #[arg(long, default_value_t = 0)]
    cpu_emulator: usize,
    /// CPU of the monitor.
    #[arg(long, default_value_t = 0)]
    cpu_monitor: usize,
    /// CPU of the estimators; default 1 (or the highest CPU on a smaller machine).
    #[arg(long)]
    cpu_estimators: Option<usize>,
    /// Pin nothing (ignores the --cpu-* flags).
    #[arg(long)]
    no_pin: bool,
    /// SCHED_FIFO priority of the emulator, the estimators and the monitor's ingest thread.
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Replay this measurement CSV instead of the scenario (needs --init).
    #[arg(long, requires = "init")]
    csv: Option<PathBuf>,
    /// Initial state X,Y,V,PSI_RAD of the estimators instead of the scenario's.
    #[arg(long)]
    init: Option<String>,
    /// Passed to the monitor: a cyclictest-style latency histogram (radar publish -> estimate
    /// publish) in FILE and one HdrHistogram `.hgrm` per estimator beside it.
    #[arg(long)]
    histogram: Option<PathBuf>,
    /// Multi-target: publish the scans of this scene (built-in crossing, highway, scale-N, or a
    /// scenes-v1 file) and run --trackers instead of the estimators.
    #[arg(long, conflicts_with_all = ["csv", "init", "peer"])]
    scene: Option<String>,
    /// With --scene: the radar rate instead of the scene's (scale-N is generated at it).
    #[arg(long, requires = "scene")]
    scene_rate_hz: Option<f64>,
    /// With --scene: comma-separated ALGO or NAME=ALGO of the trackers (ekf, imm, ycoo-robust).
    #[arg(long, value_delimiter = ',', default_value = "ekf", value_parser = parse_tracker)]
    trackers: Vec<TrackerSpec>,
    /// With --scene: threads of each tracker (prediction, gating, update).
    #[arg(long, default_value_t = 1)]
    tracker_threads: usize,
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

/// The scene's radar as `tracker-run` is told it (the emulator loads the scene the same way:
/// a built-in name, else a file; `scale-N` at `rate_hz` is generated at that rate).
fn scene_radar(scene: &str, rate_hz: Option<f64>) -> anyhow::Result<traffic::Radar> {
    let scale_n = scene
        .strip_prefix("scale-")
        .and_then(|n| n.parse::<usize>().ok());
    let mut radar = match (scale_n, rate_hz) {
        (Some(n), Some(r)) => traffic::builtin::scale_scene(n, r, 0)?.radar,
        _ => match traffic::builtin::builtin(scene) {
            Ok(s) => s.radar,
            Err(traffic::SceneError::UnknownScene { .. })
                if std::path::Path::new(scene).exists() =>
            {
                traffic::scene_json::load(scene)?.radar
            }
            Err(e) => return Err(BadInput(format!("--scene {scene}: {e}")).into()),
        },
    };
    if let Some(r) = rate_hz {
        if !(r.is_finite() && r > 0.0 && r <= traffic::scene::MAX_RATE_HZ) {
            return Err(BadInput(format!("--scene-rate-hz {r} must be in (0, 1000]")).into());
        }
        radar.rate_hz = r;
    }
    Ok(radar)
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
    let names: Vec<&str> = args.trackers.iter().map(|t| t.name.as_str()).collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(
                BadInput(format!("tracker name '{n}' is given twice (use NAME=ALGO)")).into(),
            );
        }
    }
    spec.estimators.clear();
    spec.estimator_args.clear();
    spec.trackers = args.trackers.clone();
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
    Ok(())
}

fn main() -> ExitCode {
    if let Some(code) =
        cli_support::docs::generate_if_asked(<Args as clap::CommandFactory>::command())
    {
        return code;
    }
    let args = Args::parse();
    cli_support::logging::init("pipeline-launch");
    match run(args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => exit_code_for("pipeline-launch", &e, &|c| {
            c.downcast_ref::<LaunchError>()
                .is_some_and(LaunchError::is_bad_input)
                || c.downcast_ref::<pipeline_ipc::IpcError>()
                    .is_some_and(pipeline_ipc::IpcError::is_bad_input)
        }),
    }
}

/// The spec of `args`: run.sh's command lines, and its defaults.
fn spec_of(args: &Args) -> anyhow::Result<PipelineSpec> {
    let run_id = match &args.run_id {
        Some(r) => r.clone(),
        None => {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            format!("run-{secs}-{}", std::process::id())
        }
    };
    let run = RunId::new(&run_id)?;
    let mut names: Vec<&str> = args.estimators.iter().map(|e| e.name.as_str()).collect();
    names.extend(args.peer_name.as_deref());
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(BadInput(format!(
                "estimator name '{n}' is given twice (use NAME=ALGO)"
            ))
            .into());
        }
    }
    if !(args.monitor_timeout_s.is_finite() && args.monitor_timeout_s > 0.0) {
        return Err(BadInput("--monitor-timeout-s must be positive".into()).into());
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/pipeline").join(run.as_str()));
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
    spec.timeouts.monitor = Duration::from_secs_f64(args.monitor_timeout_s);
    if !args.no_pin {
        let highest = std::thread::available_parallelism().map_or(0, |n| n.get() - 1);
        spec.cpus = Cpus {
            emulator: Some(args.cpu_emulator),
            monitor: Some(args.cpu_monitor),
            estimators: Some(args.cpu_estimators.unwrap_or(highest.min(1))),
        };
    }
    let start = match &args.init {
        Some(init) => ["--init".to_string(), init.clone()],
        None => ["--scenario".to_string(), args.scenario.clone()],
    };
    spec.estimator_args = start.to_vec();
    spec.estimator_args.extend([
        "--dt".into(),
        args.dt.to_string(),
        "--wait".into(),
        args.wait.name().to_string(),
    ]);
    if let Some(h) = &args.histogram {
        spec.monitor_args
            .extend(["--histogram".into(), h.display().to_string()]);
    }
    if let Some(sigma) = args.meas_sigma {
        spec.estimator_args
            .extend(["--meas-sigma".into(), sigma.to_string()]);
    }
    spec.emulator_args = match &args.csv {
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
        spec.emulator_args
            .extend(["--duration".into(), d.to_string()]);
    }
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

fn run(args: Args) -> anyhow::Result<bool> {
    let spec = spec_of(&args)?;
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
    let run = spec.run_id.clone();
    let out = spec.out_dir.clone();
    let mut pipeline = Pipeline::start(spec)?;
    let outcome = pipeline.finish();
    let monitor_stdout = out.join(format!("{MONITOR}.stdout"));
    if let Ok(summary) = std::fs::read_to_string(&monitor_stdout) {
        print!("{summary}");
    }
    for why in outcome.failures() {
        tracing::error!("{why}");
    }
    for (label, status) in &outcome.estimators {
        if !status.success() {
            tracing::error!("{label}'s log:\n{}", pipeline.log(label));
        }
    }
    if outcome
        .monitor
        .is_some_and(|s| !s.success() && s.code() != Some(MONITOR_INCOMPLETE))
    {
        tracing::error!("monitor's log:\n{}", pipeline.log(MONITOR));
    }
    if outcome.emulator.is_some_and(|s| !s.success()) {
        tracing::error!("emulator's log:\n{}", pipeline.log(EMULATOR));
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
    Ok(outcome.ok())
}
