//! NEES of `ycoo-robust` with the discrete design (`RobustDesign::Discrete`): the covariance it
//! reports (`StateEstimate::variance`, the closed-loop Lyapunov covariance of
//! `estimator_core::ycoo_discrete`) against its errors, on truth whose inputs are random walks
//! with exactly the intensities the design assumes (the same truth generator and the same 99 %
//! band as the EKF's and the IMM's NEES tests, `tests/common/mod.rs`): the steering rate's
//! intensity is the design's at the truth's speed (`SteerNoise`: held lateral jerk above
//! `steer_ref_speed_mps`).
//!
//! `variance` is a diagonal (`[var_x, var_y, var_V, var_psi]`), so the NEES is formed per state
//! from the diagonal: position `e_x^2 / var_x + e_y^2 / var_y` (2 dof), psi and V (1 dof each).
//! Ignoring the x-y correlation leaves the mean of the position NEES at 2 for a consistent
//! estimator but makes its spread larger than chi2(2)'s, so the chi-square band is, if anything,
//! too narrow: the test can only be harder to pass, not easier.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::RadarHints;
use estimator_core::ycoo_discrete::SteerNoise;
use estimator_core::ycoo_robust::{steer_ref_speed_mps, RobustDesign, RobustTuning, YcooRobust};
use estimator_core::Estimator;
use estimator_lab::metrics::nees_band;
use vehicle::angle::wrap_pi_rad;
use vehicle::{KinematicBicycle, State};

mod common;
use common::*;

/// Steering-rate intensity of the filters' NEES tests (rad^2/s^3, the EKF's urban value): over
/// 6 s the road-wheel angle wanders to about `sqrt(0.02 * 6)` = 0.35 rad, yaw rates of 1.5 rad/s
/// at 12 m/s, far from the design's linearisation at `delta = 0`.
const Q_STEER_URBAN: f64 = 0.02;
/// A tenth of it: the steering stays within about 0.1 rad, where the per-channel linear model of
/// the design holds.
const Q_STEER_GENTLE: f64 = 0.002;
/// Jerk intensity of truth and design (m^2/s^5): the EKF NEES test's (30 runs of 6 s at 12 m/s
/// never reverse with it).
const Q_JERK: f64 = 0.1;
const RUNS: usize = 30;
const DURATION_S: f64 = 6.0;
/// The loop's start-up (acquisition and the transient from the initial state) is not scored.
const SCORED_FROM_S: f64 = 2.0;
/// The radar configurations: 10 Hz / 0.2 m (the EKF test's), 100 Hz / 0.1 m, 1 kHz / 0.3 m.
const RADARS: [(f64, f64); 3] = [(0.1, 0.2), (0.01, 0.1), (0.001, 0.3)];

/// The reported output: the model copy plus the loop's error filter (the default), or the model
/// copy corrected by the current innovation alone.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Output {
    ErrorFilter,
    InnovationOnly,
}

fn discrete(period_s: f64, sigma_m: f64, q_steer: f64, output: Output) -> YcooRobust {
    let model = KinematicBicycle::paper();
    let mut t = RobustTuning::for_radar(model, RadarHints::new(period_s, sigma_m));
    t.design = RobustDesign::Discrete;
    t.loop_error_filter = output == Output::ErrorFilter;
    t.q_steer_rate = q_steer;
    t.q_jerk = Q_JERK;
    YcooRobust::new(model, t).expect("discrete design")
}

/// Time- and run-averaged NEES of `[position (2 dof), psi, V]` at one radar configuration.
fn average_nees(period_s: f64, sigma_m: f64, q_steer: f64, output: Output) -> [f64; 3] {
    let init = State::new(0.0, 0.0, 12.0, 0.5);
    let mut sum = [0.0; 3];
    let mut count = 0usize;
    for run_index in 0..RUNS {
        let model = KinematicBicycle::paper();
        let noise = SteerNoise::lateral_jerk_bounded(q_steer, steer_ref_speed_mps(&model, q_steer));
        let samples = simulate_random_walk_at(
            init,
            |v_mps| noise.at(v_mps),
            Q_JERK,
            DURATION_S,
            period_s,
            sigma_m,
            100 + run_index as u64,
        );
        let mut f = discrete(period_s, sigma_m, q_steer, output);
        f.reset(&init, 0.0);
        for s in &samples {
            let e = f.step_to(s.t_s, Some(s.meas));
            if s.t_s < SCORED_FROM_S {
                continue;
            }
            let v = e.variance;
            assert!(v.iter().all(|x| *x > 0.0 && x.is_finite()), "{v:?}");
            let (ex, ey) = (e.state.x_m - s.truth.x_m, e.state.y_m - s.truth.y_m);
            let epsi = wrap_pi_rad(e.state.psi_rad - s.truth.psi_rad);
            let ev = e.state.v_mps - s.truth.v_mps;
            sum[0] += ex * ex / v[0] + ey * ey / v[1];
            sum[1] += epsi * epsi / v[3];
            sum[2] += ev * ev / v[2];
            count += 1;
        }
    }
    sum.map(|x| x / count as f64)
}

/// Checks the NEES of the states in `which` (0 position, 1 psi, 2 V) at every radar of
/// [`RADARS`] with steering intensity `q_steer`; prints all three.
fn check(q_steer: f64, which: &[usize], output: Output) {
    let bands = [
        nees_band(2, RUNS, 0.99).unwrap(),
        nees_band(1, RUNS, 0.99).unwrap(),
        nees_band(1, RUNS, 0.99).unwrap(),
    ];
    let names = ["position", "psi", "V"];
    let mut failures = Vec::new();
    for (period_s, sigma_m) in RADARS {
        let avg = average_nees(period_s, sigma_m, q_steer, output);
        println!(
            "{output:?}: q_steer {q_steer}, T {period_s} s, sigma {sigma_m} m: average NEES position {:.3} \
             (band [{:.3}, {:.3}]), psi {:.3}, V {:.3} (band [{:.3}, {:.3}])",
            avg[0], bands[0].0, bands[0].1, avg[1], avg[2], bands[1].0, bands[1].1
        );
        for &i in which {
            let (lo, hi) = bands[i];
            if !(avg[i] > lo && avg[i] < hi) {
                failures.push(format!(
                    "q_steer {q_steer}, T {period_s}, sigma {sigma_m}: {} NEES {:.3} outside \
                     [{lo:.3}, {hi:.3}]",
                    names[i], avg[i]
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Where the design's linear model holds (steering within about 0.1 rad) the reported covariance
/// is consistent for every reported state.
#[test]
fn discrete_design_nees_is_consistent_where_its_model_holds() {
    check(Q_STEER_GENTLE, &[0, 1, 2], Output::ErrorFilter);
}

/// The same for the output without the error filter (the loop's own prior corrected by the
/// current innovation, `RobustTuning::loop_error_filter = false`) and its covariance.
#[test]
fn innovation_only_output_nees_is_consistent_where_its_model_holds() {
    check(Q_STEER_GENTLE, &[0, 1, 2], Output::InnovationOnly);
}

/// On the filters' own NEES truth (steering to 0.35 rad, yaw rates to 1.5 rad/s) position and
/// psi stay consistent. V does not and is not asserted: measured 1.50 at 10 Hz, 2.44 at 100 Hz
/// and 2.72 at 1 kHz with the error filter (1.33 / 2.04 / 2.00 without it; docs/robust-ycoo.md):
/// the longitudinal channel's covariance is that of the design linearised at `delta = 0`, which
/// has no coupling of the lateral error into the longitudinal one by the rotation of the body
/// frame (`e_lon' = ... + psi' e_lat`); the error filter's smaller V variance makes that
/// unmodelled part weigh more.
#[test]
fn discrete_design_position_and_psi_nees_are_consistent_on_the_filters_truth() {
    check(Q_STEER_URBAN, &[0, 1], Output::ErrorFilter);
}
