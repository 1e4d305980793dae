//! CPU load of the pipeline's processes (/proc/<pid>/stat, /proc/<pid>/status) and of each core
//! (/proc/stat), measured between the first and the last sample taken while the process lived.

use std::collections::BTreeMap;

pub use pipeline_rt::procstat::{
    busy_between, clock_ticks_per_s, cpu_percent, parse_pid_stat_ticks, parse_proc_stat_cores,
    parse_vm_hwm_kib, parse_vm_rss_kib,
};

#[derive(Debug, Clone, Copy)]
struct Observation {
    t_ns: u64,
    ticks: u64,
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
    pub pid: u32,
    pub t_ns: u64,
    /// utime + stime in clock ticks.
    pub ticks: u64,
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
    pub pid: u32,
    /// Share of one core; `None` unless observed at two different times.
    pub cpu_percent: Option<f64>,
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
    pub fn observe(&mut self, name: &str, t_ns: u64, ticks: u64, rss_kib: Option<u64>) {
        if let Some(t) = self.procs.get_mut(name) {
            let obs = Observation { t_ns, ticks };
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
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok();
            let Some(ticks) = stat.as_deref().and_then(parse_pid_stat_ticks) else {
                continue; // gone: keep the last observation
            };
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok();
            let rss = status.as_deref().and_then(parse_vm_hwm_kib);
            self.observe(&name, t_ns, ticks, rss);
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
                        ticks: last.ticks,
                        rss_kib: t.rss_kib,
                    },
                ))
            })
            .collect()
    }

    /// Load of every tracked process (no CPU share when observed fewer than twice).
    pub fn loads(&self, ticks_per_s: f64) -> BTreeMap<String, ProcessLoad> {
        self.procs
            .iter()
            .map(|(name, t)| {
                let cpu = match (t.first, t.last) {
                    (Some(a), Some(b)) if b.t_ns > a.t_ns => cpu_percent(
                        b.ticks.saturating_sub(a.ticks),
                        b.t_ns - a.t_ns,
                        ticks_per_s,
                    ),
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

/// Busy share of each core between the first and the last snapshot.
#[derive(Debug, Clone, Default)]
pub struct CoreTracker {
    first: Option<BTreeMap<usize, (u64, u64)>>,
    last: Option<BTreeMap<usize, (u64, u64)>>,
}

impl CoreTracker {
    pub fn observe(&mut self, snapshot: BTreeMap<usize, (u64, u64)>) {
        if self.first.is_none() {
            self.first = Some(snapshot.clone());
        }
        self.last = Some(snapshot);
    }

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
        p.observe("est", 0, 100, Some(10));
        p.observe("est", 2_000_000_000, 150, Some(30));
        p.observe("unknown", 0, 1, None);
        let loads = p.loads(100.0);
        // 50 ticks = 0.5 s of CPU over 2 s.
        assert!((loads["est"].cpu_percent.unwrap_or(f64::NAN) - 25.0).abs() < 1e-9);
        assert_eq!(loads["est"].max_rss_kib, 30);
        assert_eq!(loads.len(), 1);
    }

    #[test]
    fn this_process_can_be_sampled() {
        let me = std::process::id();
        let text = std::fs::read_to_string(format!("/proc/{me}/stat")).unwrap();
        assert!(parse_pid_stat_ticks(&text).is_some());
        let status = std::fs::read_to_string(format!("/proc/{me}/status")).unwrap();
        assert!(parse_vm_hwm_kib(&status).unwrap() > 0);
    }
}
