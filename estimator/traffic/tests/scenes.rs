//! Scene files, the generator and the built-in scenes.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use traffic::builtin::{builtin, builtin_or_file, crossing, highway, scale_scene};
use traffic::fov::Sector;
use traffic::generate::{generate_scene, GenerateParams};
use traffic::scene::{Scene, SceneError, MAX_VEHICLES};
use traffic::scene_json::{from_json_str, load, save, to_json_string};
use traffic::{FieldOfView, ScanStream};

fn small_file(vehicles: &str) -> String {
    format!(
        r#"{{
  "format": "scenes-v1",
  "duration_s": 10,
  "radar": {{
    "fov": {{"rectangle": {{"x_min_m": 0, "x_max_m": 100, "y_min_m": 0, "y_max_m": 50}}}},
    "rate_hz": 10,
    "sigma_m": [0.3, 0.4],
    "p_detect": 0.9,
    "clutter_per_scan": 2
  }},
  "vehicles": [
{vehicles}
  ]
}}"#
    )
}

const V1: &str = r#"    {"id": 7, "t_enter_s": 0, "init": {"X": 1, "Y": 2, "V": 10, "psi_deg": 0},
     "a": {"interp": "zoh", "knots": [[0, 0]]}, "delta_deg": {"interp": "linear", "knots": [[0, 0], [2, 1]]}}"#;

fn invalid_at(e: SceneError) -> (Option<usize>, String, String) {
    match e {
        SceneError::Invalid {
            line,
            field,
            message,
            ..
        } => (line, field, message),
        other => panic!("expected Invalid, got {other}"),
    }
}

#[test]
fn a_small_file_parses_with_its_fields() {
    let s = from_json_str(&small_file(V1), "dir/small.json").unwrap();
    assert_eq!(s.name, "small");
    assert_eq!(s.vehicles.len(), 1);
    let v = &s.vehicles[0];
    assert_eq!((v.id, v.t_enter_s, v.t_leave_s), (7, 0.0, None));
    assert_eq!(v.scenario.duration_s, 10.0);
    assert_eq!((s.radar.sigma_x_m, s.radar.sigma_y_m), (0.3, 0.4));
    assert_eq!(s.n_scans(), 101);
    assert_eq!(s.truth_step_s(), 0.01);
}

#[test]
fn duplicate_ids_are_an_error_naming_the_line_and_field() {
    let v2 = V1.replace("\"t_enter_s\": 0", "\"t_enter_s\": 1");
    let text = small_file(&format!("{V1},\n{v2}"));
    let e = from_json_str(&text, "dup.json").unwrap_err();
    let msg = e.to_string();
    let (line, field, message) = invalid_at(e);
    assert_eq!(field, "vehicles[1].id");
    assert_eq!(line, Some(14), "{msg}");
    assert!(message.contains("duplicate vehicle id 7"), "{msg}");
    assert!(
        msg.starts_with("dup.json:14: field `vehicles[1].id`"),
        "{msg}"
    );
}

#[test]
fn huge_durations_and_bad_values_are_refused_before_any_work() {
    let text = small_file(V1).replace("\"duration_s\": 10", "\"duration_s\": 1e9");
    let (line, field, _) = invalid_at(from_json_str(&text, "long.json").unwrap_err());
    assert_eq!((line, field.as_str()), (Some(3), "duration_s"));
    let text = small_file(V1).replace("\"p_detect\": 0.9", "\"p_detect\": 1.5");
    let (line, field, _) = invalid_at(from_json_str(&text, "pd.json").unwrap_err());
    assert_eq!((line, field.as_str()), (Some(8), "radar.p_detect"));
    let text = small_file(V1).replace("[[0, 0], [2, 1]]", "[[0, 0], [0, 1]]");
    let (_, field, message) = invalid_at(from_json_str(&text, "k.json").unwrap_err());
    assert_eq!(field, "vehicles[0].delta_deg.knots[1]");
    assert!(message.contains("increase strictly"));
    let text = small_file(V1).replace("\"t_enter_s\": 0", "\"t_enter_s\": 0, \"t_leave_s\": 0");
    let (_, field, _) = invalid_at(from_json_str(&text, "l.json").unwrap_err());
    assert_eq!(field, "vehicles[0].t_leave_s");
}

#[test]
fn syntax_and_unknown_fields_are_json_errors_with_line_and_path() {
    let text = small_file(V1).replace("\"rate_hz\": 10", "\"rate_hz\": 10, \"colour\": 1");
    match from_json_str(&text, "u.json").unwrap_err() {
        SceneError::Json {
            line,
            path,
            message,
            ..
        } => {
            assert_eq!(line, 6);
            assert_eq!(path, "radar.colour");
            assert!(message.contains("unknown field"), "{message}");
        }
        other => panic!("{other}"),
    }
    let text = small_file(V1).replace("\"V\": 10", "\"V\": \"fast\"");
    match from_json_str(&text, "t.json").unwrap_err() {
        SceneError::Json { line, path, .. } => {
            assert_eq!(line, 12);
            assert_eq!(path, "vehicles[0].init.V");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn the_vehicle_count_is_capped() {
    let mut s = from_json_str(&small_file(V1), "cap.json").unwrap();
    let v = s.vehicles[0].clone();
    s.vehicles = (0..=MAX_VEHICLES as u64)
        .map(|id| {
            let mut w = v.clone();
            w.id = id;
            w
        })
        .collect();
    let (_, field, message) = invalid_at(s.validate().unwrap_err());
    assert_eq!(field, "vehicles");
    assert!(message.contains("limit"));
    let e = generate_scene(&GenerateParams::new(
        MAX_VEHICLES + 1,
        [100.0, 100.0],
        10.0,
        1,
    ));
    assert!(e.is_err());
}

#[test]
fn a_sector_field_of_view_parses() {
    let text = small_file(V1).replace(
        r#"{"rectangle": {"x_min_m": 0, "x_max_m": 100, "y_min_m": 0, "y_max_m": 50}}"#,
        r#"{"sector": {"x_m": 0, "y_m": 0, "range_max_m": 200, "azimuth_min_deg": -60, "azimuth_max_deg": 60}}"#,
    );
    let s = from_json_str(&text, "sector.json").unwrap();
    assert!(
        matches!(s.radar.fov, FieldOfView::Sector(Sector { range_min_m, .. }) if range_min_m == 0.0)
    );
    assert!(s.radar.fov.contains(100.0, 10.0));
    assert!(!s.radar.fov.contains(-100.0, 10.0));
}

fn assert_same_scene(a: &Scene, b: &Scene) {
    assert_eq!(a.name, b.name);
    assert_eq!(a.duration_s, b.duration_s);
    assert_eq!(a.radar, b.radar);
    assert_eq!(a.vehicles.len(), b.vehicles.len());
    for (x, y) in a.vehicles.iter().zip(&b.vehicles) {
        assert_eq!(
            (x.id, x.t_enter_s, x.t_leave_s),
            (y.id, y.t_enter_s, y.t_leave_s)
        );
        let (sx, sy) = (&x.scenario, &y.scenario);
        assert_eq!(sx.accel_mps2, sy.accel_mps2);
        assert_eq!(sx.delta_deg, sy.delta_deg);
        assert_eq!(sx.vehicle, sy.vehicle);
        assert_eq!(
            (sx.init.x_m, sx.init.y_m, sx.init.v_mps),
            (sy.init.x_m, sy.init.y_m, sy.init.v_mps)
        );
        assert!((sx.init.psi_rad - sy.init.psi_rad).abs() < 1e-12);
        assert!((sx.duration_s - sy.duration_s).abs() < 1e-9);
    }
}

#[test]
fn generated_scenes_round_trip_through_a_file() {
    let scene = generate_scene(&GenerateParams::new(40, [400.0, 300.0], 30.0, 5)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.json");
    save(&scene, &path).unwrap();
    let back = load(&path).unwrap();
    assert_same_scene(&scene, &back);
    // One vehicle per line.
    let text = to_json_string(&scene);
    assert_eq!(
        text.lines()
            .filter(|l| l.trim_start().starts_with("{\"id\""))
            .count(),
        40
    );
}

#[test]
fn the_generator_is_deterministic_with_entries_exits_and_close_passes() {
    let p = GenerateParams::new(60, [500.0, 500.0], 40.0, 11);
    let a = generate_scene(&p).unwrap();
    let b = generate_scene(&p).unwrap();
    assert_eq!(a, b);
    let c = generate_scene(&GenerateParams { seed: 12, ..p }).unwrap();
    assert_ne!(a, c);
    assert_eq!(a.vehicles.len(), 60);
    assert!(a.vehicles.iter().any(|v| v.t_enter_s > 0.0));
    assert!(a.vehicles.iter().any(|v| v.t_leave_s.is_some()));
    // Some pair of vehicles is within 3 m at some scan (their truth rows).
    let mut closest = f64::INFINITY;
    for scan in ScanStream::new(a, 1).unwrap() {
        let scan = scan.unwrap();
        for (i, r) in scan.truth.iter().enumerate() {
            for q in &scan.truth[i + 1..] {
                let d = (r.state.x_m - q.state.x_m).hypot(r.state.y_m - q.state.y_m);
                closest = closest.min(d);
            }
        }
    }
    assert!(closest < 3.0, "closest pass {closest} m");
}

#[test]
fn builtin_scenes_have_their_radar_parameters() {
    let c = crossing().unwrap();
    assert_eq!(c.vehicles.len(), 12);
    assert_eq!(
        (
            c.radar.rate_hz,
            c.radar.sigma_x_m,
            c.radar.p_detect,
            c.radar.clutter_per_scan
        ),
        (20.0, 0.3, 0.9, 8.0)
    );
    let h = highway().unwrap();
    assert_eq!(h.vehicles.len(), 60);
    assert_eq!(
        (
            h.radar.rate_hz,
            h.radar.sigma_x_m,
            h.radar.p_detect,
            h.radar.clutter_per_scan
        ),
        (10.0, 0.5, 0.95, 20.0)
    );
    let mut lanes: Vec<i64> = h
        .vehicles
        .iter()
        .map(|v| (v.scenario.init.y_m / 3.5).round() as i64)
        .collect();
    lanes.dedup();
    lanes.sort_unstable();
    lanes.dedup();
    assert_eq!(lanes, vec![0, 1, 2, 3]);
    for (name, radar) in [
        ("intersection", (10.0, 0.5, 0.9, 10.0)),
        ("stop-and-go", (10.0, 0.5, 0.9, 10.0)),
    ] {
        let s = builtin(name).unwrap();
        let r = s.radar;
        assert_eq!(s.name, name);
        assert_eq!(
            (r.rate_hz, r.sigma_x_m, r.p_detect, r.clutter_per_scan),
            radar
        );
    }
    let s100 = scale_scene(100, 10.0, 0).unwrap();
    let s400 = scale_scene(400, 10.0, 0).unwrap();
    assert!(
        (s100.radar.clutter_density_per_m2() - s400.radar.clutter_density_per_m2()).abs() < 1e-15
    );
    assert!((s400.radar.fov.area_m2() / s100.radar.fov.area_m2() - 4.0).abs() < 1e-9);
    assert_eq!(builtin("scale-100").unwrap().vehicles.len(), 100);
    assert!(builtin("scale-5").is_err());
    assert!(builtin("nowhere").is_err());
}

#[test]
fn command_line_scenes_load_by_name_file_or_rate_and_bad_ones_are_refused() {
    assert_eq!(
        builtin_or_file("crossing", None).unwrap().radar.rate_hz,
        20.0
    );
    let s = builtin_or_file("scale-100", Some(100.0)).unwrap();
    assert_eq!((s.vehicles.len(), s.radar.rate_hz), (100, 100.0));
    assert_eq!(
        builtin_or_file("scale-5", Some(10.0))
            .unwrap()
            .vehicles
            .len(),
        5
    );
    assert_eq!(
        builtin_or_file("crossing", Some(5.0))
            .unwrap()
            .radar
            .rate_hz,
        5.0
    );
    assert!(matches!(
        builtin_or_file("no-such-scene", None),
        Err(SceneError::UnknownScene { .. })
    ));
    for bad in [0.0, -1.0, f64::NAN, 1000.5] {
        match builtin_or_file("crossing", Some(bad)) {
            Err(e @ SceneError::RateOverride { .. }) => assert_eq!(
                e.to_string(),
                format!("--scene-rate-hz {bad} must be in (0, 1000]")
            ),
            other => panic!("{bad}: {:?}", other.map(|s| s.radar.rate_hz)),
        }
    }
    // Below the slowest radar: the override is validated like any scene.
    assert!(matches!(
        builtin_or_file("crossing", Some(1e-4)),
        Err(SceneError::Invalid { .. })
    ));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.json");
    std::fs::write(&path, small_file(V1)).unwrap();
    let arg = path.display().to_string();
    let s = builtin_or_file(&arg, Some(2.0)).unwrap();
    assert_eq!((s.name.as_str(), s.radar.rate_hz), ("mine", 2.0));
}

#[test]
fn crossing_turns_end_on_the_crossing_road() {
    // Left and right turners of the eastbound approach end up heading north and south, in the
    // right-hand lanes x = +1.75 (north) and x = -1.75 (south).
    let c = crossing().unwrap();
    let dt = c.truth_step_s();
    for (idx, want_psi, want_x) in [(1usize, 90.0f64, 1.75f64), (2, -90.0, -1.75)] {
        let v = &c.vehicles[idx];
        let steps = ((c.duration_s - v.t_enter_s - 2.0) / dt) as u64;
        let mut st = vehicle::scenario::TruthStepper::new(&v.scenario, dt, 1.0).unwrap();
        let mut passed = None;
        for _ in 0..steps {
            let s = st.next_sample().state;
            if passed.is_none() && s.y_m.abs() > 30.0 {
                passed = Some(s);
            }
        }
        let at = passed.expect("left the intersection");
        assert!((at.psi_rad.to_degrees() - want_psi).abs() < 1.0, "{at:?}");
        assert!((at.x_m - want_x).abs() < 1.0, "{at:?}");
    }
}
