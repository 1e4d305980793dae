//! Every kind of bad scenario file gives an error naming the file, the scenario and the field.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use vehicle::scenario::{ScenarioError, ScenarioSet};

const GOOD: &str = r#"{
  "format": "scenarios-v1",
  "vehicle": {"L": 2.8, "lr": 1.45},
  "scenarios": {
    "ok": {
      "duration": 5.0,
      "model": "kinematic",
      "init": {"X": 0, "Y": 0, "V": 10, "psi_deg": 0},
      "a": {"interp": "zoh", "knots": [[0, 0.0]]},
      "delta_deg": {"interp": "linear", "knots": [[0, 0], [1, 2]]},
      "dropouts": [[1.0, 1.5]]
    }
  }
}"#;

fn err_of(text: &str) -> String {
    match ScenarioSet::from_json_str(text, "bad.json") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_mentions(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{p}` missing from: {msg}");
    }
}

#[test]
fn the_reference_text_is_valid() {
    let set = ScenarioSet::from_json_str(GOOD, "good.json").unwrap();
    assert_eq!(set.names(), ["ok"]);
    assert_eq!(set.scenarios[0].dropouts.len(), 1);
}

#[test]
fn unknown_interp() {
    let m = err_of(&GOOD.replace(r#""interp": "linear""#, r#""interp": "cubic""#));
    assert_mentions(
        &m,
        &["bad.json:10:", "scenario 'ok'", "delta_deg.interp", "cubic"],
    );
}

#[test]
fn knots_not_increasing() {
    let m = err_of(&GOOD.replace("[[0, 0], [1, 2]]", "[[0, 0], [1, 2], [1, 3]]"));
    assert_mentions(
        &m,
        &[
            "bad.json:10:",
            "scenario 'ok'",
            "delta_deg.knots[2]",
            "increase",
        ],
    );
    let m = err_of(&GOOD.replace("[[0, 0], [1, 2]]", "[]"));
    assert_mentions(
        &m,
        &[
            "bad.json:10:",
            "scenario 'ok'",
            "delta_deg.knots",
            "at least one",
        ],
    );
}

#[test]
fn non_finite_numbers() {
    // JSON has no NaN or infinity; an overflowing literal is the way one gets in.
    let m = err_of(&GOOD.replace(r#""V": 10"#, r#""V": 1e999"#));
    assert_mentions(&m, &["bad.json:8:", "scenario 'ok'", "init.V"]);
    let m = err_of(&GOOD.replace(r#""V": 10"#, r#""V": NaN"#));
    assert_mentions(&m, &["bad.json:8:"]);
}

#[test]
fn negative_or_zero_duration() {
    let m = err_of(&GOOD.replace(r#""duration": 5.0"#, r#""duration": -1"#));
    assert_mentions(&m, &["bad.json:6:", "scenario 'ok'", "duration", "-1"]);
    let m = err_of(&GOOD.replace(r#""duration": 5.0"#, r#""duration": 0"#));
    assert_mentions(&m, &["scenario 'ok'", "duration"]);
}

#[test]
fn a_duration_that_would_exhaust_memory_is_refused_before_any_truth() {
    for long in ["1e5", "1000", "600.5"] {
        let m = err_of(&GOOD.replace(r#""duration": 5.0"#, &format!(r#""duration": {long}"#)));
        assert_mentions(&m, &["bad.json:6:", "scenario 'ok'", "duration", "600"]);
    }
}

#[test]
fn unknown_model() {
    let m = err_of(&GOOD.replace(r#""model": "kinematic""#, r#""model": "magic""#));
    assert_mentions(&m, &["bad.json:7:", "scenario 'ok'", "model", "magic"]);
}

#[test]
fn missing_init_field() {
    let m = err_of(&GOOD.replace(r#", "psi_deg": 0"#, ""));
    assert_mentions(&m, &["bad.json:8:", "scenario 'ok'", "init", "psi_deg"]);
}

#[test]
fn unknown_fields_anywhere() {
    let m = err_of(&GOOD.replace(
        r#""model": "kinematic","#,
        r#""model": "kinematic", "durration": 3,"#,
    ));
    assert_mentions(&m, &["bad.json:7:", "scenario 'ok'", "durration"]);
    let m = err_of(&GOOD.replace(r#""lr": 1.45"#, r#""lr": 1.45, "lf": 1.35"#));
    assert_mentions(&m, &["bad.json:3:", "vehicle", "lf"]);
    let m = err_of(&GOOD.replace(r#""psi_deg": 0"#, r#""psi_deg": 0, "psi": 0"#));
    assert_mentions(&m, &["bad.json:8:", "init", "`psi`"]);
}

#[test]
fn empty_dropout_window() {
    let m = err_of(&GOOD.replace("[[1.0, 1.5]]", "[[1.0, 1.5], [2.0, 2.0]]"));
    assert_mentions(
        &m,
        &[
            "bad.json:11:",
            "scenario 'ok'",
            "dropouts[1]",
            "t0 must be < t1",
        ],
    );
}

#[test]
fn dynamic_block_rules() {
    let m = err_of(&GOOD.replace(
        r#""model": "kinematic","#,
        r#""model": "kinematic", "dynamic": {},"#,
    ));
    assert_mentions(&m, &["scenario 'ok'", "dynamic", "model"]);
    let m = err_of(&GOOD.replace(
        r#""model": "kinematic","#,
        r#""model": "dynamic", "dynamic": {"mass_kg": -5},"#,
    ));
    assert_mentions(
        &m,
        &["bad.json:7:", "scenario 'ok'", "dynamic.mass_kg", "-5"],
    );
    let m = err_of(&GOOD.replace(
        r#""model": "kinematic","#,
        r#""model": "dynamic", "dynamic": {"mass": 1500},"#,
    ));
    assert_mentions(&m, &["bad.json:7:", "scenario 'ok'", "mass"]);
}

#[test]
fn bad_vehicle_and_format() {
    let m = err_of(&GOOD.replace(r#""lr": 1.45"#, r#""lr": 3.0"#));
    assert_mentions(&m, &["bad.json:3:", "vehicle.lr", "3"]);
    let m = err_of(&GOOD.replace("scenarios-v1", "scenarios-v9"));
    assert_mentions(&m, &["bad.json:2:", "format", "scenarios-v9"]);
}

#[test]
fn syntax_errors_and_non_objects_have_a_line() {
    let m = err_of(&GOOD.replace(r#""duration": 5.0,"#, r#""duration": 5.0"#));
    assert_mentions(&m, &["bad.json:7:"]);
    assert_mentions(&err_of("[1, 2]"), &["bad.json:1:", "object"]);
}

#[test]
fn single_scenario_files_are_accepted_and_named() {
    let text = r#"{"format": "scenarios-v1", "name": "mine", "vehicle": {"L": 3.0, "lr": 1.5},
        "duration": 2, "init": {"X": 1, "Y": 2, "V": 3, "psi_deg": 90},
        "a": {"interp": "zoh", "knots": [[0, 0]]},
        "delta_deg": {"interp": "zoh", "knots": [[0, 0]]}}"#;
    let set = ScenarioSet::from_json_str(text, "dir/file.json").unwrap();
    assert_eq!(set.names(), ["mine"]);
    assert_eq!(set.scenarios[0].vehicle.wheelbase_m, 3.0);
    let unnamed = text.replace(r#""name": "mine", "#, "");
    let set = ScenarioSet::from_json_str(&unnamed, "dir/file.json").unwrap();
    assert_eq!(set.names(), ["file"]);
    // `name` is not allowed inside a set (the key is the name)
    let m = err_of(&GOOD.replace(r#""duration": 5.0,"#, r#""duration": 5.0, "name": "x","#));
    assert_mentions(&m, &["bad.json:6:", "scenario 'ok'", "name"]);
    // validation errors in a multi-line single-scenario file carry the line too
    let m = err_of(&text.replace(r#""duration": 2,"#, "\n\n\"duration\": -2,"));
    assert_mentions(&m, &["bad.json:4:", "scenario 'mine'", "duration"]);
}

#[test]
fn files_unknown_names_and_cli_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("set.json");
    std::fs::write(&path, GOOD).unwrap();
    let set = ScenarioSet::load(&path).unwrap();
    assert_eq!(set.origin, path.display().to_string());
    let e = set.get("missing").unwrap_err();
    assert!(matches!(e, ScenarioError::UnknownScenario { .. }));
    assert_mentions(&e.to_string(), &["missing", "ok", "set.json"]);

    let missing = dir.path().join("nope.json");
    let e = ScenarioSet::load(&missing).unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }));
    assert_mentions(&e.to_string(), &["nope.json"]);

    std::fs::write(&path, GOOD.replace(r#""V": 10"#, r#""V": "fast""#)).unwrap();
    assert_mentions(
        &ScenarioSet::load(&path).unwrap_err().to_string(),
        &["set.json:8:", "scenario 'ok'", "init.V"],
    );

    std::fs::write(&path, GOOD).unwrap();
    assert_eq!(ScenarioSet::from_cli("paper").unwrap().len(), 5);
    assert_eq!(ScenarioSet::from_cli("builtin").unwrap().len(), 9);
    assert_eq!(
        ScenarioSet::from_cli("left_turn").unwrap().names(),
        ["left_turn"]
    );
    assert_eq!(
        ScenarioSet::from_cli("full_loop").unwrap().names(),
        ["full_loop"]
    );
    let p = path.display().to_string();
    assert_eq!(ScenarioSet::from_cli(&p).unwrap().names(), ["ok"]);
    assert_eq!(
        ScenarioSet::from_cli(&format!("{p}#ok")).unwrap().names(),
        ["ok"]
    );
    assert!(ScenarioSet::from_cli(&format!("{p}#zz")).is_err());
    assert_mentions(
        &ScenarioSet::from_cli("left_trun").unwrap_err().to_string(),
        &["left_trun", "left_turn"],
    );
    // A run plays one scenario: a set of several is refused, naming them.
    assert_eq!(ScenarioSet::one_from_cli(&p).unwrap().name, "ok");
    assert_eq!(
        ScenarioSet::one_from_cli("left_turn").unwrap().name,
        "left_turn"
    );
    let several = ScenarioSet::one_from_cli("paper").unwrap_err();
    assert!(
        matches!(several, ScenarioError::NotOne { count: 5, .. }),
        "{several}"
    );
    assert_mentions(
        &several.to_string(),
        &["'paper' names 5 scenarios", "lane_change", "FILE#NAME"],
    );
}
