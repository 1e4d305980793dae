//! The 3D scene in a recording, without processes: synthetic wire samples (a single-target
//! run with a filter's variances and one diverged estimate, then a multi-target scan with
//! clutter, its truth scan and a track list) handed to the library's `Writer` come out of the
//! MCAP file as `foxglove.SceneUpdate` / `foxglove.FrameTransforms` protobuf channels whose
//! schema is a `FileDescriptorSet` naming those messages and their fields; every message decodes
//! (prost) to the cars, labels, ellipses and detections of its payload, stamped with its log time.
//! When importable, PyPI's `mcap-protobuf-support` decodes the same file (`read_scene.py`).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{PERIOD_NS, T0_NS};
use foxglove::schemas::{FrameTransforms, SceneUpdate};
use prost::Message as _;
use recorder::scene::{CAR_SIZE_M, ELLIPSE_POINTS, FRAME_ID};

/// The message names of a `FileDescriptorSet` (`foxglove.SceneEntity`, ...) with their fields.
fn descriptor_fields(schema: &[u8]) -> BTreeMap<String, Vec<String>> {
    let set = prost_types::FileDescriptorSet::decode(schema).expect("a FileDescriptorSet");
    set.file
        .iter()
        .flat_map(|f| {
            f.message_type.iter().map(move |m| {
                (
                    format!("{}.{}", f.package(), m.name()),
                    m.field.iter().map(|x| x.name().to_string()).collect(),
                )
            })
        })
        .collect()
}

struct Stored {
    topic: String,
    log_time: u64,
    data: Vec<u8>,
}

fn protobuf_messages(path: &Path) -> Vec<Stored> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.message_encoding != "protobuf" {
            continue;
        }
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
        let fields = descriptor_fields(&schema.data);
        assert!(fields.contains_key(&schema.name), "{}", schema.name);
        out.push(Stored {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            data: m.data.to_vec(),
        });
    }
    out
}

fn ns(t: Option<foxglove::schemas::Timestamp>) -> u64 {
    t.map_or(0, |t| t.total_nanos())
}

#[test]
fn a_known_field_of_view_is_drawn_once_with_the_radars_frame() {
    use recorder::sink::{McapSink, Sink};
    use recorder::writer::{Options, Writer};
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("fov.mcap");
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(&file).unwrap())];
    let outline = vec![(-10.0, 0.0), (100.0, -50.0), (100.0, 50.0)];
    let options = Options {
        radar_fov: outline.clone(),
        ..Options::default()
    };
    let mut w = Writer::with_options(sinks, options).unwrap();
    for seq in 0..2 {
        w.write(&common::mixed_radar(seq)).unwrap();
        w.write(&common::mixed_truth(seq)).unwrap();
    }
    w.finish(&BTreeMap::new()).unwrap();
    let msgs = protobuf_messages(&file);
    let topics: Vec<&str> = msgs.iter().map(|m| m.topic.as_str()).collect();
    assert_eq!(
        topics,
        ["/tf", "/scene/radar", "/scene/truth", "/scene/truth"]
    );
    let fov = SceneUpdate::decode(msgs[1].data.as_slice()).unwrap();
    let line = &fov.entities[0].lines[0];
    let points: Vec<(f64, f64)> = line.points.iter().map(|p| (p.x, p.y)).collect();
    assert_eq!(points, outline);
    assert_eq!(
        line.r#type,
        foxglove::schemas::line_primitive::Type::LineLoop as i32,
        "closed"
    );
    assert_eq!(ns(fov.entities[0].timestamp), msgs[1].log_time);
}

#[test]
fn the_scene_decodes_to_the_cars_labels_ellipses_and_detections_of_the_payloads() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scene.mcap");
    common::mixed_recording(&file).unwrap();

    // The schemas name the messages and fields Foxglove reads.
    let channels = recorder::read_channels_mcap(&file).unwrap();
    let scene = channels
        .iter()
        .find(|c| c.topic == "/scene/truth")
        .expect("/scene/truth");
    assert_eq!(scene.schema_name, "foxglove.SceneUpdate");
    let fields = descriptor_fields(&scene.schema);
    for (message, wanted) in [
        ("foxglove.SceneUpdate", &["deletions", "entities"][..]),
        (
            "foxglove.SceneEntity",
            &[
                "timestamp",
                "frame_id",
                "id",
                "cubes",
                "texts",
                "lines",
                "spheres",
            ][..],
        ),
        ("foxglove.CubePrimitive", &["pose", "size", "color"][..]),
        ("foxglove.LinePrimitive", &["type", "pose", "points"][..]),
        ("foxglove.TextPrimitive", &["pose", "billboard", "text"][..]),
    ] {
        for f in wanted {
            assert!(
                fields[message].iter().any(|x| x == f),
                "{message} has no field {f}: {:?}",
                fields[message]
            );
        }
    }
    assert!(
        !channels.iter().any(|c| c.topic.starts_with("/world/")),
        "no JSON poses unless asked for"
    );

    let msgs = protobuf_messages(&file);
    let on = |topic: &str| -> Vec<&Stored> { msgs.iter().filter(|m| m.topic == topic).collect() };

    // The radar's frame, once, before the first scene message.
    let tf = on("/tf");
    assert_eq!(tf.len(), 1);
    assert!(msgs[0].topic == "/tf", "the transform comes first");
    let tf = FrameTransforms::decode(tf[0].data.as_slice()).unwrap();
    assert_eq!(
        (
            tf.transforms[0].parent_frame_id.as_str(),
            tf.transforms[0].child_frame_id.as_str()
        ),
        (FRAME_ID, "radar")
    );

    // The truth: one car per sample, replaced each time, at its position and heading.
    let truth = on("/scene/truth");
    assert_eq!(truth.len(), 3);
    for (seq, m) in truth.iter().enumerate() {
        let u = SceneUpdate::decode(m.data.as_slice()).unwrap();
        assert!(u.deletions.is_empty());
        let e = &u.entities[0];
        assert_eq!((e.id.as_str(), e.frame_id.as_str()), ("truth", FRAME_ID));
        assert_eq!(ns(e.timestamp), m.log_time, "stamped with its log time");
        assert_eq!(m.log_time, T0_NS + seq as u64 * PERIOD_NS);
        let cube = e.cubes[0];
        let size = cube.size.unwrap();
        assert_eq!([size.x, size.y, size.z], CAR_SIZE_M);
        let pose = cube.pose.unwrap();
        let p = pose.position.unwrap();
        assert_eq!((p.x, p.y), (seq as f64, 2.0));
        let q = pose.orientation.unwrap();
        assert!(
            (2.0 * q.z.atan2(q.w) - 0.3).abs() < 1e-4,
            "to the scene's precision"
        );
        assert_eq!(e.texts[0].text, "truth");
    }

    // The estimates: a labelled car with its 2-sigma ellipse; the diverged one deletes it.
    let est = on("/scene/estimate/ekf");
    assert_eq!(est.len(), 3);
    let first = SceneUpdate::decode(est[0].data.as_slice()).unwrap();
    let e = &first.entities[0];
    assert_eq!(e.texts[0].text, "ekf");
    let line = &e.lines[0];
    assert_eq!(line.points.len(), ELLIPSE_POINTS);
    let max = |f: fn(&foxglove::schemas::Point3) -> f64| {
        line.points.iter().map(f).fold(f64::MIN, f64::max)
    };
    let step = recorder::scene::POSITION_STEP_M;
    assert!((max(|p| p.x) - 0.4).abs() <= step, "2 sigma of 0.04 m^2");
    assert!((max(|p| p.y) - 0.6).abs() <= step, "2 sigma of 0.09 m^2");
    assert_eq!(
        line.pose.unwrap().position.unwrap().x,
        0.5,
        "around the estimate"
    );
    let gone = SceneUpdate::decode(est[2].data.as_slice()).unwrap();
    assert!(gone.entities.is_empty());
    assert_eq!(gone.deletions.len(), 1);

    // The scan: its finite detections as spheres; the vehicles in view and the tracks as
    // labelled cars, every earlier entity of the topic deleted first.
    let scan = SceneUpdate::decode(on("/scene/scan")[0].data.as_slice()).unwrap();
    assert_eq!(scan.deletions.len(), 1);
    assert_eq!(scan.entities[0].spheres.len(), 2);
    let truth_scan = SceneUpdate::decode(on("/scene/truth_scan")[0].data.as_slice()).unwrap();
    let ids: Vec<&str> = truth_scan.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["vehicle/3", "vehicle/8"]);
    assert_eq!(truth_scan.entities[1].texts[0].text, "vehicle 8");
    let tracks = on("/scene/tracks/jpda");
    let t = SceneUpdate::decode(tracks[0].data.as_slice()).unwrap();
    assert_eq!(t.entities[0].id, "track/7");
    assert_eq!(t.entities[0].texts[0].text, "track 7");
    assert_eq!(tracks[0].log_time, T0_NS + 10 * PERIOD_NS + 100_000);

    // PyPI's protobuf decoder reads the same.
    if let Some(py) = common::python_with("mcap_protobuf", "the Python mcap-protobuf-support check")
    {
        let v = common::python_json(&py, "read_scene.py", &file);
        assert_eq!(v["messages"]["/scene/truth"], 3, "{v}");
        assert_eq!(v["messages"]["/tf"], 1, "{v}");
        assert_eq!(
            v["entity_ids"]["/scene/tracks/jpda"],
            serde_json::json!(["track/7"])
        );
        assert_eq!(
            v["entity_ids"]["/scene/truth_scan"],
            serde_json::json!(["vehicle/3", "vehicle/8"])
        );
        assert_eq!(v["ellipse_points"]["/scene/estimate/ekf"], ELLIPSE_POINTS);
        assert_eq!(v["spheres"]["/scene/scan"], 2);
        assert_eq!(
            v["cube_sizes"],
            serde_json::json!([CAR_SIZE_M]),
            "every car the same size"
        );
        assert_eq!(v["timestamps_are_log_times"], true, "{v}");
    }
}
