//! Property tests of the parsers that read user files (radar CSV, scenario JSON): whatever the
//! bytes, they return a value or an error naming the origin, never panic, and never keep more
//! than the bounded input. A few thousand cases run in CI; `PROPTEST_CASES=100000` runs more.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use proptest::prelude::*;
use vehicle::radar_csv::parse_radar_csv;
use vehicle::scenario::ScenarioSet;

const GOOD_CSV: &str = "t,x_meas,y_meas\n0.0,1,2\n0.1,1.5,2\n0.2,,\n0.3,NaN,3\n";
const GOOD_SCENARIO: &str = r#"{"scenarios":{"s":{"duration":2.0,"init":{"X":0,"Y":0,"V":10,"psi_deg":0},"a":{"interp":"zoh","knots":[[0,0]]},"delta_deg":{"interp":"linear","knots":[[0,0],[1,2]]},"dropouts":[[0.5,0.6]]}}}"#;

/// A valid text with some bytes replaced, inserted or removed.
fn mutated(base: &'static str) -> impl Strategy<Value = Vec<u8>> {
    let n = base.len();
    proptest::collection::vec((0..n, any::<u8>(), 0u8..3), 0..12).prop_map(move |edits| {
        let mut bytes = base.as_bytes().to_vec();
        for (at, b, op) in edits {
            let at = at.min(bytes.len());
            match op {
                0 if at < bytes.len() => bytes[at] = b,
                1 => bytes.insert(at, b),
                _ if at < bytes.len() => {
                    bytes.remove(at);
                }
                _ => {}
            }
        }
        bytes
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn radar_csv_never_panics_on_mutated_files(bytes in mutated(GOOD_CSV)) {
        match parse_radar_csv(bytes.as_slice(), "m.csv") {
            Ok(rows) => {
                prop_assert!(!rows.is_empty());
                prop_assert!(rows.windows(2).all(|w| w[1].t_s > w[0].t_s));
                prop_assert!(rows.iter().all(|r| r.t_s.is_finite()));
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with("m.csv") || msg.starts_with("reading m.csv"), "{msg}");
                prop_assert!(msg.len() < 400, "{}", msg.len());
            }
        }
    }

    #[test]
    fn radar_csv_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = parse_radar_csv(bytes.as_slice(), "r.csv");
    }

    #[test]
    fn scenario_json_never_panics_on_mutated_files(bytes in mutated(GOOD_SCENARIO)) {
        let text = String::from_utf8_lossy(&bytes);
        match ScenarioSet::from_json_str(&text, "s.json") {
            Ok(set) => {
                for s in set.iter() {
                    prop_assert!(s.duration_s > 0.0 && s.duration_s <= vehicle::scenario::MAX_DURATION_S);
                }
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("s.json"), "{msg}");
            }
        }
    }
}
