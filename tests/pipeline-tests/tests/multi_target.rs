//! The live multi-target pipeline (sensor-emulator --scene, tracker-run, monitor) on the
//! `crossing` scene for a few seconds, the default track filter (traffic-imm), started through
//! the launcher with a run id of its own:
//! every scan is answered by the tracker, the monitor pairs every track list with its truth
//! scan and writes a GOSPA per scan (report.json and scans.csv), and the run's iceoryx2
//! resources are gone afterwards. No timing thresholds.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use pipeline_ops::launcher::{tracker_label, TrackerSpec};
use pipeline_tests::{services_of, strings, TestRun};

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

#[test]
fn every_scan_of_the_crossing_gets_a_track_list_and_a_gospa() {
    let mut t = TestRun::new("mt");
    // The crossing's radar: 20 Hz, sigma 0.3 m, P_D 0.9, 8 clutter per scan.
    t.spec.rate_hz = Some(20.0);
    t.spec
        .trackers
        .push(TrackerSpec::parse("traffic-imm").expect("the default track filter"));
    t.spec.tracker_args = strings(&[
        "--meas-sigma-m",
        "0.3",
        "--p-detect",
        "0.9",
        "--clutter-per-scan",
        "8",
    ]);
    t.emulator(&["--scene", "crossing", "--duration", "4", "--seed", "3"]);
    let out = t.out_dir().to_path_buf();
    let run = t.spec.run_id.clone();
    {
        let mut p = t.start();
        p.finish_ok();
        let r = p.report();
        assert_eq!(r["format"], "ycoo-report-v5");
        assert_eq!(r["complete"], true, "{r}");
        let scans = 4 * 20 + 1;
        let m = &r["multi_target"];
        assert_eq!(u(&m["scans"]["received"]), scans, "{m}");
        assert_eq!(u(&m["scans"]["truth_received"]), scans);
        assert_eq!(m["scans"]["last_seen"], true);
        let e = &m["trackers"]["traffic-imm"];
        assert_eq!(e["algo"], "traffic-imm");
        for (key, want) in [
            ("lists", scans),
            ("missing", 0),
            ("duplicates", 0),
            ("out_of_order", 0),
            ("paired", scans),
            ("unpaired", 0),
            ("first_seq", 0),
            ("last_seq", scans - 1),
        ] {
            assert_eq!(u(&e[key]), want, "{key}: {e}");
        }
        assert_eq!(u(&e["latency_us"]["samples"]), scans);
        let l = &e["latency_us"];
        assert!(
            f(&l["p50"]) <= f(&l["p99"]) && f(&l["p99"]) <= f(&l["max"]),
            "{l}"
        );
        // GOSPA with p = 1: the parts add up to it; the tracker follows the crossing (the
        // missed part is mostly the scans before a track is confirmed).
        let g = &e["gospa"];
        assert_eq!(u(&g["scans"]), scans);
        let parts = f(&g["localisation_mean_m"]) + f(&g["missed_mean_m"]) + f(&g["false_mean_m"]);
        assert!((parts - f(&g["mean_m"])).abs() < 1e-9, "{g}");
        assert!(
            f(&g["mean_m"]) >= 0.0 && f(&g["max_m"]) >= f(&g["mean_m"]),
            "{g}"
        );
        assert!(u(&e["tracks_max"]) >= 1, "{e}");
        assert!(
            r["processes"][&"traffic-imm"]["pid"].as_u64().is_some(),
            "{r}"
        );
        assert!(p
            .log(&tracker_label("traffic-imm"))
            .contains(&format!("{scans} track lists published")));

        // scans.csv: one row per scan with its GOSPA, parts adding up.
        let text = std::fs::read_to_string(out.join("scans.csv")).expect("scans.csv");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
        let (seq, gospa, loc, missed, false_) = (
            col("seq"),
            col("gospa_m"),
            col("localisation_m"),
            col("missed_m"),
            col("false_m"),
        );
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len() as u64, scans);
        for (k, row) in rows.iter().enumerate() {
            assert_eq!(row[seq], k.to_string());
            let v = |i: usize| row[i].parse::<f64>().expect("a number");
            assert!(
                (v(loc) + v(missed) + v(false_) - v(gospa)).abs() < 1e-5,
                "{row:?}"
            );
        }
    }
    // The launcher's guard stopped everything and removed the run's resources.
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
