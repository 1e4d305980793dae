//! report.json (its structs, its JSON Schema, reading it back) and the human summary table.
//!
//! Every value the monitor may not have is an `Option` and is written as `null`: a percentile of
//! an empty histogram, an RMS without paired estimates (or with a non-finite one), the CPU share
//! of a process observed once, the emulator's figures before its status arrived. Every other
//! float is finite by construction, so a report always reads back into the same [`Report`].
//!
//! The file is versioned by [`REPORT_FORMAT`] (its `"format"` field) and described by
//! `monitor/report.schema.json`, generated from these types ([`schema_json`], `monitor
//! --print-schema`); a test keeps the committed file equal to the generated one. Change the
//! types, bump [`REPORT_FORMAT`] and regenerate the schema together.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use schemars::{JsonSchema, Schema, SchemaGenerator};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::procstat::format_cpu_percent;
use crate::stats::{LatencyUs, PercentilesNs};

/// The value of report.json's `"format"` field. Bump it (`-v2`, ...) whenever the report's shape
/// or the meaning of a field changes, and regenerate `report.schema.json`.
/// v2: the `intake` section (samples dropped per publisher and kind); `radar.received` and the
/// slot window count accepted samples only; `gaps_not_listed` / `radar_gaps_not_listed`.
/// v3: the `multi_target` section (scans, truth scans, track lists per tracker: GOSPA, id
/// switches, latency); intake sources `scan`, `truth-scan`, `tracks` and the drop kind
/// `duplicate_id`.
/// v4: `estimators.NAME.latency_clock` (the latencies of an estimator on another host than the
/// radar are measured through CLOCK_REALTIME); wire v2 payloads (CLOCK_REALTIME and host ids).
pub const REPORT_FORMAT: &str = "ycoo-report-v5";

pub use crate::stats::finite;

/// The `"format"` field: always [`REPORT_FORMAT`]; reading any other value is an error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReportFormat;

impl Serialize for ReportFormat {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(REPORT_FORMAT)
    }
}

impl<'de> Deserialize<'de> for ReportFormat {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let given = String::deserialize(d)?;
        if given == REPORT_FORMAT {
            Ok(ReportFormat)
        } else {
            Err(serde::de::Error::custom(format!(
                "report format '{given}', this build reads '{REPORT_FORMAT}'"
            )))
        }
    }
}

impl JsonSchema for ReportFormat {
    fn schema_name() -> Cow<'static, str> {
        "ReportFormat".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        schemars::json_schema!({
            "description": "The report format; bumped whenever the report changes.",
            "type": "string",
            "const": REPORT_FORMAT,
        })
    }
}

/// report.json: everything the monitor judged of one run (`monitor/report.schema.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Report {
    /// Always [`REPORT_FORMAT`].
    pub format: ReportFormat,
    /// The run id.
    pub run_id: String,
    /// The scenario's name (from the emulator's status).
    pub scenario: String,
    /// Deadline for an estimate, counted from the radar publish time.
    pub deadline_us: f64,
    /// Estimators that must answer every radar seq from 0 on.
    pub expected_estimators: Vec<String>,
    /// Every radar sample has exactly one estimate from every expected (and every seen)
    /// estimator, and the emulator reported its end.
    pub complete: bool,
    /// The radar stream.
    pub radar: RadarReport,
    /// Every estimator, by name.
    pub estimators: BTreeMap<String, EstimatorReport>,
    /// Every process observed, by name: CPU and memory.
    pub processes: BTreeMap<String, ProcessReport>,
    /// Every core, by number: its busy share.
    pub cores: BTreeMap<String, CoreReport>,
    /// Logical estimator slots: completeness across processes, gaps, swap transients, radar
    /// faults (see [`crate::slots`]).
    #[serde(default)]
    pub slots: crate::slots::SlotsSection,
    /// Samples the monitor refused, per publisher and kind, and the bounds it applied (see
    /// [`crate::intake`]).
    pub intake: crate::intake::IntakeSection,
    /// Multi-target runs: scans, truth scans and every tracker's track lists (`null` in a
    /// single-target run; see [`crate::multi`]).
    pub multi_target: Option<crate::multi::MultiTargetSection>,
    /// The monitor's own resident set over the run, a point every few seconds (`--rss-every-s`;
    /// `null` without it), so a long run can show it flat after warm-up.
    #[serde(default)]
    pub memory: Option<crate::procstat::RssReport>,
}

/// The radar stream as the monitor saw it, and the emulator's pacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RadarReport {
    /// Samples the emulator published (from its final status), else those received: radar
    /// samples, or scans in a multi-target run (`kind`).
    pub samples: u64,
    /// What `samples` and `received` count.
    #[serde(default)]
    pub kind: SampleKind,
    /// Samples of `kind` the monitor itself received and accepted (distinct seqs; the refused
    /// ones are in `intake`).
    pub received: u64,
    /// Samples flagged as dropouts.
    pub dropouts: u64,
    /// The emulator's radar rate (`None` before its status arrived).
    pub rate_hz: Option<f64>,
    /// The emulator reported the end of its run.
    pub finished: bool,
    /// The emulator's wake-up lateness.
    pub wake_lateness_us: WakeLatenessUs,
    /// Ticks the emulator published later than the next deadline (from its final status; `None`
    /// before it, e.g. a monitor stopped while the emulator ran on).
    pub overruns: Option<u64>,
}

/// What the radar section counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum SampleKind {
    /// Single-target radar samples.
    #[default]
    RadarSample,
    /// Multi-target scans (a scene run publishes no radar samples).
    Scan,
}

impl SampleKind {
    /// The plural for the summary line.
    pub fn plural(self) -> &'static str {
        match self {
            SampleKind::RadarSample => "radar samples",
            SampleKind::Scan => "scans",
        }
    }
}

/// The emulator's wake-up lateness, from its final (FINISHED) status; each `None` before it (the
/// running status carries no lateness).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WakeLatenessUs {
    /// Median, us.
    pub p50: Option<f64>,
    /// 99th percentile, us.
    pub p99: Option<f64>,
    /// Largest, us.
    pub max: Option<f64>,
}

/// One statistic of the estimate-minus-truth errors ([`vehicle::StateError`]). A part is `None`
/// without paired estimates, or when that part's error was NaN or infinite for one of them
/// ([`EstimatorReport::non_finite_errors`] counts such estimates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ErrorReport {
    /// Position, m.
    pub pos_m: Option<f64>,
    /// X, m.
    pub x_m: Option<f64>,
    /// Y, m.
    pub y_m: Option<f64>,
    /// Heading, deg.
    pub psi_deg: Option<f64>,
    /// Speed, m/s.
    pub v_mps: Option<f64>,
}

impl ErrorReport {
    /// Nothing known.
    pub const NONE: ErrorReport = ErrorReport {
        pos_m: None,
        x_m: None,
        y_m: None,
        psi_deg: None,
        v_mps: None,
    };
}

/// One estimator (by name) in report.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EstimatorReport {
    /// Its algorithm's name (from the wire code).
    pub algo: String,
    /// Its algorithm's wire code.
    pub algo_code: u32,
    /// Its process id (the last estimate's).
    pub pid: u32,
    /// Distinct radar seqs answered.
    pub estimates: u64,
    /// Radar seqs of the estimator's window without an estimate (the window starts at seq 0 for
    /// an expected estimator, else at its first estimate, and ends at the last radar seq).
    pub missing: u64,
    /// Estimates of a seq already answered.
    pub duplicates: u64,
    /// Estimates that arrived after one with a higher seq.
    pub out_of_order: u64,
    /// Estimates the monitor received later than the deadline.
    pub late: u64,
    /// Estimates published later than the deadline.
    pub deadline_misses: u64,
    /// Estimates paired with truth (those in `rms`).
    pub paired: u64,
    /// Estimates whose truth never arrived (a CSV replay has no truth).
    pub unpaired: u64,
    /// Paired estimates with a NaN or infinite error part; those parts of `rms` and `max_err`
    /// are null.
    pub non_finite_errors: u64,
    /// Estimates flagged DIVERGED.
    pub diverged: u64,
    /// First seq answered.
    pub first_seq: Option<u64>,
    /// Last seq answered.
    pub last_seq: Option<u64>,
    /// Which clock the latencies were measured with.
    pub latency_clock: LatencyClock,
    /// Radar publish -> estimate publish.
    pub latency_us: LatencyUs,
    /// Radar publish -> monitor receipt.
    pub receipt_latency_us: LatencyUs,
    /// Radar publish -> estimator took the sample.
    pub wake_latency_us: LatencyUs,
    /// Thread CPU time of one step_to (one radar sample).
    pub compute_ns: PercentilesNs,
    /// Share of one core (`None` unless the process was observed twice).
    pub cpu_percent: Option<f64>,
    /// RMS errors over the paired estimates.
    pub rms: ErrorReport,
    /// Largest absolute errors over the paired estimates.
    pub max_err: ErrorReport,
}

/// The clock an estimator's latencies were measured with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum LatencyClock {
    /// The estimator and the radar are on one host: CLOCK_MONOTONIC, exact.
    Monotonic,
    /// The estimator is on another host than the radar (their host ids differ): CLOCK_REALTIME
    /// of both hosts, so the latency is only as good as their clock synchronisation (PTP or
    /// chrony; typically microseconds with PTP, a millisecond or less with chrony on a LAN).
    RealtimeCrossHost,
}

/// One process in report.json.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ProcessReport {
    /// Its process id.
    pub pid: u32,
    /// Share of one core (`None` unless the process was observed twice).
    pub cpu_percent: Option<f64>,
    /// Largest VmRSS observed, KiB.
    pub max_rss_kib: u64,
}

/// One core in report.json.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CoreReport {
    /// Busy share over the run, percent.
    pub busy_percent: f64,
}

/// Why a report file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a report of this format.
    #[error("{path} is not a monitor report ({REPORT_FORMAT}): {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// serde_json's error.
        source: serde_json::Error,
    },
}

impl Report {
    /// Reads a report.json (or a report-NNN.json segment) written by this monitor version.
    pub fn read(path: &Path) -> Result<Report, ReportError> {
        let text = std::fs::read_to_string(path).map_err(|source| ReportError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| ReportError::Parse {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The JSON Schema of [`Report`] (draft 2020-12), as committed in `monitor/report.schema.json`.
pub fn schema() -> Schema {
    schemars::schema_for!(Report)
}

/// [`schema`] as the committed file's text (pretty JSON and a final newline).
pub fn schema_json() -> String {
    format!("{:#}\n", schema().as_value())
}

fn f1(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.1}"))
}

fn g(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.3e}"))
}

fn ns(v: Option<u64>) -> String {
    v.map_or_else(|| "-".into(), |v| v.to_string())
}

impl Report {
    /// The human summary: radar line, one row per estimator, processes and cores.
    pub fn summary_table(&self) -> String {
        let mut s = self.radar_line();
        // A multi-target run without estimators has no estimator table.
        if !self.estimators.is_empty() || self.multi_target.is_none() {
            s.push_str(&self.estimator_table());
        }
        if let Some(m) = &self.multi_target {
            s.push_str(&m.summary_lines());
        }
        s.push_str(&self.processes_line());
        s.push_str(&self.cores_line());
        if self.intake.dropped > 0 {
            s.push_str(&self.dropped_line());
        }
        s
    }

    /// The summary's first line: the run, its radar stream, the emulator's wake-up lateness, the
    /// deadline and whether the run is complete.
    fn radar_line(&self) -> String {
        let r = &self.radar;
        let lateness = match r.overruns {
            Some(overruns) => format!(
                "emulator wake-up lateness p50 {} us p99 {} us max {} us, {overruns} overruns",
                f1(r.wake_lateness_us.p50),
                f1(r.wake_lateness_us.p99),
                f1(r.wake_lateness_us.max),
            ),
            None => "emulator wake-up lateness not known (no end status from it)".into(),
        };
        format!(
            "run {} scenario {}: {} {} at {} Hz ({} received by the monitor, {} dropouts), \
             {lateness}; deadline {} us; complete: {}\n",
            self.run_id,
            self.scenario,
            r.samples,
            r.kind.plural(),
            f1(r.rate_hz),
            r.received,
            r.dropouts,
            f1(Some(self.deadline_us)),
            if self.complete { "yes" } else { "NO" }
        )
    }

    /// The estimator table: its header, one row per estimator, then the legend ending in each
    /// estimator's receipt latency at the monitor.
    fn estimator_table(&self) -> String {
        let mut s = format!(
            "{:<14} {:<11} {:>7} {:>5} {:>4} {:>5} | {:>8} {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8} | {:>6} | {:>10} {:>10} {:>10}\n",
            "estimator", "algo", "est", "miss", "dup", "dlmis",
            "p50 us", "p90 us", "p99 us", "p99.9 us", "max us",
            "step p50", "step p99", "cpu %",
            "rms pos m", "rms psi deg", "rms v m/s"
        );
        for (name, e) in &self.estimators {
            let l = &e.latency_us;
            s.push_str(&format!(
                "{:<14} {:<11} {:>7} {:>5} {:>4} {:>5} | {:>8} {:>8} {:>8} {:>8} {:>8} | {:>6}ns {:>6}ns | {:>6} | {:>10} {:>10} {:>10}\n",
                name, e.algo, e.estimates, e.missing, e.duplicates, e.deadline_misses,
                f1(l.p50), f1(l.p90), f1(l.p99), f1(l.p999), f1(l.max),
                ns(e.compute_ns.p50), ns(e.compute_ns.p99), format_cpu_percent(e.cpu_percent),
                g(e.rms.pos_m), g(e.rms.psi_deg), g(e.rms.v_mps)
            ));
        }
        s.push_str(
            "latency = radar publish -> estimate publish (dlmis: over the deadline); step = thread \
             CPU time of one radar sample's step_to; cpu % = share of one core; rms = over every paired \
             estimate from the first sample (a filter's acquisition included); receipt at the monitor: ",
        );
        let receipts: Vec<String> = self
            .estimators
            .iter()
            .map(|(n, e)| {
                format!(
                    "{n} p50 {} / p99 {} us",
                    f1(e.receipt_latency_us.p50),
                    f1(e.receipt_latency_us.p99)
                )
            })
            .collect();
        s.push_str(&receipts.join(", "));
        s.push('\n');
        s
    }

    /// The line of the processes: each one's CPU share and largest resident set.
    fn processes_line(&self) -> String {
        let procs: Vec<String> = self
            .processes
            .iter()
            .map(|(n, p)| {
                format!(
                    "{n} {}% cpu {} MiB",
                    format_cpu_percent(p.cpu_percent),
                    f1(Some(p.max_rss_kib as f64 / 1024.0))
                )
            })
            .collect();
        format!("processes: {}\n", procs.join(", "))
    }

    /// The line of the cores: each one's busy share.
    fn cores_line(&self) -> String {
        let cores: Vec<String> = self
            .cores
            .iter()
            .map(|(c, b)| format!("cpu{c} {}% busy", f1(Some(b.busy_percent))))
            .collect();
        format!("cores: {}\n", cores.join(", "))
    }

    /// The line of the samples the intake dropped, by publisher and kind.
    fn dropped_line(&self) -> String {
        let by: Vec<String> = self
            .intake
            .publishers
            .iter()
            .filter(|(_, p)| !p.dropped.is_empty())
            .map(|(id, p)| {
                let kinds: Vec<String> =
                    p.dropped.iter().map(|(k, n)| format!("{k} {n}")).collect();
                let pid = p.node_pid.map_or_else(|| "?".into(), |v| v.to_string());
                format!("{} {id} (pid {pid}): {}", p.service, kinds.join(", "))
            })
            .collect();
        format!(
            "dropped {} samples: {}\n",
            self.intake.dropped,
            by.join("; ")
        )
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::sync::OnceLock;

    /// The committed schema file.
    fn committed_schema_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("report.schema.json")
    }

    fn validator() -> &'static jsonschema::Validator {
        static V: OnceLock<jsonschema::Validator> = OnceLock::new();
        V.get_or_init(|| {
            let path = committed_schema_path();
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e} (monitor --print-schema)", path.display()));
            let schema: serde_json::Value = serde_json::from_str(&text).expect("schema is JSON");
            jsonschema::validator_for(&schema).expect("schema compiles")
        })
    }

    /// Asserts that `r` as written validates against the committed schema and reads back equal.
    pub fn checked(r: &Report) {
        let text = serde_json::to_string_pretty(r).expect("report serialises");
        let value: serde_json::Value = serde_json::from_str(&text).expect("report is JSON");
        let errors: Vec<String> = validator()
            .iter_errors(&value)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "{errors:#?}\n{text}");
        let back: Report = serde_json::from_str(&text).expect("report reads back");
        assert_eq!(&back, r);
    }

    #[test]
    fn the_committed_schema_is_the_generated_one() {
        let path = committed_schema_path();
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == schema_json(),
            "{} is stale: regenerate it with `cargo run -p monitor -- --print-schema > {}`",
            path.display(),
            path.display()
        );
    }

    #[test]
    fn another_format_is_refused_by_serde_and_by_the_schema() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("report-000.json");
        let mut v = serde_json::json!({"format": "ycoo-report-v0"});
        assert!(!validator().is_valid(&v));
        std::fs::write(&path, v.to_string()).expect("write");
        let err = Report::read(&path)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("report-000.json") && err.contains("ycoo-report-v0"),
            "{err}"
        );
        v["format"] = REPORT_FORMAT.into();
        std::fs::write(&path, v.to_string()).expect("write");
        let err = Report::read(&path)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("missing field"), "{err}");
        assert!(matches!(
            Report::read(&dir.path().join("absent.json")),
            Err(ReportError::Read { .. })
        ));
    }
}
