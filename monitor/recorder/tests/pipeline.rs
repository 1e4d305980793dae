//! The recorder joined to a short real pipeline (monitor, two estimators, the emulator; own run
//! id; the launcher's guard stops every process and removes the run's iceoryx2 resources even
//! when the test fails). The recording is checked three ways: with the Rust `mcap` crate (channels,
//! schemas, one message per sample), with the library's own readers, and, when the PyPI packages
//! are importable, with the Python `mcap` reader and a Python Foxglove WebSocket client that
//! watched the live view during the run. Nothing about timing is asserted, except that the log
//! times are the wall clock of the run (within a few seconds of CLOCK_REALTIME read before and
//! after it) and in order across topics.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod common;

use std::collections::{BTreeMap, BTreeSet};

use estimator_core::estimate::Algo;
use pipeline_tests::{services_of, TestRun, LONG};
use wire::payload::{RADAR_LAST, RADAR_VALID};

const RECORDER: &str = "recorder";
const WS_CLIENT: &str = "ws-client";
/// Radar messages the WebSocket client decodes.
const WS_MESSAGES: usize = 200;

/// Per topic: (schema name, schema encoding, message encoding, messages) as the Rust `mcap`
/// crate reads them, and the parsed messages of the JSON channels.
struct RustView {
    channels: BTreeMap<String, (String, String, String, u64)>,
    messages: BTreeMap<String, Vec<serde_json::Value>>,
}

fn read_with_mcap_crate(path: &std::path::Path) -> RustView {
    let bytes = std::fs::read(path).expect("the recording exists");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary parses")
        .expect("the file has a summary section");
    let stats = summary.stats.as_ref().expect("statistics record");
    let mut channels = BTreeMap::new();
    for (id, ch) in &summary.channels {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        if schema.encoding == "jsonschema" {
            serde_json::from_slice::<serde_json::Value>(&schema.data).expect("schema is JSON");
        }
        let count = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        channels.insert(
            ch.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                ch.message_encoding.clone(),
                count,
            ),
        );
    }
    let mut messages: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("message stream") {
        let m = m.expect("message reads");
        if m.channel.message_encoding != "json" {
            // The scene (protobuf): decoded in scene_protobuf.rs.
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("message is JSON");
        messages.entry(m.channel.topic.clone()).or_default().push(v);
    }
    RustView { channels, messages }
}

fn seqs(values: &[serde_json::Value]) -> Vec<u64> {
    values
        .iter()
        .map(|v| v["seq"].as_u64().expect("seq"))
        .collect()
}

#[test]
fn a_recorded_run_has_one_message_per_sample_and_reads_back_everywhere() {
    let mut t = TestRun::new("rec");
    t.estimator("ycoo", Algo::Ycoo);
    t.estimator("luenberger", Algo::Luenberger);
    t.estimator_args(&["--scenario", "lane_change"]);
    t.emulator(&[
        "--scenario",
        "lane_change",
        "--duration",
        "1.5",
        "--noise",
        "paper",
        "--seed",
        "5",
    ]);
    let estimators = t.spec.estimators.clone();
    let run = t.spec.run_id.clone();
    let realtime_before_ns = pipeline_rt::clock::realtime_ns();
    let mut p = t.bare();
    let out = p.out_dir().to_path_buf();
    let file = out.join("run.mcap");

    // The documented start order (docs/recording.md): the monitor, the estimators, then the recorder (another radar
    // subscriber, counted in --wait-for-subscribers), then the emulator.
    p.spawn_monitor().expect("monitor");
    for e in &estimators {
        p.spawn_estimator(e).expect("estimator");
    }
    let rec_args: Vec<String> = [
        "--run-id",
        run.as_str(),
        "--output",
        &file.display().to_string(),
        "--until-finished",
        "--foxglove",
        "--foxglove-port",
        "0",
        // The JSON poses too, beside the scene.
        "--json-poses",
    ]
    .map(String::from)
    .to_vec();
    p.spawn(RECORDER, env!("CARGO_BIN_EXE_recorder"), &rec_args)
        .expect("recorder");
    let port = common::wait_for(
        "the live view's port",
        LONG,
        || p.log(RECORDER),
        common::live_port,
    );
    common::wait_for(
        "the recorder's subscription",
        LONG,
        || p.log(RECORDER),
        |l| l.contains("subscribed").then_some(()),
    );
    // Appears whole: nothing at the target while recording.
    assert!(
        !file.exists(),
        "the MCAP file exists before the recording ended"
    );

    // (c) a real WebSocket client watches the live view during the run.
    let ws_python = common::python_with("websockets", "the live WebSocket check");
    if let Some(py) = &ws_python {
        let args = [
            common::script("ws_client.py").display().to_string(),
            port.to_string(),
            "/radar".into(),
            WS_MESSAGES.to_string(),
            "60".into(),
        ];
        p.spawn(WS_CLIENT, py, &args).expect("ws client");
        common::wait_for(
            "the WebSocket client's subscription",
            LONG,
            || p.log(WS_CLIENT),
            |l| l.contains("subscribed").then_some(()),
        );
    }

    let subscribers = p.spec().radar_subscribers() + 1;
    p.spawn_emulator(subscribers).expect("emulator");
    let status = p.wait(RECORDER, LONG).expect("the recorder ends by itself");
    assert!(
        status.success(),
        "recorder: {status:?}\n{}",
        p.log(RECORDER)
    );
    let ws_status = ws_python
        .as_ref()
        .map(|_| p.wait(WS_CLIENT, LONG).expect("the ws client ends"));
    p.finish_ok();
    let realtime_after_ns = pipeline_rt::clock::realtime_ns();
    let report = p.report();
    let samples = report["radar"]["samples"].as_u64().expect("radar samples");
    assert_eq!(samples, 1501, "1.5 s at 1 kHz from t = 0");

    // The recorder's own count: nothing missing, nothing dropped.
    let printed = std::fs::read_to_string(out.join(format!("{RECORDER}.stdout"))).expect("stdout");
    assert!(
        printed.contains(&format!("radar {samples} (missing seqs 0)")),
        "{printed}"
    );
    assert!(
        printed.contains("dropped (writer queue full): 0 "),
        "{printed}"
    );
    // No temporary file left beside the recording.
    let leftovers: Vec<String> = std::fs::read_dir(&out)
        .expect("out dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // (a) the Rust mcap crate: channels, schemas, one message per sample.
    let view = read_with_mcap_crate(&file);
    let all: Vec<u64> = (0..samples).collect();
    let expected_channels = [
        ("/radar", "ycoo.RadarSample"),
        ("/truth", "ycoo.TruthSample"),
        ("/emulator/status", "ycoo.EmulatorStatus"),
        ("/world/truth", "foxglove.PoseInFrame"),
        ("/estimate/ycoo", "ycoo.Estimate"),
        ("/estimate/luenberger", "ycoo.Estimate"),
        ("/world/estimate/ycoo", "foxglove.PoseInFrame"),
        ("/world/estimate/luenberger", "foxglove.PoseInFrame"),
        ("/error/ycoo", "ycoo.EstimateError"),
        ("/error/luenberger", "ycoo.EstimateError"),
    ];
    // The scene: one update per truth sample and per estimate, the radar's frame once.
    let scene_channels = [
        ("/scene/truth", "foxglove.SceneUpdate", samples),
        ("/scene/estimate/ycoo", "foxglove.SceneUpdate", samples),
        (
            "/scene/estimate/luenberger",
            "foxglove.SceneUpdate",
            samples,
        ),
        ("/tf", "foxglove.FrameTransforms", 1),
    ];
    assert_eq!(
        view.channels.keys().cloned().collect::<BTreeSet<_>>(),
        expected_channels
            .iter()
            .map(|(t, _)| t.to_string())
            .chain(scene_channels.iter().map(|(t, _, _)| t.to_string()))
            .collect::<BTreeSet<_>>()
    );
    for (topic, schema, messages) in scene_channels {
        let (name, schema_enc, msg_enc, count) = &view.channels[topic];
        assert_eq!(
            (name.as_str(), schema_enc.as_str(), msg_enc.as_str(), *count),
            (schema, "protobuf", "protobuf", messages),
            "{topic}"
        );
    }
    for (topic, schema) in expected_channels {
        let (name, schema_enc, msg_enc, count) = &view.channels[topic];
        assert_eq!(name, schema, "{topic}");
        assert_eq!(schema_enc, "jsonschema", "{topic}");
        assert_eq!(msg_enc, "json", "{topic}");
        let messages = &view.messages[topic];
        assert_eq!(
            *count,
            messages.len() as u64,
            "{topic}: statistics vs messages"
        );
        if topic == "/emulator/status" {
            assert!(
                messages.iter().any(|m| m["phase_name"] == "finished"),
                "{messages:?}"
            );
            continue;
        }
        // The paper noise never drops a sample, so every pose is there too.
        assert_eq!(messages.len() as u64, samples, "{topic}");
        if !topic.starts_with("/world/") {
            let mut s = seqs(messages);
            s.sort_unstable();
            assert_eq!(s, all, "{topic}: every seq exactly once");
        } else {
            assert!(messages.iter().all(|m| m["frame_id"] == "world"), "{topic}");
        }
    }

    // The library's readers: publish order, fields, and estimates paired with their radar.
    let radar = recorder::read_radar_mcap(&file).expect("radar reads");
    assert_eq!(radar.iter().map(|r| r.seq).collect::<Vec<_>>(), all);
    assert!(radar
        .windows(2)
        .all(|w| w[0].stamp.publish_ns <= w[1].stamp.publish_ns));
    assert!(radar
        .iter()
        .all(|r| r.flags & RADAR_VALID != 0 && r.position.x_m.is_finite()));
    assert!(radar.last().is_some_and(|r| r.flags & RADAR_LAST != 0));
    assert!((radar[1000].t_sim_s - 1.0).abs() < 1e-9);
    let estimates = recorder::read_estimates_mcap(&file).expect("estimates read");
    assert_eq!(estimates.len() as u64, 2 * samples);
    for name in ["ycoo", "luenberger"] {
        let mine: Vec<_> = estimates.iter().filter(|e| e.name == name).collect();
        assert_eq!(
            mine.iter().map(|e| e.seq).collect::<Vec<_>>(),
            all,
            "{name}"
        );
        for e in mine {
            let r = &radar[e.seq as usize];
            assert_eq!(
                e.times.radar_publish_ns, r.stamp.publish_ns,
                "{name} seq {}",
                e.seq
            );
            assert!(
                e.times.publish_ns >= r.stamp.publish_ns && e.algo == name,
                "{e:?}"
            );
        }
    }
    let truth = recorder::read_truth_mcap(&file).expect("truth reads");
    assert_eq!(truth.len() as u64, samples);
    assert!(truth
        .iter()
        .all(|t| t.radar_publish_ns == Some(radar[t.seq as usize].stamp.publish_ns)));
    let meta = recorder::read_recorder_metadata(&file).expect("metadata reads");
    assert_eq!(meta["run_id"], run.as_str());
    assert_eq!(meta["received.radar"], samples.to_string());
    assert_eq!(meta["received.estimate/ycoo"], samples.to_string());
    for key in meta
        .keys()
        .filter(|k| k.starts_with("dropped") || k.starts_with("missing"))
    {
        assert_eq!(meta[key], "0", "{key}");
    }

    // The layout beside the recording names only its channels.
    let layout: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("run.layout.json")).expect("the layout beside the recording"),
    )
    .expect("layout JSON");
    assert!(layout["configById"]["Plot!latency"].is_object(), "{layout}");
    assert_eq!(
        layout,
        recorder::layout::layout(
            &view
                .channels
                .iter()
                .map(|(t, c)| (t.clone(), c.3))
                .collect()
        ),
        "the layout of the recorded channels"
    );

    // (b) the Python mcap package from PyPI reads the same file the same way.
    if let Some(py) = common::python_with("mcap", "the Python mcap reader check") {
        let v = common::python_json(&py, "read_mcap.py", &file);
        assert_eq!(v["json_errors"], 0, "{v}");
        assert_eq!(v["log_time_ordered"], true);
        assert_eq!(v["log_time_ordered_across_topics"], true, "{v}");
        assert_eq!(v["pose_timestamps_are_log_times"], true, "{v}");
        // Wall-clock log times: within a few seconds of the realtime clock around the run.
        let few_s = 5_000_000_000;
        let first = v["first_log_time"].as_u64().expect("first log time");
        let last = v["last_log_time"].as_u64().expect("last log time");
        assert!(
            first + few_s >= realtime_before_ns && last <= realtime_after_ns + few_s,
            "log times {first}..{last}, realtime {realtime_before_ns}..{realtime_after_ns}"
        );
        let py_channels = v["channels"].as_object().expect("channels");
        assert_eq!(py_channels.len(), view.channels.len());
        for (topic, (name, schema_enc, msg_enc, count)) in &view.channels {
            let c = &py_channels[topic];
            assert_eq!(c["schema_name"], name.as_str(), "{topic}");
            assert_eq!(c["schema_encoding"], schema_enc.as_str(), "{topic}");
            assert_eq!(c["message_encoding"], msg_enc.as_str(), "{topic}");
            assert_eq!(c["messages"].as_u64(), Some(*count), "{topic}");
        }
        let py_radar: Vec<u64> = v["radar_seqs"]
            .as_array()
            .expect("radar seqs")
            .iter()
            .filter_map(|s| s.as_u64())
            .collect();
        assert_eq!(py_radar, all);
        assert_eq!(
            v["metadata"]["ycoo.recorder"]["received.radar"],
            samples.to_string()
        );
        eprintln!("checked with the Python reader: {}", v["library"]);
    }

    // (c) what the WebSocket client decoded during the run.
    if let Some(status) = ws_status {
        let text = std::fs::read_to_string(out.join(format!("{WS_CLIENT}.stdout")))
            .expect("ws client stdout");
        assert!(
            status.success(),
            "ws client: {status:?}\n{text}\n{}",
            p.log(WS_CLIENT)
        );
        let v: serde_json::Value = serde_json::from_str(&text).expect("its JSON");
        assert!(
            ["foxglove.websocket.v1", "foxglove.sdk.v1"]
                .contains(&v["subprotocol"].as_str().unwrap_or("")),
            "{v}"
        );
        assert_eq!(v["server_name"], "ycoo recorder");
        assert_eq!(v["schema_name"], "ycoo.RadarSample");
        assert_eq!(v["schema_encoding"], "jsonschema");
        assert_eq!(v["message_encoding"], "json");
        assert_eq!(v["log_time_is_publish_realtime_ns"], true, "{v}");
        let got: Vec<u64> = v["seqs"]
            .as_array()
            .expect("seqs")
            .iter()
            .filter_map(|s| s.as_u64())
            .collect();
        assert!(got.len() >= WS_MESSAGES, "{v}");
        assert!(got.windows(2).all(|w| w[0] < w[1]), "seqs rise: {got:?}");
        assert!(got.iter().all(|s| *s < samples));
        let advertised: BTreeSet<&str> = v["advertised"]
            .as_array()
            .expect("advertised")
            .iter()
            .filter_map(|t| t.as_str())
            .collect();
        assert!(
            advertised.is_superset(&BTreeSet::from(["/radar", "/truth", "/world/truth"])),
            "{v}"
        );
        eprintln!(
            "checked the live view with a WebSocket client ({})",
            v["subprotocol"]
        );
    }
    drop(p);
    assert!(services_of(&run).is_empty(), "{:?}", services_of(&run));
}
