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

mod procs;
mod verdict;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use cli_support::exit::{exit_code_for, no_other_input_errors, BadInput};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, remove_stale};
use pipeline_ipc::RunId;
use procs::Instance;
use verdict::{Event, EventKind};

#[derive(Parser, Debug, Clone)]
#[command(
    name = "soak",
    about = "Long pipeline run with swaps, crashes and bad samples"
)]
pub struct Args {
    #[arg(long)]
    run_id: String,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 2.0)]
    minutes: f64,
    /// Seconds between planned swaps (0: none).
    #[arg(long, default_value_t = 30.0)]
    swap_every: f64,
    /// Algorithms the slot alternates through at each swap (the first one starts the run).
    #[arg(long, value_delimiter = ',', default_value = "ekf,ycoo")]
    estimators: Vec<String>,
    #[arg(long, default_value = "primary")]
    slot: String,
    #[arg(long, default_value = "lane_change")]
    scenario: String,
    #[arg(long, default_value = "paper")]
    noise: String,
    #[arg(long, default_value_t = 1)]
    seed: u64,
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
    /// Directory of the pipeline binaries (default: this executable's directory).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// SIGINT/SIGTERM end the soak early (every child is still stopped and the run cleaned).
fn install_signal_handlers() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic (async-signal-safe).
        unsafe {
            libc::signal(
                sig,
                on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    }
}

fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::Relaxed)
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(3),
        Err(e) => exit_code_for("soak", &e, &no_other_input_errors),
    }
}

/// Algorithms that can start from measurements alone (crash restarts use the first of these in
/// `--estimators`, else ekf). The paper's YCOO and the Luenberger observer need the exact state.
const ACQUIRING: [&str; 3] = ["ycoo-robust", "ekf", "imm"];

struct Soak {
    args: Args,
    run: RunId,
    bin: PathBuf,
    t0: Instant,
    events: Vec<Event>,
    instances: Vec<Instance>,
    estimator: Option<usize>,
    monitor: Option<usize>,
    emulator: Option<usize>,
    generation: u32,
    segment: u32,
    emulator_starts: u32,
    inject_spec: String,
}

impl Soak {
    fn now_s(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    fn rt_args(&self) -> Vec<String> {
        match self.args.rt_priority {
            Some(p) => vec!["--rt-priority".into(), p.to_string()],
            None => vec![],
        }
    }

    fn bin(&self, name: &str) -> PathBuf {
        self.bin.join(name)
    }

    fn record(&mut self, kind: EventKind, detail: String) {
        self.record_at(kind, detail, None, None);
    }

    fn record_at(&mut self, kind: EventKind, detail: String, pid: Option<u32>, seq: Option<u64>) {
        self.record_value(kind, detail, pid, seq, None);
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
        eprintln!("soak: t={t_s:7.2}s {kind:?}: {detail}");
        self.events.push(Event {
            t_s,
            kind,
            detail,
            pid,
            seq,
            value,
        });
    }

    fn spawn(&mut self, label: String, bin: &str, args: Vec<String>) -> anyhow::Result<usize> {
        let log = self
            .args
            .out
            .join(format!("{}.log", label.replace('#', "-")));
        let inst = Instance::spawn(&label, &self.bin(bin), &args, log)?;
        self.instances.push(inst);
        Ok(self.instances.len() - 1)
    }

    fn start_monitor(&mut self) -> anyhow::Result<()> {
        let seg = self.segment;
        let args = vec![
            "--run-id".into(),
            self.run.to_string(),
            "--out".into(),
            self.args.out.display().to_string(),
            "--rate-hz".into(),
            self.args.rate_hz.to_string(),
            "--segment".into(),
            seg.to_string(),
            "--snapshot-every-s".into(),
            "1".into(),
            "--drain-ms".into(),
            "3000".into(),
            "--quiet".into(),
        ];
        let mut args = args;
        args.extend(self.rt_args());
        let i = self.spawn(format!("monitor#{seg}"), "monitor", args)?;
        self.monitor = Some(i);
        self.segment += 1;
        Ok(())
    }

    fn estimator_args(&self, algo: &str, start: &[String], ready: &Path) -> Vec<String> {
        let mut a: Vec<String> = [
            "--algo",
            algo,
            "--name",
            &self.args.slot,
            "--run-id",
            self.run.as_str(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(start.iter().cloned());
        a.extend(["--rate-hz".into(), self.args.rate_hz.to_string()]);
        a.extend(self.rt_args());
        // The first process answers from seq 0 (no standby); every later one announces itself.
        if self.generation > 1 {
            a.extend(["--ready-file".into(), ready.display().to_string()]);
        }
        a
    }

    /// Starts the next estimator generation; returns its instance index and ready file.
    fn start_estimator(
        &mut self,
        algo: &str,
        start: Vec<String>,
    ) -> anyhow::Result<(usize, PathBuf)> {
        let gen = self.generation;
        self.generation += 1;
        let ready = self.args.out.join(format!("ready-{gen}.json"));
        let _ = std::fs::remove_file(&ready);
        let args = self.estimator_args(algo, &start, &ready);
        let i = self.spawn(format!("{}#{gen}", self.args.slot), "estimator-run", args)?;
        Ok((i, ready))
    }

    fn start_emulator(&mut self, start_seq: u64, wait_for: usize) -> anyhow::Result<()> {
        let n = self.emulator_starts;
        self.emulator_starts += 1;
        let mut args: Vec<String> = vec![
            "--run-id".into(),
            self.run.to_string(),
            "--scenario".into(),
            self.args.scenario.clone(),
            "--noise".into(),
            self.args.noise.clone(),
            "--seed".into(),
            self.args.seed.to_string(),
            "--rate-hz".into(),
            self.args.rate_hz.to_string(),
            "--duration".into(),
            (self.args.minutes * 60.0).to_string(),
            "--start-seq".into(),
            start_seq.to_string(),
            "--wait-for-subscribers".into(),
            wait_for.to_string(),
            "--summary-out".into(),
            self.args
                .out
                .join(format!("emulator-{n}.json"))
                .display()
                .to_string(),
            "--inject-log".into(),
            self.args.out.join("injected.json").display().to_string(),
        ];
        if !self.inject_spec.is_empty() {
            args.extend(["--inject".into(), self.inject_spec.clone()]);
        }
        args.extend(self.rt_args());
        let i = self.spawn(format!("emulator#{n}"), "sensor-emulator", args)?;
        self.emulator = Some(i);
        Ok(())
    }

    fn clean(&mut self) {
        match remove_stale(&self.run) {
            Ok(r) => self.record(
                EventKind::Cleanup,
                format!("{} dead node(s) removed, {} failed", r.removed, r.failed),
            ),
            Err(e) => self.record(EventKind::Cleanup, format!("failed: {e}")),
        }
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
            self.sample_all();
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    fn sample_all(&mut self) {
        let t = self.now_s();
        for inst in &mut self.instances {
            let due = inst.samples.last().is_none_or(|s| t - s.0 >= 1.0);
            if due {
                inst.sample(t);
            }
        }
    }

    fn planned_swap(&mut self, algo: &str) -> anyhow::Result<()> {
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
        if self.wait_ready(new, &ready, Duration::from_secs(10)) {
            let ready_s = self.now_s() - t_start;
            let rc = self.instances[old].stop(Duration::from_secs(5));
            let (op, np) = (self.instances[old].pid, self.instances[new].pid);
            let (ol, nl) = (
                self.instances[old].label.clone(),
                self.instances[new].label.clone(),
            );
            self.estimator = Some(new);
            self.record(
                EventKind::Swap,
                format!("{ol} (pid {op}) -> {nl} (pid {np}, {algo}), ready after {ready_s:.3} s, old exited {rc}"),
            );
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

    fn crash_estimator(&mut self) -> anyhow::Result<()> {
        let Some(old) = self.estimator else {
            return Ok(());
        };
        self.instances[old].kill();
        let (pid, label) = (self.instances[old].pid, self.instances[old].label.clone());
        self.record_at(
            EventKind::CrashEstimator,
            format!("SIGKILL {label} (pid {pid})"),
            Some(pid),
            None,
        );
        self.clean();
        let algo = self
            .args
            .estimators
            .iter()
            .find(|a| ACQUIRING.contains(&a.as_str()))
            .cloned()
            .unwrap_or_else(|| "ekf".into());
        let (new, ready) = self.start_estimator(&algo, vec!["--acquire".into(), "0.1".into()])?;
        self.estimator = Some(new);
        let t = self.now_s();
        let ok = self.wait_ready(new, &ready, Duration::from_secs(10));
        let (nl, np) = (self.instances[new].label.clone(), self.instances[new].pid);
        self.record(
            EventKind::Restart,
            format!(
                "{nl} (pid {np}, {algo}, acquiring) ready: {ok} after {:.3} s",
                self.now_s() - t
            ),
        );
        Ok(())
    }

    fn crash_monitor(&mut self) -> anyhow::Result<()> {
        let Some(m) = self.monitor else {
            return Ok(());
        };
        self.instances[m].kill();
        let (pid, label) = (self.instances[m].pid, self.instances[m].label.clone());
        self.record(
            EventKind::CrashMonitor,
            format!("SIGKILL {label} (pid {pid})"),
        );
        self.clean();
        self.start_monitor()?;
        let label = self.instances[self.monitor.unwrap_or(m)].label.clone();
        self.record(EventKind::Restart, format!("{label} (next report segment)"));
        Ok(())
    }

    fn crash_emulator(&mut self, first_start: Instant) -> anyhow::Result<()> {
        let Some(e) = self.emulator else {
            return Ok(());
        };
        self.instances[e].kill();
        let (pid, label) = (self.instances[e].pid, self.instances[e].label.clone());
        self.record(
            EventKind::CrashEmulator,
            format!("SIGKILL {label} (pid {pid})"),
        );
        self.clean();
        let t_kill = self.now_s();
        // The estimators wait meanwhile: their CPU during the outage is measured.
        let until = Instant::now() + Duration::from_secs_f64(self.args.emulator_outage_s);
        while Instant::now() < until {
            for inst in &mut self.instances {
                let t = self.t0.elapsed().as_secs_f64();
                if inst.samples.last().is_none_or(|s| t - s.0 >= 0.25) {
                    inst.sample(t);
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let t_back = self.now_s();
        if let Some(est) = self.estimator {
            let cpu = procs::cpu_between(&self.instances[est].samples, t_kill, t_back);
            let label = self.instances[est].label.clone();
            let pid = self.instances[est].pid;
            self.record_value(
                EventKind::OutageCpu,
                format!(
                    "{label} cpu {:.2} % while the emulator was dead",
                    cpu.unwrap_or(f64::NAN)
                ),
                Some(pid),
                None,
                cpu,
            );
        }
        // No seq published so far can be past the wall time since the first emulator started.
        let start_seq = (first_start.elapsed().as_secs_f64() * self.args.rate_hz).ceil() as u64;
        self.start_emulator(start_seq, 0)?;
        let label = self.instances[self.emulator.unwrap_or(e)].label.clone();
        self.record_at(
            EventKind::EmulatorResume,
            format!("{label} resumes at seq {start_seq}"),
            None,
            Some(start_seq),
        );
        Ok(())
    }
}

/// A seeded random schedule of `n` point faults (kinds in turn) and one silence, inside
/// `[2 s, duration - 2 s]`, at least 0.5 s apart.
fn random_schedule(n: usize, duration_s: f64, seed: u64) -> String {
    let kinds = ["nan", "inf", "outlier", "dup", "reorder", "backwards"];
    let mut state = seed ^ 0x9E37_79B9_7F4A_7C15;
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
    let mut items: Vec<String> = Vec::new();
    for (i, t) in times.iter().enumerate() {
        if i == n {
            items.push(format!("silence@{t:.3}-{:.3}", t + 0.2));
        } else {
            items.push(format!("{}@{t}", kinds[i % kinds.len()]));
        }
    }
    items.join(",")
}

fn run(args: Args) -> anyhow::Result<bool> {
    install_signal_handlers();
    quiet_iceoryx_logs();
    let run = RunId::new(&args.run_id).map_err(|e| BadInput(e.to_string()))?;
    if !(args.minutes.is_finite() && args.minutes > 0.0) {
        return Err(BadInput(format!("--minutes {} must be positive", args.minutes)).into());
    }
    if args.estimators.is_empty() {
        return Err(BadInput("--estimators needs at least one algorithm".into()).into());
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let bin = match &args.bin_dir {
        Some(b) => b.clone(),
        None => std::env::current_exe()?
            .parent()
            .context("executable without a directory")?
            .to_path_buf(),
    };
    let duration_s = args.minutes * 60.0;
    let default_at = |f: f64| {
        if args.no_crashes {
            vec![]
        } else {
            vec![duration_s * f]
        }
    };
    let crash_est = args
        .crash_estimator_at
        .clone()
        .unwrap_or_else(|| default_at(0.37));
    let crash_mon = args
        .crash_monitor_at
        .clone()
        .unwrap_or_else(|| default_at(0.57));
    let crash_emu = args
        .crash_emulator_at
        .clone()
        .unwrap_or_else(|| default_at(0.77));
    let inject_spec = match &args.inject {
        Some(s) => s.clone(),
        None if args.faults > 0 => random_schedule(args.faults, duration_s, args.seed),
        None => String::new(),
    };
    let mut soak = Soak {
        args: args.clone(),
        run: run.clone(),
        bin,
        t0: Instant::now(),
        events: Vec::new(),
        instances: Vec::new(),
        estimator: None,
        monitor: None,
        emulator: None,
        generation: 0,
        segment: 0,
        emulator_starts: 0,
        inject_spec,
    };
    let _ = remove_stale(&run);
    soak.record(
        EventKind::Start,
        format!("run {run}, {duration_s} s, inject '{}'", soak.inject_spec),
    );

    // Monitor, first estimator (exact initial state of the scenario), then the emulator, which
    // waits for both radar subscribers.
    soak.start_monitor()?;
    std::thread::sleep(Duration::from_millis(300));
    let first_algo = args.estimators[0].clone();
    let (first, _) = soak.start_estimator(
        &first_algo,
        vec!["--scenario".into(), args.scenario.clone()],
    )?;
    soak.estimator = Some(first);
    soak.start_emulator(0, 2)?;
    let first_start = Instant::now();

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
    schedule.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut swap_index = 1usize;
    let mut pending = schedule.into_iter().peekable();
    let hard_end = duration_s + args.emulator_outage_s * crash_emu.len() as f64 + 30.0;

    loop {
        soak.sample_all();
        let t = first_start.elapsed().as_secs_f64();
        if let Some(&(at, kind)) = pending.peek() {
            if t >= at {
                pending.next();
                match kind {
                    EventKind::Swap => {
                        let algo = args.estimators[swap_index % args.estimators.len()].clone();
                        swap_index += 1;
                        soak.planned_swap(&algo)?;
                    }
                    EventKind::CrashEstimator => soak.crash_estimator()?,
                    EventKind::CrashMonitor => soak.crash_monitor()?,
                    EventKind::CrashEmulator => soak.crash_emulator(first_start)?,
                    _ => {}
                }
            }
        }
        // An unplanned death (not one of ours) is restarted too, and recorded as such.
        if let Some(e) = soak.estimator {
            if !soak.instances[e].alive() {
                let label = soak.instances[e].label.clone();
                soak.record(
                    EventKind::UnplannedExit,
                    format!("{label} exited by itself"),
                );
                soak.crash_estimator()?;
            }
        }
        let emu_done = soak.emulator.is_none_or(|e| !soak.instances[e].alive());
        if emu_done {
            break;
        }
        if stop_requested() {
            soak.record(EventKind::UnplannedExit, "stopped by a signal".into());
            break;
        }
        if t > hard_end {
            soak.record(
                EventKind::UnplannedExit,
                "the emulator overran the soak; stopping".into(),
            );
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let emu_rc = soak
        .emulator
        .map_or(-1, |e| soak.instances[e].exit.unwrap_or(-1));
    soak.record(EventKind::End, format!("emulator exited {emu_rc}"));
    // The monitor ends by itself once the slot answered the last seq (or its drain time passed).
    if let Some(m) = soak.monitor {
        let until = Instant::now() + Duration::from_secs(15);
        while soak.instances[m].alive() && Instant::now() < until {
            soak.sample_all();
            std::thread::sleep(Duration::from_millis(20));
        }
        soak.instances[m].stop(Duration::from_secs(5));
    }
    for inst in &mut soak.instances {
        inst.stop(Duration::from_secs(5));
    }
    let _ = remove_stale(&run);

    let summary = verdict::judge(&soak.args, &soak.events, &soak.instances)?;
    let json = serde_json::to_string_pretty(&summary)?;
    monitor::output::write_atomic(&soak.args.out.join("soak.json"), json.as_bytes())?;
    if let Some(path) = &soak.args.json {
        monitor::output::write_atomic(path, json.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{}", verdict::summary_text(&summary));
    Ok(summary.passed)
}
