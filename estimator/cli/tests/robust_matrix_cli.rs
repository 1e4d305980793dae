//! `estimator matrix --quick` end to end (the CI-sized subset, cut to 3 s so that a debug build
//! stays fast): the JSON has one cell per (rate, noise, scenario, estimator) with the documented
//! fields, and the estimators that acquire from measurements never diverge in it.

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
