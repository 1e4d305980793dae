//! `launch/ycoo_wire.py` is generated (`pipeline-tool python-abi`) from the wire ABI: the
//! committed file must be the generated one, and Python must accept its layout checks.

use std::process::Command;

use pipeline_ops::python_abi::{generate, REGENERATE};
use pipeline_tests::workspace;

#[test]
fn the_committed_python_abi_is_the_generated_one() {
    let path = workspace().join("launch/ycoo_wire.py");
    let committed = std::fs::read_to_string(&path).expect("launch/ycoo_wire.py");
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
    std::fs::write(dir.path().join("ycoo_wire.py"), generate()).expect("writing the module");
    // Importing runs every size, alignment and offset assertion of the module.
    let out = Command::new("python3")
        .current_dir(dir.path())
        .args([
            "-c",
            "import ycoo_wire as w; print(w.Estimate.type_name(), w.ctypes.sizeof(w.Estimate))",
        ])
        .output()
        .expect("running python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.trim(), "ycoo.Estimate.v1 200");
}
