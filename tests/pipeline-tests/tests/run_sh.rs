//! launch/run.sh end to end (without rebuilding; it execs `pipeline-launch`): a short run with
//! two estimators must exit 0 with a complete report, and leave none of its services behind.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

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

/// `--tui` needs a terminal on stdout: pipeline-launch (run.sh hands it every flag) refuses the
/// flag and a pipeline file's `[monitor] tui = true`, both with exit 2, before anything of the
/// run is created or started.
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
        (vec!["--tui".to_string()], "pipeline-launch:"),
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

/// A scenario or measurement CSV that cannot be read is bad input (exit 2), found before
/// anything starts: the error names the file, the line and the field (or column), no process
/// is started (no "failed" line, no report), and no out directory is created, neither the
/// default out/pipeline/<run-id> nor --out; a pipeline file naming such a CSV fails the same
/// way, located at its `source.csv` key.
#[test]
fn a_bad_scenario_or_csv_exits_2_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bad.json");
    std::fs::write(
        &scenario,
        "{\"format\": \"scenarios-v1\",\n \"scenarios\": {\"s\": {\"duration\": 2.0, \"model\": \"kinematic\",\n   \"init\": {\"X\": 0, \"Y\": 0, \"V\": 10, \"psi_deg\": 0}, \"a\": {\"interp\": \"zoh\", \"knots\": [[0, 0.0]]},\n   \"delta_deg\": {\"interp\": \"zoh\", \"knots\": [[0, \"x\"]]}}}}\n",
    )
    .unwrap();
    let csv = dir.path().join("bad.csv");
    std::fs::write(&csv, "t,x_meas,y_meas\n0,1,2\n0.001,oops,2\n").unwrap();
    let config = dir.path().join("bad-csv.toml");
    std::fs::write(
        &config,
        format!(
            "[source]\ncsv = \"{}\"\ninit = [0, 0, 10, 0]\n",
            csv.display()
        ),
    )
    .unwrap();
    let run = run_id("runshbad");
    let _clean = RunCleanup(run.clone());
    let default_out = pipeline_tests::workspace()
        .join("out/pipeline")
        .join(run.as_str());
    let out = dir.path().join("out");
    let scenario_arg = scenario.display().to_string();
    let csv_arg = csv.display().to_string();
    let config_arg = config.display().to_string();
    let cases: [(Vec<&str>, Option<&std::path::Path>, String); 4] = [
        (
            vec!["--scenario", &scenario_arg],
            None,
            format!("{scenario_arg}:4:"),
        ),
        (
            vec!["--scenario", &scenario_arg],
            Some(&out),
            "field `scenarios.s.delta_deg.knots[0][1]`".into(),
        ),
        (
            vec!["--csv", &csv_arg, "--init", "0,0,10,0"],
            Some(&out),
            format!("{csv_arg}:3: column `x_meas`"),
        ),
        (
            vec!["--config", &config_arg],
            None,
            format!("{config_arg}:2:"),
        ),
    ];
    for (args, out_flag, wanted) in cases {
        let mut cmd = Command::new("env");
        cmd.args(script_argv("run.sh")).args(&args).args([
            "--duration",
            "1",
            "--run-id",
            run.as_str(),
        ]);
        if let Some(o) = out_flag {
            cmd.arg("--out").arg(o);
        }
        let result = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("pipeline-launch:"), "{args:?}: {stderr}");
        assert!(
            stderr.contains(&wanted),
            "{args:?}: wanted {wanted}: {stderr}"
        );
        assert!(!stderr.contains("failed"), "{args:?}: {stderr}");
        assert!(!stderr.contains("report.json"), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?}: {} was created", out.display());
        assert!(
            !default_out.exists(),
            "{args:?}: {} was created",
            default_out.display()
        );
        assert!(services_of(&run).is_empty());
    }
}
