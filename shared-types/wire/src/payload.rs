//! The payloads on the wire. Every struct is `#[repr(C)]`, contains only fixed-size plain data and
//! carries a versioned iceoryx2 type name: opening a service compares only type name, size and
//! alignment, so the `.vN` suffix is the ABI guard and must be bumped on every layout change.
//!
//! Conventions: times `*_ns` are CLOCK_MONOTONIC nanoseconds of the publishing machine (all
//! processes of a machine share the clock; it cannot be compared between machines), times
//! `*_realtime_ns` are CLOCK_REALTIME nanoseconds since the Unix epoch (comparable between hosts
//! as well as their clocks are synchronised, by PTP or chrony), `host_id` names the publisher's
//! host ([`HOST_ID_DOC`]), `t_sim_s` is simulated time in seconds, positions in metres, angles in radians,
//! `seq` is the radar sample number (starts at 0, +1 per radar instant) that pairs everything.
//! Explicit `_pad` fields make every byte defined (they are written as zero).

use core::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;

/// How a `host_id` is made: FNV-1a 64 of `/etc/machine-id`, the hostname and the host label
/// (`YCOO_HOST_LABEL`, which tells apart two "hosts" sharing a machine, as network namespaces
/// do); see `pipeline_rt::host`. 0 = unknown (a publisher that does not say).
pub const HOST_ID_DOC: &str = "FNV-1a 64 of machine-id/hostname/YCOO_HOST_LABEL; 0 = unknown";

/// Bytes of a fixed-size, NUL-padded UTF-8 name (estimator name, scenario name).
pub const NAME_LEN: usize = 32;

/// [`RadarSample::flags`]: the position fields hold a measurement.
pub const RADAR_VALID: u32 = 1 << 0;
/// [`RadarSample::flags`]: the scenario has a dropout at this instant (no measurement; x/y NaN).
pub const RADAR_DROPOUT: u32 = 1 << 1;
/// [`RadarSample::flags`]: this is the last sample of the run.
pub const RADAR_LAST: u32 = 1 << 2;

/// [`Estimate::status`]: a measurement was applied at this instant.
pub const STATUS_MEASUREMENT_USED: u32 = 1 << 0;
/// [`Estimate::status`]: no measurement (dropout or rejected); the estimator predicted only.
pub const STATUS_COASTING: u32 = 1 << 1;
/// [`Estimate::status`]: the state is non-finite or has run away; not to be trusted.
pub const STATUS_DIVERGED: u32 = 1 << 2;
/// [`Estimate::status`]: the measurement was rejected by the innovation gate.
pub const STATUS_GATED: u32 = 1 << 3;
/// [`Estimate::status`]: the estimator re-initialised itself from measurements after diverging.
pub const STATUS_REACQUIRED: u32 = 1 << 4;
/// [`Estimate::status`]: still acquiring (heading and speed not yet observable).
pub const STATUS_ACQUIRING: u32 = 1 << 5;

/// [`Estimate::algo`]: an algorithm the wire does not name.
pub const ALGO_OTHER: u32 = 0;
/// [`Estimate::algo`]: the paper's YCOO.
pub const ALGO_YCOO: u32 = 1;
/// [`Estimate::algo`]: the YCOO with the robustness extensions.
pub const ALGO_YCOO_ROBUST: u32 = 2;
/// [`Estimate::algo`]: the switched-gain nonlinear Luenberger observer.
pub const ALGO_LUENBERGER: u32 = 3;
/// [`Estimate::algo`]: the extended Kalman filter.
pub const ALGO_EKF: u32 = 4;
/// [`Estimate::algo`]: the interacting multiple model filter.
pub const ALGO_IMM: u32 = 5;
/// [`Estimate::algo`]: the multi-target tracker's traffic IMM (`traffic-imm`).
pub const ALGO_TRAFFIC_IMM: u32 = 6;

/// Every algorithm code of the wire with the name users type (the estimators' `Algo::name`).
pub const ALGO_CODES: [(u32, &str); 6] = [
    (ALGO_YCOO, "ycoo"),
    (ALGO_YCOO_ROBUST, "ycoo-robust"),
    (ALGO_LUENBERGER, "luenberger"),
    (ALGO_EKF, "ekf"),
    (ALGO_IMM, "imm"),
    (ALGO_TRAFFIC_IMM, "traffic-imm"),
];

/// The algorithm name of a wire code ([`Estimate::algo`]); unknown codes are "other".
pub fn algo_name(code: u32) -> &'static str {
    ALGO_CODES
        .iter()
        .find(|(c, _)| *c == code)
        .map_or("other", |(_, name)| name)
}

/// Whether `code` is one of [`ALGO_CODES`] or [`ALGO_OTHER`] (a reader judges the `algo`
/// field with this, never against the largest code it knew when it was written).
pub fn algo_is_known(code: u32) -> bool {
    code == ALGO_OTHER || ALGO_CODES.iter().any(|(c, _)| *c == code)
}

/// The wire code of an algorithm name; an unknown name is [`ALGO_OTHER`].
pub fn algo_code(name: &str) -> u32 {
    ALGO_CODES
        .iter()
        .find(|(_, n)| *n == name)
        .map_or(ALGO_OTHER, |(code, _)| *code)
}

/// [`EmulatorStatus::phase`]: the emulator is publishing.
pub const PHASE_RUNNING: u32 = 1;
/// [`EmulatorStatus::phase`]: the emulator has published its last sample; the statistics are final.
pub const PHASE_FINISHED: u32 = 2;

/// The C spelling of a wire field's Rust type, as the field tables and foreign-language peers
/// name it (`uint64_t`, `double[3]`, `char[32]`: a name is bytes, NUL-padded UTF-8).
pub trait CType {
    /// The C spelling (`uint64_t`, `double[3]`, a nested struct's name).
    const C_TYPE: &'static str;
    /// The fields of a nested struct (listed flat in the field tables); empty for scalars and
    /// arrays.
    const FIELDS: &'static [FieldDesc] = &[];
}

impl CType for u32 {
    const C_TYPE: &'static str = "uint32_t";
}

impl CType for u64 {
    const C_TYPE: &'static str = "uint64_t";
}

impl CType for f64 {
    const C_TYPE: &'static str = "double";
}

/// `CType` of the fixed-size arrays the payloads use: `[elem; n]` is `c_elem[n]`.
macro_rules! c_arrays {
    ($($elem:ty => $c_elem:literal [$($n:literal),+]);+ $(;)?) => {$($(
        impl CType for [$elem; $n] {
            const C_TYPE: &'static str = concat!($c_elem, "[", $n, "]");
        }
    )+)+};
}

c_arrays! {
    u8 => "char" [32];
    f64 => "double" [3, 4];
}

/// One row of a payload's field table (docs/wire-abi.md's tables are printed from these).
#[derive(Debug, Clone, Copy)]
pub struct FieldDesc {
    /// The field's name.
    pub name: &'static str,
    /// Offset in the payload, bytes.
    pub offset: usize,
    /// Size, bytes.
    pub size: usize,
    /// The C type ([`CType`]).
    pub c_type: &'static str,
    /// The unit or meaning (the tables' last column).
    pub unit: &'static str,
    /// The fields of a nested struct ([`VehicleState`]), offsets relative to it; empty otherwise.
    pub nested: &'static [FieldDesc],
}

/// A payload's type name, size, alignment and fields.
#[derive(Debug, Clone, Copy)]
pub struct PayloadDesc {
    /// The versioned iceoryx2 type name (`ycoo.RadarSample.v2`).
    pub type_name: &'static str,
    /// Size, bytes.
    pub size: usize,
    /// Alignment, bytes.
    pub align: usize,
    /// The fields, in memory order.
    pub fields: &'static [FieldDesc],
}

impl PayloadDesc {
    /// The fields as foreign-language peers and the tables see them: a nested struct's fields in
    /// its place, with their offsets in the payload (names stay flat: `x_m`, not `state.x_m`).
    pub fn flat_fields(&self) -> Vec<FieldDesc> {
        let mut out = Vec::with_capacity(self.fields.len());
        for fd in self.fields {
            if fd.nested.is_empty() {
                out.push(*fd);
            } else {
                out.extend(fd.nested.iter().map(|inner| FieldDesc {
                    offset: fd.offset + inner.offset,
                    ..*inner
                }));
            }
        }
        out
    }
}

/// The [`FieldDesc`]s of struct `$name` from its field list (offsets and sizes from the compiler,
/// C types from [`CType`]).
macro_rules! field_descs {
    ($name:ident { $($field:ident: $ty:ty => $unit:literal),+ $(,)? }) => {
        &[$(
            FieldDesc {
                name: stringify!($field),
                offset: offset_of!($name, $field),
                size: size_of::<$ty>(),
                c_type: <$ty as CType>::C_TYPE,
                unit: $unit,
                nested: <$ty as CType>::FIELDS,
            },
        )+]
    };
}

/// Defines every payload and [`PAYLOADS`] from one list: each struct becomes `#[repr(C)]` and
/// `ZeroCopySend` with its versioned type name, and its [`PayloadDesc`] takes the offsets and
/// sizes from the compiler (`offset_of!`, `size_of`), the C types from [`CType`] and the unit or
/// meaning of each field from the text after its `=>`.
macro_rules! payloads {
    ($(
        $(#[$attr:meta])*
        pub struct $name:ident: $type_name:literal {
            $(
                $(#[$field_attr:meta])*
                pub $field:ident: $ty:ty => $unit:literal,
            )+
        }
    )+) => {
        $(
            $(#[$attr])*
            #[derive(ZeroCopySend)]
            #[type_name($type_name)]
            #[repr(C)]
            pub struct $name {
                $(
                    $(#[$field_attr])*
                    pub $field: $ty,
                )+
            }
        )+

        /// The layout of every payload, in the order they are defined (checked against the
        /// committed field tables by the tests).
        pub const PAYLOADS: [PayloadDesc; [$($type_name),+].len()] = [$(
            PayloadDesc {
                type_name: $type_name,
                size: size_of::<$name>(),
                align: align_of::<$name>(),
                fields: field_descs!($name { $($field: $ty => $unit),+ }),
            },
        )+];
    };
}

/// The vehicle state on the wire, a truth's ([`TruthSample::state`]) or an estimate's
/// ([`Estimate::state`]): the one place its fields are declared. The field tables and
/// foreign-language peers see its fields flat, in its place.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct VehicleState {
    /// X position, m.
    pub x_m: f64,
    /// Y position, m.
    pub y_m: f64,
    /// Speed, m/s.
    pub v_mps: f64,
    /// Heading, counter-clockwise from +x, rad.
    pub psi_rad: f64,
    /// Steering angle (an estimate's is 0 for algorithms that do not estimate it).
    pub delta_f_rad: f64,
    /// Acceleration (an estimate's is 0 likewise).
    pub accel_mps2: f64,
}

impl CType for VehicleState {
    const C_TYPE: &'static str = "VehicleState";
    const FIELDS: &'static [FieldDesc] = field_descs!(VehicleState {
        x_m: f64 => "m",
        y_m: f64 => "m",
        v_mps: f64 => "m/s",
        psi_rad: f64 => "rad",
        delta_f_rad: f64 => "rad",
        accel_mps2: f64 => "m/s^2",
    });
}

/// When a radar sample (or scan) was published and when and where it was answered: the clock
/// stamps of an [`Estimate`] and of a [`TrackListHeader`], listed flat in the field tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct AnswerTimes {
    /// Copied from the radar sample or scan answered.
    pub radar_publish_ns: u64,
    /// Copied from the radar sample or scan answered.
    pub radar_publish_realtime_ns: u64,
    /// Copied from the radar sample or scan answered: the emulator's host.
    pub radar_host_id: u64,
    /// CLOCK_MONOTONIC when the answering process took the sample.
    pub receive_ns: u64,
    /// CLOCK_MONOTONIC just before publishing the answer.
    pub publish_ns: u64,
    /// CLOCK_REALTIME at the same instant.
    pub publish_realtime_ns: u64,
    /// The answering process's host ([`HOST_ID_DOC`]).
    pub host_id: u64,
}

impl CType for AnswerTimes {
    const C_TYPE: &'static str = "AnswerTimes";
    const FIELDS: &'static [FieldDesc] = field_descs!(AnswerTimes {
        radar_publish_ns: u64 => "ns CLOCK_MONOTONIC",
        radar_publish_realtime_ns: u64 => "ns CLOCK_REALTIME",
        radar_host_id: u64 => "radar's host id",
        receive_ns: u64 => "ns CLOCK_MONOTONIC",
        publish_ns: u64 => "ns CLOCK_MONOTONIC",
        publish_realtime_ns: u64 => "ns CLOCK_REALTIME",
        host_id: u64 => "publisher host id",
    });
}

impl AnswerTimes {
    /// Whether the answer comes from another host than the radar sample (both host ids known
    /// and different): its CLOCK_MONOTONIC times cannot be compared with the radar sample's.
    pub fn cross_host(&self) -> bool {
        self.host_id != 0 && self.radar_host_id != 0 && self.host_id != self.radar_host_id
    }

    /// The time from the radar sample's publish to `t_ns`, an instant on the answering host's
    /// CLOCK_MONOTONIC (its receipt, its publish, or a monitor's receipt on that host). On one
    /// host by CLOCK_MONOTONIC; across hosts ([`Self::cross_host`]) through CLOCK_REALTIME,
    /// which the answer carries beside CLOCK_MONOTONIC at its publish, so it is only as good as
    /// the hosts' clock synchronisation (PTP or chrony). Never negative (0 instead).
    pub fn since_radar_ns(&self, t_ns: u64) -> u64 {
        if self.cross_host() {
            let t_realtime_ns = i128::from(self.publish_realtime_ns) + i128::from(t_ns)
                - i128::from(self.publish_ns);
            let d = t_realtime_ns - i128::from(self.radar_publish_realtime_ns);
            u64::try_from(d.max(0)).unwrap_or(u64::MAX)
        } else {
            t_ns.saturating_sub(self.radar_publish_ns)
        }
    }
}

payloads! {
    /// One radar measurement, published by the sensor emulator at every radar instant.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct RadarSample: "ycoo.RadarSample.v2" {
        /// Radar sample number (from 0, +1 per radar instant).
        pub seq: u64 => "radar sample number",
        /// Simulated time of the measurement, s.
        pub t_sim_s: f64 => "s (simulated)",
        /// CLOCK_MONOTONIC just before publishing.
        pub publish_ns: u64 => "ns CLOCK_MONOTONIC",
        /// CLOCK_REALTIME at the same instant: comparable on another host (as well as the
        /// hosts' clocks are synchronised).
        pub publish_realtime_ns: u64 => "ns CLOCK_REALTIME",
        /// The emulator's host ([`HOST_ID_DOC`]).
        pub host_id: u64 => "publisher host id",
        /// Measured X, m (NaN in a dropout).
        pub x_m: f64 => "m",
        /// Measured Y, m (NaN in a dropout).
        pub y_m: f64 => "m",
        /// `RADAR_*` bits.
        pub flags: u32 => "bit0 valid, bit1 dropout, bit2 last",
        /// Written as zero.
        pub _pad: u32 => "0",
    }

    /// The true vehicle state and inputs at a radar instant (same `seq` as the radar sample).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct TruthSample: "ycoo.TruthSample.v1" {
        /// The radar sample's `seq`.
        pub seq: u64 => "radar sample number",
        /// Simulated time, s.
        pub t_sim_s: f64 => "s (simulated)",
        /// The true state and inputs.
        pub state: VehicleState => "true state",
    }

    /// One estimate, published by an estimator process for each radar sample it received.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct Estimate: "ycoo.Estimate.v2" {
        /// The radar `seq` this estimate answers.
        pub seq: u64 => "radar seq answered",
        /// Estimator instance name, NUL-padded UTF-8 (see [`encode_name`]).
        pub name: [u8; NAME_LEN] => "UTF-8, NUL-padded",
        /// Algorithm code, one of the `ALGO_*` constants ([`ALGO_YCOO`] ...; the wire owns the
        /// codes, the estimators know only the names of [`algo_name`]); [`ALGO_OTHER`] = unknown.
        pub algo: u32 => "1 ycoo, 2 ycoo-robust, 3 luenberger, 4 ekf, 5 imm, 0 other",
        /// `STATUS_*` bits ([`STATUS_MEASUREMENT_USED`] ...; the same bits as
        /// `estimator_core::EstimateStatus`).
        pub status: u32 => "EstimateStatus bits",
        /// Simulated time of the estimate (the radar sample's), s.
        pub t_sim_s: f64 => "s (simulated)",
        /// When the radar sample was published, taken and answered, on which hosts.
        pub times: AnswerTimes => "answer times",
        /// Thread CPU time (CLOCK_THREAD_CPUTIME_ID) spent stepping the estimator for this sample.
        pub compute_ns: u64 => "ns thread CPU time",
        /// The estimated state (inputs 0 where the algorithm does not estimate them).
        pub state: VehicleState => "estimated state",
        /// YCOO blend weights of observers 1-3 (0 for other algorithms).
        pub weights: [f64; 3] => "YCOO weights, 0 otherwise",
        /// Diagonal of the state covariance [x, y, v, psi] (filters only; NaN otherwise).
        pub variance: [f64; 4] => "x m^2, y m^2, v (m/s)^2, psi rad^2; NaN if none",
        /// Process id of the publisher (lets the monitor read its CPU load; 0 = unknown).
        pub pid: u32 => "publisher process id",
        /// Written as zero.
        pub _pad: u32 => "0",
    }

    /// Published by the emulator when it starts and when it ends (the end one carries its pacing
    /// statistics). Kept as service history so that a late monitor still sees it.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct EmulatorStatus: "ycoo.EmulatorStatus.v2" {
        /// `PHASE_*`.
        pub phase: u32 => "1 running, 2 finished",
        /// The emulator's process id.
        pub pid: u32 => "emulator process id",
        /// Radar rate, Hz.
        pub rate_hz: f64 => "Hz",
        /// Radar samples published so far (all of them when finished).
        pub samples: u64 => "radar samples published",
        /// Seq of the last sample published (u64::MAX when none yet).
        pub last_seq: u64 => "UINT64_MAX if none",
        /// Wake-up lateness of the pacing loop (actual wake-up minus absolute deadline).
        pub wake_lateness_p50_ns: u64 => "ns",
        /// 99th percentile of the same, ns.
        pub wake_lateness_p99_ns: u64 => "ns",
        /// Largest of the same, ns.
        pub wake_lateness_max_ns: u64 => "ns",
        /// Ticks that woke up after the next tick's deadline (the loop then catches up without
        /// drift).
        pub overruns: u64 => "ticks later than the next deadline",
        /// Scenario name, NUL-padded UTF-8.
        pub scenario: [u8; NAME_LEN] => "UTF-8, NUL-padded",
        /// The emulator's host (its `pid` is a process of that host).
        pub host_id: u64 => "publisher host id",
    }

    /// Multi-target scan: the user header of one radar scan (service `scan`); the payload is a
    /// slice of [`Detection`]s (true detections and clutter, in no particular order, no vehicle
    /// ids).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct ScanHeader: "ycoo.ScanHeader.v2" {
        /// Scan number (starts at 0, +1 per scan) that pairs the scan, its truth and track lists.
        pub seq: u64 => "scan number",
        /// Simulated time of the scan, s.
        pub t_sim_s: f64 => "s (simulated)",
        /// CLOCK_MONOTONIC just before publishing.
        pub publish_ns: u64 => "ns CLOCK_MONOTONIC",
        /// CLOCK_REALTIME at the same instant.
        pub publish_realtime_ns: u64 => "ns CLOCK_REALTIME",
        /// The emulator's host.
        pub host_id: u64 => "publisher host id",
        /// Detections the scan had but the slice could not hold (counted, never a crash).
        pub overflow: u32 => "detections not carried",
        /// `RADAR_LAST` on the last scan of a run; other bits reserved (0).
        pub flags: u32 => "bit2 last",
    }

    /// One detection of a scan.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Detection: "ycoo.Detection.v1" {
        /// X position, m.
        pub x_m: f64 => "m",
        /// Y position, m.
        pub y_m: f64 => "m",
    }

    /// Multi-target truth: the user header of one truth scan (service `truth-scan`); the payload
    /// is a slice of [`TruthVehicle`] (every vehicle inside the field of view at the scan).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct TruthScanHeader: "ycoo.TruthScanHeader.v1" {
        /// The scan's `seq`.
        pub seq: u64 => "scan number",
        /// Simulated time of the scan, s.
        pub t_sim_s: f64 => "s (simulated)",
        /// Vehicles the slice could not hold.
        pub overflow: u32 => "vehicles not carried",
        /// Written as zero.
        pub _pad: u32 => "0",
    }

    /// One true vehicle of a truth scan.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct TruthVehicle: "ycoo.TruthVehicle.v1" {
        /// The vehicle's id in the scene.
        pub id: u64 => "vehicle id",
        /// X position, m.
        pub x_m: f64 => "m",
        /// Y position, m.
        pub y_m: f64 => "m",
        /// Speed, m/s.
        pub v_mps: f64 => "m/s",
        /// Heading, counter-clockwise from +x, rad.
        pub psi_rad: f64 => "rad",
    }

    /// Multi-target tracks: the user header of one track list (service `tracks`), published by a
    /// tracker process for each scan it received; the payload is a slice of [`TrackEntry`] (the
    /// confirmed tracks).
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct TrackListHeader: "ycoo.TrackListHeader.v2" {
        /// The scan `seq` this list answers.
        pub seq: u64 => "scan seq answered",
        /// Tracker instance name, NUL-padded UTF-8.
        pub name: [u8; NAME_LEN] => "UTF-8, NUL-padded",
        /// `ALGO_*` code of the per-track estimator.
        pub algo: u32 => "ALGO_* code of the track filter",
        /// Publisher process id.
        pub pid: u32 => "publisher process id",
        /// Simulated time of the scan answered, s.
        pub t_sim_s: f64 => "s (simulated)",
        /// When the scan was published, taken and answered, on which hosts.
        pub times: AnswerTimes => "answer times",
        /// Thread CPU time spent on this scan.
        pub compute_ns: u64 => "ns thread CPU time",
        /// Tracks the slice could not hold.
        pub overflow: u32 => "tracks not carried",
        /// Detections of the scan this tracker refused (NaN, out of the slice, ...).
        pub refused_detections: u32 => "detections refused",
    }

    /// One confirmed track of a track list.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct TrackEntry: "ycoo.TrackEntry.v1" {
        /// Stable track id (never reused within a run).
        pub track_id: u64 => "stable track id",
        /// X position, m.
        pub x_m: f64 => "m",
        /// Y position, m.
        pub y_m: f64 => "m",
        /// Speed, m/s.
        pub v_mps: f64 => "m/s",
        /// Heading, counter-clockwise from +x, rad.
        pub psi_rad: f64 => "rad",
    }
}

impl RadarSample {
    /// Whether the position fields hold a measurement ([`RADAR_VALID`]).
    pub fn is_valid(&self) -> bool {
        self.flags & RADAR_VALID != 0
    }
    /// Whether this is the run's last sample ([`RADAR_LAST`]).
    pub fn is_last(&self) -> bool {
        self.flags & RADAR_LAST != 0
    }
}

/// Encodes `name` as NUL-padded UTF-8; fails if it is empty, longer than [`NAME_LEN`] bytes or
/// contains a NUL.
pub fn encode_name(name: &str) -> Result<[u8; NAME_LEN], crate::BadName> {
    let bad = |reason| crate::BadName {
        given: name.to_string(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("empty"));
    }
    if name.len() > NAME_LEN {
        return Err(bad("longer than 32 bytes"));
    }
    if name.as_bytes().contains(&0) {
        return Err(bad("contains NUL"));
    }
    let mut out = [0u8; NAME_LEN];
    out[..name.len()].copy_from_slice(name.as_bytes());
    Ok(out)
}

/// Encodes an instance name (an estimator's or a tracker's `--name`): the project's one rule for
/// names, 1 to 31 bytes of `[A-Za-z0-9_.-]`, not `.` or `..` (it also becomes part of an iceoryx2
/// node name, which allows no other characters).
pub fn encode_instance_name(name: &str) -> Result<[u8; NAME_LEN], crate::BadName> {
    let bad = |reason| crate::BadName {
        given: name.to_string(),
        reason,
    };
    if name.is_empty() || name.len() >= NAME_LEN {
        return Err(bad("must have 1 to 31 bytes"));
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-'))
    {
        return Err(bad("only letters, digits, '_', '.' and '-' are allowed"));
    }
    if name == "." || name == ".." || name.contains("..") {
        return Err(bad("must not be '.' or '..' or contain '..'"));
    }
    encode_name(name)
}

/// Decodes a NUL-padded name; invalid UTF-8 is replaced (a foreign publisher cannot crash us).
pub fn decode_name(raw: &[u8; NAME_LEN]) -> String {
    let end = raw.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
    String::from_utf8_lossy(&raw[..end]).into_owned()
}

/// The field tables of [`PAYLOADS`] as Markdown (docs/wire-abi.md, for foreign-language authors).
pub fn field_table_markdown() -> String {
    let mut out = String::new();
    for p in PAYLOADS {
        out.push_str(&format!(
            "\n`{}` (size {} bytes, alignment {})\n\n| offset | size | field | C type | unit / meaning |\n|---:|---:|---|---|---|\n",
            p.type_name, p.size, p.align
        ));
        for fd in p.flat_fields() {
            out.push_str(&format!(
                "| {} | {} | `{}` | `{}` | {} |\n",
                fd.offset, fd.size, fd.name, fd.c_type, fd.unit
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    /// Type name, size and alignment of every payload, as peers in other languages rely on them
    /// (a change here is an ABI change and must bump the `.vN` suffix).
    const ABI: [(&str, usize, usize); 10] = [
        ("ycoo.RadarSample.v2", 64, 8),
        ("ycoo.TruthSample.v1", 64, 8),
        ("ycoo.Estimate.v2", 232, 8),
        ("ycoo.EmulatorStatus.v2", 104, 8),
        ("ycoo.ScanHeader.v2", 48, 8),
        ("ycoo.Detection.v1", 16, 8),
        ("ycoo.TruthScanHeader.v1", 24, 8),
        ("ycoo.TruthVehicle.v1", 40, 8),
        ("ycoo.TrackListHeader.v2", 128, 8),
        ("ycoo.TrackEntry.v1", 40, 8),
    ];

    #[test]
    fn sizes_and_alignments_are_the_abi() {
        let actual: Vec<_> = PAYLOADS
            .iter()
            .map(|p| (p.type_name, p.size, p.align))
            .collect();
        assert_eq!(actual, ABI);
    }

    /// Every byte is a documented field: the fields tile each struct in order, with no hole and
    /// no trailing padding (so every byte is defined on the wire).
    #[test]
    fn fields_tile_every_payload() {
        for p in PAYLOADS {
            let mut next = 0;
            for fd in p.flat_fields() {
                assert_eq!(
                    fd.offset, next,
                    "{}.{}: hole before it",
                    p.type_name, fd.name
                );
                next = fd.offset + fd.size;
            }
            assert_eq!(next, p.size, "{}: trailing padding", p.type_name);
        }
    }

    /// docs/wire-abi.md's ABI table is the generated one (`pipeline-tool abi-table`): it pins
    /// every offset, size and C type of every field.
    #[test]
    fn the_documented_table_is_the_generated_one() {
        let chapter = include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/wire-abi.md"
        ));
        assert!(
            chapter.contains(&field_table_markdown()),
            "docs/wire-abi.md's ABI table is not `pipeline-tool abi-table`'s output"
        );
    }

    #[test]
    fn c_types_follow_the_rust_types() {
        assert_eq!(<u32 as CType>::C_TYPE, "uint32_t");
        assert_eq!(<[u8; NAME_LEN] as CType>::C_TYPE, "char[32]");
        assert_eq!(<[f64; 4] as CType>::C_TYPE, "double[4]");
    }

    #[test]
    fn type_names_are_the_documented_ones() {
        // SAFETY: `type_name` only reads the derive-generated constant.
        let names = unsafe {
            [
                RadarSample::type_name(),
                TruthSample::type_name(),
                Estimate::type_name(),
                EmulatorStatus::type_name(),
                ScanHeader::type_name(),
                Detection::type_name(),
                TruthScanHeader::type_name(),
                TruthVehicle::type_name(),
                TrackListHeader::type_name(),
                TrackEntry::type_name(),
            ]
        };
        for (name, p) in names.iter().zip(PAYLOADS) {
            assert_eq!(*name, p.type_name);
        }
    }

    #[test]
    fn names_round_trip_and_bad_names_fail() {
        let raw = encode_name("ycoo-1").unwrap();
        assert_eq!(decode_name(&raw), "ycoo-1");
        assert!(encode_name("").is_err());
        assert!(encode_name(&"x".repeat(33)).is_err());
        assert_eq!(
            decode_name(&encode_name(&"y".repeat(32)).unwrap()),
            "y".repeat(32)
        );
        let mut garbage = [0xffu8; NAME_LEN];
        garbage[3] = 0;
        assert_eq!(decode_name(&garbage).chars().count(), 3);
    }

    #[test]
    fn instance_names_follow_the_one_rule() {
        for good in ["ekf", "ycoo-robust", "a.b_c-1", &"x".repeat(31)] {
            assert!(encode_instance_name(good).is_ok(), "{good}");
        }
        for bad in [
            "",
            "ünï",
            "a b",
            "a/b",
            "..",
            "a..b",
            &"x".repeat(32),
            "tab\t",
        ] {
            assert!(encode_instance_name(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn field_table_lists_every_field() {
        let table = field_table_markdown();
        for p in PAYLOADS {
            assert!(table.contains(p.type_name));
            for fd in p.flat_fields() {
                assert!(table.contains(&format!("`{}`", fd.name)));
            }
        }
    }
}
