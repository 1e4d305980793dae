//! The emulator never waits for a slow subscriber, and a CSV replay runs through the same
//! pipeline. Checked from report.json; no timing thresholds.

use std::time::Duration;

use pipeline_tests::{services_of, Pipeline};
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::radar_csv::{radar_rows_from_truth, write_radar_csv};
use vehicle::scenario::Scenario;

const LONG: Duration = Duration::from_secs(120);

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

#[test]
fn a_stalled_estimator_never_blocks_the_emulator_or_the_others() {
    let mut p = Pipeline::new("stall");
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
            "steady",
            "--quiet",
            "--timeout-s",
            "100",
        ],
    );
    for name in ["steady", "stalled"] {
        p.spawn(
            name,
            "estimator-run",
            &[
                "--algo",
                "luenberger",
                "--name",
                name,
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
            "--duration",
            "3",
            "--noise",
            "none",
            "--wait-for-subscribers",
            "3",
        ],
    );
    std::thread::sleep(Duration::from_millis(700));
    // Stopped for far longer than its 64-sample radar buffer lasts at 1 kHz.
    p.signal("stalled", libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1200));
    p.signal("stalled", libc::SIGCONT);
    assert_eq!(p.wait("emulator", LONG), 0, "{}", p.log("emulator"));
    assert_eq!(
        p.wait("monitor", LONG),
        4,
        "incomplete: 'stalled' lost samples"
    );
    assert_eq!(p.stop("steady"), 0);
    assert_eq!(p.stop("stalled"), 0);

    let r = p.report();
    let samples = u(&r["radar"]["samples"]);
    assert_eq!(samples, 3001, "the emulator published every sample");
    let steady = &r["estimators"]["steady"];
    assert_eq!(u(&steady["estimates"]), samples);
    assert_eq!(u(&steady["missing"]), 0);
    let stalled = &r["estimators"]["stalled"];
    assert!(u(&stalled["missing"]) > 0, "{stalled}");
    assert_eq!(u(&stalled["estimates"]) + u(&stalled["missing"]), samples);
    // After the stall it caught up with the newest samples and answered the last one.
    assert_eq!(u(&stalled["last_seq"]), samples - 1);
    assert!(services_of(&run).is_empty());
}

#[test]
fn a_measurement_csv_is_replayed_through_the_pipeline() {
    let scenario = Scenario::paper("lane_change").unwrap();
    let truth = scenario.truth(1e-4, 1.0).unwrap();
    let mut noise = RadarNoise::new(NoiseSpec::paper(), 1e-3, 3).unwrap();
    let mut rows = radar_rows_from_truth(&scenario, &truth, 10, &mut noise);
    rows.truncate(800);
    let mut p = Pipeline::new("csv");
    let csv = p.out_dir().join("radar.csv");
    write_radar_csv(&csv, &rows).unwrap();
    let run = p.run_id.clone();
    let out = p.out_dir().to_string_lossy().into_owned();
    let init = scenario.init_state();
    let init = format!("{},{},{},{}", init.x_m, init.y_m, init.v_mps, init.psi_rad);
    p.spawn(
        "monitor",
        "monitor",
        &[
            "--run-id",
            &run,
            "--out",
            &out,
            "--expect-estimators",
            "luenberger",
            "--quiet",
            "--timeout-s",
            "100",
        ],
    );
    p.spawn(
        "luenberger",
        "estimator-run",
        &["--algo", "luenberger", "--run-id", &run, "--init", &init],
    );
    p.spawn(
        "emulator",
        "sensor-emulator",
        &[
            "--run-id",
            &run,
            "--csv",
            &csv.to_string_lossy(),
            "--wait-for-subscribers",
            "2",
        ],
    );
    assert_eq!(p.wait("emulator", LONG), 0, "{}", p.log("emulator"));
    assert_eq!(p.wait("monitor", LONG), 0, "{}", p.log("monitor"));
    assert_eq!(p.stop("luenberger"), 0);
    let r = p.report();
    assert_eq!(u(&r["radar"]["samples"]), 800);
    assert_eq!(r["scenario"], "radar.csv");
    let e = &r["estimators"]["luenberger"];
    assert_eq!(u(&e["estimates"]), 800);
    assert_eq!(u(&e["missing"]), 0);
    // No truth in a CSV: nothing is paired, so no error statistics.
    assert_eq!(u(&e["paired"]), 0);
    assert_eq!(u(&e["unpaired"]), 800);
    assert!(e["rms"]["pos_m"].is_null());
    // The replayed estimates are still written out, one row each, with NaN truth.
    let csv = std::fs::read_to_string(p.out_dir().join("samples.csv")).unwrap();
    assert_eq!(csv.lines().count(), 801);
    assert!(services_of(&run).is_empty());
}
