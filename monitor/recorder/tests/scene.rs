//! The recorder on a multi-target run (`sensor-emulator --scene crossing`, two `tracker-run`s,
//! the monitor; own run id; the launcher's guard stops every process and removes the run's
//! iceoryx2 resources even when the test fails). The recorder subscribes to the scans, so the
//! emulator counts it as one more scan subscriber (`--wait-for-subscribers`: trackers + monitor +
//! recorder) and nothing is missed: one `/scan` and one `/truth_scan` message per scan, one
//! `/tracks/<name>` message per scan per tracker, each with its positions channel, and the
//! counts match the monitor's report. Nothing about timing is asserted.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::collections::BTreeMap;

use pipeline_ops::launcher::{RecorderSpec, TrackerSpec, RECORDER};
use pipeline_tests::{services_of, strings, TestRun, LONG};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

#[test]
fn a_recorded_scene_has_one_scan_and_one_track_list_per_tracker_per_scan() {
    let mut t = TestRun::new("recscene");
    t.spec.rate_hz = Some(20.0);
    for entry in ["ekf", "fast=imm"] {
        t.spec
            .trackers
            .push(TrackerSpec::parse(entry).expect("tracker"));
    }
    t.spec.tracker_args = strings(&[
        "--meas-sigma-m",
        "0.3",
        "--p-detect",
        "0.9",
        "--clutter-per-scan",
        "8",
    ]);
    t.emulator(&["--scene", "crossing", "--duration", "2", "--seed", "4"]);
    let file = t.out_dir().join("scene.mcap");
    t.spec.recorder = Some(RecorderSpec {
        output: Some(file.clone()),
        ..RecorderSpec::default()
    });
    let trackers = t.spec.trackers.clone();
    let run = t.spec.run_id.clone();
    let mut p = t.bare();
    p.spawn_monitor().expect("monitor");
    for tr in &trackers {
        p.spawn_tracker(tr).expect("tracker");
    }
    p.spawn_recorder().expect("recorder");
    common::wait_for(
        "the recorder's subscription",
        LONG,
        || p.log(RECORDER),
        |l| l.contains("subscribed").then_some(()),
    );
    // Trackers + monitor (what the launcher counts today) + the recorder.
    let scan_subscribers = trackers.len() + 1 + 1;
    p.spawn_emulator(scan_subscribers).expect("emulator");
    let outcome = p.finish();
    assert!(
        outcome.ok(),
        "{:?}\n{}",
        outcome.failures(),
        p.log(RECORDER)
    );
    assert!(
        outcome.recorder.is_some_and(|s| s.success()) && !outcome.recorder_stopped,
        "recorder: {outcome:?}\n{}",
        p.log(RECORDER)
    );
    let report = p.report();
    let scans = 2 * 20 + 1;
    assert_eq!(
        u(&report["multi_target"]["scans"]["received"]),
        scans,
        "{report}"
    );

    let printed = std::fs::read_to_string(p.out_dir().join(format!("{RECORDER}.stdout")))
        .expect("recorder stdout");
    assert!(
        printed.contains(&format!("scans {scans} (missing seqs 0)")),
        "{printed}"
    );

    let all: Vec<u64> = (0..scans).collect();
    let scan_msgs = recorder::read_scans_mcap(&file).expect("scans read");
    assert_eq!(
        scan_msgs.iter().map(|s| s.seq).collect::<Vec<_>>(),
        all,
        "one /scan per scan"
    );
    assert!(scan_msgs.iter().any(|s| !s.detections.is_empty()));
    assert!(scan_msgs.last().is_some_and(|s| s.last));
    let truth = recorder::read_truth_scans_mcap(&file).expect("truth scans read");
    assert_eq!(truth.iter().map(|s| s.seq).collect::<Vec<_>>(), all);
    for ts in &truth {
        let scan = &scan_msgs[ts.seq as usize];
        assert_eq!(
            ts.scan_publish_ns,
            Some(scan.stamp.publish_ns),
            "seq {}",
            ts.seq
        );
    }
    let lists = recorder::read_track_lists_mcap(&file).expect("track lists read");
    let mut per_name: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for l in &lists {
        per_name.entry(l.name.clone()).or_default().push(l.seq);
        assert_eq!(
            l.times.radar_publish_ns, scan_msgs[l.seq as usize].stamp.publish_ns,
            "{} seq {}",
            l.name, l.seq
        );
    }
    assert_eq!(per_name.keys().collect::<Vec<_>>(), ["ekf", "fast"]);
    for (name, seqs) in &per_name {
        assert_eq!(seqs, &all, "{name}: one /tracks/{name} per scan");
        let lists_in_report = u(&report["multi_target"]["trackers"][name]["lists"]);
        assert_eq!(lists_in_report, scans, "{name}");
    }
    assert!(
        lists.iter().any(|l| !l.tracks.is_empty()),
        "a track is confirmed"
    );
    assert_eq!(
        lists
            .iter()
            .find(|l| l.name == "fast")
            .map(|l| l.algo.as_str()),
        Some("imm")
    );

    // The writer's own counts (metadata): the scene channels too (one update per scan and per
    // track list), no JSON poses unless asked for, nothing dropped.
    let meta = recorder::read_recorder_metadata(&file).expect("metadata");
    for topic in [
        "/scan",
        "/truth_scan",
        "/scene/scan",
        "/scene/truth_scan",
        "/tracks/ekf",
        "/tracks/fast",
        "/scene/tracks/ekf",
        "/scene/tracks/fast",
    ] {
        assert_eq!(
            meta[&format!("written.{topic}")],
            scans.to_string(),
            "{topic}"
        );
    }
    assert!(!meta.contains_key("written./world/scan"));
    assert_eq!(meta["received.scan"], scans.to_string());
    assert_eq!(meta["received.tracks/fast"], scans.to_string());
    for key in meta
        .keys()
        .filter(|k| k.starts_with("dropped") || k.starts_with("missing"))
    {
        assert_eq!(meta[key], "0", "{key}");
    }
    drop(p);
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}
