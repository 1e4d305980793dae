//! Logical estimator slots: the estimates of one wire name (e.g. `primary`) may come from several
//! processes over a run (a planned swap, a restart after a crash), told apart by their pid. A
//! slot is complete when every radar seq the monitor saw has an estimate from *some* process of
//! the slot. This module keeps, per slot: the seqs answered, the processes (pid, algorithm, seq
//! span), the gaps (first and last missing seq, exact), and the transient of each change of
//! process: the largest jump of each state between the outgoing and the incoming process, over
//! the seqs both answered (make-before-break overlap) or, without overlap, between the last
//! estimate of the one and the first of the other.
//!
//! It also judges the radar stream ([`SlotBook::judge_radar`]) and every estimate, truth and
//! status sample against it ([`SlotBook::judge_estimate`], [`SlotBook::judge_truth`],
//! [`SlotBook::judge_status`]; the bounds are in [`crate::intake`]), counts the faults it sees on
//! the radar wire (NaN/inf positions flagged valid, duplicate and out-of-order seqs, time going
//! backwards, jumps over [`JUMP_M`]) and the radar seqs the monitor never received (a silent
//! sensor, an emulator outage, its own overflow).
//!
//! Every seq set is a [`SeqSet`] of ranges and every scan walks ranges: no input value decides
//! how much memory or time the book takes.

use std::collections::{BTreeMap, VecDeque};

use estimator_core::intake::StreamMark;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use vehicle::{State, StateError};
use wire::payload::{
    algo_is_known, algo_name, decode_name, EmulatorStatus, Estimate, TruthSample, NAME_LEN,
    PHASE_FINISHED, PHASE_RUNNING, RADAR_DROPOUT, RADAR_LAST, RADAR_VALID, STATUS_ACQUIRING,
    STATUS_COASTING, STATUS_DIVERGED, STATUS_GATED, STATUS_MEASUREMENT_USED, STATUS_REACQUIRED,
};
use wire::RadarSample;

use crate::intake::{
    DropKind, CONFIRM_SILENCE_NS, MAX_GAP_S, MAX_NAMES, MAX_POSITION_M, MAX_PROCESSES_PER_SLOT,
    SEQ_WINDOW,
};
use crate::pairing::kinematic;
use crate::seqset::{complement, difference, Insert, SeqSet};
use crate::stats::finite;

/// A radar position this far from the previous valid one counts as a jump (an injected 50 m
/// outlier makes two: out and back).
pub const JUMP_M: f64 = 10.0;
/// Estimates kept per process for the overlap comparison.
const RECENT: usize = 8192;
/// Gaps listed per slot (and radar gaps listed); the rest are counted in `*_not_listed`.
pub const MAX_LISTED_GAPS: usize = 10_000;
/// Every radar flag bit the ABI defines.
pub const RADAR_KNOWN_FLAGS: u32 = RADAR_VALID | RADAR_DROPOUT | RADAR_LAST;
/// Every estimate status bit an estimator sets.
pub const STATUS_KNOWN_BITS: u32 = STATUS_MEASUREMENT_USED
    | STATUS_COASTING
    | STATUS_DIVERGED
    | STATUS_GATED
    | STATUS_REACQUIRED
    | STATUS_ACQUIRING;

/// Faults seen on the radar wire.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RadarFaults {
    /// Radar samples flagged VALID with a position that is not finite.
    pub non_finite: u64,
    /// Radar samples of a seq already accepted.
    pub duplicate_seq: u64,
    /// Radar samples older than the reference.
    pub out_of_order_seq: u64,
    /// Radar samples whose time goes backwards.
    pub time_backwards: u64,
    /// Seq or time jumps beyond the bounds (`crate::intake`).
    pub jumps: u64,
}

impl RadarFaults {
    /// Every counter by its report.json key.
    pub fn counts(&self) -> [(&'static str, u64); 5] {
        [
            ("non_finite", self.non_finite),
            ("duplicate_seq", self.duplicate_seq),
            ("out_of_order_seq", self.out_of_order_seq),
            ("time_backwards", self.time_backwards),
            ("jumps", self.jumps),
        ]
    }
}

/// Largest state differences of a process change (absolute values of the parts of
/// [`StateError`]); `None` when a state was not finite.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Jump {
    /// Position jump, m.
    pub pos_m: Option<f64>,
    /// Speed jump, m/s.
    pub v_mps: Option<f64>,
    /// Heading jump, deg.
    pub psi_deg: Option<f64>,
}

impl Jump {
    fn between(a: &State, b: &State) -> Self {
        let e = StateError::between(b, a);
        Jump {
            pos_m: finite(e.pos_m),
            v_mps: finite(e.v_mps.abs()),
            psi_deg: finite(e.psi_deg.abs()),
        }
    }

    /// The larger of each part; an unknown part takes the other's value.
    pub fn max(self, o: Jump) -> Jump {
        let m = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, None) => a,
            (None, b) => b,
        };
        Jump {
            pos_m: m(self.pos_m, o.pos_m),
            v_mps: m(self.v_mps, o.v_mps),
            psi_deg: m(self.psi_deg, o.psi_deg),
        }
    }
}

/// One process of a slot: the seqs it answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ProcessSpan {
    /// Its process id.
    pub pid: u32,
    /// Its algorithm's name.
    pub algo: String,
    /// First seq it answered.
    pub first_seq: u64,
    /// Last seq it answered.
    pub last_seq: u64,
    /// Estimates it published.
    pub estimates: u64,
}

/// One change of process in a slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SwapReport {
    /// The outgoing process's id.
    pub from_pid: u32,
    /// The incoming process's id.
    pub to_pid: u32,
    /// The outgoing process's algorithm.
    pub from_algo: String,
    /// The incoming process's algorithm.
    pub to_algo: String,
    /// Seqs both processes answered (0: no overlap, a break).
    pub overlap: u64,
    /// Largest jump over the overlap, or last-of-old vs first-of-new without one.
    pub max_jump: Jump,
    /// First seq of the incoming process.
    pub handover_seq: u64,
}

/// One logical estimator slot (a name) across the processes that served it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SlotReport {
    /// The slot's processes this monitor still holds (at most [`MAX_PROCESSES_PER_SLOT`]).
    pub processes: Vec<ProcessSpan>,
    /// Earlier processes, silent for `RECENT` seqs, retired to make room for new ones at the
    /// cap (their answers still count; their spans and swaps are no longer listed).
    #[serde(default)]
    pub processes_retired: u64,
    /// `[first, last]` missing seqs (radar seqs the monitor saw, without an estimate); the first
    /// [`MAX_LISTED_GAPS`].
    pub gaps: Vec<[u64; 2]>,
    /// Gaps beyond the listing cap (their seqs are in `missing`).
    #[serde(default)]
    pub gaps_not_listed: u64,
    /// Radar seqs of the slot's window without an estimate.
    pub missing: u64,
    /// Every change of process.
    pub swaps: Vec<SwapReport>,
}

/// The slot section of report.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SlotsSection {
    /// The window judged: first and last radar seq the monitor accepted.
    pub radar_first_seq: Option<u64>,
    /// The last radar seq the monitor accepted (the window's end).
    pub radar_last_seq: Option<u64>,
    /// `[first, last]` seqs inside the window of which the monitor accepted neither the radar
    /// sample nor any estimate (not published, lost on the way to everyone, or refused by
    /// everyone); the first [`MAX_LISTED_GAPS`].
    pub radar_gaps: Vec<[u64; 2]>,
    /// Radar gaps beyond the listing cap.
    #[serde(default)]
    pub radar_gaps_not_listed: u64,
    /// Radar seqs an estimator answered that the monitor did not accept: it missed them (its
    /// buffer overflowed) or refused them (see `intake`; e.g. a NaN position flagged VALID,
    /// which the estimators coast through). Not a loss of the pipeline.
    #[serde(default)]
    pub radar_missed_by_monitor: u64,
    /// Faults seen on the radar wire.
    pub radar_faults: RadarFaults,
    /// Every slot, by name.
    pub slots: BTreeMap<String, SlotReport>,
}

#[derive(Debug, Clone)]
struct Proc {
    pid: u32,
    algo: u32,
    first_seq: u64,
    last_seq: u64,
    estimates: u64,
    first_state: State,
    last_state: State,
    recent: VecDeque<(u64, State)>,
}

#[derive(Debug, Clone, Default)]
struct Slot {
    answered: SeqSet,
    procs: Vec<Proc>,
    /// Processes retired at the cap ([`SlotReport::processes_retired`]).
    retired: u64,
    /// (older index, newer index) -> (overlap count, max jump).
    overlaps: BTreeMap<(usize, usize), (u64, Jump)>,
}

impl Slot {
    /// The process silent longest, if it has been silent for more than [`RECENT`] seqs before
    /// `seq` (a swapped-out or dead process; a live one answers every seq).
    fn retirable(&self, seq: u64) -> Option<usize> {
        self.procs
            .iter()
            .enumerate()
            .filter(|(_, p)| p.last_seq.saturating_add(RECENT as u64) < seq)
            .min_by_key(|(_, p)| p.last_seq)
            .map(|(i, _)| i)
    }

    /// Puts `proc` in the place of process `r`, whose overlaps are forgotten.
    fn retire(&mut self, r: usize, proc: Proc) {
        self.overlaps.retain(|&(a, b), _| a != r && b != r);
        self.procs[r] = proc;
        self.retired += 1;
    }
}

/// Per-slot bookkeeping and the judgement of the stream (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct SlotBook {
    radar: SeqSet,
    /// Seqs answered by any slot.
    answered_any: SeqSet,
    first: Option<u64>,
    last: Option<u64>,
    /// The newest accepted radar sample (seq; time = the largest accepted in-order time).
    reference: Option<StreamMark>,
    /// Monitor time of the last accepted sample that continued the reference.
    reference_recv_ns: u64,
    /// A sample beyond the bounds, kept only to see whether the next one continues it.
    candidate: Option<StreamMark>,
    /// Seq of the last accepted estimate (the reference for estimates before any radar).
    estimate_reference: Option<u64>,
    last_pos: Option<(f64, f64)>,
    faults: RadarFaults,
    slots: BTreeMap<String, Slot>,
}

/// Whether a raw wire name is a name: 1-32 bytes of UTF-8 without control characters, then only
/// NUL padding.
pub fn name_is_valid(raw: &[u8; NAME_LEN]) -> bool {
    let end = raw.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
    if end == 0 || raw[end..].iter().any(|&b| b != 0) {
        return false;
    }
    std::str::from_utf8(&raw[..end]).is_ok_and(|s| !s.chars().any(char::is_control))
}

impl SlotBook {
    /// Judges and books one radar sample received at `recv_ns` (monitor clock). Order of the
    /// checks, each a [`DropKind`]: flags, non-finite values, position, then against the
    /// reference a seq jump (either way) or a forward time jump beyond the bounds (unless the
    /// sample confirms an earlier candidate after [`CONFIRM_SILENCE_NS`] without the old stream),
    /// then a seq already accepted. Accepted samples fill holes (`out_of_order_seq`) or continue
    /// the reference.
    pub fn judge_radar(&mut self, s: &RadarSample, recv_ns: u64) -> Result<(), DropKind> {
        if s.flags & !RADAR_KNOWN_FLAGS != 0 || (s.is_valid() && s.flags & RADAR_DROPOUT != 0) {
            return Err(DropKind::BadFlags);
        }
        if !s.t_sim_s.is_finite() {
            return Err(DropKind::NonFinite);
        }
        if s.is_valid() {
            if !(s.x_m.is_finite() && s.y_m.is_finite()) {
                self.faults.non_finite += 1;
                return Err(DropKind::NonFinite);
            }
            if s.x_m.abs() > MAX_POSITION_M || s.y_m.abs() > MAX_POSITION_M {
                return Err(DropKind::ImplausiblePosition);
            }
        }
        let next = StreamMark {
            seq: s.seq,
            t_s: s.t_sim_s,
        };
        let mut rebase = false;
        if let Some(r) = self.reference {
            let seq_far = next.seq.abs_diff(r.seq) > SEQ_WINDOW;
            let time_far = next.t_s - r.t_s > MAX_GAP_S;
            // A copy of an old accepted seq is a duplicate, however old.
            let old_copy = seq_far && !time_far && self.radar.contains(next.seq);
            if (seq_far || time_far) && !old_copy {
                // The estimators' rule for a candidate (their bounds are these, see `intake`).
                let confirmed = self.candidate.is_some_and(|c| c.confirmed_by(next))
                    && recv_ns.saturating_sub(self.reference_recv_ns) >= CONFIRM_SILENCE_NS;
                if !confirmed {
                    self.candidate = Some(next);
                    return Err(if seq_far {
                        DropKind::SeqJump
                    } else {
                        DropKind::TimeJump
                    });
                }
                rebase = true;
            }
        }
        match self.radar.insert(s.seq) {
            Insert::Present => {
                self.faults.duplicate_seq += 1;
                return Err(DropKind::DuplicateSeq);
            }
            Insert::Full => return Err(DropKind::TooFragmented),
            Insert::New => {}
        }
        match self.reference {
            Some(r) if !rebase && s.seq < r.seq => self.faults.out_of_order_seq += 1,
            Some(r) if !rebase => {
                if s.t_sim_s < r.t_s {
                    self.faults.time_backwards += 1;
                }
                self.reference = Some(StreamMark {
                    seq: s.seq,
                    t_s: r.t_s.max(s.t_sim_s),
                });
                self.reference_recv_ns = recv_ns;
                self.candidate = None;
            }
            _ => {
                self.reference = Some(next);
                self.reference_recv_ns = recv_ns;
                self.candidate = None;
            }
        }
        if s.is_valid() {
            if let Some((x, y)) = self.last_pos {
                if (s.x_m - x).hypot(s.y_m - y) > JUMP_M {
                    self.faults.jumps += 1;
                }
            }
            self.last_pos = Some((s.x_m, s.y_m));
        }
        self.first = Some(self.first.map_or(s.seq, |f| f.min(s.seq)));
        self.last = Some(self.last.map_or(s.seq, |l| l.max(s.seq)));
        Ok(())
    }

    /// Books one radar sample without a receipt time (tests and tools); see
    /// [`Self::judge_radar`].
    pub fn on_radar(&mut self, s: &RadarSample) {
        let _ = self.judge_radar(s, 0);
    }

    /// The seq estimates, truth and status are judged against: the radar reference, else the
    /// last accepted estimate.
    fn seq_reference(&self) -> Option<u64> {
        self.reference.map(|r| r.seq).or(self.estimate_reference)
    }

    fn seq_out_of_window(&self, seq: u64) -> bool {
        self.seq_reference()
            .is_some_and(|r| r.abs_diff(seq) > SEQ_WINDOW)
    }

    /// Judges an estimate before it is booked (name, algorithm, status bits, non-finite values,
    /// seq against the stream, the name and process caps). Accepted estimates must then be
    /// booked with [`Self::on_estimate`].
    pub fn judge_estimate(&mut self, e: &Estimate) -> Result<(), DropKind> {
        if !name_is_valid(&e.name) {
            return Err(DropKind::BadName);
        }
        if !algo_is_known(e.algo) {
            return Err(DropKind::UnknownAlgo);
        }
        if e.status & !STATUS_KNOWN_BITS != 0 {
            return Err(DropKind::BadFlags);
        }
        let state_finite = [e.state.x_m, e.state.y_m, e.state.v_mps, e.state.psi_rad]
            .iter()
            .all(|v| v.is_finite());
        if !e.t_sim_s.is_finite() || (!state_finite && e.status & STATUS_DIVERGED == 0) {
            return Err(DropKind::NonFinite);
        }
        if self.seq_out_of_window(e.seq) {
            return Err(DropKind::SeqJump);
        }
        let name = decode_name(&e.name);
        match self.slots.get(&name) {
            None if self.slots.len() >= MAX_NAMES => return Err(DropKind::TooManyNames),
            Some(slot)
                if slot.procs.len() >= MAX_PROCESSES_PER_SLOT
                    && !slot.procs.iter().any(|p| p.pid == e.pid)
                    && slot.retirable(e.seq).is_none() =>
            {
                return Err(DropKind::TooManyProcesses)
            }
            _ => {}
        }
        self.estimate_reference = Some(e.seq);
        Ok(())
    }

    /// Judges a truth sample (non-finite time, seq against the stream).
    pub fn judge_truth(&self, t: &TruthSample) -> Result<(), DropKind> {
        if !t.t_sim_s.is_finite() {
            return Err(DropKind::NonFinite);
        }
        if self.seq_out_of_window(t.seq) {
            return Err(DropKind::SeqJump);
        }
        Ok(())
    }

    /// Judges an emulator status (unknown phase; a last seq far from the stream).
    pub fn judge_status(&self, s: &EmulatorStatus) -> Result<(), DropKind> {
        if s.phase != PHASE_RUNNING && s.phase != PHASE_FINISHED {
            return Err(DropKind::BadFlags);
        }
        if s.phase == PHASE_FINISHED && s.last_seq != u64::MAX && self.seq_out_of_window(s.last_seq)
        {
            return Err(DropKind::SeqJump);
        }
        Ok(())
    }

    /// Books one estimate; returns the gap `[first, last]` it closes, if it is the first
    /// estimate of the slot after radar seqs (seen by the monitor) went unanswered.
    pub fn on_estimate(&mut self, e: &Estimate) -> Option<[u64; 2]> {
        let slot = self.slots.entry(decode_name(&e.name)).or_default();
        let newest = slot.procs.iter().map(|p| p.last_seq).max();
        let mut closed = None;
        if let Some(m) = newest {
            if e.seq > m.saturating_add(1) {
                let (a, b) = (m + 1, e.seq - 1);
                if self.radar.any_in(a, b) {
                    closed = Some([a, b]);
                }
            }
        }
        // A refused insert (the range cap) leaves the seq unanswered; nothing else changes.
        let _ = slot.answered.insert(e.seq);
        let _ = self.answered_any.insert(e.seq);
        let state = kinematic(&e.state);
        let idx = match slot.procs.iter().position(|p| p.pid == e.pid) {
            Some(i) => i,
            None => {
                // Only the newest process is compared with the next one: older ones drop
                // their recent estimates (bounded memory over many swaps).
                for p in &mut slot.procs {
                    if !p.recent.is_empty() && p.last_seq.saturating_add(RECENT as u64) < e.seq {
                        p.recent = VecDeque::new();
                    }
                }
                let proc = Proc {
                    pid: e.pid,
                    algo: e.algo,
                    first_seq: e.seq,
                    last_seq: e.seq,
                    estimates: 0,
                    first_state: state,
                    last_state: state,
                    recent: VecDeque::new(),
                };
                match slot.retirable(e.seq) {
                    Some(r) if slot.procs.len() >= MAX_PROCESSES_PER_SLOT => {
                        slot.retire(r, proc);
                        r
                    }
                    _ => {
                        slot.procs.push(proc);
                        slot.procs.len() - 1
                    }
                }
            }
        };
        {
            let p = &mut slot.procs[idx];
            p.estimates += 1;
            p.first_seq = p.first_seq.min(e.seq);
            if e.seq >= p.last_seq {
                p.last_seq = e.seq;
                p.last_state = state;
            }
            if p.recent.len() == RECENT {
                p.recent.pop_front();
            }
            p.recent.push_back((e.seq, state));
        }
        // Overlap with the other processes of the slot that answered the same seq.
        for (j, other) in slot.procs.iter().enumerate() {
            if j == idx || e.seq > other.last_seq || e.seq < other.first_seq {
                continue;
            }
            if let Some(&(_, s)) = other.recent.iter().rev().find(|(q, _)| *q == e.seq) {
                let key = (j.min(idx), j.max(idx));
                let entry = slot.overlaps.entry(key).or_default();
                entry.0 += 1;
                entry.1 = entry.1.max(Jump::between(&s, &state));
            }
        }
        closed
    }

    /// The section as of now; the last `margin` radar seqs are not judged (estimates in flight).
    pub fn section(&self, margin: u64) -> SlotsSection {
        let mut out = SlotsSection {
            radar_first_seq: self.first,
            radar_last_seq: self.last,
            radar_faults: self.faults,
            ..SlotsSection::default()
        };
        let (Some(first), Some(last)) = (self.first, self.last) else {
            return out;
        };
        let end = last.saturating_sub(margin);
        if end < first {
            return out;
        }
        let published = self.radar.union_in(&self.answered_any, first, end);
        let (radar_gaps, not_listed) = listed(complement(&published, first, end));
        out.radar_gaps = radar_gaps;
        out.radar_gaps_not_listed = not_listed;
        out.radar_missed_by_monitor = seqs(&difference(
            &self.answered_any.ranges_in(first, end),
            &self.radar,
            first,
            end,
        ));
        for (name, slot) in &self.slots {
            let gaps = difference(&published, &slot.answered, first, end);
            let missing = seqs(&gaps);
            let (gaps, gaps_not_listed) = listed(gaps);
            // Processes in order of their first seq; a swap is each consecutive pair.
            let mut order: Vec<usize> = (0..slot.procs.len()).collect();
            order.sort_by_key(|&i| slot.procs[i].first_seq);
            let swaps = order
                .windows(2)
                .map(|w| {
                    let (a, b) = (&slot.procs[w[0]], &slot.procs[w[1]]);
                    let key = (w[0].min(w[1]), w[0].max(w[1]));
                    let (overlap, jump) = match slot.overlaps.get(&key) {
                        Some(&(n, j)) if n > 0 => (n, j),
                        _ => (0, Jump::between(&a.last_state, &b.first_state)),
                    };
                    SwapReport {
                        from_pid: a.pid,
                        to_pid: b.pid,
                        from_algo: algo_name(a.algo).to_string(),
                        to_algo: algo_name(b.algo).to_string(),
                        overlap,
                        max_jump: jump,
                        handover_seq: b.first_seq,
                    }
                })
                .collect();
            let processes = order
                .iter()
                .map(|&i| {
                    let p = &slot.procs[i];
                    ProcessSpan {
                        pid: p.pid,
                        algo: algo_name(p.algo).to_string(),
                        first_seq: p.first_seq,
                        last_seq: p.last_seq,
                        estimates: p.estimates,
                    }
                })
                .collect();
            out.slots.insert(
                name.clone(),
                SlotReport {
                    processes,
                    processes_retired: slot.retired,
                    gaps,
                    gaps_not_listed,
                    missing,
                    swaps,
                },
            );
        }
        out
    }
}

/// Seqs in the ranges (saturating).
fn seqs(ranges: &[[u64; 2]]) -> u64 {
    ranges.iter().fold(0u64, |n, r| {
        n.saturating_add(crate::seqset::span(r[0], r[1]))
    })
}

/// The first [`MAX_LISTED_GAPS`] ranges and how many more there were.
fn listed(mut ranges: Vec<[u64; 2]>) -> (Vec<[u64; 2]>, u64) {
    let more = ranges.len().saturating_sub(MAX_LISTED_GAPS) as u64;
    ranges.truncate(MAX_LISTED_GAPS);
    (ranges, more)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairing::tests::estimate;
    use wire::payload::RADAR_VALID;

    fn radar(seq: u64, x_m: f64) -> RadarSample {
        RadarSample {
            seq,
            t_sim_s: seq as f64 * 1e-3,
            x_m,
            flags: RADAR_VALID,
            ..RadarSample::default()
        }
    }

    fn est(seq: u64, pid: u32, x_m: f64) -> Estimate {
        let mut e = estimate("primary", seq, x_m, 0.0);
        e.pid = pid;
        e
    }

    #[test]
    fn a_swap_with_overlap_has_no_gap_and_reports_its_jump() {
        let mut b = SlotBook::default();
        for s in 0..100 {
            b.on_radar(&radar(s, s as f64 * 0.01));
            if s < 60 {
                b.on_estimate(&est(s, 10, s as f64 * 0.01));
            }
            if s >= 50 {
                // The incoming process is 0.2 m off at seq 50, converging.
                let off = if s == 50 { 0.2 } else { 0.05 };
                b.on_estimate(&est(s, 11, s as f64 * 0.01 + off));
            }
        }
        let sec = b.section(0);
        let slot = &sec.slots["primary"];
        assert!(slot.gaps.is_empty(), "{slot:?}");
        assert_eq!(slot.missing, 0);
        assert_eq!(slot.swaps.len(), 1);
        let sw = &slot.swaps[0];
        assert_eq!(
            (sw.from_pid, sw.to_pid, sw.overlap, sw.handover_seq),
            (10, 11, 10, 50)
        );
        assert!(
            (sw.max_jump.pos_m.unwrap_or(f64::NAN) - 0.2).abs() < 1e-9,
            "{sw:?}"
        );
    }

    #[test]
    fn a_crash_leaves_an_exact_gap_and_silence_is_no_gap() {
        let mut b = SlotBook::default();
        for s in 0..300 {
            if (200..250).contains(&s) {
                continue; // sensor silent: nothing to answer
            }
            b.on_radar(&radar(s, 0.0));
            if s < 100 {
                assert_eq!(b.on_estimate(&est(s, 10, 0.0)), None);
            } else if s >= 137 {
                let closed = b.on_estimate(&est(s, 12, 1.0));
                assert_eq!(closed, (s == 137).then_some([100, 136]));
            }
        }
        let sec = b.section(0);
        assert_eq!(sec.radar_gaps, vec![[200, 249]]);
        let slot = &sec.slots["primary"];
        assert_eq!(slot.gaps, vec![[100, 136]]);
        assert_eq!(slot.missing, 37);
        assert_eq!(slot.swaps[0].overlap, 0);
        assert_eq!(slot.swaps[0].max_jump.pos_m, Some(1.0));
        // The tail margin is not judged.
        assert_eq!(b.section(10).radar_last_seq, Some(299));
    }

    #[test]
    fn a_radar_sample_the_monitor_missed_but_the_slot_answered_is_no_gap() {
        let mut b = SlotBook::default();
        for s in 0..10 {
            if s != 4 {
                b.on_radar(&radar(s, 0.0));
            }
            b.on_estimate(&est(s, 10, 0.0));
        }
        let sec = b.section(0);
        assert!(sec.radar_gaps.is_empty());
        assert_eq!(sec.radar_missed_by_monitor, 1);
        assert!(sec.slots["primary"].gaps.is_empty());
    }

    #[test]
    fn radar_faults_are_counted() {
        let mut b = SlotBook::default();
        b.on_radar(&radar(0, 0.0));
        b.on_radar(&radar(1, 0.0));
        b.on_radar(&radar(1, 0.0)); // duplicate
        b.on_radar(&radar(3, 0.0));
        b.on_radar(&radar(2, 0.0)); // reordered
        let mut back = radar(4, 0.0);
        back.t_sim_s = 0.0;
        b.on_radar(&back);
        b.on_radar(&radar(5, f64::NAN));
        b.on_radar(&radar(6, 50.0));
        b.on_radar(&radar(7, 0.0));
        let f = b.section(0).radar_faults;
        assert_eq!(
            f,
            RadarFaults {
                non_finite: 1,
                duplicate_seq: 1,
                out_of_order_seq: 1,
                time_backwards: 1,
                jumps: 2,
            }
        );
    }

    /// Radar 0..n from the emulator's stream.
    fn stream(b: &mut SlotBook, seqs: std::ops::Range<u64>) {
        for q in seqs {
            assert_eq!(
                b.judge_radar(&radar(q, 0.0), q * 1_000_000),
                Ok(()),
                "seq {q}"
            );
        }
    }

    /// Old code: the bitset allocated seq / 8 bytes (125 GB for last + 10^12, an abort for
    /// 2^64-1), and the jump became `last`, so every later sample counted as out of order.
    #[test]
    fn a_seq_far_ahead_or_behind_is_dropped_and_never_the_reference() {
        let mut b = SlotBook::default();
        stream(&mut b, 0..10);
        for q in [9 + 1_000_000_000_000, u64::MAX] {
            assert_eq!(b.judge_radar(&radar(q, 0.0), 0), Err(DropKind::SeqJump));
        }
        stream(&mut b, 10..20);
        let sec = b.section(0);
        assert_eq!(
            (sec.radar_first_seq, sec.radar_last_seq),
            (Some(0), Some(19))
        );
        assert!(sec.radar_gaps.is_empty());
        assert_eq!(sec.radar_faults, RadarFaults::default());
    }

    /// Old code: the rogue took seq 10 and the emulator's own seq 10 counted as a duplicate.
    #[test]
    fn time_jumps_non_finite_values_and_bad_flags_are_dropped_whatever_their_seq() {
        let mut b = SlotBook::default();
        stream(&mut b, 0..10);
        let mut rogues = Vec::new();
        for t in [0.01 + 1e6, 1e308] {
            let mut r = radar(10, 0.0);
            r.t_sim_s = t;
            rogues.push((r, DropKind::TimeJump));
        }
        for (x, t) in [(f64::NAN, 0.01), (f64::INFINITY, 0.01), (0.0, f64::NAN)] {
            let mut r = radar(10, x);
            r.t_sim_s = t;
            rogues.push((r, DropKind::NonFinite));
        }
        for flags in [RADAR_VALID | 1 << 7, RADAR_VALID | RADAR_DROPOUT] {
            let mut r = radar(10, 0.0);
            r.flags = flags;
            rogues.push((r, DropKind::BadFlags));
        }
        let mut far = radar(10, 2e6);
        far.flags = RADAR_VALID;
        rogues.push((far, DropKind::ImplausiblePosition));
        for (r, kind) in rogues {
            assert_eq!(b.judge_radar(&r, 0), Err(kind), "{r:?}");
        }
        stream(&mut b, 10..12);
        let sec = b.section(0);
        assert_eq!(sec.radar_last_seq, Some(11));
        // The two NaN/inf positions flagged VALID are still counted as wire faults.
        assert_eq!(
            sec.radar_faults,
            RadarFaults {
                non_finite: 2,
                ..RadarFaults::default()
            }
        );
    }

    /// Duplicates and older seqs were already refused by the old code (a regression test).
    #[test]
    fn a_duplicate_and_an_older_seq_are_dropped_as_duplicates() {
        let mut b = SlotBook::default();
        stream(&mut b, 0..200);
        assert_eq!(
            b.judge_radar(&radar(199, 0.0), 0),
            Err(DropKind::DuplicateSeq)
        );
        let mut older = radar(100, 5.0);
        older.t_sim_s = 0.1;
        assert_eq!(b.judge_radar(&older, 0), Err(DropKind::DuplicateSeq));
        assert_eq!(b.section(0).radar_faults.duplicate_seq, 2);
    }

    /// A stream that really moved on (a restarted emulator far ahead) becomes the reference when
    /// its second sample continues the first and the old stream has been silent for a second;
    /// a forger's two samples while the old stream runs do not.
    #[test]
    fn a_jump_is_confirmed_only_by_a_continuation_after_silence() {
        let mut b = SlotBook::default();
        stream(&mut b, 0..10); // last received at 9 ms
        let far = |q: u64| radar(q, 0.0);
        assert_eq!(
            b.judge_radar(&far(500_000), 9_500_000),
            Err(DropKind::SeqJump)
        );
        assert_eq!(
            b.judge_radar(&far(500_001), 9_600_000),
            Err(DropKind::SeqJump)
        );
        assert_eq!(b.judge_radar(&radar(10, 0.0), 10_000_000), Ok(()));
        // Silence of the old stream, then a continued jump.
        let later = 10_000_000 + CONFIRM_SILENCE_NS;
        assert_eq!(b.judge_radar(&far(700_000), later), Err(DropKind::SeqJump));
        assert_eq!(b.judge_radar(&far(700_001), later + 1_000_000), Ok(()));
        assert_eq!(b.judge_radar(&far(700_002), later + 2_000_000), Ok(()));
        let sec = b.section(0);
        assert_eq!(sec.radar_last_seq, Some(700_002));
        assert_eq!(sec.radar_gaps, vec![[11, 700_000]]);
    }

    /// Old code: the gap scan `(a..=b).any(..)` walked every seq up to 2^64-1 (100 % CPU for
    /// hours, no report).
    #[test]
    fn an_estimate_far_ahead_costs_a_range_not_a_scan() {
        let mut b = SlotBook::default();
        for s in 0..10 {
            b.on_radar(&radar(s, 0.0));
            b.on_estimate(&est(s, 10, 0.0));
        }
        for q in [u64::MAX - 1, u64::MAX] {
            let mut e = est(0, 10, 0.0);
            e.seq = q;
            assert_eq!(b.on_estimate(&e), None);
        }
        let sec = b.section(0);
        assert!(sec.slots["primary"].gaps.is_empty());
        assert_eq!(sec.radar_last_seq, Some(9));
    }

    #[test]
    fn estimates_with_bad_names_algorithms_flags_states_or_seqs_are_judged() {
        let mut b = SlotBook::default();
        stream(&mut b, 0..10);
        let ok = est(5, 10, 0.0);
        assert_eq!(b.judge_estimate(&ok), Ok(()));
        let mut bad = Vec::new();
        let mut e = ok;
        e.seq = u64::MAX;
        bad.push((e, DropKind::SeqJump));
        let mut e = ok;
        e.algo = 99;
        bad.push((e, DropKind::UnknownAlgo));
        let mut e = ok;
        e.status |= 1 << 12;
        bad.push((e, DropKind::BadFlags));
        for raw in [&b"\xff\xfeabc"[..], b"a\nb", b"", b"a\0junk"] {
            let mut e = ok;
            e.name = [0; NAME_LEN];
            e.name[..raw.len()].copy_from_slice(raw);
            bad.push((e, DropKind::BadName));
        }
        let mut e = ok;
        e.state.x_m = f64::NAN;
        bad.push((e, DropKind::NonFinite));
        let mut e = ok;
        e.t_sim_s = f64::INFINITY;
        e.status |= STATUS_DIVERGED;
        bad.push((e, DropKind::NonFinite));
        for (e, kind) in bad {
            assert_eq!(b.judge_estimate(&e), Err(kind), "{e:?}");
        }
        // A diverged estimator's NaN state is honest: accepted.
        let mut diverged = ok;
        diverged.state.x_m = f64::NAN;
        diverged.status |= STATUS_DIVERGED;
        assert_eq!(b.judge_estimate(&diverged), Ok(()));
    }

    /// Old code: every name and pid was a new estimator (four HDR histograms each) or process
    /// (an 8192-entry window each): unbounded memory.
    #[test]
    fn names_and_processes_per_name_are_capped() {
        let mut b = SlotBook::default();
        stream(&mut b, 0..10);
        let mut accepted = 0;
        for i in 0..(MAX_NAMES + 10) {
            let mut e = est(5, 10, 0.0);
            e.name = wire::payload::encode_name(&format!("n{i}")).unwrap();
            match b.judge_estimate(&e) {
                Ok(()) => {
                    accepted += 1;
                    b.on_estimate(&e);
                }
                Err(kind) => assert_eq!(kind, DropKind::TooManyNames),
            }
        }
        assert_eq!(accepted, MAX_NAMES);
        for pid in 0..(MAX_PROCESSES_PER_SLOT as u32 + 5) {
            let mut e = est(5, 1000 + pid, 0.0);
            e.name = wire::payload::encode_name("n0").unwrap();
            match b.judge_estimate(&e) {
                Ok(()) => {
                    b.on_estimate(&e);
                }
                Err(kind) => assert_eq!(kind, DropKind::TooManyProcesses),
            }
        }
        assert_eq!(
            b.section(0).slots["n0"].processes.len(),
            MAX_PROCESSES_PER_SLOT
        );
    }

    #[test]
    fn a_slot_swapped_more_often_than_the_cap_keeps_its_answers() {
        // A swap every 10 000 seqs (10 s at 1 kHz, longer than RECENT), 3 *
        // MAX_PROCESSES_PER_SLOT processes in turn: each new one is accepted (the silent old ones
        // are retired), nothing is missing.
        let mut b = SlotBook::default();
        let n = 3 * MAX_PROCESSES_PER_SLOT as u64;
        let per = 10_000;
        for k in 0..n {
            for seq in (k * per..(k + 1) * per).step_by(1000) {
                stream(&mut b, seq..seq + 1000);
                for s in seq..seq + 1000 {
                    let e = est(s, 10_000 + k as u32, 0.0);
                    assert_eq!(b.judge_estimate(&e), Ok(()), "process {k} seq {s}");
                    b.on_estimate(&e);
                }
            }
        }
        let slot = &b.section(0).slots["primary"];
        assert_eq!(slot.missing, 0);
        assert_eq!(slot.processes.len(), MAX_PROCESSES_PER_SLOT);
        assert_eq!(slot.processes_retired, n - MAX_PROCESSES_PER_SLOT as u64);
        assert!(slot
            .processes
            .windows(2)
            .all(|w| w[0].first_seq < w[1].first_seq));
    }
}
