//! The cost of one Monte Carlo run of `estimator tables` (docs/lab-profile.md): one run of one
//! paper scenario for each estimator, as the tables do it (paper noise, the Luenberger fed the
//! known inputs, the error statistics and the mean frequency of the three error signals), the
//! same run without the mean frequency, and the mean frequency of one error signal alone.
//!
//! `cargo bench -p estimator-lab --bench tables`; a quick check: `-- --quick`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use estimator_core::estimate::Algo;
use estimator_core::luenberger::LuenbergerInputs;
use estimator_core::registry::EstimatorConfig;
use estimator_lab::metrics::MeanFreq;
use estimator_lab::run::{input_oracle, run_one_with, MeanFreqMetric};
use estimator_lab::RunSetup;
use vehicle::noise::{seed_for_run, NoiseSpec};
use vehicle::scenario::Scenario;

/// The scenario of the bench: 12 s, i.e. 120 000 radar samples at the paper's 1e-4 s.
const SCENARIO: &str = "lane_change";
const DT_TRUTH_S: f64 = 1e-4;

fn bench_run(c: &mut Criterion) {
    let Ok(scenario) = Scenario::paper(SCENARIO) else {
        eprintln!("no paper scenario '{SCENARIO}': nothing to bench");
        return;
    };
    let Ok(truth) = scenario.truth(DT_TRUTH_S, 1.0) else {
        eprintln!("the truth of '{SCENARIO}' failed: nothing to bench");
        return;
    };
    let config = EstimatorConfig {
        luenberger_inputs: LuenbergerInputs::Known,
        known_inputs: Some(input_oracle(&scenario)),
        dt_s: DT_TRUTH_S,
        ..EstimatorConfig::default()
    };
    let mut group = c.benchmark_group(format!("run_one/{SCENARIO}"));
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(8));
    for algo in [Algo::Ycoo, Algo::Luenberger] {
        for (label, metric) in [
            ("tables", MeanFreqMetric::Compute),
            ("no_mean_freq", MeanFreqMetric::Skip),
        ] {
            let setup = RunSetup {
                scenario: &scenario,
                truth: &truth,
                algo,
                config: config.clone(),
                noise: NoiseSpec::paper(),
                seed: seed_for_run(1, 1, 0),
                radar_stride: 1,
                init: scenario.init_state(),
                keep_trace: false,
            };
            group.bench_function(BenchmarkId::new(algo.name(), label), |b| {
                b.iter(|| run_one_with(black_box(&setup), metric).map(|o| o.rms))
            });
        }
    }
    group.finish();
}

fn bench_mean_freq(c: &mut Criterion) {
    let n = 120_000;
    // A noisy, slowly drifting error-like signal (deterministic, no RNG needed).
    let x: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * DT_TRUTH_S;
            1e-3 * (0.7 * t).sin() + 1e-4 * ((k * 7919 % 1000) as f64 / 1000.0 - 0.5)
        })
        .collect();
    let mut mf = MeanFreq::new();
    let mut group = c.benchmark_group("mean_freq");
    group.bench_function(BenchmarkId::from_parameter(n), |b| {
        b.iter(|| mf.compute(black_box(&x), 1.0 / DT_TRUTH_S))
    });
    group.finish();
}

criterion_group!(benches, bench_run, bench_mean_freq);
criterion_main!(benches);
