//! The writer: turns each wire sample into its JSON messages (see [`crate::channels`]) and hands
//! them to every [`Sink`]. It runs on the recorder's writer thread, behind the bounded channel
//! that decouples it from the subscriber loop, so encoding, compression and disk never delay the
//! intake.

use std::collections::{BTreeMap, HashMap, VecDeque};

use serde::Serialize;
use shared_types::payload::{
    decode_name, EmulatorStatus, Estimate, RadarSample, TruthSample, NAME_LEN,
};

use crate::channels::{self, ChannelSpec};
use crate::records::{PoseInFrame, RecordedEstimate, RecordedRadar, RecordedStatus, RecordedTruth};
use crate::sink::Sink;
use crate::RecorderError;

/// One sample taken from shared memory, with the CLOCK_MONOTONIC time the recorder took it.
#[derive(Debug, Clone, Copy)]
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
}

impl Sample {
    /// The stream it belongs to (`radar`, `truth`, `estimate`, `status`): the key of the drop
    /// counters.
    pub fn kind(&self) -> &'static str {
        match self {
            Sample::Radar { .. } => "radar",
            Sample::Truth { .. } => "truth",
            Sample::Estimate { .. } => "estimate",
            Sample::Status { .. } => "status",
        }
    }
}

/// Radar publish times kept to time-stamp the truth of the same seq.
const RADAR_TIMES: usize = 4096;
/// Truth samples held until their radar sample arrives (the intake can take a truth sample of a
/// tick before that tick's radar sample: both are published between two of its drains).
const PENDING_TRUTH: usize = 1024;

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
    radar_times: Vec<(u64, u64)>,
    last_radar_seq: Option<u64>,
    pending_truth: VecDeque<(TruthSample, u64)>,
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
            radar_times: vec![(u64::MAX, 0); RADAR_TIMES],
            last_radar_seq: None,
            pending_truth: VecDeque::new(),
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
            sink.log(id, log_time_ns, publish_time_ns, &self.buf)?;
        }
        Ok(())
    }

    fn fixed(&self, topic: &str) -> usize {
        self.by_topic[topic]
    }

    /// Writes the messages of one sample.
    pub fn write(&mut self, sample: &Sample) -> Result<(), RecorderError> {
        match *sample {
            Sample::Radar {
                sample,
                recorded_ns,
            } => {
                self.radar_times[(sample.seq % RADAR_TIMES as u64) as usize] =
                    (sample.seq, sample.publish_ns);
                self.last_radar_seq = Some(
                    self.last_radar_seq
                        .map_or(sample.seq, |l| l.max(sample.seq)),
                );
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
                let ahead = self.last_radar_seq.is_none_or(|l| sample.seq > l);
                if ahead && self.radar_time(sample.seq).is_none() {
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
                let t = sample.publish_ns;
                let rec = RecordedEstimate::from_wire(&sample, recorded_ns);
                self.log(chans.estimate, t, t, &rec)?;
                if let Some(pose) = PoseInFrame::planar(t, rec.x_m, rec.y_m, rec.psi_rad) {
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
        }
    }

    /// The publish time of radar sample `seq`, if it was seen recently.
    fn radar_time(&self, seq: u64) -> Option<u64> {
        let (s, ns) = self.radar_times[(seq % RADAR_TIMES as u64) as usize];
        (s == seq).then_some(ns)
    }

    /// Writes a truth sample (and its pose), time-stamped with its radar sample's publish time
    /// when known, else with its receipt time.
    fn write_truth(&mut self, sample: &TruthSample, recorded_ns: u64) -> Result<(), RecorderError> {
        let radar_ns = self.radar_time(sample.seq);
        let time_ns = radar_ns.unwrap_or(recorded_ns);
        let rec = RecordedTruth::from_wire(sample, radar_ns, recorded_ns);
        let ch = self.fixed(channels::TRUTH_TOPIC);
        self.log(ch, time_ns, time_ns, &rec)?;
        if let Some(pose) = PoseInFrame::planar(time_ns, rec.x_m, rec.y_m, rec.psi_rad) {
            let ch = self.fixed(channels::TRUTH_POSE_TOPIC);
            self.log(ch, time_ns, time_ns, &pose)?;
        }
        Ok(())
    }

    /// Writes the truth samples still waiting for their radar sample (at the end).
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        while let Some((truth, recorded_ns)) = self.pending_truth.pop_front() {
            self.write_truth(&truth, recorded_ns)?;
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
