//! A foreign peer (`hostile_peer`, a bin of this crate) joins a live run through the
//! documented ABI and sends every class of bad radar sample and bad estimate. The run must end
//! normally: the monitor writes a complete report, every legitimate radar seq has exactly one
//! estimate from every estimator (the estimators' `SampleIntake` refuses the rogue samples), and the
//! report lists the rogue samples by kind under the peer's publishers. Checked from report.json
//! and the peer's own account; no timing thresholds. Own run id; the launcher's guard stops every
//! process and removes the run's iceoryx2 resources even when the test fails.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use estimator_core::estimate::Algo;
use pipeline_ops::launcher::PeerSpec;
use pipeline_tests::{estimator_label, services_of, TestRun};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

/// The `dropped` map of a publisher entry.
fn dropped(p: &serde_json::Value) -> BTreeMap<String, u64> {
    p["dropped"]
        .as_object()
        .map(|m| m.iter().map(|(k, v)| (k.clone(), u(v))).collect())
        .unwrap_or_default()
}

#[test]
fn a_hostile_peer_changes_nothing_but_the_drop_counts() {
    let mut t = TestRun::new("hostile");
    t.spec.rate_hz = Some(200.0);
    t.estimator_args(&["--scenario", "lane_change"]);
    t.estimator("ekf", Algo::Ekf);
    t.estimator("robust", Algo::YcooRobust);
    t.emulator(&[
        "--scenario",
        "lane_change",
        "--duration",
        "3",
        "--noise",
        "paper",
        "--seed",
        "9",
    ]);
    let run = t.spec.run_id.clone();
    t.spec.peers.push(PeerSpec {
        name: "hostile".into(),
        program: PathBuf::from(env!("CARGO_BIN_EXE_hostile_peer")),
        args: [
            "--run-id",
            run.as_str(),
            "--at-s",
            "1.0,2.0",
            "--as-name",
            "ekf",
        ]
        .map(String::from)
        .to_vec(),
        expected: false,
    });
    let mut p = t.start();
    let peer_label = estimator_label("hostile");
    let peer_pid = u64::from(p.process(&peer_label).expect("the peer runs").pid());
    // Every process ended cleanly (the peer on SIGTERM) and the monitor judged the run complete.
    p.finish_ok();

    let r = p.report();
    assert_eq!(r["format"], "ycoo-report-v5");
    assert_eq!(r["complete"], true, "{r}");
    let samples = u(&r["radar"]["samples"]);
    assert_eq!(samples, 601, "3 s at 200 Hz from t = 0");
    assert_eq!(u(&r["radar"]["received"]), samples);
    assert_eq!(r["slots"]["radar_last_seq"].as_u64(), Some(samples - 1));
    assert!(
        r["slots"]["radar_gaps"]
            .as_array()
            .is_some_and(Vec::is_empty),
        "{r}"
    );
    assert_eq!(u(&r["slots"]["radar_faults"]["out_of_order_seq"]), 0);
    // Only the two estimators: no name of the peer's became an estimator.
    let names: Vec<&String> = r["estimators"]
        .as_object()
        .expect("estimators")
        .keys()
        .collect();
    assert_eq!(names, ["ekf", "robust"], "{r}");
    for name in ["ekf", "robust"] {
        let e = &r["estimators"][name];
        assert_eq!(u(&e["estimates"]), samples, "{name}: {e}");
        assert_eq!(u(&e["missing"]), 0, "{name}");
        assert_eq!(u(&e["duplicates"]), 0, "{name}");
        assert_eq!(u(&e["first_seq"]), 0, "{name}");
        assert_eq!(u(&e["last_seq"]), samples - 1, "{name}");
        assert_eq!(u(&e["paired"]), samples, "{name}");
        assert!(
            e["rms"]["pos_m"].as_f64().is_some_and(f64::is_finite),
            "{e}"
        );
    }

    // The peer's account of what it sent.
    let stdout = std::fs::read_to_string(p.out_dir().join(format!("{peer_label}.stdout")))
        .expect("the peer's stdout");
    let sent: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON line");
    assert_eq!(u(&sent["pid"]), peer_pid);
    let bursts = u(&sent["bursts"]);
    assert_eq!(bursts, 2, "{sent}");

    // The report's account, under the peer's two publishers (found by their node's pid).
    let publishers = r["intake"]["publishers"].as_object().expect("publishers");
    let peer: Vec<&serde_json::Value> = publishers
        .values()
        .filter(|p| p["node_pid"].as_u64() == Some(peer_pid))
        .collect();
    let by_service = |svc: &str| {
        let found: Vec<&&serde_json::Value> = peer.iter().filter(|p| p["service"] == svc).collect();
        assert_eq!(
            found.len(),
            1,
            "one {svc} publisher of the peer: {publishers:?}"
        );
        *found[0]
    };
    let radar = by_service("radar");
    let want_radar: BTreeMap<String, u64> = [
        ("seq_jump", 2),      // seq + 10^12, seq 2^64-1
        ("time_jump", 2),     // t + 1e6, t = 1e308
        ("non_finite", 2),    // NaN x, inf y flagged VALID
        ("bad_flags", 1),     // flag bit 7
        ("duplicate_seq", 2), // the copy and the older seq with new content
    ]
    .into_iter()
    .map(|(k, n)| (k.to_string(), n * bursts))
    .collect();
    assert_eq!(dropped(radar), want_radar, "{radar}");
    assert_eq!(u(&radar["accepted"]), 0);
    assert_eq!(u(&radar["received"]), 9 * bursts);
    let estimate = by_service("estimate");
    let want_estimate: BTreeMap<String, u64> =
        ["seq_jump", "unknown_algo", "bad_name", "non_finite"]
            .into_iter()
            .map(|k| (k.to_string(), bursts))
            .collect();
    assert_eq!(dropped(estimate), want_estimate, "{estimate}");
    assert_eq!(estimate["payload_pids"][0].as_u64(), Some(peer_pid));
    // Nobody else's samples were dropped.
    let total: u64 = publishers
        .values()
        .flat_map(|p| dropped(p).into_values())
        .sum();
    assert_eq!(u(&r["intake"]["dropped"]), total);
    assert_eq!(total, 13 * bursts, "{publishers:?}");

    let run_id = p.run_id().clone();
    drop(p);
    assert!(
        services_of(&run_id).is_empty(),
        "{:?}",
        services_of(&run_id)
    );
}
