//! ROS 2 messages of a recording: the standard types a ROS 2 tool reads (their `.msg`
//! definitions, as `ros2msg` schemas with every dependency after a `MSG:` separator) and their
//! CDR encoding (XCDR1 little endian, the 4-byte encapsulation header, each primitive aligned to
//! its size from the end of that header: what rmw serialises), for [`crate::rosbag`].
//!
//! Written here, not with a crate: the serde-based `cdr` crate (0.2, last released in 2021)
//! cannot serialise the fixed `float64[36]` of a covariance through serde's arrays (at most 32),
//! and the encoder is the few lines of [`Cdr`].

/// A CDR (XCDR1, little endian) message being encoded.
#[derive(Debug, Clone)]
pub struct Cdr {
    buf: Vec<u8>,
}

/// Bytes before the data (the encapsulation header), not counted in the alignment.
const HEADER: usize = 4;

impl Default for Cdr {
    fn default() -> Self {
        Self::new()
    }
}

impl Cdr {
    /// An empty message (its encapsulation header written: CDR little endian).
    pub fn new() -> Self {
        Self {
            buf: vec![0x00, 0x01, 0x00, 0x00],
        }
    }

    /// The encoded message.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - HEADER).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint8` (or `bool`, `byte`).
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// A `uint16`.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `uint32` (also a sequence's length).
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `string` (length with its NUL, the bytes, the NUL).
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(u32::try_from(s.len() + 1).unwrap_or(u32::MAX));
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// The length of a sequence of `n` elements (the elements follow).
    pub fn len(&mut self, n: usize) -> &mut Self {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX))
    }

    /// A `std_msgs/Header`: the stamp (`time_ns` CLOCK_REALTIME) and the frame.
    pub fn header(&mut self, time_ns: u64, frame_id: &str) -> &mut Self {
        let sec = i32::try_from(time_ns / 1_000_000_000).unwrap_or(i32::MAX);
        self.i32(sec).u32((time_ns % 1_000_000_000) as u32);
        self.string(frame_id)
    }

    /// A `geometry_msgs/Pose` at `(x, y, 0)` yawed by `psi_rad`.
    pub fn planar_pose(&mut self, x_m: f64, y_m: f64, psi_rad: f64) -> &mut Self {
        let half = if psi_rad.is_finite() {
            0.5 * psi_rad
        } else {
            0.0
        };
        self.f64(x_m).f64(y_m).f64(0.0);
        self.f64(0.0).f64(0.0).f64(half.sin()).f64(half.cos())
    }
}

/// `std_msgs/msg/Header` and what it uses.
const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
const POINT_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_MSG: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE_MSG: &str = "Point position\nQuaternion orientation\n";

/// A `ros2msg` schema: `main` then each dependency after its separator.
fn schema(main: &str, deps: &[(&str, &str)]) -> String {
    let mut s = main.to_string();
    for (name, text) in deps {
        s.push_str("================================================================================\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text);
    }
    s
}

/// One ROS 2 message type: its name and its `ros2msg` schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MsgType {
    /// `geometry_msgs/msg/PoseStamped`.
    PoseStamped,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`.
    PoseWithCovarianceStamped,
    /// `visualization_msgs/msg/MarkerArray`.
    MarkerArray,
    /// `radar_msgs/msg/RadarScan`.
    RadarScan,
    /// `radar_msgs/msg/RadarTracks`.
    RadarTracks,
}

impl MsgType {
    /// The type's name (`pkg/msg/Name`).
    pub fn name(self) -> &'static str {
        match self {
            MsgType::PoseStamped => "geometry_msgs/msg/PoseStamped",
            MsgType::PoseWithCovarianceStamped => "geometry_msgs/msg/PoseWithCovarianceStamped",
            MsgType::MarkerArray => "visualization_msgs/msg/MarkerArray",
            MsgType::RadarScan => "radar_msgs/msg/RadarScan",
            MsgType::RadarTracks => "radar_msgs/msg/RadarTracks",
        }
    }

    /// The `ros2msg` schema: the type's `.msg` definition and every type it uses.
    pub fn schema(self) -> String {
        let header = ("std_msgs/Header", HEADER_MSG);
        let time = ("builtin_interfaces/Time", TIME_MSG);
        let point = ("geometry_msgs/Point", POINT_MSG);
        let quaternion = ("geometry_msgs/Quaternion", QUATERNION_MSG);
        let pose = ("geometry_msgs/Pose", POSE_MSG);
        let vector3 = ("geometry_msgs/Vector3", POINT_MSG);
        match self {
            MsgType::PoseStamped => schema(
                "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
                &[header, time, pose, point, quaternion],
            ),
            MsgType::PoseWithCovarianceStamped => schema(
                "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
                &[
                    header,
                    time,
                    (
                        "geometry_msgs/PoseWithCovariance",
                        "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
                    ),
                    pose,
                    point,
                    quaternion,
                ],
            ),
            MsgType::MarkerArray => schema(
                "visualization_msgs/Marker[] markers\n",
                &[
                    ("visualization_msgs/Marker", MARKER_MSG),
                    header,
                    time,
                    pose,
                    point,
                    quaternion,
                    vector3,
                    ("std_msgs/ColorRGBA", "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"),
                    ("builtin_interfaces/Duration", TIME_MSG),
                    (
                        "sensor_msgs/CompressedImage",
                        "std_msgs/Header header\nstring format\nuint8[] data\n",
                    ),
                    ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"),
                    ("visualization_msgs/MeshFile", "string filename\nuint8[] data\n"),
                ],
            ),
            MsgType::RadarScan => schema(
                "std_msgs/Header header\nradar_msgs/RadarReturn[] returns\n",
                &[
                    header,
                    time,
                    (
                        "radar_msgs/RadarReturn",
                        "float32 range\nfloat32 azimuth\nfloat32 elevation\nfloat32 doppler_velocity\nfloat32 amplitude\n",
                    ),
                ],
            ),
            MsgType::RadarTracks => schema(
                "std_msgs/Header header\nradar_msgs/RadarTrack[] tracks\n",
                &[
                    header,
                    time,
                    ("radar_msgs/RadarTrack", RADAR_TRACK_MSG),
                    ("unique_identifier_msgs/UUID", "uint8[16] uuid\n"),
                    point,
                    vector3,
                ],
            ),
        }
    }
}

const MARKER_MSG: &str = "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\n\
int32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\n\
int32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\nint32 id\n\
int32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\n\
std_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n\
geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n\
sensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\n\
string text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n";

const RADAR_TRACK_MSG: &str = "unique_identifier_msgs/UUID uuid\ngeometry_msgs/Point position\n\
geometry_msgs/Vector3 velocity\ngeometry_msgs/Vector3 acceleration\ngeometry_msgs/Vector3 size\n\
uint16 classification\nuint16 NO_CLASSIFICATION=0\nuint16 STATIC=1\nuint16 DYNAMIC=2\n\
float32[6] position_covariance\nfloat32[6] velocity_covariance\n\
float32[6] acceleration_covariance\nfloat32[6] size_covariance\n";

/// `visualization_msgs/Marker` `type`: a cube.
pub const MARKER_CUBE: i32 = 1;
/// `visualization_msgs/Marker` `type`: text facing the viewer.
pub const MARKER_TEXT: i32 = 9;
/// `visualization_msgs/Marker` `action`: delete every marker.
pub const MARKER_DELETE_ALL: i32 = 3;

/// One marker of a [`MsgType::MarkerArray`] (the fields used; the others empty).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// `ns`.
    pub ns: String,
    /// `id`.
    pub id: i32,
    /// `type` ([`MARKER_CUBE`], [`MARKER_TEXT`]).
    pub kind: i32,
    /// `action` (0: add, [`MARKER_DELETE_ALL`]).
    pub action: i32,
    /// `pose`: x, y, z (m) and the yaw (rad).
    pub pose: [f64; 4],
    /// `scale` (m).
    pub scale: [f64; 3],
    /// `color` (RGBA in [0, 1]).
    pub rgba: [f32; 4],
    /// `text`.
    pub text: String,
}

impl Cdr {
    /// A `visualization_msgs/Marker` stamped `time_ns` in `frame_id`.
    pub fn marker(&mut self, time_ns: u64, frame_id: &str, m: &Marker) -> &mut Self {
        self.header(time_ns, frame_id).string(&m.ns);
        self.i32(m.id).i32(m.kind).i32(m.action);
        let [x, y, z, yaw] = m.pose;
        let half = if yaw.is_finite() { 0.5 * yaw } else { 0.0 };
        self.f64(x).f64(y).f64(z);
        self.f64(0.0).f64(0.0).f64(half.sin()).f64(half.cos());
        self.f64(m.scale[0]).f64(m.scale[1]).f64(m.scale[2]);
        for c in m.rgba {
            self.f32(c);
        }
        // lifetime 0 (forever), frame_locked false, no points, no colors, no texture.
        self.i32(0).u32(0).u8(0).len(0).len(0).string("");
        self.header(0, "").string("").len(0);
        // no uv_coordinates, the text, no mesh.
        self.len(0)
            .string(&m.text)
            .string("")
            .string("")
            .len(0)
            .u8(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_aligned_from_the_end_of_the_header() {
        let mut c = Cdr::new();
        c.u8(1).f64(2.0).string("ab").u16(3);
        let b = c.into_bytes();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(b[4], 1);
        assert_eq!(&b[5..12], &[0; 7], "padding to 8");
        assert_eq!(&b[12..20], &2.0f64.to_le_bytes());
        assert_eq!(&b[20..24], &3u32.to_le_bytes(), "length with the NUL");
        assert_eq!(&b[24..27], b"ab\0");
        assert_eq!(b[27], 0, "padding to 2");
        assert_eq!(&b[28..30], &3u16.to_le_bytes());
    }

    #[test]
    fn every_schema_names_each_type_it_uses_once() {
        for t in [
            MsgType::PoseStamped,
            MsgType::PoseWithCovarianceStamped,
            MsgType::MarkerArray,
            MsgType::RadarScan,
            MsgType::RadarTracks,
        ] {
            let s = t.schema();
            let defined: Vec<&str> = s.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
            let mut unique = defined.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), defined.len(), "{}", t.name());
            assert!(defined.contains(&"std_msgs/Header"), "{}", t.name());
        }
    }
}
