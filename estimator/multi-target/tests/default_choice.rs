//! The default tracker (`TrackerChoice::default()`, what `estimator track` runs without flags)
//! on an urban and a highway scene, told only the radar's parameters, against the tracker it
//! replaced as the recommendation (the project's IMM estimator per track with GNN): it must
//! score a GOSPA at least 10 % lower on both, with no more identity switches.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use multi_target::adapter::{build_tracker, TrackAlgo, TrackerChoice};
use multi_target::{Association, Detection, GospaParams, IdentityMetrics, RadarModel};

/// Mean GOSPA and id switches of `choice` over every scan of built-in scene `name` (seed 1).
fn score(name: &str, choice: &TrackerChoice) -> (f64, u64) {
    let scene = traffic::builtin::builtin(name).expect("a built-in scene");
    let radar = RadarModel {
        period_s: scene.radar.period_s(),
        meas_sigma_m: scene.radar.sigma_x_m,
        p_detect: scene.radar.p_detect,
        clutter_per_scan: scene.radar.clutter_per_scan,
    };
    let mut tracker = build_tracker(choice, &radar, 1).expect("a valid choice");
    let mut metrics = IdentityMetrics::new(GospaParams::default());
    for scan in traffic::ScanStream::new(scene, 1).expect("a valid scene") {
        let scan = scan.expect("a scan");
        let dets: Vec<Detection> = scan
            .detections
            .iter()
            .map(|d| Detection::new(d.x_m, d.y_m))
            .collect();
        tracker.step(scan.t_s, &dets).expect("a valid scan");
        let tracks: Vec<(u64, [f64; 2])> = tracker
            .confirmed()
            .map(|r| (r.id, [r.state.x_m, r.state.y_m]))
            .collect();
        let truth: Vec<(u64, [f64; 2])> = scan
            .truth
            .iter()
            .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
            .collect();
        metrics.add_scan(&truth, &tracks);
    }
    (metrics.mean_gospa_m(), metrics.id_switches)
}

fn compare(name: &str) {
    let imm_gnn = TrackerChoice {
        algo: "imm"
            .parse::<TrackAlgo>()
            .expect("imm is a track algorithm"),
        association: Association::Gnn,
        fov: None,
    };
    let (ours, ours_switches) = score(name, &TrackerChoice::default());
    let (old, old_switches) = score(name, &imm_gnn);
    eprintln!("{name}: default {ours:.3} m ({ours_switches} switches), imm+gnn {old:.3} m ({old_switches})");
    assert!(
        ours <= 0.9 * old,
        "{name}: default GOSPA {ours} against imm+gnn {old}"
    );
    assert!(
        ours_switches <= old_switches,
        "{name}: {ours_switches} id switches against {old_switches}"
    );
}

#[test]
fn the_default_beats_imm_with_gnn_in_town() {
    compare("intersection");
}

#[test]
fn the_default_beats_imm_with_gnn_on_the_highway() {
    compare("highway");
}
