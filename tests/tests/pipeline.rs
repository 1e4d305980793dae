//! The real processes (sensor-emulator, estimator-run, monitor) on short scenarios, checked from
//! report.json. No timing thresholds: every check is about what arrived and what it says.
//! Each test has its own run id and a guard that stops its processes and cleans its iceoryx2
//! resources even when it fails.

use std::time::Duration;

use estimator_core::estimate::Algo;
use pipeline_tests::{bin, offline_errors, services_of, Pipeline};
use vehicle::noise::NoiseSpec;

const LONG: Duration = Duration::from_secs(120);

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

/// Percentiles must be ordered and finite.
fn assert_ordered(what: &str, l: &serde_json::Value) {
    let p = ["p50", "p90", "p99", "p999", "max"].map(|k| f(&l[k]));
    assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0), "{what}: {l}");
    assert!(p.windows(2).all(|w| w[0] <= w[1]), "{what}: {l}");
}

#[test]
fn every_radar_sample_gets_an_estimate_from_every_estimator_and_matches_the_offline_run() {
    let mut p = Pipeline::new("all");
    let run = p.run_id.clone();
    let out = p.out_dir().to_string_lossy().into_owned();
    p.spawn(
        "monitor",
        "monitor",
        &[
            "--run-id",
            &run,
            "--out",
            &out,
            "--expect-estimators",
            "ycoo,luenberger",
            "--quiet",
            "--timeout-s",
            "100",
        ],
    );
    for algo in ["ycoo", "luenberger"] {
        p.spawn(
            algo,
            "estimator-run",
            &[
                "--algo",
                algo,
                "--run-id",
                &run,
                "--scenario",
                "lane_change",
            ],
        );
    }
    p.spawn(
        "emulator",
        "sensor-emulator",
        &[
            "--run-id",
            &run,
            "--scenario",
            "lane_change",
            "--duration",
            "1.5",
            "--noise",
            "paper",
            "--seed",
            "7",
            "--wait-for-subscribers",
            "3",
        ],
    );
    assert_eq!(p.wait("emulator", LONG), 0, "{}", p.log("emulator"));
    // Exit 0: the monitor judged the run complete.
    assert_eq!(p.wait("monitor", LONG), 0, "{}", p.log("monitor"));
    for algo in ["ycoo", "luenberger"] {
        assert_eq!(p.stop(algo), 0, "{}", p.log(algo));
    }

    let r = p.report();
    let samples = u(&r["radar"]["samples"]);
    assert_eq!(samples, 1501, "1.5 s at 1 kHz from t = 0: {r}");
    assert_eq!(u(&r["radar"]["received"]), samples);
    assert_eq!(r["radar"]["finished"], true);
    assert_eq!(r["complete"], true);
    assert_eq!(r["run_id"], run.as_str());
    assert_eq!(r["scenario"], "lane_change");
    assert_eq!(f(&r["radar"]["rate_hz"]), 1000.0);
    let wl = &r["radar"]["wake_lateness_us"];
    assert!(
        f(&wl["p50"]) <= f(&wl["p99"]) && f(&wl["p99"]) <= f(&wl["max"]),
        "{wl}"
    );

    for (name, algo) in [("ycoo", Algo::Ycoo), ("luenberger", Algo::Luenberger)] {
        let e = &r["estimators"][name];
        assert_eq!(e["algo"], name);
        assert_eq!(u(&e["estimates"]), samples, "{name}: {e}");
        assert_eq!(u(&e["missing"]), 0, "{name}");
        assert_eq!(u(&e["duplicates"]), 0, "{name}");
        assert_eq!(u(&e["out_of_order"]), 0, "{name}");
        assert_eq!(u(&e["paired"]), samples, "{name}");
        assert_eq!(u(&e["first_seq"]), 0);
        assert_eq!(u(&e["last_seq"]), samples - 1);
        assert_eq!(u(&e["latency_us"]["samples"]), samples);
        assert_ordered(name, &e["latency_us"]);
        assert_ordered(name, &e["receipt_latency_us"]);
        // An estimate is received after it is published.
        assert!(f(&e["receipt_latency_us"]["p50"]) >= f(&e["latency_us"]["p50"]));
        let c = &e["compute_ns"];
        assert!(u(&c["p50"]) > 0 && u(&c["p50"]) <= u(&c["p99"]) && u(&c["p99"]) <= u(&c["max"]));
        assert!(u(&e["deadline_misses"]) <= samples);
        assert!(f(&e["cpu_percent"]) >= 0.0, "{name}: {e}");

        // The bound: the live estimator sees exactly the offline inputs (same truth, same noise
        // stream, same configuration, one estimate per radar instant, none lost), so its errors
        // must be those of the offline run up to floating-point summation order.
        let off = offline_errors(algo, "lane_change", 1000.0, samples, NoiseSpec::paper(), 7);
        for (key, offline) in [
            ("pos_m", off.rms_pos_m),
            ("v_mps", off.rms_v_mps),
            ("psi_deg", off.rms_psi_deg),
        ] {
            let live = f(&e["rms"][key]);
            assert!(
                (live - offline).abs() <= 1e-9 * (1.0 + offline),
                "{name} rms {key}: live {live} offline {offline}"
            );
        }
        assert!((f(&e["max_err"]["pos_m"]) - off.max_pos_m).abs() <= 1e-9 * (1.0 + off.max_pos_m));
    }

    for proc_name in ["monitor", "sensor-emulator", "ycoo", "luenberger"] {
        let pr = &r["processes"][proc_name];
        assert!(u(&pr["pid"]) > 0, "{proc_name}: {pr}");
        assert!(u(&pr["max_rss_kib"]) > 0, "{proc_name}: {pr}");
    }
    let cores = r["cores"].as_object().expect("cores");
    assert!(!cores.is_empty());
    for (cpu, c) in cores {
        let b = f(&c["busy_percent"]);
        assert!((0.0..=100.0).contains(&b), "cpu {cpu}: {b}");
    }

    let csv = std::fs::read_to_string(p.out_dir().join("samples.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, 1 + 2 * samples);
    assert!(p.out_dir().join("summary.txt").exists());
    // Every process ended cleanly: none of the run's services is left.
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}

#[test]
fn estimators_can_join_and_leave_while_the_run_goes_on() {
    let mut p = Pipeline::new("join");
    let run = p.run_id.clone();
    let out = p.out_dir().to_string_lossy().into_owned();
    p.spawn(
        "monitor",
        "monitor",
        &[
            "--run-id",
            &run,
            "--out",
            &out,
            "--quiet",
            "--timeout-s",
            "100",
        ],
    );
    let est = |name: &'static str| {
        vec![
            "--algo",
            "luenberger",
            "--name",
            name,
            "--run-id",
            run.as_str(),
            "--scenario",
            "lane_change",
        ]
    };
    p.spawn("early", "estimator-run", &est("early"));
    p.spawn(
        "emulator",
        "sensor-emulator",
        &[
            "--run-id",
            &run,
            "--duration",
            "3",
            "--noise",
            "none",
            "--wait-for-subscribers",
            "2",
        ],
    );
    std::thread::sleep(Duration::from_millis(1000));
    // The late one busy-polls (`--wait spin`), so both wait strategies are exercised.
    let mut late_args = est("late");
    late_args.extend(["--wait", "spin"]);
    p.spawn("late", "estimator-run", &late_args);
    std::thread::sleep(Duration::from_millis(1000));
    assert_eq!(p.stop("early"), 0, "{}", p.log("early"));
    assert_eq!(p.wait("emulator", LONG), 0, "{}", p.log("emulator"));
    // 4: the report is written but incomplete (the early estimator left).
    assert_eq!(p.wait("monitor", LONG), 4, "{}", p.log("monitor"));
    assert_eq!(p.stop("late"), 0);

    let r = p.report();
    let samples = u(&r["radar"]["samples"]);
    assert_eq!(samples, 3001);
    assert_eq!(r["complete"], false);
    let early = &r["estimators"]["early"];
    let late = &r["estimators"]["late"];
    assert_eq!(u(&early["first_seq"]), 0);
    assert!(u(&early["last_seq"]) < samples - 1, "{early}");
    assert_eq!(u(&early["missing"]), samples - 1 - u(&early["last_seq"]));
    assert_eq!(u(&early["estimates"]), u(&early["last_seq"]) + 1);
    assert!(u(&late["first_seq"]) > 0, "{late}");
    assert_eq!(u(&late["last_seq"]), samples - 1);
    assert_eq!(u(&late["missing"]), 0, "{late}");
    assert_eq!(u(&late["estimates"]), samples - u(&late["first_seq"]));
    assert!(services_of(&run).is_empty());
}

#[test]
fn a_killed_process_leaves_resources_that_clean_removes() {
    let mut p = Pipeline::new("kill");
    let run = p.run_id.clone();
    p.spawn(
        "victim",
        "estimator-run",
        &[
            "--algo",
            "luenberger",
            "--run-id",
            &run,
            "--init",
            "0,0,10,0",
        ],
    );
    let since = std::time::Instant::now();
    while services_of(&run).len() < 2 {
        assert!(
            since.elapsed() < LONG,
            "the estimator never opened its services"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    p.signal("victim", libc::SIGKILL);
    p.wait("victim", LONG);
    // A SIGKILL leaves the node and its services behind (unless a node created meanwhile by a
    // concurrent test already cleaned them: iceoryx2 cleans dead nodes on node creation), so
    // only the end state is asserted: after `clean`, nothing of the run is left.
    let out = std::process::Command::new(bin("pipeline-tool"))
        .args(["clean", "--run-id", &run])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}

#[test]
fn bad_input_is_exit_code_2_with_the_culprit_named() {
    let est = std::process::Command::new(bin("estimator-run"))
        .args(["--algo", "kalman", "--run-id", "bad", "--init", "0,0,1,0"])
        .output()
        .unwrap();
    assert_eq!(est.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&est.stderr).contains("kalman"));
    let init = std::process::Command::new(bin("estimator-run"))
        .args([
            "--algo",
            "luenberger",
            "--run-id",
            "bad",
            "--init",
            "0,0,x,0",
        ])
        .output()
        .unwrap();
    assert_eq!(init.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&init.stderr).contains("V"));
    let emu = std::process::Command::new(bin("sensor-emulator"))
        .args(["--run-id", "bad", "--scenario", "no_such_scenario"])
        .output()
        .unwrap();
    assert_eq!(emu.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&emu.stderr).contains("no_such_scenario"));
}
