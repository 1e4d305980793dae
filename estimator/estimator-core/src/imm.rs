//! Interacting multiple model filter (Bar-Shalom's IMM) with two modes on a common state
//! `x = [X, Y, vx, vy, omega]` (position, Cartesian velocity of the centre of mass, turn rate):
//!
//! - **CV**, constant velocity: `X' = vx, Y' = vy`, velocity driven by white acceleration of
//!   intensity `q_cv_accel` (exact discretisation); the mode asserts "no turn": its prediction
//!   sets `omega = 0` with variance `sigma_omega_cv^2` and no correlation (so the CT mode, when it
//!   mixes in CV's estimate, is pulled toward straight motion by CV's probability only);
//! - **CT**, coordinated turn with the turn rate as a state: the velocity vector rotates at
//!   `omega` (exact transition for constant `omega`, series form for `|omega T| < 1e-4`),
//!   Jacobian for the covariance, white acceleration `q_ct_accel` on the velocity and white
//!   turn-rate acceleration `q_turn` on `omega`.
//!
//! Both are linear or nearly linear in the Cartesian velocity, so no heading initialisation is
//! needed: a 180 deg heading error is only a large velocity error, which the Kalman update removes.
//!
//! Markov transitions depend on the interval `T` between radar instants through mean sojourn
//! times `tau_cv_s`, `tau_ct_s`: `P(stay in CV) = exp(-T / tau_cv)`, `P(stay in CT) =
//! exp(-T / tau_ct)`, so the switching behaviour does not depend on the radar rate. Each cycle:
//! mixing (mixed initial conditions of both modes), mode-matched prediction, one gate on the
//! combined predicted measurement (99.9 % chi-square, 2 dof, as in [`crate::ekf`]), mode-matched
//! updates, mode probabilities from the Gaussian likelihoods (in the log domain, floored at
//! `min_mode_probability` so that a mode can always come back), then the combined estimate and
//! covariance (with the spread-of-means term).
//!
//! Reported: `state = [X, Y, V, psi]` with `V = |v|` and `psi = atan2(vy, vx)`, the **course**
//! of the centre of mass (for the bicycle, heading plus slip `beta`), unwrapped to be continuous;
//! `variance` is the diagonal of the first-order transform of the combined covariance;
//! `weights[0]` and `weights[1]` are the probabilities of CV and CT, `weights[2] = 0`; `inputs`
//! are zero (the IMM does not estimate steering and acceleration). Gating, coasting,
//! re-acquisition, `DIVERGED` and `ACQUIRING` behave as in [`crate::ekf`].

use std::f64::consts::PI;

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use vehicle::angle::wrap_pi_rad;
use vehicle::{Inputs, State};

use crate::estimate::{
    is_runaway, Estimator, Position, PositionPrediction, RadarHints, StateEstimate,
};
use crate::supervision::{self, finite_or, AcquisitionTuning, Supervised, Supervision};

/// Size of the common mode state.
pub const IMM_DIM: usize = 5;
type Vec5 = SVector<f64, IMM_DIM>;
type Mat5 = SMatrix<f64, IMM_DIM, IMM_DIM>;
type Mat52 = SMatrix<f64, IMM_DIM, 2>;

/// Index of the constant-velocity mode in `weights` and mode arrays.
pub const MODE_CV: usize = 0;
/// Index of the coordinated-turn mode.
pub const MODE_CT: usize = 1;

/// Everything that tunes the IMM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImmTuning {
    /// White acceleration intensity of the CV mode (m^2/s^3).
    pub q_cv_accel: f64,
    /// Turn-rate standard deviation the CV mode assigns (rad/s).
    pub sigma_omega_cv: f64,
    /// White acceleration intensity of the CT mode (m^2/s^3).
    pub q_ct_accel: f64,
    /// White turn-rate acceleration intensity of the CT mode (rad^2/s^3).
    pub q_turn: f64,
    /// Mean sojourn times of the modes (Markov chain).
    pub tau_cv_s: f64,
    /// Mean sojourn time of the CT mode, s (the CV mode's is `tau_cv_s`).
    pub tau_ct_s: f64,
    /// Initial mode probabilities `[CV, CT]`.
    pub initial_mode_probabilities: [f64; 2],
    /// Floor on each mode probability.
    pub min_mode_probability: f64,
    /// Longest prediction substep.
    pub max_substep_s: f64,
    /// Initial sigma of the turn rate (position and speed: `acquisition`; the speed's is added
    /// to the initial speed for the velocity vector).
    pub init_sigma_omega_radps: f64,
    /// Measurement noise, gate, re-acquisition and its prior, when the filter counts as acquired.
    pub acquisition: AcquisitionTuning,
}

impl ImmTuning {
    /// Urban tuning: CV with 0.5 m^2/s^3 (gentle speed changes), CT with 1 m^2/s^3 and a turn
    /// rate that may change by about 0.3 rad/s within a second (`q_turn = 0.1`), modes lasting
    /// 5 s (CV) and 3 s (CT) on average. The initial covariance covers a position-only guess.
    pub fn for_radar(radar: RadarHints) -> Self {
        let period = radar.period_or(0.02);
        Self {
            q_cv_accel: 0.5,
            sigma_omega_cv: 0.02,
            q_ct_accel: 1.0,
            q_turn: 0.1,
            tau_cv_s: 5.0,
            tau_ct_s: 3.0,
            initial_mode_probabilities: [0.5, 0.5],
            min_mode_probability: 1e-4,
            max_substep_s: period.min(0.05),
            init_sigma_omega_radps: 0.5,
            acquisition: AcquisitionTuning::for_radar(radar),
        }
    }

    /// Markov transition matrix `pi[i][j] = P(mode j at the end | mode i at the start)` for an
    /// interval of `t_s` seconds.
    pub fn transition_matrix(&self, t_s: f64) -> [[f64; 2]; 2] {
        let t = t_s.max(0.0);
        let stay_cv = (-t / self.tau_cv_s).exp();
        let stay_ct = (-t / self.tau_ct_s).exp();
        [[stay_cv, 1.0 - stay_cv], [1.0 - stay_ct, stay_ct]]
    }
}

#[derive(Debug, Clone, Copy)]
struct Mode {
    x: Vec5,
    p: Mat5,
}

/// The IMM filter (see the module doc).
#[derive(Debug, Clone)]
pub struct Imm {
    tuning: ImmTuning,
    modes: [Mode; 2],
    mu: [f64; 2],
    sup: Supervision,
    /// Last reported course, for unwrapping.
    last_psi_rad: f64,
}

fn position_block(p: &Mat5) -> Matrix2<f64> {
    p.fixed_view::<2, 2>(0, 0).into_owned()
}

impl Imm {
    /// An IMM with `tuning`, at rest at the origin until [`Estimator::reset`].
    pub fn new(tuning: ImmTuning) -> Self {
        let mut imm = Self {
            tuning,
            modes: [Mode {
                x: Vec5::zeros(),
                p: Mat5::identity(),
            }; 2],
            mu: tuning.initial_mode_probabilities,
            sup: Supervision::starting_at(&State::default(), 0.0),
            last_psi_rad: 0.0,
        };
        imm.reset(&State::default(), 0.0);
        imm
    }

    /// Its tuning.
    pub fn tuning(&self) -> &ImmTuning {
        &self.tuning
    }

    /// Mode probabilities `[CV, CT]`.
    pub fn mode_probabilities(&self) -> [f64; 2] {
        self.mu
    }

    /// Combined estimate and covariance of `[X, Y, vx, vy, omega]`.
    pub fn combined(&self) -> (SVector<f64, IMM_DIM>, SMatrix<f64, IMM_DIM, IMM_DIM>) {
        combine(&self.modes, &self.mu)
    }

    /// Combined `[X, Y, V, psi]` and its first-order covariance (for NEES).
    pub fn state_and_covariance(&self) -> (State, SMatrix<f64, 4, 4>) {
        let (x, p) = self.combined();
        let (v, psi, j) = polar(&x, self.last_psi_rad);
        let full = j * p * j.transpose();
        (State::new(x[0], x[1], v, psi), full)
    }

    fn initial_mode(&self, init: &State) -> Mode {
        let t = &self.tuning;
        let v = finite_or(init.v_mps, 0.0);
        let psi = finite_or(init.psi_rad, 0.0);
        let x = Vec5::from_column_slice(&[init.x_m, init.y_m, v * psi.cos(), v * psi.sin(), 0.0]);
        // Heading unknown: the velocity error may be as large as the speed itself in any
        // direction, plus the speed error.
        let sv2 = t.acquisition.init_sigma_v_mps.powi(2) + v * v;
        let sp2 = t.acquisition.init_sigma_pos_m.powi(2);
        let so2 = t.init_sigma_omega_radps * t.init_sigma_omega_radps;
        let p = Mat5::from_diagonal(&Vec5::from_column_slice(&[sp2, sp2, sv2, sv2, so2]));
        Mode { x, p }
    }

    fn mix(&mut self, interval_s: f64) -> [f64; 2] {
        let (mixed, c) = self.mixed(interval_s);
        self.modes = mixed;
        c
    }

    /// The mixed initial conditions of both modes for an interval of `interval_s` and the
    /// predicted mode probabilities `c`, without changing the filter.
    fn mixed(&self, interval_s: f64) -> ([Mode; 2], [f64; 2]) {
        let pi = self.tuning.transition_matrix(interval_s);
        let mut c = [0.0; 2];
        for (j, cj) in c.iter_mut().enumerate() {
            *cj = (0..2).map(|i| pi[i][j] * self.mu[i]).sum::<f64>();
        }
        let mut mixed = self.modes;
        for j in 0..2 {
            if c[j] <= 0.0 {
                continue;
            }
            let w = [pi[0][j] * self.mu[0] / c[j], pi[1][j] * self.mu[1] / c[j]];
            let x0 = self.modes[0].x * w[0] + self.modes[1].x * w[1];
            let mut p0 = Mat5::zeros();
            for (i, wi) in w.iter().enumerate() {
                let d = self.modes[i].x - x0;
                p0 += (self.modes[i].p + d * d.transpose()) * *wi;
            }
            mixed[j] = Mode { x: x0, p: p0 };
        }
        (mixed, c)
    }

    fn predict_cv(&self, m: &mut Mode, h: f64) {
        let mut f = Mat5::identity();
        f[(0, 2)] = h;
        f[(1, 3)] = h;
        f[(4, 4)] = 0.0;
        let mut qd = white_accel_noise(self.tuning.q_cv_accel, h);
        qd[(4, 4)] = self.tuning.sigma_omega_cv * self.tuning.sigma_omega_cv;
        m.x = f * m.x;
        m.p = f * m.p * f.transpose() + qd;
        m.p = (m.p + m.p.transpose()) * 0.5;
    }

    fn predict_ct(&self, m: &mut Mode, h: f64) {
        let (vx, vy, w) = (m.x[2], m.x[3], m.x[4]);
        let wt = w * h;
        let (s, c) = wt.sin_cos();
        // a = sin(wT)/w, b = (1 - cos(wT))/w and their derivatives in w.
        let (a, b, da, db) = if wt.abs() < 1e-4 {
            (
                h * (1.0 - wt * wt / 6.0),
                h * (wt / 2.0 - wt * wt * wt / 24.0),
                -h * h * wt / 3.0,
                h * h * (0.5 - wt * wt / 8.0),
            )
        } else {
            (
                s / w,
                (1.0 - c) / w,
                (h * c - s / w) / w,
                (h * s - (1.0 - c) / w) / w,
            )
        };
        let mut f = Mat5::identity();
        f[(0, 2)] = a;
        f[(0, 3)] = -b;
        f[(1, 2)] = b;
        f[(1, 3)] = a;
        f[(2, 2)] = c;
        f[(2, 3)] = -s;
        f[(3, 2)] = s;
        f[(3, 3)] = c;
        f[(0, 4)] = vx * da - vy * db;
        f[(1, 4)] = vx * db + vy * da;
        f[(2, 4)] = -h * (vx * s + vy * c);
        f[(3, 4)] = h * (vx * c - vy * s);
        let x = m.x;
        m.x[0] = x[0] + a * vx - b * vy;
        m.x[1] = x[1] + b * vx + a * vy;
        m.x[2] = c * vx - s * vy;
        m.x[3] = s * vx + c * vy;
        let mut qd = white_accel_noise(self.tuning.q_ct_accel, h);
        qd[(4, 4)] = self.tuning.q_turn * h;
        m.p = f * m.p * f.transpose() + qd;
        m.p = (m.p + m.p.transpose()) * 0.5;
    }

    fn predict_to(&mut self, t_sim_s: f64) {
        let mut modes = self.modes;
        if self.propagate(&mut modes, t_sim_s - self.sup.t_s) {
            self.modes = modes;
            self.sup.t_s = t_sim_s;
        }
    }

    /// Mode-matched prediction of `modes` over `span_s` (the filter's own or a copy); returns
    /// false (and leaves them alone) when there is nothing to integrate.
    fn propagate(&self, modes: &mut [Mode; 2], span_s: f64) -> bool {
        if !(span_s > 0.0 && span_s.is_finite()) {
            return false;
        }
        let n = (span_s / self.tuning.max_substep_s).ceil().clamp(1.0, 1e6) as usize;
        let h = span_s / n as f64;
        let [mut cv, mut ct] = *modes;
        for _ in 0..n {
            self.predict_cv(&mut cv, h);
            self.predict_ct(&mut ct, h);
        }
        *modes = [cv, ct];
        true
    }

    /// Gate and update; returns whether the measurement was used. `c` are the predicted mode
    /// probabilities (from mixing); on success `mu` is updated, otherwise set to `c`.
    fn update(&mut self, z: Position, c: [f64; 2]) -> bool {
        let r = self.tuning.acquisition.meas_sigma_m.powi(2);
        let zv = Vector2::new(z.x_m, z.y_m);
        let mut s = [Matrix2::zeros(); 2];
        let mut zhat = [Vector2::zeros(); 2];
        for j in 0..2 {
            s[j] = position_block(&self.modes[j].p) + Matrix2::from_diagonal_element(r);
            zhat[j] = Vector2::new(self.modes[j].x[0], self.modes[j].x[1]);
        }
        // Gate on the combined predicted measurement.
        let zbar = zhat[0] * c[0] + zhat[1] * c[1];
        let mut sbar = Matrix2::zeros();
        for j in 0..2 {
            let d = zhat[j] - zbar;
            sbar += (s[j] + d * d.transpose()) * c[j];
        }
        let nu = zv - zbar;
        let d2 = match sbar.try_inverse() {
            Some(inv) => (nu.transpose() * inv * nu)[(0, 0)],
            None => f64::NAN,
        };
        if !(d2.is_finite() && d2 <= self.tuning.acquisition.gate_chi2) {
            self.mu = c;
            return false;
        }
        let mut log_l = [f64::NEG_INFINITY; 2];
        for j in 0..2 {
            let Some(s_inv) = s[j].try_inverse() else {
                continue;
            };
            let nu_j = zv - zhat[j];
            let d2j = (nu_j.transpose() * s_inv * nu_j)[(0, 0)];
            let det = s[j].determinant();
            if !(det > 0.0 && d2j.is_finite()) {
                continue;
            }
            log_l[j] = -0.5 * d2j - 0.5 * det.ln() - (2.0 * PI).ln();
            let pht: Mat52 = self.modes[j].p.fixed_view::<IMM_DIM, 2>(0, 0).into_owned();
            let k = pht * s_inv;
            self.modes[j].x += k * nu_j;
            let mut ikh = Mat5::identity();
            ikh.fixed_view_mut::<IMM_DIM, 2>(0, 0).copy_from(&(-k));
            ikh[(0, 0)] += 1.0;
            ikh[(1, 1)] += 1.0;
            let p = ikh * self.modes[j].p * ikh.transpose() + k * k.transpose() * r;
            self.modes[j].p = (p + p.transpose()) * 0.5;
        }
        let best = log_l[0].max(log_l[1]);
        if !best.is_finite() {
            self.mu = c;
            return true;
        }
        let mut mu = [0.0; 2];
        for j in 0..2 {
            mu[j] = c[j] * (log_l[j] - best).exp();
        }
        self.mu = normalise(mu, self.tuning.min_mode_probability);
        true
    }
}

impl Supervised for Imm {
    fn supervision(&mut self) -> &mut Supervision {
        &mut self.sup
    }

    fn healthy(&self) -> bool {
        let (x, p) = self.combined();
        x.iter().all(|v| v.is_finite())
            && p.iter().all(|v| v.is_finite())
            && !is_runaway(&State::new(x[0], x[1], x[2].hypot(x[3]), 0.0))
            && p.cholesky().is_some()
            && self.mu.iter().all(|m| m.is_finite())
    }

    /// Keeps the (finite) speed and the last course; both modes restart alike, with the
    /// initial mode probabilities.
    fn reinitialise_at(&mut self, z: Position) {
        let (x, _) = self.combined();
        let v = if x[2].is_finite() && x[3].is_finite() {
            x[2].hypot(x[3]).min(crate::estimate::RUNAWAY_SPEED_MPS)
        } else {
            0.0
        };
        let psi = finite_or(self.last_psi_rad, 0.0);
        let m = self.initial_mode(&State::new(z.x_m, z.y_m, v, psi));
        self.modes = [m, m];
        self.mu = self.tuning.initial_mode_probabilities;
    }
}

fn normalise(mu: [f64; 2], floor: f64) -> [f64; 2] {
    let sum = mu[0] + mu[1];
    if !(sum > 0.0 && sum.is_finite()) {
        return [0.5, 0.5];
    }
    let mut m = [mu[0] / sum, mu[1] / sum];
    for v in &mut m {
        *v = v.max(floor);
    }
    let sum = m[0] + m[1];
    [m[0] / sum, m[1] / sum]
}

fn combine(modes: &[Mode; 2], mu: &[f64; 2]) -> (Vec5, Mat5) {
    let x = modes[0].x * mu[0] + modes[1].x * mu[1];
    let mut p = Mat5::zeros();
    for (m, w) in modes.iter().zip(mu) {
        let d = m.x - x;
        p += (m.p + d * d.transpose()) * *w;
    }
    (x, p)
}

/// Speed, course (unwrapped next to `psi_prev`) and the Jacobian of `[X, Y, V, psi]` with
/// respect to `[X, Y, vx, vy, omega]`.
fn polar(x: &Vec5, psi_prev: f64) -> (f64, f64, SMatrix<f64, 4, IMM_DIM>) {
    let (vx, vy) = (x[2], x[3]);
    let v = vx.hypot(vy);
    let raw = vy.atan2(vx);
    let base = if psi_prev.is_finite() { psi_prev } else { 0.0 };
    let psi = base + wrap_pi_rad(raw - base);
    let mut j = SMatrix::<f64, 4, IMM_DIM>::zeros();
    j[(0, 0)] = 1.0;
    j[(1, 1)] = 1.0;
    let v_safe = v.max(1e-6);
    j[(2, 2)] = vx / v_safe;
    j[(2, 3)] = vy / v_safe;
    j[(3, 2)] = -vy / (v_safe * v_safe);
    j[(3, 3)] = vx / (v_safe * v_safe);
    (v, psi, j)
}

/// The discrete process noise of white acceleration of intensity `q_m2_s3` on both axes over a
/// step of `h_s`, for the state `[X, Y, vx, vy, omega]` (the omega entry is left 0).
fn white_accel_noise(q_m2_s3: f64, h_s: f64) -> Mat5 {
    let (q, h) = (q_m2_s3, h_s);
    let mut qd = Mat5::zeros();
    for k in 0..2 {
        qd[(k, k)] = q * h * h * h / 3.0;
        qd[(k, k + 2)] = q * h * h / 2.0;
        qd[(k + 2, k)] = q * h * h / 2.0;
        qd[(k + 2, k + 2)] = q * h;
    }
    qd
}

impl Estimator for Imm {
    fn reset(&mut self, init: &State, t_s: f64) {
        let m = self.initial_mode(init);
        self.modes = [m, m];
        self.mu = self.tuning.initial_mode_probabilities;
        self.sup = Supervision::starting_at(init, t_s);
        self.last_psi_rad = finite_or(init.psi_rad, 0.0);
    }

    fn step_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> StateEstimate {
        let interval = if t_sim_s.is_finite() {
            (t_sim_s - self.sup.t_s).max(0.0)
        } else {
            0.0
        };
        let mut c = self.mu;
        supervision::predict_step(self, t_sim_s, |imm| {
            c = imm.mix(interval);
            imm.predict_to(t_sim_s);
        });
        // Without a measurement to update them, the mode probabilities are the predicted ones
        // (a refused measurement leaves them so too, see `update`).
        if !measurement.is_some_and(|z| z.is_finite()) {
            self.mu = c;
        }
        let t = self.tuning;
        let mut status =
            supervision::measurement_step(self, measurement, &t.acquisition, |imm, z| {
                imm.update(z, c)
            });
        let (state, cov) = self.state_and_covariance();
        if state.psi_rad.is_finite() {
            self.last_psi_rad = state.psi_rad;
        }
        let variance = [cov[(0, 0)], cov[(1, 1)], cov[(2, 2)], cov[(3, 3)]];
        supervision::health_bits(&mut status, self.sup.diverged, &variance, &t.acquisition);
        StateEstimate {
            t_sim_s,
            state,
            inputs: Inputs::ZERO,
            weights: [self.mu[MODE_CV], self.mu[MODE_CT], 0.0],
            variance,
            status,
        }
    }

    /// Mixing and mode-matched prediction on copies, combined with the predicted mode
    /// probabilities, exactly as `step_to(t_sim_s, None)` does; `None` when diverged.
    fn predict(&self, t_sim_s: f64) -> Option<PositionPrediction> {
        if self.sup.diverged || !t_sim_s.is_finite() {
            return None;
        }
        let (mut modes, c) = self.mixed((t_sim_s - self.sup.t_s).max(0.0));
        self.propagate(&mut modes, t_sim_s - self.sup.t_s);
        let (x, p) = combine(&modes, &c);
        supervision::position_prediction(t_sim_s, x[0], x[1], &position_block(&p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimateStatus;

    #[test]
    fn transition_matrix_rows_sum_to_one_and_follow_sojourn_times() {
        let t = ImmTuning::for_radar(RadarHints::new(0.1, 0.2));
        let pi = t.transition_matrix(0.1);
        for row in pi {
            assert!((row[0] + row[1] - 1.0).abs() < 1e-15);
        }
        assert!((pi[0][0] - (-0.1_f64 / 5.0).exp()).abs() < 1e-15);
        assert_eq!(t.transition_matrix(0.0), [[1.0, 0.0], [0.0, 1.0]]);
    }

    #[test]
    fn ct_prediction_rotates_the_velocity_and_matches_its_jacobian() {
        let imm = Imm::new(ImmTuning::for_radar(RadarHints::new(0.1, 0.2)));
        let x0 = Vec5::from_column_slice(&[1.0, 2.0, 8.0, -3.0, 0.4]);
        let h = 0.1;
        let step = |x: Vec5| {
            let mut m = Mode {
                x,
                p: Mat5::identity(),
            };
            imm.predict_ct(&mut m, h);
            m.x
        };
        let x1 = step(x0);
        // Speed is preserved and the course turns by omega h.
        assert!((x1[2].hypot(x1[3]) - 8.0_f64.hypot(-3.0)).abs() < 1e-12);
        let turn = wrap_pi_rad(x1[3].atan2(x1[2]) - x0[3].atan2(x0[2]));
        assert!((turn - 0.04).abs() < 1e-12);
        // Jacobian (read back from P = F F' with P0 = I is awkward): finite differences on omega.
        let e = 1e-6;
        let mut xp = x0;
        xp[4] += e;
        let mut xm = x0;
        xm[4] -= e;
        let (fp, fm) = (step(xp), step(xm));
        let mut m = Mode {
            x: x0,
            p: Mat5::zeros(),
        };
        imm.predict_ct(&mut m, h);
        // With P0 = 0, P1 = Q: check the omega column through a perturbed covariance instead.
        let mut m1 = Mode {
            x: x0,
            p: Mat5::from_diagonal(&Vec5::from_column_slice(&[0.0, 0.0, 0.0, 0.0, 1.0])),
        };
        imm.predict_ct(&mut m1, h);
        let col_from_p = (m1.p - m.p).column(4).into_owned();
        for r in 0..4 {
            let fd = (fp[r] - fm[r]) / (2.0 * e);
            // P1 - Q = F e4 e4' F' -> column 4 = F[:,4] * F[4,4] = F[:,4].
            assert!(
                (fd - col_from_p[r]).abs() < 1e-6,
                "row {r}: {fd} vs {}",
                col_from_p[r]
            );
        }
    }

    #[test]
    fn predict_is_pure_and_agrees_with_step_to() {
        let mut imm = Imm::new(ImmTuning::for_radar(RadarHints::new(0.05, 0.3)));
        imm.reset(&State::new(0.0, 0.0, 10.0, 0.0), 0.0);
        // A turn at 0.3 rad/s so that both modes and the cross terms are active.
        for k in 1..=40 {
            let t = f64::from(k) * 0.05;
            let (s, c) = (0.3 * t).sin_cos();
            imm.step_to(
                t,
                Some(Position::new(10.0 / 0.3 * s, 10.0 / 0.3 * (1.0 - c))),
            );
        }
        let before = (imm.combined(), imm.mode_probabilities());
        for t in [2.0, 2.05, 2.5] {
            let p = imm.predict(t).expect("a healthy IMM predicts");
            assert_eq!(
                (imm.combined(), imm.mode_probabilities()),
                before,
                "predict is pure"
            );
            assert!(p.has_valid_covariance(), "{:?}", p.cov_m2);
        }
        let p = imm.predict(2.05).expect("predicts");
        let e = imm.step_to(2.05, None);
        assert_eq!((p.position.x_m, p.position.y_m), (e.state.x_m, e.state.y_m));
        let (_, cov) = imm.combined();
        assert_eq!(p.cov_m2[0][0], cov[(0, 0)]);
        assert_eq!(p.cov_m2[1][1], cov[(1, 1)]);
        imm.reset(&State::new(f64::NAN, 0.0, 1.0, 0.0), 0.0);
        assert!(imm.predict(0.1).is_none());
    }

    #[test]
    fn small_turn_rate_series_is_continuous() {
        let imm = Imm::new(ImmTuning::for_radar(RadarHints::new(0.1, 0.2)));
        let go = |w: f64| {
            let mut m = Mode {
                x: Vec5::from_column_slice(&[0.0, 0.0, 10.0, 1.0, w]),
                p: Mat5::identity(),
            };
            imm.predict_ct(&mut m, 0.1);
            m
        };
        let (a, b) = (go(0.99e-3), go(1.01e-3));
        assert!((a.x - b.x).norm() < 1e-4);
        assert!((a.p - b.p).norm() < 1e-4);
    }

    #[test]
    fn non_finite_reset_reports_diverged_then_reacquires() {
        let mut imm = Imm::new(ImmTuning::for_radar(RadarHints::new(0.1, 0.1)));
        imm.reset(&State::new(f64::NAN, 0.0, 1.0, 0.0), 0.0);
        let e = imm.step_to(0.1, None);
        assert!(e.status.has(EstimateStatus::DIVERGED));
        let e = imm.step_to(0.2, Some(Position::new(3.0, 4.0)));
        assert!(e.status.has(EstimateStatus::REACQUIRED));
        assert!(!e.status.has(EstimateStatus::DIVERGED));
        assert_eq!((e.state.x_m, e.state.y_m), (3.0, 4.0));
        assert!((e.weights[0] + e.weights[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn course_is_unwrapped_across_the_branch_cut() {
        let mut imm = Imm::new(ImmTuning::for_radar(RadarHints::new(0.1, 0.1)));
        // Driving west (course pi) along y = 0 with slight wobble across the branch cut.
        imm.reset(&State::new(0.0, 0.0, 10.0, PI), 0.0);
        let mut last = PI;
        for k in 1..=30 {
            let t = k as f64 * 0.1;
            let y = if k % 2 == 0 { 0.05 } else { -0.05 };
            let e = imm.step_to(t, Some(Position::new(-10.0 * t, y)));
            assert!(
                (e.state.psi_rad - last).abs() < 0.5,
                "jump at {t}: {}",
                e.state.psi_rad
            );
            last = e.state.psi_rad;
        }
        assert!((last - PI).abs() < 0.1, "{last}");
    }
}
