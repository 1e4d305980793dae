//! What the scene costs on disk, without processes: the same synthetic single-target run (10 s
//! at 1 kHz, two estimators with noisy positions and a filter's variances) and multi-target run
//! (60 s of 20 Hz scans, ten vehicles, eight clutter detections per scan, two trackers) written
//! through the library's `Writer` with each channel choice, the sizes printed (the numbers of
//! docs/recording.md), with the time the writing took (printed, not asserted), and the default
//! file as a ROS 2 bag (`recorder::rosbag`). What is asserted
//! is that each part costs bytes, and that the scene (cubes, labels, ellipses) takes fewer than
//! the JSON poses (arrows) it replaces, so the default file (the scene, no JSON poses) is the
//! smallest with a 3D view.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;
use std::path::Path;

use recorder::sink::{McapSink, Sink};
use recorder::writer::{Options, Sample, Slice, Writer};
use wire::payload::{
    encode_name, AnswerTimes, Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader,
    TrackEntry, TrackListHeader, TruthSample, TruthScanHeader, TruthVehicle, VehicleState,
    RADAR_VALID,
};

const T0_NS: u64 = 1_766_000_000_000_000_000;

/// A deterministic noise source (xorshift), uniform in [-1, 1].
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn state(x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64) -> VehicleState {
    VehicleState {
        x_m,
        y_m,
        v_mps,
        psi_rad,
        ..VehicleState::default()
    }
}

/// 10 s at 1 kHz: a lane change at 20 m/s, the radar 0.3 m noisy, two estimators 0.1 m off
/// with shrinking variances.
fn single_target(w: &mut Writer) {
    let mut n = Noise(0x9e37_79b9_7f4a_7c15);
    let period_ns = 1_000_000;
    for seq in 0..10_001u64 {
        let t = seq as f64 * 1e-3;
        let (x, y) = (20.0 * t, 1.75 * (1.0 - (0.6 * t).cos()));
        let psi = (1.05 * (0.6 * t).sin() / 20.0).atan();
        let publish_ns = 1_000_000_000 + seq * period_ns;
        let real = T0_NS + seq * period_ns;
        w.write(&Sample::Radar {
            sample: RadarSample {
                seq,
                t_sim_s: t,
                publish_ns,
                publish_realtime_ns: real,
                x_m: x + 0.3 * n.next(),
                y_m: y + 0.3 * n.next(),
                flags: RADAR_VALID,
                ..RadarSample::default()
            },
            recorded_ns: publish_ns + 10_000,
        })
        .unwrap();
        w.write(&Sample::Truth {
            sample: TruthSample {
                seq,
                t_sim_s: t,
                state: state(x, y, 20.0, psi),
            },
            recorded_ns: publish_ns + 11_000,
        })
        .unwrap();
        for (i, name) in ["ycoo", "ekf"].iter().enumerate() {
            let var = 0.01 + 0.5 / (1.0 + seq as f64);
            w.write(&Sample::Estimate {
                sample: Estimate {
                    seq,
                    name: encode_name(name).unwrap(),
                    algo: 1 + i as u32,
                    t_sim_s: t,
                    times: AnswerTimes {
                        radar_publish_ns: publish_ns,
                        radar_publish_realtime_ns: real,
                        receive_ns: publish_ns + 20_000,
                        publish_ns: publish_ns + 40_000 + 1_000 * (seq % 7),
                        publish_realtime_ns: real + 40_000 + 1_000 * (seq % 7),
                        ..AnswerTimes::default()
                    },
                    compute_ns: 2_000 + 10 * (seq % 13),
                    state: state(
                        x + 0.1 * n.next(),
                        y + 0.1 * n.next(),
                        20.0 + 0.2 * n.next(),
                        psi + 0.01 * n.next(),
                    ),
                    variance: [var, var * 1.2, 0.1, 0.001],
                    pid: 4242,
                    ..Estimate::default()
                },
                recorded_ns: publish_ns + 50_000,
            })
            .unwrap();
        }
    }
    w.write(&Sample::Status {
        sample: EmulatorStatus::default(),
        recorded_ns: 12_000_000_000,
    })
    .unwrap();
}

/// 60 s of 20 Hz scans: ten vehicles at 15 m/s on parallel lanes, each detected with 0.3 m
/// noise, eight clutter detections, two trackers that track every vehicle 0.2 m off.
fn multi_target(w: &mut Writer) {
    let mut n = Noise(0x2545_f491_4f6c_dd1d);
    let period_ns = 50_000_000;
    for seq in 0..1_200u64 {
        let t = seq as f64 * 0.05;
        let publish_ns = 1_000_000_000 + seq * period_ns;
        let real = T0_NS + seq * period_ns;
        let truth: Vec<TruthVehicle> = (0..10u64)
            .map(|id| TruthVehicle {
                id,
                x_m: (15.0 * t + 30.0 * id as f64) % 400.0 - 200.0,
                y_m: 3.5 * (id % 4) as f64,
                v_mps: 15.0,
                psi_rad: 0.0,
            })
            .collect();
        let mut detections: Vec<Detection> = truth
            .iter()
            .map(|v| Detection {
                x_m: v.x_m + 0.3 * n.next(),
                y_m: v.y_m + 0.3 * n.next(),
            })
            .collect();
        detections.extend((0..8).map(|_| Detection {
            x_m: 200.0 * n.next(),
            y_m: 20.0 * n.next(),
        }));
        w.write(&Sample::Scan {
            header: ScanHeader {
                seq,
                t_sim_s: t,
                publish_ns,
                publish_realtime_ns: real,
                ..ScanHeader::default()
            },
            detections: Slice::new(detections, 0),
            recorded_ns: publish_ns + 10_000,
        })
        .unwrap();
        w.write(&Sample::TruthScan {
            header: TruthScanHeader {
                seq,
                t_sim_s: t,
                ..TruthScanHeader::default()
            },
            vehicles: Slice::new(truth.clone(), 0),
            recorded_ns: publish_ns + 11_000,
        })
        .unwrap();
        for name in ["gnn", "jpda"] {
            let tracks = truth
                .iter()
                .map(|v| TrackEntry {
                    track_id: 100 + v.id,
                    x_m: v.x_m + 0.2 * n.next(),
                    y_m: v.y_m + 0.2 * n.next(),
                    v_mps: 15.0 + 0.3 * n.next(),
                    psi_rad: 0.02 * n.next(),
                })
                .collect();
            w.write(&Sample::Tracks {
                header: TrackListHeader {
                    seq,
                    name: encode_name(name).unwrap(),
                    t_sim_s: t,
                    times: AnswerTimes {
                        radar_publish_ns: publish_ns,
                        publish_ns: publish_ns + 300_000,
                        publish_realtime_ns: real + 300_000,
                        ..AnswerTimes::default()
                    },
                    ..TrackListHeader::default()
                },
                name: name.into(),
                tracks: Slice::new(tracks, 0),
                recorded_ns: publish_ns + 310_000,
            })
            .unwrap();
        }
    }
}

/// The size of the run `run` written with `options` (bytes), and the seconds the writing took
/// (printed, not asserted).
fn size_of(dir: &Path, run: fn(&mut Writer), options: &Options) -> (u64, f64) {
    let file = dir.join(format!("run-{}-{}.mcap", options.scene, options.json_poses));
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(&file).unwrap())];
    let mut w = Writer::with_options(sinks, options.clone()).unwrap();
    let started = std::time::Instant::now();
    run(&mut w);
    w.finish(&BTreeMap::new()).unwrap();
    let s = started.elapsed().as_secs_f64();
    (std::fs::metadata(&file).unwrap().len(), s)
}

#[test]
fn the_scene_takes_fewer_bytes_than_the_json_poses_it_replaces() {
    let dir = tempfile::tempdir().unwrap();
    let choices = [
        ("records only", false, false),
        ("records + JSON poses (before the scene)", false, true),
        ("records + scene (the default)", true, false),
        ("records + scene + JSON poses", true, true),
    ];
    for (what, run) in [
        ("single target", single_target as fn(&mut Writer)),
        ("multi target", multi_target),
    ] {
        let written: Vec<(u64, f64)> = choices
            .iter()
            .map(|&(_, scene, json_poses)| {
                let options = Options {
                    scene,
                    json_poses,
                    ..Options::default()
                };
                size_of(dir.path(), run, &options)
            })
            .collect();
        for ((label, _, _), (size, s)) in choices.iter().zip(&written) {
            eprintln!("{what}: {label}: {size} bytes, written in {s:.2} s");
        }
        let sizes: Vec<u64> = written.iter().map(|w| w.0).collect();
        let (records, poses, scene) = (sizes[0], sizes[1], sizes[2]);
        eprintln!(
            "{what}: the scene adds {} bytes, the JSON poses {} bytes ({:.0} %); default / before: {:.0} %",
            scene - records,
            poses - records,
            100.0 * (scene - records) as f64 / (poses - records) as f64,
            100.0 * scene as f64 / poses as f64,
        );
        assert!(records < scene && scene < poses, "{what}: {sizes:?}");
        assert!(sizes[3] > scene && sizes[3] > poses, "{what}: {sizes:?}");

        // The default recording as a ROS 2 bag.
        let bag = dir.path().join(format!("{}-bag", what.replace(' ', "-")));
        let started = std::time::Instant::now();
        let written =
            recorder::rosbag::write_bag(&dir.path().join("run-true-false.mcap"), &bag).unwrap();
        let s = started.elapsed().as_secs_f64();
        let bytes: u64 = std::fs::read_dir(&bag)
            .unwrap()
            .map(|e| e.unwrap().metadata().unwrap().len())
            .sum();
        let messages: u64 = written.topics.values().map(|(_, n)| n).sum();
        eprintln!(
            "{what}: as a ROS 2 bag: {messages} messages, {bytes} bytes, written in {s:.2} s"
        );
        assert!(messages > 0, "{what}");
    }
}
