//! Stalls lose nothing: a 30 s soak through launch/soak.sh without real-time priority, no swaps,
//! crashes or bad samples, and six stalls (SIGSTOP, then SIGCONT after 50..500 ms) of the
//! emulator, the estimator and the monitor in turn. Every stall is within the absorbed stall
//! (pipeline_ipc::services::ABSORBED_STALL_MS), so no seq may be missing at all, explained or
//! not: the stalled side finds every sample still queued and answers it late (deadline misses).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::Path;
use std::time::Duration;

use pipeline_ops::process::{Logs, Process};
use pipeline_tests::{run_id, script_argv, services_of, strings, RunCleanup};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

#[test]
fn stalls_of_every_process_lose_no_sample() {
    let out = tempfile::tempdir().expect("temp dir");
    let logs = tempfile::tempdir().expect("temp dir");
    let run = run_id("stallsoak");
    let _clean = RunCleanup(run.clone());
    let json = out.path().join("soak-summary.json");
    let mut argv = script_argv("soak.sh");
    argv.extend(strings(&["--run-id", run.as_str(), "--minutes", "0.5"]));
    argv.extend(strings(&[
        "--swap-every",
        "0",
        "--no-crashes",
        "--faults",
        "0",
    ]));
    argv.extend(strings(&["--estimators", "ekf", "--seed", "3"]));
    argv.extend(strings(&["--stall-ms", "500", "--stalls", "6"]));
    argv.extend(["--out".into(), out.path().display().to_string()]);
    argv.extend(["--json".into(), json.display().to_string()]);
    let mut soak = Process::spawn(
        "soak.sh",
        Path::new("env"),
        &argv,
        Logs::split_in(logs.path(), "soak"),
    )
    .expect("starting soak.sh");
    let status = match soak.wait_timeout(Duration::from_secs(90)) {
        Some(s) => s,
        None => {
            let s = soak.stop(Duration::from_secs(20));
            panic!(
                "the stall soak overran 90 s (stopped: {s:?}):\n{}",
                soak.log_text()
            );
        }
    };
    let stdout = std::fs::read_to_string(soak.logs().stdout()).unwrap_or_default();
    assert_eq!(
        status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{}",
        soak.log_text()
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("the summary")).expect("JSON");
    assert_eq!(s["passed"], true, "{s}");
    assert_eq!(u(&s["stalls_injected"]), 6, "{s}");
    assert_eq!(u(&s["missing_unexplained"]), 0, "{stdout}");
    assert_eq!(
        u(&s["missing_explained"]),
        0,
        "nothing lost at all: {stdout}"
    );
    assert_eq!(u(&s["crashes_injected"]), 0);
    assert!(u(&s["radar_samples"]) >= 29_000, "{s}");
    // The estimator's and the monitor's stalls made samples late, and they were still answered.
    assert!(u(&s["deadline_misses"]) > 0, "{s}");
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}
