//! The real processes (sensor-emulator, estimator-run, monitor) on short scenarios, checked from
//! report.json. No timing thresholds: every check is about what arrived and what it says.
//! Each test has its own run id and starts its processes through the launcher
//! (`pipeline_tests::TestRun`), whose guard stops them and cleans the run's iceoryx2 resources
//! even when the test fails.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::time::Duration;

use estimator_core::estimate::Algo;
use pipeline_ops::launcher::EstimatorSpec;
use pipeline_tests::{
    bin, estimator_label, offline_errors, run_id, services_of, strings, Signal, TestRun, EMULATOR,
    LONG, MONITOR,
};
use vehicle::noise::NoiseSpec;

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
    let mut t = TestRun::new("all");
    t.estimator("ycoo", Algo::Ycoo);
    t.estimator("luenberger", Algo::Luenberger);
    t.estimator_args(&["--scenario", "lane_change"]);
    t.emulator(&[
        "--scenario",
        "lane_change",
        "--duration",
        "1.5",
        "--noise",
        "paper",
        "--seed",
        "7",
    ]);
    let run = t.spec.run_id.clone();
    let mut p = t.start();
    // Every process ended cleanly and the monitor judged the run complete (exit 0).
    p.finish_ok();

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
    let mut t = TestRun::new("join");
    t.estimator_args(&["--scenario", "lane_change"]);
    t.estimator("early", Algo::Luenberger).expected = false;
    t.emulator(&["--duration", "3", "--noise", "none"]);
    let mut p = t.start();
    std::thread::sleep(Duration::from_millis(1000));
    // The late one busy-polls (`--wait spin`), so both wait strategies are exercised.
    let late = EstimatorSpec {
        expected: false,
        args: strings(&["--wait", "spin"]),
        ..EstimatorSpec::new("late", Algo::Luenberger)
    };
    p.spawn_estimator(&late)
        .expect("starting the late estimator");
    std::thread::sleep(Duration::from_millis(1000));
    let (early, late) = (estimator_label("early"), estimator_label("late"));
    assert_eq!(p.stop_code(&early), 0, "{}", p.log(&early));
    assert_eq!(p.wait_code(EMULATOR), 0, "{}", p.log(EMULATOR));
    // 4: the report is written but incomplete (the early estimator left).
    assert_eq!(p.wait_code(MONITOR), 4, "{}", p.log(MONITOR));
    assert_eq!(p.stop_code(&late), 0, "{}", p.log(&late));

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
    assert!(services_of(p.run_id()).is_empty());
}

#[test]
fn a_killed_process_leaves_resources_that_clean_removes() {
    let mut p = TestRun::new("kill").bare();
    let run = p.run_id().clone();
    let victim = EstimatorSpec {
        args: strings(&["--init", "0,0,10,0"]),
        ..EstimatorSpec::new("victim", Algo::Luenberger)
    };
    p.spawn_estimator(&victim).expect("starting the victim");
    let since = std::time::Instant::now();
    while services_of(&run).len() < 2 {
        assert!(
            since.elapsed() < LONG,
            "the estimator never opened its services"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let label = estimator_label("victim");
    p.signal(&label, Signal::Kill).expect("the victim");
    p.wait_code(&label);
    // A SIGKILL leaves the node and its services behind (unless a node created meanwhile by a
    // concurrent test already cleaned them: iceoryx2 cleans dead nodes on node creation), so
    // only the end state is asserted: after `clean`, nothing of the run is left.
    let out = std::process::Command::new(bin("pipeline-tool"))
        .args(["clean", "--run-id", run.as_str()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}

/// Runs `binary args` and asserts exit code 2 with `culprit` named on stderr.
fn refused(binary: &str, args: &[&str], culprit: &str) {
    let out = std::process::Command::new(bin(binary))
        .args(args)
        .output()
        .expect("running the binary");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{binary} {args:?}: {stderr}");
    assert!(stderr.contains(culprit), "{binary} {args:?}: {stderr}");
}

#[test]
fn bad_input_is_exit_code_2_with_the_culprit_named() {
    // Each refused before it opens anything; still a run id of its own.
    let run = run_id("bad");
    let run = run.as_str();
    let cases: [(&str, Vec<&str>, &str); 9] = [
        (
            "estimator-run",
            vec!["--algo", "kalman", "--init", "0,0,1,0"],
            "kalman",
        ),
        (
            "estimator-run",
            vec!["--algo", "luenberger", "--init", "0,0,x,0"],
            "V",
        ),
        (
            "estimator-run",
            vec!["--algo", "ycoo-robust", "--robust-design", "hybrid"],
            "--robust-design",
        ),
        (
            "sensor-emulator",
            vec!["--scenario", "no_such_scenario"],
            "no_such_scenario",
        ),
        ("sensor-emulator", vec!["--noise", "loud"], "loud"),
        // The launcher refuses before it starts anything.
        (
            "pipeline-launch",
            vec!["--estimators", "ekf,kalman"],
            "kalman",
        ),
        (
            "pipeline-launch",
            vec!["--estimators", "a=ekf,a=imm"],
            "'a'",
        ),
        ("pipeline-launch", vec!["--noise", "loud"], "loud"),
        ("pipeline-launch", vec!["--dt", "x"], "--dt"),
    ];
    for (binary, args, culprit) in cases {
        refused(binary, &[&["--run-id", run][..], &args].concat(), culprit);
    }
    refused("pipeline-launch", &["--run-id", "a/b"], "a/b");
}

/// `pipeline-launch` with an extra peer process after `--` (what `bench/peers/live.sh` does with
/// its Python peer; here another estimator-run stands in for it): the emulator waits for it, the
/// monitor expects it, and the run is complete.
#[test]
fn pipeline_launch_runs_an_extra_peer_like_any_estimator() {
    let out = tempfile::tempdir().expect("temp dir");
    let run = run_id("peer");
    let peer = bin("estimator-run");
    let result = std::process::Command::new(bin("pipeline-launch"))
        .args(["--run-id", run.as_str(), "--duration", "1", "--no-pin"])
        .args(["--estimators", "luenberger", "--rate-hz", "100", "--out"])
        .arg(out.path())
        .args(["--peer-name", "stand-in", "--"])
        .arg(&peer)
        .args([
            "--algo",
            "ekf",
            "--name",
            "stand-in",
            "--run-id",
            run.as_str(),
        ])
        .args(["--scenario", "lane_change", "--rate-hz", "100"])
        .output()
        .expect("running pipeline-launch");
    let stdout = String::from_utf8_lossy(&result.stdout);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(0), "{stdout}\n{stderr}");
    let text = std::fs::read_to_string(out.path().join("report.json")).expect("report.json");
    let r: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(r["complete"], true, "{r}");
    for name in ["luenberger", "stand-in"] {
        assert_eq!(u(&r["estimators"][name]["estimates"]), 101, "{name}: {r}");
        assert!(out.path().join(format!("estimator-{name}.log")).exists());
    }
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}
