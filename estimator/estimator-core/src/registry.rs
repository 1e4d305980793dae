//! Building any estimator by name from one configuration: the only place that builds the
//! algorithms. A new algorithm is its module, one line in the `algorithms!` list of
//! [`crate::estimate`] (its name there gives `Algo::ALL`, parsing, the "unknown algorithm" message
//! and every help text that lists the algorithms) and its arm in [`build`] (the match is
//! exhaustive: without one the crate does not compile). The wire's code for it is the protocol's,
//! in `wire::payload::ALGO_CODES`; a test fails until the new name has one.

use vehicle::KinematicBicycle;

use crate::blend::BlendKind;
use crate::ekf::{Ekf, EkfTuning};
use crate::estimate::{Algo, Estimator, RadarHints};
use crate::imm::{Imm, ImmTuning};
use crate::luenberger::{InputOracle, Luenberger, LuenbergerInputs};
use crate::substep::MeasurementHold;
use crate::ycoo::Ycoo;
use crate::ycoo_robust::{RobustDesign, RobustTuning, YcooRobust};

/// Everything any estimator may need to be built.
#[derive(Clone)]
pub struct EstimatorConfig {
    /// Internal observer step (the paper's 1e-4 s).
    pub dt_s: f64,
    /// The model the estimator believes in (nominal geometry).
    pub model: KinematicBicycle,
    /// Paper weights or the smooth variant (YCOO only).
    pub blend: BlendKind,
    /// Zero or the true inputs (Luenberger only).
    pub luenberger_inputs: LuenbergerInputs,
    /// Required when `luenberger_inputs` is `Known`.
    pub known_inputs: Option<InputOracle>,
    /// The radar's nominal period and noise, for the filters and the robust YCOO's bandwidth rule.
    pub radar: RadarHints,
    /// How continuous-time observers see the measurement between radar instants.
    pub hold: MeasurementHold,
    /// `ycoo-robust` only: which Youla design runs its loop.
    pub robust_design: RobustDesign,
    /// `ycoo-robust` only: bandwidth multiplier (1 = the design's own choice;
    /// [`RobustTuning::bandwidth_scale`]), for trade-off studies.
    pub robust_bandwidth_scale: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            dt_s: 1e-4,
            model: KinematicBicycle::paper(),
            blend: BlendKind::Paper,
            luenberger_inputs: LuenbergerInputs::Zero,
            known_inputs: None,
            radar: RadarHints::new(1e-3, 0.1),
            hold: MeasurementHold::Linear,
            robust_design: RobustDesign::default(),
            robust_bandwidth_scale: 1.0,
        }
    }
}

/// Smallest internal step: below it a radar period costs millions of steps for no accuracy.
pub const MIN_DT_S: f64 = 1e-6;
/// Largest internal step: the paper's observers are unstable well before it (the YCOO loop needs
/// under about 1-2 ms, the Luenberger gains under about 2 ms).
pub const MAX_DT_S: f64 = 1e-2;

/// Why an estimator could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// An internal step out of [`MIN_DT_S`]..=[`MAX_DT_S`] (s).
    #[error("internal step dt_s = {0} must be in [{MIN_DT_S}, {MAX_DT_S}] s")]
    BadStep(f64),
    /// Luenberger with known inputs was asked for without them.
    #[error("luenberger with known inputs needs the true inputs (offline experiments only)")]
    MissingKnownInputs,
    /// The algorithm's design failed.
    #[error("design of '{algo}' failed: {reason}")]
    Design {
        /// The algorithm.
        algo: Algo,
        /// The design's error.
        reason: String,
    },
}

/// Builds the estimator `algo` with `cfg`.
///
/// # Example
///
/// Every algorithm by the name a user types, each started on the truth and stepped over one
/// radar period of 1 ms (each stays within 5 mm of the measured position); a name that is not an algorithm, or an internal step out of
/// [`MIN_DT_S`]..=[`MAX_DT_S`], is refused:
///
/// ```
/// use estimator_core::registry::{build, BuildError, EstimatorConfig};
/// use estimator_core::{Algo, Position, State};
///
/// let cfg = EstimatorConfig::default();
/// for name in ["ycoo", "ycoo-robust", "luenberger", "ekf", "imm"] {
///     let algo: Algo = name.parse().expect("a known name");
///     let mut est = build(algo, &cfg).expect("the defaults build every algorithm");
///     est.reset(&State::new(0.0, 0.0, 10.0, 0.0), 0.0);
///     let out = est.step_to(1e-3, Some(Position::new(0.01, 0.0)));
///     assert!(out.state.is_finite(), "{name}");
///     assert!((out.state.x_m - 0.01).abs() < 5e-3, "{name}: x {}", out.state.x_m);
/// }
///
/// let unknown = "kalman".parse::<Algo>().expect_err("not an algorithm");
/// assert!(unknown.to_string().contains("known: ycoo, ycoo-robust"));
///
/// let coarse = EstimatorConfig { dt_s: 0.1, ..EstimatorConfig::default() };
/// assert!(matches!(build(Algo::Ycoo, &coarse), Err(BuildError::BadStep(_))));
/// ```
pub fn build(algo: Algo, cfg: &EstimatorConfig) -> Result<Box<dyn Estimator>, BuildError> {
    if !(MIN_DT_S..=MAX_DT_S).contains(&cfg.dt_s) {
        return Err(BuildError::BadStep(cfg.dt_s));
    }
    match algo {
        Algo::Luenberger => {
            let oracle = match cfg.luenberger_inputs {
                LuenbergerInputs::Zero => None,
                LuenbergerInputs::Known => Some(
                    cfg.known_inputs
                        .clone()
                        .ok_or(BuildError::MissingKnownInputs)?,
                ),
            };
            Ok(Box::new(Luenberger::new(
                cfg.model, cfg.dt_s, cfg.hold, oracle,
            )))
        }
        Algo::Ycoo => {
            let ycoo = Ycoo::paper(cfg.model, cfg.dt_s, cfg.blend, cfg.hold).map_err(|e| {
                BuildError::Design {
                    algo,
                    reason: e.to_string(),
                }
            })?;
            Ok(Box::new(ycoo))
        }
        Algo::Ekf => Ok(Box::new(Ekf::new(
            cfg.model,
            EkfTuning::for_radar(cfg.radar),
        ))),
        Algo::Imm => Ok(Box::new(Imm::new(ImmTuning::for_radar(cfg.radar)))),
        Algo::YcooRobust => {
            let mut tuning = RobustTuning::for_radar(cfg.model, cfg.radar);
            tuning.design = cfg.robust_design;
            tuning.bandwidth_scale = cfg.robust_bandwidth_scale;
            let est = YcooRobust::new(cfg.model, tuning).map_err(|e| BuildError::Design {
                algo,
                reason: e.to_string(),
            })?;
            Ok(Box::new(est))
        }
    }
}
