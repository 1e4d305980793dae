//! Readers of the Linux /proc texts every process of the pipeline measures load with: a
//! process's on-CPU time in nanoseconds (/proc/PID/task/TID/schedstat, summed over its threads;
//! [`process_cpu_ns`]), its CPU ticks (/proc/PID/stat, the fallback), its resident set
//! (/proc/PID/status) and the busy share of each core (/proc/stat). The monitor and the zenoh
//! gateway share these readers, so every report counts CPU the same way.
//!
//! Why nanoseconds: utime + stime advance in clock ticks (10 ms at the usual 100 Hz), so a
//! process using 3 % of a core gains 3 ticks a second and two such processes over the same
//! window print the same share to the last digit; schedstat's first field is the scheduler's
//! exact on-CPU time.

use std::collections::BTreeMap;

/// utime + stime of a process in clock ticks, from the text of /proc/PID/stat.
pub fn parse_pid_stat_ticks(text: &str) -> Option<u64> {
    // The command name (field 2) is in parentheses and may contain spaces or ')'.
    let after = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = after.split_whitespace().collect();
    // After the name: field 3 (state) is index 0, so utime (14) is 11 and stime (15) is 12.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// On-CPU nanoseconds of one task from the text of /proc/PID/task/TID/schedstat (or
/// /proc/PID/schedstat, the main thread's): the first of its three fields.
pub fn parse_schedstat_cpu_ns(text: &str) -> Option<u64> {
    text.split_whitespace().next()?.parse().ok()
}

/// On-CPU nanoseconds of process `pid`: the sum of its live threads' schedstat, else (a kernel
/// without schedstat) utime + stime of /proc/PID/stat converted from clock ticks. A thread that
/// has exited no longer counts in the sum (the pipeline's processes keep their threads); `None`
/// when the process is gone.
pub fn process_cpu_ns(pid: u32) -> Option<u64> {
    let from_tasks = std::fs::read_dir(format!("/proc/{pid}/task"))
        .ok()
        .and_then(|dir| {
            let mut sum: Option<u64> = None;
            for entry in dir.flatten() {
                let path = entry.path().join("schedstat");
                if let Some(ns) = std::fs::read_to_string(path)
                    .ok()
                    .as_deref()
                    .and_then(parse_schedstat_cpu_ns)
                {
                    sum = Some(sum.unwrap_or(0).saturating_add(ns));
                }
            }
            sum
        });
    from_tasks.or_else(|| {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let ticks = parse_pid_stat_ticks(&stat)?;
        Some(ticks_to_ns(ticks, clock_ticks_per_s()))
    })
}

/// `ticks` clock ticks in nanoseconds at `ticks_per_s`.
pub fn ticks_to_ns(ticks: u64, ticks_per_s: f64) -> u64 {
    (ticks as f64 * 1e9 / ticks_per_s).round() as u64
}

/// VmHWM (peak resident set) in KiB, from the text of /proc/PID/status.
pub fn parse_vm_hwm_kib(text: &str) -> Option<u64> {
    status_kib(text, "VmHWM:")
}

/// VmRSS (current resident set) in KiB, from the text of /proc/PID/status.
pub fn parse_vm_rss_kib(text: &str) -> Option<u64> {
    status_kib(text, "VmRSS:")
}

fn status_kib(text: &str, key: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Per-core (busy, total) jiffies from the text of /proc/stat: the `cpuN` lines only, keyed by
/// N. The aggregate `cpu` line (all cores summed) is skipped. Total is user + nice + system +
/// idle + iowait + irq + softirq + steal; guest and guest_nice are not added, because the kernel
/// already counts them inside user and nice. Busy is total minus idle and iowait.
pub fn parse_proc_stat_cores(text: &str) -> BTreeMap<usize, (u64, u64)> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix("cpu") else {
            continue;
        };
        // "cpu  46097 0 ..." is the aggregate: no index right after "cpu".
        if !rest.starts_with(|c: char| c.is_ascii_digit()) {
            continue;
        }
        let mut it = rest.split_whitespace();
        let Some(Ok(cpu)) = it.next().map(str::parse::<usize>) else {
            continue;
        };
        let v: Vec<u64> = it.filter_map(|x| x.parse().ok()).collect();
        if v.len() < 4 {
            continue;
        }
        let total: u64 = v.iter().take(8).sum();
        let idle = v[3] + v.get(4).copied().unwrap_or(0);
        out.insert(cpu, (total - idle, total));
    }
    out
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

/// Share of one core in percent: `cpu_ns` of CPU time over `wall_ns` of wall time (`None` for
/// an empty window).
pub fn cpu_percent(cpu_ns: u64, wall_ns: u64) -> Option<f64> {
    (wall_ns > 0).then(|| 100.0 * cpu_ns as f64 / wall_ns as f64)
}

/// A CPU share rounded to the hundredth of a percent, as report files keep it (the digits
/// beyond are noise of the sampling instants).
pub fn round_cpu_percent(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// A CPU share as printed: two decimals (`3.15`), `-` when unknown. Nanosecond CPU times make the
/// second decimal meaningful over a run of seconds; more digits would be noise.
pub fn format_cpu_percent(v: Option<f64>) -> String {
    v.filter(|v| v.is_finite())
        .map_or_else(|| "-".into(), |v| format!("{v:.2}"))
}

/// Clock ticks per second of /proc's CPU times (sysconf(_SC_CLK_TCK); 100 if it fails).
pub fn clock_ticks_per_s() -> f64 {
    // SAFETY: sysconf only reads a system constant.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 {
        t as f64
    } else {
        100.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two cores of a real /proc/stat, aggregate line first, with guest time (fields 9 and 10).
    const STAT: &str = "cpu  46097 0 20000 300000 1000 0 500 0 7000 0\n\
                        cpu0 23000 0 10000 150000 500 0 250 0 3500 0\n\
                        cpu1 23097 0 10000 150000 500 0 250 0 3500 0\n\
                        intr 123456 0 0\nctxt 99\n";

    #[test]
    fn the_aggregate_line_is_not_a_core() {
        let cores = parse_proc_stat_cores(STAT);
        assert_eq!(cores.keys().copied().collect::<Vec<_>>(), vec![0, 1]);
        assert!(!cores.contains_key(&46097));
    }

    #[test]
    fn per_core_indexes_are_the_line_numbers() {
        let text = "cpu  1 0 1 1 0 0 0 0 0 0\ncpu3 10 0 10 70 10 0 0 0 0 0\ncpu12 1 1 1 1\n";
        let cores = parse_proc_stat_cores(text);
        assert_eq!(cores.keys().copied().collect::<Vec<_>>(), vec![3, 12]);
        assert_eq!(cores[&3], (20, 100));
        assert_eq!(cores[&12], (3, 4));
    }

    #[test]
    fn guest_time_is_not_counted_twice() {
        // cpu0: user 23000 (guest 3500 inside it) + system 10000 + softirq 250 busy;
        // idle 150000 + iowait 500. Adding guest again would give 36750 busy.
        let cores = parse_proc_stat_cores(STAT);
        assert_eq!(cores[&0], (33_250, 183_750));
    }

    #[test]
    fn busy_share_between_snapshots() {
        let a =
            "cpu  10 0 10 80 0 0 0 0 0 0\ncpu0 5 0 5 40 0 0 0 0 0 0\ncpu1 5 0 5 40 0 0 0 0 0 0\n";
        let b =
            "cpu  60 0 10 130 0 0 0 0 0 0\ncpu0 55 0 5 40 0 0 0 0 0 0\ncpu1 5 0 5 90 0 0 0 0 0 0\n";
        let busy = busy_between(&parse_proc_stat_cores(a), &parse_proc_stat_cores(b));
        assert_eq!(busy.keys().copied().collect::<Vec<_>>(), vec![0, 1]);
        assert!((busy[&0] - 100.0).abs() < 1e-9);
        assert!(busy[&1].abs() < 1e-9);
    }

    #[test]
    fn pid_stat_with_a_nasty_command_name() {
        let text = "1234 (we ird) name)) S 1 1234 1234 0 -1 4194560 100 0 0 0 250 50 0 0 20 0 1 0 \
                    100 1000000 200 18446744073709551615";
        assert_eq!(parse_pid_stat_ticks(text), Some(300));
        assert_eq!(parse_pid_stat_ticks("garbage"), None);
    }

    #[test]
    fn vm_sizes_are_read_in_kib() {
        let text = "Name:\tmonitor\nVmPeak:\t  20000 kB\nVmHWM:\t    5120 kB\nVmRSS:\t 4000 kB\n";
        assert_eq!(parse_vm_hwm_kib(text), Some(5120));
        assert_eq!(parse_vm_hwm_kib("Name: x\n"), None);
        assert_eq!(parse_vm_rss_kib(text), Some(4000));
    }

    #[test]
    fn cpu_percent_of_a_window() {
        // 0.5 s of CPU over 2 s.
        assert_eq!(cpu_percent(500_000_000, 2_000_000_000), Some(25.0));
        assert_eq!(cpu_percent(50, 0), None);
        // 50 ticks at 100 per second are 0.5 s.
        assert_eq!(ticks_to_ns(50, 100.0), 500_000_000);
    }

    #[test]
    fn shares_a_tick_apart_are_told_apart() {
        // 31.4 ms and 31.6 ms of CPU in 1 s: the same 3 ticks, two different shares.
        let a = cpu_percent(31_400_000, 1_000_000_000);
        let b = cpu_percent(31_600_000, 1_000_000_000);
        assert_eq!(format_cpu_percent(a), "3.14");
        assert_eq!(format_cpu_percent(b), "3.16");
        assert_eq!(format_cpu_percent(None), "-");
        assert_eq!(format_cpu_percent(Some(f64::NAN)), "-");
        assert_eq!(round_cpu_percent(3.1483881027417433), 3.15);
    }

    #[test]
    fn schedstat_first_field_is_on_cpu_ns() {
        assert_eq!(parse_schedstat_cpu_ns("258318 5333079 2\n"), Some(258_318));
        assert_eq!(parse_schedstat_cpu_ns(""), None);
        assert_eq!(parse_schedstat_cpu_ns("x 1 2"), None);
    }

    #[test]
    fn this_process_has_nanosecond_cpu_time_that_grows() {
        let me = std::process::id();
        let a = process_cpu_ns(me).unwrap_or(0);
        // Burn some CPU on this thread (a few ms), then read again.
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed() < std::time::Duration::from_millis(30) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let b = process_cpu_ns(me).unwrap_or(0);
        assert!(b > a, "cpu ns {a} -> {b}");
        assert_eq!(process_cpu_ns(u32::MAX), None);
    }
}
