//! The writer and the readers without processes: synthetic wire samples written through the
//! library's `Writer` into an MCAP file come back equal (dropouts as NaN), in publish order, with
//! one channel per estimator.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;

use recorder::sink::{McapSink, Sink};
use recorder::writer::{Sample, Writer};
use wire::payload::{
    encode_name, AnswerTimes, Estimate, RadarSample, TruthSample, VehicleState, RADAR_DROPOUT,
    RADAR_VALID,
};

fn radar(seq: u64) -> RadarSample {
    let dropout = seq == 2;
    RadarSample {
        seq,
        t_sim_s: seq as f64 * 0.01,
        publish_ns: 1_000_000 + seq * 10_000_000,
        publish_realtime_ns: 1_700_000_000_000_000_000 + seq * 10_000_000,
        host_id: 7,
        x_m: if dropout { f64::NAN } else { seq as f64 },
        y_m: if dropout { f64::NAN } else { -(seq as f64) },
        flags: if dropout { RADAR_DROPOUT } else { RADAR_VALID },
        _pad: 0,
    }
}

/// The truth at radar instant `seq`: at (1, 2), 3 m/s east.
fn truth(seq: u64) -> TruthSample {
    TruthSample {
        seq,
        t_sim_s: seq as f64 * 0.01,
        state: VehicleState {
            x_m: 1.0,
            y_m: 2.0,
            v_mps: 3.0,
            ..VehicleState::default()
        },
    }
}

fn estimate(name: &str, seq: u64) -> Estimate {
    let r = radar(seq);
    Estimate {
        seq,
        name: encode_name(name).expect("name"),
        algo: 4,
        status: 1,
        t_sim_s: r.t_sim_s,
        times: AnswerTimes {
            radar_publish_ns: r.publish_ns,
            radar_publish_realtime_ns: r.publish_realtime_ns,
            radar_host_id: r.host_id,
            receive_ns: r.publish_ns + 10,
            publish_ns: r.publish_ns + 100,
            publish_realtime_ns: r.publish_realtime_ns + 100,
            host_id: 8,
        },
        compute_ns: 5,
        state: VehicleState {
            x_m: seq as f64,
            y_m: 0.5,
            v_mps: 10.0,
            psi_rad: 0.1,
            ..VehicleState::default()
        },
        weights: [0.0; 3],
        variance: [0.01, 0.01, f64::NAN, 0.001],
        pid: 1,
        _pad: 0,
    }
}

#[test]
fn written_samples_read_back_equal_and_in_publish_order() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("synthetic.mcap");
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(&file)?)];
    let mut w = Writer::new(sinks)?;
    // Stored out of publish order on purpose: the readers sort by log time.
    for seq in [1u64, 0, 2, 3] {
        w.write(&Sample::Radar {
            sample: radar(seq),
            recorded_ns: 7,
        })?;
        w.write(&Sample::Truth {
            sample: truth(seq),
            recorded_ns: 8,
        })?;
        for name in ["ekf", "imm"] {
            w.write(&Sample::Estimate {
                sample: estimate(name, seq),
                recorded_ns: 9,
            })?;
        }
    }
    // The intake can take a tick's truth before its radar sample: it waits for it.
    w.write(&Sample::Truth {
        sample: truth(4),
        recorded_ns: 8,
    })?;
    w.write(&Sample::Radar {
        sample: radar(4),
        recorded_ns: 7,
    })?;
    // A truth whose radar sample never comes is written at the end with its receipt time.
    w.write(&Sample::Truth {
        sample: TruthSample { seq: 5, ..truth(4) },
        recorded_ns: 99,
    })?;
    let written = w.written();
    assert_eq!(written.messages_per_topic["/radar"], 5);
    assert_eq!(written.messages_per_topic["/truth"], 5, "seq 5 still waits");
    assert_eq!(written.messages_per_topic["/estimate/ekf"], 4);
    // One scene update per estimate; no JSON poses unless asked for.
    assert_eq!(written.messages_per_topic["/scene/estimate/imm"], 4);
    assert!(!written
        .messages_per_topic
        .contains_key("/world/estimate/imm"));
    assert!(!file.exists(), "the file appears only when finished");
    w.finish(&BTreeMap::from([(
        "run_id".to_string(),
        "synthetic".to_string(),
    )]))?;

    let back = recorder::read_radar_mcap(&file)?;
    assert_eq!(
        back.iter().map(|r| r.seq).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4]
    );
    for r in &back {
        let wire = radar(r.seq);
        assert_eq!(r.stamp.publish_ns, wire.publish_ns);
        assert_eq!(r.flags, wire.flags);
        if r.seq == 2 {
            assert!(r.position.x_m.is_nan() && r.position.y_m.is_nan() && r.dropout && !r.valid);
        } else {
            assert_eq!((r.position.x_m, r.position.y_m), (wire.x_m, wire.y_m));
            assert_eq!(r.to_wire(), wire);
        }
    }
    let est = recorder::read_estimates_mcap(&file)?;
    assert_eq!(est.len(), 8);
    assert!(est
        .windows(2)
        .all(|p| p[0].times.publish_ns <= p[1].times.publish_ns));
    assert!(est
        .iter()
        .all(|e| e.variance[2].is_nan() && e.variance[0] == 0.01));
    assert_eq!(est.iter().filter(|e| e.name == "imm").count(), 4);
    for e in &est {
        let r = radar(e.seq);
        assert_eq!(
            (
                e.times.radar_publish_realtime_ns,
                e.times.radar_host_id,
                e.times.host_id
            ),
            (r.publish_realtime_ns, r.host_id, 8),
            "the cross-host clock fields are kept"
        );
        assert_eq!(e.times.publish_realtime_ns, r.publish_realtime_ns + 100);
    }
    let truth = recorder::read_truth_mcap(&file)?;
    assert_eq!(truth.len(), 6);
    for t in &truth {
        assert_eq!(
            t.to_wire().state,
            self::truth(t.seq).state,
            "the truth round-trips"
        );
        if t.seq == 5 {
            assert_eq!((t.radar_publish_ns, t.recorded_ns), (None, 99));
        } else {
            assert_eq!(
                t.radar_publish_ns,
                Some(radar(t.seq).publish_ns),
                "seq {}",
                t.seq
            );
        }
    }
    assert_eq!(
        recorder::read_recorder_metadata(&file)?["run_id"],
        "synthetic"
    );
    Ok(())
}

#[test]
fn a_file_that_is_not_mcap_is_an_error_naming_it() {
    let dir = tempfile::tempdir().expect("dir");
    let file = dir.path().join("not.mcap");
    std::fs::write(&file, b"t,x_meas,y_meas\n").expect("write");
    let err = recorder::read_radar_mcap(&file).expect_err("not MCAP");
    assert!(err.to_string().contains("not.mcap"), "{err}");
    let missing = recorder::read_estimates_mcap(dir.path().join("none.mcap")).expect_err("missing");
    assert!(missing.to_string().contains("none.mcap"), "{missing}");
}
