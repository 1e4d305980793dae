//! Determinism of a recording: the same recording fed to the same estimator live through the
//! pipeline and offline gives bit-identical estimates.
//!
//! 1. A short run (`lane_change`, paper noise, 1 s at 1 kHz) with `ekf` and `ycoo-robust` is
//!    recorded with the recorder (`run.mcap`).
//! 2. `sensor-emulator --replay run.mcap --as-fast-as-possible` feeds it to fresh `estimator-run`
//!    processes of the same algorithms and settings, recorded again (`replay.mcap`); the monitor
//!    of that run sees every sample answered and computes errors (the truth is replayed too).
//! 3. `estimator replay --input run.mcap` runs each algorithm offline over the same file.
//!
//! For every seq, the f64 bits of t, x, y, v, psi, delta_f, accel, w1..w3 (and the status bits)
//! of the replayed live estimates (read back with `recorder-export`, which writes each float in
//! its shortest round-trip form) equal the offline ones, and so do those of the original live run:
//! the recording keeps every bit it was sent. A second test replays at the recorded pace and finds
//! the original run's errors again. Own run ids; the launcher's guard stops every process and
//! removes the run's iceoryx2 resources (`/dev/shm/iox2_*`, `/tmp/iceoryx2`) even when a test
//! fails. Nothing about timing is asserted.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use estimator_core::estimate::Algo;
use pipeline_ops::launcher::{RecorderSpec, RECORDER};
use pipeline_tests::{bin, services_of, TestRun};

/// The estimators compared, with the same start-up live and offline (acquisition over 0.1 s, the
/// offline default).
const ALGOS: [(&str, Algo); 2] = [("ekf", Algo::Ekf), ("ycoo-robust", Algo::YcooRobust)];
const ESTIMATOR_ARGS: [&str; 2] = ["--acquire", "0.1"];
/// The compared columns of `estimator replay`'s output (recorder-export adds `seq` in front).
const COLUMNS: [&str; 11] = [
    "t", "x", "y", "v", "psi", "delta_f", "accel", "w1", "w2", "w3", "status",
];

/// The offline `estimator` binary (built with the pipeline binaries by `binaries()`).
fn estimator_cli() -> PathBuf {
    bin("estimator")
}

/// Runs `program args` and panics with its stderr unless it succeeds.
fn run_ok(program: &Path, args: &[&str]) {
    let out = Command::new(program)
        .args(args)
        .output()
        .expect("running a tool");
    assert!(
        out.status.success(),
        "{} {args:?}: {}",
        program.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// One parsed CSV: its header and rows of fields.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("csv written");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// The bits of each compared column of each row, keyed by seq. `seqs`: the seq of each row
/// (offline output has none: its rows follow the recording's radar samples).
fn bits_by_seq(path: &Path, seqs: Option<&[u64]>) -> BTreeMap<u64, Vec<u64>> {
    let (header, rows) = read_csv(path);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{}: no column {name}", path.display()))
    };
    let idx: Vec<usize> = COLUMNS.iter().map(|c| col(c)).collect();
    let seq_col = header.iter().position(|h| h == "seq");
    let mut out = BTreeMap::new();
    for (i, row) in rows.iter().enumerate() {
        let seq = match (seq_col, seqs) {
            (Some(c), _) => row[c].parse::<u64>().expect("seq"),
            (None, Some(s)) => s[i],
            (None, None) => panic!("no seq for {}", path.display()),
        };
        let bits = idx
            .iter()
            .map(|&c| row[c].parse::<f64>().expect("a float").to_bits())
            .collect();
        assert!(out.insert(seq, bits).is_none(), "seq {seq} twice");
    }
    out
}

/// The live estimates of `name` in a recording, by seq (bits).
fn live_bits(file: &Path, name: &str, scratch: &Path) -> BTreeMap<u64, Vec<u64>> {
    let csv = scratch.join(format!(
        "{}-{name}.csv",
        file.file_stem().unwrap().to_string_lossy()
    ));
    run_ok(
        &bin("recorder-export"),
        &[
            "--input",
            &file.display().to_string(),
            "--estimates",
            name,
            "--output",
            &csv.display().to_string(),
        ],
    );
    bits_by_seq(&csv, None)
}

/// The seq of every `/radar` message of a recording, in publish order.
fn radar_seqs(file: &Path, scratch: &Path) -> Vec<u64> {
    let csv = scratch.join("radar.csv");
    run_ok(
        &bin("recorder-export"),
        &[
            "--input",
            &file.display().to_string(),
            "--radar",
            "--output",
            &csv.display().to_string(),
        ],
    );
    let (_, rows) = read_csv(&csv);
    rows.iter().map(|r| r[0].parse().expect("seq")).collect()
}

/// Asserts `a` and `b` hold the same seqs with the same bits; names the first difference.
fn assert_bit_identical(what: &str, a: &BTreeMap<u64, Vec<u64>>, b: &BTreeMap<u64, Vec<u64>>) {
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "{what}: the seqs differ"
    );
    for (seq, bits) in a {
        let other = &b[seq];
        for (k, col) in COLUMNS.iter().enumerate() {
            assert_eq!(
                bits[k],
                other[k],
                "{what}: seq {seq} column {col}: {} vs {}",
                f64::from_bits(bits[k]),
                f64::from_bits(other[k])
            );
        }
    }
}

/// A run of `ALGOS` with the recorder writing `file`; returns the monitor's report.
fn recorded_run(tag: &str, emulator: &[&str], file: &Path) -> serde_json::Value {
    let mut t = TestRun::new(tag);
    for (name, algo) in ALGOS {
        t.estimator(name, algo);
    }
    t.estimator_args(&ESTIMATOR_ARGS);
    t.emulator(emulator);
    t.spec.recorder = Some(RecorderSpec {
        output: Some(file.to_path_buf()),
        args: ["--poll-us", "500"].map(String::from).to_vec(),
        ..RecorderSpec::default()
    });
    let run = t.spec.run_id.clone();
    let mut p = t.start();
    let outcome = p.finish_ok();
    assert!(
        outcome.recorder.is_some_and(|s| s.success()),
        "recorder: {:?}\n{}",
        outcome.recorder,
        p.log(RECORDER)
    );
    let printed = std::fs::read_to_string(p.out_dir().join(format!("{RECORDER}.stdout")))
        .expect("recorder stdout");
    assert!(printed.contains("(missing seqs 0)"), "{printed}");
    assert!(
        printed.contains("dropped (writer queue full): 0 "),
        "{printed}"
    );
    let report = p.report();
    let emulator_json =
        std::fs::read_to_string(p.out_dir().join("emulator.json")).expect("emulator summary");
    let mut report = report;
    report["emulator_summary"] = serde_json::from_str(&emulator_json).expect("summary JSON");
    drop(p);
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
    report
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

#[test]
fn live_and_offline_estimates_of_one_recording_are_bit_identical() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let original = scratch.path().join("run.mcap");
    let replayed = scratch.path().join("replay.mcap");
    let first = recorded_run(
        "rpl-rec",
        &[
            "--scenario",
            "lane_change",
            "--duration",
            "1",
            "--noise",
            "paper",
            "--seed",
            "11",
        ],
        &original,
    );
    assert_eq!(u(&first["radar"]["samples"]), 1001);
    let seqs = radar_seqs(&original, scratch.path());
    assert_eq!(seqs, (0..1001).collect::<Vec<u64>>());

    let file = original.display().to_string();
    let second = recorded_run(
        "rpl-afap",
        &["--replay", &file, "--as-fast-as-possible"],
        &replayed,
    );
    let summary = &second["emulator_summary"];
    assert_eq!(summary["as_fast_as_possible"], true, "{summary}");
    assert_eq!(u(&summary["answers_per_sample"]), ALGOS.len() as u64);
    assert_eq!(u(&summary["samples"]), 1001, "{summary}");
    assert_eq!(u(&summary["truth_samples"]), 1001, "{summary}");
    assert_eq!(second["complete"], true);
    assert_eq!(second["scenario"], "lane_change", "the recorded name");
    assert_eq!(radar_seqs(&replayed, scratch.path()), seqs);

    let estimator = estimator_cli();
    for (name, algo) in ALGOS {
        let e = &second["estimators"][name];
        assert_eq!(u(&e["estimates"]), 1001, "{name}: {e}");
        // The monitor had the replayed truth: it computed errors.
        assert!(
            e["rms"]["pos_m"].as_f64().is_some_and(f64::is_finite),
            "{e}"
        );

        let offline_csv = scratch.path().join(format!("offline-{name}.csv"));
        run_ok(
            &estimator,
            &[
                "replay",
                "--algo",
                algo.name(),
                "--input",
                &file,
                "--output",
                &offline_csv.display().to_string(),
            ],
        );
        let offline = bits_by_seq(&offline_csv, Some(&seqs));
        let live_replayed = live_bits(&replayed, name, scratch.path());
        let live_original = live_bits(&original, name, scratch.path());
        assert_eq!(offline.len(), 1001, "{name}: every seq offline");
        assert_bit_identical(
            &format!("{name}: replayed live vs offline"),
            &live_replayed,
            &offline,
        );
        assert_bit_identical(
            &format!("{name}: original live vs offline"),
            &live_original,
            &offline,
        );
    }
}

#[test]
fn a_replay_at_the_recorded_pace_finds_the_recorded_errors_again() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let original = scratch.path().join("paced.mcap");
    let replayed = scratch.path().join("paced-replay.mcap");
    let first = recorded_run(
        "rpl-pace0",
        &[
            "--scenario",
            "lane_change",
            "--duration",
            "0.5",
            "--noise",
            "paper",
            "--seed",
            "12",
        ],
        &original,
    );
    let file = original.display().to_string();
    let second = recorded_run("rpl-pace1", &["--replay", &file], &replayed);
    let summary = &second["emulator_summary"];
    assert_eq!(summary["as_fast_as_possible"], false, "{summary}");
    assert_eq!(u(&summary["samples"]), 501, "{summary}");
    assert_eq!(second["complete"], true);
    assert_eq!(
        second["radar"]["rate_hz"], first["radar"]["rate_hz"],
        "the recorded rate"
    );
    for (name, _) in ALGOS {
        let (a, b) = (&first["estimators"][name], &second["estimators"][name]);
        assert_eq!(u(&b["estimates"]), 501, "{name}: {b}");
        assert_eq!(a["rms"], b["rms"], "{name}: same estimates, same truth");
        assert_eq!(a["max_err"], b["max_err"], "{name}");
    }
}

#[test]
fn a_bad_recording_exits_2_naming_the_file_and_publishes_nothing() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let not_mcap = scratch.path().join("not-a-recording.mcap");
    std::fs::write(&not_mcap, b"\x89MCAP0\r\n\x01garbage").expect("write");
    let run = pipeline_tests::run_id("rpl-bad");
    let _clean = pipeline_tests::RunCleanup(run.clone());
    for args in [
        vec!["--replay", not_mcap.to_str().expect("utf-8")],
        vec![
            "--replay",
            not_mcap.to_str().expect("utf-8"),
            "--as-fast-as-possible",
        ],
    ] {
        let out = Command::new(bin("sensor-emulator"))
            .args(["--run-id", run.as_str()])
            .args(&args)
            .output()
            .expect("running the emulator");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("not-a-recording.mcap"), "{err}");
        assert!(
            services_of(&run).is_empty(),
            "opened {:?}",
            services_of(&run)
        );
    }
    let out = Command::new(estimator_cli())
        .args(["replay", "--algo", "ekf", "--input"])
        .arg(&not_mcap)
        .arg("--output")
        .arg(scratch.path().join("est.csv"))
        .output()
        .expect("running estimator replay");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not-a-recording.mcap"), "{err}");
    assert!(!scratch.path().join("est.csv").exists());
}
