//! The validated scene: a radar and the vehicles it watches, each vehicle a `vehicle` crate
//! [`Scenario`] (model, geometry, initial state, input profiles) plus the time it enters and,
//! optionally, the time it leaves. Also the bounds every scene obeys, whatever its source (file,
//! generator, built-in), and the scene's truth grid.
//!
//! # Time
//!
//! Scene time starts at 0. Scan `k` is at `t = k / rate_hz` for `k = 0..=floor(duration_s *
//! rate_hz)`. A vehicle's input profiles are in its own time, which is 0 when it enters: its
//! steering at scene time `t` is `delta_deg(t - t_enter_s)`. It is present while
//! `t_enter_s <= t < t_leave_s` (or until the end without `t_leave_s`), and seen when present and
//! inside the field of view.
//!
//! # Truth grid
//!
//! Truth is integrated by the scenario engine ([`vehicle::scenario::TruthStepper`], classical RK4)
//! at the step [`Scene::truth_step_s`]: the scan period divided into the fewest equal steps no
//! longer than [`MAX_TRUTH_STEP_S`] = 1e-2 s (e.g. 1e-2 s at 10 Hz, 1e-2 s at 20 Hz, 1/108 s at
//! 12 Hz). That is 100x coarser than the paper's 1e-4 s, which is what lets 10 000 vehicles run
//! in real time; for road manoeuvres (steering changing over seconds) RK4 at 1e-2 s stays within
//! a few millimetres of RK4 at 1e-4 s over a minute (1.6 mm for a generated vehicle with curves,
//! lane changes and accelerations, whose input kinks fall between steps; `tests/simulate.rs`
//! checks < 5 mm), far below the radar noise (0.3-0.5 m). A vehicle's entry is rounded
//! **up** to the truth grid (at most one step later than `t_enter_s`) so that every scan falls on
//! a step of every vehicle.

use vehicle::json_input::file_line;
use vehicle::scenario::Scenario;

use crate::fov::FieldOfView;

/// The only format tag accepted in scene files.
pub const FORMAT_TAG: &str = "scenes-v1";
/// Longest scene accepted (one day).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Most vehicles in one scene.
pub const MAX_VEHICLES: usize = 100_000;
/// Fastest radar accepted.
pub const MAX_RATE_HZ: f64 = 1_000.0;
/// Slowest radar accepted.
pub const MIN_RATE_HZ: f64 = 1e-3;
/// Most clutter detections per scan on average (the Poisson mean).
pub const MAX_CLUTTER_PER_SCAN: f64 = 100_000.0;
/// Most knots in one input profile.
pub const MAX_KNOTS_PER_PROFILE: usize = 100_000;
/// Largest scene file read (bytes).
pub const MAX_SCENE_FILE_BYTES: u64 = 256 << 20;
/// Longest truth integration step (module docs).
pub const MAX_TRUTH_STEP_S: f64 = 1e-2;
/// Largest |coordinate| of an initial position, m.
pub const MAX_POSITION_M: f64 = 1e6;
/// Largest |initial speed|, m/s.
pub const MAX_SPEED_MPS: f64 = 150.0;

/// Everything that can be wrong with a scene (file or request). Each names the origin and,
/// when known, the line and the field.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{file}: cannot read scene file: {source}")]
    Io {
        /// The file, as named in messages.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than the limit.
    #[error("{file}: scene file is {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        /// The file, as named in messages.
        file: String,
        /// Its size, bytes.
        bytes: u64,
        /// The largest size read, bytes.
        limit: u64,
    },
    /// The JSON does not parse or does not match the format.
    #[error("{file}:{line}:{column}: field `{path}`: {message}")]
    Json {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: usize,
        /// The column (1-based).
        column: usize,
        /// The field's dotted path.
        path: String,
        /// serde_json's message.
        message: String,
    },
    /// A value that parses but is not allowed (`line`: where the field's value starts).
    #[error("{}: field `{field}`: {message}", file_line(file, *line))]
    Invalid {
        /// The file, as named in messages.
        file: String,
        /// Where the field's value starts (1-based), when it is found.
        line: Option<usize>,
        /// The field's dotted path.
        field: String,
        /// What is wrong with the value.
        message: String,
    },
    /// No built-in scene has that name.
    #[error("unknown built-in scene '{name}' (available: {available})")]
    UnknownScene {
        /// The name asked for.
        name: String,
        /// The built-in scenes' names, comma-separated.
        available: String,
    },
    /// A radar rate asked for on a command line instead of the scene's, outside
    /// `(0, MAX_RATE_HZ]` ([`crate::builtin::builtin_or_file`]).
    #[error("--scene-rate-hz {rate_hz} must be in (0, {MAX_RATE_HZ}]")]
    RateOverride {
        /// The rate asked for, Hz.
        rate_hz: f64,
    },
}

impl SceneError {
    /// A validation error without a line yet (the JSON reader adds it).
    pub fn invalid(file: &str, field: impl Into<String>, message: impl Into<String>) -> Self {
        SceneError::Invalid {
            file: file.to_string(),
            line: None,
            field: field.into(),
            message: message.into(),
        }
    }
}

/// The radar that watches a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radar {
    /// The field of view: detections and clutter fall inside it.
    pub fov: FieldOfView,
    /// Scans per second.
    pub rate_hz: f64,
    /// Per-axis Gaussian noise standard deviation on X.
    pub sigma_x_m: f64,
    /// Per-axis Gaussian noise standard deviation on Y.
    pub sigma_y_m: f64,
    /// Probability that a vehicle inside the field of view is detected in a scan.
    pub p_detect: f64,
    /// Mean of the Poisson number of clutter detections per scan, uniform over the field of view.
    pub clutter_per_scan: f64,
}

impl Radar {
    /// The scan period.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Clutter detections per square metre per scan.
    pub fn clutter_density_per_m2(&self) -> f64 {
        self.clutter_per_scan / self.fov.area_m2()
    }
}

/// One vehicle of a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneVehicle {
    /// Unique in the scene; the `id` column of the truth CSV.
    pub id: u64,
    /// When it appears (its scenario time 0).
    pub t_enter_s: f64,
    /// When it disappears (`None`: at the end of the scene).
    pub t_leave_s: Option<f64>,
    /// Model, geometry, initial state and input profiles (in the vehicle's own time). Its
    /// `duration_s` is the time the vehicle is present, its `dropouts` are empty (the scene's
    /// radar decides detections) and its `name` is `vehicle <id>`.
    pub scenario: Scenario,
}

/// A validated scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The scene's name.
    pub name: String,
    /// The file it came from (or `builtin:...`, `generated:...`), for messages.
    pub origin: String,
    /// What the scene shows, if the file says.
    pub description: Option<String>,
    /// Duration, s.
    pub duration_s: f64,
    /// The radar that watches it.
    pub radar: Radar,
    /// The vehicles.
    pub vehicles: Vec<SceneVehicle>,
}

impl Scene {
    /// Number of scans, `floor(duration_s * rate_hz) + 1`.
    pub fn n_scans(&self) -> u64 {
        (self.duration_s * self.radar.rate_hz + 1e-9).floor() as u64 + 1
    }

    /// Time of scan `k`.
    pub fn scan_time_s(&self, k: u64) -> f64 {
        k as f64 / self.radar.rate_hz
    }

    /// Truth integration steps per scan period (module docs).
    pub fn truth_steps_per_scan(&self) -> u64 {
        truth_steps_per_scan(self.radar.rate_hz)
    }

    /// The truth integration step (module docs).
    pub fn truth_step_s(&self) -> f64 {
        self.radar.period_s() / self.truth_steps_per_scan() as f64
    }

    /// The vehicle's entry rounded up to the truth grid, as a grid index.
    pub fn entry_step(&self, v: &SceneVehicle) -> u64 {
        entry_step(v.t_enter_s, self.truth_step_s())
    }

    /// Checks every bound and rule of the module docs; `file` names the origin in errors. The
    /// field names are those of the file format ([`crate::scene_json`]).
    pub fn validate(&self) -> Result<(), SceneError> {
        let file = self.origin.as_str();
        let err = |field: String, message: String| Err(SceneError::invalid(file, field, message));
        if !(self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.duration_s <= MAX_DURATION_S)
        {
            return err(
                "duration_s".into(),
                format!(
                    "must be finite, > 0 and at most {MAX_DURATION_S} s, got {}",
                    self.duration_s
                ),
            );
        }
        validate_radar(&self.radar, file)?;
        if self.vehicles.len() > MAX_VEHICLES {
            return err(
                "vehicles".into(),
                format!(
                    "{} vehicles, more than the limit of {MAX_VEHICLES}",
                    self.vehicles.len()
                ),
            );
        }
        let mut ids: Vec<(u64, usize)> = self
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| (v.id, i))
            .collect();
        ids.sort_unstable();
        for w in ids.windows(2) {
            if w[0].0 == w[1].0 {
                return err(
                    format!("vehicles[{}].id", w[1].1),
                    format!(
                        "duplicate vehicle id {} (also vehicles[{}])",
                        w[1].0, w[0].1
                    ),
                );
            }
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            validate_vehicle(v, i, self.duration_s, file)?;
        }
        Ok(())
    }
}

/// Steps per scan period so that each is at most [`MAX_TRUTH_STEP_S`].
pub fn truth_steps_per_scan(rate_hz: f64) -> u64 {
    ((1.0 / rate_hz) / MAX_TRUTH_STEP_S - 1e-9).ceil().max(1.0) as u64
}

/// `t_enter_s` rounded up to the grid of step `dt_s`, as an index.
pub fn entry_step(t_enter_s: f64, dt_s: f64) -> u64 {
    (t_enter_s / dt_s - 1e-9).ceil().max(0.0) as u64
}

/// Checks a radar's bounds (module docs); `file` names the origin in errors.
pub(crate) fn validate_radar(r: &Radar, file: &str) -> Result<(), SceneError> {
    let err = |field: &str, message: String| Err(SceneError::invalid(file, field, message));
    if let Some((f, m)) = r.fov.invalid() {
        return err(&format!("radar.fov.{}.{f}", r.fov.kind()), m);
    }
    if !(r.rate_hz.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&r.rate_hz)) {
        return err(
            "radar.rate_hz",
            format!(
                "must be within [{MIN_RATE_HZ}, {MAX_RATE_HZ}] Hz, got {}",
                r.rate_hz
            ),
        );
    }
    for (i, s) in [r.sigma_x_m, r.sigma_y_m].into_iter().enumerate() {
        if !(s.is_finite() && s >= 0.0) {
            return err(
                &format!("radar.sigma_m[{i}]"),
                format!("must be finite and >= 0 m, got {s}"),
            );
        }
    }
    if !(0.0..=1.0).contains(&r.p_detect) {
        return err(
            "radar.p_detect",
            format!("must be within [0, 1], got {}", r.p_detect),
        );
    }
    if !(r.clutter_per_scan.is_finite()
        && (0.0..=MAX_CLUTTER_PER_SCAN).contains(&r.clutter_per_scan))
    {
        return err(
            "radar.clutter_per_scan",
            format!(
                "must be within [0, {MAX_CLUTTER_PER_SCAN}], got {}",
                r.clutter_per_scan
            ),
        );
    }
    Ok(())
}

/// Builds the error of a field of one vehicle: its name under `vehicles[i].` and the message.
type VehicleFieldError<'a> = dyn Fn(&str, String) -> SceneError + 'a;

/// Checks vehicle `i` of a scene of `duration_s` (module docs): its times, geometry, initial
/// state, input profiles and dynamic parameters; `file` names the origin in errors.
fn validate_vehicle(
    v: &SceneVehicle,
    i: usize,
    duration_s: f64,
    file: &str,
) -> Result<(), SceneError> {
    let invalid = |field: &str, message: String| {
        SceneError::invalid(file, format!("vehicles[{i}].{field}"), message)
    };
    validate_vehicle_times(v, duration_s, &invalid)?;
    let s = &v.scenario;
    validate_geometry(&s.vehicle, &invalid)?;
    validate_init(&s.init, &invalid)?;
    for (name, p) in [("a", &s.accel_mps2), ("delta_deg", &s.delta_deg)] {
        validate_profile(name, p, &invalid)?;
    }
    if let vehicle::scenario::TruthModel::Dynamic(params) = s.model {
        if let Some((f, val)) = params.first_invalid() {
            return Err(invalid(
                &format!("dynamic.{f}"),
                format!("must be finite and > 0, got {val}"),
            ));
        }
    }
    Ok(())
}

/// A vehicle enters within the scene's `duration_s` and leaves after it entered.
fn validate_vehicle_times(
    v: &SceneVehicle,
    duration_s: f64,
    invalid: &VehicleFieldError<'_>,
) -> Result<(), SceneError> {
    if !(v.t_enter_s.is_finite() && v.t_enter_s >= 0.0 && v.t_enter_s < duration_s) {
        return Err(invalid(
            "t_enter_s",
            format!(
                "must be finite and within [0, duration_s = {duration_s}) s, got {}",
                v.t_enter_s
            ),
        ));
    }
    if let Some(t) = v.t_leave_s {
        if !(t.is_finite() && t > v.t_enter_s) {
            return Err(invalid(
                "t_leave_s",
                format!(
                    "must be finite and > t_enter_s = {} s, got {t}",
                    v.t_enter_s
                ),
            ));
        }
    }
    Ok(())
}

/// A positive wheelbase and a rear axle distance within it.
fn validate_geometry(
    g: &vehicle::KinematicBicycle,
    invalid: &VehicleFieldError<'_>,
) -> Result<(), SceneError> {
    if !(g.wheelbase_m.is_finite() && g.wheelbase_m > 0.0) {
        return Err(invalid(
            "vehicle.L",
            format!("wheelbase must be finite and > 0 m, got {}", g.wheelbase_m),
        ));
    }
    if !(g.lr_m.is_finite() && g.lr_m >= 0.0 && g.lr_m <= g.wheelbase_m) {
        return Err(invalid(
            "vehicle.lr",
            format!(
                "lr must be finite and within [0, L = {}] m, got {}",
                g.wheelbase_m, g.lr_m
            ),
        ));
    }
    Ok(())
}

/// An initial position, speed and heading that are finite and within their limits.
fn validate_init(init: &vehicle::State, invalid: &VehicleFieldError<'_>) -> Result<(), SceneError> {
    for (f, val, lim) in [
        ("init.X", init.x_m, MAX_POSITION_M),
        ("init.Y", init.y_m, MAX_POSITION_M),
        ("init.V", init.v_mps, MAX_SPEED_MPS),
        ("init.psi_deg", init.psi_rad.to_degrees(), 1e6),
    ] {
        if !(val.is_finite() && val.abs() <= lim) {
            return Err(invalid(
                f,
                format!("must be finite with |value| <= {lim}, got {val}"),
            ));
        }
    }
    Ok(())
}

/// Input profile `name`: one to [`MAX_KNOTS_PER_PROFILE`] finite knots at strictly increasing
/// times.
fn validate_profile(
    name: &str,
    p: &vehicle::scenario::InputProfile,
    invalid: &VehicleFieldError<'_>,
) -> Result<(), SceneError> {
    if p.knots.is_empty() {
        return Err(invalid(
            &format!("{name}.knots"),
            "needs at least one knot [t_s, value]".into(),
        ));
    }
    if p.knots.len() > MAX_KNOTS_PER_PROFILE {
        return Err(invalid(
            &format!("{name}.knots"),
            format!(
                "{} knots, more than the limit of {MAX_KNOTS_PER_PROFILE}",
                p.knots.len()
            ),
        ));
    }
    for (k, [t, val]) in p.knots.iter().enumerate() {
        if !(t.is_finite() && val.is_finite()) {
            return Err(invalid(
                &format!("{name}.knots[{k}]"),
                format!("non-finite number in knot [{t}, {val}]"),
            ));
        }
        if k > 0 && *t <= p.knots[k - 1][0] {
            return Err(invalid(
                &format!("{name}.knots[{k}]"),
                format!(
                    "knot times must increase strictly: t = {t} s after t = {} s",
                    p.knots[k - 1][0]
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_grid_divides_the_scan_period_into_steps_of_at_most_10_ms() {
        assert_eq!(truth_steps_per_scan(10.0), 10);
        assert_eq!(truth_steps_per_scan(20.0), 5);
        assert_eq!(truth_steps_per_scan(12.0), 9);
        assert_eq!(truth_steps_per_scan(200.0), 1);
        assert_eq!(entry_step(0.0, 0.01), 0);
        assert_eq!(entry_step(0.05, 0.01), 5);
        assert_eq!(entry_step(0.051, 0.01), 6);
    }
}
