//! The one launcher of the pipeline: the start order, the stop order and the clean-up, written
//! once for `pipeline-launch` (behind `launch/run.sh` and `bench/peers/live.sh`), the soak
//! supervisor and the integration tests.
//!
//! Inputs ([`check_source`]): the scenario or the measurement CSV is read once before anything
//! is created, so that a bad file is an error naming its line, not a failed run.
//!
//! Start ([`Pipeline::start`]): the stale iceoryx2 resources of the run id are removed; the
//! monitor starts (it subscribes to estimates before radar); then every estimator (each creates
//! its estimate publisher before its radar subscriber) and every extra peer process; then the
//! emulator with `--wait-for-subscribers` = estimators + peers + 1 (the monitor), so the first
//! radar sample is published only when everyone is connected.
//!
//! Stop ([`Pipeline::finish`]): while the emulator runs, an estimator that dies is a failure at
//! once; then the emulator's exit; then the monitor, which ends by itself once every expected
//! estimator answered the last radar sample (SIGTERM after [`Timeouts::monitor`]); then SIGTERM to
//! the estimators and peers, up to [`Timeouts::stop_grace`] for their exit, SIGKILL to
//! stragglers. Dropping the [`Pipeline`] (also on an error or a panic) stops whatever still runs
//! the same way and removes the run's iceoryx2 resources (`/dev/shm/iox2_*`, `/tmp/iceoryx2`).
//!
//! Recording ([`RecorderSpec`]): the `recorder` starts after the estimators, peers and trackers
//! (it subscribes to radar last, so once the emulator counts it everything else of it is
//! subscribed) and before the emulator, which counts it as one more radar subscriber. It is not
//! counted in multi-target runs: it does not subscribe to scans (it records the emulator's status
//! there, nothing else). It runs with `--until-finished`, so it ends by itself once the emulator
//! published its final status; [`Pipeline::finish`] waits for it after the monitor (SIGTERM after
//! [`Timeouts::monitor`]; SIGTERM also ends a recording cleanly). It is pinned to the monitor's
//! CPU unless [`RecorderSpec::cpu`] says otherwise. A recorder that fails while the emulator runs
//! (e.g. its port is taken) fails the run at once, like a dead estimator. The MCAP file appears
//! whole (the recorder writes a temporary file and renames it); [`recording_counts`] reads its
//! message counts back for the run's summary and [`read_recording`] every message's seq.
//!
//! Multi-target runs ([`TrackerSpec`]): every `tracker-run` starts after the estimators (each
//! creates its track-list publisher before its scan subscriber) and counts as a subscriber the
//! emulator waits for (with `--scene` it counts scan subscribers: trackers + the monitor); the
//! monitor gets `--expect-trackers`; trackers are stopped like the estimators.
//!
//! The dashboard ([`PipelineSpec::tui`], `pipeline-launch --tui`): the monitor gets `--tui` and
//! the launcher's terminal (stdin, stdout and stderr inherited, [`Logs::Terminal`]: no
//! `monitor.log` / `monitor.stdout`), and the launcher's own stderr goes to `launcher.log` until
//! every process has ended (its log lines would tear the dashboard), then back to the terminal.
//! Every other process logs to its files as usual. The monitor ending while the emulator's feed
//! still runs (the user quit the dashboard with `q`, or the monitor failed) ends the run: the
//! same stop as on SIGINT/SIGTERM ([`Pipeline::stop_everything`]), [`Outcome::monitor_quit`].
//! The feed is over once the emulator has printed its summary (its one stdout line, in
//! `emulator.stdout`; it gets [`FEED_END_WAIT`] for it) and lingers, or when the monitor's report
//! is complete; a monitor ending then ended by itself, the run goes on to the usual stop order.
//!
//! Files in the out directory, per process label (`monitor`, `emulator`, `estimator-NAME`,
//! `tracker-NAME`, `recorder`):
//! `LABEL.log` (stderr) and `LABEL.stdout`; the emulator's summary goes to `emulator.json`, the
//! monitor writes `report.json`, `samples.csv` and `summary.txt`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use estimator_core::estimate::Algo;
use multi_target::adapter::TrackAlgo;
use pipeline_ipc::housekeeping::{list_services, quiet_iceoryx_logs, remove_stale, CleanupReport};
use pipeline_ipc::RunId;

use crate::process::{code_of, stop_all, Logs, Process, Signal, StderrToFile};
use crate::LaunchError;

/// The monitor's exit code for "report written, but a radar sample lacks an estimate".
pub const MONITOR_INCOMPLETE: i32 = 4;

/// Label of the monitor process.
pub const MONITOR: &str = "monitor";
/// Label of the emulator process.
pub const EMULATOR: &str = "emulator";
/// Label of the recorder process.
pub const RECORDER: &str = "recorder";
/// The figure of a recorded run in its output directory (`recorder::plot::plot_file`).
pub const PLOT_FILE: &str = "plot.png";
/// How long a monitor that ended on the terminal waits for the emulator's summary before its end
/// counts as the user's stop ([`Outcome::monitor_quit`]).
pub const FEED_END_WAIT: Duration = Duration::from_millis(500);
/// The launcher's own log while the monitor owns the terminal ([`PipelineSpec::tui`]).
pub const LAUNCHER_LOG: &str = "launcher.log";

/// The label (and log file stem) of the estimator or peer named `name`.
pub fn estimator_label(name: &str) -> String {
    format!("estimator-{name}")
}

/// One `estimator-run` process.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorSpec {
    /// Its name on the wire (and in the report).
    pub name: String,
    /// Its algorithm.
    pub algo: Algo,
    /// Must it answer every radar sample from seq 0 (passed to the monitor's
    /// `--expect-estimators`)? A late joiner or a deliberately stalled one is not.
    pub expected: bool,
    /// Arguments for this estimator only (after [`PipelineSpec::estimator_args`]).
    pub args: Vec<String>,
}

impl EstimatorSpec {
    /// An expected estimator without extra arguments.
    pub fn new(name: &str, algo: Algo) -> Self {
        Self {
            name: name.to_string(),
            algo,
            expected: true,
            args: Vec::new(),
        }
    }

    /// Parses `ALGO` or `NAME=ALGO` (the `--estimators` entries of `launch/run.sh`).
    pub fn parse(entry: &str) -> Result<Self, LaunchError> {
        let (name, algo) = parse_entry(entry, |a| a.parse::<Algo>().map_err(|e| e.to_string()))?;
        Ok(Self::new(name, algo))
    }
}

/// How an estimator of `algo` starts in a live run: a filter acquires from the measurements, as
/// on a real radar (`--acquire`, the span `estimate replay` uses); the paper's observers, which
/// assume the true initial state, get `given` (`--scenario S` or `--init X,Y,V,PSI`).
pub fn estimator_start(algo: Algo, given: &[String]) -> Vec<String> {
    if algo.acquires() {
        vec![
            "--acquire".into(),
            estimator_core::intake::DEFAULT_ACQUISITION_SPAN_S.to_string(),
        ]
    } else {
        given.to_vec()
    }
}

/// The label (and log file stem) of the tracker named `name`.
pub fn tracker_label(name: &str) -> String {
    format!("tracker-{name}")
}

/// One `tracker-run` process (multi-target).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerSpec {
    /// Its name on the wire (and in the report).
    pub name: String,
    /// The filter of each track (`tracker-run --algo`).
    pub algo: TrackAlgo,
    /// Must it answer every scan from seq 0 (the monitor's `--expect-trackers`)?
    pub expected: bool,
    /// Arguments for this tracker only (after [`PipelineSpec::tracker_args`]).
    pub args: Vec<String>,
    /// One shard of a sharded tracker (`tracker-run --shard I/K`, its x range in
    /// [`TrackerSpec::args`]): it publishes as `NAME.IofK` and logs as `tracker-NAME.IofK`; the
    /// monitor judges the union of the K shards under `NAME`.
    pub shard: Option<tracker_shard::ShardSpec>,
}

impl TrackerSpec {
    /// Its process label (and log file stem): `tracker-NAME`, or `tracker-NAME.IofK` for a shard.
    pub fn label(&self) -> String {
        match self.shard {
            Some(spec) => tracker_label(&tracker_shard::shard_name(&self.name, spec)),
            None => tracker_label(&self.name),
        }
    }

    /// The K shards of this tracker over the x range `x_range_m` (`x_min,x_max`, m).
    pub fn shards(&self, count: usize, x_range_m: (f64, f64)) -> Vec<TrackerSpec> {
        (0..count)
            .filter_map(|i| tracker_shard::ShardSpec::new(i, count).ok())
            .map(|spec| {
                let mut t = self.clone();
                t.shard = Some(spec);
                t.args.extend([
                    "--shard".into(),
                    spec.to_string(),
                    format!("--shard-x-range={},{}", x_range_m.0, x_range_m.1),
                ]);
                t
            })
            .collect()
    }

    /// A tracker named `name`, expected to answer every scan.
    pub fn new(name: &str, algo: TrackAlgo) -> Self {
        Self {
            name: name.to_string(),
            algo,
            expected: true,
            args: Vec::new(),
            shard: None,
        }
    }

    /// Parses `ALGO` or `NAME=ALGO` like [`EstimatorSpec::parse`], ALGO one of
    /// [`TrackAlgo::names`] (`ycoo` and `luenberger` cannot start tracks and are refused).
    pub fn parse(entry: &str) -> Result<Self, LaunchError> {
        let (name, algo) = parse_entry(entry, |a| a.parse::<TrackAlgo>())?;
        Ok(Self::new(name, algo))
    }
}

/// `ALGO` or `NAME=ALGO` (the name defaults to the algorithm's), the algorithm read by `algo`;
/// the name follows the wire's rule ([`wire::payload::encode_instance_name`]).
fn parse_entry<A>(
    entry: &str,
    algo: impl Fn(&str) -> Result<A, String>,
) -> Result<(&str, A), LaunchError> {
    let (name, algo_name) = entry.split_once('=').unwrap_or((entry, entry));
    let bad = |reason: String| LaunchError::BadEstimator {
        entry: entry.to_string(),
        reason,
    };
    if entry.is_empty() {
        return Err(bad(
            "an empty entry (',' at the start or end, or ',,')".into()
        ));
    }
    if name.is_empty() {
        return Err(bad("the name before '=' is empty".into()));
    }
    // The wire's one rule for instance names (they also name log files and iceoryx2 nodes).
    wire::payload::encode_instance_name(name).map_err(|e| bad(e.to_string()))?;
    Ok((name, algo(algo_name).map_err(bad)?))
}

/// An extra estimator process that speaks the wire ABI (e.g. the Python peer of
/// `bench/peers/live.sh`); started after the estimators, counted as a radar subscriber.
#[derive(Debug, Clone, PartialEq)]
pub struct PeerSpec {
    /// Its name on the wire.
    pub name: String,
    /// The program to run.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
    /// Passed to the monitor's `--expect-estimators`.
    pub expected: bool,
}

/// The `recorder` of a run: an MCAP file and/or the Foxglove live view (at least one of them).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecorderSpec {
    /// The MCAP file (`--output`; appears whole at the end).
    pub output: Option<PathBuf>,
    /// Serve the live view on this port of 127.0.0.1 (`--foxglove --foxglove-port P`; 0: any
    /// free port, printed in `recorder.log`).
    pub foxglove_port: Option<u16>,
    /// Its CPU; `None`: the monitor's ([`Cpus::monitor`], so unpinned when the monitor is).
    pub cpu: Option<usize>,
    /// Further `recorder` arguments (e.g. `--poll-us 1000`).
    pub args: Vec<String>,
}

/// CPUs to pin the processes to (`--cpu` of each binary); `None` leaves a process unpinned.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cpus {
    /// The emulator's CPU.
    pub emulator: Option<usize>,
    /// The monitor's CPU.
    pub monitor: Option<usize>,
    /// The CPU of every estimator and tracker.
    pub estimators: Option<usize>,
}

/// How long [`Pipeline::finish`] waits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    /// For the emulator to end (its duration plus start-up); `None`: no limit.
    pub emulator: Option<Duration>,
    /// For the monitor to end by itself after the emulator ended.
    pub monitor: Duration,
    /// Between SIGTERM and SIGKILL.
    pub stop_grace: Duration,
}

impl Default for Timeouts {
    fn default() -> Self {
        Self {
            emulator: None,
            monitor: Duration::from_secs(30),
            stop_grace: Duration::from_secs(5),
        }
    }
}

/// Everything a pipeline run needs. The launcher adds the arguments it owns (`--run-id`,
/// `--out`, `--expect-estimators`, `--algo`, `--name`, `--wait-for-subscribers`,
/// `--summary-out`, `--rate-hz`, `--cpu`, `--rt-priority`); the rest is given here.
#[derive(Debug, Clone)]
pub struct PipelineSpec {
    /// The run id of every process.
    pub run_id: RunId,
    /// Where the report and the logs go (created).
    pub out_dir: PathBuf,
    /// Where `monitor`, `estimator-run` and `sensor-emulator` are.
    pub bin_dir: PathBuf,
    /// The `estimator-run` processes.
    pub estimators: Vec<EstimatorSpec>,
    /// Arguments of every estimator (e.g. `--scenario S` or `--init ..`, `--wait`, `--dt`).
    pub estimator_args: Vec<String>,
    /// Extra estimator processes that speak the wire ABI.
    pub peers: Vec<PeerSpec>,
    /// Multi-target trackers (`tracker-run`).
    pub trackers: Vec<TrackerSpec>,
    /// Arguments of every tracker (e.g. `--meas-sigma-m`, `--p-detect`, `--threads`, `--wait`).
    pub tracker_args: Vec<String>,
    /// The emulator's feed and options (e.g. `--scenario S --noise paper --seed 1 --duration 10`).
    pub emulator_args: Vec<String>,
    /// The monitor's options (e.g. `--quiet`, `--timeout-s 100`).
    pub monitor_args: Vec<String>,
    /// Passed as `--rate-hz` to the monitor, the estimators and the emulator.
    pub rate_hz: Option<f64>,
    /// CPUs to pin the processes to.
    pub cpus: Cpus,
    /// SCHED_FIFO priority for the monitor's ingest thread, the estimators and the emulator.
    pub rt_priority: Option<i32>,
    /// The recorder, if the run is recorded or viewed live.
    pub recorder: Option<RecorderSpec>,
    /// The monitor's dashboard on the launcher's terminal (`--tui`; see the module docs).
    pub tui: bool,
    /// How long [`Pipeline::finish`] waits.
    pub timeouts: Timeouts,
}

impl PipelineSpec {
    /// A spec with no processes, no pinning and the default timeouts.
    pub fn new(run_id: RunId, out_dir: impl Into<PathBuf>, bin_dir: impl Into<PathBuf>) -> Self {
        Self {
            run_id,
            out_dir: out_dir.into(),
            bin_dir: bin_dir.into(),
            estimators: Vec::new(),
            estimator_args: Vec::new(),
            peers: Vec::new(),
            trackers: Vec::new(),
            tracker_args: Vec::new(),
            emulator_args: Vec::new(),
            monitor_args: Vec::new(),
            rate_hz: None,
            cpus: Cpus::default(),
            rt_priority: None,
            recorder: None,
            tui: false,
            timeouts: Timeouts::default(),
        }
    }

    /// Subscribers the emulator waits for: every estimator, every peer, every tracker, the
    /// monitor and the recorder (radar subscribers, or scan subscribers with `--scene`; the
    /// recorder subscribes to both).
    pub fn radar_subscribers(&self) -> usize {
        let recorder = usize::from(self.recorder_counted());
        self.estimators.len() + self.peers.len() + self.trackers.len() + 1 + recorder
    }

    /// Is the recorder one of the subscribers the emulator waits for? Whenever it runs (it
    /// subscribes to radar and to scans, after everything else it records).
    pub fn recorder_counted(&self) -> bool {
        self.recorder.is_some()
    }

    /// Names the monitor must see answer every radar sample.
    pub fn expected_names(&self) -> Vec<&str> {
        let est = self.estimators.iter().filter(|e| e.expected);
        let peers = self.peers.iter().filter(|p| p.expected);
        est.map(|e| e.name.as_str())
            .chain(peers.map(|p| p.name.as_str()))
            .collect()
    }

    fn common(&self, cpu: Option<usize>) -> Vec<String> {
        let mut a = vec!["--run-id".to_string(), self.run_id.to_string()];
        if let Some(r) = self.rate_hz {
            a.extend(["--rate-hz".into(), r.to_string()]);
        }
        if let Some(c) = cpu {
            a.extend(["--cpu".into(), c.to_string()]);
        }
        if let Some(p) = self.rt_priority {
            a.extend(["--rt-priority".into(), p.to_string()]);
        }
        a
    }

    /// The monitor's command line.
    pub fn monitor_argv(&self) -> Vec<String> {
        let mut a = self.common(self.cpus.monitor);
        a.extend(["--out".into(), self.out_dir.display().to_string()]);
        let expected = self.expected_names();
        if !expected.is_empty() {
            a.extend(["--expect-estimators".into(), expected.join(",")]);
        }
        let mut trackers: Vec<&str> = self
            .trackers
            .iter()
            .filter(|t| t.expected)
            .map(|t| t.name.as_str())
            .collect();
        // A sharded tracker's K processes are one tracker to the monitor.
        trackers.dedup();
        if !trackers.is_empty() {
            a.extend(["--expect-trackers".into(), trackers.join(",")]);
        }
        if self.tui {
            a.push("--tui".into());
        }
        a.extend(self.monitor_args.iter().cloned());
        a
    }

    /// The command line of estimator `e`.
    pub fn estimator_argv(&self, e: &EstimatorSpec) -> Vec<String> {
        let mut a = vec![
            "--algo".to_string(),
            e.algo.name().to_string(),
            "--name".into(),
            e.name.clone(),
        ];
        a.extend(self.common(self.cpus.estimators));
        a.extend(self.estimator_args.iter().cloned());
        a.extend(e.args.iter().cloned());
        a
    }

    /// The command line of tracker `t`.
    pub fn tracker_argv(&self, t: &TrackerSpec) -> Vec<String> {
        let mut a = vec![
            "--algo".to_string(),
            t.algo.name().to_string(),
            "--name".into(),
            t.name.clone(),
        ];
        a.extend(self.common(self.cpus.estimators));
        a.extend(self.tracker_args.iter().cloned());
        a.extend(t.args.iter().cloned());
        a
    }

    /// The recorder's command line (`None` without a recorder): `--until-finished`, so it ends
    /// by itself after the emulator's final status.
    pub fn recorder_argv(&self) -> Option<Vec<String>> {
        let r = self.recorder.as_ref()?;
        let mut a = vec![
            "--run-id".to_string(),
            self.run_id.to_string(),
            "--until-finished".into(),
        ];
        if let Some(out) = &r.output {
            a.extend(["--output".into(), out.display().to_string()]);
        }
        if let Some(port) = r.foxglove_port {
            a.extend([
                "--foxglove".into(),
                "--foxglove-port".into(),
                port.to_string(),
            ]);
        }
        if let Some(c) = r.cpu.or(self.cpus.monitor) {
            a.extend(["--cpu".into(), c.to_string()]);
        }
        a.extend(r.args.iter().cloned());
        Some(a)
    }

    /// The emulator's command line, waiting for `wait_for_subscribers` radar subscribers and
    /// writing its summary to `summary_out`.
    pub fn emulator_argv(&self, wait_for_subscribers: usize, summary_out: &Path) -> Vec<String> {
        let mut a = self.common(self.cpus.emulator);
        a.extend([
            "--wait-for-subscribers".into(),
            wait_for_subscribers.to_string(),
            "--summary-out".into(),
            summary_out.display().to_string(),
        ]);
        a.extend(self.emulator_args.iter().cloned());
        a
    }
}

/// Makes SIGINT and SIGTERM set the flag of [`stop_requested`] instead of ending the launcher,
/// so that it still stops its children and cleans the run: the one shutdown flag of
/// `cli_support::shutdown`, which the offline commands poll too. If the handlers cannot be
/// installed, a signal ends the launcher as before (logged).
pub fn install_stop_signals() {
    if let Err(e) = cli_support::shutdown::install() {
        tracing::warn!("{e}: SIGINT/SIGTERM will end the launcher without stopping the run");
    }
}

/// True once SIGINT or SIGTERM arrived (after [`install_stop_signals`]).
pub fn stop_requested() -> bool {
    cli_support::shutdown::requested()
}

/// Reads the input file the emulator and the estimators will read, the way they read it, so
/// that a bad one is bad input before anything is created or started: the measurement CSV
/// when there is one, else the scenario (a built-in name, FILE or FILE#NAME naming exactly one).
/// The error names the file, the line and the field or column.
pub fn check_source(scenario: &str, csv: Option<&Path>) -> Result<(), LaunchError> {
    match csv {
        Some(path) => vehicle::radar_csv::read_radar_csv(path).map(drop)?,
        None => vehicle::scenario::ScenarioSet::one_from_cli(scenario).map(drop)?,
    }
    Ok(())
}

/// Removes the iceoryx2 resources of the run's dead nodes; logs the outcome.
pub fn clean_run(run: &RunId) -> Result<CleanupReport, LaunchError> {
    quiet_iceoryx_logs();
    let report = remove_stale(run)?;
    if report.removed > 0 || report.failed > 0 {
        tracing::debug!(
            run = %run,
            removed = report.removed,
            failed = report.failed,
            "stale iceoryx2 resources cleaned"
        );
    }
    Ok(report)
}

/// The run's services that still exist.
pub fn services_left(run: &RunId) -> Vec<String> {
    quiet_iceoryx_logs();
    list_services(run).unwrap_or_else(|e| vec![format!("(cannot list: {e})")])
}

/// Cleans a run's iceoryx2 resources when dropped (for runs whose processes someone else
/// starts, e.g. a script under test).
#[derive(Debug)]
pub struct RunCleanup(pub RunId);

impl Drop for RunCleanup {
    fn drop(&mut self) {
        if let Err(e) = clean_run(&self.0) {
            tracing::warn!(run = %self.0, "clean-up failed: {e}");
        }
    }
}

/// The messages per topic of a finished recording, as its writer counted them (the MCAP
/// metadata record `ycoo.recorder`; cheap: no message is parsed). Topics with no message are
/// left out.
pub fn recording_counts(path: &Path) -> Result<BTreeMap<String, u64>, LaunchError> {
    let meta = recorder::read_recorder_metadata(path).map_err(|source| LaunchError::Recording {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(meta
        .iter()
        .filter_map(|(k, v)| Some((k.strip_prefix("written.")?, v.parse::<u64>().ok()?)))
        .filter(|(topic, n)| topic.starts_with('/') && *n > 0)
        .map(|(topic, n)| (topic.to_string(), n))
        .collect())
}

/// What a recording holds, read back message by message with the recorder's readers.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordingContents {
    /// The seq of every `/radar` message, in publish order.
    pub radar_seqs: Vec<u64>,
    /// Per estimator name: the seq of every `/estimate/<name>` message, in publish order.
    pub estimate_seqs: BTreeMap<String, Vec<u64>>,
}

/// Reads every radar and estimate message of the recording at `path`.
pub fn read_recording(path: &Path) -> Result<RecordingContents, LaunchError> {
    let err = |source| LaunchError::Recording {
        path: path.to_path_buf(),
        source,
    };
    let radar_seqs = recorder::read_radar_mcap(path)
        .map_err(err)?
        .iter()
        .map(|r| r.seq)
        .collect();
    let mut estimate_seqs: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for e in recorder::read_estimates_mcap(path).map_err(err)? {
        estimate_seqs.entry(e.name).or_default().push(e.seq);
    }
    Ok(RecordingContents {
        radar_seqs,
        estimate_seqs,
    })
}

/// How a finished run went.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// How the emulator exited (`None`: it was never started or did not end).
    pub emulator: Option<ExitStatus>,
    /// How the monitor exited (`None`: it was never started or did not end).
    pub monitor: Option<ExitStatus>,
    /// The monitor did not end by itself within [`Timeouts::monitor`] and got SIGTERM.
    pub monitor_stopped: bool,
    /// Every estimator and peer with its exit status after SIGTERM.
    pub estimators: Vec<(String, ExitStatus)>,
    /// The recorder's exit status (`None`: the run had no recorder, or it did not end).
    pub recorder: Option<ExitStatus>,
    /// The recorder did not end by itself within [`Timeouts::monitor`] after the monitor and
    /// got SIGTERM (its file is still written whole).
    pub recorder_stopped: bool,
    /// An estimator, peer or tracker that ended (or the recorder that failed) while the emulator
    /// still ran.
    pub died_early: Option<String>,
    /// [`PipelineSpec::tui`]: the monitor ended while the emulator's feed still ran (`q` on the
    /// dashboard, or a failed monitor), which stopped the run.
    pub monitor_quit: bool,
    /// Stopped by SIGINT/SIGTERM ([`stop_requested`]).
    pub interrupted: bool,
}

impl Outcome {
    /// True when the monitor judged every radar seq answered by every expected estimator.
    pub fn report_complete(&self) -> bool {
        self.monitor.is_some_and(|s| s.success())
    }

    /// Every reason the run failed, one sentence each (empty: it succeeded).
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.interrupted {
            out.push("interrupted".to_string());
        }
        if let Some(label) = &self.died_early {
            out.push(format!("{label} died while the emulator ran"));
        }
        if self.monitor_quit {
            out.push(
                "the monitor ended before the emulator's feed (the dashboard was quit): the run was stopped"
                    .to_string(),
            );
        }
        match self.emulator {
            Some(s) if s.success() => {}
            Some(s) => out.push(format!("sensor-emulator failed (exit {})", code_of(s))),
            None => out.push("sensor-emulator did not finish".into()),
        }
        match self.monitor {
            Some(s) if s.success() => {}
            Some(s) if s.code() == Some(MONITOR_INCOMPLETE) && self.monitor_quit => {
                out.push("INCOMPLETE: the run was cut short (see report.json)".to_string())
            }
            Some(s) if s.code() == Some(MONITOR_INCOMPLETE) => out
                .push("INCOMPLETE: a radar sample lacks an estimate (see report.json)".to_string()),
            Some(s) => out.push(format!("monitor failed (exit {})", code_of(s))),
            None => out.push("the monitor did not finish".into()),
        }
        for (label, s) in &self.estimators {
            if !s.success() {
                out.push(format!("{label} exited with {}", code_of(*s)));
            }
        }
        if let Some(s) = self.recorder.filter(|s| !s.success()) {
            out.push(format!("the recorder failed (exit {})", code_of(s)));
        }
        out
    }

    /// Whether the run went well: no entry in [`Outcome::failures`].
    pub fn ok(&self) -> bool {
        self.failures().is_empty()
    }
}

/// The processes of one run. Dropped (normally, on an error or in a panic), it stops every
/// process still running (SIGTERM, grace, SIGKILL) and removes the run's iceoryx2 resources.
#[derive(Debug)]
pub struct Pipeline {
    spec: PipelineSpec,
    procs: Vec<Process>,
    /// Labels of the estimators and peers, in start order.
    estimators: Vec<String>,
    /// The launcher's stderr in [`LAUNCHER_LOG`] while the monitor owns the terminal.
    stderr: Option<StderrToFile>,
}

impl Pipeline {
    /// An empty pipeline of `spec`'s run: creates the out directory and removes stale resources
    /// of the run id; processes are added with [`Pipeline::spawn`] and friends.
    pub fn new(spec: PipelineSpec) -> Result<Self, LaunchError> {
        std::fs::create_dir_all(&spec.out_dir).map_err(|source| LaunchError::Log {
            path: spec.out_dir.clone(),
            source,
        })?;
        clean_run(&spec.run_id)?;
        Ok(Self {
            spec,
            procs: Vec::new(),
            estimators: Vec::new(),
            stderr: None,
        })
    }

    /// Starts the whole pipeline of `spec` in the order of the module docs.
    pub fn start(spec: PipelineSpec) -> Result<Self, LaunchError> {
        let mut p = Self::new(spec)?;
        p.spawn_monitor()?;
        for e in p.spec.estimators.clone() {
            p.spawn_estimator(&e)?;
        }
        for peer in p.spec.peers.clone() {
            p.spawn_peer(&peer)?;
        }
        for t in p.spec.trackers.clone() {
            p.spawn_tracker(&t)?;
        }
        if p.spec.recorder.is_some() {
            p.spawn_recorder()?;
        }
        p.spawn_emulator(p.spec.radar_subscribers())?;
        tracing::info!(
            run = %p.spec.run_id,
            estimators = p.estimators.len(),
            out = %p.spec.out_dir.display(),
            "pipeline started"
        );
        Ok(p)
    }

    /// The spec it was started with.
    pub fn spec(&self) -> &PipelineSpec {
        &self.spec
    }

    /// The run id.
    pub fn run_id(&self) -> &RunId {
        &self.spec.run_id
    }

    /// Where the report and the logs go.
    pub fn out_dir(&self) -> &Path {
        &self.spec.out_dir
    }

    /// Starts `program` (a bare name is taken from the bin directory) as `label`, with its
    /// output in `LABEL.stdout` / `LABEL.log` of the out directory.
    pub fn spawn(
        &mut self,
        label: &str,
        program: impl AsRef<Path>,
        args: &[String],
    ) -> Result<&mut Process, LaunchError> {
        if self.procs.iter().any(|p| p.label() == label) {
            return Err(LaunchError::DuplicateLabel(label.to_string()));
        }
        let program = program.as_ref();
        let path = if program.components().count() == 1 {
            self.spec.bin_dir.join(program)
        } else {
            program.to_path_buf()
        };
        let logs = Logs::split_in(&self.spec.out_dir, label);
        self.spawn_with(label, &path, args, logs)
    }

    fn spawn_with(
        &mut self,
        label: &str,
        path: &Path,
        args: &[String],
        logs: Logs,
    ) -> Result<&mut Process, LaunchError> {
        self.procs.push(Process::spawn(label, path, args, logs)?);
        Ok(self.procs.last_mut().expect("just pushed"))
    }

    /// Starts the monitor; with [`PipelineSpec::tui`] on the launcher's terminal, and from then
    /// on the launcher's stderr goes to [`LAUNCHER_LOG`] (until [`Pipeline::finish`] ends).
    pub fn spawn_monitor(&mut self) -> Result<&mut Process, LaunchError> {
        let args = self.spec.monitor_argv();
        if !self.spec.tui {
            return self.spawn(MONITOR, "monitor", &args);
        }
        if self.procs.iter().any(|p| p.label() == MONITOR) {
            return Err(LaunchError::DuplicateLabel(MONITOR.to_string()));
        }
        let path = self.spec.bin_dir.join("monitor");
        self.spawn_with(MONITOR, &path, &args, Logs::Terminal)?;
        self.stderr = Some(StderrToFile::start(&self.spec.out_dir.join(LAUNCHER_LOG))?);
        self.process(MONITOR)
    }

    /// The monitor (on the terminal) has ended: was that before the emulator's feed was over?
    /// Not when its report is complete (every radar seq answered: the feed was over); else the
    /// emulator gets [`FEED_END_WAIT`] to print its summary (it publishes its final status just
    /// before, which may end the monitor first).
    fn quit_before_the_end(&mut self) -> bool {
        if self.exit_of(MONITOR).is_some_and(|s| s.success()) {
            return false;
        }
        let until = Instant::now() + FEED_END_WAIT;
        while !self.feed_done() {
            if Instant::now() >= until {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// True once the emulator's feed is over: it printed its summary (its one stdout line)
    /// and lingers (or it has ended).
    fn feed_done(&mut self) -> bool {
        let printed = self
            .process(EMULATOR)
            .ok()
            .and_then(|p| p.logs().stdout_file().map(Path::to_path_buf))
            .and_then(|f| std::fs::metadata(f).ok())
            .is_some_and(|m| m.len() > 0);
        printed || !self.is_alive(EMULATOR)
    }

    /// Starts estimator `e` (also one not in the spec: a late joiner).
    pub fn spawn_estimator(&mut self, e: &EstimatorSpec) -> Result<&mut Process, LaunchError> {
        let label = estimator_label(&e.name);
        let args = self.spec.estimator_argv(e);
        self.estimators.push(label.clone());
        self.spawn(&label, "estimator-run", &args)
    }

    /// Starts tracker `t` (stopped and watched like an estimator).
    pub fn spawn_tracker(&mut self, t: &TrackerSpec) -> Result<&mut Process, LaunchError> {
        let label = t.label();
        let args = self.spec.tracker_argv(t);
        self.estimators.push(label.clone());
        self.spawn(&label, "tracker-run", &args)
    }

    /// Starts the extra estimator `peer`.
    pub fn spawn_peer(&mut self, peer: &PeerSpec) -> Result<&mut Process, LaunchError> {
        let label = estimator_label(&peer.name);
        self.estimators.push(label.clone());
        self.spawn(&label, &peer.program, &peer.args)
    }

    /// Starts the recorder of the spec ([`PipelineSpec::recorder`]).
    pub fn spawn_recorder(&mut self) -> Result<&mut Process, LaunchError> {
        let args = self
            .spec
            .recorder_argv()
            .ok_or_else(|| LaunchError::NoSuchProcess(RECORDER.to_string()))?;
        self.spawn(RECORDER, "recorder", &args)
    }

    /// Starts the emulator, waiting for `wait_for` radar subscribers before its first sample.
    pub fn spawn_emulator(&mut self, wait_for: usize) -> Result<&mut Process, LaunchError> {
        let summary = self.spec.out_dir.join("emulator.json");
        let args = self.spec.emulator_argv(wait_for, &summary);
        self.spawn(EMULATOR, "sensor-emulator", &args)
    }

    /// The process started as `label`.
    pub fn process(&mut self, label: &str) -> Result<&mut Process, LaunchError> {
        self.procs
            .iter_mut()
            .find(|p| p.label() == label)
            .ok_or_else(|| LaunchError::NoSuchProcess(label.to_string()))
    }

    /// The log (stderr) of `label` so far.
    pub fn log(&self, label: &str) -> String {
        self.procs
            .iter()
            .find(|p| p.label() == label)
            .map(Process::log_text)
            .unwrap_or_default()
    }

    /// Waits up to `timeout` for `label` to exit by itself.
    pub fn wait(&mut self, label: &str, timeout: Duration) -> Result<ExitStatus, LaunchError> {
        self.process(label)?.wait(timeout)
    }

    /// Sends `signal` to the process started as `label`.
    pub fn signal(&mut self, label: &str, signal: Signal) -> Result<(), LaunchError> {
        self.process(label)?.signal(signal);
        Ok(())
    }

    /// SIGTERM to `label`, then SIGKILL after the stop grace; its exit status.
    pub fn stop(&mut self, label: &str) -> Result<ExitStatus, LaunchError> {
        let grace = self.spec.timeouts.stop_grace;
        Ok(self.process(label)?.stop(grace))
    }

    /// Runs the stop order of the module docs and returns how the run went. Every process has
    /// ended when it returns; the run's resources are removed on drop.
    pub fn finish(&mut self) -> Outcome {
        let t = self.spec.timeouts;
        let mut outcome = Outcome {
            emulator: None,
            monitor: None,
            monitor_stopped: false,
            estimators: Vec::new(),
            recorder: None,
            recorder_stopped: false,
            died_early: None,
            monitor_quit: false,
            interrupted: false,
        };
        let started = Instant::now();
        let over = |t_limit: Option<Duration>| t_limit.is_some_and(|l| started.elapsed() > l);
        // While the emulator runs, a dead estimator is a failure at once.
        loop {
            if !self.is_alive(EMULATOR) {
                break;
            }
            if let Some(dead) = self.dead_estimator().or_else(|| self.failed_recorder()) {
                tracing::warn!("{dead} died early; its log:\n{}", self.log(&dead));
                outcome.died_early = Some(dead);
                break;
            }
            // The monitor may end before the emulator (which lingers after its last sample);
            // on the terminal, ending before the feed is over is the user's stop.
            if !self.is_alive(MONITOR) {
                outcome.monitor_quit = self.spec.tui && self.quit_before_the_end();
                break;
            }
            if stop_requested() {
                outcome.interrupted = true;
                break;
            }
            if over(t.emulator) {
                tracing::warn!("the emulator overran {:?}", t.emulator);
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        if outcome.died_early.is_some() || outcome.interrupted || outcome.monitor_quit {
            self.stop_everything();
            outcome.emulator = self.exit_of(EMULATOR);
            outcome.monitor = self.exit_of(MONITOR);
            outcome.recorder = self.exit_of(RECORDER);
            self.stderr = None; // every process has ended: the launcher's stderr is back
            return outcome;
        }
        outcome.emulator = match self.process(EMULATOR) {
            Ok(emu) => {
                let left = t.emulator.map(|l| l.saturating_sub(started.elapsed()));
                match left {
                    Some(left) => emu.wait_timeout(left),
                    None => emu.wait_timeout(Duration::MAX),
                }
            }
            Err(_) => None,
        };
        if let Ok(mon) = self.process(MONITOR) {
            outcome.monitor = mon.wait_timeout(t.monitor);
            if outcome.monitor.is_none() {
                outcome.monitor_stopped = true;
                tracing::warn!(
                    "the monitor did not end {:?} after the emulator: SIGTERM",
                    t.monitor
                );
                outcome.monitor = Some(mon.stop(t.stop_grace));
            }
        }
        // The recorder ends by itself after the emulator's final status (--until-finished).
        if let Ok(rec) = self.process(RECORDER) {
            outcome.recorder = rec.wait_timeout(t.monitor);
            if outcome.recorder.is_none() {
                outcome.recorder_stopped = true;
                tracing::warn!(
                    "the recorder did not end {:?} after the monitor: SIGTERM",
                    t.monitor
                );
                outcome.recorder = Some(rec.stop(t.stop_grace));
            }
        }
        let labels = self.estimators.clone();
        let grace = t.stop_grace;
        stop_all(
            self.procs
                .iter_mut()
                .filter(|p| labels.iter().any(|l| l == p.label())),
            grace,
        );
        for label in labels {
            if let Some(s) = self.exit_of(&label) {
                outcome.estimators.push((label, s));
            }
        }
        self.stop_everything();
        self.stderr = None;
        outcome
    }

    fn is_alive(&mut self, label: &str) -> bool {
        self.process(label).is_ok_and(|p| p.alive())
    }

    fn exit_of(&mut self, label: &str) -> Option<ExitStatus> {
        self.process(label).ok().and_then(|p| {
            p.alive();
            p.exit()
        })
    }

    fn dead_estimator(&mut self) -> Option<String> {
        let labels = self.estimators.clone();
        labels.into_iter().find(|l| !self.is_alive(l))
    }

    /// The recorder's label if it has ended with a failure (ending cleanly after the emulator's
    /// final status, while the emulator lingers, is not one).
    fn failed_recorder(&mut self) -> Option<String> {
        let failed =
            !self.is_alive(RECORDER) && self.exit_of(RECORDER).is_some_and(|s| !s.success());
        failed.then(|| RECORDER.to_string())
    }

    /// Stops every process still running (SIGTERM to all, grace, SIGKILL).
    pub fn stop_everything(&mut self) {
        stop_all(self.procs.iter_mut(), self.spec.timeouts.stop_grace);
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.stop_everything();
        if let Err(e) = clean_run(&self.spec.run_id) {
            tracing::warn!(run = %self.spec.run_id, "clean-up failed: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> PipelineSpec {
        let mut s = PipelineSpec::new(RunId::new("unit").expect("run id"), "/o", "/b");
        s.estimators = vec![
            EstimatorSpec::parse("ycoo").expect("entry"),
            EstimatorSpec::parse("copy=luenberger").expect("entry"),
        ];
        s.rate_hz = Some(100.0);
        s.cpus.estimators = Some(1);
        s
    }

    #[test]
    fn entries_are_algo_or_name_equals_algo() {
        let e = EstimatorSpec::parse("copy=ekf").expect("entry");
        assert_eq!((e.name.as_str(), e.algo), ("copy", Algo::Ekf));
        assert_eq!(EstimatorSpec::parse("imm").expect("entry").name, "imm");
        assert!(EstimatorSpec::parse("=ekf").is_err());
        assert!(EstimatorSpec::parse("x=kalman").is_err());
    }

    #[test]
    fn the_emulator_waits_for_every_estimator_peer_and_the_monitor() {
        let mut s = spec();
        s.peers.push(PeerSpec {
            name: "py".into(),
            program: "python3".into(),
            args: vec![],
            expected: true,
        });
        assert_eq!(s.radar_subscribers(), 4);
        let mon = s.monitor_argv();
        let i = mon
            .iter()
            .position(|a| a == "--expect-estimators")
            .expect("flag");
        assert_eq!(mon[i + 1], "ycoo,copy,py");
        let est = s.estimator_argv(&s.estimators[1]);
        assert_eq!(
            est[..4],
            ["--algo", "luenberger", "--name", "copy"].map(String::from)
        );
        assert!(est.windows(2).any(|w| w == ["--cpu", "1"]));
        let emu = s.emulator_argv(4, Path::new("/o/emulator.json"));
        assert!(emu.windows(2).any(|w| w == ["--wait-for-subscribers", "4"]));
        assert!(!emu.iter().any(|a| a == "--cpu"));
        assert!(!mon.iter().any(|a| a == "--tui"));
        s.tui = true;
        assert!(s.monitor_argv().iter().any(|a| a == "--tui"));
    }

    #[test]
    fn the_recorder_is_one_more_radar_subscriber_on_the_monitors_cpu() {
        let mut s = spec();
        assert_eq!(s.recorder_argv(), None);
        s.cpus.monitor = Some(0);
        s.recorder = Some(RecorderSpec {
            output: Some("/o/run.mcap".into()),
            foxglove_port: Some(9000),
            ..RecorderSpec::default()
        });
        assert_eq!(s.radar_subscribers(), 4);
        let rec = s.recorder_argv().expect("a recorder");
        for pair in [
            ["--run-id", "unit"],
            ["--output", "/o/run.mcap"],
            ["--foxglove-port", "9000"],
            ["--cpu", "0"],
        ] {
            assert!(rec.windows(2).any(|w| w == pair), "{pair:?} in {rec:?}");
        }
        assert!(rec.iter().any(|a| a == "--until-finished"));
        assert!(rec.iter().any(|a| a == "--foxglove"));
        if let Some(r) = s.recorder.as_mut() {
            r.cpu = Some(1);
        }
        let rec = s.recorder_argv().expect("a recorder");
        assert!(rec.windows(2).any(|w| w == ["--cpu", "1"]), "{rec:?}");
        // A multi-target run counts scan subscribers: the tracker, the monitor, the recorder.
        s.estimators.clear();
        s.trackers = vec![TrackerSpec::parse("imm").expect("tracker")];
        assert!(s.recorder_counted());
        assert_eq!(s.radar_subscribers(), 3);
    }
}
