//! Measuring the transient a blend puts into the YCOO when the estimated heading crosses the edge
//! of an overlap (section 3.3): the YCOO runs noise-free from the true initial state on the
//! `full_loop` scenario (a turn of more than 360 deg, so every edge is crossed), and at each step
//! where the set of active observers changes we record the one-step change of the blended input
//! estimate, beside the largest one-step change anywhere else in the run.

use rayon::prelude::*;
use serde::Serialize;
use vehicle::noise::NoiseSpec;
use vehicle::scenario::{Scenario, Truth};

use crate::run::{run_one_with, MeanFreqMetric};
use crate::{LabError, RunSetup};
use estimator_core::blend::BlendKind;
use estimator_core::estimate::Algo;
use estimator_core::registry::EstimatorConfig;

/// One crossing of an overlap edge.
#[derive(Debug, Clone, Serialize)]
pub struct Crossing {
    /// Time of the crossing, s.
    pub t_s: f64,
    /// The heading crossed (the overlap edge), deg.
    pub psi_deg: f64,
    /// One-step change of the steering estimate at the crossing.
    pub jump_delta_deg: f64,
    /// One-step change of the acceleration estimate at the crossing.
    pub jump_accel_mps2: f64,
}

/// The bump report of one blend.
#[derive(Debug, Clone, Serialize)]
pub struct BumpReport {
    /// The blend's name.
    pub blend: String,
    /// The scenario's name.
    pub scenario: String,
    /// Every crossing of an overlap edge.
    pub crossings: Vec<Crossing>,
    /// The largest steering jump at a crossing, deg.
    pub max_jump_delta_deg: f64,
    /// The largest acceleration jump at a crossing, m/s^2.
    pub max_jump_accel_mps2: f64,
    /// The largest one-step change more than 10 steps away from any crossing.
    pub elsewhere_max_jump_delta_deg: f64,
    /// The largest acceleration jump more than 10 steps away from any crossing, m/s^2.
    pub elsewhere_max_jump_accel_mps2: f64,
    /// RMS errors of the run.
    pub rms: crate::PerState,
    /// Simulated time of the first diverged estimate, if any, s.
    pub diverged_at_s: Option<f64>,
}

impl BumpReport {
    /// One line for the console: the blend, the jumps at and away from the crossings.
    pub fn summary_line(&self) -> String {
        format!(
            "  blend {:<6}: {} edge crossings; at the edges |d delta| up to {:.3e} deg, |d a| up to {:.3e} m/s^2 per step; elsewhere up to {:.3e} deg, {:.3e} m/s^2; RMS psi {:.4} deg, V {:.4} m/s{}",
            self.blend,
            self.crossings.len(),
            self.max_jump_delta_deg,
            self.max_jump_accel_mps2,
            self.elsewhere_max_jump_delta_deg,
            self.elsewhere_max_jump_accel_mps2,
            self.rms.psi_deg,
            self.rms.v_mps,
            match self.diverged_at_s {
                Some(t) => format!(", DIVERGED at {t:.4} s"),
                None => String::new(),
            }
        )
    }
}

fn active_set(w: &[f64; 3]) -> u8 {
    w.iter()
        .enumerate()
        .fold(0, |acc, (i, &x)| if x > 0.0 { acc | (1 << i) } else { acc })
}

/// The `full_loop` scenario and its truth at the step of `base`.
fn full_loop(base: &EstimatorConfig) -> Result<(Scenario, Truth), LabError> {
    let scenario = Scenario::extra("full_loop").map_err(|e| LabError::Scenario(e.to_string()))?;
    let truth = scenario
        .truth(base.dt_s, 1.0)
        .map_err(|e| LabError::Scenario(e.to_string()))?;
    Ok((scenario, truth))
}

/// Runs the YCOO with `blend` on `full_loop` and measures the transients.
pub fn measure(blend: BlendKind, base: &EstimatorConfig) -> Result<BumpReport, LabError> {
    let (scenario, truth) = full_loop(base)?;
    measure_on(blend, base, &scenario, &truth)
}

/// The reports of the paper's blend and the smooth one (in this order), on one truth.
pub fn measure_both(base: &EstimatorConfig) -> Result<Vec<BumpReport>, LabError> {
    let (scenario, truth) = full_loop(base)?;
    [BlendKind::Paper, BlendKind::Smooth]
        .par_iter()
        .map(|&blend| measure_on(blend, base, &scenario, &truth))
        .collect()
}

fn measure_on(
    blend: BlendKind,
    base: &EstimatorConfig,
    scenario: &Scenario,
    truth: &Truth,
) -> Result<BumpReport, LabError> {
    let mut config = base.clone();
    config.blend = blend;
    let setup = RunSetup {
        scenario,
        truth,
        algo: Algo::Ycoo,
        config,
        noise: NoiseSpec::None,
        seed: 0,
        radar_stride: 1,
        init: scenario.init_state(),
        keep_trace: true,
    };
    let out = run_one_with(&setup, MeanFreqMetric::Skip)?;
    let tr = &out.trace;
    let mut crossing_steps = Vec::new();
    let mut crossings = Vec::new();
    for k in 1..tr.len() {
        if active_set(&tr[k].weights) != active_set(&tr[k - 1].weights) {
            crossing_steps.push(k);
            crossings.push(Crossing {
                t_s: tr[k].t_sim_s,
                psi_deg: tr[k].state.psi_rad.to_degrees(),
                jump_delta_deg: (tr[k].inputs.delta_f_rad - tr[k - 1].inputs.delta_f_rad)
                    .to_degrees()
                    .abs(),
                jump_accel_mps2: (tr[k].inputs.accel_mps2 - tr[k - 1].inputs.accel_mps2).abs(),
            });
        }
    }
    let (mut far_d, mut far_a) = (0.0_f64, 0.0_f64);
    for k in 2..tr.len() {
        let near = crossing_steps.iter().any(|&c| k.abs_diff(c) <= 10);
        if !near {
            far_d = far_d.max(
                (tr[k].inputs.delta_f_rad - tr[k - 1].inputs.delta_f_rad)
                    .to_degrees()
                    .abs(),
            );
            far_a = far_a.max((tr[k].inputs.accel_mps2 - tr[k - 1].inputs.accel_mps2).abs());
        }
    }
    Ok(BumpReport {
        blend: match blend {
            BlendKind::Paper => "paper".into(),
            BlendKind::Smooth => "smooth".into(),
        },
        scenario: scenario.name.clone(),
        max_jump_delta_deg: crossings
            .iter()
            .map(|c| c.jump_delta_deg)
            .fold(0.0, f64::max),
        max_jump_accel_mps2: crossings
            .iter()
            .map(|c| c.jump_accel_mps2)
            .fold(0.0, f64::max),
        crossings,
        elsewhere_max_jump_delta_deg: far_d,
        elsewhere_max_jump_accel_mps2: far_a,
        rms: out.rms,
        diverged_at_s: out.diverged_at_s,
    })
}
