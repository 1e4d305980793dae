//! IMM (CV + CT) on the kinematic-bicycle truth of `tests/common/mod.rs`; its heading is the course.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::RadarHints;
use std::f64::consts::PI;

use estimator_core::imm::{Imm, ImmTuning};
use estimator_core::Estimator;
use estimator_lab::metrics::{nees, nees_band};
use vehicle::angle::wrap_pi_rad;
use vehicle::State;

mod common;
use common::*;

fn imm(period_s: f64, sigma_m: f64) -> Imm {
    Imm::new(ImmTuning::for_radar(RadarHints::new(period_s, sigma_m)))
}

#[test]
fn imm_smooths_and_tracks_the_three_manoeuvres() {
    check_accuracy(&|p, s| Box::new(imm(p, s)), true);
}

#[test]
fn imm_gates_an_outlier_and_a_nan() {
    outlier_and_nan(&|p, s| Box::new(imm(p, s)));
}

#[test]
fn imm_coasts_through_a_dropout_and_reacquires() {
    dropout(&|p, s| Box::new(imm(p, s)), true);
}

#[test]
fn imm_converges_from_a_90_deg_heading_error() {
    initial_errors(&|p, s| Box::new(imm(p, s)), true, PI / 2.0, 0.0);
}

#[test]
fn imm_converges_from_180_deg_and_10_mps_errors() {
    initial_errors(&|p, s| Box::new(imm(p, s)), true, PI, -8.0);
    initial_errors(&|p, s| Box::new(imm(p, s)), true, -PI / 2.0, 10.0);
}

#[test]
fn imm_nees_on_random_walk_bicycle_truth() {
    // Truth: the bicycle with random-walk steering (0.02 rad^2/s^3) and jerk (0.1 m^2/s^5),
    // which the IMM does not model exactly (its CT mode has a random-walk turn rate). The test
    // asserts the two-sided 99 % band of chi2(4 M) / M for M runs on [X, Y, V, course].
    let (period_s, sigma_m, runs) = (0.1, 0.2, 30);
    let init = State::new(0.0, 0.0, 12.0, 0.5);
    let mut sum = 0.0;
    let mut count = 0usize;
    for run_index in 0..runs {
        let samples =
            simulate_random_walk(init, 0.02, 0.1, 6.0, period_s, sigma_m, 200 + run_index);
        let mut f = imm(period_s, sigma_m);
        f.reset(&init, 0.0);
        for s in &samples {
            f.step_to(s.t_s, Some(s.meas));
            if s.t_s >= 2.0 {
                let (est, cov) = f.state_and_covariance();
                let e = [
                    est.x_m - s.truth.x_m,
                    est.y_m - s.truth.y_m,
                    est.v_mps - s.truth.v_mps,
                    wrap_pi_rad(est.psi_rad - s.course_rad),
                ];
                sum += nees(&e, &cov).unwrap();
                count += 1;
            }
        }
    }
    let avg = sum / count as f64;
    let (lo, hi) = nees_band(4, runs as usize, 0.99).unwrap();
    println!("IMM average NEES {avg:.3}, 99 % band [{lo:.3}, {hi:.3}]");
    assert!(
        avg > lo && avg < hi,
        "average NEES {avg} outside [{lo}, {hi}]"
    );
}

#[test]
fn imm_reacquires_after_a_persistent_jump() {
    let n = ImmTuning::for_radar(RadarHints::new(0.1, 0.2))
        .acquisition
        .reacquire_after_gated;
    persistent_jump(&|p, s| Box::new(imm(p, s)), n);
}

#[test]
fn imm_converges_from_a_position_only_guess() {
    position_only_init(&|p, s| Box::new(imm(p, s)), true);
}
