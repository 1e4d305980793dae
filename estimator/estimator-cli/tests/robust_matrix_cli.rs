//! `estimator matrix --quick` end to end (the CI-sized subset, cut to 3 s so that a debug build
//! stays fast): the JSON has one cell per (rate, noise, scenario, estimator) with the documented
//! fields, and the estimators that acquire from measurements never diverge in it; and
//! `--robust-design` selects the Youla design and the JSON says which; `estimator tradeoff`
//! writes its grid for both designs with finite RMS values and its figure.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::process::Command;

#[test]
fn quick_matrix_writes_every_cell_and_the_robust_estimators_do_not_diverge() {
    let dir = std::env::temp_dir().join(format!("robust-matrix-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let json = dir.join("matrix.json");
    let out = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args(["matrix", "--quick", "--max-duration-s", "3", "--json"])
        .arg(&json)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("== 10 Hz, noise paper"), "{text}");
    assert!(text.contains("Summary per estimator"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    assert_eq!(report["robust_design"], "discrete", "the default design");
    let cells = report["cells"].as_array().expect("cells");
    // 2 rates x 2 noises x 3 scenarios x 5 estimators
    assert_eq!(cells.len(), 60);
    for c in cells {
        for key in [
            "rate_hz",
            "noise",
            "scenario",
            "algo",
            "runs",
            "diverged_runs",
        ] {
            assert!(!c[key].is_null(), "{key} missing in {c}");
        }
        for key in ["pos_m", "psi_deg", "v_mps"] {
            assert!(c["rms"].get(key).is_some(), "rms.{key} missing in {c}");
        }
        let algo = c["algo"].as_str().unwrap_or_default();
        if ["ycoo-robust", "ekf", "imm"].contains(&algo) {
            assert_eq!(c["diverged_runs"], 0, "{c}");
            assert!(
                c["rms"]["pos_m"].as_f64().is_some_and(f64::is_finite),
                "{c}"
            );
        }
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args(["matrix", "--quick", "--rates", "0"])
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2), "a bad rate is bad input");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn robust_design_flag_selects_the_design_and_the_json_names_it() {
    let dir = std::env::temp_dir().join(format!("robust-matrix-design-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for design in ["continuous", "discrete"] {
        let json = dir.join(format!("matrix-{design}.json"));
        let out = Command::new(env!("CARGO_BIN_EXE_estimator"))
            .args([
                "matrix",
                "--quick",
                "--max-duration-s",
                "3",
                "--robust-design",
                design,
                "--algos",
                "ycoo-robust,ekf,imm",
                "--json",
            ])
            .arg(&json)
            .output()
            .expect("runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains(&format!("ycoo-robust design {design}")),
            "{text}"
        );
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
        assert_eq!(report["robust_design"], design);
        assert_eq!(report["robust_bandwidth_scale"], 1.0);
        let cells = report["cells"].as_array().expect("cells");
        // 2 rates x 2 noises x 3 scenarios x 3 estimators
        assert_eq!(cells.len(), 36);
        let robust: Vec<&serde_json::Value> = cells
            .iter()
            .filter(|c| c["algo"] == "ycoo-robust")
            .collect();
        assert_eq!(robust.len(), 12);
        for c in robust {
            assert_eq!(c["diverged_runs"], 0, "{design}: {c}");
            for key in ["pos_m", "psi_deg", "v_mps"] {
                assert!(
                    c["ratio_to_best_filter"][key]
                        .as_f64()
                        .is_some_and(f64::is_finite),
                    "{design}: ratio_to_best_filter.{key} in {c}"
                );
            }
        }
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args(["matrix", "--quick", "--robust-design", "hybrid"])
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2), "an unknown design is bad input");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tradeoff_writes_the_grid_for_both_designs_with_finite_rms_and_a_figure() {
    let dir = std::env::temp_dir().join(format!("robust-tradeoff-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let json = dir.join("tradeoff.json");
    let png = dir.join("tradeoff.png");
    let out = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args([
            "tradeoff",
            "--runs",
            "1",
            "--scales",
            "2,0.5,1",
            "--max-duration-s",
            "3",
            "--json",
        ])
        .arg(&json)
        .arg("--plot")
        .arg(&png)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    // the grid is sorted
    assert_eq!(report["scales"], serde_json::json!([0.5, 1.0, 2.0]));
    let cells = report["cells"].as_array().expect("cells");
    let names: Vec<(f64, &str, &str)> = cells
        .iter()
        .map(|c| {
            (
                c["rate_hz"].as_f64().unwrap_or(f64::NAN),
                c["noise"].as_str().unwrap_or_default(),
                c["scenario"].as_str().unwrap_or_default(),
            )
        })
        .collect();
    assert_eq!(
        names,
        [
            (10.0, "sigma=0.1m", "lane_change"),
            (100.0, "sigma=0.1m", "double_lane_change")
        ]
    );
    for c in cells {
        for key in ["pos_m", "psi_deg", "v_mps"] {
            let b = c["best_filter"][key].as_f64();
            assert!(b.is_some_and(|x| x.is_finite() && x > 0.0), "{key} in {c}");
        }
        let curves = c["curves"].as_array().expect("curves");
        let designs: Vec<&str> = curves.iter().filter_map(|k| k["design"].as_str()).collect();
        assert_eq!(designs, ["continuous", "discrete"]);
        for k in curves {
            let points = k["points"].as_array().expect("points");
            let scales: Vec<f64> = points
                .iter()
                .filter_map(|p| p["bandwidth_scale"].as_f64())
                .collect();
            assert_eq!(scales, [0.5, 1.0, 2.0], "{k}");
            for p in points {
                assert_eq!(p["diverged_runs"], 0, "{p}");
                for key in ["pos_m", "psi_deg", "v_mps"] {
                    assert!(
                        p["rms"][key].as_f64().is_some_and(f64::is_finite),
                        "rms.{key} in {p}"
                    );
                }
            }
        }
    }
    let bytes = std::fs::read(&png).expect("figure");
    assert_eq!(&bytes[1..4], b"PNG");
    let bad = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args(["tradeoff", "--scales", "0,1"])
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2), "a zero scale is bad input");
    let bad = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args(["tradeoff", "--cells", "10:paper"])
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2), "a malformed cell is bad input");
    let _ = std::fs::remove_dir_all(&dir);
}
