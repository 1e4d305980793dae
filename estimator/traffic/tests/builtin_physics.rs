//! The `intersection` and `stop-and-go` built-in scenes are physically plausible: speeds never
//! negative, accelerations and lateral accelerations within a driver's range, no two vehicles of
//! one lane closer than a car length plus a gap, queues that stand, and the same scene on every
//! build.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::HashMap;

use traffic::builtin::builtin;
use traffic::{ScanStream, Scene};

/// Truth of every vehicle at every scan it is inside the field of view: id -> (k, x, y, v, psi).
type Tracks = HashMap<u64, Vec<(u64, [f64; 4])>>;
/// Every scan's truth rows: (id, x, y, v, psi).
type Scans = Vec<Vec<(u64, [f64; 4])>>;

/// Every scan's truth rows, and the tracks.
fn truth_of(scene: &Scene) -> (Scans, Tracks) {
    let mut scans = Vec::new();
    let mut tracks: Tracks = HashMap::new();
    for scan in ScanStream::new(scene.clone(), 1).unwrap() {
        let scan = scan.unwrap();
        let rows: Vec<(u64, [f64; 4])> = scan
            .truth
            .iter()
            .map(|r| {
                let s = r.state;
                (r.id, [s.x_m, s.y_m, s.v_mps, s.psi_rad])
            })
            .collect();
        for &(id, st) in &rows {
            tracks.entry(id).or_default().push((scan.k, st));
        }
        scans.push(rows);
    }
    (scans, tracks)
}

/// Largest |acceleration| and |lateral acceleration| (speed times yaw rate) between
/// consecutive scans, and the smallest speed.
fn extremes(tracks: &Tracks, dt_s: f64) -> (f64, f64, f64) {
    let (mut a_max, mut lat_max, mut v_min) = (0.0f64, 0.0f64, f64::INFINITY);
    for rows in tracks.values() {
        for w in rows.windows(2) {
            let ((k0, s0), (k1, s1)) = (w[0], w[1]);
            v_min = v_min.min(s0[2]).min(s1[2]);
            if k1 != k0 + 1 {
                continue;
            }
            a_max = a_max.max(((s1[2] - s0[2]) / dt_s).abs());
            let yaw_rate = (s1[3] - s0[3]) / dt_s;
            lat_max = lat_max.max((0.5 * (s0[2] + s1[2]) * yaw_rate).abs());
        }
    }
    (a_max, lat_max, v_min)
}

/// Smallest distance between two vehicles of one lane (headings within 20 deg, less than
/// 1.5 m apart across the heading) in any scan.
fn closest_in_lane(scans: &[Vec<(u64, [f64; 4])>]) -> f64 {
    let mut closest = f64::INFINITY;
    for rows in scans {
        for (i, (_, p)) in rows.iter().enumerate() {
            for (_, q) in &rows[i + 1..] {
                let dpsi = (p[3] - q[3]).sin().atan2((p[3] - q[3]).cos()).abs();
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                let across = (-p[3].sin() * dx + p[3].cos() * dy).abs();
                if dpsi < 20f64.to_radians() && across < 1.5 {
                    closest = closest.min(dx.hypot(dy));
                }
            }
        }
    }
    closest
}

/// Most vehicles standing (speed < 0.1 m/s) at once in one lane (same heading to 45 deg, the
/// same offset across it to 1 m).
fn most_standing_in_one_lane(scans: &[Vec<(u64, [f64; 4])>]) -> usize {
    let mut most = 0;
    for rows in scans {
        let mut lanes: HashMap<(i64, i64), usize> = HashMap::new();
        for (_, s) in rows.iter().filter(|(_, s)| s[2] < 0.1) {
            let quadrant = (s[3] / std::f64::consts::FRAC_PI_2).round() as i64;
            let psi = quadrant as f64 * std::f64::consts::FRAC_PI_2;
            let across = -psi.sin() * s[0] + psi.cos() * s[1];
            *lanes
                .entry((quadrant.rem_euclid(4), across.round() as i64))
                .or_default() += 1;
        }
        most = most.max(lanes.values().copied().max().unwrap_or(0));
    }
    most
}

/// Longest standstill (speed < 0.1 m/s) of any vehicle, s, and the most vehicles standing at
/// once.
fn standstills(scans: &[Vec<(u64, [f64; 4])>], tracks: &Tracks, dt_s: f64) -> (f64, usize) {
    let longest = tracks
        .values()
        .map(|rows| {
            let (mut run, mut best) = (0u64, 0u64);
            for (_, s) in rows {
                run = if s[2] < 0.1 { run + 1 } else { 0 };
                best = best.max(run);
            }
            best as f64 * dt_s
        })
        .fold(0.0, f64::max);
    let most = scans
        .iter()
        .map(|rows| rows.iter().filter(|(_, s)| s[2] < 0.1).count())
        .max()
        .unwrap_or(0);
    (longest, most)
}

fn check_plausible(name: &str) -> (Scene, Tracks) {
    let scene = builtin(name).unwrap();
    assert_eq!(scene, builtin(name).unwrap(), "{name} is deterministic");
    let dt_s = scene.radar.period_s();
    let (scans, tracks) = truth_of(&scene);
    let (a_max, lat_max, v_min) = extremes(&tracks, dt_s);
    let closest = closest_in_lane(&scans);
    let (longest, most) = standstills(&scans, &tracks, dt_s);
    eprintln!(
        "{name}: {} vehicles, |a| <= {a_max:.2}, |a_lat| <= {lat_max:.2} m/s^2, v >= {v_min:.2e}, \
         closest in a lane {closest:.2} m, longest stand {longest:.1} s, {most} standing at once, \
         {} in one lane",
        scene.vehicles.len(),
        most_standing_in_one_lane(&scans)
    );
    assert!(v_min >= 0.0, "{name}: speed {v_min}");
    assert!(a_max <= 4.0, "{name}: acceleration {a_max}");
    assert!(lat_max <= 4.5, "{name}: lateral acceleration {lat_max}");
    assert!(
        closest >= 5.5,
        "{name}: two vehicles of a lane {closest} m apart"
    );
    assert!(longest >= 4.0, "{name}: longest standstill {longest} s");
    assert!(most >= 4, "{name}: at most {most} standing at once");
    let queue = most_standing_in_one_lane(&scans);
    assert!(
        queue >= 3,
        "{name}: at most {queue} standing at once in one lane"
    );
    (scene, tracks)
}

#[test]
fn intersection_is_plausible_with_queues() {
    let (scene, tracks) = check_plausible("intersection");
    assert!(
        scene.vehicles.len() >= 30,
        "{} vehicles",
        scene.vehicles.len()
    );
    assert_eq!(tracks.len(), scene.vehicles.len());
    // Some vehicles turn each way: they end up heading 90 deg off their entry heading.
    let turned = |sign: f64| {
        tracks
            .values()
            .filter(|rows| {
                let (first, last) = (rows[0].1[3], rows[rows.len() - 1].1[3]);
                (last - first - sign * std::f64::consts::FRAC_PI_2).abs() < 0.05
            })
            .count()
    };
    let (left, right) = (turned(1.0), turned(-1.0));
    eprintln!("intersection: {left} left turns, {right} right turns");
    assert!(left >= 2 && right >= 2, "{left} left, {right} right turns");
}

#[test]
fn stop_and_go_is_plausible_with_a_jam_wave() {
    let (scene, tracks) = check_plausible("stop-and-go");
    assert!(
        scene.vehicles.len() >= 30,
        "{} vehicles",
        scene.vehicles.len()
    );
    // Lane changes move a vehicle 3.5 m across over several seconds, never in one jump, and
    // end in the middle of the other lane.
    let mut changes = 0;
    for rows in tracks.values() {
        let ys: Vec<f64> = rows.iter().map(|(_, s)| s[1]).collect();
        let (y0, y1) = (ys[0], ys[ys.len() - 1]);
        if (y1 - y0).abs() < 1.0 {
            continue;
        }
        changes += 1;
        assert!(((y1 - y0).abs() - 3.5).abs() < 0.2, "from y {y0} to {y1}");
        let moving = ys.windows(2).filter(|w| (w[1] - w[0]).abs() > 1e-3).count();
        assert!(
            moving as f64 * scene.radar.period_s() >= 3.0,
            "{moving} scans"
        );
        let jump = ys
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(jump < 0.3, "{jump} m in one scan");
    }
    assert_eq!(changes, 4);
}
