//! The paper's observers on trajectories no other test uses: seeded random manoeuvres inside the
//! paper's operating range (eqs 21-23: speed 5-15 m/s, steering within +-5 deg, any heading), the
//! extra scenarios (a full 360 deg loop, a 2-20 m/s speed sweep, a dynamic-bicycle truth), with the
//! paper's noise and the true initial state, as in the paper. They must stay bounded and accurate.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::Algo;
use estimator_core::registry::EstimatorConfig;
use estimator_lab::{run_one, RunSetup};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vehicle::noise::NoiseSpec;
use vehicle::scenario::{InputProfile, Interp, Scenario, TruthModel};
use vehicle::{KinematicBicycle, State};

/// A random manoeuvre: steering knots every second within +-5 deg (linear), acceleration steps
/// that keep the speed within 5-15 m/s (zoh), a random initial heading.
fn random_scenario(seed: u64) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let duration_s = 10.0;
    let v0: f64 = rng.random_range(6.0..14.0);
    let mut delta = Vec::new();
    let mut accel = Vec::new();
    let mut v = v0;
    for k in 0..=10 {
        let t = k as f64;
        delta.push([t, rng.random_range(-5.0..5.0)]);
        let mut a: f64 = rng.random_range(-1.0..1.0);
        if v + a < 5.0 || v + a > 15.0 {
            a = -a;
        }
        v += a;
        accel.push([t, a]);
    }
    Scenario {
        name: format!("random_{seed}"),
        origin: "unseen_trajectories".into(),
        description: None,
        duration_s,
        model: TruthModel::Kinematic,
        vehicle: KinematicBicycle::paper(),
        init: State::new(0.0, 0.0, v0, rng.random_range(0.0..std::f64::consts::TAU)),
        accel_mps2: InputProfile {
            interp: Interp::Zoh,
            knots: accel,
        },
        delta_deg: InputProfile {
            interp: Interp::Linear,
            knots: delta,
        },
        dropouts: Vec::new(),
    }
}

fn check(scenario: &Scenario, algo: Algo) -> (f64, f64, f64) {
    let truth = scenario.truth(1e-4, 1.0).expect("truth");
    let setup = RunSetup {
        scenario,
        truth: &truth,
        algo,
        config: EstimatorConfig::default(),
        noise: NoiseSpec::paper(),
        seed: 11,
        radar_stride: 1,
        init: scenario.init_state(),
        keep_trace: false,
    };
    let out = run_one(&setup).expect("run");
    assert!(
        out.diverged_at_s.is_none(),
        "{algo} diverged on {} at {:?} s",
        scenario.name,
        out.diverged_at_s
    );
    eprintln!(
        "{:<22} {:<10} max pos {:.4} m, rms psi {:.4} deg, rms v {:.4} m/s",
        scenario.name, algo, out.max_abs.pos_m, out.rms.psi_deg, out.rms.v_mps
    );
    (out.max_abs.pos_m, out.rms.psi_deg, out.rms.v_mps)
}

/// Bounds `(max position error m, psi RMS deg, V RMS m/s)`, about 3x what was measured on these
/// seeds: the YCOO tracks psi to a few hundredths of a degree; the Luenberger, which is not told
/// the inputs, lags the heading in turns by up to a degree or two but holds the position tightly.
fn bounds(algo: Algo, kinematic_truth: bool) -> (f64, f64, f64) {
    match (algo, kinematic_truth) {
        (Algo::Ycoo, true) => (0.06, 0.12, 0.05),
        (Algo::Luenberger, true) => (0.01, 3.0, 0.3),
        // The dynamic bicycle is not the observers' model: heading errors of tenths of a degree.
        (_, _) => (0.06, 1.5, 0.05),
    }
}

fn assert_within(algo: Algo, s: &Scenario, got: (f64, f64, f64)) {
    let kinematic = matches!(s.model, TruthModel::Kinematic);
    let b = bounds(algo, kinematic);
    assert!(
        got.0 < b.0 && got.1 < b.1 && got.2 < b.2,
        "{algo} on {}: (pos, psi, v) = {got:?}, bounds {b:?}",
        s.name
    );
}

#[test]
fn random_manoeuvres_stay_bounded() {
    for seed in 0..12 {
        let s = random_scenario(seed);
        for algo in [Algo::Ycoo, Algo::Luenberger] {
            assert_within(algo, &s, check(&s, algo));
        }
    }
}

#[test]
fn extra_scenarios_stay_bounded() {
    for name in ["full_loop", "speed_sweep", "dynamic_lane_change"] {
        let s = Scenario::extra(name).expect("scenario");
        for algo in [Algo::Ycoo, Algo::Luenberger] {
            assert_within(algo, &s, check(&s, algo));
        }
    }
}
