//! `monitor`: measures a running pipeline. The ingest thread (this one) sleeps in an iceoryx2
//! WaitSet on the estimate and emulator-status events of the run (radar and truth are drained
//! every 5 ms), copies every sample with its receipt time and hands it over a crossbeam channel to the analysis thread
//! ([`monitor::analysis`]), so a slow disk never delays ingest. Estimators are discovered from
//! the estimates themselves (name and algorithm are in the payload).
//!
//! Output in `--out`: report.json, samples.csv, summary.txt (all written atomically); the summary
//! is also printed (stdout). Log lines (start, warnings, slot gaps, the status line each second)
//! go through `tracing` to stderr, filtered by `RUST_LOG` (default `info`). `--print-schema`
//! prints the JSON Schema of report.json (`monitor/report.schema.json`) and exits.
//! `--histogram FILE` also writes each estimator's latency as a cyclictest-style histogram and
//! one HdrHistogram `.hgrm` per estimator beside it; `--per-second FILE.csv` a row per second
//! and estimator or process (see [`monitor::export`]).
//!
//! Hostile input: any process of the user can publish on the run's services. Ingest keeps each
//! sample's publisher (iceoryx2's publisher id and the pid of its node) and drains at most
//! [`DRAIN_BATCH`] samples per port and wake-up; the channel to the analysis is bounded (a slow
//! analysis back-pressures ingest, whose iceoryx2 buffers then overflow, never the heap); the
//! analysis judges every sample ([`monitor::intake`]) and polls for SIGINT/SIGTERM between
//! events, finishing its report within [`STOP_GRACE`] of one.
//!
//! Multi-target runs: the monitor also takes the run's scans (headers only), truth scans and
//! track lists (polled every 5 ms; trackers are discovered from their lists) and writes
//! `scans.csv`, one row per tracker and scan with its GOSPA ([`monitor::multi`]). The slices
//! queued for the analysis are bounded by [`MAX_QUEUED_ELEMENTS`] (ingest waits beyond it).
//!
//! `--tui`: a dashboard ([`monitor::tui`]) on stdout instead of the status line, refreshed every
//! second from a snapshot the analysis builds beside it (ingest never waits for the terminal);
//! `q` or Ctrl-C ends the monitor like SIGINT. Without a terminal, the status line as usual.
//!
//! Exit codes: 0 complete run, 4 report written but the run is incomplete (a radar sample
//! without all its estimates, or no end status), 1 failure, 2 bad input.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use cli_support::atomic_file::write_atomic;
use cli_support::exit::{exit_code_for, BadInput};
use crossbeam_channel::{bounded, Receiver as ChanRx, RecvTimeoutError, Sender as ChanTx};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use monitor::analysis::{Analyzer, AnalyzerConfig};
use monitor::events::Event;
use monitor::export::{cyclictest_histogram, hgrm, hgrm_path, PerSecond, HISTOGRAM_MAX_US};
use monitor::intake::Origin;
use monitor::output::CsvSink;
use monitor::report::Report;
use monitor::tui::terminal::{init_ring_logging, LogRing, TerminalDashboard};
use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, run_waitset, termination_requested};
use pipeline_ipc::{services, RunId};
use pipeline_rt as rt;
use pipeline_rt::clock::monotonic_ns;
use wire::payload::{
    Detection, ScanHeader, TrackEntry, TrackListHeader, TruthScanHeader, TruthVehicle,
};
use wire::{EmulatorStatus, Estimate, RadarSample, TruthSample};

/// Most samples taken from one port per wake-up (a flooding publisher cannot keep ingest in
/// one drain; the rest waits for the next poll, 5 ms later).
const DRAIN_BATCH: usize = 8192;
/// Events the ingest thread may queue ahead of the analysis.
const CHANNEL_CAPACITY: usize = 1 << 16;
/// Slice elements (truth vehicles, tracks) queued for the analysis at most (about 40 MB): beyond
/// it the ingest waits, so a flood of large samples back-pressures iceoryx2, not the heap.
const MAX_QUEUED_ELEMENTS: usize = 1 << 20;
/// After SIGINT/SIGTERM the analysis takes what is queued for at most this long, then finishes.
const STOP_GRACE: Duration = Duration::from_millis(200);

#[derive(Parser, Debug)]
#[command(
    name = "monitor",
    version,
    about = "Measures every estimator of a pipeline run"
)]
struct Args {
    /// Run id that namespaces every service of the pipeline.
    #[arg(long, required_unless_present = "print_schema")]
    run_id: Option<String>,
    /// Output directory (created if needed).
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Comma-separated estimator names that must answer every radar sample from seq 0.
    #[arg(long, value_delimiter = ',')]
    expect_estimators: Vec<String>,
    /// Comma-separated tracker names (multi-target) that must answer every scan from seq 0.
    #[arg(long, value_delimiter = ',')]
    expect_trackers: Vec<String>,
    /// Nominal radar rate (sets the default deadline).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Deadline from radar publish to estimate publish; default: the radar period.
    #[arg(long)]
    deadline_us: Option<f64>,
    /// Longest wait for the last estimates after the emulator's end.
    #[arg(long, default_value_t = 1000)]
    drain_ms: u64,
    /// Stop after this many seconds even if the emulator never finishes.
    #[arg(long)]
    timeout_s: Option<f64>,
    /// Pin to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// SCHED_FIFO priority of the ingest thread only (with mlockall); the analysis thread stays
    /// a normal thread. A refusal is a warning.
    #[arg(long)]
    rt_priority: Option<i32>,
    /// No status line each second.
    #[arg(long)]
    quiet: bool,
    /// Report segment number: the files become report-NNN.json, summary-NNN.txt and
    /// samples-NNN.csv (a restarted monitor writes the next segment, never over the last one).
    #[arg(long)]
    segment: Option<u32>,
    /// Also write the report (atomically, so a kill never leaves a torn file) every this many
    /// seconds while the run goes on.
    #[arg(long)]
    snapshot_every_s: Option<f64>,
    /// Record the monitor's own resident set (VmRSS) every this many seconds into report.json's
    /// `memory` (at most 1024 points: beyond, every other point is dropped and the period
    /// doubles); 0: no series. A soak's report segments show it flat after warm-up.
    #[arg(long, default_value_t = 10.0)]
    rss_every_s: f64,
    /// Print the JSON Schema of report.json and exit.
    #[arg(long)]
    print_schema: bool,
    /// Write each estimator's latency (radar publish -> estimate publish) to FILE as a
    /// cyclictest-style histogram (one row per microsecond) and one HdrHistogram
    /// `<stem>.<estimator>.hgrm` per estimator beside it.
    #[arg(long, value_name = "FILE")]
    histogram: Option<PathBuf>,
    /// Microsecond buckets of the --histogram text (larger latencies count as overflows).
    #[arg(long, default_value_t = HISTOGRAM_MAX_US)]
    histogram_max_us: u64,
    /// Write a CSV with one row per second per estimator and process (received, lost, latency
    /// min/mean/max/p99 in us, CPU % and RSS in KiB).
    #[arg(long, value_name = "FILE.csv")]
    per_second: Option<PathBuf>,
    /// Draw a terminal dashboard on stdout (refreshed every second; `q` or Ctrl-C stops the
    /// monitor like SIGINT) instead of the status line. Without a terminal on stdout, the status
    /// line as without it. With stderr on the same terminal, log lines show in the dashboard and
    /// are printed when it closes.
    #[arg(long)]
    tui: bool,
}

/// The output file names of a segment (or the plain names).
#[derive(Debug, Clone)]
struct OutNames {
    report: PathBuf,
    summary: PathBuf,
    samples: PathBuf,
    scans: PathBuf,
}

impl OutNames {
    fn new(dir: &std::path::Path, segment: Option<u32>) -> Self {
        let name = |stem: &str, ext: &str| match segment {
            Some(n) => dir.join(format!("{stem}-{n:03}.{ext}")),
            None => dir.join(format!("{stem}.{ext}")),
        };
        Self {
            report: name("report", "json"),
            summary: name("summary", "txt"),
            samples: name("samples", "csv"),
            scans: name("scans", "csv"),
        }
    }
}

fn main() -> ExitCode {
    if let Some(code) =
        cli_support::docs::generate_if_asked(<Args as clap::CommandFactory>::command())
    {
        return code;
    }
    let args = Args::parse();
    if args.print_schema {
        print!("{}", monitor::report::schema_json());
        return ExitCode::SUCCESS;
    }
    // Log lines on the terminal the dashboard draws on would tear it: they go to a ring.
    let ring = (args.tui && std::io::stdout().is_terminal() && std::io::stderr().is_terminal())
        .then(|| init_ring_logging("monitor"));
    if ring.is_none() {
        cli_support::logging::init("monitor");
    }
    match run(args, ring) {
        Ok(report) if report.complete => ExitCode::SUCCESS,
        Ok(_) => ExitCode::from(4),
        Err(err) => exit_code_for("monitor", &err, &|c| {
            c.downcast_ref::<pipeline_ipc::IpcError>()
                .is_some_and(pipeline_ipc::IpcError::is_bad_input)
        }),
    }
}

/// Measures the run: checks the command line (every flag before anything is created), prepares
/// `--out` and the analysis (its files, the dashboard), then ingests on this thread while the analysis thread judges, and returns the
/// analysis' report.
fn run(args: Args, ring: Option<LogRing>) -> anyhow::Result<Report> {
    quiet_iceoryx_logs();
    let (run_id, deadline_us) = checked_rate(&args)?;
    checked_outputs(&args)?;
    let snapshot_ns = match args.snapshot_every_s {
        Some(s) if s.is_finite() && s > 0.0 => Some((s * 1e9) as u64),
        Some(s) => return Err(BadInput(format!("--snapshot-every-s {s} must be positive")).into()),
        None => None,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating --out {}", args.out.display()))?;
    if let Some(cpu) = args.cpu {
        if let Err(w) = rt::pin_to_cpu(cpu) {
            tracing::warn!("{w}");
        }
    }
    let names = OutNames::new(&args.out, args.segment);
    let csv = CsvSink::create(&names.samples)
        .with_context(|| format!("creating samples.csv in {}", args.out.display()))?;
    let dashboard = start_dashboard(&args, &run_id, ring.clone());
    let cfg = analyzer_config(&args, &run_id, deadline_us, dashboard.is_some());
    let scans_csv = CsvSink::with_header(&names.scans, &monitor::multi::SCANS_CSV_HEADER)
        .with_context(|| format!("creating scans.csv in {}", args.out.display()))?;
    let mut analyzer =
        Analyzer::new(cfg, Some(csv)).with_trackers(args.expect_trackers.clone(), Some(scans_csv));
    if let Some(path) = &args.per_second {
        let ps = PerSecond::create(path)
            .with_context(|| format!("creating --per-second {}", path.display()))?;
        analyzer = analyzer.with_per_second(ps);
    }
    if let Some(d) = dashboard {
        // The analysis owns it: whatever ends the analysis (the end, an error, a panic) drops it
        // and restores the terminal before the summary is printed. The status line stays in the
        // log only when the log is not on the dashboard's terminal.
        let keep_status_line = !args.quiet && ring.is_none();
        analyzer = analyzer.with_dashboard(move |s| d.publish(s), keep_status_line);
    }
    ingest_and_analyse(&args, &run_id, analyzer, names, snapshot_ns)
}

/// The run id and the deadline [us] (`--deadline-us`, by default the period of `--rate-hz`),
/// once checked (bad input otherwise).
fn checked_rate(args: &Args) -> anyhow::Result<(RunId, f64)> {
    let run_id = RunId::new(args.run_id.as_deref().unwrap_or_default())
        .map_err(|e| BadInput(e.to_string()))?;
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        return Err(BadInput(format!("--rate-hz {} must be positive", args.rate_hz)).into());
    }
    let deadline_us = args.deadline_us.unwrap_or(1e6 / args.rate_hz);
    if !(deadline_us.is_finite() && deadline_us > 0.0) {
        return Err(BadInput(format!("--deadline-us {deadline_us} must be positive")).into());
    }
    Ok((run_id, deadline_us))
}

/// Checks `--rss-every-s` and `--histogram-max-us` (bad input when out of range).
fn checked_outputs(args: &Args) -> anyhow::Result<()> {
    if !(args.rss_every_s.is_finite() && (0.0..=86_400.0).contains(&args.rss_every_s)) {
        return Err(BadInput(format!(
            "--rss-every-s {} must be 0 to 86400",
            args.rss_every_s
        ))
        .into());
    }
    if args.histogram_max_us == 0 || args.histogram_max_us > 10_000_000 {
        return Err(BadInput(format!(
            "--histogram-max-us {} must be 1 to 10000000",
            args.histogram_max_us
        ))
        .into());
    }
    Ok(())
}

/// The analysis' settings from the command line (a status line each second unless `--quiet`
/// without a dashboard).
fn analyzer_config(
    args: &Args,
    run_id: &RunId,
    deadline_us: f64,
    dashboard: bool,
) -> AnalyzerConfig {
    AnalyzerConfig {
        run_id: run_id.to_string(),
        deadline_ns: (deadline_us * 1e3).round() as u64,
        expected: args.expect_estimators.clone(),
        drain_ns: args.drain_ms * 1_000_000,
        status_every_ns: if args.quiet && !dashboard {
            0
        } else {
            1_000_000_000
        },
        sample_proc: true,
        rss_every_s: (args.rss_every_s > 0.0).then_some(args.rss_every_s),
    }
}

/// Starts the analysis thread with `analyzer`, then ingests on this thread (real-time with
/// `--rt-priority`) until the run ends; the analysis always gets to finish its report, which is
/// returned (its failure first, then the ingest's).
fn ingest_and_analyse(
    args: &Args,
    run_id: &RunId,
    analyzer: Analyzer,
    names: OutNames,
    snapshot_ns: Option<u64>,
) -> anyhow::Result<Report> {
    let histogram = args
        .histogram
        .clone()
        .map(|path| (path, args.histogram_max_us));
    let (tx, rx) = bounded::<Event>(CHANNEL_CAPACITY);
    let stop = Arc::new(AtomicBool::new(false));
    let queued = Arc::new(AtomicUsize::new(0));
    let analysis = {
        let stop = Arc::clone(&stop);
        let queued = Arc::clone(&queued);
        std::thread::Builder::new()
            .name("analysis".into())
            .spawn(move || analyse(analyzer, rx, stop, &queued, names, snapshot_ns, histogram))
            .context("starting the analysis thread")?
    };
    // After the analysis thread exists, so that only this (ingest) thread becomes real-time.
    if let Some(prio) = args.rt_priority {
        for w in rt::make_realtime(prio) {
            tracing::warn!("{w} (continuing without it)");
        }
    }
    let ingest_result = ingest(run_id, &tx, &stop, &queued, args.timeout_s);
    // Whatever stopped the ingest, the analysis gets to finish its report (a full channel is
    // drained by it; a finished analysis has dropped its end and the send fails at once).
    let _ = tx.send(Event::Shutdown {
        now_ns: monotonic_ns(),
    });
    drop(tx);
    let report = analysis
        .join()
        .map_err(|_| anyhow::anyhow!("the analysis thread panicked"))??;
    ingest_result?;
    Ok(report)
}

/// `--tui`: the dashboard on stdout, or `None` (no terminal, or it cannot be set up: then the
/// status line, said in a log line).
fn start_dashboard(
    args: &Args,
    run_id: &RunId,
    ring: Option<LogRing>,
) -> Option<TerminalDashboard> {
    if !args.tui {
        return None;
    }
    if !std::io::stdout().is_terminal() {
        tracing::info!("--tui: stdout is not a terminal: the one-line status each second instead");
        return None;
    }
    match TerminalDashboard::start(run_id.as_str(), ring) {
        Ok(d) => Some(d),
        Err(e) => {
            tracing::warn!("--tui: {e}: the one-line status each second instead");
            None
        }
    }
}

/// The next event, or `None` when the run is over for the analysis: the channel closed, or
/// SIGINT/SIGTERM arrived and [`STOP_GRACE`] has passed since (what is queued until then is
/// still taken).
fn next_event(rx: &ChanRx<Event>, stop_by: &mut Option<std::time::Instant>) -> Option<Event> {
    loop {
        if stop_by.is_none() && termination_requested() {
            *stop_by = Some(std::time::Instant::now() + STOP_GRACE);
        }
        if let Some(deadline) = *stop_by {
            return rx.recv_deadline(deadline).ok();
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(event) => return Some(event),
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return None,
        }
    }
}

fn analyse(
    mut analyzer: Analyzer,
    rx: ChanRx<Event>,
    stop: Arc<AtomicBool>,
    queued: &AtomicUsize,
    out: OutNames,
    snapshot_ns: Option<u64>,
    histogram: Option<(PathBuf, u64)>,
) -> anyhow::Result<Report> {
    let mut next_snapshot_ns = snapshot_ns.map(|p| monotonic_ns() + p);
    let mut stop_by = None;
    while let Some(event) = next_event(&rx, &mut stop_by) {
        let elements = event.elements();
        let step = analyzer.handle(event);
        queued.fetch_sub(elements, Ordering::AcqRel);
        for note in &step.notes {
            tracing::info!("{note}");
        }
        if let (Some(next), Some(period)) = (next_snapshot_ns, snapshot_ns) {
            let now = monotonic_ns();
            if now >= next {
                next_snapshot_ns = Some(now + period);
                // Estimates of the last 50 radar seqs may still be in flight: not judged yet.
                write_report(&out.report, &analyzer.report(50))?;
                tracing::debug!("snapshot {}", out.report.display());
            }
        }
        if let Some(line) = step.status_line {
            tracing::info!("{line}");
        }
        if step.done {
            break;
        }
    }
    stop.store(true, Ordering::Release);
    drop(rx);
    if stop_by.is_some() {
        tracing::info!("termination requested: finishing the report");
    }
    let latencies = histogram
        .as_ref()
        .map(|_| analyzer.publish_latencies())
        .unwrap_or_default();
    let (report, csv_error) = analyzer.finish();
    write_report(&out.report, &report)?;
    let table = report.summary_table();
    write_atomic(&out.summary, table.as_bytes())
        .with_context(|| format!("writing {}", out.summary.display()))?;
    print!("{table}");
    if let Some((path, max_us)) = &histogram {
        write_atomic(path, cyclictest_histogram(&latencies, *max_us).as_bytes())
            .with_context(|| format!("writing --histogram {}", path.display()))?;
        for (name, h) in &latencies {
            let hp = hgrm_path(path, name);
            write_atomic(&hp, hgrm(h).as_bytes())
                .with_context(|| format!("writing {}", hp.display()))?;
        }
    }
    if let Some(e) = csv_error {
        return Err(anyhow::Error::new(e).context(format!("writing {}", out.samples.display())));
    }
    Ok(report)
}

/// Writes `report` to `path` atomically (a kill never leaves a torn file).
fn write_report(path: &std::path::Path, report: &Report) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(report).context("serialising the report")?;
    write_atomic(path, json.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// A subscriber (and, for a woken port, its listener) that keeps each sample's publisher.
struct Tap<P: ZeroCopySend + std::fmt::Debug + Copy + 'static> {
    subscriber: Subscriber<ipc::Service, P, ()>,
    listener: Option<Listener<ipc::Service>>,
}

impl<P: ZeroCopySend + std::fmt::Debug + Copy + 'static> Tap<P> {
    /// Subscribes to `service`; with `events`, also listens (the listener first, so that a
    /// sample published in between is still announced).
    fn new(
        service: &publish_subscribe::PortFactory<ipc::Service, P, ()>,
        events: Option<&event::PortFactory<ipc::Service>>,
    ) -> anyhow::Result<Self> {
        let name = service.name().as_str().to_string();
        let listener = match events {
            Some(ev) => Some(
                ev.listener_builder()
                    .create()
                    .map_err(|e| anyhow::anyhow!("create listener {name}: {e:?}"))?,
            ),
            None => None,
        };
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("create subscriber {name}: {e:?}"))?;
        Ok(Self {
            subscriber,
            listener,
        })
    }

    /// Takes up to [`DRAIN_BATCH`] samples into the channel as `make(sample, receipt, origin)`.
    fn drain(&self, tx: &ChanTx<Event>, make: fn(P, u64, Origin) -> Event) -> anyhow::Result<()> {
        if let Some(l) = &self.listener {
            l.try_wait(|_| {})
                .map_err(|e| anyhow::anyhow!("listener try_wait: {e:?}"))?;
        }
        drain_batch(
            || self.subscriber.receive(),
            |sample| {
                let from = origin_of(sample.header());
                let payload = *sample.payload();
                drop(sample);
                // A closed channel means the analysis is over; the rest is dropped.
                let _ = tx.send(make(payload, monotonic_ns(), from));
            },
        )
    }
}

/// A subscriber of a header + slice service (multi-target), polled; keeps each sample's publisher.
struct SliceTap<
    T: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    H: ZeroCopySend + std::fmt::Debug + Copy + 'static,
> {
    subscriber: Subscriber<ipc::Service, [T], H>,
}

impl<
        T: ZeroCopySend + std::fmt::Debug + Copy + 'static,
        H: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    > SliceTap<T, H>
{
    fn new(service: &pipeline_ipc::slices::SliceService<T, H>) -> anyhow::Result<Self> {
        let name = service.name().as_str().to_string();
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("create subscriber {name}: {e:?}"))?;
        Ok(Self { subscriber })
    }

    /// Takes up to [`DRAIN_BATCH`] samples into the channel as `make(header, slice, receipt,
    /// origin)`, waiting while the queued elements exceed [`MAX_QUEUED_ELEMENTS`].
    fn drain(
        &self,
        tx: &ChanTx<Event>,
        queued: &AtomicUsize,
        stop: &AtomicBool,
        make: fn(&H, &[T], u64, Origin) -> Event,
    ) -> anyhow::Result<()> {
        drain_batch(
            || self.subscriber.receive(),
            |sample| {
                let from = origin_of(sample.header());
                let event = make(sample.user_header(), sample.payload(), monotonic_ns(), from);
                drop(sample);
                let n = event.elements();
                // Back-pressure: wait while the analysis holds too many elements.
                loop {
                    let q = queued.load(Ordering::Acquire);
                    if n == 0
                        || q == 0
                        || q + n <= MAX_QUEUED_ELEMENTS
                        || stop.load(Ordering::Acquire)
                    {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                queued.fetch_add(n, Ordering::AcqRel);
                // A closed channel means the analysis is over; the rest is dropped.
                if tx.send(event).is_err() {
                    queued.fetch_sub(n, Ordering::AcqRel);
                }
            },
        )
    }
}

/// The publisher of a sample: iceoryx2's publisher id and the pid of its node (if it has one
/// that fits).
fn origin_of(header: &iceoryx2::service::header::publish_subscribe::Header) -> Origin {
    Origin {
        publisher_id: header.publisher_id().value(),
        node_pid: header
            .node_id()
            .pid::<ipc::Service>()
            .ok()
            .and_then(|p| u32::try_from(p.value()).ok()),
    }
}

/// Hands up to [`DRAIN_BATCH`] samples from `receive` to `take`, stopping early when there are
/// no more.
fn drain_batch<S, E: std::fmt::Debug>(
    mut receive: impl FnMut() -> Result<Option<S>, E>,
    mut take: impl FnMut(S),
) -> anyhow::Result<()> {
    for _ in 0..DRAIN_BATCH {
        let sample = receive().map_err(|e| anyhow::anyhow!("receive: {e:?}"))?;
        let Some(sample) = sample else {
            break;
        };
        take(sample);
    }
    Ok(())
}

/// The run's subscribers, in the order [`Taps::subscribe`] creates them.
struct Taps {
    estimates: Tap<Estimate>,
    truth: Tap<TruthSample>,
    status: Tap<EmulatorStatus>,
    lists: SliceTap<TrackEntry, TrackListHeader>,
    truth_scans: SliceTap<TruthVehicle, TruthScanHeader>,
    scans: SliceTap<Detection, ScanHeader>,
    radar: Tap<RadarSample>,
}

/// What woke the ingest: the 5 ms poll (which drains every port), an estimate or status event,
/// the 100 ms tick.
struct Woken {
    poll: bool,
    estimate: bool,
    status: bool,
    tick: bool,
}

impl Taps {
    /// Subscribes to every service of the run that the monitor takes.
    fn subscribe(node: &Node<ipc::Service>, run_id: &RunId) -> anyhow::Result<Self> {
        // Estimates first: once the emulator sees every radar subscriber, the monitor already
        // listens to every estimate.
        let estimates = Tap::new(
            &services::estimate_service(node, run_id)?,
            Some(&services::event_service(node, run_id, services::ESTIMATE)?),
        )?;
        let truth = Tap::new(&services::truth_service(node, run_id)?, None)?;
        let status = Tap::new(
            &services::status_service(node, run_id)?,
            Some(&services::event_service(node, run_id, services::STATUS)?),
        )?;
        // Multi-target: track lists before scans (once the emulator sees this process subscribed
        // to the scans, it already takes every list), truth scans between.
        let lists = SliceTap::new(&services::tracks_service(node, run_id)?)?;
        let truth_scans = SliceTap::new(&services::truth_scan_service(node, run_id)?)?;
        let scans = SliceTap::new(&services::scan_service(node, run_id)?)?;
        let radar = Tap::new(&services::radar_service(node, run_id)?, None)?;
        Ok(Self {
            estimates,
            truth,
            status,
            lists,
            truth_scans,
            scans,
            radar,
        })
    }

    /// Drains the ports `woken` calls for into the channel (every port on the poll), then sends
    /// a tick if it is one.
    fn drain(
        &self,
        woken: &Woken,
        tx: &ChanTx<Event>,
        queued: &AtomicUsize,
        stop: &AtomicBool,
    ) -> anyhow::Result<()> {
        if woken.poll {
            self.radar.drain(tx, |sample, recv_ns, from| Event::Radar {
                sample,
                recv_ns,
                from,
            })?;
        }
        if woken.poll || woken.estimate {
            self.estimates
                .drain(tx, |sample, recv_ns, from| Event::Estimate {
                    sample,
                    recv_ns,
                    from,
                })?;
        }
        if woken.poll {
            self.truth.drain(tx, |sample, recv_ns, from| Event::Truth {
                sample,
                recv_ns,
                from,
            })?;
            self.drain_multi_target(tx, queued, stop)?;
        }
        if woken.poll || woken.status {
            self.status
                .drain(tx, |sample, recv_ns, from| Event::Status {
                    sample,
                    recv_ns,
                    from,
                })?;
        }
        if woken.tick {
            let _ = tx.send(Event::Tick {
                now_ns: monotonic_ns(),
            });
        }
        Ok(())
    }

    /// Drains the scans, then their truth, then the lists (a list usually finds its truth).
    fn drain_multi_target(
        &self,
        tx: &ChanTx<Event>,
        queued: &AtomicUsize,
        stop: &AtomicBool,
    ) -> anyhow::Result<()> {
        self.scans
            .drain(tx, queued, stop, |h, d, recv_ns, from| Event::Scan {
                header: *h,
                detections: d.len(),
                recv_ns,
                from,
            })?;
        self.truth_scans
            .drain(tx, queued, stop, |h, v, recv_ns, from| Event::TruthScan {
                scan: Box::new(monitor::multi::TruthScan {
                    header: *h,
                    vehicles: v.to_vec(),
                }),
                recv_ns,
                from,
            })?;
        self.lists
            .drain(tx, queued, stop, |h, t, recv_ns, from| Event::TrackList {
                list: Box::new(monitor::multi::TrackList {
                    header: *h,
                    tracks: t.to_vec(),
                }),
                recv_ns,
                from,
            })
    }
}

/// Ingests the run until the analysis stops it or `timeout_s` passes: subscribes, then sleeps in
/// a WaitSet on the estimate and status events, a 5 ms poll and a 100 ms tick, draining on each
/// wake-up what woke it.
fn ingest(
    run_id: &RunId,
    tx: &ChanTx<Event>,
    stop: &AtomicBool,
    queued: &AtomicUsize,
    timeout_s: Option<f64>,
) -> anyhow::Result<()> {
    let node = services::create_node(run_id, "monitor")?;
    let taps = Taps::subscribe(&node, run_id)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("create waitset: {e:?}"))?;
    let (Some(est_listener), Some(status_listener)) =
        (&taps.estimates.listener, &taps.status.listener)
    else {
        anyhow::bail!("the estimate and status taps have listeners");
    };
    let g_est = waitset
        .attach_notification(est_listener)
        .map_err(|e| anyhow::anyhow!("attach: {e:?}"))?;
    let g_status = waitset
        .attach_notification(status_listener)
        .map_err(|e| anyhow::anyhow!("attach: {e:?}"))?;
    // Radar and truth are not latency-critical here: they are drained every `poll` (5 ms, well
    // inside their subscriber buffers), so the monitor wakes at the radar rate only for the
    // estimates and does not compete with the emulator on its core at every radar instant. The
    // poll also drains the estimates and the status: iceoryx2 0.10's event can lose a wake-up
    // (see `estimator-run`), and a lost one must not stall the monitor.
    let poll = waitset
        .attach_interval(Duration::from_millis(5))
        .map_err(|e| anyhow::anyhow!("attach interval: {e:?}"))?;
    let tick = waitset
        .attach_interval(Duration::from_millis(100))
        .map_err(|e| anyhow::anyhow!("attach interval: {e:?}"))?;
    tracing::info!("run '{run_id}' listening");
    let start_ns = monotonic_ns();
    let timeout_ns = timeout_s.map(|s| (s.max(0.0) * 1e9) as u64);
    let mut failure: Option<anyhow::Error> = None;
    let on_event = |id: WaitSetAttachmentId<ipc::Service>| {
        let woken = Woken {
            poll: id.has_event_from(&poll),
            estimate: id.has_event_from(&g_est),
            status: id.has_event_from(&g_status),
            tick: id.has_event_from(&tick),
        };
        if let Err(e) = taps.drain(&woken, tx, queued, stop) {
            failure = Some(e);
            return CallbackProgression::Stop;
        }
        let timed_out = timeout_ns.is_some_and(|t| monotonic_ns().saturating_sub(start_ns) > t);
        if stop.load(Ordering::Acquire) || timed_out {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    };
    run_waitset(&waitset, on_event)?;
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
