//! `monitor --tui` on a real terminal, the way users get it: `launch/run.sh --tui` (the launcher
//! hands the monitor its terminal) in a detached tmux pane of its own (`tmux -L SOCKET`), with a
//! short run and a run id of its own:
//!
//! * a run to its end: the pane shows the dashboard (its title, the run id, every estimator),
//!   then the monitor's final summary (`complete: yes`) with the terminal restored, exit 0;
//! * `q` early: the launcher stops the emulator and the estimators, exit 1, the report is
//!   written (cut short), and no process, iceoryx2 service or node of the run is left;
//! * `launch/tui-demo.sh` (the wrapper over `run.sh --tui`) captures the dashboard and presses q.
//!
//! Each test removes the run's iceoryx2 resources on the way out (`pipeline-tool clean`, also
//! when an assertion fails) and kills its tmux server. The pipeline's binaries come from the
//! project's test helper (`pipeline_tests::binaries`, built once). Without tmux the test prints
//! "SKIPPED: no tmux". Without a terminal, `monitor
//! --tui` falls back to the one-line status.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use monitor::report::Report;
use monitor::tui::TITLE;

/// The pipeline's binaries, built once per test process by the project's test helper (the same
/// build the integration tests use).
fn bin_dir() -> PathBuf {
    pipeline_tests::binaries().to_path_buf()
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

/// Why the tmux tests cannot run here (no tmux), to print as SKIPPED.
fn skip_reason() -> Option<String> {
    let tmux = Command::new("tmux").arg("-V").output();
    (!tmux.is_ok_and(|o| o.status.success())).then(|| "no tmux".into())
}

/// `env CARGO_TARGET_DIR=.. bash launch/SCRIPT --no-build --profile P`: a script on the binaries
/// beside this monitor, without a build.
fn script(name: &str) -> Vec<String> {
    let bin = bin_dir();
    let profile = bin.file_name().expect("profile dir").to_string_lossy();
    let target = bin.parent().expect("target dir");
    vec![
        "env".into(),
        format!("CARGO_TARGET_DIR={}", target.display()),
        "bash".into(),
        pipeline_tests::workspace()
            .join("launch")
            .join(name)
            .display()
            .to_string(),
        "--no-build".into(),
        "--profile".into(),
        profile.into_owned(),
    ]
}

/// Single-quoted for sh.
fn quoted(arg: &str) -> String {
    format!("'{}'", arg.replace('\'', "'\\''"))
}

/// Polls `cond` every 100 ms until it holds; false after `limit` (a guard against a hang, not
/// a measurement).
fn wait_until(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    cond()
}

/// One detached tmux session on a server of its own, running one command in its pane (the pane
/// stays after the command's exit); the server is killed when dropped.
struct Pane {
    socket: String,
    /// The command's exit status is written here.
    exit_file: PathBuf,
}

impl Pane {
    /// Starts `argv` in a 132 x 34 pane on the tmux server `socket` (one per test). The command
    /// runs from a script file in `dir`, so that the tmux server's own command line does not
    /// name the run.
    fn start(socket: &str, dir: &Path, argv: &[String]) -> Self {
        let exit_file = dir.join("pane.exit");
        let script = dir.join("pane.sh");
        let cmd: Vec<String> = argv.iter().map(|a| quoted(a)).collect();
        std::fs::write(
            &script,
            format!(
                "{}\nrc=$?\necho $rc > {}\nexit $rc\n",
                cmd.join(" "),
                quoted(&exit_file.display().to_string())
            ),
        )
        .expect("writing the pane's script");
        let pane = Pane {
            socket: format!("tmux-{socket}"),
            exit_file,
        };
        let started = pane
            .tmux(&["new-session", "-d", "-s", "t", "-x", "132", "-y", "34"])
            .arg(format!("bash {}", quoted(&script.display().to_string())))
            .args([";", "set-option", "-t", "t", "remain-on-exit", "on"])
            .status()
            .expect("starting tmux");
        assert!(started.success(), "tmux new-session failed");
        pane
    }

    fn tmux(&self, args: &[&str]) -> Command {
        let mut c = Command::new("tmux");
        c.args(["-L", &self.socket, "-f", "/dev/null"]).args(args);
        c
    }

    /// The pane's screen; with `history`, its scrollback too (wrapped lines joined).
    fn text(&self, history: bool) -> String {
        let mut c = self.tmux(&["capture-pane", "-p", "-t", "t"]);
        if history {
            c.args(["-J", "-S", "-"]);
        }
        c.output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    }

    fn format(&self, what: &str) -> String {
        self.tmux(&["display-message", "-p", "-t", "t", what])
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default()
    }

    fn keys(&self, key: &str) {
        let sent = self.tmux(&["send-keys", "-t", "t", key]).status();
        assert!(sent.is_ok_and(|s| s.success()), "tmux send-keys {key}");
    }

    /// The command's exit status, once it has ended.
    fn exit(&self) -> Option<i32> {
        std::fs::read_to_string(&self.exit_file)
            .ok()
            .and_then(|s| s.trim().parse().ok())
    }

    /// Waits for the command's exit (and the pane's death); its status.
    fn wait_exit(&self, limit: Duration) -> i32 {
        assert!(
            wait_until(limit, || self.exit().is_some()),
            "the pane's command did not end within {limit:?}; the pane:\n{}",
            self.text(true)
        );
        wait_until(Duration::from_secs(5), || {
            self.format("#{pane_dead}") == "1"
        });
        self.exit().expect("exit status")
    }
}

impl Drop for Pane {
    /// Kills the server and removes its socket file (tmux leaves it).
    fn drop(&mut self) {
        let socket = self.format("#{socket_path}");
        let _ = self.tmux(&["kill-server"]).output();
        if !socket.is_empty() {
            let _ = std::fs::remove_file(socket);
        }
    }
}

/// Nothing of the run is left: no process naming it, no iceoryx2 service or node.
fn assert_nothing_left(run_id: &str) {
    assert!(
        processes_of(run_id).is_empty(),
        "{:?}",
        processes_of(run_id)
    );
    for what in ["services", "nodes"] {
        let listed = Command::new(bin_dir().join("pipeline-tool"))
            .args([what, "--run-id", run_id])
            .output()
            .expect("pipeline-tool");
        let text = String::from_utf8_lossy(&listed.stdout);
        assert!(text.trim().is_empty(), "{what} left of {run_id}:\n{text}");
    }
}

/// A tmux test's run: its run id (`TAG-PID`), a temporary out directory and the guard that
/// cleans the run's iceoryx2 resources; `None` (after printing SKIPPED) when it cannot run here.
fn tmux_run(tag: &str) -> Option<(String, tempfile::TempDir, Clean)> {
    if let Some(why) = skip_reason() {
        println!("SKIPPED: {why}");
        return None;
    }
    let run_id = format!("{tag}-{}", std::process::id());
    let clean = Clean {
        tool: bin_dir().join("pipeline-tool"),
        run_id: run_id.clone(),
    };
    let out = tempfile::tempdir().expect("tempdir");
    Some((run_id, out, clean))
}

/// `launch/run.sh --tui` in a pane for `run_id`, out in `out`.
fn run_sh_tui(run_id: &str, out: &Path, duration_s: &str) -> Pane {
    let mut argv = script("run.sh");
    argv.extend(
        [
            "--tui",
            "--run-id",
            run_id,
            "--estimators",
            "alpha=ycoo,beta=luenberger",
            "--duration",
            duration_s,
            "--out",
        ]
        .map(String::from),
    );
    argv.push(out.display().to_string());
    Pane::start(run_id, out, &argv)
}

/// Waits until the pane shows the dashboard of `run_id` with both estimators; that screen.
fn wait_for_dashboard(pane: &Pane, run_id: &str) -> String {
    let mut screen = String::new();
    let shown = wait_until(Duration::from_secs(120), || {
        screen = pane.text(false);
        [TITLE, run_id, "alpha", "beta", "p99 us"]
            .iter()
            .all(|w| screen.contains(w))
            || pane.exit().is_some()
    });
    assert!(
        shown && pane.exit().is_none(),
        "no dashboard of {run_id} with both estimators; the pane:\n{}",
        pane.text(true)
    );
    screen
}

#[test]
fn run_sh_tui_shows_the_dashboard_then_the_final_report() {
    let Some((run_id, out, _clean)) = tmux_run("tuirun") else {
        return;
    };
    let pane = run_sh_tui(&run_id, out.path(), "3");
    let screen = wait_for_dashboard(&pane, &run_id);
    assert!(screen.contains("estimators:"), "{screen}");
    let status = pane.wait_exit(Duration::from_secs(180));
    let after = pane.text(true);
    assert_eq!(status, 0, "the pane after the run:\n{after}");
    // The dashboard closed (alternate screen left) and the monitor printed its summary.
    assert_eq!(pane.format("#{alternate_on}"), "0", "{after}");
    assert!(after.contains("complete: yes"), "{after}");
    let report = Report::read(&out.path().join("report.json")).expect("report.json reads back");
    assert!(report.complete, "{report:?}");
    assert_eq!(report.radar.samples, 3001);
    for name in ["alpha", "beta"] {
        assert_eq!(report.estimators[name].estimates, 3001, "{name}");
    }
    // The monitor was on the terminal; every other process logged to its files.
    for file in [
        "emulator.log",
        "estimator-alpha.log",
        "estimator-beta.log",
        "launcher.log",
    ] {
        assert!(out.path().join(file).exists(), "{file} missing");
    }
    assert!(!out.path().join("monitor.log").exists());
    assert_nothing_left(&run_id);
}

#[test]
fn q_on_the_run_sh_dashboard_stops_the_pipeline_and_leaves_nothing() {
    let Some((run_id, out, _clean)) = tmux_run("tuiquit") else {
        return;
    };
    // Far longer than the test: only q can end it in time.
    let pane = run_sh_tui(&run_id, out.path(), "600");
    wait_for_dashboard(&pane, &run_id);
    pane.keys("q");
    let status = pane.wait_exit(Duration::from_secs(60));
    let after = pane.text(true);
    assert_eq!(status, 1, "the pane after q:\n{after}");
    assert_eq!(pane.format("#{alternate_on}"), "0", "{after}");
    assert!(after.contains("the dashboard was quit"), "{after}");
    // q ends the monitor like SIGINT: its report is written, cut short.
    let report = Report::read(&out.path().join("report.json")).expect("report.json reads back");
    assert!(!report.complete);
    for name in ["alpha", "beta"] {
        let e = &report.estimators[name];
        assert!(e.estimates > 0 && e.estimates < 600_001, "{name}: {e:?}");
    }
    // The emulator was stopped: its feed did not run to the end.
    let emulator = std::fs::read_to_string(out.path().join("emulator.json")).unwrap_or_default();
    assert!(emulator.contains("\"stopped_early\":true"), "{emulator}");
    assert_nothing_left(&run_id);
}

#[test]
fn tui_demo_sh_captures_the_dashboard_and_q_ends_the_run_with_its_report() {
    let Some((run_id, out, _clean)) = tmux_run("tuitest") else {
        return;
    };
    let names = ["alpha", "beta"];
    let argv = script("tui-demo.sh");
    let result = Command::new(&argv[0])
        .args(&argv[1..])
        .args(["--run-id", &run_id])
        .arg("--out")
        .arg(out.path())
        .args(["--estimators", "alpha=ycoo,beta=luenberger"])
        .args(["--duration", "30", "--capture-after", "3", "--end", "q"])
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
    let report = Report::read(&out.path().join("report.json")).expect("report.json reads back");
    for name in names {
        let e = &report.estimators[name];
        assert!(e.estimates > 0, "{name}: {e:?}");
        assert!(e.latency_us.p99.is_some(), "{name}: {e:?}");
    }
    assert_nothing_left(&run_id);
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
