//! The default multi-target tracker on a built-in scene: `cargo run --release -p multi-target
//! --example track_scene -- [SCENE] [SEED] [RATE_HZ]` (default `crossing`, seed 1, the scene's
//! rate; also `highway`, `intersection`, `stop-and-go`, `scale-N`).
//!
//! The `traffic` crate streams the scene's scans (detections with misses and clutter, and the
//! truth); the tracker is built from the radar's parameters alone
//! (`multi_target::adapter::build_tracker` with the default choice: the traffic IMM per track,
//! JPDA) and stepped once per scan. Prints the mean GOSPA over the scans (p = 1, c = 5 m, in m,
//! with its localisation, missed and false parts), the tracks started, the confirmed tracks
//! against the vehicles at the last scan, the median time per scan, and a digest of every
//! confirmed track's id and state bits at every scan (equal digests: the same tracks, bit for
//! bit).

use std::time::Instant;

use multi_target::adapter::{build_tracker, TrackerChoice};
use multi_target::{gospa, Detection, GospaParams, RadarModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "crossing".to_string());
    let seed: u64 = args.next().map_or(Ok(1), |a| a.parse())?;
    let rate_hz: Option<f64> = args.next().map(|a| a.parse()).transpose()?;

    let scene = traffic::builtin::builtin_or_file(&name, rate_hz)?;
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
    let mut digest = Fnv1a::default();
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
        for t in tracker.confirmed() {
            let s = t.state;
            digest.add(t.id);
            for v in [s.x_m, s.y_m, s.v_mps, s.psi_rad] {
                digest.add(v.to_bits());
            }
        }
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
    println!("tracks digest {:016x}", digest.0);
    Ok(())
}

/// FNV-1a over 64-bit words.
struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    fn add(&mut self, word: u64) {
        for b in word.to_le_bytes() {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}
