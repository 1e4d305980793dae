//! Shared by the `estimator` binary's end-to-end tests (`mod common;`): running the binary and
//! reading what it printed.

use std::path::Path;
use std::process::{Command, Output};

/// Runs the `estimator` binary with `args` and collects its output.
pub fn estimator(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_estimator"))
        .args(args)
        .output()
        .expect("the estimator binary runs")
}

/// What the run printed on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A temporary path as the `&str` a flag takes.
pub fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}
