//! launch/run.sh end to end (without rebuilding; it execs `pipeline-launch`): a short run with
//! two estimators must exit 0 with a complete report, and leave none of its services behind.

use std::process::Command;

use pipeline_tests::{run_id, script_argv, services_of, RunCleanup};

#[test]
fn run_sh_runs_a_short_pipeline_and_reports_it_complete() {
    let out = tempfile::tempdir().unwrap();
    let run = run_id("runsh");
    let _clean = RunCleanup(run.clone());
    let result = Command::new("env")
        .args(script_argv("run.sh"))
        .args(["--duration", "1", "--run-id", run.as_str()])
        .args(["--estimators", "luenberger,copy=luenberger", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(
        result.status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(stdout.contains("complete: yes"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["radar"]["samples"], 1001);
    for name in ["luenberger", "copy"] {
        assert_eq!(report["estimators"][name]["estimates"], 1001, "{name}");
        assert_eq!(report["estimators"][name]["missing"], 0, "{name}");
    }
    // Both instances run the same algorithm on the same samples: identical errors.
    assert_eq!(
        report["estimators"]["luenberger"]["rms"],
        report["estimators"]["copy"]["rms"]
    );
    // run.sh's outputs: the monitor's three files, the emulator's summary, one log per process.
    for file in [
        "samples.csv",
        "summary.txt",
        "emulator.json",
        "monitor.log",
        "emulator.log",
        "estimator-luenberger.log",
        "estimator-copy.log",
    ] {
        assert!(out.path().join(file).exists(), "{file} missing");
    }
    assert!(services_of(&run).is_empty());
}

/// `--tui` needs a terminal on stdout: run.sh refuses the flag itself, and pipeline-launch a
/// pipeline file's `[monitor] tui = true` (run.sh does not read the file), both with exit 2,
/// before anything of the run is created or started.
#[test]
fn tui_without_a_terminal_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("tui.toml");
    std::fs::write(
        &config,
        "[source]\nscenario = \"lane_change\"\nduration_s = 1\n[monitor]\ntui = true\n",
    )
    .unwrap();
    let run = run_id("runshtui");
    let _clean = RunCleanup(run.clone());
    let out = dir.path().join("out");
    for (args, who) in [
        (vec!["--tui".to_string()], "run.sh:"),
        (
            vec!["--config".to_string(), config.display().to_string()],
            "pipeline-launch:",
        ),
    ] {
        // stdout is a pipe here, never a terminal.
        let result = Command::new("env")
            .args(script_argv("run.sh"))
            .args(&args)
            .args(["--run-id", run.as_str(), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(who), "{args:?}: {stderr}");
        assert!(
            stderr.contains("--tui needs a terminal on stdout"),
            "{args:?}: {stderr}"
        );
        assert!(!out.exists(), "{args:?}: {} was created", out.display());
        assert!(services_of(&run).is_empty());
    }
}
