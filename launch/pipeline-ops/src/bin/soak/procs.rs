//! The supervised children of a soak: one [`Instance`] per process started (a restart is a new
//! instance), started and stopped through the launcher's [`Process`], and sampled for RSS (VmRSS)
//! and CPU ticks from /proc once a second for the memory-growth and CPU figures.

use std::path::{Path, PathBuf};
use std::time::Duration;

use monitor::procstat::{clock_ticks_per_s, parse_pid_stat_ticks};
use pipeline_ops::process::{code_of, Logs, Process};
use pipeline_ops::LaunchError;

/// One process instance (a restart is a new instance).
pub struct Instance {
    /// e.g. `emulator#0`, `monitor#1`, `primary#3`.
    pub label: String,
    pub process: Process,
    pub pid: u32,
    /// stdout and stderr of the instance.
    pub log: PathBuf,
    /// (seconds since the soak start, VmRSS KiB, CPU ticks)
    pub samples: Vec<(f64, u64, u64)>,
    /// Exit code once ended (-1 for a signal).
    pub exit: Option<i32>,
}

impl Instance {
    pub fn spawn(
        label: &str,
        bin: &Path,
        args: &[String],
        log: PathBuf,
    ) -> Result<Self, LaunchError> {
        let process = Process::spawn(label, bin, args, Logs::Combined(log.clone()))?;
        Ok(Self {
            label: label.to_string(),
            pid: process.pid(),
            process,
            log,
            samples: Vec::new(),
            exit: None,
        })
    }

    pub fn alive(&mut self) -> bool {
        let alive = self.process.alive();
        if !alive {
            self.exit = self.process.exit().map(code_of);
        }
        alive
    }

    /// SIGTERM, then SIGKILL after `grace`; returns the exit code (-1 for a signal).
    pub fn stop(&mut self, grace: Duration) -> i32 {
        let code = code_of(self.process.stop(grace));
        self.exit = Some(code);
        code
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) {
        self.exit = Some(code_of(self.process.kill()));
    }

    /// One /proc sample (nothing when the process is gone).
    pub fn sample(&mut self, t_s: f64) {
        if !self.alive() {
            return;
        }
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.pid)).ok();
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.pid)).ok();
        let ticks = stat.as_deref().and_then(parse_pid_stat_ticks);
        let rss = status.as_deref().and_then(parse_vm_rss_kib);
        if let (Some(ticks), Some(rss)) = (ticks, rss) {
            self.samples.push((t_s, rss, ticks));
        }
    }

    /// Average CPU share of one core over the sampled lifetime.
    pub fn cpu_percent(&self) -> Option<f64> {
        cpu_between(&self.samples, f64::NEG_INFINITY, f64::INFINITY)
    }
}

/// CPU share over the samples with `t0 <= t <= t1` (None with fewer than two).
pub fn cpu_between(samples: &[(f64, u64, u64)], t0: f64, t1: f64) -> Option<f64> {
    let inside: Vec<_> = samples.iter().filter(|s| s.0 >= t0 && s.0 <= t1).collect();
    let (a, b) = (inside.first()?, inside.last()?);
    if b.0 <= a.0 {
        return None;
    }
    let cpu_s = b.2.saturating_sub(a.2) as f64 / clock_ticks_per_s();
    Some(100.0 * cpu_s / (b.0 - a.0))
}

/// `VmRSS:` of /proc/PID/status in KiB.
pub fn parse_vm_rss_kib(text: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Samples needed before the memory growth of an instance is judged.
pub const MIN_GROWTH_SAMPLES: usize = 30;

/// RSS growth: median of the last 20 % of the samples minus the median of the samples between
/// 10 % and 30 % of the lifetime (the first 10 % is start-up: buffers, page faults of the first
/// run through the code). `None` with fewer than [`MIN_GROWTH_SAMPLES`] samples.
pub fn rss_growth_kib(samples: &[(f64, u64, u64)]) -> Option<i64> {
    let n = samples.len();
    if n < MIN_GROWTH_SAMPLES {
        return None;
    }
    let median = |part: &[(f64, u64, u64)]| -> i64 {
        let mut v: Vec<u64> = part.iter().map(|s| s.1).collect();
        v.sort_unstable();
        v[v.len() / 2] as i64
    };
    let early = median(&samples[n / 10..(3 * n) / 10]);
    let late = median(&samples[(8 * n) / 10..]);
    Some(late - early)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growth_is_late_median_minus_early_median() {
        let flat: Vec<_> = (0..100).map(|i| (i as f64, 5000, 0)).collect();
        assert_eq!(rss_growth_kib(&flat), Some(0));
        let ramp: Vec<_> = (0..100)
            .map(|i| (i as f64, 5000 + 10 * i as u64, 0))
            .collect();
        // early window 10..30 -> median at 20; late window 80..100 -> median at 90
        assert_eq!(rss_growth_kib(&ramp), Some(700));
        assert_eq!(rss_growth_kib(&ramp[..10]), None);
        assert_eq!(parse_vm_rss_kib("Name: x\nVmRSS:\t  7424 kB\n"), Some(7424));
    }
}
