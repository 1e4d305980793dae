//! `ycoo-robust` on short runs of the conditions where the paper's YCOO diverges (docs/errata.md):
//! realistic noise at low and high radar rates, dropouts, an initial lateral error, a wrong
//! heading and speed at reset; single outliers and NaN samples. Every run is a few simulated
//! seconds; the bounds are explained where they are asserted. No timing is asserted.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::f64::consts::PI;

use estimator_core::estimate::{Algo, EstimateStatus, Estimator, Position, StateEstimate};
use estimator_core::registry::{build, EstimatorConfig};
use vehicle::angle::wrap_180_deg;
use vehicle::noise::RadarNoise;
use vehicle::scenario::{Scenario, Truth};
use vehicle::State;

/// A built-in scenario cut to `seconds`, and its truth at 1e-4 s.
fn scenario(name: &str, seconds: f64) -> (Scenario, Truth) {
    let mut s = Scenario::builtin(name).expect("built-in scenario");
    s.duration_s = seconds;
    let truth = s.paper_truth().expect("truth");
    (s, truth)
}

fn robust(rate_hz: f64, sigma_m: f64) -> Box<dyn Estimator> {
    algo(Algo::YcooRobust, rate_hz, sigma_m)
}

fn algo(a: Algo, rate_hz: f64, sigma_m: f64) -> Box<dyn Estimator> {
    let cfg = EstimatorConfig {
        radar: estimator_core::estimate::RadarHints::new(1.0 / rate_hz, sigma_m),
        ..EstimatorConfig::default()
    };
    build(a, &cfg).expect("builds")
}

/// Errors of one run after `settle_s`.
#[derive(Debug, Default)]
struct Errors {
    pos_rms_m: f64,
    psi_rms_deg: f64,
    v_rms_mps: f64,
    pos_max_m: f64,
    diverged: bool,
    statuses: u32,
    last: StateEstimate,
}

/// Runs `est` from `init` over the truth at `rate_hz` with noise `sigma_m`; `tamper(j, m)` may
/// change radar sample `j`. Dropout windows of the scenario give `None`.
fn run(
    est: &mut dyn Estimator,
    case: &(Scenario, Truth),
    rate_hz: f64,
    sigma_m: f64,
    init: State,
    settle_s: f64,
    tamper: &dyn Fn(usize, Option<Position>) -> Option<Position>,
) -> Errors {
    let (sc, truth) = case;
    let stride = (1e4 / rate_hz).round() as usize;
    let mut noise = RadarNoise::with_sigma(sigma_m, 7).expect("noise");
    est.reset(&init, truth.t_s[0]);
    let (mut sp, mut sa, mut sv, mut n) = (0.0, 0.0, 0.0, 0usize);
    let mut out = Errors::default();
    for (j, k) in (0..truth.len()).step_by(stride).enumerate() {
        let (t, s) = (truth.t_s[k], truth.states[k]);
        let m = noise
            .measure(s.x_m, s.y_m, sc.is_dropout(t))
            .map(|(x, y)| Position::new(x, y));
        let e = est.step_to(t, tamper(j, m));
        out.statuses |= e.status.0;
        if e.status.has(EstimateStatus::DIVERGED) || !e.state.is_finite() {
            out.diverged = true;
            return out;
        }
        out.last = e;
        if t >= settle_s {
            let p = (e.state.x_m - s.x_m).hypot(e.state.y_m - s.y_m);
            sp += p * p;
            sa += wrap_180_deg((e.state.psi_rad - s.psi_rad).to_degrees()).powi(2);
            sv += (e.state.v_mps - s.v_mps).powi(2);
            out.pos_max_m = out.pos_max_m.max(p);
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    out.pos_rms_m = (sp / n).sqrt();
    out.psi_rms_deg = (sa / n).sqrt();
    out.v_rms_mps = (sv / n).sqrt();
    out
}

fn untouched(_: usize, m: Option<Position>) -> Option<Position> {
    m
}

#[test]
fn bounded_at_10_hz_with_sigma_0_3() {
    let case = scenario("lane_change", 6.0);
    let truth = &case.1;
    let mut est = robust(10.0, 0.3);
    let e = run(
        &mut *est,
        &case,
        10.0,
        0.3,
        truth.states[0],
        1.0,
        &untouched,
    );
    let mut ekf = algo(Algo::Ekf, 10.0, 0.3);
    let f = run(
        &mut *ekf,
        &case,
        10.0,
        0.3,
        truth.states[0],
        1.0,
        &untouched,
    );
    assert!(!e.diverged);
    // Better than the raw measurement, whose Euclidean error has RMS sigma sqrt(2) = 0.42 m.
    assert!(e.pos_rms_m < 0.3 * 2f64.sqrt(), "{e:?}");
    // Heading and speed within a factor 2 of the EKF on the same samples: the worst corner of
    // the matrix, where the loop bandwidth is held to 3 rad/s by w T <= 0.3 (measured 1.6x and
    // 1.3x here).
    assert!(!f.diverged);
    assert!(e.psi_rms_deg < 2.0 * f.psi_rms_deg, "{e:?} vs ekf {f:?}");
    assert!(e.v_rms_mps < 2.0 * f.v_rms_mps, "{e:?} vs ekf {f:?}");
}

#[test]
fn position_better_than_the_noise_at_100_hz_with_sigma_0_1() {
    let case = scenario("lane_change", 5.0);
    let truth = &case.1;
    let mut est = robust(100.0, 0.1);
    let e = run(
        &mut *est,
        &case,
        100.0,
        0.1,
        truth.states[0],
        1.0,
        &untouched,
    );
    assert!(!e.diverged);
    // Position RMS below the per-axis sigma (the raw measurement's is sigma sqrt 2).
    assert!(e.pos_rms_m < 0.1, "{e:?}");
    assert!(e.psi_rms_deg < 2.0, "{e:?}");
    assert!(e.v_rms_mps < 0.3, "{e:?}");
}

#[test]
fn coasts_through_dropouts() {
    // The extra `dropouts` scenario: no radar in [3.0, 3.5) s during a lane change at 12 m/s.
    let case = scenario("dropouts", 4.5);
    let truth = &case.1;
    let mut est = robust(100.0, 0.1);
    let e = run(
        &mut *est,
        &case,
        100.0,
        0.1,
        truth.states[0],
        1.0,
        &untouched,
    );
    assert!(!e.diverged);
    assert!(e.statuses & EstimateStatus::COASTING != 0);
    // Half a second of open-loop prediction: within a metre at worst, and the run as a whole
    // still better than the raw measurement.
    assert!(e.pos_max_m < 1.0, "{e:?}");
    assert!(e.pos_rms_m < 0.1 * 2f64.sqrt(), "{e:?}");
}

#[test]
fn removes_an_initial_lateral_error_of_0_1_m() {
    let case = scenario("lane_change", 4.0);
    let truth = &case.1;
    let mut init = truth.states[0];
    init.y_m += 0.1;
    let mut est = robust(100.0, 3.16e-4);
    let e = run(&mut *est, &case, 100.0, 3.16e-4, init, 2.0, &untouched);
    assert!(!e.diverged);
    // Paper-like noise (3 mm at 100 Hz): after 2 s the offset is gone to the noise level.
    assert!(e.pos_max_m < 0.01, "{e:?}");
}

#[test]
fn acquires_from_a_wrong_heading_and_speed() {
    let case = scenario("straight_line", 4.0);
    let truth = &case.1;
    // Every one is re-seeded from the line fit when the acquisition window closes. (The
    // -120 deg, +10 m/s start once converged in the loop before that: with the lateral jerk
    // held above 50 km/h, the lateral loop at its 20 m/s start was fast enough. Held above
    // 7.9 m/s, at the drivers' bound, it is slower there, and the fit takes over.)
    for (dpsi_deg, dv_mps) in [(90.0, 0.0), (180.0, 0.0), (-120.0, 10.0), (45.0, -8.0)] {
        let reseeded = true;
        let mut init = truth.states[0];
        init.psi_rad += dpsi_deg * PI / 180.0;
        init.v_mps += dv_mps;
        let mut est = robust(100.0, 0.1);
        let e = run(&mut *est, &case, 100.0, 0.1, init, 2.0, &untouched);
        assert!(!e.diverged, "{dpsi_deg} deg, {dv_mps} m/s");
        assert_eq!(
            e.statuses & EstimateStatus::REACQUIRED != 0,
            reseeded,
            "{dpsi_deg} deg: re-seeded from the fit {e:?}"
        );
        // After 2 s: as accurate as a run from the true state (bounds of the 100 Hz test).
        assert!(e.psi_rms_deg < 2.0, "{dpsi_deg} deg, {dv_mps} m/s: {e:?}");
        assert!(e.v_rms_mps < 0.3, "{dpsi_deg} deg, {dv_mps} m/s: {e:?}");
        assert!(e.pos_rms_m < 0.1, "{dpsi_deg} deg, {dv_mps} m/s: {e:?}");
    }
}

#[test]
fn a_single_50_m_outlier_is_gated_and_changes_nothing_else() {
    let case = scenario("lane_change", 4.0);
    let truth = &case.1;
    let outlier_at = 250; // 2.5 s at 100 Hz
    let jump = |j: usize, m: Option<Position>| match m {
        Some(p) if j == outlier_at => Some(Position::new(p.x_m + 50.0, p.y_m)),
        other => other,
    };
    let mut clean = robust(100.0, 0.1);
    let mut hit = robust(100.0, 0.1);
    let a = run(
        &mut *clean,
        &case,
        100.0,
        0.1,
        truth.states[0],
        1.0,
        &untouched,
    );
    let b = run(&mut *hit, &case, 100.0, 0.1, truth.states[0], 1.0, &jump);
    assert!(!b.diverged);
    assert!(b.statuses & EstimateStatus::GATED != 0);
    assert!(b.statuses & EstimateStatus::REACQUIRED == 0);
    // Losing one of 400 samples: the error statistics barely move.
    assert!(
        (a.pos_rms_m - b.pos_rms_m).abs() < 0.1 * a.pos_rms_m,
        "{a:?} {b:?}"
    );
    assert!(b.pos_max_m < 0.5, "{b:?}");
}

#[test]
fn a_nan_sample_is_coasted() {
    let case = scenario("lane_change", 3.0);
    let truth = &case.1;
    let mut est = robust(100.0, 0.1);
    let mut noise = RadarNoise::with_sigma(0.1, 3).expect("noise");
    est.reset(&truth.states[0], 0.0);
    for (j, k) in (0..truth.len()).step_by(100).enumerate() {
        let s = truth.states[k];
        let (dx, dy) = noise.sample();
        let m = if j == 150 {
            Position::new(f64::NAN, s.y_m)
        } else {
            Position::new(s.x_m + dx, s.y_m + dy)
        };
        let e = est.step_to(truth.t_s[k], Some(m));
        assert!(e.state.is_finite(), "sample {j}");
        assert!(!e.status.has(EstimateStatus::DIVERGED));
        if j == 150 {
            assert!(e.status.has(EstimateStatus::GATED));
            assert!(e.status.has(EstimateStatus::COASTING));
            assert!(!e.status.has(EstimateStatus::MEASUREMENT_USED));
        }
    }
}

#[test]
fn every_estimator_survives_a_nan_sample() {
    // Paper noise and the true initial state, so that the paper's algorithms are in their own
    // conditions; one all-NaN sample at 1 kHz, 0.5 s into the lane change (1 s long).
    let case = scenario("lane_change", 1.0);
    let truth = &case.1;
    let nan = |j: usize, m: Option<Position>| {
        if j == 500 {
            Some(Position::new(f64::NAN, f64::NAN))
        } else {
            m
        }
    };
    let sigma = (1e-9_f64 / 1e-3).sqrt();
    for a in Algo::ALL {
        let mut est = algo(a, 1000.0, sigma);
        let e = run(&mut *est, &case, 1000.0, sigma, truth.states[0], 0.0, &nan);
        assert!(!e.diverged, "{a} diverged after a NaN sample");
        let s = truth.states[truth.len() - 1];
        let end = (e.last.state.x_m - s.x_m).hypot(e.last.state.y_m - s.y_m);
        assert!(end < 0.05, "{a}: {end} m from the truth at the end");
    }
}

#[test]
fn every_gated_estimator_survives_a_50_m_outlier() {
    // The paper's ycoo and luenberger have no innovation gate (as printed) and are left out:
    // a 50 m jump fed through their gains makes them diverge (measured; docs/robust-ycoo.md).
    let case = scenario("lane_change", 3.0);
    let truth = &case.1;
    let jump = |j: usize, m: Option<Position>| match (j, m) {
        (150, Some(p)) => Some(Position::new(p.x_m + 50.0, p.y_m)),
        (_, m) => m,
    };
    let sigma = (1e-9_f64 / 1e-2).sqrt();
    for a in [Algo::YcooRobust, Algo::Ekf, Algo::Imm] {
        let mut est = algo(a, 100.0, sigma);
        let e = run(&mut *est, &case, 100.0, sigma, truth.states[0], 0.0, &jump);
        assert!(!e.diverged, "{a} diverged after a 50 m outlier");
        assert!(
            e.statuses & EstimateStatus::GATED != 0,
            "{a} did not gate it"
        );
        assert!(e.pos_max_m < 0.05, "{a}: {} m off at worst", e.pos_max_m);
    }
}

/// Heading RMS error (deg) of `a` after 3 s on a straight road at `v_mps`, 10 Hz radar with
/// sigma 0.5 m (a highway radar), over 20 s.
fn straight_road_heading_rms_deg(a: Algo, v_mps: f64) -> f64 {
    let (rate_hz, sigma_m) = (10.0, 0.5);
    let mut est = algo(a, rate_hz, sigma_m);
    let mut noise = RadarNoise::with_sigma(sigma_m, 11).expect("noise");
    est.reset(&State::new(0.0, 0.0, v_mps, 0.0), 0.0);
    let (mut sum, mut n) = (0.0, 0usize);
    for k in 1..=200 {
        let t = k as f64 / rate_hz;
        let m = noise
            .measure(v_mps * t, 0.0, false)
            .map(|(x, y)| Position::new(x, y));
        let e = est.step_to(t, m);
        assert!(e.state.is_finite(), "{a} at {t} s: {e:?}");
        if t >= 3.0 {
            sum += wrap_180_deg(e.state.psi_rad.to_degrees()).powi(2);
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

/// At highway speed the lateral design holds the lateral jerk, not the steering rate (a
/// steering-rate noise sized for 10 m/s expects 40 times the lateral jerk at 25 m/s, and the
/// heading then follows the radar's noise): its heading is steadier than the EKF's, which keeps
/// the urban steering-rate noise at every speed (measured at 25 m/s: 3.2 deg against the EKF's
/// 5.2 and the IMM's 1.0; 11.6 deg with the urban noise at every speed).
#[test]
fn heading_is_steady_on_a_straight_highway() {
    for v in [25.0, 33.0] {
        let robust = straight_road_heading_rms_deg(Algo::YcooRobust, v);
        let imm = straight_road_heading_rms_deg(Algo::Imm, v);
        let ekf = straight_road_heading_rms_deg(Algo::Ekf, v);
        eprintln!(
            "V {v} m/s: heading RMS ycoo-robust {robust:.3} deg, imm {imm:.3} deg, ekf {ekf:.3}"
        );
        assert!(
            robust < ekf,
            "V {v}: {robust} deg against the ekf's {ekf} deg"
        );
    }
}
