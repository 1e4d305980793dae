//! The radar's field of view: an axis-aligned rectangle, or a sector given by the radar's
//! position, a range interval and an azimuth interval. A vehicle is seen (can be detected, and
//! has a truth row) only while its position is inside; clutter is drawn uniformly over its area.
//!
//! Azimuth is measured from the +X axis, counter-clockwise, in degrees, like the heading `psi`.
//! A sector spans `azimuth_min_deg..=azimuth_max_deg` (with `azimuth_max_deg - azimuth_min_deg`
//! in `(0, 360]`), so `[-45, 45]` looks along +X and `[135, 225]` along -X.

use rand::Rng;

/// Where the radar sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FieldOfView {
    /// `x_min_m <= x <= x_max_m` and `y_min_m <= y <= y_max_m`.
    Rectangle {
        x_min_m: f64,
        x_max_m: f64,
        y_min_m: f64,
        y_max_m: f64,
    },
    /// Points at a distance in `[range_min_m, range_max_m]` from `(x_m, y_m)` and an azimuth in
    /// `[azimuth_min_deg, azimuth_max_deg]` (module docs).
    Sector {
        x_m: f64,
        y_m: f64,
        range_min_m: f64,
        range_max_m: f64,
        azimuth_min_deg: f64,
        azimuth_max_deg: f64,
    },
}

impl FieldOfView {
    /// The rectangle `[0, width_m] x [0, height_m]`.
    pub fn rectangle_from_origin(width_m: f64, height_m: f64) -> Self {
        FieldOfView::Rectangle {
            x_min_m: 0.0,
            x_max_m: width_m,
            y_min_m: 0.0,
            y_max_m: height_m,
        }
    }

    /// Why the geometry is not usable (field name, message), or `None`.
    pub fn invalid(&self) -> Option<(&'static str, String)> {
        match *self {
            FieldOfView::Rectangle {
                x_min_m,
                x_max_m,
                y_min_m,
                y_max_m,
            } => {
                for (f, v) in [
                    ("x_min_m", x_min_m),
                    ("x_max_m", x_max_m),
                    ("y_min_m", y_min_m),
                    ("y_max_m", y_max_m),
                ] {
                    if !v.is_finite() {
                        return Some((f, format!("must be finite, got {v}")));
                    }
                }
                if x_max_m <= x_min_m {
                    return Some((
                        "x_max_m",
                        format!("must be > x_min_m = {x_min_m}, got {x_max_m}"),
                    ));
                }
                if y_max_m <= y_min_m {
                    return Some((
                        "y_max_m",
                        format!("must be > y_min_m = {y_min_m}, got {y_max_m}"),
                    ));
                }
                None
            }
            FieldOfView::Sector {
                x_m,
                y_m,
                range_min_m,
                range_max_m,
                azimuth_min_deg,
                azimuth_max_deg,
            } => {
                for (f, v) in [
                    ("x_m", x_m),
                    ("y_m", y_m),
                    ("range_min_m", range_min_m),
                    ("range_max_m", range_max_m),
                    ("azimuth_min_deg", azimuth_min_deg),
                    ("azimuth_max_deg", azimuth_max_deg),
                ] {
                    if !v.is_finite() {
                        return Some((f, format!("must be finite, got {v}")));
                    }
                }
                if range_min_m < 0.0 {
                    return Some(("range_min_m", format!("must be >= 0, got {range_min_m}")));
                }
                if range_max_m <= range_min_m {
                    return Some((
                        "range_max_m",
                        format!("must be > range_min_m = {range_min_m}, got {range_max_m}"),
                    ));
                }
                let span = azimuth_max_deg - azimuth_min_deg;
                if !(span > 0.0 && span <= 360.0) {
                    return Some((
                        "azimuth_max_deg",
                        format!(
                            "azimuth_max_deg - azimuth_min_deg must be in (0, 360], got {span}"
                        ),
                    ));
                }
                None
            }
        }
    }

    /// Whether `(x_m, y_m)` is inside (boundaries included).
    #[inline]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        match *self {
            FieldOfView::Rectangle {
                x_min_m,
                x_max_m,
                y_min_m,
                y_max_m,
            } => (x_min_m..=x_max_m).contains(&x_m) && (y_min_m..=y_max_m).contains(&y_m),
            FieldOfView::Sector {
                x_m: cx,
                y_m: cy,
                range_min_m,
                range_max_m,
                azimuth_min_deg,
                azimuth_max_deg,
            } => {
                let (dx, dy) = (x_m - cx, y_m - cy);
                let r = dx.hypot(dy);
                if !(range_min_m..=range_max_m).contains(&r) {
                    return false;
                }
                let span = azimuth_max_deg - azimuth_min_deg;
                if span >= 360.0 {
                    return true;
                }
                let az = dy.atan2(dx).to_degrees();
                (az - azimuth_min_deg).rem_euclid(360.0) <= span
            }
        }
    }

    /// Area in square metres.
    pub fn area_m2(&self) -> f64 {
        match *self {
            FieldOfView::Rectangle {
                x_min_m,
                x_max_m,
                y_min_m,
                y_max_m,
            } => (x_max_m - x_min_m) * (y_max_m - y_min_m),
            FieldOfView::Sector {
                range_min_m,
                range_max_m,
                azimuth_min_deg,
                azimuth_max_deg,
                ..
            } => {
                0.5 * (azimuth_max_deg - azimuth_min_deg).to_radians()
                    * (range_max_m * range_max_m - range_min_m * range_min_m)
            }
        }
    }

    /// A point drawn uniformly over the area (two uniform draws).
    pub fn sample_uniform<R: Rng + ?Sized>(&self, rng: &mut R) -> (f64, f64) {
        match *self {
            FieldOfView::Rectangle {
                x_min_m,
                x_max_m,
                y_min_m,
                y_max_m,
            } => (
                x_min_m + (x_max_m - x_min_m) * rng.random::<f64>(),
                y_min_m + (y_max_m - y_min_m) * rng.random::<f64>(),
            ),
            FieldOfView::Sector {
                x_m,
                y_m,
                range_min_m,
                range_max_m,
                azimuth_min_deg,
                azimuth_max_deg,
            } => {
                // Uniform in area: r^2 uniform between the squared limits.
                let (r0, r1) = (range_min_m * range_min_m, range_max_m * range_max_m);
                let r = (r0 + (r1 - r0) * rng.random::<f64>()).sqrt();
                let az = (azimuth_min_deg
                    + (azimuth_max_deg - azimuth_min_deg) * rng.random::<f64>())
                .to_radians();
                (x_m + r * az.cos(), y_m + r * az.sin())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn sector_contains_wraps_azimuth_and_checks_range() {
        let s = FieldOfView::Sector {
            x_m: 0.0,
            y_m: 0.0,
            range_min_m: 10.0,
            range_max_m: 100.0,
            azimuth_min_deg: 135.0,
            azimuth_max_deg: 225.0,
        };
        assert!(s.contains(-50.0, 0.0));
        assert!(s.contains(-50.0, -40.0));
        assert!(!s.contains(50.0, 0.0));
        assert!(!s.contains(-5.0, 0.0));
        assert!(!s.contains(-101.0, 0.0));
        let a = std::f64::consts::PI / 4.0 * (100.0f64.powi(2) - 10.0f64.powi(2));
        assert!((s.area_m2() - a).abs() < 1e-9);
    }

    #[test]
    fn uniform_samples_fall_inside_with_the_right_radial_distribution() {
        let s = FieldOfView::Sector {
            x_m: 5.0,
            y_m: -3.0,
            range_min_m: 0.0,
            range_max_m: 10.0,
            azimuth_min_deg: -30.0,
            azimuth_max_deg: 60.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 20_000;
        let mut inner = 0;
        for _ in 0..n {
            let (x, y) = s.sample_uniform(&mut rng);
            assert!(s.contains(x, y), "({x}, {y})");
            if (x - 5.0).hypot(y + 3.0) < 10.0 / 2f64.sqrt() {
                inner += 1;
            }
        }
        // Half of the area lies within r_max / sqrt(2).
        let frac = inner as f64 / n as f64;
        assert!((frac - 0.5).abs() < 0.02, "{frac}");
    }
}
