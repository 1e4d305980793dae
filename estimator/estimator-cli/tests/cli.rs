//! The `estimator` binary end to end: the lab's tables, replay, and bad input (exit code 2, a
//! message naming file, line and field, and no output file left behind).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::{Path, PathBuf};

use serde_json::Value;
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::radar_csv::{radar_rows_from_truth, write_radar_csv};
use vehicle::scenario::Scenario;

mod common;
use common::{estimator, path_str, stderr};

/// Writes the radar CSV of a paper scenario, `seconds` long, at `stride` truth steps.
fn scenario_csv(dir: &Path, name: &str, seconds: f64, stride: usize, noise: NoiseSpec) -> PathBuf {
    let mut s = Scenario::paper(name).expect("scenario");
    s.duration_s = seconds;
    let truth = s.truth(1e-4, 1.0).expect("truth");
    let mut rng = RadarNoise::new(noise, 1e-4 * stride as f64, 3).expect("noise");
    let rows = radar_rows_from_truth(&s, &truth, stride, &mut rng);
    let path = dir.join(format!("{name}.csv"));
    write_radar_csv(&path, &rows).expect("write csv");
    path
}

#[test]
fn tables_reproduce_the_papers_headline_with_known_inputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let json = dir.path().join("tables.json");
    let out = estimator(&[
        "tables",
        "--runs",
        "3",
        "--noise",
        "paper",
        "--luenberger-inputs",
        "known",
        "--json",
        path_str(&json),
    ]);
    assert!(out.status.success(), "tables failed: {}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for table in ["Table V", "Table VI", "Table VII", "Table VIII", "Table IX"] {
        assert!(
            text.contains(table),
            "{table} missing from the printed report"
        );
    }
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).expect("json written"))
        .expect("valid json");
    let names = [
        "straight_line",
        "lane_change",
        "double_lane_change",
        "cross_traffic",
        "left_turn",
    ];
    for name in names {
        for algo in ["ycoo", "luenberger"] {
            let a = &r["scenarios"][name][algo];
            for stat in ["rms", "std", "mean_freq_hz"] {
                for key in ["pos_m", "psi_deg", "v_mps"] {
                    let v = a[stat][key].as_f64();
                    assert!(
                        v.is_some_and(|v| v.is_finite() && v >= 0.0),
                        "{name}/{algo}/{stat}/{key} = {:?}",
                        a[stat][key]
                    );
                }
            }
            assert_eq!(a["diverged_runs"].as_u64(), Some(0), "{name}/{algo}");
        }
        for way in ["welch_on_runs", "paper_way"] {
            let p = r["p_values"][name][way]["psi_deg"].as_f64();
            assert!(p.is_some_and(|p| (0.0..=1.0).contains(&p)), "{name} {way}");
        }
        // The paper's Luenberger psi RMS is 0.0599 deg (0.0627 on the left turn) with known inputs.
        let luen_psi = r["scenarios"][name]["luenberger"]["rms"]["psi_deg"]
            .as_f64()
            .unwrap_or(f64::NAN);
        assert!(
            (0.05..0.07).contains(&luen_psi),
            "{name}: Luenberger psi RMS {luen_psi} deg, paper about 0.06"
        );
    }
    // ... and the YCOO's is 2-3x lower on the lane scenarios.
    for name in ["straight_line", "lane_change", "double_lane_change"] {
        let y = r["scenarios"][name]["ycoo"]["rms"]["psi_deg"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let l = r["scenarios"][name]["luenberger"]["rms"]["psi_deg"]
            .as_f64()
            .unwrap_or(f64::NAN);
        assert!(
            l / y >= 2.0,
            "{name}: Luenberger/YCOO psi RMS ratio {}",
            l / y
        );
    }
    for scale in ["0.8", "1.0", "1.2"] {
        for algo in ["ycoo", "luenberger"] {
            let v = r["robustness"][scale][algo]["rms"]["psi_deg"].as_f64();
            assert!(v.is_some_and(f64::is_finite), "robustness {scale} {algo}");
        }
    }
}

#[test]
fn replay_writes_one_estimate_per_radar_row() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = scenario_csv(
        dir.path(),
        "double_lane_change",
        10.0,
        10,
        NoiseSpec::paper(),
    );
    let output = dir.path().join("est.csv");
    let s = Scenario::paper("double_lane_change").expect("scenario");
    let truth = s.truth(1e-4, 1.0).expect("truth");
    let init = format!(
        "{},{},{},{}",
        s.init.x_m, s.init.y_m, s.init.v_mps, s.init.psi_rad
    );
    for algo in ["ycoo", "luenberger"] {
        let out = estimator(&[
            "replay",
            "--algo",
            algo,
            "--input",
            path_str(&input),
            "--output",
            path_str(&output),
            "--init",
            &init,
        ]);
        assert!(out.status.success(), "{algo}: {}", stderr(&out));
        let text = std::fs::read_to_string(&output).expect("output");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("t,x,y,v,psi,delta_f,accel,w1,w2,w3,status")
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|f| f.parse().expect("number")).collect())
            .collect();
        assert_eq!(rows.len(), 10_001, "{algo}: one row per radar sample");
        assert!(rows.iter().all(|r| r.iter().all(|v| v.is_finite())));
        // Against truth (the lab's Table V level for this noise: cm in position, tenths of a
        // degree in psi, a few cm/s in V, with the Luenberger not knowing the inputs).
        let mut worst = [0.0_f64; 3];
        for (k, r) in rows.iter().enumerate().skip(1000) {
            let t = &truth.states[k * 10];
            assert!((r[0] - truth.t_s[k * 10]).abs() < 1e-9);
            worst[0] = worst[0].max((r[1] - t.x_m).hypot(r[2] - t.y_m));
            worst[1] = worst[1].max((r[4] - t.psi_rad).to_degrees().abs());
            worst[2] = worst[2].max((r[3] - t.v_mps).abs());
        }
        assert!(
            worst[0] < 0.05,
            "{algo}: position error up to {} m",
            worst[0]
        );
        assert!(worst[1] < 2.0, "{algo}: psi error up to {} deg", worst[1]);
        assert!(worst[2] < 0.2, "{algo}: V error up to {} m/s", worst[2]);
    }
}

#[test]
fn replay_runs_either_robust_design_and_refuses_an_unknown_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 100 Hz, the paper's noise: the rate the robust YCOO is built for.
    let input = scenario_csv(dir.path(), "lane_change", 8.0, 100, NoiseSpec::paper());
    let s = Scenario::paper("lane_change").expect("scenario");
    let truth = s.truth(1e-4, 1.0).expect("truth");
    let init = format!(
        "{},{},{},{}",
        s.init.x_m, s.init.y_m, s.init.v_mps, s.init.psi_rad
    );
    let mut outputs = Vec::new();
    for design in ["discrete", "continuous"] {
        let output = dir.path().join(format!("est-{design}.csv"));
        let out = estimator(&[
            "replay",
            "--algo",
            "ycoo-robust",
            "--robust-design",
            design,
            "--input",
            path_str(&input),
            "--output",
            path_str(&output),
            "--init",
            &init,
        ]);
        assert!(out.status.success(), "{design}: {}", stderr(&out));
        let text = std::fs::read_to_string(&output).expect("output");
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|f| f.parse().expect("number")).collect())
            .collect();
        assert_eq!(rows.len(), 801, "{design}: one row per radar sample");
        // After the first second the position stays within a few sigma of the truth.
        for (k, r) in rows.iter().enumerate().skip(100) {
            let t = &truth.states[k * 100];
            let err_m = (r[1] - t.x_m).hypot(r[2] - t.y_m);
            assert!(err_m < 1.0, "{design}: {err_m} m at row {k}");
        }
        outputs.push(text);
    }
    assert_ne!(
        outputs[0], outputs[1],
        "the two designs are different observers"
    );
    let unknown = estimator(&[
        "replay",
        "--algo",
        "ycoo-robust",
        "--robust-design",
        "hybrid",
        "--input",
        path_str(&input),
        "--output",
        path_str(&dir.path().join("never.csv")),
    ]);
    assert_eq!(unknown.status.code(), Some(2), "{}", stderr(&unknown));
    assert!(stderr(&unknown).contains("--robust-design"));
    assert!(!dir.path().join("never.csv").exists());
}

#[test]
fn a_diverging_replay_fails_and_leaves_no_file() {
    // docs/errata.md: the printed YCOO diverges with realistic radar noise (sigma 0.1 m at 1 kHz here):
    // its unbounded steering estimate passes the pole of tan() at 90 deg.
    let dir = tempfile::tempdir().expect("tempdir");
    let input = scenario_csv(
        dir.path(),
        "straight_line",
        10.0,
        10,
        NoiseSpec::Sigma { sigma_m: 0.1 },
    );
    let output = dir.path().join("est.csv");
    let out = estimator(&[
        "replay",
        "--algo",
        "ycoo",
        "--input",
        path_str(&input),
        "--output",
        path_str(&output),
        "--init",
        "0,3.5,10,0",
    ]);
    assert_eq!(out.status.code(), Some(1), "stderr: {}", stderr(&out));
    assert!(stderr(&out).contains("diverged at t ="), "{}", stderr(&out));
    assert!(
        !output.exists(),
        "a diverged run must not leave an output file"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn bad_input_exits_2_and_names_file_line_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("est.csv");
    let cases: [(&str, &str, &[&str]); 4] = [
        (
            "bad_number.csv",
            "t,x_meas,y_meas\n0,0,0\n0.1,abc,0\n",
            &["bad_number.csv", ":3", "x_meas"],
        ),
        (
            "missing_column.csv",
            "t,x,y_meas\n0,0,0\n",
            &["missing_column.csv", "x_meas"],
        ),
        (
            "backwards.csv",
            "t,x_meas,y_meas\n0,0,0\n0.2,1,0\n0.1,2,0\n",
            &["backwards.csv", ":4", "t"],
        ),
        ("empty.csv", "", &["empty.csv"]),
    ];
    for (name, content, needles) in cases {
        let input = dir.path().join(name);
        std::fs::write(&input, content).expect("write");
        let out = estimator(&[
            "replay",
            "--algo",
            "luenberger",
            "--input",
            path_str(&input),
            "--output",
            path_str(&output),
        ]);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr(&out));
        for needle in needles {
            assert!(
                stderr(&out).contains(needle),
                "{name}: '{needle}' not in: {}",
                stderr(&out)
            );
        }
        assert!(!output.exists(), "{name}: output file left behind");
    }
    let good = dir.path().join("good.csv");
    std::fs::write(&good, "t,x_meas,y_meas\n0,0,0\n0.1,1,0\n").expect("write");
    let unknown = estimator(&[
        "replay",
        "--algo",
        "kalman",
        "--input",
        path_str(&good),
        "--output",
        path_str(&output),
    ]);
    assert_eq!(unknown.status.code(), Some(2));
    assert!(stderr(&unknown).contains("kalman"));
    let bad_init = estimator(&[
        "replay",
        "--algo",
        "ycoo",
        "--input",
        path_str(&good),
        "--output",
        path_str(&output),
        "--init",
        "1,2,x,4",
    ]);
    assert_eq!(bad_init.status.code(), Some(2));
    assert!(
        stderr(&bad_init).contains("field V 'x'"),
        "{}",
        stderr(&bad_init)
    );
    let bad_scenario = dir.path().join("bad.json");
    std::fs::write(
        &bad_scenario,
        r#"{"scenarios":{"s":{"duration":-1,"init":{"X":0,"Y":0,"V":1,"psi_deg":0},"a":{"interp":"zoh","knots":[[0,0]]},"delta_deg":{"interp":"zoh","knots":[[0,0]]}}}}"#,
    )
    .expect("write");
    let json = dir.path().join("t.json");
    let tables = estimator(&[
        "tables",
        "--runs",
        "2",
        "--scenarios",
        path_str(&bad_scenario),
        "--json",
        path_str(&json),
    ]);
    assert_eq!(tables.status.code(), Some(2), "{}", stderr(&tables));
    assert!(stderr(&tables).contains("bad.json") && stderr(&tables).contains("duration"));
    assert!(!json.exists());
    assert!(!output.exists());
}

#[test]
fn tables_on_a_users_scenario_file_print_its_rows_and_an_empty_file_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("mine.json");
    std::fs::write(
        &file,
        r#"{"scenarios":{"my_turn":{"duration":1.0,"init":{"X":0,"Y":0,"V":10,"psi_deg":0},"a":{"interp":"zoh","knots":[[0,0]]},"delta_deg":{"interp":"zoh","knots":[[0,0],[0.5,2]]}}}}"#,
    )
    .expect("write");
    let out = estimator(&["tables", "--runs", "2", "--scenarios", path_str(&file)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let rows = text.lines().filter(|l| l.starts_with("my_turn")).count();
    assert!(rows >= 4, "Tables V-VIII need a my_turn row each:\n{text}");

    let empty = dir.path().join("empty.json");
    std::fs::write(&empty, r#"{"scenarios":{}}"#).expect("write");
    let out = estimator(&["tables", "--runs", "2", "--scenarios", path_str(&empty)]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("empty.json"), "{}", stderr(&out));
}
