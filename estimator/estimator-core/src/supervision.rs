//! What the Kalman-type filters ([`crate::ekf`], [`crate::imm`]) do the same way around their own
//! prediction and update: the innovation gate's threshold, the bookkeeping of a step
//! ([`Supervision`]: time, gated measurements in a row, divergence), re-acquisition, the status
//! bits of a step and the position prediction handed to a multi-target tracker.
//!
//! One step ([`crate::Estimator::step_to`]) of such a filter:
//! 1. [`predict_step`]: the filter predicts to the step's time unless it has diverged (a
//!    prediction that leaves it unhealthy marks it diverged); a diverged filter's clock only moves
//!    forward.
//! 2. [`measurement_step`]: a finite measurement after a divergence re-initialises the filter at
//!    it (`REACQUIRED`); otherwise the filter's gated update gets it (`MEASUREMENT_USED`), and
//!    after [`AcquisitionTuning::reacquire_after_gated`] refusals in a row the filter re-initialises at the measurement
//!    instead; a refused or non-finite measurement is `GATED` and `COASTING`, none is `COASTING`.
//!    An unhealthy filter is then marked diverged.
//! 3. [`health_bits`]: `DIVERGED`, or `ACQUIRING` while the heading or speed standard deviation
//!    exceeds the filter's thresholds.

use nalgebra::Matrix2;

use crate::estimate::{EstimateStatus, Position, PositionPrediction, RadarHints, State};

/// 99.9 % quantile of chi-square with 2 degrees of freedom, `-2 ln(0.001)`.
pub const GATE_CHI2_2DOF_999: f64 = 13.815510557964274;

/// How a filter meets its measurements, the same for every filter: their noise, the gate,
/// re-acquisition (with the position-only prior it restarts from) and when it counts as
/// acquired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcquisitionTuning {
    /// Per-axis position measurement noise sigma.
    pub meas_sigma_m: f64,
    /// Innovation gate on the squared Mahalanobis distance (2 dof).
    pub gate_chi2: f64,
    /// Consecutive gated measurements after which the filter re-initialises on the measurement.
    pub reacquire_after_gated: u32,
    /// Initial (and re-initialisation) standard deviations of the position and the speed.
    pub init_sigma_pos_m: f64,
    /// Initial speed standard deviation, m/s.
    pub init_sigma_v_mps: f64,
    /// `ACQUIRING` is reported while sigma_psi or sigma_V exceed these.
    pub acquired_sigma_psi_rad: f64,
    /// Speed standard deviation at or below which the speed counts as acquired, m/s.
    pub acquired_sigma_v_mps: f64,
}

impl AcquisitionTuning {
    /// For a radar of per-axis noise `meas_sigma_m` (1 mm if unknown): the 99.9 % gate,
    /// re-acquisition after 5 gated measurements in a row, a prior of `max(3 sigma, 1 m)` and
    /// 10 m/s, acquired once sigma_psi <= 5 deg and sigma_V <= 1 m/s.
    pub fn for_radar(radar: RadarHints) -> Self {
        let sigma = radar.sigma_or(1e-3);
        Self {
            meas_sigma_m: sigma,
            gate_chi2: GATE_CHI2_2DOF_999,
            reacquire_after_gated: 5,
            init_sigma_pos_m: (3.0 * sigma).max(1.0),
            init_sigma_v_mps: 10.0,
            acquired_sigma_psi_rad: 5.0_f64.to_radians(),
            acquired_sigma_v_mps: 1.0,
        }
    }
}

/// The bookkeeping of a supervised filter besides its mean and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Supervision {
    /// The filter's time.
    pub t_s: f64,
    /// Measurements the gate refused in a row.
    pub consecutive_gated: u32,
    /// The state is not to be trusted: the next finite measurement re-initialises the filter.
    pub diverged: bool,
}

impl Supervision {
    /// A filter (re)started at `init` at time `t_s`: diverged if `init` is not finite.
    pub fn starting_at(init: &State, t_s: f64) -> Self {
        Self {
            t_s,
            consecutive_gated: 0,
            diverged: !init.is_finite(),
        }
    }
}

/// A filter that the steps of this module supervise.
pub(crate) trait Supervised {
    fn supervision(&mut self) -> &mut Supervision;
    /// Mean and covariance finite, not run away, covariance positive definite.
    fn healthy(&self) -> bool;
    /// Re-initialises the position at `z` with the initial covariance (keeping what is finite
    /// of the speed and heading); the supervision is reset by the caller.
    fn reinitialise_at(&mut self, z: Position);
}

/// Step 1 (see the module doc): `predict` (the filter's own, which moves its time to
/// `t_sim_s` when there is something to integrate) unless the filter has diverged.
pub(crate) fn predict_step<F: Supervised>(
    filter: &mut F,
    t_sim_s: f64,
    predict: impl FnOnce(&mut F),
) {
    if !filter.supervision().diverged {
        predict(filter);
        if !filter.healthy() {
            filter.supervision().diverged = true;
        }
    } else if t_sim_s.is_finite() && t_sim_s > filter.supervision().t_s {
        filter.supervision().t_s = t_sim_s;
    }
}

/// Step 2 (see the module doc): applies `measurement` through `update` (the filter's gated
/// update: whether it used the measurement) and returns the status bits of what happened.
pub(crate) fn measurement_step<F: Supervised>(
    filter: &mut F,
    measurement: Option<Position>,
    tuning: &AcquisitionTuning,
    update: impl FnOnce(&mut F, Position) -> bool,
) -> EstimateStatus {
    let mut status = EstimateStatus::default();
    match measurement {
        Some(z) if z.is_finite() => {
            let reacquire = if filter.supervision().diverged {
                true
            } else if update(filter, z) {
                filter.supervision().consecutive_gated = 0;
                status.set(EstimateStatus::MEASUREMENT_USED);
                false
            } else {
                let s = filter.supervision();
                s.consecutive_gated += 1;
                s.consecutive_gated >= tuning.reacquire_after_gated
            };
            if reacquire {
                filter.reinitialise_at(z);
                let s = filter.supervision();
                s.consecutive_gated = 0;
                s.diverged = false;
                status.set(EstimateStatus::REACQUIRED);
                status.set(EstimateStatus::MEASUREMENT_USED);
            } else if !status.has(EstimateStatus::MEASUREMENT_USED) {
                status.set(EstimateStatus::GATED);
                status.set(EstimateStatus::COASTING);
            }
        }
        Some(_) => {
            status.set(EstimateStatus::GATED);
            status.set(EstimateStatus::COASTING);
        }
        None => status.set(EstimateStatus::COASTING),
    }
    if !filter.supervision().diverged && !filter.healthy() {
        filter.supervision().diverged = true;
    }
    status
}

/// Step 3 (see the module doc): `DIVERGED` when `diverged`, else `ACQUIRING` while the standard
/// deviation of heading or speed (from the `[X, Y, V, psi]` variance) exceeds its threshold.
pub(crate) fn health_bits(
    status: &mut EstimateStatus,
    diverged: bool,
    variance: &[f64; 4],
    tuning: &AcquisitionTuning,
) {
    if diverged {
        status.set(EstimateStatus::DIVERGED);
    } else if variance[3].sqrt() > tuning.acquired_sigma_psi_rad
        || variance[2].sqrt() > tuning.acquired_sigma_v_mps
    {
        status.set(EstimateStatus::ACQUIRING);
    }
}

/// `value` if it is finite, else `fallback`.
pub(crate) fn finite_or(value: f64, fallback: f64) -> f64 {
    if value.is_finite() {
        value
    } else {
        fallback
    }
}

/// A prediction from a position and its 2x2 covariance block, if all are finite.
pub(crate) fn position_prediction(
    t_sim_s: f64,
    x_m: f64,
    y_m: f64,
    cov: &Matrix2<f64>,
) -> Option<PositionPrediction> {
    let off = 0.5 * (cov[(0, 1)] + cov[(1, 0)]);
    let cov_m2 = [[cov[(0, 0)], off], [off, cov[(1, 1)]]];
    (x_m.is_finite() && y_m.is_finite() && cov_m2.iter().flatten().all(|v| v.is_finite()))
        .then_some(PositionPrediction {
            t_sim_s,
            position: Position::new(x_m, y_m),
            cov_m2,
        })
}
