//! docs/architecture.md's crate table names, in its "depends on" column, every workspace crate
//! each crate depends on (normal dependencies, by their short names), and no other: checked
//! against `cargo metadata`, so the column cannot go stale.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The short names the table uses for workspace packages whose name differs from them.
const SHORT: [(&str, &str); 5] = [
    ("pipeline-ipc", "ipc"),
    ("pipeline-rt", "rt"),
    ("estimator-core", "core"),
    ("estimator-lab", "lab"),
    ("pipeline-ops", "ops"),
];

fn short(package: &str) -> String {
    SHORT
        .iter()
        .find(|(p, _)| *p == package)
        .map_or(package, |(_, s)| s)
        .to_string()
}

fn root() -> PathBuf {
    pipeline_tests::workspace().to_path_buf()
}

/// The workspace as `cargo metadata` sees it.
struct Workspace {
    /// Short names of every workspace package.
    names: BTreeSet<String>,
    /// Folder (relative to the root) -> short names of its package's workspace dependencies.
    deps: BTreeMap<String, BTreeSet<String>>,
    /// Folder (relative to the root) -> its package's name.
    packages: BTreeMap<String, String>,
}

fn workspace() -> Workspace {
    let m = pipeline_tests::cargo_metadata();
    let packages = m["packages"].as_array().expect("packages");
    let members: BTreeSet<&str> = packages.iter().filter_map(|p| p["name"].as_str()).collect();
    let root = root();
    let folder_of = |p: &serde_json::Value| {
        let manifest = Path::new(p["manifest_path"].as_str().expect("manifest path"));
        manifest
            .parent()
            .and_then(|d| d.strip_prefix(&root).ok())
            .expect("a package inside the workspace")
            .to_string_lossy()
            .into_owned()
    };
    let deps = packages
        .iter()
        .map(|p| {
            let folder = folder_of(p);
            let deps = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].is_null())
                .filter_map(|d| d["name"].as_str())
                .filter(|n| members.contains(n))
                .map(short)
                .collect();
            (folder, deps)
        })
        .collect();
    let packages = packages
        .iter()
        .map(|p| (folder_of(p), p["name"].as_str().unwrap_or("").to_string()))
        .collect();
    Workspace {
        names: members.iter().map(|n| short(n)).collect(),
        deps,
        packages,
    }
}

/// Folder -> the workspace crates its row names in "depends on" (external crates left out).
fn table(names: &BTreeSet<String>) -> BTreeMap<String, BTreeSet<String>> {
    let text = std::fs::read_to_string(root().join("docs/architecture.md")).expect("the chapter");
    text.lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim().trim_matches('|').split(" | ").collect();
            let folder = cells.first()?.split('`').nth(1)?.trim_end_matches('/');
            let deps = cells
                .last()?
                .split(", ")
                .filter_map(|d| d.split_whitespace().next())
                .map(str::to_string)
                .filter(|d| names.contains(d))
                .collect();
            Some((folder.to_string(), deps))
        })
        .collect()
}

#[test]
fn the_depends_on_column_is_cargo_metadata() {
    let ws = workspace();
    let doc = table(&ws.names);
    let mut wrong = Vec::new();
    for (folder, deps) in &ws.deps {
        match doc.get(folder) {
            None => wrong.push(format!("{folder}: no row")),
            Some(listed) if listed != deps => wrong.push(format!(
                "{folder}: the table says {listed:?}, cargo metadata {deps:?}"
            )),
            Some(_) => {}
        }
    }
    assert!(
        wrong.is_empty(),
        "docs/architecture.md is stale:\n{}",
        wrong.join("\n")
    );
}

/// A folder is named after its package: the last part of every member's folder is its package's
/// name (the top-level folders of the design are folders of crates, or crates themselves).
#[test]
fn every_crate_folder_is_named_after_its_package() {
    let ws = workspace();
    let wrong: Vec<String> = ws
        .packages
        .iter()
        .filter(|(folder, name)| {
            Path::new(folder).file_name().and_then(|f| f.to_str()) != Some(name)
        })
        .map(|(folder, name)| format!("{folder}/ holds the package {name}"))
        .collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert!(
        ws.packages.len() >= 18,
        "the workspace's members: {:?}",
        ws.packages
    );
}
