//! Helpers of the recorder's tests: the Python interpreter for the optional checks with PyPI
//! readers, and waiting for a line in a process's log.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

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
            "SKIPPED {what}: `{} -c \"import {module}\"` failed (pip install \"mcap==1.6.*\" \"mcap-protobuf-support==0.6.*\" websockets)",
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
    use recorder::writer::{Sample, Writer};
    use wire::payload::{
        encode_name, AnswerTimes, EmulatorStatus, Estimate, RadarSample, TruthSample, VehicleState,
        RADAR_VALID,
    };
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
