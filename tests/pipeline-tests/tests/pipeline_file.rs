//! `launch/run.sh --config FILE.toml` end to end (without rebuilding; run.sh execs
//! `pipeline-launch`, which reads the file): every example of `launch/pipelines/` runs for 1 s
//! (a `--duration` override on the command line) to a complete report; command-line flags
//! override the file; a bad file exits 2 with its error located and creates no out directory.
//! Each run has its own run id and out directory; `RunCleanup` removes the run's iceoryx2
//! resources even when a test fails.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pipeline_tests::{run_id, script_argv, services_of, workspace, RunCleanup};

/// Every `*.toml` of `launch/pipelines/`, sorted.
fn examples() -> Vec<PathBuf> {
    let dir = workspace().join("launch/pipelines");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// `run.sh --config FILE ARGS...`.
fn run_sh(file: &Path, args: &[&str]) -> Output {
    Command::new("env")
        .args(script_argv("run.sh"))
        .arg("--config")
        .arg(file)
        .args(args)
        .output()
        .expect("running run.sh")
}

fn report(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("report.json")).expect("report.json written");
    serde_json::from_str(&text).expect("report.json is JSON")
}

#[test]
fn every_example_pipeline_runs_to_a_complete_report() {
    let files = examples();
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            f.file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    for want in ["paper", "realistic-radar", "highway"] {
        assert!(
            names.iter().any(|n| n == want),
            "{want}.toml missing: {names:?}"
        );
    }
    for (i, file) in files.iter().enumerate() {
        let out = tempfile::tempdir().expect("temp dir");
        let run = run_id(&format!("pf{i}"));
        let _clean = RunCleanup(run.clone());
        let result = run_sh(
            file,
            &[
                "--duration",
                "1",
                "--run-id",
                run.as_str(),
                "--out",
                &out.path().display().to_string(),
            ],
        );
        let stdout = String::from_utf8_lossy(&result.stdout);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(
            result.status.code(),
            Some(0),
            "{}:\nstdout:\n{stdout}\nstderr:\n{stderr}",
            file.display()
        );
        assert!(
            stdout.contains("complete: yes"),
            "{}: {stdout}",
            file.display()
        );
        let r = report(out.path());
        assert_eq!(r["complete"], true, "{}: {r}", file.display());
        assert!(
            r["radar"]["samples"].as_u64().is_some_and(|n| n > 0),
            "{}: {r}",
            file.display()
        );
        assert!(out.path().join("emulator.json").is_file());
        assert!(services_of(&run).is_empty(), "{}", file.display());
    }
}

#[test]
fn command_line_flags_override_the_file() {
    let out = tempfile::tempdir().expect("temp dir");
    let run = run_id("pfover");
    let _clean = RunCleanup(run.clone());
    let paper = workspace().join("launch/pipelines/paper.toml");
    // The file runs ycoo + luenberger at 1 kHz for 10 s; the flags make it one EKF at 200 Hz
    // for 0.5 s.
    let result = run_sh(
        &paper,
        &[
            "--estimators",
            "e=ekf",
            "--rate-hz",
            "200",
            "--duration",
            "0.5",
            "--run-id",
            run.as_str(),
            "--out",
            &out.path().display().to_string(),
        ],
    );
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(0), "{stderr}");
    let r = report(out.path());
    assert_eq!(r["radar"]["samples"], 101, "{r}");
    let names: Vec<&String> = r["estimators"]
        .as_object()
        .expect("estimators")
        .keys()
        .collect();
    assert_eq!(names, ["e"], "{r}");
    assert!(services_of(&run).is_empty());
}

/// A flag the file turns on is turned off from the command line (`--no-tui`, `--no-foxglove`,
/// `--pin`): without a terminal the file's `tui = true` is refused (exit 2, nothing started), and
/// with `--no-tui` after it the same file runs to a complete report.
#[test]
fn the_command_line_turns_off_what_the_file_turns_on() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = run_id("pfoff");
    let _clean = RunCleanup(run.clone());
    let file = dir.path().join("dashboard.toml");
    std::fs::write(
        &file,
        "[source]\nscenario = \"lane_change\"\nduration_s = 0.5\n\n[radar]\nrate_hz = 200.0\n\n\
         [[estimator]]\nname = \"e\"\nalgo = \"ekf\"\n\n[scheduling]\npin = false\n\n\
         [monitor]\ntui = true\n\n[outputs]\nfoxglove = true\nfoxglove_port = 18765\n",
    )
    .expect("write the file");
    let out = dir.path().join("out");
    let common = ["--run-id", run.as_str()];
    let refused = run_sh(
        &file,
        &[&common[..], &["--out", &out.display().to_string()]].concat(),
    );
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--tui needs a terminal"), "{stderr}");
    assert!(!out.exists(), "nothing created when refused");
    let ran = run_sh(
        &file,
        &[
            &common[..],
            &[
                "--out",
                &out.display().to_string(),
                "--no-tui",
                "--no-foxglove",
                "--pin",
            ],
        ]
        .concat(),
    );
    let stderr = String::from_utf8_lossy(&ran.stderr);
    assert_eq!(ran.status.code(), Some(0), "{stderr}");
    let r = report(&out);
    assert_eq!(r["radar"]["samples"], 101, "{r}");
    assert_eq!(r["estimators"]["e"]["missing"], 0, "{r}");
    assert!(
        !out.join("recorder.log").exists(),
        "--no-foxglove: no recorder started"
    );
    assert!(services_of(&run).is_empty());
}

#[test]
fn a_bad_file_exits_2_located_and_creates_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = run_id("pfbad");
    let _clean = RunCleanup(run.clone());
    let out = dir.path().join("out");
    let file_out = dir.path().join("file-out");
    for (text, line, key) in [
        (
            "[source]\nscenario = \"lane_change\"\n\n[radar]\nrate_hz = 0\n",
            5,
            "radar.rate_hz",
        ),
        (
            "[source]\nscenario = \"lane_change\"\n[[estimator]]\nalgo = \"kalman\"\n",
            4,
            "estimator[0].algo",
        ),
        ("[source]\nscenario = \"lane_change\"\nspeed = 3\n", 3, "source.speed"),
        (
            "[source]\nscenario = \"lane_change\"\n[outputs]\nout_dir = \"file-out\"\nfoxglove = true\nfoxglove_port = 0\n",
            6,
            "outputs.foxglove_port",
        ),
    ] {
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, text).expect("bad file");
        // Through run.sh (its default out directory must not appear either) ...
        let result = run_sh(&file, &["--run-id", run.as_str()]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{text}\n{stderr}");
        let located = format!("{}:{line}:", file.display());
        assert!(
            stderr.contains(&located) && stderr.contains(&format!(": {key}: ")),
            "{text}\nwant {located} .. {key}:\n{stderr}"
        );
        let default_out = workspace().join("out/pipeline").join(run.as_str());
        assert!(!default_out.exists(), "{} created", default_out.display());
        // ... and with an explicit --out.
        let result = run_sh(
            &file,
            &["--run-id", run.as_str(), "--out", &out.display().to_string()],
        );
        assert_eq!(result.status.code(), Some(2));
        assert!(!out.exists(), "{} created", out.display());
        assert!(!file_out.exists(), "{} created", file_out.display());
    }
    assert!(services_of(&run).is_empty());
}
