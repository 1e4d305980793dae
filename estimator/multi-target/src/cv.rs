//! A minimal constant-velocity Kalman filter implementing [`TrackFilter`]: state
//! `[x, y, vx, vy]`, white-noise acceleration of spectral density `q` per axis, position
//! measurements with per-axis variance `r`, started from a two-point start with the exact
//! covariance of the two-point velocity.
//!
//! The [`crate::Tracker`] runs it for its **tentative** tracks (whatever the factory's filter):
//! a new track's velocity is known only from two detections, and a filter started from that
//! state without that covariance (the project's estimators reset to a generic, wide initial
//! covariance) would gate a tentative track over tens of square metres and confirm it on
//! clutter. The tests and the bench also use it as the factory's filter.

#![allow(clippy::needless_range_loop)] // matrix indices read best as indices

use crate::filter::{Detection, Prediction, TrackFilter, TrackInit, TrackState};

type M4 = [[f64; 4]; 4];

/// The constant-velocity Kalman filter (module docs).
#[derive(Debug, Clone)]
pub struct CvKalman {
    t_s: f64,
    s: [f64; 4],
    p: M4,
    q: f64,
    r: f64,
}

impl CvKalman {
    /// From a two-point start: velocity from the two points, its variance `2 r / dt^2` (plus
    /// `q dt`), its covariance with the position `r / dt`.
    pub fn from_init(init: &TrackInit, q: f64, r: f64) -> Self {
        let dt = init.t_s - init.first_t_s;
        let (vx, vy) = (
            (init.second.x_m - init.first.x_m) / dt,
            (init.second.y_m - init.first.y_m) / dt,
        );
        let pv = 2.0 * r / (dt * dt) + q * dt;
        let pc = r / dt;
        let p = [
            [r, 0.0, pc, 0.0],
            [0.0, r, 0.0, pc],
            [pc, 0.0, pv, 0.0],
            [0.0, pc, 0.0, pv],
        ];
        Self {
            t_s: init.t_s,
            s: [init.second.x_m, init.second.y_m, vx, vy],
            p,
            q,
            r,
        }
    }

    fn predicted(&self, t_s: f64) -> ([f64; 4], M4) {
        let dt = (t_s - self.t_s).max(0.0);
        let s = [
            self.s[0] + dt * self.s[2],
            self.s[1] + dt * self.s[3],
            self.s[2],
            self.s[3],
        ];
        let mut f = [[0.0; 4]; 4];
        for (i, row) in f.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        f[0][2] = dt;
        f[1][3] = dt;
        let mut fp = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                fp[i][j] = (0..4).map(|k| f[i][k] * self.p[k][j]).sum();
            }
        }
        let mut p = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                p[i][j] = (0..4).map(|k| fp[i][k] * f[j][k]).sum();
            }
        }
        let (d3, d2) = (self.q * dt.powi(3) / 3.0, self.q * dt * dt / 2.0);
        for a in 0..2 {
            p[a][a] += d3;
            p[a][a + 2] += d2;
            p[a + 2][a] += d2;
            p[a + 2][a + 2] += self.q * dt;
        }
        (s, p)
    }
}

impl TrackFilter for CvKalman {
    fn predict(&self, t_s: f64) -> Prediction {
        let (s, p) = self.predicted(t_s);
        Prediction {
            x_m: s[0],
            y_m: s[1],
            innovation_cov_m2: Some([[p[0][0] + self.r, p[0][1]], [p[1][0], p[1][1] + self.r]]),
        }
    }

    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        let (mut s, mut p) = self.predicted(t_s);
        if let Some(z) = detection {
            let (a, b, c) = (p[0][0] + self.r, p[0][1], p[1][1] + self.r);
            let det = a * c - b * b;
            let si = [[c / det, -b / det], [-b / det, a / det]];
            // K = P H^T S^-1 (4x2).
            let mut k = [[0.0; 2]; 4];
            for (i, ki) in k.iter_mut().enumerate() {
                for j in 0..2 {
                    ki[j] = p[i][0] * si[0][j] + p[i][1] * si[1][j];
                }
            }
            let y = [z.x_m - s[0], z.y_m - s[1]];
            for i in 0..4 {
                s[i] += k[i][0] * y[0] + k[i][1] * y[1];
            }
            let mut np = p;
            for i in 0..4 {
                for j in 0..4 {
                    np[i][j] -= k[i][0] * p[0][j] + k[i][1] * p[1][j];
                }
            }
            p = np;
        }
        self.t_s = t_s;
        self.s = s;
        self.p = p;
        self.state()
    }

    fn state(&self) -> TrackState {
        TrackState {
            x_m: self.s[0],
            y_m: self.s[1],
            v_mps: self.s[2].hypot(self.s[3]),
            psi_rad: self.s[3].atan2(self.s[2]),
        }
    }
}
