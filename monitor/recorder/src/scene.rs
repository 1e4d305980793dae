//! The 3D scene of a run as Foxglove's well-known protobuf messages (feature `scene`): every
//! vehicle as an oriented cube the size of a car, labelled, in the frame [`FRAME_ID`], built
//! from the recorded payloads by pure functions (the writer logs them, see
//! [`crate::channels`] for the topics).
//!
//! | what | `foxglove.SceneUpdate` entity |
//! |---|---|
//! | truth, an estimate, a truth vehicle, a track | a [`CAR_SIZE_M`] cube at the position (its bottom on the ground), yawed by `psi_rad` (unrotated when that is not finite), and a label |
//! | an estimate's position covariance | its 2-sigma ellipse, a closed line of [`ELLIPSE_POINTS`] points |
//! | a scan's detections | one small sphere each (true detections and clutter alike) |
//! | the radar's field of view, when the recorder is told it | a closed line on the ground |
//!
//! The single-target topics carry one entity that every message replaces (same id); a message
//! of a multi-target topic first deletes every entity of its topic, then adds the vehicles of
//! that scan, so a vehicle that left the view or a dropped track disappears. An estimate without
//! a finite position deletes its entity. Timestamps are the messages' log times
//! (CLOCK_REALTIME, see [`crate::writer`]).
//!
//! The radar's frame (`radar`) is published once as a `foxglove.FrameTransforms` from
//! [`FRAME_ID`]: the radar measures in the world frame, so the transform is the identity.

use foxglove::schemas::{
    line_primitive, scene_entity_deletion, Color, CubePrimitive, FrameTransform, FrameTransforms,
    LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate,
    SpherePrimitive, TextPrimitive, Timestamp, Vector3,
};

pub use crate::records::FRAME_ID;

/// The frame of the radar (child of [`FRAME_ID`]).
pub const RADAR_FRAME_ID: &str = "radar";
/// Length, width and height of a car, m.
pub const CAR_SIZE_M: [f64; 3] = [4.5, 1.8, 1.5];
/// Points of a covariance ellipse (a closed line).
pub const ELLIPSE_POINTS: usize = 16;
/// How many standard deviations the covariance ellipse spans.
pub const ELLIPSE_SIGMAS: f64 = 2.0;
/// Diameter of a detection's sphere, m.
pub const DETECTION_SIZE_M: f64 = 0.8;
/// Height of the labels above the ground, m.
const LABEL_HEIGHT_M: f64 = 2.5;
/// Font size of the labels, screen pixels.
const LABEL_FONT_PX: f64 = 14.0;

/// The colour of the truth (the layout's).
pub fn truth_rgb() -> [f64; 3] {
    rgb_of_hex(crate::layout::TRUTH_COLOR)
}

/// A vehicle to draw: where it is and where it heads (m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// X, m.
    pub x_m: f64,
    /// Y, m.
    pub y_m: f64,
    /// Heading, rad (counter-clockwise from +x).
    pub psi_rad: f64,
}

impl Vehicle {
    /// Whether it can be drawn (a finite position).
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite()
    }
}

/// Positions and lengths in the scene are multiples of this (m): 2^-10, about 1 mm, far below
/// what a view shows; a binary fraction leaves the low mantissa bytes of each double zero, which
/// the file's compression removes (the records keep every bit).
pub const POSITION_STEP_M: f64 = 1.0 / 1024.0;
/// Quaternion components are multiples of this (2^-16: a heading to about 0.002 degrees).
const QUATERNION_STEP: f64 = 1.0 / 65_536.0;

/// `v` rounded to a multiple of `step` (a power of two).
fn quantized(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

/// `v` (m) at the scene's precision ([`POSITION_STEP_M`]).
fn m(v: f64) -> f64 {
    quantized(v, POSITION_STEP_M)
}

/// `time_ns` (CLOCK_REALTIME) as a Foxglove timestamp.
pub fn timestamp(time_ns: u64) -> Timestamp {
    let sec = u32::try_from(time_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (time_ns % 1_000_000_000) as u32)
}

/// An opaque colour of `rgb`, with alpha `a`.
pub fn color(rgb: [f64; 3], a: f64) -> Color {
    Color {
        r: rgb[0],
        g: rgb[1],
        b: rgb[2],
        a,
    }
}

/// `#rrggbb` as RGB in [0, 1] (mid grey for anything else).
pub fn rgb_of_hex(hex: &str) -> [f64; 3] {
    let channel = |i: usize| {
        hex.get(1 + 2 * i..3 + 2 * i)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .map(|v| f64::from(v) / 255.0)
    };
    match (
        hex.len() == 7 && hex.starts_with('#'),
        channel(0),
        channel(1),
        channel(2),
    ) {
        (true, Some(r), Some(g), Some(b)) => [r, g, b],
        _ => [0.5, 0.5, 0.5],
    }
}

/// A pose at `(x, y, z)` yawed by `psi_rad` (0 when not finite), at the scene's precision.
fn pose(x: f64, y: f64, z: f64, psi_rad: f64) -> Pose {
    let half = if psi_rad.is_finite() {
        0.5 * psi_rad
    } else {
        0.0
    };
    Pose {
        position: Some(Vector3 {
            x: m(x),
            y: m(y),
            z: m(z),
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: quantized(half.sin(), QUATERNION_STEP),
            w: quantized(half.cos(), QUATERNION_STEP),
        }),
    }
}

/// An empty entity `id` at `time_ns` in [`FRAME_ID`].
fn entity(time_ns: u64, id: String) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(time_ns)),
        frame_id: FRAME_ID.to_string(),
        id,
        ..SceneEntity::default()
    }
}

/// The car cube of `v` in `rgb` (translucent).
fn car(v: &Vehicle, rgb: [f64; 3]) -> CubePrimitive {
    CubePrimitive {
        pose: Some(pose(v.x_m, v.y_m, 0.5 * CAR_SIZE_M[2], v.psi_rad)),
        size: Some(Vector3 {
            x: CAR_SIZE_M[0],
            y: CAR_SIZE_M[1],
            z: CAR_SIZE_M[2],
        }),
        color: Some(color(rgb, 0.6)),
    }
}

/// The label `text` above `v`, facing the camera.
fn label(v: &Vehicle, text: String, rgb: [f64; 3]) -> TextPrimitive {
    TextPrimitive {
        pose: Some(pose(v.x_m, v.y_m, LABEL_HEIGHT_M, 0.0)),
        billboard: true,
        font_size: LABEL_FONT_PX,
        scale_invariant: true,
        color: Some(color(rgb, 1.0)),
        text,
    }
}

/// The [`ELLIPSE_SIGMAS`] ellipse of the position variances `var_x_m2`, `var_y_m2` around `v`
/// (the axes of the covariance's diagonal; `None` unless both are finite and positive).
pub fn covariance_ellipse(
    v: &Vehicle,
    var_x_m2: f64,
    var_y_m2: f64,
    rgb: [f64; 3],
) -> Option<LinePrimitive> {
    let ok = |s: f64| s.is_finite() && s > 0.0;
    if !(ok(var_x_m2) && ok(var_y_m2)) {
        return None;
    }
    let (a, b) = (
        ELLIPSE_SIGMAS * var_x_m2.sqrt(),
        ELLIPSE_SIGMAS * var_y_m2.sqrt(),
    );
    let points = (0..ELLIPSE_POINTS)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / ELLIPSE_POINTS as f64;
            Point3 {
                x: m(a * t.cos()),
                y: m(b * t.sin()),
                z: 0.0,
            }
        })
        .collect();
    Some(LinePrimitive {
        r#type: line_primitive::Type::LineLoop as i32,
        pose: Some(pose(v.x_m, v.y_m, 0.05, 0.0)),
        thickness: 2.0,
        scale_invariant: true,
        points,
        color: Some(color(rgb, 1.0)),
        ..LinePrimitive::default()
    })
}

/// The entity of vehicle `v`: its car, its label and, if given, its covariance ellipse.
pub fn vehicle_entity(
    time_ns: u64,
    id: String,
    v: &Vehicle,
    text: String,
    rgb: [f64; 3],
    ellipse: Option<LinePrimitive>,
) -> SceneEntity {
    let mut e = entity(time_ns, id);
    e.cubes.push(car(v, rgb));
    e.texts.push(label(v, text, rgb));
    e.lines.extend(ellipse);
    e
}

/// Deletes every entity of the topic older than `time_ns`.
fn delete_all(time_ns: u64) -> SceneEntityDeletion {
    SceneEntityDeletion {
        timestamp: Some(timestamp(time_ns)),
        r#type: scene_entity_deletion::Type::All as i32,
        id: String::new(),
    }
}

/// The update of a single-target topic: `entity` replaces the topic's one entity, or (`None`:
/// nothing to draw) every entity is deleted.
pub fn single(time_ns: u64, entity: Option<SceneEntity>) -> SceneUpdate {
    match entity {
        Some(e) => SceneUpdate {
            deletions: Vec::new(),
            entities: vec![e],
        },
        None => SceneUpdate {
            deletions: vec![delete_all(time_ns)],
            entities: Vec::new(),
        },
    }
}

/// The update of a multi-target topic: every entity deleted, then `entities`.
pub fn replace_all(time_ns: u64, entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![delete_all(time_ns)],
        entities,
    }
}

/// Labelled cars of `vehicles` (`(id, vehicle)`; ids `"{kind}/{id}"`, labels `"{kind} {id}"`),
/// every earlier one deleted; vehicles without a finite position are left out.
pub fn vehicles(
    time_ns: u64,
    kind: &str,
    vehicles: impl IntoIterator<Item = (u64, Vehicle)>,
    rgb: [f64; 3],
) -> SceneUpdate {
    let entities = vehicles
        .into_iter()
        .filter(|(_, v)| v.is_finite())
        .map(|(id, v)| {
            vehicle_entity(
                time_ns,
                format!("{kind}/{id}"),
                &v,
                format!("{kind} {id}"),
                rgb,
                None,
            )
        })
        .collect();
    replace_all(time_ns, entities)
}

/// A scan's detections (`(x_m, y_m)`) as one entity of small spheres, every earlier one
/// deleted; detections without a finite position are left out.
pub fn detections(time_ns: u64, points: impl IntoIterator<Item = (f64, f64)>) -> SceneUpdate {
    let mut e = entity(time_ns, "detections".to_string());
    e.spheres = points
        .into_iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| SpherePrimitive {
            pose: Some(pose(x, y, 0.5 * DETECTION_SIZE_M, 0.0)),
            size: Some(Vector3 {
                x: DETECTION_SIZE_M,
                y: DETECTION_SIZE_M,
                z: DETECTION_SIZE_M,
            }),
            color: Some(color(rgb_of_hex(crate::layout::RADAR_COLOR), 0.9)),
        })
        .collect();
    replace_all(time_ns, vec![e])
}

/// The radar's field of view: the closed line through `outline` (x, y in the world frame, m),
/// on the ground, one entity `field_of_view`.
pub fn field_of_view(time_ns: u64, outline: &[(f64, f64)]) -> SceneUpdate {
    let mut e = entity(time_ns, "field_of_view".to_string());
    e.lines.push(LinePrimitive {
        r#type: line_primitive::Type::LineLoop as i32,
        pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
        thickness: 2.0,
        scale_invariant: true,
        points: outline
            .iter()
            .map(|&(x, y)| Point3 {
                x: m(x),
                y: m(y),
                z: 0.0,
            })
            .collect(),
        color: Some(color(rgb_of_hex(crate::layout::RADAR_COLOR), 1.0)),
        ..LinePrimitive::default()
    });
    single(time_ns, Some(e))
}

/// The transform [`FRAME_ID`] -> [`RADAR_FRAME_ID`] at `time_ns` (the identity: the radar
/// measures in the world frame).
pub fn radar_transform(time_ns: u64) -> FrameTransforms {
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Some(timestamp(time_ns)),
            parent_frame_id: FRAME_ID.to_string(),
            child_frame_id: RADAR_FRAME_ID.to_string(),
            translation: Some(Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            }),
            rotation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }),
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaw(p: &Pose) -> f64 {
        let q = p.orientation.expect("orientation");
        2.0 * q.z.atan2(q.w)
    }

    #[test]
    fn a_car_is_yawed_by_its_heading_and_stands_on_the_ground() {
        let v = Vehicle {
            x_m: 3.0,
            y_m: -4.0,
            psi_rad: 0.5,
        };
        let e = vehicle_entity(
            1_500_000_000,
            "truth".into(),
            &v,
            "truth".into(),
            truth_rgb(),
            None,
        );
        assert_eq!(e.timestamp, Some(Timestamp::new(1, 500_000_000)));
        assert_eq!(e.frame_id, FRAME_ID);
        let cube = e.cubes[0];
        let p = cube.pose.expect("pose");
        let pos = p.position.expect("position");
        assert_eq!((pos.x, pos.y, pos.z), (3.0, -4.0, 0.75));
        assert!((yaw(&p) - 0.5).abs() < 1e-4, "{}", yaw(&p));
        let size = cube.size.expect("size");
        assert_eq!([size.x, size.y, size.z], CAR_SIZE_M);
        assert_eq!(e.texts[0].text, "truth");
        assert!(e.lines.is_empty());
    }

    #[test]
    fn the_ellipse_spans_two_sigma_on_each_axis_and_needs_finite_variances() {
        let v = Vehicle {
            x_m: 10.0,
            y_m: 20.0,
            psi_rad: 1.0,
        };
        let line = covariance_ellipse(&v, 4.0, 0.25, truth_rgb()).expect("an ellipse");
        assert_eq!(line.points.len(), ELLIPSE_POINTS);
        assert_eq!(line.r#type, line_primitive::Type::LineLoop as i32);
        let max_x = line.points.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        let max_y = line.points.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!((max_x - 4.0).abs() < 1e-12, "2 sigma of 4 m^2: {max_x}");
        assert!((max_y - 1.0).abs() < 1e-12, "2 sigma of 0.25 m^2: {max_y}");
        assert!(
            line.points.iter().all(|p| p.x == m(p.x) && p.y == m(p.y)),
            "at the scene's precision"
        );
        let centre = line.pose.and_then(|p| p.position).expect("position");
        assert_eq!((centre.x, centre.y), (10.0, 20.0));
        assert!(covariance_ellipse(&v, f64::NAN, 1.0, truth_rgb()).is_none());
        assert!(covariance_ellipse(&v, 1.0, 0.0, truth_rgb()).is_none());
    }

    #[test]
    fn multi_target_updates_delete_first_and_leave_out_what_cannot_be_drawn() {
        let ok = Vehicle {
            x_m: 1.0,
            y_m: 2.0,
            psi_rad: f64::NAN,
        };
        let lost = Vehicle {
            x_m: f64::NAN,
            ..ok
        };
        let u = vehicles(7, "track", [(4, ok), (5, lost)], truth_rgb());
        assert_eq!(u.deletions.len(), 1);
        assert_eq!(
            u.deletions[0].r#type,
            scene_entity_deletion::Type::All as i32
        );
        let ids: Vec<&str> = u.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["track/4"]);
        assert_eq!(u.entities[0].texts[0].text, "track 4");
        let p = u.entities[0].cubes[0].pose.expect("pose");
        assert_eq!(yaw(&p), 0.0, "no finite heading: unrotated");
        let d = detections(7, [(1.0, 1.0), (f64::NAN, 0.0), (2.0, 3.0)]);
        assert_eq!(d.entities[0].spheres.len(), 2);
        let gone = single(9, None);
        assert!(gone.entities.is_empty() && gone.deletions.len() == 1);
    }

    #[test]
    fn colours_and_the_radar_frame() {
        assert_eq!(rgb_of_hex("#ff0000"), [1.0, 0.0, 0.0]);
        assert_eq!(rgb_of_hex("red"), [0.5, 0.5, 0.5]);
        let fov = field_of_view(3, &[(0.0, 0.0), (10.0, 0.0), (10.0, 5.0)]);
        let line = &fov.entities[0].lines[0];
        assert_eq!(line.points.len(), 3);
        assert_eq!(line.r#type, line_primitive::Type::LineLoop as i32);
        let tf = radar_transform(3);
        assert_eq!(tf.transforms[0].parent_frame_id, FRAME_ID);
        assert_eq!(tf.transforms[0].child_frame_id, RADAR_FRAME_ID);
    }
}
