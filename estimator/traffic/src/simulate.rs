//! The streaming scan generator: [`ScanStream`] yields one [`Scan`] per radar period (truth
//! rows of the vehicles inside the field of view, their detections and the clutter, shuffled),
//! holding only the current state of the vehicles present, so its memory does not grow with the
//! scene's duration.
//!
//! Per scan, in this order, from one `ChaCha8Rng` stream seeded with `seed_from_u64(seed)` (the
//! same scene and seed give the same scans on every platform):
//! 1. vehicles whose (grid-rounded) entry has come are started from their `init`; every present
//!    vehicle is advanced to the scan time by the scenario engine on the scene's truth grid
//!    ([`crate::scene`]: RK4, at most 1e-2 s); vehicles whose `t_leave_s` has come are dropped;
//! 2. for each present vehicle inside the field of view, in id order: a truth row, then with
//!    probability `p_detect` a detection `(x + sigma_x n1, y + sigma_y n2)` (one uniform draw,
//!    then two standard normal draws if detected);
//! 3. a Poisson(`clutter_per_scan`) number of clutter detections, each uniform over the field of
//!    view ([`FieldOfView::sample_uniform`](crate::fov::FieldOfView::sample_uniform));
//! 4. the detections are shuffled (Fisher-Yates), with their sources kept alongside.
//!
//! A detection's noisy position may fall just outside the field of view; it is kept (the radar
//! reports what it measured).
//!
//! Steps 2-4 are [`RadarSampler`], which any source of truth can drive (the SUMO import,
//! [`crate::fcd`], does); the same truth rows and seed give the same scans whoever drives it.
//!
//! Cost, measured with `cargo run --release -p traffic --example stream_speed` (scale scene of
//! 10 000 vehicles, 10 Hz, 60 s, 250 clutter per scan, on the project's 2-core VM): 8.6 ms per
//! scan on average, 22 ms at worst, against the 100 ms period (11.6x faster than real time),
//! with the resident memory at 19-26 MB, growing only with the vehicles present.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, StandardNormal};
use vehicle::scenario::TruthStepper;
use vehicle::State;

use crate::scene::{Radar, Scene, SceneError};

/// One radar detection (a measured position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Measured X, m.
    pub x_m: f64,
    /// Measured Y, m.
    pub y_m: f64,
}

/// The true state of one vehicle at a scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// The vehicle's id in the scene.
    pub id: u64,
    /// Position, speed and heading (psi in radians, unwrapped as integrated).
    pub state: State,
}

/// Everything the radar delivers at one instant, plus the truth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scan {
    /// Scan index, `t_s = k / rate_hz`.
    pub k: u64,
    /// Time of the scan, s.
    pub t_s: f64,
    /// True and clutter detections, shuffled.
    pub detections: Vec<Detection>,
    /// `detection_sources[i]`: the vehicle id detection `i` comes from, `None` for clutter (for
    /// evaluation; not part of any CSV format).
    pub detection_sources: Vec<Option<u64>>,
    /// The vehicles present and inside the field of view, in id order.
    pub truth: Vec<TruthRow>,
}

/// A vehicle currently present.
struct Active {
    id: u64,
    /// First grid step at which it is absent (from `t_leave_s`), if any.
    leave_step: Option<u64>,
    stepper: TruthStepper,
    /// Grid index of `state`.
    step: u64,
    state: State,
}

/// The radar's part of each scan (steps 2-4 of the module docs): detections with noise and
/// misses, uniform clutter, the shuffle; one `ChaCha8Rng` stream for all scans.
pub struct RadarSampler {
    radar: Radar,
    rng: ChaCha8Rng,
    clutter: Option<Poisson<f64>>,
}

impl RadarSampler {
    /// A sampler for `radar` (validated here; `origin` names it in errors) with the seed.
    pub fn new(radar: Radar, seed: u64, origin: &str) -> Result<Self, SceneError> {
        crate::scene::validate_radar(&radar, origin)?;
        let lambda = radar.clutter_per_scan;
        let clutter = if lambda > 0.0 {
            Some(Poisson::new(lambda).map_err(|e| {
                SceneError::invalid(origin, "radar.clutter_per_scan", e.to_string())
            })?)
        } else {
            None
        };
        Ok(Self {
            radar,
            rng: ChaCha8Rng::seed_from_u64(seed),
            clutter,
        })
    }

    /// The radar.
    pub fn radar(&self) -> &Radar {
        &self.radar
    }

    /// Scan `k` at `t_s` of the vehicles `present` (in id order; those outside the field of view
    /// are left out of the truth and never detected).
    pub fn scan(&mut self, k: u64, t_s: f64, present: impl IntoIterator<Item = TruthRow>) -> Scan {
        let radar = self.radar;
        let mut scan = Scan {
            k,
            t_s,
            ..Scan::default()
        };
        for row in present {
            let s = row.state;
            if !radar.fov.contains(s.x_m, s.y_m) {
                continue;
            }
            scan.truth.push(row);
            if self.rng.random::<f64>() < radar.p_detect {
                let n1: f64 = StandardNormal.sample(&mut self.rng);
                let n2: f64 = StandardNormal.sample(&mut self.rng);
                scan.detections.push(Detection {
                    x_m: s.x_m + radar.sigma_x_m * n1,
                    y_m: s.y_m + radar.sigma_y_m * n2,
                });
                scan.detection_sources.push(Some(row.id));
            }
        }
        self.add_clutter(&mut scan);
        // Fisher-Yates on an index permutation keeps detections and sources together.
        let mut order: Vec<usize> = (0..scan.detections.len()).collect();
        order.shuffle(&mut self.rng);
        scan.detections = order.iter().map(|&i| scan.detections[i]).collect();
        scan.detection_sources = order.iter().map(|&i| scan.detection_sources[i]).collect();
        scan
    }

    /// Step 3: a Poisson number of clutter detections, uniform over the field of view.
    fn add_clutter(&mut self, scan: &mut Scan) {
        let Some(p) = &self.clutter else {
            return;
        };
        // The mean is bounded by validation; the cap bounds a (vanishingly unlikely) tail.
        let n = p
            .sample(&mut self.rng)
            .min(10.0 * crate::scene::MAX_CLUTTER_PER_SCAN) as usize;
        scan.detections.reserve(n);
        for _ in 0..n {
            let (x_m, y_m) = self.radar.fov.sample_uniform(&mut self.rng);
            scan.detections.push(Detection { x_m, y_m });
            scan.detection_sources.push(None);
        }
    }
}

/// The scans of a scene, one per radar period (module docs).
pub struct ScanStream {
    scene: Scene,
    sampler: RadarSampler,
    dt_s: f64,
    steps_per_scan: u64,
    n_scans: u64,
    k: u64,
    /// Vehicles not yet entered, as (entry step, index), sorted by entry step descending so the
    /// next one to enter is at the end.
    pending: Vec<(u64, usize)>,
    active: Vec<Active>,
}

impl ScanStream {
    /// A stream over a validated scene (it is validated again here) with the noise/clutter seed.
    pub fn new(scene: Scene, seed: u64) -> Result<Self, SceneError> {
        scene.validate()?;
        let dt_s = scene.truth_step_s();
        let mut pending: Vec<(u64, usize)> = scene
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| (scene.entry_step(v), i))
            .collect();
        pending.sort_unstable_by(|a, b| b.cmp(a));
        Ok(Self {
            sampler: RadarSampler::new(scene.radar, seed, &scene.origin)?,
            dt_s,
            steps_per_scan: scene.truth_steps_per_scan(),
            n_scans: scene.n_scans(),
            k: 0,
            pending,
            active: Vec::new(),
            scene,
        })
    }

    /// The scene streamed.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Scans still to come.
    pub fn remaining(&self) -> u64 {
        self.n_scans - self.k
    }

    /// Vehicles currently present (entered and not left), inside the field of view or not.
    pub fn n_present(&self) -> usize {
        self.active.len()
    }

    /// Advances the truth to scan `k` (step 1 of the module docs).
    fn advance_truth(&mut self, k: u64) -> Result<(), SceneError> {
        let step = k * self.steps_per_scan;
        while let Some(&(entry, i)) = self.pending.last() {
            if entry > step {
                break;
            }
            self.pending.pop();
            let v = &self.scene.vehicles[i];
            let mut stepper = TruthStepper::new(&v.scenario, self.dt_s, 1.0).map_err(|e| {
                SceneError::invalid(&self.scene.origin, format!("vehicles[{i}]"), e.to_string())
            })?;
            let first = stepper.next_sample();
            self.active.push(Active {
                id: v.id,
                leave_step: v
                    .t_leave_s
                    .map(|t| (t / self.dt_s - 1e-9).ceil().max(0.0) as u64),
                stepper,
                step: entry,
                state: first.state,
            });
        }
        self.active
            .retain(|a| a.leave_step.is_none_or(|leave| step < leave));
        for a in &mut self.active {
            while a.step < step {
                a.state = a.stepper.next_sample().state;
                a.step += 1;
            }
            if !a.state.is_finite() {
                return Err(SceneError::invalid(
                    &self.scene.origin,
                    format!("vehicle id {}", a.id),
                    format!(
                        "truth is not finite at t = {} s: {:?}",
                        step as f64 * self.dt_s,
                        a.state
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The next scan, or `None` after the last; an error if a vehicle's truth leaves the finite
    /// numbers (a scenario that cannot be integrated).
    pub fn next_scan(&mut self) -> Option<Result<Scan, SceneError>> {
        if self.k >= self.n_scans {
            return None;
        }
        let k = self.k;
        self.k += 1;
        if let Err(e) = self.advance_truth(k) {
            self.k = self.n_scans;
            return Some(Err(e));
        }
        self.active.sort_unstable_by_key(|a| a.id);
        let t_s = self.scene.scan_time_s(k);
        let present = self.active.iter().map(|a| TruthRow {
            id: a.id,
            state: a.state,
        });
        let scan = self.sampler.scan(k, t_s, present);
        Some(Ok(scan))
    }
}

impl Iterator for ScanStream {
    type Item = Result<Scan, SceneError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_scan()
    }
}
