//! A queue of stopped cars, seen with misses and clutter, tracked by the default tracker: eight
//! cars in one lane brake into a queue seven metres apart, stand for 10-20 s, and drive off
//! one after another. Standing cars a pitch apart are the hardest case for identity (their
//! gates touch, their velocities are zero, nothing tells them apart but position), so no track
//! may swap from one car to another, none may be lost and restarted, and every car must be
//! tracked while it stands. Every association but GNN is held to this.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use multi_target::adapter::{build_tracker, TrackerChoice};
use multi_target::{Association, Detection, GospaParams, IdentityMetrics, RadarModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};

const CARS: usize = 8;
const PITCH_M: f64 = 7.0;
const CRUISE_MPS: f64 = 12.0;
const BRAKE_MPS2: f64 = 2.5;
const START_MPS2: f64 = 2.0;
const PERIOD_S: f64 = 0.1;
const DURATION_S: f64 = 50.0;
const FOV: [f64; 4] = [-300.0, 100.0, -10.0, 10.0];
const SIGMA_M: f64 = 0.5;
const P_DETECT: f64 = 0.85;
const CLUTTER_PER_SCAN: f64 = 10.0;

/// Car `k`'s position along the lane at `t_s`: cruise, brake to a stand at its place in the
/// queue at `8 + 2k` s, stand until `30 + 1.5k` s, accelerate back to cruise.
fn car_x_m(k: usize, t_s: f64) -> f64 {
    let x_stop = -PITCH_M * k as f64;
    let t_stand = 8.0 + 2.0 * k as f64;
    let t_brake = t_stand - CRUISE_MPS / BRAKE_MPS2;
    let t_go = 30.0 + 1.5 * k as f64;
    let t_cruise = t_go + CRUISE_MPS / START_MPS2;
    if t_s < t_brake {
        x_stop - CRUISE_MPS * CRUISE_MPS / (2.0 * BRAKE_MPS2) - CRUISE_MPS * (t_brake - t_s)
    } else if t_s < t_stand {
        let left = t_stand - t_s;
        x_stop - 0.5 * BRAKE_MPS2 * left * left
    } else if t_s < t_go {
        x_stop
    } else if t_s < t_cruise {
        let on = t_s - t_go;
        x_stop + 0.5 * START_MPS2 * on * on
    } else {
        x_stop + CRUISE_MPS * CRUISE_MPS / (2.0 * START_MPS2) + CRUISE_MPS * (t_s - t_cruise)
    }
}

fn in_view(x: f64, y: f64) -> bool {
    (FOV[0]..=FOV[1]).contains(&x) && (FOV[2]..=FOV[3]).contains(&y)
}

#[test]
fn standing_cars_keep_their_tracks_through_misses_and_clutter() {
    queue_keeps_its_tracks(TrackerChoice::default());
}

#[test]
fn with_the_pmbm_filter_standing_cars_keep_their_tracks_too() {
    queue_keeps_its_tracks(TrackerChoice {
        association: Association::Pmbm,
        ..TrackerChoice::default()
    });
}

#[test]
fn with_multiple_hypotheses_standing_cars_keep_their_tracks_too() {
    queue_keeps_its_tracks(TrackerChoice {
        association: Association::Mht,
        ..TrackerChoice::default()
    });
}

fn queue_keeps_its_tracks(choice: TrackerChoice) {
    let radar = RadarModel {
        period_s: PERIOD_S,
        meas_sigma_m: SIGMA_M,
        p_detect: P_DETECT,
        clutter_per_scan: CLUTTER_PER_SCAN,
    };
    let mut tracker = build_tracker(&choice, &radar, 1).expect("the tracker");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, SIGMA_M).expect("sigma > 0");
    let clutter = Poisson::new(CLUTTER_PER_SCAN).expect("rate > 0");
    let mut metrics = IdentityMetrics::new(GospaParams::default());
    let (mut standing_rows, mut standing_tracked) = (0, 0);
    for n in 0..=(DURATION_S / PERIOD_S) as usize {
        let t_s = n as f64 * PERIOD_S;
        let truth: Vec<(u64, [f64; 2])> = (0..CARS)
            .map(|k| (k as u64, [car_x_m(k, t_s), 0.0]))
            .filter(|(_, p)| in_view(p[0], p[1]))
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
        for _ in 0..clutter.sample(&mut rng) as usize {
            dets.push(Detection::new(
                rng.random_range(FOV[0]..FOV[1]),
                rng.random_range(FOV[2]..FOV[3]),
            ));
        }
        tracker.step(t_s, &dets).expect("a valid scan");
        let tracks: Vec<(u64, [f64; 2])> = tracker
            .confirmed()
            .map(|r| (r.id, [r.state.x_m, r.state.y_m]))
            .collect();
        let scan = metrics.add_scan(&truth, &tracks);
        // Every car standing in the queue (all of them between 22 and 30 s) is tracked.
        if (22.0..30.0).contains(&t_s) {
            standing_rows += truth.len();
            standing_tracked += scan.gospa.pairs.len();
        }
    }
    assert_eq!(metrics.id_switches, 0, "no track moves to another car");
    assert_eq!(
        metrics.fragmentations, 0,
        "no car's track is lost and restarted"
    );
    assert_eq!(
        standing_rows,
        CARS * 80,
        "all eight cars stand in view for 8 s"
    );
    assert_eq!(
        standing_tracked, standing_rows,
        "every standing car is tracked at every scan"
    );
}
