//! Helpers of the recorder's tests: the Python interpreter for the optional checks with PyPI
//! readers, waiting for a line in a process's log, and the synthetic recordings written through
//! the library's `Writer`.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use recorder::writer::Sample;
use wire::payload::{
    encode_name, AnswerTimes, Estimate, RadarSample, TruthSample, VehicleState, RADAR_VALID,
};

/// The interpreter for the Python checks: `$RECORDER_PYTHON`, else `python3` from `PATH`.
pub fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("RECORDER_PYTHON") {
        return Some(PathBuf::from(p));
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("python3"))
            .find(|p| p.is_file())
    })
}

/// The interpreter if it can `import module`; otherwise prints why the check is skipped.
pub fn python_with(module: &str, what: &str) -> Option<PathBuf> {
    let Some(py) = python() else {
        eprintln!("SKIPPED {what}: no python3 (set RECORDER_PYTHON)");
        return None;
    };
    let ok = Command::new(&py)
        .args(["-c", &format!("import {module}")])
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(py)
    } else {
        eprintln!(
            "SKIPPED {what}: `{} -c \"import {module}\"` failed (pip install \"mcap==1.6.*\" \"mcap-protobuf-support==0.6.*\" \"rosbags==0.11.*\" websockets)",
            py.display()
        );
        None
    }
}

/// A script of this directory.
pub fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join(name)
}

/// Runs the Python check `script` of this directory with `py` on `file` and returns the JSON it
/// prints (panics, with its stderr, when it fails).
pub fn python_json(py: &Path, script_name: &str, file: &Path) -> serde_json::Value {
    let out = Command::new(py)
        .arg(script(script_name))
        .arg(file)
        .output()
        .unwrap_or_else(|e| panic!("running {script_name}: {e}"));
    assert!(
        out.status.success(),
        "{script_name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{script_name} printed no JSON: {e}"))
}

/// Polls `text()` until `find` returns something (panics after `timeout` with the text).
pub fn wait_for<T>(
    what: &str,
    timeout: Duration,
    text: impl Fn() -> String,
    find: impl Fn(&str) -> Option<T>,
) -> T {
    let since = Instant::now();
    loop {
        let t = text();
        if let Some(v) = find(&t) {
            return v;
        }
        assert!(
            since.elapsed() < timeout,
            "{what} not seen after {timeout:?}:\n{t}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The port of the recorder's "live view on ws://127.0.0.1:PORT" log line.
pub fn live_port(log: &str) -> Option<u16> {
    let rest =
        &log[log.find("live view on ws://127.0.0.1:")? + "live view on ws://127.0.0.1:".len()..];
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().ok()
}

/// Writes a single-target recording through the library's `Writer`: `samples` radar samples
/// `period_ns` apart (realtime stamps in December 2025), their truth (x = seq m, 10 m/s east),
/// one estimate per estimator and sample (0.1 m ahead of the truth, 50 us after its radar sample)
/// and one emulator status.
pub fn synthetic_recording(
    path: &Path,
    estimators: &[&str],
    samples: u64,
    period_ns: u64,
) -> anyhow::Result<()> {
    use recorder::sink::{McapSink, Sink};
    use recorder::writer::Writer;
    use wire::payload::EmulatorStatus;
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(path)?)];
    let mut w = Writer::new(sinks)?;
    for seq in 0..samples {
        let publish_ns = 1_000_000_000 + seq * period_ns;
        let t_sim_s = seq as f64 * period_ns as f64 * 1e-9;
        w.write(&Sample::Radar {
            sample: RadarSample {
                seq,
                t_sim_s,
                publish_ns,
                publish_realtime_ns: 1_766_000_000_000_000_000 + seq * period_ns,
                x_m: seq as f64,
                flags: RADAR_VALID,
                ..RadarSample::default()
            },
            recorded_ns: publish_ns + 1,
        })?;
        w.write(&Sample::Truth {
            sample: TruthSample {
                seq,
                t_sim_s,
                state: VehicleState {
                    x_m: seq as f64,
                    v_mps: 10.0,
                    ..VehicleState::default()
                },
            },
            recorded_ns: publish_ns + 2,
        })?;
        for name in estimators {
            w.write(&Sample::Estimate {
                sample: Estimate {
                    seq,
                    name: encode_name(name).expect("name"),
                    t_sim_s,
                    times: AnswerTimes {
                        radar_publish_ns: publish_ns,
                        publish_ns: publish_ns + 50_000,
                        ..AnswerTimes::default()
                    },
                    state: VehicleState {
                        x_m: seq as f64 + 0.1,
                        v_mps: 10.0,
                        ..VehicleState::default()
                    },
                    ..Estimate::default()
                },
                recorded_ns: publish_ns + 60_000,
            })?;
        }
    }
    w.write(&Sample::Status {
        sample: EmulatorStatus::default(),
        recorded_ns: 2_000_000_000,
    })?;
    w.finish(&BTreeMap::new())?;
    Ok(())
}

/// The realtime stamp of the mixed recording's first radar sample (ns).
pub const T0_NS: u64 = 1_766_000_000_000_000_000;
/// Its radar period (ns).
pub const PERIOD_NS: u64 = 1_000_000;

/// Radar sample `seq` of the mixed recording: x = seq m, y = 0.
pub fn mixed_radar(seq: u64) -> Sample {
    Sample::Radar {
        sample: RadarSample {
            seq,
            publish_ns: 1_000 + seq * PERIOD_NS,
            publish_realtime_ns: T0_NS + seq * PERIOD_NS,
            x_m: seq as f64,
            flags: RADAR_VALID,
            ..RadarSample::default()
        },
        recorded_ns: 0,
    }
}

/// Its truth: x = seq m, y = 2 m, heading 0.3 rad, 10 m/s.
pub fn mixed_truth(seq: u64) -> Sample {
    Sample::Truth {
        sample: TruthSample {
            seq,
            state: VehicleState {
                x_m: seq as f64,
                y_m: 2.0,
                psi_rad: 0.3,
                v_mps: 10.0,
                ..VehicleState::default()
            },
            ..TruthSample::default()
        },
        recorded_ns: 0,
    }
}

/// An estimate of `seq` 100 us after its radar sample; position variances 0.04 and 0.09 m^2.
fn mixed_estimate(seq: u64, x_m: f64) -> Sample {
    Sample::Estimate {
        sample: Estimate {
            seq,
            name: encode_name("ekf").expect("name"),
            times: AnswerTimes {
                publish_ns: 1_000 + seq * PERIOD_NS + 100_000,
                publish_realtime_ns: T0_NS + seq * PERIOD_NS + 100_000,
                ..AnswerTimes::default()
            },
            state: VehicleState {
                x_m,
                y_m: 2.0,
                psi_rad: 0.3,
                ..VehicleState::default()
            },
            variance: [0.04, 0.09, f64::NAN, f64::NAN],
            ..Estimate::default()
        },
        recorded_ns: 0,
    }
}

/// Writes a recording of both kinds through the library's `Writer` (default options: the scene,
/// no JSON poses): three radar samples, their truth and an `ekf` estimate each (variances 0.04 and
/// 0.09 m^2; the last one diverged, no position), then one scan (two detections and a NaN), its
/// truth scan (vehicles 3 and 8) and a `jpda` track list (track 7).
pub fn mixed_recording(path: &Path) -> anyhow::Result<()> {
    use recorder::sink::{McapSink, Sink};
    use recorder::writer::{Slice, Writer};
    use wire::payload::{
        encode_name, AnswerTimes, Detection, ScanHeader, TrackEntry, TrackListHeader,
        TruthScanHeader, TruthVehicle,
    };
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(path)?)];
    let mut w = Writer::new(sinks)?;
    for seq in 0..3 {
        w.write(&mixed_radar(seq))?;
        w.write(&mixed_truth(seq))?;
        // The last estimate has diverged: no position.
        let x = if seq == 2 { f64::NAN } else { seq as f64 + 0.5 };
        w.write(&mixed_estimate(seq, x))?;
    }
    let scan_real_ns = T0_NS + 10 * PERIOD_NS;
    w.write(&Sample::Scan {
        header: ScanHeader {
            seq: 0,
            publish_ns: 20_000_000,
            publish_realtime_ns: scan_real_ns,
            ..ScanHeader::default()
        },
        detections: Slice::new(
            vec![
                Detection { x_m: 1.0, y_m: 1.0 },
                Detection { x_m: 9.0, y_m: 4.0 },
                Detection {
                    x_m: f64::NAN,
                    y_m: 0.0,
                },
            ],
            0,
        ),
        recorded_ns: 0,
    })?;
    let vehicle = |id, x_m| TruthVehicle {
        id,
        x_m,
        y_m: 1.0,
        v_mps: 12.0,
        psi_rad: 0.0,
    };
    w.write(&Sample::TruthScan {
        header: TruthScanHeader::default(),
        vehicles: Slice::new(vec![vehicle(3, 1.0), vehicle(8, 20.0)], 0),
        recorded_ns: 0,
    })?;
    w.write(&Sample::Tracks {
        header: TrackListHeader {
            name: encode_name("jpda").expect("name"),
            times: AnswerTimes {
                publish_ns: 20_100_000,
                publish_realtime_ns: scan_real_ns + 100_000,
                ..AnswerTimes::default()
            },
            ..TrackListHeader::default()
        },
        name: "jpda".into(),
        tracks: Slice::new(
            vec![TrackEntry {
                track_id: 7,
                x_m: 1.1,
                y_m: 0.9,
                v_mps: 12.0,
                psi_rad: 0.1,
            }],
            0,
        ),
        recorded_ns: 0,
    })?;
    w.finish(&BTreeMap::new())?;
    Ok(())
}
