//! `estimator-run --wait predictive` is correct, not just fast: while the emulator is stopped
//! (SIGSTOP) the estimator sleeps on its WaitSet (a stopped publisher costs no CPU), and after
//! SIGCONT every radar sample, the late ones included, is answered. No latency thresholds.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::time::Duration;

use estimator_core::estimate::Algo;
use pipeline_tests::{estimator_label, Signal, TestRun, EMULATOR};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

/// utime + stime of `pid` in seconds (/proc/PID/stat fields 14 and 15, after the command name).
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("/proc/PID/stat");
    let after_comm = &stat[stat.rfind(')').expect("a command name") + 2..];
    let fields: Vec<&str> = after_comm.split_whitespace().collect();
    // fields[0] is field 3 (state): utime is field 14, stime field 15.
    let ticks: u64 =
        fields[11].parse::<u64>().expect("utime") + fields[12].parse::<u64>().expect("stime");
    let hz = std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse::<f64>().ok())
        .unwrap_or(100.0);
    ticks as f64 / hz
}

#[test]
fn a_stopped_emulator_costs_the_predictive_waiter_no_cpu_and_nothing_is_lost() {
    let mut t = TestRun::new("predictive");
    t.estimator("pred", Algo::Luenberger);
    t.estimator_args(&["--scenario", "lane_change", "--wait", "predictive"]);
    t.emulator(&[
        "--scenario",
        "lane_change",
        "--duration",
        "4",
        "--noise",
        "none",
    ]);
    let mut p = t.start();
    let label = estimator_label("pred");
    let pid = p.process(&label).expect("the estimator runs").pid();
    // Long enough for the waiter to learn the period and its margins.
    std::thread::sleep(Duration::from_millis(1000));
    p.signal(EMULATOR, Signal::Stop).expect("the emulator");
    // Let the last poll window pass before measuring.
    std::thread::sleep(Duration::from_millis(50));
    let before = cpu_seconds(pid);
    let stopped = Duration::from_millis(1200);
    std::thread::sleep(stopped);
    let used = cpu_seconds(pid) - before;
    p.signal(EMULATOR, Signal::Cont).expect("the emulator");
    assert!(
        used < 0.1,
        "the estimator used {used:.3} s of CPU in {:.1} s while the emulator was stopped",
        stopped.as_secs_f64()
    );
    p.finish_ok();
    let r = p.report();
    let samples = u(&r["radar"]["samples"]);
    assert_eq!(
        samples, 4001,
        "the emulator published every sample: {}",
        r["radar"]
    );
    let e = &r["estimators"]["pred"];
    assert_eq!(u(&e["estimates"]), samples, "{e}");
    assert_eq!(u(&e["missing"]), 0, "{e}");
    assert_eq!(u(&e["last_seq"]), samples - 1);
}
