//! `launch/foxglove/layout.json` refers only to channels the recorder writes: every plot series
//! (`/topic.field`, also the x-axis paths) names a field of that channel's JSON Schema, and every
//! 3D topic is a `foxglove.PoseInFrame` channel.

use std::collections::BTreeMap;

use recorder::channels::{self, ChannelSpec, ESTIMATE_POSE_TOPIC_PREFIX, ESTIMATE_TOPIC_PREFIX};

fn spec_of(topic: &str) -> Option<ChannelSpec> {
    if let Some(name) = topic.strip_prefix(ESTIMATE_TOPIC_PREFIX) {
        return Some(channels::estimate(name));
    }
    if let Some(name) = topic.strip_prefix(ESTIMATE_POSE_TOPIC_PREFIX) {
        return Some(channels::estimate_pose(name));
    }
    channels::fixed().into_iter().find(|c| c.topic == topic)
}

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

#[test]
fn the_layout_names_only_recorded_topics_and_fields() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/foxglove/layout.json"
    );
    let text = std::fs::read_to_string(path).expect("layout.json");
    let layout: serde_json::Value = serde_json::from_str(&text).expect("layout is JSON");
    let panels = layout["configById"].as_object().expect("configById");
    let mut paths = Vec::new();
    let mut pose_topics = Vec::new();
    for (id, config) in panels {
        if id.starts_with("Plot!") {
            plot_paths(config, &mut paths);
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
    }
    assert!(paths.len() >= 20, "{paths:?}");
    let mut fields_seen: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for p in &paths {
        let (topic, field) = p
            .rsplit_once('.')
            .unwrap_or_else(|| panic!("{p}: no field"));
        let topic = topic.trim_matches('"');
        let spec = spec_of(topic).unwrap_or_else(|| panic!("{p}: not a recorded topic"));
        let schema: serde_json::Value = serde_json::from_slice(&spec.schema).expect("schema");
        assert!(
            schema["properties"][field].is_object(),
            "{p}: no field '{field}'"
        );
        fields_seen
            .entry(topic.to_string())
            .or_default()
            .push(field.to_string());
    }
    for topic in ["/truth", "/estimate/ycoo", "/estimate/luenberger"] {
        for field in ["x_m", "y_m", "psi_deg", "v_mps"] {
            assert!(
                fields_seen
                    .get(topic)
                    .is_some_and(|f| f.iter().any(|x| x == field)),
                "no plot of {topic}.{field}"
            );
        }
    }
    assert_eq!(pose_topics.len(), 3, "{pose_topics:?}");
    for topic in pose_topics {
        let spec = spec_of(&topic).unwrap_or_else(|| panic!("{topic}: not recorded"));
        assert_eq!(spec.schema_name, channels::POSE_SCHEMA_NAME, "{topic}");
    }
}
