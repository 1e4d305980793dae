//! The multi-target tracker end to end, with the test-only constant-velocity Kalman filter.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

mod support;

use multi_target::{
    Detection, GospaParams, IdentityMetrics, TrackInit, TrackStatus, Tracker, TrackerConfig,
    TrackerError,
};
use support::cv::CvKalman;

fn factory(sigma_m: f64) -> impl Fn(&TrackInit) -> CvKalman + Sync {
    move |init: &TrackInit| CvKalman::from_init(init, 4.0, sigma_m * sigma_m)
}

#[test]
fn one_target_is_confirmed_by_three_of_four_and_deleted_after_five_misses() {
    let mut t = Tracker::new(TrackerConfig::default(), factory(0.1)).unwrap();
    let at = |k: u32| vec![Detection::new(10.0 * f64::from(k) * 0.1, 5.0)];
    assert!(t.step(0.0, &at(0)).unwrap().is_empty());
    let r = t.step(0.1, &at(1)).unwrap().to_vec();
    assert_eq!(r.len(), 1);
    assert_eq!((r[0].id, r[0].status), (1, TrackStatus::Tentative));
    assert!((r[0].state.v_mps - 10.0).abs() < 1e-9);
    let r = t.step(0.2, &at(2)).unwrap().to_vec();
    assert_eq!(r[0].status, TrackStatus::Confirmed);
    for k in 3..8 {
        let r = t.step(f64::from(k) * 0.1, &[]).unwrap();
        if k < 7 {
            assert_eq!(r.len(), 1, "scan {k}");
            assert!(
                (r[0].state.x_m - f64::from(k)).abs() < 1e-6,
                "coasting at constant velocity"
            );
        } else {
            assert!(r.is_empty(), "deleted after 5 misses");
        }
    }
    // Restarting gives a new id.
    t.step(0.8, &at(8)).unwrap();
    let r = t.step(0.9, &at(9)).unwrap();
    assert_eq!(r[0].id, 2);
    assert!(matches!(
        t.step(0.5, &[]),
        Err(TrackerError::TimeBackwards { .. })
    ));
    assert!(matches!(
        t.step(f64::NAN, &[]),
        Err(TrackerError::NonFiniteTime { .. })
    ));
}

#[test]
fn bad_configs_are_refused() {
    let mut c = TrackerConfig::default();
    c.rules.confirm_hits = 5;
    assert!(Tracker::new(c, factory(0.1)).is_err());
    let c = TrackerConfig {
        threads: 0,
        ..TrackerConfig::default()
    };
    assert!(Tracker::new(c, factory(0.1)).is_err());
}

/// An id and a position.
type Located = (u64, [f64; 2]);

/// Runs the tracker over a scene; returns the identity metrics over the last 80 % of scans.
fn run_scene(
    scene: traffic::Scene,
    threads: usize,
    seed: u64,
    max_scans: usize,
) -> (IdentityMetrics, Vec<Vec<Located>>) {
    let sigma = scene.radar.sigma_x_m;
    let n = scene.n_scans();
    let cfg = TrackerConfig {
        threads,
        ..TrackerConfig::default()
    };
    let mut tr = Tracker::new(cfg, factory(sigma)).unwrap();
    let mut metrics = IdentityMetrics::new(GospaParams::default());
    let mut all_tracks = Vec::new();
    for scan in traffic::ScanStream::new(scene, seed)
        .unwrap()
        .take(max_scans)
    {
        let scan = scan.unwrap();
        let dets: Vec<Detection> = scan
            .detections
            .iter()
            .map(|d| Detection::new(d.x_m, d.y_m))
            .collect();
        tr.step(scan.t_s, &dets).unwrap();
        let tracks: Vec<(u64, [f64; 2])> = tr
            .confirmed()
            .map(|r| (r.id, [r.state.x_m, r.state.y_m]))
            .collect();
        if scan.k > n / 5 {
            let truth: Vec<(u64, [f64; 2])> = scan
                .truth
                .iter()
                .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
                .collect();
            metrics.add_scan(&truth, &tracks);
        }
        all_tracks.push(tracks);
    }
    (metrics, all_tracks)
}

#[test]
fn the_crossing_scene_is_tracked_with_few_errors() {
    let scene = traffic::builtin::crossing().unwrap();
    let (m, _) = run_scene(scene, 1, 5, usize::MAX);
    let per_scan = |x: f64| x / m.scans as f64;
    eprintln!(
        "crossing: {} scans, mean GOSPA {:.3} m (loc {:.3}, missed {:.3}, false {:.3}), {} switches, {} fragmentations",
        m.scans,
        m.mean_gospa_m(),
        per_scan(m.localisation_sum),
        per_scan(m.missed_sum),
        per_scan(m.false_sum),
        m.id_switches,
        m.fragmentations
    );
    // About 8 targets in view: a perfect tracker scores ~8 x 0.3 m of localisation; missing every
    // target would score 8 x 2.5 = 20 m.
    assert!(m.mean_gospa_m() < 6.0, "mean GOSPA {}", m.mean_gospa_m());
    assert!(
        per_scan(m.false_sum) < 1.5,
        "false part {}",
        per_scan(m.false_sum)
    );
    assert!(m.id_switches <= 6, "{} switches", m.id_switches);
}

#[test]
fn threads_give_the_same_tracks_as_one_thread() {
    // Enough tracks (> 4 x parallel::MIN_ITEMS_PER_THREAD) for four threads to be used.
    let scene = traffic::builtin::scale_scene(3000, 10.0, 3).unwrap();
    let (_, one) = run_scene(scene.clone(), 1, 2, 12);
    let (_, four) = run_scene(scene, 4, 2, 12);
    assert_eq!(one, four);
    let n = one.last().map_or(0, Vec::len);
    assert!(
        n > 4 * multi_target::parallel::MIN_ITEMS_PER_THREAD,
        "{n} tracks confirmed"
    );
}
