//! Scans of several polar radars ([`crate::sensors`]) over one scene: each radar at its own rate
//! and phase, measuring range, azimuth and range rate with polar noise, a detection probability
//! that falls with range, and clutter uniform in range, azimuth and range rate.
//!
//! [`PolarFcdScans`] does the same over SUMO traffic ([`crate::fcd`]), the vehicles interpolated
//! between its timesteps.
//!
//! [`PolarSampler`] is one radar's part of a scan, for any source of truth, like
//! [`crate::simulate::RadarSampler`] for the Cartesian radar. [`PolarScans`] drives every radar of
//! a sensors file over a scene: the scene's vehicles are advanced on a 1 ms truth grid (a
//! [`ScanStream`] at 1 kHz over the box that holds every radar's view), and each radar scans at
//! `phase_s + k / rate_hz` rounded to that grid; the scans come out in time order, radars of the
//! same instant in file order.
//!
//! Per radar scan, from the radar's own `ChaCha8Rng` stream (seeded with `seed` plus its index,
//! so adding a radar changes no other radar's scans): for each vehicle in its view, in id order,
//! one uniform draw against `P_D(range)`, then three standard normal draws if detected (range,
//! azimuth, range rate); a Poisson number of clutter detections, each three uniform draws; the
//! detections shuffled. A detection's noisy values may fall just outside the view; they are kept.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, StandardNormal};
use vehicle::angle::wrap_pi_rad;

use crate::fcd::{state_at, FcdTraffic};
use crate::fov::{FieldOfView, Rectangle};
use crate::scene::{Scene, SceneError};
use crate::sensors::{PolarMeasurement, PolarRadar, Sensors, CLUTTER_RANGE_RATE_MAX_MPS};
use crate::simulate::{ScanStream, TruthRow};

/// The truth grid of the polar scans, Hz.
pub const TRUTH_RATE_HZ: f64 = 1000.0;

/// One radar's scan.
#[derive(Debug, Clone, PartialEq)]
pub struct PolarScan {
    /// Time of the scan, s.
    pub t_s: f64,
    /// The radar's index in its sensors file.
    pub sensor: usize,
    /// True and clutter detections, shuffled.
    pub detections: Vec<PolarMeasurement>,
    /// The vehicle each detection comes from, `None` for clutter (for evaluation only).
    pub detection_sources: Vec<Option<u64>>,
    /// The vehicles in this radar's view, in id order.
    pub truth: Vec<TruthRow>,
    /// The vehicles in any radar's view at this instant, in id order (filled by
    /// [`PolarScans`]; what fused tracks are judged against).
    pub watched: Vec<TruthRow>,
}

/// One radar's scans (module docs).
pub struct PolarSampler {
    radar: PolarRadar,
    sensor: usize,
    rng: ChaCha8Rng,
    clutter: Option<Poisson<f64>>,
}

impl PolarSampler {
    /// The sampler of `radar` (index `sensor` of its file), seeded with `seed`.
    pub fn new(radar: PolarRadar, sensor: usize, seed: u64) -> Self {
        let clutter = (radar.clutter_per_scan > 0.0)
            .then(|| Poisson::new(radar.clutter_per_scan).ok())
            .flatten();
        Self {
            radar,
            sensor,
            rng: ChaCha8Rng::seed_from_u64(seed),
            clutter,
        }
    }

    /// The radar.
    pub fn radar(&self) -> &PolarRadar {
        &self.radar
    }

    /// The scan at `t_s` of the vehicles `present`.
    pub fn scan(&mut self, t_s: f64, present: impl IntoIterator<Item = TruthRow>) -> PolarScan {
        let r = &self.radar;
        let mut out = PolarScan {
            t_s,
            sensor: self.sensor,
            detections: Vec::new(),
            detection_sources: Vec::new(),
            truth: Vec::new(),
            watched: Vec::new(),
        };
        for row in present {
            let s = row.state;
            let (sin, cos) = s.psi_rad.sin_cos();
            let m = r.measure(s.x_m, s.y_m, s.v_mps * cos, s.v_mps * sin);
            if !r.sees(&m) {
                continue;
            }
            out.truth.push(row);
            if self.rng.random::<f64>() < r.p_detect_at(m.range_m) {
                let mut n = || -> f64 { self.rng.sample(StandardNormal) };
                let (nr, na, nv) = (n(), n(), n());
                out.detections.push(PolarMeasurement {
                    range_m: (m.range_m + r.sigma_range_m * nr).max(0.0),
                    azimuth_rad: wrap_pi_rad(m.azimuth_rad + r.sigma_azimuth_rad * na),
                    range_rate_mps: m.range_rate_mps + r.sigma_range_rate_mps * nv,
                });
                out.detection_sources.push(Some(row.id));
            }
        }
        let n_clutter = self
            .clutter
            .as_ref()
            .map_or(0, |p| p.sample(&mut self.rng) as usize);
        for _ in 0..n_clutter {
            let u: [f64; 3] = [self.rng.random(), self.rng.random(), self.rng.random()];
            out.detections.push(PolarMeasurement {
                range_m: u[0] * r.range_max_m,
                azimuth_rad: (2.0 * u[1] - 1.0) * r.azimuth_half_rad,
                range_rate_mps: (2.0 * u[2] - 1.0) * CLUTTER_RANGE_RATE_MAX_MPS,
            });
            out.detection_sources.push(None);
        }
        let mut order: Vec<usize> = (0..out.detections.len()).collect();
        order.shuffle(&mut self.rng);
        out.detections = order.iter().map(|&i| out.detections[i]).collect();
        out.detection_sources = order.iter().map(|&i| out.detection_sources[i]).collect();
        out
    }
}

/// Every radar of a sensors file scanning a scene, in time order (module docs).
pub struct PolarScans {
    stream: ScanStream,
    samplers: Vec<PolarSampler>,
    /// Each radar's next scan index.
    next_k: Vec<u64>,
    /// Scans of the current grid step not handed out yet.
    ready: std::collections::VecDeque<PolarScan>,
    /// The vehicles present at the current step, in any radar's view or not.
    present: Vec<TruthRow>,
}

/// The grid step (1 ms) of a radar's `k`-th scan.
fn scan_step(r: &PolarRadar, k: u64) -> u64 {
    ((r.phase_s + k as f64 / r.rate_hz) * TRUTH_RATE_HZ).round() as u64
}

impl PolarScans {
    /// The scans of `sensors` over `scene` (its own radar is not used) with `seed`.
    pub fn new(scene: &Scene, sensors: &Sensors, seed: u64) -> Result<Self, SceneError> {
        let mut bb = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for r in &sensors.radars {
            let b = r.bounding_box();
            bb = [
                bb[0].min(b[0]),
                bb[1].max(b[1]),
                bb[2].min(b[2]),
                bb[3].max(b[3]),
            ];
        }
        let mut grid = scene.clone();
        grid.radar.rate_hz = TRUTH_RATE_HZ;
        grid.radar.fov = FieldOfView::Rectangle(Rectangle {
            x_min_m: bb[0] - 1.0,
            x_max_m: bb[1] + 1.0,
            y_min_m: bb[2] - 1.0,
            y_max_m: bb[3] + 1.0,
        });
        grid.radar.clutter_per_scan = 0.0;
        let samplers = sensors
            .radars
            .iter()
            .enumerate()
            .map(|(i, r)| PolarSampler::new(r.clone(), i, seed.wrapping_add(i as u64)))
            .collect();
        Ok(Self {
            stream: ScanStream::new(grid, seed)?,
            samplers,
            next_k: vec![0; sensors.radars.len()],
            ready: Default::default(),
            present: Vec::new(),
        })
    }

    /// The next scan, or `None` after the scene's end.
    pub fn next_scan(&mut self) -> Option<Result<PolarScan, SceneError>> {
        while self.ready.is_empty() {
            let scan = match self.stream.next_scan()? {
                Ok(s) => s,
                Err(e) => return Some(Err(e)),
            };
            self.present = scan.truth;
            for (i, sampler) in self.samplers.iter_mut().enumerate() {
                if scan_step(sampler.radar(), self.next_k[i]) == scan.k {
                    self.next_k[i] += 1;
                    let polar = sampler.scan(scan.t_s, self.present.iter().copied());
                    self.ready.push_back(polar);
                }
            }
            if !self.ready.is_empty() {
                let watched = watched(&self.samplers, &self.present);
                for p in &mut self.ready {
                    p.watched.clone_from(&watched);
                }
            }
        }
        self.ready.pop_front().map(Ok)
    }
}

/// The vehicles of `present` in any radar's view.
fn watched(samplers: &[PolarSampler], present: &[TruthRow]) -> Vec<TruthRow> {
    present
        .iter()
        .filter(|row| {
            samplers
                .iter()
                .any(|s| s.radar().contains(row.state.x_m, row.state.y_m))
        })
        .copied()
        .collect()
}

/// Every radar of a sensors file scanning SUMO traffic ([`crate::fcd`]): each radar at
/// `phase_s + k / rate_hz` from the file's first timestep to its last, the vehicles
/// interpolated between timesteps as the Cartesian import does; scans in time order, radars of
/// one instant in file order.
pub struct PolarFcdScans {
    traffic: FcdTraffic,
    samplers: Vec<PolarSampler>,
    next_k: Vec<u64>,
    cursors: Vec<usize>,
    t_begin_s: f64,
    t_end_s: f64,
}

impl PolarFcdScans {
    /// The scans of `traffic` by `sensors`, within `window` (`(begin, end)` seconds of FCD
    /// time; `None`: the first and the last timestep).
    pub fn new(
        traffic: FcdTraffic,
        sensors: &Sensors,
        seed: u64,
        window: (Option<f64>, Option<f64>),
    ) -> Self {
        let samplers = sensors
            .radars
            .iter()
            .enumerate()
            .map(|(i, r)| PolarSampler::new(r.clone(), i, seed.wrapping_add(i as u64)))
            .collect();
        Self {
            cursors: vec![0; traffic.trajectories.len()],
            next_k: vec![0; sensors.radars.len()],
            t_begin_s: window.0.unwrap_or(traffic.t_first_s),
            t_end_s: window.1.unwrap_or(traffic.t_last_s),
            traffic,
            samplers,
        }
    }

    /// The time of radar `i`'s next scan.
    fn next_t_s(&self, i: usize) -> f64 {
        let r = self.samplers[i].radar();
        self.t_begin_s + r.phase_s + self.next_k[i] as f64 / r.rate_hz
    }
}

impl Iterator for PolarFcdScans {
    type Item = PolarScan;
    fn next(&mut self) -> Option<PolarScan> {
        let i = (0..self.samplers.len()).min_by(|&a, &b| {
            self.next_t_s(a)
                .total_cmp(&self.next_t_s(b))
                .then(a.cmp(&b))
        })?;
        let t_s = self.next_t_s(i);
        if t_s > self.t_end_s + 1e-9 {
            return None;
        }
        self.next_k[i] += 1;
        let present: Vec<TruthRow> = self
            .traffic
            .trajectories
            .iter()
            .zip(&mut self.cursors)
            .filter_map(|(tr, from)| {
                state_at(tr, t_s, from).map(|state| TruthRow { id: tr.id, state })
            })
            .collect();
        let mut scan = self.samplers[i].scan(t_s, present.iter().copied());
        scan.watched = watched(&self.samplers, &present);
        Some(scan)
    }
}

impl Iterator for PolarScans {
    type Item = Result<PolarScan, SceneError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_scan()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const TWO: &str = r#"
[[radar]]
id = "west"
x_m = -60.0
y_m = 0.0
yaw_deg = 0.0
range_max_m = 150.0
azimuth_deg = 45.0
rate_hz = 20.0
sigma_range_m = 0.3
sigma_azimuth_deg = 0.5
sigma_range_rate_mps = 0.1
p_detect = 0.9
clutter_per_scan = 2.0

[[radar]]
id = "east"
x_m = 60.0
y_m = 0.0
yaw_deg = 180.0
range_max_m = 150.0
azimuth_deg = 45.0
rate_hz = 15.0
phase_s = 0.02
sigma_range_m = 0.3
sigma_azimuth_deg = 0.5
sigma_range_rate_mps = 0.1
p_detect = 0.9
"#;

    #[test]
    fn each_radar_scans_at_its_rate_and_phase_and_measures_what_it_sees() {
        let scene = crate::builtin::crossing().expect("built in");
        let sensors = crate::sensors::parse(TWO, Path::new("two.toml")).expect("valid");
        let scans: Vec<PolarScan> = PolarScans::new(&scene, &sensors, 3)
            .expect("scans")
            .take(400)
            .collect::<Result<_, _>>()
            .expect("no error");
        let times = |s: usize| -> Vec<f64> {
            scans
                .iter()
                .filter(|p| p.sensor == s)
                .map(|p| p.t_s)
                .collect()
        };
        let (west, east) = (times(0), times(1));
        assert!((west[1] - west[0] - 0.05).abs() < 1e-9, "{west:?}");
        assert!((east[0] - 0.02).abs() < 1e-9 && (east[1] - east[0] - 0.067).abs() < 2e-3);
        assert!(scans.windows(2).all(|w| w[0].t_s <= w[1].t_s), "time order");
        // Every vehicle detection lies near its vehicle's measurement.
        let mut n = 0;
        for s in &scans {
            let r = &sensors.radars[s.sensor];
            for (d, src) in s.detections.iter().zip(&s.detection_sources) {
                let Some(id) = src else { continue };
                let t = s.truth.iter().find(|t| t.id == *id).expect("in view");
                let (sin, cos) = t.state.psi_rad.sin_cos();
                let v = t.state.v_mps;
                let m = r.measure(t.state.x_m, t.state.y_m, v * cos, v * sin);
                assert!((d.range_m - m.range_m).abs() < 6.0 * r.sigma_range_m);
                assert!(
                    wrap_pi_rad(d.azimuth_rad - m.azimuth_rad).abs() < 6.0 * r.sigma_azimuth_rad
                );
                assert!((d.range_rate_mps - m.range_rate_mps).abs() < 6.0 * r.sigma_range_rate_mps);
                n += 1;
            }
        }
        assert!(n > 100, "{n} vehicle detections");
    }
}

#[cfg(test)]
mod csv_tests {
    use crate::csv_io::{PolarDetectionsReader, ScanWriter};
    use crate::sensors::PolarMeasurement;

    #[test]
    fn polar_scans_read_back_bit_for_bit_with_empty_scans_kept() {
        let m = |r: f64| PolarMeasurement {
            range_m: r,
            azimuth_rad: -0.1 * r,
            range_rate_mps: 1.0 / 3.0,
        };
        let mut w = ScanWriter::polar_detections(Vec::new(), "mem").expect("writer");
        w.write_polar_detections(0.05, "west", &[m(10.0), m(20.5)])
            .unwrap();
        w.write_polar_detections(0.05, "east", &[]).unwrap();
        w.write_polar_detections(0.1, "west", &[m(11.25)]).unwrap();
        let bytes = w.into_inner().unwrap();
        let mut r = PolarDetectionsReader::new(bytes.as_slice(), "mem").expect("header");
        let first = r.next_scan().unwrap().expect("a scan");
        assert_eq!(first.t_s, 0.05);
        assert_eq!(first.rows.len(), 3);
        assert_eq!(first.rows[1].measurement, Some(m(20.5)));
        assert_eq!(
            (first.rows[2].sensor.as_str(), first.rows[2].measurement),
            ("east", None)
        );
        let second = r.next_scan().unwrap().expect("a scan");
        assert_eq!(second.rows[0].measurement, Some(m(11.25)));
        assert!(r.next_scan().unwrap().is_none());
        let bad = "t,sensor,range_m,azimuth_rad,range_rate_mps\n0.1,,1,2,3\n";
        let e = PolarDetectionsReader::new(bad.as_bytes(), "bad.csv")
            .unwrap()
            .next_scan()
            .expect_err("refused");
        assert!(
            e.to_string().starts_with("bad.csv:2: column `sensor`"),
            "{e}"
        );
    }
}
