//! Per-estimator bookkeeping: which seqs arrived (duplicates, out-of-order, missing), latency,
//! deadline and compute histograms, and the estimation error against truth paired by seq. The
//! seqs answered are a [`SeqSet`] of ranges (memory by fragmentation, not by seq value).

use shared_types::payload::{decode_name, Estimate, TruthSample, STATUS_DIVERGED};
use vehicle::{State, StateError};

use crate::seqset::{Insert, SeqSet};
use crate::stats::{ErrorAcc, NsHistogram};

/// One estimate paired with the truth of the same seq (a row of samples.csv).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedRow {
    pub seq: u64,
    pub t_sim_s: f64,
    pub status: u32,
    pub truth: TruthSample,
    pub x_m: f64,
    pub y_m: f64,
    pub v_mps: f64,
    pub psi_rad: f64,
    pub err_pos_m: f64,
    pub err_v_mps: f64,
    pub err_psi_deg: f64,
    pub latency_publish_us: f64,
    pub latency_receipt_us: f64,
    pub compute_ns: u64,
}

impl PairedRow {
    /// The row of `e` against `truth` with the error `err` between them.
    fn new(e: &Estimate, truth: TruthSample, err: &StateError, recv_ns: u64) -> Self {
        let since_radar_us = |ns: u64| ns.saturating_sub(e.radar_publish_ns) as f64 / 1e3;
        PairedRow {
            seq: e.seq,
            t_sim_s: e.t_sim_s,
            status: e.status,
            truth,
            x_m: e.x_m,
            y_m: e.y_m,
            v_mps: e.v_mps,
            psi_rad: e.psi_rad,
            err_pos_m: err.pos_m,
            err_v_mps: err.v_mps,
            err_psi_deg: err.psi_deg,
            latency_publish_us: since_radar_us(e.publish_ns),
            latency_receipt_us: since_radar_us(recv_ns),
            compute_ns: e.compute_ns,
        }
    }
}

/// The position, speed and heading of an estimate or a truth sample.
fn state(x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64) -> State {
    State::new(x_m, y_m, v_mps, psi_rad)
}

/// The samples.csv row of an estimate whose truth never arrived (truth and errors NaN).
pub fn unpaired_row(e: &Estimate, recv_ns: u64) -> PairedRow {
    let nan = f64::NAN;
    let truth = TruthSample {
        seq: e.seq,
        t_sim_s: e.t_sim_s,
        x_m: nan,
        y_m: nan,
        v_mps: nan,
        psi_rad: nan,
        delta_f_rad: nan,
        accel_mps2: nan,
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
    pub name: String,
    pub algo_code: u32,
    pub pid: u32,
    pub seen: SeqSet,
    pub duplicates: u64,
    pub out_of_order: u64,
    /// Received by the monitor later than the deadline after the radar publish.
    pub late: u64,
    /// Published later than the deadline after the radar publish.
    pub deadline_misses: u64,
    pub diverged: u64,
    pub first_seq: Option<u64>,
    pub max_seq: Option<u64>,
    pub last_recv_ns: u64,
    /// Radar publish -> estimate publish.
    pub publish_latency: NsHistogram,
    /// Radar publish -> monitor receipt.
    pub receipt_latency: NsHistogram,
    /// Radar publish -> estimator receive.
    pub wake_latency: NsHistogram,
    pub compute: NsHistogram,
    pub paired: u64,
    /// Paired estimates with a NaN or infinite error (their statistics are then undefined).
    pub non_finite_errors: u64,
    /// Estimates dropped while waiting for a truth that never came.
    pub unpaired_dropped: u64,
    pub err_x: ErrorAcc,
    pub err_y: ErrorAcc,
    pub err_pos: ErrorAcc,
    pub err_v: ErrorAcc,
    pub err_psi_deg: ErrorAcc,
}

/// What happened to one incoming estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// First time this seq was seen from this estimator.
    New,
    Duplicate,
    /// Not booked: the seq would have fragmented the estimator's seq set beyond its cap.
    Refused,
}

impl EstimatorTrack {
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
        let publish = e.publish_ns.saturating_sub(e.radar_publish_ns);
        let receipt = recv_ns.saturating_sub(e.radar_publish_ns);
        self.publish_latency.record(publish);
        self.receipt_latency.record(receipt);
        self.wake_latency
            .record(e.receive_ns.saturating_sub(e.radar_publish_ns));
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
        let err = StateError::between(
            &state(e.x_m, e.y_m, e.v_mps, e.psi_rad),
            &state(truth.x_m, truth.y_m, truth.v_mps, truth.psi_rad),
        );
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
    use shared_types::payload::{encode_name, ALGO_LUENBERGER, STATUS_MEASUREMENT_USED};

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
            radar_publish_ns: 1_000_000 * seq,
            receive_ns: 1_000_000 * seq + 20_000,
            publish_ns: 1_000_000 * seq + 50_000,
            compute_ns: 2_000,
            x_m: t.x_m,
            y_m: t.y_m,
            v_mps: t.v_mps,
            psi_rad: t.psi_rad,
            delta_f_rad: t.delta_f_rad,
            accel_mps2: t.accel_mps2,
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
            x_m,
            y_m: 0.0,
            v_mps: 10.0,
            psi_rad,
            delta_f_rad: 0.0,
            accel_mps2: 0.0,
        }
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
            e.y_m = -0.21 * f + 0.03;
            e.v_mps = 10.0 + 0.001 * f;
            let mut t = truth(i, 0.37 * f, (0.0131 * f).cos() * 3.0);
            t.y_m = -0.21 * f;
            let mut track = EstimatorTrack::new(&e);
            let row = track.pair(&e, &t, 0);
            let want = StateError::between(
                &State::new(e.x_m, e.y_m, e.v_mps, e.psi_rad),
                &State::new(t.x_m, t.y_m, t.v_mps, t.psi_rad),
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
        use shared_types::payload::{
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
        use shared_types::payload::*;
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
