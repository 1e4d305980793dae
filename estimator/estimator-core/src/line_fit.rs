//! The least-squares straight line through timed positions: how an estimator that cannot see
//! heading and speed in one sample acquires them from its first samples (the tracker's start-up,
//! the robust YCOO's acquisition and re-acquisition).

use vehicle::angle::unwrap_near_rad;
use vehicle::State;

use crate::estimate::Position;

/// A least-squares straight line through timed positions (`vx`, `vy` in m/s, means at `t_mean`).
#[derive(Debug, Clone, Copy)]
pub struct LineFit {
    pub t_mean: f64,
    pub x_mean: f64,
    pub y_mean: f64,
    pub vx: f64,
    pub vy: f64,
    pub span_s: f64,
    pub n: usize,
}

impl LineFit {
    pub fn of(pts: &[(f64, Position)]) -> Option<LineFit> {
        let n = pts.len();
        if n < 2 {
            return None;
        }
        let nf = n as f64;
        let t_mean = pts.iter().map(|p| p.0).sum::<f64>() / nf;
        let x_mean = pts.iter().map(|p| p.1.x_m).sum::<f64>() / nf;
        let y_mean = pts.iter().map(|p| p.1.y_m).sum::<f64>() / nf;
        let stt: f64 = pts.iter().map(|p| (p.0 - t_mean).powi(2)).sum();
        if stt.is_nan() || stt <= 0.0 {
            return None;
        }
        let vx = pts
            .iter()
            .map(|p| (p.0 - t_mean) * (p.1.x_m - x_mean))
            .sum::<f64>()
            / stt;
        let vy = pts
            .iter()
            .map(|p| (p.0 - t_mean) * (p.1.y_m - y_mean))
            .sum::<f64>()
            / stt;
        let fit = LineFit {
            t_mean,
            x_mean,
            y_mean,
            vx,
            vy,
            span_s: pts[n - 1].0 - pts[0].0,
            n,
        };
        (fit.vx.is_finite() && fit.vy.is_finite()).then_some(fit)
    }

    pub fn at(&self, t_s: f64) -> (f64, f64) {
        (
            self.x_mean + self.vx * (t_s - self.t_mean),
            self.y_mean + self.vy * (t_s - self.t_mean),
        )
    }

    pub fn residual_m(&self, t_s: f64, p: Position) -> f64 {
        let (x, y) = self.at(t_s);
        (p.x_m - x).hypot(p.y_m - y)
    }

    pub fn speed_mps(&self) -> f64 {
        self.vx.hypot(self.vy)
    }

    pub fn heading_rad(&self) -> f64 {
        self.vy.atan2(self.vx)
    }

    /// The state at `t_s`; the heading is `fallback_psi_rad` when the fit shows no motion.
    /// The fitted heading is unwrapped to the turn nearest `fallback_psi_rad`.
    pub fn state_at(&self, t_s: f64, fallback_psi_rad: f64) -> State {
        let (x, y) = self.at(t_s);
        let speed = self.speed_mps();
        let psi = if speed > 0.5 {
            unwrap_near_rad(fallback_psi_rad, self.heading_rad())
        } else {
            fallback_psi_rad
        };
        State::new(x, y, speed, psi)
    }
}
