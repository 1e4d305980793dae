//! `estimator replay` against hostile files and flags: nothing is destroyed or left half-written,
//! no single row can make it run for hours, and every refusal is exit code 2 naming the culprit.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{estimator, path_str, stderr};

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A straight track at 100 Hz, `n` rows, with an optional gap of `gap_s` after row `n / 2`.
fn track_csv(path: &Path, n: usize, gap_s: f64) {
    let mut text = String::from("t,x_meas,y_meas\n");
    for k in 0..n {
        let mut t = k as f64 * 0.01;
        if k >= n / 2 {
            t += gap_s;
        }
        text.push_str(&format!("{t},{},{}\n", 10.0 * k as f64 * 0.01, 0.0));
    }
    std::fs::write(path, text).expect("write csv");
}

#[test]
fn output_equal_to_the_input_is_refused_and_the_input_survives() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("m.csv");
    track_csv(&input, 100, 0.0);
    let before = std::fs::read(&input).expect("read");
    let alias = dir.path().join(".").join("m.csv");
    let out = estimator(&[
        "replay",
        "--algo",
        "ekf",
        "--input",
        path_str(&input),
        "--output",
        path_str(&alias),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("is the input"), "{}", stderr(&out));
    assert_eq!(std::fs::read(&input).expect("read"), before);
    assert_eq!(entries(dir.path()), vec!["m.csv".to_string()]);
}

#[test]
fn a_directory_as_output_is_refused_and_nothing_is_left_behind() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("m.csv");
    track_csv(&input, 100, 0.0);
    let sub = dir.path().join("out");
    std::fs::create_dir(&sub).expect("mkdir");
    let out = estimator(&[
        "replay",
        "--algo",
        "ekf",
        "--input",
        path_str(&input),
        "--output",
        path_str(&sub),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("is a directory"), "{}", stderr(&out));
    assert_eq!(
        entries(dir.path()),
        vec!["m.csv".to_string(), "out".to_string()]
    );
    assert!(entries(&sub).is_empty());
}

#[test]
fn a_huge_gap_re_acquires_instead_of_stepping_through_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("gap.csv");
    track_csv(&input, 400, 1e6);
    for algo in ["luenberger", "ycoo-robust", "ekf", "imm"] {
        let output = dir.path().join(format!("{algo}.csv"));
        let mut args = vec![
            "replay",
            "--algo",
            algo,
            "--input",
            path_str(&input),
            "--output",
            path_str(&output),
        ];
        if algo == "luenberger" {
            args.extend(["--init", "0,0,10,0"]);
        }
        let out = estimator(&args);
        assert!(out.status.success(), "{algo}: {}", stderr(&out));
        let text = std::fs::read_to_string(&output).expect("output");
        assert_eq!(text.lines().count(), 401, "{algo}: one row per input row");
        // REACQUIRED (bit 4) is set once after the gap
        let reacquired = text
            .lines()
            .skip(1)
            .filter_map(|l| l.rsplit(',').next()?.parse::<u32>().ok())
            .filter(|st| st & 16 != 0)
            .count();
        assert!(reacquired >= 1, "{algo}: no re-acquisition after the gap");
    }
}

#[test]
fn absurd_steps_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("m.csv");
    track_csv(&input, 100, 0.0);
    let output = dir.path().join("e.csv");
    for dt in ["1e-300", "0.2", "-1", "nan"] {
        let flag = format!("--dt={dt}");
        let out = estimator(&[
            "replay",
            "--algo",
            "ekf",
            "--input",
            path_str(&input),
            "--output",
            path_str(&output),
            &flag,
        ]);
        assert_eq!(out.status.code(), Some(2), "--dt {dt}: {}", stderr(&out));
        assert!(stderr(&out).contains("--dt"), "{}", stderr(&out));
    }
    assert!(!output.exists());
}

#[test]
fn sigterm_during_a_long_replay_leaves_no_partial_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("long.csv");
    // 600 000 rows at 1 kHz: seconds of work for the paper's YCOO at its 1e-4 s step
    let mut text = String::from("t,x_meas,y_meas\n");
    for k in 0..600_000u64 {
        let t = k as f64 * 1e-3;
        text.push_str(&format!("{t},{},0\n", 10.0 * t));
    }
    std::fs::write(&input, text).expect("write");
    let output = dir.path().join("e.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args([
            "replay",
            "--algo",
            "ycoo",
            "--init",
            "0,0,10,0",
            "--input",
            path_str(&input),
            "--output",
            path_str(&output),
        ])
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // wait until the temporary output exists (the replay is under way), then SIGTERM it
    let start = Instant::now();
    while entries(dir.path()).len() < 2 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        entries(dir.path()).len(),
        2,
        "the replay never started writing"
    );
    // SAFETY: kill(2) on our own child's pid with a valid signal number.
    let rc = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    assert_eq!(rc, 0);
    let status = child.wait().expect("wait");
    assert!(!status.success());
    assert_eq!(
        entries(dir.path()),
        vec!["long.csv".to_string()],
        "partial file left"
    );
}
