//! The channels of a recording (the same on the live WebSocket): topic, schema name, schema and
//! encodings. The run's data are JSON channels (message encoding `json`, schema encoding
//! `jsonschema`); the 3D scene (`/scene/...`, `/tf`; feature `scene`) is Foxglove's well-known
//! protobuf messages (message and schema encoding `protobuf`, the schema a `FileDescriptorSet`).
//!
//! Log times are CLOCK_REALTIME (see [`crate::writer`]): a payload's `publish_realtime_ns`, or
//! its monotonic stamp mapped with the recorder's offset (marked "mapped" below).
//!
//! | topic | schema | log time | one message per |
//! |---|---|---|---|
//! | `/radar` | `ycoo.RadarSample` | `publish_realtime_ns` | radar sample |
//! | `/truth` | `ycoo.TruthSample` | that of the same seq's radar sample | truth sample |
//! | `/estimate/<name>` | `ycoo.Estimate` | `publish_realtime_ns` | estimate of estimator `<name>` |
//! | `/error/<name>` | `ycoo.EstimateError` | as `/estimate/<name>` | estimate whose truth the recorder saw |
//! | `/emulator/status` | `ycoo.EmulatorStatus` | receipt time, mapped | emulator status (start, end) |
//! | `/world/truth` | `foxglove.PoseInFrame` | as `/truth` | truth sample |
//! | `/world/estimate/<name>` | `foxglove.PoseInFrame` | as `/estimate/<name>` | estimate with a finite position |
//! | `/scan` | `ycoo.Scan` | `publish_realtime_ns` | multi-target scan (its detections) |
//! | `/truth_scan` | `ycoo.TruthScan` | that of the same seq's scan | truth scan (vehicles in view) |
//! | `/tracks/<name>` | `ycoo.TrackList` | `publish_realtime_ns` | track list of tracker `<name>` |
//! | `/world/scan` | `foxglove.PosesInFrame` | as `/scan` | scan (finite detections, heading 0) |
//! | `/world/truth_scan` | `foxglove.PosesInFrame` | as `/truth_scan` | truth scan |
//! | `/world/tracks/<name>` | `foxglove.PosesInFrame` | as `/tracks/<name>` | track list |
//! | `/scene/truth` | `foxglove.SceneUpdate` | as `/truth` | truth sample |
//! | `/scene/estimate/<name>` | `foxglove.SceneUpdate` | as `/estimate/<name>` | estimate |
//! | `/scene/scan` | `foxglove.SceneUpdate` | as `/scan` | scan |
//! | `/scene/truth_scan` | `foxglove.SceneUpdate` | as `/truth_scan` | truth scan |
//! | `/scene/tracks/<name>` | `foxglove.SceneUpdate` | as `/tracks/<name>` | track list |
//! | `/scene/radar` | `foxglove.SceneUpdate` | the first scene message's | one, the radar's field of view (when the recorder is told it) |
//! | `/tf` | `foxglove.FrameTransforms` | the first scene message's | one, `world` -> `radar` |
//!
//! The `/world/...` poses (JSON) are written only when asked for ([`crate::writer::Options`]:
//! the `/scene/...` channels draw the same vehicles). `/radar`, `/truth` and `/emulator/status`
//! exist from the start (`fixed`); the others appear with their first message (a single-target
//! recording has no scan channels, a multi-target one has empty `/radar` and `/truth`).
//!
//! Adding a channel is one function here returning a `ChannelSpec` (for a
//! [`crate::records::Record`] type: `ChannelSpec::json::<T>(topic)`), one record type in
//! [`crate::records`] or [`crate::multi`], and one arm in [`crate::writer::Writer::write`].

use std::sync::Arc;

use crate::multi::{RecordedScan, RecordedTrackList, RecordedTruthScan};
use crate::records::{
    Record, RecordedEstimate, RecordedEstimateError, RecordedRadar, RecordedStatus, RecordedTruth,
};

/// The frame every pose is in (the 3D panel's display frame).
pub use crate::records::FRAME_ID;
/// Message encoding of the JSON channels.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of the JSON channels.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Message and schema encoding of the scene's channels.
pub const PROTOBUF_ENCODING: &str = "protobuf";

/// Topic of the radar samples.
pub const RADAR_TOPIC: &str = "/radar";
/// Topic of the truth samples.
pub const TRUTH_TOPIC: &str = "/truth";
/// Topic of the emulator's status.
pub const STATUS_TOPIC: &str = "/emulator/status";
/// `/estimate/<name>`.
pub const ESTIMATE_TOPIC_PREFIX: &str = "/estimate/";
/// `/error/<name>`.
pub const ERROR_TOPIC_PREFIX: &str = "/error/";
/// Topic of the truth's pose (Foxglove's 3D panel).
pub const TRUTH_POSE_TOPIC: &str = "/world/truth";
/// `/world/estimate/<name>`.
pub const ESTIMATE_POSE_TOPIC_PREFIX: &str = "/world/estimate/";

/// Topic of the multi-target scans.
pub const SCAN_TOPIC: &str = "/scan";
/// Topic of the multi-target truth scans.
pub const TRUTH_SCAN_TOPIC: &str = "/truth_scan";
/// `/tracks/<name>`.
pub const TRACKS_TOPIC_PREFIX: &str = "/tracks/";
/// Topic of the scans' detections as poses.
pub const SCAN_POSES_TOPIC: &str = "/world/scan";
/// Topic of the truth scans' vehicles as poses.
pub const TRUTH_SCAN_POSES_TOPIC: &str = "/world/truth_scan";
/// `/world/tracks/<name>`.
pub const TRACKS_POSES_TOPIC_PREFIX: &str = "/world/tracks/";

/// Topic of the truth in the 3D scene.
pub const SCENE_TRUTH_TOPIC: &str = "/scene/truth";
/// `/scene/estimate/<name>`.
pub const SCENE_ESTIMATE_TOPIC_PREFIX: &str = "/scene/estimate/";
/// Topic of the scans' detections in the 3D scene.
pub const SCENE_SCAN_TOPIC: &str = "/scene/scan";
/// Topic of the truth scans' vehicles in the 3D scene.
pub const SCENE_TRUTH_SCAN_TOPIC: &str = "/scene/truth_scan";
/// `/scene/tracks/<name>`.
pub const SCENE_TRACKS_TOPIC_PREFIX: &str = "/scene/tracks/";
/// Topic of the radar's field of view in the 3D scene.
pub const SCENE_RADAR_TOPIC: &str = "/scene/radar";
/// Topic of the frame transforms.
pub const TF_TOPIC: &str = "/tf";
/// Schema name of the scene channels.
pub const SCENE_SCHEMA_NAME: &str = "foxglove.SceneUpdate";
/// Schema name of the transforms channel.
pub const TF_SCHEMA_NAME: &str = "foxglove.FrameTransforms";

/// Schema name of the pose channels (Foxglove's well-known schema).
pub const POSE_SCHEMA_NAME: &str = "foxglove.PoseInFrame";
const POSE_SCHEMA: &str = include_str!("../schemas/foxglove.PoseInFrame.json");
/// Schema name of the multi-target position channels (Foxglove's well-known schema).
pub const POSES_SCHEMA_NAME: &str = "foxglove.PosesInFrame";
const POSES_SCHEMA: &str = include_str!("../schemas/foxglove.PosesInFrame.json");

/// One channel: topic, schema name, schema and encodings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic.
    pub topic: String,
    /// The schema's name.
    pub schema_name: String,
    /// The schema (JSON Schema text, or a protobuf `FileDescriptorSet`).
    pub schema: Arc<[u8]>,
    /// The schema's encoding ([`SCHEMA_ENCODING`] or [`PROTOBUF_ENCODING`]).
    pub schema_encoding: &'static str,
    /// The messages' encoding ([`MESSAGE_ENCODING`] or [`PROTOBUF_ENCODING`]).
    pub message_encoding: &'static str,
}

impl ChannelSpec {
    /// A channel of record type `T` (its JSON Schema derived from the type).
    pub fn json<T: Record>(topic: &str) -> Self {
        let schema = schemars::schema_for!(T);
        let text = serde_json::to_vec_pretty(&schema).unwrap_or_default();
        Self::json_schema(topic, T::SCHEMA_NAME, text.into())
    }

    /// A JSON channel with the JSON Schema `schema`.
    fn json_schema(topic: &str, schema_name: &str, schema: Arc<[u8]>) -> Self {
        Self {
            topic: topic.to_string(),
            schema_name: schema_name.to_string(),
            schema,
            schema_encoding: SCHEMA_ENCODING,
            message_encoding: MESSAGE_ENCODING,
        }
    }

    /// A protobuf channel of Foxglove's message type `T` (its schema the SDK's descriptor).
    #[cfg(feature = "scene")]
    pub fn protobuf<T: foxglove::Encode>(topic: &str) -> Self {
        let (schema_name, schema) = T::get_schema()
            .map(|s| (s.name, Arc::from(s.data.as_ref())))
            .unwrap_or_default();
        Self {
            topic: topic.to_string(),
            schema_name,
            schema,
            schema_encoding: PROTOBUF_ENCODING,
            message_encoding: PROTOBUF_ENCODING,
        }
    }

    /// A `foxglove.PoseInFrame` channel.
    pub fn pose(topic: &str) -> Self {
        Self::json_schema(topic, POSE_SCHEMA_NAME, Arc::from(POSE_SCHEMA.as_bytes()))
    }

    /// A `foxglove.PosesInFrame` channel.
    pub fn poses(topic: &str) -> Self {
        Self::json_schema(topic, POSES_SCHEMA_NAME, Arc::from(POSES_SCHEMA.as_bytes()))
    }
}

/// The radar channel.
pub fn radar() -> ChannelSpec {
    ChannelSpec::json::<RecordedRadar>(RADAR_TOPIC)
}

/// The truth channel.
pub fn truth() -> ChannelSpec {
    ChannelSpec::json::<RecordedTruth>(TRUTH_TOPIC)
}

/// The emulator's status channel.
pub fn status() -> ChannelSpec {
    ChannelSpec::json::<RecordedStatus>(STATUS_TOPIC)
}

/// The truth's pose channel.
pub fn truth_pose() -> ChannelSpec {
    ChannelSpec::pose(TRUTH_POSE_TOPIC)
}

/// The estimate channel of estimator `name`.
pub fn estimate(name: &str) -> ChannelSpec {
    ChannelSpec::json::<RecordedEstimate>(&format!("{ESTIMATE_TOPIC_PREFIX}{name}"))
}

/// The error channel of estimator `name`.
pub fn estimate_error(name: &str) -> ChannelSpec {
    ChannelSpec::json::<RecordedEstimateError>(&format!("{ERROR_TOPIC_PREFIX}{name}"))
}

/// The pose channel of estimator `name`.
pub fn estimate_pose(name: &str) -> ChannelSpec {
    ChannelSpec::pose(&format!("{ESTIMATE_POSE_TOPIC_PREFIX}{name}"))
}

/// The scan channel.
pub fn scan() -> ChannelSpec {
    ChannelSpec::json::<RecordedScan>(SCAN_TOPIC)
}

/// The truth-scan channel.
pub fn truth_scan() -> ChannelSpec {
    ChannelSpec::json::<RecordedTruthScan>(TRUTH_SCAN_TOPIC)
}

/// The track-list channel of tracker `name`.
pub fn tracks(name: &str) -> ChannelSpec {
    ChannelSpec::json::<RecordedTrackList>(&format!("{TRACKS_TOPIC_PREFIX}{name}"))
}

/// The scans' pose channel.
pub fn scan_poses() -> ChannelSpec {
    ChannelSpec::poses(SCAN_POSES_TOPIC)
}

/// The truth scans' pose channel.
pub fn truth_scan_poses() -> ChannelSpec {
    ChannelSpec::poses(TRUTH_SCAN_POSES_TOPIC)
}

/// The positions channel of tracker `name`.
pub fn tracks_poses(name: &str) -> ChannelSpec {
    ChannelSpec::poses(&format!("{TRACKS_POSES_TOPIC_PREFIX}{name}"))
}

/// The truth's scene channel.
#[cfg(feature = "scene")]
pub fn scene_truth() -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::SceneUpdate>(SCENE_TRUTH_TOPIC)
}

/// The scene channel of estimator `name`.
#[cfg(feature = "scene")]
pub fn scene_estimate(name: &str) -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::SceneUpdate>(&format!(
        "{SCENE_ESTIMATE_TOPIC_PREFIX}{name}"
    ))
}

/// The scans' scene channel.
#[cfg(feature = "scene")]
pub fn scene_scan() -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::SceneUpdate>(SCENE_SCAN_TOPIC)
}

/// The truth scans' scene channel.
#[cfg(feature = "scene")]
pub fn scene_truth_scan() -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::SceneUpdate>(SCENE_TRUTH_SCAN_TOPIC)
}

/// The scene channel of tracker `name`.
#[cfg(feature = "scene")]
pub fn scene_tracks(name: &str) -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::SceneUpdate>(&format!(
        "{SCENE_TRACKS_TOPIC_PREFIX}{name}"
    ))
}

/// The radar's field-of-view channel.
#[cfg(feature = "scene")]
pub fn scene_radar() -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::SceneUpdate>(SCENE_RADAR_TOPIC)
}

/// The frame transforms' channel.
#[cfg(feature = "scene")]
pub fn tf() -> ChannelSpec {
    ChannelSpec::protobuf::<foxglove::schemas::FrameTransforms>(TF_TOPIC)
}

/// The channels that exist from the start (estimators' channels appear with their first
/// estimate; the truth's pose only when the JSON poses are written).
pub fn fixed() -> Vec<ChannelSpec> {
    vec![radar(), truth(), status()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_with_the_schema_name_as_title() {
        for spec in fixed()
            .into_iter()
            .chain([truth_pose()])
            .chain([
                estimate("ycoo"),
                estimate_pose("ycoo"),
                estimate_error("ycoo"),
            ])
            .chain([scan(), truth_scan(), tracks("imm"), scan_poses()])
            .chain([truth_scan_poses(), tracks_poses("imm")])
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
        let scan: serde_json::Value = serde_json::from_slice(&scan().schema).expect("JSON");
        for field in ["seq", "t_sim_s", "publish_ns", "overflow", "detections"] {
            assert!(scan["properties"][field].is_object(), "{field}");
        }
        assert_eq!(tracks("imm").topic, "/tracks/imm");
        assert_eq!(tracks_poses("imm").schema_name, POSES_SCHEMA_NAME);
    }

    #[cfg(feature = "scene")]
    #[test]
    fn scene_channels_are_protobuf_with_the_sdks_descriptors() {
        for spec in [scene_truth(), scene_estimate("a"), scene_scan(), tf()]
            .into_iter()
            .chain([scene_truth_scan(), scene_tracks("imm")])
        {
            assert_eq!(spec.message_encoding, PROTOBUF_ENCODING, "{}", spec.topic);
            assert_eq!(spec.schema_encoding, PROTOBUF_ENCODING, "{}", spec.topic);
            assert!(!spec.schema.is_empty(), "{}", spec.topic);
        }
        assert_eq!(scene_truth().schema_name, SCENE_SCHEMA_NAME);
        assert_eq!(tf().schema_name, TF_SCHEMA_NAME);
        assert_eq!(scene_tracks("imm").topic, "/scene/tracks/imm");
    }
}
