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

use nalgebra::{Matrix2, Matrix2x4, Matrix4, SMatrix, SVector, Vector2, Vector3, Vector4};

use crate::filter::{
    Detection, PolarObs, PredictedState, Prediction, StateSpread, TrackInit, TrackState,
    WeightedDetection,
};

/// `[x, y, vx, vy]`.
pub type Vec4 = Vector4<f64>;
/// A 4 x 4 matrix over `[x, y, vx, vy]`.
pub type Mat4 = Matrix4<f64>;

/// The position rows of the state: `H`.
fn h() -> Matrix2x4<f64> {
    Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

/// The product `a b` of fixed-size matrices, each element summed over `k` in order from its
/// first term, as nalgebra's own product sums it (so the result is the same to the bit), but in
/// loops of fixed length that the compiler unrolls, where nalgebra's generic product runs
/// strided column loops (a sixth of a scan's time went there).
#[inline]
pub fn mul<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| {
        let mut sum = a[(i, 0)] * b[(0, j)];
        for k in 1..K {
            sum += a[(i, k)] * b[(k, j)];
        }
        sum
    })
}

/// The product `a b^T` ([`mul`] of `a` and the transpose of `b`, without making it).
#[inline]
pub fn mul_t<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, C, K>,
) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| {
        let mut sum = a[(i, 0)] * b[(j, 0)];
        for k in 1..K {
            sum += a[(i, k)] * b[(j, k)];
        }
        sum
    })
}

/// A Gaussian over `[x, y, vx, vy]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gauss4 {
    /// The mean `[x, y, vx, vy]` (m, m/s).
    pub x: Vec4,
    /// The covariance.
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

/// A polar detection's measurement function at state `x`: `[range, azimuth, range rate]`
/// seen from the radar at `(sx, sy)` (azimuth in the world frame), and its Jacobian.
///
/// ```text
/// r = |p - s|,  az = atan2(dy, dx),  rr = (dx vx + dy vy) / r
/// dr/dp = (dx, dy) / r,  daz/dp = (-dy, dx) / r^2,
/// drr/dp = (v - rr (dx, dy) / r) / r,  drr/dv = (dx, dy) / r
/// ```
///
/// `None` at the radar's own position (r = 0), where the azimuth has no derivative.
pub fn polar_model(x: &Vec4, sx: f64, sy: f64) -> Option<(Vector3<f64>, SMatrix<f64, 3, 4>)> {
    let (dx, dy, vx, vy) = (x[0] - sx, x[1] - sy, x[2], x[3]);
    let r = dx.hypot(dy);
    if !(r > 1e-6 && r.is_finite()) {
        return None;
    }
    let rr = (dx * vx + dy * vy) / r;
    let h = Vector3::new(r, dy.atan2(dx), rr);
    #[rustfmt::skip]
    let jac = SMatrix::<f64, 3, 4>::new(
        dx / r, dy / r, 0.0, 0.0,
        -dy / (r * r), dx / (r * r), 0.0, 0.0,
        (vx - rr * dx / r) / r, (vy - rr * dy / r) / r, dx / r, dy / r,
    );
    Some((h, jac))
}

/// `a` wrapped into `(-pi, pi]`.
fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// The noise covariance of a polar measurement.
fn polar_noise(o: &PolarObs) -> SMatrix<f64, 3, 3> {
    SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(
        o.sigma_range_m.powi(2),
        o.sigma_azimuth_rad.powi(2),
        o.sigma_range_rate_mps.powi(2),
    ))
}

/// A polar detection's innovation `z - h(x)` (azimuth wrapped) and its covariance
/// `S = H P H^T + R` against the predicted state `g` ([`polar_model`]); `None` where the
/// model has no Jacobian.
pub fn polar_innovation(
    g: &PredictedState,
    o: &PolarObs,
) -> Option<(Vector3<f64>, SMatrix<f64, 3, 3>)> {
    let x = Vec4::from_column_slice(&g.x);
    let p = Mat4::from_fn(|i, j| g.p[i][j]);
    let (h, jac) = polar_model(&x, o.sensor_x_m, o.sensor_y_m)?;
    let nu = polar_residual(o, &h);
    Some((nu, jac * p * jac.transpose() + polar_noise(o)))
}

/// `z - h` of a polar detection, the azimuth wrapped.
fn polar_residual(o: &PolarObs, h: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        o.range_m - h[0],
        wrap_pi(o.azimuth_rad - h[1]),
        o.range_rate_mps - h[2],
    )
}

/// `ln N(nu; 0, s)` for a `D`-vector, or `None` when `s` is not positive definite.
pub fn log_normal<const D: usize>(nu: &SVector<f64, D>, s: &SMatrix<f64, D, D>) -> Option<f64> {
    let chol = s.cholesky()?;
    let d2 = nu.dot(&chol.solve(nu));
    let log_det: f64 = 2.0 * chol.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
    Some(-0.5 * D as f64 * (2.0 * std::f64::consts::PI).ln() - 0.5 * log_det - 0.5 * d2)
}

/// `ln N(nu; 0, s)` for a 2-vector, or `None` when `s` is not positive definite.
pub fn log_normal2(nu: &Vector2<f64>, s: &Matrix2<f64>) -> Option<f64> {
    let det = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
    if !(s[(0, 0)] > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    let s_inv = s.try_inverse()?;
    let d2 = mul(&mul(&nu.transpose(), &s_inv), nu)[(0, 0)];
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

    /// From one detection: its position (variance `pos_var_m2` per axis) and a velocity of
    /// mean zero and variance `v_var_m2ps2` per axis, uncorrelated (a birth from a Poisson
    /// intensity that knows nothing of the target's motion).
    pub fn from_point(z: &Detection, pos_var_m2: f64, v_var_m2ps2: f64) -> Self {
        Self {
            x: Vec4::new(z.x_m, z.y_m, 0.0, 0.0),
            p: Mat4::from_diagonal(&Vec4::new(pos_var_m2, pos_var_m2, v_var_m2ps2, v_var_m2ps2)),
        }
    }

    /// `F x`, `F P F^T + Q`.
    pub fn predicted(&self, f: &Mat4, q: &Mat4) -> Self {
        Self {
            x: mul(f, &self.x),
            p: mul_t(&mul(f, &self.p), f) + q,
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
            state: Some(PredictedState {
                x: [self.x[0], self.x[1], self.x[2], self.x[3]],
                p: std::array::from_fn(|i| std::array::from_fn(|j| self.p[(i, j)])),
            }),
        }
    }

    /// `z - H x`.
    pub fn innovation(&self, z: &Detection) -> Vector2<f64> {
        Vector2::new(z.x_m - self.x[0], z.y_m - self.x[1])
    }

    /// `ln N(z; h(x), S)` (a position detection, or a polar one in its measurement space),
    /// or `None` when `S` is not positive definite.
    pub fn log_likelihood(&self, z: &Detection, r_m2: f64) -> Option<f64> {
        match &z.polar {
            None => log_normal2(&self.innovation(z), &self.innovation_cov(r_m2)),
            Some(o) => {
                let (h, jac) = polar_model(&self.x, o.sensor_x_m, o.sensor_y_m)?;
                let s = jac * self.p * jac.transpose() + polar_noise(o);
                log_normal(&polar_residual(o, &h), &s)
            }
        }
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
    /// Position detections update with `H` the position rows and `R = r I`; polar ones (all
    /// of one scan are of one radar) with the EKF linearisation at the prediction
    /// ([`polar_model`]) and their own noise.
    pub fn pda_update(&mut self, hyps: &[WeightedDetection], beta_miss: f64, r_m2: f64) {
        let Some(first) = hyps.first() else {
            return;
        };
        match first.detection.polar {
            None => {
                let r = Matrix2::identity() * r_m2;
                let x = self.x;
                self.pda_linear(hyps, beta_miss, &h(), &r, |d| {
                    Vector2::new(d.x_m - x[0], d.y_m - x[1])
                });
            }
            Some(o) => {
                let Some((hx, jac)) = polar_model(&self.x, o.sensor_x_m, o.sensor_y_m) else {
                    return;
                };
                let r = polar_noise(&o);
                self.pda_linear(hyps, beta_miss, &jac, &r, |d| match &d.polar {
                    Some(o) => polar_residual(o, &hx),
                    None => Vector3::repeat(f64::NAN),
                });
            }
        }
    }

    /// The PDA update of the module docs with measurement matrix `hm`, noise `r` and the
    /// innovation of each detection; unchanged when `S` is singular or an innovation is not
    /// finite.
    fn pda_linear<const D: usize>(
        &mut self,
        hyps: &[WeightedDetection],
        beta_miss: f64,
        hm: &SMatrix<f64, D, 4>,
        r: &SMatrix<f64, D, D>,
        innovation: impl Fn(&Detection) -> SVector<f64, D>,
    ) {
        let total = beta_miss + hyps.iter().map(|h| h.weight).sum::<f64>();
        if hyps.is_empty() || !(total > 0.0 && total.is_finite()) {
            return;
        }
        let s = mul_t(&mul(hm, &self.p), hm) + r;
        let Some(s_inv) = s.try_inverse() else {
            return;
        };
        let k = mul(&mul_t(&self.p, hm), &s_inv);
        let b0 = beta_miss / total;
        let mut nu = SVector::<f64, D>::zeros();
        let mut spread = SMatrix::<f64, D, D>::zeros();
        for hyp in hyps {
            let b = hyp.weight / total;
            let nu_k = innovation(&hyp.detection);
            if !nu_k.iter().all(|v| v.is_finite()) {
                return;
            }
            nu += nu_k * b;
            spread += mul_t(&nu_k, &nu_k) * b;
        }
        let i_kh = Mat4::identity() - mul(&k, hm);
        let p_c = mul_t(&mul(&i_kh, &self.p), &i_kh) + mul_t(&mul(&k, r), &k);
        let p_tilde = mul_t(&mul(&k, &(spread - mul_t(&nu, &nu))), &k);
        self.x += mul(&k, &nu);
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
                acc + (g.p + mul_t(&d, &d)) * w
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
    fn the_polar_jacobian_matches_finite_differences() {
        for (x, sx, sy) in [
            (Vec4::new(30.0, -12.0, 8.0, 3.0), 0.0, 0.0),
            (Vec4::new(-5.0, 140.0, -14.0, 0.5), 30.0, 30.0),
            (Vec4::new(2.0, 1.0, 0.0, 0.0), 0.0, 0.0),
        ] {
            let (_, jac) = polar_model(&x, sx, sy).expect("away from the radar");
            for j in 0..4 {
                let step = 1e-6;
                let (mut hi, mut lo) = (x, x);
                hi[j] += step;
                lo[j] -= step;
                let (h_hi, _) = polar_model(&hi, sx, sy).unwrap();
                let (h_lo, _) = polar_model(&lo, sx, sy).unwrap();
                for i in 0..3 {
                    let mut d = h_hi[i] - h_lo[i];
                    if i == 1 {
                        d = wrap_pi(d);
                    }
                    let fd = d / (2.0 * step);
                    assert!(
                        (fd - jac[(i, j)]).abs() < 1e-6 * (1.0 + fd.abs()),
                        "d h{i} / d x{j}: {fd} by differences, {} by the Jacobian",
                        jac[(i, j)]
                    );
                }
            }
        }
        assert!(polar_model(&Vec4::new(1.0, 1.0, 3.0, 0.0), 1.0, 1.0).is_none());
    }

    #[test]
    fn a_polar_update_moves_the_state_towards_the_measurement() {
        // A target at (50, 0) moving at 10 m/s along +x, seen from the origin at 51 m, 0 rad,
        // receding at 9 m/s: range and range rate pull x and vx.
        let mut g = Gauss4 {
            x: Vec4::new(50.0, 0.0, 10.0, 0.0),
            p: Mat4::identity(),
        };
        let obs = PolarObs {
            sensor_x_m: 0.0,
            sensor_y_m: 0.0,
            range_m: 51.0,
            azimuth_rad: 0.0,
            range_rate_mps: 9.0,
            sigma_range_m: 0.5,
            sigma_azimuth_rad: 0.01,
            sigma_range_rate_mps: 0.2,
        };
        g.update(&Detection::polar(obs), 0.25);
        assert!(g.x[0] > 50.5 && g.x[0] < 51.0, "{}", g.x[0]);
        assert!(g.x[2] < 9.5 && g.x[2] > 9.0, "{}", g.x[2]);
        assert!(g.x[1].abs() < 1e-9 && g.x[3].abs() < 1e-9);
        assert!(g.p[(2, 2)] < 0.1, "the range rate pins vx: {}", g.p[(2, 2)]);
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
