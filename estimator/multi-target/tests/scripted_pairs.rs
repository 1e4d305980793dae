//! Track management on scripted scenes: two vehicles whose paths cross (at 90 and 45 degrees,
//! reaching the crossing point at the same instant), pass head-on or overtake on adjacent lanes.
//! The tracker is the live one (`TrackerConfig::for_radar`, the project's EKF and IMM behind the
//! estimator adapter) and the detections are seeded noisy positions, with and without clutter and
//! misses. A vehicle's track never becomes the other vehicle's (no swap, the ids of the two are
//! disjoint); without misses each vehicle keeps one id from its confirmation to the end; with
//! misses and clutter its id changes only where the old track had lost it: after a run of the
//! vehicle's misses the deletion rule deletes on (`RadarModel::delete_misses`), or after the old
//! track missed its last [`NEW_TRACK_HITS`] scans (it took a clutter detection instead and
//! drifted off, so that the vehicle's detections confirmed a new track), never by a swap at the
//! crossing itself.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::{Algo, RadarHints};
use estimator_core::registry::EstimatorConfig;
use multi_target::adapter::EstimatorFactory;
use multi_target::{Detection, RadarModel, Tracker, TrackerConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A vehicle at constant velocity: position at `t_s`.
#[derive(Clone, Copy)]
struct Line {
    start_m: [f64; 2],
    velocity_mps: [f64; 2],
}

impl Line {
    /// Reaches `at_m` at `t_meet_s` with `speed_mps` along `heading_deg`.
    fn through(at_m: [f64; 2], t_meet_s: f64, speed_mps: f64, heading_deg: f64) -> Self {
        let (s, c) = heading_deg.to_radians().sin_cos();
        let velocity_mps = [speed_mps * c, speed_mps * s];
        Line {
            start_m: [
                at_m[0] - velocity_mps[0] * t_meet_s,
                at_m[1] - velocity_mps[1] * t_meet_s,
            ],
            velocity_mps,
        }
    }

    fn at(&self, t_s: f64) -> [f64; 2] {
        [
            self.start_m[0] + self.velocity_mps[0] * t_s,
            self.start_m[1] + self.velocity_mps[1] * t_s,
        ]
    }
}

/// The radar of every scripted scene: 20 Hz, sigma 0.3 m.
const RATE_HZ: f64 = 20.0;
const SIGMA_M: f64 = 0.3;
/// Seconds of every scene (the pair meets at 5 s).
const DURATION_S: f64 = 10.0;
/// Distance beyond which the nearest track of a vehicle is its own, m.
const UNAMBIGUOUS_M: f64 = 4.0;

struct Clutter {
    p_detect: f64,
    per_scan: f64,
}

/// One run of the tracker over a pair.
/// Hits a new track needs to be confirmed (the track score's least, `TrackRules::confirm_hits`):
/// a new track can take over a vehicle only after the old track left that many of the vehicle's
/// detections unclaimed.
const NEW_TRACK_HITS: u32 = 3;

struct PairRun {
    /// Per vehicle, (time, id) of the confirmed track nearest to it (within 3 m) at every scan
    /// from its confirmation on where the two vehicles are at least [`UNAMBIGUOUS_M`] apart.
    ids: [Vec<(f64, u64)>; 2],
    /// Per vehicle, the scan indices at which it was not detected.
    missed: [Vec<u32>; 2],
    /// Consecutive misses after which the tracker deletes a confirmed track.
    delete_misses: u32,
    /// Per scan, every confirmed track's consecutive misses after that scan.
    track_misses: Vec<std::collections::HashMap<u64, u32>>,
}

fn track_pair(algo: Algo, pair: [Line; 2], clutter: &Clutter, seed: u64) -> PairRun {
    let period_s = 1.0 / RATE_HZ;
    let radar = RadarModel {
        period_s,
        meas_sigma_m: SIGMA_M,
        p_detect: clutter.p_detect,
        clutter_per_scan: clutter.per_scan,
    };
    let estimators = EstimatorConfig {
        radar: RadarHints::new(period_s, SIGMA_M),
        ..EstimatorConfig::default()
    };
    let factory = EstimatorFactory::new(algo, estimators, 4.0).expect("a tracking estimator");
    let mut tracker = Tracker::new(TrackerConfig::for_radar(&radar), factory).expect("tracker");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, SIGMA_M).expect("sigma > 0");
    let mut run = PairRun {
        ids: [Vec::new(), Vec::new()],
        missed: [Vec::new(), Vec::new()],
        delete_misses: radar.delete_misses(),
        track_misses: Vec::new(),
    };
    let scans = (DURATION_S * RATE_HZ).round() as u32;
    for k in 0..=scans {
        let t_s = f64::from(k) * period_s;
        let truth = [pair[0].at(t_s), pair[1].at(t_s)];
        let mut detections: Vec<Detection> = Vec::new();
        for (i, p) in truth.iter().enumerate() {
            if rng.random::<f64>() < clutter.p_detect {
                let (dx_m, dy_m) = (noise.sample(&mut rng), noise.sample(&mut rng));
                detections.push(Detection::new(p[0] + dx_m, p[1] + dy_m));
            } else {
                run.missed[i].push(k);
            }
        }
        // Clutter: a Bernoulli draw per candidate gives the mean per scan (uniform over a
        // 200 m x 200 m square around the crossing).
        let candidates = (4.0 * clutter.per_scan).ceil() as usize;
        for _ in 0..candidates {
            if rng.random::<f64>() < clutter.per_scan / candidates.max(1) as f64 {
                detections.push(Detection::new(
                    rng.random_range(-100.0..100.0),
                    rng.random_range(-100.0..100.0),
                ));
            }
        }
        tracker.step(t_s, &detections).expect("a valid scan");
        run.track_misses.push(
            tracker
                .confirmed()
                .map(|r| (r.id, r.consecutive_misses))
                .collect(),
        );
        // Which track is whose is only defined while the two are apart (at the crossing point
        // both tracks are within the noise of both vehicles).
        let apart_m = (truth[0][0] - truth[1][0]).hypot(truth[0][1] - truth[1][1]);
        if apart_m < UNAMBIGUOUS_M {
            continue;
        }
        for (i, p) in truth.iter().enumerate() {
            let nearest = tracker
                .confirmed()
                .map(|r| (r.id, (r.state.x_m - p[0]).hypot(r.state.y_m - p[1])))
                .filter(|(_, d)| *d < 3.0)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((id, _)) = nearest {
                run.ids[i].push((t_s, id));
            }
        }
    }
    run
}

/// True if `missed` holds `n` consecutive scan indices ending in `(from, to]`.
fn miss_run_ends_in(missed: &[u32], n: u32, from: u32, to: u32) -> bool {
    missed.iter().any(|&end| {
        end > from && end <= to && (0..n).all(|back| end >= back && missed.contains(&(end - back)))
    })
}

fn assert_ids_kept(name: &str, algo: Algo, pair: [Line; 2], clutter: &Clutter) {
    for seed in 1..=3 {
        let run = track_pair(algo, pair, clutter, seed);
        let ids_of = |i: usize| -> Vec<u64> { run.ids[i].iter().map(|&(_, id)| id).collect() };
        for (i, seen) in run.ids.iter().enumerate() {
            assert!(
                seen.len() as f64 > 0.7 * DURATION_S * RATE_HZ,
                "{name} {algo} seed {seed}: vehicle {i} tracked in only {} scans",
                seen.len()
            );
            let other = ids_of(1 - i);
            assert!(
                seen.iter().all(|(_, id)| !other.contains(id)),
                "{name} {algo} seed {seed}: vehicle {i}'s track was also the other's: {:?} / {:?}",
                changes(seen),
                changes(&run.ids[1 - i])
            );
            // Every id change: the old id's last scan, the new id's first.
            for w in seen.windows(2).filter(|w| w[0].1 != w[1].1) {
                let last_old = (w[0].0 * RATE_HZ).round() as u32;
                let first_new = (w[1].0 * RATE_HZ).round() as u32;
                let old_lost = run.track_misses[first_new as usize - 1]
                    .get(&w[0].1)
                    .is_none_or(|&m| m >= NEW_TRACK_HITS);
                assert!(
                    clutter.p_detect < 1.0
                        && (old_lost
                            || miss_run_ends_in(
                                &run.missed[i],
                                run.delete_misses,
                                last_old.saturating_sub(run.delete_misses),
                                first_new
                            )),
                    "{name} {algo} seed {seed}: vehicle {i} changed track id at {:.2} s \
                     without {} consecutive misses of the vehicle or {NEW_TRACK_HITS} of the \
                     old track before: {:?}",
                    w[1].0,
                    run.delete_misses,
                    changes(seen)
                );
            }
        }
    }
}

/// The (time, id) at which the id changes (the first entry included).
fn changes(ids: &[(f64, u64)]) -> Vec<(f64, u64)> {
    let mut out: Vec<(f64, u64)> = Vec::new();
    for &(t_s, id) in ids {
        if out.last().map(|l| l.1) != Some(id) {
            out.push((t_s, id));
        }
    }
    out
}

const CLEAN: Clutter = Clutter {
    p_detect: 1.0,
    per_scan: 0.0,
};
const CLUTTERED: Clutter = Clutter {
    p_detect: 0.9,
    per_scan: 8.0,
};

fn crossing(angle_deg: f64) -> [Line; 2] {
    [
        Line::through([0.0, 0.0], 5.0, 15.0, 0.0),
        Line::through([0.0, 0.0], 5.0, 12.0, angle_deg),
    ]
}

fn head_on() -> [Line; 2] {
    [
        Line::through([0.0, -1.75], 5.0, 15.0, 0.0),
        Line::through([0.0, 1.75], 5.0, 15.0, 180.0),
    ]
}

fn overtaking() -> [Line; 2] {
    [
        Line::through([0.0, -1.75], 5.0, 20.0, 0.0),
        Line::through([0.0, 1.75], 5.0, 14.0, 0.0),
    ]
}

#[test]
fn a_right_angle_crossing_keeps_both_ids() {
    for algo in [Algo::Ekf, Algo::Imm] {
        assert_ids_kept("90 deg crossing", algo, crossing(90.0), &CLEAN);
        assert_ids_kept("90 deg crossing, clutter", algo, crossing(90.0), &CLUTTERED);
    }
}

#[test]
fn a_shallow_crossing_keeps_both_ids() {
    for algo in [Algo::Ekf, Algo::Imm] {
        assert_ids_kept("45 deg crossing", algo, crossing(45.0), &CLEAN);
        assert_ids_kept("45 deg crossing, clutter", algo, crossing(45.0), &CLUTTERED);
    }
}

#[test]
fn head_on_and_overtaking_pairs_keep_their_ids() {
    for algo in [Algo::Ekf, Algo::Imm] {
        assert_ids_kept("head-on", algo, head_on(), &CLEAN);
        assert_ids_kept("head-on, clutter", algo, head_on(), &CLUTTERED);
        assert_ids_kept("overtaking", algo, overtaking(), &CLEAN);
        assert_ids_kept("overtaking, clutter", algo, overtaking(), &CLUTTERED);
    }
}
