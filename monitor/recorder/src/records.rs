//! The JSON messages of a recording, one type per channel kind. The same types are written
//! (serde_json) and read back ([`crate::read`]); their JSON Schemas (the MCAP schema records) are
//! derived from them with schemars, so a field added here is in the schema too.
//!
//! Conventions are the wire's (`wire::payload`): `*_ns` CLOCK_MONOTONIC nanoseconds,
//! `t_sim_s` simulated seconds, metres, radians (plus `psi_deg` for plotting). JSON has no NaN:
//! a non-finite float (a dropout's position, a missing variance) is written as `null` and read
//! back as NaN. `recorded_ns` is when the recorder took the sample from shared memory. A message's
//! MCAP log time is CLOCK_REALTIME (see [`crate::writer`]); the readers order messages by their
//! monotonic stamp (`Record::monotonic_ns`), which a step of the realtime clock cannot reorder.

/// The Foxglove frame every position is in.
pub const FRAME_ID: &str = "world";

use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use wire::payload::{
    algo_name, decode_name, AnswerTimes, EmulatorStatus, Estimate, RadarSample, TruthSample,
    VehicleState, PHASE_FINISHED, PHASE_RUNNING, RADAR_DROPOUT, RADAR_LAST, RADAR_VALID,
};

/// A message type of a recording: its MCAP schema name (the JSON Schema's title).
pub trait Record: Serialize + DeserializeOwned + JsonSchema {
    /// Schema name, e.g. `ycoo.RadarSample` (the wire's type name without the ABI version: the
    /// JSON form is versioned by its fields, unknown fields are ignored when reading).
    const SCHEMA_NAME: &'static str;

    /// The message's CLOCK_MONOTONIC time (ns): its publish time (for a truth or truth scan, its
    /// radar sample's or scan's; for a status, its receipt), the order the readers return.
    fn monotonic_ns(&self) -> u64;
}

/// Non-finite floats as `null` (JSON has no NaN), `null` read back as NaN.
pub(crate) mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Arrays of floats with [`nan_as_null`] elements.
mod nan_as_null_array {
    use serde::de::Error;
    use serde::ser::SerializeTuple;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer, const N: usize>(v: &[f64; N], s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for x in v {
            t.serialize_element(&x.is_finite().then_some(*x))?;
        }
        t.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[f64; N], D::Error> {
        let v = Vec::<Option<f64>>::deserialize(d)?;
        let n = v.len();
        let mut out = [f64::NAN; N];
        if n != N {
            return Err(D::Error::invalid_length(n, &"the array's fixed length"));
        }
        for (o, x) in out.iter_mut().zip(v) {
            *o = x.unwrap_or(f64::NAN);
        }
        Ok(out)
    }
}

/// A position in the plane, flattened into its message (`x_m`, `y_m`): a radar measurement, a
/// detection, or the position of a pose; a non-finite value (a dropout, a diverged estimate) is
/// `null`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedPoint {
    /// X (m).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub x_m: f64,
    /// Y (m).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub y_m: f64,
}

/// Where a vehicle is, how fast and where it heads: the pose every recorded truth, estimate,
/// vehicle and track carries, flattened into its message (`x_m`, `y_m`, `v_mps`, `psi_rad`,
/// `psi_deg`); a non-finite value is `null`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedPose {
    /// Position (`x_m`, `y_m` in the message).
    #[serde(flatten)]
    pub position: RecordedPoint,
    /// Speed (m/s).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub v_mps: f64,
    /// Heading (rad).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub psi_rad: f64,
    /// Heading (deg) (psi_rad in degrees, for plots).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub psi_deg: f64,
}

impl RecordedPose {
    /// The pose at `(x_m, y_m)` (m) with speed `v_mps` (m/s) and heading `psi_rad` (rad).
    pub fn new(x_m: f64, y_m: f64, v_mps: f64, psi_rad: f64) -> Self {
        Self {
            position: RecordedPoint { x_m, y_m },
            v_mps,
            psi_rad,
            psi_deg: psi_rad.to_degrees(),
        }
    }
}

/// The wire's [`VehicleState`] as recorded: the pose plus steering and acceleration, flattened
/// into a truth's or an estimate's message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedState {
    /// Position, speed and heading.
    #[serde(flatten)]
    pub pose: RecordedPose,
    /// Steering angle (rad) (an estimate's is 0 if not estimated).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub delta_f_rad: f64,
    /// Acceleration (m/s^2) (an estimate's is 0 if not estimated).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub accel_mps2: f64,
}

impl RecordedState {
    /// The recorded form of a wire state.
    pub fn from_wire(s: &VehicleState) -> Self {
        Self {
            pose: RecordedPose::new(s.x_m, s.y_m, s.v_mps, s.psi_rad),
            delta_f_rad: s.delta_f_rad,
            accel_mps2: s.accel_mps2,
        }
    }

    /// The wire state again (`psi_deg` is derived, not carried).
    pub fn to_wire(&self) -> VehicleState {
        VehicleState {
            x_m: self.pose.position.x_m,
            y_m: self.pose.position.y_m,
            v_mps: self.pose.v_mps,
            psi_rad: self.pose.psi_rad,
            delta_f_rad: self.delta_f_rad,
            accel_mps2: self.accel_mps2,
        }
    }
}

/// When and where the emulator published a radar sample or a scan, listed flat in the message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedPublishStamp {
    /// CLOCK_MONOTONIC just before the emulator published it (ns).
    pub publish_ns: u64,
    /// CLOCK_REALTIME at the same instant [ns since the Unix epoch] (0 in older recordings): the
    /// message's log time.
    #[serde(default)]
    pub publish_realtime_ns: u64,
    /// The emulator's host id (0 in older recordings: unknown).
    #[serde(default)]
    pub host_id: u64,
}

/// One radar sample (channel `/radar`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.RadarSample")]
pub struct RecordedRadar {
    /// Radar sample number (starts at 0, +1 per radar instant).
    pub seq: u64,
    /// Simulated time (s).
    pub t_sim_s: f64,
    /// When and where the emulator published it.
    #[serde(flatten)]
    pub stamp: RecordedPublishStamp,
    /// The measured position; null (NaN) when there is no measurement.
    #[serde(flatten)]
    pub position: RecordedPoint,
    /// Wire flag bits: bit0 valid, bit1 dropout, bit2 last.
    pub flags: u32,
    /// Bit 0 of `flags`: the position holds a measurement.
    #[serde(default)]
    pub valid: bool,
    /// Bit 1 of `flags`: a scenario dropout.
    #[serde(default)]
    pub dropout: bool,
    /// Bit 2 of `flags`: the last sample of the run.
    #[serde(default)]
    pub last: bool,
    /// CLOCK_MONOTONIC when the recorder took it (ns).
    #[serde(default)]
    pub recorded_ns: u64,
}

impl Record for RecordedRadar {
    const SCHEMA_NAME: &'static str = "ycoo.RadarSample";

    fn monotonic_ns(&self) -> u64 {
        self.stamp.publish_ns
    }
}

impl RecordedRadar {
    /// The record of `s`, taken at `recorded_ns` (CLOCK_MONOTONIC).
    pub fn from_wire(s: &RadarSample, recorded_ns: u64) -> Self {
        Self {
            seq: s.seq,
            t_sim_s: s.t_sim_s,
            stamp: RecordedPublishStamp {
                publish_ns: s.publish_ns,
                publish_realtime_ns: s.publish_realtime_ns,
                host_id: s.host_id,
            },
            position: RecordedPoint {
                x_m: s.x_m,
                y_m: s.y_m,
            },
            flags: s.flags,
            valid: s.flags & RADAR_VALID != 0,
            dropout: s.flags & RADAR_DROPOUT != 0,
            last: s.flags & RADAR_LAST != 0,
            recorded_ns,
        }
    }

    /// The wire payload again (for a replay that publishes it; `publish_ns` is the recorded one,
    /// a replaying emulator sets its own).
    pub fn to_wire(&self) -> RadarSample {
        RadarSample {
            seq: self.seq,
            t_sim_s: self.t_sim_s,
            publish_ns: self.stamp.publish_ns,
            publish_realtime_ns: self.stamp.publish_realtime_ns,
            host_id: self.stamp.host_id,
            x_m: self.position.x_m,
            y_m: self.position.y_m,
            flags: self.flags,
            _pad: 0,
        }
    }
}

/// The true state at a radar instant (channel `/truth`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.TruthSample")]
pub struct RecordedTruth {
    /// The radar seq of this instant.
    pub seq: u64,
    /// Simulated time (s).
    pub t_sim_s: f64,
    /// Publish time of the radar sample with the same seq (ns) (the emulator publishes the truth
    /// right after it; the truth payload has no time of its own; the message's log time is that
    /// sample's). Null if the recorder did not see that radar sample (the log time is then
    /// `recorded_ns` on the realtime clock).
    pub radar_publish_ns: Option<u64>,
    /// The true state.
    #[serde(flatten)]
    pub state: RecordedState,
    /// CLOCK_MONOTONIC when the recorder took it (ns).
    #[serde(default)]
    pub recorded_ns: u64,
}

impl Record for RecordedTruth {
    const SCHEMA_NAME: &'static str = "ycoo.TruthSample";

    fn monotonic_ns(&self) -> u64 {
        self.radar_publish_ns.unwrap_or(self.recorded_ns)
    }
}

impl RecordedTruth {
    /// The record of `s`, with its radar sample's publish time if known, taken at `recorded_ns` (CLOCK_MONOTONIC).
    pub fn from_wire(s: &TruthSample, radar_publish_ns: Option<u64>, recorded_ns: u64) -> Self {
        Self {
            seq: s.seq,
            t_sim_s: s.t_sim_s,
            radar_publish_ns,
            state: RecordedState::from_wire(&s.state),
            recorded_ns,
        }
    }

    /// The wire payload again (for a replay that publishes it).
    pub fn to_wire(&self) -> TruthSample {
        TruthSample {
            seq: self.seq,
            t_sim_s: self.t_sim_s,
            state: self.state.to_wire(),
        }
    }
}

/// The times of one answer (an estimate or a track list) to one input (a radar sample or a
/// scan), listed flat in the message: the wire's [`AnswerTimes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedAnswerTimes {
    /// Publish time of the input answered (ns).
    pub radar_publish_ns: u64,
    /// CLOCK_REALTIME of the input answered (ns) (0 in older recordings).
    #[serde(default)]
    pub radar_publish_realtime_ns: u64,
    /// Host id of the input answered (0: unknown).
    #[serde(default)]
    pub radar_host_id: u64,
    /// When the answering process took the input (ns).
    pub receive_ns: u64,
    /// When it published the answer (ns).
    pub publish_ns: u64,
    /// CLOCK_REALTIME at the same instant (ns) (0 in older recordings): the message's log time.
    #[serde(default)]
    pub publish_realtime_ns: u64,
    /// The answering process's host id (0: unknown).
    #[serde(default)]
    pub host_id: u64,
}

impl RecordedAnswerTimes {
    /// The recorded form of the wire's answer times.
    pub fn from_wire(t: &AnswerTimes) -> Self {
        Self {
            radar_publish_ns: t.radar_publish_ns,
            radar_publish_realtime_ns: t.radar_publish_realtime_ns,
            radar_host_id: t.radar_host_id,
            receive_ns: t.receive_ns,
            publish_ns: t.publish_ns,
            publish_realtime_ns: t.publish_realtime_ns,
            host_id: t.host_id,
        }
    }
}

/// One estimate of one estimator (channel `/estimate/<name>`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.Estimate")]
pub struct RecordedEstimate {
    /// The radar seq this estimate answers.
    pub seq: u64,
    /// Estimator instance name.
    pub name: String,
    /// Algorithm name (`ycoo`, `ycoo-robust`, `luenberger`, `ekf`, `imm`, `other`).
    pub algo: String,
    /// Wire algorithm code (1 ycoo, 2 ycoo-robust, 3 luenberger, 4 ekf, 5 imm, 0 other).
    pub algo_code: u32,
    /// EstimateStatus bits (bit0 measurement used, bit1 coasting, bit2 diverged, bit3 gated,
    /// bit4 reacquired, bit5 acquiring).
    pub status: u32,
    /// Simulated time (s).
    pub t_sim_s: f64,
    /// When the radar sample was published, taken and answered.
    #[serde(flatten)]
    pub times: RecordedAnswerTimes,
    /// Thread CPU time of the estimator step (ns).
    pub compute_ns: u64,
    /// The estimated state.
    #[serde(flatten)]
    pub state: RecordedState,
    /// YCOO blend weights of observers 1-3 (0 for other algorithms).
    #[serde(with = "nan_as_null_array")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub weights: [f64; 3],
    /// Covariance diagonal [x m^2, y m^2, v (m/s)^2, psi rad^2]; null (NaN) if none.
    #[serde(with = "nan_as_null_array")]
    #[schemars(with = "[Option<f64>; 4]")]
    pub variance: [f64; 4],
    /// Process id of the estimator.
    pub pid: u32,
    /// CLOCK_MONOTONIC when the recorder took it (ns).
    #[serde(default)]
    pub recorded_ns: u64,
}

impl Record for RecordedEstimate {
    const SCHEMA_NAME: &'static str = "ycoo.Estimate";

    fn monotonic_ns(&self) -> u64 {
        self.times.publish_ns
    }
}

impl RecordedEstimate {
    /// The record of `e`, taken at `recorded_ns` (CLOCK_MONOTONIC).
    pub fn from_wire(e: &Estimate, recorded_ns: u64) -> Self {
        Self::with_name(e, decode_name(&e.name), recorded_ns)
    }

    /// As [`RecordedEstimate::from_wire`] with the name already decoded.
    pub fn with_name(e: &Estimate, name: String, recorded_ns: u64) -> Self {
        Self {
            seq: e.seq,
            name,
            algo: algo_name(e.algo).to_string(),
            algo_code: e.algo,
            status: e.status,
            t_sim_s: e.t_sim_s,
            times: RecordedAnswerTimes::from_wire(&e.times),
            compute_ns: e.compute_ns,
            state: RecordedState::from_wire(&e.state),
            weights: e.weights,
            variance: e.variance,
            pid: e.pid,
            recorded_ns,
        }
    }
}

/// One estimate against the truth of its seq, and how long it took (channel `/error/<name>`,
/// written by the recorder for the plots; one per estimate whose truth the recorder saw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.EstimateError")]
pub struct RecordedEstimateError {
    /// The radar seq the estimate answers.
    pub seq: u64,
    /// Estimator instance name.
    pub name: String,
    /// Simulated time (s).
    pub t_sim_s: f64,
    /// Distance between the estimated and the true position (m); null if either is not finite.
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub position_error_m: f64,
    /// Estimated minus true heading, wrapped to [-180, 180) (deg).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub heading_error_deg: f64,
    /// Estimated minus true speed (m/s).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub speed_error_mps: f64,
    /// Radar publish to estimate publish (us) (CLOCK_MONOTONIC on one host, CLOCK_REALTIME
    /// between two).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub latency_us: f64,
    /// Thread CPU time of the estimator step (us).
    pub compute_us: f64,
    /// The estimate's CLOCK_MONOTONIC publish time (ns).
    pub publish_ns: u64,
}

impl Record for RecordedEstimateError {
    const SCHEMA_NAME: &'static str = "ycoo.EstimateError";

    fn monotonic_ns(&self) -> u64 {
        self.publish_ns
    }
}

impl RecordedEstimateError {
    /// The estimate's latency and compute time; the errors NaN until [`Self::pair`].
    pub fn unpaired(e: &RecordedEstimate) -> Self {
        let t = &e.times;
        let one_host = t.host_id == 0 || t.radar_host_id == 0 || t.host_id == t.radar_host_id;
        let latency_ns = if one_host {
            t.publish_ns as f64 - t.radar_publish_ns as f64
        } else if t.publish_realtime_ns != 0 && t.radar_publish_realtime_ns != 0 {
            t.publish_realtime_ns as f64 - t.radar_publish_realtime_ns as f64
        } else {
            f64::NAN
        };
        Self {
            seq: e.seq,
            name: e.name.clone(),
            t_sim_s: e.t_sim_s,
            position_error_m: f64::NAN,
            heading_error_deg: f64::NAN,
            speed_error_mps: f64::NAN,
            latency_us: latency_ns / 1e3,
            compute_us: e.compute_ns as f64 / 1e3,
            publish_ns: t.publish_ns,
        }
    }

    /// Fills in the errors of `estimate` against `truth` (both x_m, y_m, v_mps, psi_rad).
    pub fn pair(&mut self, estimate: [f64; 4], truth: [f64; 4]) {
        self.position_error_m = (estimate[0] - truth[0]).hypot(estimate[1] - truth[1]);
        self.speed_error_mps = estimate[2] - truth[2];
        self.heading_error_deg = wrap_deg((estimate[3] - truth[3]).to_degrees());
    }
}

/// An angle in degrees wrapped to [-180, 180) (NaN stays NaN).
pub fn wrap_deg(deg: f64) -> f64 {
    (deg + 180.0).rem_euclid(360.0) - 180.0
}

/// The emulator's status at its start and end (channel `/emulator/status`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.EmulatorStatus")]
pub struct RecordedStatus {
    /// 1 running, 2 finished.
    pub phase: u32,
    /// `running`, `finished` or `unknown`.
    pub phase_name: String,
    /// Emulator process id.
    pub pid: u32,
    /// Radar rate (Hz).
    pub rate_hz: f64,
    /// Radar samples published so far.
    pub samples: u64,
    /// Seq of the last sample published; null if none yet.
    pub last_seq: Option<u64>,
    /// Wake-up lateness of the pacing loop, median (ns).
    pub wake_lateness_p50_ns: u64,
    /// Wake-up lateness, 99th percentile (ns).
    pub wake_lateness_p99_ns: u64,
    /// Wake-up lateness, maximum (ns).
    pub wake_lateness_max_ns: u64,
    /// Ticks that woke up after the next tick's deadline.
    pub overruns: u64,
    /// Scenario name.
    pub scenario: String,
    /// The emulator's host id (0: unknown).
    #[serde(default)]
    pub host_id: u64,
    /// CLOCK_MONOTONIC when the recorder took it (ns) (the status payload has no time of its
    /// own: the message's log time is this, mapped to CLOCK_REALTIME).
    pub recorded_ns: u64,
}

impl Record for RecordedStatus {
    const SCHEMA_NAME: &'static str = "ycoo.EmulatorStatus";

    fn monotonic_ns(&self) -> u64 {
        self.recorded_ns
    }
}

impl RecordedStatus {
    /// The record of `s`, taken at `recorded_ns` (CLOCK_MONOTONIC).
    pub fn from_wire(s: &EmulatorStatus, recorded_ns: u64) -> Self {
        Self {
            phase: s.phase,
            phase_name: match s.phase {
                PHASE_RUNNING => "running",
                PHASE_FINISHED => "finished",
                _ => "unknown",
            }
            .to_string(),
            pid: s.pid,
            rate_hz: s.rate_hz,
            samples: s.samples,
            last_seq: (s.last_seq != u64::MAX).then_some(s.last_seq),
            wake_lateness_p50_ns: s.wake_lateness_p50_ns,
            wake_lateness_p99_ns: s.wake_lateness_p99_ns,
            wake_lateness_max_ns: s.wake_lateness_max_ns,
            overruns: s.overruns,
            scenario: decode_name(&s.scenario),
            host_id: s.host_id,
            recorded_ns,
        }
    }
}

/// `foxglove.PoseInFrame` (Foxglove's well-known schema; the 3D panel draws it as an arrow):
/// a position in the frame [`FRAME_ID`] with the heading as a yaw rotation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseInFrame {
    /// The time of the pose.
    pub timestamp: Time,
    /// The frame ([`FRAME_ID`]).
    pub frame_id: String,
    /// The pose.
    pub pose: Pose,
}

/// Foxglove's `time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: u64,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// The position, m.
    pub position: Vector3,
    /// The orientation (the heading as a yaw rotation).
    pub orientation: Quaternion,
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// X, m.
    pub x: f64,
    /// Y, m.
    pub y: f64,
    /// Z, m.
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// X component.
    pub x: f64,
    /// Y component.
    pub y: f64,
    /// Z component.
    pub z: f64,
    /// W (scalar) component.
    pub w: f64,
}

impl PoseInFrame {
    /// The pose at (`x_m`, `y_m`, 0) heading `psi_rad` (about +Z) at `time_ns`; `None` when the
    /// position or heading is not finite (a dropout, a diverged estimate).
    pub fn planar(time_ns: u64, x_m: f64, y_m: f64, psi_rad: f64) -> Option<Self> {
        if !(x_m.is_finite() && y_m.is_finite() && psi_rad.is_finite()) {
            return None;
        }
        let half = 0.5 * psi_rad;
        Some(Self {
            timestamp: Time {
                sec: time_ns / 1_000_000_000,
                nsec: (time_ns % 1_000_000_000) as u32,
            },
            frame_id: FRAME_ID.to_string(),
            pose: Pose {
                position: Vector3 {
                    x: x_m,
                    y: y_m,
                    z: 0.0,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: half.sin(),
                    w: half.cos(),
                },
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropout_position_is_null_in_json_and_nan_when_read_back() {
        let s = RadarSample {
            seq: 3,
            t_sim_s: 0.003,
            publish_ns: 42,
            x_m: f64::NAN,
            y_m: f64::NAN,
            flags: RADAR_DROPOUT,
            ..RadarSample::default()
        };
        let r = RecordedRadar::from_wire(&s, 50);
        let json = serde_json::to_string(&r).expect("serialises");
        assert!(json.contains("\"x_m\":null"), "{json}");
        assert!(json.contains("\"dropout\":true"), "{json}");
        let back: RecordedRadar = serde_json::from_str(&json).expect("parses");
        assert!(back.position.x_m.is_nan() && back.position.y_m.is_nan());
        assert_eq!(
            (back.seq, back.flags, back.stamp.publish_ns),
            (3, RADAR_DROPOUT, 42)
        );
        assert_eq!(back.to_wire().flags, s.flags);
    }

    #[test]
    fn a_missing_variance_round_trips_as_nan() {
        let mut e = RecordedEstimate::with_name(
            &Estimate {
                seq: 1,
                name: [0; 32],
                algo: 1,
                status: 1,
                t_sim_s: 0.001,
                times: wire::payload::AnswerTimes {
                    radar_publish_ns: 1,
                    receive_ns: 2,
                    publish_ns: 3,
                    ..wire::payload::AnswerTimes::default()
                },
                compute_ns: 4,
                state: VehicleState {
                    x_m: 1.0,
                    y_m: 2.0,
                    v_mps: 3.0,
                    psi_rad: 0.5,
                    ..VehicleState::default()
                },
                weights: [1.0, 0.0, 0.0],
                variance: [f64::NAN; 4],
                pid: 7,
                ..Estimate::default()
            },
            "ycoo".into(),
            9,
        );
        let json = serde_json::to_string(&e).expect("serialises");
        assert!(
            json.contains("\"variance\":[null,null,null,null]"),
            "{json}"
        );
        let back: RecordedEstimate = serde_json::from_str(&json).expect("parses");
        assert!(back.variance.iter().all(|v| v.is_nan()));
        e.variance = back.variance;
        assert_eq!(format!("{e:?}"), format!("{back:?}"));
    }

    /// A truth whose state is not finite (a scenario that blew up) is written as nulls and read
    /// back as NaN, flattened as before (`x_m` at the top level of the message).
    #[test]
    fn a_non_finite_truth_round_trips() {
        let t = TruthSample {
            seq: 4,
            t_sim_s: 0.004,
            state: VehicleState {
                x_m: f64::NAN,
                y_m: 2.0,
                v_mps: f64::INFINITY,
                psi_rad: 0.25,
                delta_f_rad: 0.01,
                accel_mps2: -1.0,
            },
        };
        let r = RecordedTruth::from_wire(&t, Some(9), 10);
        let json = serde_json::to_string(&r).expect("serialises");
        assert!(json.contains("\"x_m\":null"), "{json}");
        assert!(json.contains("\"psi_deg\":"), "{json}");
        let back: RecordedTruth = serde_json::from_str(&json).expect("parses");
        let w = back.to_wire();
        assert!(w.state.x_m.is_nan() && w.state.v_mps.is_nan());
        assert_eq!((w.seq, w.state.y_m, w.state.accel_mps2), (4, 2.0, -1.0));
    }

    #[test]
    fn a_pose_turns_the_heading_into_a_yaw_quaternion() {
        let p = PoseInFrame::planar(1_500_000_000, 1.0, 2.0, std::f64::consts::FRAC_PI_2)
            .expect("finite");
        assert_eq!(
            p.timestamp,
            Time {
                sec: 1,
                nsec: 500_000_000
            }
        );
        let q = p.pose.orientation;
        assert!((q.z - q.w).abs() < 1e-12 && (q.z * q.z + q.w * q.w - 1.0).abs() < 1e-12);
        assert!(PoseInFrame::planar(0, f64::NAN, 0.0, 0.0).is_none());
    }
}
