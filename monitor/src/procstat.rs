//! CPU load of the pipeline's processes (on-CPU nanoseconds of their threads,
//! `/proc/<pid>/task/*/schedstat`; `/proc/<pid>/status` for memory) and of each core (/proc/stat),
//! measured between the first and the last sample taken while the process lived; and the
//! monitor's own resident set over time ([`RssSeries`]), so a long run shows whether it is flat.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub use pipeline_rt::procstat::{
    busy_between, clock_ticks_per_s, cpu_percent, format_cpu_percent, parse_pid_stat_ticks,
    parse_proc_stat_cores, parse_vm_hwm_kib, parse_vm_rss_kib, process_cpu_ns, round_cpu_percent,
};

#[derive(Debug, Clone, Copy)]
struct Observation {
    t_ns: u64,
    cpu_ns: u64,
}

/// One tracked process.
#[derive(Debug, Clone)]
struct Tracked {
    pid: u32,
    first: Option<Observation>,
    last: Option<Observation>,
    max_rss_kib: u64,
    /// VmRSS at the last observation.
    rss_kib: Option<u64>,
}

/// The newest observation of a tracked process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Latest {
    /// The process id.
    pub pid: u32,
    /// When it was observed, ns CLOCK_MONOTONIC.
    pub t_ns: u64,
    /// On-CPU time of the process's threads, ns.
    pub cpu_ns: u64,
    /// VmRSS, KiB.
    pub rss_kib: Option<u64>,
}

/// CPU load and peak RSS of named processes.
#[derive(Debug, Clone, Default)]
pub struct ProcessTracker {
    procs: BTreeMap<String, Tracked>,
}

/// The load of one process over the observed window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessLoad {
    /// The process id.
    pub pid: u32,
    /// Share of one core; `None` unless observed at two different times.
    pub cpu_percent: Option<f64>,
    /// Largest VmRSS observed, KiB.
    pub max_rss_kib: u64,
}

impl ProcessTracker {
    /// Starts tracking `pid` under `name` (a new pid under the same name replaces the old one).
    pub fn track(&mut self, name: &str, pid: u32) {
        let replace = self.procs.get(name).is_none_or(|t| t.pid != pid);
        if replace && pid != 0 {
            self.procs.insert(
                name.to_string(),
                Tracked {
                    pid,
                    first: None,
                    last: None,
                    max_rss_kib: 0,
                    rss_kib: None,
                },
            );
        }
    }

    /// Records one observation for `name` (for tests and for [`ProcessTracker::sample_proc`]).
    pub fn observe(&mut self, name: &str, t_ns: u64, cpu_ns: u64, rss_kib: Option<u64>) {
        if let Some(t) = self.procs.get_mut(name) {
            let obs = Observation { t_ns, cpu_ns };
            if t.first.is_none() {
                t.first = Some(obs);
            }
            t.last = Some(obs);
            if let Some(r) = rss_kib {
                t.max_rss_kib = t.max_rss_kib.max(r);
            }
        }
    }

    /// Reads /proc for every tracked process that still exists.
    pub fn sample_proc(&mut self, t_ns: u64) {
        let names: Vec<(String, u32)> =
            self.procs.iter().map(|(n, t)| (n.clone(), t.pid)).collect();
        for (name, pid) in names {
            let Some(cpu_ns) = process_cpu_ns(pid) else {
                continue; // gone: keep the last observation
            };
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok();
            let rss = status.as_deref().and_then(parse_vm_hwm_kib);
            self.observe(&name, t_ns, cpu_ns, rss);
            if let Some(t) = self.procs.get_mut(&name) {
                t.rss_kib = status.as_deref().and_then(parse_vm_rss_kib);
            }
        }
    }

    /// The newest observation of every tracked process observed at least once.
    pub fn latest(&self) -> BTreeMap<String, Latest> {
        self.procs
            .iter()
            .filter_map(|(name, t)| {
                let last = t.last?;
                Some((
                    name.clone(),
                    Latest {
                        pid: t.pid,
                        t_ns: last.t_ns,
                        cpu_ns: last.cpu_ns,
                        rss_kib: t.rss_kib,
                    },
                ))
            })
            .collect()
    }

    /// Load of every tracked process (no CPU share when observed fewer than twice).
    pub fn loads(&self) -> BTreeMap<String, ProcessLoad> {
        self.procs
            .iter()
            .map(|(name, t)| {
                let cpu = match (t.first, t.last) {
                    (Some(a), Some(b)) if b.t_ns > a.t_ns => {
                        cpu_percent(b.cpu_ns.saturating_sub(a.cpu_ns), b.t_ns - a.t_ns)
                    }
                    _ => None,
                };
                (
                    name.clone(),
                    ProcessLoad {
                        pid: t.pid,
                        cpu_percent: cpu,
                        max_rss_kib: t.max_rss_kib,
                    },
                )
            })
            .collect()
    }
}

/// Most points an [`RssSeries`] keeps: beyond, every other point is dropped and the period
/// doubles (10 s for the first 2.8 h, then 20 s, ...), so days of running cost a few KiB.
pub const RSS_SERIES_MAX_POINTS: usize = 1024;

/// One point of the monitor's resident set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RssPoint {
    /// Seconds since the monitor's first event.
    pub t_s: f64,
    /// VmRSS, KiB.
    pub rss_kib: u64,
}

/// The monitor's VmRSS every `every_s` seconds (report.json's `memory`): a long run shows its
/// memory flat after warm-up, or where it grew.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RssReport {
    /// The period of the points (starts at the configured period, doubles when the series is
    /// thinned; see [`RSS_SERIES_MAX_POINTS`]).
    pub every_s: f64,
    /// The points, oldest first.
    pub points: Vec<RssPoint>,
}

/// The series behind an [`RssReport`], with the time its next point is due.
#[derive(Debug, Clone)]
pub struct RssSeries {
    /// The period of the points, s (doubles when the series is thinned).
    pub every_s: f64,
    /// The points, oldest first.
    pub points: Vec<RssPoint>,
    next_s: f64,
}

impl RssSeries {
    /// An empty series with a point every `every_s` (> 0) seconds.
    pub fn new(every_s: f64) -> Self {
        Self {
            every_s,
            points: Vec::with_capacity(RSS_SERIES_MAX_POINTS),
            next_s: 0.0,
        }
    }

    /// Offers the RSS at `t_s`: kept when a point is due (at 0, `every_s`, `2 every_s`, ...; the
    /// first offer at or after each instant).
    pub fn offer(&mut self, t_s: f64, rss_kib: u64) {
        if t_s < self.next_s {
            return;
        }
        if self.points.len() == RSS_SERIES_MAX_POINTS {
            let kept: Vec<RssPoint> = self.points.iter().copied().step_by(2).collect();
            self.points.clear();
            self.points.extend(kept);
            self.every_s *= 2.0;
            self.next_s = self.points.last().map_or(0.0, |p| p.t_s) + self.every_s;
            if t_s < self.next_s {
                return;
            }
        }
        self.points.push(RssPoint { t_s, rss_kib });
        while self.next_s <= t_s {
            self.next_s += self.every_s;
        }
    }

    /// The report's copy.
    pub fn report(&self) -> RssReport {
        RssReport {
            every_s: self.every_s,
            points: self.points.clone(),
        }
    }
}

/// This process's VmRSS in KiB (`None` without /proc).
pub fn own_rss_kib() -> Option<u64> {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .as_deref()
        .and_then(parse_vm_rss_kib)
}

/// Busy share of each core between the first and the last snapshot.
#[derive(Debug, Clone, Default)]
pub struct CoreTracker {
    first: Option<BTreeMap<usize, (u64, u64)>>,
    last: Option<BTreeMap<usize, (u64, u64)>>,
}

impl CoreTracker {
    /// Takes one snapshot of the cores' counters (the first and the latest are kept).
    pub fn observe(&mut self, snapshot: BTreeMap<usize, (u64, u64)>) {
        if self.first.is_none() {
            self.first = Some(snapshot.clone());
        }
        self.last = Some(snapshot);
    }

    /// Takes a snapshot from /proc/stat (nothing if it cannot be read).
    pub fn sample_proc(&mut self) {
        if let Ok(text) = std::fs::read_to_string("/proc/stat") {
            self.observe(parse_proc_stat_cores(&text));
        }
    }

    /// Busy percent per core between the first and the last snapshot (cores without two
    /// snapshots are left out).
    pub fn busy_percent(&self) -> BTreeMap<usize, f64> {
        let (Some(a), Some(b)) = (&self.first, &self.last) else {
            return BTreeMap::new();
        };
        busy_between(a, b)
    }

    /// The newest snapshot (per core busy and total jiffies), for a shorter window than the
    /// run's ([`busy_between`]; the dashboard's last second).
    pub fn last(&self) -> Option<&BTreeMap<usize, (u64, u64)>> {
        self.last.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn core_busy_share_between_snapshots() {
        let a = "cpu  10 0 10 80 0 0 0 0 0 0\ncpu0 5 0 5 40 0 0 0 0 0 0\ncpu1 5 0 5 40 0 0 0 0 0 0\nintr 1";
        let b =
            "cpu  60 0 10 130 0 0 0 0 0 0\ncpu0 55 0 5 40 0 0 0 0 0 0\ncpu1 5 0 5 90 0 0 0 0 0 0\n";
        let mut c = CoreTracker::default();
        c.observe(parse_proc_stat_cores(a));
        c.observe(parse_proc_stat_cores(b));
        // The aggregate "cpu" line is no core: only cpu0 and cpu1 are kept.
        let cores = c.last().map(|m| m.keys().copied().collect::<Vec<_>>());
        assert_eq!(cores, Some(vec![0, 1]));
        let busy = c.busy_percent();
        assert_eq!(busy.keys().copied().collect::<Vec<_>>(), vec![0, 1]);
        assert!((busy[&0] - 100.0).abs() < 1e-9);
        assert!(busy[&1].abs() < 1e-9);
    }

    #[test]
    fn process_cpu_percent_over_the_window() {
        let mut p = ProcessTracker::default();
        p.track("est", 42);
        p.observe("est", 0, 1_000_000_000, Some(10));
        p.observe("est", 2_000_000_000, 1_500_000_000, Some(30));
        p.observe("unknown", 0, 1, None);
        let loads = p.loads();
        // 0.5 s of CPU over 2 s.
        assert!((loads["est"].cpu_percent.unwrap_or(f64::NAN) - 25.0).abs() < 1e-9);
        assert_eq!(loads["est"].max_rss_kib, 30);
        assert_eq!(loads.len(), 1);
    }

    #[test]
    fn two_loads_within_one_clock_tick_differ() {
        // 31.4 ms and 31.6 ms of CPU over 1 s: 3 ticks each at 100 Hz, so tick-counted shares
        // were equal; nanoseconds tell them apart.
        let mut p = ProcessTracker::default();
        p.track("a", 1);
        p.track("b", 2);
        p.observe("a", 0, 0, None);
        p.observe("b", 0, 0, None);
        p.observe("a", 1_000_000_000, 31_400_000, None);
        p.observe("b", 1_000_000_000, 31_600_000, None);
        let loads = p.loads();
        let (a, b) = (loads["a"].cpu_percent, loads["b"].cpu_percent);
        assert_eq!(
            (format_cpu_percent(a), format_cpu_percent(b)),
            ("3.14".into(), "3.16".into())
        );
    }

    #[test]
    fn a_busy_thread_of_this_process_is_measured() {
        let me = std::process::id();
        let mut p = ProcessTracker::default();
        p.track("me", me);
        p.sample_proc(0);
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed() < std::time::Duration::from_millis(50) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        p.sample_proc(t.elapsed().as_nanos() as u64);
        let cpu = p.loads()["me"].cpu_percent.unwrap_or(0.0);
        // The spinning thread alone is on the CPU most of the window (other tests' threads may
        // add to it; a loaded machine may take some of it away).
        assert!(cpu > 5.0, "cpu {cpu} %");
    }

    #[test]
    fn the_rss_series_keeps_its_period_and_its_bound() {
        let mut s = RssSeries::new(10.0);
        for i in 0..100 {
            s.offer(i as f64, 1000 + i);
        }
        // Points at 0, 10, ..., 90 s (one per 10 s; the others are too soon).
        let t: Vec<f64> = s.points.iter().map(|p| p.t_s).collect();
        assert_eq!(t, (0..10).map(|i| 10.0 * i as f64).collect::<Vec<_>>());
        assert_eq!(s.points[3].rss_kib, 1030);
        // Days of points: never more than the bound, the period doubles.
        for i in 10..100_000u64 {
            s.offer(10.0 * i as f64, 5000);
        }
        assert!(s.points.len() <= RSS_SERIES_MAX_POINTS);
        assert!(s.points.len() > RSS_SERIES_MAX_POINTS / 2);
        assert!(s.every_s > 10.0);
        let gaps_ok = s.points.windows(2).all(|w| w[1].t_s - w[0].t_s >= 10.0);
        assert!(gaps_ok);
        assert_eq!(s.points[0].t_s, 0.0);
    }

    #[test]
    fn this_process_can_be_sampled() {
        let me = std::process::id();
        let text = std::fs::read_to_string(format!("/proc/{me}/stat")).unwrap();
        assert!(parse_pid_stat_ticks(&text).is_some());
        let status = std::fs::read_to_string(format!("/proc/{me}/status")).unwrap();
        assert!(parse_vm_hwm_kib(&status).unwrap() > 0);
        assert!(own_rss_kib().unwrap_or(0) > 0);
    }
}
