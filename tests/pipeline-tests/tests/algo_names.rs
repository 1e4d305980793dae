//! The algorithm names are `estimator_core::estimate::Algo`'s; the wire's codes
//! (`wire::payload::ALGO_CODES`) and the scripts' list (`ALGOS_KNOWN` in
//! `launch/lib/args.sh`) must follow them, so that adding an algorithm cannot leave one behind.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::Algo;
use wire::payload::{algo_code, algo_name, ALGO_OTHER};

#[test]
fn every_algorithm_has_a_wire_code_that_names_it() {
    for a in Algo::ALL {
        let code = algo_code(a.name());
        assert_ne!(code, ALGO_OTHER, "{a} has no code in ALGO_CODES");
        assert_eq!(algo_name(code), a.name());
    }
}

#[test]
fn the_scripts_know_the_same_algorithms() {
    let args = concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch/lib/args.sh");
    let text = std::fs::read_to_string(args).expect("launch/lib/args.sh");
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("ALGOS_KNOWN="))
        .expect("ALGOS_KNOWN in launch/lib/args.sh");
    let names: Vec<&str> = Algo::ALL.iter().map(|a| a.name()).collect();
    assert_eq!(line.trim_matches('"'), names.join("|"));
}
