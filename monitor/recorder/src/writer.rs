//! The writer: turns each wire sample into its messages (see [`crate::channels`]: the JSON
//! records, the 3D scene in protobuf, and the JSON poses if asked for: [`Options`]) and hands
//! them to every `Sink`. It runs on the recorder's writer thread, behind the bounded channel
//! that decouples it from the subscriber loop, so encoding, compression and disk never delay the
//! intake.
//!
//! Time stamps: every message's MCAP log time and publish time, and the `timestamp` of every
//! Foxglove pose, are CLOCK_REALTIME nanoseconds (so a recording opens in Foxglove at the date and
//! time of the run): the payload's `publish_realtime_ns` where it has one (radar samples, scans,
//! estimates, track lists; a truth sample or truth scan takes its radar sample's or scan's), else
//! its CLOCK_MONOTONIC stamp mapped to CLOCK_REALTIME with one offset measured when the writer
//! was created (`ClockMap`): the emulator's status (stamped with its receipt), a truth whose
//! radar sample never came, a payload of an older peer whose realtime stamp is 0. The monotonic
//! stamps stay in the messages (`publish_ns`, `recorded_ns`, ...): the readers order by them.
//!
//! The multi-target samples (scans, truth scans, track lists) carry their elements copied out of
//! shared memory in a `Slice`, which counts them against the intake's element budget until the
//! writer has written them (so the channel's memory is bounded in elements, not only in samples).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use pipeline_rt::clock::{monotonic_ns, realtime_ns};
use serde::Serialize;
use wire::payload::{
    decode_name, Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader, TrackEntry,
    TrackListHeader, TruthSample, TruthScanHeader, TruthVehicle, NAME_LEN,
};

use crate::channels::{self, ChannelSpec};
use crate::multi::{PosesInFrame, RecordedScan, RecordedTrackList, RecordedTruthScan};
#[cfg(feature = "scene")]
use crate::records::RecordedPose;
use crate::records::{
    PoseInFrame, RecordedEstimate, RecordedEstimateError, RecordedRadar, RecordedStatus,
    RecordedTruth,
};
#[cfg(feature = "scene")]
use crate::scene;
use crate::sink::{Message, Sink};
use crate::RecorderError;

/// The elements of one header + slice sample, copied out of shared memory, and how many the copy
/// left out (beyond `pipeline_ipc::slices::MAX_SLICE_LEN`). While it lives, its length is counted
/// in the element budget it was taken from (see [`Slice::budgeted`]).
#[derive(Debug)]
pub struct Slice<T> {
    items: Vec<T>,
    cut: u64,
    budget: Option<Arc<AtomicUsize>>,
}

impl<T> Slice<T> {
    /// Elements not counted in any budget.
    pub fn new(items: Vec<T>, cut: u64) -> Self {
        Self {
            items,
            cut,
            budget: None,
        }
    }

    /// Elements already added to `budget`; dropping the slice takes them out again.
    pub fn budgeted(items: Vec<T>, cut: u64, budget: Arc<AtomicUsize>) -> Self {
        Self {
            items,
            cut,
            budget: Some(budget),
        }
    }

    /// The items kept.
    pub fn items(&self) -> &[T] {
        &self.items
    }

    /// Elements the copy left out.
    pub fn cut(&self) -> u64 {
        self.cut
    }
}

impl<T> Drop for Slice<T> {
    fn drop(&mut self) {
        if let Some(b) = &self.budget {
            b.fetch_sub(self.items.len(), Ordering::AcqRel);
        }
    }
}

/// One sample taken from shared memory, with the CLOCK_MONOTONIC time the recorder took it.
#[derive(Debug)]
pub enum Sample {
    /// A radar sample.
    Radar {
        /// The payload.
        sample: RadarSample,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
    /// A truth sample.
    Truth {
        /// The payload.
        sample: TruthSample,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
    /// An estimate.
    Estimate {
        /// The payload.
        sample: Estimate,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
    /// An emulator status.
    Status {
        /// The payload.
        sample: EmulatorStatus,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
    /// A multi-target scan.
    Scan {
        /// Its header.
        header: ScanHeader,
        /// Its detections.
        detections: Slice<Detection>,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
    /// A multi-target truth scan.
    TruthScan {
        /// Its header.
        header: TruthScanHeader,
        /// Its vehicles.
        vehicles: Slice<TruthVehicle>,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
    /// A track list.
    Tracks {
        /// Its header.
        header: TrackListHeader,
        /// The tracker's name, decoded from the header.
        name: Arc<str>,
        /// Its tracks.
        tracks: Slice<TrackEntry>,
        /// When the recorder took it, ns CLOCK_MONOTONIC.
        recorded_ns: u64,
    },
}

/// The stream kinds, the keys of the drop counters (see [`Sample::kind`]).
pub const KINDS: [&str; 7] = [
    "radar",
    "truth",
    "estimate",
    "status",
    "scan",
    "truth_scan",
    "tracks",
];

impl Sample {
    /// The stream it belongs to (one of [`KINDS`]): the key of the drop counters.
    pub fn kind(&self) -> &'static str {
        match self {
            Sample::Radar { .. } => KINDS[0],
            Sample::Truth { .. } => KINDS[1],
            Sample::Estimate { .. } => KINDS[2],
            Sample::Status { .. } => KINDS[3],
            Sample::Scan { .. } => KINDS[4],
            Sample::TruthScan { .. } => KINDS[5],
            Sample::Tracks { .. } => KINDS[6],
        }
    }
}

/// Radar publish times kept to time-stamp the truth of the same seq.
const RADAR_TIMES: usize = 4096;
/// Truth samples held until their radar sample arrives (the intake can take a truth sample of a
/// tick before that tick's radar sample: both are published between two of its drains).
const PENDING_TRUTH: usize = 1024;
/// Scan publish times kept to time-stamp the truth scan of the same seq.
const SCAN_TIMES: usize = 256;
/// Truth scans held until their scan arrives (as [`PENDING_TRUTH`]).
const PENDING_TRUTH_SCANS: usize = 16;

/// CLOCK_MONOTONIC to CLOCK_REALTIME: one offset, measured once (a later step of the realtime
/// clock, e.g. by NTP, is not followed: the mapped times stay as evenly spaced as the monotonic
/// ones).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockMap {
    /// CLOCK_REALTIME minus CLOCK_MONOTONIC (ns).
    pub realtime_minus_monotonic_ns: i64,
}

impl ClockMap {
    /// The offset now: the realtime reading between the two closest of a few monotonic pairs.
    pub fn measure() -> Self {
        let mut best: Option<(u64, i64)> = None;
        for _ in 0..5 {
            let a = monotonic_ns();
            let r = realtime_ns();
            let b = monotonic_ns();
            let width = b.saturating_sub(a);
            let mid = a / 2 + b / 2 + (a % 2 + b % 2) / 2;
            let offset = i64::try_from(i128::from(r) - i128::from(mid)).unwrap_or(0);
            if best.is_none_or(|(w, _)| width < w) {
                best = Some((width, offset));
            }
        }
        Self {
            realtime_minus_monotonic_ns: best.map_or(0, |(_, o)| o),
        }
    }

    /// `monotonic_ns` on the realtime clock (saturating at 0 and `u64::MAX`).
    pub fn to_realtime(&self, monotonic_ns: u64) -> u64 {
        let t = i128::from(monotonic_ns) + i128::from(self.realtime_minus_monotonic_ns);
        t.clamp(0, i128::from(u64::MAX)) as u64
    }

    /// The log time of a payload: its realtime stamp, or (0: none) its monotonic one mapped.
    pub fn log_time(&self, realtime_ns: u64, monotonic_ns: u64) -> u64 {
        if realtime_ns != 0 {
            realtime_ns
        } else {
            self.to_realtime(monotonic_ns)
        }
    }
}

/// The publish times (monotonic, and the log time) of the latest seqs of a stream (a ring), to
/// time-stamp what the emulator publishes right after it with the same seq.
struct PublishTimes {
    ring: Vec<(u64, u64, u64)>,
    last_seq: Option<u64>,
}

impl PublishTimes {
    fn new(len: usize) -> Self {
        Self {
            ring: vec![(u64::MAX, 0, 0); len],
            last_seq: None,
        }
    }

    fn slot(&self, seq: u64) -> usize {
        (seq % self.ring.len() as u64) as usize
    }

    fn record(&mut self, seq: u64, publish_ns: u64, log_time_ns: u64) {
        let i = self.slot(seq);
        self.ring[i] = (seq, publish_ns, log_time_ns);
        self.last_seq = Some(self.last_seq.map_or(seq, |l| l.max(seq)));
    }

    /// The monotonic publish time and the log time of `seq`, if still known.
    fn get(&self, seq: u64) -> Option<(u64, u64)> {
        let (s, ns, log) = self.ring[self.slot(seq)];
        (s == seq).then_some((ns, log))
    }

    /// A follower of `seq` that should wait for its leader: newer than any leader seen, and no
    /// leader time known.
    fn should_wait(&self, seq: u64) -> bool {
        self.last_seq.is_none_or(|l| seq > l) && self.get(seq).is_none()
    }
}

struct Channel {
    spec: ChannelSpec,
    /// The channel's id in each sink (same order as `Writer::sinks`).
    ids: Vec<u32>,
    messages: u64,
}

/// The channels of one estimator or tracker: its records and (if written) its JSON poses.
#[derive(Clone, Copy)]
struct EstimatorChannels {
    estimate: usize,
    pose: Option<usize>,
}

/// The true pose of the latest radar seqs (a ring), to compute each estimate's error.
struct TruthPoses {
    ring: Vec<(u64, [f64; 4])>,
    last_seq: Option<u64>,
}

impl TruthPoses {
    fn new(len: usize) -> Self {
        Self {
            ring: vec![(u64::MAX, [f64::NAN; 4]); len],
            last_seq: None,
        }
    }

    fn slot(&self, seq: u64) -> usize {
        (seq % self.ring.len() as u64) as usize
    }

    /// `pose` is x_m, y_m, v_mps, psi_rad.
    fn record(&mut self, seq: u64, pose: [f64; 4]) {
        let i = self.slot(seq);
        self.ring[i] = (seq, pose);
        self.last_seq = Some(self.last_seq.map_or(seq, |l| l.max(seq)));
    }

    fn get(&self, seq: u64) -> Option<[f64; 4]> {
        let (s, p) = self.ring[self.slot(seq)];
        (s == seq).then_some(p)
    }
}

/// An estimate's error message waiting for the truth of its seq.
struct PendingError {
    name: [u8; NAME_LEN],
    log_time_ns: u64,
    /// The estimate's x_m, y_m, v_mps, psi_rad.
    pose: [f64; 4],
    rec: RecordedEstimateError,
}

/// Estimate errors held until their truth arrives (an estimate can reach the recorder before the
/// truth of its seq).
const PENDING_ERRORS: usize = 1024;

/// Which of the optional channels a writer writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// The 3D scene (`/scene/...`, `/tf`: Foxglove's protobuf `SceneUpdate`s; feature `scene`).
    pub scene: bool,
    /// The JSON poses (`/world/...`: `foxglove.PoseInFrame`, `foxglove.PosesInFrame`).
    pub json_poses: bool,
    /// The radar's field of view, a closed polygon (x, y in the world frame, m), drawn in the
    /// scene (`/scene/radar`); empty when not known.
    pub radar_fov: Vec<(f64, f64)>,
}

impl Default for Options {
    /// The scene, no JSON poses (the scene draws the same vehicles, smaller).
    fn default() -> Self {
        Self {
            scene: cfg!(feature = "scene"),
            json_poses: false,
            radar_fov: Vec::new(),
        }
    }
}

/// Encodes samples and fans them out to the sinks.
pub struct Writer {
    sinks: Vec<Box<dyn Sink>>,
    clock: ClockMap,
    options: Options,
    /// The colour of each estimator's and tracker's scene topic (the layout's palette, in the
    /// order the names first came).
    #[cfg(feature = "scene")]
    scene_colors: HashMap<String, [f64; 3]>,
    /// Whether the radar's frame transform is written.
    #[cfg(feature = "scene")]
    tf_written: bool,
    channels: Vec<Channel>,
    by_topic: HashMap<String, usize>,
    estimators: HashMap<[u8; NAME_LEN], EstimatorChannels>,
    trackers: HashMap<[u8; NAME_LEN], EstimatorChannels>,
    radar_times: PublishTimes,
    pending_truth: VecDeque<(TruthSample, u64)>,
    scan_times: PublishTimes,
    /// Built without the scan's publish time, filled in when it is written.
    pending_truth_scans: VecDeque<RecordedTruthScan>,
    truth_poses: TruthPoses,
    pending_errors: VecDeque<PendingError>,
    /// The `/error/<name>` channel of each estimator, created with its first error message.
    errors: HashMap<[u8; NAME_LEN], usize>,
    buf: Vec<u8>,
}

/// What the writer wrote, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Written {
    /// Messages written, per topic.
    pub messages_per_topic: BTreeMap<String, u64>,
}

impl Written {
    /// Messages written, every topic.
    pub fn total(&self) -> u64 {
        self.messages_per_topic.values().sum()
    }
}

impl Writer {
    /// A writer to `sinks` with the fixed channels already created, its clock offset measured
    /// now.
    pub fn new(sinks: Vec<Box<dyn Sink>>) -> Result<Self, RecorderError> {
        Self::with_clock(sinks, ClockMap::measure(), Options::default())
    }

    /// A writer of the `options` channels, its clock offset measured now.
    pub fn with_options(
        sinks: Vec<Box<dyn Sink>>,
        options: Options,
    ) -> Result<Self, RecorderError> {
        Self::with_clock(sinks, ClockMap::measure(), options)
    }

    /// As [`Writer::with_options`] with a given monotonic-to-realtime offset.
    pub fn with_clock(
        sinks: Vec<Box<dyn Sink>>,
        clock: ClockMap,
        options: Options,
    ) -> Result<Self, RecorderError> {
        let mut w = Self {
            sinks,
            clock,
            options,
            #[cfg(feature = "scene")]
            scene_colors: HashMap::new(),
            #[cfg(feature = "scene")]
            tf_written: false,
            channels: Vec::new(),
            by_topic: HashMap::new(),
            estimators: HashMap::new(),
            trackers: HashMap::new(),
            radar_times: PublishTimes::new(RADAR_TIMES),
            pending_truth: VecDeque::new(),
            scan_times: PublishTimes::new(SCAN_TIMES),
            pending_truth_scans: VecDeque::new(),
            truth_poses: TruthPoses::new(RADAR_TIMES),
            pending_errors: VecDeque::new(),
            errors: HashMap::new(),
            buf: Vec::with_capacity(1024),
        };
        for spec in channels::fixed() {
            w.channel(spec)?;
        }
        Ok(w)
    }

    /// The monotonic-to-realtime offset of the messages without a realtime stamp.
    pub fn clock(&self) -> ClockMap {
        self.clock
    }

    /// The index of the channel of `spec`'s topic, created in every sink on first use.
    pub fn channel(&mut self, spec: ChannelSpec) -> Result<usize, RecorderError> {
        if let Some(&i) = self.by_topic.get(&spec.topic) {
            return Ok(i);
        }
        let mut ids = Vec::with_capacity(self.sinks.len());
        for sink in &mut self.sinks {
            ids.push(sink.add_channel(&spec)?);
        }
        let i = self.channels.len();
        self.by_topic.insert(spec.topic.clone(), i);
        self.channels.push(Channel {
            spec,
            ids,
            messages: 0,
        });
        Ok(i)
    }

    /// The index of the channel `topic`, created from `spec` on first use (which builds the spec
    /// only then).
    fn channel_of(
        &mut self,
        topic: &str,
        spec: impl FnOnce() -> ChannelSpec,
    ) -> Result<usize, RecorderError> {
        match self.by_topic.get(topic) {
            Some(&i) => Ok(i),
            None => self.channel(spec()),
        }
    }

    /// Encodes `record` once and logs it on channel `index` in every sink.
    pub fn log<T: Serialize>(
        &mut self,
        index: usize,
        log_time_ns: u64,
        publish_time_ns: u64,
        record: &T,
    ) -> Result<(), RecorderError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, record)?;
        self.log_buf(index, log_time_ns, publish_time_ns)
    }

    /// Encodes the protobuf message `message` once and logs it on channel `index` in every
    /// sink.
    #[cfg(feature = "scene")]
    pub fn log_protobuf<T: foxglove::Encode>(
        &mut self,
        index: usize,
        log_time_ns: u64,
        message: &T,
    ) -> Result<(), RecorderError> {
        self.buf.clear();
        message
            .encode(&mut self.buf)
            .map_err(|e| RecorderError::Protobuf(e.to_string()))?;
        self.log_buf(index, log_time_ns, log_time_ns)
    }

    /// Logs the encoded message in `self.buf` on channel `index` in every sink.
    fn log_buf(
        &mut self,
        index: usize,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<(), RecorderError> {
        let channel = &mut self.channels[index];
        channel.messages += 1;
        for (sink, &id) in self.sinks.iter_mut().zip(&channel.ids) {
            sink.log(Message {
                channel_id: id,
                log_time_ns,
                publish_time_ns,
                data: &self.buf,
            })?;
        }
        Ok(())
    }

    fn fixed(&self, topic: &str) -> usize {
        self.by_topic[topic]
    }

    /// The channel of the JSON poses `spec` if they are written.
    fn optional_pose_channel(&mut self, spec: ChannelSpec) -> Result<Option<usize>, RecorderError> {
        if self.options.json_poses {
            self.channel(spec).map(Some)
        } else {
            Ok(None)
        }
    }

    /// Writes the messages of one sample (a slice's elements leave the budget when the caller
    /// drops the sample).
    pub fn write(&mut self, sample: &Sample) -> Result<(), RecorderError> {
        match sample {
            Sample::Scan {
                header,
                detections,
                recorded_ns,
            } => self.write_scan(header, detections, *recorded_ns),
            Sample::TruthScan {
                header,
                vehicles,
                recorded_ns,
            } => {
                let rec = RecordedTruthScan::from_wire(
                    header,
                    vehicles.items(),
                    vehicles.cut(),
                    None,
                    *recorded_ns,
                );
                if self.scan_times.should_wait(header.seq) {
                    if self.pending_truth_scans.len() == PENDING_TRUTH_SCANS {
                        if let Some(old) = self.pending_truth_scans.pop_front() {
                            self.write_truth_scan(old)?;
                        }
                    }
                    self.pending_truth_scans.push_back(rec);
                    return Ok(());
                }
                self.write_truth_scan(rec)
            }
            Sample::Tracks {
                header,
                name,
                tracks,
                recorded_ns,
            } => self.write_tracks(header, name, tracks, *recorded_ns),
            other => self.write_fixed(other),
        }
    }

    /// Writes a scan and then the truth scans that waited for it.
    fn write_scan(
        &mut self,
        header: &ScanHeader,
        detections: &Slice<Detection>,
        recorded_ns: u64,
    ) -> Result<(), RecorderError> {
        let t = self
            .clock
            .log_time(header.publish_realtime_ns, header.publish_ns);
        self.scan_times.record(header.seq, header.publish_ns, t);
        let ch = self.channel(channels::scan())?;
        let rec =
            RecordedScan::from_wire(header, detections.items(), detections.cut(), recorded_ns);
        self.log(ch, t, t, &rec)?;
        if self.options.json_poses {
            let poses = PosesInFrame::planar(t, rec.detections.iter().map(|d| (d.x_m, d.y_m, 0.0)));
            let ch = self.channel(channels::scan_poses())?;
            self.log(ch, t, t, &poses)?;
        }
        #[cfg(feature = "scene")]
        if self.options.scene {
            self.scene_scan(t, &rec)?;
        }
        while self
            .pending_truth_scans
            .front()
            .is_some_and(|r| r.seq <= header.seq)
        {
            if let Some(rec) = self.pending_truth_scans.pop_front() {
                self.write_truth_scan(rec)?;
            }
        }
        Ok(())
    }

    /// Writes a truth scan, time-stamped with its scan's publish time when known (else with its
    /// receipt time).
    fn write_truth_scan(&mut self, mut rec: RecordedTruthScan) -> Result<(), RecorderError> {
        let scan = self.scan_times.get(rec.seq);
        rec.scan_publish_ns = scan.map(|(ns, _)| ns);
        let t = scan.map_or_else(|| self.clock.to_realtime(rec.recorded_ns), |(_, log)| log);
        let ch = self.channel(channels::truth_scan())?;
        self.log(ch, t, t, &rec)?;
        if self.options.json_poses {
            let poses = PosesInFrame::planar(
                t,
                rec.vehicles
                    .iter()
                    .map(|v| (v.pose.position.x_m, v.pose.position.y_m, v.pose.psi_rad)),
            );
            let ch = self.channel(channels::truth_scan_poses())?;
            self.log(ch, t, t, &poses)?;
        }
        #[cfg(feature = "scene")]
        if self.options.scene {
            self.scene_truth_scan(t, &rec)?;
        }
        Ok(())
    }

    fn write_tracks(
        &mut self,
        header: &TrackListHeader,
        name: &str,
        tracks: &Slice<TrackEntry>,
        recorded_ns: u64,
    ) -> Result<(), RecorderError> {
        let chans = match self.trackers.get(&header.name) {
            Some(c) => *c,
            None => {
                let c = EstimatorChannels {
                    estimate: self.channel(channels::tracks(name))?,
                    pose: self.optional_pose_channel(channels::tracks_poses(name))?,
                };
                self.trackers.insert(header.name, c);
                c
            }
        };
        let t = self
            .clock
            .log_time(header.times.publish_realtime_ns, header.times.publish_ns);
        let rec = RecordedTrackList::from_wire(
            header,
            name.to_string(),
            tracks.items(),
            tracks.cut(),
            recorded_ns,
        );
        self.log(chans.estimate, t, t, &rec)?;
        if let Some(ch) = chans.pose {
            let poses = PosesInFrame::planar(
                t,
                rec.tracks
                    .iter()
                    .map(|e| (e.pose.position.x_m, e.pose.position.y_m, e.pose.psi_rad)),
            );
            self.log(ch, t, t, &poses)?;
        }
        #[cfg(feature = "scene")]
        if self.options.scene {
            self.scene_tracks(t, &rec)?;
        }
        Ok(())
    }

    /// Writes the messages of a fixed-size sample.
    fn write_fixed(&mut self, sample: &Sample) -> Result<(), RecorderError> {
        match *sample {
            Sample::Radar {
                sample,
                recorded_ns,
            } => {
                let t = self
                    .clock
                    .log_time(sample.publish_realtime_ns, sample.publish_ns);
                self.radar_times.record(sample.seq, sample.publish_ns, t);
                let ch = self.fixed(channels::RADAR_TOPIC);
                let rec = RecordedRadar::from_wire(&sample, recorded_ns);
                self.log(ch, t, t, &rec)?;
                // Truth held for this radar sample (or one that never came) goes out now.
                while let Some(&(truth, recorded_ns)) = self.pending_truth.front() {
                    if truth.seq > sample.seq {
                        break;
                    }
                    self.pending_truth.pop_front();
                    self.write_truth(&truth, recorded_ns)?;
                }
                Ok(())
            }
            Sample::Truth {
                sample,
                recorded_ns,
            } => {
                if self.radar_times.should_wait(sample.seq) {
                    if self.pending_truth.len() == PENDING_TRUTH {
                        if let Some((old, old_ns)) = self.pending_truth.pop_front() {
                            self.write_truth(&old, old_ns)?;
                        }
                    }
                    self.pending_truth.push_back((sample, recorded_ns));
                    return Ok(());
                }
                self.write_truth(&sample, recorded_ns)
            }
            Sample::Estimate {
                sample,
                recorded_ns,
            } => self.write_estimate(&sample, recorded_ns),
            Sample::Status {
                sample,
                recorded_ns,
            } => {
                let ch = self.fixed(channels::STATUS_TOPIC);
                let rec = RecordedStatus::from_wire(&sample, recorded_ns);
                let t = self.clock.to_realtime(recorded_ns);
                self.log(ch, t, t, &rec)
            }
            // The slice samples are written by `write`.
            Sample::Scan { .. } | Sample::TruthScan { .. } | Sample::Tracks { .. } => Ok(()),
        }
    }

    /// Writes an estimate, its pose, and its error against the truth of its seq (now if the
    /// truth is known, else once it arrives).
    fn write_estimate(&mut self, sample: &Estimate, recorded_ns: u64) -> Result<(), RecorderError> {
        let chans = match self.estimators.get(&sample.name) {
            Some(c) => *c,
            None => {
                let name = decode_name(&sample.name);
                let c = EstimatorChannels {
                    estimate: self.channel(channels::estimate(&name))?,
                    pose: self.optional_pose_channel(channels::estimate_pose(&name))?,
                };
                self.estimators.insert(sample.name, c);
                c
            }
        };
        let t = self
            .clock
            .log_time(sample.times.publish_realtime_ns, sample.times.publish_ns);
        let rec = RecordedEstimate::from_wire(sample, recorded_ns);
        self.log(chans.estimate, t, t, &rec)?;
        let p = rec.state.pose;
        if let Some(ch) = chans.pose {
            if let Some(pose) = PoseInFrame::planar(t, p.position.x_m, p.position.y_m, p.psi_rad) {
                self.log(ch, t, t, &pose)?;
            }
        }
        #[cfg(feature = "scene")]
        if self.options.scene {
            self.scene_estimate(t, &rec)?;
        }
        let pending = PendingError {
            name: sample.name,
            log_time_ns: t,
            pose: [p.position.x_m, p.position.y_m, p.v_mps, p.psi_rad],
            rec: RecordedEstimateError::unpaired(&rec),
        };
        if let Some(truth) = self.truth_poses.get(sample.seq) {
            return self.write_error(pending, truth);
        }
        if self
            .truth_poses
            .last_seq
            .is_none_or(|last| sample.seq > last)
        {
            if self.pending_errors.len() == PENDING_ERRORS {
                // Its truth is overdue: it has no error message.
                self.pending_errors.pop_front();
            }
            self.pending_errors.push_back(pending);
        }
        Ok(())
    }

    /// Writes an estimate's error against `truth` (x_m, y_m, v_mps, psi_rad).
    fn write_error(&mut self, mut e: PendingError, truth: [f64; 4]) -> Result<(), RecorderError> {
        e.rec.pair(e.pose, truth);
        let ch = match self.errors.get(&e.name) {
            Some(&c) => c,
            None => {
                let c = self.channel(channels::estimate_error(&e.rec.name))?;
                self.errors.insert(e.name, c);
                c
            }
        };
        self.log(ch, e.log_time_ns, e.log_time_ns, &e.rec)
    }

    /// Writes a truth sample (and its pose), time-stamped with its radar sample's publish time
    /// when known, else with its receipt time; then the errors of the estimates that waited for
    /// it.
    fn write_truth(&mut self, sample: &TruthSample, recorded_ns: u64) -> Result<(), RecorderError> {
        let radar = self.radar_times.get(sample.seq);
        let time_ns = radar.map_or_else(|| self.clock.to_realtime(recorded_ns), |(_, log)| log);
        let rec = RecordedTruth::from_wire(sample, radar.map(|(ns, _)| ns), recorded_ns);
        let ch = self.fixed(channels::TRUTH_TOPIC);
        self.log(ch, time_ns, time_ns, &rec)?;
        let p = rec.state.pose;
        if self.options.json_poses {
            if let Some(pose) =
                PoseInFrame::planar(time_ns, p.position.x_m, p.position.y_m, p.psi_rad)
            {
                let ch = self.channel_of(channels::TRUTH_POSE_TOPIC, channels::truth_pose)?;
                self.log(ch, time_ns, time_ns, &pose)?;
            }
        }
        #[cfg(feature = "scene")]
        if self.options.scene {
            self.scene_truth(time_ns, &p)?;
        }
        let truth = [p.position.x_m, p.position.y_m, p.v_mps, p.psi_rad];
        self.truth_poses.record(sample.seq, truth);
        if self.pending_errors.iter().any(|e| e.rec.seq <= sample.seq) {
            let (ready, waiting): (VecDeque<_>, VecDeque<_>) =
                std::mem::take(&mut self.pending_errors)
                    .into_iter()
                    .partition(|e| e.rec.seq <= sample.seq);
            self.pending_errors = waiting;
            for e in ready {
                // An older seq whose truth never came has no error message.
                if let Some(truth) = self.truth_poses.get(e.rec.seq) {
                    self.write_error(e, truth)?;
                }
            }
        }
        Ok(())
    }

    /// Writes the truth samples and truth scans still waiting for their radar sample or scan (at
    /// the end).
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        while let Some((truth, recorded_ns)) = self.pending_truth.pop_front() {
            self.write_truth(&truth, recorded_ns)?;
        }
        while let Some(rec) = self.pending_truth_scans.pop_front() {
            self.write_truth_scan(rec)?;
        }
        Ok(())
    }

    /// Messages written so far, per topic.
    pub fn written(&self) -> Written {
        Written {
            messages_per_topic: self
                .channels
                .iter()
                .map(|c| (c.spec.topic.clone(), c.messages))
                .collect(),
        }
    }

    /// Ends every sink (the MCAP file gets `metadata` and is renamed into place). All sinks are
    /// finished; the first error is returned. Call [`Writer::flush`] first (the counts of
    /// [`Writer::written`] then include everything).
    pub fn finish(mut self, metadata: &BTreeMap<String, String>) -> Result<(), RecorderError> {
        self.flush()?;
        let mut first = Ok(());
        for sink in self.sinks {
            let r = sink.finish(metadata);
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

/// The scene's vehicle of a recorded pose.
#[cfg(feature = "scene")]
fn scene_vehicle(p: &RecordedPose) -> scene::Vehicle {
    scene::Vehicle {
        x_m: p.position.x_m,
        y_m: p.position.y_m,
        psi_rad: p.psi_rad,
    }
}

/// The 3D scene's messages.
#[cfg(feature = "scene")]
impl Writer {
    /// The colour of the estimator or tracker whose scene topic is `topic`: the layout's
    /// palette, in the order the names first came.
    fn scene_rgb(&mut self, topic: &str) -> [f64; 3] {
        if let Some(rgb) = self.scene_colors.get(topic) {
            return *rgb;
        }
        let rgb = scene::rgb_of_hex(crate::layout::color(self.scene_colors.len()));
        self.scene_colors.insert(topic.to_string(), rgb);
        rgb
    }

    /// Logs `update` on the scene channel `topic` (created from `spec` on first use), after the
    /// radar's frame transform and field of view if those are not written yet.
    fn log_scene(
        &mut self,
        topic: &str,
        spec: impl FnOnce() -> ChannelSpec,
        time_ns: u64,
        update: &foxglove::schemas::SceneUpdate,
    ) -> Result<(), RecorderError> {
        if !self.tf_written {
            self.tf_written = true;
            let ch = self.channel(channels::tf())?;
            self.log_protobuf(ch, time_ns, &scene::radar_transform(time_ns))?;
            if !self.options.radar_fov.is_empty() {
                let fov = scene::field_of_view(time_ns, &self.options.radar_fov);
                let ch = self.channel(channels::scene_radar())?;
                self.log_protobuf(ch, time_ns, &fov)?;
            }
        }
        let index = self.channel_of(topic, spec)?;
        self.log_protobuf(index, time_ns, update)
    }

    /// The truth's car (none without a finite position).
    fn scene_truth(&mut self, time_ns: u64, p: &RecordedPose) -> Result<(), RecorderError> {
        let v = scene_vehicle(p);
        let entity = v.is_finite().then(|| {
            let id = "truth".to_string();
            scene::vehicle_entity(time_ns, id.clone(), &v, id, scene::truth_rgb(), None)
        });
        let update = scene::single(time_ns, entity);
        self.log_scene(
            channels::SCENE_TRUTH_TOPIC,
            channels::scene_truth,
            time_ns,
            &update,
        )
    }

    /// An estimate's car, labelled with the estimator's name, and its 2-sigma ellipse (if its
    /// variances are known); an estimate without a finite position deletes the car.
    fn scene_estimate(&mut self, t: u64, rec: &RecordedEstimate) -> Result<(), RecorderError> {
        let topic = format!("{}{}", channels::SCENE_ESTIMATE_TOPIC_PREFIX, rec.name);
        let rgb = self.scene_rgb(&topic);
        let v = scene_vehicle(&rec.state.pose);
        let entity = v.is_finite().then(|| {
            let ellipse = scene::covariance_ellipse(&v, rec.variance[0], rec.variance[1], rgb);
            scene::vehicle_entity(t, rec.name.clone(), &v, rec.name.clone(), rgb, ellipse)
        });
        let update = scene::single(t, entity);
        self.log_scene(&topic, || channels::scene_estimate(&rec.name), t, &update)
    }

    /// A scan's detections.
    fn scene_scan(&mut self, t: u64, rec: &RecordedScan) -> Result<(), RecorderError> {
        let update = scene::detections(t, rec.detections.iter().map(|d| (d.x_m, d.y_m)));
        self.log_scene(channels::SCENE_SCAN_TOPIC, channels::scene_scan, t, &update)
    }

    /// The vehicles in view.
    fn scene_truth_scan(&mut self, t: u64, rec: &RecordedTruthScan) -> Result<(), RecorderError> {
        let vehicles = rec.vehicles.iter().map(|v| (v.id, scene_vehicle(&v.pose)));
        let update = scene::vehicles(t, "vehicle", vehicles, scene::truth_rgb());
        let (topic, spec) = (channels::SCENE_TRUTH_SCAN_TOPIC, channels::scene_truth_scan);
        self.log_scene(topic, spec, t, &update)
    }

    /// A tracker's tracks, labelled with their ids.
    fn scene_tracks(&mut self, t: u64, rec: &RecordedTrackList) -> Result<(), RecorderError> {
        let topic = format!("{}{}", channels::SCENE_TRACKS_TOPIC_PREFIX, rec.name);
        let rgb = self.scene_rgb(&topic);
        let tracks = rec
            .tracks
            .iter()
            .map(|e| (e.track_id, scene_vehicle(&e.pose)));
        let update = scene::vehicles(t, "track", tracks, rgb);
        self.log_scene(&topic, || channels::scene_tracks(&rec.name), t, &update)
    }
}
