//! CPU load of the pipeline's processes (/proc/<pid>/stat, /proc/<pid>/status) and of each core
//! (/proc/stat), measured between the first and the last sample taken while the process lived.

use std::collections::BTreeMap;

/// utime + stime of a process in clock ticks, from the text of /proc/<pid>/stat.
pub fn parse_pid_stat_ticks(text: &str) -> Option<u64> {
    // The command name (field 2) is in parentheses and may contain spaces or ')'.
    let after = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = after.split_whitespace().collect();
    // After the name: field 3 (state) is index 0, so utime (14) is 11 and stime (15) is 12.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// VmHWM (peak resident set) in KiB, from the text of /proc/<pid>/status.
pub fn parse_vm_hwm_kib(text: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// VmRSS (current resident set) in KiB, from the text of /proc/<pid>/status.
pub fn parse_vm_rss_kib(text: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Per-core (busy, total) jiffies from the text of /proc/stat (`cpuN` lines only).
pub fn parse_proc_stat_cores(text: &str) -> BTreeMap<usize, (u64, u64)> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix("cpu") else {
            continue;
        };
        let mut it = rest.split_whitespace();
        let Some(Ok(cpu)) = it.next().map(str::parse::<usize>) else {
            continue; // the aggregate "cpu" line
        };
        let v: Vec<u64> = it.filter_map(|x| x.parse().ok()).collect();
        if v.len() < 4 {
            continue;
        }
        // user nice system idle iowait irq softirq steal (guest time is inside user already).
        let total: u64 = v.iter().take(8).sum();
        let idle = v[3] + v.get(4).copied().unwrap_or(0);
        out.insert(cpu, (total - idle, total));
    }
    out
}

/// Share of one core in percent: `ticks` clock ticks of CPU time over `wall_ns` of wall time
/// (`None` for an empty window).
pub fn cpu_percent(ticks: u64, wall_ns: u64, ticks_per_s: f64) -> Option<f64> {
    (wall_ns > 0).then(|| 100.0 * (ticks as f64 / ticks_per_s) / (wall_ns as f64 * 1e-9))
}

/// Busy percent per core between two /proc/stat snapshots ([`parse_proc_stat_cores`]); cores
/// missing from `a` or without elapsed ticks are left out.
pub fn busy_between(
    a: &BTreeMap<usize, (u64, u64)>,
    b: &BTreeMap<usize, (u64, u64)>,
) -> BTreeMap<usize, f64> {
    b.iter()
        .filter_map(|(cpu, &(busy1, total1))| {
            let &(busy0, total0) = a.get(cpu)?;
            let dt = total1.checked_sub(total0)?;
            (dt > 0).then(|| (*cpu, 100.0 * busy1.saturating_sub(busy0) as f64 / dt as f64))
        })
        .collect()
}

pub fn clock_ticks_per_s() -> f64 {
    // SAFETY: sysconf only reads a system constant.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 {
        t as f64
    } else {
        100.0
    }
}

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
    fn pid_stat_with_a_nasty_command_name() {
        let text = "1234 (we ird) name)) S 1 1234 1234 0 -1 4194560 100 0 0 0 250 50 0 0 20 0 1 0 \
                    100 1000000 200 18446744073709551615";
        assert_eq!(parse_pid_stat_ticks(text), Some(300));
        assert_eq!(parse_pid_stat_ticks("garbage"), None);
    }

    #[test]
    fn vm_hwm_is_read_in_kib() {
        let text = "Name:\tmonitor\nVmPeak:\t  20000 kB\nVmHWM:\t    5120 kB\nVmRSS:\t 4000 kB\n";
        assert_eq!(parse_vm_hwm_kib(text), Some(5120));
        assert_eq!(parse_vm_hwm_kib("Name: x\n"), None);
        assert_eq!(parse_vm_rss_kib(text), Some(4000));
    }

    #[test]
    fn core_busy_share_between_snapshots() {
        let a = "cpu  10 0 10 80 0 0 0 0 0 0\ncpu0 5 0 5 40 0 0 0 0 0 0\ncpu1 5 0 5 40 0 0 0 0 0 0\nintr 1";
        let b =
            "cpu  60 0 10 130 0 0 0 0 0 0\ncpu0 55 0 5 40 0 0 0 0 0 0\ncpu1 5 0 5 90 0 0 0 0 0 0\n";
        let mut c = CoreTracker::default();
        c.observe(parse_proc_stat_cores(a));
        c.observe(parse_proc_stat_cores(b));
        let busy = c.busy_percent();
        assert_eq!(busy.len(), 2);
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
