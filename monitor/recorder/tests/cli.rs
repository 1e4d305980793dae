//! The recorder's command line without a pipeline: bad input exits 2 before anything is created,
//! and a recording stopped by SIGTERM on a run with no publisher is still a whole MCAP file (the
//! launcher's guard removes the run's iceoryx2 resources even when the test fails).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::process::Command;

use pipeline_ops::launcher::{Pipeline, PipelineSpec};
use pipeline_tests::{Signal, LONG};

fn recorder(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args(args)
        .output()
        .expect("running the recorder")
}

#[test]
fn bad_input_exits_2_and_creates_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("x.mcap");
    let f = file.display().to_string();
    let cases: [&[&str]; 8] = [
        &["--run-id", "bad/id", "--output", &f],
        &["--run-id", "ok"],
        &["--run-id", "ok", "--output", &f, "--duration-s", "0"],
        &["--run-id", "ok", "--output", &f, "--queue-len", "0"],
        &["--run-id", "ok", "--output", &f, "--poll-us", "5"],
        // A field of view of two points, of an odd count, with a NaN.
        &["--run-id", "ok", "--output", &f, "--radar-fov", "0,0,1,1"],
        &["--run-id", "ok", "--output", &f, "--radar-fov", "0,0,1,1,2"],
        &[
            "--run-id",
            "ok",
            "--output",
            &f,
            "--radar-fov",
            "0,0,1,1,NaN,2",
        ],
    ];
    for args in cases {
        let out = recorder(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("recorder: error:"), "{err}");
        if args.contains(&"--radar-fov") {
            assert!(err.contains("--radar-fov"), "{err}");
        }
    }
    // An output that is a directory is the caller's mistake too.
    let out = recorder(&[
        "--run-id",
        "ok",
        "--output",
        &dir.path().display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 0);
}

#[test]
fn sigterm_ends_a_recording_with_a_whole_file() {
    // The launcher's guard only (no pipeline binaries are needed: nothing to build).
    let out = tempfile::tempdir().expect("temp dir");
    let spec = PipelineSpec::new(
        pipeline_tests::run_id("recterm"),
        out.path(),
        pipeline_tests::bin_dir(),
    );
    let mut p = Pipeline::new(spec).expect("the run's guard");
    let run = p.run_id().clone();
    let file = p.out_dir().join("idle.mcap");
    let args: Vec<String> = [
        "--run-id",
        run.as_str(),
        "--output",
        &file.display().to_string(),
    ]
    .map(String::from)
    .to_vec();
    p.spawn("recorder", env!("CARGO_BIN_EXE_recorder"), &args)
        .expect("recorder");
    common::wait_for(
        "the subscription",
        LONG,
        || p.log("recorder"),
        |l| l.contains("subscribed").then_some(()),
    );
    assert!(!file.exists());
    p.signal("recorder", Signal::Term).expect("recorder");
    let status = p.wait("recorder", LONG).expect("the recorder ends");
    assert!(status.success(), "{status:?}\n{}", p.log("recorder"));
    assert!(recorder::read_radar_mcap(&file)
        .expect("a whole file")
        .is_empty());
    let meta = recorder::read_recorder_metadata(&file).expect("metadata");
    assert_eq!(meta["run_id"], run.as_str());
    assert_eq!(meta["received.radar"], "0");
    // The layout beside it: an idle run has no channel with messages, so no panel.
    let layout: serde_json::Value = serde_json::from_slice(
        &std::fs::read(p.out_dir().join("idle.layout.json")).expect("the layout beside it"),
    )
    .expect("JSON");
    assert_eq!(layout["configById"], serde_json::json!({}), "{layout}");
}

#[test]
fn a_missing_python_module_skips_its_check_instead_of_failing() {
    assert!(common::python_with("ycoo_no_such_module", "the self-check").is_none());
    assert_eq!(
        common::live_port("x live view on ws://127.0.0.1:8765 (Foxglove"),
        Some(8765)
    );
    assert_eq!(common::live_port("no port here"), None);
}
