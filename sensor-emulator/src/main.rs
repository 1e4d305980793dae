//! `sensor-emulator`: integrates a scenario's truth and publishes radar and truth samples over
//! iceoryx2 at `--rate-hz` (or replays the measurements of a CSV at its own times, `--csv`), paced by absolute deadlines (clock_nanosleep, TIMER_ABSTIME,
//! CLOCK_MONOTONIC). It never blocks on a subscriber (bounded buffers, discard on full), records
//! its own wake-up lateness and publishes it in the final [`EmulatorStatus`](wire::EmulatorStatus).
//!
//! Startup ordering: with `--wait-for-subscribers N` the first sample is published only once N
//! radar subscribers are connected (every estimator plus the monitor), so nothing is lost.
//!
//! Diagnostics are `tracing` events on stderr (`RUST_LOG`, default info); the final summary
//! (JSON) is the only line on stdout.
//!
//! Multi-target (`--scene S`, a built-in scene or a scenes-v1 file): scans and truth scans of the
//! scene at its radar rate instead of radar samples ([`scene_feed`]).
//!
//! Replay (`--replay FILE.mcap`, a recording of the `recorder`): the recorded radar samples (and
//! truth) again, at the recorded pace or `--as-fast-as-possible` in lock-step with the estimators
//! ([`mcap_replay`]).
//!
//! Exit codes: 0 success, 1 failure, 2 bad input (scenario, noise, arguments).

mod inject;
mod lifecycle;
mod mcap_replay;
mod pacing;
mod scene_feed;
mod source;

use std::path::PathBuf;
use std::process::ExitCode;

use cli_support::exit::{exit_code_for, BadInput};

use anyhow::Context;
use clap::{Parser, ValueEnum};
use cli_support::atomic_file::write_atomic;
use iceoryx2::prelude::*;
use pipeline_ipc::housekeeping::termination_requested;
use pipeline_ipc::ports::Sender;
use pipeline_ipc::{services, RunId};
use pipeline_rt::clock::publish_stamp_ns;
use pipeline_rt::host::this_host_id;
use vehicle::noise::NoiseSpec;
use vehicle::scenario::ScenarioSet;
use wire::payload::{
    encode_name, RadarSample, TruthSample, VehicleState, NAME_LEN, RADAR_DROPOUT, RADAR_LAST,
    RADAR_VALID,
};

use inject::{FaultKind, Schedule};
use pacing::{Lateness, Pacer};
use source::{csv_instant, RadarInstant, ScenarioSource};

/// The noise presets of `--noise`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum NoisePreset {
    /// The paper's white noise, q = 1e-9 m^2 s (per-sample variance q / Ts).
    Paper,
    /// Exact positions.
    None,
}

impl NoisePreset {
    fn name(self) -> &'static str {
        match self {
            NoisePreset::Paper => "paper",
            NoisePreset::None => "none",
        }
    }
}

/// Publishes radar and truth samples of a scenario over iceoryx2.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Run id that namespaces every service of the pipeline.
    #[arg(long)]
    run_id: String,
    /// A built-in scenario name, or FILE[#NAME] (one scenario).
    #[arg(long, default_value = "lane_change")]
    scenario: String,
    /// Replay this measurement CSV (t,x_meas,y_meas) at its own times instead of a scenario
    /// (no truth is published; the monitor then reports no errors).
    #[arg(long, conflicts_with_all = ["noise", "noise_std"])]
    csv: Option<PathBuf>,
    /// Multi-target: publish the scans and truth scans of this scene (a built-in name: crossing,
    /// highway, scale-N; or a scenes-v1 file) at its radar rate instead of a scenario's radar
    /// samples (`--seed` seeds its noise and clutter; `--duration` cuts it).
    #[arg(long, conflicts_with_all = ["csv", "noise", "noise_std", "inject"])]
    scene: Option<String>,
    /// Publish the radar samples (and truth) of this recording (MCAP, as the `recorder` writes
    /// it) again, as recorded, at the recorded pace (its t_sim_s differences) unless
    /// --as-fast-as-possible; the status carries the recorded rate and scenario name.
    #[arg(
        long,
        value_name = "FILE.mcap",
        conflicts_with_all = ["csv", "scene", "noise", "noise_std", "inject", "start_seq"]
    )]
    replay: Option<PathBuf>,
    /// With --replay: publish each sample as soon as every estimator of the run has answered the
    /// previous one (lock-step: no sample can be lost), instead of at the recorded pace.
    #[arg(long, requires = "replay")]
    as_fast_as_possible: bool,
    /// With --as-fast-as-possible: an estimator that has not answered a sample after this many
    /// seconds ends the replay with an error.
    #[arg(long, default_value_t = 10.0)]
    answer_timeout_s: f64,
    /// With --scene: the radar rate instead of the scene's (a scale-N scene is generated at it).
    #[arg(long, requires = "scene")]
    scene_rate_hz: Option<f64>,
    /// Radar rate, (0, 100000] Hz (with --replay: only when the recording has none).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Seconds of simulated (and wall) time; default: the scenario's duration.
    #[arg(long)]
    duration: Option<f64>,
    /// Truth integration step (RK4) in seconds.
    #[arg(long, default_value_t = vehicle::scenario::PAPER_DT_TRUTH_S)]
    truth_dt: f64,
    /// Noise preset (default: none, unless --noise-std).
    #[arg(long, value_enum, conflicts_with = "noise_std")]
    noise: Option<NoisePreset>,
    /// Per-sample noise sigma in metres (instead of --noise).
    #[arg(long)]
    noise_std: Option<f64>,
    /// Seed of the radar noise (X then Y from ChaCha8, one pair per radar instant).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Pin to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// SCHED_FIFO priority (with mlockall); a refusal is a warning.
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Publish the first sample only once this many radar subscribers are connected.
    #[arg(long, default_value_t = 0)]
    wait_for_subscribers: usize,
    /// Give up waiting for subscribers after this many seconds (exit code 1).
    #[arg(long, default_value_t = 30.0)]
    wait_timeout_s: f64,
    /// Keep the services open this long after the last sample, so late readers drain them.
    #[arg(long, default_value_t = 300)]
    linger_ms: u64,
    /// Also write the pacing summary (JSON) to this file.
    #[arg(long)]
    summary_out: Option<PathBuf>,
    /// Fault injection schedule, e.g. `nan@2,inf@3,dup@4,reorder@5,backwards@6,outlier@7,
    /// silence@8-8.2` (see the `inject` module).
    #[arg(long)]
    inject: Option<String>,
    /// Write the injection schedule (JSON list of {kind, seq, seq_end, t_sim_s}) here at start.
    #[arg(long)]
    inject_log: Option<PathBuf>,
    /// Start at this radar seq (a restarted emulator resumes the run): the source is fast-forwarded
    /// without publishing, and the first sample published is this seq.
    #[arg(long, default_value_t = 0)]
    start_seq: u64,
}

/// The end-of-run summary (stdout and `--summary-out`).
#[derive(Debug, serde::Serialize)]
struct Summary {
    run_id: String,
    scenario: String,
    rate_hz: f64,
    samples: u64,
    dropouts: u64,
    first_seq: u64,
    injected: Vec<inject::Fault>,
    wake_lateness: Lateness,
    stopped_early: bool,
}

/// Refuses what would run but do nothing, or wait for ever: a start past the last sample, an
/// injected fault outside the run, a wait timeout that is not a finite, non-negative number.
fn check_run_bounds(args: &Args, n_samples: u64, schedule: &Schedule) -> anyhow::Result<()> {
    if args.start_seq >= n_samples {
        return Err(BadInput(format!(
            "--start-seq {} is past the run's last sample ({} samples: seqs 0..{})",
            args.start_seq,
            n_samples,
            n_samples.saturating_sub(1)
        ))
        .into());
    }
    if !(args.wait_timeout_s.is_finite() && args.wait_timeout_s >= 0.0) {
        return Err(BadInput(format!(
            "--wait-timeout-s {} must be a finite number >= 0",
            args.wait_timeout_s
        ))
        .into());
    }
    if let Some(f) = schedule.faults.iter().find(|f| f.seq >= n_samples) {
        return Err(BadInput(format!(
            "--inject: the fault at t = {} s (seq {}) is after the run's last sample (seq {})",
            f.t_sim_s,
            f.seq,
            n_samples.saturating_sub(1)
        ))
        .into());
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
    cli_support::logging::init("sensor-emulator");
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => exit_code_for("sensor-emulator", &err, &|c| {
            c.is::<vehicle::scenario::ScenarioError>()
                || c.is::<traffic::SceneError>()
                || c.is::<vehicle::noise::NoiseError>()
                || c.is::<vehicle::radar_csv::RadarCsvError>()
                || c.is::<recorder::ReadError>()
                || c.downcast_ref::<pipeline_ipc::IpcError>()
                    .is_some_and(pipeline_ipc::IpcError::is_bad_input)
        }),
    }
}

/// Runs the mode the flags ask for: a recording (`--replay`), a scene (`--scene`), else the
/// radar samples of a scenario or a CSV.
fn run(args: Args) -> anyhow::Result<()> {
    let feed = lifecycle::FeedSettings {
        cpu: args.cpu,
        rt_priority: args.rt_priority,
        wait_for_subscribers: args.wait_for_subscribers,
        wait_timeout_s: args.wait_timeout_s,
        linger_ms: args.linger_ms,
        summary_out: args.summary_out.as_deref(),
    };
    if let Some(path) = &args.replay {
        return mcap_replay::run(mcap_replay::ReplayArgs {
            run_id: &args.run_id,
            path,
            as_fast_as_possible: args.as_fast_as_possible,
            answer_timeout_s: args.answer_timeout_s,
            duration_s: args.duration,
            fallback_rate_hz: args.rate_hz,
            feed,
        });
    }
    if let Some(scene) = &args.scene {
        return scene_feed::run(scene_feed::SceneArgs {
            run_id: &args.run_id,
            scene,
            scene_rate_hz: args.scene_rate_hz,
            seed: args.seed,
            duration_s: args.duration,
            feed,
        });
    }
    run_radar(&args)
}

/// The single-target mode: opens the feed and the injection schedule, waits for the radar
/// subscribers, publishes every sample at its deadline and ends with the summary.
fn run_radar(args: &Args) -> anyhow::Result<()> {
    let run_id = RunId::new(&args.run_id)?;
    lifecycle::check_rate_hz(args.rate_hz)?;
    let noise = NoiseSpec::from_cli(args.noise.map(NoisePreset::name), args.noise_std)?;
    let period_ns = (1e9 / args.rate_hz).round() as u64;
    let OpenedFeed {
        mut feed,
        label,
        n_samples,
    } = open_feed(args, noise, period_ns)?;
    let scenario_name: [u8; NAME_LEN] = encode_name(lifecycle::name_prefix(&label))?;
    let schedule = injection_schedule(args, n_samples)?;

    lifecycle::setup_realtime(args.cpu, args.rt_priority);

    let node = services::create_node(&run_id, "emulator")?;
    let lifecycle::RadarPorts {
        radar_service,
        radar,
        truth,
        mut status,
    } = lifecycle::RadarPorts::open(&node, &run_id, args.rate_hz, scenario_name)?;

    // Startup ordering: wait for every expected radar subscriber.
    if !lifecycle::wait_for_subscribers(
        || radar_service.dynamic_config().number_of_subscribers(),
        args.wait_for_subscribers,
        args.wait_timeout_s,
        "radar",
    )? {
        return Ok(());
    }
    status.send_running()?;
    tracing::info!(
        "run '{}', source '{}', {} samples at {} Hz, noise {}, {} radar subscriber(s)",
        run_id,
        label,
        n_samples,
        args.rate_hz,
        if args.csv.is_some() {
            "from the CSV".to_string()
        } else {
            noise.to_string()
        },
        radar_service.dynamic_config().number_of_subscribers()
    );

    // A resumed run: the source is fast-forwarded; pacing counts from the first published seq.
    for _ in 0..args.start_seq.min(n_samples) {
        if feed.next_instant().is_none() {
            break;
        }
    }
    let mut pacer = Pacer::new(period_ns, 2_000_000)?;
    let mut sender = FaultySender {
        radar: &radar,
        truth: &truth,
        held: None,
    };
    let published = publish_samples(
        &mut feed,
        args.start_seq..n_samples,
        &schedule,
        &mut pacer,
        &mut sender,
    )?;

    let lateness = pacer.lateness();
    status.send_finished(published.sent, published.last_sent, &lateness)?;

    let summary = Summary {
        run_id: run_id.to_string(),
        scenario: label.clone(),
        rate_hz: args.rate_hz,
        samples: published.sent,
        dropouts: published.dropouts,
        first_seq: args.start_seq,
        injected: schedule.faults.clone(),
        wake_lateness: lateness,
        stopped_early: published.stopped_early,
    };
    lifecycle::finish(&summary, args.summary_out.as_deref(), args.linger_ms)
}

/// The radar instants of a run, what they are called and how many of them are published.
struct OpenedFeed {
    feed: Feed,
    label: String,
    n_samples: u64,
}

/// Opens the radar instants: the rows of `--csv` up to `--duration` (named after the file), or
/// the scenario's truth sampled every `period_ns` with `noise` (named after the scenario).
fn open_feed(args: &Args, noise: NoiseSpec, period_ns: u64) -> anyhow::Result<OpenedFeed> {
    if let Some(path) = &args.csv {
        let rows = vehicle::radar_csv::read_radar_csv(path)?;
        let t0 = rows.first().map_or(0.0, |r| r.t_s);
        let limit = args.duration.unwrap_or(f64::INFINITY);
        let n_samples = rows
            .iter()
            .take_while(|r| r.t_s - t0 <= limit + 1e-9)
            .count() as u64;
        let label = path
            .file_name()
            .map_or("csv".into(), |n| n.to_string_lossy().into_owned());
        return Ok(OpenedFeed {
            feed: Feed::Csv { rows, t0, next: 0 },
            label,
            n_samples,
        });
    }
    let scenario = ScenarioSet::one_from_cli(&args.scenario)?;
    let duration_s = args.duration.unwrap_or(scenario.duration_s);
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        return Err(BadInput(format!("--duration {duration_s} must be >= 0")).into());
    }
    let period_s = 1.0 / args.rate_hz;
    let source = ScenarioSource::new(&scenario, period_s, args.truth_dt, noise, args.seed)
        .map_err(|e| BadInput(format!("{e:#}")))?;
    Ok(OpenedFeed {
        feed: Feed::Scenario {
            source: Box::new(source),
            period_ns,
            next: 0,
        },
        label: scenario.name.clone(),
        n_samples: (duration_s * args.rate_hz + 1e-6).floor() as u64 + 1,
    })
}

/// Parses `--inject`, checks it and the rest of the run against its `n_samples`
/// ([`check_run_bounds`]) and writes it to `--inject-log`.
fn injection_schedule(args: &Args, n_samples: u64) -> anyhow::Result<Schedule> {
    let schedule = Schedule::parse(args.inject.as_deref().unwrap_or(""), args.rate_hz)
        .map_err(|e| BadInput(e.to_string()))?;
    check_run_bounds(args, n_samples, &schedule)?;
    if let Some(path) = &args.inject_log {
        write_atomic(path, serde_json::to_string(&schedule.faults)?.as_bytes())
            .with_context(|| format!("writing --inject-log {}", path.display()))?;
    }
    Ok(schedule)
}

/// What the publishing loop did.
#[derive(Debug, Default)]
struct Published {
    /// Samples published (a duplicate counts once, a held one when it was built).
    sent: u64,
    last_sent: Option<u64>,
    dropouts: u64,
    /// Termination was requested before the last sample.
    stopped_early: bool,
}

/// Publishes the samples of `seqs` at their deadlines on `pacer` (counted from the first one's),
/// with the faults of `schedule`; stops early when the feed is exhausted or termination is
/// requested.
fn publish_samples(
    feed: &mut Feed,
    seqs: std::ops::Range<u64>,
    schedule: &Schedule,
    pacer: &mut Pacer,
    sender: &mut FaultySender<'_>,
) -> anyhow::Result<Published> {
    let mut published = Published::default();
    let mut base_offset_ns = None;
    let host_id = this_host_id();
    let n_samples = seqs.end;
    for seq in seqs {
        // The instant is computed before sleeping, so the deadline-to-publish path is short.
        let Some((offset_ns, inst)) = feed.next_instant() else {
            break;
        };
        let base = *base_offset_ns.get_or_insert(offset_ns);
        pacer.wait_until_offset(offset_ns.saturating_sub(base));
        if termination_requested() {
            published.stopped_early = true;
            break;
        }
        if schedule.silent(seq) {
            continue;
        }
        if inst.measurement.is_none() {
            published.dropouts += 1;
        }
        let fault = schedule.at(seq);
        let sample = radar_sample(seq, seq + 1 == n_samples, &inst, fault, host_id);
        let truth_sample = truth_sample(seq, &inst);
        published.sent += 1;
        published.last_sent = Some(seq);
        sender.send(sample, truth_sample, fault)?;
    }
    sender.release_held()?;
    Ok(published)
}

/// The radar sample of `inst` at `seq` (`last`: the run's last one), with the position, time or
/// flags `fault` changes, stamped now.
fn radar_sample(
    seq: u64,
    last: bool,
    inst: &RadarInstant,
    fault: Option<FaultKind>,
    host_id: u64,
) -> RadarSample {
    let mut flags = if last { RADAR_LAST } else { 0 };
    let (mut x_m, mut y_m) = match inst.measurement {
        Some(p) => {
            flags |= RADAR_VALID;
            p
        }
        None => {
            flags |= RADAR_DROPOUT;
            (f64::NAN, f64::NAN)
        }
    };
    let mut t_sim_s = inst.t_sim_s;
    match fault {
        Some(FaultKind::Nan) => {
            (x_m, y_m) = (f64::NAN, f64::NAN);
            flags = (flags & RADAR_LAST) | RADAR_VALID;
        }
        Some(FaultKind::Inf) => {
            x_m = f64::INFINITY;
            flags = (flags & RADAR_LAST) | RADAR_VALID;
        }
        Some(FaultKind::Outlier) => x_m += inject::OUTLIER_M,
        Some(FaultKind::Backwards) => t_sim_s -= inject::BACKWARDS_S,
        _ => {}
    }
    let (publish_ns, publish_realtime_ns) = publish_stamp_ns();
    RadarSample {
        seq,
        t_sim_s,
        publish_ns,
        publish_realtime_ns,
        host_id,
        x_m,
        y_m,
        flags,
        _pad: 0,
    }
}

/// The truth sample of `inst` at `seq` (none from a CSV), at its true time whatever the fault.
fn truth_sample(seq: u64, inst: &RadarInstant) -> Option<TruthSample> {
    inst.truth.map(|(state, inputs)| TruthSample {
        seq,
        t_sim_s: inst.t_sim_s,
        state: VehicleState {
            x_m: state.x_m,
            y_m: state.y_m,
            v_mps: state.v_mps,
            psi_rad: state.psi_rad,
            delta_f_rad: inputs.delta_f_rad,
            accel_mps2: inputs.accel_mps2,
        },
    })
}

/// Publishes radar samples and their truth with the ordering faults: a `dup` sample is sent
/// twice, a `reorder` sample waits until the next one is out.
struct FaultySender<'a> {
    radar: &'a Sender<RadarSample>,
    truth: &'a Sender<TruthSample>,
    /// The `reorder` sample waiting for the next one.
    held: Option<(RadarSample, Option<TruthSample>)>,
}

impl FaultySender<'_> {
    /// Publishes `sample` and `truth` (or holds them, `reorder`), then any held sample.
    fn send(
        &mut self,
        sample: RadarSample,
        truth: Option<TruthSample>,
        fault: Option<FaultKind>,
    ) -> anyhow::Result<()> {
        if fault == Some(FaultKind::Reorder) && self.held.is_none() {
            self.held = Some((sample, truth));
            return Ok(());
        }
        self.publish(&sample, &truth)?;
        if fault == Some(FaultKind::Dup) {
            self.radar.send(sample)?;
        }
        self.release_held()
    }

    /// Publishes the held sample, if any.
    fn release_held(&mut self) -> anyhow::Result<()> {
        if let Some((r, t)) = self.held.take() {
            self.publish(&r, &t)?;
        }
        Ok(())
    }

    /// Publishes one radar sample, then its truth.
    fn publish(&self, r: &RadarSample, t: &Option<TruthSample>) -> anyhow::Result<()> {
        self.radar.send(*r)?;
        if let Some(t) = t {
            self.truth.send(*t)?;
        }
        Ok(())
    }
}

/// Where the radar instants come from, with their offsets from the start of pacing.
enum Feed {
    Scenario {
        source: Box<ScenarioSource>,
        period_ns: u64,
        next: u64,
    },
    Csv {
        rows: Vec<vehicle::radar_csv::RadarRow>,
        t0: f64,
        next: usize,
    },
}

impl Feed {
    /// The next instant and its deadline offset in ns (`None` when a CSV is exhausted).
    fn next_instant(&mut self) -> Option<(u64, RadarInstant)> {
        match self {
            Feed::Scenario {
                source,
                period_ns,
                next,
            } => {
                let offset = *next * *period_ns;
                *next += 1;
                Some((offset, source.next_instant()))
            }
            Feed::Csv { rows, t0, next } => {
                let row = rows.get(*next)?;
                *next += 1;
                let offset = ((row.t_s - *t0) * 1e9).round().max(0.0) as u64;
                Some((offset, csv_instant(row)))
            }
        }
    }
}
