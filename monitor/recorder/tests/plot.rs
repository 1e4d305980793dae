//! `recorder-export plot`: a recording drawn as a PNG (estimates over the truth, position error
//! and latency per estimator); a truncated recording is drawn from what was read and the
//! truncation reported; an unreadable one, or one with nothing to plot, exits 2 naming the file
//! and leaves no figure.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn plot(input: &Path, output: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recorder-export"))
        .args(["plot", "--input"])
        .arg(input)
        .arg("--output")
        .arg(output)
        .output()
        .expect("recorder-export runs")
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.len() > 8 && &b[1..4] == b"PNG")
}

#[test]
fn a_recording_is_drawn_with_every_estimators_error_and_latency() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("run.mcap");
    common::synthetic_recording(&file, &["ekf", "ycoo-robust"], 500, 10_000_000)?;
    let run = recorder::read_salvaged_mcap(&file)?;
    assert!(run.stopped_early.is_none());
    let fig = recorder::plot::RunFigure::of(&run);
    let labels =
        |c: &[recorder::plot::Curve]| c.iter().map(|c| c.label.clone()).collect::<Vec<_>>();
    assert_eq!(labels(&fig.plane), ["truth", "ekf", "ycoo-robust"]);
    assert_eq!(labels(&fig.position_error), ["ekf", "ycoo-robust"]);
    for c in &fig.position_error {
        assert_eq!(c.points.len(), 500);
        assert!(
            c.points.iter().all(|(_, e)| (e - 0.1).abs() < 1e-9),
            "{c:?}"
        );
    }
    for c in &fig.latency {
        assert!(
            c.points.iter().all(|(_, us)| (us - 50.0).abs() < 1e-9),
            "{c:?}"
        );
    }
    let png = dir.path().join("run.png");
    let o = plot(&file, &png);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(is_png(&png));
    Ok(())
}

#[test]
fn a_truncated_recording_is_drawn_from_what_was_read() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let whole = dir.path().join("whole.mcap");
    // Enough messages for many chunks, so that a cut leaves whole chunks before it.
    common::synthetic_recording(&whole, &["ekf", "imm", "ycoo-robust"], 6000, 1_000_000)?;
    let bytes = std::fs::read(&whole)?;
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10])?;
    let all = recorder::read_salvaged_mcap(&whole)?;
    let part = recorder::read_salvaged_mcap(&cut)?;
    let why = part.stopped_early.as_ref().expect("the cut is reported");
    assert!(why.to_string().contains("cut.mcap"), "{why}");
    assert!(!part.truth.is_empty() && part.truth.len() < all.truth.len());
    assert_eq!(
        part.truth.iter().map(|t| t.seq).collect::<Vec<_>>(),
        (0..part.truth.len() as u64).collect::<Vec<_>>(),
        "what was read is the start of the run"
    );
    // The strict readers still refuse it.
    assert!(recorder::read_truth_mcap(&cut).is_err());

    let png = dir.path().join("cut.png");
    let o = plot(&cut, &png);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("ends early") && stderr.contains("cut.mcap"),
        "{stderr}"
    );
    assert!(is_png(&png));
    Ok(())
}

#[test]
fn an_unreadable_or_empty_recording_exits_2_naming_it() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"seq,t,x\n")?;
    let png = dir.path().join("bad.png");
    let o = plot(&bad, &png);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.mcap"));
    assert!(!png.exists());
    let o = plot(&dir.path().join("missing.mcap"), &png);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.mcap"));

    // A recording with nothing to draw (no truth, no estimates, no tracks).
    let empty = dir.path().join("empty.mcap");
    common::synthetic_recording(&empty, &[], 0, 1_000_000)?;
    let o = plot(&empty, &png);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("empty.mcap") && stderr.contains("nothing to plot"),
        "{stderr}"
    );
    assert!(!png.exists());
    assert_eq!(
        std::fs::read_dir(dir.path())?.count(),
        2,
        "only the two recordings"
    );
    Ok(())
}
