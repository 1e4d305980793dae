//! The streaming scan generator.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use traffic::builtin::crossing;
use traffic::fov::{FieldOfView, Sector};
use traffic::generate::{generate_scene, GenerateParams};
use traffic::scene::{Radar, Scene};
use traffic::ScanStream;

fn with_radar(mut s: Scene, f: impl Fn(&mut Radar)) -> Scene {
    f(&mut s.radar);
    s
}

#[test]
fn a_perfect_radar_reports_exactly_the_truth() {
    let scene = with_radar(crossing().unwrap(), |r| {
        r.p_detect = 1.0;
        r.sigma_x_m = 0.0;
        r.sigma_y_m = 0.0;
        r.clutter_per_scan = 0.0;
    });
    let n = scene.n_scans();
    let mut count = 0;
    let mut max_present = 0;
    for scan in ScanStream::new(scene, 3).unwrap() {
        let scan = scan.unwrap();
        count += 1;
        assert_eq!(scan.detections.len(), scan.truth.len());
        let mut dets: Vec<(u64, f64, f64)> = scan
            .detection_sources
            .iter()
            .zip(&scan.detections)
            .map(|(s, d)| (s.unwrap(), d.x_m, d.y_m))
            .collect();
        dets.sort_by_key(|d| d.0);
        for (d, t) in dets.iter().zip(&scan.truth) {
            assert_eq!((d.0, d.1, d.2), (t.id, t.state.x_m, t.state.y_m));
        }
        max_present = max_present.max(scan.truth.len());
    }
    assert_eq!(count, n);
    assert!(max_present >= 8, "{max_present}");
}

#[test]
fn detection_probability_noise_and_clutter_have_their_statistics() {
    let scene = with_radar(crossing().unwrap(), |r| {
        r.sigma_x_m = 0.3;
        r.sigma_y_m = 0.6;
    });
    let lambda = scene.radar.clutter_per_scan;
    let fov = scene.radar.fov;
    let (mut truths, mut hits, mut clutter, mut scans) = (0usize, 0usize, 0usize, 0usize);
    let (mut ex2, mut ey2) = (0.0, 0.0);
    for scan in ScanStream::new(scene, 9).unwrap() {
        let scan = scan.unwrap();
        scans += 1;
        truths += scan.truth.len();
        for (src, d) in scan.detection_sources.iter().zip(&scan.detections) {
            match src {
                Some(id) => {
                    hits += 1;
                    let t = scan.truth.iter().find(|t| t.id == *id).unwrap();
                    ex2 += (d.x_m - t.state.x_m).powi(2);
                    ey2 += (d.y_m - t.state.y_m).powi(2);
                }
                None => {
                    clutter += 1;
                    assert!(fov.contains(d.x_m, d.y_m));
                }
            }
        }
    }
    let pd = hits as f64 / truths as f64;
    assert!((pd - 0.9).abs() < 0.02, "P_D {pd} over {truths}");
    let per_scan = clutter as f64 / scans as f64;
    assert!((per_scan - lambda).abs() < 0.4, "clutter {per_scan}");
    let (sx, sy) = ((ex2 / hits as f64).sqrt(), (ey2 / hits as f64).sqrt());
    assert!(
        (sx - 0.3).abs() < 0.02 && (sy - 0.6).abs() < 0.04,
        "{sx} {sy}"
    );
}

#[test]
fn the_same_seed_gives_the_same_scans_and_vehicles_enter_and_leave_on_time() {
    let p = GenerateParams::new(30, [300.0, 300.0], 20.0, 2);
    let scene = generate_scene(&p).unwrap();
    let a: Vec<_> = ScanStream::new(scene.clone(), 4)
        .unwrap()
        .map(|s| s.unwrap())
        .collect();
    let b: Vec<_> = ScanStream::new(scene.clone(), 4)
        .unwrap()
        .map(|s| s.unwrap())
        .collect();
    assert_eq!(a, b);
    for v in &scene.vehicles {
        let t0 = scene.entry_step(v) as f64 * scene.truth_step_s();
        for scan in &a {
            if let Some(row) = scan.truth.iter().find(|r| r.id == v.id) {
                assert!(scan.t_s >= t0 - 1e-9, "vehicle {} before its entry", v.id);
                if let Some(tl) = v.t_leave_s {
                    assert!(scan.t_s < tl + 1e-9, "vehicle {} after it left", v.id);
                }
                let _ = row;
            }
        }
    }
}

#[test]
fn a_sector_radar_sees_only_its_sector() {
    let scene = with_radar(crossing().unwrap(), |r| {
        r.fov = FieldOfView::Sector(Sector {
            x_m: 0.0,
            y_m: 0.0,
            range_min_m: 0.0,
            range_max_m: 60.0,
            azimuth_min_deg: 0.0,
            azimuth_max_deg: 90.0,
        });
    });
    for scan in ScanStream::new(scene, 1).unwrap() {
        for t in &scan.unwrap().truth {
            assert!(
                t.state.x_m >= -1e-9
                    && t.state.y_m >= -1e-9
                    && t.state.x_m.hypot(t.state.y_m) <= 60.0
            );
        }
    }
}

#[test]
fn truth_at_the_coarse_step_matches_the_papers_step() {
    // A generated vehicle (curves, lane changes, accelerations) over 60 s: RK4 at 1e-2 s against
    // RK4 at 1e-4 s.
    let scene = generate_scene(&GenerateParams::new(3, [500.0, 500.0], 60.0, 8)).unwrap();
    let v = &scene.vehicles[0];
    let mut coarse = vehicle::scenario::TruthStepper::new(&v.scenario, 1e-2, 1.0).unwrap();
    let mut fine = vehicle::scenario::TruthStepper::new(&v.scenario, 1e-4, 1.0).unwrap();
    let mut worst: f64 = 0.0;
    let mut f = fine.next_sample();
    for k in 0..=6000u64 {
        let c = coarse.next_sample();
        while f.k < k * 100 {
            f = fine.next_sample();
        }
        worst = worst.max((c.state.x_m - f.state.x_m).hypot(c.state.y_m - f.state.y_m));
    }
    eprintln!("worst position difference {worst} m");
    assert!(worst < 5e-3, "worst position difference {worst} m");
}
