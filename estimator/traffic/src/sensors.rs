//! The sensors file: the roadside radars that watch a scene, each on its own pole, measuring
//! range, azimuth and range rate (Doppler) with polar noise.
//!
//! ```toml
//! [[radar]]
//! id = "north"                 # 1-32 characters of [A-Za-z0-9_.-], unique
//! x_m = 0.0                    # the radar's position in the world frame
//! y_m = 60.0
//! yaw_deg = -90.0              # its boresight, degrees counter-clockwise from +x
//! range_max_m = 120.0          # field of view: range up to this ...
//! azimuth_deg = 60.0           # ... and azimuth within +- this of the boresight (<= 180)
//! rate_hz = 20.0               # scans per second (<= 1000)
//! phase_s = 0.0                # first scan at this time, in [0, 1 / rate_hz) (default 0)
//! sigma_range_m = 0.3          # measurement noise, one sigma
//! sigma_azimuth_deg = 0.5
//! sigma_range_rate_mps = 0.1
//! p_detect = 0.95              # detection probability at range 0 ...
//! p_detect_at_range_max = 0.8  # ... falling linearly to this at range_max_m (default p_detect)
//! clutter_per_scan = 4.0       # Poisson mean, uniform in range, azimuth and range rate (default 0)
//! ```
//!
//! A detection's azimuth is measured in the radar's own frame, counter-clockwise from its
//! boresight, as a radar reports it; its range rate is the rate of change of the range (negative
//! for a vehicle approaching). Clutter is uniform over the field of view in range and azimuth,
//! and over `+-`[`CLUTTER_RANGE_RATE_MAX_MPS`] in range rate.
//!
//! Every error is `FILE:LINE:COLUMN: key: message` ([`crate::toml_place`]): a syntax error, an
//! unknown key, a wrong type, an impossible value (a rate of 0, a negative sigma, a field of view
//! over 360 degrees, a phase beyond one period) or a duplicate id. Occlusion by nearer vehicles
//! is not modelled.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;
use vehicle::angle::wrap_pi_rad;

use crate::toml_place::{PlacedError, TomlText};

/// Highest scan rate, Hz (the truth grid of the polar scans is 1 ms, [`crate::polar`]).
pub const MAX_RATE_HZ: f64 = 1000.0;
/// Half the span of clutter's range rates, m/s (faster than any road vehicle's).
pub const CLUTTER_RANGE_RATE_MAX_MPS: f64 = 40.0;
/// Longest sensor id.
pub const MAX_ID_CHARS: usize = 32;

/// One polar radar of a sensors file (module docs), angles in radians.
#[derive(Debug, Clone, PartialEq)]
pub struct PolarRadar {
    /// The radar's id (1-32 characters of `[A-Za-z0-9_.-]`, unique in its file).
    pub id: String,
    /// X of the radar, m.
    pub x_m: f64,
    /// Y of the radar, m.
    pub y_m: f64,
    /// Boresight, counter-clockwise from +x, rad.
    pub yaw_rad: f64,
    /// Farthest range of the field of view, m.
    pub range_max_m: f64,
    /// Half-width of the field of view in azimuth.
    pub azimuth_half_rad: f64,
    /// Scans per second.
    pub rate_hz: f64,
    /// Time of the first scan, in `[0, 1 / rate_hz)`, s.
    pub phase_s: f64,
    /// Range noise sigma, m.
    pub sigma_range_m: f64,
    /// Azimuth noise sigma, rad.
    pub sigma_azimuth_rad: f64,
    /// Range-rate noise sigma, m/s.
    pub sigma_range_rate_mps: f64,
    /// Detection probability at range 0.
    pub p_detect: f64,
    /// Detection probability at `range_max_m` (linear in between).
    pub p_detect_at_range_max: f64,
    /// Poisson mean of clutter detections per scan.
    pub clutter_per_scan: f64,
}

/// What a radar measures of one target: range, azimuth in its own frame, range rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarMeasurement {
    /// Range, m.
    pub range_m: f64,
    /// Azimuth in the radar's frame, counter-clockwise from its boresight, rad.
    pub azimuth_rad: f64,
    /// Range rate (negative for an approaching target), m/s.
    pub range_rate_mps: f64,
}

impl PolarMeasurement {
    /// Every value is finite.
    pub fn is_finite(&self) -> bool {
        self.range_m.is_finite() && self.azimuth_rad.is_finite() && self.range_rate_mps.is_finite()
    }
}

impl PolarRadar {
    /// The scan period, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The noise-free measurement of a target at `(x_m, y_m)` moving with `(vx, vy)` m/s (the
    /// azimuth in the radar's frame; a target on the radar itself has range 0, azimuth 0).
    pub fn measure(&self, x_m: f64, y_m: f64, vx_mps: f64, vy_mps: f64) -> PolarMeasurement {
        let (dx, dy) = (x_m - self.x_m, y_m - self.y_m);
        let range_m = dx.hypot(dy);
        let range_rate_mps = if range_m > 0.0 {
            (dx * vx_mps + dy * vy_mps) / range_m
        } else {
            0.0
        };
        PolarMeasurement {
            range_m,
            azimuth_rad: wrap_pi_rad(dy.atan2(dx) - self.yaw_rad),
            range_rate_mps,
        }
    }

    /// The world position of range `range_m` at azimuth `azimuth_rad` (radar frame).
    pub fn to_world(&self, range_m: f64, azimuth_rad: f64) -> (f64, f64) {
        let a = self.yaw_rad + azimuth_rad;
        (self.x_m + range_m * a.cos(), self.y_m + range_m * a.sin())
    }

    /// Whether a measurement lies in the field of view.
    pub fn sees(&self, m: &PolarMeasurement) -> bool {
        m.range_m <= self.range_max_m && m.azimuth_rad.abs() <= self.azimuth_half_rad
    }

    /// Whether the world point `(x_m, y_m)` lies in the field of view.
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        self.sees(&self.measure(x_m, y_m, 0.0, 0.0))
    }

    /// The detection probability at `range_m` (linear from `p_detect` at 0 to
    /// `p_detect_at_range_max` at the maximum range).
    pub fn p_detect_at(&self, range_m: f64) -> f64 {
        let f = (range_m / self.range_max_m).clamp(0.0, 1.0);
        self.p_detect + (self.p_detect_at_range_max - self.p_detect) * f
    }

    /// The clutter density in measurement space, per (m x rad x m/s): clutter per scan over the
    /// field of view's range x azimuth x range-rate volume.
    pub fn clutter_density(&self) -> f64 {
        self.clutter_per_scan
            / (self.range_max_m * 2.0 * self.azimuth_half_rad * 2.0 * CLUTTER_RANGE_RATE_MAX_MPS)
    }

    /// The smallest axis-aligned box holding the field of view: `[x_min, x_max, y_min, y_max]`.
    pub fn bounding_box(&self) -> [f64; 4] {
        let mut pts = vec![(self.x_m, self.y_m)];
        let n = 64;
        for i in 0..=n {
            let a = -self.azimuth_half_rad + 2.0 * self.azimuth_half_rad * i as f64 / n as f64;
            pts.push(self.to_world(self.range_max_m, a));
        }
        // The sector's extreme points along the axes, where the arc crosses them.
        for k in 0..4 {
            let world = k as f64 * std::f64::consts::FRAC_PI_2;
            let a = wrap_pi_rad(world - self.yaw_rad);
            if a.abs() <= self.azimuth_half_rad {
                pts.push(self.to_world(self.range_max_m, a));
            }
        }
        let fold = |f: fn(f64, f64) -> f64, init: f64, pick: fn(&(f64, f64)) -> f64| {
            pts.iter().map(pick).fold(init, f)
        };
        [
            fold(f64::min, f64::INFINITY, |p| p.0),
            fold(f64::max, f64::NEG_INFINITY, |p| p.0),
            fold(f64::min, f64::INFINITY, |p| p.1),
            fold(f64::max, f64::NEG_INFINITY, |p| p.1),
        ]
    }
}

/// The radars of a sensors file, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    /// The radars, in file order.
    pub radars: Vec<PolarRadar>,
}

impl Sensors {
    /// The index of the radar `id`.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.radars.iter().position(|r| r.id == id)
    }
}

/// Why a sensors file was refused.
#[derive(Debug, thiserror::Error)]
pub enum SensorsError {
    /// The file could not be read.
    #[error("{}: cannot read the sensors file: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A syntax error or an impossible value, at its place.
    #[error(transparent)]
    Invalid(#[from] PlacedError),
}

/// Reads and checks the sensors file at `path`.
pub fn load(path: &Path) -> Result<Sensors, SensorsError> {
    let text = std::fs::read_to_string(path).map_err(|source| SensorsError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(parse(&text, path)?)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    radar: Vec<Spanned<RawRadar>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRadar {
    id: Spanned<String>,
    x_m: Spanned<f64>,
    y_m: Spanned<f64>,
    yaw_deg: Spanned<f64>,
    range_max_m: Spanned<f64>,
    azimuth_deg: Spanned<f64>,
    rate_hz: Spanned<f64>,
    phase_s: Option<Spanned<f64>>,
    sigma_range_m: Spanned<f64>,
    sigma_azimuth_deg: Spanned<f64>,
    sigma_range_rate_mps: Spanned<f64>,
    p_detect: Spanned<f64>,
    p_detect_at_range_max: Option<Spanned<f64>>,
    clutter_per_scan: Option<Spanned<f64>>,
}

/// The sensors file `text` (read from `path`, named in errors), checked (module docs).
pub fn parse(text: &str, path: &Path) -> Result<Sensors, PlacedError> {
    let file = TomlText { text, path };
    let raw: RawFile = file.deserialize()?;
    if raw.radar.is_empty() {
        return Err(file.error(0..0, "radar", "needs at least one [[radar]]"));
    }
    let mut radars: Vec<PolarRadar> = Vec::with_capacity(raw.radar.len());
    for (i, r) in raw.radar.iter().enumerate() {
        let radar = Checker { file, i }.radar(r.get_ref())?;
        if radars.iter().any(|o| o.id == radar.id) {
            let id = &r.get_ref().id;
            return Err(file.error(
                id.span(),
                &format!("radar[{i}].id"),
                format!("'{}' is the id of an earlier radar", radar.id),
            ));
        }
        radars.push(radar);
    }
    Ok(Sensors { radars })
}

/// Checks one `[[radar]]` (the `i`-th).
struct Checker<'a> {
    file: TomlText<'a>,
    i: usize,
}

impl Checker<'_> {
    /// `v` if `ok`, else an error at its place.
    fn check(&self, v: &Spanned<f64>, key: &str, ok: bool, want: &str) -> Result<f64, PlacedError> {
        let x = *v.get_ref();
        if x.is_finite() && ok {
            Ok(x)
        } else {
            Err(self.file.error(
                v.span(),
                &format!("radar[{}].{key}", self.i),
                format!("{want}, got {x}"),
            ))
        }
    }

    fn finite(&self, v: &Spanned<f64>, key: &str) -> Result<f64, PlacedError> {
        self.check(v, key, true, "must be finite")
    }

    fn positive(&self, v: &Spanned<f64>, key: &str) -> Result<f64, PlacedError> {
        self.check(v, key, *v.get_ref() > 0.0, "must be finite and > 0")
    }

    fn probability(&self, v: &Spanned<f64>, key: &str) -> Result<f64, PlacedError> {
        let x = *v.get_ref();
        self.check(v, key, x > 0.0 && x <= 1.0, "must be in (0, 1]")
    }

    fn radar(&self, r: &RawRadar) -> Result<PolarRadar, PlacedError> {
        let id = r.id.get_ref();
        let id_ok = (1..=MAX_ID_CHARS).contains(&id.chars().count())
            && id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c));
        if !id_ok {
            return Err(self.file.error(
                r.id.span(),
                &format!("radar[{}].id", self.i),
                format!("must be 1-{MAX_ID_CHARS} characters of [A-Za-z0-9_.-], got '{id}'"),
            ));
        }
        let az = *r.azimuth_deg.get_ref();
        let azimuth_deg = self.check(
            &r.azimuth_deg,
            "azimuth_deg",
            az > 0.0 && az <= 180.0,
            "the half-width must be in (0, 180] degrees (the field of view at most 360)",
        )?;
        let rate = *r.rate_hz.get_ref();
        let rate_hz = self.check(
            &r.rate_hz,
            "rate_hz",
            rate > 0.0 && rate <= MAX_RATE_HZ,
            &format!("must be in (0, {MAX_RATE_HZ}] Hz"),
        )?;
        let phase_s = match &r.phase_s {
            None => 0.0,
            Some(p) => {
                let x = *p.get_ref();
                self.check(
                    p,
                    "phase_s",
                    x >= 0.0 && x < 1.0 / rate_hz,
                    &format!("must be in [0, {}) s (one period)", 1.0 / rate_hz),
                )?
            }
        };
        let p_detect = self.probability(&r.p_detect, "p_detect")?;
        let p_detect_at_range_max = match &r.p_detect_at_range_max {
            None => p_detect,
            Some(p) => self.probability(p, "p_detect_at_range_max")?,
        };
        let clutter_per_scan = match &r.clutter_per_scan {
            None => 0.0,
            Some(c) => {
                let x = *c.get_ref();
                self.check(c, "clutter_per_scan", x >= 0.0, "must be finite and >= 0")?
            }
        };
        Ok(PolarRadar {
            id: id.clone(),
            x_m: self.finite(&r.x_m, "x_m")?,
            y_m: self.finite(&r.y_m, "y_m")?,
            yaw_rad: self.finite(&r.yaw_deg, "yaw_deg")?.to_radians(),
            range_max_m: self.positive(&r.range_max_m, "range_max_m")?,
            azimuth_half_rad: azimuth_deg.to_radians(),
            rate_hz,
            phase_s,
            sigma_range_m: self.positive(&r.sigma_range_m, "sigma_range_m")?,
            sigma_azimuth_rad: self
                .positive(&r.sigma_azimuth_deg, "sigma_azimuth_deg")?
                .to_radians(),
            sigma_range_rate_mps: self.positive(&r.sigma_range_rate_mps, "sigma_range_rate_mps")?,
            p_detect,
            p_detect_at_range_max,
            clutter_per_scan,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: &str = r#"
[[radar]]
id = "north"
x_m = 0.0
y_m = 60.0
yaw_deg = -90.0
range_max_m = 120.0
azimuth_deg = 60.0
rate_hz = 20.0
phase_s = 0.01
sigma_range_m = 0.3
sigma_azimuth_deg = 0.5
sigma_range_rate_mps = 0.1
p_detect = 0.95
p_detect_at_range_max = 0.8
clutter_per_scan = 4.0
"#;

    fn err(text: &str) -> PlacedError {
        parse(text, Path::new("s.toml")).expect_err("refused")
    }

    #[test]
    fn a_radar_reads_back_with_its_units() {
        let s = parse(ONE, Path::new("s.toml")).expect("valid");
        let r = &s.radars[0];
        assert_eq!(r.id, "north");
        assert!((r.yaw_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((r.p_detect_at(60.0) - 0.875).abs() < 1e-12);
        // A vehicle 50 m straight in front (south of the radar), driving north at 10 m/s.
        let m = r.measure(0.0, 10.0, 0.0, 10.0);
        assert!((m.range_m - 50.0).abs() < 1e-12);
        assert!(m.azimuth_rad.abs() < 1e-12);
        assert!((m.range_rate_mps + 10.0).abs() < 1e-12, "approaching");
        let (x, y) = r.to_world(m.range_m, m.azimuth_rad);
        assert!(x.abs() < 1e-9 && (y - 10.0).abs() < 1e-9);
        assert!(r.contains(0.0, 10.0) && !r.contains(0.0, 70.0));
        let b = r.bounding_box();
        assert!(b[2] < -59.9 && b[3] >= 60.0 - 1e-9, "{b:?}");
    }

    #[test]
    fn bad_values_unknown_keys_and_duplicates_are_refused_at_their_place() {
        let e = err(&ONE.replace("rate_hz = 20.0", "rate_hz = 0.0"));
        assert_eq!((e.line, e.key.as_str()), (9, "radar[0].rate_hz"), "{e}");
        let e = err(&ONE.replace("sigma_range_m = 0.3", "sigma_range_m = -0.3"));
        assert_eq!(e.key, "radar[0].sigma_range_m", "{e}");
        let e = err(&ONE.replace("azimuth_deg = 60.0", "azimuth_deg = 190.0"));
        assert_eq!(e.key, "radar[0].azimuth_deg", "{e}");
        let e = err(&ONE.replace("phase_s = 0.01", "phase_s = 0.05"));
        assert_eq!(e.key, "radar[0].phase_s", "{e}");
        let e = err(&ONE.replace("clutter_per_scan", "clutter_per_scn"));
        assert!(e.key.ends_with("clutter_per_scn"), "{e}");
        assert_eq!(e.line, 16, "{e}");
        let e = err(&format!("{ONE}{}", ONE.replace("x_m = 0.0", "x_m = 5.0")));
        assert_eq!(e.key, "radar[1].id", "{e}");
        assert!(e.message.contains("earlier radar"), "{e}");
        assert!(
            e.to_string().starts_with(&format!("s.toml:{}:", e.line)),
            "{e}"
        );
        let e = err("");
        assert!(e.key.contains("radar"), "{e}");
    }
}
