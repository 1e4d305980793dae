//! The project's single-target estimators as track filters: [`EstimatorFilter`] wraps a boxed
//! `estimator_core::estimate::Estimator` built by `estimator_core::registry::build`, and
//! [`EstimatorFactory`] makes one per new track (behind the default `estimator` feature).
//!
//! * Algorithms: `ekf`, `imm` and `ycoo-robust`. `ycoo` and `luenberger` are refused
//!   ([`AdapterError::CannotAcquire`]): the paper's observers assume the true initial state and
//!   have no acquisition, so a track started from two noisy detections would not converge.
//! * Start: the estimator is `reset` to the two-point state ([`TrackInit`]) at the second
//!   detection's time.
//! * Update: [`TrackFilter::update`] is `step_to(t, detection)`.
//! * **Prediction**: [`TrackFilter::predict`] calls the estimator's pure
//!   `Estimator::predict` when it gives one (the EKF and the IMM: their mean and covariance
//!   propagated on a copy, so the gate sees exactly the prior the update will use), and the
//!   innovation covariance is that position covariance plus `sigma^2 I`, `sigma` the radar's
//!   noise. Otherwise (an estimator without a covariance, e.g. the robust YCOO, or one that has
//!   diverged) it extrapolates the last estimate at constant velocity along its heading,
//!   `x + V cos(psi) dt`, `y + V sin(psi) dt`, and builds the innovation covariance to first
//!   order from the estimate's variance diagonal (`StateEstimate::variance`, `[X, Y, V, psi]`,
//!   cross terms unknown and taken as 0):
//!
//!   ```text
//!   S = diag(var_x, var_y) + dt^2 J diag(var_v, var_psi) J^T + q dt^3 / 3 I + sigma^2 I,
//!   J = [[cos psi, -V sin psi], [sin psi, V cos psi]]
//!   ```
//!
//!   with `q` = [`EstimatorFactory::accel_psd_m2ps3`] for the manoeuvres the extrapolation does
//!   not know. An estimator without a variance (NaN) gives no covariance and is gated by
//!   distance ([`crate::gate`]).
//!
//! [`estimator_tracker`] builds a whole multi-target [`Tracker`] of one algorithm from what is
//! known about the radar: the one place where `estimator track` (offline) and `tracker-run`
//! (live) make their tracker, so both track with the same configuration.

use estimator_core::estimate::{Algo, Estimator, Position, RadarHints, State, StateEstimate};
use estimator_core::registry::{build, EstimatorConfig};

use crate::tracker::{RadarModel, Tracker, TrackerConfig, TrackerError};

use crate::filter::{
    Detection, FilterError, FilterFactory, Prediction, TrackFilter, TrackInit, TrackState,
};

/// Why an [`EstimatorFactory`] cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum AdapterError {
    #[error(
        "algorithm '{0}' cannot start tracks: it assumes the true initial state and has no \
         acquisition (use ekf, imm or ycoo-robust)"
    )]
    CannotAcquire(Algo),
    #[error("cannot build '{algo}': {reason}")]
    Build { algo: Algo, reason: String },
    #[error("accel_psd_m2ps3 must be finite and >= 0, got {0}")]
    BadPsd(f64),
}

/// One track's estimator (module docs).
pub struct EstimatorFilter {
    est: Box<dyn Estimator>,
    last: StateEstimate,
    meas_var_m2: f64,
    accel_psd_m2ps3: f64,
}

impl EstimatorFilter {
    /// The last estimate as the estimator reported it.
    pub fn last_estimate(&self) -> &StateEstimate {
        &self.last
    }
}

fn track_state(s: &State) -> TrackState {
    TrackState {
        x_m: s.x_m,
        y_m: s.y_m,
        v_mps: s.v_mps,
        psi_rad: s.psi_rad,
    }
}

impl TrackFilter for EstimatorFilter {
    fn predict(&self, t_s: f64) -> Prediction {
        if let Some(p) = self.est.predict(t_s) {
            let c = p.cov_m2;
            let r = self.meas_var_m2;
            return Prediction {
                x_m: p.position.x_m,
                y_m: p.position.y_m,
                innovation_cov_m2: Some([[c[0][0] + r, c[0][1]], [c[1][0], c[1][1] + r]]),
            };
        }
        let s = &self.last.state;
        let dt = (t_s - self.last.t_sim_s).max(0.0);
        let (sin, cos) = s.psi_rad.sin_cos();
        let x_m = s.x_m + s.v_mps * cos * dt;
        let y_m = s.y_m + s.v_mps * sin * dt;
        let [vx, vy, vv, vpsi] = self.last.variance;
        let innovation_cov_m2 =
            (vx.is_finite() && vy.is_finite() && vv.is_finite() && vpsi.is_finite()).then(|| {
                let dt2 = dt * dt;
                let vv_psi = s.v_mps * s.v_mps * vpsi;
                let add = self.accel_psd_m2ps3 * dt2 * dt / 3.0 + self.meas_var_m2;
                let sxx = vx + dt2 * (vv * cos * cos + vv_psi * sin * sin) + add;
                let syy = vy + dt2 * (vv * sin * sin + vv_psi * cos * cos) + add;
                let sxy = dt2 * cos * sin * (vv - vv_psi);
                [[sxx, sxy], [sxy, syy]]
            });
        Prediction {
            x_m,
            y_m,
            innovation_cov_m2,
        }
    }

    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        self.last = self
            .est
            .step_to(t_s, detection.map(|d| Position::new(d.x_m, d.y_m)));
        track_state(&self.last.state)
    }

    fn state(&self) -> TrackState {
        track_state(&self.last.state)
    }
}

/// Makes an [`EstimatorFilter`] of one algorithm per new track (module docs).
#[derive(Clone)]
pub struct EstimatorFactory {
    algo: Algo,
    cfg: EstimatorConfig,
    /// Acceleration spectral density for the adapter's prediction covariance, (m/s^2)^2 / Hz.
    pub accel_psd_m2ps3: f64,
}

impl EstimatorFactory {
    /// A factory for `algo` with `cfg` (its `radar` hints should be the scene's radar period and
    /// sigma: the filters' tuning and the adapter's measurement variance come from them); refuses
    /// the algorithms that cannot acquire and checks that `algo` builds.
    pub fn new(
        algo: Algo,
        cfg: EstimatorConfig,
        accel_psd_m2ps3: f64,
    ) -> Result<Self, AdapterError> {
        if matches!(algo, Algo::Ycoo | Algo::Luenberger) {
            return Err(AdapterError::CannotAcquire(algo));
        }
        if !(accel_psd_m2ps3.is_finite() && accel_psd_m2ps3 >= 0.0) {
            return Err(AdapterError::BadPsd(accel_psd_m2ps3));
        }
        build(algo, &cfg).map_err(|e| AdapterError::Build {
            algo,
            reason: e.to_string(),
        })?;
        Ok(Self {
            algo,
            cfg,
            accel_psd_m2ps3,
        })
    }

    pub fn algo(&self) -> Algo {
        self.algo
    }
}

impl FilterFactory for EstimatorFactory {
    type Filter = EstimatorFilter;

    fn create(&self, init: &TrackInit) -> Result<EstimatorFilter, FilterError> {
        let mut est = build(self.algo, &self.cfg).map_err(|e| FilterError(e.to_string()))?;
        let s = init.state;
        let state = State::new(s.x_m, s.y_m, s.v_mps, s.psi_rad);
        est.reset(&state, init.t_s);
        let sigma = self.cfg.radar.sigma_or(0.1);
        // The estimate at the start is the reset state; its variance is unknown until the first
        // step, so without a pure prediction the first gate is the distance gate.
        let last = StateEstimate {
            t_sim_s: init.t_s,
            state,
            variance: [f64::NAN; 4],
            ..StateEstimate::default()
        };
        Ok(EstimatorFilter {
            est,
            last,
            meas_var_m2: sigma * sigma,
            accel_psd_m2ps3: self.accel_psd_m2ps3,
        })
    }
}

/// Why [`estimator_tracker`] could not build a tracker (the cause is the source).
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("building the {0} track filters")]
    Adapter(Algo, #[source] AdapterError),
    #[error("building the multi-target tracker")]
    Tracker(#[source] TrackerError),
}

/// The multi-target tracker of `algo` for `radar`, stepping over `threads` threads: per-track
/// estimators tuned with the radar's period and sigma ([`EstimatorConfig`] defaults otherwise),
/// the adapter's acceleration density [`RadarModel::accel_psd_m2ps3`], and the rules of
/// [`TrackerConfig::for_radar`].
pub fn estimator_tracker(
    algo: Algo,
    radar: &RadarModel,
    threads: usize,
) -> Result<Tracker<EstimatorFactory>, BuildError> {
    let est_cfg = EstimatorConfig {
        radar: RadarHints::new(radar.period_s, radar.meas_sigma_m),
        ..EstimatorConfig::default()
    };
    let factory = EstimatorFactory::new(algo, est_cfg, radar.accel_psd_m2ps3())
        .map_err(|e| BuildError::Adapter(algo, e))?;
    let cfg = TrackerConfig {
        threads,
        ..TrackerConfig::for_radar(radar)
    };
    Tracker::new(cfg, factory).map_err(BuildError::Tracker)
}
