//! The channels of a recording (the same on the live WebSocket): topic, schema name and JSON
//! Schema. Every channel has message encoding `json` and schema encoding `jsonschema`.
//!
//! | topic | schema | log time | one message per |
//! |---|---|---|---|
//! | `/radar` | `ycoo.RadarSample` | `publish_ns` | radar sample |
//! | `/truth` | `ycoo.TruthSample` | publish time of the same seq's radar sample | truth sample |
//! | `/estimate/<name>` | `ycoo.Estimate` | `publish_ns` | estimate of estimator `<name>` |
//! | `/emulator/status` | `ycoo.EmulatorStatus` | receipt time | emulator status (start, end) |
//! | `/world/truth` | `foxglove.PoseInFrame` | as `/truth` | truth sample |
//! | `/world/estimate/<name>` | `foxglove.PoseInFrame` | as `/estimate/<name>` | estimate with a finite position |
//!
//! Adding a channel (e.g. multi-target scans) is one function here returning a [`ChannelSpec`]
//! (for a [`crate::records::Record`] type: `ChannelSpec::json::<T>(topic)`), one record type in
//! [`crate::records`], and one arm in [`crate::writer::Writer::write`].

use std::sync::Arc;

use crate::records::{Record, RecordedEstimate, RecordedRadar, RecordedStatus, RecordedTruth};

/// The frame every pose is in (the 3D panel's display frame).
pub use crate::records::FRAME_ID;
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";

pub const RADAR_TOPIC: &str = "/radar";
pub const TRUTH_TOPIC: &str = "/truth";
pub const STATUS_TOPIC: &str = "/emulator/status";
/// `/estimate/<name>`.
pub const ESTIMATE_TOPIC_PREFIX: &str = "/estimate/";
pub const TRUTH_POSE_TOPIC: &str = "/world/truth";
/// `/world/estimate/<name>`.
pub const ESTIMATE_POSE_TOPIC_PREFIX: &str = "/world/estimate/";

/// Schema name of the pose channels (Foxglove's well-known schema).
pub const POSE_SCHEMA_NAME: &str = "foxglove.PoseInFrame";
const POSE_SCHEMA: &str = include_str!("../schemas/foxglove.PoseInFrame.json");

/// One channel: topic, schema name and schema (JSON Schema text).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    pub topic: String,
    pub schema_name: String,
    pub schema: Arc<[u8]>,
}

impl ChannelSpec {
    /// A channel of record type `T` (its JSON Schema derived from the type).
    pub fn json<T: Record>(topic: &str) -> Self {
        let schema = schemars::schema_for!(T);
        let text = serde_json::to_vec_pretty(&schema).unwrap_or_default();
        Self {
            topic: topic.to_string(),
            schema_name: T::SCHEMA_NAME.to_string(),
            schema: text.into(),
        }
    }

    /// A `foxglove.PoseInFrame` channel.
    pub fn pose(topic: &str) -> Self {
        Self {
            topic: topic.to_string(),
            schema_name: POSE_SCHEMA_NAME.to_string(),
            schema: Arc::from(POSE_SCHEMA.as_bytes()),
        }
    }
}

pub fn radar() -> ChannelSpec {
    ChannelSpec::json::<RecordedRadar>(RADAR_TOPIC)
}

pub fn truth() -> ChannelSpec {
    ChannelSpec::json::<RecordedTruth>(TRUTH_TOPIC)
}

pub fn status() -> ChannelSpec {
    ChannelSpec::json::<RecordedStatus>(STATUS_TOPIC)
}

pub fn truth_pose() -> ChannelSpec {
    ChannelSpec::pose(TRUTH_POSE_TOPIC)
}

/// The estimate channel of estimator `name`.
pub fn estimate(name: &str) -> ChannelSpec {
    ChannelSpec::json::<RecordedEstimate>(&format!("{ESTIMATE_TOPIC_PREFIX}{name}"))
}

/// The pose channel of estimator `name`.
pub fn estimate_pose(name: &str) -> ChannelSpec {
    ChannelSpec::pose(&format!("{ESTIMATE_POSE_TOPIC_PREFIX}{name}"))
}

/// The channels that exist from the start (estimators' channels appear with their first
/// estimate).
pub fn fixed() -> Vec<ChannelSpec> {
    vec![radar(), truth(), status(), truth_pose()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_with_the_schema_name_as_title() {
        for spec in fixed()
            .into_iter()
            .chain([estimate("ycoo"), estimate_pose("ycoo")])
        {
            let v: serde_json::Value =
                serde_json::from_slice(&spec.schema).expect("schema is JSON");
            assert_eq!(v["title"], spec.schema_name.as_str(), "{}", spec.topic);
            assert!(v["properties"].is_object(), "{}", spec.topic);
        }
        let radar: serde_json::Value = serde_json::from_slice(&radar().schema).expect("JSON");
        for field in ["seq", "t_sim_s", "publish_ns", "x_m", "y_m", "flags"] {
            assert!(radar["properties"][field].is_object(), "{field}");
        }
        assert_eq!(estimate("a b").topic, "/estimate/a b");
    }
}
