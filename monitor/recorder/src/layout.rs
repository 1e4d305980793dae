//! A Foxglove layout for one run, built from the channels the run has (topics with at least one
//! message): the recorder writes it beside each recording (`run.mcap` -> `run.layout.json`),
//! `recorder layout --from FILE.mcap` builds it for any recording, and the shipped
//! `launch/foxglove/layout.json` is the one of the default run (`ycoo` and `luenberger`,
//! `default_run_topics`).
//!
//! Panels, each only when its channels exist:
//!
//! | panel | what |
//! |---|---|
//! | `3D!world` | the frame `world`: the scene (`/scene/...`: cars, labels, covariance ellipses, detections), and the JSON poses as arrows when the recording has them |
//! | `Plot!xy` | Y over X: truth, radar (dots), every estimator |
//! | `Plot!position_error` | `/error/<name>.position_error_m` of every estimator over time |
//! | `Plot!heading_error` | `/error/<name>.heading_error_deg` |
//! | `Plot!latency` | `/error/<name>.latency_us` (radar publish to estimate publish) |
//! | `Plot!speed` | `v_mps` of the truth and every estimator |
//! | `RawMessages!status` | `/emulator/status` (the run's start and end, pacing statistics) |
//!
//! The time plots use the messages' log time (CLOCK_REALTIME). A topic with characters other than
//! letters, digits, `_` and `/` is quoted in a message path (`"/error/ycoo-robust".latency_us`).

use std::collections::BTreeMap;

use serde_json::{json, Value};

use crate::channels::{
    ERROR_TOPIC_PREFIX, ESTIMATE_POSE_TOPIC_PREFIX, ESTIMATE_TOPIC_PREFIX, RADAR_TOPIC,
    SCAN_POSES_TOPIC, SCENE_ESTIMATE_TOPIC_PREFIX, SCENE_RADAR_TOPIC, SCENE_SCAN_TOPIC,
    SCENE_TRACKS_TOPIC_PREFIX, SCENE_TRUTH_SCAN_TOPIC, SCENE_TRUTH_TOPIC, STATUS_TOPIC, TF_TOPIC,
    TRACKS_POSES_TOPIC_PREFIX, TRUTH_POSE_TOPIC, TRUTH_SCAN_POSES_TOPIC, TRUTH_TOPIC,
};

/// The colour of the truth.
pub(crate) const TRUTH_COLOR: &str = "#2ca02c";
/// The colour of the radar's measurements and detections.
pub(crate) const RADAR_COLOR: &str = "#7f7f7f";
/// Colours of the estimators and trackers, in the order of their names.
const PALETTE: [&str; 8] = [
    "#1f77b4", "#ff7f0e", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
];

/// The estimators of the default run (`launch/run.sh`), whose layout is shipped.
pub const DEFAULT_ESTIMATORS: [&str; 2] = ["ycoo", "luenberger"];

/// The topics a single-target run with `estimators` records by default (each with messages:
/// the scene, no JSON poses).
pub fn single_target_topics(estimators: &[&str]) -> BTreeMap<String, u64> {
    let mut t: BTreeMap<String, u64> = [
        RADAR_TOPIC,
        TRUTH_TOPIC,
        STATUS_TOPIC,
        SCENE_TRUTH_TOPIC,
        TF_TOPIC,
    ]
    .into_iter()
    .map(|s| (s.to_string(), 1))
    .collect();
    for name in estimators {
        for prefix in [
            ESTIMATE_TOPIC_PREFIX,
            SCENE_ESTIMATE_TOPIC_PREFIX,
            ERROR_TOPIC_PREFIX,
        ] {
            t.insert(format!("{prefix}{name}"), 1);
        }
    }
    t
}

/// The topics of the default run.
pub fn default_run_topics() -> BTreeMap<String, u64> {
    single_target_topics(&DEFAULT_ESTIMATORS)
}

/// A topic as the head of a Foxglove message path (quoted unless plain).
pub fn path_topic(topic: &str) -> String {
    if topic
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
    {
        topic.to_string()
    } else {
        format!("\"{topic}\"")
    }
}

/// `topic.field` as a Foxglove message path.
pub fn message_path(topic: &str, field: &str) -> String {
    format!("{}.{field}", path_topic(topic))
}

/// The names after `prefix` of the present topics, sorted.
fn names(present: &[&str], prefix: &str) -> Vec<String> {
    present
        .iter()
        .filter_map(|t| t.strip_prefix(prefix))
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .collect()
}

fn arrow(color: &str, scale: f64) -> Value {
    json!({
        "visible": true,
        "type": "arrow",
        "color": color,
        "arrowScale": [2.0 * scale, 0.3 * scale, 0.3 * scale],
    })
}

fn series(path: String, label: &str, color: &str) -> Value {
    json!({
        "value": path,
        "enabled": true,
        "timestampMethod": "receiveTime",
        "label": label,
        "color": color,
    })
}

fn time_plot(title: &str, y_label: &str, paths: Vec<Value>) -> Value {
    json!({
        "paths": paths,
        "xAxisVal": "timestamp",
        "yAxisLabel": y_label,
        "showLegend": true,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": true,
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "isSynced": true,
        "timeWindowMode": "automatic",
        "title": title,
    })
}

fn three_d(topics: serde_json::Map<String, Value>) -> Value {
    json!({
        "cameraState": {
            "perspective": false,
            "distance": 80,
            "phi": 0,
            "thetaOffset": 0,
            "target": [0, 0, 0],
            "targetOffset": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.5,
            "far": 5000,
        },
        "followMode": "follow-position",
        "followTf": crate::channels::FRAME_ID,
        "scene": { "enableStats": false, "transforms": { "visible": false } },
        "topics": topics,
        "layers": {
            "grid": {
                "visible": true,
                "frameLocked": true,
                "label": "Grid",
                "instanceId": "grid",
                "layerId": "foxglove.Grid",
                "size": 200,
                "divisions": 40,
                "lineWidth": 1,
                "color": "#248eff40",
                "position": [0, 0, 0],
                "rotation": [0, 0, 0],
            }
        },
    })
}

/// Panels stacked in `direction`, split evenly (a panel id alone if only one).
fn stack(ids: &[String], direction: &str) -> Option<Value> {
    match ids {
        [] => None,
        [one] => Some(Value::String(one.clone())),
        _ => {
            let half = ids.len() / 2;
            Some(json!({
                "direction": direction,
                "splitPercentage": 100.0 * half as f64 / ids.len() as f64,
                "first": stack(&ids[..half], direction),
                "second": stack(&ids[half..], direction),
            }))
        }
    }
}

/// The colour of the `i`-th estimator or tracker.
pub(crate) fn color(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// The channels of a run that the panels draw from: its topics with messages and the names of
/// its estimators.
struct Present<'a> {
    topics: Vec<&'a str>,
    estimators: Vec<String>,
}

impl<'a> Present<'a> {
    /// The topics of `topics` with at least one message.
    fn of(topics: &'a BTreeMap<String, u64>) -> Self {
        let topics: Vec<&str> = topics
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(t, _)| t.as_str())
            .collect();
        let estimators = names(&topics, ESTIMATE_TOPIC_PREFIX);
        Self { topics, estimators }
    }

    /// True when the run has messages on `topic`.
    fn has(&self, topic: &str) -> bool {
        self.topics.contains(&topic)
    }

    /// The names after `prefix` of the present topics, sorted.
    fn names(&self, prefix: &str) -> Vec<String> {
        names(&self.topics, prefix)
    }
}

/// The panels laid out so far: their configurations by id and the ids of the left and right
/// columns, top to bottom.
#[derive(Default)]
struct Panels {
    config: serde_json::Map<String, Value>,
    left: Vec<String>,
    right: Vec<String>,
}

impl Panels {
    /// Adds the panel `id` at the bottom of the left column.
    fn push_left(&mut self, id: &str, panel: Value) {
        self.config.insert(id.into(), panel);
        self.left.push(id.to_string());
    }

    /// Adds the panel `id` at the bottom of the right column.
    fn push_right(&mut self, id: &str, panel: Value) {
        self.config.insert(id.into(), panel);
        self.right.push(id.to_string());
    }

    /// The layout of these panels: the left column beside the right one.
    fn into_layout(self) -> Value {
        let tree = match (stack(&self.left, "column"), stack(&self.right, "column")) {
            (Some(l), Some(r)) => json!({
                "direction": "row",
                "splitPercentage": 45,
                "first": l,
                "second": r,
            }),
            (Some(one), None) | (None, Some(one)) => one,
            (None, None) => Value::Null,
        };
        json!({
            "configById": self.config,
            "globalVariables": {},
            "userNodes": {},
            "playbackConfig": { "speed": 1 },
            "layout": tree,
        })
    }
}

/// A scene topic shown (its messages carry their colours).
fn visible() -> Value {
    json!({ "visible": true })
}

/// The 3D panel: the scene's truth, estimates, scans, truth scans and tracks, and the JSON poses
/// as arrows, in the frame `world` (none without any of them).
fn world_panel(run: &Present<'_>) -> Option<Value> {
    let mut pose_topics = serde_json::Map::new();
    for topic in [
        SCENE_RADAR_TOPIC,
        SCENE_TRUTH_TOPIC,
        SCENE_TRUTH_SCAN_TOPIC,
        SCENE_SCAN_TOPIC,
    ] {
        if run.has(topic) {
            pose_topics.insert(topic.into(), visible());
        }
    }
    for prefix in [SCENE_ESTIMATE_TOPIC_PREFIX, SCENE_TRACKS_TOPIC_PREFIX] {
        for name in run.names(prefix) {
            pose_topics.insert(format!("{prefix}{name}"), visible());
        }
    }
    if run.has(TRUTH_POSE_TOPIC) {
        pose_topics.insert(TRUTH_POSE_TOPIC.into(), arrow(TRUTH_COLOR, 1.0));
    }
    for (i, name) in run.names(ESTIMATE_POSE_TOPIC_PREFIX).iter().enumerate() {
        let topic = format!("{ESTIMATE_POSE_TOPIC_PREFIX}{name}");
        pose_topics.insert(topic, arrow(color(i), 1.0));
    }
    if run.has(TRUTH_SCAN_POSES_TOPIC) {
        pose_topics.insert(TRUTH_SCAN_POSES_TOPIC.into(), arrow(TRUTH_COLOR, 1.0));
    }
    if run.has(SCAN_POSES_TOPIC) {
        pose_topics.insert(SCAN_POSES_TOPIC.into(), arrow(RADAR_COLOR, 0.5));
    }
    for (i, name) in run.names(TRACKS_POSES_TOPIC_PREFIX).iter().enumerate() {
        let topic = format!("{TRACKS_POSES_TOPIC_PREFIX}{name}");
        pose_topics.insert(topic, arrow(color(i), 1.0));
    }
    (!pose_topics.is_empty()).then(|| three_d(pose_topics))
}

/// A curve of `topic`'s `y_m` over its `x_m`.
fn xy_series(topic: &str, label: &str, color: &str) -> Value {
    let mut s = series(message_path(topic, "y_m"), label, color);
    s["xValuePath"] = Value::String(message_path(topic, "x_m"));
    s
}

/// The plot of Y over X: truth, radar (dots), every estimator (none without any of them).
fn xy_panel(run: &Present<'_>) -> Option<Value> {
    let mut xy = Vec::new();
    if run.has(TRUTH_TOPIC) {
        xy.push(xy_series(TRUTH_TOPIC, "truth", TRUTH_COLOR));
    }
    if run.has(RADAR_TOPIC) {
        let mut s = xy_series(RADAR_TOPIC, "radar", RADAR_COLOR);
        s["showLine"] = Value::Bool(false);
        xy.push(s);
    }
    for (i, name) in run.estimators.iter().enumerate() {
        let topic = format!("{ESTIMATE_TOPIC_PREFIX}{name}");
        xy.push(xy_series(&topic, name, color(i)));
    }
    let x_axis = xy.first()?["xValuePath"].clone();
    Some(json!({
        "paths": xy,
        "xAxisVal": "custom",
        "xAxisPath": { "value": x_axis, "enabled": true },
        "timeRange": "all",
        "xAxisLabel": "X [m]",
        "yAxisLabel": "Y [m]",
        "showLegend": true,
        "legendDisplay": "floating",
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "isSynced": true,
        "title": "Y over X",
    }))
}

/// The emulator's status as raw messages (none without a status).
fn status_panel(run: &Present<'_>) -> Option<Value> {
    run.has(STATUS_TOPIC).then(|| {
        json!({
            "topicPath": STATUS_TOPIC,
            "diffEnabled": false,
            "diffMethod": "custom",
            "diffTopicPath": "",
            "showFullMessageForDiff": false,
            "expansion": "all",
        })
    })
}

/// The time plots of the estimators' errors and latency, with their ids (none without an
/// estimator that has errors).
fn error_panels(run: &Present<'_>) -> Vec<(&'static str, Value)> {
    let with_errors: Vec<(usize, &String)> = run
        .estimators
        .iter()
        .enumerate()
        .filter(|(_, n)| run.has(&format!("{ERROR_TOPIC_PREFIX}{n}")))
        .collect();
    if with_errors.is_empty() {
        return Vec::new();
    }
    [
        (
            "Plot!position_error",
            "position error",
            "position_error_m",
            "[m]",
        ),
        (
            "Plot!heading_error",
            "heading error",
            "heading_error_deg",
            "[deg]",
        ),
        (
            "Plot!latency",
            "latency (radar publish -> estimate publish)",
            "latency_us",
            "[us]",
        ),
    ]
    .into_iter()
    .map(|(id, title, field, unit)| {
        let paths = with_errors
            .iter()
            .map(|(i, n)| {
                let topic = format!("{ERROR_TOPIC_PREFIX}{n}");
                series(message_path(&topic, field), n, color(*i))
            })
            .collect();
        (id, time_plot(title, &format!("{field} {unit}"), paths))
    })
    .collect()
}

/// The time plot of the speeds of the truth and every estimator (none without any of them).
fn speed_panel(run: &Present<'_>) -> Option<Value> {
    let mut speed = Vec::new();
    if run.has(TRUTH_TOPIC) {
        speed.push(series(
            message_path(TRUTH_TOPIC, "v_mps"),
            "truth",
            TRUTH_COLOR,
        ));
    }
    for (i, name) in run.estimators.iter().enumerate() {
        let topic = format!("{ESTIMATE_TOPIC_PREFIX}{name}");
        speed.push(series(message_path(&topic, "v_mps"), name, color(i)));
    }
    (!speed.is_empty()).then(|| time_plot("speed", "V [m/s]", speed))
}

/// The layout for a run whose topics (with their message counts) are `topics`; topics without
/// messages are left out.
pub fn layout(topics: &BTreeMap<String, u64>) -> Value {
    let run = Present::of(topics);
    let mut panels = Panels::default();
    // Left: the 3D panel, Y over X and the status.
    if let Some(panel) = world_panel(&run) {
        panels.push_left("3D!world", panel);
    }
    if let Some(panel) = xy_panel(&run) {
        panels.push_left("Plot!xy", panel);
    }
    if let Some(panel) = status_panel(&run) {
        panels.push_left("RawMessages!status", panel);
    }
    // Right, the time plots: each estimator's errors and latency, then the speeds.
    for (id, panel) in error_panels(&run) {
        panels.push_right(id, panel);
    }
    if let Some(panel) = speed_panel(&run) {
        panels.push_right("Plot!speed", panel);
    }
    panels.into_layout()
}

/// The layout as the text of a file (pretty JSON, one newline at the end).
pub fn layout_text(topics: &BTreeMap<String, u64>) -> String {
    let mut s = serde_json::to_string_pretty(&layout(topics)).unwrap_or_default();
    s.push('\n');
    s
}

/// Where the layout of the recording `mcap` goes: `run.mcap` -> `run.layout.json`.
pub fn layout_path_for(mcap: &std::path::Path) -> std::path::PathBuf {
    mcap.with_extension("layout.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_with_a_dash_are_quoted_in_message_paths() {
        assert_eq!(message_path("/truth", "x_m"), "/truth.x_m");
        assert_eq!(
            message_path("/error/ycoo-robust", "latency_us"),
            "\"/error/ycoo-robust\".latency_us"
        );
    }

    #[test]
    fn only_present_channels_get_panels() {
        let mut t = single_target_topics(&["ekf"]);
        t.insert("/estimate/empty".into(), 0);
        let l = layout(&t);
        let text = l.to_string();
        assert!(text.contains("/error/ekf.position_error_m"), "{text}");
        assert!(!text.contains("empty"), "{text}");
        assert!(
            l["configById"]["3D!world"]["topics"]["/scene/estimate/ekf"]["visible"]
                .as_bool()
                .expect("shown")
        );
        assert!(l["configById"]["3D!world"]["topics"]["/world/estimate/ekf"].is_null());
        // A multi-target run: a 3D panel of its poses and the status, no plots of a truth or
        // of estimators it does not have.
        let m: BTreeMap<String, u64> = [
            "/scan",
            "/world/scan",
            "/world/truth_scan",
            "/world/tracks/jpda",
            "/scene/scan",
            "/scene/tracks/jpda",
            "/emulator/status",
        ]
        .into_iter()
        .map(|s| (s.to_string(), 3))
        .chain([("/truth".to_string(), 0)])
        .collect();
        let l = layout(&m);
        let panels: Vec<&String> = l["configById"]
            .as_object()
            .expect("panels")
            .keys()
            .collect();
        assert_eq!(panels, ["3D!world", "RawMessages!status"]);
        assert_eq!(
            l["configById"]["3D!world"]["topics"]
                .as_object()
                .expect("topics")
                .len(),
            5
        );
    }

    #[test]
    fn the_layout_path_sits_beside_the_recording() {
        assert_eq!(
            layout_path_for(std::path::Path::new("out/run.mcap")),
            std::path::Path::new("out/run.layout.json")
        );
    }
}
