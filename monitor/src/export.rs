//! Latency files people can plot (`monitor --histogram FILE`, `--per-second FILE.csv`):
//!
//! * [`cyclictest_histogram`]: each estimator's latency (radar publish -> estimate publish) as
//!   cyclictest prints it with `-h`: `# Histogram`, then one row per microsecond bucket
//!   (`%06d` bucket, then one `%06d` count per estimator, tab-separated), then the
//!   `# Total:` / `# Min Latencies:` / `# Avg Latencies:` / `# Max Latencies:` /
//!   `# Histogram Overflows:` footer. Extra `#` lines name the columns. Counts come from the
//!   HDR histogram (3 significant digits): below about 2 ms a bucket is exact, above it a value
//!   may land in a neighbouring microsecond; the totals are exact. Rows stop at the largest
//!   bucket seen or at `max_us` (the rest are overflows).
//! * [`hgrm`]: HdrHistogram's percentile distribution (`outputPercentileDistribution`, values in
//!   microseconds, 5 ticks per half distance): the `Value Percentile TotalCount
//!   1/(1-Percentile)` columns and the `#[Mean ...]`, `#[Max ...]`, `#[Buckets ...]` footer,
//!   which HdrHistogram's plotters read. One file per estimator ([`hgrm_path`]).
//! * [`PerSecond`]: a CSV in the style of ROS 2 performance_test, one row per second per
//!   estimator and per other tracked process: `t_s` (end of the second, since the monitor's
//!   first event), `name`, `received` (estimates taken that second), `lost` (seqs found missing
//!   that second; the last row of an estimator also carries what was missing at the edges of
//!   its window, so that the column adds up to the report's `missing`), latency
//!   min/mean/max/p99 in us, `cpu_percent` of the process over that second and `rss_kib`
//!   (VmRSS). Empty fields: not applicable or unknown.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::output::{CsvError, CsvSink};
use crate::procstat::{cpu_percent, ProcessTracker};
use crate::report::Report;
use crate::stats::NsHistogram;

/// Default number of microsecond buckets of [`cyclictest_histogram`] (10 ms).
pub const HISTOGRAM_MAX_US: u64 = 10_000;

/// The columns of the `--per-second` CSV.
pub const PER_SECOND_HEADER: [&str; 10] = [
    "t_s",
    "name",
    "received",
    "lost",
    "latency_min_us",
    "latency_mean_us",
    "latency_max_us",
    "latency_p99_us",
    "cpu_percent",
    "rss_kib",
];

/// Counts per microsecond bucket `0..max_us` and the overflow beyond.
fn buckets_us(h: &NsHistogram, max_us: u64) -> (Vec<u64>, u64) {
    let mut counts = Vec::new();
    let steps = usize::try_from(max_us).unwrap_or(usize::MAX);
    for v in h.hdr().iter_linear(1000).take(steps) {
        let idx = (v.value_iterated_to() / 1000) as usize;
        if idx >= steps {
            break;
        }
        let n = v.count_since_last_iteration();
        if n == 0 {
            continue;
        }
        if counts.len() <= idx {
            counts.resize(idx + 1, 0);
        }
        counts[idx] += n;
    }
    let listed: u64 = counts.iter().sum();
    (counts, h.len().saturating_sub(listed))
}

/// The cyclictest-style text histogram of `hists` (module docs), `max_us` buckets at most.
pub fn cyclictest_histogram(hists: &BTreeMap<String, NsHistogram>, max_us: u64) -> String {
    let cols: Vec<(Vec<u64>, u64)> = hists.values().map(|h| buckets_us(h, max_us)).collect();
    let rows = cols.iter().map(|(c, _)| c.len()).max().unwrap_or(0);
    let mut s = String::new();
    s.push_str("# monitor: radar publish -> estimate publish latency, one row per microsecond\n");
    let names: Vec<&str> = hists.keys().map(String::as_str).collect();
    s.push_str(&format!("# columns: bucket_us {}\n", names.join(" ")));
    s.push_str("# Histogram\n");
    for i in 0..rows {
        let counts: Vec<String> = cols
            .iter()
            .map(|(c, _)| format!("{:06}", c.get(i).copied().unwrap_or(0)))
            .collect();
        s.push_str(&format!("{i:06} {}\n", counts.join("\t")));
    }
    let footer = |label: &str, width: usize, f: &dyn Fn(&NsHistogram) -> u64| {
        let v: Vec<String> = hists
            .values()
            .map(|h| format!(" {:0width$}", f(h)))
            .collect();
        format!("# {label}:{}\n", v.concat())
    };
    let us = |ns: u64| ns / 1000;
    s.push_str(&footer("Total", 9, &|h| h.len()));
    s.push_str(&footer("Min Latencies", 5, &|h| {
        if h.is_empty() {
            0
        } else {
            us(h.hdr().min())
        }
    }));
    s.push_str(&footer("Avg Latencies", 5, &|h| {
        if h.is_empty() {
            0
        } else {
            (h.hdr().mean() / 1000.0).round() as u64
        }
    }));
    s.push_str(&footer("Max Latencies", 5, &|h| h.max_ns().map_or(0, us)));
    let overflows: Vec<String> = cols.iter().map(|(_, o)| format!(" {o:05}")).collect();
    s.push_str(&format!("# Histogram Overflows:{}\n", overflows.concat()));
    s.push_str("# Histogram Overflow at cycle number:\n");
    for (i, name) in names.iter().enumerate() {
        s.push_str(&format!("# Thread {i}: {name}\n"));
    }
    s
}

/// HdrHistogram's percentile distribution of `h` in microseconds (module docs).
pub fn hgrm(h: &NsHistogram) -> String {
    let hdr = h.hdr();
    let scale = 1000.0;
    let mut s = format!(
        "{:>12} {:>14} {:>10} {:>14}\n\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    let mut total = 0u64;
    if !hdr.is_empty() {
        for v in hdr.iter_quantiles(5) {
            total += v.count_since_last_iteration();
            let value = v.value_iterated_to() as f64 / scale;
            let q = v.quantile_iterated_to();
            if q < 1.0 {
                s.push_str(&format!(
                    "{value:12.3} {q:2.12} {total:10} {:14.2}\n",
                    1.0 / (1.0 - q)
                ));
            } else {
                s.push_str(&format!("{value:12.3} {q:2.12} {total:10}\n"));
            }
        }
    }
    let (mean, sd, max) = if hdr.is_empty() {
        (0.0, 0.0, 0.0)
    } else {
        (
            hdr.mean() / scale,
            hdr.stdev() / scale,
            hdr.max() as f64 / scale,
        )
    };
    let sub_buckets = 2u64.pow((2.0 * 10f64.powi(i32::from(hdr.sigfig()))).log2().ceil() as u32);
    s.push_str(&format!(
        "#[Mean    = {mean:12.3}, StdDeviation   = {sd:12.3}]\n"
    ));
    s.push_str(&format!(
        "#[Max     = {max:12.3}, Total count    = {:12}]\n",
        hdr.len()
    ));
    s.push_str(&format!(
        "#[Buckets = {:12}, SubBuckets     = {sub_buckets:12}]\n",
        hdr.buckets()
    ));
    s
}

/// `FILE`'s directory / `<stem of FILE>.<name>.hgrm`, the name reduced to `[A-Za-z0-9._-]`
/// (a wire name may hold any UTF-8).
pub fn hgrm_path(file: &Path, name: &str) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "latency".into());
    let safe: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    file.with_file_name(format!("{stem}.{safe}.hgrm"))
}

/// One estimator's second.
#[derive(Debug, Clone)]
struct EstSecond {
    received: u64,
    lost: i64,
    sum_ns: u128,
    hist: NsHistogram,
}

impl EstSecond {
    fn new() -> Self {
        Self {
            received: 0,
            lost: 0,
            sum_ns: 0,
            hist: NsHistogram::new(),
        }
    }
}

/// Seq bookkeeping of one estimator for `lost` (see the module docs).
#[derive(Debug, Clone, Copy, Default)]
struct SeqSpan {
    min: Option<u64>,
    max: Option<u64>,
}

/// The `--per-second` CSV, streamed into an atomic file (it appears whole at the end).
pub struct PerSecond {
    csv: CsvSink,
    /// The first write error; later rows are not written, [`Self::finish`] returns it.
    error: Option<CsvError>,
    start_ns: Option<u64>,
    /// Index of the second being filled (0 = the first).
    second: u64,
    last_ns: u64,
    est: BTreeMap<String, EstSecond>,
    spans: BTreeMap<String, SeqSpan>,
    lost_written: BTreeMap<String, i64>,
    /// Previous (pid, t_ns, cpu_ns) of each process, for its CPU share over a second.
    cpu_prev: BTreeMap<String, (u32, u64, u64)>,
}

impl PerSecond {
    /// Starts `target` (nothing appears under its name before [`Self::finish`]).
    pub fn create(target: &Path) -> Result<Self, CsvError> {
        Ok(Self {
            csv: CsvSink::with_header(target, &PER_SECOND_HEADER)?,
            error: None,
            start_ns: None,
            second: 0,
            last_ns: 0,
            est: BTreeMap::new(),
            spans: BTreeMap::new(),
            lost_written: BTreeMap::new(),
            cpu_prev: BTreeMap::new(),
        })
    }

    fn write(&mut self, record: [String; 10]) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.csv.write_fields(record) {
            self.error = Some(e);
        }
    }

    /// Writes the rows of every second that ended before `now_ns`.
    pub fn advance(&mut self, now_ns: u64, procs: &ProcessTracker) {
        let start = *self.start_ns.get_or_insert(now_ns);
        self.last_ns = self.last_ns.max(now_ns);
        let elapsed_s = now_ns.saturating_sub(start) / 1_000_000_000;
        if elapsed_s > self.second {
            self.flush(procs, &BTreeMap::new());
            // A clock that leapt (or a stalled monitor) skips the empty seconds in one step.
            self.second = elapsed_s;
        }
    }

    /// Books one estimate of `name` (a new seq) with its radar publish -> estimate publish
    /// latency, taken at `recv_ns`.
    pub fn record(&mut self, name: &str, seq: u64, latency_ns: u64, recv_ns: u64) {
        self.last_ns = self.last_ns.max(recv_ns);
        let span = self.spans.entry(name.to_string()).or_default();
        let mut lost = 0i64;
        match (span.min, span.max) {
            (Some(lo), Some(hi)) => {
                if seq > hi {
                    lost = i64::try_from(seq - hi - 1).unwrap_or(i64::MAX);
                    span.max = Some(seq);
                } else if seq > lo {
                    lost = -1; // fills a hole counted before
                } else {
                    span.min = Some(seq);
                }
            }
            _ => {
                span.min = Some(seq);
                span.max = Some(seq);
            }
        }
        let e = self
            .est
            .entry(name.to_string())
            .or_insert_with(EstSecond::new);
        e.received += 1;
        e.lost = e.lost.saturating_add(lost);
        e.sum_ns += u128::from(latency_ns);
        e.hist.record(latency_ns);
    }

    /// Writes the current second's rows (`extra_lost` is added per estimator) and resets it.
    fn flush(&mut self, procs: &ProcessTracker, extra_lost: &BTreeMap<String, i64>) {
        let t_s = (self.second + 1).to_string();
        let latest = procs.latest();
        let mut cpu = BTreeMap::new();
        for (name, l) in &latest {
            let share = match self.cpu_prev.get(name) {
                Some(&(pid, t0, c0)) if pid == l.pid && l.t_ns > t0 => {
                    cpu_percent(l.cpu_ns.saturating_sub(c0), l.t_ns - t0)
                }
                _ => None,
            };
            cpu.insert(name.clone(), (share, l.rss_kib));
            self.cpu_prev
                .insert(name.clone(), (l.pid, l.t_ns, l.cpu_ns));
        }
        let proc_fields = |name: &str| match cpu.get(name) {
            Some((share, rss)) => (
                share
                    .filter(|v| v.is_finite())
                    .map_or(String::new(), |v| format!("{v:.2}")),
                rss.map_or(String::new(), |r| r.to_string()),
            ),
            None => (String::new(), String::new()),
        };
        let mut names: Vec<String> = self.est.keys().cloned().collect();
        names.extend(
            extra_lost
                .keys()
                .filter(|n| !self.est.contains_key(*n))
                .cloned(),
        );
        names.sort();
        names.dedup();
        let mut rows = Vec::new();
        for name in &names {
            let e = self.est.get(name);
            let lost = e.map_or(0, |e| e.lost) + extra_lost.get(name).copied().unwrap_or(0);
            *self.lost_written.entry(name.clone()).or_default() += lost;
            let us =
                |ns: Option<u64>| ns.map_or(String::new(), |v| format!("{:.3}", v as f64 / 1e3));
            let (min, mean, max, p99) = match e {
                Some(e) if e.received > 0 => (
                    us(Some(e.hist.hdr().min())),
                    format!("{:.3}", e.sum_ns as f64 / e.received as f64 / 1e3),
                    us(e.hist.max_ns()),
                    us(e.hist.quantile_ns(0.99)),
                ),
                _ => (String::new(), String::new(), String::new(), String::new()),
            };
            let (cpu_percent, rss) = proc_fields(name);
            rows.push([
                t_s.clone(),
                name.clone(),
                e.map_or(0, |e| e.received).to_string(),
                lost.to_string(),
                min,
                mean,
                max,
                p99,
                cpu_percent,
                rss,
            ]);
        }
        for name in latest.keys().filter(|n| !names.contains(n)) {
            let (cpu_percent, rss) = proc_fields(name);
            rows.push([
                t_s.clone(),
                name.clone(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                cpu_percent,
                rss,
            ]);
        }
        for row in rows {
            self.write(row);
        }
        for e in self.est.values_mut() {
            e.received = 0;
            e.lost = 0;
            e.sum_ns = 0;
            e.hist.reset();
        }
    }

    /// Writes the last (partial) second, whose `lost` makes each estimator's column add up to
    /// the report's `missing`, and renames the file into place.
    pub fn finish(mut self, procs: &ProcessTracker, report: &Report) -> Result<(), CsvError> {
        let mut extra = BTreeMap::new();
        for (name, e) in &report.estimators {
            let written = self.lost_written.get(name).copied().unwrap_or(0);
            let pending = self.est.get(name).map_or(0, |e| e.lost);
            let missing = i64::try_from(e.missing).unwrap_or(i64::MAX);
            extra.insert(
                name.clone(),
                missing.saturating_sub(written).saturating_sub(pending),
            );
        }
        self.flush(procs, &extra);
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.csv.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hist(values_us: &[u64]) -> NsHistogram {
        let mut h = NsHistogram::new();
        for v in values_us {
            h.record(v * 1000 + 300);
        }
        h
    }

    #[test]
    fn the_cyclictest_histogram_has_its_columns_and_adds_up() {
        let mut hs = BTreeMap::new();
        hs.insert("a".to_string(), hist(&[3, 3, 5, 20_000]));
        hs.insert("b".to_string(), hist(&[0, 7]));
        let text = cyclictest_histogram(&hs, 100);
        let rows: Vec<Vec<u64>> = text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                l.split_whitespace()
                    .map(|f| f.parse().expect("a number"))
                    .collect()
            })
            .collect();
        // One row per microsecond from 0 to the largest listed bucket, bucket + 2 columns.
        assert_eq!(rows.len(), 8);
        assert!(rows
            .iter()
            .enumerate()
            .all(|(i, r)| r.len() == 3 && r[0] == i as u64));
        assert_eq!(
            (rows[3][1], rows[5][1], rows[0][2], rows[7][2]),
            (2, 1, 1, 1)
        );
        let sum = |c: usize| rows.iter().map(|r| r[c]).sum::<u64>();
        assert_eq!((sum(1), sum(2)), (3, 2));
        assert!(text.contains("# Total: 000000004 000000002\n"), "{text}");
        assert!(
            text.contains("# Histogram Overflows: 00001 00000\n"),
            "{text}"
        );
        // 3 significant digits: 20 000.3 us is 20 004 us at most.
        assert!(text.contains("# Max Latencies: 2000"), "{text}");
        assert!(text.contains(" 00007\n# Histogram Overflows"), "{text}");
        assert!(text.contains("# Histogram\n") && text.contains("# columns: bucket_us a b\n"));
    }

    #[test]
    fn the_hgrm_has_the_hdrhistogram_header_rows_and_footer() {
        let h = hist(&(1..=1000).collect::<Vec<_>>());
        let text = hgrm(&h);
        let mut lines = text.lines();
        let head: Vec<&str> = lines
            .next()
            .unwrap_or_default()
            .split_whitespace()
            .collect();
        assert_eq!(
            head,
            ["Value", "Percentile", "TotalCount", "1/(1-Percentile)"]
        );
        assert_eq!(lines.next(), Some(""));
        let mut last_total = 0;
        let mut rows = 0;
        for l in text.lines().skip(2).filter(|l| !l.starts_with('#')) {
            let f: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse().expect("number"))
                .collect();
            assert!(f.len() == 4 || (f.len() == 3 && f[1] == 1.0), "{l}");
            assert!(f[2] as u64 >= last_total && f[1] <= 1.0);
            last_total = f[2] as u64;
            rows += 1;
        }
        assert!(rows > 10);
        assert_eq!(last_total, 1000, "the last row holds every value");
        let footer: Vec<&str> = text.lines().filter(|l| l.starts_with("#[")).collect();
        assert_eq!(footer.len(), 3, "{text}");
        assert!(footer[0].starts_with("#[Mean    =") && footer[0].contains("StdDeviation   ="));
        assert!(footer[1].starts_with("#[Max     =") && footer[1].ends_with("1000]"));
        assert!(footer[2].starts_with("#[Buckets =") && footer[2].contains("SubBuckets     ="));
        // An empty histogram still has the header and footer.
        assert_eq!(hgrm(&NsHistogram::new()).lines().count(), 5);
    }

    #[test]
    fn hgrm_files_sit_next_to_the_histogram_with_safe_names() {
        let p = hgrm_path(Path::new("/o/lat.txt"), "a/b c");
        assert_eq!(p, Path::new("/o/lat.a_b_c.hgrm"));
    }
}
