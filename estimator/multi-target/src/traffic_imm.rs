//! The traffic IMM: an interacting multiple model filter (Blom and Bar-Shalom 1988) whose modes
//! are what road vehicles do, each a linear-Gaussian model over `[x, y, vx, vy]`
//! (`linear`):
//!
//! | mode | transition | process noise | for |
//! |---|---|---|---|
//! | cruise | constant velocity | white acceleration, `cruise_accel_psd` | lane keeping at steady speed |
//! | manoeuvre | constant velocity | white acceleration, `manoeuvre_accel_psd` | braking, accelerating, lane changes |
//! | turn left / right | coordinated turn at `+-turn_rate_rad_s` | white acceleration, `turn_accel_psd` | turns through junctions |
//! | stopped | position held, velocity set to 0 | `stopped_pos_psd` on the position, `stopped_speed_sigma` on the velocity | queues at lights, jams |
//!
//! The parameters come from the physical limits of cars, not from a scene ([`TrafficMotion`]'s
//! defaults say where each comes from), and the mode changes are a continuous-time Markov chain
//! with mean sojourn times, so the filter behaves the same at every scan rate.
//!
//! One step: mix the modes' estimates through the transition probabilities over `dt`, predict
//! each mode, then update each mode with the detection (or the PDA mixture of weighted
//! detections, [`TrackFilter::update_weighted`]) and reweigh the modes by their likelihoods.
//! With weighted detections the mode likelihood is `beta_0 + sum_k beta_k N_j(z_k) / N(z_k)`,
//! `N_j` the mode's predicted density and `N` the combined one, so a miss leaves the mode
//! probabilities at their prediction and one certain detection gives the standard IMM. The
//! gate and the reported state are the moment-matched mixture.

use crate::filter::{
    Detection, FilterError, FilterFactory, Prediction, StateSpread, TrackFilter, TrackInit,
    TrackState, WeightedDetection,
};
use crate::linear::{cv_transition, white_accel_noise, Gauss4, Mat4};

/// The number of modes (module docs).
pub const N_MODES: usize = 5;

/// The modes, in their order in [`TrafficImm::mode_probabilities`].
pub const MODE_NAMES: [&str; N_MODES] =
    ["cruise", "manoeuvre", "turn-left", "turn-right", "stopped"];

const CRUISE: usize = 0;
const MANOEUVRE: usize = 1;
const TURN_LEFT: usize = 2;
const TURN_RIGHT: usize = 3;
const STOPPED: usize = 4;

/// The physical motion of road vehicles the traffic IMM assumes (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrafficMotion {
    /// Cruise: a driver holding speed and lane corrects by about 0.15 m/s^2 for about a second
    /// (`2 sigma^2 tau` = 0.045, rounded to 0.05 (m/s^2)^2/Hz); everything firmer is a
    /// manoeuvre.
    pub cruise_accel_psd_m2ps3: f64,
    /// Manoeuvre: braking and accelerating at up to 3 m/s^2 for about 2 s (comfortable to
    /// firm braking, lane changes): `2 * 3^2 * 1` = 18 (m/s^2)^2/Hz.
    pub manoeuvre_accel_psd_m2ps3: f64,
    /// The turn modes' rate: a 90 deg junction turn takes about 3 s, 0.5 rad/s.
    pub turn_rate_rad_s: f64,
    /// The turn modes' acceleration density: the turn rate and the speed through a turn vary
    /// (a turn at 0.5 rad/s and 8-14 m/s needs 4-7 m/s^2 laterally): 8 (m/s^2)^2/Hz.
    pub turn_accel_psd_m2ps3: f64,
    /// Stopped: a standing vehicle creeps by centimetres: 0.01 m^2/s of position random walk.
    pub stopped_pos_psd_m2ps: f64,
    /// Stopped: the velocity is 0 within this sigma.
    pub stopped_speed_sigma_mps: f64,
    /// Mean time spent in each mode before another begins, seconds (cruise 10 s, a manoeuvre
    /// 3 s, a turn 3 s, a stop 10 s).
    pub sojourn_s: [f64; N_MODES],
    /// Where a vehicle goes when it leaves a mode: relative weights of the other modes
    /// (cruise 0.4, manoeuvre 0.3, each turn 0.1, stopping 0.1).
    pub entry_weight: [f64; N_MODES],
    /// Mode probabilities of a new track.
    pub initial_mode_probability: [f64; N_MODES],
}

impl Default for TrafficMotion {
    fn default() -> Self {
        Self {
            cruise_accel_psd_m2ps3: 0.05,
            manoeuvre_accel_psd_m2ps3: 18.0,
            turn_rate_rad_s: 0.5,
            turn_accel_psd_m2ps3: 8.0,
            stopped_pos_psd_m2ps: 0.01,
            stopped_speed_sigma_mps: 0.1,
            sojourn_s: [10.0, 3.0, 3.0, 3.0, 10.0],
            entry_weight: [0.4, 0.3, 0.1, 0.1, 0.1],
            initial_mode_probability: [0.4, 0.3, 0.1, 0.1, 0.1],
        }
    }
}

impl TrafficMotion {
    /// Checks every parameter (finite, positive where it must be; probabilities summing to 1).
    pub fn validate(&self) -> Result<(), FilterError> {
        let bad = |what: &str| Err(FilterError(format!("traffic motion: {what}")));
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if ![
            self.cruise_accel_psd_m2ps3,
            self.manoeuvre_accel_psd_m2ps3,
            self.turn_rate_rad_s,
            self.turn_accel_psd_m2ps3,
            self.stopped_pos_psd_m2ps,
            self.stopped_speed_sigma_mps,
        ]
        .into_iter()
        .all(nonneg)
        {
            return bad("noise densities, sigmas and the turn rate must be finite and >= 0");
        }
        if !self.sojourn_s.iter().all(|&s| s.is_finite() && s > 0.0) {
            return bad("sojourn times must be finite and > 0");
        }
        if !self.entry_weight.iter().all(|&w| nonneg(w))
            || self.entry_weight.iter().sum::<f64>() <= 0.0
        {
            return bad("entry weights must be finite, >= 0 and not all 0");
        }
        let p0: f64 = self.initial_mode_probability.iter().sum();
        if !self.initial_mode_probability.iter().all(|&p| nonneg(p)) || (p0 - 1.0).abs() > 1e-9 {
            return bad("initial mode probabilities must be >= 0 and sum to 1");
        }
        Ok(())
    }

    /// The Markov chain's transition probabilities over `dt_s`: row `i` to column `j`. A mode is
    /// kept with `exp(-dt / sojourn)`; the rest goes to the other modes by their entry weights.
    pub fn transition_matrix(&self, dt_s: f64) -> [[f64; N_MODES]; N_MODES] {
        let mut m = [[0.0; N_MODES]; N_MODES];
        for (i, row) in m.iter_mut().enumerate() {
            let stay = (-dt_s / self.sojourn_s[i]).exp();
            let others: f64 = (0..N_MODES)
                .filter(|&j| j != i)
                .map(|j| self.entry_weight[j])
                .sum();
            for (j, p) in row.iter_mut().enumerate() {
                *p = if j == i {
                    stay
                } else if others > 0.0 {
                    (1.0 - stay) * self.entry_weight[j] / others
                } else {
                    0.0
                };
            }
            if others <= 0.0 {
                row[i] = 1.0;
            }
        }
        m
    }

    /// Mode `mode`'s transition `F` and process noise `Q` over `dt_s`.
    fn model(&self, mode: usize, dt_s: f64) -> (Mat4, Mat4) {
        if mode == STOPPED {
            return self.stopped_model(dt_s);
        }
        match mode {
            MANOEUVRE => (
                cv_transition(dt_s),
                white_accel_noise(self.manoeuvre_accel_psd_m2ps3, dt_s),
            ),
            TURN_LEFT | TURN_RIGHT => {
                let w = if mode == TURN_LEFT { 1.0 } else { -1.0 } * self.turn_rate_rad_s;
                (
                    turn_transition(w, dt_s),
                    white_accel_noise(self.turn_accel_psd_m2ps3, dt_s),
                )
            }
            m => {
                debug_assert_eq!(m, CRUISE, "a mode index within N_MODES");
                (
                    cv_transition(dt_s),
                    white_accel_noise(self.cruise_accel_psd_m2ps3, dt_s),
                )
            }
        }
    }

    /// The stopped mode: the position held (with a creep), the velocity set to 0.
    fn stopped_model(&self, dt_s: f64) -> (Mat4, Mat4) {
        let mut f = Mat4::identity();
        f[(2, 2)] = 0.0;
        f[(3, 3)] = 0.0;
        let mut q = Mat4::zeros();
        let pos = self.stopped_pos_psd_m2ps * dt_s;
        let vel = self.stopped_speed_sigma_mps * self.stopped_speed_sigma_mps;
        for a in 0..2 {
            q[(a, a)] = pos;
            q[(a + 2, a + 2)] = vel;
        }
        (f, q)
    }
}

/// Everything of one time step that depends only on the motion and the step: the mode
/// transition probabilities and each mode's `F` and `Q`. Every track of a scan predicts over the
/// same step, so the last one made is kept per thread ([`ModeModels::with`]) instead of being
/// made again per track (5 exponentials, 2 sines and cosines and 10 matrices each time).
#[derive(Debug, Clone, PartialEq)]
struct ModeModels {
    motion: TrafficMotion,
    dt_s: f64,
    transition: [[f64; N_MODES]; N_MODES],
    f: [Mat4; N_MODES],
    q: [Mat4; N_MODES],
}

thread_local! {
    /// The last [`ModeModels`] made on this thread.
    static LAST_MODELS: std::cell::RefCell<Option<ModeModels>> = const { std::cell::RefCell::new(None) };
}

impl ModeModels {
    fn new(motion: &TrafficMotion, dt_s: f64) -> Self {
        let models: [(Mat4, Mat4); N_MODES] = std::array::from_fn(|j| motion.model(j, dt_s));
        Self {
            motion: *motion,
            dt_s,
            transition: motion.transition_matrix(dt_s),
            f: models.map(|(f, _)| f),
            q: models.map(|(_, q)| q),
        }
    }

    /// `f` of the models of `motion` over `dt_s`: this thread's last ones if they are for the
    /// same motion and step (to the bit), else new ones, kept for the next call.
    fn with<R>(motion: &TrafficMotion, dt_s: f64, f: impl FnOnce(&ModeModels) -> R) -> R {
        LAST_MODELS.with(|cell| {
            let mut last = cell.borrow_mut();
            let fresh = matches!(&*last, Some(m)
                if m.dt_s.to_bits() == dt_s.to_bits() && m.motion == *motion);
            if !fresh {
                *last = Some(ModeModels::new(motion, dt_s));
            }
            match &*last {
                Some(m) => f(m),
                None => f(&ModeModels::new(motion, dt_s)),
            }
        })
    }
}

/// The coordinated-turn transition at the known rate `w_rad_s` (counter-clockwise positive)
/// over `dt_s`; the constant-velocity one as `w -> 0`.
pub fn turn_transition(w_rad_s: f64, dt_s: f64) -> Mat4 {
    let wt = w_rad_s * dt_s;
    if wt.abs() < 1e-9 {
        return cv_transition(dt_s);
    }
    let (s, c) = wt.sin_cos();
    let (a, b) = (s / w_rad_s, (1.0 - c) / w_rad_s);
    Mat4::new(
        1.0, 0.0, a, -b, //
        0.0, 1.0, b, a, //
        0.0, 0.0, c, -s, //
        0.0, 0.0, s, c,
    )
}

/// The traffic IMM filter (module docs).
#[derive(Debug, Clone)]
pub struct TrafficImm {
    t_s: f64,
    modes: [Gauss4; N_MODES],
    mu: [f64; N_MODES],
    motion: TrafficMotion,
    r_m2: f64,
    combined: Gauss4,
    /// The prediction [`TrackFilter::predict_for_update`] made, which the update at the same
    /// time takes instead of computing it again; cleared whenever the state changes.
    prepared: Option<Predicted>,
}

/// The prediction of every mode to one time, with the predicted mode probabilities and their
/// moment-matched mixture.
#[derive(Debug, Clone, Copy)]
struct Predicted {
    t_s: f64,
    modes: [Gauss4; N_MODES],
    c: [f64; N_MODES],
    combined: Gauss4,
}

impl TrafficImm {
    /// A filter started from a two-point start with per-axis detection variance `r_m2`.
    pub fn new(init: &TrackInit, motion: TrafficMotion, r_m2: f64) -> Self {
        let g = Gauss4::from_two_point(init, motion.manoeuvre_accel_psd_m2ps3, r_m2);
        Self {
            t_s: init.t_s,
            modes: [g; N_MODES],
            mu: motion.initial_mode_probability,
            motion,
            r_m2,
            combined: g,
            prepared: None,
        }
    }

    /// The current mode probabilities, in [`MODE_NAMES`] order.
    pub fn mode_probabilities(&self) -> [f64; N_MODES] {
        self.mu
    }

    /// Mixing and per-mode prediction to `t_s` (pure): the prepared one if it is for `t_s`.
    fn predicted(&self, t_s: f64) -> Predicted {
        match self.prepared {
            Some(p) if p.t_s.to_bits() == t_s.to_bits() => p,
            _ => self.computed(t_s),
        }
    }

    /// Mixing and per-mode prediction to `t_s`, computed.
    fn computed(&self, t_s: f64) -> Predicted {
        let dt = (t_s - self.t_s).max(0.0);
        ModeModels::with(&self.motion, dt, |m| self.mixed_and_predicted(t_s, m))
    }

    /// [`TrafficImm::computed`] with the mode models of its time step.
    fn mixed_and_predicted(&self, t_s: f64, models: &ModeModels) -> Predicted {
        let pi = &models.transition;
        let mut c = [0.0; N_MODES];
        for (j, cj) in c.iter_mut().enumerate() {
            *cj = (0..N_MODES).map(|i| pi[i][j] * self.mu[i]).sum();
        }
        let mut modes = self.modes;
        for (j, out) in modes.iter_mut().enumerate() {
            let mut w = [0.0; N_MODES];
            for (i, wi) in w.iter_mut().enumerate() {
                if c[j] > 0.0 {
                    *wi = pi[i][j] * self.mu[i] / c[j];
                }
            }
            let mixed = if c[j] > 0.0 {
                Gauss4::mixture(&self.modes, &w)
            } else {
                self.combined
            };
            *out = mixed.predicted(&models.f[j], &models.q[j]);
        }
        let combined = Gauss4::mixture(&modes, &c);
        Predicted {
            t_s,
            modes,
            c,
            combined,
        }
    }

    /// Updates every mode with the weighted detections and reweighs the modes (module docs).
    fn commit(&mut self, t_s: f64, mut p: Predicted, hyps: &[WeightedDetection], weight_none: f64) {
        let total = weight_none + hyps.iter().map(|h| h.weight).sum::<f64>();
        let mut mu = p.c;
        if !hyps.is_empty() && total > 0.0 && total.is_finite() {
            // Each mode's likelihood, its terms added in the order of the detections.
            let mut lik = [weight_none / total; N_MODES];
            for h in hyps {
                let Some(llc) = p.combined.log_likelihood(&h.detection, self.r_m2) else {
                    continue;
                };
                for (lik_j, g) in lik.iter_mut().zip(&p.modes) {
                    if let Some(llj) = g.log_likelihood(&h.detection, self.r_m2) {
                        *lik_j += h.weight / total * (llj - llc).min(50.0).exp();
                    }
                }
            }
            for ((mu_j, lik_j), g) in mu.iter_mut().zip(lik).zip(&mut p.modes) {
                *mu_j *= lik_j;
                g.pda_update(hyps, weight_none, self.r_m2);
            }
            let sum: f64 = mu.iter().sum();
            if sum > 0.0 && sum.is_finite() {
                mu.iter_mut().for_each(|m| *m /= sum);
            } else {
                mu = p.c;
            }
        }
        // Keep every mode reachable (a probability of exactly 0 never recovers).
        for m in &mut mu {
            *m = m.max(1e-9);
        }
        let sum: f64 = mu.iter().sum();
        mu.iter_mut().for_each(|m| *m /= sum);
        self.combined = Gauss4::mixture(&p.modes, &mu);
        self.t_s = t_s;
        self.modes = p.modes;
        self.mu = mu;
        self.prepared = None;
    }
}

impl TrackFilter for TrafficImm {
    fn predict(&self, t_s: f64) -> Prediction {
        self.predicted(t_s).combined.prediction(self.r_m2)
    }

    fn predict_for_update(&mut self, t_s: f64) -> Prediction {
        let p = self.predicted(t_s);
        self.prepared = Some(p);
        p.combined.prediction(self.r_m2)
    }

    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        let hyps: Vec<WeightedDetection> = detection
            .map(|detection| WeightedDetection {
                detection,
                weight: 1.0,
            })
            .into_iter()
            .collect();
        let none = if hyps.is_empty() { 1.0 } else { 0.0 };
        self.update_weighted(t_s, &hyps, none)
    }

    fn update_weighted(
        &mut self,
        t_s: f64,
        hyps: &[WeightedDetection],
        weight_none: f64,
    ) -> TrackState {
        let p = self.predicted(t_s);
        self.commit(t_s, p, hyps, weight_none);
        self.state()
    }

    fn state(&self) -> TrackState {
        self.combined.track_state()
    }

    fn spread(&self) -> Option<StateSpread> {
        Some(self.combined.spread())
    }

    fn set_meas_sigma(&mut self, sigma_m: f64) {
        if sigma_m.is_finite() && sigma_m > 0.0 {
            self.r_m2 = sigma_m * sigma_m;
        }
    }

    fn fork(&self) -> Option<Self> {
        Some(self.clone())
    }
}

/// Makes a [`TrafficImm`] per new track, for detections of per-axis sigma `meas_sigma_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrafficImmFactory {
    /// The motion model (modes, their noise and switching).
    pub motion: TrafficMotion,
    /// Per-axis detection noise sigma, m.
    pub meas_sigma_m: f64,
}

impl TrafficImmFactory {
    /// The factory with [`TrafficMotion::default`]; refuses a sigma that is not finite and > 0.
    pub fn new(meas_sigma_m: f64) -> Result<Self, FilterError> {
        if !(meas_sigma_m.is_finite() && meas_sigma_m > 0.0) {
            return Err(FilterError(format!(
                "traffic IMM: meas_sigma_m must be finite and > 0, got {meas_sigma_m}"
            )));
        }
        Ok(Self {
            motion: TrafficMotion::default(),
            meas_sigma_m,
        })
    }
}

impl FilterFactory for TrafficImmFactory {
    type Filter = TrafficImm;
    fn create(&self, init: &TrackInit) -> Result<TrafficImm, FilterError> {
        self.motion.validate()?;
        Ok(TrafficImm::new(
            init,
            self.motion,
            self.meas_sigma_m * self.meas_sigma_m,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start(v_mps: f64, dt: f64) -> TrackInit {
        TrackInit::two_point(
            Detection::new(0.0, 0.0),
            0.0,
            Detection::new(v_mps * dt, 0.0),
            dt,
        )
    }

    #[test]
    fn the_transition_rows_are_distributions_at_every_rate() {
        let m = TrafficMotion::default();
        assert!(m.validate().is_ok());
        for dt in [0.0, 0.01, 0.1, 1.0, 100.0] {
            for row in m.transition_matrix(dt) {
                assert!(
                    (row.iter().sum::<f64>() - 1.0).abs() < 1e-12,
                    "dt {dt}: {row:?}"
                );
                assert!(row.iter().all(|&p| (0.0..=1.0).contains(&p)));
            }
        }
        assert_eq!(m.transition_matrix(0.0)[2][2], 1.0);
    }

    #[test]
    fn a_quarter_turn_of_the_turn_model_turns_the_velocity_by_90_degrees() {
        let w = 0.5;
        let f = turn_transition(w, std::f64::consts::FRAC_PI_2 / w);
        let x = f * crate::linear::Vec4::new(0.0, 0.0, 10.0, 0.0);
        // Radius 20 m: ends at (20, 20) heading +y.
        assert!(
            (x[0] - 20.0).abs() < 1e-9 && (x[1] - 20.0).abs() < 1e-9,
            "{x:?}"
        );
        assert!(x[2].abs() < 1e-9 && (x[3] - 10.0).abs() < 1e-9);
    }

    /// A car at 12 m/s brakes at 3 m/s^2 to a stop and stands; noiseless detections at 10 Hz.
    #[test]
    fn a_braking_car_ends_in_the_stopped_mode_without_overshoot() {
        let r = 0.25;
        let mut f = TrafficImm::new(&start(12.0, 0.1), TrafficMotion::default(), r);
        let (mut x, mut v) = (1.2, 12.0);
        for k in 2..120 {
            let t = f64::from(k) * 0.1;
            v = (v - 3.0 * 0.1_f64).max(0.0);
            x += v * 0.1;
            f.update(t, Some(Detection::new(x, 0.0)));
        }
        let s = f.state();
        assert!((s.x_m - x).abs() < 0.1, "x {} vs {x}", s.x_m);
        assert!(s.v_mps < 0.2, "v {}", s.v_mps);
        let mu = f.mode_probabilities();
        assert!(mu[STOPPED] > 0.8, "{mu:?}");
        // Coasting a stopped car keeps it where it stands.
        let p = f.predict(13.0);
        assert!((p.x_m - x).abs() < 0.2, "{} vs {x}", p.x_m);
    }

    #[test]
    fn a_cruising_car_is_tracked_in_the_cruise_mode_and_a_miss_keeps_the_probabilities() {
        let mut f = TrafficImm::new(&start(25.0, 0.1), TrafficMotion::default(), 0.25);
        for k in 2..100 {
            let t = f64::from(k) * 0.1;
            f.update(t, Some(Detection::new(25.0 * t, 0.0)));
        }
        let mu = f.mode_probabilities();
        assert!(mu[CRUISE] > 0.5, "{mu:?}");
        assert!((f.state().v_mps - 25.0).abs() < 0.5);
        let before = f.mode_probabilities();
        let mut g = f.clone();
        g.update(10.0, None);
        let pi = TrafficMotion::default().transition_matrix(0.1);
        for (j, mu_j) in g.mode_probabilities().iter().enumerate() {
            let c: f64 = (0..N_MODES).map(|i| pi[i][j] * before[i]).sum();
            assert!((mu_j - c).abs() < 1e-6);
        }
    }

    #[test]
    fn bad_motion_parameters_are_refused() {
        let m = TrafficMotion {
            sojourn_s: [0.0; N_MODES],
            ..TrafficMotion::default()
        };
        assert!(m.validate().is_err());
        assert!(TrafficImmFactory::new(f64::NAN).is_err());
    }
}
