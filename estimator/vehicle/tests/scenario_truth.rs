//! Truth generation: input semantics, analytic checks, lt_scale, streaming, dynamic model.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use vehicle::scenario::{
    EndBehavior, Interp, Scenario, ScenarioSet, TruthModel, TruthStepper, PAPER_DT_TRUTH_S,
};
use vehicle::{Inputs, KinematicBicycle, State};

const DT: f64 = PAPER_DT_TRUTH_S;

#[test]
fn paper_set_has_the_five_scenarios_in_file_order() {
    let set = ScenarioSet::paper();
    assert_eq!(
        set.names(),
        [
            "straight_line",
            "lane_change",
            "double_lane_change",
            "cross_traffic",
            "left_turn"
        ]
    );
    let lt = Scenario::paper("left_turn").unwrap();
    assert_eq!(lt.duration_s, 20.0);
    assert_eq!(lt.init, State::new(40.0, 3.0, 12.0, 180f64.to_radians()));
    assert_eq!(lt.vehicle, KinematicBicycle::paper());
    assert_eq!(lt.delta_deg.interp, Interp::Linear);
    assert!(Scenario::paper("nope").is_err());
}

#[test]
fn every_builtin_scenario_loads_and_gives_finite_truth() {
    let set = ScenarioSet::builtin();
    assert_eq!(set.len(), 9);
    for s in &set {
        let tr = s.truth(DT, 1.0).unwrap();
        let n = (s.duration_s / DT).round() as usize;
        assert_eq!(tr.len(), n + 1, "{}", s.name);
        assert!(tr.states.iter().all(State::is_finite), "{}", s.name);
        assert_eq!(tr.t_s[n], n as f64 * DT);
        assert_eq!(tr.states[0], s.init_state());
    }
    // The scenario files in the repository are the embedded ones.
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/");
    assert_eq!(
        ScenarioSet::load(format!("{root}paper.json"))
            .unwrap()
            .scenarios
            .len(),
        5
    );
    let extra = ScenarioSet::load(format!("{root}extra.json")).unwrap();
    assert_eq!(
        extra.names(),
        [
            "full_loop",
            "speed_sweep",
            "dropouts",
            "dynamic_lane_change"
        ]
    );
}

#[test]
fn inputs_follow_the_interpolation_rules_and_degrees_become_radians() {
    let s = Scenario::paper("lane_change").unwrap();
    // linear between knots (2, 0) and (2.5, 1.3)
    let u = s.inputs_at(2.25);
    assert!((u.delta_f_rad - 0.65f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.inputs_at(100.0).delta_f_rad, 0.0);
    let st = Scenario::paper("straight_line").unwrap();
    assert_eq!(st.inputs_at(1.999).accel_mps2, 0.0);
    assert_eq!(st.inputs_at(2.0).accel_mps2, 1.0);
    assert_eq!(st.inputs_at(7.0).accel_mps2, -1.0);
    // zoh is 0 before the first knot
    let text = r#"{"duration": 5, "init": {"X": 0, "Y": 0, "V": 1, "psi_deg": 0},
        "a": {"interp": "zoh", "knots": [[1, 2.0]]},
        "delta_deg": {"interp": "linear", "knots": [[1, 3.0], [2, 5.0]]}}"#;
    let s = ScenarioSet::from_json_str(text, "x.json")
        .unwrap()
        .scenarios
        .remove(0);
    assert_eq!(s.name, "x");
    assert_eq!(s.inputs_at(0.5).accel_mps2, 0.0);
    assert_eq!(s.inputs_at(1.0).accel_mps2, 2.0);
    // linear is constant beyond its ends
    assert_eq!(s.inputs_at(0.0).delta_f_rad, 3f64.to_radians());
    assert_eq!(s.inputs_at(4.0).delta_f_rad, 5f64.to_radians());
}

/// Closed form of the straight line: V and X under the zoh acceleration profile.
fn straight_line_exact(t: f64) -> (f64, f64) {
    // (start time, acceleration) segments of the paper's straight_line.
    let segs = [(0.0, 0.0), (2.0, 1.0), (4.0, 0.0), (6.0, -1.0), (8.0, 0.0)];
    let (mut v, mut x) = (10.0, 0.0);
    for (i, &(t0, a)) in segs.iter().enumerate() {
        let t1 = segs.get(i + 1).map_or(f64::INFINITY, |s| s.0);
        if t <= t0 {
            break;
        }
        let d = t.min(t1) - t0;
        x += v * d + 0.5 * a * d * d;
        v += a * d;
    }
    (v, x)
}

#[test]
fn straight_line_truth_matches_the_closed_form() {
    let s = Scenario::paper("straight_line").unwrap();
    let tr = s.truth(DT, 1.0).unwrap();
    // RK4 on a piecewise-constant input is exact except in the step whose end lands on a jump:
    // its last stage already sees the new value, which shifts V by h/6 * (jump) until the next
    // jump (all jumps here are of size 1 m/s^2). So |dV| <= h/6 and |dX| <= h/6 * 4 s (time
    // spent between the +1 and the 0, and between the -1 and the 0), plus the round-off of
    // 1e5 additions (about 1e5 * 1e-16 * |value|).
    let (dv_bound, dx_bound) = (DT / 6.0 + 1e-9, DT / 6.0 * 4.0 + 1e-8);
    let mut worst_dv: f64 = 0.0;
    for (t, st) in tr.t_s.iter().zip(&tr.states) {
        let (v, x) = straight_line_exact(*t);
        worst_dv = worst_dv.max((st.v_mps - v).abs());
        assert!(
            (st.v_mps - v).abs() <= dv_bound,
            "t={t}: V {} vs {v}",
            st.v_mps
        );
        assert!((st.x_m - x).abs() <= dx_bound, "t={t}: X {} vs {x}", st.x_m);
        assert_eq!(st.y_m, 3.5);
        assert_eq!(st.psi_rad, 0.0);
    }
    assert!(
        worst_dv > 0.0,
        "the jump artefact is expected at stage-time inputs"
    );
    let end = tr.last().unwrap();
    assert!((end.x_m - 108.0).abs() < 1e-9, "X(10) = {}", end.x_m);
    assert!((end.v_mps - 10.0).abs() < 1e-9);
}

/// Heading change of the kinematic model, integrated independently by composite Simpson on the
/// input profiles: psi' = V cos(beta) tan(delta) / L.
fn heading_change_by_quadrature(s: &Scenario, scale: f64) -> f64 {
    let m = s.vehicle.scaled(scale);
    let n = 400_000; // even
    let t_end = s.duration_s;
    let h = t_end / n as f64;
    // V(t) from the zoh acceleration, integrated exactly segment by segment.
    let v_at = |t: f64| {
        let k = &s.accel_mps2.knots;
        let mut v = s.init.v_mps;
        for (i, [t0, a]) in k.iter().enumerate() {
            let t1 = k.get(i + 1).map_or(f64::INFINITY, |n| n[0]);
            if t > *t0 {
                v += a * (t.min(t1) - t0);
            }
        }
        v
    };
    let f = |t: f64| {
        let u = s.inputs_at(t);
        v_at(t) * m.slip_rad(u.delta_f_rad).cos() * u.delta_f_rad.tan() / m.wheelbase_m
    };
    let mut sum = f(0.0) + f(t_end);
    for i in 1..n {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h);
    }
    sum * h / 3.0
}

#[test]
fn left_turn_ends_where_its_knots_say_near_270_deg() {
    let s = Scenario::paper("left_turn").unwrap();
    let end = *s.truth(DT, 1.0).unwrap().last().unwrap();
    let expected = s.init.psi_rad + heading_change_by_quadrature(&s, 1.0);
    // Both are 269.38 deg: the knots turn the car by 89.38 deg, not exactly 90.
    assert!(
        (end.psi_rad - expected).abs().to_degrees() < 1e-6,
        "psi {} deg vs quadrature {} deg",
        end.psi_rad.to_degrees(),
        expected.to_degrees()
    );
    assert!((end.psi_rad.to_degrees() - 270.0).abs() < 1.0);
    assert!((end.psi_rad.to_degrees() - 269.3808).abs() < 1e-3);
    // speed: 12 - 1.5*4 + 1.2*4 = 10.8 m/s
    assert!((end.v_mps - 10.8).abs() < 1e-9);
}

#[test]
fn lt_scale_scales_the_turn_inversely() {
    // psi' = V cos(beta) tan(delta) / L with beta independent of the scale: the heading change
    // is exactly 1/scale times the nominal one.
    let s = Scenario::paper("left_turn").unwrap();
    let turn = |scale: f64| s.truth(DT, scale).unwrap().last().unwrap().psi_rad - s.init.psi_rad;
    let nominal = turn(1.0);
    for scale in [0.8, 1.2] {
        let t = turn(scale);
        assert!(
            ((t * scale - nominal) / nominal).abs() < 1e-9,
            "scale {scale}: {t}"
        );
        let q = heading_change_by_quadrature(&s, scale);
        assert!((t - q).abs() < 1e-8, "scale {scale}: {t} vs quadrature {q}");
    }
    assert!(s.truth(DT, 0.0).is_err());
    assert!(s.truth(DT, f64::NAN).is_err());
    assert!(s.truth(0.0, 1.0).is_err());
}

#[test]
fn fast_stepper_agrees_with_the_model_rk4_step() {
    // The stepper's trigonometry shortcuts stay at round-off level against rk4_step_with.
    for name in ["straight_line", "double_lane_change", "left_turn"] {
        let s = Scenario::paper(name).unwrap();
        let tr = s.truth(DT, 1.0).unwrap();
        let m = s.vehicle;
        let mut x = s.init;
        let mut worst: f64 = 0.0;
        for k in 0..tr.len() - 1 {
            let t = k as f64 * DT;
            x = m.rk4_step_with(&x, DT, |t, _| s.inputs_at(t), |_, _| State::default(), t);
            let y = tr.states[k + 1];
            worst = worst
                .max((x.x_m - y.x_m).abs())
                .max((x.y_m - y.y_m).abs())
                .max((x.psi_rad - y.psi_rad).abs());
        }
        assert!(worst < 1e-10, "{name}: {worst}");
    }
}

#[test]
fn stepper_continues_past_the_end_with_held_inputs_and_can_loop() {
    let s = Scenario::paper("lane_change").unwrap();
    let tr = s.truth(DT, 1.0).unwrap();
    let n = tr.len() - 1;
    let mut st = TruthStepper::new(&s, DT, 1.0).unwrap();
    for k in 0..=n {
        let smp = st.next_sample();
        assert_eq!(smp.k, k as u64);
        assert_eq!(smp.state, tr.states[k]);
        assert_eq!(smp.inputs, tr.inputs[k]);
        assert_eq!(smp.t_s, tr.t_s[k]);
    }
    // Past the end: inputs stay at their final values (0 here), so the car goes straight on.
    let later = st.nth(9_999).unwrap();
    assert_eq!(later.k as usize, n + 10_000);
    assert_eq!(later.inputs, Inputs::ZERO);
    let end = tr.last().unwrap();
    assert!((later.state.x_m - (end.x_m + 12.0 * 1.0 * end.psi_rad.cos())).abs() < 1e-9);
    assert!((later.state.psi_rad - end.psi_rad).abs() < 1e-15);

    let mut lp = TruthStepper::new(&s, DT, 1.0)
        .unwrap()
        .with_end_behavior(EndBehavior::Restart);
    let laps: Vec<_> = lp.by_ref().take(2 * n + 1).collect();
    assert_eq!(laps[n].lap, 1);
    assert_eq!(laps[n].t_scenario_s, 0.0);
    assert_eq!(laps[n].state, s.init);
    assert_eq!(laps[n + 123].state, tr.states[123]);
    assert_eq!(laps[2 * n].lap, 2);
    assert!(laps[2 * n].t_s > laps[2 * n - 1].t_s);
}

#[test]
fn dropout_scenario_marks_its_windows() {
    let s = Scenario::extra("dropouts").unwrap();
    assert!(!s.is_dropout(2.99));
    assert!(s.is_dropout(3.0) && s.is_dropout(3.49));
    assert!(!s.is_dropout(3.5));
    assert!(s.is_dropout(6.1) && !s.is_dropout(6.2));
    let st = TruthStepper::new(&s, DT, 1.0).unwrap();
    let dropped = st.take(100_001).filter(|x| x.dropout).count();
    assert_eq!(dropped, 5000 + 2000);
}

#[test]
fn full_loop_turns_more_than_360_deg() {
    let s = Scenario::extra("full_loop").unwrap();
    let end = *s.truth(DT, 1.0).unwrap().last().unwrap();
    let turn = end.psi_rad - s.init.psi_rad;
    assert!(turn.to_degrees() > 360.0, "{}", turn.to_degrees());
    assert!((turn - heading_change_by_quadrature(&s, 1.0)).abs() < 1e-8);
}

#[test]
fn speed_sweep_goes_from_2_to_20_mps() {
    let s = Scenario::extra("speed_sweep").unwrap();
    let tr = s.truth(DT, 1.0).unwrap();
    assert_eq!(tr.states[0].v_mps, 2.0);
    assert!((tr.last().unwrap().v_mps - 20.0).abs() < DT);
    assert!(tr
        .inputs
        .iter()
        .all(|u| u.delta_f_rad.abs() <= 1f64.to_radians() + 1e-15));
}

fn lane_change_at(v_mps: f64, model: &str) -> Scenario {
    let text = format!(
        r#"{{"name": "lc", "duration": 10, "model": "{model}",
        "init": {{"X": 0, "Y": 0, "V": {v_mps}, "psi_deg": 0}},
        "a": {{"interp": "zoh", "knots": [[0, 0]]}},
        "delta_deg": {{"interp": "linear",
            "knots": [[0, 0], [2, 0], [2.5, 2], [3.5, 2], [4, 0], [4.5, -2], [5.5, -2], [6, 0]]}}}}"#
    );
    ScenarioSet::from_json_str(&text, "lc.json")
        .unwrap()
        .scenarios
        .remove(0)
}

fn max_position_gap_m(a: &Scenario, b: &Scenario) -> (f64, f64) {
    let (ta, tb) = (a.truth(DT, 1.0).unwrap(), b.truth(DT, 1.0).unwrap());
    let mut gap: f64 = 0.0;
    let mut lateral: f64 = 0.0;
    for (x, y) in ta.states.iter().zip(&tb.states) {
        gap = gap.max((x.x_m - y.x_m).hypot(x.y_m - y.y_m));
        lateral = lateral.max(x.y_m.abs());
    }
    (gap, lateral)
}

#[test]
fn dynamic_truth_agrees_with_kinematic_at_low_lateral_acceleration() {
    // Lane change with 2 deg steering. Measured (default car): at 2 m/s (peak lateral
    // acceleration about 0.05 m/s^2) the truths differ by 3.0 mm at most, 1.9 % of the 0.16 m
    // lateral motion; at 5 m/s (0.3 m/s^2) by 4.9 cm; at 15 m/s (2.8 m/s^2) by 1.7 m, where
    // understeer (K V^2 / L = 20 %) dominates.
    let (gap2, lat2) = max_position_gap_m(
        &lane_change_at(2.0, "kinematic"),
        &lane_change_at(2.0, "dynamic"),
    );
    assert!(
        gap2 < 5e-3 && gap2 / lat2 < 0.03,
        "2 m/s: {gap2} m of {lat2} m"
    );
    let (gap5, _) = max_position_gap_m(
        &lane_change_at(5.0, "kinematic"),
        &lane_change_at(5.0, "dynamic"),
    );
    assert!(gap5 < 0.07, "5 m/s: {gap5} m");
    let (gap15, _) = max_position_gap_m(
        &lane_change_at(15.0, "kinematic"),
        &lane_change_at(15.0, "dynamic"),
    );
    assert!(
        gap2 < gap5 && gap5 < gap15 && gap15 > 1.0,
        "{gap2} {gap5} {gap15}"
    );
}

#[test]
fn dynamic_truth_reports_hypot_speed_and_starts_without_slip() {
    let s = Scenario::extra("dynamic_lane_change").unwrap();
    assert!(matches!(s.model, TruthModel::Dynamic(_)));
    let mut st = TruthStepper::new(&s, DT, 1.0).unwrap();
    let first = st.next_sample();
    assert_eq!(first.state, s.init);
    let d0 = st.dynamic_state().unwrap();
    assert_eq!((d0.vy_mps, d0.r_radps), (0.0, 0.0));
    // mid-manoeuvre: V = hypot(vx, vy) with a real side slip
    let mid = st.nth(25_000).unwrap();
    let d = st.dynamic_state().unwrap();
    assert!(d.vy_mps.abs() > 1e-3);
    assert_eq!(mid.state.v_mps, d.vx_mps.hypot(d.vy_mps));
    assert_eq!(mid.state.psi_rad, d.psi_rad);
}
