//! Recording through the launcher (`PipelineSpec::recorder`, what `run.sh --record` asks for):
//! a short run with two estimators and the recorder started before the emulator and counted as
//! a radar subscriber; the MCAP file must exist whole at the end and hold one `/radar` message
//! per radar sample and one `/estimate/<name>` message per sample per estimator (read back with
//! the recorder crate's readers). Then the same through `pipeline-launch --record`, whose summary
//! names the file and which draws it as `plot.png` in the run's output directory. Own run ids;
//! the launcher's guard (or `RunCleanup`) removes the run's iceoryx2 resources even when a test
//! fails. Nothing about timing is asserted.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::process::Command;

use estimator_core::estimate::Algo;
use pipeline_ops::launcher::{read_recording, RecorderSpec, RECORDER};
use pipeline_tests::{bin, binaries, run_id, services_of, RunCleanup, TestRun};

/// Every seq of `0..n` exactly once, in order.
fn all(n: u64) -> Vec<u64> {
    (0..n).collect()
}

#[test]
fn a_recorded_run_holds_one_message_per_sample_and_estimator() {
    let mut t = TestRun::new("record");
    t.estimator("ycoo", Algo::Ycoo);
    t.estimator("luen", Algo::Luenberger);
    t.estimator_args(&["--scenario", "lane_change"]);
    t.emulator(&[
        "--scenario",
        "lane_change",
        "--duration",
        "1",
        "--noise",
        "paper",
        "--seed",
        "3",
    ]);
    let file = t.out_dir().join("run.mcap");
    t.spec.recorder = Some(RecorderSpec {
        output: Some(file.clone()),
        ..RecorderSpec::default()
    });
    // Estimators + monitor + recorder.
    assert_eq!(t.spec.radar_subscribers(), 4);
    let run = t.spec.run_id.clone();
    let out = t.out_dir().to_path_buf();
    let mut p = t.start();
    let outcome = p.finish_ok();
    assert!(
        outcome.recorder.is_some_and(|s| s.success()),
        "recorder: {:?}\n{}",
        outcome.recorder,
        p.log(RECORDER)
    );
    assert!(!outcome.recorder_stopped, "it ends by itself");
    let samples = p.report()["radar"]["samples"]
        .as_u64()
        .expect("radar samples");
    assert_eq!(samples, 1001, "1 s at 1 kHz from t = 0");

    assert!(file.is_file(), "{} missing", file.display());
    let partial: Vec<String> = std::fs::read_dir(&out)
        .expect("out dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "run.mcap" && n.contains("mcap"))
        .collect();
    assert!(partial.is_empty(), "left beside the recording: {partial:?}");
    assert!(out.join("recorder.log").is_file());

    let rec = read_recording(&file).expect("the recording reads back");
    assert_eq!(
        rec.radar_seqs,
        all(samples),
        "one /radar message per sample"
    );
    assert_eq!(
        rec.estimate_seqs
            .keys()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        ["luen", "ycoo"]
    );
    for (name, seqs) in &rec.estimate_seqs {
        let mut seqs = seqs.clone();
        seqs.sort_unstable();
        assert_eq!(seqs, all(samples), "/estimate/{name}: one per sample");
    }
    drop(p);
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}

#[test]
fn pipeline_launch_record_names_the_file_in_its_summary() {
    let out = tempfile::tempdir().expect("temp dir");
    let run = run_id("recpl");
    let _clean = RunCleanup(run.clone());
    let file = out.path().join("cli.mcap");
    let result = Command::new(bin("pipeline-launch"))
        .args(["--run-id", run.as_str(), "--duration", "0.5"])
        .args(["--estimators", "luenberger", "--no-pin", "--bin-dir"])
        .arg(binaries())
        .arg("--out")
        .arg(out.path().join("run"))
        .arg("--record")
        .arg(&file)
        .output()
        .expect("running pipeline-launch");
    let stdout = String::from_utf8_lossy(&result.stdout);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(
        result.status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(stdout.contains("complete: yes"), "{stdout}");
    let line = format!("recording: {} (", file.display());
    assert!(stdout.contains(&line), "{stdout}");
    assert!(stdout.contains("/radar 501, /estimate/* 501"), "{stdout}");
    let rec = read_recording(&file).expect("the recording reads back");
    assert_eq!(rec.radar_seqs, all(501));
    assert_eq!(rec.estimate_seqs["luenberger"].len(), 501);
    assert!(out.path().join("run/recorder.log").is_file());
    // The figure of the recording, in the run's output directory.
    let png = out.path().join("run/plot.png");
    assert!(
        stdout.contains(&format!("plot: {}", png.display())),
        "{stdout}"
    );
    let bytes = std::fs::read(&png).expect("plot.png");
    assert!(bytes.starts_with(b"\x89PNG"), "plot.png is a PNG");
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}

#[test]
fn a_bad_record_path_is_refused_before_anything_starts() {
    let out = tempfile::tempdir().expect("temp dir");
    let run = run_id("recbad");
    let _clean = RunCleanup(run.clone());
    let run_out = out.path().join("run");
    for bad in [
        out.path().join("no/such/dir/x.mcap"),
        out.path().to_path_buf(),
        std::path::PathBuf::from("-"),
    ] {
        let result = Command::new(bin("pipeline-launch"))
            .args(["--run-id", run.as_str(), "--bin-dir"])
            .arg(binaries())
            .arg("--out")
            .arg(&run_out)
            .arg("--record")
            .arg(&bad)
            .output()
            .expect("running pipeline-launch");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{}: {stderr}", bad.display());
        assert!(stderr.contains("--record"), "{stderr}");
        assert!(!run_out.exists(), "the out directory was created");
    }
}

#[test]
fn run_sh_checks_the_recording_flags_before_anything_starts() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let missing_dir = dir.path().join("no/x.mcap").display().to_string();
    // Each bad list and the flag its message must name (the launcher's checks: run.sh hands
    // every flag to pipeline-launch).
    let cases: [(&[&str], &str); 7] = [
        (&["--record"], "--record"),
        (&["--record", "--foxglove"], "--record"),
        (&["--record", &missing_dir], "--record"),
        (&["--foxglove", "--foxglove-port", "0"], "--foxglove-port"),
        (
            &["--foxglove", "--foxglove-port", "65536"],
            "--foxglove-port",
        ),
        (&["--foxglove-port", "8765"], "--foxglove-port"),
        (
            &["--config", "/no/such/pipeline.toml"],
            "/no/such/pipeline.toml",
        ),
    ];
    for (args, named) in cases {
        let result = Command::new("env")
            .args(pipeline_tests::script_argv("run.sh"))
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("running run.sh");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(named),
            "{args:?} must name {named}: {stderr}"
        );
        assert!(!out.exists(), "{args:?} created the out directory");
    }
}
