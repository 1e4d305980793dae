//! The one seam every algorithm implements, used the same way by the lab, by replay and by the
//! live process, so that offline and live results come from the same code path.

use std::fmt;
use std::str::FromStr;

pub use vehicle::{Inputs, State};

/// A radar position measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    /// X, m.
    pub x_m: f64,
    /// Y, m.
    pub y_m: f64,
}

impl Position {
    /// The position `(x_m, y_m)`.
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }

    /// Both coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite()
    }
}

/// Status bits carried with every estimate (and on the wire, see the `wire` crate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimateStatus(pub u32);

impl EstimateStatus {
    /// A measurement was applied at this instant.
    pub const MEASUREMENT_USED: u32 = 1 << 0;
    /// No measurement (dropout or rejected): the estimator predicted without correction.
    pub const COASTING: u32 = 1 << 1;
    /// The state is non-finite or has run away; the estimate is not to be trusted.
    pub const DIVERGED: u32 = 1 << 2;
    /// The measurement was rejected by an innovation gate (outlier or non-finite).
    pub const GATED: u32 = 1 << 3;
    /// The estimator re-initialised itself from measurements after detecting divergence.
    pub const REACQUIRED: u32 = 1 << 4;
    /// The estimator is still acquiring (heading/speed not yet observable).
    pub const ACQUIRING: u32 = 1 << 5;

    /// The status of a continuous-time observer's step: `MEASUREMENT_USED` or `COASTING`, plus
    /// `DIVERGED` when `diverged`.
    pub fn of_step(measured: bool, diverged: bool) -> EstimateStatus {
        let mut status = EstimateStatus(if measured {
            Self::MEASUREMENT_USED
        } else {
            Self::COASTING
        });
        if diverged {
            status.set(Self::DIVERGED);
        }
        status
    }

    /// Whether `bit` (one of the constants above) is set.
    pub fn has(self, bit: u32) -> bool {
        self.0 & bit != 0
    }

    /// Sets `bit`.
    pub fn set(&mut self, bit: u32) {
        self.0 |= bit;
    }
}

/// What an estimator reports at each radar instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateEstimate {
    /// The radar instant of the estimate, s.
    pub t_sim_s: f64,
    /// Position, speed and heading.
    pub state: State,
    /// Estimated (or, for filters without them, zero) steering and acceleration.
    pub inputs: Inputs,
    /// YCOO blend weights of observers 1-3 (zero for other algorithms).
    pub weights: [f64; 3],
    /// Diagonal of the state covariance in the order of [`State`] (filters only; NaN otherwise).
    pub variance: [f64; 4],
    /// What happened at this step (`EstimateStatus` bits).
    pub status: EstimateStatus,
}

/// A state estimator driven by position measurements.
///
/// Contract: `reset` sets the state at time `t_s`. Each `step_to` advances the estimator from its
/// current time to `t_sim_s` (which must not go backwards; an equal time integrates nothing) and
/// returns the estimate at `t_sim_s`. The measurement, if any, was taken at `t_sim_s`, and the
/// estimate returned for it already uses it: continuous-time observers (YCOO, Luenberger) hold it
/// over the interval that ends at `t_sim_s` (a sample-and-hold, as in the paper's fixed-step
/// simulation), filters apply it as an update at `t_sim_s` after predicting to it. `None` means
/// no measurement (a dropout): the estimator coasts over the interval.
///
/// # Example
///
/// An EKF built by name ([`crate::registry::build`]) for a 10 Hz radar with 0.1 m of noise,
/// started at the first measurement with a wrong heading and no speed, follows a vehicle that
/// drives along +x at 10 m/s; one sample is missing (`None`: it coasts):
///
/// ```
/// use estimator_core::registry::{build, EstimatorConfig};
/// use estimator_core::{Algo, EstimateStatus, Estimator, Position, RadarHints, State};
///
/// let cfg = EstimatorConfig {
///     radar: RadarHints::new(0.1, 0.1),
///     ..EstimatorConfig::default()
/// };
/// let mut ekf = build(Algo::Ekf, &cfg).expect("the EKF has nothing to design");
/// ekf.reset(&State::new(0.0, 0.0, 0.0, 0.5), 0.0);
/// let mut last = None;
/// for k in 1..=50 {
///     let t_s = 0.1 * f64::from(k);
///     let seen = (k != 20).then(|| Position::new(10.0 * t_s, 0.0));
///     let est = ekf.step_to(t_s, seen);
///     assert_eq!(est.t_sim_s, t_s);
///     if k == 20 {
///         assert!(est.status.has(EstimateStatus::COASTING));
///     }
///     last = Some(est);
/// }
/// let est = last.expect("50 steps");
/// assert!((est.state.x_m - 50.0).abs() < 0.5, "x {}", est.state.x_m);
/// assert!((est.state.v_mps - 10.0).abs() < 0.5, "v {}", est.state.v_mps);
/// assert!(est.state.psi_rad.abs() < 0.05, "psi {}", est.state.psi_rad);
/// ```
pub trait Estimator: Send {
    /// Sets the state to `init` at time `t_s` (s), forgetting everything before.
    fn reset(&mut self, init: &State, t_s: f64);
    /// Advances to `t_sim_s` (s) with the measurement taken then, if any, and returns the
    /// estimate at `t_sim_s` (the trait's contract).
    fn step_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> StateEstimate;

    /// Where the estimator expects the target at `t_sim_s`, with the covariance of that position,
    /// **without changing its state**: the position `step_to(t_sim_s, None)` would report next,
    /// computed on a copy. For a multi-target tracker, which must gate every detection against
    /// every track before it knows which one (if any) to apply.
    ///
    /// `None` (the default) when the estimator has no covariance to give (the observers) or
    /// cannot predict right now (diverged). A `t_sim_s` before the estimator's time predicts
    /// nothing: the current position is returned. Implementations allocate nothing on the heap.
    fn predict(&self, t_sim_s: f64) -> Option<PositionPrediction> {
        let _ = t_sim_s;
        None
    }
}

/// A pure prediction ([`Estimator::predict`]): position and its covariance at `t_sim_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionPrediction {
    /// The instant predicted, s.
    pub t_sim_s: f64,
    /// The predicted position.
    pub position: Position,
    /// Covariance of the predicted position, `[[var_x, cov_xy], [cov_xy, var_y]]` (m^2),
    /// symmetric positive definite. It does not include the measurement noise: a detection's
    /// innovation covariance is this plus `R`.
    pub cov_m2: [[f64; 2]; 2],
}

impl PositionPrediction {
    /// The covariance is finite, symmetric and positive definite.
    pub fn has_valid_covariance(&self) -> bool {
        let c = self.cov_m2;
        c.iter().flatten().all(|v| v.is_finite())
            && c[0][1] == c[1][0]
            && c[0][0] > 0.0
            && c[0][0] * c[1][1] - c[0][1] * c[1][0] > 0.0
    }
}

/// Declares [`Algo`] from one list: each algorithm once, with the name users type and whether it
/// acquires from the measurements. Its names, [`Algo::ALL`], parsing and the "unknown algorithm"
/// message all come from this list; [`crate::registry::build`] must then build it (the match
/// is exhaustive, so a new entry without a builder does not compile).
macro_rules! algorithms {
    ($($(#[$doc:meta])* $variant:ident = $name:literal, acquires: $acquires:literal;)+) => {
        /// Every algorithm the project knows, by the name users type.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
        pub enum Algo {
            $($(#[$doc])* #[cfg_attr(feature = "clap", value(name = $name))] $variant,)+
        }

        impl Algo {
            /// Every algorithm, in the order of the list.
            pub const ALL: [Algo; [$(Algo::$variant),+].len()] = [$(Algo::$variant),+];

            /// The name users type (`--algo`, `--estimators`, pipeline files).
            pub fn name(self) -> &'static str {
                match self {
                    $(Algo::$variant => $name,)+
                }
            }

            /// Whether it can start from the measurements alone (acquire position, heading and
            /// speed): the filters can; the paper's observers assume the true initial state.
            pub fn acquires(self) -> bool {
                match self {
                    $(Algo::$variant => $acquires,)+
                }
            }
        }
    };
}

algorithms! {
    /// The paper's YCOO: three Youla-designed observers driving a model copy, blended on heading.
    Ycoo = "ycoo", acquires: false;
    /// The robust YCOO for real radars (noise-aware bandwidth, gate, re-acquisition).
    YcooRobust = "ycoo-robust", acquires: true;
    /// The paper's baseline: the switched-gain Luenberger observer.
    Luenberger = "luenberger", acquires: false;
    /// The extended Kalman filter on the kinematic bicycle.
    Ekf = "ekf", acquires: true;
    /// The interacting multiple model filter (constant velocity and coordinated turn).
    Imm = "imm", acquires: true;
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An algorithm name that is not one of [`Algo::ALL`] (the message lists them).
#[derive(Debug, Clone, thiserror::Error)]
#[error("unknown algorithm '{given}' (known: {})", Algo::ALL.map(Algo::name).join(", "))]
pub struct UnknownAlgo {
    /// The name given.
    pub given: String,
}

impl FromStr for Algo {
    type Err = UnknownAlgo;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgo {
                given: s.to_string(),
            })
    }
}

/// What an estimator is told about the radar that feeds it: hints for tuning, not guarantees.
/// The filters and the robust YCOO tune their noise models and bandwidths from them; a hint that
/// is not positive and finite falls back to the algorithm's own default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadarHints {
    /// Nominal time between radar samples.
    pub period_s: f64,
    /// Nominal per-axis position noise sigma of one sample.
    pub meas_sigma_m: f64,
}

impl RadarHints {
    /// Hints of a radar with period `period_s` (s) and per-axis noise `meas_sigma_m` (m).
    pub const fn new(period_s: f64, meas_sigma_m: f64) -> Self {
        Self {
            period_s,
            meas_sigma_m,
        }
    }

    /// The period if it is positive and finite, else `fallback_s`.
    pub fn period_or(&self, fallback_s: f64) -> f64 {
        positive_or(self.period_s, fallback_s)
    }

    /// The noise sigma if it is positive and finite, else `fallback_m`.
    pub fn sigma_or(&self, fallback_m: f64) -> f64 {
        positive_or(self.meas_sigma_m, fallback_m)
    }

    /// The noise sigma if it is finite (clamped at 0, since noise-free is a valid hint), else
    /// `fallback_m`.
    pub fn sigma_or_zero_ok(&self, fallback_m: f64) -> f64 {
        if self.meas_sigma_m.is_finite() {
            self.meas_sigma_m.max(0.0)
        } else {
            fallback_m
        }
    }
}

fn positive_or(value: f64, fallback: f64) -> f64 {
    if value > 0.0 && value.is_finite() {
        value
    } else {
        fallback
    }
}

/// Speed beyond which a road-vehicle estimate is considered to have run away.
pub const RUNAWAY_SPEED_MPS: f64 = 150.0;
/// Position magnitude beyond which an estimate is considered to have run away.
pub const RUNAWAY_POSITION_M: f64 = 1.0e6;

/// A state that is non-finite or physically absurd for a road vehicle.
pub fn is_runaway(s: &State) -> bool {
    !s.is_finite()
        || s.v_mps.abs() > RUNAWAY_SPEED_MPS
        || s.x_m.abs() > RUNAWAY_POSITION_M
        || s.y_m.abs() > RUNAWAY_POSITION_M
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algo_names_and_codes_round_trip() {
        for a in Algo::ALL {
            assert_eq!(a.name().parse::<Algo>().ok(), Some(a));
        }
        let err = "kalman".parse::<Algo>().err().map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("kalman")));
    }
}
