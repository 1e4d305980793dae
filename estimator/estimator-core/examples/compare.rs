//! Every estimator on one scenario, through the one seam: `cargo run --release -p estimator-core
//! --example compare -- [SCENARIO] [RATE_HZ] [SIGMA_M]` (default `lane_change` at 100 Hz with
//! 0.05 m of noise per axis, seed 1).
//!
//! The truth comes from the `vehicle` crate's scenario (at the paper's step of 1e-4 s), a radar
//! samples it at `RATE_HZ` with Gaussian noise, and each algorithm is built by name
//! (`estimator_core::registry::build`), reset on the true initial state and stepped to every
//! radar instant (`Estimator::step_to`). Prints, per algorithm, the RMS errors over the whole run
//! (position in m, heading in deg, speed in m/s) and the mean time of one step.

use std::time::Instant;

use estimator_core::registry::{build, EstimatorConfig};
use estimator_core::{Algo, Position, RadarHints};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use vehicle::scenario::Scenario;
use vehicle::StateError;

/// The paper's truth step (s).
const TRUTH_DT_S: f64 = 1e-4;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "lane_change".to_string());
    let rate_hz: f64 = args.next().map_or(Ok(100.0), |a| a.parse())?;
    let sigma_m: f64 = args.next().map_or(Ok(0.05), |a| a.parse())?;
    if !(rate_hz > 0.0 && rate_hz <= 1.0 / TRUTH_DT_S) {
        return Err(format!(
            "RATE_HZ must be in (0, {}], got {rate_hz}",
            1.0 / TRUTH_DT_S
        )
        .into());
    }
    let noise = Normal::new(0.0, sigma_m)?;

    let scenario = Scenario::builtin(&name)?;
    let truth = scenario.truth(TRUTH_DT_S, 1.0)?;
    let stride = ((1.0 / rate_hz) / TRUTH_DT_S).round().max(1.0) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // (truth row, measurement): the same noisy samples for every algorithm.
    let samples: Vec<(usize, Option<Position>)> = (stride..truth.len())
        .step_by(stride)
        .map(|k| {
            let s = truth.states[k];
            let seen = !scenario.is_dropout(truth.t_s[k]);
            let (nx, ny) = (noise.sample(&mut rng), noise.sample(&mut rng));
            (k, seen.then(|| Position::new(s.x_m + nx, s.y_m + ny)))
        })
        .collect();

    let cfg = EstimatorConfig {
        radar: RadarHints::new(stride as f64 * TRUTH_DT_S, sigma_m),
        ..EstimatorConfig::default()
    };
    println!(
        "scenario {name}: {} radar samples at {rate_hz} Hz, noise {sigma_m} m per axis",
        samples.len()
    );
    println!(
        "{:<12} {:>10} {:>12} {:>10} {:>10}",
        "algorithm", "rms pos m", "rms psi deg", "rms v m/s", "step us"
    );
    for algo in Algo::ALL {
        let mut est = build(algo, &cfg)?;
        est.reset(&scenario.init_state(), 0.0);
        let (mut pos2, mut psi2, mut v2) = (0.0, 0.0, 0.0);
        let started = Instant::now();
        for &(k, measurement) in &samples {
            let out = est.step_to(truth.t_s[k], measurement);
            let e = StateError::between(&out.state, &truth.states[k]);
            pos2 += e.pos_m * e.pos_m;
            psi2 += e.psi_deg * e.psi_deg;
            v2 += e.v_mps * e.v_mps;
        }
        let n = samples.len().max(1) as f64;
        let step_us = started.elapsed().as_secs_f64() * 1e6 / n;
        println!(
            "{:<12} {:>10.4} {:>12.4} {:>10.4} {:>10.1}",
            algo.name(),
            (pos2 / n).sqrt(),
            (psi2 / n).sqrt(),
            (v2 / n).sqrt(),
            step_us
        );
    }
    Ok(())
}
