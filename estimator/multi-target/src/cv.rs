//! A minimal constant-velocity Kalman filter implementing [`TrackFilter`]: state
//! `[x, y, vx, vy]`, white-noise acceleration of spectral density `q` per axis, position
//! measurements with per-axis variance `r`, started from a two-point start with the exact
//! covariance of the two-point velocity (`linear` holds the algebra).
//!
//! The [`crate::Tracker`] runs it for its **tentative** tracks (whatever the factory's filter):
//! a new track's velocity is known only from two detections, and a filter started from that
//! state without that covariance (the project's estimators reset to a generic, wide initial
//! covariance) would gate a tentative track over tens of square metres and confirm it on
//! clutter. The tests and the bench also use it as the factory's filter.

use crate::filter::{
    Detection, Prediction, StateSpread, TrackFilter, TrackInit, TrackState, WeightedDetection,
};
use crate::linear::{cv_transition, white_accel_noise, Gauss4};

/// The constant-velocity Kalman filter (module docs).
#[derive(Debug, Clone)]
pub struct CvKalman {
    t_s: f64,
    g: Gauss4,
    q: f64,
    r: f64,
}

impl CvKalman {
    /// From a two-point start: velocity from the two points, its variance `2 r / dt^2` (plus
    /// `q dt`), its covariance with the position `r / dt`.
    pub fn from_init(init: &TrackInit, q: f64, r: f64) -> Self {
        Self {
            t_s: init.t_s,
            g: Gauss4::from_two_point(init, q, r),
            q,
            r,
        }
    }

    /// From one detection `z` at `t_s` (`linear::Gauss4::from_point`): its position with the
    /// detection's variance (`r`, or a polar detection's widest axis), the velocity zero with
    /// sigma `v_sigma_mps` per axis.
    pub fn from_point(z: &Detection, t_s: f64, q: f64, r: f64, v_sigma_mps: f64) -> Self {
        Self {
            t_s,
            g: Gauss4::from_point(z, z.position_var_max_m2(r), v_sigma_mps * v_sigma_mps),
            q,
            r,
        }
    }

    fn predicted(&self, t_s: f64) -> Gauss4 {
        let dt = (t_s - self.t_s).max(0.0);
        self.g
            .predicted(&cv_transition(dt), &white_accel_noise(self.q, dt))
    }
}

impl TrackFilter for CvKalman {
    fn predict(&self, t_s: f64) -> Prediction {
        self.predicted(t_s).prediction(self.r)
    }

    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        let mut g = self.predicted(t_s);
        if let Some(z) = detection {
            g.update(&z, self.r);
        }
        self.t_s = t_s;
        self.g = g;
        self.state()
    }

    fn update_weighted(
        &mut self,
        t_s: f64,
        hyps: &[WeightedDetection],
        weight_none: f64,
    ) -> TrackState {
        let mut g = self.predicted(t_s);
        g.pda_update(hyps, weight_none, self.r);
        self.t_s = t_s;
        self.g = g;
        self.state()
    }

    fn state(&self) -> TrackState {
        self.g.track_state()
    }

    fn spread(&self) -> Option<StateSpread> {
        Some(self.g.spread())
    }

    fn set_meas_sigma(&mut self, sigma_m: f64) {
        if sigma_m.is_finite() && sigma_m > 0.0 {
            self.r = sigma_m * sigma_m;
        }
    }

    fn fork(&self) -> Option<Self> {
        Some(self.clone())
    }
}
