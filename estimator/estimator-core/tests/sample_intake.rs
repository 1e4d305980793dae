//! The tracker's intake of an untrusted radar stream: no sequence of seq, time and position can
//! make it panic, cost more than a bounded number of internal steps, or stop answering the
//! legitimate samples that follow a bad one.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::{Algo, EstimateStatus, Position, RadarHints};
use estimator_core::intake::{
    InitPolicy, IntakeError, Refusal, SampleIntake, DEFAULT_GATE_M, MAX_GAP_S, MAX_SEQ_JUMP,
};
use estimator_core::registry::{build, EstimatorConfig};
use proptest::prelude::*;
use vehicle::State;

const PERIOD_S: f64 = 0.01;

fn tracker(algo: Algo) -> SampleIntake {
    let cfg = EstimatorConfig {
        radar: RadarHints::new(PERIOD_S, 0.1),
        ..EstimatorConfig::default()
    };
    let policy = match algo {
        Algo::Ycoo | Algo::Luenberger => InitPolicy::Given(State::new(0.0, 0.0, 10.0, 0.0)),
        _ => InitPolicy::FromMeasurements { span_s: 0.1 },
    };
    let est = build(algo, &cfg).unwrap_or_else(|e| panic!("{algo}: {e}"));
    SampleIntake::new(est, policy).with_gate(Some(DEFAULT_GATE_M))
}

/// The legitimate stream: seq k at t = k T, a vehicle at 10 m/s along X.
fn legit(k: u64) -> (u64, f64, Option<Position>) {
    let t = k as f64 * PERIOD_S;
    (k, t, Some(Position::new(10.0 * t, 0.0)))
}

#[derive(Debug, Clone)]
enum Rogue {
    SeqJump(u64),
    SeqMax,
    TimeJump(f64),
    TimeHuge,
    TimeNan,
    Duplicate,
    Older,
    PositionHuge,
    PositionNan,
}

fn rogue(kind: &Rogue, k: u64) -> (u64, f64, Option<Position>) {
    let (seq, t, m) = legit(k);
    match kind {
        Rogue::SeqJump(j) => (seq.saturating_add(*j), t, m),
        Rogue::SeqMax => (u64::MAX, t, m),
        Rogue::TimeJump(dt) => (seq + 1, t + dt, m),
        Rogue::TimeHuge => (seq + 1, 1e308, m),
        Rogue::TimeNan => (seq + 1, f64::NAN, m),
        Rogue::Duplicate => (seq, t, m),
        Rogue::Older => (seq.saturating_sub(5), t - 0.05, m),
        Rogue::PositionHuge => (
            seq + 1,
            t + PERIOD_S * 0.5,
            Some(Position::new(1e300, -1e300)),
        ),
        // arrives just before the legitimate sample of the same seq: takes its place (a dropout)
        Rogue::PositionNan => (seq, t, Some(Position::new(f64::NAN, 0.0))),
    }
}

fn rogue_strategy() -> impl Strategy<Value = Rogue> {
    prop_oneof![
        (MAX_SEQ_JUMP + 1..u64::MAX / 2).prop_map(Rogue::SeqJump),
        Just(Rogue::SeqMax),
        (MAX_GAP_S + 0.001..1e12f64).prop_map(Rogue::TimeJump),
        Just(Rogue::TimeHuge),
        Just(Rogue::TimeNan),
        Just(Rogue::Duplicate),
        Just(Rogue::Older),
        Just(Rogue::PositionHuge),
        Just(Rogue::PositionNan),
    ]
}

#[test]
fn one_implausible_sample_is_refused_and_the_stream_goes_on() {
    for algo in [
        Algo::Ekf,
        Algo::Imm,
        Algo::YcooRobust,
        Algo::Luenberger,
        Algo::Ycoo,
    ] {
        for kind in [
            Rogue::SeqJump(1_000_000_000_000),
            Rogue::SeqMax,
            Rogue::TimeJump(1e6),
            Rogue::TimeHuge,
            Rogue::PositionHuge,
        ] {
            let mut t = tracker(algo);
            for k in 0..100 {
                let (seq, ts, m) = legit(k);
                assert!(t.on_radar(seq, ts, m).is_ok(), "{algo} {kind:?} k={k}");
            }
            let (seq, ts, m) = rogue(&kind, 100);
            let refused = t.on_radar(seq, ts, m).err().map(|e| e.refusal());
            let expected = match kind {
                Rogue::PositionHuge => Refusal::ImplausiblePosition,
                _ => Refusal::Implausible,
            };
            assert_eq!(refused, Some(expected), "{algo} {kind:?}");
            for k in 100..300 {
                let (seq, ts, m) = legit(k);
                let e = t
                    .on_radar(seq, ts, m)
                    .unwrap_or_else(|e| panic!("{algo} {kind:?}: legit seq {seq} refused: {e}"));
                assert!(!e.status.has(EstimateStatus::REACQUIRED), "{algo} {kind:?}");
                assert!(!e.status.has(EstimateStatus::DIVERGED), "{algo} {kind:?}");
            }
        }
    }
}

#[test]
fn a_stream_that_really_moved_on_is_followed_after_one_confirming_sample() {
    let mut t = tracker(Algo::Ekf);
    for k in 0..100 {
        let (seq, ts, m) = legit(k);
        assert!(t.on_radar(seq, ts, m).is_ok());
    }
    // the emulator restarts 1000 s later, far ahead in seq
    let base = 10_000_000u64;
    let first = t.on_radar(base, 1000.0, Some(Position::new(0.0, 0.0)));
    assert!(matches!(first, Err(IntakeError::Implausible { .. })));
    let mut reacquired = false;
    for k in 1..100u64 {
        let ts = 1000.0 + k as f64 * PERIOD_S;
        let e = t
            .on_radar(base + k, ts, Some(Position::new(10.0 * (ts - 1000.0), 0.0)))
            .unwrap_or_else(|e| panic!("seq {} refused: {e}", base + k));
        reacquired |= e.status.has(EstimateStatus::REACQUIRED);
    }
    assert!(reacquired, "the tracker never re-acquired after the move");
}

#[test]
fn a_long_gap_in_a_file_re_acquires_instead_of_integrating_it() {
    for algo in [Algo::Luenberger, Algo::YcooRobust, Algo::Ekf] {
        let mut t = tracker(algo);
        for k in 0..50 {
            let (_, ts, m) = legit(k);
            assert!(t.on_sample(ts, m).is_ok());
        }
        // 1e6 s later: integrating it at 1e-4 s would be 1e10 steps
        let mut reacquired = false;
        for k in 0..50 {
            let ts = 1e6 + k as f64 * PERIOD_S;
            let e = t.on_sample(ts, Some(Position::new(3.0 * k as f64 * PERIOD_S, 5.0)));
            let e = e.unwrap_or_else(|e| panic!("{algo}: {e}"));
            reacquired |= e.status.has(EstimateStatus::REACQUIRED);
        }
        assert!(reacquired, "{algo}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Rogue samples sprinkled into a legitimate stream: never a panic, every legitimate sample
    /// after the first is answered, and no sample takes long (bounded internal steps: this test
    /// would hang on an unbounded gap).
    #[test]
    fn legitimate_samples_are_always_answered(
        algo in prop_oneof![Just(Algo::Ekf), Just(Algo::Imm), Just(Algo::YcooRobust), Just(Algo::Luenberger)],
        rogues in proptest::collection::vec((5u64..200, rogue_strategy()), 0..6),
    ) {
        let mut t = tracker(algo);
        let mut answered = 0u64;
        for k in 0..200u64 {
            for (at, kind) in &rogues {
                if *at == k {
                    let (seq, ts, m) = rogue(kind, k);
                    let _ = t.on_radar(seq, ts, m);
                }
            }
            let (seq, ts, m) = legit(k);
            match t.on_radar(seq, ts, m) {
                Ok(e) => {
                    answered += 1;
                    prop_assert!(!e.status.has(EstimateStatus::DIVERGED), "{algo} diverged at seq {seq}");
                }
                // a rogue sample with this very seq (a "duplicate" that came first) may take it
                Err(IntakeError::DuplicateSeq { .. }) | Err(IntakeError::OutOfOrderSeq { .. }) => {}
                Err(e) => prop_assert!(false, "{algo}: legit seq {seq} refused: {e}"),
            }
        }
        prop_assert!(answered >= 200 - rogues.len() as u64);
    }
}
