//! The Youla controller output observer (section 3, Figure 2), exactly as printed.
//!
//! A copy of the kinematic model is driven by an input estimate `u_c = [delta_f, a]`; the position
//! error `e = [Y_meas - Y_hat, X_meas - X_hat]` (eq 11 order) feeds three discrete observers G_c1..3
//! (designed by [`crate::youla`] at psi0 = 0, 120, 240 deg and discretised exactly at the internal
//! step), and their outputs are blended by [`crate::blend`] on the estimated heading (eq 80).
//! All three observers run every step on the same error, so that a switch finds a live state
//! (docs/errata.md).
//!
//! Per internal step `k`: `e_k` from the measurement path at the step's start and the model state,
//! `u_i,k = G_ci(e_k)` for i = 1..3, `u_c,k = sum w_i(psi_hat_k) u_i,k`, then one RK4 step of the
//! model with `u_c,k` held. Nothing bounds `delta_hat` here: the printed method has no limit, and
//! docs/errata.md records where that makes it diverge; an estimate whose `delta_hat` reaches the pole of
//! `tan` at 90 deg is flagged `DIVERGED` ([`steering_is_physical`]). The robust variant lives in
//! `ycoo_robust`.
//!
//! The discrete observers are built for a fixed step `dt_s`. An interval between radar instants
//! that is not a whole number of steps is covered by equal shorter model steps (see
//! [`crate::substep`]) while each observer still advances one of its own steps per model step.

use vehicle::{Inputs, KinematicBicycle, State};

use crate::blend::{self, BlendKind};
use crate::estimate::{Estimator, Position, StateEstimate};
use crate::lti::DiscreteObserver;
use crate::substep::{MeasurementHold, MeasurementPath, ObserverClock};
use crate::youla::{self, YoulaSpec};

/// Whether a steering estimate still describes a vehicle: finite and short of the pole of
/// `tan(delta)` at 90 deg. Beyond it the model copy's yaw rate `V cos(beta) tan(delta) / L` wraps
/// around (docs/errata.md: the printed YCOO's unbounded `delta_hat` does this under realistic noise), so
/// the estimate is flagged as diverged.
pub fn steering_is_physical(delta_f_rad: f64) -> bool {
    delta_f_rad.is_finite() && delta_f_rad.abs() < std::f64::consts::FRAC_PI_2
}

/// Why a YCOO could not be built.
#[derive(Debug, thiserror::Error)]
pub enum YcooError {
    /// The Youla design of one observer failed.
    #[error("Youla design of observer {observer} failed: {source}")]
    Design {
        /// Which observer (1-3).
        observer: usize,
        /// The design's error.
        #[source]
        source: youla::DesignError,
    },
    /// Discretising one observer failed.
    #[error("discretising observer {observer} failed: {source}")]
    Discretise {
        /// Which observer (1-3).
        observer: usize,
        /// The discretisation's error.
        #[source]
        source: crate::lti::LtiError,
    },
}

/// The YCOO of the paper.
pub struct Ycoo {
    model: KinematicBicycle,
    blend: BlendKind,
    clock: ObserverClock,
    observers: [DiscreteObserver; 3],
    s: State,
    inputs: Inputs,
    weights: [f64; 3],
    /// Run one observer alone (weight 1) instead of blending: the experiment of Tables II-IV.
    forced_observer: Option<usize>,
}

impl Ycoo {
    /// The three observers of the paper (docs/errata.md parameters) for `model`, discretised at `dt_s`.
    pub fn paper(
        model: KinematicBicycle,
        dt_s: f64,
        blend: BlendKind,
        hold: MeasurementHold,
    ) -> Result<Self, YcooError> {
        let specs = [1, 2, 3].map(|n| {
            let mut spec = YoulaSpec::paper_observer(n).expect("observers 1-3 exist");
            spec.model = model;
            spec
        });
        Self::from_specs(&specs, model, dt_s, blend, hold)
    }

    /// A YCOO from three designs (psi0 = 0, 120, 240 deg in this order).
    pub fn from_specs(
        specs: &[YoulaSpec; 3],
        model: KinematicBicycle,
        dt_s: f64,
        blend: BlendKind,
        hold: MeasurementHold,
    ) -> Result<Self, YcooError> {
        let mut built = Vec::with_capacity(3);
        for (i, spec) in specs.iter().enumerate() {
            let design = youla::design(spec).map_err(|source| YcooError::Design {
                observer: i + 1,
                source,
            })?;
            let obs = DiscreteObserver::new(&design.g_c, dt_s).map_err(|source| {
                YcooError::Discretise {
                    observer: i + 1,
                    source,
                }
            })?;
            built.push(obs);
        }
        let observers: [DiscreteObserver; 3] = match built.try_into() {
            Ok(array) => array,
            Err(_) => unreachable!("three observers were built"),
        };
        Ok(Self {
            model,
            blend,
            clock: ObserverClock::new(dt_s, hold),
            observers,
            s: State::default(),
            inputs: Inputs::ZERO,
            weights: [1.0, 0.0, 0.0],
            forced_observer: None,
        })
    }

    /// Feeds the model copy from observer `index` (0-2) alone, whatever the heading (`None`: the
    /// blend). All three observers still run on the same error.
    pub fn force_observer(&mut self, index: Option<usize>) {
        self.forced_observer = index.filter(|&i| i < 3);
    }

    fn weights_at(&self, psi_rad: f64) -> [f64; 3] {
        match self.forced_observer {
            Some(i) => {
                let mut w = [0.0; 3];
                w[i] = 1.0;
                w
            }
            None => blend::weights(self.blend, psi_rad),
        }
    }

    /// The current blended input estimate.
    pub fn inputs(&self) -> Inputs {
        self.inputs
    }

    #[inline]
    fn substep(&mut self, t_s: f64, h: f64, path: &MeasurementPath) {
        let e_yx = match path.at(t_s) {
            Some(m) => [m.y_m - self.s.y_m, m.x_m - self.s.x_m],
            None => [0.0, 0.0],
        };
        let w = self.weights_at(self.s.psi_rad);
        let mut u = [0.0; 2];
        for (obs, &wi) in self.observers.iter_mut().zip(w.iter()) {
            let ui = obs.step(e_yx);
            u[0] += wi * ui[0];
            u[1] += wi * ui[1];
        }
        self.weights = w;
        self.inputs = Inputs::new(u[0], u[1]);
        self.s = self.model.rk4_step(&self.s, &self.inputs, h);
    }
}

impl Estimator for Ycoo {
    fn reset(&mut self, init: &State, t_s: f64) {
        self.s = *init;
        self.clock.reset(t_s);
        self.inputs = Inputs::ZERO;
        for obs in &mut self.observers {
            obs.reset();
        }
        self.weights = self.weights_at(init.psi_rad);
    }

    fn step_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> StateEstimate {
        let interval = self.clock.interval_to(t_sim_s, measurement);
        interval.for_each_step(|t_s, h, path| self.substep(t_s, h, path));
        let diverged =
            crate::estimate::is_runaway(&self.s) || !steering_is_physical(self.inputs.delta_f_rad);
        interval.estimate(t_sim_s, self.s, self.inputs, self.weights, diverged)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimateStatus;

    /// Worst position and heading error after the first tenth of the run, and the largest
    /// one-step change of the steering estimate.
    fn run_circle(blend: BlendKind, delta_rad: f64, seconds: f64) -> (f64, f64, f64) {
        let model = KinematicBicycle::paper();
        let dt = 1e-4;
        let mut ycoo = Ycoo::paper(model, dt, blend, MeasurementHold::Linear).expect("design");
        let mut truth = State::new(0.0, 0.0, 10.0, 0.0);
        ycoo.reset(&truth, 0.0);
        ycoo.step_to(0.0, Some(Position::new(0.0, 0.0)));
        let u = Inputs::new(delta_rad, 0.0);
        let (mut worst_pos, mut worst_psi, mut worst_jump) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut prev_delta = 0.0;
        let n = (seconds / dt).round() as usize;
        for k in 1..=n {
            truth = model.rk4_step(&truth, &u, dt);
            let est = ycoo.step_to(k as f64 * dt, Some(Position::new(truth.x_m, truth.y_m)));
            assert!(
                !est.status.has(EstimateStatus::DIVERGED),
                "diverged at step {k}"
            );
            let jump = (est.inputs.delta_f_rad - prev_delta).abs();
            prev_delta = est.inputs.delta_f_rad;
            if k > n / 10 {
                worst_jump = worst_jump.max(jump);
                worst_pos = worst_pos.max(
                    ((est.state.x_m - truth.x_m).powi(2) + (est.state.y_m - truth.y_m).powi(2))
                        .sqrt(),
                );
                worst_psi = worst_psi.max((est.state.psi_rad - truth.psi_rad).abs());
            }
        }
        (worst_pos, worst_psi, worst_jump)
    }

    #[test]
    fn tracks_a_full_turn_with_either_blend() {
        // 0.1 rad steering at 10 m/s turns at about 0.36 rad/s: 360 deg in about 17.5 s, crossing
        // all three overlaps. Noise-free, exact initial state: the printed YCOO must stay close.
        // The paper blend's weight jumps at the overlap edges kick the steering estimate (see
        // lab::bump, which measures about 8 deg in one step); the smooth blend must not.
        let (pos_paper, psi_paper, jump_paper) = run_circle(BlendKind::Paper, 0.1, 18.0);
        let (pos_smooth, psi_smooth, jump_smooth) = run_circle(BlendKind::Smooth, 0.1, 18.0);
        for (name, pos, psi) in [
            ("paper", pos_paper, psi_paper),
            ("smooth", pos_smooth, psi_smooth),
        ] {
            assert!(pos < 0.05, "{name}: position error {pos} m");
            assert!(
                psi.to_degrees() < 1.0,
                "{name}: heading error {} deg",
                psi.to_degrees()
            );
        }
        assert!(
            jump_paper.to_degrees() > 1.0,
            "paper blend: largest steering step {} deg",
            jump_paper.to_degrees()
        );
        assert!(
            jump_smooth < jump_paper / 100.0,
            "smooth {jump_smooth} rad vs paper {jump_paper} rad per step"
        );
    }
}
