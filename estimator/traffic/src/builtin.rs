//! The built-in scenes, generated deterministically (no seed to choose):
//!
//! | name | what |
//! |---|---|
//! | `crossing` | a four-way intersection at the origin, field of view `[-100, 100]^2` m; 12 vehicles, three per approach (straight on, left turn, right turn; right-hand traffic, lanes 1.75 m off the centre line), entering at 0-11 s at 10-13.5 m/s; 30 s; radar 20 Hz, sigma 0.3 m, P_D 0.9, 8 clutter per scan |
//! | `highway` | a straight road along X, field of view `x in [0, 1000]`, `y in [-5, 15.5]` m; 60 vehicles on 4 lanes at `y = 0, 3.5, 7, 10.5` m (two eastbound at 25 and 30 m/s, two westbound at 30 and 25 m/s, +-0.5 m/s), 15 per lane spread over 1300 m so that vehicles enter and leave, every fifth changing lane once; 40 s; radar 10 Hz, sigma 0.5 m, P_D 0.95, 20 clutter per scan |
//! | `intersection` | a signalised four-way junction at the origin, field of view `[-150, 150]^2` m: one lane each way, a 46 s two-phase signal with 3 s of amber and all-red, arrivals on every approach until 62 s, queues that stand through the red and start one by one, left and right turns slowed to 3 m/s^2 of lateral acceleration ([`crate::intersection`]); 80 s; radar 10 Hz, sigma 0.5 m, P_D 0.9, 10 clutter per scan |
//! | `stop-and-go` | three eastbound lanes 3.5 m apart, field of view `x in [0, 600]`, `y in [-3, 10]` m: 112 vehicles crossed by two jam waves travelling upstream at 5 m/s (each vehicle brakes to a standstill twice and starts again one pitch behind the one ahead), four lane changes over 4 s ([`crate::stop_and_go`]); 60 s; radar 10 Hz, sigma 0.5 m, P_D 0.9, 10 clutter per scan |
//! | `scale-N` | [`scale_scene`]`(N, 10.0, 0)` for `N` in `100..=10000` |
//!
//! [`builtin_or_file`] is the one way the binaries resolve a `--scene` argument (a built-in name,
//! else a scene file) with an optional `--scene-rate-hz`.
//!
//! Turns in `crossing` use a zero-order-hold steering held for exactly the time of a 90 deg
//! heading change at the vehicle's speed (the model's yaw rate `V cos(beta) tan(delta) / L`),
//! so the vehicles leave on the crossing road.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vehicle::scenario::{InputProfile, Interp};
use vehicle::{Inputs, KinematicBicycle, State};

use crate::fov::{FieldOfView, Rectangle};
use crate::generate::{generate_scene, vehicle_from, GenerateParams, Manoeuvres, LANE_WIDTH_M};
use crate::scene::{Radar, Scene, SceneError, MAX_RATE_HZ, MAX_VEHICLES};

/// Area per vehicle of the scale scenes, m^2 (50 m x 50 m).
pub const SCALE_AREA_PER_VEHICLE_M2: f64 = 2_500.0;
/// Duration of the scale scenes.
pub const SCALE_DURATION_S: f64 = 60.0;

/// The names [`builtin`] knows (`scale-N` stands for the family).
pub const BUILTIN_NAMES: [&str; 5] = [
    "crossing",
    "highway",
    "intersection",
    "stop-and-go",
    "scale-N",
];

/// A built-in scene by name (module docs).
pub fn builtin(name: &str) -> Result<Scene, SceneError> {
    let unknown = || SceneError::UnknownScene {
        name: name.to_string(),
        available: "crossing, highway, intersection, stop-and-go, scale-N (N = 100..10000)".into(),
    };
    match name {
        "crossing" => crossing(),
        "highway" => highway(),
        "intersection" => crate::intersection::intersection(),
        "stop-and-go" => crate::stop_and_go::stop_and_go(),
        _ => {
            let n: usize = name
                .strip_prefix("scale-")
                .and_then(|n| n.parse().ok())
                .ok_or_else(unknown)?;
            if !(100..=10_000).contains(&n) {
                return Err(unknown());
            }
            scale_scene(n, 10.0, 0)
        }
    }
}

/// The scene a command line names: a built-in name ([`builtin`]), else an existing scenes-v1
/// file ([`crate::scene_json::load`]). `rate_hz` replaces the scene's radar rate; a `scale-N`
/// scene (any `N` [`scale_scene`] takes) is then generated at that rate. An unknown name that is
/// no file is [`SceneError::UnknownScene`] (but a missing file whose name looks like a path, with
/// a `/` or ending in `.json`, is the file's [`SceneError::Io`]), a rate outside
/// `(0, MAX_RATE_HZ]` [`SceneError::RateOverride`] (checked first).
pub fn builtin_or_file(arg: &str, rate_hz: Option<f64>) -> Result<Scene, SceneError> {
    if let Some(r) = rate_hz {
        if !(r.is_finite() && r > 0.0 && r <= MAX_RATE_HZ) {
            return Err(SceneError::RateOverride { rate_hz: r });
        }
    }
    let scale_n = arg
        .strip_prefix("scale-")
        .and_then(|n| n.parse::<usize>().ok());
    let mut scene = match (scale_n, rate_hz) {
        (Some(n), Some(r)) => return scale_scene(n, r, 0),
        _ => match builtin(arg) {
            Err(SceneError::UnknownScene { .. }) if names_a_file(arg) => {
                crate::scene_json::load(arg)?
            }
            other => other?,
        },
    };
    if let Some(r) = rate_hz {
        scene.radar.rate_hz = r;
        scene.validate()?;
    }
    Ok(scene)
}

/// An existing path, or a name that can only be meant as one.
fn names_a_file(arg: &str) -> bool {
    std::path::Path::new(arg).exists() || arg.contains('/') || arg.ends_with(".json")
}

/// A scale scene: [`generate_scene`] with `n_vehicles` on a square of
/// `n_vehicles * SCALE_AREA_PER_VEHICLE_M2` (500 m for 100 vehicles, 5 km for 10 000), so that
/// vehicle density and clutter density (the generator's 1e-5 per m^2 per scan: 2.5 clutter per
/// scan at 100 vehicles, 250 at 10 000) are the same at every size; 60 s, sigma 0.5 m, P_D 0.95.
pub fn scale_scene(n_vehicles: usize, rate_hz: f64, seed: u64) -> Result<Scene, SceneError> {
    if n_vehicles == 0 || n_vehicles > MAX_VEHICLES {
        return Err(SceneError::invalid(
            "builtin:scale",
            "vehicles",
            format!("a scale scene needs 1 to {MAX_VEHICLES} vehicles, got {n_vehicles}"),
        ));
    }
    let side_m = (n_vehicles as f64 * SCALE_AREA_PER_VEHICLE_M2).sqrt();
    let mut p = GenerateParams::new(n_vehicles, [side_m, side_m], SCALE_DURATION_S, seed);
    p.rate_hz = rate_hz;
    let mut scene = generate_scene(&p)?;
    scene.name = format!("scale-{n_vehicles}");
    Ok(scene)
}

fn zoh(knots: Vec<[f64; 2]>) -> InputProfile {
    InputProfile {
        interp: Interp::Zoh,
        knots,
    }
}

/// The `crossing` scene (module docs).
pub fn crossing() -> Result<Scene, SceneError> {
    let origin = "builtin:crossing";
    let model = KinematicBicycle::paper();
    let mut vehicles = Vec::new();
    for d in 0..4u32 {
        let psi = f64::from(d) * std::f64::consts::FRAC_PI_2;
        let (s, c) = psi.sin_cos();
        for j in 0..3u32 {
            let id = u64::from(d * 3 + j + 1);
            let v = 10.0 + 0.5 * f64::from(d) + f64::from(j);
            let t_enter_s = 4.0 * f64::from(j) + f64::from(d);
            // Start 95 m before the centre, in the right-hand lane.
            let (x0, y0) = (-95.0, -1.75);
            let init = State::new(c * x0 - s * y0, s * x0 + c * y0, v, psi);
            // Turn radius: left 11.75 m, right 8.25 m, so that the arc, starting 10 m before the
            // centre, ends in the right-hand lane of the crossing road (1.75 m off its centre).
            let (radius_m, sign) = match j {
                0 => (f64::INFINITY, 0.0),
                1 => (11.75, 1.0),
                _ => (8.25, -1.0),
            };
            let delta_deg = if sign == 0.0 {
                zoh(vec![[0.0, 0.0]])
            } else {
                let delta = sign * (model.wheelbase_m / radius_m).atan();
                let yaw_rate = v * model.input_terms(&Inputs::new(delta, 0.0)).yaw_gain_per_m;
                // The rear axle turns about a circle of radius L / tan(delta) = radius_m and the
                // centre of mass is l_r ahead of it, so the arc starts l_r later.
                let offset_m = if sign > 0.0 { 1.75 } else { -1.75 };
                let t_turn = (95.0 - radius_m + offset_m + model.lr_m).max(0.0) / v;
                let dur = std::f64::consts::FRAC_PI_2 / yaw_rate.abs();
                zoh(vec![
                    [0.0, 0.0],
                    [t_turn, delta.to_degrees()],
                    [t_turn + dur, 0.0],
                ])
            };
            let mut sv = vehicle_from(id, t_enter_s, None, init, Manoeuvres::new(v), 30.0, origin);
            sv.scenario.delta_deg = delta_deg;
            sv.scenario.duration_s = 30.0 - t_enter_s;
            vehicles.push(sv);
        }
    }
    let scene = Scene {
        name: "crossing".into(),
        origin: origin.into(),
        description: Some("four-way intersection, 12 vehicles straight/left/right".into()),
        duration_s: 30.0,
        radar: Radar {
            fov: FieldOfView::Rectangle(Rectangle {
                x_min_m: -100.0,
                x_max_m: 100.0,
                y_min_m: -100.0,
                y_max_m: 100.0,
            }),
            rate_hz: 20.0,
            sigma_x_m: 0.3,
            sigma_y_m: 0.3,
            p_detect: 0.9,
            clutter_per_scan: 8.0,
        },
        vehicles,
    };
    scene.validate()?;
    Ok(scene)
}

/// The `highway` scene (module docs).
pub fn highway() -> Result<Scene, SceneError> {
    let origin = "builtin:highway";
    let duration_s = 40.0;
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let lanes: [(f64, f64, f64); 4] = [
        // (y, heading, speed)
        (0.0, 0.0, 25.0),
        (LANE_WIDTH_M, 0.0, 30.0),
        (2.0 * LANE_WIDTH_M, std::f64::consts::PI, 30.0),
        (3.0 * LANE_WIDTH_M, std::f64::consts::PI, 25.0),
    ];
    let mut vehicles = Vec::with_capacity(60);
    for (lane, &(y, psi, v_lane)) in lanes.iter().enumerate() {
        let eastbound = psi == 0.0;
        for j in 0..15usize {
            let id = (lane * 15 + j + 1) as u64;
            let spacing = 1300.0 / 15.0;
            let along = spacing * (j as f64 + 0.5 * rng.random::<f64>());
            let x = if eastbound {
                -300.0 + along
            } else {
                1300.0 - along
            };
            let v = v_lane - 0.5 + rng.random::<f64>();
            let mut m = Manoeuvres::new(v);
            if j % 5 == 2 {
                // To the other lane of the same direction; positive is to the driver's left
                // (+Y eastbound, -Y westbound): lanes 0 and 3 move left, lanes 1 and 2 right.
                let lateral_m = if lane == 0 || lane == 3 {
                    LANE_WIDTH_M
                } else {
                    -LANE_WIDTH_M
                };
                m.lane_change(5.0 + 20.0 * rng.random::<f64>(), 2.0, lateral_m);
            }
            vehicles.push(vehicle_from(
                id,
                0.0,
                None,
                State::new(x, y, v, psi),
                m,
                duration_s,
                origin,
            ));
        }
    }
    let scene = Scene {
        name: "highway".into(),
        origin: origin.into(),
        description: Some("4 lanes 3.5 m apart, 60 vehicles, lane changes".into()),
        duration_s,
        radar: Radar {
            fov: FieldOfView::Rectangle(Rectangle {
                x_min_m: 0.0,
                x_max_m: 1000.0,
                y_min_m: -5.0,
                y_max_m: 15.5,
            }),
            rate_hz: 10.0,
            sigma_x_m: 0.5,
            sigma_y_m: 0.5,
            p_detect: 0.95,
            clutter_per_scan: 20.0,
        },
        vehicles,
    };
    scene.validate()?;
    Ok(scene)
}
