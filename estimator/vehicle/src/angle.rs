//! Heading helpers: wrapping an angle to a half-open interval, and unwrapping an angle to the
//! turn nearest a reference (so that a sequence of headings has no 2 pi jumps).
//!
//! Every wrap returns a value inside its documented half-open interval for every finite input,
//! including the floats just outside a boundary, where `rem_euclid` alone would round onto the
//! excluded end. A non-finite input gives NaN.

use std::f64::consts::{PI, TAU};

/// `value` reduced into `[low, low + period)`.
#[inline]
fn wrap_into(value: f64, low: f64, period: f64) -> f64 {
    let r = (value - low).rem_euclid(period) + low;
    // rem_euclid of a tiny negative number rounds up to `period` itself.
    if r >= low + period {
        r - period
    } else {
        r
    }
}

/// Wraps an angle in radians to `[-pi, pi)`.
#[inline]
pub fn wrap_pi_rad(angle_rad: f64) -> f64 {
    if (-PI..PI).contains(&angle_rad) {
        angle_rad
    } else {
        wrap_into(angle_rad, -PI, TAU)
    }
}

/// Wraps an angle in radians to `[0, 2 pi)`.
pub fn wrap_two_pi_rad(angle_rad: f64) -> f64 {
    wrap_into(angle_rad, 0.0, TAU)
}

/// Wraps an angle in degrees to `[0, 360)`.
#[inline]
pub fn wrap_360_deg(angle_deg: f64) -> f64 {
    // Fast path: observers call this every step with headings that are mostly in range already
    // (`rem_euclid` on f64 is a libm `fmod` call).
    if (0.0..360.0).contains(&angle_deg) {
        angle_deg
    } else {
        wrap_into(angle_deg, 0.0, 360.0)
    }
}

/// Wraps an angle in degrees to `[-180, 180)`.
#[inline]
pub fn wrap_180_deg(angle_deg: f64) -> f64 {
    if (-180.0..180.0).contains(&angle_deg) {
        angle_deg
    } else {
        wrap_into(angle_deg, -180.0, 360.0)
    }
}

/// `angle_rad` moved by whole turns to lie within half a turn of `reference_rad`: the unwrapped
/// successor of `reference_rad` in a heading sequence.
#[inline]
pub fn unwrap_near_rad(reference_rad: f64, angle_rad: f64) -> f64 {
    reference_rad + wrap_pi_rad(angle_rad - reference_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_into_half_open_intervals() {
        assert!((wrap_pi_rad(3.0 * PI) - (-PI)).abs() < 1e-12);
        assert!((wrap_pi_rad(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_two_pi_rad(-0.5) - (TAU - 0.5)).abs() < 1e-12);
        assert_eq!(wrap_360_deg(-90.0), 270.0);
        assert_eq!(wrap_180_deg(270.0), -90.0);
        assert_eq!(wrap_180_deg(180.0), -180.0);
    }

    #[test]
    fn the_floats_next_to_a_boundary_stay_inside() {
        let below = |x: f64| f64::from_bits(x.to_bits() + 1); // for negative x: one ulp further from 0
        let just_below_minus_pi = below(-PI);
        assert!(just_below_minus_pi < -PI);
        let w = wrap_pi_rad(just_below_minus_pi);
        assert!((-PI..PI).contains(&w), "{w}");
        let w = wrap_180_deg(-180.00000000000003);
        assert!((-180.0..180.0).contains(&w), "{w}");
        let w = wrap_360_deg(-1e-14);
        assert!((0.0..360.0).contains(&w), "{w}");
        let w = wrap_two_pi_rad(-1e-17);
        assert!((0.0..TAU).contains(&w), "{w}");
        for x in [PI, -PI, TAU, -TAU, 1e9, -1e9, 3.0 * PI, -3.0 * PI] {
            let w = wrap_pi_rad(x);
            assert!((-PI..PI).contains(&w), "{x} -> {w}");
        }
        assert!(wrap_pi_rad(f64::NAN).is_nan());
        assert!(wrap_180_deg(f64::INFINITY).is_nan());
    }

    #[test]
    fn unwrapping_follows_the_reference_across_turns() {
        assert!((unwrap_near_rad(10.0 * PI, 0.1) - (10.0 * PI + 0.1)).abs() < 1e-9);
        assert!((unwrap_near_rad(-0.1, TAU - 0.1) - (-0.1)).abs() < 1e-12);
        let mut prev = 0.0;
        for k in 0..1000 {
            let raw = wrap_pi_rad(k as f64 * 0.05);
            prev = unwrap_near_rad(prev, raw);
        }
        assert!((prev - 999.0 * 0.05).abs() < 1e-9);
    }
}
