//! The table, JSON and figure of `launch/bench-scale.sh`: reads the run directories of the scale
//! benchmark (each a `report.json` of the monitor and an `emulator.json`) and writes
//!
//! * `--json F`: `{"rows":[{vehicles, rate_hz, rt, scans, latency_us{p50,p99,max},
//!   deadline_misses, tracker_cpu_percent, emulator_cpu_percent, monitor_cpu_percent,
//!   tracker_rss_kib, gospa_m, ...}], "max_vehicles_no_miss":{RATE:N},
//!   "max_vehicles_no_miss_no_rt":{RATE:N}, "saturates_first":{RATE:{..}},
//!   "saturates_first_no_rt":{RATE:{..}}, "cost_exponent":{RATE:e},
//!   "cost_exponent_no_rt":{RATE:e}, "machine":{..}}`: the fields without a suffix are of the
//!   runs at real-time priority (`rt`), the `_no_rt` ones of the runs without;
//! * `--plot F.png` (log-log: latency p50/p99 and CPU % of the three processes against N, one
//!   curve per rate), with the lab's embedded font ([`estimator_lab::figure::write_png`]);
//! * the table on stdout.
//!
//! A sharded tracker (`bench-scale.sh --shards K`): one row per run as for one tracker (latency
//! and CPU per scan of the union, as the monitor judges it: the last shard's publish, the largest
//! shard's compute), `tracker_cpu_percent` and `tracker_rss_kib` summed over the K shard
//! processes, and `shards` with `shard_cpu_percent` (each shard's, in shard order) beside them.
//!
//! The cost exponent is the least-squares slope of ln(tracker CPU time per scan, median) against
//! ln(N) over the rows with 100 <= N <= 10 000. "Saturates first" names, at the smallest N with a
//! deadline miss (or a missing scan), the process that could not keep up: the emulator when its
//! scan took longer to compute than a period or its wake-ups overran, else the tracker when its
//! CPU time per scan (p99) exceeded the period, else the machine (latency from waiting for a core:
//! the tracker's compute fits, its scheduling did not); without a miss, the process nearest to a
//! full core at the largest N.
//!
//! Usage: `cargo run --release -p monitor --example bench_scale -- [--json F] [--plot F.png]
//! [--load "TEXT"] N:RATE:MODE:DIR...` (MODE `rt` or `no-rt`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use monitor::report::Report;
use plotters::prelude::*;
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
struct Latency {
    p50: Option<f64>,
    p99: Option<f64>,
    max: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
struct Row {
    vehicles: usize,
    rate_hz: f64,
    /// Run at real-time priority (SCHED_FIFO).
    rt: bool,
    scans: u64,
    latency_us: Latency,
    deadline_misses: u64,
    missing_scans: u64,
    tracker_cpu_percent: Option<f64>,
    emulator_cpu_percent: Option<f64>,
    monitor_cpu_percent: Option<f64>,
    tracker_rss_kib: Option<u64>,
    /// Tracker processes (shards) behind the tracker's lists.
    shards: usize,
    /// Each shard's CPU % (empty for an unsharded tracker).
    shard_cpu_percent: Vec<Option<f64>>,
    gospa_m: Option<f64>,
    gospa_per_vehicle_m: Option<f64>,
    id_switches: u64,
    tracks_mean: Option<f64>,
    vehicles_in_view_max: u64,
    detections_mean: Option<f64>,
    tracker_compute_us_p50: Option<f64>,
    tracker_compute_us_p99: Option<f64>,
    emulator_scan_compute_us_p99: Option<f64>,
    emulator_wake_lateness_us_p99: Option<f64>,
    emulator_overruns: u64,
    complete: bool,
}

#[derive(Debug, Serialize)]
struct Saturation {
    process: String,
    at_vehicles: usize,
    why: String,
}

#[derive(Debug, Serialize)]
struct Output {
    rows: Vec<Row>,
    max_vehicles_no_miss: BTreeMap<String, Option<usize>>,
    max_vehicles_no_miss_no_rt: BTreeMap<String, Option<usize>>,
    saturates_first: BTreeMap<String, Saturation>,
    saturates_first_no_rt: BTreeMap<String, Saturation>,
    cost_exponent: BTreeMap<String, Option<f64>>,
    cost_exponent_no_rt: BTreeMap<String, Option<f64>>,
    machine: BTreeMap<String, String>,
}

/// One benchmark run: its size, rate, priority and directory.
struct Run {
    n: usize,
    rate_hz: f64,
    rt: bool,
    dir: PathBuf,
}

impl Run {
    /// `N:RATE:MODE:DIR`, MODE `rt` or `no-rt`.
    fn parse(a: &str) -> anyhow::Result<Self> {
        let mut parts = a.splitn(4, ':');
        let (Some(n), Some(r), Some(m), Some(d)) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            bail!("expected N:RATE:MODE:DIR, got '{a}'");
        };
        let rt = match m {
            "rt" => true,
            "no-rt" => false,
            _ => bail!("MODE in '{a}' must be rt or no-rt"),
        };
        Ok(Self {
            n: n.parse().with_context(|| format!("N in '{a}'"))?,
            rate_hz: r.parse().with_context(|| format!("RATE in '{a}'"))?,
            rt,
            dir: d.into(),
        })
    }
}

/// The largest N below which (inclusive) no run of `at` (sorted by N) missed a deadline or a
/// scan.
fn max_no_miss(at: &[&Row]) -> Option<usize> {
    let mut best = None;
    for r in at {
        if r.deadline_misses > 0 || r.missing_scans > 0 {
            break;
        }
        best = Some(r.vehicles);
    }
    best
}

/// The cost exponent of `at` over 100 <= N <= 10 000 (module docs).
fn cost_exponent(at: &[&Row]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = at
        .iter()
        .filter(|r| (100..=10_000).contains(&r.vehicles))
        .filter_map(|r| r.tracker_compute_us_p50.map(|c| (r.vehicles as f64, c)))
        .collect();
    loglog_slope(&pts)
}

fn rate_key(r: f64) -> String {
    format!("{r}")
}

fn read_row(n: usize, rate: f64, rt: bool, dir: &Path) -> anyhow::Result<Row> {
    let report = Report::read(&dir.join("report.json"))?;
    let emu_path = dir.join("emulator.json");
    let emu: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&emu_path)
            .with_context(|| format!("reading {}", emu_path.display()))?,
    )
    .with_context(|| format!("parsing {}", emu_path.display()))?;
    let m = report
        .multi_target
        .as_ref()
        .with_context(|| format!("{}: no multi_target section", dir.display()))?;
    let (name, t) = m
        .trackers
        .iter()
        .next()
        .with_context(|| format!("{}: no tracker", dir.display()))?;
    let proc_cpu = |p: &str| report.processes.get(p).and_then(|p| p.cpu_percent);
    let shard_procs: Vec<_> = report
        .processes
        .iter()
        .filter(|(p, _)| tracker_shard::parse_shard_name(p).is_some_and(|(g, _)| g == name))
        .map(|(_, p)| p)
        .collect();
    let tracker_rss_kib = if shard_procs.is_empty() {
        report.processes.get(name).map(|p| p.max_rss_kib)
    } else {
        Some(shard_procs.iter().map(|p| p.max_rss_kib).sum())
    };
    let f = |v: &serde_json::Value| v.as_f64();
    let in_view = m.scans.truth_vehicles_max;
    Ok(Row {
        vehicles: n,
        rate_hz: rate,
        rt,
        scans: t.lists,
        latency_us: Latency {
            p50: t.latency_us.p50,
            p99: t.latency_us.p99,
            max: t.latency_us.max,
        },
        deadline_misses: t.deadline_misses,
        missing_scans: t.missing,
        tracker_cpu_percent: proc_cpu(name).or(t.cpu_percent),
        emulator_cpu_percent: proc_cpu("sensor-emulator"),
        monitor_cpu_percent: proc_cpu("monitor"),
        tracker_rss_kib,
        shards: shard_procs.len().max(1),
        shard_cpu_percent: shard_procs.iter().map(|p| p.cpu_percent).collect(),
        gospa_m: t.gospa.mean_m,
        gospa_per_vehicle_m: t
            .gospa
            .mean_m
            .filter(|_| in_view > 0)
            .map(|g| g / in_view as f64),
        id_switches: t.id_switches,
        tracks_mean: t.tracks_mean,
        vehicles_in_view_max: in_view,
        detections_mean: m.scans.detections_mean,
        tracker_compute_us_p50: t.compute_ns.p50.map(|v| v as f64 / 1e3),
        tracker_compute_us_p99: t.compute_ns.p99.map(|v| v as f64 / 1e3),
        emulator_scan_compute_us_p99: f(&emu["scan_compute_us"]["p99"]),
        emulator_wake_lateness_us_p99: f(&emu["wake_lateness"]["p99_ns"]).map(|v| v / 1e3),
        emulator_overruns: emu["wake_lateness"]["overruns"].as_u64().unwrap_or(0),
        complete: report.complete,
    })
}

/// Least-squares slope of ln(y) on ln(x).
fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

fn saturation(rows: &[&Row]) -> Option<Saturation> {
    let period_us = |r: &Row| 1e6 / r.rate_hz;
    if let Some(r) = rows
        .iter()
        .find(|r| r.deadline_misses > 0 || r.missing_scans > 0)
    {
        let p = period_us(r);
        let (process, why) = if r.emulator_overruns > 0
            || r.emulator_scan_compute_us_p99.is_some_and(|c| c > p)
        {
            (
                "sensor-emulator",
                format!(
                    "scan compute p99 {:.0} us, {} overruns, period {p:.0} us",
                    r.emulator_scan_compute_us_p99.unwrap_or(f64::NAN),
                    r.emulator_overruns
                ),
            )
        } else if r.tracker_compute_us_p99.is_some_and(|c| c > p) {
            (
                "tracker-run",
                format!(
                    "CPU per scan p99 {:.0} us > period {p:.0} us",
                    r.tracker_compute_us_p99.unwrap_or(f64::NAN)
                ),
            )
        } else {
            (
                "machine (scheduling)",
                format!(
                    "tracker CPU per scan p99 {:.0} us fits the period {p:.0} us but latency max {:.0} us does not: it waited for a core",
                    r.tracker_compute_us_p99.unwrap_or(f64::NAN),
                    r.latency_us.max.unwrap_or(f64::NAN)
                ),
            )
        };
        return Some(Saturation {
            process: process.into(),
            at_vehicles: r.vehicles,
            why,
        });
    }
    let last = rows.last()?;
    let procs = [
        ("tracker-run", last.tracker_cpu_percent),
        ("sensor-emulator", last.emulator_cpu_percent),
        ("monitor", last.monitor_cpu_percent),
    ];
    let (name, cpu) = procs
        .iter()
        .filter_map(|(n, c)| c.map(|c| (*n, c)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(Saturation {
        process: name.into(),
        at_vehicles: last.vehicles,
        why: format!(
            "no deadline miss; the busiest process at the largest N ({cpu:.1}% of a core)"
        ),
    })
}

fn plot(path: &Path, rows: &[Row], rates: &[f64]) -> anyhow::Result<()> {
    let max_n = rows.iter().map(|r| r.vehicles).max().unwrap_or(10) as f64 * 1.5;
    let lat_hi = rows
        .iter()
        .filter_map(|r| r.latency_us.p99)
        .fold(1e3_f64, f64::max)
        * 2.0;
    estimator_lab::figure::write_png(path, |p| {
        let root = BitMapBackend::new(p, (1400, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, 2));
        type Pick = fn(&Row) -> Option<f64>;
        type PanelSpec<'a> = (&'a str, &'a str, f64, f64, Vec<(String, Pick)>);
        let specs: [PanelSpec<'_>; 2] = [
            (
                "scan publish -> track-list publish",
                "latency (us)",
                10.0,
                lat_hi,
                vec![
                    ("p50".into(), |r: &Row| r.latency_us.p50),
                    ("p99".into(), |r: &Row| r.latency_us.p99),
                ],
            ),
            (
                "CPU per process",
                "CPU (% of one core)",
                0.01,
                200.0,
                vec![
                    ("tracker".into(), |r: &Row| r.tracker_cpu_percent),
                    ("emulator".into(), |r: &Row| r.emulator_cpu_percent),
                    ("monitor".into(), |r: &Row| r.monitor_cpu_percent),
                ],
            ),
        ];
        for (panel, (title, ylabel, lo, hi, series)) in panels.iter().zip(specs) {
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 22))
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d((1.0..max_n).log_scale(), (lo..hi).log_scale())
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("vehicles N (count)")
                .y_desc(ylabel)
                .x_label_formatter(&|v| estimator_lab::figure::log_tick_label(*v))
                .y_label_formatter(&|v| estimator_lab::figure::log_tick_label(*v))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| e.to_string())?;
            let mut k = 0;
            let modes = rates.iter().flat_map(|&rate| [(rate, true), (rate, false)]);
            for (rate, rt) in modes {
                let prio = if rt { "" } else { ", no RT" };
                for (label, pick) in &series {
                    let pts: Vec<(f64, f64)> = rows
                        .iter()
                        .filter(|r| r.rate_hz == rate && r.rt == rt)
                        .filter_map(|r| {
                            pick(r).filter(|v| *v > 0.0).map(|v| (r.vehicles as f64, v))
                        })
                        .collect();
                    if pts.is_empty() {
                        continue;
                    }
                    let color = Palette99::pick(k).to_rgba();
                    k += 1;
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(|e| e.to_string())?
                        .label(format!("{label} @ {rate} Hz{prio}"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    chart
                        .draw_series(
                            pts.iter()
                                .map(|&(x, y)| Circle::new((x, y), 3, color.filled())),
                        )
                        .map_err(|e| e.to_string())?;
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())
    })?;
    Ok(())
}

#[allow(
    clippy::too_many_lines,
    reason = "the benchmark's one measurement loop over every row, read top to bottom"
)]
fn main() -> anyhow::Result<()> {
    let mut json: Option<PathBuf> = None;
    let mut png: Option<PathBuf> = None;
    let mut machine = BTreeMap::new();
    let mut runs: Vec<Run> = Vec::new();
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--json" => json = Some(it.next().context("--json needs a file")?.into()),
            "--plot" => png = Some(it.next().context("--plot needs a file")?.into()),
            "--load" => {
                machine.insert("load".to_string(), it.next().context("--load needs text")?);
            }
            _ => runs.push(Run::parse(&a)?),
        }
    }
    let mut rows = Vec::new();
    for run in &runs {
        let (n, r) = (run.n, run.rate_hz);
        match read_row(n, r, run.rt, &run.dir) {
            Ok(row) => rows.push(row),
            Err(e) => eprintln!(
                "bench-scale: N = {n} at {r} Hz: no result ({})",
                cli_support::exit::chain_text(&e)
            ),
        }
    }
    rows.sort_by(|a, b| {
        a.rate_hz
            .total_cmp(&b.rate_hz)
            .then(b.rt.cmp(&a.rt))
            .then(a.vehicles.cmp(&b.vehicles))
    });
    let mut rates: Vec<f64> = rows.iter().map(|r| r.rate_hz).collect();
    rates.dedup();
    let mut out = Output {
        rows: Vec::new(),
        max_vehicles_no_miss: BTreeMap::new(),
        max_vehicles_no_miss_no_rt: BTreeMap::new(),
        saturates_first: BTreeMap::new(),
        saturates_first_no_rt: BTreeMap::new(),
        cost_exponent: BTreeMap::new(),
        cost_exponent_no_rt: BTreeMap::new(),
        machine,
    };
    for &rate in &rates {
        for rt in [true, false] {
            let at: Vec<&Row> = rows
                .iter()
                .filter(|r| r.rate_hz == rate && r.rt == rt)
                .collect();
            if at.is_empty() {
                continue;
            }
            let (max, sat, exp) = if rt {
                (
                    &mut out.max_vehicles_no_miss,
                    &mut out.saturates_first,
                    &mut out.cost_exponent,
                )
            } else {
                (
                    &mut out.max_vehicles_no_miss_no_rt,
                    &mut out.saturates_first_no_rt,
                    &mut out.cost_exponent_no_rt,
                )
            };
            max.insert(rate_key(rate), max_no_miss(&at));
            if let Some(s) = saturation(&at) {
                sat.insert(rate_key(rate), s);
            }
            exp.insert(rate_key(rate), cost_exponent(&at));
        }
    }
    println!(
        "{:>7} {:>6} {:>5} {:>6} | {:>9} {:>9} {:>9} {:>6} {:>5} | {:>8} {:>8} | {:>7} {:>7} {:>7} {:>9} | {:>9} {:>7}",
        "N", "Hz", "prio", "scans", "p50 us", "p99 us", "max us", "dlmis", "miss", "step p50", "step p99",
        "trk %", "emu %", "mon %", "trk KiB", "gospa m", "in view"
    );
    let shard_cpu = |r: &Row| {
        let each: Vec<String> = r
            .shard_cpu_percent
            .iter()
            .map(|c| c.map_or_else(|| "-".into(), |v| format!("{v:.1}")))
            .collect();
        format!("  shards {}: {} %", r.shards, each.join(" + "))
    };
    let f = |v: Option<f64>, d: usize| v.map_or_else(|| "-".into(), |v| format!("{v:.d$}"));
    for r in &rows {
        println!(
            "{:>7} {:>6} {:>5} {:>6} | {:>9} {:>9} {:>9} {:>6} {:>5} | {:>8} {:>8} | {:>7} {:>7} {:>7} {:>9} | {:>9} {:>7}",
            r.vehicles, r.rate_hz, if r.rt { "rt" } else { "no-rt" }, r.scans,
            f(r.latency_us.p50, 0), f(r.latency_us.p99, 0), f(r.latency_us.max, 0),
            r.deadline_misses, r.missing_scans,
            f(r.tracker_compute_us_p50, 0), f(r.tracker_compute_us_p99, 0),
            f(r.tracker_cpu_percent, 1), f(r.emulator_cpu_percent, 1), f(r.monitor_cpu_percent, 1),
            r.tracker_rss_kib.map_or_else(|| "-".into(), |v| v.to_string()),
            f(r.gospa_m, 2), r.vehicles_in_view_max
        );
        if r.shards > 1 {
            println!("{}", shard_cpu(r));
        }
    }
    let verdicts = [
        (
            "SCHED_FIFO",
            &out.max_vehicles_no_miss,
            &out.cost_exponent,
            &out.saturates_first,
        ),
        (
            "no RT",
            &out.max_vehicles_no_miss_no_rt,
            &out.cost_exponent_no_rt,
            &out.saturates_first_no_rt,
        ),
    ];
    for &rate in &rates {
        let k = rate_key(rate);
        for (label, max, exp, sat) in verdicts {
            let Some(best) = max.get(&k) else {
                continue;
            };
            println!(
                "{rate} Hz, {label}: largest N without a deadline miss {}; cost exponent (CPU per scan vs N, 100..10000) {}; saturates first: {}",
                best.map_or_else(|| "none".into(), |n| n.to_string()),
                f(exp.get(&k).copied().flatten(), 2),
                sat.get(&k)
                    .map_or_else(|| "-".into(), |s| format!("{} at N = {} ({})", s.process, s.at_vehicles, s.why))
            );
        }
    }
    out.rows = rows;
    if let Some(p) = &png {
        plot(p, &out.rows, &rates).with_context(|| format!("drawing {}", p.display()))?;
    }
    if let Some(p) = &json {
        let text = serde_json::to_string_pretty(&out)?;
        cli_support::atomic_file::write_atomic(p, text.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
