//! `ycoo-robust` with the discrete design (`RobustDesign::Discrete`) in the cells of the
//! evaluation matrix that the continuous design failed (docs/robust-ycoo.md), and the regression
//! test of the psi/V defect (the lateral design scheduled on the noisy model speed).
//!
//! Every comparison is against the best of the EKF and the IMM on the same samples, from the same
//! (true) initial state, over [`SEEDS`] seeded noise draws; the threshold is the project's goal,
//! 1.5x the best filter's RMS, and only the states where the matrix shows the goal reached are
//! asserted (the others are listed in docs/robust-ycoo.md with their ratios). No timing is
//! asserted.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::{Algo, EstimateStatus, Estimator, Position, RadarHints};
use estimator_core::registry::{build, EstimatorConfig};
use estimator_core::ycoo_robust::{RobustDesign, RobustTuning, YcooRobust};
use vehicle::angle::wrap_180_deg;
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::scenario::{Scenario, Truth};
use vehicle::{KinematicBicycle, State};

/// The project's goal for the robust YCOO: within this factor of the best filter's RMS.
const GOAL_RATIO: f64 = 1.5;
/// Seeded noise draws per cell (the matrix's `--runs 5`).
const SEEDS: u64 = 5;

#[derive(Debug, Clone, Copy, Default)]
struct Rms {
    pos_m: f64,
    psi_deg: f64,
    v_mps: f64,
    /// Largest position error at a scored instant.
    pos_max_m: f64,
    diverged: bool,
}

fn discrete(rate_hz: f64, sigma_m: f64, design: RobustDesign) -> Box<dyn Estimator> {
    discrete_with(rate_hz, sigma_m, design, true)
}

/// As [`discrete`], the reported output with or without the loop's error filter
/// (`RobustTuning::loop_error_filter`).
fn discrete_with(
    rate_hz: f64,
    sigma_m: f64,
    design: RobustDesign,
    error_filter: bool,
) -> Box<dyn Estimator> {
    let model = KinematicBicycle::paper();
    let mut t = RobustTuning::for_radar(model, RadarHints::new(1.0 / rate_hz, sigma_m));
    t.design = design;
    t.loop_error_filter = error_filter;
    Box::new(YcooRobust::new(model, t).expect("design"))
}

fn filter(a: Algo, rate_hz: f64, sigma_m: f64) -> Box<dyn Estimator> {
    let cfg = EstimatorConfig {
        radar: RadarHints::new(1.0 / rate_hz, sigma_m),
        ..EstimatorConfig::default()
    };
    build(a, &cfg).expect("builds")
}

/// RMS over `SEEDS` runs of `make()` on `case` (errors from 1 s, the matrix's settle time).
fn run(
    make: &dyn Fn() -> Box<dyn Estimator>,
    case: &(Scenario, Truth),
    rate_hz: f64,
    sigma_m: f64,
) -> Rms {
    let (sc, truth) = case;
    let stride = (1e4 / rate_hz).round() as usize;
    let (mut sp, mut sa, mut sv, mut n) = (0.0, 0.0, 0.0, 0usize);
    let mut out = Rms::default();
    for seed in 0..SEEDS {
        let mut est = make();
        let mut noise = RadarNoise::with_sigma(sigma_m, 40 + seed).expect("noise");
        est.reset(&truth.states[0], truth.t_s[0]);
        for k in (0..truth.len()).step_by(stride) {
            let (t, s) = (truth.t_s[k], truth.states[k]);
            let m = noise
                .measure(s.x_m, s.y_m, sc.is_dropout(t))
                .map(|(x, y)| Position::new(x, y));
            let e = est.step_to(t, m);
            if e.status.has(EstimateStatus::DIVERGED) || !e.state.is_finite() {
                out.diverged = true;
                return out;
            }
            if t >= 1.0 {
                let p = (e.state.x_m - s.x_m).hypot(e.state.y_m - s.y_m);
                sp += p * p;
                sa += wrap_180_deg((e.state.psi_rad - s.psi_rad).to_degrees()).powi(2);
                sv += (e.state.v_mps - s.v_mps).powi(2);
                out.pos_max_m = out.pos_max_m.max(p);
                n += 1;
            }
        }
    }
    let n = n.max(1) as f64;
    out.pos_rms_m_set((sp / n).sqrt(), (sa / n).sqrt(), (sv / n).sqrt());
    out
}

impl Rms {
    fn pos_rms_m_set(&mut self, p: f64, a: f64, v: f64) {
        self.pos_m = p;
        self.psi_deg = a;
        self.v_mps = v;
    }
}

fn scenario(name: &str) -> (Scenario, Truth) {
    let s = Scenario::builtin(name).expect("built-in scenario");
    let truth = s.paper_truth().expect("truth");
    (s, truth)
}

/// `(discrete, best filter)` per state on one cell.
fn cell(name: &str, rate_hz: f64, sigma_m: f64) -> (Rms, Rms) {
    let case = scenario(name);
    let d = run(
        &|| discrete(rate_hz, sigma_m, RobustDesign::Discrete),
        &case,
        rate_hz,
        sigma_m,
    );
    let e = run(
        &|| filter(Algo::Ekf, rate_hz, sigma_m),
        &case,
        rate_hz,
        sigma_m,
    );
    let i = run(
        &|| filter(Algo::Imm, rate_hz, sigma_m),
        &case,
        rate_hz,
        sigma_m,
    );
    assert!(
        !d.diverged && !e.diverged && !i.diverged,
        "{name} {rate_hz} Hz {sigma_m}"
    );
    let best = Rms {
        pos_m: e.pos_m.min(i.pos_m),
        psi_deg: e.psi_deg.min(i.psi_deg),
        v_mps: e.v_mps.min(i.v_mps),
        ..Rms::default()
    };
    println!(
        "{name} {rate_hz} Hz sigma {sigma_m}: discrete {:.4} m / {:.3} deg / {:.4} m/s, best \
         filter {:.4} / {:.3} / {:.4}: ratios {:.2} / {:.2} / {:.2}",
        d.pos_m,
        d.psi_deg,
        d.v_mps,
        best.pos_m,
        best.psi_deg,
        best.v_mps,
        d.pos_m / best.pos_m,
        d.psi_deg / best.psi_deg,
        d.v_mps / best.v_mps
    );
    (d, best)
}

/// The acceleration-step scenarios where the continuous design's type-3 loop missed 1.5x on
/// position (1.5-2.5x at sigma >= 0.05 m, 100 Hz and 1 kHz): the discrete design's position is
/// within the goal; at 1 kHz so is its psi.
#[test]
fn acceleration_steps_within_the_goal_on_position() {
    for name in ["straight_line", "cross_traffic", "left_turn"] {
        for rate_hz in [100.0, 1000.0] {
            let (d, best) = cell(name, rate_hz, 0.1);
            assert!(
                d.pos_m < GOAL_RATIO * best.pos_m,
                "{name} {rate_hz} Hz: {d:?} vs {best:?}"
            );
            if rate_hz == 1000.0 {
                assert!(
                    d.psi_deg < GOAL_RATIO * best.psi_deg,
                    "{name} {rate_hz} Hz: {d:?} vs {best:?}"
                );
            }
        }
    }
}

/// `dropouts` (0.5 s without radar during a lane change at 12 m/s) with the paper's noise at low
/// rates, where the continuous design's 3 rad/s lateral bandwidth lagged the steering ramp (16x
/// the best filter at 10 Hz, 2.7x at 20 Hz). At 20 Hz the discrete design is within the goal; at
/// 10 Hz it is not (1.9x in the matrix, docs/robust-ycoo.md) and is asserted bounded (within the
/// 1 m a 0.5 s coast at the gate's 8 m/s^2 allows, `a t^2 / 2`) and better than the continuous
/// design.
#[test]
fn low_rate_dropouts_are_bounded_and_at_20_hz_within_the_goal() {
    let paper = NoiseSpec::paper();
    let sigma20 = paper.per_sample_sigma_m(0.05).expect("sigma");
    let (d, best) = cell("dropouts", 20.0, sigma20);
    assert!(
        d.pos_m < GOAL_RATIO * best.pos_m,
        "20 Hz: {d:?} vs {best:?}"
    );

    let sigma10 = paper.per_sample_sigma_m(0.1).expect("sigma");
    let (d, _) = cell("dropouts", 10.0, sigma10);
    let case = scenario("dropouts");
    let c = run(
        &|| discrete(10.0, sigma10, RobustDesign::Continuous),
        &case,
        10.0,
        sigma10,
    );
    println!(
        "10 Hz continuous {:.4} m, discrete {:.4} m",
        c.pos_m, d.pos_m
    );
    assert!(d.pos_max_m < 0.5 * 8.0 * 0.5 * 0.5, "{d:?}");
    assert!(d.pos_m < c.pos_m, "discrete {d:?} vs continuous {c:?}");
}

/// The defect this work fixed: at 1 kHz with sigma 0.3 m the lateral controller, scheduled on the
/// model's instantaneous speed (which carries the longitudinal loop's per-sample noise), drifted
/// to psi errors of 11-38 deg while its own covariance said about 1.3 deg. On the straight line
/// (with its acceleration steps) the position is within the goal of the best filter, and the psi
/// error stays below 1.5 times the RMS of the psi sigma the estimator reports (the filters'
/// criterion in `estimator/estimator-lab/tests/common/mod.rs`: not over-confident). Psi itself is 1.15x
/// the best filter here with the loop's error filter (1.52x without it; not asserted).
#[test]
fn high_rate_high_noise_heading_matches_its_own_covariance() {
    let (d, best) = cell("straight_line", 1000.0, 0.3);
    assert!(d.pos_m < GOAL_RATIO * best.pos_m, "{d:?} vs {best:?}");
    let (sc, truth) = scenario("straight_line");
    let mut est = discrete(1000.0, 0.3, RobustDesign::Discrete);
    let mut noise = RadarNoise::with_sigma(0.3, 40).expect("noise");
    est.reset(&truth.states[0], truth.t_s[0]);
    let (mut se, mut sv, mut n) = (0.0, 0.0, 0usize);
    for k in (0..truth.len()).step_by(10) {
        let (t, s) = (truth.t_s[k], truth.states[k]);
        let m = noise
            .measure(s.x_m, s.y_m, sc.is_dropout(t))
            .map(|(x, y)| Position::new(x, y));
        let e = est.step_to(t, m);
        if t >= 1.0 {
            se += wrap_180_deg((e.state.psi_rad - s.psi_rad).to_degrees()).powi(2);
            sv += e.variance[3].to_degrees().to_degrees();
            n += 1;
        }
    }
    let (rms, sd) = ((se / n as f64).sqrt(), (sv / n as f64).sqrt());
    println!("psi RMS {rms:.3} deg, reported sigma (RMS) {sd:.3} deg");
    assert!(rms < 1.5 * sd, "psi RMS {rms} deg vs reported {sd} deg");
}

/// The reported output with the loop's error filter (the MMSE estimate of the loop's error from
/// its whole innovation history): where the loop alone reported psi and V at 1.4-2.3x the best
/// filter (docs/robust-ycoo.md), psi and V are within the goal, and better than the model copy
/// corrected by the current innovation alone; position is within the goal too.
#[test]
fn the_error_filter_brings_psi_and_v_within_the_goal() {
    for (name, rate_hz) in [
        ("lane_change", 20.0),
        ("full_loop", 20.0),
        ("lane_change", 100.0),
        ("double_lane_change", 100.0),
    ] {
        let sigma_m = 0.1;
        let (d, best) = cell(name, rate_hz, sigma_m);
        let case = scenario(name);
        let alone = run(
            &|| discrete_with(rate_hz, sigma_m, RobustDesign::Discrete, false),
            &case,
            rate_hz,
            sigma_m,
        );
        println!(
            "{name} {rate_hz} Hz: without the error filter {:.4} m / {:.3} deg / {:.4} m/s",
            alone.pos_m, alone.psi_deg, alone.v_mps
        );
        assert!(
            d.pos_m < GOAL_RATIO * best.pos_m
                && d.psi_deg < GOAL_RATIO * best.psi_deg
                && d.v_mps < GOAL_RATIO * best.v_mps,
            "{name} {rate_hz} Hz: {d:?} vs {best:?}"
        );
        assert!(
            d.psi_deg < alone.psi_deg && d.v_mps < alone.v_mps,
            "{name} {rate_hz} Hz: {d:?} vs the loop alone {alone:?}"
        );
    }
}

#[test]
fn reset_restarts_the_schedule_at_the_new_speed() {
    // A reset to a very different speed: the first steps use the design at that speed (no
    // transient from the old schedule), visible as an unchanged straight-line track.
    let mut est = discrete(100.0, 0.05, RobustDesign::Discrete);
    est.reset(&State::new(0.0, 0.0, 30.0, 0.0), 0.0);
    for k in 1..=200 {
        let t = k as f64 * 0.01;
        let e = est.step_to(t, Some(Position::new(30.0 * t, 0.0)));
        assert!(
            e.state.y_m.abs() < 1e-6 && (e.state.v_mps - 30.0).abs() < 1e-6,
            "{e:?}"
        );
    }
}
