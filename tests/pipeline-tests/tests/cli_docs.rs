//! Every binary generates its shell completions (bash, zsh, fish) and man page from its clap
//! definition (`BINARY --generate-docs DIR`), and the man pages committed in `docs/cli/` are the
//! generated ones; regenerate them with `launch/gen-docs.sh` (which also writes the completions
//! there; they are not committed: generated shell code, not the project's own).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use pipeline_tests::{bin, workspace};

const BINARIES: [&str; 11] = [
    "estimator",
    "estimator-run",
    "tracker-run",
    "sensor-emulator",
    "monitor",
    "recorder",
    "recorder-export",
    "gateway",
    "pipeline-launch",
    "pipeline-tool",
    "soak",
];

fn files_of(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .flatten()
        .map(|e| {
            let bytes = std::fs::read(e.path()).expect("readable");
            (e.file_name().to_string_lossy().into_owned(), bytes)
        })
        .collect()
}

#[test]
fn every_binary_generates_its_docs_and_the_committed_man_pages_are_current() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for b in BINARIES {
        let status = Command::new(bin(b))
            .arg("--generate-docs")
            .arg(tmp.path())
            .status()
            .expect("runs");
        assert!(status.success(), "{b} --generate-docs");
        for file in [
            format!("{b}.bash"),
            format!("_{b}"),
            format!("{b}.fish"),
            format!("{b}.1"),
        ] {
            assert!(tmp.path().join(&file).exists(), "{b} wrote no {file}");
        }
    }
    let man_pages = |m: BTreeMap<String, Vec<u8>>| -> BTreeMap<String, Vec<u8>> {
        m.into_iter()
            .filter(|(name, _)| name.ends_with(".1"))
            .collect()
    };
    let generated = man_pages(files_of(tmp.path()));
    let committed = man_pages(files_of(&workspace().join("docs/cli")));
    let names = |m: &BTreeMap<String, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(
        names(&committed),
        names(&generated),
        "docs/cli/ holds other man pages than the binaries generate: run launch/gen-docs.sh"
    );
    for (name, bytes) in &generated {
        assert!(
            committed.get(name) == Some(bytes),
            "docs/cli/{name} differs from what the binary generates: run launch/gen-docs.sh"
        );
    }
}
