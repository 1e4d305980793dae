//! The analysis thread's state: consumes [`Event`]s, pairs estimates with truth by seq, keeps the
//! statistics, samples /proc, prints a status line each second, decides when the run is over
//! and builds the [`Report`].
//!
//! End of run: the emulator's FINISHED status names the last seq; the run is over once every
//! known or expected estimator has answered it (and its truth arrived), or `drain` after the
//! status at the latest. A shutdown event (SIGINT/SIGTERM at the ingest) ends it at once.
//!
//! Intake: every sample is judged before it is booked ([`crate::slots::SlotBook`]'s `judge_*`,
//! bounds in [`crate::intake`]); a dropped sample is counted under its publisher and changes
//! nothing else. Every structure keyed by seq is a range set or a bounded window, so no sample
//! makes one event cost more than O(log n) plus the bounded report.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use wire::payload::{algo_name, decode_name, Estimate, TruthSample, PHASE_FINISHED};
use wire::{EmulatorStatus, RadarSample};

use crate::events::Event;
use crate::export::PerSecond;
use crate::intake::{DropKind, Origin, PublisherBook, Source};
use crate::multi::{MultiBook, TrackList, TruthScan};
use crate::output::{CsvError, CsvSink};
use crate::pairing::{Arrival, EstimatorTrack};
use crate::procstat::{
    busy_between, cpu_percent, own_rss_kib, round_cpu_percent, CoreTracker, Latest, ProcessLoad,
    ProcessTracker, RssSeries,
};
use crate::report::{
    finite, CoreReport, ErrorReport, EstimatorReport, LatencyClock, ProcessReport, RadarReport,
    Report, ReportFormat, SampleKind, WakeLatenessUs,
};
use crate::seqring::SeqRing;
use crate::slots::SlotBook;
use crate::stats::NsHistogram;
use crate::tui::{Accuracy, ConsumerRow, Snapshot, HISTORY_S};

/// How much truth is kept for late estimates (seqs behind the newest truth): a ring allocated
/// and written once (about 4.3 MiB), so the monitor's memory is flat from its start.
const TRUTH_WINDOW: usize = 60_001;
/// Most estimates kept waiting for their truth (a CSV replay publishes none); beyond, the oldest
/// are dropped unpaired.
const PENDING_LIMIT: usize = 100_000;
/// The dashboard counts an estimator's missing seqs up to the newest radar seq less these (their
/// estimates may still be in flight), until the emulator's end names the last seq.
const DASHBOARD_RADAR_MARGIN: u64 = 50;
/// The same for a tracker's scans (a scan rate is tens of Hz).
const DASHBOARD_SCAN_MARGIN: u64 = 2;

/// What the analysis is told of the run.
#[derive(Debug, Clone)]
pub struct AnalyzerConfig {
    /// The run id (for the report and the status lines).
    pub run_id: String,
    /// The deadline of an answer, radar publish to estimate publish, ns.
    pub deadline_ns: u64,
    /// Estimators that must answer every radar seq from 0 on.
    pub expected: Vec<String>,
    /// Longest wait for the last estimates after the emulator's end.
    pub drain_ns: u64,
    /// Status line period (0: no status lines).
    pub status_every_ns: u64,
    /// Read /proc (off in unit tests).
    pub sample_proc: bool,
    /// Record the monitor's own VmRSS every this many seconds into the report (`memory`);
    /// `None`: no series.
    pub rss_every_s: Option<f64>,
}

/// What one event led to.
#[derive(Debug, Default)]
pub struct Step {
    /// The run is judged: the report can be written.
    pub done: bool,
    /// A status line to log now, if one is due.
    pub status_line: Option<String>,
    /// A dashboard snapshot was built and handed to its sink (`--tui`): no status line then,
    /// unless the dashboard was asked to keep it.
    pub dashboard: bool,
    /// Events worth a log line now (a slot's gap closed, with its exact seqs).
    pub notes: Vec<String>,
}

/// The analysis thread's state: every stream, slot and histogram of the run, fed one
/// [`Event`] at a time.
pub struct Analyzer {
    cfg: AnalyzerConfig,
    csv: Option<CsvSink>,
    csv_error: Option<CsvError>,
    radar_received: u64,
    radar_max_seq: Option<u64>,
    radar_dropouts: u64,
    status: Option<EmulatorStatus>,
    finished_at_ns: Option<u64>,
    truth: SeqRing<TruthSample>,
    pending: BTreeMap<u64, Vec<(Estimate, u64)>>,
    pending_len: usize,
    truth_seen: bool,
    estimators: BTreeMap<String, EstimatorTrack>,
    procs: ProcessTracker,
    /// Sharded trackers' lists waiting for the other shards of their scan.
    shards: crate::shards::ShardBook,
    /// This monitor's host id: a publisher of another host has a pid that /proc here does not
    /// know (its host reports its own CPU, e.g. through the gateway there).
    local_host_id: u64,
    cores: CoreTracker,
    start_ns: Option<u64>,
    next_status_ns: u64,
    slots: SlotBook,
    intake: PublisherBook,
    per_second: Option<PerSecond>,
    notes: Vec<String>,
    multi: MultiBook,
    dashboard: Option<DashboardFeed>,
    rss: Option<RssSeries>,
}

/// Where the dashboard's snapshots go (`--tui`) and what the previous one saw, so that rates,
/// CPU and core loads cover the last status period and each row keeps its latency history.
struct DashboardFeed {
    sink: Box<dyn FnMut(Snapshot) + Send>,
    keep_status_line: bool,
    prev_ns: Option<u64>,
    prev_radar: u64,
    prev_cores: Option<BTreeMap<usize, (u64, u64)>>,
    prev_procs: BTreeMap<String, Latest>,
    /// Per estimator, the largest publish latency since the last snapshot.
    window_max_ns: BTreeMap<String, u64>,
    /// Per estimator or tracker, the largest latency of each of the last [`HISTORY_S`] seconds.
    history_us: BTreeMap<String, VecDeque<Option<f64>>>,
}

/// Appends one period's largest latency (or a gap) to `name`'s history; returns the history.
fn push_history(
    history_us: &mut BTreeMap<String, VecDeque<Option<f64>>>,
    name: &str,
    max_ns: Option<u64>,
) -> Vec<Option<f64>> {
    let h = history_us.entry(name.to_string()).or_default();
    h.push_back(max_ns.map(|ns| ns as f64 / 1e3));
    while h.len() > HISTORY_S {
        h.pop_front();
    }
    h.iter().copied().collect()
}

/// CPU use [%] of the process `name` over the dashboard's last period (from its sample in `prev`
/// to the one in `now`, if the same process), else over the run so far (`loads`).
fn period_cpu_percent(
    prev: &BTreeMap<String, Latest>,
    now: &BTreeMap<String, Latest>,
    loads: &BTreeMap<String, ProcessLoad>,
    name: &str,
) -> Option<f64> {
    let b = now.get(name)?;
    match prev.get(name) {
        Some(a) if a.pid == b.pid && b.t_ns > a.t_ns => {
            cpu_percent(b.cpu_ns.saturating_sub(a.cpu_ns), b.t_ns - a.t_ns)
        }
        _ => loads.get(name).and_then(|l| l.cpu_percent),
    }
    .and_then(finite)
}

impl Analyzer {
    /// An analysis with nothing seen yet, writing the per-sample CSV to `csv` if given.
    pub fn new(cfg: AnalyzerConfig, csv: Option<CsvSink>) -> Self {
        let mut procs = ProcessTracker::default();
        procs.track("monitor", std::process::id());
        let multi = MultiBook::new(cfg.deadline_ns, Vec::new(), None);
        let rss = cfg
            .rss_every_s
            .filter(|&s| s.is_finite() && s > 0.0)
            .map(RssSeries::new);
        Self {
            multi,
            cfg,
            csv,
            csv_error: None,
            radar_received: 0,
            radar_max_seq: None,
            radar_dropouts: 0,
            status: None,
            finished_at_ns: None,
            truth: SeqRing::new(TRUTH_WINDOW),
            pending: BTreeMap::new(),
            pending_len: 0,
            truth_seen: false,
            estimators: BTreeMap::new(),
            procs,
            shards: crate::shards::ShardBook::default(),
            local_host_id: pipeline_rt::host::this_host_id(),
            cores: CoreTracker::default(),
            start_ns: None,
            next_status_ns: 0,
            slots: SlotBook::default(),
            intake: PublisherBook::default(),
            per_second: None,
            notes: Vec::new(),
            rss,
            dashboard: None,
        }
    }

    /// `--tui`: at every status period (`status_every_ns`), also builds a dashboard [`Snapshot`]
    /// and hands it to `sink` (which must not block: the analysis thread calls it). The status
    /// line is then left out unless `keep_status_line`.
    pub fn with_dashboard(
        mut self,
        sink: impl FnMut(Snapshot) + Send + 'static,
        keep_status_line: bool,
    ) -> Self {
        self.dashboard = Some(DashboardFeed {
            sink: Box::new(sink),
            keep_status_line,
            prev_ns: None,
            prev_radar: 0,
            prev_cores: None,
            prev_procs: BTreeMap::new(),
            window_max_ns: BTreeMap::new(),
            history_us: BTreeMap::new(),
        });
        self
    }

    /// Also keeps the per-second rows of `--per-second` ([`PerSecond`]).
    pub fn with_per_second(mut self, per_second: PerSecond) -> Self {
        self.per_second = Some(per_second);
        self
    }

    /// Multi-target: the trackers that must answer every scan from seq 0, and where the per-scan
    /// rows go (scans.csv, [`crate::multi::SCANS_CSV_HEADER`]).
    pub fn with_trackers(mut self, expected: Vec<String>, scans_csv: Option<CsvSink>) -> Self {
        self.multi = MultiBook::new(self.cfg.deadline_ns, expected, scans_csv);
        self
    }

    /// The radar publish -> estimate publish histogram of every estimator (for `--histogram`).
    pub fn publish_latencies(&self) -> BTreeMap<String, NsHistogram> {
        self.estimators
            .iter()
            .map(|(n, t)| (n.clone(), t.publish_latency.clone()))
            .collect()
    }

    fn sample_proc(&mut self, now_ns: u64) {
        if self.cfg.sample_proc {
            self.procs.sample_proc(now_ns);
            self.cores.sample_proc();
            if let (Some(series), Some(rss_kib)) = (self.rss.as_mut(), own_rss_kib()) {
                let t_s = now_ns.saturating_sub(self.start_ns.unwrap_or(now_ns)) as f64 * 1e-9;
                series.offer(t_s, rss_kib);
            }
        }
    }

    /// Takes one event and says what it led to.
    pub fn handle(&mut self, event: Event) -> Step {
        let now_ns = match &event {
            Event::Radar { recv_ns, .. }
            | Event::Truth { recv_ns, .. }
            | Event::Estimate { recv_ns, .. }
            | Event::Status { recv_ns, .. }
            | Event::Scan { recv_ns, .. }
            | Event::TruthScan { recv_ns, .. }
            | Event::TrackList { recv_ns, .. } => *recv_ns,
            Event::Tick { now_ns } | Event::Shutdown { now_ns } => *now_ns,
        };
        if self.start_ns.is_none() {
            self.start_ns = Some(now_ns);
            self.next_status_ns = now_ns + self.cfg.status_every_ns;
            self.sample_proc(now_ns);
        }
        if let Some(ps) = self.per_second.as_mut() {
            ps.advance(now_ns, &self.procs);
        }
        match event {
            Event::Radar {
                sample,
                recv_ns,
                from,
            } => self.on_radar(&sample, recv_ns, from),
            Event::Truth { sample, from, .. } => self.on_truth(sample, from),
            Event::Estimate {
                sample,
                recv_ns,
                from,
            } => self.on_estimate(sample, recv_ns, from),
            Event::Status {
                sample,
                recv_ns,
                from,
            } => self.on_status(sample, recv_ns, from),
            Event::Scan {
                header,
                detections,
                from,
                ..
            } => {
                let verdict = self.multi.on_scan(&header, detections);
                self.intake.book(from, Source::Scan, None, verdict);
            }
            Event::TruthScan { scan, from, .. } => self.on_truth_scan(*scan, from),
            Event::TrackList { list, from, .. } => self.on_track_list(list, from),
            Event::Tick { now_ns } => self.sample_proc(now_ns),
            Event::Shutdown { now_ns } => {
                self.sample_proc(now_ns);
                return Step {
                    done: true,
                    ..Step::default()
                };
            }
        }
        let mut step = Step {
            notes: std::mem::take(&mut self.notes),
            ..Step::default()
        };
        if self.cfg.status_every_ns > 0 && now_ns >= self.next_status_ns {
            self.next_status_ns = now_ns + self.cfg.status_every_ns;
            if let Some(mut feed) = self.dashboard.take() {
                let snapshot = self.dashboard_snapshot(&mut feed, now_ns);
                (feed.sink)(snapshot);
                step.dashboard = true;
                if feed.keep_status_line {
                    step.status_line = Some(self.status_line(now_ns));
                }
                self.dashboard = Some(feed);
            } else {
                step.status_line = Some(self.status_line(now_ns));
            }
        }
        step.done = self.is_over(now_ns);
        if step.done {
            self.sample_proc(now_ns);
        }
        step
    }

    fn on_truth_scan(&mut self, scan: TruthScan, from: Origin) {
        let verdict = self.multi.on_truth(scan);
        self.intake.book(from, Source::TruthScan, None, verdict);
    }

    fn on_track_list(&mut self, list: Box<TrackList>, from: Origin) {
        let pid = list.header.pid;
        let name = wire::payload::decode_name(&list.header.name);
        let Some((group, spec)) = tracker_shard::parse_shard_name(&name) else {
            return self.on_whole_list(list, from);
        };
        let offered = self
            .multi
            .judge_list(&list)
            .and_then(|()| self.shards.offer(group, spec, *list));
        match offered {
            Ok(merged) => {
                self.procs.track(&name, pid);
                self.intake.book(from, Source::Tracks, Some(pid), Ok(()));
                if let Some(m) = merged {
                    // Booked above, shard by shard; the union is judged as one tracker's list.
                    if let Err(kind) = self.multi.on_list(m) {
                        self.intake.book(from, Source::Tracks, Some(pid), Err(kind));
                    }
                }
            }
            Err(kind) => self.intake.book(from, Source::Tracks, Some(pid), Err(kind)),
        }
    }

    /// A track list of an unsharded tracker.
    fn on_whole_list(&mut self, list: Box<TrackList>, from: Origin) {
        let pid = list.header.pid;
        match self.multi.on_list(list) {
            Ok((name, pid)) => {
                self.procs.track(&name, pid);
                self.intake.book(from, Source::Tracks, Some(pid), Ok(()));
            }
            Err(kind) => self.intake.book(from, Source::Tracks, Some(pid), Err(kind)),
        }
    }

    fn on_radar(&mut self, s: &RadarSample, recv_ns: u64, from: Origin) {
        let verdict = self.slots.judge_radar(s, recv_ns);
        self.intake.book(from, Source::Radar, None, verdict);
        if verdict.is_ok() {
            self.radar_received += 1;
            self.radar_max_seq = Some(self.radar_max_seq.map_or(s.seq, |m| m.max(s.seq)));
            if !s.is_valid() {
                self.radar_dropouts += 1;
            }
        }
    }

    fn on_truth(&mut self, t: TruthSample, from: Origin) {
        let verdict = self.slots.judge_truth(&t);
        self.intake.book(from, Source::Truth, None, verdict);
        if verdict.is_err() {
            return;
        }
        let seq = t.seq;
        self.truth_seen = true;
        self.truth.insert(seq, t);
        if let Some(waiting) = self.pending.remove(&seq) {
            self.pending_len -= waiting.len();
            for (e, recv_ns) in waiting {
                self.pair(&e, &t, recv_ns);
            }
        }
    }

    /// Whether a publisher of host `host_id` runs on this host (0: it does not say; assumed).
    fn is_local(&self, host_id: u64) -> bool {
        host_id == 0 || host_id == self.local_host_id
    }

    fn on_status(&mut self, s: EmulatorStatus, recv_ns: u64, from: Origin) {
        let verdict = self.slots.judge_status(&s);
        self.intake.book(from, Source::Status, None, verdict);
        if verdict.is_err() {
            return;
        }
        if self.is_local(s.host_id) {
            self.procs.track("sensor-emulator", s.pid);
        }
        if s.phase == PHASE_FINISHED && self.finished_at_ns.is_none() {
            self.finished_at_ns = Some(recv_ns);
        }
        // A FINISHED status is final: a late history copy of RUNNING must not replace it.
        if self
            .status
            .is_none_or(|old| old.phase != PHASE_FINISHED || s.phase == PHASE_FINISHED)
        {
            self.status = Some(s);
        }
    }

    fn on_estimate(&mut self, e: Estimate, recv_ns: u64, from: Origin) {
        if let Err(kind) = self.slots.judge_estimate(&e) {
            self.intake
                .book(from, Source::Estimate, Some(e.pid), Err(kind));
            return;
        }
        if let Some([a, b]) = self.slots.on_estimate(&e) {
            self.notes.push(format!(
                "[monitor {}] slot '{}': no estimate for seqs [{a}, {b}] ({} seqs), resumed by pid {}",
                self.cfg.run_id,
                decode_name(&e.name),
                b - a + 1,
                e.pid
            ));
        }
        let name = decode_name(&e.name);
        if !self.estimators.contains_key(&name) {
            self.estimators
                .insert(name.clone(), EstimatorTrack::new(&e));
        }
        if self.is_local(e.times.host_id) {
            self.procs.track(&name, e.pid);
        }
        let deadline = self.cfg.deadline_ns;
        let Some(track) = self.estimators.get_mut(&name) else {
            return;
        };
        match track.arrive(&e, recv_ns, deadline) {
            Arrival::New => {}
            Arrival::Duplicate => {
                self.intake
                    .book(from, Source::Estimate, Some(e.pid), Ok(()));
                return;
            }
            Arrival::Refused => {
                let refused = Err(DropKind::TooFragmented);
                self.intake
                    .book(from, Source::Estimate, Some(e.pid), refused);
                return;
            }
        }
        self.intake
            .book(from, Source::Estimate, Some(e.pid), Ok(()));
        if let Some(ps) = self.per_second.as_mut() {
            ps.record(
                &name,
                e.seq,
                e.times.since_radar_ns(e.times.publish_ns),
                recv_ns,
            );
        }
        if let Some(d) = self.dashboard.as_mut() {
            let latency_ns = e.times.since_radar_ns(e.times.publish_ns);
            let m = d.window_max_ns.entry(name.clone()).or_default();
            *m = (*m).max(latency_ns);
        }
        match self.truth.get(e.seq) {
            Some(t) => self.pair(&e, &t, recv_ns),
            None => {
                self.pending.entry(e.seq).or_default().push((e, recv_ns));
                self.pending_len += 1;
                while self.pending_len > PENDING_LIMIT {
                    match self.pending.pop_first() {
                        Some((_, dropped)) => {
                            self.pending_len -= dropped.len();
                            for (d, _) in dropped {
                                if let Some(t) = self.estimators.get_mut(&decode_name(&d.name)) {
                                    t.unpaired_dropped += 1;
                                }
                            }
                        }
                        None => self.pending_len = 0,
                    }
                }
            }
        }
    }

    fn pair(&mut self, e: &Estimate, t: &TruthSample, recv_ns: u64) {
        let name = decode_name(&e.name);
        let Some(track) = self.estimators.get_mut(&name) else {
            return;
        };
        let row = track.pair(e, t, recv_ns);
        if let Some(csv) = self.csv.as_mut() {
            if let Err(err) = csv.write_row(&name, algo_name(e.algo), &row) {
                // Keep analysing; the error is reported at the end and the CSV is dropped.
                self.csv_error = Some(err);
                self.csv = None;
            }
        }
    }

    fn last_seq(&self) -> Option<u64> {
        match self.status {
            Some(s) if s.phase == PHASE_FINISHED => {
                s.last_seq.checked_add(0).filter(|&l| l != u64::MAX)
            }
            _ => None,
        }
    }

    fn is_over(&self, now_ns: u64) -> bool {
        let Some(finished_at) = self.finished_at_ns else {
            return false;
        };
        if now_ns >= finished_at.saturating_add(self.cfg.drain_ns) {
            return true;
        }
        let Some(last) = self.last_seq() else {
            return false; // nothing was published: wait for the drain time (late status copies)
        };
        let names: BTreeSet<&String> = self
            .estimators
            .keys()
            .chain(self.cfg.expected.iter())
            .collect();
        if self.multi.active() && !self.multi.answered_through(last) {
            return false;
        }
        // Without any truth (CSV replay) only the estimates are waited for.
        let truth_done = !self.truth_seen || (self.truth.contains(last) && self.pending.is_empty());
        // The radar is polled, the estimates wake the ingest: the last estimate and the end
        // status can come before the last radar sample, which must still be counted (a run
        // without radar samples, a scene's, has none to wait for).
        let radar_done = self.radar_received == 0 || self.radar_max_seq.is_some_and(|m| m >= last);
        truth_done
            && radar_done
            && names.iter().all(|n| {
                self.estimators
                    .get(*n)
                    .and_then(|t| t.max_seq)
                    .is_some_and(|m| m >= last)
            })
    }

    fn status_line(&self, now_ns: u64) -> String {
        let t = now_ns.saturating_sub(self.start_ns.unwrap_or(now_ns)) as f64 * 1e-9;
        let mut line = format!(
            "[monitor {}] t={t:.0}s radar {}",
            self.cfg.run_id, self.radar_received
        );
        for (name, tr) in &self.estimators {
            let p99 = tr.publish_latency.latency_us().p99;
            line.push_str(&format!(
                " | {name}: {} est, p99 {} us, {} deadline misses, rms pos {} m",
                tr.seen.len(),
                p99.map_or_else(|| "-".into(), |v| format!("{v:.0}")),
                tr.deadline_misses,
                tr.err_pos
                    .rms()
                    .map_or_else(|| "-".into(), |v| format!("{v:.2e}"))
            ));
        }
        if self.multi.active() {
            line.push_str(&self.multi.status());
        }
        line
    }

    /// The dashboard's view of now (`--tui`): the figures of the status line and of the report's
    /// tables, with rates, CPU and core loads over the period since `feed`'s previous snapshot
    /// (over the run so far at the first one). Costs what the status line costs plus the
    /// bounded multi-target section; no /proc read (those are the ticks' samples).
    fn dashboard_snapshot(&mut self, feed: &mut DashboardFeed, now_ns: u64) -> Snapshot {
        let procs_now = self.procs.latest();
        let loads = self.procs.loads();
        let cpu_of = |name: &str| period_cpu_percent(&feed.prev_procs, &procs_now, &loads, name);
        let last_radar = self.last_seq().or_else(|| {
            self.radar_max_seq
                .and_then(|m| m.checked_sub(DASHBOARD_RADAR_MARGIN))
        });
        let estimators = self.dashboard_estimators(
            &mut feed.window_max_ns,
            &mut feed.history_us,
            last_radar,
            &cpu_of,
        );
        let trackers = self.dashboard_trackers(&mut feed.history_us, last_radar, &cpu_of);
        let cores = match (&feed.prev_cores, self.cores.last()) {
            (Some(a), Some(b)) => busy_between(a, b),
            _ => self.cores.busy_percent(),
        };
        let radar_rate_hz = feed.prev_ns.filter(|&p| now_ns > p).map(|p| {
            self.radar_received.saturating_sub(feed.prev_radar) as f64
                / ((now_ns - p) as f64 * 1e-9)
        });
        feed.prev_ns = Some(now_ns);
        feed.prev_radar = self.radar_received;
        feed.prev_cores = self.cores.last().cloned();
        feed.prev_procs = procs_now;
        // Names that left (a bounded set anyway: estimators and trackers are capped).
        feed.history_us.retain(|n, _| {
            self.estimators.contains_key(n)
                || self.cfg.expected.contains(n)
                || trackers.iter().any(|t| &t.name == n)
        });
        Snapshot {
            run_id: self.cfg.run_id.clone(),
            elapsed_s: now_ns.saturating_sub(self.start_ns.unwrap_or(now_ns)) as f64 * 1e-9,
            radar_received: self.radar_received,
            radar_rate_hz,
            nominal_rate_hz: self.status.and_then(|s| finite(s.rate_hz)),
            deadline_us: self.cfg.deadline_ns as f64 / 1e3,
            finished: self.status.is_some_and(|s| s.phase == PHASE_FINISHED),
            estimators,
            trackers,
            scans_received: self.multi.active().then(|| self.multi.scans_received()),
            cores: cores.into_iter().filter(|(_, b)| b.is_finite()).collect(),
            log: Vec::new(),
            note: None,
        }
    }

    /// The dashboard's row of every known or expected estimator (in the order of their names),
    /// judged through the radar seq `last_radar`; each row's latency history gets the period's
    /// largest latency (taken from `window_max_ns`).
    fn dashboard_estimators(
        &self,
        window_max_ns: &mut BTreeMap<String, u64>,
        history_us: &mut BTreeMap<String, VecDeque<Option<f64>>>,
        last_radar: Option<u64>,
        cpu_of: &dyn Fn(&str) -> Option<f64>,
    ) -> Vec<ConsumerRow> {
        let mut names: BTreeSet<&String> = self.estimators.keys().collect();
        names.extend(self.cfg.expected.iter());
        let mut estimators = Vec::with_capacity(names.len());
        for name in names {
            let max_ns = window_max_ns.remove(name.as_str());
            let history_max_us = push_history(history_us, name, max_ns);
            let row = match self.estimators.get(name) {
                Some(tr) => self.estimator_row(name, tr, last_radar, history_max_us, cpu_of),
                // Expected but never heard from: every radar seq so far is missing.
                None => ConsumerRow {
                    name: name.clone(),
                    algo: "-".into(),
                    missing: last_radar.map_or(0, |l| l + 1),
                    history_max_us,
                    ..ConsumerRow::default()
                },
            };
            estimators.push(row);
        }
        estimators
    }

    /// The dashboard's row of the estimator `name` (tracked as `tr`): seqs are missing from its
    /// first one (from 0 if it is expected) through `last_radar`.
    fn estimator_row(
        &self,
        name: &str,
        tr: &EstimatorTrack,
        last_radar: Option<u64>,
        history_max_us: Vec<Option<f64>>,
        cpu_of: &dyn Fn(&str) -> Option<f64>,
    ) -> ConsumerRow {
        let start = if self.cfg.expected.iter().any(|e| e == name) {
            Some(0)
        } else {
            tr.first_seq
        };
        let missing = match (start, last_radar) {
            (Some(a), Some(b)) => tr.seen.missing_in(a, b),
            _ => 0,
        };
        let l = tr.publish_latency.summary_ns();
        let us = |ns: Option<u64>| ns.map(|ns| ns as f64 / 1e3);
        ConsumerRow {
            name: name.to_string(),
            algo: algo_name(tr.algo_code).to_string(),
            answered: tr.seen.len(),
            latency_p50_us: us(l.p50),
            latency_p99_us: us(l.p99),
            latency_max_us: us(l.max),
            history_max_us,
            deadline_misses: tr.deadline_misses,
            missing,
            accuracy: if tr.paired > 0 {
                Accuracy::Truth {
                    pos_m: tr.err_pos.rms(),
                    psi_deg: tr.err_psi_deg.rms(),
                    v_mps: tr.err_v.rms(),
                }
            } else {
                Accuracy::None
            },
            cpu_percent: cpu_of(name),
        }
    }

    /// The dashboard's row of every tracker (none without multi-target traffic), judged through
    /// `last_radar` (or, without radar, a margin before the last scan); each row's latency
    /// history gets the period's largest latency.
    fn dashboard_trackers(
        &mut self,
        history_us: &mut BTreeMap<String, VecDeque<Option<f64>>>,
        last_radar: Option<u64>,
        cpu_of: &dyn Fn(&str) -> Option<f64>,
    ) -> Vec<ConsumerRow> {
        if !self.multi.active() {
            return Vec::new();
        }
        let last_scan = last_radar.or_else(|| {
            self.multi
                .scan_last()
                .and_then(|s| s.checked_sub(DASHBOARD_SCAN_MARGIN))
        });
        let windows = self.multi.take_window_max_ns();
        let section = self.multi.section(last_scan, cpu_of);
        let mut trackers = Vec::new();
        for (name, t) in section.trackers {
            let history_max_us =
                push_history(history_us, &name, windows.get(&name).copied().flatten());
            trackers.push(ConsumerRow {
                algo: t.algo,
                answered: t.lists,
                latency_p50_us: t.latency_us.p50,
                latency_p99_us: t.latency_us.p99,
                latency_max_us: t.latency_us.max,
                history_max_us,
                deadline_misses: t.deadline_misses,
                missing: t.missing,
                accuracy: Accuracy::Gospa {
                    mean_m: t.gospa.mean_m,
                },
                cpu_percent: t.cpu_percent,
                name,
            });
        }
        trackers
    }

    /// The report as of now (a snapshot: samples.csv is not committed). The last `margin` radar
    /// seqs are not judged by the slot section (their estimates may be in flight). Stages: the
    /// radar window the estimators are judged over, one row per known or expected estimator,
    /// processes and cores, the multi-target section, then completeness over all of them.
    pub fn report(&self, margin: u64) -> Report {
        let loads = self.procs.loads();
        let window = self.radar_window();
        let estimators = self.estimator_reports(&window, &loads);
        let multi_target = self.multi.active().then(|| {
            let cpu = |name: &str| report_cpu(&loads, name);
            self.multi
                .section(window.last_seq.or(self.multi.scan_last()), &cpu)
        });
        let complete = window.finished
            && window.samples > 0
            && estimators
                .values()
                .all(|e| e.missing == 0 && e.duplicates == 0)
            && multi_target.as_ref().is_none_or(|m| {
                m.trackers
                    .values()
                    .all(|t| t.missing == 0 && t.duplicates == 0)
            });
        Report {
            format: ReportFormat,
            run_id: self.cfg.run_id.clone(),
            scenario: self
                .status
                .map(|s| decode_name(&s.scenario))
                .unwrap_or_default(),
            deadline_us: self.cfg.deadline_ns as f64 / 1e3,
            expected_estimators: self.cfg.expected.clone(),
            complete,
            radar: self.radar_report(&window),
            estimators,
            processes: process_reports(&loads),
            cores: self.core_reports(),
            slots: self.slots.section(margin),
            intake: self.intake.section(),
            multi_target,
            memory: self.rss.as_ref().map(RssSeries::report),
        }
    }

    /// What the emulator published (its final status) or, before its end, what arrived.
    fn radar_window(&self) -> RadarWindow {
        let finished = self.status.is_some_and(|s| s.phase == PHASE_FINISHED);
        let samples = match self.status {
            Some(s) if finished => s.samples,
            _ => self.radar_received,
        };
        let last_seq = match self.last_seq() {
            Some(l) => Some(l),
            None if finished => None,
            None => self.radar_max_seq,
        };
        RadarWindow {
            finished,
            samples,
            last_seq,
        }
    }

    /// The radar section. A multi-target run without radar samples counts scans (the
    /// emulator's status counts what it published, scans there). The wake-up lateness and the
    /// overruns are the emulator's own figures, in its FINISHED status only: before it, they are
    /// unknown (`None`), never a 0 the running status carries as a placeholder.
    fn radar_report(&self, window: &RadarWindow) -> RadarReport {
        let scans = self.radar_received == 0 && self.multi.active();
        let end = self.status.filter(|_| window.finished);
        let us = |ns: u64| ns as f64 / 1e3;
        RadarReport {
            samples: window.samples,
            kind: if scans {
                SampleKind::Scan
            } else {
                SampleKind::RadarSample
            },
            received: if scans {
                self.multi.scans_received()
            } else {
                self.radar_received
            },
            dropouts: self.radar_dropouts,
            rate_hz: self.status.and_then(|s| finite(s.rate_hz)),
            finished: window.finished,
            wake_lateness_us: WakeLatenessUs {
                p50: end.map(|s| us(s.wake_lateness_p50_ns)),
                p99: end.map(|s| us(s.wake_lateness_p99_ns)),
                max: end.map(|s| us(s.wake_lateness_max_ns)),
            },
            overruns: end.map(|s| s.overruns),
        }
    }

    /// One row per estimator seen or expected, judged over `window`.
    fn estimator_reports(
        &self,
        window: &RadarWindow,
        loads: &BTreeMap<String, ProcessLoad>,
    ) -> BTreeMap<String, EstimatorReport> {
        let mut names: BTreeSet<&String> = self.estimators.keys().collect();
        names.extend(self.cfg.expected.iter());
        // One pass over the pending estimates (bounded by PENDING_LIMIT), not one per name.
        let mut pending_by_name: BTreeMap<String, u64> = BTreeMap::new();
        for (e, _) in self.pending.values().flatten() {
            *pending_by_name.entry(decode_name(&e.name)).or_default() += 1;
        }
        names
            .into_iter()
            .map(|name| {
                let report = match self.estimators.get(name) {
                    Some(tr) => {
                        let start = if self.cfg.expected.contains(name) {
                            Some(0)
                        } else {
                            tr.first_seq
                        };
                        let missing = match (start, window.last_seq) {
                            (Some(a), Some(b)) => tr.seen.missing_in(a, b),
                            _ => 0,
                        };
                        let unpaired =
                            pending_by_name.get(name).copied().unwrap_or(0) + tr.unpaired_dropped;
                        estimator_report(tr, missing, unpaired, report_cpu(loads, name))
                    }
                    None => absent_estimator(window.samples),
                };
                (name.clone(), report)
            })
            .collect()
    }

    /// Busy share of every core over the run.
    fn core_reports(&self) -> BTreeMap<String, CoreReport> {
        self.cores
            .busy_percent()
            .into_iter()
            .filter(|(_, b)| b.is_finite())
            .map(|(c, b)| (c.to_string(), CoreReport { busy_percent: b }))
            .collect()
    }

    /// Builds the final report (and commits samples.csv). The CSV error, if any, is returned
    /// beside it.
    pub fn finish(mut self) -> (Report, Option<CsvError>) {
        let report = self.report(0);
        let mut csv_error = self.csv_error.take();
        if let Some(ps) = self.per_second.take() {
            if let Err(e) = ps.finish(&self.procs, &report) {
                csv_error.get_or_insert(e);
            }
        }
        if let Some(mut csv) = self.csv.take() {
            // Estimates whose truth never came (a CSV replay) are kept too, with NaN truth.
            let unpaired = std::mem::take(&mut self.pending);
            let result = unpaired
                .into_values()
                .flatten()
                .try_for_each(|(e, recv_ns)| {
                    let row = crate::pairing::unpaired_row(&e, recv_ns);
                    csv.write_row(&decode_name(&e.name), algo_name(e.algo), &row)
                })
                .and_then(|()| csv.commit());
            if let Err(e) = result {
                csv_error = Some(e);
            }
        }
        if let Some(e) = self.multi.finish_csv() {
            csv_error.get_or_insert(e);
        }
        (report, csv_error)
    }
}

/// The radar samples the estimators are judged over.
struct RadarWindow {
    /// The emulator reported its end.
    finished: bool,
    /// Published (from the final status), else received so far.
    samples: u64,
    /// The last seq of the window (`None`: nothing to judge yet).
    last_seq: Option<u64>,
}

/// A process's CPU share as the report keeps it (finite, two decimals).
/// The CPU % of the process `name`, or of a sharded tracker `name` the sum of its shards'.
fn report_cpu(loads: &BTreeMap<String, ProcessLoad>, name: &str) -> Option<f64> {
    let cpu = |l: &ProcessLoad| l.cpu_percent.and_then(finite);
    loads
        .get(name)
        .map_or_else(
            || {
                let shards = loads.iter().map(|(n, l)| (n.clone(), cpu(l)));
                crate::shards::group_cpu_percent(name, shards)
            },
            cpu,
        )
        .map(round_cpu_percent)
}

/// The row of an estimator that answered: its seq accounting, latencies and errors.
fn estimator_report(
    tr: &EstimatorTrack,
    missing: u64,
    unpaired: u64,
    cpu_percent: Option<f64>,
) -> EstimatorReport {
    let err = |f: fn(&crate::stats::ErrorAcc) -> Option<f64>| ErrorReport {
        pos_m: f(&tr.err_pos),
        x_m: f(&tr.err_x),
        y_m: f(&tr.err_y),
        psi_deg: f(&tr.err_psi_deg),
        v_mps: f(&tr.err_v),
    };
    EstimatorReport {
        algo: algo_name(tr.algo_code).to_string(),
        algo_code: tr.algo_code,
        pid: tr.pid,
        estimates: tr.seen.len(),
        missing,
        duplicates: tr.duplicates,
        out_of_order: tr.out_of_order,
        late: tr.late,
        deadline_misses: tr.deadline_misses,
        paired: tr.paired,
        unpaired,
        non_finite_errors: tr.non_finite_errors,
        diverged: tr.diverged,
        first_seq: tr.first_seq,
        last_seq: tr.max_seq,
        latency_clock: if tr.cross_host {
            LatencyClock::RealtimeCrossHost
        } else {
            LatencyClock::Monotonic
        },
        latency_us: tr.publish_latency.latency_us(),
        receipt_latency_us: tr.receipt_latency.latency_us(),
        wake_latency_us: tr.wake_latency.latency_us(),
        compute_ns: tr.compute.summary_ns(),
        cpu_percent,
        rms: err(|a| a.rms()),
        max_err: err(|a| a.max()),
    }
}

/// The row of an expected estimator that never answered: every sample missing.
fn absent_estimator(samples: u64) -> EstimatorReport {
    let nothing = NsHistogram::new();
    EstimatorReport {
        algo: "unknown".into(),
        algo_code: 0,
        pid: 0,
        estimates: 0,
        missing: samples,
        duplicates: 0,
        out_of_order: 0,
        late: 0,
        deadline_misses: 0,
        paired: 0,
        unpaired: 0,
        non_finite_errors: 0,
        diverged: 0,
        first_seq: None,
        last_seq: None,
        latency_clock: LatencyClock::Monotonic,
        latency_us: nothing.latency_us(),
        receipt_latency_us: nothing.latency_us(),
        wake_latency_us: nothing.latency_us(),
        compute_ns: nothing.summary_ns(),
        cpu_percent: None,
        rms: ErrorReport::NONE,
        max_err: ErrorReport::NONE,
    }
}

/// CPU and peak memory of every tracked process.
fn process_reports(loads: &BTreeMap<String, ProcessLoad>) -> BTreeMap<String, ProcessReport> {
    loads
        .iter()
        .map(|(n, l)| {
            let report = ProcessReport {
                pid: l.pid,
                cpu_percent: l.cpu_percent.and_then(finite).map(round_cpu_percent),
                max_rss_kib: l.max_rss_kib,
            };
            (n.clone(), report)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairing::tests::{estimate, truth};
    use crate::report::tests::checked;
    use wire::payload::{encode_name, PHASE_RUNNING, RADAR_VALID, STATUS_DIVERGED};
    use wire::Estimate;

    /// The publisher of the legitimate samples in these tests.
    const EMU: Origin = Origin {
        publisher_id: 0xe,
        node_pid: Some(1),
    };

    fn cfg(expected: &[&str]) -> AnalyzerConfig {
        AnalyzerConfig {
            run_id: "t".into(),
            deadline_ns: 1_000_000,
            expected: expected.iter().map(|s| s.to_string()).collect(),
            drain_ns: 500_000_000,
            status_every_ns: 0,
            sample_proc: false,
            rss_every_s: None,
        }
    }

    fn radar(seq: u64) -> Event {
        Event::Radar {
            sample: RadarSample {
                seq,
                t_sim_s: seq as f64 * 1e-3,
                publish_ns: 1_000_000 * seq,
                flags: RADAR_VALID,
                ..RadarSample::default()
            },
            recv_ns: 1_000_000 * seq + 30_000,
            from: EMU,
        }
    }

    /// The emulator's truth at `seq` (the origin, standing still), received at time 0.
    fn truth_at(seq: u64) -> Event {
        Event::Truth {
            sample: truth(seq, 0.0, 0.0),
            recv_ns: 0,
            from: EMU,
        }
    }

    fn status(phase: u32, samples: u64, recv_ns: u64) -> Event {
        Event::Status {
            sample: EmulatorStatus {
                phase,
                pid: 0,
                rate_hz: 1000.0,
                samples,
                last_seq: samples.checked_sub(1).unwrap_or(u64::MAX),
                wake_lateness_p50_ns: 10_000,
                wake_lateness_p99_ns: 50_000,
                wake_lateness_max_ns: 90_000,
                overruns: 0,
                scenario: encode_name("lane_change").unwrap(),
                host_id: 0,
            },
            recv_ns,
            from: EMU,
        }
    }

    fn est(name: &str, seq: u64, x_m: f64) -> Event {
        Event::Estimate {
            sample: estimate(name, seq, x_m, 0.0),
            recv_ns: 1_000_000 * seq + 80_000,
            from: EMU,
        }
    }

    #[test]
    fn a_complete_run_pairs_every_estimate_and_ends_when_all_answered() {
        let mut a = Analyzer::new(cfg(&["a", "b"]), None);
        assert!(!a.handle(status(PHASE_RUNNING, 0, 0)).done);
        for seq in 0..10 {
            a.handle(radar(seq));
            // Estimates of "b" arrive before the truth: they wait for it.
            a.handle(est("b", seq, 0.2));
            a.handle(Event::Truth {
                sample: truth(seq, 0.0, 0.0),
                recv_ns: 1_000_000 * seq + 40_000,
                from: EMU,
            });
            a.handle(est("a", seq, 0.1));
        }
        assert!(!a.handle(Event::Tick { now_ns: 20_000_000 }).done);
        assert!(a.handle(status(PHASE_FINISHED, 10, 21_000_000)).done);
        let (r, csv_err) = a.finish();
        assert!(csv_err.is_none());
        checked(&r);
        assert!(r.complete, "{r:?}");
        assert_eq!(r.radar.samples, 10);
        assert_eq!(r.radar.received, 10);
        for (name, x) in [("a", 0.1), ("b", 0.2)] {
            let e = &r.estimators[name];
            assert_eq!(
                (e.estimates, e.missing, e.duplicates, e.paired),
                (10, 0, 0, 10)
            );
            let near =
                |v: Option<f64>, want: f64, tol: f64| v.is_some_and(|v| (v - want).abs() < tol);
            assert!(near(e.rms.pos_m, x, 1e-12), "{e:?}");
            assert!(near(e.max_err.x_m, x, 1e-12), "{e:?}");
            assert_eq!(e.deadline_misses, 0);
            assert!(near(e.latency_us.p50, 50.0, 0.1), "{e:?}");
            assert_eq!(e.algo, "luenberger");
        }
        assert_eq!(r.radar.wake_lateness_us.p99, Some(50.0));
        assert_eq!(r.scenario, "lane_change");
    }

    #[test]
    fn missing_and_absent_estimators_make_the_run_incomplete() {
        let mut a = Analyzer::new(cfg(&["a", "ghost"]), None);
        for seq in 0..5 {
            a.handle(radar(seq));
            a.handle(truth_at(seq));
            if seq != 2 {
                a.handle(est("a", seq, 0.0));
            }
            // A late joiner "c" (not expected) starts at seq 3: its window starts there.
            if seq >= 3 {
                a.handle(est("c", seq, 0.0));
            }
        }
        a.handle(est("a", 4, 0.0));
        a.handle(status(PHASE_FINISHED, 5, 10_000_000));
        // "ghost" never answers: the run ends only after the drain time.
        assert!(!a.handle(Event::Tick { now_ns: 11_000_000 }).done);
        assert!(
            a.handle(Event::Tick {
                now_ns: 600_000_000
            })
            .done
        );
        let (r, _) = a.finish();
        checked(&r);
        assert!(!r.complete);
        assert_eq!(r.estimators["a"].missing, 1);
        assert_eq!(r.estimators["a"].duplicates, 1);
        assert_eq!(r.estimators["c"].missing, 0);
        assert_eq!(r.estimators["c"].estimates, 2);
        assert_eq!(r.estimators["ghost"].missing, 5);
        assert_eq!(r.estimators["ghost"].estimates, 0);
        assert_eq!(r.estimators["ghost"].latency_us.p50, None);
        assert_eq!(r.estimators["ghost"].rms, ErrorReport::NONE);
    }

    #[test]
    fn without_truth_the_run_completes_on_estimates_alone() {
        let mut a = Analyzer::new(cfg(&["a"]), None);
        for seq in 0..4 {
            a.handle(radar(seq));
            a.handle(est("a", seq, 0.0));
        }
        assert!(a.handle(status(PHASE_FINISHED, 4, 5_000_000)).done);
        let (r, _) = a.finish();
        checked(&r);
        assert!(r.complete);
        let e = &r.estimators["a"];
        assert_eq!((e.estimates, e.paired, e.unpaired), (4, 0, 4));
        assert_eq!(e.rms, ErrorReport::NONE);
    }

    #[test]
    fn samples_csv_has_a_row_per_estimate_paired_or_not() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("samples.csv");
        let mut a = Analyzer::new(cfg(&["a"]), Some(CsvSink::create(&path).unwrap()));
        for seq in 0..3 {
            a.handle(radar(seq));
            if seq < 2 {
                a.handle(truth_at(seq));
            }
            a.handle(est("a", seq, 0.5));
        }
        a.handle(status(PHASE_FINISHED, 3, 600_000_000));
        let (r, err) = a.finish();
        assert!(err.is_none());
        checked(&r);
        assert_eq!(r.estimators["a"].unpaired, 1);
        let text = std::fs::read_to_string(&path).unwrap();
        let rows: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(rows.len(), 3);
        assert!(
            rows[2].starts_with("a,luenberger,2,") && rows[2].contains("NaN"),
            "{}",
            rows[2]
        );
    }

    #[test]
    fn a_shutdown_ends_the_run_at_once() {
        let mut a = Analyzer::new(cfg(&[]), None);
        a.handle(radar(0));
        assert!(a.handle(Event::Shutdown { now_ns: 1 }).done);
        let (r, _) = a.finish();
        checked(&r);
        assert!(!r.radar.finished);
        assert!(!r.complete);
        assert_eq!(r.radar.samples, 1);
    }

    #[test]
    fn the_report_serialises_with_the_documented_keys() {
        let mut a = Analyzer::new(cfg(&["a"]), None);
        a.handle(radar(0));
        a.handle(truth_at(0));
        a.handle(est("a", 0, 0.0));
        a.handle(status(PHASE_FINISHED, 1, 2_000_000));
        let (r, _) = a.finish();
        let v: serde_json::Value = serde_json::to_value(&r).unwrap();
        for key in ["run_id", "radar", "estimators", "processes", "cores"] {
            assert!(v.get(key).is_some(), "{key}");
        }
        for key in ["p50", "p99", "max"] {
            assert!(v["radar"]["wake_lateness_us"].get(key).is_some());
        }
        let e = &v["estimators"]["a"];
        for key in [
            "algo",
            "estimates",
            "missing",
            "duplicates",
            "deadline_misses",
            "latency_us",
            "compute_ns",
            "cpu_percent",
            "rms",
        ] {
            assert!(e.get(key).is_some(), "{key}");
        }
        for key in ["p50", "p90", "p99", "p999", "max"] {
            assert!(e["latency_us"].get(key).is_some(), "{key}");
        }
        for key in ["pos_m", "psi_deg", "v_mps"] {
            assert!(e["rms"].get(key).is_some(), "{key}");
        }
        assert_eq!(v["format"], "ycoo-report-v5");
        let back: Report = serde_json::from_value(v).expect("the report reads back");
        assert_eq!(back, r);
        checked(&r);
        assert!(r.summary_table().contains("luenberger"));
    }

    /// Every value the monitor may lack (no emulator status, no truth, an estimator that never
    /// answered, a non-finite estimate, a process observed once) is written as null and the
    /// report still reads back into the same value.
    #[test]
    fn a_report_full_of_absent_values_reads_back_equal() {
        let mut a = Analyzer::new(cfg(&["a", "ghost"]), None);
        a.handle(radar(0));
        a.handle(est("a", 0, 0.0));
        a.handle(truth_at(1));
        let mut diverged = estimate("a", 1, f64::NAN, f64::INFINITY);
        diverged.status |= STATUS_DIVERGED;
        a.handle(Event::Estimate {
            sample: diverged,
            recv_ns: 1_100_000,
            from: EMU,
        });
        // A non-finite state is accepted only with the DIVERGED bit (without it, it is dropped
        // as implausible: see `a_nan_state_without_the_diverged_bit_is_dropped`).
        let mut swapped = estimate("a", 2, f64::NAN, 0.0);
        swapped.status |= STATUS_DIVERGED;
        swapped.pid = 78;
        a.handle(Event::Estimate {
            sample: swapped,
            recv_ns: 2_100_000,
            from: EMU,
        });
        a.handle(Event::Shutdown { now_ns: 3_000_000 });
        let (r, _) = a.finish();
        let e = &r.estimators["a"];
        assert_eq!((e.paired, e.non_finite_errors, e.diverged), (1, 1, 2));
        // Each part on its own: x, position and heading were not finite, y and speed were.
        for part in [e.rms, e.max_err] {
            assert_eq!((part.pos_m, part.x_m, part.psi_deg), (None, None, None));
            assert_eq!((part.y_m, part.v_mps), (Some(0.0), Some(0.0)));
        }
        assert_eq!(r.radar.rate_hz, None);
        assert_eq!(r.estimators["ghost"].compute_ns.max, None);
        let swap = &r.slots.slots["a"].swaps[0];
        assert_eq!(swap.max_jump.pos_m, None);
        checked(&r);
        assert!(r.summary_table().contains("ghost"));
    }

    const ROGUE: Origin = Origin {
        publisher_id: 0xbad,
        node_pid: Some(666),
    };

    /// A second publisher sends one rogue sample of every class amid a legitimate run. Old code:
    /// the bitset of seqs tried to allocate 125 GB (seq + 10^12) or 2.3e18 bytes (an estimate
    /// at 2^64-1) and aborted; a rogue truth at 2^64-1 emptied the truth window; the NaN state
    /// and the invalid names became duplicates or new estimators (an incomplete run).
    #[test]
    fn rogue_samples_are_dropped_by_kind_under_their_publisher_and_change_nothing_else() {
        let mut a = Analyzer::new(cfg(&["a"]), None);
        let rogue_radar = |seq: u64, f: &dyn Fn(&mut RadarSample)| {
            let Event::Radar { mut sample, .. } = radar(seq.min(1000)) else {
                unreachable!()
            };
            sample.seq = seq;
            f(&mut sample);
            Event::Radar {
                sample,
                recv_ns: 0,
                from: ROGUE,
            }
        };
        let rogue_est = |f: &dyn Fn(&mut Estimate)| {
            let mut sample = estimate("a", 3, 0.0, 0.0);
            sample.pid = 666;
            f(&mut sample);
            Event::Estimate {
                sample,
                recv_ns: 0,
                from: ROGUE,
            }
        };
        for seq in 0..10 {
            a.handle(radar(seq));
            a.handle(truth_at(seq));
            if seq == 5 {
                a.handle(rogue_radar(4 + 1_000_000_000_000, &|_| {}));
                a.handle(rogue_radar(u64::MAX, &|_| {}));
                a.handle(rogue_radar(6, &|r| r.t_sim_s += 1e6));
                a.handle(rogue_radar(6, &|r| r.t_sim_s = 1e308));
                a.handle(rogue_radar(6, &|r| r.x_m = f64::NAN));
                a.handle(rogue_radar(6, &|r| r.y_m = f64::INFINITY));
                a.handle(rogue_radar(6, &|r| r.flags |= 1 << 9));
                a.handle(rogue_radar(5, &|_| {}));
                a.handle(rogue_radar(2, &|_| {}));
                a.handle(rogue_est(&|e| e.seq = u64::MAX));
                a.handle(rogue_est(&|e| e.algo = 77));
                a.handle(rogue_est(&|e| e.name[..3].copy_from_slice(b"\xff\xfe\x01")));
                a.handle(rogue_est(&|e| e.state.x_m = f64::NAN));
                let mut t = truth(u64::MAX, 0.0, 0.0);
                t.t_sim_s = 0.005;
                a.handle(Event::Truth {
                    sample: t,
                    recv_ns: 0,
                    from: ROGUE,
                });
                let Event::Status { mut sample, .. } = status(PHASE_FINISHED, 1, 0) else {
                    unreachable!()
                };
                sample.last_seq = u64::MAX - 1;
                a.handle(Event::Status {
                    sample,
                    recv_ns: 0,
                    from: ROGUE,
                });
            }
            a.handle(est("a", seq, 0.0));
        }
        assert!(a.handle(status(PHASE_FINISHED, 10, 20_000_000)).done);
        let (r, _) = a.finish();
        checked(&r);
        assert!(r.complete, "{r:?}");
        assert_eq!(r.estimators.keys().collect::<Vec<_>>(), ["a"]);
        let e = &r.estimators["a"];
        assert_eq!(
            (e.estimates, e.missing, e.duplicates, e.paired),
            (10, 0, 0, 10)
        );
        assert_eq!((r.radar.received, r.slots.radar_last_seq), (10, Some(9)));
        assert_eq!(r.slots.radar_faults.out_of_order_seq, 0);
        let rogue = &r.intake.publishers["bad"];
        assert_eq!(rogue.node_pid, Some(666));
        assert_eq!(rogue.payload_pids, vec![666]);
        assert_eq!((rogue.received, rogue.accepted), (15, 0));
        let want: BTreeMap<String, u64> = [
            ("seq_jump", 5),
            ("time_jump", 2),
            ("non_finite", 3),
            ("bad_flags", 1),
            ("duplicate_seq", 2),
            ("unknown_algo", 1),
            ("bad_name", 1),
        ]
        .into_iter()
        .map(|(k, n)| (k.to_string(), n))
        .collect();
        assert_eq!(rogue.dropped, want);
        assert_eq!(r.intake.dropped, 15);
        let emu = &r.intake.publishers["e"];
        assert!(emu.dropped.is_empty() && emu.received == emu.accepted);
        assert!(r.summary_table().contains("dropped 15 samples"));
    }

    /// The per-second CSV has its header, one row per second and estimator, and its columns add
    /// up to the report.
    #[test]
    fn the_per_second_csv_adds_up_to_the_report() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("per_second.csv");
        let ps = PerSecond::create(&path).unwrap();
        let mut a = Analyzer::new(cfg(&["a"]), None).with_per_second(ps);
        // 3.5 s at 100 Hz (radar every 10 ms); "a" skips seqs 100..=104 and the last two.
        for seq in 0..350u64 {
            let at = 10_000_000 * seq;
            let mut r = radar(seq);
            if let Event::Radar { recv_ns, .. } = &mut r {
                *recv_ns = at;
            }
            a.handle(r);
            if !(100..105).contains(&seq) && seq < 348 {
                let mut e = estimate("a", seq, 0.0, 0.0);
                e.times.radar_publish_ns = at;
                e.times.publish_ns = at + 40_000 + seq;
                a.handle(Event::Estimate {
                    sample: e,
                    recv_ns: at + 50_000,
                    from: EMU,
                });
            }
        }
        a.handle(status(PHASE_FINISHED, 350, 3_500_000_000));
        let (r, err) = a.finish();
        assert!(err.is_none());
        let mut rd = csv::Reader::from_path(&path).unwrap();
        let header: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header, crate::export::PER_SECOND_HEADER);
        let rows: Vec<csv::StringRecord> = rd.records().map(|r| r.unwrap()).collect();
        let a_rows: Vec<&csv::StringRecord> = rows.iter().filter(|r| &r[1] == "a").collect();
        assert_eq!(
            a_rows.iter().map(|r| &r[0]).collect::<Vec<_>>(),
            ["1", "2", "3", "4"]
        );
        let sum =
            |col: usize| -> i64 { a_rows.iter().map(|r| r[col].parse::<i64>().unwrap()).sum() };
        let e = &r.estimators["a"];
        assert_eq!((e.estimates, e.missing), (343, 7));
        assert_eq!(sum(2), 343);
        assert_eq!(sum(3), 7);
        // The 5 skipped seqs are found in the second they were skipped in.
        assert_eq!(&a_rows[1][3], "5");
        let mean: f64 = a_rows[0][5].parse().unwrap();
        assert!((40.0..41.0).contains(&mean), "{mean}");
        let (min, max): (f64, f64) = (a_rows[0][4].parse().unwrap(), a_rows[0][6].parse().unwrap());
        assert!(min <= mean && mean <= max);
    }

    #[test]
    fn the_dashboard_gets_a_snapshot_each_status_period_instead_of_the_status_line() {
        use std::sync::{Arc, Mutex};
        let got: Arc<Mutex<Vec<Snapshot>>> = Arc::default();
        let sink = Arc::clone(&got);
        let mut c = cfg(&["a", "b", "c"]);
        c.status_every_ns = 1_000_000_000;
        let mut a =
            Analyzer::new(c, None).with_dashboard(move |s| sink.lock().unwrap().push(s), false);
        let mut status_lines = 0;
        let mut snapshots = 0;
        for seq in 0..=2500 {
            let mut steps = vec![a.handle(radar(seq)), a.handle(truth_at(seq))];
            steps.push(a.handle(est("a", seq, 0.1)));
            if !(100..110).contains(&seq) {
                steps.push(a.handle(est("b", seq, 0.3)));
            }
            status_lines += steps.iter().filter(|s| s.status_line.is_some()).count();
            snapshots += steps.iter().filter(|s| s.dashboard).count();
        }
        assert_eq!(status_lines, 0);
        let got = got.lock().unwrap();
        assert_eq!(got.len(), 2);
        assert_eq!(snapshots, 2);
        let last = &got[1];
        assert_eq!(last.run_id, "t");
        assert!((last.elapsed_s - 2.0).abs() < 0.01, "{last:?}");
        // 1000 radar samples in the second between the two snapshots.
        let rate = last.radar_rate_hz.unwrap();
        assert!((rate - 1000.0).abs() < 5.0, "{rate}");
        assert_eq!(got[0].radar_rate_hz, None);
        let names: Vec<&str> = last.estimators.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"]);
        let (ra, rb, rc) = (
            &last.estimators[0],
            &last.estimators[1],
            &last.estimators[2],
        );
        assert_eq!((ra.missing, rb.missing), (0, 10));
        // "c" never answered: every seq up to the newest radar seq less the margin is missing.
        assert_eq!(rc.missing, 2000 - DASHBOARD_RADAR_MARGIN + 1);
        assert_eq!(rc.algo, "-");
        let p99 = ra.latency_p99_us.unwrap();
        assert!((p99 - 50.0).abs() < 0.1, "{p99}");
        assert_eq!(ra.history_max_us.len(), 2);
        assert!(ra
            .history_max_us
            .iter()
            .all(|m| m.is_some_and(|m| (m - 50.0).abs() < 0.1)));
        assert_eq!(rc.history_max_us, vec![None, None]);
        let Accuracy::Truth { pos_m, .. } = ra.accuracy else {
            panic!("{:?}", ra.accuracy);
        };
        assert!((pos_m.unwrap() - 0.1).abs() < 1e-9);
        assert_eq!(rc.accuracy, Accuracy::None);
        assert!(last.trackers.is_empty() && last.scans_received.is_none());
    }

    #[test]
    fn the_last_radar_sample_is_counted_when_it_comes_after_the_last_estimate() {
        // A CSV replay: no truth, so only the estimates were waited for; the last radar
        // sample (polled) came after the last estimate and the end status (event-driven).
        let mut a = Analyzer::new(cfg(&["a"]), None);
        for seq in 0..4 {
            a.handle(radar(seq));
            a.handle(est("a", seq, 0.0));
        }
        a.handle(est("a", 4, 0.0));
        assert!(!a.handle(status(PHASE_FINISHED, 5, 5_000_000)).done);
        assert!(a.handle(radar(4)).done);
        let r = a.report(0);
        assert_eq!((r.radar.samples, r.radar.received), (5, 5));
        assert_eq!(r.slots.radar_last_seq, Some(4));
        assert_eq!(r.estimators["a"].estimates, 5);
        assert!(r.complete, "{r:?}");
    }

    #[test]
    fn the_emulator_lateness_is_unknown_until_its_end_status() {
        let mut a = Analyzer::new(cfg(&["a"]), None);
        a.handle(status(PHASE_RUNNING, 0, 0));
        for seq in 0..3 {
            a.handle(radar(seq));
            a.handle(est("a", seq, 0.0));
        }
        // Stopped (the dashboard's q) while the emulator runs on: no figures, not zeros.
        a.handle(Event::Shutdown { now_ns: 4_000_000 });
        let r = a.report(0);
        checked(&r);
        assert_eq!(r.radar.overruns, None);
        assert_eq!(r.radar.wake_lateness_us.p99, None);
        let line = r.summary_table();
        assert!(line.contains("lateness not known"), "{line}");
        assert!(!line.contains("p99 0.0 us"), "{line}");
        // With the end status, the emulator's own figures.
        let mut end = status(PHASE_FINISHED, 3, 5_000_000);
        if let Event::Status { sample, .. } = &mut end {
            sample.overruns = 25;
            sample.wake_lateness_p99_ns = 863_000;
        }
        a.handle(end);
        let r = a.report(0);
        assert_eq!(r.radar.overruns, Some(25));
        assert_eq!(r.radar.wake_lateness_us.p99, Some(863.0));
        assert!(r.summary_table().contains("p99 863.0 us"));
    }

    #[test]
    fn a_scene_run_counts_the_scans_it_received() {
        let mut a = Analyzer::new(cfg(&[]), None);
        for seq in 0..41 {
            a.handle(Event::Scan {
                header: wire::payload::ScanHeader {
                    seq,
                    t_sim_s: seq as f64 * 0.1,
                    publish_ns: 1_000,
                    ..Default::default()
                },
                detections: 0,
                recv_ns: 2_000 + seq,
                from: EMU,
            });
        }
        a.handle(status(PHASE_FINISHED, 41, 5_000_000));
        let r = a.report(0);
        assert_eq!(r.radar.kind, SampleKind::Scan);
        assert_eq!((r.radar.samples, r.radar.received), (41, 41));
        let line = r.summary_table();
        assert!(line.contains("41 scans at"), "{line}");
        assert!(line.contains("(41 received by the monitor"), "{line}");
    }

    #[test]
    fn truth_far_behind_the_window_is_not_kept_and_memory_is_allocated_once() {
        let mut a = Analyzer::new(cfg(&["a"]), None);
        let cap = a.truth.capacity();
        a.handle(truth_at(0));
        a.handle(truth_at(TRUTH_WINDOW as u64 * 3));
        assert!(!a.truth.contains(0));
        assert!(a.truth.contains(TRUTH_WINDOW as u64 * 3));
        assert_eq!(a.truth.capacity(), cap);
    }
}
