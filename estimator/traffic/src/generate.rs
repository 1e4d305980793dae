//! The seeded scene generator: scenes of any size (up to [`MAX_VEHICLES`]) with random
//! manoeuvres through the scenario engine, vehicles entering and leaving, and pairs of vehicles
//! passing within 3 m of each other. `estimator traffic generate --vehicles N --area-m W,H
//! --duration-s S --seed K --output scene.json` calls [`generate_scene`].
//!
//! Everything is drawn from one `ChaCha8Rng` seeded with `seed_from_u64(seed)`, vehicle by
//! vehicle in id order (ids `1..=N`), so a seed gives the same scene on every platform. For each
//! vehicle:
//!
//! * **Close pass** (vehicle 2 always when `N >= 2`, each later one with probability
//!   `close_pair_fraction`): it is built to pass an earlier, ordinary vehicle A at a lateral
//!   distance drawn in `[0.5, 2.8]` m at a scan time `t_meet` when A is inside the area (A's
//!   position there is integrated by the scenario engine on the scene's truth grid). It drives
//!   straight at constant speed, at a heading 20-340 deg off A's, from 3-8 s before `t_meet` until
//!   1 s after, then manoeuvres like the others. At `t_meet` the two are exactly that distance
//!   apart (to round-off). If no time works (A never inside the area away from its ends), it is
//!   an ordinary vehicle.
//! * **Ordinary**: entry at 0 (probability 0.4) or uniform in `[0, 0.8 duration)`, on the truth
//!   grid; position uniform in the area, heading uniform, speed uniform in `[6, 18]` m/s; with
//!   probability 0.25 it leaves at a uniform time in the second 30-90 % of its remaining time
//!   (otherwise it stays until the end, possibly driving out of the field of view). Its
//!   manoeuvres are consecutive segments of 3-8 s: straight (40 %), a curve at a constant
//!   steering of 0.5-3 deg either way with 0.5 s ramps (25 %), a lane change of 3.5 m either way
//!   (a triangular steering doublet sized for the current speed, 20 %), or an acceleration of
//!   0.3-1.5 m/s^2 either way for 2-5 s, kept so that the speed stays in `[3, 25]` m/s (15 %).
//!
//! The radar sees the rectangle `[0, W] x [0, H]` at `rate_hz` with `sigma_m` on both axes,
//! `p_detect`, and `clutter_density_per_m2 * W * H` clutter per scan.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vehicle::scenario::{InputProfile, Interp, Scenario, TruthModel, TruthStepper};
use vehicle::{KinematicBicycle, State};

use crate::fov::FieldOfView;
use crate::scene::{
    truth_steps_per_scan, Radar, Scene, SceneError, SceneVehicle, MAX_DURATION_S, MAX_VEHICLES,
};

/// Clutter density of generated and scale scenes, per square metre per scan.
pub const DEFAULT_CLUTTER_DENSITY_PER_M2: f64 = 1e-5;
/// Largest side of a generated area, m.
pub const MAX_AREA_SIDE_M: f64 = 1e6;
/// Lane width used by lane changes, m.
pub const LANE_WIDTH_M: f64 = 3.5;

/// What to generate (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerateParams {
    /// Vehicles to generate.
    pub n_vehicles: usize,
    /// Width and height of the area (and of the radar's rectangle), m.
    pub area_m: [f64; 2],
    /// Duration of the scene, s.
    pub duration_s: f64,
    /// Seed of the generator.
    pub seed: u64,
    /// Scans per second.
    pub rate_hz: f64,
    /// Per-axis noise sigma.
    pub sigma_m: f64,
    /// Probability that a vehicle inside the field of view is detected in a scan.
    pub p_detect: f64,
    /// Clutter detections per scan per m^2 of the area.
    pub clutter_density_per_m2: f64,
    /// Probability that a vehicle (after the second) is built as a close pass.
    pub close_pair_fraction: f64,
}

impl GenerateParams {
    /// The CLI's parameters with the defaults: 10 Hz, sigma 0.5 m, P_D 0.95,
    /// [`DEFAULT_CLUTTER_DENSITY_PER_M2`], close-pair fraction 0.1.
    pub fn new(n_vehicles: usize, area_m: [f64; 2], duration_s: f64, seed: u64) -> Self {
        Self {
            n_vehicles,
            area_m,
            duration_s,
            seed,
            rate_hz: 10.0,
            sigma_m: 0.5,
            p_detect: 0.95,
            clutter_density_per_m2: DEFAULT_CLUTTER_DENSITY_PER_M2,
            close_pair_fraction: 0.1,
        }
    }
}

/// A generated scene (module docs); the result is validated.
pub fn generate_scene(p: &GenerateParams) -> Result<Scene, SceneError> {
    let origin = format!(
        "generated:n={},area={}x{},duration={},seed={}",
        p.n_vehicles, p.area_m[0], p.area_m[1], p.duration_s, p.seed
    );
    let bad = |field: &str, message: String| Err(SceneError::invalid(&origin, field, message));
    if p.n_vehicles > MAX_VEHICLES {
        return bad(
            "vehicles",
            format!(
                "{} vehicles, more than the limit of {MAX_VEHICLES}",
                p.n_vehicles
            ),
        );
    }
    for (i, side) in p.area_m.into_iter().enumerate() {
        if !(side.is_finite() && side > 0.0 && side <= MAX_AREA_SIDE_M) {
            return bad(
                &format!("area_m[{i}]"),
                format!("must be finite, > 0 and at most {MAX_AREA_SIDE_M} m, got {side}"),
            );
        }
    }
    if !(p.duration_s.is_finite() && p.duration_s > 0.0 && p.duration_s <= MAX_DURATION_S) {
        return bad(
            "duration_s",
            format!(
                "must be finite, > 0 and at most {MAX_DURATION_S} s, got {}",
                p.duration_s
            ),
        );
    }
    if !(p.rate_hz.is_finite() && p.rate_hz > 0.0) {
        return bad("radar.rate_hz", format!("must be > 0, got {}", p.rate_hz));
    }
    if !(p.clutter_density_per_m2.is_finite() && p.clutter_density_per_m2 >= 0.0) {
        return bad(
            "clutter_density_per_m2",
            format!("must be finite and >= 0, got {}", p.clutter_density_per_m2),
        );
    }
    let radar = Radar {
        fov: FieldOfView::rectangle_from_origin(p.area_m[0], p.area_m[1]),
        rate_hz: p.rate_hz,
        sigma_x_m: p.sigma_m,
        sigma_y_m: p.sigma_m,
        p_detect: p.p_detect,
        clutter_per_scan: p.clutter_density_per_m2 * p.area_m[0] * p.area_m[1],
    };
    let steps_per_scan = truth_steps_per_scan(p.rate_hz);
    let dt_s = 1.0 / p.rate_hz / steps_per_scan as f64;
    let g = Gen {
        dt_s,
        steps_per_scan,
        duration_s: p.duration_s,
        area_m: p.area_m,
        origin: origin.clone(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let mut vehicles: Vec<SceneVehicle> = Vec::with_capacity(p.n_vehicles);
    // Indices of ordinary vehicles (close-pass partners are chosen among them).
    let mut ordinary: Vec<usize> = Vec::new();
    for i in 0..p.n_vehicles {
        let id = i as u64 + 1;
        let want_pair =
            !ordinary.is_empty() && (i == 1 || rng.random::<f64>() < p.close_pair_fraction);
        let paired = if want_pair {
            let a = ordinary[rng.random_range(0..ordinary.len())];
            g.close_pass(id, &vehicles[a], &mut rng)?
        } else {
            None
        };
        match paired {
            Some(v) => vehicles.push(v),
            None => {
                ordinary.push(vehicles.len());
                vehicles.push(g.ordinary(id, &mut rng));
            }
        }
    }
    let scene = Scene {
        name: format!("generated-n{}-seed{}", p.n_vehicles, p.seed),
        origin,
        description: Some(format!(
            "generated: {} vehicles, {} x {} m, {} s, seed {}",
            p.n_vehicles, p.area_m[0], p.area_m[1], p.duration_s, p.seed
        )),
        duration_s: p.duration_s,
        radar,
        vehicles,
    };
    scene.validate()?;
    Ok(scene)
}

/// The generator's fixed context.
struct Gen {
    dt_s: f64,
    steps_per_scan: u64,
    duration_s: f64,
    area_m: [f64; 2],
    origin: String,
}

impl Gen {
    /// `t` rounded down to the truth grid.
    fn on_grid(&self, t_s: f64) -> f64 {
        (t_s / self.dt_s).floor() * self.dt_s
    }

    fn ordinary(&self, id: u64, rng: &mut ChaCha8Rng) -> SceneVehicle {
        let t_enter_s = if rng.random::<f64>() < 0.4 {
            0.0
        } else {
            self.on_grid(rng.random::<f64>() * 0.8 * self.duration_s)
        };
        let remaining_s = self.duration_s - t_enter_s;
        let t_leave_s = (rng.random::<f64>() < 0.25)
            .then(|| t_enter_s + remaining_s * (0.3 + 0.6 * rng.random::<f64>()));
        let init = State::new(
            self.area_m[0] * rng.random::<f64>(),
            self.area_m[1] * rng.random::<f64>(),
            6.0 + 12.0 * rng.random::<f64>(),
            rng.random::<f64>() * std::f64::consts::TAU,
        );
        let life_s = t_leave_s.unwrap_or(self.duration_s) - t_enter_s;
        let mut m = Manoeuvres::new(init.v_mps);
        m.random_until(0.0, life_s, rng);
        vehicle_from(id, t_enter_s, t_leave_s, init, m, life_s, &self.origin)
    }

    /// A vehicle passing `a` within 3 m (module docs), or `None` if no meeting time works.
    fn close_pass(
        &self,
        id: u64,
        a: &SceneVehicle,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<SceneVehicle>, SceneError> {
        let scan_s = self.dt_s * self.steps_per_scan as f64;
        let a_end_s = a.t_leave_s.unwrap_or(self.duration_s).min(self.duration_s);
        let (lo, hi) = ((a.t_enter_s + 1.0).max(2.0), a_end_s - 1.0);
        if hi <= lo {
            return Ok(None);
        }
        for _ in 0..4 {
            let t_meet_s = ((lo + (hi - lo) * rng.random::<f64>()) / scan_s).floor() * scan_s;
            if t_meet_s < lo - scan_s {
                continue;
            }
            let steps = ((t_meet_s - a.t_enter_s) / self.dt_s).round() as u64;
            let at = state_after(&a.scenario, self.dt_s, steps)
                .map_err(|m| SceneError::invalid(&self.origin, format!("vehicle {}", a.id), m))?;
            if !(at.x_m > 0.0 && at.x_m < self.area_m[0] && at.y_m > 0.0 && at.y_m < self.area_m[1])
            {
                continue;
            }
            let v_mps = 6.0 + 12.0 * rng.random::<f64>();
            let psi_rad = at.psi_rad + (20.0 + 320.0 * rng.random::<f64>()).to_radians();
            let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
            let miss_m = side * (0.5 + 2.3 * rng.random::<f64>());
            let lead_s = 3.0 + 5.0 * rng.random::<f64>();
            let t_enter_s = self.on_grid((t_meet_s - lead_s).max(0.0));
            let tau_s = t_meet_s - t_enter_s;
            let (s, c) = psi_rad.sin_cos();
            // At t_meet: A's position plus `miss_m` across B's direction of travel.
            let (mx, my) = (at.x_m - s * miss_m, at.y_m + c * miss_m);
            let init = State::new(
                mx - v_mps * tau_s * c,
                my - v_mps * tau_s * s,
                v_mps,
                psi_rad,
            );
            let life_s = self.duration_s - t_enter_s;
            let mut m = Manoeuvres::new(v_mps);
            m.random_until(tau_s + 1.0, life_s, rng);
            return Ok(Some(vehicle_from(
                id,
                t_enter_s,
                None,
                init,
                m,
                life_s,
                &self.origin,
            )));
        }
        Ok(None)
    }
}

/// The state of `scenario` after `steps` truth steps of `dt_s`.
pub(crate) fn state_after(scenario: &Scenario, dt_s: f64, steps: u64) -> Result<State, String> {
    let mut st = TruthStepper::new(scenario, dt_s, 1.0).map_err(|e| e.to_string())?;
    let mut s = st.next_sample().state;
    for _ in 0..steps {
        s = st.next_sample().state;
    }
    Ok(s)
}

pub(crate) fn vehicle_from(
    id: u64,
    t_enter_s: f64,
    t_leave_s: Option<f64>,
    init: State,
    m: Manoeuvres,
    life_s: f64,
    origin: &str,
) -> SceneVehicle {
    SceneVehicle {
        id,
        t_enter_s,
        t_leave_s,
        scenario: Scenario {
            name: format!("vehicle {id}"),
            origin: origin.to_string(),
            description: None,
            duration_s: life_s.max(1e-3),
            model: TruthModel::Kinematic,
            vehicle: KinematicBicycle::paper(),
            init,
            accel_mps2: m.accel_profile(),
            delta_deg: m.delta_profile(),
            dropouts: Vec::new(),
        },
    }
}

/// Builds a vehicle's input profiles segment by segment (in the vehicle's time), tracking its
/// speed so that lane changes are sized for it and accelerations keep it in `[3, 25]` m/s.
#[derive(Debug, Clone)]
pub(crate) struct Manoeuvres {
    /// Steering knots `[t_s, deg]`, linear interpolation.
    delta: Vec<[f64; 2]>,
    /// Acceleration knots `[t_s, m/s^2]`, zero-order hold.
    accel: Vec<[f64; 2]>,
    v_mps: f64,
}

impl Manoeuvres {
    pub(crate) fn new(v0_mps: f64) -> Self {
        Self {
            delta: vec![[0.0, 0.0]],
            accel: vec![[0.0, 0.0]],
            v_mps: v0_mps,
        }
    }

    fn push_delta(&mut self, t_s: f64, deg: f64) {
        if self.delta.last().is_none_or(|k| t_s > k[0]) {
            self.delta.push([t_s, deg]);
        }
    }

    fn push_accel(&mut self, t_s: f64, a: f64) {
        if self.accel.last().is_none_or(|k| t_s > k[0]) {
            self.accel.push([t_s, a]);
        }
    }

    /// A lane change of `lateral_m` (positive: to the left) starting at `t0_s`, taking `2 T`:
    /// a triangular steering doublet of peak `d = 2 L y / (v^2 T^2)` (small-angle kinematic
    /// bicycle: heading `v/L * int(delta)`, lateral `v * int(psi)`).
    pub(crate) fn lane_change(&mut self, t0_s: f64, half_s: f64, lateral_m: f64) {
        let v = self.v_mps.max(1.0);
        let l = KinematicBicycle::paper().wheelbase_m;
        let d_deg = (2.0 * l * lateral_m / (v * v * half_s * half_s)).to_degrees();
        self.push_delta(t0_s, 0.0);
        self.push_delta(t0_s + 0.5 * half_s, d_deg);
        self.push_delta(t0_s + half_s, 0.0);
        self.push_delta(t0_s + 1.5 * half_s, -d_deg);
        self.push_delta(t0_s + 2.0 * half_s, 0.0);
    }

    /// Constant steering `deg` on `[t0_s, t1_s]` with ramps of `ramp_s`.
    pub(crate) fn curve(&mut self, t0_s: f64, t1_s: f64, deg: f64, ramp_s: f64) {
        self.push_delta(t0_s, 0.0);
        self.push_delta(t0_s + ramp_s, deg);
        self.push_delta(t1_s - ramp_s, deg);
        self.push_delta(t1_s, 0.0);
    }

    /// Acceleration `a` on `[t0_s, t1_s)`, 0 after.
    pub(crate) fn accelerate(&mut self, t0_s: f64, t1_s: f64, a_mps2: f64) {
        self.push_accel(t0_s, a_mps2);
        self.push_accel(t1_s, 0.0);
        self.v_mps += a_mps2 * (t1_s - t0_s);
    }

    /// Random segments (module docs) from `t0_s` until `t_end_s`.
    fn random_until(&mut self, t0_s: f64, t_end_s: f64, rng: &mut ChaCha8Rng) {
        let mut t = t0_s;
        while t < t_end_s {
            let len = 3.0 + 5.0 * rng.random::<f64>();
            let kind = rng.random::<f64>();
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            if kind < 0.40 {
                // straight
            } else if kind < 0.65 {
                let deg = sign * (0.5 + 2.5 * rng.random::<f64>());
                self.curve(t, t + len, deg, 0.5);
            } else if kind < 0.85 {
                let half = (0.25 * len).clamp(1.0, 2.5);
                self.lane_change(t, half, sign * LANE_WIDTH_M);
            } else {
                let dur = (2.0 + 3.0 * rng.random::<f64>()).min(len);
                let a = sign * (0.3 + 1.2 * rng.random::<f64>());
                let fits = |a: f64| (3.0..=25.0).contains(&(self.v_mps + a * dur));
                if let Some(a) = [a, -a].into_iter().find(|&a| fits(a)) {
                    self.accelerate(t, t + dur, a);
                }
            }
            t += len + 0.1;
        }
    }

    pub(crate) fn delta_profile(&self) -> InputProfile {
        InputProfile {
            interp: Interp::Linear,
            knots: self.delta.clone(),
        }
    }

    pub(crate) fn accel_profile(&self) -> InputProfile {
        InputProfile {
            interp: Interp::Zoh,
            knots: self.accel.clone(),
        }
    }
}
