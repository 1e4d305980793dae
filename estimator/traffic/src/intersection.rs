//! The `intersection` built-in scene: a signalised four-way intersection with queues.
//!
//! * **Roads**: two crossing roads through the origin, one lane each way, right-hand traffic,
//!   lanes [`LANE_OFFSET_M`] off the centre line. Approach `a` (0..4) drives at heading
//!   `a * 90 deg` (0: eastbound from the west, 1: northbound from the south, ...) and enters
//!   [`SPAWN_TO_CENTRE_M`] before the centre. The stop line is [`STOP_LINE_TO_CENTRE_M`] before
//!   the centre; the first vehicle of a queue stands with its centre of mass
//!   [`FRONT_TO_COM_M`] behind it.
//! * **Signal**: two phases, north-south green on `[0, 20)` s, then 3 s of amber and all-red,
//!   east-west green on `[23, 43)` s, 3 s of amber and all-red; cycle [`CYCLE_S`] = 46 s.
//! * **Arrivals**: per approach one cruise speed in `[10, 14]` m/s, a first arrival in `[0, 4)` s
//!   and headways in `[3.5, 9]` s until [`LAST_ARRIVAL_S`]; per driver a comfortable braking in
//!   `[2, 3.5]` m/s^2, a start-up acceleration in `[1.5, 2.5]` m/s^2, a start-up delay in
//!   `[1.5, 2]` s and a queue pitch (bumper to bumper length plus gap, centre to centre) in
//!   `[6.5, 7.5]` m.
//! * **Plans** (`plan`, closed form, checked before use): a driver who reaches the stop
//!   line during green without closing to less than [`MIN_GAP_M`] on the vehicle ahead just drives
//!   through. Otherwise it brakes to a standstill behind the vehicle ahead (one pitch behind where
//!   that one stood) and starts its start-up delay after it, or, with nobody queued ahead, brakes
//!   to a standstill at the stop line and starts its start-up delay after the green begins; the
//!   first of these plans that crosses the line during green and keeps the gap is taken. The
//!   braking ends exactly when the speed reaches 0, the vehicle stands still and then accelerates
//!   back to its cruise speed. If no plan works the arrival is postponed by 1 s (at most 20 times).
//! * **Turns**: a driver is drawn at its arrival to turn left (25 %) or right (25 %) with the
//!   construction of `crossing` (a zero-order-hold steering held for a 90 deg heading change,
//!   left radius 11.75 m, right 8.25 m), placed by distance along its plan, so that it works at
//!   any speed profile; the steering is then solved so that the heading change over the
//!   grid-rounded interval is exactly 90 deg. A turner's plan slows it (at its braking) to the
//!   speed that keeps the lateral acceleration at [`TURN_LATERAL_ACCEL_MPS2`] before the arc and
//!   takes it back to its cruise speed after the arc; after a stop it goes up to its cruise speed
//!   and slows again if that fits before the arc, else only up to the turn speed. A turn is only
//!   kept if its track stays clear of every other vehicle's (centres less than 5.5 m apart at a
//!   heading within 45 deg, 5 m across, 3 m opposite); otherwise the vehicle goes straight on with the same
//!   speeds (it slows at the junction without turning).
//! * **Radar**: field of view `[-150, 150]^2` m, 10 Hz, sigma 0.5 m, P_D 0.9, 10 clutter per scan;
//!   80 s.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vehicle::scenario::{InputProfile, Interp, TruthStepper};
use vehicle::{Inputs, KinematicBicycle, State};

use crate::fov::{FieldOfView, Rectangle};
use crate::generate::{vehicle_from, Manoeuvres};
use crate::plan::{
    pulse_grid_ceil, pulse_grid_floor, speed_pulse, stop_pulse, truth_grid_ceil, whole_steps, Plan,
    Pulse,
};
use crate::scene::{entry_step, truth_steps_per_scan, Radar, Scene, SceneError, SceneVehicle};

/// Scene length.
pub const INTERSECTION_DURATION_S: f64 = 80.0;
/// Green time of each phase.
pub const GREEN_S: f64 = 20.0;
/// Amber plus all-red after each green.
pub const CLEARANCE_S: f64 = 3.0;
/// Signal cycle: two phases of green and clearance.
pub const CYCLE_S: f64 = 2.0 * (GREEN_S + CLEARANCE_S);
/// Distance from a vehicle's entry to the centre of the intersection, along its approach.
pub const SPAWN_TO_CENTRE_M: f64 = 145.0;
/// Lane centre to road centre line.
pub const LANE_OFFSET_M: f64 = 1.75;
/// Stop line to the centre of the intersection.
pub const STOP_LINE_TO_CENTRE_M: f64 = 12.0;
/// Stop line to the centre of mass of the first vehicle standing at it.
pub const FRONT_TO_COM_M: f64 = 2.5;
/// Smallest planned distance (centre to centre) to the vehicle ahead in the same lane.
pub const MIN_GAP_M: f64 = 6.0;
/// Latest arrival.
pub const LAST_ARRIVAL_S: f64 = 62.0;
/// Lateral acceleration at which the turns are driven (their speed: about 5.9 m/s left, 4.9 m/s
/// right).
pub const TURN_LATERAL_ACCEL_MPS2: f64 = 3.0;
const RATE_HZ: f64 = 10.0;
/// The draws' seed: most seeds keep only a few left turns (they cross the opposing flow); this
/// one keeps four of the vehicles entering before 50 s turning left and eight turning right.
const SEED: u64 = 40;

/// The approach's signal phase: odd approaches (north-south) are green first.
fn green_offset_s(approach: usize) -> f64 {
    if approach % 2 == 1 {
        0.0
    } else {
        GREEN_S + CLEARANCE_S
    }
}

/// The green window `[start, end)` of `approach` that contains `t_s`, else the next one.
pub fn green_window(approach: usize, t_s: f64) -> (f64, f64) {
    let off_s = green_offset_s(approach);
    let g0_s = off_s + ((t_s - off_s) / CYCLE_S).floor() * CYCLE_S;
    if t_s < g0_s + GREEN_S {
        (g0_s, g0_s + GREEN_S)
    } else {
        (g0_s + CYCLE_S, g0_s + CYCLE_S + GREEN_S)
    }
}

fn is_green(approach: usize, t_s: f64) -> bool {
    let (g0_s, g1_s) = green_window(approach, t_s);
    (g0_s..g1_s).contains(&t_s)
}

/// Where along its approach the first vehicle of a queue stands.
fn s_first_stop_m() -> f64 {
    SPAWN_TO_CENTRE_M - STOP_LINE_TO_CENTRE_M - FRONT_TO_COM_M
}

/// A driver's arrival and habits (module docs).
#[derive(Debug, Clone, Copy)]
struct Driver {
    approach: usize,
    t_arrive_s: f64,
    v_mps: f64,
    brake_mps2: f64,
    accel_mps2: f64,
    startup_s: f64,
    pitch_m: f64,
    /// Which way it leaves (`None`: straight on).
    turn: Option<Turn>,
}

/// Where and until when a planned vehicle stands.
#[derive(Debug, Clone, Copy)]
struct Stand {
    s_m: f64,
    t_go_s: f64,
}

#[derive(Debug, Clone)]
struct Planned {
    driver: Driver,
    plan: Plan,
    stand: Option<Stand>,
}

/// Brake to a standstill at (at most) `s_target_m`, go at `go_at(t_stopped_s)` up to
/// `v_go_mps`, with the turn's speeds ([`with_turn_speeds`]); `None` if the braking would have
/// to start before the entry or the turn's slowing does not fit.
fn stop_plan(
    d: &Driver,
    s_target_m: f64,
    go_at: impl Fn(f64) -> f64,
    v_go_mps: f64,
    dt_s: f64,
) -> Option<Planned> {
    let brake_dist_m = 0.5 * d.v_mps * whole_steps(d.v_mps / d.brake_mps2, dt_s);
    let s_brake_m = s_target_m - brake_dist_m;
    let t_brake_s = pulse_grid_floor(d.t_arrive_s + s_brake_m / d.v_mps, dt_s);
    if s_brake_m < 0.0 || t_brake_s < d.t_arrive_s {
        return None;
    }
    let (stop, dist_m) = stop_pulse(t_brake_s, d.v_mps, d.brake_mps2, dt_s);
    let t_go_s = pulse_grid_ceil(go_at(stop.t1_s).max(stop.t1_s), dt_s);
    let mut plan = Plan::cruise(d.t_arrive_s, 0.0, d.v_mps);
    plan.push(stop);
    plan.push(speed_pulse(t_go_s, 0.0, v_go_mps, d.accel_mps2, dt_s));
    Some(Planned {
        driver: *d,
        plan: with_turn_speeds(plan, d, dt_s)?,
        stand: Some(Stand {
            s_m: d.v_mps * (t_brake_s - d.t_arrive_s) + dist_m,
            t_go_s,
        }),
    })
}

/// The plan crosses the stop line during green and stays [`MIN_GAP_M`] behind the leader.
fn acceptable(p: &Planned, leader: Option<&Planned>) -> bool {
    let d = &p.driver;
    let t_hi_s = d.t_arrive_s + 600.0;
    let crosses = p
        .plan
        .time_at_s(s_first_stop_m() + 0.5, d.t_arrive_s, t_hi_s)
        .is_some_and(|t_s| is_green(d.approach, t_s));
    let keeps_gap = leader.is_none_or(|l| {
        let n = ((INTERSECTION_DURATION_S - d.t_arrive_s) / 0.05).ceil() as usize;
        (0..=n).all(|k| {
            let t_s = d.t_arrive_s + 0.05 * k as f64;
            l.plan.s_m(t_s) - p.plan.s_m(t_s) >= MIN_GAP_M
        })
    });
    crosses && keeps_gap
}

/// The first acceptable plan (module docs), if any. A turner tries each plan going back up to
/// its cruise speed after a stop, then going only up to its turn speed.
fn plan_driver(d: &Driver, leader: Option<&Planned>, dt_s: f64) -> Option<Planned> {
    let free = Plan::cruise(d.t_arrive_s, 0.0, d.v_mps);
    let free = with_turn_speeds(free, d, dt_s).map(|plan| Planned {
        driver: *d,
        plan,
        stand: None,
    });
    if let Some(p) = free.filter(|p| acceptable(p, leader)) {
        return Some(p);
    }
    let v_gos: &[f64] = match d.turn {
        Some(t) => &[d.v_mps, turn_geometry(t).v_mps],
        None => &[d.v_mps],
    };
    for &v_go in v_gos {
        if let Some(ahead) = leader.and_then(|l| l.stand) {
            let go_at = |t_stopped_s: f64| (ahead.t_go_s + d.startup_s).max(t_stopped_s + 1.0);
            let p = stop_plan(d, ahead.s_m - d.pitch_m, go_at, v_go, dt_s);
            if let Some(p) = p.filter(|p| acceptable(p, leader)) {
                return Some(p);
            }
        }
        let go_at = |t_stopped_s: f64| {
            let (g0_s, _) = green_window(d.approach, t_stopped_s);
            (g0_s + d.startup_s).max(t_stopped_s + 1.0)
        };
        let p = stop_plan(d, s_first_stop_m(), go_at, v_go, dt_s);
        if let Some(p) = p.filter(|p| acceptable(p, leader)) {
            return Some(p);
        }
    }
    None
}

/// The vehicles of one approach, in arrival order (module docs).
fn plan_approach(approach: usize, rng: &mut ChaCha8Rng, dt_s: f64) -> Vec<Planned> {
    let v_mps = 10.0 + 4.0 * rng.random::<f64>();
    let mut t_s = 4.0 * rng.random::<f64>();
    let mut out: Vec<Planned> = Vec::new();
    while t_s <= LAST_ARRIVAL_S {
        let mut d = Driver {
            approach,
            t_arrive_s: 0.0,
            v_mps,
            brake_mps2: 2.0 + 1.5 * rng.random::<f64>(),
            accel_mps2: 1.5 + rng.random::<f64>(),
            startup_s: 1.5 + 0.5 * rng.random::<f64>(),
            pitch_m: 6.5 + rng.random::<f64>(),
            turn: match rng.random::<f64>() {
                r if r < 0.25 => Some(Turn::Left),
                r if r < 0.5 => Some(Turn::Right),
                _ => None,
            },
        };
        let planned = (0..=20).find_map(|k| {
            d.t_arrive_s = truth_grid_ceil(t_s + f64::from(k), dt_s);
            if d.t_arrive_s > LAST_ARRIVAL_S {
                return None;
            }
            plan_driver(&d, out.last(), dt_s)
        });
        let Some(p) = planned else { break };
        t_s = p.driver.t_arrive_s + 3.5 + 5.5 * rng.random::<f64>();
        out.push(p);
    }
    out
}

/// Which way a vehicle leaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Turn {
    Left,
    Right,
}

/// Where a turn starts along its approach, the length of its arc, its steering sign and the
/// speed it is driven at.
#[derive(Debug, Clone, Copy)]
struct TurnGeometry {
    s_start_m: f64,
    arc_m: f64,
    sign: f64,
    v_mps: f64,
}

/// The geometry of a turn (module docs): the rear axle circles at the radius, the centre of mass
/// is `l_r` ahead of it (as in `crossing`); the speed keeps the lateral acceleration at
/// [`TURN_LATERAL_ACCEL_MPS2`].
fn turn_geometry(turn: Turn) -> TurnGeometry {
    let model = KinematicBicycle::paper();
    let (radius_m, sign, offset_m) = match turn {
        Turn::Left => (11.75, 1.0, LANE_OFFSET_M),
        Turn::Right => (8.25, -1.0, -LANE_OFFSET_M),
    };
    let delta_nominal = (model.wheelbase_m / radius_m).atan();
    let gain_per_m = model
        .input_terms(&Inputs::new(delta_nominal, 0.0))
        .yaw_gain_per_m;
    TurnGeometry {
        s_start_m: SPAWN_TO_CENTRE_M - radius_m + offset_m + model.lr_m,
        arc_m: std::f64::consts::FRAC_PI_2 / gain_per_m,
        sign,
        v_mps: (TURN_LATERAL_ACCEL_MPS2 / gain_per_m).sqrt(),
    }
}

/// A plan that ends at a constant speed with a turner's speeds added: slowing at the driver's
/// braking to the turn's speed so as to reach it at the turn, and back up to the cruise speed
/// at the driver's acceleration after the arc. `None` if the slowing would have to start before
/// the plan's last pulse ends. A plan without a turn is returned as it is.
fn with_turn_speeds(mut plan: Plan, d: &Driver, dt_s: f64) -> Option<Plan> {
    let Some(turn) = d.turn else {
        return Some(plan);
    };
    let g = turn_geometry(turn);
    let t_hi_s = d.t_arrive_s + 600.0;
    let t_end_s = plan.last_pulse_end_s();
    let v_end_mps = plan.v_mps(t_end_s);
    if v_end_mps > g.v_mps + 1e-6 {
        let slow = speed_pulse(0.0, v_end_mps, g.v_mps, d.brake_mps2, dt_s);
        let dur_s = slow.t1_s - slow.t0_s;
        let dist_m = 0.5 * (v_end_mps + g.v_mps) * dur_s;
        if plan.s_m(t_end_s) > g.s_start_m - dist_m {
            return None;
        }
        let t_at_s = plan.time_at_s(g.s_start_m - dist_m, t_end_s, t_hi_s)?;
        let t0_s = pulse_grid_floor(t_at_s, dt_s);
        if t0_s < t_end_s - 1e-9 {
            return None;
        }
        plan.push(Pulse {
            t0_s,
            t1_s: t0_s + dur_s,
            a_mps2: slow.a_mps2,
        });
    }
    let t_lo_s = plan.last_pulse_end_s();
    let t_out_s = plan.time_at_s(g.s_start_m + g.arc_m, t_lo_s, t_hi_s)?;
    let t_out_s = pulse_grid_ceil(t_out_s, dt_s).max(t_lo_s);
    plan.push(speed_pulse(t_out_s, g.v_mps, d.v_mps, d.accel_mps2, dt_s));
    Some(plan)
}

/// The steering of a turn placed by distance along the plan (module docs), in the vehicle's time.
fn turn_steering(p: &Planned, turn: Turn, dt_s: f64) -> Option<InputProfile> {
    let model = KinematicBicycle::paper();
    let geo = turn_geometry(turn);
    let t_a = p.driver.t_arrive_s;
    let t_hi_s = t_a + 600.0;
    let t1_s = pulse_grid_floor(p.plan.time_at_s(geo.s_start_m, t_a, t_hi_s)?, dt_s);
    let t2_s = pulse_grid_floor(
        p.plan.time_at_s(geo.s_start_m + geo.arc_m, t_a, t_hi_s)?,
        dt_s,
    );
    let ds_m = p.plan.s_m(t2_s) - p.plan.s_m(t1_s);
    // Yaw gain g = cos(beta) tan(delta) / L with tan(beta) = l_r tan(delta) / L, solved for
    // tan(delta) so that g * ds = 90 deg exactly.
    let g = std::f64::consts::FRAC_PI_2 / ds_m;
    let (l, lr) = (model.wheelbase_m, model.lr_m);
    if !(t2_s > t1_s && g * lr < 0.5) {
        return None;
    }
    let tan_delta = g * l / (1.0 - g * g * lr * lr).sqrt();
    Some(InputProfile {
        interp: Interp::Zoh,
        knots: vec![
            [0.0, 0.0],
            [t1_s - t_a, geo.sign * tan_delta.atan().to_degrees()],
            [t2_s - t_a, 0.0],
        ],
    })
}

/// A planned vehicle going straight.
fn scene_vehicle(id: u64, p: &Planned, origin: &str) -> SceneVehicle {
    let d = &p.driver;
    let psi_rad = d.approach as f64 * std::f64::consts::FRAC_PI_2;
    let (s, c) = psi_rad.sin_cos();
    let (x0, y0) = (-SPAWN_TO_CENTRE_M, -LANE_OFFSET_M);
    let init = State::new(c * x0 - s * y0, s * x0 + c * y0, d.v_mps, psi_rad);
    let life_s = INTERSECTION_DURATION_S - d.t_arrive_s;
    let mut sv = vehicle_from(
        id,
        d.t_arrive_s,
        None,
        init,
        Manoeuvres::new(d.v_mps),
        life_s,
        origin,
    );
    sv.scenario.accel_mps2 = InputProfile {
        interp: Interp::Zoh,
        knots: p.plan.accel_knots(d.t_arrive_s),
    };
    sv
}

/// A vehicle's `(x, y, psi)` at every scan (`None` before it enters).
type Track = Vec<Option<[f64; 3]>>;

fn track(v: &SceneVehicle, dt_s: f64, steps_per_scan: u64, n_scans: u64) -> Result<Track, String> {
    let mut st = TruthStepper::new(&v.scenario, dt_s, 1.0).map_err(|e| e.to_string())?;
    let entry = entry_step(v.t_enter_s, dt_s);
    let mut step = entry;
    let mut s = st.next_sample().state;
    let mut out = Vec::with_capacity(n_scans as usize);
    for k in 0..n_scans {
        let want = k * steps_per_scan;
        if want < entry {
            out.push(None);
            continue;
        }
        while step < want {
            s = st.next_sample().state;
            step += 1;
        }
        out.push(Some([s.x_m, s.y_m, s.psi_rad]));
    }
    Ok(out)
}

/// Two tracks come too close (module docs: by their heading difference).
fn conflict(a: &Track, b: &Track) -> bool {
    a.iter().zip(b).any(|pair| {
        let (Some(p), Some(q)) = pair else {
            return false;
        };
        let d_m = (p[0] - q[0]).hypot(p[1] - q[1]);
        let dpsi = (p[2] - q[2])
            .sin()
            .atan2((p[2] - q[2]).cos())
            .abs()
            .to_degrees();
        let limit_m = match dpsi {
            d if d <= 45.0 => 5.5,
            d if d <= 150.0 => 5.0,
            _ => 3.0,
        };
        d_m < limit_m
    })
}

/// Draws and keeps the turns that stay clear of every other vehicle (module docs).
fn assign_turns(
    planned: &[Planned],
    vehicles: &mut [SceneVehicle],
    dt_s: f64,
    origin: &str,
) -> Result<(), SceneError> {
    let steps_per_scan = truth_steps_per_scan(RATE_HZ);
    let n_scans = (INTERSECTION_DURATION_S * RATE_HZ).round() as u64 + 1;
    let err = |m: String| SceneError::invalid(origin, "vehicles", m);
    let mut tracks = vehicles
        .iter()
        .map(|v| track(v, dt_s, steps_per_scan, n_scans))
        .collect::<Result<Vec<_>, _>>()
        .map_err(err)?;
    for (i, p) in planned.iter().enumerate() {
        let Some(turn) = p.driver.turn else {
            continue;
        };
        let Some(delta_deg) = turn_steering(p, turn, dt_s) else {
            continue;
        };
        let mut cand = vehicles[i].clone();
        cand.scenario.delta_deg = delta_deg;
        let tr = track(&cand, dt_s, steps_per_scan, n_scans).map_err(err)?;
        let clear = tracks
            .iter()
            .enumerate()
            .all(|(j, other)| j == i || !conflict(&tr, other));
        if clear {
            vehicles[i] = cand;
            tracks[i] = tr;
        }
    }
    Ok(())
}

/// The `intersection` scene (module docs).
pub fn intersection() -> Result<Scene, SceneError> {
    intersection_with_seed(SEED)
}

/// The `intersection` scene drawn with another seed.
fn intersection_with_seed(seed: u64) -> Result<Scene, SceneError> {
    let origin = "builtin:intersection";
    let dt_s = 1.0 / RATE_HZ / truth_steps_per_scan(RATE_HZ) as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut planned: Vec<Planned> = Vec::new();
    for approach in 0..4 {
        planned.extend(plan_approach(approach, &mut rng, dt_s));
    }
    planned.sort_by(|a, b| {
        let key = |p: &Planned| (p.driver.t_arrive_s, p.driver.approach);
        key(a)
            .partial_cmp(&key(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut vehicles: Vec<SceneVehicle> = planned
        .iter()
        .enumerate()
        .map(|(i, p)| scene_vehicle(i as u64 + 1, p, origin))
        .collect();
    assign_turns(&planned, &mut vehicles, dt_s, origin)?;
    let scene = Scene {
        name: "intersection".into(),
        origin: origin.into(),
        description: Some("signalised four-way intersection, 46 s cycle, queues".into()),
        duration_s: INTERSECTION_DURATION_S,
        radar: Radar {
            fov: FieldOfView::Rectangle(Rectangle {
                x_min_m: -150.0,
                x_max_m: 150.0,
                y_min_m: -150.0,
                y_max_m: 150.0,
            }),
            rate_hz: RATE_HZ,
            sigma_x_m: 0.5,
            sigma_y_m: 0.5,
            p_detect: 0.9,
            clutter_per_scan: 10.0,
        },
        vehicles,
    };
    scene.validate()?;
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_signal_alternates_the_two_phases() {
        assert!(is_green(1, 0.0) && is_green(3, 19.9) && !is_green(1, 20.0));
        assert!(!is_green(0, 0.0) && !is_green(0, 22.9) && is_green(0, 23.0));
        assert!(is_green(2, 42.9) && !is_green(2, 43.0) && is_green(1, 46.0));
        assert_eq!(green_window(0, 10.0), (23.0, 43.0));
        assert_eq!(green_window(1, 30.0), (46.0, 66.0));
    }
}
