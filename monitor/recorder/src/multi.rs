//! The JSON messages of a multi-target recording (`sensor-emulator --scene`, `tracker-run`): one
//! scan with its detections (`/scan`), the vehicles in view (`/truth_scan`) and each tracker's
//! track list (`/tracks/<name>`), plus `foxglove.PosesInFrame` for their positions. Written and
//! read back like [`crate::records`] (same conventions: metres, radians, CLOCK_MONOTONIC `*_ns`,
//! CLOCK_REALTIME log times; a non-finite float is `null` in JSON and NaN when read back). A
//! header's `overflow` counts the elements its slice could not carry; the recorder also cuts a slice longer than
//! `pipeline_ipc::slices::MAX_SLICE_LEN` and adds the cut to `overflow`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use wire::payload::{
    algo_name, Detection, ScanHeader, TrackEntry, TrackListHeader, TruthScanHeader, TruthVehicle,
    RADAR_LAST,
};

use crate::records::{
    nan_as_null, Pose, Quaternion, Record, RecordedAnswerTimes, RecordedPoint, RecordedPose,
    RecordedPublishStamp, Time, Vector3, FRAME_ID,
};

/// One detection of a scan.
pub type RecordedDetection = RecordedPoint;

/// One radar scan (channel `/scan`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.Scan")]
pub struct RecordedScan {
    /// Scan number (starts at 0, +1 per scan).
    pub seq: u64,
    /// Simulated time (s).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub t_sim_s: f64,
    /// When and where the emulator published it.
    #[serde(flatten)]
    pub stamp: RecordedPublishStamp,
    /// Detections the scan had but did not carry.
    pub overflow: u64,
    /// Wire flag bits (bit2: the last scan of the run).
    pub flags: u32,
    /// Bit 2 of `flags`.
    #[serde(default)]
    pub last: bool,
    /// Detections carried (true detections and clutter, no ids, in no order).
    pub detections: Vec<RecordedDetection>,
    /// CLOCK_MONOTONIC when the recorder took it (ns).
    #[serde(default)]
    pub recorded_ns: u64,
}

impl Record for RecordedScan {
    const SCHEMA_NAME: &'static str = "ycoo.Scan";

    fn monotonic_ns(&self) -> u64 {
        self.stamp.publish_ns
    }
}

impl RecordedScan {
    /// The message of a scan; `cut` more detections than `d` holds were dropped by the recorder.
    pub fn from_wire(h: &ScanHeader, d: &[Detection], cut: u64, recorded_ns: u64) -> Self {
        Self {
            seq: h.seq,
            t_sim_s: h.t_sim_s,
            stamp: RecordedPublishStamp {
                publish_ns: h.publish_ns,
                publish_realtime_ns: h.publish_realtime_ns,
                host_id: h.host_id,
            },
            overflow: u64::from(h.overflow).saturating_add(cut),
            flags: h.flags,
            last: h.flags & RADAR_LAST != 0,
            detections: d
                .iter()
                .map(|d| RecordedDetection {
                    x_m: d.x_m,
                    y_m: d.y_m,
                })
                .collect(),
            recorded_ns,
        }
    }
}

/// One vehicle of a truth scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedTruthVehicle {
    /// Vehicle id.
    pub id: u64,
    /// Its true pose.
    #[serde(flatten)]
    pub pose: RecordedPose,
}

/// The vehicles in view at one scan (channel `/truth_scan`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.TruthScan")]
pub struct RecordedTruthScan {
    /// The scan's seq.
    pub seq: u64,
    /// Simulated time (s).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub t_sim_s: f64,
    /// Publish time of the scan with the same seq (ns) (the message's log time is that scan's);
    /// null if the recorder did not see that scan (the log time is then `recorded_ns` on the
    /// realtime clock).
    pub scan_publish_ns: Option<u64>,
    /// Vehicles in view that the slice did not carry.
    pub overflow: u64,
    /// Every vehicle inside the field of view.
    pub vehicles: Vec<RecordedTruthVehicle>,
    /// CLOCK_MONOTONIC when the recorder took it (ns).
    #[serde(default)]
    pub recorded_ns: u64,
}

impl Record for RecordedTruthScan {
    const SCHEMA_NAME: &'static str = "ycoo.TruthScan";

    fn monotonic_ns(&self) -> u64 {
        self.scan_publish_ns.unwrap_or(self.recorded_ns)
    }
}

impl RecordedTruthScan {
    /// The record of a truth scan (`cut`: vehicles not kept), with its scan's publish time if known, taken at `recorded_ns` (CLOCK_MONOTONIC).
    pub fn from_wire(
        h: &TruthScanHeader,
        v: &[TruthVehicle],
        cut: u64,
        scan_publish_ns: Option<u64>,
        recorded_ns: u64,
    ) -> Self {
        Self {
            seq: h.seq,
            t_sim_s: h.t_sim_s,
            scan_publish_ns,
            overflow: u64::from(h.overflow).saturating_add(cut),
            vehicles: v
                .iter()
                .map(|t| RecordedTruthVehicle {
                    id: t.id,
                    pose: RecordedPose::new(t.x_m, t.y_m, t.v_mps, t.psi_rad),
                })
                .collect(),
            recorded_ns,
        }
    }
}

/// One confirmed track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RecordedTrack {
    /// Stable track id.
    pub track_id: u64,
    /// Its estimated pose.
    #[serde(flatten)]
    pub pose: RecordedPose,
}

/// One tracker's answer to one scan (channel `/tracks/<name>`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "ycoo.TrackList")]
pub struct RecordedTrackList {
    /// The scan seq this list answers.
    pub seq: u64,
    /// Tracker instance name.
    pub name: String,
    /// Algorithm of the track filter (`ekf`, `imm`, `ycoo-robust`, ..., `other`).
    pub algo: String,
    /// Wire algorithm code.
    pub algo_code: u32,
    /// Process id of the tracker.
    pub pid: u32,
    /// Simulated time (s).
    #[serde(with = "nan_as_null")]
    #[schemars(with = "Option<f64>")]
    pub t_sim_s: f64,
    /// When the scan was published, taken and answered.
    #[serde(flatten)]
    pub times: RecordedAnswerTimes,
    /// Thread CPU time of the tracker for this scan (ns).
    pub compute_ns: u64,
    /// Tracks the slice did not carry.
    pub overflow: u64,
    /// Detections of the scan the tracker refused.
    pub refused_detections: u32,
    /// The confirmed tracks.
    pub tracks: Vec<RecordedTrack>,
    /// CLOCK_MONOTONIC when the recorder took it (ns).
    #[serde(default)]
    pub recorded_ns: u64,
}

impl Record for RecordedTrackList {
    const SCHEMA_NAME: &'static str = "ycoo.TrackList";

    fn monotonic_ns(&self) -> u64 {
        self.times.publish_ns
    }
}

impl RecordedTrackList {
    /// The record of tracker `name`'s list (`cut`: tracks not kept), taken at `recorded_ns` (CLOCK_MONOTONIC).
    pub fn from_wire(
        h: &TrackListHeader,
        name: String,
        t: &[TrackEntry],
        cut: u64,
        recorded_ns: u64,
    ) -> Self {
        Self {
            seq: h.seq,
            name,
            algo: algo_name(h.algo).to_string(),
            algo_code: h.algo,
            pid: h.pid,
            t_sim_s: h.t_sim_s,
            times: RecordedAnswerTimes::from_wire(&h.times),
            compute_ns: h.compute_ns,
            overflow: u64::from(h.overflow).saturating_add(cut),
            refused_detections: h.refused_detections,
            tracks: t
                .iter()
                .map(|e| RecordedTrack {
                    track_id: e.track_id,
                    pose: RecordedPose::new(e.x_m, e.y_m, e.v_mps, e.psi_rad),
                })
                .collect(),
            recorded_ns,
        }
    }
}

/// `foxglove.PosesInFrame` (Foxglove's well-known schema; the 3D panel draws each pose as an
/// arrow): positions in the frame [`FRAME_ID`] with headings as yaw rotations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PosesInFrame {
    /// The time of the poses.
    pub timestamp: Time,
    /// The frame ([`FRAME_ID`]).
    pub frame_id: String,
    /// The poses.
    pub poses: Vec<Pose>,
}

impl PosesInFrame {
    /// The poses at (`x_m`, `y_m`, 0) heading `psi_rad` at `time_ns`; entries with a non-finite
    /// value are left out.
    pub fn planar(time_ns: u64, points: impl IntoIterator<Item = (f64, f64, f64)>) -> Self {
        let poses = points
            .into_iter()
            .filter(|(x, y, psi)| x.is_finite() && y.is_finite() && psi.is_finite())
            .map(|(x, y, psi)| {
                let half = 0.5 * psi;
                Pose {
                    position: Vector3 { x, y, z: 0.0 },
                    orientation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: half.sin(),
                        w: half.cos(),
                    },
                }
            })
            .collect();
        Self {
            timestamp: Time {
                sec: time_ns / 1_000_000_000,
                nsec: (time_ns % 1_000_000_000) as u32,
            },
            frame_id: FRAME_ID.to_string(),
            poses,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_round_trips_with_nan_detections_and_the_recorders_cut() {
        let h = ScanHeader {
            seq: 7,
            t_sim_s: 0.35,
            publish_ns: 11,
            overflow: 2,
            flags: RADAR_LAST,
            ..ScanHeader::default()
        };
        let d = [
            Detection { x_m: 1.0, y_m: 2.0 },
            Detection {
                x_m: f64::NAN,
                y_m: 0.5,
            },
        ];
        let rec = RecordedScan::from_wire(&h, &d, 3, 12);
        assert_eq!((rec.overflow, rec.last), (5, true));
        let json = serde_json::to_string(&rec).expect("serialises");
        assert!(json.contains("{\"x_m\":null,\"y_m\":0.5}"), "{json}");
        let back: RecordedScan = serde_json::from_str(&json).expect("parses");
        assert!(back.detections[1].x_m.is_nan());
        assert_eq!(back.detections[0], rec.detections[0]);
        assert_eq!(
            (back.seq, back.stamp.publish_ns, back.flags),
            (7, 11, RADAR_LAST)
        );
        let poses = PosesInFrame::planar(11, back.detections.iter().map(|d| (d.x_m, d.y_m, 0.0)));
        assert_eq!(poses.poses.len(), 1, "the NaN detection has no pose");
    }

    #[test]
    fn a_track_list_keeps_its_header_fields() {
        let h = TrackListHeader {
            seq: 3,
            algo: wire::payload::ALGO_IMM,
            pid: 9,
            t_sim_s: 0.15,
            times: wire::payload::AnswerTimes {
                publish_ns: 40,
                ..wire::payload::AnswerTimes::default()
            },
            ..TrackListHeader::default()
        };
        let t = [TrackEntry {
            track_id: 4,
            x_m: 1.0,
            y_m: 2.0,
            v_mps: 10.0,
            psi_rad: std::f64::consts::PI,
        }];
        let rec = RecordedTrackList::from_wire(&h, "imm".into(), &t, 0, 41);
        let back: RecordedTrackList =
            serde_json::from_str(&serde_json::to_string(&rec).expect("ser")).expect("parses");
        assert_eq!(back, rec);
        assert_eq!(back.algo, "imm");
        assert!((back.tracks[0].pose.psi_deg - 180.0).abs() < 1e-12);
    }
}
