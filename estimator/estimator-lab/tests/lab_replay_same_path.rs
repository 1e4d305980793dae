//! The lab and replay run the same code path: the estimates `lab::run_one` computes for a noisy
//! realisation are bit-for-bit the ones `replay::SampleIntake` computes from the same measurements.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::{Algo, Position};
use estimator_core::intake::{InitPolicy, SampleIntake};
use estimator_core::registry::{build, EstimatorConfig};
use estimator_lab::{run_one, RunSetup};
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::radar_csv::radar_rows_from_truth;
use vehicle::scenario::Scenario;

#[test]
fn lab_and_replay_agree_bit_for_bit() {
    let scenario = Scenario::paper("lane_change").expect("builtin scenario");
    let mut short = scenario.clone();
    short.duration_s = 3.0;
    let truth = short.truth(1e-4, 1.0).expect("truth");
    let noise = NoiseSpec::paper();
    for algo in [Algo::Ycoo, Algo::Luenberger] {
        let setup = RunSetup {
            scenario: &short,
            truth: &truth,
            algo,
            config: EstimatorConfig::default(),
            noise,
            seed: 7,
            radar_stride: 10,
            init: short.init_state(),
            keep_trace: true,
        };
        let lab = run_one(&setup).expect("lab run");
        assert!(lab.diverged_at_s.is_none());

        let mut rng = RadarNoise::new(noise, 1e-3, 7).expect("noise");
        let rows = radar_rows_from_truth(&short, &truth, 10, &mut rng);
        let config = EstimatorConfig {
            radar: estimator_core::estimate::RadarHints::new(1e-3, 0.1),
            ..EstimatorConfig::default()
        };
        let mut tracker = SampleIntake::new(
            build(algo, &config).expect("build"),
            InitPolicy::Given(short.init_state()),
        );
        assert_eq!(rows.len(), lab.trace.len());
        for (row, expected) in rows.iter().zip(&lab.trace) {
            let m = row.position().map(|(x, y)| Position::new(x, y));
            let got = tracker.on_sample(row.t_s, m).expect("sample");
            assert_eq!(got.state, expected.state, "{algo} at t = {}", row.t_s);
            assert_eq!(got.inputs, expected.inputs);
        }
    }
}
