//! One Monte Carlo run of one estimator on one scenario: the truth of the scenario (integrated
//! once, shared by every run), radar samples taken every `radar_stride` truth rows with seeded
//! Gaussian noise (and no sample inside a dropout window), the estimator stepped to every radar
//! instant through the same `Estimator` trait the live process uses, and the errors against
//! truth at the radar instants ([`vehicle::StateError`]).
//!
//! Cost (docs/lab-profile.md): a run is dominated by the estimator's steps. Around them a run
//! allocates nothing per sample: the three error signals go into per-thread buffers that are
//! reused from run to run (sized once for the longest scenario seen), their RMS, STD and
//! max |error| come from one fused pass ([`metrics::Moments`]), and the mean frequency is a
//! real-input FFT done in place in those buffers with a per-thread cached plan. Experiments
//! that print only the RMS skip the FFT ([`MeanFreqMetric::Skip`]).

use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use serde::Serialize;
use vehicle::noise::{NoiseError, NoiseSpec, RadarNoise};
use vehicle::scenario::{Scenario, Truth};
use vehicle::StateError;
use vehicle::{Inputs, State};

use crate::metrics::{self, MeanFreq, Moments};
use estimator_core::estimate::{Algo, EstimateStatus, Position, StateEstimate};
use estimator_core::luenberger::LuenbergerInputs;
use estimator_core::registry::{self, BuildError, EstimatorConfig};

/// One number per estimated state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PerState {
    /// Position, m.
    pub pos_m: f64,
    /// Heading, deg.
    pub psi_deg: f64,
    /// Speed, m/s.
    pub v_mps: f64,
}

impl PerState {
    /// NaN for every state.
    pub const NAN: PerState = PerState {
        pos_m: f64::NAN,
        psi_deg: f64::NAN,
        v_mps: f64::NAN,
    };

    /// `f` applied to each state's number.
    pub fn map(self, f: impl Fn(f64) -> f64) -> PerState {
        PerState {
            pos_m: f(self.pos_m),
            psi_deg: f(self.psi_deg),
            v_mps: f(self.v_mps),
        }
    }

    /// The number of state `state`: 0 position, 1 heading, else speed.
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
    /// The estimator could not be built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The noise settings are refused.
    #[error(transparent)]
    Noise(#[from] NoiseError),
    /// A radar stride of 0.
    #[error("radar stride must be at least 1 truth step")]
    BadStride,
    /// The scenario's truth has no row.
    #[error("scenario '{0}' has an empty truth")]
    EmptyTruth(String),
    /// The scenario is refused.
    #[error("scenario: {0}")]
    Scenario(String),
    /// A metric could not be computed.
    #[error("metric failed: {0}")]
    Metrics(#[from] metrics::MetricsError),
}

/// Everything one run needs.
#[derive(Clone)]
pub struct RunSetup<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its truth.
    pub truth: &'a Truth,
    /// The algorithm.
    pub algo: Algo,
    /// How the estimator is built.
    pub config: EstimatorConfig,
    /// The radar's noise.
    pub noise: NoiseSpec,
    /// Seed of the noise.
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
    /// RMS errors.
    pub rms: PerState,
    /// Standard deviation of the errors.
    pub std: PerState,
    /// Largest absolute errors.
    pub max_abs: PerState,
    /// Mean frequency of each error signal at the radar sample rate (MATLAB `meanfreq`); NaN
    /// if the run was asked not to compute it ([`MeanFreqMetric::Skip`]).
    pub mean_freq_hz: PerState,
    /// Radar sample rate, Hz.
    pub radar_rate_hz: f64,
    /// Simulated time of the first estimate flagged as diverged.
    pub diverged_at_s: Option<f64>,
    /// Radar samples.
    pub samples: usize,
    /// Every estimate, when `keep_trace` was asked (else empty).
    pub trace: Vec<StateEstimate>,
}

/// The last answer of one oracle on this thread: `(oracle id, t_s bits) -> inputs`.
#[derive(Clone, Copy)]
struct OracleMemo {
    id: u64,
    t_bits: u64,
    inputs: Inputs,
}

static NEXT_ORACLE_ID: AtomicU64 = AtomicU64::new(1);

thread_local! {
    static ORACLE_MEMO: Cell<OracleMemo> = const {
        Cell::new(OracleMemo {
            id: 0,
            t_bits: 0,
            inputs: Inputs::ZERO,
        })
    };
}

/// The true inputs of `scenario` as an oracle (for `--luenberger-inputs known`).
///
/// The Luenberger observer asks at the start of each step for the time it asked last at the
/// end of the previous one (and at the radar instant for the time of its last stage), so the
/// oracle remembers its last answer on each thread: the same bits of `t_s` give the same
/// inputs without evaluating the profiles again. The answer is a pure function of `t_s`, so this
/// changes no number, also when one oracle is shared between threads.
pub fn input_oracle(scenario: &Scenario) -> estimator_core::luenberger::InputOracle {
    let scenario = Arc::new(scenario.clone());
    let id = NEXT_ORACLE_ID.fetch_add(1, Ordering::Relaxed);
    Arc::new(move |t_s: f64| {
        let t_bits = t_s.to_bits();
        ORACLE_MEMO.with(|memo| {
            let last = memo.get();
            if last.id == id && last.t_bits == t_bits {
                return last.inputs;
            }
            let inputs = scenario.inputs_at(t_s);
            memo.set(OracleMemo { id, t_bits, inputs });
            inputs
        })
    })
}

/// Whether a run computes the mean frequency of its error signals (a real FFT of each, the
/// largest cost of a run after the estimator's steps). The experiments that print only RMS
/// values skip it; their [`RunOutcome::mean_freq_hz`] is then NaN.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MeanFreqMetric {
    /// Compute the mean frequency.
    #[default]
    Compute,
    /// Skip it (NaN).
    Skip,
}

/// Buffers a run needs, kept per thread and reused from run to run.
struct RunScratch {
    err_pos_m: Vec<f64>,
    err_psi_deg: Vec<f64>,
    err_v_mps: Vec<f64>,
    mean_freq: MeanFreq,
}

impl RunScratch {
    fn new() -> Self {
        Self {
            err_pos_m: Vec::new(),
            err_psi_deg: Vec::new(),
            err_v_mps: Vec::new(),
            mean_freq: MeanFreq::new(),
        }
    }
}

thread_local! {
    static RUN_SCRATCH: RefCell<RunScratch> = RefCell::new(RunScratch::new());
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
    run_one_with(setup, MeanFreqMetric::Compute)
}

/// [`run_one`], computing the mean frequency or not.
pub fn run_one_with(
    setup: &RunSetup<'_>,
    mean_freq: MeanFreqMetric,
) -> Result<RunOutcome, LabError> {
    let mut config = setup.config.clone();
    config.radar.period_s = radar_period_s(setup);
    if config.luenberger_inputs == LuenbergerInputs::Known && config.known_inputs.is_none() {
        config.known_inputs = Some(input_oracle(setup.scenario));
    }
    let estimator = registry::build(setup.algo, &config)?;
    run_with_metric(setup, estimator, mean_freq)
}

/// Runs a ready-made estimator over one noisy realisation of `setup` (its `algo` and `config`
/// are not used).
pub fn run_with(
    setup: &RunSetup<'_>,
    estimator: Box<dyn estimator_core::estimate::Estimator>,
) -> Result<RunOutcome, LabError> {
    run_with_metric(setup, estimator, MeanFreqMetric::Compute)
}

/// [`run_with`], computing the mean frequency or not.
pub fn run_with_metric(
    setup: &RunSetup<'_>,
    estimator: Box<dyn estimator_core::estimate::Estimator>,
    mean_freq: MeanFreqMetric,
) -> Result<RunOutcome, LabError> {
    RUN_SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut scratch) => run_in(setup, estimator, mean_freq, &mut scratch),
        // Only if a run were started from inside a run on the same thread: use fresh buffers.
        Err(_) => run_in(setup, estimator, mean_freq, &mut RunScratch::new()),
    })
}

/// Runs `estimator` over one noisy realisation of `setup` with the error buffers of `scratch`:
/// checks the setup, steps the estimator through the radar instants, then scores the errors
/// (NaN if it diverged).
fn run_in(
    setup: &RunSetup<'_>,
    mut estimator: Box<dyn estimator_core::estimate::Estimator>,
    mean_freq: MeanFreqMetric,
    scratch: &mut RunScratch,
) -> Result<RunOutcome, LabError> {
    if setup.radar_stride == 0 {
        return Err(LabError::BadStride);
    }
    if setup.truth.is_empty() {
        return Err(LabError::EmptyTruth(setup.scenario.name.clone()));
    }
    let radar_period_s = radar_period_s(setup);
    let mut noise = RadarNoise::new(setup.noise, radar_period_s, setup.seed)?;
    let (trace, diverged_at_s) = step_through(setup, estimator.as_mut(), &mut noise, scratch);

    let radar_rate_hz = 1.0 / radar_period_s;
    let samples = scratch.err_pos_m.len();
    if diverged_at_s.is_some() {
        return Ok(RunOutcome {
            rms: PerState::NAN,
            std: PerState::NAN,
            max_abs: PerState::NAN,
            mean_freq_hz: PerState::NAN,
            radar_rate_hz,
            diverged_at_s,
            samples,
            trace,
        });
    }
    let [pos, psi, v] = Moments::of_each([
        &scratch.err_pos_m[..],
        &scratch.err_psi_deg[..],
        &scratch.err_v_mps[..],
    ]);
    let per_state = |f: fn(&Moments) -> f64| PerState {
        pos_m: f(&pos),
        psi_deg: f(&psi),
        v_mps: f(&v),
    };
    Ok(RunOutcome {
        rms: per_state(|m| m.rms),
        std: per_state(|m| m.std),
        max_abs: per_state(|m| m.max_abs),
        mean_freq_hz: mean_freqs_hz(scratch, mean_freq, radar_rate_hz),
        radar_rate_hz,
        diverged_at_s,
        samples,
        trace,
    })
}

/// Steps `estimator` from the setup's initial state through every radar instant of its truth
/// (measurements drawn from `noise`, none inside a dropout) and records the errors at each in
/// `scratch`; stops at a diverged estimate. Returns the estimates if the setup keeps a trace,
/// and the time of the divergence.
fn step_through(
    setup: &RunSetup<'_>,
    estimator: &mut dyn estimator_core::estimate::Estimator,
    noise: &mut RadarNoise,
    scratch: &mut RunScratch,
) -> (Vec<StateEstimate>, Option<f64>) {
    let truth = setup.truth;
    let n_radar = (truth.len() - 1) / setup.radar_stride;
    for buffer in [
        &mut scratch.err_pos_m,
        &mut scratch.err_psi_deg,
        &mut scratch.err_v_mps,
    ] {
        buffer.clear();
        buffer.reserve(n_radar);
    }
    let mut trace = Vec::with_capacity(if setup.keep_trace { n_radar + 1 } else { 0 });

    let t0 = truth.t_s[0];
    estimator.reset(&setup.init, t0);
    let first = estimator.step_to(t0, Some(measure(truth, 0, noise)));
    if setup.keep_trace {
        trace.push(first);
    }
    for k in 1..=n_radar {
        let row = k * setup.radar_stride;
        let t_s = truth.t_s[row];
        // Draw the noise even inside a dropout, so that runs stay aligned sample by sample.
        let measurement = measure(truth, row, noise);
        let measurement = (!setup.scenario.is_dropout(t_s)).then_some(measurement);
        let est = estimator.step_to(t_s, measurement);
        if est.status.has(EstimateStatus::DIVERGED) {
            if setup.keep_trace {
                trace.push(est);
            }
            return (trace, Some(t_s));
        }
        let e = StateError::between(&est.state, &truth.states[row]);
        scratch.err_pos_m.push(e.pos_m);
        scratch.err_psi_deg.push(e.psi_deg);
        scratch.err_v_mps.push(e.v_mps);
        if setup.keep_trace {
            trace.push(est);
        }
    }
    (trace, None)
}

/// The mean frequency of each error signal of `scratch` at `radar_rate_hz` (NaN when skipped or
/// not computable). The last use of the error signals: the FFT works in their buffers.
fn mean_freqs_hz(
    scratch: &mut RunScratch,
    mean_freq: MeanFreqMetric,
    radar_rate_hz: f64,
) -> PerState {
    let RunScratch {
        err_pos_m,
        err_psi_deg,
        err_v_mps,
        mean_freq: mf,
    } = scratch;
    let mut freq = |x: &mut Vec<f64>| match mean_freq {
        MeanFreqMetric::Compute => mf.compute_in_place(x, radar_rate_hz).unwrap_or(f64::NAN),
        MeanFreqMetric::Skip => f64::NAN,
    };
    PerState {
        pos_m: freq(err_pos_m),
        psi_deg: freq(err_psi_deg),
        v_mps: freq(err_v_mps),
    }
}

fn measure(truth: &Truth, row: usize, noise: &mut RadarNoise) -> Position {
    let (dx, dy) = noise.sample();
    let s = &truth.states[row];
    Position::new(s.x_m + dx, s.y_m + dy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use estimator_core::registry::EstimatorConfig;
    use vehicle::noise::NoiseSpec;

    fn short_lane_change() -> (Scenario, Truth) {
        let mut scenario = Scenario::paper("lane_change").expect("builtin scenario");
        scenario.duration_s = 0.6;
        let truth = scenario.truth(1e-4, 1.0).expect("truth");
        (scenario, truth)
    }

    fn setup<'a>(scenario: &'a Scenario, truth: &'a Truth, algo: Algo) -> RunSetup<'a> {
        RunSetup {
            scenario,
            truth,
            algo,
            config: EstimatorConfig {
                luenberger_inputs: LuenbergerInputs::Known,
                ..EstimatorConfig::default()
            },
            noise: NoiseSpec::paper(),
            seed: 11,
            radar_stride: 2,
            init: scenario.init_state(),
            keep_trace: false,
        }
    }

    #[test]
    fn reused_buffers_and_a_skipped_spectrum_change_no_number() {
        let (scenario, truth) = short_lane_change();
        for algo in [Algo::Ycoo, Algo::Luenberger] {
            let s = setup(&scenario, &truth, algo);
            let first = run_one(&s).expect("run");
            // A longer run in between leaves longer buffers behind.
            let mut long = s.clone();
            long.radar_stride = 1;
            run_one(&long).expect("run");
            let again = run_one(&s).expect("run");
            let skipped = run_one_with(&s, MeanFreqMetric::Skip).expect("run");
            assert_eq!(first.samples, 3000);
            for o in [&again, &skipped] {
                assert_eq!(
                    (o.rms, o.std, o.max_abs),
                    (first.rms, first.std, first.max_abs)
                );
            }
            assert_eq!(again.mean_freq_hz, first.mean_freq_hz);
            assert!(first.mean_freq_hz.pos_m.is_finite());
            assert!(skipped.mean_freq_hz.pos_m.is_nan());
        }
    }

    #[test]
    fn the_memoised_oracle_answers_as_the_scenario() {
        let (scenario, _) = short_lane_change();
        let oracle = input_oracle(&scenario);
        let other = input_oracle(&Scenario::paper("left_turn").expect("builtin scenario"));
        for t_s in [0.0, 0.1, 0.1, 0.25, 0.1, 2.0, 2.0, 5.5] {
            assert_eq!(oracle(t_s), scenario.inputs_at(t_s));
            // Another oracle asked at the same time on this thread gets its own answer.
            let _ = other(t_s);
            assert_eq!(oracle(t_s), scenario.inputs_at(t_s));
        }
    }

    #[test]
    fn a_zero_stride_is_an_error() {
        let (scenario, truth) = short_lane_change();
        let mut s = setup(&scenario, &truth, Algo::Ycoo);
        s.radar_stride = 0;
        assert!(matches!(run_one(&s), Err(LabError::BadStride)));
    }
}
