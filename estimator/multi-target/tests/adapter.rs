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
