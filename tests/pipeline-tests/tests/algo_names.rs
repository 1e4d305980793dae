//! The algorithm names are `estimator_core::estimate::Algo`'s; the wire's codes
//! (`wire::payload::ALGO_CODES`) must follow them, so that adding an algorithm cannot leave one
//! behind. The scripts keep no copy: they pass an algorithm, a tracker, a wait mode or a scenario
//! on to the binary that owns the names, which checks it (`pipeline-launch --check-only`), so no
//! script may contain a list of them.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::path::{Path, PathBuf};

use estimator_core::estimate::Algo;
use pipeline_ipc::wait::WaitMode;
use pipeline_ops::launcher::TrackerSpec;
use wire::payload::{algo_code, algo_name, ALGO_OTHER};

#[test]
fn every_algorithm_has_a_wire_code_that_names_it() {
    for a in Algo::ALL {
        let code = algo_code(a.name());
        assert_ne!(code, ALGO_OTHER, "{a} has no code in ALGO_CODES");
        assert_eq!(algo_name(code), a.name());
    }
}

/// Every shell script of `launch/` and `bench/` (recursively).
fn scripts() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("a script folder") {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "sh") {
                out.push(path);
            }
        }
    }
    let root = pipeline_tests::workspace();
    let mut out = Vec::new();
    for dir in ["launch", "bench"] {
        walk(&root.join(dir), &mut out);
    }
    out.sort();
    out
}

/// The words of a line that a binary owns as a name of `kind`, when the line holds at least
/// `list` different ones: a list.
fn lists_in(text: &str, list: usize, is_name: &dyn Fn(&str) -> bool) -> Vec<String> {
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut names: Vec<&str> = line
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
            .filter(|w| is_name(w))
            .collect();
        names.sort_unstable();
        names.dedup();
        if names.len() >= list {
            found.push(format!("line {}: {}", i + 1, line.trim()));
        }
    }
    found
}

/// Says whether a word is a name of one kind.
type IsName = Box<dyn Fn(&str) -> bool>;

#[test]
fn no_script_keeps_a_list_the_binaries_own() {
    let scenarios = vehicle::scenario::ScenarioSet::builtin();
    let scenario_names: Vec<String> = scenarios.names().iter().map(|n| n.to_string()).collect();
    let waits = [WaitMode::Waitset, WaitMode::Spin, WaitMode::Predictive];
    let kinds: [(&str, usize, IsName); 4] = [
        (
            "algorithm",
            3,
            Box::new(|w: &str| w.parse::<Algo>().is_ok()),
        ),
        (
            "tracker algorithm",
            3,
            Box::new(|w: &str| !w.is_empty() && TrackerSpec::parse(w).is_ok()),
        ),
        (
            "wait mode",
            3,
            Box::new(move |w: &str| waits.iter().any(|m| m.name() == w)),
        ),
        (
            "scenario",
            3,
            Box::new(move |w: &str| scenario_names.iter().any(|n| n == w)),
        ),
    ];
    let files = scripts();
    assert!(
        files.iter().any(|f| f.ends_with("launch/run.sh")),
        "{files:?}"
    );
    let mut failures = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).expect("a readable script");
        for (kind, list, is_name) in &kinds {
            for hit in lists_in(&text, *list, is_name.as_ref()) {
                failures.push(format!("{}: a list of {kind} names, {hit}", file.display()));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_list_detector_sees_the_old_lists() {
    let algo = |w: &str| w.parse::<Algo>().is_ok();
    assert_eq!(
        lists_in(
            r#"ALGOS_KNOWN="ycoo|ycoo-robust|luenberger|ekf|imm""#,
            3,
            &algo
        )
        .len(),
        1
    );
    assert!(lists_in("ESTIMATORS=ycoo,luenberger", 3, &algo).is_empty());
    let tracker = |w: &str| !w.is_empty() && TrackerSpec::parse(w).is_ok();
    assert_eq!(
        lists_in(
            "check_choice \"$1\" \"$2\" 'traffic-imm|ekf|imm|ycoo-robust'",
            3,
            &tracker
        )
        .len(),
        1
    );
}
