//! The emulator never waits for a slow subscriber, and a CSV replay runs through the same
//! pipeline. Checked from report.json; no timing thresholds.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::time::Duration;

use estimator_core::estimate::Algo;
use pipeline_tests::{estimator_label, services_of, Signal, TestRun, EMULATOR, MONITOR};
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::radar_csv::{radar_rows_from_truth, write_radar_csv};
use vehicle::scenario::Scenario;

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(u64::MAX)
}

#[test]
fn a_stalled_estimator_never_blocks_the_emulator_or_the_others() {
    let mut t = TestRun::new("stall");
    t.estimator_args(&["--scenario", "lane_change"]);
    t.estimator("steady", Algo::Luenberger);
    t.estimator("stalled", Algo::Luenberger).expected = false;
    t.emulator(&["--duration", "4.5", "--noise", "none"]);
    let mut p = t.start();
    let (steady, stalled) = (estimator_label("steady"), estimator_label("stalled"));
    std::thread::sleep(Duration::from_millis(700));
    // Stopped for far longer than its radar buffer (pipeline_ipc::services::STALL_SAMPLES, 2.05 s
    // at 1 kHz) lasts.
    p.signal(&stalled, Signal::Stop).expect("stalled");
    std::thread::sleep(Duration::from_millis(3000));
    p.signal(&stalled, Signal::Cont).expect("stalled");
    assert_eq!(p.wait_code(EMULATOR), 0, "{}", p.log(EMULATOR));
    assert_eq!(
        p.wait_code(MONITOR),
        4,
        "incomplete: 'stalled' lost samples"
    );
    assert_eq!(p.stop_code(&steady), 0, "{}", p.log(&steady));
    assert_eq!(p.stop_code(&stalled), 0, "{}", p.log(&stalled));

    let r = p.report();
    let samples = u(&r["radar"]["samples"]);
    assert_eq!(samples, 4501, "the emulator published every sample");
    let steady = &r["estimators"]["steady"];
    assert_eq!(u(&steady["estimates"]), samples);
    assert_eq!(u(&steady["missing"]), 0);
    let stalled = &r["estimators"]["stalled"];
    assert!(u(&stalled["missing"]) > 0, "{stalled}");
    assert_eq!(u(&stalled["estimates"]) + u(&stalled["missing"]), samples);
    // After the stall it caught up with the newest samples and answered the last one.
    assert_eq!(u(&stalled["last_seq"]), samples - 1);
    assert!(services_of(p.run_id()).is_empty());
}

#[test]
fn a_measurement_csv_is_replayed_through_the_pipeline() {
    let scenario = Scenario::paper("lane_change").unwrap();
    let truth = scenario.truth(1e-4, 1.0).unwrap();
    let mut noise = RadarNoise::new(NoiseSpec::paper(), 1e-3, 3).unwrap();
    let mut rows = radar_rows_from_truth(&scenario, &truth, 10, &mut noise);
    rows.truncate(800);
    let mut t = TestRun::new("csv");
    let csv = t.out_dir().join("radar.csv");
    write_radar_csv(&csv, &rows).unwrap();
    let init = scenario.init_state();
    let init = format!("{},{},{},{}", init.x_m, init.y_m, init.v_mps, init.psi_rad);
    t.estimator_args(&["--init", &init]);
    t.estimator("luenberger", Algo::Luenberger);
    t.emulator(&["--csv", &csv.to_string_lossy()]);
    let mut p = t.start();
    p.finish_ok();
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
    assert!(services_of(p.run_id()).is_empty());
}
