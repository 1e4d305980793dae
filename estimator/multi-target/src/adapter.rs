//! The project's single-target estimators as track filters: [`EstimatorFilter`] wraps a boxed
//! `estimator_core::estimate::Estimator` built by `estimator_core::registry::build`, and
//! [`EstimatorFactory`] makes one per new track (behind the default `estimator` feature).
//!
//! * Algorithms: `ekf`, `imm` and `ycoo-robust`. `ycoo` and `luenberger` are refused
//!   ([`AdapterError::CannotAcquire`]): the paper's observers assume the true initial state and
//!   have no acquisition, so a track started from two noisy detections would not converge.
//! * **Start**: the EKF and the IMM are `reset` to the two-point state ([`TrackInit`]) at the
//!   second detection's time, and start from their own wide covariance.
//! * **The Kalman cover of the robust YCOO.** A fixed-gain observer cannot do two things a track
//!   needs. It cannot start: its discrete design runs its steady-state gain from the first
//!   sample, and reset to a two-point velocity (sigma `sqrt(2) sigma / T`, 7 m/s at 10 Hz and
//!   0.5 m) the loop takes seconds to forget the error (on the highway scene its first 1.5 s had
//!   twice the IMM's position error). And it cannot hold a standing car: at rest the bicycle
//!   cannot move sideways, so the lateral channel has no gain, the heading is unobservable, and
//!   the output was the raw detections (0.66 m mean error on the SUMO grid's standing cars,
//!   against the IMM's 0.34). So beside it runs a constant-velocity Kalman filter
//!   ([`CvKalman`], from the two-point start with its exact covariance) on every detection the
//!   track is given, and runs the track while the observer cannot: until its speed sigma is
//!   at most [`START_V_SIGMA_MPS`] (or for [`START_MAX_S`]; [`EstimatorFilter::starting`]), and
//!   while the vehicle stands (speed below [`STAND_ENTER_MPS`] or within 2 sigma of zero; until
//!   it is above [`STAND_LEAVE_MPS`] and 3 sigma from zero; [`EstimatorFilter::standing`]).
//!   Whenever the observer takes over it is `reset` to the Kalman filter's state; while covered
//!   it does not step. The Kalman filters (EKF, IMM) have none: the same start made the IMM
//!   worse on every scene of docs/association.md (the highway 11.82 -> 12.23).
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
//! [`TrackAlgo`] names the filter a track runs: the traffic IMM ([`crate::traffic_imm`], the
//! default) or one of the estimators above, and [`AlgoFactory`] makes either. [`build_tracker`]
//! builds a whole multi-target [`Tracker`] from that choice, the association and what is known
//! about the radar: the one place where `estimator track` (offline) and `tracker-run` (live)
//! make their tracker, so both track with the same configuration.

use estimator_core::estimate::{Algo, Estimator, Position, RadarHints, State, StateEstimate};
use estimator_core::registry::{build, EstimatorConfig};

use crate::tracker::{Association, Fov, RadarModel, Tracker, TrackerConfig, TrackerError};
use crate::traffic_imm::{TrafficImm, TrafficImmFactory};

use crate::cv::CvKalman;
use crate::filter::{
    Detection, FilterError, FilterFactory, Prediction, StateSpread, TrackFilter, TrackInit,
    TrackState, WeightedDetection,
};

/// Speed sigma at which a track's Kalman start hands over to its estimator, m/s (module docs):
/// a heading error of about 1 degree at 30 m/s, 3 degrees at 10 m/s.
pub const START_V_SIGMA_MPS: f64 = 0.5;
/// Longest Kalman start of a track, s: a slow or standing vehicle's speed sigma may stay above
/// [`START_V_SIGMA_MPS`] (its heading is unobservable anyway).
pub const START_MAX_S: f64 = 2.0;
/// Speed below which a fixed-gain estimator's vehicle stands and the Kalman filter holds it, m/s
/// (module docs; also any speed the Kalman filter cannot tell from zero, within 2 sigma): the
/// robust YCOO's lowest design speed (`estimator_core::ycoo_discrete::V_GRID_MIN_MPS`), under
/// which its lateral channel has next to no gain (the bicycle cannot move sideways at rest).
pub const STAND_ENTER_MPS: f64 = 1.0;
/// Speed above which a standing vehicle moves again and its estimator takes over, m/s (and 3
/// sigma from zero; twice [`STAND_ENTER_MPS`], so that noise does not switch it back and
/// forth).
pub const STAND_LEAVE_MPS: f64 = 2.0;

/// Why an [`EstimatorFactory`] cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum AdapterError {
    #[error(
        "algorithm '{0}' cannot start tracks: it assumes the true initial state and has no \
         acquisition (use ekf, imm or ycoo-robust)"
    )]
    /// The algorithm cannot start from measurements alone (ycoo, luenberger).
    CannotAcquire(Algo),
    /// The estimator could not be built.
    #[error("cannot build '{algo}': {reason}")]
    Build {
        /// The algorithm.
        algo: Algo,
        /// The registry's error.
        reason: String,
    },
    /// An acceleration density that is negative or not finite, (m/s^2)^2/Hz.
    #[error("accel_psd_m2ps3 must be finite and >= 0, got {0}")]
    BadPsd(f64),
}

/// One track's estimator (module docs).
pub struct EstimatorFilter {
    est: Box<dyn Estimator>,
    last: StateEstimate,
    meas_var_m2: f64,
    accel_psd_m2ps3: f64,
    /// The Kalman filter beside a fixed-gain estimator (module docs); `None` for the Kalman
    /// filters.
    cover: Option<KalmanCover>,
}

/// The constant-velocity Kalman filter that runs a fixed-gain estimator's track while the
/// estimator cannot: at the start, and while the vehicle stands (module docs). It sees every
/// detection the track is given, so it is ready whenever it is needed.
struct KalmanCover {
    kf: CvKalman,
    phase: CoverPhase,
    /// The start hands over at the latest at this time, s.
    start_until_t_s: f64,
}

/// Who runs the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CoverPhase {
    /// The Kalman filter, until its speed is known well enough.
    Starting,
    /// The estimator.
    Estimator,
    /// The Kalman filter, until the vehicle moves again.
    Standing,
}

impl EstimatorFilter {
    /// The last estimate as the estimator reported it.
    pub fn last_estimate(&self) -> &StateEstimate {
        &self.last
    }

    /// Whether the Kalman start still runs the track (module docs).
    pub fn starting(&self) -> bool {
        self.cover
            .as_ref()
            .is_some_and(|c| c.phase == CoverPhase::Starting)
    }

    /// Whether the track's vehicle stands, and the Kalman filter holds it (module docs).
    pub fn standing(&self) -> bool {
        self.cover
            .as_ref()
            .is_some_and(|c| c.phase == CoverPhase::Standing)
    }

    /// The Kalman filter, while it runs the track.
    fn covering(&self) -> Option<&CvKalman> {
        self.cover
            .as_ref()
            .filter(|c| c.phase != CoverPhase::Estimator)
            .map(|c| &c.kf)
    }

    /// After the Kalman filter's update at `t_s`: the estimator takes over when the start is
    /// sure enough of the speed (or its time is up) or a standing vehicle moves again, and
    /// hands the track to the Kalman filter when its vehicle stops (module docs). Returns whether
    /// the estimator was reset to the Kalman filter's state at `t_s`.
    fn switch_phase(&mut self, t_s: f64) -> bool {
        let Some(cover) = &mut self.cover else {
            return false;
        };
        let spread = cover.kf.spread();
        let v_mps = cover.kf.state().v_mps;
        let v_sigma_mps = spread.map_or(f64::INFINITY, |s| s.v_sigma_mps);
        // Standing: a speed below STAND_ENTER_MPS or not 2 sigma from zero; moving: above
        // STAND_LEAVE_MPS and 3 sigma from zero.
        let stands = v_mps <= STAND_ENTER_MPS.max(2.0 * v_sigma_mps);
        let moves = v_mps > STAND_LEAVE_MPS.max(3.0 * v_sigma_mps);
        let next = match cover.phase {
            CoverPhase::Starting
                if v_sigma_mps <= START_V_SIGMA_MPS || t_s >= cover.start_until_t_s =>
            {
                if moves {
                    CoverPhase::Estimator
                } else {
                    CoverPhase::Standing
                }
            }
            CoverPhase::Standing if moves => CoverPhase::Estimator,
            CoverPhase::Estimator if stands => CoverPhase::Standing,
            phase => phase,
        };
        let was = std::mem::replace(&mut cover.phase, next);
        let takes_over = next == CoverPhase::Estimator && was != CoverPhase::Estimator;
        if takes_over {
            self.reset_to_cover(t_s);
        }
        takes_over
    }

    /// Resets the estimator to the Kalman filter's state at `t_s`.
    fn reset_to_cover(&mut self, t_s: f64) {
        let Some(cover) = &self.cover else {
            return;
        };
        let s = cover.kf.state();
        let state = State::new(s.x_m, s.y_m, s.v_mps, s.psi_rad);
        self.est.reset(&state, t_s);
        self.last = StateEstimate {
            t_sim_s: t_s,
            state,
            variance: cover.kf.spread().map_or([f64::NAN; 4], |p| {
                [
                    p.var_x_m2,
                    p.var_y_m2,
                    p.v_sigma_mps * p.v_sigma_mps,
                    p.psi_sigma_rad * p.psi_sigma_rad,
                ]
            }),
            ..StateEstimate::default()
        };
    }
}

impl EstimatorFilter {
    /// The estimator's step, after the Kalman filter's (if any) and the phase it leads to: a
    /// covered track's estimator does not step (a fixed-gain loop would wind up on a standing
    /// vehicle it cannot observe) and is reset when it takes over.
    fn step_estimator(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        // A reset at t_s took the Kalman filter's update at t_s: the estimator starts after it.
        let just_reset = self.switch_phase(t_s);
        if self.covering().is_none() && !just_reset {
            self.last = self
                .est
                .step_to(t_s, detection.map(|d| Position::new(d.x_m, d.y_m)));
        }
        self.state()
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
        if let Some(kf) = self.covering() {
            return kf.predict(t_s);
        }
        if let Some(p) = self.est.predict(t_s) {
            let c = p.cov_m2;
            let r = self.meas_var_m2;
            return Prediction {
                x_m: p.position.x_m,
                y_m: p.position.y_m,
                innovation_cov_m2: Some([[c[0][0] + r, c[0][1]], [c[1][0], c[1][1] + r]]),
                state: None,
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
            state: None,
        }
    }

    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        if let Some(cover) = &mut self.cover {
            cover.kf.update(t_s, detection);
        }
        self.step_estimator(t_s, detection)
    }

    /// The Kalman filter's PDA update; the estimator's is the trait's default (the most likely
    /// hypothesis).
    fn update_weighted(
        &mut self,
        t_s: f64,
        hyps: &[WeightedDetection],
        weight_none: f64,
    ) -> TrackState {
        if let Some(cover) = &mut self.cover {
            cover.kf.update_weighted(t_s, hyps, weight_none);
        }
        self.step_estimator(t_s, crate::filter::most_likely(hyps, weight_none))
    }

    fn state(&self) -> TrackState {
        match self.covering() {
            Some(kf) => kf.state(),
            None => track_state(&self.last.state),
        }
    }

    /// From the estimate's variance diagonal (no cross terms), where it has one.
    fn spread(&self) -> Option<StateSpread> {
        if let Some(kf) = self.covering() {
            return kf.spread();
        }
        let [vx, vy, vv, vpsi] = self.last.variance;
        [vx, vy, vv, vpsi]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
            .then(|| StateSpread {
                var_x_m2: vx,
                var_y_m2: vy,
                cov_xy_m2: 0.0,
                v_sigma_mps: vv.sqrt(),
                psi_sigma_rad: vpsi.sqrt(),
            })
    }
}

/// Makes an [`EstimatorFilter`] of one algorithm per new track (module docs).
#[derive(Clone)]
pub struct EstimatorFactory {
    algo: Algo,
    cfg: EstimatorConfig,
    /// Acceleration spectral density for the adapter's prediction covariance, (m/s^2)^2 / Hz.
    pub accel_psd_m2ps3: f64,
    /// Whether tracks run a Kalman filter beside the estimator (module docs): not for the
    /// Kalman filters.
    kalman_cover: bool,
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
        if !algo.acquires() {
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
            kalman_cover: !matches!(algo, Algo::Ekf | Algo::Imm),
        })
    }

    /// The algorithm every filter runs.
    pub fn algo(&self) -> Algo {
        self.algo
    }
}

impl FilterFactory for EstimatorFactory {
    type Filter = EstimatorFilter;

    fn filters_fork(&self) -> bool {
        false
    }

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
        let r = sigma * sigma;
        Ok(EstimatorFilter {
            est,
            last,
            meas_var_m2: r,
            accel_psd_m2ps3: self.accel_psd_m2ps3,
            cover: self.kalman_cover.then(|| KalmanCover {
                kf: CvKalman::from_init(init, self.accel_psd_m2ps3, r),
                phase: CoverPhase::Starting,
                start_until_t_s: init.t_s + START_MAX_S,
            }),
        })
    }
}

/// The filter each confirmed track runs (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackAlgo {
    /// The traffic IMM ([`crate::traffic_imm`]): the default.
    TrafficImm,
    /// One of the project's estimators that can start tracks (ekf, imm, ycoo-robust).
    Estimator(Algo),
}

impl TrackAlgo {
    /// The default: the traffic IMM.
    pub const DEFAULT: TrackAlgo = TrackAlgo::TrafficImm;
    /// Every choice, the default first.
    pub const ALL: [TrackAlgo; 4] = [
        TrackAlgo::TrafficImm,
        TrackAlgo::Estimator(Algo::Ekf),
        TrackAlgo::Estimator(Algo::Imm),
        TrackAlgo::Estimator(Algo::YcooRobust),
    ];

    /// The association a tracker of this filter takes unless told: the PMBM filter for the
    /// traffic IMM; JPDA for the project's estimators, which cannot be copied for the PMBM's
    /// alternative hypotheses.
    pub fn default_association(self) -> Association {
        match self {
            TrackAlgo::TrafficImm => Association::Pmbm,
            TrackAlgo::Estimator(_) => Association::Jpda,
        }
    }

    /// The name users type (`traffic-imm`, or the estimator's).
    pub fn name(self) -> &'static str {
        match self {
            TrackAlgo::TrafficImm => "traffic-imm",
            TrackAlgo::Estimator(a) => a.name(),
        }
    }

    /// Whether its filters take the detection noise the tracker learns
    /// ([`TrackerConfig::learn_meas_noise`]): the traffic IMM does; the project's estimators are
    /// tuned for the stated sigma when they are made, and their innovation covariances are not
    /// calibrated as a Kalman filter's, so a sigma learnt from them would only mislead the
    /// tentative tracks (it fell to its floor, 0.05 m for a true 0.5 m, on the highway).
    pub fn takes_learnt_noise(self) -> bool {
        matches!(self, TrackAlgo::TrafficImm)
    }

    /// The names of [`TrackAlgo::ALL`], comma-separated.
    pub fn names() -> String {
        TrackAlgo::ALL.map(TrackAlgo::name).join(", ")
    }
}

impl std::fmt::Display for TrackAlgo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TrackAlgo {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(a) = TrackAlgo::ALL.into_iter().find(|a| a.name() == s) {
            return Ok(a);
        }
        match Algo::ALL.into_iter().find(|a| a.name() == s) {
            Some(a) => Err(AdapterError::CannotAcquire(a).to_string()),
            None => Err(format!(
                "unknown track filter '{s}' (one of: {})",
                TrackAlgo::names()
            )),
        }
    }
}

/// Makes the filter of a [`TrackAlgo`].
#[derive(Clone)]
pub enum AlgoFactory {
    /// Makes traffic IMMs.
    TrafficImm(TrafficImmFactory),
    /// Makes one of the project's estimators.
    Estimator(EstimatorFactory),
}

/// The filter an [`AlgoFactory`] makes (the IMM variant is about 2.2 kB with its prepared
/// prediction, the other about 150 B; the tracker boxes whichever it is).
#[allow(clippy::large_enum_variant)]
pub enum AlgoFilter {
    /// The traffic IMM.
    TrafficImm(TrafficImm),
    /// One of the project's estimators.
    Estimator(EstimatorFilter),
}

/// Calls `$call` on the filter inside an [`AlgoFilter`] (a `match`, not a virtual call: the
/// traffic IMM's methods inline into the tracker's loops).
macro_rules! on_inner {
    ($filter:expr, $f:ident => $call:expr) => {
        match $filter {
            AlgoFilter::TrafficImm($f) => $call,
            AlgoFilter::Estimator($f) => $call,
        }
    };
}

impl TrackFilter for AlgoFilter {
    fn predict(&self, t_s: f64) -> Prediction {
        on_inner!(self, f => f.predict(t_s))
    }
    fn predict_for_update(&mut self, t_s: f64) -> Prediction {
        on_inner!(self, f => f.predict_for_update(t_s))
    }
    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        on_inner!(self, f => f.update(t_s, detection))
    }
    fn state(&self) -> TrackState {
        on_inner!(self, f => f.state())
    }
    fn update_weighted(
        &mut self,
        t_s: f64,
        hyps: &[WeightedDetection],
        weight_none: f64,
    ) -> TrackState {
        on_inner!(self, f => f.update_weighted(t_s, hyps, weight_none))
    }
    fn spread(&self) -> Option<StateSpread> {
        on_inner!(self, f => f.spread())
    }
    fn set_meas_sigma(&mut self, sigma_m: f64) {
        on_inner!(self, f => f.set_meas_sigma(sigma_m))
    }
    /// The traffic IMM forks; the project's estimators cannot be copied.
    fn fork(&self) -> Option<Self> {
        match self {
            AlgoFilter::TrafficImm(f) => f.fork().map(AlgoFilter::TrafficImm),
            AlgoFilter::Estimator(_) => None,
        }
    }
}

impl FilterFactory for AlgoFactory {
    type Filter = AlgoFilter;
    fn create(&self, init: &TrackInit) -> Result<AlgoFilter, FilterError> {
        Ok(match self {
            AlgoFactory::TrafficImm(f) => AlgoFilter::TrafficImm(f.create(init)?),
            AlgoFactory::Estimator(f) => AlgoFilter::Estimator(f.create(init)?),
        })
    }
    fn filters_fork(&self) -> bool {
        matches!(self, AlgoFactory::TrafficImm(_))
    }
}

/// What a user chooses of a multi-target tracker beyond the radar: the track filter, the
/// association and, if known, the field of view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerChoice {
    /// The filter each confirmed track runs.
    pub algo: TrackAlgo,
    /// How confirmed tracks are associated with detections.
    pub association: Association,
    /// The field of view, if known (the clutter density is then over its area).
    pub fov: Option<Fov>,
}

impl Default for TrackerChoice {
    /// The traffic IMM with the PMBM filter, no field of view: the lowest mean GOSPA on every
    /// built-in and SUMO scene of `docs/association.md` (1-5 % below JPDA, mostly fewer missed
    /// and false targets), and it keeps a stopped queue apart (`tests/stopped_queue.rs`). JPDA
    /// is 2-16 times cheaper per scan, the choice at the largest scales
    /// (`docs/multi-target-pipeline.md`).
    fn default() -> Self {
        Self {
            algo: TrackAlgo::DEFAULT,
            association: TrackAlgo::DEFAULT.default_association(),
            fov: None,
        }
    }
}

impl TrackerChoice {
    /// The default for several radars fused ([`crate::track_polar_csv`]): the traffic IMM with
    /// JPDA. There the PMBM filter scores a lower GOSPA too (the four-radar junction of
    /// `docs/multi-radar.md`: 1.58 against 1.65), but a young track seen by one radar of the
    /// staggered scans drops out of the report for a scan when that radar misses it (6 in 80 s),
    /// and its ids switch more (22 against 13); JPDA's confirmed tracks do neither.
    pub fn for_fusion() -> Self {
        Self {
            association: Association::Jpda,
            ..Self::default()
        }
    }
}

/// Why [`build_tracker`] could not build a tracker (the cause is the source).
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The per-track estimators could not be made.
    #[error("building the {0} track filters")]
    Adapter(Algo, #[source] AdapterError),
    /// The traffic IMM's factory could not be made.
    #[error("building the traffic IMM track filters")]
    TrafficImm(#[source] FilterError),
    /// The tracker refused its configuration.
    #[error("building the multi-target tracker")]
    Tracker(#[source] TrackerError),
}

/// The multi-target tracker of `choice` for `radar`, stepping over `threads` threads: the
/// traffic IMM for the radar's sigma, or per-track estimators tuned with the radar's period and
/// sigma ([`EstimatorConfig`] defaults otherwise) and the adapter's acceleration density
/// [`RadarModel::accel_psd_m2ps3`]; the rules of [`TrackerConfig::for_radar`].
pub fn build_tracker(
    choice: &TrackerChoice,
    radar: &RadarModel,
    threads: usize,
) -> Result<Tracker<AlgoFactory>, BuildError> {
    build_tracker_with(choice, radar, threads, |_| {})
}

/// [`build_tracker`] with the configuration changed by `adjust` before the tracker is made (the
/// several-radar fusion's, [`crate::track_polar_csv`]).
pub fn build_tracker_with(
    choice: &TrackerChoice,
    radar: &RadarModel,
    threads: usize,
    adjust: impl FnOnce(&mut TrackerConfig),
) -> Result<Tracker<AlgoFactory>, BuildError> {
    let factory = match choice.algo {
        TrackAlgo::TrafficImm => AlgoFactory::TrafficImm(
            TrafficImmFactory::new(radar.meas_sigma_m).map_err(BuildError::TrafficImm)?,
        ),
        TrackAlgo::Estimator(algo) => {
            let est_cfg = EstimatorConfig {
                radar: RadarHints::new(radar.period_s, radar.meas_sigma_m),
                ..EstimatorConfig::default()
            };
            AlgoFactory::Estimator(
                EstimatorFactory::new(algo, est_cfg, radar.accel_psd_m2ps3())
                    .map_err(|e| BuildError::Adapter(algo, e))?,
            )
        }
    };
    let mut cfg = tracker_config(choice, radar, threads);
    adjust(&mut cfg);
    Tracker::new(cfg, factory).map_err(BuildError::Tracker)
}

/// The configuration [`build_tracker`] gives the tracker of `choice` for `radar` on `threads`
/// threads: the rules of [`TrackerConfig::for_radar`], the choice's association and field of
/// view, and the learnt detection noise for the filters that take it.
pub fn tracker_config(choice: &TrackerChoice, radar: &RadarModel, threads: usize) -> TrackerConfig {
    TrackerConfig {
        threads,
        association: choice.association,
        fov: choice.fov,
        learn_meas_noise: choice.algo.takes_learnt_noise(),
        ..TrackerConfig::for_radar(radar)
    }
}
