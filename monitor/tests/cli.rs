//! The monitor binary on its own: a run that nobody feeds ends at `--timeout-s` with an incomplete
//! report (exit 4) that reads back and validates against the committed schema, its log lines
//! obey `RUST_LOG`, and `--print-schema` prints the committed schema.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::Path;
use std::process::{Command, Output};

use monitor::report::Report;

fn monitor() -> Command {
    Command::new(env!("CARGO_BIN_EXE_monitor"))
}

fn run_monitor(tag: &str, rust_log: &str, out: &Path) -> Output {
    let run_id = format!("moncli-{tag}-{}", std::process::id());
    monitor()
        .args(["--run-id", &run_id, "--quiet", "--timeout-s", "0.3"])
        .args(["--drain-ms", "10", "--expect-estimators", "a,b"])
        .arg("--out")
        .arg(out)
        .env("RUST_LOG", rust_log)
        .output()
        .expect("starting the monitor")
}

fn committed_schema() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("report.schema.json");
    let text = std::fs::read_to_string(&path).expect("monitor/report.schema.json");
    serde_json::from_str(&text).expect("the schema is JSON")
}

#[test]
fn log_lines_obey_rust_log_and_the_summary_does_not() {
    let dir = tempfile::tempdir().expect("tempdir");
    let quiet = run_monitor("q", "error", dir.path());
    assert_eq!(quiet.status.code(), Some(4), "{quiet:?}");
    let stderr = String::from_utf8_lossy(&quiet.stderr);
    assert!(!stderr.contains("listening"), "{stderr}");
    // The summary is the program's output, not a log line.
    assert!(String::from_utf8_lossy(&quiet.stdout).contains("complete: NO"));

    let loud = run_monitor("l", "info", dir.path());
    assert_eq!(loud.status.code(), Some(4), "{loud:?}");
    assert!(String::from_utf8_lossy(&loud.stderr).contains("listening"));
}

#[test]
fn the_report_of_an_empty_run_validates_and_reads_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = run_monitor("r", "warn", dir.path());
    assert_eq!(out.status.code(), Some(4), "{out:?}");
    let path = dir.path().join("report.json");
    let report = Report::read(&path).expect("report.json reads back");
    assert!(!report.complete);
    assert_eq!(report.estimators["a"].latency_us.p50, None);
    assert_eq!(report.radar.rate_hz, None);
    let value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("JSON");
    let validator = jsonschema::validator_for(&committed_schema()).expect("schema compiles");
    let errors: Vec<String> = validator
        .iter_errors(&value)
        .map(|e| e.to_string())
        .collect();
    assert!(errors.is_empty(), "{errors:?}");
    let csv = std::fs::read_to_string(dir.path().join("samples.csv")).expect("samples.csv");
    assert_eq!(csv.lines().count(), 1, "the header only");
}

#[test]
fn print_schema_prints_the_committed_schema_without_a_run_id() {
    let out = monitor().arg("--print-schema").output().expect("monitor");
    assert!(out.status.success(), "{out:?}");
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(printed, committed_schema());
    assert_eq!(monitor().output().expect("monitor").status.code(), Some(2));
}

#[test]
fn a_bad_flag_is_refused_before_the_out_directory_exists() {
    let dir = tempfile::tempdir().expect("temp dir");
    for (flag, value) in [
        ("--rss-every-s", "-1"),
        ("--histogram-max-us", "0"),
        ("--snapshot-every-s", "0"),
        ("--rate-hz", "0"),
    ] {
        let out = dir.path().join(flag.trim_start_matches('-'));
        let result = monitor()
            .args(["--run-id", &format!("moncli-bad-{}", std::process::id())])
            .arg(format!("{flag}={value}"))
            .arg("--out")
            .arg(&out)
            .output()
            .expect("starting the monitor");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{flag} {value}: {stderr}");
        assert!(stderr.contains(flag), "{flag} {value}: {stderr}");
        assert!(!out.exists(), "{flag} {value} created --out");
    }
}
