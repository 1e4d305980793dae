//! The kinematic bicycle model of the paper (eqs 1-5), its RK4 integration and its Jacobians
//! (eqs 20, 32, 33).
//!
//! State order follows eq 8, `s = [X, Y, V, psi]`; inputs follow eq 9, `u = [delta_f, a]`.

use std::ops::{Add, Mul};

/// Wheelbase of the paper's vehicle, `l_f + l_r` (section 2.1).
pub const PAPER_WHEELBASE_M: f64 = 2.8;
/// Rear axle to centre of mass. docs/errata.md: eq 52 (`V0 l_r / L = 5.1786`) gives 1.45 m.
pub const PAPER_LR_M: f64 = 1.45;

/// The vehicle state of eq 8.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// X position of the centre of mass, m.
    pub x_m: f64,
    /// Y position of the centre of mass, m.
    pub y_m: f64,
    /// Speed, m/s.
    pub v_mps: f64,
    /// Heading (yaw angle, counter-clockwise from +x), rad.
    pub psi_rad: f64,
}

impl State {
    /// A state from its four fields.
    pub const fn new(x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            v_mps,
            psi_rad,
        }
    }

    /// `[x_m, y_m, v_mps, psi_rad]`.
    pub fn to_array(self) -> [f64; 4] {
        [self.x_m, self.y_m, self.v_mps, self.psi_rad]
    }

    /// The state of `[x_m, y_m, v_mps, psi_rad]`.
    pub fn from_array(a: [f64; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }

    /// Every field is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite()
            && self.y_m.is_finite()
            && self.v_mps.is_finite()
            && self.psi_rad.is_finite()
    }

    /// Parses `X,Y,V,PSI_RAD` (m, m, m/s, rad), the form every `--init` flag takes. Each field
    /// must be a finite number inside a plausible range for a road vehicle: |X|, |Y| <= 1e6 m,
    /// |V| <= 150 m/s, |PSI| <= 1e4 rad (an unwrapped heading of many turns is fine; 1e300 is not).
    /// The error names the bad field.
    pub fn parse_init(text: &str) -> Result<State, String> {
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if parts.len() != 4 {
            return Err(format!(
                "expected 4 comma-separated numbers X,Y,V,PSI_RAD, got {}",
                parts.len()
            ));
        }
        const FIELDS: [(&str, f64); 4] = [("X", 1e6), ("Y", 1e6), ("V", 150.0), ("PSI_RAD", 1e4)];
        let mut v = [0.0; 4];
        for (slot, (part, (name, limit))) in v.iter_mut().zip(parts.iter().zip(FIELDS)) {
            let value = part
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("field {name} '{part}' is not a finite number"))?;
            if value.abs() > limit {
                return Err(format!(
                    "field {name} = {value} is outside [-{limit}, {limit}]"
                ));
            }
            *slot = value;
        }
        Ok(State::from_array(v))
    }
}

#[cfg(test)]
mod parse_init_tests {
    use super::State;

    #[test]
    fn init_parses_four_numbers_and_names_the_bad_field() {
        assert_eq!(
            State::parse_init("1, 2,3,0.5"),
            Ok(State::new(1.0, 2.0, 3.0, 0.5))
        );
        let err = |t: &str| State::parse_init(t).err().unwrap_or_default();
        assert!(err("1,2,3").contains('4'));
        assert!(err("1,2,x,4").contains("V"));
        assert!(err("1,2,3,inf").contains("PSI_RAD"));
        assert!(err("1,2,3,1e300").contains("PSI_RAD"));
        assert!(err("1,2,-200,0").contains("V"));
    }
}

impl Add for State {
    type Output = State;
    fn add(self, o: State) -> State {
        State::new(
            self.x_m + o.x_m,
            self.y_m + o.y_m,
            self.v_mps + o.v_mps,
            self.psi_rad + o.psi_rad,
        )
    }
}

impl Mul<f64> for State {
    type Output = State;
    fn mul(self, k: f64) -> State {
        State::new(self.x_m * k, self.y_m * k, self.v_mps * k, self.psi_rad * k)
    }
}

/// The unknown inputs of eq 9.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Inputs {
    /// Front steering angle, rad.
    pub delta_f_rad: f64,
    /// Longitudinal acceleration, m/s^2.
    pub accel_mps2: f64,
}

impl Inputs {
    /// No steering, no acceleration.
    pub const ZERO: Inputs = Inputs {
        delta_f_rad: 0.0,
        accel_mps2: 0.0,
    };

    /// Inputs from the steering angle (rad) and the acceleration (m/s^2).
    pub const fn new(delta_f_rad: f64, accel_mps2: f64) -> Self {
        Self {
            delta_f_rad,
            accel_mps2,
        }
    }
}

/// `sin(a + d)`, `cos(a + d)` from `sin a`, `cos a`: a Taylor rotation in `d` (error below 1e-20
/// for |d| < 1e-3, i.e. round-off level), falling back to `sin_cos` for larger increments.
#[inline]
pub fn sin_cos_offset(sin_a: f64, cos_a: f64, a: f64, d: f64) -> (f64, f64) {
    if d.abs() < 1e-3 {
        let d2 = d * d;
        let c = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0));
        let s = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)));
        (sin_a * c + cos_a * s, cos_a * c - sin_a * s)
    } else {
        (a + d).sin_cos()
    }
}

/// Input-dependent factors of eq 10 (see [`KinematicBicycle::input_terms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputTerms {
    /// `cos(beta)` of the slip angle `beta`.
    pub cos_beta: f64,
    /// `sin(beta)` of the slip angle `beta`.
    pub sin_beta: f64,
    /// `cos(beta) tan(delta_f) / L`, so that `psi_dot = V * yaw_gain_per_m`.
    pub yaw_gain_per_m: f64,
    /// Longitudinal acceleration, m/s^2.
    pub accel_mps2: f64,
}

/// Geometry of the kinematic bicycle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KinematicBicycle {
    /// `l_f + l_r`.
    pub wheelbase_m: f64,
    /// `l_r`, rear axle to centre of mass.
    pub lr_m: f64,
}

impl Default for KinematicBicycle {
    fn default() -> Self {
        Self::paper()
    }
}

impl KinematicBicycle {
    /// The paper's vehicle (L = 2.8 m, l_r = 1.45 m).
    pub const fn paper() -> Self {
        Self {
            wheelbase_m: PAPER_WHEELBASE_M,
            lr_m: PAPER_LR_M,
        }
    }

    /// The paper's vehicle with both lengths scaled (Table IX robustness runs).
    pub fn scaled(self, scale: f64) -> Self {
        Self {
            wheelbase_m: self.wheelbase_m * scale,
            lr_m: self.lr_m * scale,
        }
    }

    /// Slip angle beta of eq 5.
    #[inline]
    pub fn slip_rad(&self, delta_f_rad: f64) -> f64 {
        (self.lr_m * delta_f_rad.tan() / self.wheelbase_m).atan()
    }

    /// `f(s, u)` of eq 10.
    #[inline]
    pub fn derivative(&self, s: &State, u: &Inputs) -> State {
        self.derivative_with(s, &self.input_terms(u))
    }

    /// The trigonometry of eq 10 that depends only on the inputs, computed once per input value
    /// (an RK4 step with held inputs evaluates the derivative four times).
    #[inline]
    pub fn input_terms(&self, u: &Inputs) -> InputTerms {
        let tan_delta = u.delta_f_rad.tan();
        // beta = atan(z), z = l_r tan(delta) / L: cos(beta) = 1/sqrt(1+z^2), sin(beta) = z cos(beta).
        let z = self.lr_m * tan_delta / self.wheelbase_m;
        let cos_beta = 1.0 / (1.0 + z * z).sqrt();
        InputTerms {
            cos_beta,
            sin_beta: z * cos_beta,
            yaw_gain_per_m: cos_beta * tan_delta / self.wheelbase_m,
            accel_mps2: u.accel_mps2,
        }
    }

    /// `f(s, u)` with the input trigonometry precomputed by [`KinematicBicycle::input_terms`].
    #[inline]
    pub fn derivative_with(&self, s: &State, terms: &InputTerms) -> State {
        let (sin_psi, cos_psi) = s.psi_rad.sin_cos();
        self.derivative_trig(s, sin_psi, cos_psi, terms)
    }

    /// `f(s, u)` with both the input trigonometry and `sin(psi)`, `cos(psi)` given.
    #[inline]
    pub fn derivative_trig(
        &self,
        s: &State,
        sin_psi: f64,
        cos_psi: f64,
        terms: &InputTerms,
    ) -> State {
        // cos(psi + beta), sin(psi + beta) by the angle-sum identities.
        let cos_pb = cos_psi * terms.cos_beta - sin_psi * terms.sin_beta;
        let sin_pb = sin_psi * terms.cos_beta + cos_psi * terms.sin_beta;
        State {
            x_m: s.v_mps * cos_pb,
            y_m: s.v_mps * sin_pb,
            v_mps: terms.accel_mps2,
            psi_rad: s.v_mps * terms.yaw_gain_per_m,
        }
    }

    /// One classical RK4 step of length `dt_s` with the inputs held constant over the step.
    #[inline]
    pub fn rk4_step(&self, s: &State, u: &Inputs, dt_s: f64) -> State {
        let terms = self.input_terms(u);
        self.rk4_step_terms(s, dt_s, [&terms, &terms, &terms], |_, _| State::default())
    }

    /// One classical RK4 step of length `h_s` with the input trigonometry at the stage times
    /// `[t, t + h/2, t + h]` (the two middle stages share the second) and an extra derivative term
    /// `extra(stage_fraction, stage_state)` added at every stage (an observer's correction; the
    /// fraction is 0, 0.5, 0.5, 1).
    ///
    /// Speed: `sin(psi)` and `cos(psi)` are computed once per step; the stages get theirs by
    /// rotating by the stage's heading increment ([`sin_cos_offset`], round-off-level exact).
    #[inline]
    pub fn rk4_step_terms(
        &self,
        s: &State,
        h_s: f64,
        terms: [&InputTerms; 3],
        extra: impl Fn(f64, &State) -> State,
    ) -> State {
        let h = h_s;
        let psi = s.psi_rad;
        let (sp, cp) = psi.sin_cos();
        let k1 = self.derivative_trig(s, sp, cp, terms[0]) + extra(0.0, s);
        let s2 = *s + k1 * (0.5 * h);
        let (sp2, cp2) = sin_cos_offset(sp, cp, psi, s2.psi_rad - psi);
        let k2 = self.derivative_trig(&s2, sp2, cp2, terms[1]) + extra(0.5, &s2);
        let s3 = *s + k2 * (0.5 * h);
        let (sp3, cp3) = sin_cos_offset(sp, cp, psi, s3.psi_rad - psi);
        let k3 = self.derivative_trig(&s3, sp3, cp3, terms[1]) + extra(0.5, &s3);
        let s4 = *s + k3 * h;
        let (sp4, cp4) = sin_cos_offset(sp, cp, psi, s4.psi_rad - psi);
        let k4 = self.derivative_trig(&s4, sp4, cp4, terms[2]) + extra(1.0, &s4);
        *s + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    /// One RK4 step from time `t_s`, evaluating the inputs at the stage times (t, t+h/2, t+h) and
    /// adding an extra derivative term `extra(t, s)` (used by observers for their correction).
    #[inline]
    pub fn rk4_step_with(
        &self,
        s: &State,
        dt_s: f64,
        inputs_at: impl Fn(f64, &State) -> Inputs,
        extra: impl Fn(f64, &State) -> State,
        t_s: f64,
    ) -> State {
        let h = dt_s;
        let f = |t: f64, x: &State| self.derivative(x, &inputs_at(t, x)) + extra(t, x);
        let k1 = f(t_s, s);
        let k2 = f(t_s + 0.5 * h, &(*s + k1 * (0.5 * h)));
        let k3 = f(t_s + 0.5 * h, &(*s + k2 * (0.5 * h)));
        let k4 = f(t_s + h, &(*s + k3 * h));
        *s + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    /// Jacobian `A = df/ds` (eq 20 / 32) at `(s0, u0)`, rows and columns in the order of eq 8.
    pub fn jacobian_a(&self, s0: &State, u0: &Inputs) -> [[f64; 4]; 4] {
        let tan_delta = u0.delta_f_rad.tan();
        let beta = self.slip_rad(u0.delta_f_rad);
        let (sin_pb, cos_pb) = (s0.psi_rad + beta).sin_cos();
        let v = s0.v_mps;
        [
            [0.0, 0.0, cos_pb, -v * sin_pb],
            [0.0, 0.0, sin_pb, v * cos_pb],
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, beta.cos() / self.wheelbase_m * tan_delta, 0.0],
        ]
    }

    /// Jacobian `B = df/du` (eq 33) at `(s0, u0)`; columns `[delta_f, a]`. Exact at any delta_f0
    /// (eq 33 prints it at delta_f0 = 0).
    pub fn jacobian_b(&self, s0: &State, u0: &Inputs) -> [[f64; 2]; 4] {
        let d = u0.delta_f_rad;
        let (l, lr) = (self.wheelbase_m, self.lr_m);
        let tan_d = d.tan();
        let sec2 = 1.0 + tan_d * tan_d;
        let k = lr / l;
        // beta = atan(k tan d): dbeta/dd = k sec^2 d / (1 + k^2 tan^2 d)
        let dbeta = k * sec2 / (1.0 + k * k * tan_d * tan_d);
        let beta = (k * tan_d).atan();
        let (sin_pb, cos_pb) = (s0.psi_rad + beta).sin_cos();
        let v = s0.v_mps;
        // psi_dot = V cos(beta) tan(d) / L
        let dpsi = v / l * (-beta.sin() * dbeta * tan_d + beta.cos() * sec2);
        [
            [-v * sin_pb * dbeta, 0.0],
            [v * cos_pb * dbeta, 0.0],
            [0.0, 1.0],
            [dpsi, 0.0],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_eqs_51_52() {
        let m = KinematicBicycle::paper();
        let s0 = State::new(0.0, 0.0, 10.0, 0.0);
        let a = m.jacobian_a(&s0, &Inputs::ZERO);
        let b = m.jacobian_b(&s0, &Inputs::ZERO);
        assert_eq!(a[0][2], 1.0);
        assert_eq!(a[1][3], 10.0);
        assert!((b[1][0] - 5.1786).abs() < 1e-4, "B[Y,delta] = {}", b[1][0]);
        assert!(
            (b[3][0] - 3.5714).abs() < 1e-4,
            "B[psi,delta] = {}",
            b[3][0]
        );
        assert_eq!(b[2][1], 1.0);
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // matrix indices read best as indices
    fn jacobians_agree_with_finite_differences_off_the_paper_point() {
        let m = KinematicBicycle::paper();
        let s0 = State::new(1.0, -2.0, 7.3, 2.1);
        let u0 = Inputs::new(0.2, 0.4);
        let a = m.jacobian_a(&s0, &u0);
        let b = m.jacobian_b(&s0, &u0);
        let h = 1e-6;
        for j in 0..4 {
            let mut sp = s0.to_array();
            let mut sm = s0.to_array();
            sp[j] += h;
            sm[j] -= h;
            let fp = m.derivative(&State::from_array(sp), &u0).to_array();
            let fm = m.derivative(&State::from_array(sm), &u0).to_array();
            for i in 0..4 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!(
                    (fd - a[i][j]).abs() < 1e-6,
                    "A[{i}][{j}] {fd} vs {}",
                    a[i][j]
                );
            }
        }
        for j in 0..2 {
            let du = |k: f64| {
                let mut u = u0;
                if j == 0 {
                    u.delta_f_rad += k
                } else {
                    u.accel_mps2 += k
                }
                m.derivative(&s0, &u).to_array()
            };
            let (fp, fm) = (du(h), du(-h));
            for i in 0..4 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!(
                    (fd - b[i][j]).abs() < 1e-6,
                    "B[{i}][{j}] {fd} vs {}",
                    b[i][j]
                );
            }
        }
    }

    #[test]
    fn fast_derivative_matches_eq_10_literally() {
        let m = KinematicBicycle::paper();
        for &(d, psi) in &[(0.0, 0.3), (0.3, -2.0), (-0.35, 4.0)] {
            let s = State::new(0.0, 0.0, 8.0, psi);
            let u = Inputs::new(d, 0.7);
            let beta = (m.lr_m * d.tan() / m.wheelbase_m).atan();
            let lit = [
                8.0 * (psi + beta).cos(),
                8.0 * (psi + beta).sin(),
                0.7,
                8.0 * beta.cos() / m.wheelbase_m * d.tan(),
            ];
            let f = m.derivative(&s, &u).to_array();
            for i in 0..4 {
                assert!(
                    (f[i] - lit[i]).abs() < 1e-12,
                    "component {i}: {} vs {}",
                    f[i],
                    lit[i]
                );
            }
        }
    }

    #[test]
    fn rk4_follows_a_circle_of_the_right_radius() {
        // Constant steering: the centre of mass moves on a circle of radius L / (tan d cos beta).
        let m = KinematicBicycle::paper();
        let d = 0.1_f64;
        let beta = m.slip_rad(d);
        let radius = m.wheelbase_m / (d.tan() * beta.cos());
        let mut s = State::new(0.0, 0.0, 10.0, 0.0);
        let u = Inputs::new(d, 0.0);
        let dt = 1e-3;
        let (cx, cy) = (-radius * beta.sin(), radius * beta.cos());
        for _ in 0..20_000 {
            s = m.rk4_step(&s, &u, dt);
            let r = ((s.x_m - cx).powi(2) + (s.y_m - cy).powi(2)).sqrt();
            assert!((r - radius).abs() < 1e-8, "radius drifted: {r} vs {radius}");
        }
    }
}
