//! `recorder`: records a pipeline run as MCAP and/or serves it live to Foxglove.
//!
//! It joins any run id like the monitor: an ordinary subscriber of estimates, truth, the
//! emulator's status, track lists, truth scans, scans and radar (scans after the track lists and
//! truth scans, radar last, so once the emulator counts this radar subscriber, or with `--scene`
//! this scan subscriber, everything else is already subscribed: count the recorder in
//! `--wait-for-subscribers` in both modes). Its
//! subscribers have no listener, so publishers pay no notification for it; this (intake) thread
//! drains them every `--poll-us` and hands each sample to the writer thread over a bounded
//! channel of `--queue-len` samples: encoding, compression and disk never delay the intake, and
//! the intake never blocks a publisher (iceoryx2 never blocks on a subscriber either).
//! A full channel drops the sample and counts it; seq gaps (an overflowed subscriber buffer) are
//! counted too; both are printed at the end and written into the MCAP metadata record
//! `ycoo.recorder`.
//!
//! Besides the JSON records, it writes the run's 3D scene as Foxglove's protobuf `SceneUpdate`s
//! (`/scene/...`; `--no-scene` leaves them out) and, with `--json-poses`, the JSON poses
//! (`/world/...`) the scene replaces (see `recorder::channels`).
//!
//! Log times are CLOCK_REALTIME (the payloads' realtime stamps; see `recorder::writer`), and the
//! file is written in log-time order (a reorder window; see `recorder::sink`). Beside the file
//! the recorder writes a Foxglove layout for the channels this run has (`run.mcap` ->
//! `run.layout.json`, `recorder::layout`); `recorder layout` builds one for any recording.
//!
//! The MCAP file appears whole (temporary file beside it, renamed at the end; see
//! `recorder::sink`). SIGINT/SIGTERM (iceoryx2 swallows them; the latched
//! `termination_requested()` is polled), `--duration-s` or `--until-finished` end the recording
//! cleanly.
//!
//! Exit codes: 0 recorded (see the printed counts for drops), 1 failure (no file left), 2 bad
//! input.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use cli_support::atomic_file::AtomicFile;
use cli_support::exit::BadInput;
use crossbeam_channel::{bounded, Sender as ChanTx, TrySendError};
use iceoryx2::prelude::ZeroCopySend;
use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, termination_requested};
use pipeline_ipc::ports::Poller;
use pipeline_ipc::{services, RunId};
use pipeline_rt::clock::monotonic_ns;
use recorder::live::LiveSink;
use recorder::sink::{McapSink, Sink};
use recorder::stats::IngestStats;
use recorder::taps::{ScanTaps, TapSink};
use recorder::writer::{Sample, Writer, Written};
use wire::payload::{decode_name, PHASE_FINISHED};
use wire::{EmulatorStatus, Estimate, RadarSample, TruthSample};

/// Records a pipeline run as MCAP and/or serves it live on a Foxglove WebSocket.
#[derive(Parser, Debug)]
#[command(
    name = "recorder",
    version,
    subcommand_negates_reqs = true,
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// Run id of the pipeline to record.
    #[arg(long, required = true)]
    run_id: Option<String>,
    /// MCAP file to write (appears whole at the end; a directory is refused).
    #[arg(long, value_name = "FILE.mcap")]
    output: Option<PathBuf>,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM or --until-finished).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Stop by itself once the emulator has published its final status and no sample came for
    /// --drain-ms.
    #[arg(long)]
    until_finished: bool,
    /// With --until-finished: quiet time after the emulator's end before stopping.
    #[arg(long, default_value_t = 500)]
    drain_ms: u64,
    /// Serve the channels live on a Foxglove WebSocket (foxglove.websocket.v1) on 127.0.0.1.
    #[arg(long)]
    foxglove: bool,
    /// Port of the live WebSocket (0: any free port, printed in the log).
    #[arg(long, default_value_t = 8765)]
    foxglove_port: u16,
    /// Samples the writer's channel holds before the intake drops (and counts) new ones.
    #[arg(long, default_value_t = 65_536)]
    queue_len: usize,
    /// Intake poll period in microseconds (radar's subscriber buffer is 64 samples: keep the
    /// period well below 64 radar periods).
    #[arg(long, default_value_t = 2000)]
    poll_us: u64,
    /// Pin the recorder (both threads) to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Also write the JSON poses of the 3D panel (`/world/...`: foxglove.PoseInFrame and
    /// PosesInFrame), which the scene replaces.
    #[arg(long)]
    json_poses: bool,
    /// Leave out the 3D scene (`/scene/...`, `/tf`: foxglove.SceneUpdate in protobuf).
    #[arg(long)]
    no_scene: bool,
    /// The radar's field of view to draw in the scene (`/scene/radar`): the corners of a closed
    /// polygon in the world frame, m (at least three points; the launcher gives a scene's).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "X,Y,X,Y,X,Y,...",
        allow_negative_numbers = true
    )]
    radar_fov: Vec<f64>,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Writes the Foxglove layout of a recording's channels (what the recorder writes beside
    /// each recording), or of a single-target run with the given estimators.
    Layout(LayoutArgs),
}

#[derive(clap::Args, Debug)]
struct LayoutArgs {
    /// The recording whose channels the layout shows.
    #[arg(long, value_name = "FILE.mcap", required_unless_present = "estimators")]
    from: Option<PathBuf>,
    /// Instead of a recording: the channels of a single-target run with these estimators
    /// (`ycoo,luenberger` gives the shipped launch/foxglove/layout.json).
    #[arg(long, value_delimiter = ',', conflicts_with = "from")]
    estimators: Vec<String>,
    /// Where to write the layout (JSON; appears whole).
    #[arg(long)]
    output: PathBuf,
}

fn main() -> ExitCode {
    cli_support::process::main("recorder", &is_input_error, run)
}

/// The input errors of the libraries (exit code 2).
fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
    pipeline_ipc::IpcError::is_input_error(cause)
        || cause
            .downcast_ref::<recorder::RecorderError>()
            .is_some_and(recorder::RecorderError::is_bad_input)
        || cause.is::<recorder::ReadError>()
}

fn run(args: Args) -> anyhow::Result<()> {
    if let Some(Command::Layout(l)) = &args.command {
        return write_layout_of(l);
    }
    record(args)
}

/// `recorder layout`.
fn write_layout_of(args: &LayoutArgs) -> anyhow::Result<()> {
    let topics = match &args.from {
        Some(path) => channels_of(path)?
            .into_iter()
            .map(|c| (c.topic, c.messages))
            .collect(),
        None => {
            let names: Vec<&str> = args.estimators.iter().map(String::as_str).collect();
            if names.iter().any(|n| n.is_empty()) {
                return Err(BadInput("--estimators: an empty name".into()).into());
            }
            recorder::layout::single_target_topics(&names)
        }
    };
    let inputs: Vec<&std::path::Path> = args.from.iter().map(PathBuf::as_path).collect();
    write_layout(&args.output, &inputs, &topics)
}

/// The channels of the recording at `path`; of a recording that ends early (cut short, or damaged
/// after its first message), those read before, with a warning.
fn channels_of(path: &std::path::Path) -> anyhow::Result<Vec<recorder::RecordedChannel>> {
    match recorder::read_channels_mcap(path) {
        Err(recorder::ReadError::Mcap { messages, .. }) if messages > 0 => {
            let run = recorder::read_salvaged_mcap(path)?;
            if let Some(why) = &run.stopped_early {
                tracing::warn!(
                    "{} ends early; the layout shows the channels read before: {why}",
                    path.display()
                );
            }
            Ok(run.channels)
        }
        other => Ok(other?),
    }
}

/// Writes the layout of `topics` to `path` (atomically; not over one of `inputs`).
fn write_layout(
    path: &std::path::Path,
    inputs: &[&std::path::Path],
    topics: &BTreeMap<String, u64>,
) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = AtomicFile::create_checked(path, inputs)
        .with_context(|| format!("creating the layout {}", path.display()))?;
    out.write_all(recorder::layout::layout_text(topics).as_bytes())
        .and_then(|()| out.flush())
        .with_context(|| format!("writing the layout {}", path.display()))?;
    out.commit()
        .with_context(|| format!("writing the layout {}", path.display()))?;
    Ok(())
}

/// Records: checks the command line, starts the sinks and the writer thread, runs the intake
/// until the end, then finishes the files and prints the counts.
fn record(args: Args) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    let (run_id, duration) = checked_args(&args)?;
    if let Some(cpu) = args.cpu {
        if let Err(w) = pipeline_rt::pin_to_cpu(cpu) {
            tracing::warn!("{w}");
        }
    }
    let options = recorder::writer::Options {
        scene: !args.no_scene,
        json_poses: args.json_poses,
        radar_fov: args.radar_fov.chunks(2).map(|p| (p[0], p[1])).collect(),
    };
    let writer = Writer::with_options(sinks(&args)?, options).context("creating the channels")?;
    let clock = writer.clock();
    let (tx, rx) = bounded::<Sample>(args.queue_len);
    let writer_thread = spawn_writer(writer, rx)?;

    let started_ns = monotonic_ns();
    let mut stats = IngestStats::default();
    let intake = ingest(&run_id, &args, duration, &tx, &mut stats);
    drop(tx);
    let writer = writer_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?;
    // A writer failure is the cause of an intake that stopped early: report it first.
    let mut writer = writer.context("writing the recording")?;
    intake?;
    writer.flush().context("writing the recording")?;

    let written = writer.written();
    let mut metadata = metadata(&run_id, &stats, &written, started_ns);
    metadata.insert(
        "realtime_minus_monotonic_ns".into(),
        clock.realtime_minus_monotonic_ns.to_string(),
    );
    writer
        .finish(&metadata)
        .context("finishing the recording")?;
    write_layout_beside(&args, &written)?;
    print_counts(&run_id, &args, &stats, &written);
    Ok(())
}

/// The run id and the duration of the recording, once the command line is checked (bad input
/// otherwise).
fn checked_args(args: &Args) -> anyhow::Result<(RunId, Option<Duration>)> {
    let run_id = args.run_id.as_deref().unwrap_or_default();
    let run_id = RunId::new(run_id).map_err(|e| BadInput(e.to_string()))?;
    if args.output.is_none() && !args.foxglove {
        return Err(
            BadInput("nothing to do: give --output FILE.mcap and/or --foxglove".into()).into(),
        );
    }
    let duration = match args.duration_s {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => return Err(BadInput(format!("--duration-s {s} must be positive")).into()),
        None => None,
    };
    let fov = &args.radar_fov;
    if !fov.is_empty()
        && (fov.len() < 6 || !fov.len().is_multiple_of(2) || fov.iter().any(|v| !v.is_finite()))
    {
        return Err(BadInput(format!(
            "--radar-fov: {} numbers; give at least three X,Y points, every one finite",
            fov.len()
        ))
        .into());
    }
    if args.queue_len == 0 {
        return Err(BadInput("--queue-len must be at least 1".into()).into());
    }
    if !(100..=1_000_000).contains(&args.poll_us) {
        return Err(BadInput(format!(
            "--poll-us {} must be in [100, 1000000]",
            args.poll_us
        ))
        .into());
    }
    Ok((run_id, duration))
}

/// The sinks the command line asks for: the MCAP file (`--output`), then the live view
/// (`--foxglove`).
fn sinks(args: &Args) -> anyhow::Result<Vec<Box<dyn Sink>>> {
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    if let Some(path) = &args.output {
        let sink = McapSink::create(path)
            .with_context(|| format!("creating --output {}", path.display()))?;
        sinks.push(Box::new(sink));
    }
    if args.foxglove {
        let live = LiveSink::start(args.foxglove_port).context("starting the live view")?;
        tracing::info!(
            "live view on ws://{}:{} (Foxglove: Open connection -> Foxglove WebSocket)",
            recorder::live::HOST,
            live.port()
        );
        sinks.push(Box::new(live));
    }
    Ok(sinks)
}

/// Starts the writer thread: it writes every sample of `rx` until the intake drops its end, and
/// hands the writer back (or the first write's failure).
fn spawn_writer(
    writer: Writer,
    rx: crossbeam_channel::Receiver<Sample>,
) -> anyhow::Result<std::thread::JoinHandle<Result<Writer, recorder::RecorderError>>> {
    std::thread::Builder::new()
        .name("writer".into())
        .spawn(move || -> Result<Writer, recorder::RecorderError> {
            let mut writer = writer;
            for sample in rx {
                writer.write(&sample)?;
            }
            Ok(writer)
        })
        .context("starting the writer thread")
}

/// Writes the layout of the recorded channels beside the `--output` file (not beside stdout).
fn write_layout_beside(args: &Args, written: &Written) -> anyhow::Result<()> {
    if let Some(path) = args
        .output
        .as_ref()
        .filter(|p| !cli_support::atomic_file::is_stdout(p))
    {
        let layout = recorder::layout::layout_path_for(path);
        write_layout(&layout, &[path], &written.messages_per_topic)?;
        println!("layout: {}", layout.display());
    }
    Ok(())
}

/// Prints what was received and written (and warns when samples were dropped or missing).
fn print_counts(run_id: &RunId, args: &Args, stats: &IngestStats, written: &Written) {
    print!("recorder: run '{run_id}'\n{}", stats.summary());
    println!(
        "written: {} messages{}",
        written.total(),
        args.output
            .as_ref()
            .map(|p| format!(" to {}", p.display()))
            .unwrap_or_default()
    );
    if stats.dropped_total() > 0 || stats.missing_total() > 0 {
        tracing::warn!(
            dropped = stats.dropped_total(),
            missing = stats.missing_total(),
            "the recording is not complete"
        );
    }
}

fn metadata(
    run_id: &RunId,
    stats: &IngestStats,
    written: &Written,
    started_ns: u64,
) -> BTreeMap<String, String> {
    let mut m = stats.to_metadata();
    m.insert("run_id".into(), run_id.to_string());
    m.insert("recorder_version".into(), env!("CARGO_PKG_VERSION").into());
    m.insert("started_ns".into(), started_ns.to_string());
    m.insert("ended_ns".into(), monotonic_ns().to_string());
    m.insert("written.messages".into(), written.total().to_string());
    for (topic, n) in &written.messages_per_topic {
        m.insert(format!("written.{topic}"), n.to_string());
    }
    m
}

/// Hands samples to the writer and counts what could not be handed over.
struct Intake<'a> {
    tx: &'a ChanTx<Sample>,
    stats: &'a mut IngestStats,
    writer_gone: bool,
    last_sample: Instant,
}

impl TapSink for Intake<'_> {
    fn stats(&mut self) -> &mut IngestStats {
        self.stats
    }

    fn push(&mut self, sample: Sample) {
        Intake::push(self, sample);
    }
}

impl Intake<'_> {
    fn push(&mut self, sample: Sample) {
        self.last_sample = Instant::now();
        match self.tx.try_send(sample) {
            Ok(()) => {}
            Err(TrySendError::Full(s)) => {
                *self.stats.dropped_queue_full.entry(s.kind()).or_insert(0) += 1;
            }
            Err(TrySendError::Disconnected(_)) => self.writer_gone = true,
        }
    }
}

/// Takes every pending sample of `rx`.
fn drain<P: ZeroCopySend + std::fmt::Debug + Copy + 'static>(
    rx: &Poller<P>,
    intake: &mut Intake<'_>,
    mut take: impl FnMut(&mut Intake<'_>, P, u64),
) -> anyhow::Result<()> {
    while let Some(sample) = rx.receive()? {
        take(intake, sample, monotonic_ns());
    }
    Ok(())
}

fn ingest(
    run_id: &RunId,
    args: &Args,
    duration: Option<Duration>,
    tx: &ChanTx<Sample>,
    stats: &mut IngestStats,
) -> anyhow::Result<()> {
    let node = services::create_node(run_id, "recorder")?;
    let estimates = Poller::<Estimate>::new(&services::estimate_service(&node, run_id)?)?;
    let truth = Poller::<TruthSample>::new(&services::truth_service(&node, run_id)?)?;
    let status = Poller::<EmulatorStatus>::new(&services::status_service(&node, run_id)?)?;
    // Multi-target: track lists, truth scans, then scans (the one a `--scene` emulator counts).
    let mut scan_taps = ScanTaps::new(&node, run_id)?;
    let radar = Poller::<RadarSample>::new(&services::radar_service(&node, run_id)?)?;
    tracing::info!(
        "run '{run_id}' subscribed{}",
        args.output
            .as_ref()
            .map(|p| format!(", recording to {}", p.display()))
            .unwrap_or_default()
    );
    let started = Instant::now();
    let poll = Duration::from_micros(args.poll_us);
    let drain_after = Duration::from_millis(args.drain_ms);
    let mut finished = false;
    let mut names: BTreeMap<[u8; wire::payload::NAME_LEN], String> = BTreeMap::new();
    let mut intake = Intake {
        tx,
        stats,
        writer_gone: false,
        last_sample: Instant::now(),
    };
    loop {
        // Radar before truth: the writer time-stamps a truth sample with its radar's publish time.
        drain(&radar, &mut intake, |i, sample, recorded_ns| {
            i.stats.radar.observe(sample.seq);
            i.push(Sample::Radar {
                sample,
                recorded_ns,
            });
        })?;
        drain(&truth, &mut intake, |i, sample, recorded_ns| {
            i.stats.truth.observe(sample.seq);
            i.push(Sample::Truth {
                sample,
                recorded_ns,
            });
        })?;
        drain(&estimates, &mut intake, |i, sample, recorded_ns| {
            let name = names
                .entry(sample.name)
                .or_insert_with(|| decode_name(&sample.name));
            match i.stats.estimates.get_mut(name.as_str()) {
                Some(counter) => counter.observe(sample.seq),
                None => {
                    let mut counter = recorder::stats::SeqCounter::default();
                    counter.observe(sample.seq);
                    i.stats.estimates.insert(name.clone(), counter);
                }
            }
            i.push(Sample::Estimate {
                sample,
                recorded_ns,
            });
        })?;
        scan_taps.drain(&mut intake)?;
        drain(&status, &mut intake, |i, sample, recorded_ns| {
            i.stats.status_received += 1;
            if sample.phase == PHASE_FINISHED {
                finished = true;
            }
            i.push(Sample::Status {
                sample,
                recorded_ns,
            });
        })?;
        if intake.writer_gone {
            tracing::warn!("the writer stopped; ending the intake");
            break;
        }
        if termination_requested() {
            tracing::info!("stop requested");
            break;
        }
        if duration.is_some_and(|d| started.elapsed() >= d) {
            tracing::info!("--duration-s reached");
            break;
        }
        if args.until_finished && finished && intake.last_sample.elapsed() >= drain_after {
            tracing::info!("the emulator finished");
            break;
        }
        std::thread::sleep(poll);
    }
    Ok(())
}

cli_support::flag_test!(Args);
