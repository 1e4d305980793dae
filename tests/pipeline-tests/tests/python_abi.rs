//! `launch/ycoo_wire.json` is generated (`pipeline-tool python-abi`) from the wire ABI: the
//! committed file must be the generated one, and Python must accept it: `launch/ycoo_wire.py`
//! builds its ctypes structures from it and asserts every size, alignment and offset.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::process::Command;

use pipeline_ops::python_abi::{generate, REGENERATE};
use pipeline_tests::workspace;

#[test]
fn the_committed_python_abi_is_the_generated_one() {
    let path = workspace().join("launch/ycoo_wire.json");
    let committed = std::fs::read_to_string(&path).expect("launch/ycoo_wire.json");
    assert!(
        committed == generate(),
        "{} is not the generated ABI; regenerate it: {REGENERATE}",
        path.display()
    );
}

#[test]
fn python_accepts_the_generated_layout_checks() {
    let Ok(version) = Command::new("python3").arg("--version").output() else {
        eprintln!("python3 not found: layout checks in Python skipped");
        return;
    };
    assert!(version.status.success());
    let dir = tempfile::tempdir().expect("temp dir");
    // The hand-written modules as committed, the data as generated now.
    for module in ["ycoo_wire.py", "ycoo_peer.py"] {
        std::fs::copy(
            workspace().join("launch").join(module),
            dir.path().join(module),
        )
        .expect("copying the Python module");
    }
    std::fs::write(dir.path().join("ycoo_wire.json"), generate()).expect("writing the ABI");
    // Importing runs every size, alignment and offset assertion of the module; ycoo_peer imports
    // the names it needs from it (and imports without iceoryx2).
    let out = Command::new("python3")
        .current_dir(dir.path())
        .args([
            "-c",
            "import ycoo_wire as w, ycoo_peer; \
             print(w.Estimate.type_name(), w.ctypes.sizeof(w.Estimate), w.NAME_LEN, \
             w.RADAR_VALID | w.RADAR_LAST, w.ALGO_IMM, w.STATUS, w.RADAR_SETTINGS['buffer'])",
        ])
        .output()
        .expect("running python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        stdout.trim(),
        "ycoo.Estimate.v2 232 32 5 5 emulator-status 2048"
    );
}
