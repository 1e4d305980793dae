//! The discrete-time Youla design of `ycoo-robust` ([`crate::ycoo_robust`],
//! `RobustDesign::Discrete`): `G_c(z)` designed directly for the model copy sampled at the radar
//! period, the closed loop chosen H2-optimally (the steady-state Kalman predictor of the
//! unknown-input model), and the loop's own error covariance.
//!
//! **Channels.** The error is rotated into the estimated body frame (as in the continuous design),
//! and the linearised kinematic bicycle at `psi = 0`, speed `V`, splits into two decoupled
//! channels, each "position driven through two integrators by an unknown input":
//!
//! | channel | truth state `x` | continuous `A` (`x' = A x + e3 w`) | input `u` of the model copy |
//! |---|---|---|---|
//! | lateral | `[Y, psi, delta_f]` | `Y' = V psi + V k delta`, `psi' = (V/L) delta` (`k = l_r/L`) | `delta_f` |
//! | longitudinal | `[X, V, a]` | `X' = V`, `V' = a` | `a` |
//!
//! The unknown input is a random walk (white steering rate of intensity `q_steer` rad^2/s^3, white
//! jerk `q_jerk` m^2/s^5: the manoeuvre intensities, the same numbers the EKF assumes), the
//! position is measured every `T` with per-axis variance `sigma^2`. The model copy is the first two
//! states with the input held over the radar period (exact ZOH, `F2`, `G2`), so its plant is
//! `P(z) = (b1 z + b0) / (z - 1)^2` with one zero `z0 = -b0 / b1`: lateral
//! `z0 = (1 - pT/2) / (1 + pT/2)`, `p = V / l_r`, always inside the unit circle; longitudinal
//! `z0 = -1` (the ZOH zero of a double integrator).
//!
//! **Youla parameterisation at the radar period.** Every stabilising `G_c` gives a complementary
//! sensitivity `T = P G_c / (1 + P G_c)` with `1 - T` divisible by `(z - 1)^2` (the model copy's
//! two integrators; a third factor, i.e. an integrator in `G_c`, makes the loop type 3: constant
//! steering and constant acceleration are tracked without error) and, if `z0` is on the unit
//! circle, `T(z0) = 0`. Conversely any such `T` gives `G_c = T / (P (1 - T))`. The `T` chosen is
//! H2-optimal for the model above:
//!
//! * **Lateral: the steady-state Kalman predictor.** With `L` the predictor gain of the discrete
//!   algebraic Riccati equation (DARE) of `(F, H, Q, sigma^2)`, `T_KF = H (zI - F + LH)^-1 L` and
//!   `1 - T_KF = (z - 1)^3 / D(z)`, `D = det(zI - F + LH)` (matrix determinant lemma). `z0` is
//!   stable, so `G_c` may cancel it: `G_c = (D - (z - 1)^3) / (b1 (z - 1)(z - z0))`. At the radar
//!   instants the model copy's position prediction is then **exactly** the Kalman predictor's
//!   (for the linearised model): no other linear observer of these measurements has a smaller
//!   prediction error variance.
//! * **Longitudinal: the Kalman poles plus one.** `z0 = -1` cannot be cancelled (a controller pole
//!   on the unit circle), so `T = (z + 1) M / D4`, `D4 = D (z - p4)`, `1 - T = (z - 1)^3 (z - r) /
//!   D4`: four interpolation conditions fix `M` and `r`, and `p4` is the one free parameter, chosen
//!   on a grid to minimise the H2 norm of the prediction error (noise and jerk together, from the
//!   closed-loop covariance below). Then `G_c = M / (b1 (z - 1)(z - r))`.
//!
//! Both channels end in the same form, `G_c = (m2 z^2 + m1 z + m0) / (b1 (z - 1)(z - c))`, which
//! runs as the difference equation `u_k = (1 + c) u_{k-1} - c u_{k-2} + (m2 e_k + m1 e_{k-1} +
//! m0 e_{k-2}) / b1` ([`ChannelCoeffs::step`]). Its states are past inputs and past errors, so
//! (a) feeding back the *clamped* input is the anti-windup (the velocity form of a PID), and
//! (b) coefficients can change *slowly* without a bump: the lateral design depends on `V` and is
//! tabulated on a speed grid ([`LateralSchedule`]) and interpolated at a **low-passed** speed
//! estimate. Not at the model copy's instantaneous speed: that one carries the longitudinal
//! loop's per-sample noise, the coefficients then change at every sample (the pole `c` multiplies
//! `u_{k-1} - u_{k-2}`, of the order of a radian at 1 kHz) and the input integrator accumulates
//! the changes; measured at 1 kHz with sigma 0.3 m: psi RMS 13 deg against the 1.3 deg of the
//! loop's own covariance, 1.0 deg once scheduled on the low-passed speed
//! (`RobustTuning::speed_schedule_tau_s`, docs/robust-ycoo.md). The closed-loop poles are the
//! Kalman poles (and `p4`), inside the unit circle at any share of Nyquist: the bandwidth is limited by the noise and the manoeuvre
//! intensity, no longer by a `w T <= 0.3` rule.
//!
//! **Closed-loop covariance.** With `d` the unknown input, the stationary coordinates
//! `z = [eps_p, eps_v, d_k - u_{k-1}, d_k - u_{k-2}, e_{k-1}, e_{k-2}]` (`eps` = truth minus model
//! copy) obey `z+ = A_cl z + B_w w + B_n n`, and the discrete Lyapunov equation gives the exact
//! steady-state covariance of the loop's prediction error (for the linearised model). From it:
//! the a-posteriori correction of position and of the second state (`psi` laterally, `V`
//! longitudinally) by the current innovation, `K = Sigma H' / (H Sigma H' + sigma^2)` (a linear
//! MMSE correction with the loop's own prior; it is only reported, never fed back), and the
//! posterior covariance of `[eps_p, eps_v, d - u_k]` ([`ChannelCoeffs::post_cov`]), which the
//! estimator propagates open-loop with the truth model for predictions and coasts.
//!
//! **The loop's error filter** ([`ErrorFilterState`]). The loop is H2-optimal on position only:
//! the model copy's second state is fixed by its input sequence. A steady-state Kalman filter of
//! the closed-loop error system above, run on the loop's innovations, gives `E[z_k | e_0..e_k]`;
//! the model copy plus it is the Kalman filter's estimate of the linearised model on every state
//! (the innovations are causally equivalent to the measurements). Its gains and variances are
//! tabulated with the design ([`ChannelCoeffs::err_gain`], [`ChannelCoeffs::err_var`]); the
//! estimator reports it (`RobustTuning::loop_error_filter`) and feeds nothing back.

use nalgebra::{Matrix2, Matrix3, SMatrix, Vector3};
use vehicle::KinematicBicycle;

type Mat6 = SMatrix<f64, 6, 6>;

/// Smallest measurement variance used in a design (m^2): a noise-free hint is a 1 um radar.
pub const MIN_MEAS_VAR_M2: f64 = 1e-12;
/// Speed grid of the lateral schedule (m/s): geometric from the first to the second.
pub const V_GRID_MIN_MPS: f64 = 1.0;
/// Largest speed of the lateral grid, m/s.
pub const V_GRID_MAX_MPS: f64 = 60.0;
/// Points of the lateral speed grid.
pub const V_GRID_POINTS: usize = 48;

/// Why a discrete design failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum DiscreteDesignError {
    /// A design input out of range (which one).
    #[error("invalid design input: {0}")]
    Input(&'static str),
    /// The Riccati iteration did not converge (where).
    #[error("the Riccati equation did not converge ({0})")]
    Riccati(&'static str),
    /// The Lyapunov iteration did not converge.
    #[error("the Lyapunov equation did not converge (closed loop not stable?)")]
    Lyapunov,
}

/// One channel of the truth: `x = [p, s, d]`, `p' = a01 s + a02 d`, `s' = a12 d`, `d' = w`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelModel {
    /// `a01` of the channel model.
    pub a01: f64,
    /// `a02` of the channel model.
    pub a02: f64,
    /// `a12` of the channel model.
    pub a12: f64,
    /// Intensity of the white noise driving `d`.
    pub q: f64,
}

impl ChannelModel {
    /// The lateral channel at speed `v_mps` with steering-rate intensity `q_steer`.
    pub fn lateral(model: &KinematicBicycle, v_mps: f64, q_steer: f64) -> Self {
        let l = model.wheelbase_m;
        Self {
            a01: v_mps,
            a02: v_mps * model.lr_m / l,
            a12: v_mps / l,
            q: q_steer,
        }
    }

    /// The longitudinal channel with jerk intensity `q_jerk`.
    pub fn longitudinal(q_jerk: f64) -> Self {
        Self {
            a01: 1.0,
            a02: 0.0,
            a12: 1.0,
            q: q_jerk,
        }
    }

    /// Exact discretisation over `tau_s`: `(F, Q)` (A is nilpotent, the integrals are closed form).
    pub fn discretise(&self, tau_s: f64) -> (Matrix3<f64>, Matrix3<f64>) {
        let t = tau_s;
        let f = Matrix3::new(
            1.0,
            self.a01 * t,
            self.a02 * t + 0.5 * self.a01 * self.a12 * t * t,
            0.0,
            1.0,
            self.a12 * t,
            0.0,
            0.0,
            1.0,
        );
        // g(s) = exp(A s) e3 = [c1 s + c2 s^2, a12 s, 1]
        let (c1, c2, a) = (self.a02, 0.5 * self.a01 * self.a12, self.a12);
        let (t2, t3, t4, t5) = (t * t, t * t * t, t.powi(4), t.powi(5));
        let q00 = c1 * c1 * t3 / 3.0 + c1 * c2 * t4 / 2.0 + c2 * c2 * t5 / 5.0;
        let q01 = a * (c1 * t3 / 3.0 + c2 * t4 / 4.0);
        let q02 = c1 * t2 / 2.0 + c2 * t3 / 3.0;
        let q11 = a * a * t3 / 3.0;
        let q12 = a * t2 / 2.0;
        let q22 = t;
        let q = Matrix3::new(q00, q01, q02, q01, q11, q12, q02, q12, q22) * self.q;
        (f, q)
    }
}

/// The controller of one channel and what the closed-loop analysis gives for it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelCoeffs {
    /// `G_c = (m2 z^2 + m1 z + m0) / (b1 (z - 1)(z - c))`, stored as `beta = m / b1`.
    pub c: f64,
    /// `beta0 = m0 / b1`.
    pub beta0: f64,
    /// `beta1 = m1 / b1`.
    pub beta1: f64,
    /// `beta2 = m2 / b1`.
    pub beta2: f64,
    /// A-posteriori gains on the current innovation for `[p, s]` (reported only).
    pub k_post: [f64; 2],
    /// Prior (prediction) error covariance of `[p, s]` at a radar instant.
    pub prior_cov: [[f64; 2]; 2],
    /// Posterior covariance of `[p - p_hat, s - s_hat, d - u]` after the correction.
    pub post_cov: [[f64; 3]; 3],
    /// Covariance of `[p - p_model, s - s_model, d - u]` just after a step, the model copy not
    /// corrected (what a prediction of the model copy starts from).
    pub pred_cov: [[f64; 3]; 3],
    /// The loop's error filter ([`ErrorFilterState`]): gain of the filtered estimate of `z` on
    /// the innovation's surprise `nu = e - z1_pred`.
    pub err_gain: [f64; 6],
    /// `E[n | nu] / nu = sigma^2 / (Sigma_f,11 + sigma^2)`: the part of the surprise that is
    /// measurement noise, which enters the next `z` through `B_n`.
    pub err_noise_gain: f64,
    /// Variances of `[p, s]` after the error filter's estimate (the posterior variances of the
    /// reported output).
    pub err_var: [f64; 2],
}

/// Past inputs and errors of one channel's difference equation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelState {
    /// The input one step ago.
    pub u1: f64,
    /// The input two steps ago.
    pub u2: f64,
    /// The error one step ago.
    pub e1: f64,
    /// The error two steps ago.
    pub e2: f64,
}

impl ChannelState {
    /// Negates every state (the forward-motion flip: error and input change sign together).
    pub fn negate(&mut self) {
        self.u1 = -self.u1;
        self.u2 = -self.u2;
        self.e1 = -self.e1;
        self.e2 = -self.e2;
    }
}

impl ChannelCoeffs {
    /// The unclamped output for error `e` (the state is not changed).
    #[inline]
    pub fn output(&self, st: &ChannelState, e: f64) -> f64 {
        (1.0 + self.c) * st.u1 - self.c * st.u2
            + self.beta0 * e
            + self.beta1 * st.e1
            + self.beta2 * st.e2
    }

    /// One step: output clamped to `[lo, hi]`; the clamped value is what the state remembers
    /// (anti-windup). A non-finite output leaves the state as it was and returns the last input.
    #[inline]
    pub fn step(&self, st: &mut ChannelState, e: f64, lo: f64, hi: f64) -> f64 {
        let raw = self.output(st, e);
        if !(raw.is_finite() && e.is_finite()) {
            return st.u1;
        }
        let u = raw.clamp(lo, hi);
        st.u2 = st.u1;
        st.u1 = u;
        st.e2 = st.e1;
        st.e1 = e;
        u
    }

    /// Linear interpolation between two designs (`w` in [0, 1] towards `b`).
    pub fn lerp(&self, b: &ChannelCoeffs, w: f64) -> ChannelCoeffs {
        let l = |x: f64, y: f64| x + w * (y - x);
        let mut out = *self;
        out.c = l(self.c, b.c);
        out.beta0 = l(self.beta0, b.beta0);
        out.beta1 = l(self.beta1, b.beta1);
        out.beta2 = l(self.beta2, b.beta2);
        for i in 0..2 {
            out.k_post[i] = l(self.k_post[i], b.k_post[i]);
            for j in 0..2 {
                out.prior_cov[i][j] = l(self.prior_cov[i][j], b.prior_cov[i][j]);
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                out.post_cov[i][j] = l(self.post_cov[i][j], b.post_cov[i][j]);
                out.pred_cov[i][j] = l(self.pred_cov[i][j], b.pred_cov[i][j]);
            }
        }
        for i in 0..6 {
            out.err_gain[i] = l(self.err_gain[i], b.err_gain[i]);
        }
        out.err_noise_gain = l(self.err_noise_gain, b.err_noise_gain);
        out.err_var = [
            l(self.err_var[0], b.err_var[0]),
            l(self.err_var[1], b.err_var[1]),
        ];
        out
    }
}

/// The steady-state Kalman filter of one channel's closed-loop error system
/// `z+ = A_cl z + B_w w + B_n n`, `e = z1 + n` ([`closed_loop_matrices`]), run on the loop's
/// innovations. The loop's innovations are a causal, causally invertible function of the
/// measurements (`y_k = e_k + y_hat_k(e_0..e_{k-1})`), so the model copy plus this filter's
/// estimate of its error `E[z_k | e_0..e_k]` is the MMSE estimate of the truth for the
/// linearised model: the Kalman filter's, on every state, although the loop itself is optimal
/// only on position. It only changes what is reported; nothing is fed back into the loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorFilterState {
    /// `E[z_k | e_0..e_{k-1}]`, the predicted loop error at the next radar instant.
    pub z_pred: [f64; 6],
}

impl ErrorFilterState {
    /// The filtered estimate `E[z_k | e_0..e_k]` for innovation `e` with the gains of `k`, and
    /// the surprise `nu = e - z1_pred` (the state is not changed).
    #[inline]
    pub fn filtered(&self, k: &ChannelCoeffs, e: f64) -> ([f64; 6], f64) {
        let nu = e - self.z_pred[0];
        let mut zf = self.z_pred;
        for (z, g) in zf.iter_mut().zip(k.err_gain) {
            *z += g * nu;
        }
        (zf, nu)
    }

    /// Moves to the next radar instant after the loop stepped with the controller `k` on plant
    /// `ch` at period `t_s`: `z_pred = A_cl z_f + B_n E[n | nu]`. A non-finite result restarts
    /// the filter at zero (the stationary mean).
    pub fn advance(
        &mut self,
        ch: &ChannelModel,
        t_s: f64,
        k: &ChannelCoeffs,
        zf: &[f64; 6],
        nu: f64,
    ) {
        let (a, _, bn) = closed_loop_matrices(ch, t_s, k);
        let zf = SMatrix::<f64, 6, 1>::from_column_slice(zf);
        let next = a * zf + bn * (k.err_noise_gain * nu);
        if next.iter().all(|v| v.is_finite()) {
            self.z_pred.copy_from_slice(next.as_slice());
        } else {
            *self = Self::default();
        }
    }

    /// Negates the estimate (the forward-motion flip negates the body-frame errors).
    pub fn negate(&mut self) {
        for z in &mut self.z_pred {
            *z = -*z;
        }
    }
}

/// Steady-state prior covariance of the Kalman filter of `(F, H = [1 0 0], Q, r)`, by the
/// structure-preserving doubling algorithm (quadratic convergence).
pub fn dare_prior(
    f: &Matrix3<f64>,
    q: &Matrix3<f64>,
    r: f64,
) -> Result<Matrix3<f64>, DiscreteDesignError> {
    dare_doubling(f, q, r)
}

/// [`dare_prior`] for any state dimension `N` (the measurement is the first state).
fn dare_doubling<const N: usize>(
    f: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    r: f64,
) -> Result<SMatrix<f64, N, N>, DiscreteDesignError> {
    // control form X = A' X (I + G X)^-1 A + H0 with A = F', G = H' r^-1 H
    let mut a = f.transpose();
    let mut g = SMatrix::<f64, N, N>::zeros();
    g[(0, 0)] = 1.0 / r;
    let mut h = *q;
    let eye = SMatrix::<f64, N, N>::identity();
    for _ in 0..80 {
        let w = (eye + g * h)
            .try_inverse()
            .ok_or(DiscreteDesignError::Riccati("singular I + G H"))?;
        let a_next = a * w * a;
        let g_next = g + a * w * g * a.transpose();
        let h_next = h + a.transpose() * h * w * a;
        let change = (h_next - h).norm();
        a = a_next;
        g = g_next;
        h = (h_next + h_next.transpose()) * 0.5;
        if !h.iter().all(|v| v.is_finite()) {
            return Err(DiscreteDesignError::Riccati("non-finite iterate"));
        }
        if change <= 1e-13 * h.norm() {
            return Ok(h);
        }
    }
    Err(DiscreteDesignError::Riccati(
        "no convergence in 80 doublings",
    ))
}

/// Stationary covariance of `z+ = A z + v`, `cov v = W`, by doubling.
fn lyapunov6(a: &Mat6, w: &Mat6) -> Result<Mat6, DiscreteDesignError> {
    let mut s = *w;
    let mut ak = *a;
    for _ in 0..64 {
        let add = ak * s * ak.transpose();
        s += add;
        ak = ak * ak;
        if !s.iter().all(|v| v.is_finite()) {
            return Err(DiscreteDesignError::Lyapunov);
        }
        if add.norm() <= 1e-15 * s.norm() && ak.norm() < 1e-8 {
            return Ok((s + s.transpose()) * 0.5);
        }
    }
    Err(DiscreteDesignError::Lyapunov)
}

/// Coefficients of a monic polynomial from its highest power down, multiplied by `(z - p)`.
fn mul_linear(poly: &[f64], p: f64) -> Vec<f64> {
    let mut out = vec![0.0; poly.len() + 1];
    for (i, &c) in poly.iter().enumerate() {
        out[i] += c;
        out[i + 1] -= p * c;
    }
    out
}

fn eval(poly: &[f64], z: f64) -> f64 {
    poly.iter().fold(0.0, |acc, &c| acc * z + c)
}

/// Characteristic polynomial `[1, c2, c1, c0]` of a 3x3 matrix.
fn char_poly3(m: &Matrix3<f64>) -> [f64; 4] {
    let tr = m.trace();
    let minors = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)] + m[(0, 0)] * m[(2, 2)]
        - m[(0, 2)] * m[(2, 0)]
        + m[(1, 1)] * m[(2, 2)]
        - m[(1, 2)] * m[(2, 1)];
    [1.0, -tr, minors, -m.determinant()]
}

/// How the free part of a channel's `T` is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ZeroHandling {
    /// `z0` is stable: `G_c` cancels it, `T` = the Kalman predictor.
    Cancel,
    /// `z0` is kept in `T`; the fourth closed-loop pole is `p4`.
    Keep { p4: f64 },
}

/// Plant numerator `(b1, b0)` of the model copy of `ch` at period `t_s`.
fn plant_numerator(ch: &ChannelModel, t_s: f64) -> (f64, f64) {
    let (f, _) = ch.discretise(t_s);
    let g2 = [f[(0, 2)], f[(1, 2)]];
    let b1 = g2[0];
    let b0 = f[(0, 1)] * g2[1] - g2[0];
    (b1, b0)
}

/// The design of one channel (module doc) for measurement variance `r_m2`.
fn design_with(
    ch: &ChannelModel,
    t_s: f64,
    r_m2: f64,
    zero: ZeroHandling,
) -> Result<ChannelCoeffs, DiscreteDesignError> {
    if !(t_s > 0.0 && t_s.is_finite() && ch.q > 0.0 && ch.q.is_finite()) {
        return Err(DiscreteDesignError::Input(
            "period and intensity must be > 0",
        ));
    }
    let r = r_m2.max(MIN_MEAS_VAR_M2);
    let (f, q) = ch.discretise(t_s);
    let p = dare_prior(&f, &q, r)?;
    let s = p[(0, 0)] + r;
    let l = f * p.column(0) / s;
    let mut a_cl = f;
    for i in 0..3 {
        a_cl[(i, 0)] -= l[i];
    }
    let d3 = char_poly3(&a_cl);
    let (b1, b0) = plant_numerator(ch, t_s);
    if b1.abs() < 1e-300 {
        return Err(DiscreteDesignError::Input("the channel has no input gain"));
    }
    let z0 = -b0 / b1;
    let cube = [1.0, -3.0, 3.0, -1.0]; // (z - 1)^3
    let (c, m) = match zero {
        ZeroHandling::Cancel => {
            // M = D - (z - 1)^3, degree 2
            let m = [d3[1] - cube[1], d3[2] - cube[2], d3[3] - cube[3]];
            (z0, m)
        }
        ZeroHandling::Keep { p4 } => {
            let d4 = mul_linear(&d3, p4);
            let cube_at = (z0 - 1.0).powi(3);
            let rr = z0 - eval(&d4, z0) / cube_at;
            let s4 = mul_linear(&cube, rr);
            // N = D4 - (z - 1)^3 (z - r): degree 3, divisible by (z - z0)
            let n: Vec<f64> = d4.iter().zip(&s4).map(|(a, b)| a - b).collect();
            // synthetic division of n[1..] (degree 3) by (z - z0)
            let m2 = n[1];
            let m1 = n[2] + z0 * m2;
            let m0 = n[3] + z0 * m1;
            (rr, [m2, m1, m0])
        }
    };
    let mut out = ChannelCoeffs {
        c,
        beta0: m[0] / b1,
        beta1: m[1] / b1,
        beta2: m[2] / b1,
        ..ChannelCoeffs::default()
    };
    let cl = ClosedLoop::of(ch, t_s, &out);
    closed_loop_covariance(&cl, r, &mut out)?;
    error_filter(&cl, r, &mut out)?;
    Ok(out)
}

/// The closed-loop error system of one channel with its controller ([`closed_loop_matrices`])
/// and the channel's process noise covariance over one period: what the covariance and the
/// error filter are computed from.
struct ClosedLoop {
    a: Mat6,
    bw: SMatrix<f64, 6, 3>,
    bn: SMatrix<f64, 6, 1>,
    q: Matrix3<f64>,
}

impl ClosedLoop {
    fn of(ch: &ChannelModel, t_s: f64, k: &ChannelCoeffs) -> Self {
        let (_, q) = ch.discretise(t_s);
        let (a, bw, bn) = closed_loop_matrices(ch, t_s, k);
        Self { a, bw, bn, q }
    }
}

/// Fills `err_gain`, `err_noise_gain` and `err_var` of `k`: the steady-state Kalman filter of the
/// closed-loop error system ([`ErrorFilterState`]). The measurement noise `n` enters both the
/// innovation and the next state (`B_n`), so the Riccati equation is solved for the decorrelated
/// system `A~ = A_cl - B_n H`, `W~ = B_w Q B_w'` (`cov(B_n n, n) = B_n sigma^2`).
fn error_filter(cl: &ClosedLoop, r: f64, k: &mut ChannelCoeffs) -> Result<(), DiscreteDesignError> {
    let ClosedLoop { a, bw, bn, q } = cl;
    let mut a_dec = *a;
    for i in 0..6 {
        a_dec[(i, 0)] -= bn[i];
    }
    let w_dec = bw * q * bw.transpose();
    let p = dare_doubling(&a_dec, &w_dec, r)?;
    let s = p[(0, 0)] + r;
    for i in 0..6 {
        k.err_gain[i] = p[(i, 0)] / s;
    }
    k.err_noise_gain = r / s;
    k.err_var = [
        (p[(0, 0)] - p[(0, 0)] * p[(0, 0)] / s).max(0.0),
        (p[(1, 1)] - p[(1, 0)] * p[(1, 0)] / s).max(0.0),
    ];
    Ok(())
}

/// `A_cl`, `B_w`, `B_n` of the stationary closed-loop coordinates (module doc) for the plant
/// `ch` at `t_s` and the controller `k` (which may come from another design: the robustness test).
pub fn closed_loop_matrices(
    ch: &ChannelModel,
    t_s: f64,
    k: &ChannelCoeffs,
) -> (Mat6, SMatrix<f64, 6, 3>, SMatrix<f64, 6, 1>) {
    let (f, _) = ch.discretise(t_s);
    let (a1, a2) = (1.0 + k.c, -k.c);
    // delta_k = d_k - u_k = a1 z3 + a2 z4 - beta0 e_k - beta1 z5 - beta2 z6, e_k = z1 + n
    let drow = [-k.beta0, 0.0, a1, a2, -k.beta1, -k.beta2];
    let dn = -k.beta0;
    let g2 = [f[(0, 2)], f[(1, 2)]];
    let mut a = Mat6::zeros();
    let mut bw = SMatrix::<f64, 6, 3>::zeros();
    let mut bn = SMatrix::<f64, 6, 1>::zeros();
    for i in 0..2 {
        for j in 0..2 {
            a[(i, j)] = f[(i, j)];
        }
        for (j, dj) in drow.iter().enumerate() {
            a[(i, j)] += g2[i] * dj;
        }
        bn[i] = g2[i] * dn;
        bw[(i, i)] = 1.0;
    }
    for (j, dj) in drow.iter().enumerate() {
        a[(2, j)] = *dj;
    }
    bn[2] = dn;
    bw[(2, 2)] = 1.0;
    a[(3, 2)] = 1.0;
    bw[(3, 2)] = 1.0;
    a[(4, 0)] = 1.0;
    bn[4] = 1.0;
    a[(5, 4)] = 1.0;
    (a, bw, bn)
}

/// Fills `k_post`, `prior_cov` and `post_cov` of `k` from the closed-loop Lyapunov equation.
fn closed_loop_covariance(
    cl: &ClosedLoop,
    r: f64,
    k: &mut ChannelCoeffs,
) -> Result<(), DiscreteDesignError> {
    let ClosedLoop { a, bw, bn, q } = cl;
    let w = bw * q * bw.transpose() + bn * bn.transpose() * r;
    let sig = lyapunov6(a, &w)?;
    let s = sig[(0, 0)] + r;
    let kp = [sig[(0, 0)] / s, sig[(1, 0)] / s];
    // posterior vector = Lm [z; n]: [z1 - K0 e, z2 - K1 e, delta_k]
    let mut lm = SMatrix::<f64, 3, 7>::zeros();
    lm[(0, 0)] = 1.0 - kp[0];
    lm[(0, 6)] = -kp[0];
    lm[(1, 0)] = -kp[1];
    lm[(1, 1)] = 1.0;
    lm[(1, 6)] = -kp[1];
    let (a1, a2) = (1.0 + k.c, -k.c);
    let drow = [-k.beta0, 0.0, a1, a2, -k.beta1, -k.beta2, -k.beta0];
    for (j, dj) in drow.iter().enumerate() {
        lm[(2, j)] = *dj;
    }
    let mut joint = SMatrix::<f64, 7, 7>::zeros();
    joint.fixed_view_mut::<6, 6>(0, 0).copy_from(&sig);
    joint[(6, 6)] = r;
    let post = lm * joint * lm.transpose();
    let mut lu = lm;
    lu[(0, 0)] = 1.0;
    lu[(0, 6)] = 0.0;
    lu[(1, 0)] = 0.0;
    lu[(1, 6)] = 0.0;
    let pred = lu * joint * lu.transpose();
    k.k_post = kp;
    k.prior_cov = [[sig[(0, 0)], sig[(0, 1)]], [sig[(1, 0)], sig[(1, 1)]]];
    for i in 0..3 {
        for j in 0..3 {
            k.post_cov[i][j] = 0.5 * (post[(i, j)] + post[(j, i)]);
            k.pred_cov[i][j] = 0.5 * (pred[(i, j)] + pred[(j, i)]);
        }
    }
    Ok(())
}

/// Lateral design at speed `v_mps` (cancels the stable plant zero: the Kalman predictor).
pub fn lateral_design(
    model: &KinematicBicycle,
    v_mps: f64,
    t_s: f64,
    r_m2: f64,
    q_steer: f64,
) -> Result<ChannelCoeffs, DiscreteDesignError> {
    let ch = ChannelModel::lateral(model, v_mps, q_steer);
    design_with(&ch, t_s, r_m2, ZeroHandling::Cancel)
}

/// Candidates for the longitudinal fourth pole.
const P4_GRID: [f64; 16] = [
    -0.5, -0.25, 0.0, 0.2, 0.4, 0.55, 0.7, 0.8, 0.85, 0.9, 0.93, 0.95, 0.97, 0.98, 0.99, 0.995,
];

/// Longitudinal design: the Kalman poles plus the fourth pole `p4` that minimises the H2
/// criterion `J = Sigma_pp / P_pp + Sigma_vv / P_vv` (the loop's prediction error variances of
/// position and speed, each relative to the Kalman predictor's, which no loop can beat: the ZOH
/// zero at `z = -1` hides an alternating input from the sampled position, so position alone
/// would pick a loop with a wild speed). Returns the design, `p4` and `J` (2 at best).
pub fn longitudinal_design(
    t_s: f64,
    r_m2: f64,
    q_jerk: f64,
) -> Result<(ChannelCoeffs, f64, f64), DiscreteDesignError> {
    let ch = ChannelModel::longitudinal(q_jerk);
    let kf = kalman_prior(&ch, t_s, r_m2)?;
    let mut best: Option<(ChannelCoeffs, f64, f64)> = None;
    for p4 in P4_GRID {
        let Ok(k) = design_with(&ch, t_s, r_m2, ZeroHandling::Keep { p4 }) else {
            continue;
        };
        let j = k.prior_cov[0][0] / kf[0] + k.prior_cov[1][1] / kf[1];
        if j.is_finite() && best.as_ref().is_none_or(|b| j < b.2) {
            best = Some((k, p4, j));
        }
    }
    best.ok_or(DiscreteDesignError::Lyapunov)
}

/// The steering-rate intensity of the lateral channel as a function of speed (rad^2/s^3).
///
/// A car's lateral jerk is about `V^2 / L` times its steering rate, so a steering-rate
/// intensity that is constant over speed means a lateral jerk that grows with `V^4`: a model
/// sized for urban manoeuvres at 10 m/s would expect 40 times the lateral jerk at 25 m/s, and
/// the loop would follow the radar's noise in heading. Drivers are bounded by lateral
/// acceleration and jerk, not by steering rate, so above `v_ref_mps` the intensity falls as
/// `(v_ref / V)^4` and the lateral jerk intensity stays that of `q_ref` at `v_ref`. Below
/// `v_ref` it is `q_ref` (steering rate is then the limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerNoise {
    /// Intensity at and below `v_ref_mps`.
    pub q_ref: f64,
    /// Speed above which the lateral jerk, not the steering rate, is held constant.
    pub v_ref_mps: f64,
}

impl SteerNoise {
    /// The same intensity at every speed.
    pub const fn constant(q: f64) -> Self {
        Self {
            q_ref: q,
            v_ref_mps: f64::INFINITY,
        }
    }

    /// `q_ref` up to `v_ref_mps`, constant lateral jerk above (type docs).
    pub const fn lateral_jerk_bounded(q_ref: f64, v_ref_mps: f64) -> Self {
        Self { q_ref, v_ref_mps }
    }

    /// The intensity at speed `v_mps`.
    #[inline]
    pub fn at(&self, v_mps: f64) -> f64 {
        let v = v_mps.abs();
        if v.is_finite() && v > self.v_ref_mps {
            self.q_ref * (self.v_ref_mps / v).powi(4)
        } else {
            self.q_ref
        }
    }

    /// Scales the intensity (the bandwidth studies' sixth power).
    pub fn scaled(self, k: f64) -> Self {
        Self {
            q_ref: self.q_ref * k,
            ..self
        }
    }
}

/// The lateral design tabulated on a geometric speed grid, interpolated at the current speed.
#[derive(Debug, Clone)]
pub struct LateralSchedule {
    ln_v_min: f64,
    ln_step: f64,
    table: Vec<ChannelCoeffs>,
}

impl LateralSchedule {
    /// The lateral design of `model` at radar period `t_s` (s), measurement variance `r_m2`
    /// (m^2) and steering noise `q_steer`, at every speed of the grid.
    pub fn new(
        model: &KinematicBicycle,
        t_s: f64,
        r_m2: f64,
        q_steer: SteerNoise,
    ) -> Result<Self, DiscreteDesignError> {
        let n = V_GRID_POINTS;
        let ln_v_min = V_GRID_MIN_MPS.ln();
        let ln_step = (V_GRID_MAX_MPS.ln() - ln_v_min) / (n - 1) as f64;
        let table = (0..n)
            .map(|i| {
                let v = (ln_v_min + ln_step * i as f64).exp();
                lateral_design(model, v, t_s, r_m2, q_steer.at(v))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            ln_v_min,
            ln_step,
            table,
        })
    }

    /// The design at `v_mps` (clamped to the grid), interpolated linearly in `ln V`.
    #[inline]
    pub fn at(&self, v_mps: f64) -> ChannelCoeffs {
        let v = if v_mps.is_finite() {
            v_mps.abs().clamp(V_GRID_MIN_MPS, V_GRID_MAX_MPS)
        } else {
            V_GRID_MIN_MPS
        };
        let x = (v.ln() - self.ln_v_min) / self.ln_step;
        let last = self.table.len() - 1;
        let i = (x.floor().max(0.0) as usize).min(last.saturating_sub(1));
        let w = (x - i as f64).clamp(0.0, 1.0);
        self.table[i].lerp(&self.table[(i + 1).min(last)], w)
    }
}

/// Open-loop propagation of a channel's posterior covariance `[eps_p, eps_s, d - u]` over
/// `tau_s` with the truth model: the prediction covariance (input held).
pub fn propagate_cov(ch: &ChannelModel, post: &[[f64; 3]; 3], tau_s: f64) -> Matrix3<f64> {
    let p = Matrix3::from_fn(|i, j| post[i][j]);
    if !(tau_s > 0.0 && tau_s.is_finite()) {
        return p;
    }
    let (f, q) = ch.discretise(tau_s);
    f * p * f.transpose() + q
}

/// Spectral radius of the closed loop of plant `ch` with controller `k` (both at `t_s`).
pub fn spectral_radius(ch: &ChannelModel, t_s: f64, k: &ChannelCoeffs) -> f64 {
    let (a, _, _) = closed_loop_matrices(ch, t_s, k);
    a.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// World-frame 2x2 position covariance from body-frame variances `(lon, lat)` at heading `psi`.
pub fn rotate_cov(var_lon: f64, var_lat: f64, psi_rad: f64) -> [[f64; 2]; 2] {
    let (s, c) = psi_rad.sin_cos();
    let rm = Matrix2::new(c, -s, s, c);
    let d = Matrix2::new(var_lon, 0.0, 0.0, var_lat);
    let p = rm * d * rm.transpose();
    [[p[(0, 0)], p[(0, 1)]], [p[(1, 0)], p[(1, 1)]]]
}

/// Kalman filter's posterior variances of `[p, s]` (for the tests: the error filter must reach
/// them).
pub fn kalman_posterior(
    ch: &ChannelModel,
    t_s: f64,
    r_m2: f64,
) -> Result<[f64; 2], DiscreteDesignError> {
    let (f, q) = ch.discretise(t_s);
    let r = r_m2.max(MIN_MEAS_VAR_M2);
    let p = dare_prior(&f, &q, r)?;
    let s = p[(0, 0)] + r;
    Ok([
        p[(0, 0)] - p[(0, 0)] * p[(0, 0)] / s,
        p[(1, 1)] - p[(1, 0)] * p[(1, 0)] / s,
    ])
}

/// Kalman predictor's prior covariance diagonal (for the tests: the lateral loop must equal it).
pub fn kalman_prior(
    ch: &ChannelModel,
    t_s: f64,
    r_m2: f64,
) -> Result<Vector3<f64>, DiscreteDesignError> {
    let (f, q) = ch.discretise(t_s);
    Ok(dare_prior(&f, &q, r_m2.max(MIN_MEAS_VAR_M2))?.diagonal())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubling_solves_the_riccati_equation() {
        let ch = ChannelModel::lateral(&KinematicBicycle::paper(), 10.0, 0.02);
        for (t, r) in [(0.1, 1e-2), (1e-3, 1e-6), (0.01, 1e-9)] {
            let (f, q) = ch.discretise(t);
            let p = dare_prior(&f, &q, r).expect("dare");
            let s = p[(0, 0)] + r;
            let pht = p.column(0).into_owned();
            let resid = f * (p - pht * pht.transpose() / s) * f.transpose() + q - p;
            assert!(resid.norm() < 1e-9 * p.norm(), "{t} {r}: {}", resid.norm());
        }
    }

    #[test]
    fn lateral_loop_is_the_kalman_predictor() {
        let m = KinematicBicycle::paper();
        for (v, t, r) in [(10.0, 0.1, 0.01), (3.0, 0.01, 1e-4), (25.0, 1e-3, 1e-2)] {
            let k = lateral_design(&m, v, t, r, 0.02).expect("design");
            let ch = ChannelModel::lateral(&m, v, 0.02);
            let kf = kalman_prior(&ch, t, r).expect("kf");
            let rel = (k.prior_cov[0][0] - kf[0]).abs() / kf[0];
            assert!(
                rel < 1e-6,
                "V {v} T {t}: {} vs {}",
                k.prior_cov[0][0],
                kf[0]
            );
            assert!(spectral_radius(&ch, t, &k) < 1.0);
            // the model copy's prediction over one period lands on the prior covariance
            let p1 = propagate_cov(&ch, &k.pred_cov, t);
            let rel = (p1[(0, 0)] - k.prior_cov[0][0]).abs() / k.prior_cov[0][0];
            assert!(
                rel < 1e-6,
                "V {v} T {t}: {} vs {}",
                p1[(0, 0)],
                k.prior_cov[0][0]
            );
        }
    }

    #[test]
    fn the_error_filter_reaches_the_kalman_filter_on_both_states() {
        let m = KinematicBicycle::paper();
        for (t, r) in [
            (0.1, 0.04),
            (0.05, 1e-2),
            (0.01, 1e-2),
            (1e-3, 0.09),
            (1e-3, 1e-6),
        ] {
            let checks = [
                (
                    "lateral",
                    ChannelModel::lateral(&m, 10.0, 0.02),
                    lateral_design(&m, 10.0, t, r, 0.02).expect("lateral"),
                ),
                (
                    "longitudinal",
                    ChannelModel::longitudinal(1.0),
                    longitudinal_design(t, r, 1.0).expect("longitudinal").0,
                ),
            ];
            for (name, ch, k) in checks {
                let kf = kalman_posterior(&ch, t, r).expect("kf");
                for (i, (&got, &want)) in k.err_var.iter().zip(&kf).enumerate() {
                    let rel = (got - want).abs() / want;
                    assert!(rel < 1e-5, "{name} T {t} r {r} state {i}: {got} vs {want}");
                }
                // and the loop alone does not (state 1: the loop is optimal on position only)
                assert!(
                    k.post_cov[1][1] >= kf[1] * (1.0 - 1e-9),
                    "{name} T {t} r {r}"
                );
            }
        }
    }
}
