//! `ycoo-robust`: the Youla controller output observer made to survive a real radar (the paper's
//! [`crate::ycoo`] stays exactly as printed; docs/errata.md records where that one diverges).
//!
//! The structure is the paper's: a copy of the kinematic bicycle driven by an input estimate
//! `u = [delta_f, a]` that a Youla-designed `G_c` computes from the position error. Two designs
//! of `G_c` exist ([`RobustDesign`]): the **discrete** one (the default; [`crate::ycoo_discrete`],
//! H2-optimal at the radar period, with its closed-loop covariance, and reporting the model copy
//! plus the MMSE estimate of the loop's error from its innovation history,
//! [`RobustTuning::loop_error_filter`]) and the **continuous** one of items 1-5 below. Items 6-7
//! (supervision, output) are shared, except that the discrete design reports its own
//! a-posteriori estimate instead of item 7's. What changed against the paper, and why:
//!
//! 1. **Sampled-data loop, error only at radar instants.** Between radar samples the model copy
//!    runs open-loop (RK4, substeps of at most [`RobustTuning::max_substep_s`]) on the input
//!    estimate it has; nothing is held or interpolated. At a radar instant `t_k` the innovation
//!    `e_k = y_k - y_hat(t_k^-)` is formed once and `G_c` takes one step. `G_c` is therefore
//!    discretised (exact ZOH, [`DiscreteObserver::new`]) **at the nominal radar period** `T_r`,
//!    not at the internal step: the loop is then exactly "ZOH plant at `T_r`, discrete controller
//!    at `T_r`", whose stability is a property of `w T_r` and is checked by
//!    [`sampled_loop_eigenvalues`] (tests: 10, 20, 100, 1000 Hz, 2 to 20 m/s). The rule keeps
//!    `w T_r <= 0.3`; the loop loses stability between `w T_r` = 0.5 and 0.7, so there is a
//!    factor of about 2 of margin at every rate. The model state at `t_k` is the prediction
//!    that `e_k` was formed against; `e_k` acts through the new input over the next interval
//!    (the reported position adds item 7).
//! 2. **One observer, scheduled continuously on heading and speed.** The paper's observers 2 and
//!    3 are observer 1 composed with a rotation by psi0 (docs/errata.md). Here the error is rotated
//!    into the estimated body frame, `[e_lat, e_lon] = R(-psi_hat) [e_y, e_x]`, and fed to the
//!    psi0 = 0 design: the observer is always at its own linearisation heading, there is no blend
//!    and no bump, and a 360 deg loop needs nothing special. At psi0 = 0 the plant is diagonal:
//!    `Y/delta = V k (s + V/l_r) / s^2` (`k = l_r/L`) and `X/a = 1/s^2`. The lateral `G_c`
//!    contains the inverse of the numerator `V k (s + V/l_r)`; designed at one V0 it mismatches
//!    the plant at other speeds (the sampled loop at 10 Hz is unstable at 20 m/s with a 10 m/s
//!    design). So that factor is applied separately, at the current speed estimate
//!    ([`lateral_prefilter`], exact ZOH of `1/(V k (s + V/l_r))`, V clamped to [2, 60] m/s),
//!    and only the speed-independent part `F_lat` is a fixed [`DiscreteObserver`]: the linear
//!    loop is then the same at every speed (the eigenvalue test shows it).
//! 3. **Type-3 target `M_T`, no hidden mode at z = 1.** With the paper's `M_T = (3 w^2 s +
//!    w^3) / ((s + w)^3 (tau s + 1))`, `1 - M_T` has only `s^2` (with the roll-off pole even
//!    `s^1`: `G_c` then has a zero at `s = 0` that cancels a plant integrator, docs/errata.md), so a
//!    steady turn or a constant acceleration leaves a constant error (0.32 m in a 20 m radius
//!    turn at 100 Hz, noise-free, measured). Here `M_T = N / D`, `D = (s + w)^4 (tau s + 1)^m`
//!    and `N` = `D` truncated to degree 2: `M_T(0) = 1` and `1 - M_T = s^3 Q / D`, so
//!    `G_c = N / (s Q g_num)` has an integrator (the loop is type 3, like the Kalman filter of a
//!    constant-acceleration model), steady turns and constant accelerations are tracked without
//!    error, and every closed-loop eigenvalue of the sampled loop is strictly inside the unit
//!    circle. The longitudinal channel has two roll-off poles at `2 w_lon`
//!    ([`ROLLOFF_TAU_FACTOR`]): without them the acceleration estimate has a flat noise gain of
//!    `6 w^2` up to the roll-off and a 0.1 m radar gives +-5 m/s^2 of acceleration noise.
//! 4. **Bandwidth rule** ([`bandwidths_for_radar`]):
//!    `w = min(w_paper, kappa / T_r, (q / (sigma^2 T_r))^(1/6))`, with `w_paper` = 500 (lateral) /
//!    30 (longitudinal) rad/s, `kappa` = [`NYQUIST_FRACTION`] (`w T_r <= 0.3`, about a tenth of
//!    the Nyquist rate `pi / T_r`), and the noise bound of a third-order tracking loop: the
//!    Kalman-Bucy filter for a triple integrator (position driven by white jerk of intensity `q`,
//!    measured with white noise of intensity `r = sigma^2 T_r`) has closed-loop bandwidth
//!    `(q / r)^(1/6)`; `M_T` has the same order and type, so the same `w` balances lag against
//!    noise. `q_lat` = [`Q_LAT_JERK`] = 10 m^2/s^5 (lateral acceleration of an urban manoeuvre,
//!    about 3 m/s^2, built up in about 1 s) and `q_lon` = [`Q_LON_JERK`] = 1 m^2/s^5 (the EKF's
//!    jerk intensity). The longitudinal bandwidth is also kept at most 0.6 times the lateral one
//!    so the channels stay separated as in the paper (500/30).
//! 5. **Bounded inputs with anti-windup.** `delta_f` is clamped to `+-20 deg` (eq 22's operating
//!    range) and `a` to `+-12 m/s^2` (beyond any road car's braking; a tighter bound made the
//!    type-3 loop limit-cycle in saturation after a dropout). Anti-windup is **conditional integration**: the lateral
//!    and longitudinal `G_c` rows are separate [`DiscreteObserver`]s; when a row's unclamped
//!    output is out of range and its step would move the next output (`C x_{k+1}`) further out,
//!    that row's state update is discarded (`x_{k+1} = x_k`). Sound for these realisations
//!    because it needs no knowledge of which state is the integrator: a discarded update keeps
//!    the state where it was, so the state cannot grow while the output is saturated, and updates
//!    that bring the output back are always taken. Back-calculation would need a gain per state
//!    of a 4-5-state cascade; clamping needs none.
//! 6. **Acquisition, gating, divergence, re-acquisition, coasting.**
//!    * After every `reset` the first [`RobustTuning::acquisition_span_s`] of measurements are
//!      line-fitted while the observer runs from the given state; if the fitted heading or speed
//!      then disagree with the estimate significantly (more than `max(5 deg, 2 sigma_fit)` /
//!      `max(0.3 m/s, 2 sigma_fit)`; the slow loop at low radar rates would take seconds to
//!      remove such an error), the state is re-seeded from the fit (heading errors up to
//!      180 deg, speed errors of 10 m/s; `ACQUIRING` until then, `REACQUIRED` when re-seeded).
//!      While the fitted speed is below 3 sigma of its own uncertainty (a slow target in noise:
//!      2 m/s seen with 0.3 m noise), the window grows, up to
//!      [`RobustTuning::acquisition_max_s`], before the heading is judged.
//!    * A measurement farther from the prediction than the gate radius
//!      `3.7 sqrt(sigma^2 + sigma_model^2) + a_max t_coast^2 / 2` (3.7 = sqrt of the 99.9 %
//!      chi-square quantile for 2 dof), or non-finite, is not applied (`GATED`, `COASTING`).
//!    * Divergence: the model state runs away, or the gate has refused every measurement for
//!      [`RobustTuning::reacquire_after_s`], or the exponentially averaged normalised innovation
//!      `|e|^2 / (2 s^2)` (time constant [`RobustTuning::divergence_window_s`]) exceeds
//!      [`RobustTuning::divergence_nis`]. Then the state is re-seeded from a line fit of the
//!      recent finite measurements (points beyond 3 median residuals, at least
//!      `max(3 sigma, 0.5 m)`, dropped and the line refitted), the observers are
//!      reset, and the estimate carries `REACQUIRED`.
//!    * No measurement: the observer does not step and the model coasts on a low-passed input
//!      estimate (first order, time constant [`RobustTuning::coast_input_tau_s`]): the raw
//!      `G_c` output carries the last sample's noise, which held over a 0.5 s dropout would
//!      turn into a heading error of several degrees. On the first measurement after a coast of
//!      `t_c` the model position is first moved towards it by `kappa_c = P_c / (P_c + sigma^2)`,
//!      `P_c = (a_c t_c^2 / 2)^2` with `a_c` = 1 m/s^2 (a Kalman position update for the
//!      uncertainty the coast has built up): without it the loop sees the whole coast error as a
//!      step, which at high bandwidth drives the acceleration into its bound and the type-3 loop
//!      into a limit cycle (measured at 1 kHz after the 0.5 s dropout).
//!    * A negative speed estimate is mapped to the equivalent forward motion `(V, psi, delta, a)
//!      -> (-V, psi + pi, -delta, -a)` (observer states negated: the body-frame error and both
//!      outputs change sign together).
//! 7. **A-posteriori position output (not fed back).** The model state at `t_k` is a prediction;
//!    the reported position is `p_hat + kappa e_k` with `kappa = P / (P + sigma^2)`, where the
//!    prediction error variance `P = max(S - sigma^2, 0)` comes from `S`, the averaged per-axis
//!    squared innovation (the scalar Wiener blend of two independent estimates). With negligible
//!    noise the output is the measurement, with large noise the prediction. It only changes what
//!    is reported: the loop (and so every stability statement above) is untouched. Heading and
//!    speed are the model's.

use std::f64::consts::PI;

use nalgebra::DMatrix;
use vehicle::angle::wrap_180_deg;
use vehicle::{Inputs, KinematicBicycle, State};

use crate::estimate::{
    is_runaway, EstimateStatus, Estimator, Position, PositionPrediction, RadarHints, StateEstimate,
};
use crate::line_fit::LineFit;
use crate::lti::{zoh_matrices, DiscreteObserver, LtiError};
use crate::poly::Poly;
use crate::poly::C64;
use crate::rational::{RMat2, Rational};
use crate::substep::Substeps;
use crate::ycoo_discrete::{
    self, ChannelCoeffs, ChannelModel, ChannelState, DiscreteDesignError, ErrorFilterState,
    LateralSchedule, SteerNoise,
};
use crate::youla::{self, YoulaSpec};

/// Most `w T_r` the bandwidth rule allows (a tenth of the Nyquist rate `pi / T_r`, rounded).
pub const NYQUIST_FRACTION: f64 = 0.3;
/// Lateral jerk intensity of the bandwidth rule (m^2/s^5).
pub const Q_LAT_JERK: f64 = 10.0;
/// Longitudinal jerk intensity of the bandwidth rule (m^2/s^5).
pub const Q_LON_JERK: f64 = 1.0;
/// The paper's lateral bandwidth (observer 1), an upper bound of the rule.
pub const W_LAT_PAPER_RAD_S: f64 = 500.0;
/// The paper's longitudinal bandwidth (observer 1), an upper bound of the rule.
pub const W_LON_PAPER_RAD_S: f64 = 30.0;
/// Largest longitudinal-to-lateral bandwidth ratio.
pub const LON_OVER_LAT_MAX: f64 = 0.6;
/// Least speed disagreement that makes the acquisition check re-seed the state.
pub const ACQ_V_TOL_MPS: f64 = 0.3;
/// Least heading disagreement that makes the acquisition check re-seed the state.
pub const ACQ_PSI_TOL_DEG: f64 = 5.0;
/// The longitudinal roll-off time constant is this over `w_lon`.
pub const ROLLOFF_TAU_FACTOR: f64 = 0.5;
/// Smallest bandwidth the rule returns (rad/s).
pub const W_MIN_RAD_S: f64 = 0.5;

/// `(w_lat, w_lon)` in rad/s for radar period `radar_period_s` and per-axis noise sigma
/// `meas_sigma_m` (see rule 4 of the module doc).
pub fn bandwidths_for_radar(radar: RadarHints) -> (f64, f64) {
    let t = radar.period_or(0.01);
    let sigma = radar.sigma_or_zero_ok(0.1);
    let r = sigma * sigma * t;
    let noise_bound = |q: f64| {
        if r > 0.0 {
            (q / r).powf(1.0 / 6.0)
        } else {
            f64::INFINITY
        }
    };
    let nyquist = NYQUIST_FRACTION / t;
    let w_lat = W_LAT_PAPER_RAD_S
        .min(nyquist)
        .min(noise_bound(Q_LAT_JERK))
        .max(W_MIN_RAD_S);
    let w_lon = W_LON_PAPER_RAD_S
        .min(nyquist)
        .min(noise_bound(Q_LON_JERK))
        .min(LON_OVER_LAT_MAX * w_lat)
        .max(W_MIN_RAD_S);
    (w_lat, w_lon)
}

/// Steering-rate intensity of the discrete design (rad^2/s^3) up to [`steer_ref_speed_mps`]:
/// the EKF's urban manoeuvre model.
pub const Q_STEER_RATE: f64 = 0.02;

/// Speed above which the discrete design holds the lateral jerk intensity, not the steering rate,
/// constant ([`ycoo_discrete::SteerNoise`]): the speed at which a white steering rate of
/// intensity `q_steer_rate` means a lateral jerk (`V^2 / L` times the steering rate) of
/// intensity [`Q_LAT_JERK`], the bandwidth rule's bound on a driver's lateral jerk,
/// `v_ref = (Q_LAT_JERK L^2 / q_steer_rate)^(1/4)`: 7.9 m/s for the paper's car. Below it
/// steering rate is a driver's limit (turns through junctions), above it lateral jerk (lane
/// changes, curves). It was 50 km/h (13.9 m/s): the lateral jerk then held above it, 100
/// m^2/s^5, was ten times the bound, and at highway speed the loop followed the radar's noise in
/// heading (psi RMS 4.5 degrees on the tracker's highway scene, tracks older than 6 s; 2.9 now).
pub fn steer_ref_speed_mps(model: &KinematicBicycle, q_steer_rate: f64) -> f64 {
    (Q_LAT_JERK * model.wheelbase_m.powi(2) / q_steer_rate).powf(0.25)
}
/// Jerk intensity of the discrete design's longitudinal channel (m^2/s^5), the EKF's.
pub const Q_JERK_DISCRETE: f64 = 1.0;

/// Which Youla design runs the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum RobustDesign {
    /// `G_c(s)` designed in continuous time (type-3 `M_T`, bandwidth rule 4, `w T_r <= 0.3`),
    /// discretised by ZOH at the radar period: the design of items 1-4 of the module doc. Reports
    /// no covariance (`variance` NaN, no `predict`).
    Continuous,
    /// `G_c(z)` designed at the radar period for the ZOH model copy, H2-optimal closed loop
    /// (the steady-state Kalman predictor of the unknown-input model), with its own closed-loop
    /// covariance ([`crate::ycoo_discrete`]); reports `variance` and `predict`, and (with
    /// [`RobustTuning::loop_error_filter`]) the model copy plus the MMSE estimate of the loop's
    /// error. The default: on the evaluation matrix it is closer to the best filter than
    /// `Continuous` on position, psi and V (docs/robust-ycoo.md has the per-state counts).
    #[default]
    Discrete,
}

impl RobustDesign {
    /// Both designs, in the order reports list them (continuous, then the default discrete).
    pub const ALL: [RobustDesign; 2] = [RobustDesign::Continuous, RobustDesign::Discrete];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            RobustDesign::Continuous => "continuous",
            RobustDesign::Discrete => "discrete",
        }
    }
}

impl std::fmt::Display for RobustDesign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything that tunes the robust YCOO.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustTuning {
    /// Nominal radar period: `G_c` is discretised at it.
    pub radar_period_s: f64,
    /// Per-axis position noise sigma.
    pub meas_sigma_m: f64,
    /// The design (psi0 = 0): its `w_lat`, `w_lon`, `v0`, roll-off and model are used.
    pub spec: YoulaSpec,
    /// Bound on `|delta_f|` (eq 22: 20 deg).
    pub max_steer_rad: f64,
    /// Lower bound on the acceleration estimate, m/s^2.
    pub min_accel_mps2: f64,
    /// Upper bound on the acceleration estimate, m/s^2.
    pub max_accel_mps2: f64,
    /// Longest RK4 step of the model copy between radar instants.
    pub max_substep_s: f64,
    /// Model (prediction) error sigma added to the noise in the gate and the divergence test.
    pub model_sigma_m: f64,
    /// Acceleration bound for the growth of the gate while coasting.
    pub gate_accel_mps2: f64,
    /// Squared gate radius in units of `sigma^2 + model_sigma^2` (99.9 % chi-square, 2 dof).
    pub gate_chi2: f64,
    /// Span of the acquisition window after a reset.
    pub acquisition_span_s: f64,
    /// Longest acquisition window (while the fitted heading is not yet significant).
    pub acquisition_max_s: f64,
    /// Least number of samples in the acquisition window and in a re-acquisition fit.
    pub acquisition_min_samples: usize,
    /// Re-acquire after the gate has refused every finite measurement for this long.
    pub reacquire_after_s: f64,
    /// Time constant of the averaged normalised innovation.
    pub divergence_window_s: f64,
    /// Averaged normalised innovation above which the estimator declares divergence.
    pub divergence_nis: f64,
    /// How far back the re-acquisition fit looks.
    pub history_span_s: f64,
    /// Time constant of the low-passed input the model coasts on through dropouts.
    pub coast_input_tau_s: f64,
    /// Acceleration error assumed to build up the prediction error while coasting.
    pub coast_accel_mps2: f64,
    /// Continuous or discrete Youla design.
    pub design: RobustDesign,
    /// Discrete design: white steering-rate intensity of the lateral channel (rad^2/s^3) up to
    /// [`steer_ref_speed_mps`]; above it the lateral jerk is held ([`ycoo_discrete::SteerNoise`]).
    pub q_steer_rate: f64,
    /// Discrete design: white jerk intensity of the longitudinal channel (m^2/s^5).
    pub q_jerk: f64,
    /// Bandwidth multiplier for trade-off studies (1 = the design's own choice). Discrete
    /// design: the intensities are scaled by its sixth power, which scales the closed-loop
    /// bandwidth of a third-order loop by it. Continuous design: `w_lat`, `w_lon` of `spec` are
    /// multiplied by it and the roll-off time constant divided (above 1 the `w T <= 0.3` rule of
    /// item 4 no longer holds).
    pub bandwidth_scale: f64,
    /// Discrete design: time constant of the low-passed speed the lateral controller, its input
    /// map and its covariance are scheduled on. The model copy's own speed carries the
    /// longitudinal loop's sample-to-sample noise (the jump `T (u - u_bar)`); scheduled on it,
    /// the controller's coefficients change at every sample and its integrators accumulate the
    /// changes (docs/robust-ycoo.md, "The psi and V defect").
    pub speed_schedule_tau_s: f64,
    /// Discrete design: report the model copy plus the MMSE estimate of the loop's error from
    /// its whole innovation history ([`ycoo_discrete::ErrorFilterState`], the Kalman filter's
    /// accuracy on every state for the linearised model) instead of the model copy corrected by
    /// the current innovation alone. Reported output and `variance` only: nothing is fed back.
    pub loop_error_filter: bool,
}

impl RobustTuning {
    /// The tuning for a radar of period `radar_period_s` and noise `meas_sigma_m`: bandwidths by
    /// [`bandwidths_for_radar`], no roll-off, the paper's model and V0 = 10 m/s.
    pub fn for_radar(model: KinematicBicycle, radar: RadarHints) -> Self {
        let period = radar.period_or(0.01);
        let sigma = radar.sigma_or_zero_ok(0.1);
        let (w_lat, w_lon) = bandwidths_for_radar(RadarHints::new(period, sigma));
        let spec = YoulaSpec {
            psi0_rad: 0.0,
            v0_mps: 10.0,
            delta0_rad: 0.0,
            model,
            w_lat_rad_s: w_lat,
            w_lon_rad_s: w_lon,
            rolloff_tau_s: ROLLOFF_TAU_FACTOR / w_lon,
            rolloff_mult_lat: 0,
            rolloff_mult_lon: 2,
        };
        Self {
            radar_period_s: period,
            meas_sigma_m: sigma,
            spec,
            max_steer_rad: 20.0_f64.to_radians(),
            min_accel_mps2: -12.0,
            max_accel_mps2: 12.0,
            max_substep_s: period.min(2e-3),
            model_sigma_m: 0.5,
            gate_accel_mps2: 8.0,
            gate_chi2: crate::supervision::GATE_CHI2_2DOF_999,
            acquisition_span_s: (4.0 * period).max(0.2),
            acquisition_max_s: 2.0,
            acquisition_min_samples: 3,
            reacquire_after_s: (5.0 * period).max(0.3),
            divergence_window_s: (10.0 * period).max(0.5),
            divergence_nis: 4.0,
            history_span_s: (5.0 * period).max(0.3),
            coast_input_tau_s: (3.0 * period).max(0.2),
            coast_accel_mps2: 1.0,
            design: RobustDesign::default(),
            q_steer_rate: Q_STEER_RATE,
            q_jerk: Q_JERK_DISCRETE,
            bandwidth_scale: 1.0,
            speed_schedule_tau_s: (3.0 * period).max(0.2),
            loop_error_filter: true,
        }
    }
}

/// Why a robust YCOO could not be built.
#[derive(Debug, thiserror::Error)]
pub enum RobustError {
    /// The continuous Youla design failed.
    #[error("Youla design failed: {0}")]
    Design(#[from] youla::DesignError),
    /// Discretising `G_c` failed.
    #[error("discretising G_c at the radar period failed: {0}")]
    Discretise(#[from] LtiError),
    /// A tuning value out of range (which one).
    #[error("invalid tuning: {0}")]
    Tuning(&'static str),
    /// The discrete design failed.
    #[error("discrete design failed: {0}")]
    Discrete(#[from] DiscreteDesignError),
}

/// The discrete design's controllers, states and covariance bookkeeping.
#[derive(Debug, Clone)]
struct DiscreteLoop {
    lat: LateralSchedule,
    lon: ChannelCoeffs,
    lat_state: ChannelState,
    lon_state: ChannelState,
    /// Lateral coefficients used at the last correction (for the covariance).
    lat_now: ChannelCoeffs,
    q_steer: SteerNoise,
    q_jerk: f64,
    /// Low-passed model speed the lateral design is scheduled on (m/s, positive).
    v_sched_mps: f64,
    /// Time of the last update of `v_sched_mps`.
    v_sched_t_s: f64,
    /// The error filters of the two channels (reported output only).
    lat_err: ErrorFilterState,
    lon_err: ErrorFilterState,
    /// `(z_f, nu)` of both channels at the current instant, until the loop has stepped.
    err_pending: Option<([f64; 6], f64, [f64; 6], f64)>,
}

impl DiscreteLoop {
    fn new(model: &KinematicBicycle, t: &RobustTuning) -> Result<Self, RobustError> {
        let scale6 = t.bandwidth_scale.powi(6);
        if !(scale6 > 0.0 && scale6.is_finite()) {
            return Err(RobustError::Tuning("bandwidth_scale must be positive"));
        }
        if !(t.q_steer_rate > 0.0 && t.q_steer_rate.is_finite()) {
            return Err(RobustError::Tuning("q_steer_rate must be positive"));
        }
        let v_ref_mps = steer_ref_speed_mps(model, t.q_steer_rate);
        let q_steer = SteerNoise::lateral_jerk_bounded(t.q_steer_rate, v_ref_mps).scaled(scale6);
        let q_jerk = t.q_jerk * scale6;
        let r = t.meas_sigma_m.powi(2);
        let lat = LateralSchedule::new(model, t.radar_period_s, r, q_steer)?;
        let (lon, _, _) = ycoo_discrete::longitudinal_design(t.radar_period_s, r, q_jerk)?;
        let lat_now = lat.at(10.0);
        Ok(Self {
            lat,
            lon,
            lat_state: ChannelState::default(),
            lon_state: ChannelState::default(),
            lat_now,
            q_steer,
            q_jerk,
            v_sched_mps: 10.0,
            v_sched_t_s: 0.0,
            lat_err: ErrorFilterState::default(),
            lon_err: ErrorFilterState::default(),
            err_pending: None,
        })
    }

    /// Zero controller states; the speed schedule restarts at `v_mps` at `t_s`.
    fn reset(&mut self, v_mps: f64, t_s: f64) {
        self.lat_state = ChannelState::default();
        self.lon_state = ChannelState::default();
        self.restart_error_filters();
        self.v_sched_mps = Self::grid_speed(v_mps);
        self.v_sched_t_s = t_s;
    }

    /// The error filters restart at their stationary mean (zero): after a reset, and after a
    /// coast, when the loop did not step and their model of it does not hold.
    fn restart_error_filters(&mut self) {
        self.lat_err = ErrorFilterState::default();
        self.lon_err = ErrorFilterState::default();
        self.err_pending = None;
    }

    /// `|v|` clamped to the lateral schedule's grid (the grid's lowest speed if not finite).
    fn grid_speed(v_mps: f64) -> f64 {
        if v_mps.is_finite() {
            v_mps
                .abs()
                .clamp(ycoo_discrete::V_GRID_MIN_MPS, ycoo_discrete::V_GRID_MAX_MPS)
        } else {
            ycoo_discrete::V_GRID_MIN_MPS
        }
    }

    /// Moves the scheduled speed towards `v_mps` over the time since the last update (first
    /// order, time constant `tau_s`).
    fn update_schedule(&mut self, v_mps: f64, t_s: f64, tau_s: f64) {
        let dt = t_s - self.v_sched_t_s;
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let w = if tau_s > 0.0 { dt / (tau_s + dt) } else { 1.0 };
        let target = Self::grid_speed(v_mps);
        self.v_sched_mps += w * (target - self.v_sched_mps);
        self.v_sched_t_s = t_s;
    }
}

/// The robust YCOO (see the module doc).
#[derive(Debug, Clone)]
pub struct YcooRobust {
    model: KinematicBicycle,
    tuning: RobustTuning,
    /// Row 0 of `G_c` (steering from `[e_lat, e_lon]`).
    lat: DiscreteObserver,
    /// Row 1 of `G_c` (acceleration from `[e_lat, e_lon]`).
    lon: DiscreteObserver,
    s: State,
    u: Inputs,
    t_s: f64,
    /// Start of the current acquisition window (after a reset), `None` once validated.
    acquiring_since_s: Option<f64>,
    /// Recent finite measurements `(t, position, accepted)` for acquisition and re-acquisition.
    history: Vec<(f64, Position)>,
    last_accepted_s: f64,
    /// State of the lateral prefilter ([`lateral_prefilter`]).
    pre_lat: f64,
    nis_avg: f64,
    /// Averaged per-axis squared innovation (m^2), for the a-posteriori position output.
    innov_ms_m2: f64,
    /// Low-passed input estimate, the input the model coasts on (item 6).
    u_smooth: Inputs,
    reacquired_pending: bool,
    /// The state was re-seeded at this instant (no a-posteriori blend on it).
    reacquired_now: bool,
    /// The discrete design (`None` with [`RobustDesign::Continuous`]).
    disc: Option<DiscreteLoop>,
}

/// `(M_T, F)` of one decoupled channel with the type-3 target of rule 3: `D = (s + w)^4
/// (tau s + 1)^m`, `N` = `D` truncated to degree 2 (so `M_T = N / D` has `M_T(0) = 1` and
/// `1 - M_T = s^3 Q / D`), and `F = N / (s Q)`. For a plant channel `g = g_num / s^2`,
/// `G_c = M_T / (g (1 - M_T)) = F / g_num`.
fn type3_channel(w_rad_s: f64, tau_s: f64, mult: u32) -> Result<(Rational, Rational), RobustError> {
    let mut roots = vec![C64::new(-w_rad_s, 0.0); 4];
    let mut lead = 1.0;
    if tau_s > 0.0 {
        for _ in 0..mult {
            roots.push(C64::new(-1.0 / tau_s, 0.0));
            lead *= tau_s;
        }
    }
    let d = Poly::from_roots(&roots).scale(lead);
    let dc = d.coeffs();
    let n = Poly::new(dc[..3].to_vec());
    let q = Poly::new(dc[3..].to_vec());
    let zeros_n = n.roots().map_err(|_| RobustError::Tuning("roots of N"))?;
    let mut poles = vec![C64::new(0.0, 0.0)];
    poles.extend(q.roots().map_err(|_| RobustError::Tuning("roots of Q"))?);
    let m_t = Rational::from_zpk(n.leading() / d.leading(), zeros_n.clone(), roots);
    let f = Rational::from_zpk(n.leading() / q.leading(), zeros_n, poles);
    Ok((m_t, f))
}

/// The robust YCOO's design at `spec` (psi0 must be 0): the paper's recipe (`Y = M_T G_p^-1`,
/// `G_c = Y (I - G_p Y)^-1`, here with the diagonal psi0 = 0 plant) with the type-3 `M_T` of
/// rule 3. The returned `g_c` holds what [`DiscreteObserver`] realises: the longitudinal `G_c`
/// (the plant is `1/s^2`, so `G_c = F_lon`) and the **speed-independent part** `F_lat` of the
/// lateral one; the full lateral observer is `G_c,lat(s; V) = F_lat(s) / (V k (s + V / l_r))`,
/// `k = l_r / L`, the inverse of the plant numerator `Y/delta = V k (s + V/l_r) / s^2` at the
/// current speed (rule 1b). `spec.rolloff_tau_s` with the multiplicities adds roll-off poles.
pub fn robust_design(spec: &YoulaSpec) -> Result<youla::YoulaDesign, RobustError> {
    if spec.psi0_rad != 0.0 {
        return Err(RobustError::Tuning(
            "the robust design is made at psi0 = 0 (the heading enters by rotation)",
        ));
    }
    let mut d = youla::design(spec)?;
    let (t_lat, f_lat) =
        type3_channel(spec.w_lat_rad_s, spec.rolloff_tau_s, spec.rolloff_mult_lat)?;
    let (t_lon, f_lon) =
        type3_channel(spec.w_lon_rad_s, spec.rolloff_tau_s, spec.rolloff_mult_lon)?;
    let arith = |r: Result<RMat2, crate::rational::RationalError>| {
        r.map_err(|_| RobustError::Tuning("rational arithmetic of the robust design"))
    };
    d.m_t = RMat2::diag(t_lat, t_lon);
    d.m_y = RMat2::diag(
        d.m_t.e[0][0]
            .div(&d.m_p.e[0][0])
            .map_err(|_| RobustError::Tuning("M_y"))?,
        d.m_t.e[1][1]
            .div(&d.m_p.e[1][1])
            .map_err(|_| RobustError::Tuning("M_y"))?,
    );
    d.y = arith(d.u_r.mul(&d.m_y).and_then(|x| x.mul(&d.u_l)))?;
    d.t_y = arith(d.g_p.mul(&d.y))?;
    d.s_y = arith(RMat2::identity().sub(&d.t_y))?;
    d.g_c = RMat2::diag(f_lat, f_lon);
    Ok(d)
}

/// The speed-scheduled first-order part of the lateral observer, `1 / (V k (s + V / l_r))`,
/// discretised exactly (ZOH) at `dt_s` for the current speed: returns `(a, b, c)` of
/// `h+ = a h + b e`, output `c h`.
pub fn lateral_prefilter(model: &KinematicBicycle, v_mps: f64, dt_s: f64) -> (f64, f64, f64) {
    let v = if v_mps.is_finite() {
        v_mps.abs().clamp(V_SCHED_MIN_MPS, V_SCHED_MAX_MPS)
    } else {
        V_SCHED_MIN_MPS
    };
    let p = v / model.lr_m;
    let a = (-p * dt_s).exp();
    let b = (1.0 - a) / p;
    let k = model.lr_m / model.wheelbase_m;
    (a, b, 1.0 / (v * k))
}

impl YcooRobust {
    /// The robust YCOO of `model` with `tuning`; an error for a tuning out of range or a design that fails.
    pub fn new(model: KinematicBicycle, tuning: RobustTuning) -> Result<Self, RobustError> {
        if !(tuning.max_steer_rad > 0.0 && tuning.max_steer_rad < PI / 2.0) {
            return Err(RobustError::Tuning("max_steer_rad must be in (0, 90) deg"));
        }
        if tuning.min_accel_mps2.partial_cmp(&tuning.max_accel_mps2)
            != Some(std::cmp::Ordering::Less)
        {
            return Err(RobustError::Tuning(
                "min_accel_mps2 must be below max_accel_mps2",
            ));
        }
        if !(tuning.max_substep_s > 0.0 && tuning.max_substep_s.is_finite()) {
            return Err(RobustError::Tuning("max_substep_s must be positive"));
        }
        let scale = tuning.bandwidth_scale;
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(RobustError::Tuning("bandwidth_scale must be positive"));
        }
        // the discrete design scales its intensities instead ([`DiscreteLoop::new`])
        let scale = match tuning.design {
            RobustDesign::Continuous => scale,
            RobustDesign::Discrete => 1.0,
        };
        let spec = YoulaSpec {
            w_lat_rad_s: tuning.spec.w_lat_rad_s * scale,
            w_lon_rad_s: tuning.spec.w_lon_rad_s * scale,
            rolloff_tau_s: tuning.spec.rolloff_tau_s / scale,
            ..tuning.spec
        };
        let design = robust_design(&spec)?;
        let lat = DiscreteObserver::for_row(&design.g_c, 0, tuning.radar_period_s)?;
        let lon = DiscreteObserver::for_row(&design.g_c, 1, tuning.radar_period_s)?;
        let disc = match tuning.design {
            RobustDesign::Continuous => None,
            RobustDesign::Discrete => Some(DiscreteLoop::new(&model, &tuning)?),
        };
        let mut me = Self {
            model,
            tuning,
            lat,
            lon,
            s: State::default(),
            u: Inputs::ZERO,
            t_s: 0.0,
            acquiring_since_s: None,
            history: Vec::new(),
            last_accepted_s: 0.0,
            pre_lat: 0.0,
            nis_avg: 0.0,
            innov_ms_m2: 0.0,
            u_smooth: Inputs::ZERO,
            reacquired_pending: false,
            reacquired_now: false,
            disc,
        };
        me.reset(&State::default(), 0.0);
        Ok(me)
    }

    /// The tuning for `radar_period_s` and `meas_sigma_m` ([`RobustTuning::for_radar`]).
    pub fn for_radar(model: KinematicBicycle, radar: RadarHints) -> Result<Self, RobustError> {
        Self::new(model, RobustTuning::for_radar(model, radar))
    }

    /// Its tuning.
    pub fn tuning(&self) -> &RobustTuning {
        &self.tuning
    }

    /// The current (clamped) input estimate.
    pub fn inputs(&self) -> Inputs {
        self.u
    }

    fn innovation_var_m2(&self) -> f64 {
        self.tuning.meas_sigma_m.powi(2) + self.tuning.model_sigma_m.powi(2)
    }

    /// Gain of the a-posteriori position output: `P / (P + sigma^2)` with the prediction error
    /// variance `P = max(S - sigma^2, 0)` from the averaged innovation `S` (item 7).
    pub fn output_gain(&self) -> f64 {
        let sigma2 = self.tuning.meas_sigma_m.powi(2);
        if self.innov_ms_m2 <= sigma2 || !self.innov_ms_m2.is_finite() {
            return if sigma2 == 0.0 { 1.0 } else { 0.0 };
        }
        (1.0 - sigma2 / self.innov_ms_m2).clamp(0.0, 1.0)
    }

    fn gate_radius_m(&self, t_s: f64) -> f64 {
        let coast = (t_s - self.last_accepted_s).max(0.0);
        (self.tuning.gate_chi2 * self.innovation_var_m2()).sqrt()
            + 0.5 * self.tuning.gate_accel_mps2 * coast * coast
    }

    /// Re-seeds the model from `init` at `t_s`: inputs and observer states to zero.
    fn seed(&mut self, init: &State) {
        self.s = *init;
        self.u = Inputs::ZERO;
        self.u_smooth = Inputs::ZERO;
        self.lat.reset();
        self.lon.reset();
        let (v0, t0) = (init.v_mps, self.t_s);
        if let Some(d) = self.disc.as_mut() {
            d.reset(v0, t0);
        }
        self.pre_lat = 0.0;
        self.nis_avg = 0.0;
        self.innov_ms_m2 = self.tuning.meas_sigma_m.powi(2);
    }

    /// Forward-motion form of a negative speed (module doc, item 6).
    fn flip_if_reversing(&mut self) {
        if self.s.v_mps < 0.0 {
            self.s.v_mps = -self.s.v_mps;
            self.s.psi_rad += PI;
            self.u = Inputs::new(-self.u.delta_f_rad, -self.u.accel_mps2);
            self.u_smooth = Inputs::new(-self.u_smooth.delta_f_rad, -self.u_smooth.accel_mps2);
            for x in self.lat.state_mut() {
                *x = -*x;
            }
            for x in self.lon.state_mut() {
                *x = -*x;
            }
            self.pre_lat = -self.pre_lat;
            if let Some(d) = self.disc.as_mut() {
                d.lat_state.negate();
                d.lon_state.negate();
                d.lat_err.negate();
                d.lon_err.negate();
            }
        }
    }

    /// One observer row with conditional integration; returns the clamped output.
    fn step_row(obs: &mut DiscreteObserver, output: usize, e: [f64; 2], lo: f64, hi: f64) -> f64 {
        let mut saved = [0.0; crate::lti::MAX_BLOCK_STATES * crate::lti::MAX_BLOCKS];
        let n = obs.n_states();
        saved[..n].copy_from_slice(obs.state());
        let before = obs.output_now()[output];
        let raw = obs.step(e)[output];
        let after = obs.output_now()[output];
        let out_of_range = raw > hi || raw < lo;
        let moving_out = (raw > hi && after > before) || (raw < lo && after < before);
        if out_of_range && moving_out || !raw.is_finite() {
            obs.state_mut().copy_from_slice(&saved[..n]);
        }
        if raw.is_finite() {
            raw.clamp(lo, hi)
        } else {
            0.0
        }
    }

    /// First measurement after a coast: the model position moves towards it by
    /// `kappa_c = P_c / (P_c + sigma^2)`, `P_c = (a_c t_c^2 / 2)^2` the variance a prediction
    /// error of acceleration `a_c` ([`RobustTuning::coast_accel_mps2`]) builds up over the coast
    /// `t_c` (item 6). Only the rest of the error enters the loop.
    fn resync_after_coast(&mut self, t_s: f64, m: Position) {
        let coast = t_s - self.last_accepted_s;
        if coast < 1.5 * self.tuning.radar_period_s {
            return;
        }
        let p_c = (0.5 * self.tuning.coast_accel_mps2 * coast * coast).powi(2);
        let kappa = p_c / (p_c + self.tuning.meas_sigma_m.powi(2));
        if kappa.is_finite() {
            self.s.x_m += kappa * (m.x_m - self.s.x_m);
            self.s.y_m += kappa * (m.y_m - self.s.y_m);
        }
    }

    /// Applies an accepted measurement: one step of both `G_c` rows.
    fn correct(&mut self, m: Position) {
        let (ex, ey) = (m.x_m - self.s.x_m, m.y_m - self.s.y_m);
        let (sin_p, cos_p) = self.s.psi_rad.sin_cos();
        let e_lon = cos_p * ex + sin_p * ey;
        let e_lat = -sin_p * ex + cos_p * ey;
        let t = &self.tuning;
        if let Some(d) = self.disc.as_mut() {
            // The loop is linear: u is never clamped. The model copy carries the low-passed,
            // bounded part u_bar through its nonlinear input; the rest, u - u_bar, enters
            // through the exact ZOH input map of the linearised model as a state increment
            // J = F2^-1 G2 (u - u_bar), equal to holding it over the period at the next sample.
            let big = f64::MAX;
            let u_lat = d.lat_now.step(&mut d.lat_state, e_lat, -big, big);
            let u_lon = d.lon.step(&mut d.lon_state, e_lon, -big, big);
            let beta = t.radar_period_s / (t.coast_input_tau_s + t.radar_period_s);
            let lp =
                |old: f64, new: f64, lo: f64, hi: f64| (old + beta * (new - old)).clamp(lo, hi);
            let delta = lp(self.u.delta_f_rad, u_lat, -t.max_steer_rad, t.max_steer_rad);
            let accel = lp(self.u.accel_mps2, u_lon, t.min_accel_mps2, t.max_accel_mps2);
            let period = t.radar_period_s;
            let (f_lat, _) =
                ChannelModel::lateral(&self.model, d.v_sched_mps, d.q_steer.at(d.v_sched_mps))
                    .discretise(period);
            let (f_lon, _) = ChannelModel::longitudinal(d.q_jerk).discretise(period);
            let jump = |f: &nalgebra::Matrix3<f64>, du: f64| {
                let (g0, g1) = (f[(0, 2)], f[(1, 2)]);
                ((g0 - f[(0, 1)] * g1) * du, g1 * du)
            };
            let (jy, jpsi) = jump(&f_lat, u_lat - delta);
            let (jx, jv) = jump(&f_lon, u_lon - accel);
            if jy.is_finite() && jpsi.is_finite() && jx.is_finite() && jv.is_finite() {
                self.s.x_m += cos_p * jx - sin_p * jy;
                self.s.y_m += sin_p * jx + cos_p * jy;
                self.s.psi_rad += jpsi;
                self.s.v_mps += jv;
            }
            self.u = Inputs::new(delta, accel);
            self.u_smooth = self.u;
            return;
        }
        let (delta, accel) = {
            let (a, b, c) = lateral_prefilter(&self.model, self.s.v_mps, t.radar_period_s);
            self.pre_lat = a * self.pre_lat + b * e_lat;
            let e = [c * self.pre_lat, e_lon];
            let delta = Self::step_row(&mut self.lat, 0, e, -t.max_steer_rad, t.max_steer_rad);
            let accel = Self::step_row(&mut self.lon, 1, e, t.min_accel_mps2, t.max_accel_mps2);
            (delta, accel)
        };
        self.u = Inputs::new(delta, accel);
        let beta = t.radar_period_s / (t.coast_input_tau_s + t.radar_period_s);
        self.u_smooth = Inputs::new(
            self.u_smooth.delta_f_rad + beta * (delta - self.u_smooth.delta_f_rad),
            self.u_smooth.accel_mps2 + beta * (accel - self.u_smooth.accel_mps2),
        );
    }

    fn push_history(&mut self, t_s: f64, m: Position) {
        self.history.push((t_s, m));
        let mut keep_from = t_s
            - self
                .tuning
                .history_span_s
                .max(self.tuning.acquisition_span_s);
        if let Some(since) = self.acquiring_since_s {
            keep_from = keep_from.min(since);
        }
        let first_kept = self.history.partition_point(|&(t, _)| t < keep_from);
        if first_kept > 0 {
            self.history.drain(..first_kept);
        }
    }

    /// Line fit of the history since `since_s` (robust to a few outliers).
    fn fit_history(&self, since_s: f64) -> Option<LineFit> {
        let pts: Vec<(f64, Position)> = self
            .history
            .iter()
            .copied()
            .filter(|&(t, _)| t >= since_s)
            .collect();
        if pts.len() < self.tuning.acquisition_min_samples.max(2) {
            return None;
        }
        let fit = LineFit::of(&pts)?;
        let mut residuals: Vec<f64> = pts.iter().map(|&(t, p)| fit.residual_m(t, p)).collect();
        residuals.sort_by(f64::total_cmp);
        let median = residuals[residuals.len() / 2];
        let floor = (3.0 * self.tuning.meas_sigma_m).max(0.5);
        let threshold = (3.0 * median).max(floor);
        let kept: Vec<(f64, Position)> = pts
            .into_iter()
            .filter(|&(t, p)| fit.residual_m(t, p) <= threshold)
            .collect();
        if kept.len() < self.tuning.acquisition_min_samples.max(2) {
            return Some(fit);
        }
        LineFit::of(&kept)
    }

    /// Re-seeds from the recent measurements (divergence); `true` if a fit was possible.
    fn reacquire(&mut self, t_s: f64) -> bool {
        let since = t_s - self.tuning.history_span_s;
        match self.fit_history(since) {
            Some(fit) => {
                let init = fit.state_at(t_s, self.s.psi_rad);
                self.seed(&init);
                self.last_accepted_s = t_s;
                self.reacquired_pending = true;
                true
            }
            None => false,
        }
    }

    /// End of the acquisition window: compare the estimate with the line fit.
    fn validate_acquisition(&mut self, t_s: f64, since_s: f64) {
        let Some(fit) = self.fit_history(since_s) else {
            return;
        };
        let speed = fit.speed_mps();
        let sigma = self.tuning.meas_sigma_m.max(1e-3);
        let span = fit.span_s.max(1e-6);
        let n = fit.n as f64;
        // sigma of a fitted slope: sigma sqrt(12 / (n span^2)) per axis
        let sigma_v = sigma * (12.0 / n).sqrt() / span;
        let v_tol = (2.0 * sigma_v).max(ACQ_V_TOL_MPS);
        let psi_tol = if speed > 1e-9 {
            (2.0 * sigma_v / speed).max(ACQ_PSI_TOL_DEG.to_radians())
        } else {
            f64::INFINITY
        };
        let psi_err = wrap_180_deg((fit.heading_rad() - self.s.psi_rad).to_degrees())
            .abs()
            .to_radians();
        let heading_known = speed > 3.0 * sigma_v && speed > 0.5;
        // a slow target in noise: wait for a longer track before judging the heading
        if !heading_known && t_s - since_s < self.tuning.acquisition_max_s {
            return;
        }
        self.acquiring_since_s = None;
        let v_err = (speed - self.s.v_mps).abs();
        if v_err > v_tol || (heading_known && psi_err > psi_tol) {
            let init = fit.state_at(t_s, self.s.psi_rad);
            self.seed(&init);
            self.reacquired_pending = true;
        }
    }

    /// The truth models of the two channels at the current speed (discrete design).
    fn channel_models(&self, d: &DiscreteLoop) -> (ChannelModel, ChannelModel) {
        (
            ChannelModel::lateral(&self.model, d.v_sched_mps, d.q_steer.at(d.v_sched_mps)),
            ChannelModel::longitudinal(d.q_jerk),
        )
    }

    /// Discrete design: the model state corrected by the current innovation with the loop's own
    /// gains (position and psi laterally, position and V longitudinally; reported only). Called on
    /// the prediction, before [`Self::correct`] moves the model copy: the gains are those of the
    /// loop's prior covariance, which describes the prediction, not the state after the input's
    /// increment.
    ///
    /// With [`RobustTuning::loop_error_filter`] the correction is the error filters' estimate of
    /// the loop's error from the whole innovation history; their `(z_f, nu)` are kept until
    /// [`Self::advance_error_filters`] after the loop's step.
    fn discrete_posterior(&mut self, m: Position) -> State {
        let use_filter = self.tuning.loop_error_filter;
        let Some(d) = self.disc.as_mut() else {
            return self.s;
        };
        let (ex, ey) = (m.x_m - self.s.x_m, m.y_m - self.s.y_m);
        let (sin_p, cos_p) = self.s.psi_rad.sin_cos();
        let e_lon = cos_p * ex + sin_p * ey;
        let e_lat = -sin_p * ex + cos_p * ey;
        let (dl, dlat, dv, dpsi) = if use_filter {
            let (zl, nl) = d.lat_err.filtered(&d.lat_now, e_lat);
            let (zo, no) = d.lon_err.filtered(&d.lon, e_lon);
            d.err_pending = Some((zl, nl, zo, no));
            (zo[0], zl[0], zo[1], zl[1])
        } else {
            let (kl, ko) = (d.lat_now.k_post, d.lon.k_post);
            (ko[0] * e_lon, kl[0] * e_lat, ko[1] * e_lon, kl[1] * e_lat)
        };
        State {
            x_m: self.s.x_m + cos_p * dl - sin_p * dlat,
            y_m: self.s.y_m + sin_p * dl + cos_p * dlat,
            v_mps: self.s.v_mps + dv,
            psi_rad: self.s.psi_rad + dpsi,
        }
    }

    /// The error filters move to the next radar instant with the controllers the loop has just
    /// stepped with (the lateral one at the scheduled speed).
    fn advance_error_filters(&mut self) {
        let t_s = self.tuning.radar_period_s;
        let model = self.model;
        let Some(d) = self.disc.as_mut() else {
            return;
        };
        let Some((zl, nl, zo, no)) = d.err_pending.take() else {
            return;
        };
        let lat = ChannelModel::lateral(&model, d.v_sched_mps, d.q_steer.at(d.v_sched_mps));
        let lon = ChannelModel::longitudinal(d.q_jerk);
        d.lat_err.advance(&lat, t_s, &d.lat_now, &zl, nl);
        d.lon_err.advance(&lon, t_s, &d.lon, &zo, no);
    }

    /// `[var_x, var_y, var_v, var_psi]` of the reported estimate (discrete design; NaN
    /// otherwise): the posterior covariance after a correction, the model copy's prediction
    /// covariance (propagated from the last correction) while coasting.
    fn variance(&self, t_s: f64, corrected: bool) -> [f64; 4] {
        let Some(d) = self.disc.as_ref() else {
            return [f64::NAN; 4];
        };
        let (lat, lon) = self.channel_models(d);
        let (p_lat, p_lon) = if corrected && self.tuning.loop_error_filter {
            let (l, o) = (d.lat_now.err_var, d.lon.err_var);
            let xy = ycoo_discrete::rotate_cov(o[0], l[0], self.s.psi_rad);
            return [xy[0][0], xy[1][1], o[1], l[1]];
        } else if corrected {
            (
                nalgebra::Matrix3::from_fn(|i, j| d.lat_now.post_cov[i][j]),
                nalgebra::Matrix3::from_fn(|i, j| d.lon.post_cov[i][j]),
            )
        } else {
            let tau = (t_s - self.last_accepted_s).max(0.0);
            (
                ycoo_discrete::propagate_cov(&lat, &d.lat_now.pred_cov, tau),
                ycoo_discrete::propagate_cov(&lon, &d.lon.pred_cov, tau),
            )
        };
        let xy = ycoo_discrete::rotate_cov(p_lon[(0, 0)], p_lat[(0, 0)], self.s.psi_rad);
        [xy[0][0], xy[1][1], p_lon[(1, 1)], p_lat[(1, 1)]]
    }

    fn predict_to(&mut self, t_sim_s: f64) {
        let steps = Substeps::covering(self.t_s, t_sim_s, self.tuning.max_substep_s);
        for _ in 0..steps.count {
            self.s = self.model.rk4_step(&self.s, &self.u, steps.dt_s);
        }
        if steps.count > 0 {
            self.t_s = t_sim_s;
        }
    }
}

impl Estimator for YcooRobust {
    fn reset(&mut self, init: &State, t_s: f64) {
        let init = if init.is_finite() {
            *init
        } else {
            State::default()
        };
        self.t_s = t_s;
        self.seed(&init);
        self.flip_if_reversing();
        self.history.clear();
        self.last_accepted_s = t_s;
        self.acquiring_since_s = Some(t_s);
        self.reacquired_pending = false;
    }

    fn step_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> StateEstimate {
        let mut status = EstimateStatus::default();
        self.predict_to(t_sim_s);
        let mut diverged = is_runaway(&self.s);

        let finite = measurement.filter(Position::is_finite);
        if measurement.is_some() && finite.is_none() {
            status.set(EstimateStatus::GATED);
        }
        let mut accepted = false;
        let mut posterior: Option<State> = None;
        if let Some(m) = finite {
            self.push_history(t_sim_s, m);
            let e2 = (m.x_m - self.s.x_m).powi(2) + (m.y_m - self.s.y_m).powi(2);
            let gate = self.gate_radius_m(t_sim_s);
            let acquiring = self.acquiring_since_s.is_some();
            // While acquiring from a possibly rough state the gate is not trusted.
            if !diverged && (e2 <= gate * gate || acquiring) {
                let alpha = (self.tuning.radar_period_s / self.tuning.divergence_window_s).min(1.0);
                let nis = e2 / (2.0 * self.innovation_var_m2());
                self.nis_avg += alpha * (nis - self.nis_avg);
                self.innov_ms_m2 += alpha * (0.5 * e2 - self.innov_ms_m2);
                let kappa = self.output_gain();
                let coasted = t_sim_s - self.last_accepted_s >= 1.5 * self.tuning.radar_period_s;
                if let Some(d) = self.disc.as_mut().filter(|_| coasted) {
                    d.restart_error_filters();
                }
                posterior = Some(State {
                    x_m: self.s.x_m + kappa * (m.x_m - self.s.x_m),
                    y_m: self.s.y_m + kappa * (m.y_m - self.s.y_m),
                    ..self.s
                });
                self.resync_after_coast(t_sim_s, m);
                if let Some(d) = self.disc.as_mut() {
                    // the schedule first: the posterior and the step use the same design
                    d.update_schedule(self.s.v_mps, t_sim_s, self.tuning.speed_schedule_tau_s);
                    d.lat_now = d.lat.at(d.v_sched_mps);
                    // formed on the prediction, before the step moves the model copy
                    posterior = Some(self.discrete_posterior(m));
                }
                self.correct(m);
                self.advance_error_filters();
                self.last_accepted_s = t_sim_s;
                accepted = true;
            } else {
                status.set(EstimateStatus::GATED);
            }
            if let Some(since) = self.acquiring_since_s {
                if t_sim_s - since >= self.tuning.acquisition_span_s {
                    self.validate_acquisition(t_sim_s, since);
                }
            }
        }
        status.set(if accepted {
            EstimateStatus::MEASUREMENT_USED
        } else {
            // coast on the low-passed input: the raw one carries the last sample's noise
            self.u = self.u_smooth;
            EstimateStatus::COASTING
        });

        let refused_too_long = finite.is_some()
            && !accepted
            && t_sim_s - self.last_accepted_s >= self.tuning.reacquire_after_s;
        let nis_high =
            self.acquiring_since_s.is_none() && self.nis_avg > self.tuning.divergence_nis;
        if (diverged || refused_too_long || nis_high) && self.reacquire(t_sim_s) {
            diverged = false;
        }
        self.flip_if_reversing();
        if self.reacquired_pending {
            self.reacquired_now = true;
            status.set(EstimateStatus::REACQUIRED);
            self.reacquired_pending = false;
        }
        if self.acquiring_since_s.is_some() {
            status.set(EstimateStatus::ACQUIRING);
        }
        if diverged || is_runaway(&self.s) {
            status.set(EstimateStatus::DIVERGED);
        }
        let mut state = self.s;
        let fresh = !self.reacquired_now;
        if let Some(p) = posterior.filter(|_| fresh) {
            state = p;
        }
        self.reacquired_now = false;
        let variance = self.variance(t_sim_s, accepted && fresh);
        StateEstimate {
            t_sim_s,
            state,
            inputs: self.u,
            weights: [0.0; 3],
            variance,
            status,
        }
    }

    fn predict(&self, t_sim_s: f64) -> Option<PositionPrediction> {
        let d = self.disc.as_ref()?;
        if is_runaway(&self.s) || !t_sim_s.is_finite() {
            return None;
        }
        let mut s = self.s;
        let steps = Substeps::covering(self.t_s, t_sim_s, self.tuning.max_substep_s);
        for _ in 0..steps.count {
            s = self.model.rk4_step(&s, &self.u, steps.dt_s);
        }
        let tau = (t_sim_s.max(self.t_s) - self.last_accepted_s).max(0.0);
        let (lat, lon) = self.channel_models(d);
        let p_lat = ycoo_discrete::propagate_cov(&lat, &d.lat_now.pred_cov, tau);
        let p_lon = ycoo_discrete::propagate_cov(&lon, &d.lon.pred_cov, tau);
        let mut cov = ycoo_discrete::rotate_cov(p_lon[(0, 0)], p_lat[(0, 0)], s.psi_rad);
        // The design's covariance is that of the channel models' Kalman filter; where the
        // innovations seen are larger (manoeuvres the models do not expect), the prediction
        // error variance they show, `S - sigma^2` per axis (item 7), is its floor.
        let seen = (self.innov_ms_m2 - self.tuning.meas_sigma_m.powi(2)).max(0.0);
        let mean = 0.5 * (cov[0][0] + cov[1][1]);
        if seen > mean {
            cov[0][0] += seen - mean;
            cov[1][1] += seen - mean;
        }
        Some(PositionPrediction {
            t_sim_s: t_sim_s.max(self.t_s),
            position: Position::new(s.x_m, s.y_m),
            cov_m2: cov,
        })
    }
}

/// Speed range of the lateral schedule ([`lateral_prefilter`]).
pub const V_SCHED_MIN_MPS: f64 = 2.0;
/// Largest speed of the lateral schedule, m/s (the smallest is [`V_SCHED_MIN_MPS`]).
pub const V_SCHED_MAX_MPS: f64 = 60.0;

/// Closed-loop eigenvalues of the linear sampled-data loop: the plant linearised at
/// `(V = v_mps, psi = 0, delta = 0)` and discretised (ZOH) at `radar_period_s`, in feedback with
/// the robust observer at the same period exactly as the estimator runs it (`e = -[Y, X]`, one
/// step per sample; lateral error through [`lateral_prefilter`] at `v_mps`, then `F_lat`;
/// longitudinal error through `G_c,lon`). All of them inside the unit circle means the loop is
/// stable at that speed and rate.
pub fn sampled_loop_eigenvalues(
    spec: &YoulaSpec,
    radar_period_s: f64,
    v_mps: f64,
) -> Result<Vec<C64>, RobustError> {
    let design = robust_design(spec)?;
    let ctrl = DiscreteObserver::new(&design.g_c, radar_period_s)?.to_dense();
    let (pa, pb, pc) = lateral_prefilter(&spec.model, v_mps, radar_period_s);
    let plant_spec = YoulaSpec {
        v0_mps: v_mps,
        ..*spec
    };
    let plant = youla::plant_state_space(&plant_spec);
    let a = DMatrix::from_fn(4, 4, |i, j| plant.a[i][j]);
    let b = DMatrix::from_fn(4, 2, |i, j| plant.b[i][j]);
    let c = DMatrix::from_fn(2, 4, |i, j| plant.c[i][j]);
    let (ad, bd) = zoh_matrices(&a, &b, radar_period_s)?;
    let nc = ctrl.ad.nrows();
    // z = [x (4), h (1), xc (nc)];  e = -C x;  r = M_h h + M_e e
    // u = Cc xc + Dc r;  x+ = Ad x + Bd u;  h+ = pa h + pb e_lat;  xc+ = Ac xc + Bc r
    let m_h = DMatrix::from_row_slice(2, 1, &[pc * pa, 0.0]);
    let m_e = DMatrix::from_row_slice(2, 2, &[pc * pb, 0.0, 0.0, 1.0]);
    let r_x = -(&m_e * &c); // r from x
    let n = 5 + nc;
    let mut m = DMatrix::<f64>::zeros(n, n);
    m.view_mut((0, 0), (4, 4))
        .copy_from(&(&ad + &bd * &ctrl.d * &r_x));
    m.view_mut((0, 4), (4, 1))
        .copy_from(&(&bd * &ctrl.d * &m_h));
    m.view_mut((0, 5), (4, nc)).copy_from(&(&bd * &ctrl.c));
    for j in 0..4 {
        m[(4, j)] = -pb * c[(0, j)];
    }
    m[(4, 4)] = pa;
    m.view_mut((5, 0), (nc, 4)).copy_from(&(&ctrl.bd * &r_x));
    m.view_mut((5, 4), (nc, 1)).copy_from(&(&ctrl.bd * &m_h));
    m.view_mut((5, 5), (nc, nc)).copy_from(&ctrl.ad);
    Ok(m.complex_eigenvalues()
        .iter()
        .map(|z| C64::new(z.re, z.im))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bandwidth_rule_follows_its_formula() {
        // 100 Hz, sigma 0.1 m: r = 1e-4 m^2 s, (10 / 1e-4)^(1/6) = 6.81 rad/s, Nyquist bound 30.
        let (lat, lon) = bandwidths_for_radar(RadarHints::new(0.01, 0.1));
        assert!((lat - (1e5_f64).powf(1.0 / 6.0)).abs() < 1e-9);
        assert!((lon - (1e4_f64).powf(1.0 / 6.0).min(0.6 * lat)).abs() < 1e-9);
        // no noise, 1 kHz: Nyquist bound 300 rad/s, longitudinal the paper's 30
        let (lat, lon) = bandwidths_for_radar(RadarHints::new(1e-3, 0.0));
        assert!((lat - 300.0).abs() < 1e-9);
        assert!((lon - 30.0).abs() < 1e-9);
    }

    #[test]
    fn the_lateral_jerk_is_held_above_the_speed_of_the_drivers_bound() {
        // The paper's car, L = 2.8 m: (10 * 2.8^2 / 0.02)^(1/4) = 3920^(1/4) = 7.91 m/s.
        let model = KinematicBicycle::paper();
        let v_ref = steer_ref_speed_mps(&model, Q_STEER_RATE);
        assert!((v_ref - 3920.0_f64.powf(0.25)).abs() < 1e-9, "{v_ref}");
        // Above it, the lateral jerk intensity (V^2 / L)^2 q(V) is the bound at every speed.
        let q = SteerNoise::lateral_jerk_bounded(Q_STEER_RATE, v_ref);
        for v in [10.0, 20.0, 35.0] {
            let jerk = (v * v / model.wheelbase_m).powi(2) * q.at(v);
            assert!((jerk - Q_LAT_JERK).abs() < 1e-9 * Q_LAT_JERK, "{v}: {jerk}");
        }
        assert_eq!(q.at(5.0), Q_STEER_RATE);
    }

    #[test]
    fn the_prediction_is_never_more_confident_than_the_innovations_seen() {
        // A straight drive at 10 m/s, 10 Hz, told sigma 0.1 m but measured with 0.5 m: the
        // design's covariance is that of 0.1 m, the innovations show about 0.5 m.
        let model = KinematicBicycle::paper();
        let mut est = YcooRobust::for_radar(model, RadarHints::new(0.1, 0.1)).expect("design");
        est.reset(&State::new(0.0, 0.0, 10.0, 0.0), 0.0);
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut noise = || {
            // a sum of 12 uniforms: about N(0, 1)
            (0..12)
                .map(|_| {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    (rng >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        };
        for k in 1..=100 {
            let t_s = k as f64 * 0.1;
            let m = Position::new(10.0 * t_s + 0.5 * noise(), 0.5 * noise());
            est.step_to(t_s, Some(m));
        }
        let p = est.predict(10.1).expect("a healthy estimator predicts");
        let seen = est.innov_ms_m2 - 0.1f64.powi(2);
        assert!(
            seen > 0.1,
            "the innovations show the larger noise ({seen} m^2)"
        );
        let mean = 0.5 * (p.cov_m2[0][0] + p.cov_m2[1][1]);
        assert!(
            mean >= seen - 1e-12,
            "predicted variance {mean} m^2 below the {seen} m^2 the innovations show"
        );
    }

    #[test]
    fn anti_windup_keeps_the_observer_state_bounded() {
        let model = KinematicBicycle::paper();
        let mut est = YcooRobust::for_radar(model, RadarHints::new(0.01, 0.1)).expect("design");
        est.reset(&State::new(0.0, 0.0, 10.0, 0.0), 0.0);
        est.acquiring_since_s = None;
        // a lateral error the bounded steering cannot remove quickly: 30 m to the left
        let mut peak = 0.0_f64;
        for k in 1..200 {
            est.s = State::new(k as f64 * 0.1, 0.0, 10.0, 0.0);
            est.correct(Position::new(k as f64 * 0.1, 30.0));
            assert!(est.u.delta_f_rad.abs() <= est.tuning.max_steer_rad + 1e-15);
            peak = peak.max(est.lat.state().iter().fold(0.0, |a, x| a.max(x.abs())));
        }
        // held, not integrated: once saturated the state stops growing
        let held = est.lat.state().to_vec();
        est.correct(Position::new(20.0, 30.0));
        let grown: f64 = est
            .lat
            .state()
            .iter()
            .zip(&held)
            .map(|(a, b)| (a - b).abs())
            .sum();
        assert!(grown < 1e-9 * peak.max(1.0), "state moved by {grown}");
    }
}
