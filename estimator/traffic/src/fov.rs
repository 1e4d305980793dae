//! The radar's field of view: an axis-aligned rectangle, or a sector given by the radar's
//! position, a range interval and an azimuth interval. A vehicle is seen (can be detected, and
//! has a truth row) only while its position is inside; clutter is drawn uniformly over its area.
//!
//! Azimuth is measured from the +X axis, counter-clockwise, in degrees, like the heading `psi`.
//! A sector spans `azimuth_min_deg..=azimuth_max_deg` (with `azimuth_max_deg - azimuth_min_deg`
//! in `(0, 360]`), so `[-45, 45]` looks along +X and `[135, 225]` along -X.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Where the radar sees. In a scene file ([`crate::scene_json`]) it is written as
/// `{"rectangle": {...}}` or `{"sector": {...}}` with the field names of [`Rectangle`] and
/// [`Sector`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldOfView {
    /// An axis-aligned rectangle.
    Rectangle(Rectangle),
    /// A range/azimuth sector around the radar.
    Sector(Sector),
}

/// `x_min_m <= x <= x_max_m` and `y_min_m <= y <= y_max_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rectangle {
    /// Smallest X, m.
    pub x_min_m: f64,
    /// Largest X, m.
    pub x_max_m: f64,
    /// Smallest Y, m.
    pub y_min_m: f64,
    /// Largest Y, m.
    pub y_max_m: f64,
}

/// Points at a distance in `[range_min_m, range_max_m]` from `(x_m, y_m)` and an azimuth in
/// `[azimuth_min_deg, azimuth_max_deg]` (module docs); `range_min_m` defaults to 0 in a file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sector {
    /// X of the sector's apex (the radar), m.
    pub x_m: f64,
    /// Y of the sector's apex (the radar), m.
    pub y_m: f64,
    /// Nearest range, m.
    #[serde(default)]
    pub range_min_m: f64,
    /// Farthest range, m.
    pub range_max_m: f64,
    /// Azimuth where the sector starts, degrees counter-clockwise from +x.
    pub azimuth_min_deg: f64,
    /// Azimuth where the sector ends, degrees counter-clockwise from +x.
    pub azimuth_max_deg: f64,
}

/// The first of `fields` (name, value) that is not finite, as (field name, message).
fn first_non_finite(fields: &[(&'static str, f64)]) -> Option<(&'static str, String)> {
    fields
        .iter()
        .find(|(_, v)| !v.is_finite())
        .map(|&(f, v)| (f, format!("must be finite, got {v}")))
}

impl Rectangle {
    /// Why the geometry is not usable (field name, message), or `None`.
    pub fn invalid(&self) -> Option<(&'static str, String)> {
        let &Rectangle {
            x_min_m,
            x_max_m,
            y_min_m,
            y_max_m,
        } = self;
        if let Some(e) = first_non_finite(&[
            ("x_min_m", x_min_m),
            ("x_max_m", x_max_m),
            ("y_min_m", y_min_m),
            ("y_max_m", y_max_m),
        ]) {
            return Some(e);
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

    /// Whether `(x_m, y_m)` is inside (boundaries included).
    #[inline]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        (self.x_min_m..=self.x_max_m).contains(&x_m) && (self.y_min_m..=self.y_max_m).contains(&y_m)
    }

    /// Area in square metres.
    pub fn area_m2(&self) -> f64 {
        (self.x_max_m - self.x_min_m) * (self.y_max_m - self.y_min_m)
    }

    /// A point drawn uniformly over the area (two uniform draws).
    pub fn sample_uniform<R: Rng + ?Sized>(&self, rng: &mut R) -> (f64, f64) {
        (
            self.x_min_m + (self.x_max_m - self.x_min_m) * rng.random::<f64>(),
            self.y_min_m + (self.y_max_m - self.y_min_m) * rng.random::<f64>(),
        )
    }
}

impl Sector {
    /// `azimuth_max_deg - azimuth_min_deg`.
    fn span_deg(&self) -> f64 {
        self.azimuth_max_deg - self.azimuth_min_deg
    }

    /// Why the geometry is not usable (field name, message), or `None`.
    pub fn invalid(&self) -> Option<(&'static str, String)> {
        if let Some(e) = first_non_finite(&[
            ("x_m", self.x_m),
            ("y_m", self.y_m),
            ("range_min_m", self.range_min_m),
            ("range_max_m", self.range_max_m),
            ("azimuth_min_deg", self.azimuth_min_deg),
            ("azimuth_max_deg", self.azimuth_max_deg),
        ]) {
            return Some(e);
        }
        let (range_min_m, range_max_m) = (self.range_min_m, self.range_max_m);
        if range_min_m < 0.0 {
            return Some(("range_min_m", format!("must be >= 0, got {range_min_m}")));
        }
        if range_max_m <= range_min_m {
            return Some((
                "range_max_m",
                format!("must be > range_min_m = {range_min_m}, got {range_max_m}"),
            ));
        }
        let span = self.span_deg();
        if !(span > 0.0 && span <= 360.0) {
            return Some((
                "azimuth_max_deg",
                format!("azimuth_max_deg - azimuth_min_deg must be in (0, 360], got {span}"),
            ));
        }
        None
    }

    /// Whether `(x_m, y_m)` is inside (boundaries included).
    #[inline]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        let (dx, dy) = (x_m - self.x_m, y_m - self.y_m);
        let r = dx.hypot(dy);
        if !(self.range_min_m..=self.range_max_m).contains(&r) {
            return false;
        }
        let span = self.span_deg();
        if span >= 360.0 {
            return true;
        }
        let az = dy.atan2(dx).to_degrees();
        (az - self.azimuth_min_deg).rem_euclid(360.0) <= span
    }

    /// Area in square metres.
    pub fn area_m2(&self) -> f64 {
        0.5 * self.span_deg().to_radians()
            * (self.range_max_m * self.range_max_m - self.range_min_m * self.range_min_m)
    }

    /// A point drawn uniformly over the area (two uniform draws).
    pub fn sample_uniform<R: Rng + ?Sized>(&self, rng: &mut R) -> (f64, f64) {
        // Uniform in area: r^2 uniform between the squared limits.
        let (r0, r1) = (
            self.range_min_m * self.range_min_m,
            self.range_max_m * self.range_max_m,
        );
        let r = (r0 + (r1 - r0) * rng.random::<f64>()).sqrt();
        let az = (self.azimuth_min_deg + self.span_deg() * rng.random::<f64>()).to_radians();
        (self.x_m + r * az.cos(), self.y_m + r * az.sin())
    }
}

impl FieldOfView {
    /// The rectangle `[0, width_m] x [0, height_m]`.
    pub fn rectangle_from_origin(width_m: f64, height_m: f64) -> Self {
        FieldOfView::Rectangle(Rectangle {
            x_min_m: 0.0,
            x_max_m: width_m,
            y_min_m: 0.0,
            y_max_m: height_m,
        })
    }

    /// The shape's name in a scene file.
    pub fn kind(&self) -> &'static str {
        match self {
            FieldOfView::Rectangle(_) => "rectangle",
            FieldOfView::Sector(_) => "sector",
        }
    }

    /// Why the geometry is not usable (field name, message), or `None`.
    pub fn invalid(&self) -> Option<(&'static str, String)> {
        match self {
            FieldOfView::Rectangle(r) => r.invalid(),
            FieldOfView::Sector(s) => s.invalid(),
        }
    }

    /// Whether `(x_m, y_m)` is inside (boundaries included).
    #[inline]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        match self {
            FieldOfView::Rectangle(r) => r.contains(x_m, y_m),
            FieldOfView::Sector(s) => s.contains(x_m, y_m),
        }
    }

    /// Area in square metres.
    pub fn area_m2(&self) -> f64 {
        match self {
            FieldOfView::Rectangle(r) => r.area_m2(),
            FieldOfView::Sector(s) => s.area_m2(),
        }
    }

    /// A point drawn uniformly over the area (two uniform draws).
    pub fn sample_uniform<R: Rng + ?Sized>(&self, rng: &mut R) -> (f64, f64) {
        match self {
            FieldOfView::Rectangle(r) => r.sample_uniform(rng),
            FieldOfView::Sector(s) => s.sample_uniform(rng),
        }
    }

    /// The boundary as a closed polygon (the last point joins the first; m): a rectangle's four
    /// corners, a sector's outer arc in `arc_points` points and then its inner arc back (or its
    /// apex when the nearest range is 0). For drawing the field of view.
    pub fn outline(&self, arc_points: usize) -> Vec<(f64, f64)> {
        match self {
            FieldOfView::Rectangle(r) => vec![
                (r.x_min_m, r.y_min_m),
                (r.x_max_m, r.y_min_m),
                (r.x_max_m, r.y_max_m),
                (r.x_min_m, r.y_max_m),
            ],
            FieldOfView::Sector(s) => {
                let n = arc_points.max(2);
                let arc = |range_m: f64| {
                    (0..n).map(move |i| {
                        let az = (s.azimuth_min_deg + s.span_deg() * i as f64 / (n - 1) as f64)
                            .to_radians();
                        (s.x_m + range_m * az.cos(), s.y_m + range_m * az.sin())
                    })
                };
                let mut points: Vec<(f64, f64)> = arc(s.range_max_m).collect();
                if s.range_min_m > 0.0 {
                    let inner: Vec<(f64, f64)> = arc(s.range_min_m).collect();
                    points.extend(inner.into_iter().rev());
                } else {
                    points.push((s.x_m, s.y_m));
                }
                points
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_outline_runs_along_the_boundary() {
        let r = FieldOfView::rectangle_from_origin(10.0, 5.0);
        assert_eq!(
            r.outline(8),
            [(0.0, 0.0), (10.0, 0.0), (10.0, 5.0), (0.0, 5.0)]
        );
        let sector = Sector {
            x_m: 1.0,
            y_m: 2.0,
            range_min_m: 0.0,
            range_max_m: 100.0,
            azimuth_min_deg: -45.0,
            azimuth_max_deg: 45.0,
        };
        let s = FieldOfView::Sector(sector);
        let o = s.outline(5);
        assert_eq!(o.len(), 6, "the outer arc and the apex");
        assert_eq!(o[5], (1.0, 2.0));
        for &(x, y) in &o[..5] {
            assert!(((x - 1.0).hypot(y - 2.0) - 100.0).abs() < 1e-9);
            assert!(s.contains(x - (x - 1.0) * 1e-9, y - (y - 2.0) * 1e-9));
        }
        let ring = FieldOfView::Sector(Sector {
            range_min_m: 10.0,
            ..sector
        });
        assert_eq!(ring.outline(5).len(), 10, "outer arc, inner arc back");
    }

    #[test]
    fn sector_contains_wraps_azimuth_and_checks_range() {
        let s = FieldOfView::Sector(Sector {
            x_m: 0.0,
            y_m: 0.0,
            range_min_m: 10.0,
            range_max_m: 100.0,
            azimuth_min_deg: 135.0,
            azimuth_max_deg: 225.0,
        });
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
        let s = FieldOfView::Sector(Sector {
            x_m: 5.0,
            y_m: -3.0,
            range_min_m: 0.0,
            range_max_m: 10.0,
            azimuth_min_deg: -30.0,
            azimuth_max_deg: 60.0,
        });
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
