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
//! * **Prediction is done here, not by the estimator**: `Estimator` has no pure predict
//!   method yet (`step_to` commits), so [`TrackFilter::predict`] extrapolates the last estimate
//!   at constant velocity along its heading, `x + V cos(psi) dt`, `y + V sin(psi) dt`, and builds
//!   the innovation covariance to first order from the estimate's variance diagonal
//!   (`StateEstimate::variance`, `[X, Y, V, psi]`, cross terms unknown and taken as 0):
//!
//!   ```text
//!   S = diag(var_x, var_y) + dt^2 J diag(var_v, var_psi) J^T + q dt^3 / 3 I + sigma^2 I,
//!   J = [[cos psi, -V sin psi], [sin psi, V cos psi]]
//!   ```
//!
//!   with `q` = [`EstimatorFactory::accel_psd_m2ps3`] for the manoeuvres the extrapolation does
//!   not know and `sigma` the radar's noise. An estimator without a variance (NaN, e.g. the
//!   robust YCOO) gives no covariance and is gated by distance ([`crate::gate`]). When the trait
//!   gains a pure `predict`, [`EstimatorFilter::predict`] should call it instead.

use estimator_core::estimate::{Algo, Estimator, Position, State, StateEstimate};
use estimator_core::registry::{build, EstimatorConfig};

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
        // step, so the first gate is the distance gate.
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
