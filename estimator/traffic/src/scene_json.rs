//! The scene file format `scenes-v1` (JSON): reading, with errors naming the file, the line and
//! the field, and writing.
//!
//! Unknown fields are errors everywhere; numbers must be finite (JSON has no NaN or infinity, and
//! a literal that overflows, like `1e999`, is refused). Every error names the file, the line (and
//! the column for syntax and type errors) and the field path, e.g.
//!
//! ```text
//! scene.json:14: field `vehicles[2].id`: duplicate vehicle id 7 (also vehicles[0])
//! ```
//!
//! Top level:
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `format` | string, optional | must be `"scenes-v1"` if present (the writer always writes it) |
//! | `name` | string, optional | the scene's name (default: the file stem) |
//! | `description` | string, optional | free text |
//! | `duration_s` | number \[s\] | length of the scene, `0 < duration_s <=` [`MAX_DURATION_S`] (one day) |
//! | `vehicle` | object, optional | default geometry of every vehicle, `{"L": wheelbase [m], "lr": rear axle to centre of mass [m]}` as in `scenarios-v1`; default the paper's `{"L": 2.8, "lr": 1.45}` |
//! | `radar` | object | the radar, below |
//! | `vehicles` | array | at most [`MAX_VEHICLES`] (100 000) vehicle objects, below; `id`s unique |
//!
//! `radar`:
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `fov` | object | field of view ([`crate::fov`]): either `{"rectangle": {"x_min_m", "x_max_m", "y_min_m", "y_max_m"}}` (max > min) or `{"sector": {"x_m", "y_m", "range_min_m" (optional, default 0), "range_max_m", "azimuth_min_deg", "azimuth_max_deg"}}` (the radar at `(x_m, y_m)`; `0 <= range_min_m < range_max_m`; azimuth from +X counter-clockwise, `0 < max - min <= 360`) |
//! | `rate_hz` | number \[Hz\] | scans per second, within \[1e-3, 1000\]; scan `k` is at `t = k / rate_hz` |
//! | `sigma_m` | `[sigma_x, sigma_y]` \[m\] | per-axis standard deviation of the Gaussian position noise, `>= 0` |
//! | `p_detect` | number | probability P_D that a vehicle inside the field of view is detected in a scan, within \[0, 1\] |
//! | `clutter_per_scan` | number, optional | mean of the Poisson number of false detections per scan, uniform over the field of view, within \[0, 100 000\]; default 0 |
//!
//! Vehicle object: the fields of a `scenarios-v1` scenario (`vehicle/src/scenario.rs`, same
//! meaning and rules) except `duration`, `dropouts`, `name` and `format`, plus `id`, `t_enter_s`
//! and `t_leave_s`:
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `id` | unsigned integer | unique in the scene; the `id` column of the truth CSV |
//! | `t_enter_s` | number \[s\] | when the vehicle appears, within `[0, duration_s)`; rounded up to the truth grid ([`crate::scene`]) |
//! | `t_leave_s` | number \[s\], optional | when it disappears, `> t_enter_s` (default: never) |
//! | `model` | string, optional | `"kinematic"` (default) or `"dynamic"` |
//! | `init` | object | `{"X": [m], "Y": [m], "V": [m/s], "psi_deg": [deg]}` at entry; `|X|, |Y| <= 1e6`, `|V| <= 150` |
//! | `a` | input profile | longitudinal acceleration \[m/s^2\], in the vehicle's time (0 at entry) |
//! | `delta_deg` | input profile | front steering angle \[deg\], in the vehicle's time |
//! | `vehicle` | object, optional | this vehicle's geometry, overriding the top-level one |
//! | `dynamic` | object, optional | only with `"model": "dynamic"`, as in `scenarios-v1` |
//! | `description` | string, optional | free text |
//!
//! Input profile (as in `scenarios-v1`): `{"interp": "zoh" | "linear", "knots": [[t_s, value],
//! ...]}`, 1 to 100 000 knots with strictly increasing times; `zoh` is 0 before the first knot,
//! `linear` is constant beyond the ends.
//!
//! Files larger than [`MAX_SCENE_FILE_BYTES`] (256 MiB) are refused before being read.
//!
//! The writer ([`to_json_string`], [`save`]) writes the top-level fields one per line and each
//! vehicle on one line, numbers in Rust's shortest round-trip form, so a scene written and read
//! back is equal to the original, headings to round-off (they are stored in degrees; tested).

use std::fmt;
use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};
use vehicle::dynamic::DynamicParams;
use vehicle::json_input::{self, stem_or, JsonErrorParts};
use vehicle::scenario::{InputProfile, Scenario, TruthModel};
use vehicle::{KinematicBicycle, State};

use crate::fov::FieldOfView;
use crate::scene::{
    Radar, Scene, SceneError, SceneVehicle, FORMAT_TAG, MAX_DURATION_S, MAX_SCENE_FILE_BYTES,
    MAX_VEHICLES,
};

/// Reads and validates a scene file.
pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let io = |source| SceneError::Io {
        file: file.clone(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let bytes = f.metadata().map_err(io)?.len();
    if bytes > MAX_SCENE_FILE_BYTES {
        return Err(SceneError::TooLarge {
            file,
            bytes,
            limit: MAX_SCENE_FILE_BYTES,
        });
    }
    let mut text = String::with_capacity(bytes as usize);
    // `take` bounds the read even if the file grows meanwhile.
    f.take(MAX_SCENE_FILE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(io)?;
    parse(&text, &file, &stem_or(path, "scene"))
}

/// Parses and validates a scene from text; `origin` names it in errors and its file stem is the
/// default scene name.
pub fn from_json_str(text: &str, origin: &str) -> Result<Scene, SceneError> {
    parse(text, origin, &stem_or(Path::new(origin), origin))
}

/// Writes a scene file (format in the module docs).
pub fn save(scene: &Scene, path: impl AsRef<Path>) -> Result<(), SceneError> {
    let path = path.as_ref();
    std::fs::write(path, to_json_string(scene)).map_err(|source| SceneError::Io {
        file: path.display().to_string(),
        source,
    })
}

/// The scene as `scenes-v1` JSON text (module docs for the layout).
pub fn to_json_string(scene: &Scene) -> String {
    use std::fmt::Write as _;
    let mut out = String::with_capacity(256 + 400 * scene.vehicles.len());
    out.push_str("{\n");
    let _ = writeln!(out, "  \"format\": {},", json(&FORMAT_TAG));
    let _ = writeln!(out, "  \"name\": {},", json(&scene.name));
    if let Some(d) = &scene.description {
        let _ = writeln!(out, "  \"description\": {},", json(d));
    }
    let _ = writeln!(out, "  \"duration_s\": {},", json(&scene.duration_s));
    let _ = writeln!(out, "  \"radar\": {},", json(&RawRadar::from(&scene.radar)));
    out.push_str("  \"vehicles\": [");
    for (i, v) in scene.vehicles.iter().enumerate() {
        out.push_str(if i == 0 { "\n    " } else { ",\n    " });
        out.push_str(&json(&RawVehicle::from(v)));
    }
    out.push_str(if scene.vehicles.is_empty() {
        "]\n}\n"
    } else {
        "\n  ]\n}\n"
    });
    out
}

/// serde_json of plain data (finite numbers, string keys), which cannot fail; a failure would be a
/// bug in the raw types, shown in the file rather than panicking.
fn json<T: Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|e| format!("\"<unserialisable: {e}>\""))
}

// ---------------------------------------------------------------------------------------------
// Raw file types.

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGeometry {
    #[serde(rename = "L")]
    wheelbase_m: f64,
    lr: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRadar {
    /// Serialised as `{"rectangle": {...}}` or `{"sector": {...}}` ([`FieldOfView`]).
    fov: FieldOfView,
    rate_hz: f64,
    sigma_m: [f64; 2],
    p_detect: f64,
    #[serde(default)]
    clutter_per_scan: f64,
}

impl From<&Radar> for RawRadar {
    fn from(r: &Radar) -> Self {
        RawRadar {
            fov: r.fov,
            rate_hz: r.rate_hz,
            sigma_m: [r.sigma_x_m, r.sigma_y_m],
            p_detect: r.p_detect,
            clutter_per_scan: r.clutter_per_scan,
        }
    }
}

impl From<&RawRadar> for Radar {
    fn from(r: &RawRadar) -> Self {
        Radar {
            fov: r.fov,
            rate_hz: r.rate_hz,
            sigma_x_m: r.sigma_m[0],
            sigma_y_m: r.sigma_m[1],
            p_detect: r.p_detect,
            clutter_per_scan: r.clutter_per_scan,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)] // the scenarios-v1 field names
struct RawInit {
    X: f64,
    Y: f64,
    V: f64,
    psi_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
enum RawModel {
    #[default]
    Kinematic,
    Dynamic,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    id: u64,
    t_enter_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    t_leave_s: Option<f64>,
    #[serde(default)]
    model: RawModel,
    init: RawInit,
    a: InputProfile,
    delta_deg: InputProfile,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    vehicle: Option<RawGeometry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    dynamic: Option<DynamicParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    description: Option<String>,
}

impl From<&SceneVehicle> for RawVehicle {
    fn from(v: &SceneVehicle) -> Self {
        let s = &v.scenario;
        let (model, dynamic) = match s.model {
            TruthModel::Kinematic => (RawModel::Kinematic, None),
            TruthModel::Dynamic(p) => (RawModel::Dynamic, Some(p)),
        };
        RawVehicle {
            id: v.id,
            t_enter_s: v.t_enter_s,
            t_leave_s: v.t_leave_s,
            model,
            init: RawInit {
                X: s.init.x_m,
                Y: s.init.y_m,
                V: s.init.v_mps,
                psi_deg: s.init.psi_rad.to_degrees(),
            },
            a: s.accel_mps2.clone(),
            delta_deg: s.delta_deg.clone(),
            vehicle: (s.vehicle != KinematicBicycle::paper()).then_some(RawGeometry {
                wheelbase_m: s.vehicle.wheelbase_m,
                lr: s.vehicle.lr_m,
            }),
            dynamic,
            description: s.description.clone(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    format: Option<String>,
    name: Option<String>,
    description: Option<String>,
    duration_s: f64,
    vehicle: Option<RawGeometry>,
    radar: RawRadar,
    vehicles: BoundedVehicles,
}

/// The `vehicles` array, refused as soon as it holds more than [`MAX_VEHICLES`] entries.
#[derive(Debug)]
struct BoundedVehicles(Vec<RawVehicle>);

impl<'de> Deserialize<'de> for BoundedVehicles {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = BoundedVehicles;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of vehicle objects")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = seq.next_element::<RawVehicle>()? {
                    if out.len() == MAX_VEHICLES {
                        return Err(serde::de::Error::custom(format!(
                            "more than the limit of {MAX_VEHICLES} vehicles"
                        )));
                    }
                    out.push(v);
                }
                Ok(BoundedVehicles(out))
            }
        }
        d.deserialize_seq(V)
    }
}

fn json_error(file: &str, err: serde_path_to_error::Error<serde_json::Error>) -> SceneError {
    let parts = JsonErrorParts::new(err);
    SceneError::Json {
        file: file.to_string(),
        line: parts.line,
        column: parts.column,
        path: parts.path,
        message: parts.message,
    }
}

fn parse(text: &str, file: &str, default_name: &str) -> Result<Scene, SceneError> {
    if text.len() as u64 > MAX_SCENE_FILE_BYTES {
        return Err(SceneError::TooLarge {
            file: file.to_string(),
            bytes: text.len() as u64,
            limit: MAX_SCENE_FILE_BYTES,
        });
    }
    parse_unlocated(text, file, default_name).map_err(|e| match e {
        SceneError::Invalid {
            file,
            line: None,
            field,
            message,
        } => SceneError::Invalid {
            line: Some(json_input::line_of_or_enclosing(text, &field)),
            file,
            field,
            message,
        },
        other => other,
    })
}

fn parse_unlocated(text: &str, file: &str, default_name: &str) -> Result<Scene, SceneError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let raw: RawScene =
        serde_path_to_error::deserialize(&mut de).map_err(|e| json_error(file, e))?;
    de.end().map_err(|e| SceneError::Json {
        file: file.to_string(),
        line: e.line(),
        column: e.column(),
        path: "(top level)".into(),
        message: "trailing characters after the scene object".into(),
    })?;
    if let Some(f) = raw.format.as_deref() {
        if f != FORMAT_TAG {
            return Err(SceneError::invalid(
                file,
                "format",
                format!("unsupported format '{f}' (expected '{FORMAT_TAG}')"),
            ));
        }
    }
    // Checked before any vehicle is turned into a scenario (the scenario durations use it).
    if !(raw.duration_s.is_finite() && raw.duration_s > 0.0 && raw.duration_s <= MAX_DURATION_S) {
        return Err(SceneError::invalid(
            file,
            "duration_s",
            format!(
                "must be finite, > 0 and at most {MAX_DURATION_S} s, got {}",
                raw.duration_s
            ),
        ));
    }
    let default_geometry = raw
        .vehicle
        .map_or(KinematicBicycle::paper(), |g| KinematicBicycle {
            wheelbase_m: g.wheelbase_m,
            lr_m: g.lr,
        });
    let mut vehicles = Vec::with_capacity(raw.vehicles.0.len());
    for (i, rv) in raw.vehicles.0.into_iter().enumerate() {
        vehicles.push(vehicle_of(rv, i, raw.duration_s, default_geometry, file)?);
    }
    let scene = Scene {
        name: raw.name.unwrap_or_else(|| default_name.to_string()),
        origin: file.to_string(),
        description: raw.description,
        duration_s: raw.duration_s,
        radar: Radar::from(&raw.radar),
        vehicles,
    };
    scene.validate()?;
    Ok(scene)
}

fn vehicle_of(
    rv: RawVehicle,
    i: usize,
    duration_s: f64,
    default_geometry: KinematicBicycle,
    file: &str,
) -> Result<SceneVehicle, SceneError> {
    let model = match (rv.model, rv.dynamic) {
        (RawModel::Kinematic, None) => TruthModel::Kinematic,
        (RawModel::Kinematic, Some(_)) => {
            return Err(SceneError::invalid(
                file,
                format!("vehicles[{i}].dynamic"),
                "a `dynamic` block needs \"model\": \"dynamic\"",
            ))
        }
        (RawModel::Dynamic, p) => TruthModel::Dynamic(p.unwrap_or_default()),
    };
    let geometry = rv.vehicle.map_or(default_geometry, |g| KinematicBicycle {
        wheelbase_m: g.wheelbase_m,
        lr_m: g.lr,
    });
    let end_s = rv.t_leave_s.unwrap_or(duration_s).min(duration_s);
    Ok(SceneVehicle {
        id: rv.id,
        t_enter_s: rv.t_enter_s,
        t_leave_s: rv.t_leave_s,
        scenario: Scenario {
            name: format!("vehicle {}", rv.id),
            origin: file.to_string(),
            description: rv.description,
            // Positive even for a bad entry time (validation reports that one).
            duration_s: (end_s - rv.t_enter_s).max(1e-3),
            model,
            vehicle: geometry,
            init: State::new(
                rv.init.X,
                rv.init.Y,
                rv.init.V,
                rv.init.psi_deg.to_radians(),
            ),
            accel_mps2: rv.a,
            delta_deg: rv.delta_deg,
            dropouts: Vec::new(),
        },
    })
}
