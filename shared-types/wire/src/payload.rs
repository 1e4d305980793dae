//! The payloads on the wire. Every struct is `#[repr(C)]`, contains only fixed-size plain data and
//! carries a versioned iceoryx2 type name: opening a service compares only type name, size and
//! alignment, so the `.vN` suffix is the ABI guard and must be bumped on every layout change.
//!
//! Conventions: times `*_ns` are CLOCK_MONOTONIC nanoseconds of the machine (all processes share
//! the clock), `t_sim_s` is simulated time in seconds, positions in metres, angles in radians,
//! `seq` is the radar sample number (starts at 0, +1 per radar instant) that pairs everything.
//! Explicit `_pad` fields make every byte defined (they are written as zero).

use iceoryx2::prelude::ZeroCopySend;

/// Bytes of a fixed-size, NUL-padded UTF-8 name (estimator name, scenario name).
pub const NAME_LEN: usize = 32;

/// [`RadarSample::flags`]: the position fields hold a measurement.
pub const RADAR_VALID: u32 = 1 << 0;
/// [`RadarSample::flags`]: the scenario has a dropout at this instant (no measurement; x/y NaN).
pub const RADAR_DROPOUT: u32 = 1 << 1;
/// [`RadarSample::flags`]: this is the last sample of the run.
pub const RADAR_LAST: u32 = 1 << 2;

/// One radar measurement, published by the sensor emulator at every radar instant.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.RadarSample.v1")]
#[repr(C)]
pub struct RadarSample {
    pub seq: u64,
    pub t_sim_s: f64,
    /// CLOCK_MONOTONIC just before publishing.
    pub publish_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    /// `RADAR_*` bits.
    pub flags: u32,
    pub _pad: u32,
}

impl RadarSample {
    pub fn is_valid(&self) -> bool {
        self.flags & RADAR_VALID != 0
    }
    pub fn is_last(&self) -> bool {
        self.flags & RADAR_LAST != 0
    }
}

/// The true vehicle state and inputs at a radar instant (same `seq` as the radar sample).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.TruthSample.v1")]
#[repr(C)]
pub struct TruthSample {
    pub seq: u64,
    pub t_sim_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub v_mps: f64,
    pub psi_rad: f64,
    pub delta_f_rad: f64,
    pub accel_mps2: f64,
}

/// One estimate, published by an estimator process for each radar sample it received.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.Estimate.v1")]
#[repr(C)]
pub struct Estimate {
    /// The radar `seq` this estimate answers.
    pub seq: u64,
    /// Estimator instance name, NUL-padded UTF-8 (see [`encode_name`]).
    pub name: [u8; NAME_LEN],
    /// Algorithm code, one of the `ALGO_*` constants ([`ALGO_YCOO`] ...; the wire owns the
    /// codes, the estimators know only the names of [`algo_name`]); [`ALGO_OTHER`] = unknown.
    pub algo: u32,
    /// `STATUS_*` bits ([`STATUS_MEASUREMENT_USED`] ...; the same bits as
    /// `estimator_core::EstimateStatus`).
    pub status: u32,
    pub t_sim_s: f64,
    /// Copied from the radar sample.
    pub radar_publish_ns: u64,
    /// CLOCK_MONOTONIC when the estimator took the radar sample.
    pub receive_ns: u64,
    /// CLOCK_MONOTONIC just before publishing this estimate.
    pub publish_ns: u64,
    /// Thread CPU time (CLOCK_THREAD_CPUTIME_ID) spent stepping the estimator for this sample.
    pub compute_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub v_mps: f64,
    pub psi_rad: f64,
    /// Estimated steering angle (0 for algorithms that do not estimate it).
    pub delta_f_rad: f64,
    /// Estimated acceleration (0 likewise).
    pub accel_mps2: f64,
    /// YCOO blend weights of observers 1-3 (0 for other algorithms).
    pub weights: [f64; 3],
    /// Diagonal of the state covariance [x, y, v, psi] (filters only; NaN otherwise).
    pub variance: [f64; 4],
    /// Process id of the publisher (lets the monitor read its CPU load; 0 = unknown).
    pub pid: u32,
    pub _pad: u32,
}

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

/// The algorithm name of a wire code ([`Estimate::algo`]); unknown codes are "other".
pub fn algo_name(code: u32) -> &'static str {
    match code {
        ALGO_YCOO => "ycoo",
        ALGO_YCOO_ROBUST => "ycoo-robust",
        ALGO_LUENBERGER => "luenberger",
        ALGO_EKF => "ekf",
        ALGO_IMM => "imm",
        _ => "other",
    }
}

/// [`EmulatorStatus::phase`]: the emulator is publishing.
pub const PHASE_RUNNING: u32 = 1;
/// [`EmulatorStatus::phase`]: the emulator has published its last sample; the statistics are final.
pub const PHASE_FINISHED: u32 = 2;

/// Published by the emulator when it starts and when it ends (the end one carries its pacing
/// statistics). Kept as service history so that a late monitor still sees it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.EmulatorStatus.v1")]
#[repr(C)]
pub struct EmulatorStatus {
    /// `PHASE_*`.
    pub phase: u32,
    pub pid: u32,
    pub rate_hz: f64,
    /// Radar samples published so far (all of them when finished).
    pub samples: u64,
    /// Seq of the last sample published (u64::MAX when none yet).
    pub last_seq: u64,
    /// Wake-up lateness of the pacing loop (actual wake-up minus absolute deadline).
    pub wake_lateness_p50_ns: u64,
    pub wake_lateness_p99_ns: u64,
    pub wake_lateness_max_ns: u64,
    /// Ticks that woke up after the next tick's deadline (the loop then catches up without drift).
    pub overruns: u64,
    /// Scenario name, NUL-padded UTF-8.
    pub scenario: [u8; NAME_LEN],
}

/// Multi-target scan: the user header of one radar scan (service `scan`); the payload is a slice
/// of [`Detection`]s (true detections and clutter, in no particular order, no vehicle ids).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ycoo.ScanHeader.v1")]
#[repr(C)]
pub struct ScanHeader {
    /// Scan number (starts at 0, +1 per scan) that pairs the scan, its truth and track lists.
    pub seq: u64,
    pub t_sim_s: f64,
    /// CLOCK_MONOTONIC just before publishing.
    pub publish_ns: u64,
    /// Detections the scan had but the slice could not hold (counted, never a crash).
    pub overflow: u32,
    /// `RADAR_LAST` on the last scan of a run; other bits reserved (0).
    pub flags: u32,
}

/// One detection of a scan.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.Detection.v1")]
#[repr(C)]
pub struct Detection {
    pub x_m: f64,
    pub y_m: f64,
}

/// Multi-target truth: the user header of one truth scan (service `truth-scan`); the payload is
/// a slice of [`TruthVehicle`] (every vehicle inside the field of view at the scan).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ycoo.TruthScanHeader.v1")]
#[repr(C)]
pub struct TruthScanHeader {
    pub seq: u64,
    pub t_sim_s: f64,
    /// Vehicles the slice could not hold.
    pub overflow: u32,
    pub _pad: u32,
}

/// One true vehicle of a truth scan.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.TruthVehicle.v1")]
#[repr(C)]
pub struct TruthVehicle {
    pub id: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub v_mps: f64,
    pub psi_rad: f64,
}

/// Multi-target tracks: the user header of one track list (service `tracks`), published by a
/// tracker process for each scan it received; the payload is a slice of [`TrackEntry`] (the
/// confirmed tracks).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ycoo.TrackListHeader.v1")]
#[repr(C)]
pub struct TrackListHeader {
    /// The scan `seq` this list answers.
    pub seq: u64,
    /// Tracker instance name, NUL-padded UTF-8.
    pub name: [u8; NAME_LEN],
    /// `ALGO_*` code of the per-track estimator.
    pub algo: u32,
    /// Publisher process id.
    pub pid: u32,
    pub t_sim_s: f64,
    /// Copied from the scan.
    pub radar_publish_ns: u64,
    /// CLOCK_MONOTONIC when the tracker took the scan.
    pub receive_ns: u64,
    /// CLOCK_MONOTONIC just before publishing.
    pub publish_ns: u64,
    /// Thread CPU time spent on this scan.
    pub compute_ns: u64,
    /// Tracks the slice could not hold.
    pub overflow: u32,
    /// Detections of the scan this tracker refused (NaN, out of the slice, ...).
    pub refused_detections: u32,
}

/// One confirmed track of a track list.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ycoo.TrackEntry.v1")]
#[repr(C)]
pub struct TrackEntry {
    /// Stable track id (never reused within a run).
    pub track_id: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub v_mps: f64,
    pub psi_rad: f64,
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

/// One row of a payload's field table (the README table is printed from these).
#[derive(Debug, Clone, Copy)]
pub struct FieldDesc {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    pub c_type: &'static str,
    pub unit: &'static str,
}

const fn f(
    name: &'static str,
    offset: usize,
    size: usize,
    c_type: &'static str,
    unit: &'static str,
) -> FieldDesc {
    FieldDesc {
        name,
        offset,
        size,
        c_type,
        unit,
    }
}

/// A payload's type name, size, alignment and fields.
#[derive(Debug, Clone, Copy)]
pub struct PayloadDesc {
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: &'static [FieldDesc],
}

/// The documented layout of every payload (checked against the compiler by the layout test).
pub const PAYLOADS: [PayloadDesc; 10] = [
    PayloadDesc {
        type_name: "ycoo.RadarSample.v1",
        size: 48,
        align: 8,
        fields: &[
            f("seq", 0, 8, "uint64_t", "radar sample number"),
            f("t_sim_s", 8, 8, "double", "s (simulated)"),
            f("publish_ns", 16, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("x_m", 24, 8, "double", "m"),
            f("y_m", 32, 8, "double", "m"),
            f(
                "flags",
                40,
                4,
                "uint32_t",
                "bit0 valid, bit1 dropout, bit2 last",
            ),
            f("_pad", 44, 4, "uint32_t", "0"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.TruthSample.v1",
        size: 64,
        align: 8,
        fields: &[
            f("seq", 0, 8, "uint64_t", "radar sample number"),
            f("t_sim_s", 8, 8, "double", "s (simulated)"),
            f("x_m", 16, 8, "double", "m"),
            f("y_m", 24, 8, "double", "m"),
            f("v_mps", 32, 8, "double", "m/s"),
            f("psi_rad", 40, 8, "double", "rad"),
            f("delta_f_rad", 48, 8, "double", "rad"),
            f("accel_mps2", 56, 8, "double", "m/s^2"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.Estimate.v1",
        size: 200,
        align: 8,
        fields: &[
            f("seq", 0, 8, "uint64_t", "radar seq answered"),
            f("name", 8, 32, "char[32]", "UTF-8, NUL-padded"),
            f(
                "algo",
                40,
                4,
                "uint32_t",
                "1 ycoo, 2 ycoo-robust, 3 luenberger, 4 ekf, 5 imm, 0 other",
            ),
            f("status", 44, 4, "uint32_t", "EstimateStatus bits"),
            f("t_sim_s", 48, 8, "double", "s (simulated)"),
            f("radar_publish_ns", 56, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("receive_ns", 64, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("publish_ns", 72, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("compute_ns", 80, 8, "uint64_t", "ns thread CPU time"),
            f("x_m", 88, 8, "double", "m"),
            f("y_m", 96, 8, "double", "m"),
            f("v_mps", 104, 8, "double", "m/s"),
            f("psi_rad", 112, 8, "double", "rad"),
            f("delta_f_rad", 120, 8, "double", "rad"),
            f("accel_mps2", 128, 8, "double", "m/s^2"),
            f("weights", 136, 24, "double[3]", "YCOO weights, 0 otherwise"),
            f(
                "variance",
                160,
                32,
                "double[4]",
                "x m^2, y m^2, v (m/s)^2, psi rad^2; NaN if none",
            ),
            f("pid", 192, 4, "uint32_t", "publisher process id"),
            f("_pad", 196, 4, "uint32_t", "0"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.EmulatorStatus.v1",
        size: 96,
        align: 8,
        fields: &[
            f("phase", 0, 4, "uint32_t", "1 running, 2 finished"),
            f("pid", 4, 4, "uint32_t", "emulator process id"),
            f("rate_hz", 8, 8, "double", "Hz"),
            f("samples", 16, 8, "uint64_t", "radar samples published"),
            f("last_seq", 24, 8, "uint64_t", "UINT64_MAX if none"),
            f("wake_lateness_p50_ns", 32, 8, "uint64_t", "ns"),
            f("wake_lateness_p99_ns", 40, 8, "uint64_t", "ns"),
            f("wake_lateness_max_ns", 48, 8, "uint64_t", "ns"),
            f(
                "overruns",
                56,
                8,
                "uint64_t",
                "ticks later than the next deadline",
            ),
            f("scenario", 64, 32, "char[32]", "UTF-8, NUL-padded"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.ScanHeader.v1",
        size: 32,
        align: 8,
        fields: &[
            f("seq", 0, 8, "uint64_t", "scan number"),
            f("t_sim_s", 8, 8, "double", "s (simulated)"),
            f("publish_ns", 16, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("overflow", 24, 4, "uint32_t", "detections not carried"),
            f("flags", 28, 4, "uint32_t", "bit2 last"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.Detection.v1",
        size: 16,
        align: 8,
        fields: &[f("x_m", 0, 8, "double", "m"), f("y_m", 8, 8, "double", "m")],
    },
    PayloadDesc {
        type_name: "ycoo.TruthScanHeader.v1",
        size: 24,
        align: 8,
        fields: &[
            f("seq", 0, 8, "uint64_t", "scan number"),
            f("t_sim_s", 8, 8, "double", "s (simulated)"),
            f("overflow", 16, 4, "uint32_t", "vehicles not carried"),
            f("_pad", 20, 4, "uint32_t", "0"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.TruthVehicle.v1",
        size: 40,
        align: 8,
        fields: &[
            f("id", 0, 8, "uint64_t", "vehicle id"),
            f("x_m", 8, 8, "double", "m"),
            f("y_m", 16, 8, "double", "m"),
            f("v_mps", 24, 8, "double", "m/s"),
            f("psi_rad", 32, 8, "double", "rad"),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.TrackListHeader.v1",
        size: 96,
        align: 8,
        fields: &[
            f("seq", 0, 8, "uint64_t", "scan seq answered"),
            f("name", 8, 32, "char[32]", "UTF-8, NUL-padded"),
            f("algo", 40, 4, "uint32_t", "ALGO_* code of the track filter"),
            f("pid", 44, 4, "uint32_t", "publisher process id"),
            f("t_sim_s", 48, 8, "double", "s (simulated)"),
            f("radar_publish_ns", 56, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("receive_ns", 64, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("publish_ns", 72, 8, "uint64_t", "ns CLOCK_MONOTONIC"),
            f("compute_ns", 80, 8, "uint64_t", "ns thread CPU time"),
            f("overflow", 88, 4, "uint32_t", "tracks not carried"),
            f(
                "refused_detections",
                92,
                4,
                "uint32_t",
                "detections refused",
            ),
        ],
    },
    PayloadDesc {
        type_name: "ycoo.TrackEntry.v1",
        size: 40,
        align: 8,
        fields: &[
            f("track_id", 0, 8, "uint64_t", "stable track id"),
            f("x_m", 8, 8, "double", "m"),
            f("y_m", 16, 8, "double", "m"),
            f("v_mps", 24, 8, "double", "m/s"),
            f("psi_rad", 32, 8, "double", "rad"),
        ],
    },
];

/// The field tables of [`PAYLOADS`] as Markdown (for the README and foreign-language authors).
pub fn field_table_markdown() -> String {
    let mut out = String::new();
    for p in PAYLOADS {
        out.push_str(&format!(
            "\n`{}` (size {} bytes, alignment {})\n\n| offset | size | field | C type | unit / meaning |\n|---:|---:|---|---|---|\n",
            p.type_name, p.size, p.align
        ));
        for fd in p.fields {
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
    use std::mem::{align_of, offset_of, size_of};

    fn desc(type_name: &str) -> PayloadDesc {
        PAYLOADS
            .into_iter()
            .find(|p| p.type_name == type_name)
            .unwrap()
    }

    /// Asserts that the documented fields are exactly `actual` (name, offset, size), in order,
    /// that they tile the struct without holes, and that the size and alignment match.
    fn check(type_name: &str, size: usize, align: usize, actual: &[(&str, usize, usize)]) {
        let d = desc(type_name);
        assert_eq!(d.size, size, "{type_name} size");
        assert_eq!(d.align, align, "{type_name} align");
        assert_eq!(d.fields.len(), actual.len(), "{type_name} field count");
        let mut next = 0;
        for (doc, &(name, offset, fsize)) in d.fields.iter().zip(actual) {
            assert_eq!(doc.name, name, "{type_name} field order");
            assert_eq!(doc.offset, offset, "{type_name}.{name} offset");
            assert_eq!(doc.size, fsize, "{type_name}.{name} size");
            assert_eq!(offset, next, "{type_name}.{name}: hole before it");
            next = offset + fsize;
        }
        assert_eq!(next, size, "{type_name}: trailing padding");
    }

    macro_rules! fields {
        ($t:ty; $($field:ident : $ft:ty),* $(,)?) => {
            &[$((stringify!($field), offset_of!($t, $field), size_of::<$ft>())),*]
        };
    }

    #[test]
    fn radar_sample_layout() {
        check(
            "ycoo.RadarSample.v1",
            size_of::<RadarSample>(),
            align_of::<RadarSample>(),
            fields!(RadarSample; seq: u64, t_sim_s: f64, publish_ns: u64, x_m: f64, y_m: f64,
                flags: u32, _pad: u32),
        );
        assert_eq!(size_of::<RadarSample>(), 48);
    }

    #[test]
    fn truth_sample_layout() {
        check(
            "ycoo.TruthSample.v1",
            size_of::<TruthSample>(),
            align_of::<TruthSample>(),
            fields!(TruthSample; seq: u64, t_sim_s: f64, x_m: f64, y_m: f64, v_mps: f64,
                psi_rad: f64, delta_f_rad: f64, accel_mps2: f64),
        );
        assert_eq!(size_of::<TruthSample>(), 64);
    }

    #[test]
    fn estimate_layout() {
        check(
            "ycoo.Estimate.v1",
            size_of::<Estimate>(),
            align_of::<Estimate>(),
            fields!(Estimate; seq: u64, name: [u8; NAME_LEN], algo: u32, status: u32,
                t_sim_s: f64, radar_publish_ns: u64, receive_ns: u64, publish_ns: u64,
                compute_ns: u64, x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64,
                delta_f_rad: f64, accel_mps2: f64, weights: [f64; 3], variance: [f64; 4],
                pid: u32, _pad: u32),
        );
        assert_eq!(size_of::<Estimate>(), 200);
    }

    #[test]
    fn emulator_status_layout() {
        check(
            "ycoo.EmulatorStatus.v1",
            size_of::<EmulatorStatus>(),
            align_of::<EmulatorStatus>(),
            fields!(EmulatorStatus; phase: u32, pid: u32, rate_hz: f64, samples: u64,
                last_seq: u64, wake_lateness_p50_ns: u64, wake_lateness_p99_ns: u64,
                wake_lateness_max_ns: u64, overruns: u64, scenario: [u8; NAME_LEN]),
        );
        assert_eq!(size_of::<EmulatorStatus>(), 96);
    }

    #[test]
    fn multi_target_layouts() {
        check(
            "ycoo.ScanHeader.v1",
            size_of::<ScanHeader>(),
            align_of::<ScanHeader>(),
            fields!(ScanHeader; seq: u64, t_sim_s: f64, publish_ns: u64, overflow: u32, flags: u32),
        );
        check(
            "ycoo.Detection.v1",
            size_of::<Detection>(),
            align_of::<Detection>(),
            fields!(Detection; x_m: f64, y_m: f64),
        );
        check(
            "ycoo.TruthScanHeader.v1",
            size_of::<TruthScanHeader>(),
            align_of::<TruthScanHeader>(),
            fields!(TruthScanHeader; seq: u64, t_sim_s: f64, overflow: u32, _pad: u32),
        );
        check(
            "ycoo.TruthVehicle.v1",
            size_of::<TruthVehicle>(),
            align_of::<TruthVehicle>(),
            fields!(TruthVehicle; id: u64, x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64),
        );
        check(
            "ycoo.TrackListHeader.v1",
            size_of::<TrackListHeader>(),
            align_of::<TrackListHeader>(),
            fields!(TrackListHeader; seq: u64, name: [u8; NAME_LEN], algo: u32, pid: u32,
                t_sim_s: f64, radar_publish_ns: u64, receive_ns: u64, publish_ns: u64,
                compute_ns: u64, overflow: u32, refused_detections: u32),
        );
        check(
            "ycoo.TrackEntry.v1",
            size_of::<TrackEntry>(),
            align_of::<TrackEntry>(),
            fields!(TrackEntry; track_id: u64, x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64),
        );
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
            for fd in p.fields {
                assert!(table.contains(&format!("`{}`", fd.name)));
            }
        }
    }
}
