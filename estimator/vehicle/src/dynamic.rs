//! Linear-tyre dynamic bicycle: a truth model with tyre slip, used to test estimators against a
//! plant that is *not* their own kinematic model (scenario field `"model": "dynamic"`).
//!
//! States (body frame velocities, world frame pose): `X, Y` \[m\], `psi` yaw \[rad\], `vx, vy` \[m/s\]
//! along and across the body axis, `r` yaw rate \[rad/s\]. Inputs are the same as for the kinematic
//! model: front steer `delta_f` and a longitudinal acceleration command `a`.
//!
//! Equations (lf = L - lr, from the scenario's vehicle block, both scaled by `lt_scale`):
//!
//! ```text
//! alpha_f = delta_f - atan((vy + lf r) / vx)      alpha_r = -atan((vy - lr r) / vx)
//! Fyf = Cf alpha_f                                Fyr = Cr alpha_r          (linear tyres)
//! X'  = vx cos psi - vy sin psi                   Y'  = vx sin psi + vy cos psi
//! psi' = r
//! vx' = a + r vy - Fyf sin(delta_f) / m
//! vy' = (Fyf cos(delta_f) + Fyr) / m - r vx
//! r'  = (lf Fyf cos(delta_f) - lr Fyr) / Iz
//! ```
//!
//! `a` is the acceleration the drive/brake force would give along the body axis; with steering the
//! front lateral force also slows the car a little (the `Fyf sin(delta_f)` term), so `V` is not
//! exactly the integral of `a` as in the kinematic model. The truth reported to the rest of the
//! project is `V = hypot(vx, vy)` and `psi = yaw` (paper-scenarios.json notes).
//!
//! **Low-speed guard.** The slip angles divide by `vx`, so the tyre model is singular as the car
//! stops (and its lateral time constant `m vx / (Cf + Cr)` goes to zero). Below
//! [`LOW_SPEED_FULL_DYNAMIC_MPS`] the lateral states are blended towards the kinematic (no-slip)
//! values `vy_kin = vx lr tan(delta_f) / L`, `r_kin = vx tan(delta_f) / L` by a first-order
//! relaxation with time constant [`LOW_SPEED_RELAX_S`]; the blend weight of the tyre model goes
//! linearly from 1 at [`LOW_SPEED_FULL_DYNAMIC_MPS`] to 0 at [`LOW_SPEED_KINEMATIC_MPS`], and
//! the slip angles use `max(vx, LOW_SPEED_KINEMATIC_MPS)`. The derivative is continuous, never
//! divides by zero, and at standstill or reversing the model behaves like the kinematic one. With
//! the default parameters RK4 is stable for steps up to about 1 ms at every speed.

use crate::model::{Inputs, State};

/// Above this forward speed the pure linear-tyre model is used.
pub const LOW_SPEED_FULL_DYNAMIC_MPS: f64 = 1.0;
/// Below this forward speed the lateral states only relax towards the kinematic values.
pub const LOW_SPEED_KINEMATIC_MPS: f64 = 0.5;
/// Time constant of the low-speed relaxation towards the kinematic lateral states.
pub const LOW_SPEED_RELAX_S: f64 = 0.05;

/// Mass, yaw inertia and axle cornering stiffnesses (scenario block `"dynamic"`).
///
/// Defaults are a mid-size car: 1500 kg, 2500 kg m^2, Cf = 80 000 N/rad and Cr = 100 000 N/rad
/// (per axle). With the paper's lf = 1.35 m, lr = 1.45 m this gives an understeer gradient
/// `K = m/L (lr/Cf - lf/Cr)` of 2.48e-3 rad/(m/s^2) (0.14 deg per m/s^2), i.e. a steady yaw rate
/// 17 % below the kinematic one at 15 m/s.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Yaw moment of inertia about the centre of mass, kg m^2.
    pub yaw_inertia_kgm2: f64,
    /// Front axle cornering stiffness, N/rad.
    pub cf_n_per_rad: f64,
    /// Rear axle cornering stiffness, N/rad.
    pub cr_n_per_rad: f64,
}

impl Default for DynamicParams {
    fn default() -> Self {
        Self {
            mass_kg: 1500.0,
            yaw_inertia_kgm2: 2500.0,
            cf_n_per_rad: 80_000.0,
            cr_n_per_rad: 100_000.0,
        }
    }
}

impl DynamicParams {
    /// Name and value of the first parameter that is not finite and positive, if any.
    pub fn first_invalid(&self) -> Option<(&'static str, f64)> {
        [
            ("mass_kg", self.mass_kg),
            ("yaw_inertia_kgm2", self.yaw_inertia_kgm2),
            ("cf_n_per_rad", self.cf_n_per_rad),
            ("cr_n_per_rad", self.cr_n_per_rad),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v > 0.0))
    }
}

/// State of the dynamic bicycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DynState {
    /// X position of the centre of mass, m.
    pub x_m: f64,
    /// Y position of the centre of mass, m.
    pub y_m: f64,
    /// Heading (yaw angle), rad.
    pub psi_rad: f64,
    /// Longitudinal velocity in the body frame, m/s.
    pub vx_mps: f64,
    /// Lateral velocity in the body frame, m/s.
    pub vy_mps: f64,
    /// Yaw rate, rad/s.
    pub r_radps: f64,
}

impl DynState {
    /// Start from a kinematic initial state: `vx = V`, `vy = r = 0`, yaw = psi.
    pub fn from_initial(s: &State) -> Self {
        Self {
            x_m: s.x_m,
            y_m: s.y_m,
            psi_rad: s.psi_rad,
            vx_mps: s.v_mps,
            vy_mps: 0.0,
            r_radps: 0.0,
        }
    }

    /// The truth as the rest of the project sees it: `V = hypot(vx, vy)`, `psi = yaw`.
    pub fn to_state(&self) -> State {
        State::new(
            self.x_m,
            self.y_m,
            self.vx_mps.hypot(self.vy_mps),
            self.psi_rad,
        )
    }

    /// Every field is finite.
    pub fn is_finite(&self) -> bool {
        [
            self.x_m,
            self.y_m,
            self.psi_rad,
            self.vx_mps,
            self.vy_mps,
            self.r_radps,
        ]
        .iter()
        .all(|v| v.is_finite())
    }

    #[inline]
    fn axpy(&self, k: f64, d: &DynState) -> DynState {
        DynState {
            x_m: self.x_m + k * d.x_m,
            y_m: self.y_m + k * d.y_m,
            psi_rad: self.psi_rad + k * d.psi_rad,
            vx_mps: self.vx_mps + k * d.vx_mps,
            vy_mps: self.vy_mps + k * d.vy_mps,
            r_radps: self.r_radps + k * d.r_radps,
        }
    }
}

/// Geometry and parameters of the dynamic bicycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicBicycle {
    /// Front axle to centre of mass.
    pub lf_m: f64,
    /// Rear axle to centre of mass.
    pub lr_m: f64,
    /// Mass, inertia and tyre stiffnesses.
    pub params: DynamicParams,
}

impl DynamicBicycle {
    /// From the kinematic geometry (`L`, `lr`) and the dynamic parameters.
    pub fn new(wheelbase_m: f64, lr_m: f64, params: DynamicParams) -> Self {
        Self {
            lf_m: wheelbase_m - lr_m,
            lr_m,
            params,
        }
    }

    /// The state derivative, low-speed guard included (module docs).
    #[inline]
    pub fn derivative(&self, s: &DynState, u: &Inputs) -> DynState {
        let p = &self.params;
        let (lf, lr) = (self.lf_m, self.lr_m);
        let wheelbase = lf + lr;
        let (sin_psi, cos_psi) = s.psi_rad.sin_cos();
        let (vx, vy, r) = (s.vx_mps, s.vy_mps, s.r_radps);
        let delta = u.delta_f_rad;

        let w = ((vx - LOW_SPEED_KINEMATIC_MPS)
            / (LOW_SPEED_FULL_DYNAMIC_MPS - LOW_SPEED_KINEMATIC_MPS))
            .clamp(0.0, 1.0);

        let (mut vx_dot, mut vy_dot, mut r_dot) = (0.0, 0.0, 0.0);
        if w > 0.0 {
            let vx_slip = vx.max(LOW_SPEED_KINEMATIC_MPS);
            let alpha_f = delta - ((vy + lf * r) / vx_slip).atan();
            let alpha_r = -((vy - lr * r) / vx_slip).atan();
            let fyf = p.cf_n_per_rad * alpha_f;
            let fyr = p.cr_n_per_rad * alpha_r;
            let (sin_d, cos_d) = delta.sin_cos();
            vx_dot += w * (u.accel_mps2 + r * vy - fyf * sin_d / p.mass_kg);
            vy_dot += w * ((fyf * cos_d + fyr) / p.mass_kg - r * vx);
            r_dot += w * ((lf * fyf * cos_d - lr * fyr) / p.yaw_inertia_kgm2);
        }
        if w < 1.0 {
            let k = vx * delta.tan() / wheelbase;
            let vy_kin = lr * k;
            let r_kin = k;
            vx_dot += (1.0 - w) * u.accel_mps2;
            vy_dot += (1.0 - w) * (vy_kin - vy) / LOW_SPEED_RELAX_S;
            r_dot += (1.0 - w) * (r_kin - r) / LOW_SPEED_RELAX_S;
        }
        DynState {
            x_m: vx * cos_psi - vy * sin_psi,
            y_m: vx * sin_psi + vy * cos_psi,
            psi_rad: r,
            vx_mps: vx_dot,
            vy_mps: vy_dot,
            r_radps: r_dot,
        }
    }

    /// One classical RK4 step of length `dt_s` from time `t_s`, inputs evaluated at the stage
    /// times (t, t+h/2, t+h).
    #[inline]
    pub fn rk4_step_with(
        &self,
        s: &DynState,
        dt_s: f64,
        mut inputs_at: impl FnMut(f64) -> Inputs,
        t_s: f64,
    ) -> DynState {
        let h = dt_s;
        let u_mid = inputs_at(t_s + 0.5 * h);
        let k1 = self.derivative(s, &inputs_at(t_s));
        let k2 = self.derivative(&s.axpy(0.5 * h, &k1), &u_mid);
        let k3 = self.derivative(&s.axpy(0.5 * h, &k2), &u_mid);
        let k4 = self.derivative(&s.axpy(h, &k3), &inputs_at(t_s + h));
        let mut sum = k1.axpy(2.0, &k2);
        sum = sum.axpy(2.0, &k3);
        sum = sum.axpy(1.0, &k4);
        s.axpy(h / 6.0, &sum)
    }

    /// Understeer gradient `K = m/L (lr/Cf - lf/Cr)` \[rad per m/s^2\]; the small-angle steady
    /// yaw rate is `r = vx delta / (L + K vx^2)`.
    pub fn understeer_gradient(&self) -> f64 {
        let p = &self.params;
        p.mass_kg / (self.lf_m + self.lr_m)
            * (self.lr_m / p.cf_n_per_rad - self.lf_m / p.cr_n_per_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car() -> DynamicBicycle {
        DynamicBicycle::new(2.8, 1.45, DynamicParams::default())
    }

    #[test]
    fn steady_yaw_rate_matches_the_understeer_formula() {
        // Constant small steer, speed held by feeding back the steering drag: the yaw rate
        // settles at vx delta / (L + K vx^2) (small-angle linear theory).
        let m = car();
        let delta = 0.01_f64;
        let mut s = DynState::from_initial(&State::new(0.0, 0.0, 15.0, 0.0));
        let dt = 1e-3;
        for k in 0..5000 {
            s = m.rk4_step_with(&s, dt, |_| Inputs::new(delta, 0.0), k as f64 * dt);
        }
        let r_theory = s.vx_mps * delta / (2.8 + m.understeer_gradient() * s.vx_mps.powi(2));
        let rel = (s.r_radps - r_theory).abs() / r_theory;
        assert!(
            rel < 2e-3,
            "r {} vs theory {r_theory} (rel {rel})",
            s.r_radps
        );
    }

    #[test]
    fn low_speed_guard_keeps_a_stopping_car_finite_and_kinematic() {
        // Brake from 3 m/s through zero to reversing with full steering: no blow-up. Then hold
        // -1 m/s (fully in the kinematic region) for 10 relaxation time constants: vy and r are
        // at the kinematic values.
        let m = car();
        let delta = 0.3_f64;
        let mut s = DynState::from_initial(&State::new(0.0, 0.0, 3.0, 0.0));
        let dt = 1e-4;
        let mut k = 0u64;
        while s.vx_mps > -1.0 {
            s = m.rk4_step_with(&s, dt, |_| Inputs::new(delta, -1.0), k as f64 * dt);
            assert!(s.is_finite(), "non-finite at step {k}: {s:?}");
            k += 1;
            assert!(k < 100_000);
        }
        let hold = (10.0 * LOW_SPEED_RELAX_S / dt) as u64;
        for _ in 0..hold {
            s = m.rk4_step_with(&s, dt, |_| Inputs::new(delta, 0.0), k as f64 * dt);
            k += 1;
        }
        let k_kin = s.vx_mps * delta.tan() / 2.8;
        // exp(-10) of the initial gap remains
        assert!(
            (s.r_radps - k_kin).abs() < 1e-3 * k_kin.abs(),
            "{s:?} vs r_kin {k_kin}"
        );
        assert!((s.vy_mps - 1.45 * k_kin).abs() < 1e-3 * (1.45 * k_kin).abs());
    }
}
