//! The error of an estimated state against the truth, computed one way everywhere (the lab, the
//! matrix, the figures and the monitor): position as the Euclidean distance in m, heading as the
//! signed difference wrapped to `[-180, 180)` deg, speed as the signed difference in m/s.

use crate::angle::wrap_180_deg;
use crate::State;

/// Estimate minus truth, per state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateError {
    /// Estimate minus truth along X.
    pub dx_m: f64,
    /// Estimate minus truth along Y.
    pub dy_m: f64,
    /// Euclidean position error (`sqrt(dx^2 + dy^2)`; not `hypot`, whose overflow guard is slow
    /// and not needed for metres).
    pub pos_m: f64,
    /// Heading error, wrapped to `[-180, 180)`.
    pub psi_deg: f64,
    /// Speed error.
    pub v_mps: f64,
}

impl StateError {
    /// `estimate` minus `truth`.
    #[inline]
    pub fn between(estimate: &State, truth: &State) -> StateError {
        let dx_m = estimate.x_m - truth.x_m;
        let dy_m = estimate.y_m - truth.y_m;
        StateError {
            dx_m,
            dy_m,
            pos_m: (dx_m * dx_m + dy_m * dy_m).sqrt(),
            psi_deg: wrap_180_deg((estimate.psi_rad - truth.psi_rad).to_degrees()),
            v_mps: estimate.v_mps - truth.v_mps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_signed_and_the_heading_wraps() {
        let truth = State::new(1.0, 2.0, 10.0, 179f64.to_radians());
        let est = State::new(4.0, 6.0, 9.5, (-179f64).to_radians());
        let e = StateError::between(&est, &truth);
        assert_eq!((e.dx_m, e.dy_m, e.pos_m), (3.0, 4.0, 5.0));
        assert!((e.psi_deg - 2.0).abs() < 1e-9);
        assert_eq!(e.v_mps, -0.5);
    }
}
