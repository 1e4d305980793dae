//! The default multi-target tracker on a built-in scene: `cargo run --release -p multi-target
//! --example track_scene -- [SCENE] [SEED]` (default `crossing`, seed 1; also `highway`,
//! `intersection`, `stop-and-go`).
//!
//! The `traffic` crate streams the scene's scans (detections with misses and clutter, and the
//! truth); the tracker is built from the radar's parameters alone
//! (`multi_target::adapter::build_tracker` with the default choice: the traffic IMM per track,
//! JPDA) and stepped once per scan. Prints the mean GOSPA over the scans (p = 1, c = 5 m, in m,
//! with its localisation, missed and false parts), the tracks started, the confirmed tracks
//! against the vehicles at the last scan, and the median time per scan.

use std::time::Instant;

use multi_target::adapter::{build_tracker, TrackerChoice};
use multi_target::{gospa, Detection, GospaParams, RadarModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "crossing".to_string());
    let seed: u64 = args.next().map_or(Ok(1), |a| a.parse())?;

    let scene = traffic::builtin::builtin(&name)?;
    let radar = RadarModel {
        period_s: scene.radar.period_s(),
        meas_sigma_m: scene.radar.sigma_x_m.max(scene.radar.sigma_y_m),
        p_detect: scene.radar.p_detect,
        clutter_per_scan: scene.radar.clutter_per_scan,
    };
    let mut tracker = build_tracker(&TrackerChoice::default(), &radar, 1)?;
    let mut stream = traffic::ScanStream::new(scene, seed)?;

    let params = GospaParams::default();
    let (mut sum, mut loc, mut missed, mut false_) = (0.0, 0.0, 0.0, 0.0);
    let mut step_s = Vec::new();
    let mut dets = Vec::new();
    let (mut last_confirmed, mut last_vehicles) = (0, 0);
    while let Some(scan) = stream.next_scan() {
        let scan = scan?;
        dets.clear();
        dets.extend(scan.detections.iter().map(|d| Detection::new(d.x_m, d.y_m)));
        let started = Instant::now();
        tracker.step(scan.t_s, &dets)?;
        step_s.push(started.elapsed().as_secs_f64());

        let truth: Vec<[f64; 2]> = scan
            .truth
            .iter()
            .map(|r| [r.state.x_m, r.state.y_m])
            .collect();
        let tracks: Vec<[f64; 2]> = tracker
            .confirmed()
            .map(|t| [t.state.x_m, t.state.y_m])
            .collect();
        let g = gospa(&truth, &tracks, &params);
        sum += g.distance_m;
        loc += g.localisation;
        missed += g.missed;
        false_ += g.false_;
        (last_confirmed, last_vehicles) = (tracks.len(), truth.len());
    }
    let n = step_s.len().max(1) as f64;
    step_s.sort_by(f64::total_cmp);
    let median_us = step_s.get(step_s.len() / 2).map_or(0.0, |s| s * 1e6);
    println!(
        "scene {name}, seed {seed}: {} scans at {:.1} Hz, sigma {} m, P_D {}, clutter {}/scan",
        step_s.len(),
        1.0 / radar.period_s,
        radar.meas_sigma_m,
        radar.p_detect,
        radar.clutter_per_scan
    );
    println!(
        "mean GOSPA {:.3} m (localisation {:.3}, missed {:.3}, false {:.3})",
        sum / n,
        loc / n,
        missed / n,
        false_ / n
    );
    println!(
        "tracks started {}; at the last scan {last_confirmed} confirmed for {last_vehicles} vehicles; median {median_us:.1} us per scan",
        tracker.tracks_started()
    );
    Ok(())
}
