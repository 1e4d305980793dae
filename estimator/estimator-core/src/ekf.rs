//! Extended Kalman filter on the kinematic bicycle, with the unknown inputs as random walks.
//!
//! State `x = [X, Y, V, psi, delta_f, a]`: the paper's state (eq 8) augmented by its unknown
//! inputs (eq 9). This choice (rather than a CTRV-like yaw-rate state) keeps the filter on the
//! same model as the observers it is compared with, so heading is the body heading `psi` (not the
//! course `psi + beta`) and the slip of eq 5 is modelled; geometry errors (Table IX) are absorbed
//! by the steering estimate. Between radar instants:
//!
//! - the mean follows `vehicle::KinematicBicycle` with RK4, the inputs held at their estimate,
//!   in substeps of at most [`EkfTuning::max_substep_s`];
//! - the covariance follows `F = I + A h + (A h)^2 / 2` with `A` the augmented Jacobian
//!   (`jacobian_a`, `jacobian_b`) and the process noise of white steering rate and white jerk
//!   (continuous intensities `q_steer_rate` and `q_jerk`), discretised to third order in `h`.
//!
//! Urban tuning ([`EkfTuning::for_radar`]): `q_steer_rate = 0.02 rad^2/s^3` (the road-wheel angle
//! drifts by about 0.14 rad in 1 s, enough for an intersection turn's 0.3-0.5 rad built up in
//! 2-3 s) and `q_jerk = 1.0 m^2/s^5` (acceleration changes by about 1 m/s^2 in 1 s, the comfort
//! limit of urban driving).
//!
//! Robustness:
//! - a measurement whose squared Mahalanobis innovation exceeds the 99.9 % chi-square quantile for
//!   2 dof (13.8), or that is non-finite, is not applied (`GATED`, `COASTING`);
//! - after [`AcquisitionTuning::reacquire_after_gated`] consecutive gated (finite) measurements, or on the
//!   first finite measurement after a divergence, the filter re-initialises its position at the
//!   measurement with the initial covariance (`REACQUIRED`);
//! - the model is for forward driving: a negative speed estimate (which a large initial heading
//!   error produces) is mapped to the equivalent forward motion `(V, psi, delta, a) ->
//!   (-V, psi + pi, -delta, -a)` with the covariance transformed alike; this is what makes a
//!   180 deg initial heading error converge;
//! - `delta_f` is clamped to `+-max_steer_rad` so that `tan` stays finite;
//! - `DIVERGED` is reported when the state is non-finite or runs away
//!   ([`crate::estimate::is_runaway`]) or the covariance loses positive definiteness;
//! - `ACQUIRING` is reported while the heading or speed standard deviation is above
//!   [`AcquisitionTuning::acquired_sigma_psi_rad`] / [`AcquisitionTuning::acquired_sigma_v_mps`].
//!
//! `psi` is continuous (not wrapped), like the truth integration; compare it with a wrapped
//! difference. `StateEstimate.variance` is the diagonal of the `[X, Y, V, psi]` block of the
//! covariance, `inputs` the estimated `[delta_f, a]`, `weights` zero.

use std::f64::consts::PI;

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use vehicle::{Inputs, KinematicBicycle, State};

use crate::estimate::{
    is_runaway, Estimator, Position, PositionPrediction, RadarHints, StateEstimate,
};
use crate::supervision::{self, finite_or, AcquisitionTuning, Supervised, Supervision};

/// Size of the augmented state.
pub const EKF_DIM: usize = 6;
type Vec6 = SVector<f64, EKF_DIM>;
type Mat6 = SMatrix<f64, EKF_DIM, EKF_DIM>;
type Mat26 = SMatrix<f64, 2, EKF_DIM>;
type Mat62 = SMatrix<f64, EKF_DIM, 2>;

/// Everything that tunes the EKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfTuning {
    /// Continuous intensity of the white steering rate driving `delta_f` (rad^2/s^3).
    pub q_steer_rate: f64,
    /// Continuous intensity of the white jerk driving `a` (m^2/s^5).
    pub q_jerk: f64,
    /// Longest prediction substep.
    pub max_substep_s: f64,
    /// Initial standard deviations of `psi`, `delta_f`, `a` (position and speed: `acquisition`).
    pub init_sigma_psi_rad: f64,
    /// Initial standard deviation of `delta_f` (rad).
    pub init_sigma_delta_rad: f64,
    /// Initial standard deviation of `a` (m/s^2).
    pub init_sigma_accel_mps2: f64,
    /// Bound on the steering estimate.
    pub max_steer_rad: f64,
    /// Measurement noise, gate, re-acquisition and its prior, when the filter counts as acquired.
    pub acquisition: AcquisitionTuning,
}

impl EkfTuning {
    /// Urban-driving tuning for a radar of period `radar_period_s` and per-axis noise
    /// `meas_sigma_m` (see the module doc). The initial covariance covers a position-only guess:
    /// 180 deg of heading error and 10 m/s of speed error are within one sigma.
    pub fn for_radar(radar: RadarHints) -> Self {
        let period = radar.period_or(0.02);
        Self {
            q_steer_rate: 0.02,
            q_jerk: 1.0,
            max_substep_s: period.min(0.02),
            init_sigma_psi_rad: PI,
            init_sigma_delta_rad: 0.1,
            init_sigma_accel_mps2: 2.0,
            max_steer_rad: 0.6,
            acquisition: AcquisitionTuning::for_radar(radar),
        }
    }

    fn initial_covariance(&self) -> Mat6 {
        let s = [
            self.acquisition.init_sigma_pos_m,
            self.acquisition.init_sigma_pos_m,
            self.acquisition.init_sigma_v_mps,
            self.init_sigma_psi_rad,
            self.init_sigma_delta_rad,
            self.init_sigma_accel_mps2,
        ];
        Mat6::from_diagonal(&Vec6::from_iterator(s.iter().map(|v| v * v)))
    }
}

fn state_of(x: &Vec6) -> State {
    State::new(x[0], x[1], x[2], x[3])
}

fn inputs_of(x: &Vec6) -> Inputs {
    Inputs::new(x[4], x[5])
}

/// The extended Kalman filter (see the module doc).
#[derive(Debug, Clone)]
pub struct Ekf {
    model: KinematicBicycle,
    tuning: EkfTuning,
    x: Vec6,
    p: Mat6,
    sup: Supervision,
    /// Squared Mahalanobis distance of the last innovation (NaN if none).
    last_innovation_chi2: f64,
}

impl Ekf {
    /// An EKF on `model` with `tuning`, at rest at the origin until [`Estimator::reset`].
    pub fn new(model: KinematicBicycle, tuning: EkfTuning) -> Self {
        let mut ekf = Self {
            model,
            tuning,
            x: Vec6::zeros(),
            p: tuning.initial_covariance(),
            sup: Supervision::starting_at(&State::default(), 0.0),
            last_innovation_chi2: f64::NAN,
        };
        ekf.reset(&State::default(), 0.0);
        ekf
    }

    /// Its tuning.
    pub fn tuning(&self) -> &EkfTuning {
        &self.tuning
    }

    /// The full augmented state `[X, Y, V, psi, delta_f, a]`.
    pub fn augmented_state(&self) -> [f64; EKF_DIM] {
        self.x.into()
    }

    /// The full 6x6 covariance.
    pub fn covariance(&self) -> SMatrix<f64, EKF_DIM, EKF_DIM> {
        self.p
    }

    /// The `[X, Y, V, psi]` block of the covariance (for NEES).
    pub fn state_covariance(&self) -> SMatrix<f64, 4, 4> {
        self.p.fixed_view::<4, 4>(0, 0).into_owned()
    }

    /// Squared Mahalanobis distance of the last innovation (NaN if there was none).
    pub fn last_innovation_chi2(&self) -> f64 {
        self.last_innovation_chi2
    }

    fn state(&self) -> State {
        state_of(&self.x)
    }

    fn inputs(&self) -> Inputs {
        inputs_of(&self.x)
    }

    /// Augmented Jacobian at the augmented state `x`.
    fn jacobian_at(&self, x: &Vec6) -> Mat6 {
        let (s, u) = (state_of(x), inputs_of(x));
        let a = self.model.jacobian_a(&s, &u);
        let b = self.model.jacobian_b(&s, &u);
        let mut j = Mat6::zeros();
        for r in 0..4 {
            for c in 0..4 {
                j[(r, c)] = a[r][c];
            }
            j[(r, 4)] = b[r][0];
            j[(r, 5)] = b[r][1];
        }
        j
    }

    /// One prediction substep of `h` applied to the mean `x` and covariance `p` (the filter's own
    /// or a copy: [`Estimator::predict`] runs this on copies).
    fn predict_substep(&self, x: &mut Vec6, p: &mut Mat6, h: f64) {
        let a = self.jacobian_at(x);
        let ah = a * h;
        let f = Mat6::identity() + ah + ah * ah * 0.5;
        let mut qc = Mat6::zeros();
        qc[(4, 4)] = self.tuning.q_steer_rate;
        qc[(5, 5)] = self.tuning.q_jerk;
        let aq = a * qc;
        let q =
            qc * h + (aq + aq.transpose()) * (0.5 * h * h) + aq * a.transpose() * (h * h * h / 3.0);
        let next = self.model.rk4_step(&state_of(x), &inputs_of(x), h);
        x[0] = next.x_m;
        x[1] = next.y_m;
        x[2] = next.v_mps;
        x[3] = next.psi_rad;
        *p = f * *p * f.transpose() + q;
        *p = (*p + p.transpose()) * 0.5;
    }

    /// Propagates `x` and `p` over `span_s` in equal substeps of at most `max_substep_s`;
    /// returns false (and leaves them alone) when there is nothing to integrate.
    fn propagate(&self, x: &mut Vec6, p: &mut Mat6, span_s: f64) -> bool {
        if !(span_s > 0.0 && span_s.is_finite()) {
            return false;
        }
        let n = (span_s / self.tuning.max_substep_s).ceil().max(1.0);
        // A span so long that it needs more than a million substeps is a runaway clock.
        let n = n.min(1e6) as usize;
        let h = span_s / n as f64;
        for _ in 0..n {
            self.predict_substep(x, p, h);
        }
        true
    }

    fn predict_to(&mut self, t_sim_s: f64) {
        let (mut x, mut p) = (self.x, self.p);
        if !self.propagate(&mut x, &mut p, t_sim_s - self.sup.t_s) {
            return;
        }
        (self.x, self.p) = (x, p);
        self.sup.t_s = t_sim_s;
        self.enforce_forward_motion();
    }

    fn symmetrise(&mut self) {
        self.p = (self.p + self.p.transpose()) * 0.5;
    }

    /// Maps a negative speed to the equivalent forward motion and clamps the steering.
    fn enforce_forward_motion(&mut self) {
        if self.x[2] < 0.0 {
            self.x[2] = -self.x[2];
            self.x[3] += PI;
            self.x[4] = -self.x[4];
            self.x[5] = -self.x[5];
            let mut j = Mat6::identity();
            j[(2, 2)] = -1.0;
            j[(4, 4)] = -1.0;
            j[(5, 5)] = -1.0;
            self.p = j * self.p * j;
        }
        let m = self.tuning.max_steer_rad;
        self.x[4] = self.x[4].clamp(-m, m);
    }

    /// Applies a position measurement; returns whether it was used.
    fn update(&mut self, z: Position) -> bool {
        let r = self.tuning.acquisition.meas_sigma_m.powi(2);
        let s = self.p.fixed_view::<2, 2>(0, 0).into_owned() + Matrix2::from_diagonal_element(r);
        let nu = Vector2::new(z.x_m - self.x[0], z.y_m - self.x[1]);
        let Some(s_inv) = s.try_inverse() else {
            self.last_innovation_chi2 = f64::NAN;
            return false;
        };
        let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
        self.last_innovation_chi2 = d2;
        if !(d2.is_finite() && d2 <= self.tuning.acquisition.gate_chi2) {
            return false;
        }
        let pht: Mat62 = self.p.fixed_view::<EKF_DIM, 2>(0, 0).into_owned();
        let k = pht * s_inv;
        self.x += k * nu;
        let mut h = Mat26::zeros();
        h[(0, 0)] = 1.0;
        h[(1, 1)] = 1.0;
        let ikh = Mat6::identity() - k * h;
        self.p = ikh * self.p * ikh.transpose() + k * k.transpose() * r;
        self.symmetrise();
        self.enforce_forward_motion();
        true
    }
}

impl Supervised for Ekf {
    fn supervision(&mut self) -> &mut Supervision {
        &mut self.sup
    }

    fn healthy(&self) -> bool {
        self.x.iter().all(|v| v.is_finite())
            && !is_runaway(&self.state())
            && self.p.iter().all(|v| v.is_finite())
            && self.p.cholesky().is_some()
    }

    /// Keeps the (finite) speed and heading.
    fn reinitialise_at(&mut self, z: Position) {
        let v = finite_or(self.x[2], 0.0).clamp(0.0, crate::estimate::RUNAWAY_SPEED_MPS);
        let psi = finite_or(self.x[3], 0.0);
        self.x = Vec6::from_column_slice(&[z.x_m, z.y_m, v, psi, 0.0, 0.0]);
        self.p = self.tuning.initial_covariance();
    }
}

impl Estimator for Ekf {
    fn reset(&mut self, init: &State, t_s: f64) {
        let v = finite_or(init.v_mps, 0.0);
        let psi = finite_or(init.psi_rad, 0.0);
        self.x = Vec6::from_column_slice(&[init.x_m, init.y_m, v, psi, 0.0, 0.0]);
        self.p = self.tuning.initial_covariance();
        self.sup = Supervision::starting_at(init, t_s);
        self.last_innovation_chi2 = f64::NAN;
        self.enforce_forward_motion();
    }

    fn step_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> StateEstimate {
        supervision::predict_step(self, t_sim_s, |ekf| ekf.predict_to(t_sim_s));
        self.last_innovation_chi2 = f64::NAN;
        let t = self.tuning;
        let mut status =
            supervision::measurement_step(self, measurement, &t.acquisition, Ekf::update);
        let variance = [
            self.p[(0, 0)],
            self.p[(1, 1)],
            self.p[(2, 2)],
            self.p[(3, 3)],
        ];
        supervision::health_bits(&mut status, self.sup.diverged, &variance, &t.acquisition);
        StateEstimate {
            t_sim_s,
            state: self.state(),
            inputs: self.inputs(),
            weights: [0.0; 3],
            variance,
            status,
        }
    }

    /// The mean and covariance propagated on copies exactly as `step_to` would (same substeps),
    /// so the position equals the one `step_to(t_sim_s, None)` reports; `None` when diverged.
    fn predict(&self, t_sim_s: f64) -> Option<PositionPrediction> {
        if self.sup.diverged || !t_sim_s.is_finite() {
            return None;
        }
        let (mut x, mut p) = (self.x, self.p);
        self.propagate(&mut x, &mut p, t_sim_s - self.sup.t_s);
        supervision::position_prediction(
            t_sim_s,
            x[0],
            x[1],
            &p.fixed_view::<2, 2>(0, 0).into_owned(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimateStatus;

    #[test]
    fn stationary_prediction_keeps_the_state_and_grows_the_covariance() {
        let mut ekf = Ekf::new(
            KinematicBicycle::paper(),
            EkfTuning::for_radar(RadarHints::new(0.1, 0.1)),
        );
        ekf.reset(&State::new(1.0, 2.0, 10.0, 0.0), 0.0);
        let p0 = ekf.covariance();
        let e = ekf.step_to(1.0, None);
        assert!((e.state.x_m - 11.0).abs() < 1e-9 && (e.state.y_m - 2.0).abs() < 1e-9);
        assert!(e.status.has(EstimateStatus::COASTING));
        assert!(ekf.covariance()[(0, 0)] > p0[(0, 0)]);
        assert!(ekf.covariance()[(4, 4)] > p0[(4, 4)]);
    }

    #[test]
    fn predict_is_pure_and_agrees_with_step_to() {
        let mut ekf = Ekf::new(
            KinematicBicycle::paper(),
            EkfTuning::for_radar(RadarHints::new(0.05, 0.3)),
        );
        ekf.reset(&State::new(1.0, 2.0, 12.0, 0.4), 0.0);
        // A few updates on a gentle curve so that the covariance has cross terms.
        for k in 1..=20 {
            let t = f64::from(k) * 0.05;
            let z = Position::new(1.0 + 12.0 * t, 2.0 + 4.0 * t + 0.5 * t * t);
            ekf.step_to(t, Some(z));
        }
        let before = (ekf.augmented_state(), ekf.covariance());
        for t in [1.0, 1.05, 1.3, 2.0] {
            let p = ekf.predict(t).expect("a healthy EKF predicts");
            assert_eq!(
                (ekf.augmented_state(), ekf.covariance()),
                before,
                "predict is pure"
            );
            assert!(p.has_valid_covariance(), "{:?}", p.cov_m2);
            assert_eq!(p.t_sim_s, t);
        }
        let p = ekf.predict(1.3).expect("predicts");
        let e = ekf.step_to(1.3, None);
        assert_eq!((p.position.x_m, p.position.y_m), (e.state.x_m, e.state.y_m));
        assert_eq!(p.cov_m2[0][0], e.variance[0]);
        assert_eq!(p.cov_m2[1][1], e.variance[1]);
        // Backwards: nothing integrated, the current position.
        let back = ekf.predict(1.0).expect("predicts");
        assert_eq!(
            (back.position.x_m, back.position.y_m),
            (e.state.x_m, e.state.y_m)
        );
        // Diverged: no prediction.
        ekf.reset(&State::new(f64::NAN, 0.0, 1.0, 0.0), 0.0);
        assert!(ekf.predict(0.1).is_none());
    }

    #[test]
    fn negative_speed_maps_to_forward_motion() {
        let mut ekf = Ekf::new(
            KinematicBicycle::paper(),
            EkfTuning::for_radar(RadarHints::new(0.1, 0.1)),
        );
        ekf.reset(&State::new(0.0, 0.0, -5.0, 0.3), 0.0);
        let s = ekf.augmented_state();
        assert!((s[2] - 5.0).abs() < 1e-15 && (s[3] - (0.3 + PI)).abs() < 1e-15);
    }

    #[test]
    fn non_finite_reset_reports_diverged_then_reacquires() {
        let mut ekf = Ekf::new(
            KinematicBicycle::paper(),
            EkfTuning::for_radar(RadarHints::new(0.1, 0.1)),
        );
        ekf.reset(&State::new(f64::NAN, 0.0, 1.0, 0.0), 0.0);
        let e = ekf.step_to(0.1, None);
        assert!(e.status.has(EstimateStatus::DIVERGED));
        let e = ekf.step_to(0.2, Some(Position::new(3.0, 4.0)));
        assert!(e.status.has(EstimateStatus::REACQUIRED));
        assert!(!e.status.has(EstimateStatus::DIVERGED));
        assert_eq!((e.state.x_m, e.state.y_m), (3.0, 4.0));
    }
}
