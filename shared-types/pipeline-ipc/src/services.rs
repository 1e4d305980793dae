//! Service and node names under a run id, and one builder function per service: the only place
//! where service settings are written, so every side opens a service with identical settings.
//!
//! Every payload service `ycoo/<run>/<what>` (publish-subscribe) has an event service of the same
//! name: publishers notify it after each sample, so subscribers can sleep in a WaitSet.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::IpcError;
use wire::payload::{
    Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader, TrackEntry, TrackListHeader,
    TruthSample, TruthScanHeader, TruthVehicle,
};

use crate::ports::PayloadLayout;
use crate::slices::SliceService;

/// Prefix of every service and node name of this project.
pub const PREFIX: &str = "ycoo";
/// Largest number of estimators one run can hold at once.
pub const MAX_ESTIMATORS: usize = 16;
/// Nodes a service accepts (estimators, monitor, emulator, tools).
pub const MAX_NODES: usize = MAX_ESTIMATORS + 8;

/// A run id: 1-32 characters of `[A-Za-z0-9_-]`. It namespaces every service and node, so two
/// pipelines with different run ids never see each other.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// A run id from `id`, checked (1-32 characters of `[A-Za-z0-9_-]`).
    pub fn new(id: &str) -> Result<Self, IpcError> {
        let bad = |reason| IpcError::BadRunId {
            given: id.to_string(),
            reason,
        };
        if id.is_empty() || id.len() > 32 {
            return Err(bad("must have 1 to 32 characters"));
        }
        if !id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(bad("only letters, digits, '_' and '-' are allowed"));
        }
        Ok(Self(id.to_string()))
    }

    /// The id as given.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// `ycoo/<run>/`: every service and node name of the run starts with it.
    pub fn prefix(&self) -> String {
        format!("{PREFIX}/{}/", self.0)
    }

    /// The full name of the run's service `what`: `ycoo/<run>/<what>`.
    pub fn service_name(&self, what: &str) -> String {
        format!("{}{what}", self.prefix())
    }

    /// Node name of a pipeline process, e.g. `ycoo/<run>/estimator/ycoo`.
    pub fn node_name(&self, role: &str) -> String {
        format!("{}{role}", self.prefix())
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Local name of the radar service (the local names of a run's services follow).
pub const RADAR: &str = "radar";
/// Local name of the truth service.
pub const TRUTH: &str = "truth";
/// Local name of the estimate service.
pub const ESTIMATE: &str = "estimate";
/// Local name of the emulator's status service.
pub const STATUS: &str = "emulator-status";
/// Local name of the multi-target scan service (then its truth scans and track lists).
pub const SCAN: &str = "scan";
/// Local name of the truth-scan service.
pub const TRUTH_SCAN: &str = "truth-scan";
/// Local name of the track-list service.
pub const TRACKS: &str = "tracks";
/// Local name of the shards' hand-over service (`tracker-run --shard`): each shard's tracks near
/// its borders, for its neighbours. Between shards only, so not a [`ServiceKind`] (the monitor,
/// the recorder and the gateway do not read it).
pub const HANDOVER: &str = "handover";

/// The publish-subscribe services of a run, in code order (for the readers that handle them by
/// kind: the monitor's intake account, the gateway).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ServiceKind {
    /// [`RADAR`]: radar samples.
    Radar,
    /// [`TRUTH`]: truth samples.
    Truth,
    /// [`ESTIMATE`]: estimates.
    Estimate,
    /// [`STATUS`]: the emulator's status.
    Status,
    /// [`SCAN`]: multi-target scans.
    Scan,
    /// [`TRUTH_SCAN`]: multi-target truth scans.
    TruthScan,
    /// [`TRACKS`]: track lists.
    Tracks,
}

impl ServiceKind {
    /// Every service, in code order.
    pub const ALL: [ServiceKind; 7] = [
        ServiceKind::Radar,
        ServiceKind::Truth,
        ServiceKind::Estimate,
        ServiceKind::Status,
        ServiceKind::Scan,
        ServiceKind::TruthScan,
        ServiceKind::Tracks,
    ];

    /// The local name ([`RADAR`], [`STATUS`] = `emulator-status`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ServiceKind::Radar => RADAR,
            ServiceKind::Truth => TRUTH,
            ServiceKind::Estimate => ESTIMATE,
            ServiceKind::Status => STATUS,
            ServiceKind::Scan => SCAN,
            ServiceKind::TruthScan => TRUTH_SCAN,
            ServiceKind::Tracks => TRACKS,
        }
    }

    /// The service of a local name.
    pub fn parse(name: &str) -> Option<ServiceKind> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Position in [`ServiceKind::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// A header + slice service (scans, truth scans, track lists).
    pub fn is_slice(self) -> bool {
        matches!(
            self,
            ServiceKind::Scan | ServiceKind::TruthScan | ServiceKind::Tracks
        )
    }
}

/// Creates the iceoryx2 node of one pipeline process (`role` e.g. `emulator`, `monitor`,
/// `estimator/<name>`).
pub fn create_node(run: &RunId, role: &str) -> Result<Node<ipc::Service>, IpcError> {
    let name = run.node_name(role);
    let node_name = NodeName::new(&name).map_err(|e| IpcError::ipc("node name", &name, e))?;
    NodeBuilder::new()
        .name(&node_name)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::ipc("create node", &name, e))
}

pub(crate) fn service_name(run: &RunId, what: &str) -> Result<ServiceName, IpcError> {
    let name = run.service_name(what);
    ServiceName::new(&name).map_err(|e| IpcError::ipc("service name", &name, e))
}

/// Settings of one publish-subscribe service (exposed so tests and tools can print them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubSettings {
    /// Samples a late subscriber receives from before it connected.
    pub history_size: usize,
    /// Samples a subscriber's buffer holds per publisher.
    pub subscriber_max_buffer_size: usize,
    /// Publishers the service accepts.
    pub max_publishers: usize,
    /// Subscribers the service accepts.
    pub max_subscribers: usize,
}

/// The longest stall the pipeline absorbs without losing a sample: a process stopped (SIGSTOP, a
/// page-in, a descheduled VM) for up to [`ABSORBED_STALL_MS`] at up to [`ABSORBED_RATE_HZ`], with
/// [`MAX_ESTIMATORS`] estimators. Every subscriber buffer below holds that many samples *per
/// publisher connection* (iceoryx2 keeps one queue per publisher-subscriber pair, so the monitor's
/// estimate buffer needs one stall's worth per estimator, not times 16), and the monitor's
/// internal queues (`monitor/src/main.rs`: 65 536 batches, 1 Mi elements; 100 000 pending
/// estimates in the analysis) hold the `(MAX_ESTIMATORS + 2) * STALL_SAMPLES` = 36 864 samples of
/// one stall. A stalled reader then finds every sample still queued when it resumes and answers
/// it late (counted as late, a deadline miss); a stall beyond the limit loses the oldest samples
/// (the publishers never block), which the soak reports as explained loss with its cause.
pub const ABSORBED_STALL_MS: usize = 1000;
/// The fastest radar rate for which [`ABSORBED_STALL_MS`] holds.
pub const ABSORBED_RATE_HZ: usize = 2000;
/// Samples of one absorbed stall, rounded up to a power of two: 2048.
pub const STALL_SAMPLES: usize = (ABSORBED_STALL_MS * ABSORBED_RATE_HZ / 1000).next_power_of_two();

/// Radar: one emulator, every estimator plus the monitor subscribe; [`STALL_SAMPLES`] of buffer
/// (1 s at 2 kHz; about 1 MiB of shared memory per publisher with 20 subscribers). No history: a late estimator starts with the next sample (the emulator waits for the expected
/// subscribers before its first sample, see `sensor-emulator --wait-for-subscribers`).
pub const RADAR_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: STALL_SAMPLES,
    max_publishers: 2,
    max_subscribers: MAX_ESTIMATORS + 4,
};
/// Truth: read by the monitor (and tools); [`STALL_SAMPLES`] of buffer.
pub const TRUTH_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: STALL_SAMPLES,
    max_publishers: 2,
    max_subscribers: 4,
};
/// Estimates: every estimator publishes, the monitor subscribes; per estimator two absorbed
/// stalls of buffer (a stalled estimator's catch-up burst lands while the monitor may itself be
/// stalled).
pub const ESTIMATE_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: 2 * STALL_SAMPLES,
    max_publishers: MAX_ESTIMATORS,
    max_subscribers: 4,
};
/// Emulator status: kept as history so a late subscriber sees the start and the end.
pub const STATUS_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 4,
    subscriber_max_buffer_size: 4,
    max_publishers: 2,
    max_subscribers: MAX_ESTIMATORS + 4,
};

/// Scans: the emulator publishes, trackers and the monitor subscribe. 2 s of buffer at 10 Hz, 0.2 s
/// at 100 Hz (a scan is large; a tracker that stalls longer loses the oldest ones, counted).
pub const SCAN_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: 32,
    max_publishers: 2,
    max_subscribers: MAX_ESTIMATORS + 4,
};
/// Truth scans: read by the monitor.
pub const TRUTH_SCAN_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: 128,
    max_publishers: 2,
    max_subscribers: 4,
};
/// Track lists: every tracker publishes, the monitor subscribes.
pub const TRACKS_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: 128,
    max_publishers: MAX_ESTIMATORS,
    max_subscribers: 4,
};
/// Hand-over lists: every shard publishes and subscribes; small lists (the tracks near the
/// borders), 32 per publisher (a shard reads only its neighbours' newest).
pub const HANDOVER_SETTINGS: PubSubSettings = PubSubSettings {
    history_size: 0,
    subscriber_max_buffer_size: 32,
    max_publishers: MAX_ESTIMATORS,
    max_subscribers: MAX_ESTIMATORS,
};

/// Opens (or creates) the publish-subscribe service `what` of the run with the settings `s`: the
/// one place where settings are applied, for fixed-size (`P`, `H = ()`) and slice payloads
/// (`[T]` with a user header).
fn pubsub<P: PayloadLayout + ?Sized, H: ZeroCopySend + std::fmt::Debug + 'static>(
    node: &Node<ipc::Service>,
    run: &RunId,
    what: &str,
    s: PubSubSettings,
) -> Result<publish_subscribe::PortFactory<ipc::Service, P, H>, IpcError> {
    let name = service_name(run, what)?;
    let builder = node
        .service_builder(&name)
        .publish_subscribe::<P>()
        .user_header::<H>()
        .history_size(s.history_size)
        .subscriber_max_buffer_size(s.subscriber_max_buffer_size)
        .max_publishers(s.max_publishers)
        .max_subscribers(s.max_subscribers)
        .max_nodes(MAX_NODES)
        .enable_safe_overflow(true);
    P::open_or_create(builder)
        .map_err(|e| IpcError::ipc("open publish-subscribe service", name.as_str(), e))
}

/// The event service that accompanies the payload service `what`.
pub fn event_service(
    node: &Node<ipc::Service>,
    run: &RunId,
    what: &str,
) -> Result<event::PortFactory<ipc::Service>, IpcError> {
    let name = service_name(run, what)?;
    node.service_builder(&name)
        .event()
        .max_notifiers(MAX_NODES)
        .max_listeners(MAX_NODES)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| IpcError::ipc("open event service", name.as_str(), e))
}

/// The radar service: [`RadarSample`]s.
pub type RadarService = publish_subscribe::PortFactory<ipc::Service, RadarSample, ()>;
/// The truth service: [`TruthSample`]s.
pub type TruthService = publish_subscribe::PortFactory<ipc::Service, TruthSample, ()>;
/// The estimate service: [`Estimate`]s.
pub type EstimateService = publish_subscribe::PortFactory<ipc::Service, Estimate, ()>;
/// The emulator's status service: [`EmulatorStatus`].
pub type StatusService = publish_subscribe::PortFactory<ipc::Service, EmulatorStatus, ()>;
/// The scan service: a [`ScanHeader`] and the scan's [`Detection`]s.
pub type ScanService = SliceService<Detection, ScanHeader>;
/// The truth-scan service: a [`TruthScanHeader`] and the [`TruthVehicle`]s in view.
pub type TruthScanService = SliceService<TruthVehicle, TruthScanHeader>;
/// The track-list service: a [`TrackListHeader`] and the confirmed [`TrackEntry`]s.
pub type TracksService = SliceService<TrackEntry, TrackListHeader>;
/// The shards' hand-over service: a [`TrackListHeader`] (the shard's wire name, the scan's seq
/// and time) and the tracks near its borders.
pub type HandoverService = SliceService<TrackEntry, TrackListHeader>;

/// The builder function of every publish-subscribe service, one row each: the function, the
/// port factory it returns (payload and header types), the local name and the settings.
macro_rules! pubsub_services {
    ($($open:ident -> $factory:ty = ($what:ident, $settings:ident);)*) => {$(
        #[doc = concat!("Opens (or creates) the run's `", stringify!($what), "` service with [`",
            stringify!($settings), "`].")]
        pub fn $open(node: &Node<ipc::Service>, run: &RunId) -> Result<$factory, IpcError> {
            pubsub(node, run, $what, $settings)
        }
    )*};
}

pubsub_services! {
    radar_service -> RadarService = (RADAR, RADAR_SETTINGS);
    truth_service -> TruthService = (TRUTH, TRUTH_SETTINGS);
    estimate_service -> EstimateService = (ESTIMATE, ESTIMATE_SETTINGS);
    status_service -> StatusService = (STATUS, STATUS_SETTINGS);
    scan_service -> ScanService = (SCAN, SCAN_SETTINGS);
    truth_scan_service -> TruthScanService = (TRUTH_SCAN, TRUTH_SCAN_SETTINGS);
    tracks_service -> TracksService = (TRACKS, TRACKS_SETTINGS);
    handover_service -> HandoverService = (HANDOVER, HANDOVER_SETTINGS);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked_and_namespace_names() {
        let run = RunId::new("t-1_a").unwrap();
        assert_eq!(run.service_name(RADAR), "ycoo/t-1_a/radar");
        assert_eq!(run.node_name("estimator/ycoo"), "ycoo/t-1_a/estimator/ycoo");
        assert!(RunId::new("").is_err());
        assert!(RunId::new("a/b").is_err());
        assert!(RunId::new(&"a".repeat(33)).is_err());
    }

    #[test]
    fn service_kinds_round_trip_their_names_in_code_order() {
        for (i, kind) in ServiceKind::ALL.into_iter().enumerate() {
            assert_eq!(kind.index(), i);
            assert_eq!(ServiceKind::parse(kind.name()), Some(kind));
        }
        assert_eq!(ServiceKind::Status.name(), "emulator-status");
        assert_eq!(ServiceKind::parse("lidar"), None);
    }
}

#[cfg(test)]
mod abi_guard_tests {
    use super::*;
    use wire::payload::RadarSample;

    /// Same size and alignment as `RadarSample`, older type name: a stale peer.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[type_name("ycoo.RadarSample.v1")]
    #[repr(C)]
    struct StaleRadar {
        raw: [u64; 8],
    }

    /// The current type name on another layout: a peer built from an edited struct whose
    /// version suffix was not bumped.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[type_name("ycoo.RadarSample.v2")]
    #[repr(C)]
    struct WrongLayoutRadar {
        raw: [u64; 9],
    }

    #[test]
    fn a_peer_with_the_same_type_name_but_another_size_is_refused_with_a_clear_error() {
        let run = RunId::new(&format!("abi2-{}", std::process::id())).unwrap();
        let node = create_node(&run, "test").unwrap();
        let _ours = radar_service(&node, &run).unwrap();
        let err = pubsub::<WrongLayoutRadar, ()>(&node, &run, RADAR, RADAR_SETTINGS).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("open publish-subscribe service"), "{text}");
        assert!(text.contains(&run.service_name(RADAR)), "{text}");
        assert!(text.contains("IncompatibleTypes"), "{text}");
    }

    #[test]
    fn a_peer_with_another_abi_version_cannot_open_the_service() {
        assert_eq!(
            std::mem::size_of::<StaleRadar>(),
            std::mem::size_of::<RadarSample>()
        );
        let run = RunId::new(&format!("abi-{}", std::process::id())).unwrap();
        let node = create_node(&run, "test").unwrap();
        let _ours = radar_service(&node, &run).unwrap();
        let stale = pubsub::<StaleRadar, ()>(&node, &run, RADAR, RADAR_SETTINGS);
        assert!(stale.is_err(), "a v0 payload must not open a v1 service");
        // Settings are checked too: a peer asking for more than the service offers is refused.
        let greedy = PubSubSettings {
            subscriber_max_buffer_size: RADAR_SETTINGS.subscriber_max_buffer_size * 2,
            ..RADAR_SETTINGS
        };
        assert!(pubsub::<RadarSample, ()>(&node, &run, RADAR, greedy).is_err());
    }
}
