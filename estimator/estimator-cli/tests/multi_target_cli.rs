//! `estimator traffic`, `estimator track` and `estimator track-eval` end to end: the built-in
//! `crossing` scene exported, tracked and scored; a scripted scene whose crossing pairs must keep
//! their ids; and bad input, which exits 2 naming the file, the line and the column.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{estimator, path_str, stderr};

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "failed: {}", stderr(&o));
    o
}

/// `track-eval --json` as a JSON value.
fn eval(tracks: &Path, truth: &Path) -> serde_json::Value {
    let o = ok(estimator(&[
        "track-eval",
        "--tracks",
        path_str(tracks),
        "--truth",
        path_str(truth),
        "--json",
    ]));
    serde_json::from_slice(&o.stdout).expect("track-eval prints JSON")
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn crossing_scene_export_track_and_eval() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (det, truth) = (dir.path().join("det.csv"), dir.path().join("truth.csv"));
    ok(estimator(&[
        "traffic",
        "export",
        "--scene",
        "crossing",
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
        "--seed",
        "2",
    ]));
    for algo in ["ekf", "imm"] {
        let tracks = dir.path().join(format!("{algo}.csv"));
        let o = ok(estimator(&[
            "track",
            "--algo",
            algo,
            "--input",
            path_str(&det),
            "--output",
            path_str(&tracks),
            "--meas-sigma-m",
            "0.3",
            "--p-detect",
            "0.9",
            "--clutter-per-scan",
            "8",
        ]));
        let err = stderr(&o);
        assert!(err.contains("601 scans"), "{err}");
        assert!(err.contains("time per scan: median"), "{err}");
        let e = eval(&tracks, &truth);
        // About 8 vehicles in view: perfect tracking scores about 8 x 0.3 m of localisation,
        // missing every vehicle 8 x 2.5 = 20 m.
        let g = num(&e, "mean_gospa_m");
        assert!(g < 3.0, "{algo}: mean GOSPA {g}: {e}");
        let parts =
            num(&e, "mean_localisation_m") + num(&e, "mean_missed_m") + num(&e, "mean_false_m");
        assert!((parts - g).abs() < 1e-9 * g.max(1.0), "{e}");
        assert!(num(&e, "scans") >= 500.0, "{e}");
        assert!(num(&e, "id_switches") <= 12.0, "{algo}: {e}");
    }
    // The text form.
    let o = ok(estimator(&[
        "track-eval",
        "--tracks",
        path_str(&dir.path().join("imm.csv")),
        "--truth",
        path_str(&truth),
    ]));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("GOSPA (p = 1, c = 5 m, alpha = 2)"), "{text}");
}

/// Three pairs that cross or pass close (1.4-3 m at closest), a little clutter, P_D 0.95.
const PAIRS_SCENE: &str = r#"{
  "format": "scenes-v1",
  "name": "pairs",
  "duration_s": 10.0,
  "radar": {"fov":{"rectangle":{"x_min_m":-60.0,"x_max_m":60.0,"y_min_m":-60.0,"y_max_m":60.0}},"rate_hz":10.0,"sigma_m":[0.3,0.3],"p_detect":0.95,"clutter_per_scan":2.0},
  "vehicles": [
    {"id":1,"t_enter_s":0.0,"init":{"X":-50.0,"Y":0.0,"V":12.0,"psi_deg":0.0},"a":{"interp":"zoh","knots":[[0.0,0.0]]},"delta_deg":{"interp":"zoh","knots":[[0.0,0.0]]}},
    {"id":2,"t_enter_s":0.0,"init":{"X":0.0,"Y":-52.0,"V":12.0,"psi_deg":90.0},"a":{"interp":"zoh","knots":[[0.0,0.0]]},"delta_deg":{"interp":"zoh","knots":[[0.0,0.0]]}},
    {"id":3,"t_enter_s":0.0,"init":{"X":-50.0,"Y":20.0,"V":10.0,"psi_deg":0.0},"a":{"interp":"zoh","knots":[[0.0,0.0]]},"delta_deg":{"interp":"zoh","knots":[[0.0,0.0]]}},
    {"id":4,"t_enter_s":0.0,"init":{"X":50.0,"Y":23.0,"V":10.0,"psi_deg":180.0},"a":{"interp":"zoh","knots":[[0.0,0.0]]},"delta_deg":{"interp":"zoh","knots":[[0.0,0.0]]}},
    {"id":5,"t_enter_s":0.0,"init":{"X":-40.0,"Y":-30.0,"V":11.0,"psi_deg":20.0},"a":{"interp":"zoh","knots":[[0.0,0.0]]},"delta_deg":{"interp":"zoh","knots":[[0.0,0.0]]}},
    {"id":6,"t_enter_s":0.0,"init":{"X":42.5,"Y":-30.0,"V":11.0,"psi_deg":160.0},"a":{"interp":"zoh","knots":[[0.0,0.0]]},"delta_deg":{"interp":"zoh","knots":[[0.0,0.0]]}}
  ]
}"#;

#[test]
fn crossing_pairs_keep_their_ids() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("pairs.json");
    std::fs::write(&scene, PAIRS_SCENE).expect("write scene");
    let (det, truth) = (dir.path().join("det.csv"), dir.path().join("truth.csv"));
    ok(estimator(&[
        "traffic",
        "export",
        "--scene",
        path_str(&scene),
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
    ]));
    for algo in ["ekf", "imm"] {
        let tracks = dir.path().join(format!("{algo}.csv"));
        ok(estimator(&[
            "track",
            "--algo",
            algo,
            "--input",
            path_str(&det),
            "--output",
            path_str(&tracks),
            "--meas-sigma-m",
            "0.3",
            "--p-detect",
            "0.95",
            "--clutter-per-scan",
            "2",
        ]));
        let e = eval(&tracks, &truth);
        assert_eq!(num(&e, "id_switches"), 0.0, "{algo}: {e}");
        assert_eq!(num(&e, "fragmentations"), 0.0, "{algo}: {e}");
        // Six vehicles in view almost all the time, each tracked within a metre.
        assert!(num(&e, "mean_gospa_m") < 4.0, "{algo}: {e}");
    }
}

fn track_exit(dir: &Path, csv: &str, algo: &str) -> (Output, std::path::PathBuf) {
    let input = dir.join("in.csv");
    std::fs::write(&input, csv).expect("write csv");
    let out = dir.join("tracks.csv");
    let o = estimator(&[
        "track",
        "--algo",
        algo,
        "--input",
        path_str(&input),
        "--output",
        path_str(&out),
    ]);
    (o, out)
}

#[test]
fn bad_detections_exit_2_naming_file_line_and_column_and_leave_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Malformed value: line 3, column y_meas.
    let (o, out) = track_exit(
        dir.path(),
        "t,x_meas,y_meas\n0.0,1.0,2.0\n0.1,1.0,abc\n",
        "ekf",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("in.csv:3") && err.contains("`y_meas`"),
        "{err}"
    );
    assert!(!out.exists());
    // Time going backwards names both lines.
    let (o, out) = track_exit(
        dir.path(),
        "t,x_meas,y_meas\n0.0,1.0,2.0\n0.2,1.0,2.0\n0.1,1.0,2.0\n",
        "imm",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("in.csv:4") && err.contains("time goes backwards") && err.contains("line 3"),
        "{err}"
    );
    assert!(!out.exists());
    // A missing column is named.
    let (o, _) = track_exit(dir.path(), "t,x,y\n0.0,1.0,2.0\n", "ekf");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no column `x_meas`"), "{}", stderr(&o));
}

#[test]
fn nan_detections_are_skipped_and_counted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut csv = String::from("t,x_meas,y_meas\n");
    for k in 0..20 {
        let t = f64::from(k) * 0.1;
        if k == 5 || k == 9 {
            csv.push_str(&format!("{t},NaN,NaN\n"));
        } else {
            csv.push_str(&format!("{t},{},0.0\n", 10.0 * t));
        }
    }
    csv.push_str("2.0,,\n");
    let (o, out) = track_exit(dir.path(), &csv, "ekf");
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("21 scans") && err.contains("3 NaN rows skipped"),
        "{err}"
    );
    // One vehicle tracked through the gaps: one track id in the output.
    let text = std::fs::read_to_string(&out).expect("tracks written");
    let ids: std::collections::BTreeSet<&str> = text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(1))
        .collect();
    assert_eq!(ids.len(), 1, "{text}");
}

#[test]
fn unknown_and_unsuitable_algorithms_exit_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = "t,x_meas,y_meas\n0.0,1.0,2.0\n";
    let (o, _) = track_exit(dir.path(), csv, "kalman");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for algo in ["ycoo", "luenberger"] {
        let (o, out) = track_exit(dir.path(), csv, algo);
        assert_eq!(o.status.code(), Some(2), "{algo}: {}", stderr(&o));
        assert!(stderr(&o).contains("cannot start tracks"), "{}", stderr(&o));
        assert!(!out.exists());
    }
}

#[test]
fn bad_scene_and_truth_inputs_exit_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (det, truth) = (dir.path().join("det.csv"), dir.path().join("truth.csv"));
    let o = estimator(&[
        "traffic",
        "export",
        "--scene",
        "roundabout",
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("unknown built-in scene 'roundabout'"));
    assert!(!det.exists() && !truth.exists());
    // A scene file with a bad value names the file, the line and the field.
    let scene = dir.path().join("bad.json");
    std::fs::write(
        &scene,
        PAIRS_SCENE.replace("\"rate_hz\":10.0", "\"rate_hz\":0.0"),
    )
    .expect("write scene");
    let o = estimator(&[
        "traffic",
        "export",
        "--scene",
        path_str(&scene),
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("bad.json:5") && stderr(&o).contains("radar.rate_hz"),
        "{}",
        stderr(&o)
    );
    // Truth with a duplicate id in one scan.
    std::fs::write(&truth, "t,id,x,y,v,psi\n0.0,1,0,0,1,0\n0.0,1,5,0,1,0\n").expect("write");
    let tracks = dir.path().join("tracks.csv");
    std::fs::write(&tracks, "t,track_id,x,y,v,psi\n0.0,7,0,0,1,0\n").expect("write");
    let o = estimator(&[
        "track-eval",
        "--tracks",
        path_str(&tracks),
        "--truth",
        path_str(&truth),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("truth.csv:3"), "{}", stderr(&o));
    // Generate: a bad area is refused by the flag parser (exit 2).
    let o = estimator(&[
        "traffic",
        "generate",
        "--vehicles",
        "3",
        "--area-m",
        "100",
        "--duration-s",
        "5",
        "--output",
        path_str(&dir.path().join("g.json")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn generate_writes_a_scene_that_exports() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("g.json");
    ok(estimator(&[
        "traffic",
        "generate",
        "--vehicles",
        "20",
        "--area-m",
        "300,200",
        "--duration-s",
        "5",
        "--seed",
        "4",
        "--output",
        path_str(&scene),
    ]));
    let (det, truth) = (dir.path().join("det.csv"), dir.path().join("truth.csv"));
    let o = ok(estimator(&[
        "traffic",
        "export",
        "--scene",
        path_str(&scene),
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
    ]));
    assert!(stderr(&o).contains("51 scans"), "{}", stderr(&o));
    let o = ok(estimator(&["traffic", "list"]));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("crossing") && text.contains("highway"),
        "{text}"
    );
    for name in ["intersection", "stop-and-go"] {
        assert!(text.contains(&format!("{name} ")), "{text}");
    }
}

#[test]
fn the_intersection_scene_exports_detections_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (det, truth) = (dir.path().join("d.csv"), dir.path().join("t.csv"));
    let o = ok(estimator(&[
        "traffic",
        "export",
        "--scene",
        "intersection",
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
    ]));
    assert!(stderr(&o).contains("801 scans"), "{}", stderr(&o));
    let text = std::fs::read_to_string(&truth).unwrap();
    assert!(text.starts_with("t,id,x,y,v,psi\n"));
    assert!(text.lines().count() > 10_000);
}

/// A two-vehicle FCD file of `steps` timesteps 0.1 s apart: one driving north at 10 m/s, one
/// east at 5 m/s.
fn fcd_text(steps: usize) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<fcd-export>\n");
    for k in 0..steps {
        let t = k as f64 * 0.1;
        s += &format!("  <timestep time=\"{t:.2}\">\n");
        s += &format!(
            "    <vehicle id=\"n\" x=\"10.0\" y=\"{:.3}\" angle=\"0.0\" type=\"car\" speed=\"10.0\"/>\n",
            10.0 + 10.0 * t
        );
        s += &format!(
            "    <vehicle id=\"e\" x=\"{:.3}\" y=\"30.0\" angle=\"90.0\" type=\"car\" speed=\"5.0\"/>\n",
            5.0 * t
        );
        s += "  </timestep>\n";
    }
    s + "</fcd-export>\n"
}

#[test]
fn import_fcd_writes_detections_and_truth_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let fcd = dir.path().join("fcd.xml");
    std::fs::write(&fcd, fcd_text(21)).unwrap();
    let (det, truth) = (dir.path().join("d.csv"), dir.path().join("t.csv"));
    let args = |fcd: &Path, extra: &[&str]| {
        let mut v = vec![
            "traffic".to_string(),
            "import-fcd".into(),
            "--fcd".into(),
            path_str(fcd).into(),
            "--detections".into(),
            path_str(&det).into(),
            "--truth".into(),
            path_str(&truth).into(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let run = |a: Vec<String>| estimator(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let o = ok(run(args(
        &fcd,
        &["--fov", "-10,50,0,60", "--p-detect", "1"],
    )));
    assert!(
        stderr(&o).contains("2 vehicles, 21 timesteps"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("21 scans"), "{}", stderr(&o));
    let text = std::fs::read_to_string(&truth).unwrap();
    let first: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    // Vehicle 1 heads north (psi = pi/2), its centre 2.5 m behind the bumper.
    assert_eq!(&first[..4], &["0.0", "1", "10.0", "7.5"]);
    let psi: f64 = first[5].parse().unwrap();
    assert!((psi - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert_eq!(text.lines().count(), 1 + 2 * 21);
    std::fs::remove_file(&det).unwrap();
    std::fs::remove_file(&truth).unwrap();
    // A bad attribute: exit 2 naming the file, line and attribute; nothing written.
    let bad = dir.path().join("bad.xml");
    std::fs::write(&bad, fcd_text(3).replace("y=\"30.0\"", "y=\"3O\"")).unwrap();
    let o = run(args(&bad, &[]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("bad.xml:5: <vehicle> attribute `y`: not a number: '3O'"),
        "{}",
        stderr(&o)
    );
    assert!(!det.exists() && !truth.exists());
    for flags in [
        &["--p-detect", "1.5"][..],
        &["--rate-hz", "0"],
        &["--fov", "1,0,0,1"],
        &["--begin-s", "99"],
        &["--type-length", "car"],
    ] {
        let o = run(args(&fcd, flags));
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {}", stderr(&o));
        assert!(!det.exists() && !truth.exists(), "{flags:?}");
    }
    let o = run(args(&dir.path().join("none.xml"), &[]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// The crossing scene exported into `dir` and tracked with `track_flags`: (truth, tracks).
fn tracked_crossing(dir: &Path, track_flags: &[&str]) -> (PathBuf, PathBuf) {
    let (det, truth) = (dir.join("det.csv"), dir.join("truth.csv"));
    let tracks = dir.join("tracks.csv");
    ok(estimator(&[
        "traffic",
        "export",
        "--scene",
        "crossing",
        "--detections",
        path_str(&det),
        "--truth",
        path_str(&truth),
    ]));
    let mut args = vec!["track"];
    args.extend_from_slice(track_flags);
    args.extend([
        "--input",
        path_str(&det),
        "--output",
        path_str(&tracks),
        "--meas-sigma-m",
        "0.3",
    ]);
    ok(estimator(&args));
    (truth, tracks)
}

#[test]
fn a_reader_that_goes_away_ends_the_output_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().expect("tempdir");
    let (truth, tracks) = tracked_crossing(dir.path(), &["--algo", "imm"]);
    // `track-eval ... | head -0`: the pipe's reader is gone before the first line is written.
    let mut child = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args([
            "track-eval",
            "--tracks",
            path_str(&tracks),
            "--truth",
            path_str(&truth),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawns");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("ends");
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    // Ended by SIGPIPE as a C tool is, or (if it wrote before the pipe closed) successfully.
    assert!(
        out.status.signal() == Some(13) || out.status.success(),
        "{:?}: {err}",
        out.status
    );
}

#[test]
fn plot_draws_the_tracks_over_the_truth_and_refuses_bad_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (truth, tracks) = tracked_crossing(dir.path(), &[]);
    let png = dir.path().join("run.png");
    let o = ok(estimator(&[
        "plot",
        "--tracks",
        path_str(&tracks),
        "--truth",
        path_str(&truth),
        "--output",
        path_str(&png),
    ]));
    let bytes = std::fs::read(&png).expect("the figure");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    assert!(stderr(&o).contains("vehicles"), "{}", stderr(&o));
    // A cut-off that is not positive, or a tracks file that is not there: exit 2, no figure.
    let bad = dir.path().join("bad.png");
    let missing = dir.path().join("missing.csv");
    for (flag, value, tracks_file) in [
        ("--gospa-c-m", "0", tracks.as_path()),
        ("--gospa-c-m", "5", missing.as_path()),
    ] {
        let o = estimator(&[
            "plot",
            "--tracks",
            path_str(tracks_file),
            "--truth",
            path_str(&truth),
            "--output",
            path_str(&bad),
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(!bad.exists(), "a half-written figure");
    }
}
