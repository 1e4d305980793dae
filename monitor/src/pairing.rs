//! Per-estimator bookkeeping: which seqs arrived (duplicates, out-of-order, missing), latency,
//! deadline and compute histograms, and the estimation error against truth paired by seq. The
//! seqs answered are a [`SeqSet`] of ranges (memory by fragmentation, not by seq value).

use vehicle::{State, StateError};
use wire::payload::{decode_name, Estimate, TruthSample, VehicleState, STATUS_DIVERGED};

use crate::seqset::{Insert, SeqSet};
use crate::stats::{ErrorAcc, NsHistogram};

/// One estimate paired with the truth of the same seq (a row of samples.csv).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedRow {
    /// The radar seq answered.
    pub seq: u64,
    /// Simulated time of the estimate, s.
    pub t_sim_s: f64,
    /// The estimate's `STATUS_*` bits.
    pub status: u32,
    /// The truth of the same seq.
    pub truth: TruthSample,
    /// The estimated state.
    pub state: VehicleState,
    /// Position error, m.
    pub err_pos_m: f64,
    /// Speed error, m/s.
    pub err_v_mps: f64,
    /// Heading error, deg.
    pub err_psi_deg: f64,
    /// Radar publish -> estimate publish, us.
    pub latency_publish_us: f64,
    /// Radar publish -> monitor receipt, us.
    pub latency_receipt_us: f64,
    /// The estimator's thread CPU time for the sample, ns.
    pub compute_ns: u64,
}

impl PairedRow {
    /// The row of `e` against `truth` with the error `err` between them.
    fn new(e: &Estimate, truth: TruthSample, err: &StateError, recv_ns: u64) -> Self {
        let since_radar_us = |ns: u64| e.times.since_radar_ns(ns) as f64 / 1e3;
        PairedRow {
            seq: e.seq,
            t_sim_s: e.t_sim_s,
            status: e.status,
            truth,
            state: e.state,
            err_pos_m: err.pos_m,
            err_v_mps: err.v_mps,
            err_psi_deg: err.psi_deg,
            latency_publish_us: since_radar_us(e.times.publish_ns),
            latency_receipt_us: since_radar_us(recv_ns),
            compute_ns: e.compute_ns,
        }
    }
}

/// The position, speed and heading of a wire state (an estimate's or a truth's), as the error
/// formula takes them.
pub fn kinematic(s: &VehicleState) -> State {
    State::new(s.x_m, s.y_m, s.v_mps, s.psi_rad)
}

/// The samples.csv row of an estimate whose truth never arrived (truth and errors NaN).
pub fn unpaired_row(e: &Estimate, recv_ns: u64) -> PairedRow {
    let nan = f64::NAN;
    let truth = TruthSample {
        seq: e.seq,
        t_sim_s: e.t_sim_s,
        state: VehicleState {
            x_m: nan,
            y_m: nan,
            v_mps: nan,
            psi_rad: nan,
            delta_f_rad: nan,
            accel_mps2: nan,
        },
    };
    let err = StateError {
        dx_m: nan,
        dy_m: nan,
        pos_m: nan,
        psi_deg: nan,
        v_mps: nan,
    };
    PairedRow::new(e, truth, &err, recv_ns)
}

/// Everything the monitor knows about one estimator (by its wire name).
#[derive(Debug, Clone)]
pub struct EstimatorTrack {
    /// The estimator's wire name.
    pub name: String,
    /// Its algorithm's wire code.
    pub algo_code: u32,
    /// Its process id (the last estimate's).
    pub pid: u32,
    /// The seqs it answered.
    pub seen: SeqSet,
    /// Estimates of a seq already answered.
    pub duplicates: u64,
    /// Estimates that arrived after one with a higher seq.
    pub out_of_order: u64,
    /// Received by the monitor later than the deadline after the radar publish.
    pub late: u64,
    /// Published later than the deadline after the radar publish.
    pub deadline_misses: u64,
    /// Estimates flagged as diverged.
    pub diverged: u64,
    /// First seq answered.
    pub first_seq: Option<u64>,
    /// Highest seq answered.
    pub max_seq: Option<u64>,
    /// When the monitor took its last estimate, ns CLOCK_MONOTONIC.
    pub last_recv_ns: u64,
    /// Some estimate came from another host than its radar sample: the latencies are measured
    /// through CLOCK_REALTIME ([`AnswerTimes::since_radar_ns`](wire::payload::AnswerTimes::since_radar_ns)).
    pub cross_host: bool,
    /// Radar publish -> estimate publish.
    pub publish_latency: NsHistogram,
    /// Radar publish -> monitor receipt.
    pub receipt_latency: NsHistogram,
    /// Radar publish -> estimator receive.
    pub wake_latency: NsHistogram,
    /// Thread CPU time per sample, as the estimator reports it.
    pub compute: NsHistogram,
    /// Estimates paired with their truth.
    pub paired: u64,
    /// Paired estimates with a NaN or infinite error (their statistics are then undefined).
    pub non_finite_errors: u64,
    /// Estimates dropped while waiting for a truth that never came.
    pub unpaired_dropped: u64,
    /// Error along X, m.
    pub err_x: ErrorAcc,
    /// Error along Y, m.
    pub err_y: ErrorAcc,
    /// Position error, m.
    pub err_pos: ErrorAcc,
    /// Speed error, m/s.
    pub err_v: ErrorAcc,
    /// Heading error, deg.
    pub err_psi_deg: ErrorAcc,
}

/// What happened to one incoming estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// First time this seq was seen from this estimator.
    New,
    /// A seq already seen from this estimator.
    Duplicate,
    /// Not booked: the seq would have fragmented the estimator's seq set beyond its cap.
    Refused,
}

impl EstimatorTrack {
    /// The account of the estimator that published `e`, with nothing booked yet.
    pub fn new(e: &Estimate) -> Self {
        Self {
            name: decode_name(&e.name),
            algo_code: e.algo,
            pid: e.pid,
            seen: SeqSet::default(),
            duplicates: 0,
            out_of_order: 0,
            late: 0,
            deadline_misses: 0,
            diverged: 0,
            first_seq: None,
            max_seq: None,
            last_recv_ns: 0,
            cross_host: false,
            publish_latency: NsHistogram::new(),
            receipt_latency: NsHistogram::new(),
            wake_latency: NsHistogram::new(),
            compute: NsHistogram::new(),
            paired: 0,
            non_finite_errors: 0,
            unpaired_dropped: 0,
            err_x: ErrorAcc::default(),
            err_y: ErrorAcc::default(),
            err_pos: ErrorAcc::default(),
            err_v: ErrorAcc::default(),
            err_psi_deg: ErrorAcc::default(),
        }
    }

    /// Books an incoming estimate (timing and seq accounting; the error comes with [`Self::pair`]).
    pub fn arrive(&mut self, e: &Estimate, recv_ns: u64, deadline_ns: u64) -> Arrival {
        self.pid = e.pid;
        self.algo_code = e.algo;
        self.last_recv_ns = recv_ns;
        match self.seen.insert(e.seq) {
            Insert::New => {}
            Insert::Present => {
                self.duplicates += 1;
                return Arrival::Duplicate;
            }
            Insert::Full => return Arrival::Refused,
        }
        if self.max_seq.is_some_and(|m| e.seq < m) {
            self.out_of_order += 1;
        }
        self.first_seq = Some(self.first_seq.map_or(e.seq, |f| f.min(e.seq)));
        self.max_seq = Some(self.max_seq.map_or(e.seq, |m| m.max(e.seq)));
        self.cross_host |= e.times.cross_host();
        let publish = e.times.since_radar_ns(e.times.publish_ns);
        let receipt = e.times.since_radar_ns(recv_ns);
        self.publish_latency.record(publish);
        self.receipt_latency.record(receipt);
        self.wake_latency
            .record(e.times.since_radar_ns(e.times.receive_ns));
        self.compute.record(e.compute_ns);
        if publish > deadline_ns {
            self.deadline_misses += 1;
        }
        if receipt > deadline_ns {
            self.late += 1;
        }
        if e.status & STATUS_DIVERGED != 0 {
            self.diverged += 1;
        }
        Arrival::New
    }

    /// Adds the error of `e` against `truth` (same seq; [`StateError::between`], the formula
    /// the lab uses too) and returns the samples.csv row.
    pub fn pair(&mut self, e: &Estimate, truth: &TruthSample, recv_ns: u64) -> PairedRow {
        let err = StateError::between(&kinematic(&e.state), &kinematic(&truth.state));
        self.err_x.add(err.dx_m);
        self.err_y.add(err.dy_m);
        self.err_pos.add(err.pos_m);
        self.err_v.add(err.v_mps);
        self.err_psi_deg.add(err.psi_deg);
        let parts = [err.dx_m, err.dy_m, err.pos_m, err.v_mps, err.psi_deg];
        if !parts.iter().all(|p| p.is_finite()) {
            self.non_finite_errors += 1;
        }
        self.paired += 1;
        PairedRow::new(e, *truth, &err, recv_ns)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use wire::payload::{encode_name, ALGO_LUENBERGER, STATUS_MEASUREMENT_USED};

    /// An estimate of `name` equal to [`truth`]`(seq, x_m, psi_rad)`, published 50 us after the
    /// radar sample.
    pub fn estimate(name: &str, seq: u64, x_m: f64, psi_rad: f64) -> Estimate {
        let t = truth(seq, x_m, psi_rad);
        Estimate {
            seq,
            name: encode_name(name).unwrap(),
            algo: ALGO_LUENBERGER,
            status: STATUS_MEASUREMENT_USED,
            t_sim_s: t.t_sim_s,
            times: wire::payload::AnswerTimes {
                radar_publish_ns: 1_000_000 * seq,
                radar_publish_realtime_ns: 0,
                radar_host_id: 0,
                receive_ns: 1_000_000 * seq + 20_000,
                publish_ns: 1_000_000 * seq + 50_000,
                publish_realtime_ns: 0,
                host_id: 0,
            },
            compute_ns: 2_000,
            state: t.state,
            weights: [0.0; 3],
            variance: [f64::NAN; 4],
            pid: 77,
            _pad: 0,
        }
    }

    pub fn truth(seq: u64, x_m: f64, psi_rad: f64) -> TruthSample {
        TruthSample {
            seq,
            t_sim_s: seq as f64 * 1e-3,
            state: VehicleState {
                x_m,
                v_mps: 10.0,
                psi_rad,
                ..VehicleState::default()
            },
        }
    }

    /// Across hosts the monotonic clocks are unrelated (here 1e12 ns apart): the latency comes
    /// from CLOCK_REALTIME, and on one host (or with a host id unknown) from CLOCK_MONOTONIC.
    #[test]
    fn latency_across_hosts_uses_the_realtime_clock() {
        let mut e = estimate("a", 3, 0.0, 0.0);
        assert!(!e.times.cross_host());
        assert_eq!(e.times.since_radar_ns(e.times.publish_ns), 50_000);
        e.times.radar_host_id = 1;
        e.times.host_id = 1;
        e.times.publish_ns += 1_000_000_000_000;
        e.times.receive_ns += 1_000_000_000_000;
        assert_eq!(
            e.times.since_radar_ns(e.times.publish_ns),
            1_000_000_050_000
        );
        e.times.host_id = 2;
        e.times.radar_publish_realtime_ns = 1_700_000_000_000_000_000;
        e.times.publish_realtime_ns = e.times.radar_publish_realtime_ns + 180_000;
        assert!(e.times.cross_host());
        assert_eq!(e.times.since_radar_ns(e.times.publish_ns), 180_000);
        assert_eq!(e.times.since_radar_ns(e.times.receive_ns), 150_000);
        // A receipt on the tracking host 20 us after the publish.
        assert_eq!(e.times.since_radar_ns(e.times.publish_ns + 20_000), 200_000);
        // Clocks so far apart that the estimate seems older than the radar sample: 0, not a wrap.
        e.times.publish_realtime_ns = e.times.radar_publish_realtime_ns - 5;
        assert_eq!(e.times.since_radar_ns(e.times.publish_ns), 0);
        let mut t = EstimatorTrack::new(&e);
        t.arrive(&e, e.times.publish_ns, 1_000_000);
        assert!(t.cross_host);
    }

    #[test]
    fn duplicates_out_of_order_and_deadline_are_counted() {
        let e0 = estimate("a", 0, 0.0, 0.0);
        let mut t = EstimatorTrack::new(&e0);
        assert_eq!(t.name, "a");
        assert_eq!(
            t.arrive(&estimate("a", 2, 0.0, 0.0), 2_060_000, 40_000),
            Arrival::New
        );
        assert_eq!(
            t.arrive(&estimate("a", 1, 0.0, 0.0), 1_070_000, 60_000),
            Arrival::New
        );
        assert_eq!(
            t.arrive(&estimate("a", 1, 0.0, 0.0), 1_070_000, 60_000),
            Arrival::Duplicate
        );
        assert_eq!(t.duplicates, 1);
        assert_eq!(t.out_of_order, 1);
        // Publish latency is 50 us: a miss against 40 us, not against 60 us.
        assert_eq!(t.deadline_misses, 1);
        // Receipt latency 60 us and 70 us: late against 40 and 60 us.
        assert_eq!(t.late, 2);
        assert_eq!(t.seen.missing_in(0, 2), 1);
        assert_eq!((t.first_seq, t.max_seq), (Some(1), Some(2)));
    }

    #[test]
    fn heading_error_is_wrapped() {
        let e = estimate("a", 3, 1.0, std::f64::consts::PI - 0.01);
        let mut t = EstimatorTrack::new(&e);
        t.arrive(&e, 3_100_000, 1_000_000);
        let row = t.pair(&e, &truth(3, 0.0, -std::f64::consts::PI + 0.01), 3_100_000);
        assert!(
            (row.err_psi_deg + 0.02f64.to_degrees()).abs() < 1e-9,
            "{row:?}"
        );
        assert!((row.err_pos_m - 1.0).abs() < 1e-12);
        assert!((row.latency_publish_us - 50.0).abs() < 1e-9);
        assert!((row.latency_receipt_us - 100.0).abs() < 1e-9);
        assert_eq!(t.paired, 1);
    }

    /// The monitor's errors are the lab's: [`StateError::between`], bit for bit.
    #[test]
    fn errors_are_the_one_state_error_formula() {
        for i in 0..2000u64 {
            let f = i as f64;
            let mut e = estimate("a", i, 0.37 * f + 0.1, (0.013 * f).sin() * 3.1);
            e.state.y_m = -0.21 * f + 0.03;
            e.state.v_mps = 10.0 + 0.001 * f;
            let mut t = truth(i, 0.37 * f, (0.0131 * f).cos() * 3.0);
            t.state.y_m = -0.21 * f;
            let mut track = EstimatorTrack::new(&e);
            let row = track.pair(&e, &t, 0);
            let want = StateError::between(
                &State::new(e.state.x_m, e.state.y_m, e.state.v_mps, e.state.psi_rad),
                &State::new(t.state.x_m, t.state.y_m, t.state.v_mps, t.state.psi_rad),
            );
            let bits = |a: f64, b: f64| a.to_bits() == b.to_bits();
            assert!(
                bits(row.err_pos_m, want.pos_m)
                    && bits(row.err_psi_deg, want.psi_deg)
                    && bits(row.err_v_mps, want.v_mps),
                "seq {i}: {row:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn only_the_diverged_bit_counts_as_diverged() {
        use wire::payload::{
            STATUS_ACQUIRING, STATUS_COASTING, STATUS_DIVERGED, STATUS_GATED, STATUS_REACQUIRED,
        };
        let mut e = estimate("a", 0, 0.0, 0.0);
        let mut t = EstimatorTrack::new(&e);
        for (seq, status) in [
            STATUS_COASTING | STATUS_GATED,
            STATUS_REACQUIRED | STATUS_ACQUIRING,
            STATUS_DIVERGED | STATUS_COASTING,
        ]
        .into_iter()
        .enumerate()
        {
            e.seq = seq as u64;
            e.status = status;
            t.arrive(&e, 0, u64::MAX);
        }
        assert_eq!(t.diverged, 1);
    }

    /// The wire's status bits are the estimators' own, and its algorithm codes name every
    /// algorithm.
    #[test]
    fn wire_constants_match_the_estimators() {
        use estimator_core::{Algo, EstimateStatus};
        use wire::payload::*;
        assert_eq!(
            [
                STATUS_MEASUREMENT_USED,
                STATUS_COASTING,
                STATUS_DIVERGED,
                STATUS_GATED,
                STATUS_REACQUIRED,
                STATUS_ACQUIRING
            ],
            [
                EstimateStatus::MEASUREMENT_USED,
                EstimateStatus::COASTING,
                EstimateStatus::DIVERGED,
                EstimateStatus::GATED,
                EstimateStatus::REACQUIRED,
                EstimateStatus::ACQUIRING
            ]
        );
        // Every algorithm has a wire code that names it (the estimators know only names).
        let wire = [
            ALGO_YCOO,
            ALGO_YCOO_ROBUST,
            ALGO_LUENBERGER,
            ALGO_EKF,
            ALGO_IMM,
        ];
        let named: Vec<&str> = wire.iter().map(|&c| algo_name(c)).collect();
        assert_eq!(named, Algo::ALL.map(Algo::name).to_vec());
        assert_eq!(algo_name(ALGO_OTHER), "other");
    }
}
