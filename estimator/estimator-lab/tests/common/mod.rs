//! Shared by the filter tests (`mod common;`): truth generated with `KinematicBicycle::rk4_step` (1 ms steps),
//! sampled at 10 Hz and 100 Hz with seeded Gaussian position noise.
//!
//! Justification of the thresholds:
//! - position: a filter that smooths must beat the raw measurement, so the per-axis RMS error
//!   after convergence is asserted below the measurement sigma;
//! - heading and speed: at 10 Hz with sigma 0.2-0.3 m the two-point heading noise at 10 m/s is
//!   about sqrt(2) * 0.3 / 1 m = 0.42 rad; a smoother over the ~1-2 s memory that the urban
//!   process noise allows averages 10-20 such differences, i.e. 5-8 deg in the worst
//!   configuration (less at 100 Hz or sigma 0.1), and 0.3-0.6 m/s on speed. The absolute bounds
//!   (heading RMS < 5 deg, 6 deg in the turn whose onset the models do not predict; speed RMS
//!   < 0.75 m/s) are the lower ends of those ranges. Independently, each RMS error must stay
//!   below 1.5 times the RMS of the filter's own reported sigma (the filter is not
//!   over-confident; over 30 seeds x 3 configurations x 3 manoeuvres the worst ratio was < 1.3);
//! - NEES: on truth whose inputs are random walks with exactly the filter's intensities, the
//!   run-average of the NEES of `[X, Y, V, psi]` over M independent runs at one instant is
//!   chi2(4 M) / M; its 99 % band bounds the time-average too (metrics::nees_band).

// Each test binary uses a part of these helpers.
#![allow(dead_code)]

use std::f64::consts::PI;

use estimator_core::{EstimateStatus, Estimator, Position, StateEstimate};
use estimator_lab::metrics::rms;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use vehicle::angle::wrap_pi_rad;
use vehicle::{Inputs, KinematicBicycle, State};

const TRUTH_DT_S: f64 = 1e-3;

pub struct Sample {
    pub t_s: f64,
    pub truth: State,
    /// Course `psi + beta` of the centre of mass (what a CV/CT filter estimates).
    pub course_rad: f64,
    pub meas: Position,
}

/// Truth from `init` under `inputs(t)`, sampled every `period_s` (first sample at `period_s`).
pub fn simulate(
    init: State,
    inputs: impl Fn(f64) -> Inputs,
    duration_s: f64,
    period_s: f64,
    sigma_m: f64,
    seed: u64,
) -> Vec<Sample> {
    let model = KinematicBicycle::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma_m).unwrap();
    let steps_per_sample = (period_s / TRUTH_DT_S).round() as usize;
    let n_samples = (duration_s / period_s).round() as usize;
    let mut s = init;
    let mut out = Vec::with_capacity(n_samples);
    let mut k = 0usize;
    for i in 1..=n_samples {
        let mut u = inputs(k as f64 * TRUTH_DT_S);
        for _ in 0..steps_per_sample {
            u = inputs(k as f64 * TRUTH_DT_S);
            s = model.rk4_step(&s, &u, TRUTH_DT_S);
            k += 1;
        }
        let t_s = i as f64 * period_s;
        out.push(Sample {
            t_s,
            truth: s,
            course_rad: s.psi_rad + model.slip_rad(u.delta_f_rad),
            meas: Position::new(
                s.x_m + noise.sample(&mut rng),
                s.y_m + noise.sample(&mut rng),
            ),
        });
    }
    out
}

/// Truth whose inputs are random walks (white steering rate and white jerk of the given
/// intensities), the process model the EKF assumes.
pub fn simulate_random_walk(
    init: State,
    q_steer: f64,
    q_jerk: f64,
    duration_s: f64,
    period_s: f64,
    sigma_m: f64,
    seed: u64,
) -> Vec<Sample> {
    simulate_random_walk_at(
        init,
        |_| q_steer,
        q_jerk,
        duration_s,
        period_s,
        sigma_m,
        seed,
    )
}

/// [`simulate_random_walk`] with a steering-rate intensity that depends on the speed,
/// `q_steer_at(V)` (rad^2/s^3; the speed follows the acceleration walk, `V' = a`).
pub fn simulate_random_walk_at(
    init: State,
    q_steer_at: impl Fn(f64) -> f64,
    q_jerk: f64,
    duration_s: f64,
    period_s: f64,
    sigma_m: f64,
    seed: u64,
) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let n = (duration_s / TRUTH_DT_S).round() as usize + 2;
    let unit = Normal::new(0.0, 1.0).unwrap();
    let (mut d, mut a, mut v) = (0.0_f64, 0.0_f64, init.v_mps);
    let mut table = Vec::with_capacity(n);
    for _ in 0..n {
        table.push(Inputs::new(d, a));
        d += (q_steer_at(v) * TRUTH_DT_S).sqrt() * unit.sample(&mut rng);
        a += (q_jerk * TRUTH_DT_S).sqrt() * unit.sample(&mut rng);
        v += a * TRUTH_DT_S;
    }
    simulate(
        init,
        move |t| table[((t / TRUTH_DT_S).round() as usize).min(n - 1)],
        duration_s,
        period_s,
        sigma_m,
        seed,
    )
}

pub struct Errors {
    pub pos: Vec<f64>,
    pub heading: Vec<f64>,
    pub speed: Vec<f64>,
    /// The filter's reported standard deviations of heading and speed at the same instants.
    pub sigma_heading: Vec<f64>,
    pub sigma_speed: Vec<f64>,
}

pub fn run(
    f: &mut dyn Estimator,
    samples: &[Sample],
    from_s: f64,
    use_course: bool,
) -> (Vec<StateEstimate>, Errors) {
    let mut out = Vec::with_capacity(samples.len());
    let mut e = Errors {
        pos: vec![],
        heading: vec![],
        speed: vec![],
        sigma_heading: vec![],
        sigma_speed: vec![],
    };
    for s in samples {
        let est = f.step_to(s.t_s, Some(s.meas));
        if s.t_s >= from_s {
            e.pos.push(est.state.x_m - s.truth.x_m);
            e.pos.push(est.state.y_m - s.truth.y_m);
            let reference = if use_course {
                s.course_rad
            } else {
                s.truth.psi_rad
            };
            e.heading.push(wrap_pi_rad(est.state.psi_rad - reference));
            e.speed.push(est.state.v_mps - s.truth.v_mps);
            e.sigma_heading.push(est.variance[3].sqrt());
            e.sigma_speed.push(est.variance[2].sqrt());
        }
        out.push(est);
    }
    (out, e)
}

pub fn straight_accel(t: f64) -> Inputs {
    Inputs::new(0.0, if t < 4.0 { 1.0 } else { 0.0 })
}

pub fn turn(_t: f64) -> Inputs {
    Inputs::new(0.1, 0.0)
}

pub fn lane_change(t: f64) -> Inputs {
    let d = if (2.0..5.0).contains(&t) {
        0.04 * (2.0 * PI * (t - 2.0) / 3.0).sin()
    } else {
        0.0
    };
    Inputs::new(d, 0.0)
}

pub struct Case {
    pub name: &'static str,
    pub init: State,
    pub inputs: fn(f64) -> Inputs,
    pub heading_bound_deg: f64,
}

pub const CASES: [Case; 3] = [
    Case {
        name: "straight with acceleration",
        init: State::new(0.0, 0.0, 8.0, 0.3),
        inputs: straight_accel,
        heading_bound_deg: 5.0,
    },
    Case {
        name: "constant-radius turn",
        init: State::new(0.0, 0.0, 10.0, 0.0),
        inputs: turn,
        heading_bound_deg: 6.0,
    },
    Case {
        name: "lane change",
        init: State::new(0.0, 0.0, 12.0, 0.0),
        inputs: lane_change,
        heading_bound_deg: 5.0,
    },
];

pub fn check_accuracy(make: &dyn Fn(f64, f64) -> Box<dyn Estimator>, use_course: bool) {
    for (period_s, sigma_m, seed) in [(0.1, 0.2, 1_u64), (0.01, 0.3, 2), (0.1, 0.1, 3)] {
        for case in &CASES {
            let samples = simulate(case.init, case.inputs, 8.0, period_s, sigma_m, seed);
            let mut f = make(period_s, sigma_m);
            f.reset(&case.init, 0.0);
            let (est, e) = run(f.as_mut(), &samples, 2.0, use_course);
            let (p, h, v) = (rms(&e.pos), rms(&e.heading).to_degrees(), rms(&e.speed));
            let tag = format!(
                "{} at {} Hz, sigma {sigma_m}: pos {p:.3} m, heading {h:.2} deg, speed {v:.3} m/s",
                case.name,
                1.0 / period_s
            );
            println!("{tag}");
            assert!(p < sigma_m, "{tag}");
            assert!(h < case.heading_bound_deg, "{tag}");
            assert!(v < 0.75, "{tag}");
            let (sh, sv) = (rms(&e.sigma_heading).to_degrees(), rms(&e.sigma_speed));
            assert!(h < 1.5 * sh, "{tag}: reported heading sigma {sh:.2} deg");
            assert!(v < 1.5 * sv, "{tag}: reported speed sigma {sv:.3} m/s");
            let last = est.last().unwrap();
            assert!(!last.status.has(EstimateStatus::DIVERGED), "{tag}");
            // The last errors lie within 4 reported sigmas (a 99.99 % event for a Gaussian).
            let k = samples.len() - 1;
            let truth_heading = if use_course {
                samples[k].course_rad
            } else {
                samples[k].truth.psi_rad
            };
            let dh = wrap_pi_rad(last.state.psi_rad - truth_heading);
            assert!(
                dh.abs() < 4.0 * last.variance[3].sqrt(),
                "{tag}: last dh {dh}"
            );
        }
    }
}

pub fn outlier_and_nan(make: &dyn Fn(f64, f64) -> Box<dyn Estimator>) {
    let (period_s, sigma_m) = (0.1, 0.2);
    let case = &CASES[0];
    let samples = simulate(case.init, case.inputs, 8.0, period_s, sigma_m, 11);
    let mut f = make(period_s, sigma_m);
    f.reset(&case.init, 0.0);
    let mut worst_after = 0.0_f64;
    for (i, s) in samples.iter().enumerate() {
        let z = match i {
            40 => Position::new(s.meas.x_m + 50.0, s.meas.y_m),
            50 => Position::new(f64::NAN, s.meas.y_m),
            _ => s.meas,
        };
        let est = f.step_to(s.t_s, Some(z));
        assert!(!est.status.has(EstimateStatus::DIVERGED), "step {i}");
        if i == 40 || i == 50 {
            assert!(est.status.has(EstimateStatus::GATED), "step {i} not gated");
            assert!(!est.status.has(EstimateStatus::MEASUREMENT_USED));
        } else if i > 20 {
            assert!(
                est.status.has(EstimateStatus::MEASUREMENT_USED),
                "step {i} not used"
            );
        }
        if i > 40 {
            let d = (est.state.x_m - s.truth.x_m).hypot(est.state.y_m - s.truth.y_m);
            worst_after = worst_after.max(d);
        }
    }
    assert!(
        worst_after < 1.0,
        "position error after the outlier {worst_after}"
    );
}

pub fn dropout(make: &dyn Fn(f64, f64) -> Box<dyn Estimator>, use_course: bool) {
    let (period_s, sigma_m) = (0.1, 0.2);
    let case = &CASES[1];
    let samples = simulate(case.init, case.inputs, 10.0, period_s, sigma_m, 21);
    let mut f = make(period_s, sigma_m);
    f.reset(&case.init, 0.0);
    let (gap_start, gap_end) = (5.0, 6.0);
    let mut after = Vec::new();
    for s in &samples {
        let in_gap = s.t_s > gap_start && s.t_s <= gap_end + 1e-9;
        let est = f.step_to(s.t_s, if in_gap { None } else { Some(s.meas) });
        if in_gap {
            assert!(est.status.has(EstimateStatus::COASTING));
        } else if s.t_s > gap_end && s.t_s < gap_end + 0.15 {
            // The first measurement after the gap is accepted, not gated.
            assert!(
                est.status.has(EstimateStatus::MEASUREMENT_USED),
                "first sample after the gap: {:?}",
                est.status
            );
        }
        if s.t_s > gap_end + 1.0 {
            let reference = if use_course {
                s.course_rad
            } else {
                s.truth.psi_rad
            };
            after.push(wrap_pi_rad(est.state.psi_rad - reference));
            let d = (est.state.x_m - s.truth.x_m).hypot(est.state.y_m - s.truth.y_m);
            assert!(d < 3.0 * sigma_m, "position error {d} at {}", s.t_s);
        }
    }
    assert!(rms(&after).to_degrees() < 5.0);
}

pub fn initial_errors(
    make: &dyn Fn(f64, f64) -> Box<dyn Estimator>,
    use_course: bool,
    heading_err_rad: f64,
    speed_err_mps: f64,
) {
    let (period_s, sigma_m) = (0.1, 0.2);
    for case in &CASES {
        let samples = simulate(case.init, case.inputs, 8.0, period_s, sigma_m, 31);
        let mut f = make(period_s, sigma_m);
        let mut wrong = case.init;
        wrong.psi_rad += heading_err_rad;
        wrong.v_mps += speed_err_mps;
        f.reset(&wrong, 0.0);
        let (_, e) = run(f.as_mut(), &samples, 4.0, use_course);
        let (h, v) = (rms(&e.heading).to_degrees(), rms(&e.speed));
        let tag = format!(
            "{}: init error {:.0} deg / {speed_err_mps} m/s -> heading {h:.2} deg, speed {v:.3} m/s after 4 s",
            case.name,
            heading_err_rad.to_degrees()
        );
        println!("{tag}");
        assert!(h < case.heading_bound_deg, "{tag}");
        assert!(v < 0.75, "{tag}");
        assert!(rms(&e.pos) < sigma_m, "{tag}");
    }
}

/// The target jumps by 30 m for good (a track swap): after `reacquire_after_gated` gated
/// measurements the filter re-initialises on the new track and follows it.
pub fn persistent_jump(make: &dyn Fn(f64, f64) -> Box<dyn Estimator>, reacquire_after: u32) {
    let (period_s, sigma_m) = (0.1, 0.2);
    let case = &CASES[0];
    let samples = simulate(case.init, case.inputs, 10.0, period_s, sigma_m, 41);
    let mut f = make(period_s, sigma_m);
    f.reset(&case.init, 0.0);
    let jump_at = 30;
    let mut reacquired_at = None;
    for (i, s) in samples.iter().enumerate() {
        let z = if i >= jump_at {
            Position::new(s.meas.x_m, s.meas.y_m + 30.0)
        } else {
            s.meas
        };
        let est = f.step_to(s.t_s, Some(z));
        assert!(!est.status.has(EstimateStatus::DIVERGED), "step {i}");
        if i >= jump_at && reacquired_at.is_none() {
            if est.status.has(EstimateStatus::REACQUIRED) {
                reacquired_at = Some(i);
            } else {
                assert!(est.status.has(EstimateStatus::GATED), "step {i} not gated");
            }
        }
        if i >= jump_at + reacquire_after as usize + 30 {
            let d = (est.state.x_m - s.truth.x_m).hypot(est.state.y_m - 30.0 - s.truth.y_m);
            assert!(d < 3.0 * sigma_m, "step {i}: {d} m from the new track");
        }
    }
    assert_eq!(
        reacquired_at,
        Some(jump_at + reacquire_after as usize - 1),
        "re-acquisition step"
    );
}

/// A position-only initial guess (speed 0, heading 0) for a target driving north at 10 m/s:
/// speed 0 is a saddle of the bicycle's linearisation (the position is then insensitive to
/// heading), which the filters must escape.
pub fn position_only_init(make: &dyn Fn(f64, f64) -> Box<dyn Estimator>, use_course: bool) {
    let (period_s, sigma_m) = (0.1, 0.2);
    for (psi0, inputs) in [
        (PI / 2.0, straight_accel as fn(f64) -> Inputs),
        (-PI / 2.0, turn),
        (PI, lane_change),
    ] {
        let init = State::new(5.0, -3.0, 10.0, psi0);
        let samples = simulate(init, inputs, 8.0, period_s, sigma_m, 51);
        let mut f = make(period_s, sigma_m);
        f.reset(
            &State::new(samples[0].meas.x_m, samples[0].meas.y_m, 0.0, 0.0),
            samples[0].t_s,
        );
        let (_, e) = run(f.as_mut(), &samples[1..], 4.0, use_course);
        let (h, v) = (rms(&e.heading).to_degrees(), rms(&e.speed));
        let tag = format!("psi0 {psi0:.2}: heading {h:.2} deg, speed {v:.3} m/s after 4 s");
        println!("{tag}");
        assert!(h < 6.0, "{tag}");
        assert!(v < 0.75, "{tag}");
        assert!(rms(&e.pos) < sigma_m, "{tag}");
    }
}
