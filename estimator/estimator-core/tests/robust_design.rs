//! The bandwidth rule of `ycoo-robust` gives stable sampled-data loops at every radar rate the
//! matrix uses, over the speed range of the scenarios, and the ZOH-at-radar-period choice is
//! checked against the rule's margin.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::RadarHints;
use estimator_core::ycoo_robust::{bandwidths_for_radar, sampled_loop_eigenvalues, RobustTuning};
use vehicle::KinematicBicycle;

const RATES_HZ: [f64; 4] = [10.0, 20.0, 100.0, 1000.0];
const SIGMAS_M: [f64; 4] = [0.0, 0.05, 0.1, 0.3];
const SPEEDS_MPS: [f64; 4] = [2.0, 5.0, 10.0, 20.0];

fn spectral_radius(rate_hz: f64, sigma_m: f64, v_mps: f64) -> f64 {
    let t = 1.0 / rate_hz;
    let tuning = RobustTuning::for_radar(KinematicBicycle::paper(), RadarHints::new(t, sigma_m));
    let eig = sampled_loop_eigenvalues(&tuning.spec, t, v_mps).expect("design");
    eig.iter().map(|z| z.norm()).fold(0.0, f64::max)
}

#[test]
fn rule_designs_are_stable_at_every_rate_noise_and_speed() {
    for rate in RATES_HZ {
        for sigma in SIGMAS_M {
            for v in SPEEDS_MPS {
                let rho = spectral_radius(rate, sigma, v);
                let (wl, wo) = bandwidths_for_radar(RadarHints::new(1.0 / rate, sigma));
                eprintln!(
                    "{rate} Hz sigma {sigma} V {v}: w_lat {wl:.2} w_lon {wo:.2} rho {rho:.6}"
                );
                assert!(
                    rho < 1.0,
                    "{rate} Hz, sigma {sigma} m, V {v} m/s: spectral radius {rho}"
                );
            }
        }
    }
}

/// The rule's `w T_r <= 0.3` has a margin: the loop is still stable at `w T_r = 0.5` and unstable
/// at 1.0 (rates 10 and 100 Hz, 2 to 20 m/s), so the bound is not arbitrary and a 1.6x error in
/// the radar period still leaves a stable loop.
#[test]
fn the_nyquist_fraction_has_a_margin_of_more_than_1_6() {
    for rate in [10.0, 100.0] {
        let t = 1.0 / rate;
        for (wt, stable) in [(0.5, true), (1.0, false)] {
            let mut tuning =
                RobustTuning::for_radar(KinematicBicycle::paper(), RadarHints::new(t, 0.0));
            tuning.spec.w_lat_rad_s = wt / t;
            tuning.spec.w_lon_rad_s = 0.6 * wt / t;
            tuning.spec.rolloff_tau_s = 0.5 / tuning.spec.w_lon_rad_s;
            for v in SPEEDS_MPS {
                let eig = sampled_loop_eigenvalues(&tuning.spec, t, v).expect("design");
                let rho = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);
                assert_eq!(rho < 1.0, stable, "{rate} Hz, w T = {wt}, V {v}: rho {rho}");
            }
        }
    }
}
