//! EKF on the kinematic-bicycle truth of `tests/common/mod.rs` (thresholds justified there).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::RadarHints;
use std::f64::consts::PI;

use estimator_core::ekf::{Ekf, EkfTuning};
use estimator_core::Estimator;
use estimator_lab::metrics::{nees, nees_band};
use vehicle::angle::wrap_pi_rad;
use vehicle::{KinematicBicycle, State};

mod common;
use common::*;

fn ekf(period_s: f64, sigma_m: f64) -> Ekf {
    Ekf::new(
        KinematicBicycle::paper(),
        EkfTuning::for_radar(RadarHints::new(period_s, sigma_m)),
    )
}

#[test]
fn ekf_smooths_and_tracks_the_three_manoeuvres() {
    check_accuracy(&|p, s| Box::new(ekf(p, s)), false);
}

#[test]
fn ekf_nees_is_consistent_on_its_own_process_model() {
    let (period_s, sigma_m, runs) = (0.1, 0.2, 30);
    let mut tuning = EkfTuning::for_radar(RadarHints::new(period_s, sigma_m));
    // Smaller jerk than urban so that 30 runs of 6 s never reverse.
    tuning.q_jerk = 0.1;
    let init = State::new(0.0, 0.0, 12.0, 0.5);
    let mut sum = 0.0;
    let mut count = 0usize;
    for run_index in 0..runs {
        let samples = simulate_random_walk(
            init,
            tuning.q_steer_rate,
            tuning.q_jerk,
            6.0,
            period_s,
            sigma_m,
            100 + run_index as u64,
        );
        let mut f = Ekf::new(KinematicBicycle::paper(), tuning);
        // Start from the truth with the (large) initial covariance; by 2 s the prior is forgotten.
        f.reset(&init, 0.0);
        for s in &samples {
            f.step_to(s.t_s, Some(s.meas));
            if s.t_s >= 2.0 {
                let e = [
                    f.augmented_state()[0] - s.truth.x_m,
                    f.augmented_state()[1] - s.truth.y_m,
                    f.augmented_state()[2] - s.truth.v_mps,
                    wrap_pi_rad(f.augmented_state()[3] - s.truth.psi_rad),
                ];
                sum += nees(&e, &f.state_covariance()).unwrap();
                count += 1;
            }
        }
    }
    let avg = sum / count as f64;
    let (lo, hi) = nees_band(4, runs, 0.99).unwrap();
    println!("EKF average NEES {avg:.3}, 99 % band [{lo:.3}, {hi:.3}]");
    assert!(
        avg > lo && avg < hi,
        "average NEES {avg} outside [{lo}, {hi}]"
    );
}

#[test]
fn ekf_gates_an_outlier_and_a_nan() {
    outlier_and_nan(&|p, s| Box::new(ekf(p, s)));
}

#[test]
fn ekf_coasts_through_a_dropout_and_reacquires() {
    dropout(&|p, s| Box::new(ekf(p, s)), false);
}

#[test]
fn ekf_converges_from_a_90_deg_heading_error() {
    initial_errors(&|p, s| Box::new(ekf(p, s)), false, PI / 2.0, 0.0);
}

#[test]
fn ekf_converges_from_180_deg_and_10_mps_errors() {
    initial_errors(&|p, s| Box::new(ekf(p, s)), false, PI, -8.0);
    initial_errors(&|p, s| Box::new(ekf(p, s)), false, -PI / 2.0, 10.0);
}

#[test]
fn ekf_reacquires_after_a_persistent_jump() {
    let n = EkfTuning::for_radar(RadarHints::new(0.1, 0.2))
        .acquisition
        .reacquire_after_gated;
    persistent_jump(&|p, s| Box::new(ekf(p, s)), n);
}

#[test]
fn ekf_converges_from_a_position_only_guess() {
    position_only_init(&|p, s| Box::new(ekf(p, s)), false);
}
