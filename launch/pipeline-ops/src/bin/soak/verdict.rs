//! The soak's verdict: merges the monitor's report segments, explains every loss by a crash or an
//! injected fault, and builds the summary (soak.json, `--json`).
//!
//! * A gap of the slot (radar seqs the monitor received without an estimate) is explained seq by
//!   seq: inside the window between a SIGKILLed estimator's last estimate and the next process's
//!   first one, or at an injected `reorder`/`backwards` seq (the estimator skips such a sample).
//! * A radar seq the monitor did not receive inside its window is explained by an injected
//!   silence or an emulator outage (the seqs just before an `EmulatorResume`).
//! * Seqs between two monitor segments were observed by nobody (the monitor was dead): reported,
//!   not counted as loss.
//!
//! The segments (`report-NNN.json`) are read as [`monitor::report::Report`]: a segment that does
//! not parse (torn, another report format, a wrong type) is an error naming the file. The verdict
//! takes typed inputs ([`VerdictInputs`]), not the command line, and runs in named steps:
//! [`load_segments`], [`Explanations::gather`], [`merge_segment`] (gaps via [`radar_gaps`] and
//! [`slot_gaps`], swaps, estimator figures), [`process_rows`], [`check_rss_growth`] and
//! [`build_summary`].

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use monitor::report::Report;
use monitor::slots::SlotReport;
use monitor::stats::LatencyUs;
use serde::Serialize;
use serde_json::Value;

/// Everything the verdict reads besides the files in `out`.
#[derive(Debug, Clone, Copy)]
pub struct VerdictInputs<'a> {
    /// The soak's output directory: report-NNN.json, injected.json, emulator-N.json.
    pub out: &'a Path,
    /// The logical estimator slot judged (its wire name).
    pub slot: &'a str,
    /// The planned length of the soak.
    pub minutes: f64,
    /// A process whose RSS grew more than this fails the soak.
    pub rss_growth_limit_kib: i64,
    /// The supervisor's event log.
    pub events: &'a [Event],
    /// Every process instance of the soak.
    pub processes: &'a [ProcessRecord<'a>],
}

/// One supervised process instance, as the verdict needs it.
#[derive(Debug, Clone, Copy)]
pub struct ProcessRecord<'a> {
    /// e.g. `emulator#0`, `monitor#1`, `primary#3`.
    pub label: &'a str,
    pub pid: u32,
    /// Its stdout and stderr (the estimators' `stats` lines are read from it).
    pub log: &'a Path,
    /// (seconds since the soak start, VmRSS KiB, CPU ticks)
    pub samples: &'a [(f64, u64, u64)],
    pub exit: Option<i32>,
    /// Average CPU share of one core over the sampled lifetime.
    pub cpu_percent: Option<f64>,
    /// RSS growth (late minus early median), `None` with too few samples.
    pub rss_growth_kib: Option<i64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum EventKind {
    Start,
    Swap,
    SwapFailed,
    CrashEstimator,
    CrashMonitor,
    CrashEmulator,
    EmulatorResume,
    Restart,
    Cleanup,
    OutageCpu,
    /// SIGSTOP of a process, SIGCONT after `value` ms (within the absorbed stall, nothing lost).
    Stall,
    UnplannedExit,
    End,
}

#[derive(Debug, Clone, Serialize)]
pub struct Event {
    pub t_s: f64,
    pub kind: EventKind,
    pub detail: String,
    pub pid: Option<u32>,
    pub seq: Option<u64>,
    /// A measured figure (the estimator's CPU share during an emulator outage).
    pub value: Option<f64>,
}

#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Jump {
    pub pos_m: f64,
    pub psi_deg: f64,
    pub v_mps: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Gap {
    pub segment: u32,
    pub kind: &'static str,
    pub first_seq: u64,
    pub last_seq: u64,
    pub explained: u64,
    pub unexplained: u64,
    pub why: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct SwapRow {
    pub from_pid: u64,
    pub to_pid: u64,
    pub from_algo: String,
    pub to_algo: String,
    pub overlap: u64,
    pub handover_seq: u64,
    pub jump: Jump,
}

#[derive(Debug, Clone, Serialize)]
pub struct ProcRow {
    pub pid: u32,
    pub lifetime_s: f64,
    pub cpu_percent: Option<f64>,
    pub rss_first_kib: Option<u64>,
    pub rss_last_kib: Option<u64>,
    pub rss_growth_kib: Option<i64>,
    pub exit: Option<i32>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub minutes: f64,
    pub radar_samples: u64,
    pub swaps: u64,
    pub swaps_failed: u64,
    pub crashes_injected: u64,
    /// Stalls (SIGSTOP, then SIGCONT) of the emulator, the estimator and the monitor.
    pub stalls_injected: u64,
    pub bad_samples_injected: u64,
    /// Scheduled bad samples that fell into an emulator outage (never published).
    pub bad_samples_not_published: u64,
    pub missing_explained: u64,
    pub missing_unexplained: u64,
    pub unobserved_monitor_outage: u64,
    /// CPU share of the waiting estimator while the emulator was dead (one entry per outage).
    pub estimator_cpu_during_emulator_outage_percent: Vec<f64>,
    pub max_swap_jump: Jump,
    pub max_crash_handover_jump: Jump,
    pub rss_growth_kib: BTreeMap<String, i64>,
    pub rss_growth_limit_kib: i64,
    pub passed: bool,
    pub failures: Vec<String>,
    pub segments: u32,
    /// The slot's publish latency in each segment (null: the slot was not in it).
    pub latency_us: BTreeMap<String, Option<LatencyUs>>,
    pub deadline_misses: u64,
    pub diverged_estimates: u64,
    pub max_err_pos_m: f64,
    /// Radar faults seen by the monitors, summed over the segments (by report.json key).
    pub radar_faults_seen: BTreeMap<String, u64>,
    /// Radar samples a monitor missed although their estimate arrived (its own overflow).
    pub radar_missed_by_monitor: u64,
    pub emulator: Vec<Value>,
    pub estimator_input_counters: BTreeMap<String, u64>,
    pub injected: Value,
    pub gaps: Vec<Gap>,
    pub swap_list: Vec<SwapRow>,
    pub processes: BTreeMap<String, ProcRow>,
    pub events: Vec<Event>,
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// An unknown part (`None` in the report) is NaN here, written as null like before.
fn jump_of(j: &monitor::slots::Jump) -> Jump {
    let f = |v: Option<f64>| v.unwrap_or(f64::NAN);
    Jump {
        pos_m: f(j.pos_m),
        psi_deg: f(j.psi_deg),
        v_mps: f(j.v_mps),
    }
}

fn max_jump(a: Jump, b: Jump) -> Jump {
    let m = |x: f64, y: f64| if y.is_nan() { x } else { x.max(y) };
    Jump {
        pos_m: m(a.pos_m, b.pos_m),
        psi_deg: m(a.psi_deg, b.psi_deg),
        v_mps: m(a.v_mps, b.v_mps),
    }
}

/// Step 1: the monitor's segments `report-000.json`, `report-001.json`, ... up to the first
/// absent number, each read as a typed [`Report`].
pub fn load_segments(out: &Path) -> anyhow::Result<Vec<(u32, Report)>> {
    let mut segments = Vec::new();
    for n in 0.. {
        let path = out.join(format!("report-{n:03}.json"));
        if !path.exists() {
            break;
        }
        let report = Report::read(&path).with_context(|| {
            format!("reading monitor segment {} (a torn write?)", path.display())
        })?;
        segments.push((n, report));
    }
    Ok(segments)
}

/// What can explain a loss: the injected faults and the supervisor's crashes and restarts.
#[derive(Debug, Clone, Default)]
pub struct Explanations {
    /// injected.json as the emulator wrote it (copied into the summary).
    pub injected: Value,
    /// (kind, seq, seq_end) of every injected fault.
    pub faults: Vec<(String, u64, u64)>,
    /// Seqs the estimator skips by design (an injected reorder or backwards sample).
    pub skipped_seqs: Vec<u64>,
    /// `[first, last]` seqs of the injected silences.
    pub silences: Vec<(u64, u64)>,
    /// Pids of the SIGKILLed estimators.
    pub killed: Vec<u64>,
    /// First seq published after each emulator restart.
    pub resumes: Vec<u64>,
}

impl Explanations {
    /// Step 2: reads OUT/injected.json (none: no faults) and the crash events.
    pub fn gather(out: &Path, events: &[Event]) -> Self {
        let injected = read_json(&out.join("injected.json")).unwrap_or(Value::Array(vec![]));
        let faults: Vec<(String, u64, u64)> = injected
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|f| {
                        (
                            f["kind"].as_str().unwrap_or("").to_string(),
                            u(&f["seq"]),
                            u(&f["seq_end"]),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        let skipped_seqs = faults
            .iter()
            .filter(|f| f.0 == "reorder" || f.0 == "backwards")
            .map(|f| f.1)
            .collect();
        let silences = faults
            .iter()
            .filter(|f| f.0 == "silence")
            .map(|f| (f.1, f.2))
            .collect();
        let killed = events
            .iter()
            .filter(|e| e.kind == EventKind::CrashEstimator)
            .filter_map(|e| e.pid.map(u64::from))
            .collect();
        let resumes = events
            .iter()
            .filter(|e| e.kind == EventKind::EmulatorResume)
            .filter_map(|e| e.seq)
            .collect();
        Explanations {
            injected,
            faults,
            skipped_seqs,
            silences,
            killed,
            resumes,
        }
    }
}

/// Step 3a: the radar seqs a segment's monitor did not receive, each explained by an injected
/// silence or an emulator outage (or not).
pub fn radar_gaps(segment: u32, report: &Report, why: &Explanations) -> Vec<Gap> {
    report
        .slots
        .radar_gaps
        .iter()
        .map(|&[a, b]| {
            let silent = why.silences.iter().any(|&(s0, s1)| s0 <= a && b <= s1);
            let outage = why.resumes.iter().any(|&r| r == b + 1);
            let ok = silent || outage;
            Gap {
                segment,
                kind: "radar not received",
                first_seq: a,
                last_seq: b,
                explained: if ok { b - a + 1 } else { 0 },
                unexplained: if ok { 0 } else { b - a + 1 },
                why: if silent {
                    "injected silence".into()
                } else if outage {
                    "emulator crash".into()
                } else {
                    "unexplained".into()
                },
            }
        })
        .collect()
}

/// Step 3b: the slot's gaps (radar received, no estimate), explained seq by seq by an estimator
/// crash (between a killed process's last estimate and the next process's first) or a skipped
/// injected sample.
pub fn slot_gaps(segment: u32, slot: &SlotReport, why: &Explanations) -> Vec<Gap> {
    let procs: Vec<(u64, u64, u64)> = slot
        .processes
        .iter()
        .map(|p| (u64::from(p.pid), p.first_seq, p.last_seq))
        .collect();
    // Windows (exclusive) between a killed process's last estimate and the next first one.
    let crash_windows: Vec<(u64, u64)> = procs
        .iter()
        .filter(|p| why.killed.contains(&p.0))
        .map(|p| {
            let next = procs
                .iter()
                .filter(|q| q.1 > p.2)
                .map(|q| q.1)
                .min()
                .unwrap_or(u64::MAX);
            (p.2, next)
        })
        .collect();
    slot.gaps
        .iter()
        .map(|&[a, b]| {
            let mut explained = 0;
            let mut reasons = Vec::new();
            for s in a..=b {
                if crash_windows.iter().any(|&(l, f)| l < s && s < f) {
                    explained += 1;
                    if !reasons.contains(&"estimator crash") {
                        reasons.push("estimator crash");
                    }
                } else if why.skipped_seqs.contains(&s) {
                    explained += 1;
                    if !reasons.contains(&"injected reorder/backwards") {
                        reasons.push("injected reorder/backwards");
                    }
                }
            }
            let total = b - a + 1;
            if explained < total {
                reasons.push("unexplained");
            }
            Gap {
                segment,
                kind: "no estimate",
                first_seq: a,
                last_seq: b,
                explained,
                unexplained: total - explained,
                why: reasons.join(" + "),
            }
        })
        .collect()
}

/// What the segments add up to.
#[derive(Debug, Clone, Default)]
pub struct Merged {
    pub gaps: Vec<Gap>,
    /// By (from pid, to pid): the segment that saw the longest overlap wins.
    pub swaps: BTreeMap<(u64, u64), SwapRow>,
    pub latency: BTreeMap<String, Option<LatencyUs>>,
    pub deadline_misses: u64,
    pub diverged: u64,
    pub max_err_pos_m: f64,
    pub radar_faults: BTreeMap<String, u64>,
    pub radar_samples: u64,
    pub missed_by_monitor: u64,
    pub unobserved: u64,
    prev_last: Option<u64>,
}

/// Step 3: adds segment `n` (in order) to `m`: radar window, unobserved seqs since the previous
/// segment, faults, gaps, swaps and the slot's estimator figures.
pub fn merge_segment(m: &mut Merged, n: u32, seg: &Report, slot: &str, why: &Explanations) {
    let sl = &seg.slots;
    if let (Some(f), Some(l)) = (sl.radar_first_seq, sl.radar_last_seq) {
        let radar_gap: u64 = sl.radar_gaps.iter().map(|g| g[1] - g[0] + 1).sum();
        m.radar_samples += (l - f + 1).saturating_sub(radar_gap);
        if let Some(p) = m.prev_last {
            m.unobserved += f.saturating_sub(p + 1);
        }
        m.prev_last = Some(l);
    }
    m.missed_by_monitor += sl.radar_missed_by_monitor;
    for (k, v) in sl.radar_faults.counts() {
        *m.radar_faults.entry(k.to_string()).or_default() += v;
    }
    m.gaps.extend(radar_gaps(n, seg, why));
    if let Some(slot_report) = sl.slots.get(slot) {
        m.gaps.extend(slot_gaps(n, slot_report, why));
        for sw in &slot_report.swaps {
            let key = (u64::from(sw.from_pid), u64::from(sw.to_pid));
            let row = SwapRow {
                from_pid: key.0,
                to_pid: key.1,
                from_algo: sw.from_algo.clone(),
                to_algo: sw.to_algo.clone(),
                overlap: sw.overlap,
                handover_seq: sw.handover_seq,
                jump: jump_of(&sw.max_jump),
            };
            if m.swaps
                .get(&key)
                .is_none_or(|old| row.overlap > old.overlap)
            {
                m.swaps.insert(key, row);
            }
        }
    }
    let est = seg.estimators.get(slot);
    m.latency
        .insert(format!("segment-{n:03}"), est.map(|e| e.latency_us));
    if let Some(e) = est {
        m.deadline_misses += e.deadline_misses;
        m.diverged += e.diverged;
        if let Some(err) = e.max_err.pos_m.filter(|v| v.is_finite()) {
            m.max_err_pos_m = m.max_err_pos_m.max(err);
        }
    }
}

/// Step 4: one row per process instance, and the estimators' input counters summed from the
/// `stats` lines of their logs.
pub fn process_rows(
    processes: &[ProcessRecord],
) -> (BTreeMap<String, ProcRow>, BTreeMap<String, u64>) {
    let mut rows = BTreeMap::new();
    let mut counters: BTreeMap<String, u64> = BTreeMap::new();
    for p in processes {
        rows.insert(
            p.label.to_string(),
            ProcRow {
                pid: p.pid,
                lifetime_s: match (p.samples.first(), p.samples.last()) {
                    (Some(a), Some(b)) => b.0 - a.0,
                    _ => 0.0,
                },
                cpu_percent: p.cpu_percent,
                rss_first_kib: p.samples.first().map(|s| s.1),
                rss_last_kib: p.samples.last().map(|s| s.1),
                rss_growth_kib: p.rss_growth_kib,
                exit: p.exit,
            },
        );
        let Ok(log) = std::fs::read_to_string(p.log) else {
            continue;
        };
        for line in log.lines() {
            let Some((_, json)) = line.split_once(": stats ") else {
                continue;
            };
            if let Ok(Value::Object(m)) = serde_json::from_str::<Value>(json) {
                for key in [
                    "duplicate_seq",
                    "out_of_order_seq",
                    "time_backwards",
                    "non_finite",
                    "gated",
                    "warmup_steps",
                    "answered",
                ] {
                    *counters.entry(key.into()).or_default() += u(&m[key]);
                }
            }
        }
    }
    (rows, counters)
}

/// Step 5: the RSS growth of every instance with enough samples, and a failure for each one over
/// `limit_kib`.
pub fn check_rss_growth(
    processes: &[ProcessRecord],
    limit_kib: i64,
) -> (BTreeMap<String, i64>, Vec<String>) {
    let growth: BTreeMap<String, i64> = processes
        .iter()
        .filter_map(|p| p.rss_growth_kib.map(|g| (p.label.to_string(), g)))
        .collect();
    let failures = growth
        .iter()
        .filter(|(_, g)| **g > limit_kib)
        .map(|(name, g)| format!("{name}: RSS grew {g} KiB (limit {limit_kib})"))
        .collect();
    (growth, failures)
}

/// The emulators' own summaries, emulator-0.json ... (a killed emulator wrote none: every number
/// up to the restart count is tried), without their copy of the injected faults.
fn emulator_summaries(out: &Path, restarts: u64) -> Vec<Value> {
    (0..=restarts)
        .map(|n| out.join(format!("emulator-{n}.json")))
        .filter_map(|p| read_json(&p))
        .map(|mut v| {
            if let Some(o) = v.as_object_mut() {
                o.remove("injected");
            }
            v
        })
        .collect()
}

/// Step 6: the summary: counts, the pass/fail decision and its reasons.
pub fn build_summary(
    inputs: &VerdictInputs,
    segments: usize,
    why: Explanations,
    merged: Merged,
) -> Summary {
    let events = inputs.events;
    let count = |k: EventKind| count_events(events, k);
    let (processes, counters) = process_rows(inputs.processes);
    let (growth, rss_failures) = check_rss_growth(inputs.processes, inputs.rss_growth_limit_kib);
    let Merged {
        gaps,
        swaps,
        latency,
        deadline_misses,
        diverged,
        max_err_pos_m,
        radar_faults,
        radar_samples,
        missed_by_monitor,
        unobserved,
        ..
    } = merged;
    let max_jump_where = |planned: bool| {
        swaps
            .values()
            .filter(|s| (s.overlap > 0) == planned)
            .fold(Jump::default(), |m, s| max_jump(m, s.jump))
    };
    let (max_swap, max_crash) = (max_jump_where(true), max_jump_where(false));
    let crashes = count(EventKind::CrashEstimator)
        + count(EventKind::CrashMonitor)
        + count(EventKind::CrashEmulator);
    let (bad_samples, bad_samples_not_published) = bad_samples_injected(&why, &gaps);
    let missing_explained = gaps.iter().map(|g| g.explained).sum();
    let missing_unexplained: u64 = gaps.iter().map(|g| g.unexplained).sum();
    let failures = failures(events, segments, missing_unexplained, rss_failures);
    Summary {
        minutes: inputs.minutes,
        radar_samples,
        swaps: count(EventKind::Swap),
        swaps_failed: count(EventKind::SwapFailed),
        crashes_injected: crashes,
        stalls_injected: count(EventKind::Stall),
        bad_samples_injected: bad_samples,
        bad_samples_not_published,
        missing_explained,
        missing_unexplained,
        unobserved_monitor_outage: unobserved,
        estimator_cpu_during_emulator_outage_percent: events
            .iter()
            .filter(|e| e.kind == EventKind::OutageCpu)
            .filter_map(|e| e.value)
            .collect(),
        max_swap_jump: max_swap,
        max_crash_handover_jump: max_crash,
        rss_growth_kib: growth,
        rss_growth_limit_kib: inputs.rss_growth_limit_kib,
        passed: failures.is_empty(),
        failures,
        segments: segments as u32,
        latency_us: latency,
        deadline_misses,
        diverged_estimates: diverged,
        max_err_pos_m,
        radar_faults_seen: radar_faults,
        radar_missed_by_monitor: missed_by_monitor,
        emulator: emulator_summaries(inputs.out, count(EventKind::EmulatorResume)),
        estimator_input_counters: counters,
        injected: why.injected,
        gaps,
        swap_list: swaps.into_values().collect(),
        processes,
        events: events.to_vec(),
    }
}

/// How many of `events` are of kind `k`.
fn count_events(events: &[Event], k: EventKind) -> u64 {
    events.iter().filter(|e| e.kind == k).count() as u64
}

/// The scheduled bad samples (every fault but silence): those published, and those not
/// published because the emulator was dead at their seq (inside a gap of an emulator crash).
fn bad_samples_injected(why: &Explanations, gaps: &[Gap]) -> (u64, u64) {
    let outages: Vec<(u64, u64)> = gaps
        .iter()
        .filter(|g| g.why == "emulator crash")
        .map(|g| (g.first_seq, g.last_seq))
        .collect();
    let scheduled = why.faults.iter().filter(|f| f.0 != "silence");
    let published = scheduled
        .clone()
        .filter(|f| !outages.iter().any(|&(a, b)| a <= f.1 && f.1 <= b))
        .count() as u64;
    (published, scheduled.count() as u64 - published)
}

/// Why the soak fails, if it does: no report segment, unexplained missing seqs, the RSS
/// growths of `rss_failures`, failed swaps, unplanned exits.
fn failures(
    events: &[Event],
    segments: usize,
    missing_unexplained: u64,
    rss_failures: Vec<String>,
) -> Vec<String> {
    let count = |k: EventKind| count_events(events, k);
    let mut failures = Vec::new();
    if segments == 0 {
        failures.push("no monitor report segment".to_string());
    }
    if missing_unexplained > 0 {
        failures.push(format!("{missing_unexplained} unexplained missing seq(s)"));
    }
    failures.extend(rss_failures);
    if count(EventKind::SwapFailed) > 0 {
        failures.push(format!("{} swap(s) failed", count(EventKind::SwapFailed)));
    }
    if count(EventKind::UnplannedExit) > 0 {
        failures.push(format!(
            "{} unplanned exit(s)",
            count(EventKind::UnplannedExit)
        ));
    }
    failures
}

/// Judges a soak: loads the segments, explains every gap, checks RSS growth, builds the summary.
/// A segment that does not read as a [`Report`] is an error naming the file.
pub fn judge(inputs: &VerdictInputs) -> anyhow::Result<Summary> {
    let segments = load_segments(inputs.out)?;
    let why = Explanations::gather(inputs.out, inputs.events);
    let mut merged = Merged::default();
    for (n, seg) in &segments {
        merge_segment(&mut merged, *n, seg, inputs.slot, &why);
    }
    Ok(build_summary(inputs, segments.len(), why, merged))
}

/// The human summary printed at the end.
pub fn summary_text(s: &Summary) -> String {
    let mut t = format!(
        "soak: {:.1} min, {} radar samples, {} swaps ({} failed), {} crashes, {} stalls, {} bad samples injected; missing: {} explained, {} unexplained; {} seqs unobserved while the monitor was dead; {} report segment(s)\n",
        s.minutes, s.radar_samples, s.swaps, s.swaps_failed, s.crashes_injected, s.stalls_injected, s.bad_samples_injected,
        s.missing_explained, s.missing_unexplained, s.unobserved_monitor_outage, s.segments
    );
    t.push_str(&format!(
        "soak: max planned-swap jump: pos {:.4} m, psi {:.3} deg, v {:.4} m/s; max crash-handover jump: pos {:.3} m, psi {:.2} deg, v {:.3} m/s\n",
        s.max_swap_jump.pos_m, s.max_swap_jump.psi_deg, s.max_swap_jump.v_mps,
        s.max_crash_handover_jump.pos_m, s.max_crash_handover_jump.psi_deg, s.max_crash_handover_jump.v_mps
    ));
    for g in &s.gaps {
        t.push_str(&format!(
            "soak: gap [{}, {}] ({}, segment {}): {} explained, {} unexplained: {}\n",
            g.first_seq, g.last_seq, g.kind, g.segment, g.explained, g.unexplained, g.why
        ));
    }
    for (name, p) in &s.processes {
        t.push_str(&format!(
            "soak: {name:12} pid {:7} {:7.1} s cpu {:5.1} % rss {:>6} -> {:>6} KiB growth {}\n",
            p.pid,
            p.lifetime_s,
            p.cpu_percent.unwrap_or(f64::NAN),
            p.rss_first_kib.map_or("-".into(), |v| v.to_string()),
            p.rss_last_kib.map_or("-".into(), |v| v.to_string()),
            p.rss_growth_kib.map_or("-".into(), |v| format!("{v} KiB")),
        ));
    }
    t.push_str(&format!(
        "soak: {}{}",
        if s.passed { "PASS" } else { "FAIL: " },
        s.failures.join("; ")
    ));
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    use monitor::analysis::{Analyzer, AnalyzerConfig};
    use monitor::slots::SlotBook;
    use wire::payload::{
        encode_name, VehicleState, ALGO_EKF, RADAR_VALID, STATUS_MEASUREMENT_USED,
    };
    use wire::{Estimate, RadarSample};

    /// A scratch directory removed on drop.
    struct Scratch(PathBuf);

    impl Scratch {
        fn new(tag: &str) -> Scratch {
            let dir = std::env::temp_dir().join(format!("verdict-{tag}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("scratch dir");
            Scratch(dir)
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn inputs<'a>(out: &'a Path, events: &'a [Event]) -> VerdictInputs<'a> {
        VerdictInputs {
            out,
            slot: "primary",
            minutes: 0.5,
            rss_growth_limit_kib: 4096,
            events,
            processes: &[],
        }
    }

    fn radar(seq: u64) -> RadarSample {
        RadarSample {
            seq,
            t_sim_s: seq as f64 * 1e-3,
            flags: RADAR_VALID,
            ..RadarSample::default()
        }
    }

    fn estimate(seq: u64, pid: u32, x_m: f64) -> Estimate {
        Estimate {
            seq,
            name: encode_name("primary").expect("name"),
            algo: ALGO_EKF,
            status: STATUS_MEASUREMENT_USED,
            t_sim_s: seq as f64 * 1e-3,
            state: VehicleState {
                x_m,
                v_mps: 10.0,
                ..VehicleState::default()
            },
            variance: [f64::NAN; 4],
            pid,
            ..Estimate::default()
        }
    }

    /// A segment in which pid 10 answers 0..=99 and is killed, pid 12 answers 137..=299, and the
    /// radar is silent over 200..=249.
    fn crash_segment() -> Report {
        let cfg = AnalyzerConfig {
            run_id: "t".into(),
            deadline_ns: 1_000_000,
            expected: vec![],
            drain_ns: 0,
            status_every_ns: 0,
            sample_proc: false,
            rss_every_s: None,
        };
        let mut report = Analyzer::new(cfg, None).report(0);
        let mut book = SlotBook::default();
        for s in (0..300).filter(|s| !(200..250).contains(s)) {
            book.on_radar(&radar(s));
            if s < 100 {
                book.on_estimate(&estimate(s, 10, 0.0));
            } else if s >= 137 {
                book.on_estimate(&estimate(s, 12, 1.0));
            }
        }
        report.slots = book.section(0);
        report
    }

    fn write(path: &Path, text: &str) {
        std::fs::write(path, text).expect("write fixture");
    }

    #[test]
    fn a_segment_that_does_not_read_as_a_report_is_an_error_naming_the_file() {
        let dir = Scratch::new("typed");
        write(
            &dir.0.join("report-000.json"),
            r#"{"slots": {"radar_first_seq": "zero", "radar_last_seq": 10}}"#,
        );
        let err = judge(&inputs(&dir.0, &[])).expect_err("an error");
        assert!(format!("{err:#}").contains("report-000.json"), "{err:#}");
    }

    #[test]
    fn crash_and_silence_gaps_are_explained_and_the_summary_keeps_its_keys() {
        let dir = Scratch::new("crash");
        let json = serde_json::to_string_pretty(&crash_segment()).expect("serialise");
        write(&dir.0.join("report-000.json"), &json);
        write(
            &dir.0.join("injected.json"),
            r#"[{"kind": "silence", "seq": 200, "seq_end": 249}]"#,
        );
        let events = [Event {
            t_s: 1.0,
            kind: EventKind::CrashEstimator,
            detail: "kill".into(),
            pid: Some(10),
            seq: None,
            value: None,
        }];
        let s = judge(&inputs(&dir.0, &events)).expect("judged");
        assert!(s.passed, "{:?}", s.failures);
        assert_eq!(
            (s.segments, s.crashes_injected, s.radar_samples),
            (1, 1, 250)
        );
        assert_eq!((s.missing_explained, s.missing_unexplained), (37 + 50, 0));
        let whys: Vec<&str> = s.gaps.iter().map(|g| g.why.as_str()).collect();
        assert_eq!(whys, ["injected silence", "estimator crash"]);
        assert_eq!(s.swap_list.len(), 1);
        assert_eq!(s.max_crash_handover_jump.pos_m, 1.0);
        assert_eq!(s.latency_us["segment-000"], None);

        // The keys soak.sh and tests/pipeline-tests/tests/soak.rs read.
        let v = serde_json::to_value(&s).expect("summary serialises");
        let keys: Vec<&str> = v
            .as_object()
            .expect("object")
            .keys()
            .map(|k| k.as_str())
            .collect();
        let want = [
            "bad_samples_injected",
            "bad_samples_not_published",
            "crashes_injected",
            "deadline_misses",
            "diverged_estimates",
            "emulator",
            "estimator_cpu_during_emulator_outage_percent",
            "estimator_input_counters",
            "events",
            "failures",
            "gaps",
            "injected",
            "latency_us",
            "max_crash_handover_jump",
            "max_err_pos_m",
            "max_swap_jump",
            "minutes",
            "missing_explained",
            "missing_unexplained",
            "passed",
            "processes",
            "radar_faults_seen",
            "radar_missed_by_monitor",
            "radar_samples",
            "rss_growth_kib",
            "rss_growth_limit_kib",
            "segments",
            "stalls_injected",
            "swap_list",
            "swaps",
            "swaps_failed",
            "unobserved_monitor_outage",
        ];
        assert_eq!(keys, want);
        let faults = v["radar_faults_seen"].as_object().expect("faults");
        assert_eq!(faults.len(), 5);
        assert!(faults.values().all(|n| n == 0));
    }

    #[test]
    fn without_segments_or_with_unexplained_gaps_the_soak_fails() {
        let dir = Scratch::new("fail");
        let s = judge(&inputs(&dir.0, &[])).expect("judged");
        assert_eq!(s.failures, ["no monitor report segment"]);
        let json = serde_json::to_string(&crash_segment()).expect("serialise");
        write(&dir.0.join("report-000.json"), &json);
        let growth = [ProcessRecord {
            label: "primary#0",
            pid: 10,
            log: &dir.0.join("absent.log"),
            samples: &[],
            exit: Some(0),
            cpu_percent: None,
            rss_growth_kib: Some(5000),
        }];
        let with_growth = VerdictInputs {
            processes: &growth,
            ..inputs(&dir.0, &[])
        };
        let s = judge(&with_growth).expect("judged");
        assert!(!s.passed);
        assert_eq!(s.missing_unexplained, 37 + 50);
        assert_eq!(
            s.failures,
            [
                "87 unexplained missing seq(s)",
                "primary#0: RSS grew 5000 KiB (limit 4096)"
            ]
        );
    }
}
