//! The recorder's subscriptions to the multi-target header + slice services (`tracks`,
//! `truth-scan`, `scan`; `wire::payload::{ScanHeader, TruthScanHeader, TrackListHeader}`
//! with their slices): plain subscribers without a listener, like the recorder's other ports, so a
//! publisher pays no notification for them.
//!
//! `ScanTaps::new` subscribes in the order tracks, truth scans, scans: once an emulator in
//! `--scene` mode counts this scan subscriber (`--wait-for-subscribers`), the other two are
//! already there. (The recorder's radar subscriber comes after all three, so in a single-target
//! run the same holds for radar.)
//!
//! Bounded: a slice longer than `pipeline_ipc::slices::MAX_SLICE_LEN` is cut there (the cut is
//! added to the message's `overflow`); the elements waiting in the writer's channel are counted and
//! a sample that would take them past `MAX_QUEUED_ELEMENTS` is dropped (counted under its kind
//! in `dropped_queue_full`); at most `MAX_TRACKER_NAMES` tracker names get channels (a list under
//! one more name is counted in `tracker_names_refused`).

use std::collections::HashMap;
use std::fmt::Debug;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use pipeline_ipc::slices::{SliceService, MAX_SLICE_LEN};
use pipeline_ipc::{services, IpcError, RunId};
use pipeline_rt::clock::monotonic_ns;
use wire::payload::{
    decode_name, Detection, ScanHeader, TrackEntry, TrackListHeader, TruthScanHeader, TruthVehicle,
    NAME_LEN,
};

use crate::stats::IngestStats;
use crate::writer::{Sample, Slice};

/// Most slice elements (detections, vehicles, tracks) waiting in the writer's channel at once
/// (about 160 MiB of track entries).
pub const MAX_QUEUED_ELEMENTS: usize = 4 << 20;
/// Most tracker names recorded (the monitor's cap on names too).
pub const MAX_TRACKER_NAMES: usize = 64;

/// Where the taps put what they take: the intake's counters and its channel to the writer.
pub trait TapSink {
    /// The intake's counters.
    fn stats(&mut self) -> &mut IngestStats;
    /// Hands a sample to the writer (counting it as dropped if the channel is full).
    fn push(&mut self, sample: Sample);
}

/// A sample taken by [`SlicePoller::take`]: its header, and its elements unless the budget had
/// no room for them.
type Taken<H, T> = (H, Option<Slice<T>>);

/// A subscriber of a header + slice service.
struct SlicePoller<
    T: ZeroCopySend + Debug + Copy + 'static,
    H: ZeroCopySend + Debug + Copy + 'static,
> {
    subscriber: Subscriber<ipc::Service, [T], H>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static, H: ZeroCopySend + Debug + Copy + 'static>
    SlicePoller<T, H>
{
    fn new(service: &SliceService<T, H>) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError::Iceoryx {
                action: "create subscriber",
                target: name,
                detail: format!("{e:?}"),
            })?;
        Ok(Self { subscriber })
    }

    /// The next sample's header and up to [`MAX_SLICE_LEN`] elements copied out (`None` for the
    /// elements when `budget` has no room for them), and how many elements were cut.
    fn take(&self, budget: &Arc<AtomicUsize>) -> Result<Option<Taken<H, T>>, IpcError> {
        let sample = self.subscriber.receive().map_err(|e| IpcError::Iceoryx {
            action: "receive",
            target: "slice".into(),
            detail: format!("{e:?}"),
        })?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let items = sample.payload();
        let keep = items.len().min(MAX_SLICE_LEN);
        let cut = (items.len() - keep) as u64;
        let before = budget.fetch_add(keep, Ordering::AcqRel);
        let slice = if before + keep > MAX_QUEUED_ELEMENTS && before > 0 {
            budget.fetch_sub(keep, Ordering::AcqRel);
            None
        } else {
            Some(Slice::budgeted(
                items[..keep].to_vec(),
                cut,
                Arc::clone(budget),
            ))
        };
        Ok(Some((*sample.user_header(), slice)))
    }
}

/// The three multi-target subscriptions of a run.
pub struct ScanTaps {
    tracks: SlicePoller<TrackEntry, TrackListHeader>,
    truth_scans: SlicePoller<TruthVehicle, TruthScanHeader>,
    scans: SlicePoller<Detection, ScanHeader>,
    budget: Arc<AtomicUsize>,
    names: HashMap<[u8; NAME_LEN], Arc<str>>,
}

impl ScanTaps {
    /// Subscribes to the run's track lists, truth scans and scans, in that order (module docs).
    pub fn new(node: &Node<ipc::Service>, run: &RunId) -> Result<Self, IpcError> {
        let tracks = SlicePoller::new(&services::tracks_service(node, run)?)?;
        let truth_scans = SlicePoller::new(&services::truth_scan_service(node, run)?)?;
        let scans = SlicePoller::new(&services::scan_service(node, run)?)?;
        Ok(Self {
            tracks,
            truth_scans,
            scans,
            budget: Arc::new(AtomicUsize::new(0)),
            names: HashMap::new(),
        })
    }

    /// Elements waiting in the writer's channel now.
    pub fn queued_elements(&self) -> usize {
        self.budget.load(Ordering::Acquire)
    }

    /// Takes every pending scan, then truth scan, then track list (scans first: the writer
    /// time-stamps a truth scan with its scan's publish time).
    pub fn drain(&mut self, sink: &mut impl TapSink) -> Result<(), IpcError> {
        while let Some((header, slice)) = self.scans.take(&self.budget)? {
            sink.stats().scans.observe(header.seq);
            let recorded_ns = monotonic_ns();
            match slice {
                Some(detections) => sink.push(Sample::Scan {
                    header,
                    detections,
                    recorded_ns,
                }),
                None => dropped(sink, "scan"),
            }
        }
        while let Some((header, slice)) = self.truth_scans.take(&self.budget)? {
            sink.stats().truth_scans.observe(header.seq);
            let recorded_ns = monotonic_ns();
            match slice {
                Some(vehicles) => sink.push(Sample::TruthScan {
                    header,
                    vehicles,
                    recorded_ns,
                }),
                None => dropped(sink, "truth_scan"),
            }
        }
        while let Some((header, slice)) = self.tracks.take(&self.budget)? {
            let name = match self.names.get(&header.name) {
                Some(n) => Arc::clone(n),
                None if self.names.len() < MAX_TRACKER_NAMES => {
                    let n: Arc<str> = Arc::from(decode_name(&header.name));
                    self.names.insert(header.name, Arc::clone(&n));
                    n
                }
                None => {
                    sink.stats().tracker_names_refused += 1;
                    continue;
                }
            };
            sink.stats()
                .tracks
                .entry(name.to_string())
                .or_default()
                .observe(header.seq);
            let recorded_ns = monotonic_ns();
            match slice {
                Some(tracks) => sink.push(Sample::Tracks {
                    header,
                    name,
                    tracks,
                    recorded_ns,
                }),
                None => dropped(sink, "tracks"),
            }
        }
        Ok(())
    }
}

fn dropped(sink: &mut impl TapSink, kind: &'static str) {
    *sink.stats().dropped_queue_full.entry(kind).or_insert(0) += 1;
}
