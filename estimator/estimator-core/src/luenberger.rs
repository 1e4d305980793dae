//! The baseline: the nonlinear Luenberger observer of eq 13 with the four switched gains of
//! eqs 24-27 (printed labels L1, L2, L1, L1: the last two are L3 and L4, docs/errata.md).
//!
//! `d s_hat/dt = f(s_hat, u) + L_i (y - C s_hat)`. docs/errata.md: the gains only stabilise the error
//! dynamics if their columns act on `[e_X, e_Y]` (not the `[Y, X]` order of eq 12), so that is
//! how they are applied here. Gain `i` is chosen on the estimated heading with the regions of
//! section 2.2, which overlap by 30 deg; the overlaps give hysteresis: the active gain is kept
//! while the heading stays inside its region, and only on leaving it does the observer switch to
//! the region whose centre is nearest.
//!
//! Inputs: `Zero` (the observer does not know delta_f and a, a real tracker) or `Known` (the true
//! inputs evaluated at the RK4 stage times: offline only, and what reproduces the paper's numbers).
//!
//! Time handling follows [`crate::estimate::Estimator`]: the measurement taken at a radar instant
//! is used over the interval that ends at that instant (see [`MeasurementHold`]), which is
//! integrated with RK4 in internal steps of at most `dt_s`, the correction evaluated at the stage
//! times; without a measurement the observer coasts (no correction).

use std::sync::Arc;

use vehicle::angle::wrap_360_deg;
use vehicle::{Inputs, KinematicBicycle, State};

use crate::estimate::{Estimator, Position, StateEstimate};
use crate::substep::{MeasurementHold, MeasurementPath, ObserverClock};

/// What the Luenberger observer's model copy is fed as inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LuenbergerInputs {
    /// u = 0: the observer does not know delta_f and a (a real tracker).
    #[default]
    Zero,
    /// The true inputs (offline only; reproduces the paper's numbers).
    Known,
}

/// The true inputs as a function of simulated time (offline experiments only).
pub type InputOracle = Arc<dyn Fn(f64) -> Inputs + Send + Sync>;

/// One observer gain: rows follow the state `[X, Y, V, psi]`, columns act on `[e_X, e_Y]`.
pub type Gain = [[f64; 2]; 4];

/// Eqs 24-27 as printed (with the labels corrected).
pub const PAPER_GAINS: [Gain; 4] = [
    [
        [623.0134, -1.0612e-12],
        [1.3971e-12, 1069.0838],
        [5388.3054, -5.5343e-12],
        [2.1559e-12, 1528.5641],
    ],
    [
        [1069.0849, -6.9367e-10],
        [8.7541e-11, 623.0136],
        [3.8624e-9, 5388.3040],
        [-1528.5669, 7.2656e-10],
    ],
    [
        [623.0134, 5.5367e-12],
        [2.4022e-12, 1069.0838],
        [-5388.3054, -3.3334e-11],
        [-2.0986e-12, -1528.5641],
    ],
    [
        [1069.0849, -2.7240e-14],
        [1.4141e-13, 623.0136],
        [7.1552e-12, -5388.3040],
        [1528.5669, -9.2341e-11],
    ],
];

/// Heading regions of the four gains, `[start, end]` in degrees (section 2.2).
pub const GAIN_REGIONS_DEG: [(f64, f64); 4] =
    [(-60.0, 60.0), (30.0, 150.0), (120.0, 240.0), (210.0, 330.0)];

/// Whether `psi_deg` (any value) lies in region `[start, end]` taken modulo 360.
fn in_region(psi_deg: f64, (start, end): (f64, f64)) -> bool {
    let offset = wrap_360_deg(psi_deg - start);
    offset <= end - start
}

/// Index of the region whose centre is nearest to the heading.
fn nearest_region(psi_deg: f64) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, &(start, end)) in GAIN_REGIONS_DEG.iter().enumerate() {
        let centre = 0.5 * (start + end);
        let d = vehicle::angle::wrap_180_deg(psi_deg - centre).abs();
        if d < best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// The gain-switching rule with hysteresis: keep `current` while the heading is inside its region.
pub fn select_region(current: usize, psi_deg: f64) -> usize {
    if in_region(psi_deg, GAIN_REGIONS_DEG[current]) {
        current
    } else {
        nearest_region(psi_deg)
    }
}

/// The switched Luenberger observer.
pub struct Luenberger {
    model: KinematicBicycle,
    gains: [Gain; 4],
    known_inputs: Option<InputOracle>,
    clock: ObserverClock,
    region: usize,
    s: State,
}

impl Luenberger {
    /// `known_inputs = None` is input mode `zero`.
    pub fn new(
        model: KinematicBicycle,
        dt_s: f64,
        hold: MeasurementHold,
        known_inputs: Option<InputOracle>,
    ) -> Self {
        Self {
            model,
            gains: PAPER_GAINS,
            known_inputs,
            clock: ObserverClock::new(dt_s, hold),
            region: 0,
            s: State::default(),
        }
    }

    /// Index (0-3) of the gain in use.
    pub fn active_gain(&self) -> usize {
        self.region
    }

    fn inputs_at(&self, t_s: f64) -> Inputs {
        match &self.known_inputs {
            Some(oracle) => oracle(t_s),
            None => Inputs::ZERO,
        }
    }

    fn substep(&mut self, t0: f64, h: f64, path: &MeasurementPath) {
        self.region = select_region(self.region, self.s.psi_rad.to_degrees());
        let gain = self.gains[self.region];
        let correction = |t: f64, x: &State| match path.at(t) {
            Some(m) => {
                let e = [m.x_m - x.x_m, m.y_m - x.y_m];
                State::new(
                    gain[0][0] * e[0] + gain[0][1] * e[1],
                    gain[1][0] * e[0] + gain[1][1] * e[1],
                    gain[2][0] * e[0] + gain[2][1] * e[1],
                    gain[3][0] * e[0] + gain[3][1] * e[1],
                )
            }
            None => State::default(),
        };
        let terms = match &self.known_inputs {
            Some(oracle) => [0.0, 0.5, 1.0].map(|f| self.model.input_terms(&oracle(t0 + f * h))),
            None => [self.model.input_terms(&Inputs::ZERO); 3],
        };
        self.s = self.model.rk4_step_terms(
            &self.s,
            h,
            [&terms[0], &terms[1], &terms[2]],
            |fraction, x| correction(t0 + fraction * h, x),
        );
    }
}

impl Estimator for Luenberger {
    fn reset(&mut self, init: &State, t_s: f64) {
        self.s = *init;
        self.clock.reset(t_s);
        self.region = nearest_region(init.psi_rad.to_degrees());
    }

    fn step_to(&mut self, t_sim_s: f64, measurement: Option<Position>) -> StateEstimate {
        let interval = self.clock.interval_to(t_sim_s, measurement);
        interval.for_each_step(|t_s, h, path| self.substep(t_s, h, path));
        interval.estimate(
            t_sim_s,
            self.s,
            self.inputs_at(t_sim_s),
            [0.0; 3],
            crate::estimate::is_runaway(&self.s),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimateStatus;

    #[test]
    fn regions_and_hysteresis() {
        assert!(in_region(-59.0, GAIN_REGIONS_DEG[0]));
        assert!(in_region(301.0, GAIN_REGIONS_DEG[0]));
        assert!(!in_region(61.0, GAIN_REGIONS_DEG[0]));
        assert_eq!(nearest_region(0.0), 0);
        assert_eq!(nearest_region(90.0), 1);
        assert_eq!(nearest_region(180.0), 2);
        assert_eq!(nearest_region(270.0), 3);
        // Inside the 30-60 overlap the current gain is kept, whichever it is.
        assert_eq!(select_region(0, 45.0), 0);
        assert_eq!(select_region(1, 45.0), 1);
        assert_eq!(select_region(0, 61.0), 1);
        assert_eq!(select_region(1, 29.0), 0);
    }

    #[test]
    fn the_four_gains_are_one_gain_rotated() {
        // docs/errata.md: 623 on the longitudinal error, 1069 lateral, 5388 longitudinal -> V,
        // 1528 lateral -> psi. Check gain i against the rotation of gain 1 by i * 90 deg.
        for (i, g) in PAPER_GAINS.iter().enumerate() {
            let psi = i as f64 * std::f64::consts::FRAC_PI_2;
            let (s, c) = psi.sin_cos();
            // body-frame gain on [e_lon, e_lat]: position rows in world frame.
            let body = [
                [623.0135, 0.0],
                [0.0, 1069.084],
                [5388.305, 0.0],
                [0.0, 1528.565],
            ];
            // e_lon = c e_X + s e_Y, e_lat = -s e_X + c e_Y.
            let to_body = [[c, s], [-s, c]];
            let mut expect = [[0.0; 2]; 4];
            // rows X, Y = R * (position part), rows V, psi act directly.
            let pos_body = [[body[0][0], 0.0], [0.0, body[1][1]]];
            let rot = [[c, -s], [s, c]];
            for r in 0..2 {
                for col in 0..2 {
                    let mut acc = 0.0;
                    for k in 0..2 {
                        for m in 0..2 {
                            acc += rot[r][k] * pos_body[k][m] * to_body[m][col];
                        }
                    }
                    expect[r][col] = acc;
                }
            }
            for col in 0..2 {
                expect[2][col] = body[2][0] * to_body[0][col];
                expect[3][col] = body[3][1] * to_body[1][col];
            }
            for r in 0..4 {
                for col in 0..2 {
                    assert!(
                        (g[r][col] - expect[r][col]).abs() < 0.01,
                        "gain {} [{r}][{col}]: {} vs {}",
                        i + 1,
                        g[r][col],
                        expect[r][col]
                    );
                }
            }
        }
    }

    #[test]
    fn converges_from_an_offset_on_a_straight_line() {
        let model = KinematicBicycle::paper();
        let mut obs = Luenberger::new(model, 1e-4, MeasurementHold::Linear, None);
        let truth0 = State::new(0.0, 0.0, 10.0, 0.3);
        obs.reset(&State::new(0.5, -0.5, 8.0, 0.2), 0.0);
        let mut truth = truth0;
        let dt = 1e-4;
        let mut last = StateEstimate::default();
        for k in 1..=15_000 {
            truth = model.rk4_step(&truth, &Inputs::ZERO, dt);
            last = obs.step_to(k as f64 * dt, Some(Position::new(truth.x_m, truth.y_m)));
        }
        assert!((last.state.x_m - truth.x_m).abs() < 1e-6);
        assert!((last.state.y_m - truth.y_m).abs() < 1e-6);
        assert!((last.state.v_mps - truth.v_mps).abs() < 1e-4);
        assert!((last.state.psi_rad - truth.psi_rad).abs() < 1e-6);
        assert!(last.status.has(EstimateStatus::MEASUREMENT_USED));
    }
}
