//! A recording as a ROS 2 bag (`recorder-export rosbag2`): a directory with `metadata.yaml`
//! (rosbag2 version 5, storage `mcap`) and one MCAP file (profile `ros2`) whose channels have
//! `ros2msg` schemas (the `.msg` definitions of [`crate::ros2`]) and CDR messages, in log-time
//! order, each stamped (header and log time) with its record's CLOCK_REALTIME time:
//!
//! | topic | type | from |
//! |---|---|---|
//! | `/radar` | `radar_msgs/msg/RadarScan` | each radar sample: one return (range, azimuth from the origin), none in a dropout |
//! | `/truth` | `geometry_msgs/msg/PoseStamped` | each truth sample |
//! | `/estimate/<name>` | `geometry_msgs/msg/PoseWithCovarianceStamped` | each estimate (variances of x, y and yaw on the diagonal; element 0 is -1 when unknown, the ROS convention) |
//! | `/scan` | `radar_msgs/msg/RadarScan` | each scan: a return per finite detection |
//! | `/tracks/<name>` | `radar_msgs/msg/RadarTracks` | each track list (the track id in the UUID's first 8 bytes, little endian; velocity from speed and heading; a car's size; no covariance) |
//! | `/markers/truth_scan` | `visualization_msgs/msg/MarkerArray` | each truth scan: delete all, then per vehicle a cube and its label |
//!
//! The bag appears whole: it is written into a temporary directory beside the target and renamed
//! at the end; a target that exists is refused.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::read::ReadError;
use crate::ros2::{Cdr, Marker, MsgType, MARKER_CUBE, MARKER_DELETE_ALL, MARKER_TEXT};

/// The frame of positions in the world.
const WORLD: &str = "world";
/// The frame of the radar's returns (the origin of `world`).
const RADAR: &str = "radar";
/// Length, width and height of a car (m), the size of a track and a vehicle's cube.
const CAR_M: [f64; 3] = [4.5, 1.8, 1.5];

/// Why a bag could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RosbagError {
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The target exists already.
    #[error("'{0}' exists: a bag is a new directory")]
    Exists(PathBuf),
    /// The target's parent is not a directory.
    #[error("'{0}' is not a directory to create the bag in")]
    NoParent(PathBuf),
    /// Writing failed.
    #[error("writing '{path}': {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Writing the MCAP file failed.
    #[error("writing '{path}': {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The error.
        source: mcap::McapError,
    },
}

impl RosbagError {
    /// True when the user's input (the recording, the target) is at fault (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            RosbagError::Read(_) | RosbagError::Exists(_) | RosbagError::NoParent(_)
        )
    }
}

/// One message of the bag.
struct Out {
    time_ns: u64,
    topic: String,
    kind: MsgType,
    data: Vec<u8>,
}

/// What a bag holds: messages per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Bag {
    /// `(type, messages)` per topic.
    pub topics: BTreeMap<String, (String, u64)>,
}

/// A realtime stamp, or (0: an older recording) the monotonic one mapped with `offset_ns`.
fn realtime(realtime_ns: u64, monotonic_ns: u64, offset_ns: i64) -> u64 {
    if realtime_ns != 0 {
        return realtime_ns;
    }
    (i128::from(monotonic_ns) + i128::from(offset_ns)).clamp(0, i128::from(u64::MAX)) as u64
}

/// A radar scan of `points` (x, y in the world frame, m) as seen from the origin.
fn radar_scan(time_ns: u64, points: &[(f64, f64)]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(time_ns, RADAR);
    let finite: Vec<&(f64, f64)> = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    c.len(finite.len());
    for (x, y) in finite {
        c.f32(x.hypot(*y) as f32).f32(y.atan2(*x) as f32);
        c.f32(0.0).f32(0.0).f32(0.0);
    }
    c.into_bytes()
}

/// The single-target messages: radar, truth, estimates.
fn single_target(path: &Path, offset_ns: i64, out: &mut Vec<Out>) -> Result<(), RosbagError> {
    let run = crate::read_run_mcap(path)?;
    let mut radar_time: BTreeMap<u64, u64> = BTreeMap::new();
    for r in &run.radar {
        let t = realtime(r.stamp.publish_realtime_ns, r.stamp.publish_ns, offset_ns);
        radar_time.insert(r.seq, t);
        let data = radar_scan(t, &[(r.position.x_m, r.position.y_m)]);
        out.push(Out {
            time_ns: t,
            topic: "/radar".into(),
            kind: MsgType::RadarScan,
            data,
        });
    }
    for tr in &run.truth {
        let mono = tr.radar_publish_ns.unwrap_or(tr.recorded_ns);
        let t = radar_time
            .get(&tr.seq)
            .copied()
            .unwrap_or_else(|| realtime(0, mono, offset_ns));
        let p = tr.state.pose;
        let mut c = Cdr::new();
        c.header(t, WORLD)
            .planar_pose(p.position.x_m, p.position.y_m, p.psi_rad);
        let data = c.into_bytes();
        out.push(Out {
            time_ns: t,
            topic: "/truth".into(),
            kind: MsgType::PoseStamped,
            data,
        });
    }
    for e in crate::read_estimates_mcap(path)? {
        let t = realtime(e.times.publish_realtime_ns, e.times.publish_ns, offset_ns);
        let p = e.state.pose;
        let mut c = Cdr::new();
        c.header(t, WORLD)
            .planar_pose(p.position.x_m, p.position.y_m, p.psi_rad);
        let mut cov = [0.0f64; 36];
        let [vx, vy, _, vpsi] = e.variance;
        if vx.is_finite() && vy.is_finite() {
            cov[0] = vx;
            cov[7] = vy;
            cov[35] = if vpsi.is_finite() { vpsi } else { 0.0 };
        } else {
            cov[0] = -1.0;
        }
        for v in cov {
            c.f64(v);
        }
        out.push(Out {
            time_ns: t,
            topic: format!("/estimate/{}", e.name),
            kind: MsgType::PoseWithCovarianceStamped,
            data: c.into_bytes(),
        });
    }
    Ok(())
}

/// The markers of the vehicles in view: delete all, then a cube and a label each.
fn vehicle_markers(time_ns: u64, vehicles: &[(u64, [f64; 3])]) -> Vec<u8> {
    let mut markers = vec![Marker {
        ns: String::new(),
        id: 0,
        kind: MARKER_CUBE,
        action: MARKER_DELETE_ALL,
        pose: [0.0; 4],
        scale: [0.0; 3],
        rgba: [0.0; 4],
        text: String::new(),
    }];
    for (id, [x, y, psi]) in vehicles
        .iter()
        .filter(|(_, v)| v[0].is_finite() && v[1].is_finite())
    {
        let id32 = i32::try_from(*id).unwrap_or(i32::MAX);
        markers.push(Marker {
            ns: "vehicle".into(),
            id: id32,
            kind: MARKER_CUBE,
            action: 0,
            pose: [*x, *y, 0.5 * CAR_M[2], *psi],
            scale: CAR_M,
            rgba: [0.17, 0.63, 0.17, 0.6],
            text: String::new(),
        });
        markers.push(Marker {
            ns: "label".into(),
            id: id32,
            kind: MARKER_TEXT,
            action: 0,
            pose: [*x, *y, 2.5, 0.0],
            scale: [0.0, 0.0, 1.0],
            rgba: [1.0; 4],
            text: format!("vehicle {id}"),
        });
    }
    let mut c = Cdr::new();
    c.len(markers.len());
    for m in &markers {
        c.marker(time_ns, WORLD, m);
    }
    c.into_bytes()
}

/// The multi-target messages: scans, truth scans (markers), track lists.
fn multi_target(path: &Path, offset_ns: i64, out: &mut Vec<Out>) -> Result<(), RosbagError> {
    let mut scan_time: BTreeMap<u64, u64> = BTreeMap::new();
    for s in crate::read_scans_mcap(path)? {
        let t = realtime(s.stamp.publish_realtime_ns, s.stamp.publish_ns, offset_ns);
        scan_time.insert(s.seq, t);
        let points: Vec<(f64, f64)> = s.detections.iter().map(|d| (d.x_m, d.y_m)).collect();
        let data = radar_scan(t, &points);
        out.push(Out {
            time_ns: t,
            topic: "/scan".into(),
            kind: MsgType::RadarScan,
            data,
        });
    }
    for ts in crate::read_truth_scans_mcap(path)? {
        let mono = ts.scan_publish_ns.unwrap_or(ts.recorded_ns);
        let t = scan_time
            .get(&ts.seq)
            .copied()
            .unwrap_or_else(|| realtime(0, mono, offset_ns));
        let v: Vec<(u64, [f64; 3])> = ts
            .vehicles
            .iter()
            .map(|v| {
                (
                    v.id,
                    [v.pose.position.x_m, v.pose.position.y_m, v.pose.psi_rad],
                )
            })
            .collect();
        let data = vehicle_markers(t, &v);
        let topic = "/markers/truth_scan".into();
        out.push(Out {
            time_ns: t,
            topic,
            kind: MsgType::MarkerArray,
            data,
        });
    }
    for l in crate::read_track_lists_mcap(path)? {
        let t = realtime(l.times.publish_realtime_ns, l.times.publish_ns, offset_ns);
        let mut c = Cdr::new();
        c.header(t, WORLD).len(l.tracks.len());
        for tr in &l.tracks {
            let p = tr.pose;
            let mut uuid = [0u8; 16];
            uuid[..8].copy_from_slice(&tr.track_id.to_le_bytes());
            for b in uuid {
                c.u8(b);
            }
            c.f64(p.position.x_m).f64(p.position.y_m).f64(0.0);
            let (vx, vy) = (p.v_mps * p.psi_rad.cos(), p.v_mps * p.psi_rad.sin());
            c.f64(vx).f64(vy).f64(0.0).f64(0.0).f64(0.0).f64(0.0);
            c.f64(CAR_M[0]).f64(CAR_M[1]).f64(CAR_M[2]);
            c.u16(2);
            for _ in 0..24 {
                c.f32(0.0);
            }
        }
        let topic = format!("/tracks/{}", l.name);
        out.push(Out {
            time_ns: t,
            topic,
            kind: MsgType::RadarTracks,
            data: c.into_bytes(),
        });
    }
    Ok(())
}

/// The `metadata.yaml` of `bag` (`total` messages from `start_ns` over `duration_ns`,
/// CLOCK_REALTIME), whose MCAP file is `file`.
fn metadata_yaml(file: &str, bag: &Bag, start_ns: u64, duration_ns: u64, total: u64) -> String {
    let mut topics = String::new();
    for (topic, (kind, n)) in &bag.topics {
        topics.push_str(&format!(
            "    - topic_metadata:\n        name: {topic}\n        type: {kind}\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n      message_count: {n}\n"
        ));
    }
    format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {duration_ns}\n  starting_time:\n    nanoseconds_since_epoch: {start_ns}\n  message_count: {total}\n  topics_with_message_count:\n{topics}  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: {start_ns}\n      duration:\n        nanoseconds: {duration_ns}\n      message_count: {total}\n"
    )
}

/// Writes `out` (sorted by time) as the MCAP file `path`; what it holds.
fn write_mcap(path: &Path, out: &mut [Out]) -> Result<Bag, RosbagError> {
    let err = |source| RosbagError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let io = |source| RosbagError::Io {
        path: path.to_path_buf(),
        source,
    };
    out.sort_by_key(|m| m.time_ns);
    let file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let mut w = mcap::write::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("ros2")
        .library(concat!("ycoo-recorder ", env!("CARGO_PKG_VERSION")))
        .create(file)
        .map_err(err)?;
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    let mut bag = Bag::default();
    let qos = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
    for (seq, m) in out.iter().enumerate() {
        let id = match channels.get(&m.topic) {
            Some(&id) => id,
            None => {
                let schema = w
                    .add_schema(m.kind.name(), "ros2msg", m.kind.schema().as_bytes())
                    .map_err(err)?;
                let id = w.add_channel(schema, &m.topic, "cdr", &qos).map_err(err)?;
                channels.insert(m.topic.clone(), id);
                id
            }
        };
        let entry = bag
            .topics
            .entry(m.topic.clone())
            .or_insert((m.kind.name().into(), 0));
        entry.1 += 1;
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: u32::try_from(seq).unwrap_or(u32::MAX),
            log_time: m.time_ns,
            publish_time: m.time_ns,
        };
        w.write_to_known_channel(&header, &m.data).map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(bag)
}

/// Writes the recording `input` as the ROS 2 bag directory `output` (appears whole).
pub fn write_bag(input: &Path, output: &Path) -> Result<Bag, RosbagError> {
    if output.exists() {
        return Err(RosbagError::Exists(output.to_path_buf()));
    }
    let name = output
        .file_name()
        .map_or_else(|| "bag".into(), |n| n.to_string_lossy().into_owned());
    let parent = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(RosbagError::NoParent(parent.to_path_buf()));
    }
    let meta = crate::read_recorder_metadata(input)?;
    let offset_ns = meta
        .get("realtime_minus_monotonic_ns")
        .and_then(|v| v.parse::<i64>().ok())
        .unwrap_or(0);
    let mut out = Vec::new();
    single_target(input, offset_ns, &mut out)?;
    multi_target(input, offset_ns, &mut out)?;
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RosbagError::Io { path, source }
    };
    std::fs::create_dir(&tmp).map_err(io(&tmp))?;
    let written = (|| {
        let file = format!("{name}_0.mcap");
        let bag = write_mcap(&tmp.join(&file), &mut out)?;
        let start = out.first().map_or(0, |m| m.time_ns);
        let duration = out.last().map_or(0, |m| m.time_ns - start);
        let yaml = metadata_yaml(&file, &bag, start, duration, out.len() as u64);
        std::fs::write(tmp.join("metadata.yaml"), yaml).map_err(io(&tmp))?;
        std::fs::rename(&tmp, output).map_err(io(output))?;
        Ok(bag)
    })();
    if written.is_err() {
        // Best effort: nothing half-written stays.
        let _ = std::fs::remove_dir_all(&tmp);
    }
    written
}
