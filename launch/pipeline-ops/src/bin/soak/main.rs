//! `soak`: the supervisor of a long pipeline run with planned estimator swaps, injected crashes
//! and injected bad samples (driven by `launch/soak.sh`).
//!
//! One logical estimator slot (`--slot`, default `primary`) is served by a sequence of processes
//! (generations). Every `--swap-every` seconds a planned swap is made before break: the next
//! algorithm of `--estimators` starts with `--seed-from-slot` (seeded from the last estimate the
//! running process published, warmed on the radar samples it buffered), announces readiness
//! through its ready file, and only then the old process gets SIGTERM. Crashes are SIGKILLs at
//! the `--crash-*-at` times: the supervisor removes the dead node's iceoryx2 resources
//! (`housekeeping::remove_stale`) and restarts the process: an estimator re-acquires
//! (`--acquire`, with an algorithm that can), the monitor writes the next report segment, the
//! emulator resumes at the seq the run has reached (`--start-seq`) after `--emulator-outage-s`.
//!
//! At the end the monitor's report segments are merged ([`verdict`]): every gap of the slot and
//! every radar seq the monitor did not receive is explained by a crash or an injected fault, or
//! counted as unexplained. Exit codes: 0 no unexplained loss and no memory growth above
//! `--rss-growth-limit-kib`; 3 the soak found a loss or a growth; 1 failure; 2 bad arguments.
//!
//! The steps, one function each: [`plan`] (crash times, the bad-sample schedule of
//! [`inject_schedule`], the swap times), [`Soak::start`], then [`Soak::supervise`] runs the plan
//! ([`Soak::swap`], [`Soak::crash_estimator`], [`Soak::crash_monitor`],
//! [`Soak::crash_emulator`], each crash followed by its restart), [`Soak::stop`], [`collect`].
//! Processes are started, stopped and cleaned up through `pipeline_ops::launcher`, with the
//! command lines of its [`PipelineSpec`].

mod procs;
mod verdict;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Parser, ValueEnum};
use cli_support::atomic_file::write_atomic;
use cli_support::exit::{exit_code_for, BadInput};
use estimator_core::estimate::Algo;
use pipeline_ipc::housekeeping::quiet_iceoryx_logs;
use pipeline_ipc::RunId;
use pipeline_ops::launcher::{
    clean_run, estimator_start, install_stop_signals, stop_requested, EstimatorSpec, PipelineSpec,
    RunCleanup,
};
use procs::Instance;
use verdict::{Event, EventKind};

/// The emulator's noise presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Noise {
    /// The paper's white noise, q = 1e-9 m^2 s.
    Paper,
    /// Exact positions.
    None,
}

#[derive(Parser, Debug, Clone)]
#[command(
    name = "soak",
    version,
    about = "Long pipeline run with swaps, crashes and bad samples"
)]
pub struct Args {
    /// Run id namespacing every service (1-32 of [A-Za-z0-9_-]).
    #[arg(long)]
    run_id: String,
    /// Output directory (created): soak.json, report segments, logs.
    #[arg(long)]
    out: PathBuf,
    /// Length of the soak in minutes.
    #[arg(long, default_value_t = 2.0)]
    minutes: f64,
    /// Seconds between planned swaps (0: none).
    #[arg(long, default_value_t = 30.0)]
    swap_every: f64,
    /// Algorithms the slot alternates through at each swap (the first one starts the run).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ekf,ycoo")]
    estimators: Vec<Algo>,
    /// Name of the logical estimator slot on the wire.
    #[arg(long, default_value = "primary")]
    slot: String,
    /// A built-in scenario name, or FILE or FILE#NAME (looped past its end).
    #[arg(long, default_value = "lane_change")]
    scenario: String,
    /// The emulator's noise preset.
    #[arg(long, value_enum, default_value_t = Noise::Paper)]
    noise: Noise,
    /// Seed of the noise and of the random bad-sample schedule.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Radar rate.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Seconds (from the start) at which the estimator is SIGKILLed; default: 37 % of the run.
    #[arg(long, value_delimiter = ',')]
    crash_estimator_at: Option<Vec<f64>>,
    /// Likewise the monitor; default: 57 % of the run.
    #[arg(long, value_delimiter = ',')]
    crash_monitor_at: Option<Vec<f64>>,
    /// Likewise the emulator; default: 77 % of the run.
    #[arg(long, value_delimiter = ',')]
    crash_emulator_at: Option<Vec<f64>>,
    /// No crashes at all (overrides the defaults).
    #[arg(long)]
    no_crashes: bool,
    /// How long the emulator stays dead before its restart.
    #[arg(long, default_value_t = 1.0)]
    emulator_outage_s: f64,
    /// Bad samples injected at seeded random times (kinds in turn: nan, inf, outlier, dup,
    /// reorder, backwards), plus one 0.2 s silence; 0 for none.
    #[arg(long, default_value_t = 12)]
    faults: usize,
    /// An explicit `--inject` schedule for the emulator instead of the random one.
    #[arg(long)]
    inject: Option<String>,
    /// Warm-up of a swapped-in estimator before it announces readiness.
    #[arg(long, default_value_t = 0.2)]
    warmup_s: f64,
    /// Exit 3 if any process instance's RSS grew more than this (see `procs::rss_growth_kib`).
    #[arg(long, default_value_t = 4096)]
    rss_growth_limit_kib: i64,
    /// Write the soak summary JSON here (also written to OUT/soak.json).
    #[arg(long)]
    json: Option<PathBuf>,
    /// SCHED_FIFO priority for the emulator, the estimators and the monitor's ingest thread
    /// (passed as their `--rt-priority`; a refusal is their warning).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Inject stalls: SIGSTOP, then SIGCONT after 50..MS ms (seeded), of the emulator, the
    /// estimator and the monitor in turn; MS is 50 to the absorbed stall
    /// (pipeline_ipc::services::ABSORBED_STALL_MS, 1000), within which nothing may be lost.
    #[arg(long)]
    stall_ms: Option<u64>,
    /// How many stalls `--stall-ms` injects, spread over the run (default 3: one per process).
    #[arg(long, default_value_t = 3, requires = "stall_ms")]
    stalls: usize,
    /// Directory of the pipeline binaries (default: this executable's directory).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    if let Some(code) =
        cli_support::docs::generate_if_asked(<Args as clap::CommandFactory>::command())
    {
        return code;
    }
    let args = Args::parse();
    cli_support::logging::init("soak");
    match run(args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(3),
        Err(e) => exit_code_for("soak", &e, &|c| {
            c.downcast_ref::<pipeline_ops::LaunchError>()
                .is_some_and(pipeline_ops::LaunchError::is_bad_input)
        }),
    }
}

fn run(args: Args) -> anyhow::Result<bool> {
    install_stop_signals();
    quiet_iceoryx_logs();
    let plan = plan(&args)?;
    let mut soak = Soak::new(args, &plan)?;
    soak.start()?;
    soak.supervise(&plan)?;
    soak.stop();
    collect(&soak)
}

/// Algorithms that can start from measurements alone (crash restarts use the first of these in
/// `--estimators`, else ekf). The paper's YCOO and the Luenberger observer need the exact state.
const ACQUIRING: [Algo; 3] = [Algo::YcooRobust, Algo::Ekf, Algo::Imm];

/// What the soak will do, decided before anything starts.
struct Plan {
    run: RunId,
    bin: PathBuf,
    duration_s: f64,
    /// The emulator's `--inject` schedule (empty: none).
    inject_spec: String,
    /// (seconds after the emulator's first start, what), in time order.
    schedule: Vec<(f64, EventKind)>,
    /// Crashes of the emulator (each adds an outage to the run).
    emulator_crashes: usize,
}

impl Plan {
    /// The supervisor gives up this long after the emulator's first start.
    fn hard_end_s(&self, outage_s: f64) -> f64 {
        self.duration_s + outage_s * self.emulator_crashes as f64 + 30.0
    }
}

/// Step 1: checks the arguments and plans crashes, swaps and bad samples.
fn plan(args: &Args) -> anyhow::Result<Plan> {
    let run = RunId::new(&args.run_id).map_err(|e| BadInput(e.to_string()))?;
    if !(args.minutes.is_finite() && args.minutes > 0.0) {
        return Err(BadInput(format!("--minutes {} must be positive", args.minutes)).into());
    }
    if args.estimators.is_empty() {
        return Err(BadInput("--estimators needs at least one algorithm".into()).into());
    }
    // The scenario the emulator will play, read as it reads it (launch/soak.sh passes it on
    // unchecked).
    pipeline_ops::launcher::check_source(&args.scenario, None)
        .map_err(|e| BadInput(format!("--scenario {}: {e}", args.scenario)))?;
    let bin = match &args.bin_dir {
        Some(b) => b.clone(),
        None => std::env::current_exe()?
            .parent()
            .context("executable without a directory")?
            .to_path_buf(),
    };
    let duration_s = args.minutes * 60.0;
    let crash_times = |given: &Option<Vec<f64>>, fraction: f64| match given {
        Some(t) => t.clone(),
        None if args.no_crashes => vec![],
        None => vec![duration_s * fraction],
    };
    let crash_est = crash_times(&args.crash_estimator_at, 0.37);
    let crash_mon = crash_times(&args.crash_monitor_at, 0.57);
    let crash_emu = crash_times(&args.crash_emulator_at, 0.77);
    let mut schedule: Vec<(f64, EventKind)> = Vec::new();
    if args.swap_every > 0.0 {
        let mut t = args.swap_every;
        while t < duration_s - 3.0 {
            schedule.push((t, EventKind::Swap));
            t += args.swap_every;
        }
    }
    schedule.extend(crash_est.iter().map(|&t| (t, EventKind::CrashEstimator)));
    schedule.extend(crash_mon.iter().map(|&t| (t, EventKind::CrashMonitor)));
    schedule.extend(crash_emu.iter().map(|&t| (t, EventKind::CrashEmulator)));
    if let Some(ms) = args.stall_ms {
        let limit = pipeline_ipc::services::ABSORBED_STALL_MS as u64;
        if !(50..=limit).contains(&ms) {
            return Err(BadInput(format!("--stall-ms {ms} must be 50 to {limit}")).into());
        }
        if args.stalls == 0 || args.stalls > 1000 {
            return Err(BadInput(format!("--stalls {} must be 1 to 1000", args.stalls)).into());
        }
        // Evenly between 10 % and 90 % of the run, 0.25 s after any other event's slot.
        for k in 0..args.stalls {
            let t = duration_s * (0.1 + 0.8 * (k as f64 + 0.5) / args.stalls as f64) + 0.25;
            schedule.push((t, EventKind::Stall));
        }
    }
    schedule.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(Plan {
        run,
        bin,
        duration_s,
        inject_spec: inject_schedule(args, duration_s),
        schedule,
        emulator_crashes: crash_emu.len(),
    })
}

/// The bad samples: `--inject` as given, or a seeded random schedule of `--faults` point faults
/// (kinds in turn) and one silence inside `[2 s, duration - 2 s]`, at least 0.5 s apart.
fn inject_schedule(args: &Args, duration_s: f64) -> String {
    if let Some(s) = &args.inject {
        return s.clone();
    }
    let n = args.faults;
    if n == 0 {
        return String::new();
    }
    let kinds = ["nan", "inf", "outlier", "dup", "reorder", "backwards"];
    let mut state = args.seed ^ 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        // splitmix64
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    };
    let (lo, hi) = (2.0, (duration_s - 2.0).max(2.0));
    let mut times: Vec<f64> = Vec::new();
    let mut tries = 0;
    while times.len() < n + 1 && tries < 10_000 {
        tries += 1;
        let t = ((lo + next() * (hi - lo)) * 1000.0).round() / 1000.0;
        if times.iter().all(|o| (o - t).abs() >= 0.5) {
            times.push(t);
        }
    }
    let items: Vec<String> = times
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if i == n {
                format!("silence@{t:.3}-{:.3}", t + 0.2)
            } else {
                format!("{}@{t}", kinds[i % kinds.len()])
            }
        })
        .collect();
    items.join(",")
}

/// The running soak: the chain of process instances of the slot, the monitor and the emulator.
struct Soak {
    args: Args,
    /// Command lines of the monitor, the estimators and the emulator.
    spec: PipelineSpec,
    t0: Instant,
    /// When the first emulator started (the schedule's time origin).
    first_start: Instant,
    events: Vec<Event>,
    instances: Vec<Instance>,
    estimator: Option<usize>,
    monitor: Option<usize>,
    emulator: Option<usize>,
    /// Stalls injected so far.
    stalls_done: usize,
    generation: u32,
    segment: u32,
    emulator_starts: u32,
    /// Removes the run's iceoryx2 resources on any way out (after the instances, dropped
    /// before it, are killed).
    _cleanup: RunCleanup,
}

/// Grace between SIGTERM and SIGKILL for every stop.
const STOP_GRACE: Duration = Duration::from_secs(5);
/// How long a new estimator may take to write its ready file.
const READY_TIMEOUT: Duration = Duration::from_secs(10);

impl Soak {
    fn new(args: Args, plan: &Plan) -> anyhow::Result<Self> {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?;
        let mut spec = PipelineSpec::new(plan.run.clone(), &args.out, &plan.bin);
        spec.rate_hz = Some(args.rate_hz);
        spec.rt_priority = args.rt_priority;
        spec.monitor_args = ["--snapshot-every-s", "1", "--drain-ms", "3000", "--quiet"]
            .map(String::from)
            .to_vec();
        let noise = format!("{:?}", args.noise).to_lowercase();
        spec.emulator_args = vec![
            "--scenario".into(),
            args.scenario.clone(),
            "--noise".into(),
            noise,
            "--seed".into(),
            args.seed.to_string(),
            "--duration".into(),
            plan.duration_s.to_string(),
            "--inject-log".into(),
            args.out.join("injected.json").display().to_string(),
        ];
        if !plan.inject_spec.is_empty() {
            spec.emulator_args
                .extend(["--inject".into(), plan.inject_spec.clone()]);
        }
        let now = Instant::now();
        Ok(Self {
            args,
            spec,
            t0: now,
            first_start: now,
            events: Vec::new(),
            instances: Vec::new(),
            estimator: None,
            monitor: None,
            emulator: None,
            stalls_done: 0,
            generation: 0,
            segment: 0,
            emulator_starts: 0,
            _cleanup: RunCleanup(plan.run.clone()),
        })
    }

    fn now_s(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    fn record(&mut self, kind: EventKind, detail: String) {
        self.record_value(kind, detail, None, None, None);
    }

    fn record_value(
        &mut self,
        kind: EventKind,
        detail: String,
        pid: Option<u32>,
        seq: Option<u64>,
        value: Option<f64>,
    ) {
        let t_s = self.now_s();
        tracing::info!("t={t_s:7.2}s {kind:?}: {detail}");
        self.events.push(Event {
            t_s,
            kind,
            detail,
            pid,
            seq,
            value,
        });
    }

    /// Starts `bin` as instance `label`, stdout and stderr in `OUT/<label>.log` ('#' -> '-').
    fn spawn(&mut self, label: String, bin: &str, args: &[String]) -> anyhow::Result<usize> {
        let log = self
            .args
            .out
            .join(format!("{}.log", label.replace('#', "-")));
        let inst = Instance::spawn(&label, &self.spec.bin_dir.join(bin), args, log)?;
        self.instances.push(inst);
        Ok(self.instances.len() - 1)
    }

    fn clean(&mut self) {
        match clean_run(&self.spec.run_id) {
            Ok(r) => self.record(
                EventKind::Cleanup,
                format!("{} dead node(s) removed, {} failed", r.removed, r.failed),
            ),
            Err(e) => self.record(EventKind::Cleanup, format!("failed: {e}")),
        }
    }

    /// Step 2: monitor, first estimator (the scenario's exact initial state), then the
    /// emulator, which waits for both radar subscribers.
    fn start(&mut self) -> anyhow::Result<()> {
        let _ = clean_run(&self.spec.run_id);
        let detail = format!(
            "run {}, {} s, inject '{}'",
            self.spec.run_id,
            self.args.minutes * 60.0,
            self.spec_inject()
        );
        self.record(EventKind::Start, detail);
        self.start_monitor()?;
        std::thread::sleep(Duration::from_millis(300));
        let first = self.args.estimators[0];
        let scenario = ["--scenario".to_string(), self.args.scenario.clone()];
        let start = estimator_start(first, &scenario);
        let (first, _) = self.start_estimator(first, start)?;
        self.estimator = Some(first);
        self.start_emulator(0, 2)?;
        self.first_start = Instant::now();
        Ok(())
    }

    fn spec_inject(&self) -> String {
        let a = &self.spec.emulator_args;
        a.iter()
            .position(|x| x == "--inject")
            .and_then(|i| a.get(i + 1))
            .cloned()
            .unwrap_or_default()
    }

    fn start_monitor(&mut self) -> anyhow::Result<()> {
        let seg = self.segment;
        let mut args = self.spec.monitor_argv();
        args.extend(["--segment".into(), seg.to_string()]);
        let i = self.spawn(format!("monitor#{seg}"), "monitor", &args)?;
        self.monitor = Some(i);
        self.segment += 1;
        Ok(())
    }

    /// Starts the next estimator generation; returns its instance index and ready file.
    fn start_estimator(
        &mut self,
        algo: Algo,
        mut start: Vec<String>,
    ) -> anyhow::Result<(usize, PathBuf)> {
        let gen = self.generation;
        self.generation += 1;
        let ready = self.args.out.join(format!("ready-{gen}.json"));
        let _ = std::fs::remove_file(&ready);
        // The first process answers from seq 0 (no standby); every later one announces itself.
        if gen > 0 {
            start.extend(["--ready-file".into(), ready.display().to_string()]);
        }
        let e = EstimatorSpec {
            args: start,
            ..EstimatorSpec::new(&self.args.slot, algo)
        };
        let args = self.spec.estimator_argv(&e);
        let i = self.spawn(format!("{}#{gen}", self.args.slot), "estimator-run", &args)?;
        Ok((i, ready))
    }

    fn start_emulator(&mut self, start_seq: u64, wait_for: usize) -> anyhow::Result<()> {
        let n = self.emulator_starts;
        self.emulator_starts += 1;
        let summary = self.args.out.join(format!("emulator-{n}.json"));
        let mut args = self.spec.emulator_argv(wait_for, &summary);
        args.extend(["--start-seq".into(), start_seq.to_string()]);
        let i = self.spawn(format!("emulator#{n}"), "sensor-emulator", &args)?;
        self.emulator = Some(i);
        Ok(())
    }

    fn wait_ready(&mut self, idx: usize, ready: &Path, timeout: Duration) -> bool {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if ready.exists() {
                return true;
            }
            if !self.instances[idx].alive() || stop_requested() {
                return false;
            }
            self.sample_all(1.0);
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    /// One /proc sample of every instance whose last one is `every_s` old.
    fn sample_all(&mut self, every_s: f64) {
        let t = self.now_s();
        for inst in &mut self.instances {
            if inst.samples.last().is_none_or(|s| t - s.0 >= every_s) {
                inst.sample(t);
            }
        }
    }

    /// Step 3: runs the plan until the emulator ends (or a signal, or the hard end).
    fn supervise(&mut self, plan: &Plan) -> anyhow::Result<()> {
        let mut swap_index = 1usize;
        let mut pending = plan.schedule.iter().copied().peekable();
        let hard_end = plan.hard_end_s(self.args.emulator_outage_s);
        loop {
            self.sample_all(1.0);
            let t = self.first_start.elapsed().as_secs_f64();
            if let Some((_, kind)) = pending.next_if(|&(at, _)| t >= at) {
                match kind {
                    EventKind::Swap => {
                        let n = self.args.estimators.len();
                        let algo = self.args.estimators[swap_index % n];
                        swap_index += 1;
                        self.swap(algo)?;
                    }
                    EventKind::CrashEstimator => self.crash_estimator()?,
                    EventKind::CrashMonitor => self.crash_monitor()?,
                    EventKind::CrashEmulator => self.crash_emulator()?,
                    EventKind::Stall => self.stall(),
                    _ => {}
                }
            }
            // An unplanned death (not one of ours) is restarted too, and recorded as such.
            if let Some(e) = self.estimator {
                if !self.instances[e].alive() {
                    let label = self.instances[e].label.clone();
                    self.record(
                        EventKind::UnplannedExit,
                        format!("{label} exited by itself"),
                    );
                    self.crash_estimator()?;
                }
            }
            if self.emulator.is_none_or(|e| !self.instances[e].alive()) {
                return Ok(());
            }
            if stop_requested() {
                self.record(EventKind::UnplannedExit, "stopped by a signal".into());
                return Ok(());
            }
            if t > hard_end {
                self.record(
                    EventKind::UnplannedExit,
                    "the emulator overran the soak; stopping".into(),
                );
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// A planned swap, make before break: the new process seeds itself from the slot and
    /// announces readiness before the old one is stopped.
    fn swap(&mut self, algo: Algo) -> anyhow::Result<()> {
        let Some(old) = self.estimator else {
            return Ok(());
        };
        let start = vec![
            "--seed-from-slot".into(),
            "--seed-timeout-s".into(),
            "2".into(),
            "--acquire".into(),
            "0.1".into(),
            "--warmup-s".into(),
            self.args.warmup_s.to_string(),
        ];
        let (new, ready) = self.start_estimator(algo, start)?;
        let t_start = self.now_s();
        if self.wait_ready(new, &ready, READY_TIMEOUT) {
            let ready_s = self.now_s() - t_start;
            let rc = self.instances[old].stop(STOP_GRACE);
            let (o, n) = (&self.instances[old], &self.instances[new]);
            let detail = format!(
                "{} (pid {}) -> {} (pid {}, {}), ready after {ready_s:.3} s, old exited {rc}",
                o.label,
                o.pid,
                n.label,
                n.pid,
                algo.name()
            );
            self.estimator = Some(new);
            self.record(EventKind::Swap, detail);
        } else {
            self.instances[new].kill();
            let label = self.instances[new].label.clone();
            self.record(
                EventKind::SwapFailed,
                format!("{label} never became ready; kept the old process"),
            );
            self.clean();
        }
        Ok(())
    }

    /// The next stall: SIGSTOP of the emulator, the estimator or the monitor in turn, SIGCONT
    /// after a seeded 50..=`--stall-ms` ms (the supervisor waits meanwhile, so a stall never
    /// overlaps a swap or a crash).
    fn stall(&mut self) {
        let Some(longest) = self.args.stall_ms else {
            return;
        };
        let k = self.stalls_done;
        self.stalls_done += 1;
        let target = match k % 3 {
            0 => self.emulator,
            1 => self.estimator,
            _ => self.monitor,
        };
        let Some(idx) = target else {
            return;
        };
        if !self.instances[idx].alive() {
            return;
        }
        // splitmix64 of (seed, k): reproducible durations, the last one the longest.
        let mut z = self.args.seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        let ms = if k + 1 == self.args.stalls {
            longest
        } else {
            50 + z % (longest - 49)
        };
        let inst = &mut self.instances[idx];
        let (pid, label) = (inst.pid, inst.label.clone());
        inst.process.signal(pipeline_ops::process::Signal::Stop);
        std::thread::sleep(Duration::from_millis(ms));
        self.instances[idx]
            .process
            .signal(pipeline_ops::process::Signal::Cont);
        self.record_value(
            EventKind::Stall,
            format!("SIGSTOP {label} (pid {pid}) for {ms} ms, then SIGCONT"),
            Some(pid),
            None,
            Some(ms as f64),
        );
    }

    /// SIGKILLs instance `idx`, records `kind` and cleans the dead node's resources.
    fn crash(&mut self, idx: usize, kind: EventKind, with_pid: bool) {
        self.instances[idx].kill();
        let (pid, label) = (self.instances[idx].pid, self.instances[idx].label.clone());
        let detail = format!("SIGKILL {label} (pid {pid})");
        self.record_value(kind, detail, with_pid.then_some(pid), None, None);
        self.clean();
    }

    /// Kills the slot's process and restarts it with an acquiring algorithm.
    fn crash_estimator(&mut self) -> anyhow::Result<()> {
        let Some(old) = self.estimator else {
            return Ok(());
        };
        self.crash(old, EventKind::CrashEstimator, true);
        let algo = self
            .args
            .estimators
            .iter()
            .copied()
            .find(|a| ACQUIRING.contains(a))
            .unwrap_or(Algo::Ekf);
        let (new, ready) = self.start_estimator(algo, vec!["--acquire".into(), "0.1".into()])?;
        self.estimator = Some(new);
        let t = self.now_s();
        let ok = self.wait_ready(new, &ready, READY_TIMEOUT);
        let (nl, np) = (self.instances[new].label.clone(), self.instances[new].pid);
        let detail = format!(
            "{nl} (pid {np}, {}, acquiring) ready: {ok} after {:.3} s",
            algo.name(),
            self.now_s() - t
        );
        self.record(EventKind::Restart, detail);
        Ok(())
    }

    /// Kills the monitor and starts the next report segment.
    fn crash_monitor(&mut self) -> anyhow::Result<()> {
        let Some(m) = self.monitor else {
            return Ok(());
        };
        self.crash(m, EventKind::CrashMonitor, false);
        self.start_monitor()?;
        let label = self.instances[self.monitor.unwrap_or(m)].label.clone();
        self.record(EventKind::Restart, format!("{label} (next report segment)"));
        Ok(())
    }

    /// Kills the emulator, measures the estimator's CPU while it waits, and resumes the run at
    /// the seq it has reached.
    fn crash_emulator(&mut self) -> anyhow::Result<()> {
        let Some(e) = self.emulator else {
            return Ok(());
        };
        self.crash(e, EventKind::CrashEmulator, false);
        let t_kill = self.now_s();
        // The estimators wait meanwhile: their CPU during the outage is measured.
        let until = Instant::now() + Duration::from_secs_f64(self.args.emulator_outage_s);
        while Instant::now() < until {
            self.sample_all(0.25);
            std::thread::sleep(Duration::from_millis(20));
        }
        let t_back = self.now_s();
        if let Some(est) = self.estimator {
            let inst = &self.instances[est];
            let cpu = procs::cpu_between(&inst.samples, t_kill, t_back);
            let detail = format!(
                "{} cpu {:.2} % while the emulator was dead",
                inst.label,
                cpu.unwrap_or(f64::NAN)
            );
            let pid = inst.pid;
            self.record_value(EventKind::OutageCpu, detail, Some(pid), None, cpu);
        }
        // No seq published so far can be past the wall time since the first emulator started.
        let start_seq =
            (self.first_start.elapsed().as_secs_f64() * self.args.rate_hz).ceil() as u64;
        self.start_emulator(start_seq, 0)?;
        let label = self.instances[self.emulator.unwrap_or(e)].label.clone();
        self.record_value(
            EventKind::EmulatorResume,
            format!("{label} resumes at seq {start_seq}"),
            None,
            Some(start_seq),
            None,
        );
        Ok(())
    }

    /// Step 4: the monitor ends by itself once the slot answered the last seq (or its drain
    /// time passed); then every instance is stopped and the run cleaned.
    fn stop(&mut self) {
        let emu_rc = self
            .emulator
            .map_or(-1, |e| self.instances[e].exit.unwrap_or(-1));
        self.record(EventKind::End, format!("emulator exited {emu_rc}"));
        if let Some(m) = self.monitor {
            let until = Instant::now() + Duration::from_secs(15);
            while self.instances[m].alive() && Instant::now() < until {
                self.sample_all(1.0);
                std::thread::sleep(Duration::from_millis(20));
            }
            self.instances[m].stop(STOP_GRACE);
        }
        for inst in &mut self.instances {
            inst.stop(STOP_GRACE);
        }
        let _ = clean_run(&self.spec.run_id);
    }
}

/// Step 5: judges the run, writes soak.json (and `--json`) and prints the summary.
fn collect(soak: &Soak) -> anyhow::Result<bool> {
    let processes: Vec<verdict::ProcessRecord> = soak
        .instances
        .iter()
        .map(|i| verdict::ProcessRecord {
            label: &i.label,
            pid: i.pid,
            log: &i.log,
            samples: &i.samples,
            exit: i.exit,
            cpu_percent: i.cpu_percent(),
            rss_growth_kib: procs::rss_growth_kib(&i.samples),
        })
        .collect();
    let summary = verdict::judge(&verdict::VerdictInputs {
        out: &soak.args.out,
        slot: &soak.args.slot,
        minutes: soak.args.minutes,
        rss_growth_limit_kib: soak.args.rss_growth_limit_kib,
        events: &soak.events,
        processes: &processes,
    })?;
    let json = serde_json::to_string_pretty(&summary)?;
    let out = soak.args.out.join("soak.json");
    write_atomic(&out, json.as_bytes()).with_context(|| format!("writing {}", out.display()))?;
    if let Some(path) = &soak.args.json {
        write_atomic(path, json.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{}", verdict::summary_text(&summary));
    Ok(summary.passed)
}
