//! The linear-Gaussian kinematics that the constant-velocity filter ([`crate::cv`]) and the
//! traffic IMM ([`crate::traffic_imm`]) share: a Gaussian over `[x, y, vx, vy]` (metres,
//! metres per second), position detections with per-axis variance `r`, and
//!
//! * prediction through a transition `F` and a process noise `Q`;
//! * the innovation covariance `S = H P H^T + r I` and the detection's log-likelihood;
//! * the Kalman update with one detection, and the **probabilistic data association** (PDA)
//!   update with several weighted detections and the weight of "none is the target's"
//!   (Bar-Shalom, Daum and Huang, "The probabilistic data association filter", IEEE Control
//!   Systems 2009, eqs. 36-40):
//!
//! ```text
//! nu   = sum_k beta_k (z_k - H x)                 (combined innovation)
//! x+   = x + K nu
//! P+   = beta_0 P + (1 - beta_0) (I - K H) P + K (sum_k beta_k nu_k nu_k^T - nu nu^T) K^T
//! ```
//!
//! with `K = P H^T S^-1`; with one detection of weight 1 it is the Kalman update.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};

use crate::filter::{Detection, Prediction, StateSpread, TrackInit, TrackState, WeightedDetection};

/// `[x, y, vx, vy]`.
pub type Vec4 = Vector4<f64>;
/// A 4 x 4 matrix over `[x, y, vx, vy]`.
pub type Mat4 = Matrix4<f64>;

/// The position rows of the state: `H`.
fn h() -> Matrix2x4<f64> {
    Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

/// A Gaussian over `[x, y, vx, vy]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gauss4 {
    pub x: Vec4,
    pub p: Mat4,
}

/// The constant-velocity transition over `dt_s`.
pub fn cv_transition(dt_s: f64) -> Mat4 {
    let mut f = Mat4::identity();
    f[(0, 2)] = dt_s;
    f[(1, 3)] = dt_s;
    f
}

/// The process noise of white-noise acceleration with spectral density `q` per axis,
/// (m/s^2)^2/Hz, over `dt_s` (the continuous model, so the same `q` means the same motion at
/// every scan rate).
pub fn white_accel_noise(q_m2ps3: f64, dt_s: f64) -> Mat4 {
    let (d3, d2, d1) = (dt_s.powi(3) / 3.0, dt_s * dt_s / 2.0, dt_s);
    let mut m = Mat4::zeros();
    for a in 0..2 {
        m[(a, a)] = q_m2ps3 * d3;
        m[(a, a + 2)] = q_m2ps3 * d2;
        m[(a + 2, a)] = q_m2ps3 * d2;
        m[(a + 2, a + 2)] = q_m2ps3 * d1;
    }
    m
}

/// `ln N(nu; 0, s)` for a 2-vector, or `None` when `s` is not positive definite.
pub fn log_normal2(nu: &Vector2<f64>, s: &Matrix2<f64>) -> Option<f64> {
    let det = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
    if !(s[(0, 0)] > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    let s_inv = s.try_inverse()?;
    let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
    Some(-(2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln() - 0.5 * d2)
}

impl Gauss4 {
    /// From a two-point start: the second detection's position (variance `r`), the two-point
    /// velocity with its exact variance `2 r / dt^2` (plus `q dt`) and its covariance `r / dt`
    /// with the position.
    pub fn from_two_point(init: &TrackInit, q_m2ps3: f64, r_m2: f64) -> Self {
        let dt = init.t_s - init.first_t_s;
        let vx = (init.second.x_m - init.first.x_m) / dt;
        let vy = (init.second.y_m - init.first.y_m) / dt;
        let pv = 2.0 * r_m2 / (dt * dt) + q_m2ps3 * dt;
        let pc = r_m2 / dt;
        let p = Mat4::new(
            r_m2, 0.0, pc, 0.0, //
            0.0, r_m2, 0.0, pc, //
            pc, 0.0, pv, 0.0, //
            0.0, pc, 0.0, pv,
        );
        Self {
            x: Vec4::new(init.second.x_m, init.second.y_m, vx, vy),
            p,
        }
    }

    /// `F x`, `F P F^T + Q`.
    pub fn predicted(&self, f: &Mat4, q: &Mat4) -> Self {
        Self {
            x: f * self.x,
            p: f * self.p * f.transpose() + q,
        }
    }

    /// The innovation covariance of a position detection with per-axis variance `r_m2`.
    pub fn innovation_cov(&self, r_m2: f64) -> Matrix2<f64> {
        self.p.fixed_view::<2, 2>(0, 0).into_owned() + Matrix2::identity() * r_m2
    }

    /// The position and innovation covariance a tracker gates with.
    pub fn prediction(&self, r_m2: f64) -> Prediction {
        let s = self.innovation_cov(r_m2);
        Prediction {
            x_m: self.x[0],
            y_m: self.x[1],
            innovation_cov_m2: Some([[s[(0, 0)], s[(0, 1)]], [s[(1, 0)], s[(1, 1)]]]),
        }
    }

    /// `z - H x`.
    pub fn innovation(&self, z: &Detection) -> Vector2<f64> {
        Vector2::new(z.x_m - self.x[0], z.y_m - self.x[1])
    }

    /// `ln N(z; H x, S)`, or `None` when `S` is not positive definite.
    pub fn log_likelihood(&self, z: &Detection, r_m2: f64) -> Option<f64> {
        log_normal2(&self.innovation(z), &self.innovation_cov(r_m2))
    }

    /// The gain `K = P H^T S^-1`, or `None` when `S` is singular.
    fn gain(&self, r_m2: f64) -> Option<Matrix4x2<f64>> {
        let s_inv = self.innovation_cov(r_m2).try_inverse()?;
        Some(self.p * h().transpose() * s_inv)
    }

    /// The Kalman update with one detection (unchanged when `S` is singular).
    pub fn update(&mut self, z: &Detection, r_m2: f64) {
        self.pda_update(
            &[WeightedDetection {
                detection: *z,
                weight: 1.0,
            }],
            0.0,
            r_m2,
        );
    }

    /// The PDA update (module docs): `hyps` the detections with their association weights,
    /// `beta_miss` the weight of none; the weights should sum to 1 (they are normalised).
    pub fn pda_update(&mut self, hyps: &[WeightedDetection], beta_miss: f64, r_m2: f64) {
        let total = beta_miss + hyps.iter().map(|h| h.weight).sum::<f64>();
        if hyps.is_empty() || !(total > 0.0 && total.is_finite()) {
            return;
        }
        let Some(k) = self.gain(r_m2) else {
            return;
        };
        let b0 = beta_miss / total;
        let mut nu = Vector2::zeros();
        let mut spread = Matrix2::zeros();
        for hyp in hyps {
            let b = hyp.weight / total;
            let nu_k = self.innovation(&hyp.detection);
            nu += nu_k * b;
            spread += nu_k * nu_k.transpose() * b;
        }
        let i_kh = Mat4::identity() - k * h();
        let p_c = i_kh * self.p * i_kh.transpose() + k * Matrix2::identity() * r_m2 * k.transpose();
        let p_tilde = k * (spread - nu * nu.transpose()) * k.transpose();
        self.x += k * nu;
        self.p = self.p * b0 + p_c * (1.0 - b0) + p_tilde;
        self.p = (self.p + self.p.transpose()) * 0.5;
    }

    /// Position, speed and heading.
    pub fn track_state(&self) -> TrackState {
        TrackState {
            x_m: self.x[0],
            y_m: self.x[1],
            v_mps: self.x[2].hypot(self.x[3]),
            psi_rad: self.x[3].atan2(self.x[2]),
        }
    }

    /// The position covariance and the speed and heading sigmas, to first order (speed and
    /// heading are `|v|` and `atan2(vy, vx)`; at standstill the heading sigma is pi).
    pub fn spread(&self) -> StateSpread {
        let (vx, vy) = (self.x[2], self.x[3]);
        let v = vx.hypot(vy);
        let pv = self.p.fixed_view::<2, 2>(2, 2).into_owned();
        let (v_var, psi_sigma) = if v > 1e-9 {
            let jv = Vector2::new(vx / v, vy / v);
            let jpsi = Vector2::new(-vy / (v * v), vx / (v * v));
            let psi_var = (jpsi.transpose() * pv * jpsi)[(0, 0)];
            (
                (jv.transpose() * pv * jv)[(0, 0)],
                psi_var.max(0.0).sqrt().min(std::f64::consts::PI),
            )
        } else {
            (pv.trace(), std::f64::consts::PI)
        };
        StateSpread {
            var_x_m2: self.p[(0, 0)],
            var_y_m2: self.p[(1, 1)],
            cov_xy_m2: 0.5 * (self.p[(0, 1)] + self.p[(1, 0)]),
            v_sigma_mps: v_var.max(0.0).sqrt(),
            psi_sigma_rad: psi_sigma,
        }
    }

    /// The moment-matched Gaussian of a mixture (weights summing to 1).
    pub fn mixture(parts: &[Gauss4], weights: &[f64]) -> Gauss4 {
        let x: Vec4 = parts
            .iter()
            .zip(weights)
            .fold(Vec4::zeros(), |acc, (g, &w)| acc + g.x * w);
        let p = parts
            .iter()
            .zip(weights)
            .fold(Mat4::zeros(), |acc, (g, &w)| {
                let d = g.x - x;
                acc + (g.p + d * d.transpose()) * w
            });
        Gauss4 { x, p }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g() -> Gauss4 {
        Gauss4 {
            x: Vec4::new(0.0, 0.0, 10.0, 0.0),
            p: Mat4::from_diagonal(&Vec4::new(1.0, 2.0, 4.0, 4.0)),
        }
    }

    #[test]
    fn one_detection_of_weight_one_is_the_kalman_update() {
        let z = Detection::new(1.0, -1.0);
        let mut a = g();
        a.update(&z, 0.25);
        // Scalar per axis (P diagonal): K = P / (P + r).
        assert!((a.x[0] - 1.0 / 1.25).abs() < 1e-12);
        assert!((a.x[1] - (-2.0 / 2.25)).abs() < 1e-12);
        assert!((a.p[(0, 0)] - 0.25 / 1.25).abs() < 1e-12);
    }

    #[test]
    fn pda_with_a_certain_miss_changes_nothing_and_splits_between_two_detections() {
        let mut a = g();
        let hyps = [
            WeightedDetection {
                detection: Detection::new(1.0, 0.0),
                weight: 0.5,
            },
            WeightedDetection {
                detection: Detection::new(-1.0, 0.0),
                weight: 0.5,
            },
        ];
        a.pda_update(&hyps[..0], 1.0, 0.25);
        assert_eq!(a, g());
        a.pda_update(&hyps, 0.0, 0.25);
        // The mean moves by the mean innovation (0) but the spread term widens P beyond the
        // Kalman posterior.
        assert!(a.x[0].abs() < 1e-12);
        let mut k = g();
        k.update(&Detection::new(0.0, 0.0), 0.25);
        assert!(a.p[(0, 0)] > k.p[(0, 0)]);
    }

    #[test]
    fn the_log_likelihood_is_the_bivariate_normal() {
        let s = Matrix2::new(2.0, 0.0, 0.0, 0.5);
        let ll = log_normal2(&Vector2::new(1.0, 0.0), &s).unwrap();
        let expected = -(2.0 * std::f64::consts::PI).ln() - 0.5 * 1.0f64.ln() - 0.25;
        assert!((ll - expected).abs() < 1e-12);
        assert!(log_normal2(&Vector2::zeros(), &Matrix2::zeros()).is_none());
    }
}
