//! CPU and memory of the run's processes on this host, sampled from /proc: every alive node of
//! the run (`pipeline_ipc::housekeeping::list_nodes`) plus the gateway itself, and every core.
//! CPU % is the on-CPU time (nanoseconds, `pipeline_rt::procstat::process_cpu_ns`) between a
//! process's first and last observation over the wall time between them (100 % = one core); RSS
//! is the largest VmRSS seen. The /proc readers are `pipeline_rt::procstat`'s, the monitor's too.

use std::collections::BTreeMap;
use std::time::Instant;

use pipeline_ipc::housekeeping::list_nodes;
use pipeline_ipc::RunId;
use pipeline_rt::procstat::{
    busy_between, cpu_percent, parse_proc_stat_cores, parse_vm_rss_kib, process_cpu_ns,
    round_cpu_percent,
};
use serde::Serialize;

#[derive(Debug, Clone)]
struct Track {
    role: String,
    first: (Instant, u64),
    last: (Instant, u64),
    max_rss_kib: u64,
}

/// One process in the summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ProcessLoad {
    pub pid: u32,
    /// Share of one core; `None` unless observed twice.
    pub cpu_percent: Option<f64>,
    pub max_rss_kib: u64,
    /// Seconds between the first and the last observation.
    pub observed_s: f64,
}

/// One core in the summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CoreLoad {
    pub busy_percent: f64,
}

/// CPU figures of this host.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct CpuSummary {
    /// By role (node name without the run prefix; `#PID` added when a role had several pids).
    pub processes: BTreeMap<String, ProcessLoad>,
    pub cores: BTreeMap<String, CoreLoad>,
}

/// The sampler (call [`ProcSampler::sample`] about once a second).
#[derive(Debug)]
pub struct ProcSampler {
    run: RunId,
    procs: BTreeMap<u32, Track>,
    cores_first: BTreeMap<usize, (u64, u64)>,
    cores_last: BTreeMap<usize, (u64, u64)>,
}

impl ProcSampler {
    pub fn new(run: RunId) -> Self {
        Self {
            run,
            procs: BTreeMap::new(),
            cores_first: BTreeMap::new(),
            cores_last: BTreeMap::new(),
        }
    }

    fn observe(&mut self, pid: u32, role: &str, now: Instant) {
        let Some(cpu_ns) = process_cpu_ns(pid) else {
            return; // gone
        };
        let rss = std::fs::read_to_string(format!("/proc/{pid}/status"))
            .ok()
            .and_then(|s| parse_vm_rss_kib(&s))
            .unwrap_or(0);
        let t = self.procs.entry(pid).or_insert_with(|| Track {
            role: role.to_string(),
            first: (now, cpu_ns),
            last: (now, cpu_ns),
            max_rss_kib: 0,
        });
        t.last = (now, cpu_ns);
        t.max_rss_kib = t.max_rss_kib.max(rss);
    }

    /// One observation of every alive node of the run on this host, of this process and of
    /// every core. A failing listing is logged and skipped.
    pub fn sample(&mut self) {
        let now = Instant::now();
        let prefix = self.run.prefix();
        match list_nodes(&self.run) {
            Ok(nodes) => {
                for n in nodes.into_iter().filter(|n| n.alive) {
                    let Ok(pid) = u32::try_from(n.pid) else {
                        continue;
                    };
                    let role = n.name.strip_prefix(&prefix).unwrap_or(&n.name).to_string();
                    self.observe(pid, &role, now);
                }
            }
            Err(e) => tracing::debug!("cannot list the run's nodes: {e}"),
        }
        self.observe(std::process::id(), "gateway-self", now);
        if let Ok(text) = std::fs::read_to_string("/proc/stat") {
            let cores = parse_proc_stat_cores(&text);
            if self.cores_first.is_empty() {
                self.cores_first = cores.clone();
            }
            self.cores_last = cores;
        }
    }

    /// The figures so far.
    pub fn summary(&self) -> CpuSummary {
        let mut out = CpuSummary::default();
        let own = std::process::id();
        for (&pid, t) in &self.procs {
            // This process appears once, under its node role if it has one.
            if t.role == "gateway-self"
                && self
                    .procs
                    .iter()
                    .any(|(&p, o)| p == own && o.role != t.role)
            {
                continue;
            }
            let wall = t.last.0.duration_since(t.first.0);
            let dt = wall.as_secs_f64();
            let wall_ns = u64::try_from(wall.as_nanos()).unwrap_or(u64::MAX);
            let cpu =
                cpu_percent(t.last.1.saturating_sub(t.first.1), wall_ns).map(round_cpu_percent);
            let mut key = t.role.clone();
            if out.processes.contains_key(&key) {
                key = format!("{}#{pid}", t.role);
            }
            out.processes.insert(
                key,
                ProcessLoad {
                    pid,
                    cpu_percent: cpu,
                    max_rss_kib: t.max_rss_kib,
                    observed_s: dt,
                },
            );
        }
        for (cpu, busy) in busy_between(&self.cores_first, &self.cores_last) {
            out.cores
                .insert(cpu.to_string(), CoreLoad { busy_percent: busy });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_is_observed() {
        let mut s = ProcSampler::new(RunId::new("procs-unit-none").expect("run id"));
        s.sample();
        std::thread::sleep(std::time::Duration::from_millis(30));
        s.sample();
        let sum = s.summary();
        let me = sum.processes.get("gateway-self").expect("self");
        assert_eq!(me.pid, std::process::id());
        assert!(me.max_rss_kib > 0);
        assert!(me.cpu_percent.is_some());
    }
}
