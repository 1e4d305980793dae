//! The discrete design of `ycoo-robust` (`RobustDesign::Discrete`, `estimator_core::ycoo_discrete`):
//! stability of the sampled loop over radar rate x speed x noise (with the speed schedule
//! interpolated between its grid points), the lateral loop equal to the Kalman predictor, and the
//! longitudinal H2 criterion within a bounded factor of the Kalman predictor's.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::ycoo_discrete::{self, ChannelModel, LateralSchedule, SteerNoise};
use vehicle::KinematicBicycle;

const RATES_HZ: [f64; 4] = [10.0, 20.0, 100.0, 1000.0];
const SIGMAS_M: [f64; 4] = [1e-4, 0.05, 0.1, 0.3];

#[test]
fn discrete_loops_are_stable_at_every_rate_noise_and_speed() {
    let model = KinematicBicycle::paper();
    for rate in RATES_HZ {
        let t = 1.0 / rate;
        for sigma in SIGMAS_M {
            let r = sigma * sigma;
            let sched =
                LateralSchedule::new(&model, t, r, SteerNoise::constant(0.02)).expect("schedule");
            // grid points and midpoints (interpolated coefficients), 1.2 to 55 m/s
            for i in 0..40 {
                let v = 1.2 * (55.0_f64 / 1.2).powf(i as f64 / 39.0);
                let ch = ChannelModel::lateral(&model, v, 0.02);
                let rho = ycoo_discrete::spectral_radius(&ch, t, &sched.at(v));
                assert!(
                    rho < 1.0,
                    "{rate} Hz sigma {sigma} V {v}: lateral rho {rho}"
                );
            }
            let (lon, p4, j) = ycoo_discrete::longitudinal_design(t, r, 1.0).expect("lon");
            let rho = ycoo_discrete::spectral_radius(&ChannelModel::longitudinal(1.0), t, &lon);
            assert!(
                rho < 1.0,
                "{rate} Hz sigma {sigma}: lon rho {rho} (p4 {p4})"
            );
            // the ZOH zero at z = -1 costs: J = 2 would be the Kalman predictor (measured
            // 3.6-4.0 over this grid)
            assert!((2.0..5.0).contains(&j), "{rate} Hz sigma {sigma}: J {j}");
        }
    }
}

#[test]
fn the_loop_keeps_its_margins_far_beyond_the_continuous_rule() {
    // The continuous design is limited to w T <= 0.3; the discrete one places the Kalman poles,
    // which at low noise approach deadbeat: at 10 Hz with 0.1 mm noise the lateral loop's
    // dominant pole is well inside the unit circle (w T >> 0.3) and the loop is still stable.
    let model = KinematicBicycle::paper();
    let t = 0.1;
    let k = ycoo_discrete::lateral_design(&model, 10.0, t, 1e-8, 0.02).expect("design");
    let ch = ChannelModel::lateral(&model, 10.0, 0.02);
    let rho = ycoo_discrete::spectral_radius(&ch, t, &k);
    // rho = exp(-w T): w T = -ln(rho) > 0.3 means a faster loop than the continuous rule allows
    assert!(rho < (-0.3_f64).exp(), "rho {rho}");
}

#[test]
fn steer_noise_holds_the_lateral_jerk_above_its_reference_speed() {
    let model = KinematicBicycle::paper();
    let noise = SteerNoise::lateral_jerk_bounded(0.02, 13.9);
    assert_eq!(noise.at(5.0), 0.02);
    assert_eq!(noise.at(13.9), 0.02);
    // lateral jerk intensity (V^2 / L)^2 q: the same at every speed above the reference
    let jerk = |v: f64| (v * v / model.wheelbase_m).powi(2) * noise.at(v);
    for v in [20.0, 30.0, 55.0] {
        assert!((jerk(v) / jerk(13.9) - 1.0).abs() < 1e-12, "V {v}");
    }
    assert_eq!(SteerNoise::constant(0.02).at(55.0), 0.02);
    // and the scheduled loop stays stable at every speed (10 Hz, 0.5 m: a highway radar)
    let (t, r) = (0.1, 0.25);
    let sched = LateralSchedule::new(&model, t, r, noise).expect("schedule");
    for i in 0..40 {
        let v = 1.2 * (55.0_f64 / 1.2).powf(i as f64 / 39.0);
        let ch = ChannelModel::lateral(&model, v, noise.at(v));
        let rho = ycoo_discrete::spectral_radius(&ch, t, &sched.at(v));
        assert!(rho < 1.0, "V {v}: lateral rho {rho}");
    }
}
