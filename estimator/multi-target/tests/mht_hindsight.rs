//! The multi-hypothesis association's hindsight: pairs of cars whose lanes merge and part
//! again at a shallow angle, where one scan's detections cannot tell them apart and the next
//! scan's can. Over many such encounters the MHT revises some of its decisions, and keeps at
//! least as many tracks on their cars as the global nearest neighbour, which decides at once.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use multi_target::adapter::{build_tracker, TrackerChoice};
use multi_target::{Association, Detection, GospaParams, IdentityMetrics, RadarModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const PERIOD_S: f64 = 0.1;
const SIGMA_M: f64 = 0.5;
const P_DETECT: f64 = 0.9;
const SPEED_MPS: f64 = 15.0;
/// Half the angle between the two cars' paths.
const HALF_ANGLE_RAD: f64 = 0.06;

/// One encounter: (id switches, MHT decisions revised).
fn encounter(association: Association, seed: u64) -> (u64, usize) {
    let radar = RadarModel {
        period_s: PERIOD_S,
        meas_sigma_m: SIGMA_M,
        p_detect: P_DETECT,
        clutter_per_scan: 2.0,
    };
    let choice = TrackerChoice {
        association,
        ..TrackerChoice::default()
    };
    let mut tracker = build_tracker(&choice, &radar, 1).expect("the tracker");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, SIGMA_M).expect("sigma > 0");
    let mut metrics = IdentityMetrics::new(GospaParams::default());
    let mut revised = 0;
    // The cars meet at x = 0 at t = 6 s; they are 2 x 90 m x 0.06 = 10.8 m apart at the ends.
    for n in 0..=120 {
        let t_s = n as f64 * PERIOD_S;
        let x = SPEED_MPS * (t_s - 6.0);
        let truth: Vec<(u64, [f64; 2])> = [1.0, -1.0]
            .iter()
            .enumerate()
            .map(|(k, side)| (k as u64, [x, side * x * HALF_ANGLE_RAD.tan()]))
            .collect();
        let mut dets = Vec::new();
        for (_, p) in &truth {
            if rng.random_bool(P_DETECT) {
                dets.push(Detection::new(
                    p[0] + noise.sample(&mut rng),
                    p[1] + noise.sample(&mut rng),
                ));
            }
        }
        for _ in 0..rng.random_range(0..=4) {
            dets.push(Detection::new(
                rng.random_range(-100.0..100.0),
                rng.random_range(-10.0..10.0),
            ));
        }
        tracker.step(t_s, &dets).expect("a valid scan");
        revised += tracker.stats().n_mht_revised;
        let tracks: Vec<(u64, [f64; 2])> = tracker
            .confirmed()
            .map(|r| (r.id, [r.state.x_m, r.state.y_m]))
            .collect();
        metrics.add_scan(&truth, &tracks);
    }
    (metrics.id_switches, revised)
}

#[test]
fn hindsight_revises_decisions_and_swaps_no_more_than_gnn() {
    let (mut gnn_switches, mut jpda_switches, mut mht_switches, mut mht_revised) = (0, 0, 0, 0);
    for seed in 0..60 {
        gnn_switches += encounter(Association::Gnn, seed).0;
        jpda_switches += encounter(Association::Jpda, seed).0;
        let (s, r) = encounter(Association::Mht, seed);
        mht_switches += s;
        mht_revised += r;
    }
    let pmbm_switches: u64 = (0..60)
        .map(|seed| encounter(Association::Pmbm, seed).0)
        .sum();
    eprintln!("id switches over 60 encounters: gnn {gnn_switches}, jpda {jpda_switches}, mht {mht_switches} ({mht_revised} decisions revised), pmbm {pmbm_switches}");
    assert!(mht_revised > 0, "the MHT revised no decision");
    assert!(
        mht_switches <= gnn_switches,
        "mht swapped {mht_switches} times, gnn {gnn_switches}"
    );
}
