//! Logical estimator slots: the estimates of one wire name (e.g. `primary`) may come from several
//! processes over a run (a planned swap, a restart after a crash), told apart by their pid. A
//! slot is complete when every radar seq the monitor saw has an estimate from *some* process of
//! the slot. This module keeps, per slot: the seqs answered, the processes (pid, algorithm, seq
//! span), the gaps (first and last missing seq, exact), and the transient of each change of
//! process: the largest jump of each state between the outgoing and the incoming process, over
//! the seqs both answered (make-before-break overlap) or, without overlap, between the last
//! estimate of the one and the first of the other.
//!
//! It also counts the faults it sees on the radar wire (NaN/inf positions flagged valid,
//! duplicate and out-of-order seqs, time going backwards, jumps over [`JUMP_M`]) and the radar
//! seqs the monitor never received (a silent sensor, an emulator outage, its own overflow).

use std::collections::{BTreeMap, VecDeque};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use shared_types::payload::{algo_name, decode_name, Estimate};
use shared_types::RadarSample;
use vehicle::{State, StateError};

use crate::pairing::SeqSet;
use crate::report::finite;

/// A radar position this far from the previous valid one counts as a jump (an injected 50 m
/// outlier makes two: out and back).
pub const JUMP_M: f64 = 10.0;
/// Estimates kept per process for the overlap comparison.
const RECENT: usize = 8192;

/// Faults seen on the radar wire.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RadarFaults {
    pub non_finite: u64,
    pub duplicate_seq: u64,
    pub out_of_order_seq: u64,
    pub time_backwards: u64,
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
    pub pos_m: Option<f64>,
    pub v_mps: Option<f64>,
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ProcessSpan {
    pub pid: u32,
    pub algo: String,
    pub first_seq: u64,
    pub last_seq: u64,
    pub estimates: u64,
}

/// One change of process in a slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SwapReport {
    pub from_pid: u32,
    pub to_pid: u32,
    pub from_algo: String,
    pub to_algo: String,
    /// Seqs both processes answered (0: no overlap, a break).
    pub overlap: u64,
    /// Largest jump over the overlap, or last-of-old vs first-of-new without one.
    pub max_jump: Jump,
    /// First seq of the incoming process.
    pub handover_seq: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SlotReport {
    pub processes: Vec<ProcessSpan>,
    /// `[first, last]` missing seqs (radar seqs the monitor saw, without an estimate).
    pub gaps: Vec<[u64; 2]>,
    pub missing: u64,
    pub swaps: Vec<SwapReport>,
}

/// The slot section of report.json.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SlotsSection {
    /// The window judged: first and last radar seq the monitor received.
    pub radar_first_seq: Option<u64>,
    pub radar_last_seq: Option<u64>,
    /// `[first, last]` seqs inside the window of which the monitor received neither the radar
    /// sample nor any estimate (not published, or lost on the way to everyone).
    pub radar_gaps: Vec<[u64; 2]>,
    /// Radar samples the monitor itself missed (its buffer overflowed) although an estimate of
    /// that seq arrived: not a loss of the pipeline.
    #[serde(default)]
    pub radar_missed_by_monitor: u64,
    pub radar_faults: RadarFaults,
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
    /// (older index, newer index) -> (overlap count, max jump).
    overlaps: BTreeMap<(usize, usize), (u64, Jump)>,
}

/// Per-slot bookkeeping (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct SlotBook {
    radar: SeqSet,
    /// Seqs answered by any slot.
    answered_any: SeqSet,
    first: Option<u64>,
    last: Option<u64>,
    last_t_s: f64,
    last_pos: Option<(f64, f64)>,
    faults: RadarFaults,
    slots: BTreeMap<String, Slot>,
}

fn state_of(e: &Estimate) -> State {
    State::new(e.x_m, e.y_m, e.v_mps, e.psi_rad)
}

impl SlotBook {
    pub fn on_radar(&mut self, s: &RadarSample) {
        if s.is_valid() && !(s.x_m.is_finite() && s.y_m.is_finite()) {
            self.faults.non_finite += 1;
        }
        if !self.radar.insert(s.seq) {
            self.faults.duplicate_seq += 1;
            return;
        }
        if self.last.is_some_and(|l| s.seq < l) {
            self.faults.out_of_order_seq += 1;
        } else {
            if self.last.is_some() && s.t_sim_s < self.last_t_s {
                self.faults.time_backwards += 1;
            }
            self.last_t_s = self.last_t_s.max(s.t_sim_s);
        }
        if s.is_valid() && s.x_m.is_finite() && s.y_m.is_finite() {
            if let Some((x, y)) = self.last_pos {
                if (s.x_m - x).hypot(s.y_m - y) > JUMP_M {
                    self.faults.jumps += 1;
                }
            }
            self.last_pos = Some((s.x_m, s.y_m));
        }
        self.first = Some(self.first.map_or(s.seq, |f| f.min(s.seq)));
        self.last = Some(self.last.map_or(s.seq, |l| l.max(s.seq)));
    }

    /// Books one estimate; returns the gap `[first, last]` it closes, if it is the first
    /// estimate of the slot after radar seqs (seen by the monitor) went unanswered.
    pub fn on_estimate(&mut self, e: &Estimate) -> Option<[u64; 2]> {
        let slot = self.slots.entry(decode_name(&e.name)).or_default();
        let newest = slot.procs.iter().map(|p| p.last_seq).max();
        let mut closed = None;
        if let Some(m) = newest {
            if e.seq > m + 1 {
                let (a, b) = (m + 1, e.seq - 1);
                let seen = (a..=b).any(|s| self.radar.contains(s));
                if seen {
                    closed = Some([a, b]);
                }
            }
        }
        slot.answered.insert(e.seq);
        self.answered_any.insert(e.seq);
        let state = state_of(e);
        let idx = match slot.procs.iter().position(|p| p.pid == e.pid) {
            Some(i) => i,
            None => {
                // Only the newest process is compared with the next one: older ones drop
                // their recent estimates (bounded memory over many swaps).
                for p in &mut slot.procs {
                    if !p.recent.is_empty() && p.last_seq + (RECENT as u64) < e.seq {
                        p.recent = VecDeque::new();
                    }
                }
                slot.procs.push(Proc {
                    pid: e.pid,
                    algo: e.algo,
                    first_seq: e.seq,
                    last_seq: e.seq,
                    estimates: 0,
                    first_state: state,
                    last_state: state,
                    recent: VecDeque::new(),
                });
                slot.procs.len() - 1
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
        let published = |s: u64| self.radar.contains(s) || self.answered_any.contains(s);
        out.radar_gaps = ranges(first, end, |s| !published(s));
        out.radar_missed_by_monitor = (first..=end)
            .filter(|&s| !self.radar.contains(s) && self.answered_any.contains(s))
            .count() as u64;
        for (name, slot) in &self.slots {
            let gaps = ranges(first, end, |s| published(s) && !slot.answered.contains(s));
            let missing = gaps.iter().map(|g| g[1] - g[0] + 1).sum();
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
                    gaps,
                    missing,
                    swaps,
                },
            );
        }
        out
    }
}

/// Maximal runs of `first..=last` where `pred` holds, as `[a, b]`.
fn ranges(first: u64, last: u64, pred: impl Fn(u64) -> bool) -> Vec<[u64; 2]> {
    let mut out = Vec::new();
    let mut open: Option<u64> = None;
    if last < first {
        return out;
    }
    for s in first..=last {
        match (pred(s), open) {
            (true, None) => open = Some(s),
            (false, Some(a)) => {
                out.push([a, s - 1]);
                open = None;
            }
            _ => {}
        }
    }
    if let Some(a) = open {
        out.push([a, last]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairing::tests::estimate;
    use shared_types::payload::RADAR_VALID;

    fn radar(seq: u64, x_m: f64) -> RadarSample {
        RadarSample {
            seq,
            t_sim_s: seq as f64 * 1e-3,
            publish_ns: 0,
            x_m,
            y_m: 0.0,
            flags: RADAR_VALID,
            _pad: 0,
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
}
