//! A recording as a ROS 2 bag, without processes: the mixed synthetic recording (single- and
//! multi-target samples through the library's `Writer`) written by `recorder-export rosbag2`
//! is a directory with `metadata.yaml` and an MCAP file of profile `ros2` whose channels have
//! `ros2msg` schemas and CDR messages of the standard types; when PyPI's `rosbags` is importable
//! it reads the bag back (`read_rosbag.py`: metadata, definitions and every message's CDR) to
//! the payloads' values, the standard types also with its own ROS 2 Humble definitions. A target
//! that exists or whose directory does not, or an unreadable recording, exits 2 and writes
//! nothing.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::collections::BTreeMap;
use std::process::Command;

use common::{PERIOD_NS, T0_NS};

fn export(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_recorder-export"))
        .arg("rosbag2")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_recording_becomes_a_ros2_bag_that_rosbags_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mixed.mcap");
    common::mixed_recording(&file).unwrap();
    let bag = dir.path().join("mixed_bag");
    let o = export(&[
        "--input".as_ref(),
        file.as_os_str(),
        "--output".as_ref(),
        bag.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The directory: metadata.yaml and the MCAP file it names, nothing else.
    let mut names: Vec<String> = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["metadata.yaml", "mixed_bag_0.mcap"]);
    let yaml = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    for line in [
        "storage_identifier: mcap",
        "name: /truth",
        "type: geometry_msgs/msg/PoseStamped",
        "type: geometry_msgs/msg/PoseWithCovarianceStamped",
        "type: radar_msgs/msg/RadarScan",
        "type: radar_msgs/msg/RadarTracks",
        "type: visualization_msgs/msg/MarkerArray",
        "serialization_format: cdr",
        "- mixed_bag_0.mcap",
    ] {
        assert!(yaml.contains(line), "no '{line}' in\n{yaml}");
    }

    // The MCAP file: ros2msg schemas named as the types, CDR messages, log-time order.
    let bytes = std::fs::read(bag.join("mixed_bag_0.mcap")).unwrap();
    let mut per_topic: BTreeMap<String, (String, u64)> = BTreeMap::new();
    let mut last = 0;
    let mut truth_x = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(m.channel.message_encoding, "cdr");
        assert!(m.log_time >= last, "log-time order");
        last = m.log_time;
        assert_eq!(&m.data[..4], &[0, 1, 0, 0], "CDR little endian");
        let e = per_topic
            .entry(m.channel.topic.clone())
            .or_insert((schema.name.clone(), 0));
        e.1 += 1;
        if m.channel.topic == "/truth" {
            // header: sec, nanosec, frame_id "world" (len 6), pad to 8, then position.x.
            let sec = u32::from_le_bytes(m.data[4..8].try_into().unwrap());
            let nsec = u32::from_le_bytes(m.data[8..12].try_into().unwrap());
            assert_eq!(u64::from(sec) * 1_000_000_000 + u64::from(nsec), m.log_time);
            assert_eq!(&m.data[12..16], &6u32.to_le_bytes());
            assert_eq!(&m.data[16..22], b"world\0");
            truth_x.push(f64::from_le_bytes(m.data[28..36].try_into().unwrap()));
        }
    }
    assert_eq!(truth_x, [0.0, 1.0, 2.0]);
    let expect = [
        (
            "/estimate/ekf",
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            3,
        ),
        (
            "/markers/truth_scan",
            "visualization_msgs/msg/MarkerArray",
            1,
        ),
        ("/radar", "radar_msgs/msg/RadarScan", 3),
        ("/scan", "radar_msgs/msg/RadarScan", 1),
        ("/tracks/jpda", "radar_msgs/msg/RadarTracks", 1),
        ("/truth", "geometry_msgs/msg/PoseStamped", 3),
    ];
    assert_eq!(
        per_topic,
        expect
            .iter()
            .map(|(t, k, n)| (t.to_string(), (k.to_string(), *n)))
            .collect::<BTreeMap<_, _>>()
    );

    // An independent reader decodes every message.
    if let Some(py) = common::python_with("rosbags", "the Python rosbags check") {
        let v = common::python_json(&py, "read_rosbag.py", &bag);
        for (topic, kind, n) in expect {
            assert_eq!(v["types"][topic], kind, "{v}");
            assert_eq!(v["messages"][topic], n, "{v}");
        }
        assert_eq!(v["truth_x"], serde_json::json!([0.0, 1.0, 2.0]));
        // The standard types decode with rosbags' own ROS 2 Humble definitions too: truth,
        // estimates and markers.
        assert_eq!(v["humble_errors"], serde_json::json!([]), "{v}");
        assert_eq!(v["humble_decoded"], 3 + 3 + 1, "{v}");
        let stamps: Vec<u64> = (0..3).map(|s| T0_NS + s * PERIOD_NS).collect();
        assert_eq!(v["truth_stamps"], serde_json::json!(stamps));
        assert_eq!(v["log_times"]["/truth"], serde_json::json!(stamps));
        // Variances of x and y on the diagonal, none of yaw.
        assert_eq!(v["estimate_cov"][0], serde_json::json!([0.04, 0.09, 0.0]));
        // One return per radar sample at its range from the origin (x = seq, y = 0).
        assert_eq!(v["radar_ranges"], serde_json::json!([[0.0], [1.0], [2.0]]));
        assert_eq!(
            v["scan_returns"],
            serde_json::json!([2]),
            "the NaN left out"
        );
        assert_eq!(v["track_ids"], serde_json::json!([[7]]));
        assert_eq!(v["track_sizes"], serde_json::json!([[4.5, 1.8, 1.5]]));
        assert_eq!(
            v["marker_texts"],
            serde_json::json!([["vehicle 3", "vehicle 8"]])
        );
        assert_eq!(
            v["marker_actions"][0][0], 3,
            "DELETEALL before the vehicles"
        );
    }

    // A bag is a new directory: an existing target is refused, exit 2, left as it was.
    let o = export(&[
        "--input".as_ref(),
        file.as_os_str(),
        "--output".as_ref(),
        bag.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("mixed_bag"));
    assert_eq!(std::fs::read_dir(&bag).unwrap().count(), 2);
    // An unreadable recording: exit 2 naming it, no directory, no temporary one.
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not mcap").unwrap();
    let o = export(&[
        "--input".as_ref(),
        bad.as_os_str(),
        "--output".as_ref(),
        dir.path().join("bad_bag").as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.mcap"));
    let left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("bad_bag"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    // A target in a directory that does not exist: exit 2 naming it.
    let nowhere = dir.path().join("no_such_dir").join("bag");
    let o = export(&[
        "--input".as_ref(),
        file.as_os_str(),
        "--output".as_ref(),
        nowhere.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no_such_dir"));
}
