//! A sharded tracker in the live pipeline: the `crossing` scene (its x range -100..100 m cut at
//! x = 0, through the junction) tracked by two `tracker-run --shard I/2` processes and, in the same
//! run for comparison, by one unsharded tracker; started through the launcher with a run id of
//! its own. The monitor judges the shards' union as one tracker: every scan answered once, the
//! shards' processes in the process table, the hand-over lists exchanged; the run's iceoryx2
//! resources (the hand-over service's too) are gone afterwards. No timing thresholds.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use pipeline_ops::launcher::TrackerSpec;
use pipeline_tests::{services_of, strings, TestRun};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

#[test]
fn two_shards_answer_every_scan_of_the_crossing_as_one_tracker() {
    let mut t = TestRun::new("shard");
    t.spec.rate_hz = Some(20.0);
    let sharded = TrackerSpec::parse("sharded=traffic-imm").unwrap();
    t.spec.trackers = sharded.shards(2, (-100.0, 100.0));
    t.spec
        .trackers
        .push(TrackerSpec::parse("whole=traffic-imm").unwrap());
    t.spec.tracker_args = strings(&[
        "--meas-sigma-m",
        "0.3",
        "--p-detect",
        "0.9",
        "--clutter-per-scan",
        "8",
    ]);
    t.emulator(&["--scene", "crossing", "--duration", "6", "--seed", "3"]);
    let run = t.spec.run_id.clone();
    {
        let mut p = t.start();
        p.finish_ok();
        let r = p.report();
        assert_eq!(r["complete"], true, "{r}");
        let scans = 6 * 20 + 1;
        let m = &r["multi_target"];
        let names: Vec<&String> = m["trackers"].as_object().unwrap().keys().collect();
        assert_eq!(names, ["sharded", "whole"], "the shards are one tracker");
        let (s, w) = (&m["trackers"]["sharded"], &m["trackers"]["whole"]);
        for (key, want) in [
            ("lists", scans),
            ("missing", 0),
            ("duplicates", 0),
            ("paired", scans),
            ("first_seq", 0),
            ("last_seq", scans - 1),
        ] {
            assert_eq!(u(&s[key]), want, "{key}: {s}");
        }
        for shard in ["sharded.0of2", "sharded.1of2"] {
            assert!(r["processes"][shard]["pid"].as_u64().is_some(), "{r}");
            let log = p.log(&format!("tracker-{shard}"));
            assert!(
                log.contains(&format!("{scans} track lists published")),
                "{log}"
            );
            assert!(!log.contains("\"handover_heard\":0}"), "{log}");
        }
        assert!(f(&s["cpu_percent"]) > 0.0, "the shards' sum: {s}");
        // Tracked like the whole: the union's GOSPA near the unsharded tracker's.
        let (gs, gw) = (f(&s["gospa"]["mean_m"]), f(&w["gospa"]["mean_m"]));
        assert!(gs <= 1.5 * gw + 1.0, "sharded {gs} m, whole {gw} m");
        eprintln!(
            "GOSPA sharded {gs:.3} m, whole {gw:.3} m; id switches {} and {}",
            s["id_switches"], w["id_switches"]
        );
    }
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
    let leftovers: Vec<String> = ["/dev/shm", "/tmp/iceoryx2"]
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flat_map(|d| d.filter_map(Result::ok))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(run.as_str()))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
