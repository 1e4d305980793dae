//! The estimator_core adapter: refusals, and the EKF / IMM / robust YCOO tracking a scene.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::{Algo, RadarHints};
use estimator_core::registry::EstimatorConfig;
use multi_target::adapter::{AdapterError, EstimatorFactory};
use multi_target::{Detection, GospaParams, IdentityMetrics, Tracker, TrackerConfig};

fn config(scene: &traffic::Scene) -> EstimatorConfig {
    EstimatorConfig {
        radar: RadarHints::new(scene.radar.period_s(), scene.radar.sigma_x_m),
        ..EstimatorConfig::default()
    }
}

#[test]
fn observers_that_cannot_acquire_are_refused() {
    let scene = traffic::builtin::crossing().unwrap();
    for algo in [Algo::Ycoo, Algo::Luenberger] {
        match EstimatorFactory::new(algo, config(&scene), 4.0) {
            Err(e @ AdapterError::CannotAcquire(_)) => {
                assert!(e.to_string().contains("cannot start tracks"))
            }
            Err(e) => panic!("{algo}: {e}"),
            Ok(_) => panic!("{algo} accepted"),
        }
    }
    assert!(EstimatorFactory::new(Algo::Ekf, config(&scene), f64::NAN).is_err());
}

fn track_crossing(algo: Algo) -> IdentityMetrics {
    let scene = traffic::builtin::crossing().unwrap();
    let factory = EstimatorFactory::new(algo, config(&scene), 4.0).unwrap();
    let n = scene.n_scans();
    let mut tr = Tracker::new(TrackerConfig::default(), factory).unwrap();
    let mut m = IdentityMetrics::new(GospaParams::default());
    for scan in traffic::ScanStream::new(scene, 5).unwrap() {
        let scan = scan.unwrap();
        let dets: Vec<Detection> = scan
            .detections
            .iter()
            .map(|d| Detection::new(d.x_m, d.y_m))
            .collect();
        tr.step(scan.t_s, &dets).unwrap();
        if scan.k > n / 5 {
            let truth: Vec<_> = scan
                .truth
                .iter()
                .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
                .collect();
            let tracks: Vec<_> = tr
                .confirmed()
                .map(|r| (r.id, [r.state.x_m, r.state.y_m]))
                .collect();
            m.add_scan(&truth, &tracks);
        }
    }
    eprintln!(
        "{algo} on crossing: mean GOSPA {:.3} m (loc {:.3}, missed {:.3}, false {:.3} per scan), {} switches, {} fragmentations",
        m.mean_gospa_m(),
        m.localisation_sum / m.scans as f64,
        m.missed_sum / m.scans as f64,
        m.false_sum / m.scans as f64,
        m.id_switches,
        m.fragmentations
    );
    m
}

#[test]
fn ekf_tracks_the_crossing_scene() {
    let m = track_crossing(Algo::Ekf);
    assert!(m.mean_gospa_m() < 6.0, "{}", m.mean_gospa_m());
}

#[test]
fn imm_tracks_the_crossing_scene() {
    let m = track_crossing(Algo::Imm);
    assert!(m.mean_gospa_m() < 6.0, "{}", m.mean_gospa_m());
}

#[test]
fn only_filters_that_take_the_learnt_noise_learn_it() {
    use multi_target::adapter::{build_tracker, TrackAlgo, TrackerChoice};
    let radar = multi_target::RadarModel {
        period_s: 0.1,
        meas_sigma_m: 0.5,
        p_detect: 0.9,
        clutter_per_scan: 5.0,
    };
    for algo in TrackAlgo::ALL {
        let choice = TrackerChoice {
            algo,
            ..TrackerChoice::default()
        };
        let tracker = build_tracker(&choice, &radar, 1).expect("a tracker");
        assert_eq!(
            tracker.config().learn_meas_noise,
            algo == TrackAlgo::TrafficImm,
            "{algo}"
        );
    }
}

#[test]
fn the_robust_ycoo_starts_on_a_kalman_filter_and_takes_over_from_its_state() {
    use multi_target::adapter::{START_MAX_S, START_V_SIGMA_MPS};
    use multi_target::{FilterFactory, TrackFilter, TrackInit};
    // A car at 20 m/s along +x, seen at 10 Hz with no noise, the filters told sigma 0.5 m.
    let cfg = EstimatorConfig {
        radar: RadarHints::new(0.1, 0.5),
        ..EstimatorConfig::default()
    };
    let at = |t_s: f64| Detection::new(20.0 * t_s, 3.0);
    let init = TrackInit::two_point(at(0.0), 0.0, at(0.1), 0.1);
    for (algo, kalman_start) in [
        (Algo::YcooRobust, true),
        (Algo::Ekf, false),
        (Algo::Imm, false),
    ] {
        let factory = EstimatorFactory::new(algo, cfg.clone(), 4.0).unwrap();
        let mut f = factory.create(&init).unwrap();
        assert_eq!(f.starting(), kalman_start, "{algo}");
        if !kalman_start {
            continue;
        }
        // While it starts, the track is the Kalman filter's: its spread shrinks with each hit.
        let mut t_s = 0.1;
        let mut last_sigma = f.spread().unwrap().v_sigma_mps;
        while f.starting() {
            t_s += 0.1;
            f.update(t_s, Some(at(t_s)));
            let sigma = f.spread().unwrap().v_sigma_mps;
            assert!(sigma <= last_sigma + 1e-12, "{t_s}: {sigma} > {last_sigma}");
            last_sigma = sigma;
            assert!(t_s <= 0.1 + START_MAX_S + 1e-9, "still starting at {t_s}");
        }
        // The hand-over came when the speed was known to START_V_SIGMA_MPS (or at the cap), and
        // the estimator took the Kalman filter's state.
        assert!(last_sigma <= START_V_SIGMA_MPS || t_s >= 0.1 + START_MAX_S - 1e-9);
        let s = f.state();
        assert!(
            (s.v_mps - 20.0).abs() < 0.5 && s.psi_rad.abs() < 0.05,
            "{s:?}"
        );
        assert!((s.x_m - 20.0 * t_s).abs() < 0.5, "{s:?} at {t_s}");
        // From then on the estimator runs the track, and follows the car.
        for _ in 0..20 {
            t_s += 0.1;
            f.update(t_s, Some(at(t_s)));
        }
        let s = f.state();
        assert!(!f.starting());
        assert!(
            (s.x_m - 20.0 * t_s).abs() < 0.5 && (s.y_m - 3.0).abs() < 0.5,
            "{s:?}"
        );
        assert!((s.v_mps - 20.0).abs() < 0.5, "{s:?}");
    }
}

#[test]
fn the_robust_ycoo_tracks_the_crossing_scene_as_close_as_the_ekf() {
    let ycoo = track_crossing(Algo::YcooRobust);
    let ekf = track_crossing(Algo::Ekf);
    assert!(ycoo.mean_gospa_m() < 6.0, "{}", ycoo.mean_gospa_m());
    assert!(
        ycoo.id_switches <= 2 * ekf.id_switches.max(1),
        "{} switches against the EKF's {}",
        ycoo.id_switches,
        ekf.id_switches
    );
}

#[test]
fn a_standing_vehicle_is_held_by_the_kalman_filter_until_it_moves_again() {
    use multi_target::{FilterFactory, TrackFilter, TrackInit};
    let cfg = EstimatorConfig {
        radar: RadarHints::new(0.1, 0.5),
        ..EstimatorConfig::default()
    };
    // Detections of sigma 0.5 m per axis (a sum of 12 uniforms, deterministic).
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut noise = move || {
        let s: f64 = (0..12)
            .map(|_| {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                (rng >> 11) as f64 / (1u64 << 53) as f64
            })
            .sum();
        0.5 * (s - 6.0)
    };
    let mut seen = |x: f64, y: f64| Detection::new(x + noise(), y + noise());
    // A car standing at (5, 3) for 6 s, then driving off along +x at 1.5 m/s^2.
    let truth = |t_s: f64| {
        let t = (t_s - 6.0).max(0.0);
        (5.0 + 0.75 * t * t, 3.0)
    };
    let (a, b) = (truth(0.0), truth(0.1));
    let init = TrackInit::two_point(seen(a.0, a.1), 0.0, seen(b.0, b.1), 0.1);
    let factory = EstimatorFactory::new(Algo::YcooRobust, cfg, 4.0).unwrap();
    let mut f = factory.create(&init).unwrap();
    let mut t_s = 0.1;
    let mut err_standing = Vec::new();
    while t_s < 6.0 - 1e-9 {
        t_s += 0.1;
        let (x, y) = truth(t_s);
        let s = f.update(t_s, Some(seen(x, y)));
        if t_s > 3.0 {
            assert!(f.standing(), "not standing at {t_s}: {s:?}");
            err_standing.push((s.x_m - x).hypot(s.y_m - y));
        }
    }
    // Held, the position is the average of the detections: well inside their 0.5 m per axis.
    let mean = err_standing.iter().sum::<f64>() / err_standing.len() as f64;
    assert!(mean < 0.3, "mean error standing {mean}");
    // Driving off, the estimator takes over, and follows the car.
    while t_s < 12.0 - 1e-9 {
        t_s += 0.1;
        let (x, y) = truth(t_s);
        f.update(t_s, Some(seen(x, y)));
    }
    assert!(!f.standing() && !f.starting());
    let s = f.state();
    let (x, y) = truth(t_s);
    assert!(
        (s.x_m - x).hypot(s.y_m - y) < 1.5,
        "{s:?} against ({x}, {y})"
    );
    assert!(
        (s.v_mps - 9.0).abs() < 1.5 && s.psi_rad.abs() < 0.2,
        "{s:?}"
    );
}
