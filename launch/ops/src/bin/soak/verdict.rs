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

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use serde_json::Value;

use crate::procs::{rss_growth_kib, Instance};
use crate::Args;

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
    pub latency_us: BTreeMap<String, Value>,
    pub deadline_misses: u64,
    pub diverged_estimates: u64,
    pub max_err_pos_m: f64,
    pub radar_faults_seen: Value,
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

fn fl(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn jump_of(v: &Value) -> Jump {
    Jump {
        pos_m: fl(&v["pos_m"]),
        psi_deg: fl(&v["psi_deg"]),
        v_mps: fl(&v["v_mps"]),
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

pub fn judge(args: &Args, events: &[Event], instances: &[Instance]) -> anyhow::Result<Summary> {
    let out = &args.out;
    let mut segments = Vec::new();
    for n in 0.. {
        let path = out.join(format!("report-{n:03}.json"));
        if !path.exists() {
            break;
        }
        match read_json(&path) {
            Some(v) => segments.push((n, v)),
            None => anyhow::bail!("{} is not valid JSON (a torn write?)", path.display()),
        }
    }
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
    let skipped_seqs: Vec<u64> = faults
        .iter()
        .filter(|f| f.0 == "reorder" || f.0 == "backwards")
        .map(|f| f.1)
        .collect();
    let silences: Vec<(u64, u64)> = faults
        .iter()
        .filter(|f| f.0 == "silence")
        .map(|f| (f.1, f.2))
        .collect();
    let killed: Vec<u64> = events
        .iter()
        .filter(|e| e.kind == EventKind::CrashEstimator)
        .filter_map(|e| e.pid.map(u64::from))
        .collect();
    let resumes: Vec<u64> = events
        .iter()
        .filter(|e| e.kind == EventKind::EmulatorResume)
        .filter_map(|e| e.seq)
        .collect();

    let mut gaps = Vec::new();
    let mut swaps: BTreeMap<(u64, u64), SwapRow> = BTreeMap::new();
    let mut latency = BTreeMap::new();
    let (mut misses, mut diverged, mut max_err) = (0u64, 0u64, 0.0f64);
    let mut radar_faults = serde_json::Map::new();
    let mut radar_samples = 0u64;
    let mut missed_by_monitor = 0u64;
    let mut unobserved = 0u64;
    let mut prev_last: Option<u64> = None;
    for (n, seg) in &segments {
        let sl = &seg["slots"];
        let (first, last) = (
            sl["radar_first_seq"].as_u64(),
            sl["radar_last_seq"].as_u64(),
        );
        if let (Some(f), Some(l)) = (first, last) {
            let radar_gap: u64 = sl["radar_gaps"]
                .as_array()
                .map(|g| g.iter().map(|r| u(&r[1]) - u(&r[0]) + 1).sum())
                .unwrap_or(0);
            radar_samples += l - f + 1 - radar_gap;
            if let Some(p) = prev_last {
                unobserved += f.saturating_sub(p + 1);
            }
            prev_last = Some(l);
        }
        missed_by_monitor += u(&sl["radar_missed_by_monitor"]);
        if let Some(obj) = sl["radar_faults"].as_object() {
            for (k, v) in obj {
                let e = radar_faults.entry(k.clone()).or_insert(Value::from(0u64));
                *e = Value::from(u(e) + u(v));
            }
        }
        for g in sl["radar_gaps"].as_array().into_iter().flatten() {
            let (a, b) = (u(&g[0]), u(&g[1]));
            let silent = silences.iter().any(|&(s0, s1)| s0 <= a && b <= s1);
            let outage = resumes.iter().any(|&r| r == b + 1);
            let ok = silent || outage;
            gaps.push(Gap {
                segment: *n,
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
            });
        }
        let slot = &sl["slots"][&args.slot];
        let procs: Vec<(u64, u64, u64)> = slot["processes"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|p| (u(&p["pid"]), u(&p["first_seq"]), u(&p["last_seq"])))
                    .collect()
            })
            .unwrap_or_default();
        // Windows (exclusive) between a killed process's last estimate and the next first one.
        let crash_windows: Vec<(u64, u64)> = procs
            .iter()
            .filter(|p| killed.contains(&p.0))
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
        for g in slot["gaps"].as_array().into_iter().flatten() {
            let (a, b) = (u(&g[0]), u(&g[1]));
            let mut explained = 0;
            let mut why = Vec::new();
            for s in a..=b {
                if crash_windows.iter().any(|&(l, f)| l < s && s < f) {
                    explained += 1;
                    if !why.contains(&"estimator crash") {
                        why.push("estimator crash");
                    }
                } else if skipped_seqs.contains(&s) {
                    explained += 1;
                    if !why.contains(&"injected reorder/backwards") {
                        why.push("injected reorder/backwards");
                    }
                }
            }
            let total = b - a + 1;
            if explained < total {
                why.push("unexplained");
            }
            gaps.push(Gap {
                segment: *n,
                kind: "no estimate",
                first_seq: a,
                last_seq: b,
                explained,
                unexplained: total - explained,
                why: why.join(" + "),
            });
        }
        for sw in slot["swaps"].as_array().into_iter().flatten() {
            let key = (u(&sw["from_pid"]), u(&sw["to_pid"]));
            let row = SwapRow {
                from_pid: key.0,
                to_pid: key.1,
                from_algo: sw["from_algo"].as_str().unwrap_or("").into(),
                to_algo: sw["to_algo"].as_str().unwrap_or("").into(),
                overlap: u(&sw["overlap"]),
                handover_seq: u(&sw["handover_seq"]),
                jump: jump_of(&sw["max_jump"]),
            };
            let better = swaps.get(&key).is_none_or(|old| row.overlap > old.overlap);
            if better {
                swaps.insert(key, row);
            }
        }
        let est = &seg["estimators"][&args.slot];
        latency.insert(format!("segment-{n:03}"), est["latency_us"].clone());
        misses += u(&est["deadline_misses"]);
        diverged += u(&est["diverged"]);
        let e = fl(&est["max_err"]["pos_m"]);
        if e.is_finite() {
            max_err = max_err.max(e);
        }
    }
    let planned: Vec<&SwapRow> = swaps.values().filter(|s| s.overlap > 0).collect();
    let max_swap = planned
        .iter()
        .fold(Jump::default(), |m, s| max_jump(m, s.jump));
    let max_crash = swaps
        .values()
        .filter(|s| s.overlap == 0)
        .fold(Jump::default(), |m, s| max_jump(m, s.jump));

    let count = |k: EventKind| events.iter().filter(|e| e.kind == k).count() as u64;
    let mut processes = BTreeMap::new();
    let mut growth = BTreeMap::new();
    let mut counters: BTreeMap<String, u64> = BTreeMap::new();
    for inst in instances {
        let g = rss_growth_kib(&inst.samples);
        if let Some(g) = g {
            growth.insert(inst.label.clone(), g);
        }
        processes.insert(
            inst.label.clone(),
            ProcRow {
                pid: inst.pid,
                lifetime_s: match (inst.samples.first(), inst.samples.last()) {
                    (Some(a), Some(b)) => b.0 - a.0,
                    _ => 0.0,
                },
                cpu_percent: inst.cpu_percent(),
                rss_first_kib: inst.samples.first().map(|s| s.1),
                rss_last_kib: inst.samples.last().map(|s| s.1),
                rss_growth_kib: g,
                exit: inst.exit,
            },
        );
        if let Ok(log) = std::fs::read_to_string(&inst.log) {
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
    }
    // A killed emulator wrote no summary: every number is tried.
    let emulator: Vec<Value> = (0..=count(EventKind::EmulatorResume))
        .map(|n| out.join(format!("emulator-{n}.json")))
        .filter_map(|p| read_json(&p))
        .map(|mut v| {
            if let Some(o) = v.as_object_mut() {
                o.remove("injected");
            }
            v
        })
        .collect();

    let crashes = count(EventKind::CrashEstimator)
        + count(EventKind::CrashMonitor)
        + count(EventKind::CrashEmulator);
    // A fault scheduled while the emulator was dead was never published.
    let outages: Vec<(u64, u64)> = gaps
        .iter()
        .filter(|g| g.why == "emulator crash")
        .map(|g| (g.first_seq, g.last_seq))
        .collect();
    let bad_samples = faults
        .iter()
        .filter(|f| f.0 != "silence")
        .filter(|f| !outages.iter().any(|&(a, b)| a <= f.1 && f.1 <= b))
        .count() as u64;
    let missing_explained = gaps.iter().map(|g| g.explained).sum();
    let missing_unexplained: u64 = gaps.iter().map(|g| g.unexplained).sum();
    let mut failures = Vec::new();
    if segments.is_empty() {
        failures.push("no monitor report segment".to_string());
    }
    if missing_unexplained > 0 {
        failures.push(format!("{missing_unexplained} unexplained missing seq(s)"));
    }
    for (name, g) in &growth {
        if *g > args.rss_growth_limit_kib {
            failures.push(format!(
                "{name}: RSS grew {g} KiB (limit {})",
                args.rss_growth_limit_kib
            ));
        }
    }
    if count(EventKind::SwapFailed) > 0 {
        failures.push(format!("{} swap(s) failed", count(EventKind::SwapFailed)));
    }
    if count(EventKind::UnplannedExit) > 0 {
        failures.push(format!(
            "{} unplanned exit(s)",
            count(EventKind::UnplannedExit)
        ));
    }
    Ok(Summary {
        minutes: args.minutes,
        radar_samples,
        swaps: count(EventKind::Swap),
        swaps_failed: count(EventKind::SwapFailed),
        crashes_injected: crashes,
        bad_samples_injected: bad_samples,
        bad_samples_not_published: faults.iter().filter(|f| f.0 != "silence").count() as u64
            - bad_samples,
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
        rss_growth_limit_kib: args.rss_growth_limit_kib,
        passed: failures.is_empty(),
        failures,
        segments: segments.len() as u32,
        latency_us: latency,
        deadline_misses: misses,
        diverged_estimates: diverged,
        max_err_pos_m: max_err,
        radar_faults_seen: Value::Object(radar_faults),
        radar_missed_by_monitor: missed_by_monitor,
        emulator,
        estimator_input_counters: counters,
        injected,
        gaps,
        swap_list: swaps.into_values().collect(),
        processes,
        events: events.to_vec(),
    })
}

/// The human summary printed at the end.
pub fn summary_text(s: &Summary) -> String {
    let mut t = format!(
        "soak: {:.1} min, {} radar samples, {} swaps ({} failed), {} crashes, {} bad samples injected; missing: {} explained, {} unexplained; {} seqs unobserved while the monitor was dead; {} report segment(s)\n",
        s.minutes, s.radar_samples, s.swaps, s.swaps_failed, s.crashes_injected, s.bad_samples_injected,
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
