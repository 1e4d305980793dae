//! Four polar radars on the corners of the built-in intersection, fused: the fused tracks must
//! beat each radar tracked alone inside its own view (the overlap must pay), and a track that
//! only one radar sees must not be missed (and so deleted) by the other radars' scans.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use multi_target::adapter::TrackerChoice;
use multi_target::track_polar_csv::{detection, fused_max_coast_s, fused_radar};
use multi_target::tracker::SensorScan;
use multi_target::{Detection, Gospa, GospaParams, IdentityMetrics, Tracker};
use traffic::polar::{PolarScan, PolarScans};
use traffic::sensors::{PolarRadar, Sensors};

const SENSORS: &str = include_str!("../../../launch/sensors/intersection-4.toml");

fn sensors() -> Sensors {
    traffic::sensors::parse(SENSORS, std::path::Path::new("intersection-4.toml")).expect("valid")
}

fn tracker(sensors: &Sensors) -> Tracker<multi_target::adapter::AlgoFactory> {
    let radar = fused_radar(sensors);
    let coast_s = fused_max_coast_s(sensors, &radar);
    multi_target::adapter::build_tracker_with(&TrackerChoice::for_fusion(), &radar, 1, |cfg| {
        cfg.learn_meas_noise = false;
        cfg.learn_sensor_rates = false;
        cfg.exit_deletion = false;
        cfg.max_coast_s = Some(coast_s);
    })
    .expect("a tracker")
}

/// One radar's scan into the tracker.
fn step(tr: &mut Tracker<multi_target::adapter::AlgoFactory>, r: &PolarRadar, scan: &PolarScan) {
    let dets: Vec<Detection> = scan.detections.iter().map(|m| detection(r, m)).collect();
    let in_view = |x: f64, y: f64| r.contains(x, y);
    let sector_m2 = r.azimuth_half_rad * r.range_max_m * r.range_max_m;
    let s = SensorScan {
        sensor: scan.sensor,
        p_detect: 0.5 * (r.p_detect + r.p_detect_at_range_max),
        clutter_density: r.clutter_density(),
        clutter_density_m2: r.clutter_per_scan / sector_m2,
        in_view: &in_view,
    };
    tr.step_sensor(scan.t_s, &dets, &s).expect("a valid scan");
}

/// The confirmed tracks inside `r`'s view.
fn tracks_in(
    tr: &Tracker<multi_target::adapter::AlgoFactory>,
    r: &PolarRadar,
) -> Vec<(u64, [f64; 2])> {
    tr.confirmed()
        .filter(|t| r.contains(t.state.x_m, t.state.y_m))
        .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
        .collect()
}

#[test]
fn fused_tracks_beat_every_radar_alone_in_its_view() {
    let scene = traffic::intersection::intersection().expect("built in");
    let sensors = sensors();
    let scans: Vec<PolarScan> = PolarScans::new(&scene, &sensors, 1)
        .expect("scans")
        .collect::<Result<_, _>>()
        .expect("no error");
    let n = sensors.radars.len();
    let mut fused = tracker(&sensors);
    let mut alone: Vec<_> = (0..n).map(|_| tracker(&sensors)).collect();
    let params = GospaParams::default();
    let (mut fused_sum, mut alone_sum) = (vec![0.0; n], vec![0.0; n]);
    let mut fused_ids = IdentityMetrics::new(params);
    for scan in &scans {
        let r = &sensors.radars[scan.sensor];
        step(&mut fused, r, scan);
        step(&mut alone[scan.sensor], r, scan);
        // Judged at this radar's scan, inside its view, against the vehicles it sees.
        let truth: Vec<(u64, [f64; 2])> = scan
            .truth
            .iter()
            .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
            .collect();
        let pts = |v: &[(u64, [f64; 2])]| v.iter().map(|p| p.1).collect::<Vec<_>>();
        let g = |tracks: &[(u64, [f64; 2])]| -> Gospa {
            multi_target::gospa(&pts(&truth), &pts(tracks), &params)
        };
        fused_sum[scan.sensor] += g(&tracks_in(&fused, r)).distance_m;
        alone_sum[scan.sensor] += g(&tracks_in(&alone[scan.sensor], r)).distance_m;
        let watched: Vec<(u64, [f64; 2])> = scan
            .watched
            .iter()
            .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
            .collect();
        let all: Vec<(u64, [f64; 2])> = fused
            .confirmed()
            .map(|t| (t.id, [t.state.x_m, t.state.y_m]))
            .collect();
        fused_ids.add_scan(&watched, &all);
    }
    for i in 0..n {
        let ratio = fused_sum[i] / alone_sum[i];
        eprintln!(
            "{}: fused / alone in its view {ratio:.3}",
            sensors.radars[i].id
        );
        assert!(
            ratio <= 0.8,
            "{}: fused / alone = {ratio}",
            sensors.radars[i].id
        );
    }
    assert_eq!(
        fused_ids.fragmentations, 0,
        "no vehicle's fused track is lost and restarted"
    );
}

#[test]
fn a_radar_that_cannot_see_a_track_does_not_miss_it() {
    // West looks east from (-100, 0); east looks west from (300, 0); both reach 150 m, so a car
    // at x = -50 m is seen by west only. East scans ten times as often, seeing nothing.
    let text = r#"
[[radar]]
id = "west"
x_m = -100.0
y_m = 0.0
yaw_deg = 0.0
range_max_m = 150.0
azimuth_deg = 30.0
rate_hz = 10.0
sigma_range_m = 0.3
sigma_azimuth_deg = 0.3
sigma_range_rate_mps = 0.1
p_detect = 1.0

[[radar]]
id = "east"
x_m = 300.0
y_m = 0.0
yaw_deg = 180.0
range_max_m = 150.0
azimuth_deg = 30.0
rate_hz = 100.0
sigma_range_m = 0.3
sigma_azimuth_deg = 0.3
sigma_range_rate_mps = 0.1
p_detect = 1.0
"#;
    let sensors = traffic::sensors::parse(text, std::path::Path::new("two.toml")).expect("valid");
    let (west, east) = (&sensors.radars[0], &sensors.radars[1]);
    let mut tr = tracker(&sensors);
    let mut ids = std::collections::BTreeSet::new();
    for k in 0..300u32 {
        let t_s = f64::from(k) * 0.01;
        if k % 10 == 0 {
            let m = west.measure(-50.0 + 2.0 * t_s, 0.0, 2.0, 0.0);
            let scan = PolarScan {
                t_s,
                sensor: 0,
                detections: vec![m],
                detection_sources: vec![Some(1)],
                truth: Vec::new(),
                watched: Vec::new(),
            };
            step(&mut tr, west, &scan);
            ids.extend(tr.confirmed().map(|t| t.id));
        } else {
            let scan = PolarScan {
                t_s,
                sensor: 1,
                detections: Vec::new(),
                detection_sources: Vec::new(),
                truth: Vec::new(),
                watched: Vec::new(),
            };
            step(&mut tr, east, &scan);
        }
    }
    assert_eq!(ids.len(), 1, "one track all along: {ids:?}");
    assert_eq!(tr.confirmed().count(), 1, "still tracked at the end");
}
