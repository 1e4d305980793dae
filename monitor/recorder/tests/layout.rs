//! The Foxglove layouts: the shipped `launch/foxglove/layout.json` is the generator's for the
//! default run and names only channels the recorder writes (every plot series, also the x-axis
//! paths, names a field of that channel's JSON Schema; every 3D topic is a scene channel); the
//! layout of a recording with another channel set (the realistic-radar pipeline's estimators,
//! written through the library's `Writer`) names only topics of that recording and fields of their
//! schemas as the file holds them, and `recorder layout --from` writes the same.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::collections::BTreeMap;

use recorder::channels::{self, ChannelSpec};

const SHIPPED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../launch/foxglove/layout.json"
);

/// Every string under the keys `value` and `xValuePath` of plot configurations.
fn plot_paths(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("value" | "xValuePath", serde_json::Value::String(s)) => out.push(s.clone()),
                    _ => plot_paths(x, out),
                }
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| plot_paths(x, out)),
        _ => {}
    }
}

/// (topic, field) of every plot path, the 3D panel's topics and the raw-messages topics.
struct Named {
    paths: Vec<(String, String)>,
    pose_topics: Vec<String>,
    raw_topics: Vec<String>,
}

fn named(layout: &serde_json::Value) -> Named {
    let panels = layout["configById"].as_object().expect("configById");
    let mut raw_paths = Vec::new();
    let mut pose_topics = Vec::new();
    let mut raw_topics = Vec::new();
    for (id, config) in panels {
        if id.starts_with("Plot!") {
            plot_paths(config, &mut raw_paths);
        }
        if id.starts_with("3D!") {
            pose_topics.extend(
                config["topics"]
                    .as_object()
                    .expect("topics")
                    .keys()
                    .cloned(),
            );
        }
        if id.starts_with("RawMessages!") {
            raw_topics.push(config["topicPath"].as_str().expect("topicPath").to_string());
        }
    }
    let paths = raw_paths
        .iter()
        .map(|p| {
            let (topic, field) = p
                .rsplit_once('.')
                .unwrap_or_else(|| panic!("{p}: no field"));
            let plain = topic.trim_matches('"');
            assert_eq!(
                topic.starts_with('"'),
                !plain
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/'),
                "{p}: quoted exactly when it must be"
            );
            (plain.to_string(), field.to_string())
        })
        .collect();
    Named {
        paths,
        pose_topics,
        raw_topics,
    }
}

fn spec_of(topic: &str) -> Option<ChannelSpec> {
    use recorder::channels::{
        ERROR_TOPIC_PREFIX, ESTIMATE_POSE_TOPIC_PREFIX, ESTIMATE_TOPIC_PREFIX,
        SCENE_ESTIMATE_TOPIC_PREFIX, SCENE_TRUTH_TOPIC,
    };
    if let Some(name) = topic.strip_prefix(SCENE_ESTIMATE_TOPIC_PREFIX) {
        return Some(channels::scene_estimate(name));
    }
    if topic == SCENE_TRUTH_TOPIC {
        return Some(channels::scene_truth());
    }
    if let Some(name) = topic.strip_prefix(ESTIMATE_TOPIC_PREFIX) {
        return Some(channels::estimate(name));
    }
    if let Some(name) = topic.strip_prefix(ESTIMATE_POSE_TOPIC_PREFIX) {
        return Some(channels::estimate_pose(name));
    }
    if let Some(name) = topic.strip_prefix(ERROR_TOPIC_PREFIX) {
        return Some(channels::estimate_error(name));
    }
    channels::fixed().into_iter().find(|c| c.topic == topic)
}

fn has_field(schema: &[u8], field: &str) -> bool {
    let schema: serde_json::Value = serde_json::from_slice(schema).expect("schema is JSON");
    schema["properties"][field].is_object()
}

#[test]
fn the_shipped_layout_is_the_generators_for_the_default_run() {
    let text = std::fs::read_to_string(SHIPPED).expect("layout.json");
    let shipped: serde_json::Value = serde_json::from_str(&text).expect("layout is JSON");
    let generated = recorder::layout::layout(&recorder::layout::default_run_topics());
    assert_eq!(
        shipped, generated,
        "regenerate: recorder layout --estimators ycoo,luenberger --output launch/foxglove/layout.json"
    );
}

#[test]
fn the_shipped_layout_names_only_recorded_topics_and_fields() {
    let text = std::fs::read_to_string(SHIPPED).expect("layout.json");
    let layout: serde_json::Value = serde_json::from_str(&text).expect("layout is JSON");
    let n = named(&layout);
    assert!(n.paths.len() >= 15, "{:?}", n.paths);
    for (topic, field) in &n.paths {
        let spec = spec_of(topic).unwrap_or_else(|| panic!("{topic}: not a recorded topic"));
        assert!(
            has_field(&spec.schema, field),
            "{topic}: no field '{field}'"
        );
    }
    for name in ["ycoo", "luenberger"] {
        for field in ["position_error_m", "heading_error_deg", "latency_us"] {
            let topic = format!("/error/{name}");
            assert!(
                n.paths.iter().any(|(t, f)| *t == topic && f == field),
                "no plot of {topic}.{field}"
            );
        }
    }
    assert_eq!(n.pose_topics.len(), 3, "{:?}", n.pose_topics);
    for topic in &n.pose_topics {
        let spec = spec_of(topic).unwrap_or_else(|| panic!("{topic}: not recorded"));
        assert_eq!(spec.schema_name, channels::SCENE_SCHEMA_NAME, "{topic}");
    }
    assert_eq!(n.raw_topics, ["/emulator/status"]);
}

#[test]
fn a_recordings_layout_names_only_its_channels_and_their_fields() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("realistic.mcap");
    // The realistic-radar pipeline's estimators, 100 Hz.
    common::synthetic_recording(&file, &["ekf", "imm", "ycoo-robust"], 20, 10_000_000)?;
    let in_file: BTreeMap<String, recorder::RecordedChannel> = recorder::read_channels_mcap(&file)?
        .into_iter()
        .map(|c| (c.topic.clone(), c))
        .collect();
    let topics: BTreeMap<String, u64> = in_file
        .iter()
        .map(|(t, c)| (t.clone(), c.messages))
        .collect();
    assert_eq!(topics["/error/ycoo-robust"], 20);
    let layout = recorder::layout::layout(&topics);
    let n = named(&layout);
    for (topic, field) in &n.paths {
        let c = in_file
            .get(topic)
            .unwrap_or_else(|| panic!("{topic}: not in the recording"));
        assert!(c.messages > 0, "{topic}: no messages");
        assert!(has_field(&c.schema, field), "{topic}: no field '{field}'");
    }
    for name in ["ekf", "imm", "ycoo-robust"] {
        assert!(
            n.paths
                .iter()
                .any(|(t, f)| *t == format!("/error/{name}") && f == "latency_us"),
            "no latency plot of {name}"
        );
    }
    assert!(
        !n.paths
            .iter()
            .any(|(t, _)| t.ends_with("/ycoo") || t.ends_with("/luenberger")),
        "no estimator the run did not have: {:?}",
        n.paths
    );
    assert_eq!(n.pose_topics.len(), 4, "{:?}", n.pose_topics);
    for topic in n.pose_topics.iter().chain(&n.raw_topics) {
        assert!(
            in_file.get(topic).is_some_and(|c| c.messages > 0),
            "{topic}: not in the recording"
        );
    }
    for topic in &n.pose_topics {
        assert_eq!(in_file[topic].schema_name, channels::SCENE_SCHEMA_NAME);
    }

    // The command writes the same layout.
    let out = dir.path().join("realistic.layout.json");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args(["layout", "--from"])
        .arg(&file)
        .arg("--output")
        .arg(&out)
        .status()?;
    assert!(status.success());
    let written: serde_json::Value = serde_json::from_slice(&std::fs::read(&out)?)?;
    assert_eq!(written, layout);
    // An unreadable recording: exit 2, the file named, nothing written.
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not mcap")?;
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args(["layout", "--from"])
        .arg(&bad)
        .arg("--output")
        .arg(dir.path().join("bad.layout.json"))
        .output()?;
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.mcap"));
    assert!(!dir.path().join("bad.layout.json").exists());
    Ok(())
}

#[test]
fn a_truncated_recording_gets_the_layout_of_what_was_read() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let whole = dir.path().join("whole.mcap");
    // Many chunks, so that a cut leaves whole chunks before it.
    common::synthetic_recording(&whole, &["ekf", "imm"], 6000, 1_000_000)?;
    let bytes = std::fs::read(&whole)?;
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2])?;
    assert!(
        recorder::read_channels_mcap(&cut).is_err(),
        "the strict reader refuses it"
    );
    let out = dir.path().join("cut.layout.json");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args(["layout", "--from"])
        .arg(&cut)
        .arg("--output")
        .arg(&out)
        .output()?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("ends early") && stderr.contains("cut.mcap"),
        "{stderr}"
    );
    let layout: serde_json::Value = serde_json::from_slice(&std::fs::read(&out)?)?;
    let n = named(&layout);
    for name in ["ekf", "imm"] {
        let topic = format!("/error/{name}");
        assert!(
            n.paths.iter().any(|(t, _)| *t == topic),
            "{topic}: {:?}",
            n.paths
        );
    }
    Ok(())
}
