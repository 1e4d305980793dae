//! A short soak through launch/soak.sh (about 50 s of wall time): planned swaps (seeded ekf ->
//! ycoo and back), one SIGKILL each of the estimator, the monitor and the emulator, and injected
//! bad samples. Counts and completeness only: every missing seq must be explained by a crash or
//! an injected fault, each crash must be visible, the report segments must all parse, and the
//! run must leave no service behind. The guard cleans the run's iceoryx2 resources even when the
//! test fails.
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
fn a_short_soak_with_swaps_crashes_and_bad_samples_has_no_unexplained_loss() {
    let out = tempfile::tempdir().unwrap();
    let logs = tempfile::tempdir().unwrap();
    let run = run_id("soak");
    let _clean = RunCleanup(run.clone());
    let json = out.path().join("soak-summary.json");
    let mut argv = script_argv("soak.sh");
    argv.extend(strings(&["--run-id", run.as_str()]));
    argv.extend(strings(&["--minutes", "0.75", "--swap-every", "9"]));
    argv.extend(strings(&["--estimators", "ekf,ycoo"]));
    argv.extend(strings(&[
        "--crash-estimator-at",
        "14",
        "--crash-monitor-at",
        "24",
    ]));
    argv.extend(strings(&[
        "--crash-emulator-at",
        "32",
        "--faults",
        "8",
        "--seed",
        "5",
    ]));
    // No SCHED_FIFO: the subscriber buffers hold 1 s at 2 kHz (pipeline_ipc::services::
    // ABSORBED_STALL_MS), so an emulator woken late by a loaded VM loses nothing.
    argv.extend(["--out".into(), out.path().display().to_string()]);
    argv.extend(["--json".into(), json.display().to_string()]);
    let mut soak = Process::spawn(
        "soak.sh",
        Path::new("env"),
        &argv,
        Logs::split_in(logs.path(), "soak"),
    )
    .expect("starting soak.sh");
    let status = match soak.wait_timeout(Duration::from_secs(110)) {
        Some(s) => s,
        None => {
            // SIGTERM: the supervisor stops its children and cleans the run.
            let s = soak.stop(Duration::from_secs(20));
            panic!("the soak overran its time and was stopped ({s:?})");
        }
    };
    let stdout = std::fs::read_to_string(soak.logs().stdout()).unwrap_or_default();
    let stderr = soak.log_text();
    assert_eq!(
        status.code(),
        Some(0),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );

    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["passed"], true, "{s}");
    assert_eq!(u(&s["missing_unexplained"]), 0, "{stdout}");
    assert_eq!(u(&s["crashes_injected"]), 3);
    assert_eq!(
        u(&s["bad_samples_injected"]) + u(&s["bad_samples_not_published"]),
        8,
        "{s}"
    );
    assert_eq!(u(&s["swaps_failed"]), 0);
    // Swaps at 9, 18, 27, 36 s (none within 3 s of the end).
    assert_eq!(u(&s["swaps"]), 4, "{stdout}");
    // The estimator crash leaves an explained gap; the monitor crash a second segment.
    assert!(u(&s["missing_explained"]) > 0, "{stdout}");
    assert!(
        s["gaps"]
            .as_array()
            .unwrap()
            .iter()
            .any(|g| g["why"] == "estimator crash"),
        "{stdout}"
    );
    assert!(
        s["gaps"]
            .as_array()
            .unwrap()
            .iter()
            .any(|g| g["why"] == "emulator crash"),
        "{stdout}"
    );
    assert_eq!(u(&s["segments"]), 2);
    for n in 0..2 {
        let path = out.path().join(format!("report-{n:03}.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let r: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(
            r["slots"]["slots"]["primary"].is_object(),
            "{}",
            path.display()
        );
    }
    // Every planned swap overlapped (make before break) and its jump is a finite number.
    let planned: Vec<_> = s["swap_list"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| u(&w["overlap"]) > 0)
        .collect();
    assert!(!planned.is_empty(), "{s}");
    for key in ["pos_m", "psi_deg", "v_mps"] {
        assert!(
            s["max_swap_jump"][key].as_f64().is_some_and(f64::is_finite),
            "{s}"
        );
    }
    // The bad samples reached the wire and the estimators' input checks.
    let c = &s["estimator_input_counters"];
    assert!(
        u(&c["non_finite"]) >= 1 && u(&c["non_finite"]) < u64::MAX,
        "{c}"
    );
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}
