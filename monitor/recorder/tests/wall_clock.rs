//! Wall-clock time in a recording, without processes: synthetic wire samples, stamped with the
//! realtime clock of now, handed to the library's `Writer` in the order the intake drains them
//! (a poll's radar samples, then its truth, then the estimates) come out of the MCAP file with
//! CLOCK_REALTIME log times, in log-time order across topics, the monotonic stamps still in the
//! messages; what has no realtime stamp is mapped with the writer's one offset; a message later
//! than the reorder window is written and counted. Checked with the Rust `mcap` crate and, when
//! importable, the Python `mcap` package.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use pipeline_rt::clock::{monotonic_ns, realtime_ns};
use recorder::sink::{McapSink, Message, Sink, REORDER_WINDOW_NS};
use recorder::writer::{ClockMap, Options, Sample, Writer};
use wire::payload::{
    encode_name, AnswerTimes, EmulatorStatus, Estimate, RadarSample, TruthSample, VehicleState,
    PHASE_FINISHED, RADAR_VALID,
};

/// Radar period of the synthetic run [ns] (1 kHz).
const PERIOD_NS: u64 = 1_000_000;
/// Latency of every synthetic estimate [ns].
const LATENCY_NS: u64 = 250_000;

struct Stamps {
    mono0_ns: u64,
    real0_ns: u64,
}

fn radar(s: &Stamps, seq: u64) -> RadarSample {
    RadarSample {
        seq,
        t_sim_s: seq as f64 * 1e-3,
        publish_ns: s.mono0_ns + seq * PERIOD_NS,
        publish_realtime_ns: s.real0_ns + seq * PERIOD_NS,
        host_id: 7,
        x_m: seq as f64,
        y_m: 0.0,
        flags: RADAR_VALID,
        _pad: 0,
    }
}

fn truth(seq: u64) -> TruthSample {
    TruthSample {
        seq,
        t_sim_s: seq as f64 * 1e-3,
        state: VehicleState {
            x_m: seq as f64,
            y_m: 0.0,
            v_mps: 10.0,
            psi_rad: 0.0,
            ..VehicleState::default()
        },
    }
}

/// Estimator `name`'s estimate of `seq`: 3 m east and 4 m north of the truth, heading 350 deg
/// (-10 deg after wrapping), 1 m/s slow.
fn estimate(s: &Stamps, name: &str, seq: u64) -> Estimate {
    let r = radar(s, seq);
    Estimate {
        seq,
        name: encode_name(name).expect("name"),
        algo: 4,
        status: 1,
        t_sim_s: r.t_sim_s,
        times: AnswerTimes {
            radar_publish_ns: r.publish_ns,
            radar_publish_realtime_ns: r.publish_realtime_ns,
            radar_host_id: 7,
            receive_ns: r.publish_ns + 1_000,
            publish_ns: r.publish_ns + LATENCY_NS,
            publish_realtime_ns: r.publish_realtime_ns + LATENCY_NS,
            host_id: 7,
        },
        compute_ns: 2_000,
        state: VehicleState {
            x_m: seq as f64 + 3.0,
            y_m: 4.0,
            v_mps: 9.0,
            psi_rad: 350f64.to_radians(),
            ..VehicleState::default()
        },
        weights: [0.0; 3],
        variance: [f64::NAN; 4],
        pid: 1,
        _pad: 0,
    }
}

/// (topic, log time, publish time, JSON) of every message in the order the file stores them.
fn messages_in_file_order(path: &Path) -> Vec<(String, u64, u64, serde_json::Value)> {
    let bytes = std::fs::read(path).expect("the recording exists");
    mcap::MessageStream::new(&bytes)
        .expect("message stream")
        .map(|m| {
            let m = m.expect("message reads");
            let v = serde_json::from_slice(&m.data).expect("JSON");
            (m.channel.topic.clone(), m.log_time, m.publish_time, v)
        })
        .collect()
}

#[test]
fn log_times_are_realtime_and_the_file_is_in_log_time_order() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("wall.mcap");
    let real_at_start_ns = realtime_ns();
    let s = Stamps {
        mono0_ns: monotonic_ns(),
        real0_ns: realtime_ns(),
    };
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(&file)?)];
    // The JSON channels only (the scene's times are checked in scene_protobuf.rs).
    let options = Options {
        scene: false,
        json_poses: true,
        ..Options::default()
    };
    let mut w = Writer::with_options(sinks, options)?;
    let clock = w.clock();
    // Ten polls of 5 samples, drained service by service as the intake does; in every poll one
    // estimator answers before the truth of the last seq arrives.
    let estimators = ["ekf", "ycoo-robust"];
    for poll in 0..10u64 {
        let seqs: Vec<u64> = (poll * 5..poll * 5 + 5).collect();
        for &q in &seqs {
            w.write(&Sample::Radar {
                sample: radar(&s, q),
                recorded_ns: s.mono0_ns + q * PERIOD_NS + 3_000_000,
            })?;
        }
        let (last, earlier) = seqs.split_last().expect("five seqs");
        for &q in earlier {
            w.write(&Sample::Truth {
                sample: truth(q),
                recorded_ns: 0,
            })?;
        }
        for name in estimators {
            for &q in &seqs {
                w.write(&Sample::Estimate {
                    sample: estimate(&s, name, q),
                    recorded_ns: 0,
                })?;
            }
        }
        w.write(&Sample::Truth {
            sample: truth(*last),
            recorded_ns: 0,
        })?;
    }
    let status_recorded_ns = s.mono0_ns + 60 * PERIOD_NS;
    w.write(&Sample::Status {
        sample: EmulatorStatus {
            phase: PHASE_FINISHED,
            ..EmulatorStatus::default()
        },
        recorded_ns: status_recorded_ns,
    })?;
    w.finish(&BTreeMap::new())?;

    let msgs = messages_in_file_order(&file);
    assert_eq!(
        msgs.len(),
        50 * 3 + 2 * 50 * 3 + 1,
        "radar, truth, its pose; per estimator estimate, pose, error; the status"
    );
    assert!(
        msgs.windows(2).all(|p| p[0].1 <= p[1].1),
        "the file is in log-time order across topics"
    );
    let radar_real = |seq: u64| s.real0_ns + seq * PERIOD_NS;
    let mut errors = 0;
    for (topic, log, publish, v) in &msgs {
        assert_eq!(log, publish, "{topic}: publish time = log time");
        let seq = v["seq"].as_u64();
        match topic.as_str() {
            "/radar" => {
                let q = seq.expect("seq");
                assert_eq!(*log, radar_real(q));
                assert_eq!(v["publish_ns"].as_u64(), Some(s.mono0_ns + q * PERIOD_NS));
            }
            "/truth" => {
                let q = seq.expect("seq");
                assert_eq!(*log, radar_real(q), "the truth has its radar sample's time");
                assert_eq!(
                    v["radar_publish_ns"].as_u64(),
                    Some(s.mono0_ns + q * PERIOD_NS),
                    "the monotonic stamp stays in the message"
                );
            }
            "/world/truth" | "/world/estimate/ekf" | "/world/estimate/ycoo-robust" => {
                let t = &v["timestamp"];
                let ns = t["sec"].as_u64().expect("sec") * 1_000_000_000
                    + t["nsec"].as_u64().expect("nsec");
                assert_eq!(ns, *log, "{topic}: the pose's timestamp is its log time");
            }
            "/estimate/ekf" | "/estimate/ycoo-robust" => {
                let q = seq.expect("seq");
                assert_eq!(*log, radar_real(q) + LATENCY_NS);
            }
            "/error/ekf" | "/error/ycoo-robust" => {
                let q = seq.expect("seq");
                assert_eq!(*log, radar_real(q) + LATENCY_NS);
                let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
                assert!((f("position_error_m") - 5.0).abs() < 1e-9, "{v}");
                assert!((f("heading_error_deg") + 10.0).abs() < 1e-9, "{v}");
                assert!((f("speed_error_mps") + 1.0).abs() < 1e-12, "{v}");
                assert!((f("latency_us") - 250.0).abs() < 1e-9, "{v}");
                assert!((f("compute_us") - 2.0).abs() < 1e-12, "{v}");
                errors += 1;
            }
            "/emulator/status" => {
                assert_eq!(*log, clock.to_realtime(status_recorded_ns), "mapped");
                assert_eq!(v["recorded_ns"].as_u64(), Some(status_recorded_ns));
            }
            other => panic!("unexpected topic {other}"),
        }
    }
    assert_eq!(
        errors, 100,
        "one error message per estimate, truth early or late"
    );
    let first = msgs.first().map(|m| m.1).expect("messages");
    assert!(first.abs_diff(real_at_start_ns) < 5_000_000_000, "{first}");
    let meta = recorder::read_recorder_metadata(&file)?;
    assert_eq!(meta["reorder.late_messages"], "0");
    assert_eq!(meta["reorder.window_ns"], REORDER_WINDOW_NS.to_string());

    // The readers still return publish order (by the monotonic stamps).
    let radar = recorder::read_radar_mcap(&file)?;
    assert_eq!(
        radar.iter().map(|r| r.seq).collect::<Vec<_>>(),
        (0..50).collect::<Vec<_>>()
    );

    // The Python mcap package sees the same times.
    if let Some(py) = common::python_with("mcap", "the Python mcap reader check") {
        let v = common::python_json(&py, "read_mcap.py", &file);
        assert_eq!(v["log_time_ordered_across_topics"], true, "{v}");
        assert_eq!(v["pose_timestamps_are_log_times"], true, "{v}");
        assert_eq!(v["first_log_time"].as_u64(), Some(first), "{v}");
    }
    Ok(())
}

#[test]
fn a_payload_without_a_realtime_stamp_is_mapped_with_the_offset() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("old.mcap");
    let clock = ClockMap {
        realtime_minus_monotonic_ns: 1_700_000_000_000_000_000,
    };
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(&file)?)];
    let mut w = Writer::with_clock(sinks, clock, Options::default())?;
    let s = Stamps {
        mono0_ns: 5_000_000_000,
        real0_ns: 0,
    };
    let mut r = radar(&s, 0);
    r.publish_realtime_ns = 0;
    w.write(&Sample::Radar {
        sample: r,
        recorded_ns: 0,
    })?;
    w.finish(&BTreeMap::new())?;
    let msgs = messages_in_file_order(&file);
    assert_eq!(msgs.len(), 1);
    assert_eq!(msgs[0].1, 1_700_000_005_000_000_000);
    assert_eq!(clock.to_realtime(5_000_000_000), 1_700_000_005_000_000_000);
    assert_eq!(
        clock.log_time(42, 5_000_000_000),
        42,
        "a realtime stamp wins"
    );
    Ok(())
}

#[test]
fn a_message_later_than_the_reorder_window_is_written_and_counted() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("late.mcap");
    let mut sink = McapSink::create(&file)?;
    let ch = sink.add_channel(&recorder::channels::status())?;
    let t0 = 1_700_000_000_000_000_000u64;
    for t in [
        t0 + 10,
        t0,
        t0 + 2 * REORDER_WINDOW_NS,
        t0 + 5,
        t0 + 3 * REORDER_WINDOW_NS,
    ] {
        sink.log(Message {
            channel_id: ch,
            log_time_ns: t,
            publish_time_ns: t,
            data: b"{}",
        })?;
    }
    Box::new(sink).finish(&BTreeMap::new())?;
    let times: Vec<u64> = messages_in_file_order(&file).iter().map(|m| m.1).collect();
    // t0 + 10 and t0 were sorted inside the window; t0 + 5 came after t0 + 10 had been written.
    assert_eq!(
        times,
        [
            t0,
            t0 + 10,
            t0 + 5,
            t0 + 2 * REORDER_WINDOW_NS,
            t0 + 3 * REORDER_WINDOW_NS
        ]
    );
    assert_eq!(
        recorder::read_recorder_metadata(&file)?["reorder.late_messages"],
        "1"
    );
    Ok(())
}
