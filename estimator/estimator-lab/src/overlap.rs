//! The experiment behind Tables II-IV: in each overlap of two observers' ranges, each observer
//! alone drives the YCOO's model copy while the vehicle drives straight at heading psi (10 m/s,
//! 10 s, the tables' noise), and the RMS of the heading error is recorded in degrees. The paper
//! uses these RMS values for the blend weights (eqs 78-79).

use rayon::prelude::*;
use serde::Serialize;
use vehicle::noise::{seed_for_run, NoiseSpec};
use vehicle::scenario::{InputProfile, Scenario, Truth, TruthModel};
use vehicle::State;

use crate::run::{run_with_metric, MeanFreqMetric};
use crate::{LabError, RunSetup};
use estimator_core::estimate::Algo;
use estimator_core::registry::EstimatorConfig;
use estimator_core::ycoo::Ycoo;

/// `(psi_deg, observer i, printed RMS_i, observer j, printed RMS_j)` of Tables II-IV (1-based).
pub const PAPER_ROWS: [(f64, usize, f64, usize, f64); 15] = [
    (50.0, 1, 0.0023, 2, 0.006),
    (55.0, 1, 0.0026, 2, 0.0055),
    (60.0, 1, 0.0029, 2, 0.0051),
    (65.0, 1, 0.0031, 2, 0.0046),
    (70.0, 1, 0.0033, 2, 0.0041),
    (170.0, 2, 0.0041, 3, 0.006),
    (175.0, 2, 0.0046, 3, 0.0055),
    (180.0, 2, 0.0051, 3, 0.0051),
    (185.0, 2, 0.0055, 3, 0.0046),
    (190.0, 2, 0.006, 3, 0.0041),
    (290.0, 3, 0.0041, 1, 0.0033),
    (295.0, 3, 0.0046, 1, 0.0031),
    (300.0, 3, 0.0051, 1, 0.0029),
    (305.0, 3, 0.0055, 1, 0.0026),
    (310.0, 3, 0.006, 1, 0.0023),
];

/// One row: both observers at one heading.
#[derive(Debug, Clone, Serialize)]
pub struct OverlapRow {
    /// The heading driven, deg.
    pub psi_deg: f64,
    /// The first observer (1-3).
    pub observer_i: usize,
    /// Mean over runs of the psi RMS with observer i alone (NaN if it diverged).
    pub rms_i_deg: f64,
    /// The paper's psi RMS for observer i, deg.
    pub paper_i_deg: f64,
    /// The second observer (1-3).
    pub observer_j: usize,
    /// Mean over runs of the psi RMS with observer j alone (NaN if it diverged), deg.
    pub rms_j_deg: f64,
    /// The paper's psi RMS for observer j, deg.
    pub paper_j_deg: f64,
}

/// A straight drive at heading `psi_deg`.
fn straight_at(psi_deg: f64, seconds: f64) -> Scenario {
    Scenario {
        name: format!("straight_at_{psi_deg}"),
        origin: "lab::overlap".into(),
        description: None,
        duration_s: seconds,
        model: TruthModel::Kinematic,
        vehicle: vehicle::KinematicBicycle::paper(),
        init: State::new(0.0, 0.0, 10.0, psi_deg.to_radians()),
        accel_mps2: InputProfile::constant(0.0),
        delta_deg: InputProfile::constant(0.0),
        dropouts: Vec::new(),
    }
}

fn psi_rms(
    scenario: &Scenario,
    truth: &Truth,
    observer: usize,
    config: &EstimatorConfig,
    noise: NoiseSpec,
    seed: u64,
) -> Result<f64, LabError> {
    let mut ycoo =
        Ycoo::paper(config.model, config.dt_s, config.blend, config.hold).map_err(|e| {
            LabError::Build(estimator_core::registry::BuildError::Design {
                algo: Algo::Ycoo,
                reason: e.to_string(),
            })
        })?;
    ycoo.force_observer(Some(observer - 1));
    let setup = RunSetup {
        scenario,
        truth,
        algo: Algo::Ycoo,
        config: config.clone(),
        noise,
        seed,
        radar_stride: 1,
        init: scenario.init_state(),
        keep_trace: false,
    };
    let out = run_with_metric(&setup, Box::new(ycoo), MeanFreqMetric::Skip)?;
    Ok(out.rms.psi_deg)
}

/// Runs every row of Tables II-IV with `runs` noise realisations each.
///
/// One truth per row (shared by its runs); the runs themselves, `rows x 2 observers x runs`
/// of them, are the parallel jobs, so that the two cores finish together; each row's mean is
/// then summed over its runs in run order, as one loop would.
pub fn overlap_tables(
    config: &EstimatorConfig,
    noise: NoiseSpec,
    seed: u64,
    runs: usize,
) -> Result<Vec<OverlapRow>, LabError> {
    let drives: Vec<(Scenario, Truth)> = PAPER_ROWS
        .par_iter()
        .map(|&(psi_deg, ..)| {
            let scenario = straight_at(psi_deg, 10.0);
            let truth = scenario
                .truth(config.dt_s, 1.0)
                .map_err(|e| LabError::Scenario(e.to_string()))?;
            Ok((scenario, truth))
        })
        .collect::<Result<_, LabError>>()?;
    let jobs: Vec<(usize, usize, usize)> = (0..PAPER_ROWS.len())
        .flat_map(|row| (0..2).flat_map(move |side| (0..runs).map(move |r| (row, side, r))))
        .collect();
    let rms_deg: Vec<f64> = jobs
        .par_iter()
        .map(|&(row, side, r)| {
            let (_, i, _, j, _) = PAPER_ROWS[row];
            let observer = if side == 0 { i } else { j };
            let (scenario, truth) = &drives[row];
            let seed = seed_for_run(seed ^ 0x7AB1E5, row as u64, r as u64);
            psi_rms(scenario, truth, observer, config, noise, seed)
        })
        .collect::<Result<_, LabError>>()?;
    let mean = |row: usize, side: usize| {
        let first = (row * 2 + side) * runs;
        let mut acc = 0.0;
        for value in &rms_deg[first..first + runs] {
            acc += value;
        }
        acc / runs as f64
    };
    Ok(PAPER_ROWS
        .iter()
        .enumerate()
        .map(|(row, &(psi_deg, i, paper_i, j, paper_j))| OverlapRow {
            psi_deg,
            observer_i: i,
            rms_i_deg: mean(row, 0),
            paper_i_deg: paper_i,
            observer_j: j,
            rms_j_deg: mean(row, 1),
            paper_j_deg: paper_j,
        })
        .collect())
}
