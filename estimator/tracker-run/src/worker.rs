//! What `tracker-run` does with one scan, apart from iceoryx2 (so it is unit-tested without
//! shared memory):
//!
//! 1. **Flags**: a scan with a flag bit the wire does not define is refused (`unknown_flags`).
//! 2. **Seq and time** are judged by [`StreamIntake`] (the rules of an untrusted stream, shared
//!    with `estimator-run`): duplicates, reordering, time going backwards and implausible jumps
//!    are refused, counted by kind, and not answered. A jump the next scan confirms restarts the
//!    tracker (its tracks belong to the old stream); the new tracker's ids continue after the
//!    old one's, so a track id is never reused within a process.
//! 3. **Detections**: NaN or infinite ones, and ones beyond any road (|x| or |y| over
//!    [`RUNAWAY_POSITION_M`]), are skipped and counted; with the scan's own overflow (detections
//!    its slice could not hold) they are the list's `refused_detections`.
//! 4. **Step** the multi-target tracker and list its confirmed tracks, at most
//!    [`MAX_SLICE_LEN`] (the rest is the list's `overflow`).
//!
//! Sharded ([`tracker_shard`]), step 3 keeps only the detections of the shard's stripe plus its
//! margin (the others are counted, not refused), and step 4 lists the labelled tracks of the
//! shard's report zone with their global ids and keeps the hand-over list for the neighbours.
//!
//! The compute time of a scan is the thread CPU time of the steps above (with `threads > 1` the
//! process CPU time, so the helper threads are included).

use anyhow::Context;
use estimator_core::estimate::RUNAWAY_POSITION_M;
use estimator_core::intake::{Refusal, StreamIntake};
use multi_target::adapter::{AlgoFactory, BuildError};
use multi_target::{Detection, Tracker};
use pipeline_ipc::slices::MAX_SLICE_LEN;
use pipeline_rt::host::this_host_id;
use tracker_shard::{Labeller, Track};
use wire::payload::{self, AnswerTimes, ScanHeader, TrackEntry, TrackListHeader, NAME_LEN};

/// Every flag bit a scan may carry.
pub const SCAN_KNOWN_FLAGS: u32 = payload::RADAR_LAST;

/// Makes a fresh tracker (at start and after a restart of the stream).
pub type MakeTracker = Box<dyn Fn() -> Result<Tracker<AlgoFactory>, BuildError>>;

/// Per-process counters, printed at exit as one JSON line (`stats {..}`).
#[derive(Debug, Default, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Scans taken from the service.
    pub received: u64,
    /// Track lists published.
    pub answered: u64,
    /// Scans refused: the seq of the previous one.
    pub duplicate_seq: u64,
    /// Scans refused: a seq below the previous one.
    pub out_of_order_seq: u64,
    /// Scans refused: a time before the previous one.
    pub time_backwards: u64,
    /// Scans refused: a NaN or infinite time.
    pub non_finite_time: u64,
    /// Scans refused: a seq or time jump too far (never the new reference unless confirmed).
    pub implausible: u64,
    /// Scans refused: flag bits the wire does not define.
    pub unknown_flags: u64,
    /// Accepted jumps that restarted the tracker.
    pub restarts: u64,
    /// Detections skipped: NaN or infinite coordinates.
    pub non_finite_detections: u64,
    /// Detections skipped: beyond any road.
    pub implausible_detections: u64,
    /// Detections the scans announced but their slices could not hold.
    pub scan_overflow: u64,
    /// Confirmed tracks that did not fit a track list.
    pub track_overflow: u64,
    /// Track lists that could not be published (loan or send failed; logged once).
    pub publish_failures: u64,
    /// Most confirmed tracks in one list.
    pub max_confirmed: u64,
    /// Tracks started (tentative ones included), over all restarts.
    pub tracks_started: u64,
    /// Sharded: detections outside the shard's stripe and margin (left to the other shards).
    pub outside_stripe: u64,
    /// Sharded: hand-over lists taken from the neighbours.
    pub handover_heard: u64,
}

impl Counters {
    /// Scans refused, all kinds.
    pub fn refused(&self) -> u64 {
        self.duplicate_seq
            + self.out_of_order_seq
            + self.time_backwards
            + self.non_finite_time
            + self.implausible
            + self.unknown_flags
    }
}

/// A scan taken from shared memory: its header and how many detections were skipped.
#[derive(Debug, Clone, Copy)]
pub struct Taken {
    pub header: ScanHeader,
    pub receive_ns: u64,
    pub cpu0_ns: u64,
    skipped: u32,
}

/// The tracker and everything it keeps between scans.
pub struct Worker {
    tracker: Tracker<AlgoFactory>,
    make: MakeTracker,
    /// Added to the current tracker's ids (the ids the earlier trackers used).
    id_base: u64,
    intake: StreamIntake,
    dets: Vec<Detection>,
    entries: Vec<TrackEntry>,
    name: [u8; NAME_LEN],
    algo: u32,
    pid: u32,
    /// This process's host id (`pipeline_rt::host`).
    host_id: u64,
    /// Time the compute with the process CPU clock (helper threads included).
    process_clock: bool,
    /// Sharded: the shard's id labels and its neighbours' hand-over lists.
    shard: Option<Labeller>,
    /// Sharded: the last list's tracks near the borders, for the neighbours.
    handover: Vec<TrackEntry>,
    pub counters: Counters,
}

/// CPU time of the process (CLOCK_PROCESS_CPUTIME_ID), ns.
fn process_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec and the clock id is supported by Linux; on a
    // failure `ts` stays zero, which is returned.
    unsafe {
        libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts);
    }
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

impl Worker {
    /// A worker around a tracker made by `make` (`threads` only chooses the CPU clock).
    pub fn new(
        make: MakeTracker,
        name: [u8; NAME_LEN],
        algo: u32,
        threads: usize,
        shard: Option<Labeller>,
    ) -> Result<Self, BuildError> {
        Ok(Self {
            tracker: make()?,
            make,
            id_base: 0,
            intake: StreamIntake::default(),
            dets: Vec::new(),
            entries: Vec::new(),
            name,
            algo,
            pid: std::process::id(),
            host_id: this_host_id(),
            process_clock: threads > 1,
            shard,
            handover: Vec::new(),
            counters: Counters::default(),
        })
    }

    fn cpu_ns(&self) -> u64 {
        if self.process_clock {
            process_cpu_ns()
        } else {
            pipeline_rt::clock::thread_cpu_ns()
        }
    }

    /// Step 1-3 of the module docs while the scan is in shared memory: judges it and copies its
    /// usable detections. `None`: refused (counted).
    pub fn take(
        &mut self,
        header: &ScanHeader,
        detections: &[payload::Detection],
        receive_ns: u64,
    ) -> Option<Taken> {
        let cpu0_ns = self.cpu_ns();
        let c = &mut self.counters;
        c.received += 1;
        if header.flags & !SCAN_KNOWN_FLAGS != 0 {
            c.unknown_flags += 1;
            return None;
        }
        match self.intake.judge(header.seq, header.t_sim_s, true) {
            Ok(estimator_core::intake::Accepted::Continues) => {}
            Ok(estimator_core::intake::Accepted::Restarts) => {
                c.restarts += 1;
                self.id_base += self.tracker.tracks_started();
                if let Some(l) = self.shard.as_mut() {
                    l.reset();
                }
                match (self.make)() {
                    Ok(t) => self.tracker = t,
                    // Built once at start with the same arguments, so this does not happen;
                    // if it did, keeping the old tracker is the safe choice.
                    Err(e) => tracing::error!("restarting the tracker: {e}"),
                }
            }
            Err(refused) => {
                match refused.refusal() {
                    Refusal::DuplicateSeq => c.duplicate_seq += 1,
                    Refusal::OutOfOrderSeq => c.out_of_order_seq += 1,
                    Refusal::TimeBackwards => c.time_backwards += 1,
                    Refusal::NonFiniteTime => c.non_finite_time += 1,
                    Refusal::Implausible | Refusal::ImplausiblePosition => c.implausible += 1,
                }
                return None;
            }
        }
        self.dets.clear();
        self.dets.reserve(detections.len());
        let (mut nan, mut far, mut outside) = (0u32, 0u32, 0u64);
        let layout = self.shard.as_ref().map(|l| *l.layout());
        for d in detections {
            if !(d.x_m.is_finite() && d.y_m.is_finite()) {
                nan += 1;
            } else if d.x_m.abs() > RUNAWAY_POSITION_M || d.y_m.abs() > RUNAWAY_POSITION_M {
                far += 1;
            } else if layout.is_some_and(|l| !l.takes_detection(d.x_m)) {
                outside += 1;
            } else {
                self.dets.push(Detection::new(d.x_m, d.y_m));
            }
        }
        c.outside_stripe += outside;
        c.non_finite_detections += u64::from(nan);
        c.implausible_detections += u64::from(far);
        c.scan_overflow += u64::from(header.overflow);
        Some(Taken {
            header: *header,
            receive_ns,
            cpu0_ns,
            skipped: nan.saturating_add(far).saturating_add(header.overflow),
        })
    }

    /// Step 4: steps the tracker with the detections [`Worker::take`] kept and returns the track
    /// list's header (without `publish_ns`, which the sender sets) and its entries.
    pub fn step(&mut self, taken: &Taken) -> anyhow::Result<(TrackListHeader, &[TrackEntry])> {
        let h = &taken.header;
        self.tracker.step(h.t_sim_s, &self.dets).with_context(|| {
            format!(
                "stepping the tracker at scan {} (t = {} s)",
                h.seq, h.t_sim_s
            )
        })?;
        self.list_entries(h.t_sim_s);
        let n = self.entries.len();
        let kept = n.min(MAX_SLICE_LEN);
        let c = &mut self.counters;
        c.track_overflow += (n - kept) as u64;
        c.max_confirmed = c.max_confirmed.max(n as u64);
        c.tracks_started = self.id_base + self.tracker.tracks_started();
        let compute_ns = self.cpu_ns().saturating_sub(taken.cpu0_ns);
        let header = TrackListHeader {
            seq: h.seq,
            name: self.name,
            algo: self.algo,
            pid: self.pid,
            t_sim_s: h.t_sim_s,
            times: AnswerTimes {
                radar_publish_ns: h.publish_ns,
                radar_publish_realtime_ns: h.publish_realtime_ns,
                radar_host_id: h.host_id,
                receive_ns: taken.receive_ns,
                publish_ns: 0,
                publish_realtime_ns: 0,
                host_id: self.host_id,
            },
            compute_ns,
            overflow: u32::try_from(n - kept).unwrap_or(u32::MAX),
            refused_detections: taken.skipped,
        };
        Ok((header, &self.entries[..kept]))
    }

    /// The confirmed tracks as list entries: every one with its process-wide id, or, sharded,
    /// those the shard reports with their global ids (and the hand-over list beside them).
    fn list_entries(&mut self, t_s: f64) {
        self.entries.clear();
        self.handover.clear();
        let Some(labeller) = self.shard.as_mut() else {
            let base = self.id_base;
            self.entries.extend(
                self.tracker
                    .confirmed()
                    .map(|r| entry(base + r.id, &r.state)),
            );
            return;
        };
        labeller.forget_except(self.tracker.tracks().iter().map(|r| r.id));
        let confirmed: Vec<Track> = self
            .tracker
            .confirmed()
            .map(|r| track(&entry(r.id, &r.state)))
            .collect();
        let reported = labeller.label(t_s, &confirmed);
        self.handover
            .extend(labeller.handover(&reported).map(entry_of));
        self.entries.extend(reported.iter().map(entry_of));
    }

    /// Sharded: books shard `from`'s hand-over list of time `t_s` (the neighbours' only).
    pub fn hear(&mut self, from: usize, t_s: f64, entries: &[TrackEntry]) {
        if let Some(l) = self.shard.as_mut() {
            if l.layout().is_neighbour(from) {
                self.counters.handover_heard += 1;
                l.hear(from, t_s, entries.iter().map(track));
            }
        }
    }

    /// Sharded: the last list's hand-over entries (empty unsharded).
    pub fn handover(&self) -> &[TrackEntry] {
        &self.handover
    }

    /// Sharded: the shard's wire group and spec (`None` unsharded).
    pub fn shard_spec(&self) -> Option<tracker_shard::ShardSpec> {
        self.shard.as_ref().map(|l| l.layout().spec)
    }
}

fn entry(track_id: u64, s: &multi_target::TrackState) -> TrackEntry {
    TrackEntry {
        track_id,
        x_m: s.x_m,
        y_m: s.y_m,
        v_mps: s.v_mps,
        psi_rad: s.psi_rad,
    }
}

fn entry_of(t: &Track) -> TrackEntry {
    TrackEntry {
        track_id: t.id,
        x_m: t.x_m,
        y_m: t.y_m,
        v_mps: t.v_mps,
        psi_rad: t.psi_rad,
    }
}

fn track(e: &TrackEntry) -> Track {
    Track {
        id: e.track_id,
        x_m: e.x_m,
        y_m: e.y_m,
        v_mps: e.v_mps,
        psi_rad: e.psi_rad,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use estimator_core::estimate::Algo;
    use multi_target::tracker::RadarModel;

    fn worker() -> Worker {
        let radar = RadarModel {
            period_s: 0.1,
            meas_sigma_m: 0.5,
            p_detect: 0.95,
            clutter_per_scan: 0.0,
        };
        let choice = multi_target::adapter::TrackerChoice {
            algo: multi_target::adapter::TrackAlgo::Estimator(Algo::Ekf),
            association: multi_target::Association::Gnn,
            fov: None,
        };
        let make: MakeTracker =
            Box::new(move || multi_target::adapter::build_tracker(&choice, &radar, 1));
        Worker::new(
            make,
            payload::encode_name("t").unwrap(),
            payload::ALGO_EKF,
            1,
            None,
        )
        .unwrap()
    }

    fn scan(seq: u64, t: f64) -> ScanHeader {
        ScanHeader {
            seq,
            t_sim_s: t,
            ..ScanHeader::default()
        }
    }

    /// Two vehicles at constant velocity: confirmed after 3 of 4 scans, ids stable, a NaN
    /// detection skipped and counted, refused scans counted by kind and not answered.
    #[test]
    fn tracks_confirm_and_refusals_are_counted_by_kind() {
        let mut w = worker();
        let mut last_ids = Vec::new();
        for k in 0..10u64 {
            let t = k as f64 * 0.1;
            let mut d = vec![
                payload::Detection {
                    x_m: 10.0 * t,
                    y_m: 0.0,
                },
                payload::Detection {
                    x_m: 100.0 - 10.0 * t,
                    y_m: 50.0,
                },
            ];
            if k == 5 {
                d.push(payload::Detection {
                    x_m: f64::NAN,
                    y_m: 0.0,
                });
                d.push(payload::Detection { x_m: 2e6, y_m: 0.0 });
            }
            let taken = w.take(&scan(k, t), &d, 0).expect("accepted");
            let (h, entries) = w.step(&taken).unwrap();
            assert_eq!(h.seq, k);
            assert_eq!(h.refused_detections, if k == 5 { 2 } else { 0 });
            if k >= 4 {
                assert_eq!(entries.len(), 2, "scan {k}");
                let ids: Vec<u64> = entries.iter().map(|e| e.track_id).collect();
                if !last_ids.is_empty() {
                    assert_eq!(ids, last_ids);
                }
                last_ids = ids;
            }
            // A duplicate and a reordered copy: refused.
            assert!(w.take(&scan(k, t), &d, 0).is_none());
            if k > 0 {
                assert!(w.take(&scan(k - 1, t), &d, 0).is_none());
            }
        }
        let mut bad = scan(10, 1.0);
        bad.flags = 1 << 7;
        assert!(w.take(&bad, &[], 0).is_none());
        assert!(w.take(&scan(11, f64::NAN), &[], 0).is_none());
        assert!(w.take(&scan(1_000_000_000, 1.1), &[], 0).is_none());
        let c = &w.counters;
        assert_eq!((c.duplicate_seq, c.out_of_order_seq), (10, 9));
        assert_eq!(
            (c.unknown_flags, c.non_finite_time, c.implausible),
            (1, 1, 1)
        );
        assert_eq!((c.non_finite_detections, c.implausible_detections), (1, 1));
        assert_eq!(c.refused(), 22);
    }

    /// A jump confirmed by the next scan restarts the tracker; ids are not reused.
    #[test]
    fn a_confirmed_jump_restarts_with_fresh_ids() {
        let mut w = worker();
        let run = |w: &mut Worker, k0: u64, t0: f64| -> Vec<u64> {
            let mut ids = Vec::new();
            for k in 0..8u64 {
                let t = t0 + k as f64 * 0.1;
                let d = [payload::Detection {
                    x_m: 10.0 * t,
                    y_m: 0.0,
                }];
                if let Some(taken) = w.take(&scan(k0 + k, t), &d, 0) {
                    let (_, e) = w.step(&taken).unwrap();
                    ids.extend(e.iter().map(|e| e.track_id));
                }
            }
            ids
        };
        let first = run(&mut w, 0, 0.0);
        let second = run(&mut w, 10_000_000, 1000.0);
        assert!(!first.is_empty() && !second.is_empty());
        assert!(
            second.iter().all(|id| !first.contains(id)),
            "{first:?} {second:?}"
        );
        assert_eq!((w.counters.implausible, w.counters.restarts), (1, 1));
    }
}
