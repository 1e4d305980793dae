//! `monitor --tui` on a real terminal: `launch/tui-demo.sh` runs a short pipeline (monitor,
//! estimators, emulator) with the monitor in a detached tmux pane, captures the pane a few
//! seconds in, presses `q` and checks the terminal was restored; here the capture must hold the
//! dashboard's title and every estimator's name, the report must be written, and nothing of the
//! run may be left (processes, iceoryx2 services and nodes). Without tmux the test prints
//! "SKIPPED: no tmux". Without a terminal, `--tui` falls back to the one-line status.

use std::path::{Path, PathBuf};
use std::process::Command;

use monitor::report::Report;
use monitor::tui::TITLE;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("monitor/ is inside the workspace")
        .to_path_buf()
}

/// Where cargo put this monitor (and, built beside it, the other binaries of the pipeline).
fn bin_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_monitor"))
        .parent()
        .expect("the monitor binary is in a directory")
        .to_path_buf()
}

/// Removes the run's iceoryx2 resources when dropped (also when an assertion fails).
struct Clean {
    tool: PathBuf,
    run_id: String,
}

impl Drop for Clean {
    fn drop(&mut self) {
        let _ = Command::new(&self.tool)
            .args(["clean", "--run-id", &self.run_id])
            .output();
    }
}

/// Processes whose command line names the run.
fn processes_of(run_id: &str) -> Vec<String> {
    let mut left = Vec::new();
    let needle = format!("--run-id {run_id} ");
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(&needle) {
            left.push(format!("{}: {cmd}", e.file_name().to_string_lossy()));
        }
    }
    left
}

#[test]
fn the_dashboard_draws_in_a_tmux_pane_and_q_ends_the_monitor_with_its_report() {
    let tmux = Command::new("tmux").arg("-V").output();
    if !tmux.is_ok_and(|o| o.status.success()) {
        println!("SKIPPED: no tmux");
        return;
    }
    let bin = bin_dir();
    let missing: Vec<&str> = ["estimator-run", "sensor-emulator", "pipeline-tool"]
        .into_iter()
        .filter(|b| !bin.join(b).is_file())
        .collect();
    if !missing.is_empty() {
        println!(
            "SKIPPED: {} not built in {} (cargo build --release -p estimator-run -p sensor-emulator -p pipeline-ops)",
            missing.join(", "),
            bin.display()
        );
        return;
    }
    let run_id = format!("tuitest-{}", std::process::id());
    let _clean = Clean {
        tool: bin.join("pipeline-tool"),
        run_id: run_id.clone(),
    };
    let out = tempfile::tempdir().expect("tempdir");
    let names = ["alpha", "beta"];
    let result = Command::new(workspace().join("launch/tui-demo.sh"))
        .args(["--run-id", &run_id, "--bin-dir"])
        .arg(&bin)
        .arg("--out")
        .arg(out.path())
        .args(["--estimators", "alpha=ycoo,beta=luenberger"])
        .args(["--duration", "6", "--capture-after", "3", "--end", "q"])
        .output()
        .expect("running launch/tui-demo.sh");
    let stdout = String::from_utf8_lossy(&result.stdout);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        result.status.success(),
        "tui-demo.sh failed ({:?})\nstdout:\n{stdout}\nstderr:\n{stderr}",
        result.status
    );
    let capture = stdout
        .split("----- dashboard after")
        .nth(1)
        .and_then(|rest| rest.split("----- end of capture -----").next())
        .unwrap_or_else(|| panic!("no dashboard capture in\n{stdout}"));
    for want in [TITLE, &run_id, "estimators:", "cores:", "cpu0", "p99 us"]
        .into_iter()
        .chain(names)
    {
        assert!(
            capture.contains(want),
            "no '{want}' in the capture:\n{capture}"
        );
    }
    assert!(stderr.contains("terminal restored"), "{stderr}");
    // q ends the monitor like SIGINT: the report is written (incomplete: the run was cut short).
    let report = Report::read(&out.path().join("report.json")).expect("report.json reads back");
    for name in names {
        let e = &report.estimators[name];
        assert!(e.estimates > 0, "{name}: {e:?}");
        assert!(e.latency_us.p99.is_some(), "{name}: {e:?}");
    }
    assert!(
        processes_of(&run_id).is_empty(),
        "{:?}",
        processes_of(&run_id)
    );
    for what in ["services", "nodes"] {
        let listed = Command::new(bin.join("pipeline-tool"))
            .args([what, "--run-id", &run_id])
            .output()
            .expect("pipeline-tool");
        let text = String::from_utf8_lossy(&listed.stdout);
        assert!(text.trim().is_empty(), "{what} left of {run_id}:\n{text}");
    }
}

#[test]
fn without_a_terminal_tui_falls_back_to_the_status_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run_id = format!("tuinotty-{}", std::process::id());
    // stdout is a pipe here: no dashboard, the status line each second instead.
    let out = Command::new(env!("CARGO_BIN_EXE_monitor"))
        .args([
            "--run-id",
            &run_id,
            "--tui",
            "--timeout-s",
            "1.3",
            "--drain-ms",
            "10",
        ])
        .arg("--out")
        .arg(dir.path())
        .env("RUST_LOG", "info")
        .output()
        .expect("starting the monitor");
    let _ = Command::new(bin_dir().join("pipeline-tool"))
        .args(["clean", "--run-id", &run_id])
        .output();
    assert_eq!(out.status.code(), Some(4), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--tui: stdout is not a terminal"),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!("[monitor {run_id}] t=1s")),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("complete: NO"), "{stdout}");
    assert!(
        !stdout.contains('\u{1b}'),
        "escape codes on a pipe: {stdout:?}"
    );
}
