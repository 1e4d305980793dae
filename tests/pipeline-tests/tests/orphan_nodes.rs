//! A process killed while its iceoryx2 node is half made leaves an *orphan*: a dead node whose
//! details (name, pid) are gone, so it belongs to no run and iceoryx2's own clean-up may leave it
//! for good. `pipeline-tool nodes` lists it and `pipeline-tool clean` removes it.
//!
//! The orphan is made the way it happens: a real process (the emulator, waiting for subscribers)
//! is SIGKILLed, then its node's details file is removed, as when the kill lands while the node
//! is created or removed.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use pipeline_tests::{bin, run_id};

const NODE_DIR: &str = "/tmp/iceoryx2/nodes";

fn node_dirs() -> BTreeSet<String> {
    std::fs::read_dir(NODE_DIR)
        .map(|entries| {
            entries
                .flatten()
                .filter(|e| e.path().is_dir())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

fn tool(args: &[&str]) -> (bool, String) {
    let out = Command::new(bin("pipeline-tool"))
        .args(args)
        .output()
        .expect("pipeline-tool runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn an_orphan_node_is_listed_and_cleaned() {
    let run = run_id("orphan");
    let before = node_dirs();
    let mut emulator = Command::new(bin("sensor-emulator"))
        .args(["--run-id", run.as_str(), "--wait-for-subscribers", "1"])
        .args(["--wait-timeout-s", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("sensor-emulator starts");
    // Its node exists once `nodes` lists it alive.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !tool(&["nodes", "--run-id", run.as_str()])
        .1
        .contains("alive")
    {
        assert!(
            Instant::now() < deadline,
            "the emulator's node never appeared"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let new: Vec<String> = node_dirs().difference(&before).cloned().collect();
    emulator.kill().expect("SIGKILL");
    emulator.wait().expect("reaped");
    assert_eq!(new.len(), 1, "one new node directory: {new:?}");
    let id = &new[0];
    std::fs::remove_file(Path::new(NODE_DIR).join(id).join("iox2_node.details"))
        .expect("the node has a details file");

    let (ok, listing) = tool(&["nodes", "--run-id", run.as_str()]);
    assert!(ok);
    assert!(
        listing.contains(&format!("orphan {id} dead")),
        "nodes lists the orphan: {listing}"
    );
    let (ok, cleaned) = tool(&["clean", "--run-id", run.as_str()]);
    assert!(ok, "clean succeeds: {cleaned}");
    assert!(
        !Path::new(NODE_DIR).join(id).exists(),
        "the orphan's directory is gone: {cleaned}"
    );
    let monitor_files: Vec<String> = std::fs::read_dir(NODE_DIR)
        .expect("node dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!("iox2_{id}.")))
        .collect();
    assert!(
        monitor_files.is_empty(),
        "monitor files left: {monitor_files:?}"
    );
    let (_, listing) = tool(&["nodes", "--run-id", run.as_str()]);
    assert!(!listing.contains(id.as_str()), "{listing}");
    // The run's services went with the node (its service tags were processed) or are cleaned.
    tool(&["clean", "--run-id", run.as_str()]);
}
