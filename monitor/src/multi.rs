//! The multi-target half of the monitor: radar scans (headers only), truth scans and the track
//! lists of every tracker process (discovered from the lists themselves: name and algorithm are
//! in the header), paired by scan seq.
//!
//! Per tracker and scan: GOSPA (`p = 1`, `c = 5 m`, `alpha = 2`; [`multi_target::gospa()`]) with its
//! localisation, missed and false parts, ID switches and fragmentations
//! ([`multi_target::IdentityMetrics`], which matches by that scan's GOSPA assignment), the
//! latency scan publish -> track-list publish (HDR) against the deadline, the compute time the
//! tracker reports, and the scans it did not answer. One row per evaluated list goes to
//! `scans.csv` ([`SCANS_CSV_HEADER`]); report.json gets the summary
//! ([`MultiTargetSection`]).
//!
//! Intake, bounded like the rest of the monitor (any process may publish on the services):
//! * scans and truth scans are judged by `estimator_core::intake::StreamIntake` (the trackers'
//!   own rules: duplicates, reordering, time going backwards, implausible jumps), flags and
//!   non-finite values, and truth ids must be unique within a scan;
//! * a track list needs a valid name, a known algorithm code, finite positions within
//!   [`MAX_POSITION_M`], unique track ids and a seq within [`SEQ_WINDOW`] of the newest scan;
//!   at most [`MAX_TRACKERS`] names;
//! * truth scans are kept for [`TRUTH_SCANS_KEPT`] seqs and at most [`TRUTH_VEHICLES_KEPT`]
//!   vehicles in all; lists waiting for their truth at most [`PENDING_LISTS`] lists and
//!   [`PENDING_TRACKS`] tracks (the oldest are dropped as unpaired); distinct truth ids at most
//!   [`MAX_TRUTH_IDS`] (the identity metrics remember each one). Every slice is already at most
//!   `pipeline_ipc::slices::MAX_SLICE_LEN` elements, so one sample costs at most that.

use std::collections::{BTreeMap, HashSet};

use estimator_core::intake::{Refusal, StreamIntake};
use multi_target::{GospaParams, IdentityMetrics};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use wire::payload::{
    algo_is_known, algo_name, decode_name, ScanHeader, TrackEntry, TrackListHeader,
    TruthScanHeader, TruthVehicle, RADAR_LAST,
};

use crate::intake::{DropKind, MAX_POSITION_M, SEQ_WINDOW};
use crate::output::{CsvError, CsvSink};
use crate::seqset::{Insert, SeqSet};
use crate::slots::name_is_valid;
use crate::stats::finite;
use crate::stats::{LatencyUs, NsHistogram, PercentilesNs};

/// Truth scans kept for late track lists (seqs behind the newest).
pub const TRUTH_SCANS_KEPT: u64 = 256;
/// Truth vehicles kept in all (the oldest scans go first).
pub const TRUTH_VEHICLES_KEPT: usize = 2_000_000;
/// Track lists kept waiting for their truth.
pub const PENDING_LISTS: usize = 512;
/// Tracks kept in the lists waiting for their truth.
pub const PENDING_TRACKS: usize = 2_000_000;
/// Tracker names (each costs two HDR histograms and its identity memory).
pub const MAX_TRACKERS: usize = 16;
/// Distinct truth ids over the run (a scene has at most 100 000 vehicles).
pub const MAX_TRUTH_IDS: usize = 200_000;
/// Scan publish times kept to time the track lists (seqs behind the newest scan).
const SCAN_TIMES_KEPT: u64 = 4096;

/// The header of scans.csv.
pub const SCANS_CSV_HEADER: [&str; 15] = [
    "tracker",
    "algo",
    "seq",
    "t_sim_s",
    "n_truth",
    "n_tracks",
    "gospa_m",
    "localisation_m",
    "missed_m",
    "false_m",
    "id_switches",
    "fragmentations",
    "latency_us",
    "compute_us",
    "refused_detections",
];

/// A truth scan as copied out of shared memory.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthScan {
    /// The header.
    pub header: TruthScanHeader,
    /// The vehicles in view.
    pub vehicles: Vec<TruthVehicle>,
}

/// A track list as copied out of shared memory.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackList {
    /// The header.
    pub header: TrackListHeader,
    /// The confirmed tracks.
    pub tracks: Vec<TrackEntry>,
}

/// GOSPA over a tracker's paired scans, metres (`p = 1`: the parts add up to the distance).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GospaReport {
    /// Scans evaluated (paired with their truth).
    pub scans: u64,
    /// Mean GOSPA over the scans, m.
    pub mean_m: Option<f64>,
    /// Largest GOSPA of a scan, m.
    pub max_m: Option<f64>,
    /// Mean of the localisation part, m.
    pub localisation_mean_m: Option<f64>,
    /// Mean of the missed part, m.
    pub missed_mean_m: Option<f64>,
    /// Mean of the false part, m.
    pub false_mean_m: Option<f64>,
}

/// One tracker process (by name) in report.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TrackerReport {
    /// The per-track filter's name (from its wire code).
    pub algo: String,
    /// The per-track filter's wire code.
    pub algo_code: u32,
    /// The tracker's process id (the last list's).
    pub pid: u32,
    /// Distinct scan seqs answered.
    pub lists: u64,
    /// Scans of the tracker's window without a list (from seq 0 for an expected tracker, else
    /// from its first list, to the last scan).
    pub missing: u64,
    /// Lists of a scan seq already answered.
    pub duplicates: u64,
    /// Lists that arrived after one with a higher seq.
    pub out_of_order: u64,
    /// Lists published later than the deadline after their scan.
    pub deadline_misses: u64,
    /// Lists paired with their truth scan (those in `gospa`).
    pub paired: u64,
    /// Lists whose truth never arrived (or was no longer kept).
    pub unpaired: u64,
    /// First scan seq answered.
    pub first_seq: Option<u64>,
    /// Last scan seq answered.
    pub last_seq: Option<u64>,
    /// Scan publish -> track-list publish.
    pub latency_us: LatencyUs,
    /// The tracker's CPU time per scan, as it reports it.
    pub compute_ns: PercentilesNs,
    /// Share of one core (`None` unless the process was observed twice).
    pub cpu_percent: Option<f64>,
    /// GOSPA against the truth scans.
    pub gospa: GospaReport,
    /// Track-identity switches over the run.
    pub id_switches: u64,
    /// Track fragmentations over the run.
    pub fragmentations: u64,
    /// Confirmed tracks per list.
    pub tracks_mean: Option<f64>,
    /// Most confirmed tracks in a list.
    pub tracks_max: u64,
    /// Tracks the lists could not hold (the tracker's count).
    pub track_overflow: u64,
    /// Detections the tracker refused (NaN, beyond any road, not in the scan's slice).
    pub refused_detections: u64,
}

/// The scan and truth-scan streams in report.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ScanStreamReport {
    /// Scans the monitor received and accepted.
    pub received: u64,
    /// First scan seq received.
    pub first_seq: Option<u64>,
    /// Last scan seq received.
    pub last_seq: Option<u64>,
    /// The last scan (flag LAST) arrived.
    pub last_seen: bool,
    /// Mean detections per scan.
    pub detections_mean: Option<f64>,
    /// Most detections in a scan.
    pub detections_max: u64,
    /// Detections the scans' slices could not hold (the emulator's count).
    pub overflow: u64,
    /// Truth scans received.
    pub truth_received: u64,
    /// Most vehicles in a truth scan.
    pub truth_vehicles_max: u64,
    /// Vehicles the truth scans' slices could not hold (the emulator's count).
    pub truth_overflow: u64,
}

/// The multi-target section of report.json (`null` in a single-target run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MultiTargetSection {
    /// GOSPA's cut-off `c`, m.
    pub gospa_c_m: f64,
    /// GOSPA's order `p`.
    pub gospa_p: f64,
    /// GOSPA's `alpha`.
    pub gospa_alpha: f64,
    /// Trackers that must answer every scan from seq 0 on.
    pub expected_trackers: Vec<String>,
    /// The scan and truth-scan streams.
    pub scans: ScanStreamReport,
    /// Every tracker, by name.
    pub trackers: BTreeMap<String, TrackerReport>,
}

#[derive(Debug, Clone)]
struct TrackerBook {
    algo: u32,
    pid: u32,
    seen: SeqSet,
    first_seq: Option<u64>,
    max_seq: Option<u64>,
    duplicates: u64,
    out_of_order: u64,
    deadline_misses: u64,
    latency: NsHistogram,
    compute: NsHistogram,
    identity: IdentityMetrics,
    gospa_max_m: f64,
    unpaired: u64,
    lists_sum_tracks: u64,
    tracks_max: u64,
    track_overflow: u64,
    refused_detections: u64,
    /// The largest latency since the dashboard last asked ([`MultiBook::take_window_max_ns`]).
    window_max_ns: Option<u64>,
}

/// A list waiting for its truth: tracker name, list, latency.
type Waiting = (String, Box<TrackList>, u64);

/// The multi-target bookkeeping of the analysis thread (module docs).
pub struct MultiBook {
    params: GospaParams,
    deadline_ns: u64,
    expected: Vec<String>,
    scan_intake: StreamIntake,
    scans_received: u64,
    scan_first: Option<u64>,
    scan_last: Option<u64>,
    scan_last_flag: bool,
    scan_times: BTreeMap<u64, u64>,
    detections_sum: u64,
    detections_max: u64,
    scan_overflow: u64,
    truth_intake: StreamIntake,
    truth: BTreeMap<u64, Vec<(u64, [f64; 2])>>,
    truth_len: usize,
    truth_max_seq: Option<u64>,
    truth_received: u64,
    truth_vehicles_max: u64,
    truth_overflow: u64,
    truth_ids: HashSet<u64>,
    pending: BTreeMap<u64, Vec<Waiting>>,
    pending_lists: usize,
    pending_tracks: usize,
    trackers: BTreeMap<String, TrackerBook>,
    csv: Option<CsvSink>,
    csv_error: Option<CsvError>,
}

fn refusal_kind(r: Refusal) -> DropKind {
    match r {
        Refusal::DuplicateSeq | Refusal::OutOfOrderSeq => DropKind::DuplicateSeq,
        Refusal::TimeBackwards => DropKind::TimeJump,
        Refusal::NonFiniteTime => DropKind::NonFinite,
        Refusal::Implausible => DropKind::SeqJump,
        Refusal::ImplausiblePosition => DropKind::ImplausiblePosition,
    }
}

fn position_ok(x_m: f64, y_m: f64) -> Result<(), DropKind> {
    if !(x_m.is_finite() && y_m.is_finite()) {
        return Err(DropKind::NonFinite);
    }
    if x_m.abs() > MAX_POSITION_M || y_m.abs() > MAX_POSITION_M {
        return Err(DropKind::ImplausiblePosition);
    }
    Ok(())
}

/// Whether the ids are unique (O(n) when sorted, as the emulator and trackers send them).
fn ids_unique(ids: impl Iterator<Item = u64> + Clone) -> bool {
    let mut prev: Option<u64> = None;
    let sorted = ids.clone().all(|id| {
        let ok = prev.is_none_or(|p| id > p);
        prev = Some(id);
        ok
    });
    if sorted {
        return true;
    }
    let mut v: Vec<u64> = ids.collect();
    v.sort_unstable();
    v.windows(2).all(|w| w[0] != w[1])
}

impl MultiBook {
    /// `deadline_ns` from scan publish to list publish; `expected` trackers answer from seq 0;
    /// `csv`: where the per-scan rows go.
    pub fn new(deadline_ns: u64, expected: Vec<String>, csv: Option<CsvSink>) -> Self {
        Self {
            params: GospaParams::default(),
            deadline_ns,
            expected,
            scan_intake: StreamIntake::default(),
            scans_received: 0,
            scan_first: None,
            scan_last: None,
            scan_last_flag: false,
            scan_times: BTreeMap::new(),
            detections_sum: 0,
            detections_max: 0,
            scan_overflow: 0,
            truth_intake: StreamIntake::default(),
            truth: BTreeMap::new(),
            truth_len: 0,
            truth_max_seq: None,
            truth_received: 0,
            truth_vehicles_max: 0,
            truth_overflow: 0,
            truth_ids: HashSet::new(),
            pending: BTreeMap::new(),
            pending_lists: 0,
            pending_tracks: 0,
            trackers: BTreeMap::new(),
            csv,
            csv_error: None,
        }
    }

    /// Whether anything multi-target was accepted (or is expected).
    pub fn active(&self) -> bool {
        self.scans_received > 0
            || self.truth_received > 0
            || !self.trackers.is_empty()
            || !self.expected.is_empty()
    }

    /// The newest accepted scan seq.
    pub fn scan_last(&self) -> Option<u64> {
        self.scan_last
    }

    /// Per tracker, the largest latency (scan publish -> list publish) since the last call, and
    /// `None` for a tracker that answered nothing since (the dashboard's sparkline, `--tui`).
    pub fn take_window_max_ns(&mut self) -> BTreeMap<String, Option<u64>> {
        self.trackers
            .iter_mut()
            .map(|(n, t)| (n.clone(), t.window_max_ns.take()))
            .collect()
    }

    /// Scans accepted so far.
    pub fn scans_received(&self) -> u64 {
        self.scans_received
    }

    /// The trackers seen so far with their pids (for the process table).
    pub fn tracker_pids(&self) -> impl Iterator<Item = (&String, u32)> {
        self.trackers.iter().map(|(n, t)| (n, t.pid))
    }

    fn out_of_window(&self, seq: u64) -> bool {
        self.scan_last.is_some_and(|r| r.abs_diff(seq) > SEQ_WINDOW)
    }

    /// Judges and books a scan header (`n_detections` in its slice).
    pub fn on_scan(&mut self, h: &ScanHeader, n_detections: usize) -> Result<(), DropKind> {
        if h.flags & !RADAR_LAST != 0 {
            return Err(DropKind::BadFlags);
        }
        self.scan_intake
            .judge(h.seq, h.t_sim_s, true)
            .map_err(|e| refusal_kind(e.refusal()))?;
        self.scans_received += 1;
        self.scan_first = Some(self.scan_first.map_or(h.seq, |f| f.min(h.seq)));
        self.scan_last = Some(self.scan_last.map_or(h.seq, |l| l.max(h.seq)));
        self.scan_last_flag |= h.flags & RADAR_LAST != 0;
        self.scan_times.insert(h.seq, h.publish_ns);
        if let Some(last) = self.scan_last {
            while let Some((&s, _)) = self.scan_times.first_key_value() {
                if s + SCAN_TIMES_KEPT > last {
                    break;
                }
                self.scan_times.pop_first();
            }
        }
        self.detections_sum += n_detections as u64;
        self.detections_max = self.detections_max.max(n_detections as u64);
        self.scan_overflow += u64::from(h.overflow);
        Ok(())
    }

    /// Judges and books a truth scan; evaluates the lists that waited for it.
    pub fn on_truth(&mut self, t: TruthScan) -> Result<(), DropKind> {
        let h = t.header;
        for v in &t.vehicles {
            position_ok(v.x_m, v.y_m)?;
        }
        if !ids_unique(t.vehicles.iter().map(|v| v.id)) {
            return Err(DropKind::DuplicateId);
        }
        if self.out_of_window(h.seq) {
            return Err(DropKind::SeqJump);
        }
        let new_ids = t
            .vehicles
            .iter()
            .filter(|v| !self.truth_ids.contains(&v.id))
            .count();
        if self.truth_ids.len() + new_ids > MAX_TRUTH_IDS {
            return Err(DropKind::TooManyNames);
        }
        self.truth_intake
            .judge(h.seq, h.t_sim_s, true)
            .map_err(|e| refusal_kind(e.refusal()))?;
        self.truth_ids.extend(t.vehicles.iter().map(|v| v.id));
        self.truth_received += 1;
        self.truth_vehicles_max = self.truth_vehicles_max.max(t.vehicles.len() as u64);
        self.truth_overflow += u64::from(h.overflow);
        let rows: Vec<(u64, [f64; 2])> =
            t.vehicles.iter().map(|v| (v.id, [v.x_m, v.y_m])).collect();
        self.truth_len += rows.len();
        self.truth.insert(h.seq, rows);
        self.truth_max_seq = Some(self.truth_max_seq.map_or(h.seq, |m| m.max(h.seq)));
        if let Some(waiting) = self.pending.remove(&h.seq) {
            for (name, list, latency_ns) in waiting {
                self.pending_lists -= 1;
                self.pending_tracks -= list.tracks.len();
                self.evaluate(&name, &list, latency_ns);
            }
        }
        let newest = self.truth_max_seq.unwrap_or(0);
        while let Some((&s, rows)) = self.truth.first_key_value() {
            if s + TRUTH_SCANS_KEPT > newest && self.truth_len <= TRUTH_VEHICLES_KEPT {
                break;
            }
            self.truth_len -= rows.len();
            self.truth.pop_first();
        }
        Ok(())
    }

    /// Judges a track list (module docs) before anything is booked.
    pub(crate) fn judge_list(&self, l: &TrackList) -> Result<(), DropKind> {
        let h = &l.header;
        if !name_is_valid(&h.name) {
            return Err(DropKind::BadName);
        }
        if !algo_is_known(h.algo) {
            return Err(DropKind::UnknownAlgo);
        }
        if !h.t_sim_s.is_finite() {
            return Err(DropKind::NonFinite);
        }
        for e in &l.tracks {
            position_ok(e.x_m, e.y_m)?;
        }
        if !ids_unique(l.tracks.iter().map(|e| e.track_id)) {
            return Err(DropKind::DuplicateId);
        }
        if self.out_of_window(h.seq) {
            return Err(DropKind::SeqJump);
        }
        if !self.trackers.contains_key(&decode_name(&h.name)) && self.trackers.len() >= MAX_TRACKERS
        {
            return Err(DropKind::TooManyNames);
        }
        Ok(())
    }

    /// Judges and books a track list; returns the tracker's name and pid when accepted.
    pub fn on_list(&mut self, list: Box<TrackList>) -> Result<(String, u32), DropKind> {
        self.judge_list(&list)?;
        let h = list.header;
        let name = decode_name(&h.name);
        let book = self
            .trackers
            .entry(name.clone())
            .or_insert_with(|| TrackerBook {
                algo: h.algo,
                pid: h.pid,
                seen: SeqSet::default(),
                first_seq: None,
                max_seq: None,
                duplicates: 0,
                out_of_order: 0,
                deadline_misses: 0,
                latency: NsHistogram::new(),
                compute: NsHistogram::new(),
                identity: IdentityMetrics::new(GospaParams::default()),
                gospa_max_m: 0.0,
                unpaired: 0,
                lists_sum_tracks: 0,
                tracks_max: 0,
                track_overflow: 0,
                refused_detections: 0,
                window_max_ns: None,
            });
        match book.seen.insert(h.seq) {
            Insert::New => {}
            Insert::Present => {
                book.duplicates += 1;
                return Ok((name, h.pid));
            }
            Insert::Full => return Err(DropKind::TooFragmented),
        }
        book.pid = h.pid;
        book.algo = h.algo;
        if book.max_seq.is_some_and(|m| h.seq < m) {
            book.out_of_order += 1;
        }
        book.first_seq = Some(book.first_seq.map_or(h.seq, |f| f.min(h.seq)));
        book.max_seq = Some(book.max_seq.map_or(h.seq, |m| m.max(h.seq)));
        // Across hosts only the payloads' CLOCK_REALTIME relates the two hosts' times.
        let latency_ns = if h.times.cross_host() {
            h.times.since_radar_ns(h.times.publish_ns)
        } else {
            let published = self
                .scan_times
                .get(&h.seq)
                .copied()
                .unwrap_or(h.times.radar_publish_ns);
            h.times.publish_ns.saturating_sub(published)
        };
        book.latency.record(latency_ns);
        book.window_max_ns = Some(book.window_max_ns.map_or(latency_ns, |m| m.max(latency_ns)));
        if latency_ns > self.deadline_ns {
            book.deadline_misses += 1;
        }
        book.compute.record(h.compute_ns);
        let n = list.tracks.len() as u64;
        book.lists_sum_tracks += n;
        book.tracks_max = book.tracks_max.max(n);
        book.track_overflow += u64::from(h.overflow);
        book.refused_detections += u64::from(h.refused_detections);
        let pid = h.pid;
        if self.truth.contains_key(&h.seq) {
            self.evaluate(&name, &list, latency_ns);
        } else if self
            .truth_max_seq
            .is_some_and(|m| m >= h.seq + TRUTH_SCANS_KEPT)
        {
            // Its truth is no longer kept (or never came while later ones did).
            if let Some(b) = self.trackers.get_mut(&name) {
                b.unpaired += 1;
            }
        } else {
            self.pending_lists += 1;
            self.pending_tracks += list.tracks.len();
            self.pending
                .entry(h.seq)
                .or_default()
                .push((name.clone(), list, latency_ns));
            while self.pending_lists > PENDING_LISTS || self.pending_tracks > PENDING_TRACKS {
                let Some((_, dropped)) = self.pending.pop_first() else {
                    break;
                };
                for (n, l, _) in dropped {
                    self.pending_lists -= 1;
                    self.pending_tracks -= l.tracks.len();
                    if let Some(b) = self.trackers.get_mut(&n) {
                        b.unpaired += 1;
                    }
                }
            }
        }
        Ok((name, pid))
    }

    /// GOSPA and identity of one list against its truth; one scans.csv row.
    fn evaluate(&mut self, name: &str, list: &TrackList, latency_ns: u64) {
        let Some(truth) = self.truth.get(&list.header.seq) else {
            return;
        };
        let Some(book) = self.trackers.get_mut(name) else {
            return;
        };
        let tracks: Vec<(u64, [f64; 2])> = list
            .tracks
            .iter()
            .map(|e| (e.track_id, [e.x_m, e.y_m]))
            .collect();
        let s = book.identity.add_scan(truth, &tracks);
        book.gospa_max_m = book.gospa_max_m.max(s.gospa.distance_m);
        let h = &list.header;
        if let Some(csv) = self.csv.as_mut() {
            let row = [
                name.to_string(),
                algo_name(h.algo).to_string(),
                h.seq.to_string(),
                h.t_sim_s.to_string(),
                truth.len().to_string(),
                tracks.len().to_string(),
                format!("{:.6}", s.gospa.distance_m),
                format!("{:.6}", s.gospa.localisation),
                format!("{:.6}", s.gospa.missed),
                format!("{:.6}", s.gospa.false_),
                s.id_switches.to_string(),
                s.fragmentations.to_string(),
                format!("{:.3}", latency_ns as f64 / 1e3),
                format!("{:.3}", h.compute_ns as f64 / 1e3),
                h.refused_detections.to_string(),
            ];
            if let Err(e) = csv.write_fields(row) {
                self.csv_error = Some(e);
                self.csv = None;
            }
        }
    }

    /// Whether every tracker in `names` (plus the known ones) answered `last` and nothing waits
    /// for a truth that will come.
    pub fn answered_through(&self, last: u64) -> bool {
        let truth_done = self.truth_received == 0
            || (self.truth_max_seq.is_some_and(|m| m >= last) && self.pending.is_empty());
        truth_done
            && self.trackers.keys().chain(self.expected.iter()).all(|n| {
                self.trackers
                    .get(n)
                    .and_then(|t| t.max_seq)
                    .is_some_and(|m| m >= last)
            })
    }

    /// The status-line part: per tracker lists, p99 latency, deadline misses, mean GOSPA.
    pub fn status(&self) -> String {
        let mut s = format!(" | scans {}", self.scans_received);
        for (name, t) in &self.trackers {
            let p99 = t.latency.latency_us().p99;
            s.push_str(&format!(
                " | {name}: {} lists, p99 {} us, {} deadline misses, gospa {:.2} m",
                t.seen.len(),
                p99.map_or_else(|| "-".into(), |v| format!("{v:.0}")),
                t.deadline_misses,
                t.identity.mean_gospa_m()
            ));
        }
        s
    }

    /// The report section; `last_scan` ends the trackers' windows, `cpu_percent` is the
    /// process table's share of a core by tracker name.
    pub fn section(
        &self,
        last_scan: Option<u64>,
        cpu_percent: &dyn Fn(&str) -> Option<f64>,
    ) -> MultiTargetSection {
        let pending_by_name = self.pending_by_name();
        let mut trackers = BTreeMap::new();
        for name in self.tracker_names() {
            let report = match self.trackers.get(&name) {
                Some(t) => {
                    let pending = pending_by_name.get(name.as_str()).copied().unwrap_or(0);
                    self.tracker_report(&name, t, last_scan, pending, cpu_percent)
                }
                None => unheard_tracker_report(last_scan),
            };
            trackers.insert(name, report);
        }
        MultiTargetSection {
            gospa_c_m: self.params.c_m,
            gospa_p: self.params.p,
            gospa_alpha: 2.0,
            expected_trackers: self.expected.clone(),
            scans: self.scan_stream_report(),
            trackers,
        }
    }

    /// Per tracker name, the lists waiting for their truth.
    fn pending_by_name(&self) -> BTreeMap<&str, u64> {
        let mut m: BTreeMap<&str, u64> = BTreeMap::new();
        for (n, _, _) in self.pending.values().flatten() {
            *m.entry(n.as_str()).or_default() += 1;
        }
        m
    }

    /// The known trackers (in the order of their names), then the expected ones not heard from.
    fn tracker_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.trackers.keys().cloned().collect();
        for e in &self.expected {
            if !names.contains(e) {
                names.push(e.clone());
            }
        }
        names
    }

    /// The report of the tracker `name` (its book `t`, `pending` lists waiting for their truth):
    /// lists are missing from its first one (from 0 if it is expected) through `last_scan`.
    fn tracker_report(
        &self,
        name: &str,
        t: &TrackerBook,
        last_scan: Option<u64>,
        pending: u64,
        cpu_percent: &dyn Fn(&str) -> Option<f64>,
    ) -> TrackerReport {
        let expected = self.expected.iter().any(|e| e == name);
        let start = if expected { Some(0) } else { t.first_seq };
        let missing = match (start, last_scan) {
            (Some(a), Some(b)) if a <= b => t.seen.missing_in(a, b),
            _ => 0,
        };
        let id = &t.identity;
        let mean = |sum: f64| {
            (id.scans > 0)
                .then(|| sum / id.scans as f64)
                .and_then(finite)
        };
        let lists = t.seen.len();
        TrackerReport {
            algo: algo_name(t.algo).to_string(),
            algo_code: t.algo,
            pid: t.pid,
            lists,
            missing,
            duplicates: t.duplicates,
            out_of_order: t.out_of_order,
            deadline_misses: t.deadline_misses,
            paired: id.scans,
            unpaired: t.unpaired + pending,
            first_seq: t.first_seq,
            last_seq: t.max_seq,
            latency_us: t.latency.latency_us(),
            compute_ns: t.compute.summary_ns(),
            cpu_percent: cpu_percent(name),
            gospa: GospaReport {
                scans: id.scans,
                mean_m: mean(id.gospa_sum_m),
                max_m: (id.scans > 0).then_some(t.gospa_max_m).and_then(finite),
                localisation_mean_m: mean(id.localisation_sum),
                missed_mean_m: mean(id.missed_sum),
                false_mean_m: mean(id.false_sum),
            },
            id_switches: id.id_switches,
            fragmentations: id.fragmentations,
            tracks_mean: (lists > 0)
                .then(|| t.lists_sum_tracks as f64 / lists as f64)
                .and_then(finite),
            tracks_max: t.tracks_max,
            track_overflow: t.track_overflow,
            refused_detections: t.refused_detections,
        }
    }

    /// The scan stream's part of the section: scans, their detections and their truth.
    fn scan_stream_report(&self) -> ScanStreamReport {
        let n = self.scans_received;
        ScanStreamReport {
            received: n,
            first_seq: self.scan_first,
            last_seq: self.scan_last,
            last_seen: self.scan_last_flag,
            detections_mean: (n > 0)
                .then(|| self.detections_sum as f64 / n as f64)
                .and_then(finite),
            detections_max: self.detections_max,
            overflow: self.scan_overflow,
            truth_received: self.truth_received,
            truth_vehicles_max: self.truth_vehicles_max,
            truth_overflow: self.truth_overflow,
        }
    }

    /// Commits scans.csv (lists still waiting are not written: they have no truth).
    pub fn finish_csv(&mut self) -> Option<CsvError> {
        let mut err = self.csv_error.take();
        if let Some(csv) = self.csv.take() {
            if let Err(e) = csv.commit() {
                err.get_or_insert(e);
            }
        }
        err
    }
}

/// The report of an expected tracker never heard from: every scan through `last_scan` is missing.
fn unheard_tracker_report(last_scan: Option<u64>) -> TrackerReport {
    let nothing = NsHistogram::new();
    TrackerReport {
        algo: "unknown".into(),
        algo_code: 0,
        pid: 0,
        lists: 0,
        missing: last_scan.map_or(0, |l| l + 1),
        duplicates: 0,
        out_of_order: 0,
        deadline_misses: 0,
        paired: 0,
        unpaired: 0,
        first_seq: None,
        last_seq: None,
        latency_us: nothing.latency_us(),
        compute_ns: nothing.summary_ns(),
        cpu_percent: None,
        gospa: GospaReport {
            scans: 0,
            mean_m: None,
            max_m: None,
            localisation_mean_m: None,
            missed_mean_m: None,
            false_mean_m: None,
        },
        id_switches: 0,
        fragmentations: 0,
        tracks_mean: None,
        tracks_max: 0,
        track_overflow: 0,
        refused_detections: 0,
    }
}

impl MultiTargetSection {
    /// The summary table's multi-target part: the scan line and one row per tracker.
    pub fn summary_lines(&self) -> String {
        let f = |v: Option<f64>, d: usize| v.map_or_else(|| "-".into(), |v| format!("{v:.d$}"));
        let sc = &self.scans;
        let mut s = format!(
            "scans: {} received (seqs {}..{}), detections mean {} max {}, {} overflowed; truth scans {} (up to {} vehicles)\n",
            sc.received,
            sc.first_seq.map_or_else(|| "-".into(), |v| v.to_string()),
            sc.last_seq.map_or_else(|| "-".into(), |v| v.to_string()),
            f(sc.detections_mean, 1),
            sc.detections_max,
            sc.overflow,
            sc.truth_received,
            sc.truth_vehicles_max
        );
        s.push_str(&format!(
            "{:<14} {:<11} {:>7} {:>5} {:>4} {:>5} | {:>9} {:>9} {:>9} | {:>9} {:>9} | {:>6} | {:>7} {:>7} {:>7} {:>7} {:>5} | {:>7}\n",
            "tracker", "algo", "lists", "miss", "dup", "dlmis",
            "p50 us", "p99 us", "max us", "step p50", "step p99", "cpu %",
            "gospa m", "loc m", "miss m", "false m", "idsw", "tracks"
        ));
        for (name, t) in &self.trackers {
            let l = &t.latency_us;
            let us = |ns: Option<u64>| ns.map(|v| v as f64 / 1e3);
            let g = &t.gospa;
            s.push_str(&format!(
                "{:<14} {:<11} {:>7} {:>5} {:>4} {:>5} | {:>9} {:>9} {:>9} | {:>7}us {:>7}us | {:>6} | {:>7} {:>7} {:>7} {:>7} {:>5} | {:>7}\n",
                name, t.algo, t.lists, t.missing, t.duplicates, t.deadline_misses,
                f(l.p50, 1), f(l.p99, 1), f(l.max, 1),
                f(us(t.compute_ns.p50), 0), f(us(t.compute_ns.p99), 0), crate::procstat::format_cpu_percent(t.cpu_percent),
                f(g.mean_m, 3), f(g.localisation_mean_m, 3), f(g.missed_mean_m, 3), f(g.false_mean_m, 3),
                t.id_switches, f(t.tracks_mean, 1)
            ));
        }
        s.push_str(&format!(
            "latency = scan publish -> track-list publish (dlmis: over the deadline); step = the tracker's CPU time per scan; \
             GOSPA (p = {}, c = {} m, alpha = {}) mean per scan with its localisation, missed and false parts; idsw = id switches\n",
            self.gospa_p, self.gospa_c_m, self.gospa_alpha
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::payload::{encode_name, ALGO_EKF};

    fn truth(seq: u64, xs: &[(u64, f64)]) -> TruthScan {
        TruthScan {
            header: TruthScanHeader {
                seq,
                t_sim_s: seq as f64 * 0.1,
                ..TruthScanHeader::default()
            },
            vehicles: xs
                .iter()
                .map(|&(id, x)| TruthVehicle {
                    id,
                    x_m: x,
                    y_m: 0.0,
                    v_mps: 10.0,
                    psi_rad: 0.0,
                })
                .collect(),
        }
    }

    fn list(name: &str, seq: u64, tracks: &[(u64, f64)], latency_ns: u64) -> Box<TrackList> {
        Box::new(TrackList {
            header: TrackListHeader {
                seq,
                name: encode_name(name).unwrap(),
                algo: ALGO_EKF,
                pid: 7,
                t_sim_s: seq as f64 * 0.1,
                times: wire::payload::AnswerTimes {
                    radar_publish_ns: 1_000,
                    receive_ns: 1_100,
                    publish_ns: 1_000 + latency_ns,
                    ..wire::payload::AnswerTimes::default()
                },
                compute_ns: 500,
                ..TrackListHeader::default()
            },
            tracks: tracks
                .iter()
                .map(|&(id, x)| TrackEntry {
                    track_id: id,
                    x_m: x,
                    y_m: 0.0,
                    v_mps: 10.0,
                    psi_rad: 0.0,
                })
                .collect(),
        })
    }

    fn scan(seq: u64) -> ScanHeader {
        ScanHeader {
            seq,
            t_sim_s: seq as f64 * 0.1,
            publish_ns: 1_000,
            ..ScanHeader::default()
        }
    }

    /// Hand-computed: two truths, a tracker one metre off on one of them and missing the other,
    /// then a switch of track id; a list before its truth waits and is evaluated when it comes;
    /// a late list is a deadline miss; a skipped scan is missing.
    #[test]
    fn gospa_switches_latency_and_missing_scans_per_tracker() {
        let mut b = MultiBook::new(100_000, vec!["t".into()], None);
        for seq in 0..4 {
            b.on_scan(&scan(seq), 3).unwrap();
        }
        b.on_truth(truth(0, &[(1, 0.0), (2, 50.0)])).unwrap();
        b.on_list(list("t", 0, &[(10, 1.0)], 50_000)).unwrap();
        // The list of scan 1 comes before its truth.
        b.on_list(list("t", 1, &[(11, 1.0), (12, 50.0)], 200_000))
            .unwrap();
        b.on_truth(truth(1, &[(1, 0.0), (2, 50.0)])).unwrap();
        // Scan 2 unanswered; scan 3 answered.
        b.on_truth(truth(2, &[(1, 0.0), (2, 50.0)])).unwrap();
        b.on_truth(truth(3, &[(1, 0.0), (2, 50.0)])).unwrap();
        b.on_list(list("t", 3, &[(11, 0.0), (12, 50.0)], 10_000))
            .unwrap();
        assert!(b.answered_through(3));
        let s = b.section(Some(3), &|_| None);
        let t = &s.trackers["t"];
        assert_eq!((t.lists, t.missing, t.paired, t.unpaired), (3, 1, 3, 0));
        // Scan 0: 1 + 2.5 (missed) = 3.5; scan 1: 1; scan 3: 0.
        assert!((t.gospa.mean_m.unwrap() - 4.5 / 3.0).abs() < 1e-12, "{t:?}");
        assert_eq!(t.gospa.max_m, Some(3.5));
        assert!((t.gospa.missed_mean_m.unwrap() - 2.5 / 3.0).abs() < 1e-12);
        // Truth 1: track 10, then 11: one switch.
        assert_eq!(t.id_switches, 1);
        assert_eq!(t.deadline_misses, 1);
        assert_eq!(t.latency_us.max.map(|v| v.round()), Some(200.0));
        assert_eq!(s.scans.received, 4);
    }

    #[test]
    fn every_algorithm_of_the_wire_table_is_accepted() {
        // The tracker's traffic IMM (the default) too: a reader judging `algo` against the
        // largest code it knew once dropped every list of it.
        let mut b = MultiBook::new(100_000, vec![], None);
        b.on_scan(&scan(0), 0).unwrap();
        for (code, name) in wire::payload::ALGO_CODES {
            let mut l = list(name, 0, &[], 1);
            l.header.algo = code;
            assert!(b.on_list(l).is_ok(), "algo {name} ({code})");
        }
    }

    #[test]
    fn hostile_lists_and_truth_are_dropped_by_kind() {
        let mut b = MultiBook::new(100_000, vec![], None);
        b.on_scan(&scan(0), 0).unwrap();
        assert_eq!(b.on_scan(&scan(0), 0), Err(DropKind::DuplicateSeq));
        let mut bad = scan(1);
        bad.flags = 1 << 5;
        assert_eq!(b.on_scan(&bad, 0), Err(DropKind::BadFlags));
        assert_eq!(
            b.on_truth(truth(0, &[(1, 0.0), (1, 5.0)])),
            Err(DropKind::DuplicateId)
        );
        assert_eq!(
            b.on_truth(truth(0, &[(1, f64::NAN)])),
            Err(DropKind::NonFinite)
        );
        assert_eq!(
            b.on_list(list("t", 0, &[(3, 0.0), (3, 1.0)], 1)),
            Err(DropKind::DuplicateId)
        );
        assert_eq!(
            b.on_list(list("t", 0, &[(3, 2e6)], 1)),
            Err(DropKind::ImplausiblePosition)
        );
        assert_eq!(
            b.on_list(list("t", u64::MAX, &[], 1)),
            Err(DropKind::SeqJump)
        );
        let mut l = list("t", 0, &[], 1);
        l.header.algo = 99;
        assert_eq!(b.on_list(l), Err(DropKind::UnknownAlgo));
        let mut l = list("t", 0, &[], 1);
        l.header.name[0] = 0;
        assert_eq!(b.on_list(l), Err(DropKind::BadName));
        for i in 0..MAX_TRACKERS {
            b.on_list(list(&format!("n{i}"), 0, &[], 1)).unwrap();
        }
        assert_eq!(
            b.on_list(list("one-too-many", 0, &[], 1)),
            Err(DropKind::TooManyNames)
        );
        assert!(b.trackers.len() == MAX_TRACKERS);
    }

    /// Lists whose truth never comes are bounded: the oldest are dropped as unpaired.
    #[test]
    fn waiting_lists_are_bounded() {
        let mut b = MultiBook::new(100_000, vec![], None);
        b.on_scan(&scan(0), 0).unwrap();
        for seq in 0..(PENDING_LISTS as u64 + 10) {
            b.on_list(list("t", seq, &[(1, 0.0)], 1)).unwrap();
        }
        assert_eq!(b.pending_lists, PENDING_LISTS);
        let s = b.section(Some(0), &|_| None);
        assert_eq!(s.trackers["t"].unpaired, PENDING_LISTS as u64 + 10);
    }
}
