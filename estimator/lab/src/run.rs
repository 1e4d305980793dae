//! One Monte Carlo run of one estimator on one scenario: the truth of the scenario (integrated
//! once, shared by every run), radar samples taken every `radar_stride` truth rows with seeded
//! Gaussian noise (and no sample inside a dropout window), the estimator stepped to every radar
//! instant through the same `Estimator` trait the live process uses, and the errors against
//! truth at the radar instants ([`vehicle::StateError`]).

use std::sync::Arc;

use serde::Serialize;
use vehicle::noise::{NoiseError, NoiseSpec, RadarNoise};
use vehicle::scenario::{Scenario, Truth};
use vehicle::State;
use vehicle::StateError;

use crate::metrics::{self, MeanFreq};
use estimator_core::estimate::{Algo, EstimateStatus, Position, StateEstimate};
use estimator_core::luenberger::LuenbergerInputs;
use estimator_core::registry::{self, BuildError, EstimatorConfig};

/// One number per estimated state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PerState {
    pub pos_m: f64,
    pub psi_deg: f64,
    pub v_mps: f64,
}

impl PerState {
    pub const NAN: PerState = PerState {
        pos_m: f64::NAN,
        psi_deg: f64::NAN,
        v_mps: f64::NAN,
    };

    pub fn map(self, f: impl Fn(f64) -> f64) -> PerState {
        PerState {
            pos_m: f(self.pos_m),
            psi_deg: f(self.psi_deg),
            v_mps: f(self.v_mps),
        }
    }

    pub fn get(&self, state: usize) -> f64 {
        match state {
            0 => self.pos_m,
            1 => self.psi_deg,
            _ => self.v_mps,
        }
    }
}

/// Why a lab run could not be set up (a diverged estimator is an outcome, not an error).
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error(transparent)]
    Noise(#[from] NoiseError),
    #[error("radar stride must be at least 1 truth step")]
    BadStride,
    #[error("scenario '{0}' has an empty truth")]
    EmptyTruth(String),
    #[error("scenario: {0}")]
    Scenario(String),
    #[error("metric failed: {0}")]
    Metrics(#[from] metrics::MetricsError),
}

/// Everything one run needs.
#[derive(Clone)]
pub struct RunSetup<'a> {
    pub scenario: &'a Scenario,
    pub truth: &'a Truth,
    pub algo: Algo,
    pub config: EstimatorConfig,
    pub noise: NoiseSpec,
    pub seed: u64,
    /// A radar sample every this many truth rows (1 = the paper's 1e-4 s).
    pub radar_stride: usize,
    /// The estimator's initial state (the paper starts from the true one).
    pub init: State,
    /// Keep every estimate (for figures).
    pub keep_trace: bool,
}

/// What one run produced.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub rms: PerState,
    pub std: PerState,
    pub max_abs: PerState,
    /// Mean frequency of each error signal at the radar sample rate (MATLAB `meanfreq`).
    pub mean_freq_hz: PerState,
    pub radar_rate_hz: f64,
    /// Simulated time of the first estimate flagged as diverged.
    pub diverged_at_s: Option<f64>,
    pub samples: usize,
    pub trace: Vec<StateEstimate>,
}

/// The true inputs of `scenario` as an oracle (for `--luenberger-inputs known`).
pub fn input_oracle(scenario: &Scenario) -> estimator_core::luenberger::InputOracle {
    let scenario = Arc::new(scenario.clone());
    Arc::new(move |t_s| scenario.inputs_at(t_s))
}

/// The radar period of a setup: its stride times the truth step.
fn radar_period_s(setup: &RunSetup<'_>) -> f64 {
    let truth = setup.truth;
    let dt_truth_s = if truth.len() > 1 {
        truth.t_s[1] - truth.t_s[0]
    } else {
        1e-4
    };
    dt_truth_s * setup.radar_stride as f64
}

/// Runs one estimator, built from `setup.algo` and `setup.config`, over one noisy realisation.
pub fn run_one(setup: &RunSetup<'_>) -> Result<RunOutcome, LabError> {
    let mut config = setup.config.clone();
    config.radar.period_s = radar_period_s(setup);
    if config.luenberger_inputs == LuenbergerInputs::Known && config.known_inputs.is_none() {
        config.known_inputs = Some(input_oracle(setup.scenario));
    }
    let estimator = registry::build(setup.algo, &config)?;
    run_with(setup, estimator)
}

/// Runs a ready-made estimator over one noisy realisation of `setup` (its `algo` and `config`
/// are not used).
pub fn run_with(
    setup: &RunSetup<'_>,
    mut estimator: Box<dyn estimator_core::estimate::Estimator>,
) -> Result<RunOutcome, LabError> {
    if setup.radar_stride == 0 {
        return Err(LabError::BadStride);
    }
    let truth = setup.truth;
    if truth.is_empty() {
        return Err(LabError::EmptyTruth(setup.scenario.name.clone()));
    }
    let radar_period_s = radar_period_s(setup);
    let mut noise = RadarNoise::new(setup.noise, radar_period_s, setup.seed)?;

    let n_radar = (truth.len() - 1) / setup.radar_stride;
    let mut err_pos = Vec::with_capacity(n_radar);
    let mut err_psi = Vec::with_capacity(n_radar);
    let mut err_v = Vec::with_capacity(n_radar);
    let mut trace = Vec::with_capacity(if setup.keep_trace { n_radar + 1 } else { 0 });
    let mut diverged_at_s = None;

    let t0 = truth.t_s[0];
    estimator.reset(&setup.init, t0);
    let first = estimator.step_to(t0, Some(measure(truth, 0, &mut noise)));
    if setup.keep_trace {
        trace.push(first);
    }
    for k in 1..=n_radar {
        let row = k * setup.radar_stride;
        let t_s = truth.t_s[row];
        // Draw the noise even inside a dropout, so that runs stay aligned sample by sample.
        let measurement = measure(truth, row, &mut noise);
        let measurement = (!setup.scenario.is_dropout(t_s)).then_some(measurement);
        let est = estimator.step_to(t_s, measurement);
        if est.status.has(EstimateStatus::DIVERGED) {
            diverged_at_s = Some(t_s);
            if setup.keep_trace {
                trace.push(est);
            }
            break;
        }
        let s = &truth.states[row];
        let e = StateError::between(&est.state, s);
        err_pos.push(e.pos_m);
        err_psi.push(e.psi_deg);
        err_v.push(e.v_mps);
        if setup.keep_trace {
            trace.push(est);
        }
    }

    let radar_rate_hz = 1.0 / radar_period_s;
    if diverged_at_s.is_some() {
        return Ok(RunOutcome {
            rms: PerState::NAN,
            std: PerState::NAN,
            max_abs: PerState::NAN,
            mean_freq_hz: PerState::NAN,
            radar_rate_hz,
            diverged_at_s,
            samples: err_pos.len(),
            trace,
        });
    }
    let stats = |f: &dyn Fn(&[f64]) -> f64| PerState {
        pos_m: f(&err_pos),
        psi_deg: f(&err_psi),
        v_mps: f(&err_v),
    };
    let mut mf = MeanFreq::new();
    let mut freq = |x: &[f64]| mf.compute(x, radar_rate_hz).unwrap_or(f64::NAN);
    let mean_freq_hz = PerState {
        pos_m: freq(&err_pos),
        psi_deg: freq(&err_psi),
        v_mps: freq(&err_v),
    };
    Ok(RunOutcome {
        rms: stats(&metrics::rms),
        std: stats(&metrics::std),
        max_abs: stats(&metrics::max_abs),
        mean_freq_hz,
        radar_rate_hz,
        diverged_at_s,
        samples: err_pos.len(),
        trace,
    })
}

fn measure(truth: &Truth, row: usize, noise: &mut RadarNoise) -> Position {
    let (dx, dy) = noise.sample();
    let s = &truth.states[row];
    Position::new(s.x_m + dx, s.y_m + dy)
}
