//! The writer: turns each wire sample into its JSON messages (see [`crate::channels`]) and hands
//! them to every [`Sink`]. It runs on the recorder's writer thread, behind the bounded channel
//! that decouples it from the subscriber loop, so encoding, compression and disk never delay the
//! intake.
//!
//! The multi-target samples (scans, truth scans, track lists) carry their elements copied out of
//! shared memory in a [`Slice`], which counts them against the intake's element budget until the
//! writer has written them (so the channel's memory is bounded in elements, not only in samples).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use serde::Serialize;
use shared_types::payload::{
    decode_name, Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader, TrackEntry,
    TrackListHeader, TruthSample, TruthScanHeader, TruthVehicle, NAME_LEN,
};

use crate::channels::{self, ChannelSpec};
use crate::multi::{PosesInFrame, RecordedScan, RecordedTrackList, RecordedTruthScan};
use crate::records::{PoseInFrame, RecordedEstimate, RecordedRadar, RecordedStatus, RecordedTruth};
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
    Radar {
        sample: RadarSample,
        recorded_ns: u64,
    },
    Truth {
        sample: TruthSample,
        recorded_ns: u64,
    },
    Estimate {
        sample: Estimate,
        recorded_ns: u64,
    },
    Status {
        sample: EmulatorStatus,
        recorded_ns: u64,
    },
    Scan {
        header: ScanHeader,
        detections: Slice<Detection>,
        recorded_ns: u64,
    },
    TruthScan {
        header: TruthScanHeader,
        vehicles: Slice<TruthVehicle>,
        recorded_ns: u64,
    },
    Tracks {
        header: TrackListHeader,
        /// The tracker's name, decoded from the header.
        name: Arc<str>,
        tracks: Slice<TrackEntry>,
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

/// The publish times of the latest seqs of a stream (a ring), to time-stamp what the emulator
/// publishes right after it with the same seq.
struct PublishTimes {
    ring: Vec<(u64, u64)>,
    last_seq: Option<u64>,
}

impl PublishTimes {
    fn new(len: usize) -> Self {
        Self {
            ring: vec![(u64::MAX, 0); len],
            last_seq: None,
        }
    }

    fn slot(&self, seq: u64) -> usize {
        (seq % self.ring.len() as u64) as usize
    }

    fn record(&mut self, seq: u64, publish_ns: u64) {
        let i = self.slot(seq);
        self.ring[i] = (seq, publish_ns);
        self.last_seq = Some(self.last_seq.map_or(seq, |l| l.max(seq)));
    }

    fn get(&self, seq: u64) -> Option<u64> {
        let (s, ns) = self.ring[self.slot(seq)];
        (s == seq).then_some(ns)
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

/// The channels of one estimator.
#[derive(Clone, Copy)]
struct EstimatorChannels {
    estimate: usize,
    pose: usize,
}

/// Encodes samples and fans them out to the sinks.
pub struct Writer {
    sinks: Vec<Box<dyn Sink>>,
    channels: Vec<Channel>,
    by_topic: HashMap<String, usize>,
    estimators: HashMap<[u8; NAME_LEN], EstimatorChannels>,
    trackers: HashMap<[u8; NAME_LEN], EstimatorChannels>,
    radar_times: PublishTimes,
    pending_truth: VecDeque<(TruthSample, u64)>,
    scan_times: PublishTimes,
    /// Built without the scan's publish time, filled in when it is written.
    pending_truth_scans: VecDeque<RecordedTruthScan>,
    buf: Vec<u8>,
}

/// What the writer wrote, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Written {
    pub messages_per_topic: BTreeMap<String, u64>,
}

impl Written {
    pub fn total(&self) -> u64 {
        self.messages_per_topic.values().sum()
    }
}

impl Writer {
    /// A writer to `sinks` with the fixed channels already created.
    pub fn new(sinks: Vec<Box<dyn Sink>>) -> Result<Self, RecorderError> {
        let mut w = Self {
            sinks,
            channels: Vec::new(),
            by_topic: HashMap::new(),
            estimators: HashMap::new(),
            trackers: HashMap::new(),
            radar_times: PublishTimes::new(RADAR_TIMES),
            pending_truth: VecDeque::new(),
            scan_times: PublishTimes::new(SCAN_TIMES),
            pending_truth_scans: VecDeque::new(),
            buf: Vec::with_capacity(1024),
        };
        for spec in channels::fixed() {
            w.channel(spec)?;
        }
        Ok(w)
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
        self.scan_times.record(header.seq, header.publish_ns);
        let t = header.publish_ns;
        let ch = self.channel(channels::scan())?;
        let rec =
            RecordedScan::from_wire(header, detections.items(), detections.cut(), recorded_ns);
        self.log(ch, t, t, &rec)?;
        let poses = PosesInFrame::planar(t, rec.detections.iter().map(|d| (d.x_m, d.y_m, 0.0)));
        let ch = self.channel(channels::scan_poses())?;
        self.log(ch, t, t, &poses)?;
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
        rec.scan_publish_ns = self.scan_times.get(rec.seq);
        let t = rec.scan_publish_ns.unwrap_or(rec.recorded_ns);
        let ch = self.channel(channels::truth_scan())?;
        self.log(ch, t, t, &rec)?;
        let poses = PosesInFrame::planar(
            t,
            rec.vehicles
                .iter()
                .map(|v| (v.pose.position.x_m, v.pose.position.y_m, v.pose.psi_rad)),
        );
        let ch = self.channel(channels::truth_scan_poses())?;
        self.log(ch, t, t, &poses)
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
                    pose: self.channel(channels::tracks_poses(name))?,
                };
                self.trackers.insert(header.name, c);
                c
            }
        };
        let t = header.times.publish_ns;
        let rec = RecordedTrackList::from_wire(
            header,
            name.to_string(),
            tracks.items(),
            tracks.cut(),
            recorded_ns,
        );
        self.log(chans.estimate, t, t, &rec)?;
        let poses = PosesInFrame::planar(
            t,
            rec.tracks
                .iter()
                .map(|e| (e.pose.position.x_m, e.pose.position.y_m, e.pose.psi_rad)),
        );
        self.log(chans.pose, t, t, &poses)
    }

    /// Writes the messages of a fixed-size sample.
    fn write_fixed(&mut self, sample: &Sample) -> Result<(), RecorderError> {
        match *sample {
            Sample::Radar {
                sample,
                recorded_ns,
            } => {
                self.radar_times.record(sample.seq, sample.publish_ns);
                let ch = self.fixed(channels::RADAR_TOPIC);
                let rec = RecordedRadar::from_wire(&sample, recorded_ns);
                self.log(ch, sample.publish_ns, sample.publish_ns, &rec)?;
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
            } => {
                let chans = match self.estimators.get(&sample.name) {
                    Some(c) => *c,
                    None => {
                        let name = decode_name(&sample.name);
                        let c = EstimatorChannels {
                            estimate: self.channel(channels::estimate(&name))?,
                            pose: self.channel(channels::estimate_pose(&name))?,
                        };
                        self.estimators.insert(sample.name, c);
                        c
                    }
                };
                let t = sample.times.publish_ns;
                let rec = RecordedEstimate::from_wire(&sample, recorded_ns);
                self.log(chans.estimate, t, t, &rec)?;
                if let Some(pose) = PoseInFrame::planar(
                    t,
                    rec.state.pose.position.x_m,
                    rec.state.pose.position.y_m,
                    rec.state.pose.psi_rad,
                ) {
                    self.log(chans.pose, t, t, &pose)?;
                }
                Ok(())
            }
            Sample::Status {
                sample,
                recorded_ns,
            } => {
                let ch = self.fixed(channels::STATUS_TOPIC);
                let rec = RecordedStatus::from_wire(&sample, recorded_ns);
                self.log(ch, recorded_ns, recorded_ns, &rec)
            }
            // The slice samples are written by `write`.
            Sample::Scan { .. } | Sample::TruthScan { .. } | Sample::Tracks { .. } => Ok(()),
        }
    }

    /// Writes a truth sample (and its pose), time-stamped with its radar sample's publish time
    /// when known, else with its receipt time.
    fn write_truth(&mut self, sample: &TruthSample, recorded_ns: u64) -> Result<(), RecorderError> {
        let radar_ns = self.radar_times.get(sample.seq);
        let time_ns = radar_ns.unwrap_or(recorded_ns);
        let rec = RecordedTruth::from_wire(sample, radar_ns, recorded_ns);
        let ch = self.fixed(channels::TRUTH_TOPIC);
        self.log(ch, time_ns, time_ns, &rec)?;
        if let Some(pose) = PoseInFrame::planar(
            time_ns,
            rec.state.pose.position.x_m,
            rec.state.pose.position.y_m,
            rec.state.pose.psi_rad,
        ) {
            let ch = self.fixed(channels::TRUTH_POSE_TOPIC);
            self.log(ch, time_ns, time_ns, &pose)?;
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
