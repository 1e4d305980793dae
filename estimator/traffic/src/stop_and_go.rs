//! The `stop-and-go` built-in scene: a straight three-lane road along +X crossed by two moving
//! jam waves, with a few lane changes.
//!
//! * **Road**: three eastbound lanes at `y = 0, 3.5, 7` m ([`LANE_WIDTH_M`] apart).
//! * **Jam waves** (Newell's car following): every vehicle drives one speed profile, the
//!   *template* (cruise at [`CRUISE_MPS`]; at 6 s brake at 2.5 m/s^2 to a standstill, stand 5 s,
//!   go at [`GO_ACCEL_MPS2`] up to 11 m/s, cruise 6 s, brake at 2 m/s^2 to a standstill, stand
//!   3 s, go back up to the cruise speed), shifted in time and along the road: the vehicle in
//!   slot `u` of a lane is at `x(t) = P(t - T) + X` with `T = u` [`WAVE_TAU_S`] and
//!   `X = X_HEAD - u` [`WAVE_PITCH_M`], each jittered (`T` by up to 0.15 s, `X` by up to 0.4 m).
//!   The stops thus travel upstream at `pitch / tau` = 5 m/s, every vehicle stands where the one
//!   ahead of it stood, one pitch (7.1-7.9 m centre to centre) behind, and since `P` never goes
//!   backwards two vehicles of a lane are never closer than the difference of their `X`.
//! * **Lanes**: slot `k` of lane `l` has `u = k + l / 3`, so neighbouring lanes are out of step;
//!   [`SLOTS_PER_LANE`] slots per lane, everyone present from 0 s (those upstream of the field
//!   of view drive into it).
//! * **Lane changes**: four vehicles change lane (0 to 1, 1 to 2, 2 to 1, 1 to 0) with the
//!   generator's steering doublet over [`LANE_CHANGE_S`], while cruising, when they are at
//!   `x = 100` m or at 1 s if they are past it then. They keep their slot's `T` and `X`: the two
//!   slots of the target lane nearest to theirs are left empty, so that their neighbours there
//!   are at least 4/3 of a slot away.
//! * **Radar**: field of view `x in [0, 600]`, `y in [-3, 10]` m, 10 Hz, sigma 0.5 m, P_D 0.9,
//!   10 clutter per scan; 60 s.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vehicle::scenario::{InputProfile, Interp};
use vehicle::State;

use crate::fov::{FieldOfView, Rectangle};
use crate::generate::{vehicle_from, Manoeuvres, LANE_WIDTH_M};
use crate::plan::{pulse_grid_ceil, pulse_grid_floor, speed_pulse, stop_pulse, Plan};
use crate::scene::{truth_steps_per_scan, Radar, Scene, SceneError, SceneVehicle};

/// Scene length.
pub const STOP_AND_GO_DURATION_S: f64 = 60.0;
/// Free-flow speed.
pub const CRUISE_MPS: f64 = 15.0;
/// Acceleration when a queue starts again.
pub const GO_ACCEL_MPS2: f64 = 1.5;
/// Mean time shift between consecutive slots of a lane.
pub const WAVE_TAU_S: f64 = 1.5;
/// Mean distance between consecutive slots of a lane at a standstill (centre to centre).
pub const WAVE_PITCH_M: f64 = 7.5;
/// Slots per lane (some are left empty for the lane changes).
pub const SLOTS_PER_LANE: usize = 40;
/// Duration of a lane change.
pub const LANE_CHANGE_S: f64 = 4.0;
/// Number of lanes.
pub const LANES: usize = 3;
/// Where the first slot's template starts (so that the first stop is near the far end of the
/// field of view).
const X_HEAD_M: f64 = 425.0;
const RATE_HZ: f64 = 10.0;
const SEED: u64 = 15;
/// The lane changes: (from lane, slot, to lane).
const LANE_CHANGES: [(usize, usize, usize); 4] = [(0, 8, 1), (1, 14, 2), (2, 20, 1), (1, 26, 0)];

/// One wave of the template: (speed before, braking, standing time, speed after, cruise after).
const WAVES: [(f64, f64, f64, f64, f64); 2] = [
    (CRUISE_MPS, 2.5, 5.0, 11.0, 6.0),
    (11.0, 2.0, 3.0, CRUISE_MPS, 0.0),
];
/// Template time of the first braking.
const FIRST_BRAKE_S: f64 = 6.0;

/// The template speed profile (module docs), starting at `s = 0` at `t = 0`.
fn template(dt_s: f64) -> Plan {
    let mut plan = Plan::cruise(0.0, 0.0, CRUISE_MPS);
    let mut t_s = pulse_grid_floor(FIRST_BRAKE_S, dt_s);
    for (v_from, brake, stand_s, v_to, cruise_s) in WAVES {
        let (stop, _) = stop_pulse(t_s, v_from, brake, dt_s);
        plan.push(stop);
        let t_go_s = pulse_grid_ceil(stop.t1_s + stand_s, dt_s);
        let go = speed_pulse(t_go_s, 0.0, v_to, GO_ACCEL_MPS2, dt_s);
        plan.push(go);
        t_s = pulse_grid_floor(go.t1_s + cruise_s, dt_s) + dt_s;
    }
    plan
}

/// One vehicle's slot: its lane, slot index and the template's shift.
#[derive(Debug, Clone, Copy)]
struct Slot {
    lane: usize,
    k: usize,
    t_shift_s: f64,
    x_shift_m: f64,
}

/// The slots of every lane in lane order, jittered (module docs), with the ones the lane
/// changes need left out.
fn slots(rng: &mut ChaCha8Rng, dt_s: f64) -> Vec<Slot> {
    let mut out = Vec::with_capacity(LANES * SLOTS_PER_LANE);
    for lane in 0..LANES {
        for k in 0..SLOTS_PER_LANE {
            let u = k as f64 + lane as f64 / LANES as f64;
            let t_jitter_s = 0.3 * (rng.random::<f64>() - 0.5);
            let x_jitter_m = 0.8 * (rng.random::<f64>() - 0.5);
            let t_shift_s = ((u * WAVE_TAU_S + t_jitter_s) / dt_s).round() * dt_s;
            let slot = Slot {
                lane,
                k,
                t_shift_s,
                x_shift_m: X_HEAD_M - u * WAVE_PITCH_M + x_jitter_m,
            };
            if !kept_free(lane, u) {
                out.push(slot);
            }
        }
    }
    out
}

/// A slot of `lane` at `u` is left empty for a lane change into it.
fn kept_free(lane: usize, u: f64) -> bool {
    LANE_CHANGES.iter().any(|&(from, k, to)| {
        let u_from = k as f64 + from as f64 / LANES as f64;
        to == lane && (u - u_from).abs() < 1.0
    })
}

/// The steering of the slot's lane change, if it has one: the doublet starts at `x = 100` m (or
/// at 1 s) and must end before the template's first braking.
fn lane_change(slot: &Slot, plan: &Plan) -> Option<InputProfile> {
    let &(_, _, to) = LANE_CHANGES
        .iter()
        .find(|&&(from, k, _)| from == slot.lane && k == slot.k)?;
    let t_at_s = plan.time_at_s(100.0, 0.0, STOP_AND_GO_DURATION_S)?;
    let t0_s = t_at_s.max(1.0);
    if t0_s + LANE_CHANGE_S >= slot.t_shift_s + FIRST_BRAKE_S {
        return None;
    }
    let lateral_m = (to as f64 - slot.lane as f64) * LANE_WIDTH_M;
    let mut m = Manoeuvres::new(CRUISE_MPS);
    m.lane_change(t0_s, 0.5 * LANE_CHANGE_S, lateral_m);
    Some(m.delta_profile())
}

/// The vehicle of one slot.
fn slot_vehicle(id: u64, slot: &Slot, template: &Plan, origin: &str) -> SceneVehicle {
    let plan = template.shifted(slot.t_shift_s, slot.x_shift_m);
    let init = State::new(
        plan.s_m(0.0),
        slot.lane as f64 * LANE_WIDTH_M,
        plan.v_mps(0.0),
        0.0,
    );
    let duration_s = STOP_AND_GO_DURATION_S;
    let m = Manoeuvres::new(init.v_mps);
    let mut sv = vehicle_from(id, 0.0, None, init, m, duration_s, origin);
    sv.scenario.accel_mps2 = InputProfile {
        interp: Interp::Zoh,
        knots: plan.accel_knots(0.0),
    };
    if let Some(delta_deg) = lane_change(slot, &plan) {
        sv.scenario.delta_deg = delta_deg;
    }
    sv
}

/// The `stop-and-go` scene (module docs).
pub fn stop_and_go() -> Result<Scene, SceneError> {
    let origin = "builtin:stop-and-go";
    let dt_s = 1.0 / RATE_HZ / truth_steps_per_scan(RATE_HZ) as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let template = template(dt_s);
    let vehicles: Vec<SceneVehicle> = slots(&mut rng, dt_s)
        .iter()
        .enumerate()
        .map(|(i, slot)| slot_vehicle(i as u64 + 1, slot, &template, origin))
        .collect();
    let scene = Scene {
        name: "stop-and-go".into(),
        origin: origin.into(),
        description: Some("3-lane road, two jam waves, lane changes".into()),
        duration_s: STOP_AND_GO_DURATION_S,
        radar: Radar {
            fov: FieldOfView::Rectangle(Rectangle {
                x_min_m: 0.0,
                x_max_m: 600.0,
                y_min_m: -3.0,
                y_max_m: 10.0,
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
    fn the_template_stops_twice_and_ends_at_cruise() {
        let p = template(0.01);
        assert_eq!(p.pulses.len(), 4);
        assert!(p.v_mps(p.pulses[0].t1_s + 1.0).abs() < 1e-6);
        assert!(p.v_mps(p.pulses[2].t1_s + 1.0).abs() < 1e-6);
        assert!((p.v_mps(p.last_pulse_end_s()) - CRUISE_MPS).abs() < 1e-6);
        assert!(p.pulses.iter().all(|q| q.a_mps2.abs() <= 2.5));
    }

    #[test]
    fn every_lane_change_is_kept() {
        let s = stop_and_go().unwrap();
        let changers = s
            .vehicles
            .iter()
            .filter(|v| v.scenario.delta_deg.knots.len() > 1)
            .count();
        assert_eq!(changers, LANE_CHANGES.len());
    }
}
