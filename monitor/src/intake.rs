//! The monitor's intake rules for an untrusted wire, and the per-publisher account of what it
//! refused.
//!
//! Any process of the user can publish on a run's services (iceoryx2 0.10 has no permissions
//! per service), so the monitor judges every sample before it touches a seq-keyed structure. A
//! refused sample is *dropped*: it is counted under its publisher by [`DropKind`], never becomes
//! the reference of the stream, and the samples after it are analysed as if it had not come.
//!
//! The stream's reference is the newest accepted radar sample (seq and simulated time); see
//! [`crate::slots::SlotBook::judge_radar`] for the rules, which follow the estimators' own
//! (`estimator_core::intake::SampleIntake::on_radar`) so that both sides refuse the same samples:
//!
//! | bound | value | why |
//! |---|---|---|
//! | [`SEQ_WINDOW`] | 100 000 seqs | the longest gap, [`MAX_GAP_S`] = 5 s, at 20 kHz (the estimators' `MAX_SEQ_JUMP`) |
//! | [`MAX_GAP_S`] | 5 s | the estimators' `MAX_GAP_S`: a longer forward time jump is implausible |
//! | [`CONFIRM_SILENCE_NS`] | 1 s | a jump beyond the bounds becomes the new reference only when the next sample continues it *and* nothing continued the old reference for this long (monitor clock) |
//! | [`MAX_POSITION_M`] | 1e6 m | beyond any road (the estimators' `RUNAWAY_POSITION_M`) |
//! | [`MAX_NAMES`] | 64 | estimator names (each costs four HDR histograms) |
//! | [`MAX_PROCESSES_PER_SLOT`] | 64 | processes (pids) under one name |
//! | [`MAX_PUBLISHERS`] | 256 | publishers listed; later ones are summed under `"other"` |
//!
//! Publishers are told apart by iceoryx2's unique publisher id of each sample
//! (`sample.header().publisher_id()`, written as hex), with the pid of the node that created it
//! (from the header's node id) and, for estimates, the payload's own `pid` field.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Seqs an accepted sample may be away from the stream's reference.
pub const SEQ_WINDOW: u64 = 100_000;
/// Largest forward jump of simulated time from the reference, s.
pub const MAX_GAP_S: f64 = 5.0;
/// Monitor time without a sample continuing the reference before a jump can be confirmed, ns.
pub const CONFIRM_SILENCE_NS: u64 = 1_000_000_000;
/// Largest |x| or |y| of a radar measurement, m.
pub const MAX_POSITION_M: f64 = 1.0e6;
/// Most estimator names analysed.
pub const MAX_NAMES: usize = 64;
/// Most processes (pids) analysed under one name.
pub const MAX_PROCESSES_PER_SLOT: usize = 64;
/// Most publishers listed one by one.
pub const MAX_PUBLISHERS: usize = 256;
/// Most payload pids listed per publisher.
const MAX_PIDS_LISTED: usize = 8;

/// Who sent a sample: iceoryx2's unique publisher id and the pid of the node that created the
/// publisher (0 and `None` when unknown, e.g. in unit tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Origin {
    /// iceoryx2's unique publisher id.
    pub publisher_id: u128,
    /// The pid of the node that created the publisher.
    pub node_pid: Option<u32>,
}

impl Origin {
    /// The publisher id as written in the report (lower-case hex, iceoryx2's own notation).
    pub fn key(&self) -> String {
        format!("{:x}", self.publisher_id)
    }
}

/// The service a publisher sent on (its report key is its local name, [`Source::name`]).
pub use pipeline_ipc::services::ServiceKind as Source;

/// Why a sample was dropped (its report key is [`DropKind::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropKind {
    /// Radar flag bits the ABI does not define, or VALID together with DROPOUT; estimate status
    /// bits no estimator sets.
    BadFlags,
    /// A non-finite time; a radar position flagged VALID that is NaN or infinite; an estimate
    /// whose state is NaN or infinite without the DIVERGED bit.
    NonFinite,
    /// A radar position beyond any road (|x| or |y| over [`MAX_POSITION_M`]).
    ImplausiblePosition,
    /// Simulated time more than [`MAX_GAP_S`] ahead of the reference.
    TimeJump,
    /// A seq more than [`SEQ_WINDOW`] away from the reference, ahead or behind (an old radar
    /// seq the monitor already has is a [`DropKind::DuplicateSeq`] instead).
    SeqJump,
    /// A radar seq the monitor already has.
    DuplicateSeq,
    /// An algorithm code the wire does not define.
    UnknownAlgo,
    /// An estimator name that is empty, not UTF-8, has control characters or bytes after its
    /// NUL padding.
    BadName,
    /// A new estimator name beyond [`MAX_NAMES`].
    TooManyNames,
    /// A new process under a name beyond [`MAX_PROCESSES_PER_SLOT`].
    TooManyProcesses,
    /// A seq that would fragment a seq set beyond its range cap.
    TooFragmented,
    /// A truth scan or track list with the same vehicle or track id twice.
    DuplicateId,
}

impl DropKind {
    /// Every kind, in report order.
    pub const ALL: [DropKind; 12] = [
        DropKind::BadFlags,
        DropKind::NonFinite,
        DropKind::ImplausiblePosition,
        DropKind::TimeJump,
        DropKind::SeqJump,
        DropKind::DuplicateSeq,
        DropKind::UnknownAlgo,
        DropKind::BadName,
        DropKind::TooManyNames,
        DropKind::TooManyProcesses,
        DropKind::TooFragmented,
        DropKind::DuplicateId,
    ];

    /// The kind's name in the report (`bad_flags`, ...).
    pub fn name(self) -> &'static str {
        match self {
            DropKind::BadFlags => "bad_flags",
            DropKind::NonFinite => "non_finite",
            DropKind::ImplausiblePosition => "implausible_position",
            DropKind::TimeJump => "time_jump",
            DropKind::SeqJump => "seq_jump",
            DropKind::DuplicateSeq => "duplicate_seq",
            DropKind::UnknownAlgo => "unknown_algo",
            DropKind::BadName => "bad_name",
            DropKind::TooManyNames => "too_many_names",
            DropKind::TooManyProcesses => "too_many_processes",
            DropKind::TooFragmented => "too_fragmented",
            DropKind::DuplicateId => "duplicate_id",
        }
    }
}

/// What one publisher sent and what was dropped, in report.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PublisherReport {
    /// The service it published on (`radar`, `truth`, `estimate`, `emulator-status`, `scan`,
    /// `truth-scan`, `tracks`).
    pub service: String,
    /// Pid of the process that created the publisher (from iceoryx2's node id), if known.
    pub node_pid: Option<u32>,
    /// The distinct `pid` fields of its estimates (the first few), for estimate publishers.
    pub payload_pids: Vec<u32>,
    /// Samples received from it.
    pub received: u64,
    /// Samples analysed (received minus dropped).
    pub accepted: u64,
    /// Dropped samples by kind (keys: [`DropKind::name`]; only kinds that occurred).
    pub dropped: BTreeMap<String, u64>,
}

/// The intake section of report.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct IntakeSection {
    /// Samples dropped, all publishers and kinds.
    pub dropped: u64,
    /// By publisher id (hex; `"other"` sums the publishers beyond the listing cap).
    pub publishers: BTreeMap<String, PublisherReport>,
    /// The bounds applied.
    pub limits: IntakeLimits,
}

/// The bounds of the module docs, as written in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct IntakeLimits {
    /// [`SEQ_WINDOW`].
    pub seq_window: u64,
    /// [`MAX_GAP_S`], s.
    pub max_gap_s: f64,
    /// [`CONFIRM_SILENCE_NS`], in s.
    pub confirm_silence_s: f64,
    /// [`MAX_POSITION_M`], m.
    pub max_position_m: f64,
    /// [`MAX_NAMES`].
    pub max_names: u64,
    /// [`MAX_PROCESSES_PER_SLOT`].
    pub max_processes_per_slot: u64,
}

impl Default for IntakeLimits {
    fn default() -> Self {
        Self {
            seq_window: SEQ_WINDOW,
            max_gap_s: MAX_GAP_S,
            confirm_silence_s: CONFIRM_SILENCE_NS as f64 * 1e-9,
            max_position_m: MAX_POSITION_M,
            max_names: MAX_NAMES as u64,
            max_processes_per_slot: MAX_PROCESSES_PER_SLOT as u64,
        }
    }
}

/// The per-publisher counters (bounded: [`MAX_PUBLISHERS`] entries plus `"other"`).
#[derive(Debug, Clone, Default)]
pub struct PublisherBook {
    publishers: BTreeMap<String, PublisherReport>,
    dropped: u64,
}

impl PublisherBook {
    fn entry(&mut self, from: Origin, source: Source) -> &mut PublisherReport {
        let mut key = from.key();
        if !self.publishers.contains_key(&key) && self.publishers.len() >= MAX_PUBLISHERS {
            key = "other".into();
        }
        let other = key == "other";
        let e = self.publishers.entry(key).or_default();
        if e.received == 0 {
            e.service = source.name().to_string();
            e.node_pid = if other { None } else { from.node_pid };
        }
        e
    }

    /// Books one sample of `from` on `source`: `Ok` accepted, `Err(kind)` dropped. `payload_pid`
    /// is an estimate's own pid field.
    pub fn book(
        &mut self,
        from: Origin,
        source: Source,
        payload_pid: Option<u32>,
        verdict: Result<(), DropKind>,
    ) {
        let e = self.entry(from, source);
        e.received += 1;
        if let Some(pid) = payload_pid {
            if !e.payload_pids.contains(&pid) && e.payload_pids.len() < MAX_PIDS_LISTED {
                e.payload_pids.push(pid);
            }
        }
        match verdict {
            Ok(()) => e.accepted += 1,
            Err(kind) => {
                *e.dropped.entry(kind.name().to_string()).or_default() += 1;
                self.dropped += 1;
            }
        }
    }

    /// The report's intake section: the limits and what each publisher had refused.
    pub fn section(&self) -> IntakeSection {
        IntakeSection {
            dropped: self.dropped,
            publishers: self.publishers.clone(),
            limits: IntakeLimits::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_are_counted_per_publisher_and_kind() {
        let mut b = PublisherBook::default();
        let emu = Origin {
            publisher_id: 0xab,
            node_pid: Some(10),
        };
        let rogue = Origin {
            publisher_id: 0xcd,
            node_pid: Some(11),
        };
        b.book(emu, Source::Radar, None, Ok(()));
        b.book(rogue, Source::Radar, None, Err(DropKind::SeqJump));
        b.book(rogue, Source::Radar, None, Err(DropKind::SeqJump));
        b.book(rogue, Source::Estimate, Some(11), Err(DropKind::BadName));
        let s = b.section();
        assert_eq!(s.dropped, 3);
        assert_eq!(s.publishers["ab"].accepted, 1);
        let r = &s.publishers["cd"];
        assert_eq!((r.received, r.accepted, r.node_pid), (3, 0, Some(11)));
        assert_eq!(r.dropped["seq_jump"], 2);
        assert_eq!(r.dropped["bad_name"], 1);
        assert_eq!(r.payload_pids, vec![11]);
    }

    #[test]
    fn the_publisher_listing_is_bounded() {
        let mut b = PublisherBook::default();
        for id in 0..(MAX_PUBLISHERS as u128 + 50) {
            let from = Origin {
                publisher_id: id,
                node_pid: None,
            };
            b.book(from, Source::Radar, None, Err(DropKind::BadFlags));
        }
        let s = b.section();
        assert_eq!(s.publishers.len(), MAX_PUBLISHERS + 1);
        assert_eq!(s.publishers["other"].received, 50);
        assert_eq!(s.dropped, MAX_PUBLISHERS as u64 + 50);
    }

    /// The bounds are the estimators' own, so both sides refuse the same samples.
    #[test]
    fn the_bounds_are_the_estimators() {
        use estimator_core::intake;
        assert_eq!(SEQ_WINDOW, intake::MAX_SEQ_JUMP);
        assert_eq!(MAX_GAP_S, intake::MAX_GAP_S);
        assert_eq!(MAX_POSITION_M, estimator_core::estimate::RUNAWAY_POSITION_M);
        const { assert!(MAX_NAMES >= pipeline_ipc::services::MAX_ESTIMATORS) };
        let names: std::collections::BTreeSet<_> = DropKind::ALL.map(DropKind::name).into();
        assert_eq!(names.len(), DropKind::ALL.len());
    }
}
