//! `launch/ycoo_wire.json`, generated: the wire ABI ([`wire::payload::PAYLOADS`]: every
//! payload's class name, type name, size, alignment and fields with offset, size, C type and
//! unit), the flag bits, status bits and algorithm codes of the wire, and the service names and
//! settings of [`pipeline_ipc::services`]. `pipeline-tool python-abi` prints it;
//! `tests/pipeline-tests/tests/python_abi.rs` checks that the committed file is the generated one.
//!
//! `launch/ycoo_wire.py` (hand-written) builds the `ctypes.Structure`s of the Python peers from
//! it at import time (their `type_name()` returns the Rust type names) and checks every size,
//! alignment and offset. The plumbing every Python estimator shares (ports in the start-up
//! order, the wait loop) is `launch/ycoo_peer.py`, which imports `ycoo_wire`.

use std::collections::BTreeMap;

use pipeline_ipc::services::{
    PubSubSettings, ESTIMATE, ESTIMATE_SETTINGS, MAX_ESTIMATORS, MAX_NODES, PREFIX, RADAR,
    RADAR_SETTINGS, STATUS, STATUS_SETTINGS, TRUTH, TRUTH_SETTINGS,
};
use serde::Serialize;
use wire::payload::{
    FieldDesc, PayloadDesc, ALGO_EKF, ALGO_IMM, ALGO_LUENBERGER, ALGO_OTHER, ALGO_TRAFFIC_IMM,
    ALGO_YCOO, ALGO_YCOO_ROBUST, NAME_LEN, PAYLOADS, PHASE_FINISHED, PHASE_RUNNING, RADAR_DROPOUT,
    RADAR_LAST, RADAR_VALID, STATUS_ACQUIRING, STATUS_COASTING, STATUS_DIVERGED, STATUS_GATED,
    STATUS_MEASUREMENT_USED, STATUS_REACQUIRED,
};

/// The command that regenerates the file (quoted in it).
pub const REGENERATE: &str = "target/release/pipeline-tool python-abi > launch/ycoo_wire.json";

/// The whole file. Structs (not maps) keep the field order of the declarations, and the
/// name-value tables are `BTreeMap`s (sorted), so the text does not depend on serde_json's
/// features.
#[derive(Debug, Serialize)]
struct WireAbi {
    generated: String,
    name_len: usize,
    payloads: Vec<Payload>,
    /// Module-level names of `ycoo_wire`: flag bits, status bits, algorithm codes, service
    /// names and limits.
    constants: BTreeMap<&'static str, Constant>,
    /// The publish-subscribe settings of each service (`ycoo_wire.*_SETTINGS` dicts).
    settings: BTreeMap<&'static str, Settings>,
}

#[derive(Debug, Serialize)]
struct Payload {
    class: &'static str,
    type_name: &'static str,
    size: usize,
    align: usize,
    fields: Vec<Field>,
}

/// A [`FieldDesc`] as the JSON spells it.
#[derive(Debug, Serialize)]
struct Field {
    name: &'static str,
    offset: usize,
    size: usize,
    c_type: &'static str,
    unit: &'static str,
}

impl From<&FieldDesc> for Field {
    fn from(f: &FieldDesc) -> Self {
        Self {
            name: f.name,
            offset: f.offset,
            size: f.size,
            c_type: f.c_type,
            unit: f.unit,
        }
    }
}

#[derive(Debug, Serialize)]
#[serde(untagged)]
enum Constant {
    Number(u64),
    Text(&'static str),
}

#[derive(Debug, Serialize)]
struct Settings {
    history: usize,
    buffer: usize,
    publishers: usize,
    subscribers: usize,
}

impl From<PubSubSettings> for Settings {
    fn from(s: PubSubSettings) -> Self {
        Self {
            history: s.history_size,
            buffer: s.subscriber_max_buffer_size,
            publishers: s.max_publishers,
            subscribers: s.max_subscribers,
        }
    }
}

/// `RadarSample` from `ycoo.RadarSample.v2`.
fn class_name(p: &PayloadDesc) -> &'static str {
    p.type_name.split('.').nth(1).unwrap_or(p.type_name)
}

fn constants() -> BTreeMap<&'static str, Constant> {
    let numbers = [
        // RadarSample.flags bits
        ("RADAR_VALID", RADAR_VALID),
        ("RADAR_DROPOUT", RADAR_DROPOUT),
        ("RADAR_LAST", RADAR_LAST),
        // EmulatorStatus.phase
        ("PHASE_RUNNING", PHASE_RUNNING),
        ("PHASE_FINISHED", PHASE_FINISHED),
        // Estimate.status bits
        ("MEASUREMENT_USED", STATUS_MEASUREMENT_USED),
        ("COASTING", STATUS_COASTING),
        ("DIVERGED", STATUS_DIVERGED),
        ("GATED", STATUS_GATED),
        ("REACQUIRED", STATUS_REACQUIRED),
        ("ACQUIRING", STATUS_ACQUIRING),
        // Estimate.algo codes (ALGO_OTHER: any other algorithm)
        ("ALGO_YCOO", ALGO_YCOO),
        ("ALGO_YCOO_ROBUST", ALGO_YCOO_ROBUST),
        ("ALGO_LUENBERGER", ALGO_LUENBERGER),
        ("ALGO_EKF", ALGO_EKF),
        ("ALGO_IMM", ALGO_IMM),
        ("ALGO_TRAFFIC_IMM", ALGO_TRAFFIC_IMM),
        ("ALGO_OTHER", ALGO_OTHER),
    ]
    .map(|(name, v)| (name, Constant::Number(u64::from(v))));
    // Service names (under PREFIX/<run-id>/) and limits of pipeline_ipc::services.
    let services = [
        ("PREFIX", PREFIX),
        ("RADAR", RADAR),
        ("TRUTH", TRUTH),
        ("ESTIMATE", ESTIMATE),
        ("STATUS", STATUS),
    ]
    .map(|(name, v)| (name, Constant::Text(v)));
    let limits = [("MAX_ESTIMATORS", MAX_ESTIMATORS), ("MAX_NODES", MAX_NODES)]
        .map(|(name, v)| (name, Constant::Number(v as u64)));
    numbers.into_iter().chain(services).chain(limits).collect()
}

fn abi() -> WireAbi {
    WireAbi {
        generated: format!(
            "by `pipeline-tool python-abi` from the wire crate (wire::payload::PAYLOADS) \
             and pipeline-ipc (pipeline_ipc::services); do not edit, regenerate: {REGENERATE}"
        ),
        name_len: NAME_LEN,
        payloads: PAYLOADS
            .iter()
            .map(|p| Payload {
                class: class_name(p),
                type_name: p.type_name,
                size: p.size,
                align: p.align,
                fields: p.flat_fields().iter().map(Field::from).collect(),
            })
            .collect(),
        constants: constants(),
        settings: [
            ("RADAR_SETTINGS", RADAR_SETTINGS),
            ("TRUTH_SETTINGS", TRUTH_SETTINGS),
            ("ESTIMATE_SETTINGS", ESTIMATE_SETTINGS),
            ("STATUS_SETTINGS", STATUS_SETTINGS),
        ]
        .map(|(name, s)| (name, Settings::from(s)))
        .into(),
    }
}

/// The whole text of `launch/ycoo_wire.json`.
pub fn generate() -> String {
    let mut text = serde_json::to_string_pretty(&abi())
        .unwrap_or_else(|e| unreachable!("plain structs, maps and strings serialise: {e}"));
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_payload_field_is_in_the_json() {
        let json: serde_json::Value = serde_json::from_str(&generate()).expect("valid JSON");
        let payloads = json["payloads"].as_array().expect("payloads");
        assert_eq!(payloads.len(), PAYLOADS.len());
        for (p, j) in PAYLOADS.iter().zip(payloads) {
            assert_eq!(j["class"], class_name(p));
            assert_eq!(j["type_name"], p.type_name);
            assert_eq!(j["size"], p.size);
            let fields = j["fields"].as_array().expect("fields");
            let flat = p.flat_fields();
            for (f, jf) in flat.iter().zip(fields) {
                assert_eq!(jf["name"], f.name);
                assert_eq!(jf["offset"], f.offset);
                assert_eq!(jf["c_type"], f.c_type);
            }
            assert_eq!(fields.len(), flat.len());
        }
        assert_eq!(json["constants"]["ALGO_IMM"], ALGO_IMM);
        assert_eq!(json["constants"]["PREFIX"], PREFIX);
        assert_eq!(
            json["settings"]["RADAR_SETTINGS"]["buffer"],
            RADAR_SETTINGS.subscriber_max_buffer_size
        );
    }
}
