//! The multi-target tracker: one [`TrackFilter`] per track, global nearest neighbour
//! association by optimal assignment, M-of-N initiation from two-point starts, deletion after
//! misses.
//!
//! One [`Tracker::step`] per scan, in this order:
//! 1. **Predict** every track to the scan time ([`TrackFilter::predict`], pure), over `threads`
//!    threads.
//! 2. **Associate confirmed tracks** with all detections: gated pairs on a spatial grid
//!    ([`crate::gate`]), then the optimal assignment of each connected component of gated pairs
//!    ([`crate::assign`]); a scan's cost grows about linearly with the number of tracks and
//!    detections.
//! 3. **Associate tentative tracks** the same way with the detections left over, so a tentative
//!    track never takes a detection from a confirmed one.
//! 4. **Update** every track with its detection, or coast it (over `threads` threads), and
//!    record the hit or miss ([`crate::track`]). With a track score
//!    ([`TrackerConfig::score`]) a tentative track's score first adds the hit's likelihood
//!    ratio against the clutter density, on this scan's prediction, or the miss's; the clutter
//!    density is the radar's clutter per scan over the area of the detections' [`Extent`]
//!    (updated with every scan's detections before anything else).
//! 5. **Initiate**: the detections still left are paired with the previous scan's leftovers
//!    (the *seeds*) by the same assignment, a pair being allowed within `max_speed_mps * dt +
//!    init_margin_m` at the cost `(distance / that radius)^2`; each pair starts a tentative track
//!    from the two-point velocity ([`TrackInit::two_point`]). Unpaired detections become the
//!    seeds of the next scan (a seed lives one scan).
//! 6. **Confirm** (M of N, or with a track score: score over `ln((1 - beta) / alpha)` and at
//!    least `M` hits, [`crate::track`]): a tentative track runs the tracker's own
//!    constant-velocity Kalman filter ([`crate::cv`], started with the two-point covariance,
//!    so its gate is as narrow as the two detections allow and clutter rarely confirms it).
//!    When the rule confirms it, the factory's filter is made from the same two-point start
//!    and given the track's detections since (hit or coast, scan by scan): at confirmation it
//!    has seen everything the tentative filter saw, and it runs the track from then on.
//! 7. **Delete** tracks by the M-of-N / K-misses rules (with a track score, tentative tracks
//!    by their score or age instead), and tracks whose state is not finite. With
//!    [`TrackerConfig::exit_deletion`], also a track missed at this scan whose prediction lies
//!    beyond a settled side of the detections' extent by more than one innovation sigma per
//!    axis: its target has most likely left the radar's view (with probability about 84 %),
//!    and coasting it for `K` scans would report it where no detection can come from.
//!
//! Track ids are assigned at birth from 1 upwards and never reused. Non-finite detections are
//! skipped and counted ([`ScanStats`]). If the factory fails to make a filter, `step` returns
//! the error after the updates of step 4 (the scan's remaining confirmations are lost).

use crate::assign::{self, Edge};
use crate::cv::CvKalman;
use crate::filter::{
    Detection, FilterError, FilterFactory, Prediction, StateSpread, TrackFilter, TrackInit,
    TrackState, WeightedDetection,
};
use crate::gate::{gated_pairs, GateConfig, CHI2_2DOF_999};
use crate::jpda::{self, WeightedEdge};
use crate::meas_noise::MeasNoiseEstimator;
use crate::parallel;
use crate::sensor_rates::SensorRateEstimator;
use crate::track::{Extent, ScoreRules, TrackBook, TrackRules, TrackStatus};

mod mht;
mod pmbm;
pub use mht::{MAX_CLUSTER_ROWS as MHT_MAX_CLUSTER_ROWS, MAX_HYPOTHESES as MHT_MAX_HYPOTHESES};
pub use pmbm::{
    BIRTHS_PER_S as PMBM_BIRTHS_PER_S, MAX_HYPOTHESES as PMBM_MAX_HYPOTHESES,
    REPORT_EXISTENCE as PMBM_REPORT_EXISTENCE,
};

/// The tracker's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// The gate ([`GateConfig`]).
    pub gate: GateConfig,
    /// Confirmation (M of N) and deletion (K misses).
    pub rules: TrackRules,
    /// Fastest target a two-point start may imply.
    pub max_speed_mps: f64,
    /// Added to the two-point start's radius for the detection noise.
    pub init_margin_m: f64,
    /// Threads for prediction, gating and update (1: the calling thread only).
    pub threads: usize,
    /// Per-axis detection noise sigma, for the tentative tracks' filter.
    pub meas_sigma_m: f64,
    /// Acceleration spectral density of the tentative tracks' filter, (m/s^2)^2/Hz.
    pub tentative_accel_psd_m2ps3: f64,
    /// Confirm and drop tentative tracks by their track score ([`ScoreRules`],
    /// [`crate::track`]) instead of M of N (`rules.confirm_hits` stays the fewest hits that
    /// confirm); `None`: M of N.
    pub score: Option<ScoreRules>,
    /// Delete a track missed at a scan whose prediction lies beyond a settled side of the
    /// detections' extent ([`Extent`]) by more than one innovation sigma (module docs, step 7).
    pub exit_deletion: bool,
    /// Scans a side of the extent must stay within `3 meas_sigma_m` to be settled.
    pub extent_settle_scans: u32,
    /// How confirmed tracks are associated with the detections ([`Association`]); tentative
    /// tracks always by GNN.
    pub association: Association,
    /// The field of view, if known: the clutter density is then the clutter per scan over its
    /// area (else over the detections' extent).
    pub fov: Option<Fov>,
    /// Nodes of JPDA's exact enumeration per cluster before it falls back to belief
    /// propagation ([`crate::jpda`]).
    pub jpda_max_nodes: usize,
    /// Learn the detection noise from the confirmed tracks' innovations
    /// (`meas_noise`), starting from `meas_sigma_m`; `false`: `meas_sigma_m` throughout.
    pub learn_meas_noise: bool,
    /// Learn the detection probability and the clutter rate from the scans
    /// (`sensor_rates`), with the track score's values as priors; `false`: the score's
    /// values throughout. Needs [`TrackerConfig::score`].
    pub learn_sensor_rates: bool,
    /// Delete any track not hit for longer than this (`None`: only the miss rules). For several
    /// radars ([`Tracker::step_sensor`]), where a track outside a radar's view is not missed
    /// by its scans, so a track nobody sees any more must end by time.
    pub max_coast_s: Option<f64>,
    /// The radar [`TrackerConfig::for_radar`] was made for: with
    /// [`TrackerConfig::learn_sensor_rates`] the deletion rule follows the learnt P_D
    /// ([`RadarModel::delete_misses`]).
    pub radar: Option<RadarModel>,
}

/// How confirmed tracks are associated with a scan's detections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Association {
    /// Global nearest neighbour: the optimal one-to-one assignment ([`crate::assign`]).
    Gnn,
    /// Joint probabilistic data association: every gated detection weighted by its marginal
    /// probability ([`crate::jpda`]), each track updated with the mixture
    /// ([`TrackFilter::update_weighted`]). Needs the track score's radar parameters
    /// ([`TrackerConfig::score`]).
    Jpda,
    /// Multiple hypotheses: the `k` best assignments of each cluster (`kbest`), the
    /// best applied and the others kept for one scan, when the next scan's detections may
    /// overturn the decision (N-scan pruning with N = 1, `mht`). Needs the track score's
    /// radar parameters.
    Mht,
    /// The Poisson multi-Bernoulli mixture filter (`pmbm`): every track a Bernoulli with an
    /// existence probability, births from a Poisson intensity, global hypotheses per cluster
    /// ranked by the `k` best assignments; it replaces the tentative tracks, the track score
    /// and the deletion rules. Needs the track score's radar parameters and a filter that
    /// forks for its alternative hypotheses (the traffic IMM; with the project's estimators,
    /// which cannot be copied, it keeps the best hypothesis only).
    Pmbm,
}

impl Association {
    /// Every association, in the order of [`Association::NAMES`].
    pub const ALL: [Association; 4] = [
        Association::Gnn,
        Association::Jpda,
        Association::Mht,
        Association::Pmbm,
    ];
    /// Their names on command lines and in reports.
    pub const NAMES: [&'static str; 4] = ["gnn", "jpda", "mht", "pmbm"];

    /// The name on command lines and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Association::Gnn => "gnn",
            Association::Jpda => "jpda",
            Association::Mht => "mht",
            Association::Pmbm => "pmbm",
        }
    }

    /// Whether it weighs hypotheses by the radar's P_D and clutter density (the track score's).
    pub fn needs_score(self) -> bool {
        self != Association::Gnn
    }
}

impl std::fmt::Display for Association {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Association {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Association::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown association '{s}' (one of: {})",
                    Association::NAMES.join(", ")
                )
            })
    }
}

/// A rectangular field of view, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fov {
    /// Smallest X, m.
    pub x_min_m: f64,
    /// Largest X, m.
    pub x_max_m: f64,
    /// Smallest Y, m.
    pub y_min_m: f64,
    /// Largest Y, m.
    pub y_max_m: f64,
}

impl Fov {
    /// The rectangle, refused when a bound is not finite or it is empty or inverted.
    pub fn new(x_min_m: f64, x_max_m: f64, y_min_m: f64, y_max_m: f64) -> Result<Self, String> {
        let all = [x_min_m, x_max_m, y_min_m, y_max_m];
        if !all.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "the field of view's bounds must be finite, got {all:?}"
            ));
        }
        if !(x_max_m > x_min_m && y_max_m > y_min_m) {
            return Err(format!(
                "the field of view must have XMIN < XMAX and YMIN < YMAX, got \
                 {x_min_m},{x_max_m},{y_min_m},{y_max_m}"
            ));
        }
        Ok(Self {
            x_min_m,
            x_max_m,
            y_min_m,
            y_max_m,
        })
    }

    /// Area, m^2.
    pub fn area_m2(&self) -> f64 {
        (self.x_max_m - self.x_min_m) * (self.y_max_m - self.y_min_m)
    }
}

impl std::str::FromStr for Fov {
    type Err = String;
    /// `XMIN,XMAX,YMIN,YMAX` in metres ([`Fov::new`]'s checks).
    fn from_str(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("'{s}': {e} (expected XMIN,XMAX,YMIN,YMAX in metres)"))?;
        match v[..] {
            [x0, x1, y0, y1] => Fov::new(x0, x1, y0, y1),
            _ => Err(format!(
                "'{s}': expected 4 numbers XMIN,XMAX,YMIN,YMAX, got {}",
                v.len()
            )),
        }
    }
}

impl Default for TrackerConfig {
    /// Chi-square gate 13.82 (99.9 %), distance gate 5 m, gate radius at most 20 m; 3 of 4 to
    /// confirm, 5 misses to delete; 50 m/s and 2 m for two-point starts; one thread; tentative
    /// filter for 0.5 m noise and 4 (m/s^2)^2/Hz; M of N (no track score), no exit deletion,
    /// extent sides settled after 10 scans.
    fn default() -> Self {
        Self {
            gate: GateConfig {
                chi2: CHI2_2DOF_999,
                distance_m: 5.0,
                max_radius_m: 20.0,
            },
            rules: TrackRules {
                confirm_hits: 3,
                confirm_window: 4,
                delete_misses: 5,
            },
            max_speed_mps: 50.0,
            init_margin_m: 2.0,
            threads: 1,
            meas_sigma_m: 0.5,
            tentative_accel_psd_m2ps3: 4.0,
            score: None,
            exit_deletion: false,
            extent_settle_scans: 10,
            association: Association::Gnn,
            fov: None,
            jpda_max_nodes: jpda::DEFAULT_MAX_NODES,
            learn_meas_noise: false,
            learn_sensor_rates: false,
            max_coast_s: None,
            radar: None,
        }
    }
}

/// What the tracker is told about its radar ([`TrackerConfig::for_radar`]): hints, like
/// `estimator_core::estimate::RadarHints` for one estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadarModel {
    /// Nominal time between scans.
    pub period_s: f64,
    /// Per-axis position noise sigma of one detection.
    pub meas_sigma_m: f64,
    /// Probability that a target in view is detected in a scan.
    pub p_detect: f64,
    /// Mean number of false detections per scan.
    pub clutter_per_scan: f64,
}

/// Largest probability accepted that a real target is deleted by a run of misses during
/// [`TRACK_LIFE_S`] of tracking ([`RadarModel::delete_misses`]).
pub const P_DELETE_REAL_TARGET: f64 = 1e-2;

/// The tracking time over which [`P_DELETE_REAL_TARGET`] holds: a vehicle crosses a radar's view
/// in about a minute.
pub const TRACK_LIFE_S: f64 = 60.0;

/// A confirmed track coasts at least this long before it is deleted: a vehicle hidden behind
/// another for half a second (an occlusion the detection probability does not describe) keeps
/// its track.
pub const MIN_COAST_S: f64 = 0.5;

/// Accepted probability that a clutter track is confirmed by the track score
/// ([`TrackerConfig::for_radar`], [`ScoreRules::false_confirm_prob`]).
pub const P_CONFIRM_FALSE_TRACK: f64 = 1e-3;

impl RadarModel {
    /// The acceleration spectral density, (m/s^2)^2/Hz, the estimator adapter adds for the
    /// manoeuvres a constant-velocity extrapolation does not know (only for estimators without
    /// a pure prediction, [`crate::adapter`]): 4, a road vehicle's speed or heading changing by
    /// about 2 m/s within a second.
    pub fn accel_psd_m2ps3(&self) -> f64 {
        4.0
    }

    /// Consecutive misses that delete a confirmed track: the fewest `K` for which a run of `K`
    /// misses, which may start at any of the `N = TRACK_LIFE_S / period_s` scans of a track's
    /// life, is rarer than [`P_DELETE_REAL_TARGET`]: `N (1 - P_D)^K <= P_DELETE_REAL_TARGET`,
    /// and at least [`MIN_COAST_S`] of scans, within `2..=30` (10 at 20 Hz and P_D 0.9, 5 at
    /// 10 Hz and P_D 0.95). An unknown period counts as 10 Hz.
    pub fn delete_misses(&self) -> u32 {
        let miss = (1.0 - self.p_detect).clamp(0.0, 1.0);
        if miss <= 0.0 {
            return 2;
        }
        let period_s = if self.period_s.is_finite() && self.period_s > 0.0 {
            self.period_s
        } else {
            0.1
        };
        let scans = (TRACK_LIFE_S / period_s).max(1.0);
        let k = ((P_DELETE_REAL_TARGET / scans).ln() / miss.ln() - 1e-9).ceil();
        let k = k.max((MIN_COAST_S / period_s - 1e-9).ceil());
        if k.is_finite() {
            (k as u32).clamp(2, 30)
        } else {
            30
        }
    }
}

/// Why the tracker refused a configuration or a scan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackerError {
    /// A configuration field out of range.
    #[error("tracker config: `{field}`: {message}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// A scan time that is not finite.
    #[error("scan time must be finite, got {t_s}")]
    NonFiniteTime {
        /// The scan's time, s.
        t_s: f64,
    },
    /// A scan time before the previous scan's.
    #[error("scan time goes backwards: t = {t_s} s after t = {prev_t_s} s")]
    TimeBackwards {
        /// The scan's time, s.
        t_s: f64,
        /// The previous scan's time, s.
        prev_t_s: f64,
    },
    /// A track filter could not be made.
    #[error(transparent)]
    Filter(#[from] FilterError),
}

impl TrackerConfig {
    /// The defaults with the deletion rule of the radar's detection probability
    /// ([`RadarModel::delete_misses`]), a distance gate (for estimators without a covariance)
    /// of `max(5 m, 10 sigma)`, the track score of the radar's P_D and clutter
    /// ([`ScoreRules`]: alpha [`P_CONFIRM_FALSE_TRACK`], beta [`P_DELETE_REAL_TARGET`], at
    /// least 3 hits, tentative for at most 8 scans) and exit deletion.
    pub fn for_radar(radar: &RadarModel) -> Self {
        let mut c = Self::default();
        c.rules.delete_misses = radar.delete_misses();
        if radar.meas_sigma_m.is_finite() && radar.meas_sigma_m > 0.0 {
            c.gate.distance_m = (10.0 * radar.meas_sigma_m).max(5.0);
            c.meas_sigma_m = radar.meas_sigma_m;
        }
        c.tentative_accel_psd_m2ps3 = radar.accel_psd_m2ps3();
        let p_detect = if radar.p_detect > 0.0 && radar.p_detect <= 1.0 {
            radar.p_detect
        } else {
            0.9
        };
        let clutter_per_scan = if radar.clutter_per_scan.is_finite() {
            radar.clutter_per_scan.max(0.0)
        } else {
            0.0
        };
        c.score = Some(ScoreRules {
            p_detect,
            clutter_per_scan,
            false_confirm_prob: P_CONFIRM_FALSE_TRACK,
            real_drop_prob: P_DELETE_REAL_TARGET,
            max_tentative_scans: 2 * c.rules.confirm_window,
        });
        c.exit_deletion = true;
        c.learn_meas_noise = true;
        c.learn_sensor_rates = true;
        c.radar = Some(*radar);
        c
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), TrackerError> {
        self.validate_numbers()?;
        self.validate_rules()?;
        self.validate_choices()
    }

    /// The values that must be finite and positive (or non-negative), and the counts.
    fn validate_numbers(&self) -> Result<(), TrackerError> {
        let positive = [
            ("gate.chi2", self.gate.chi2),
            ("gate.distance_m", self.gate.distance_m),
            ("gate.max_radius_m", self.gate.max_radius_m),
            ("max_speed_mps", self.max_speed_mps),
            ("meas_sigma_m", self.meas_sigma_m),
        ];
        let coast = self.max_coast_s.map(|m| ("max_coast_s", m));
        for (field, v) in positive.into_iter().chain(coast) {
            require(v.is_finite() && v > 0.0, field, || {
                format!("must be finite and > 0, got {v}")
            })?;
        }
        let non_negative = [
            ("init_margin_m", self.init_margin_m),
            ("tentative_accel_psd_m2ps3", self.tentative_accel_psd_m2ps3),
        ];
        for (field, v) in non_negative {
            require(v.is_finite() && v >= 0.0, field, || {
                format!("must be finite and >= 0, got {v}")
            })?;
        }
        let counts = [
            ("threads", self.threads),
            ("extent_settle_scans", self.extent_settle_scans as usize),
            ("jpda_max_nodes", self.jpda_max_nodes),
        ];
        for (field, n) in counts {
            require(n >= 1, field, || "must be >= 1".into())?;
        }
        Ok(())
    }

    /// The M-of-N and deletion rules, and the track score's.
    fn validate_rules(&self) -> Result<(), TrackerError> {
        let r = self.rules;
        require(
            (1..=64).contains(&r.confirm_window) && r.confirm_hits <= r.confirm_window,
            "rules",
            || {
                format!(
                    "need M <= N <= 64 (M of N), got {} of {}",
                    r.confirm_hits, r.confirm_window
                )
            },
        )?;
        require(r.delete_misses >= 1, "rules.delete_misses", || {
            "must be >= 1".into()
        })?;
        if let Some(score) = &self.score {
            score.validate().map_err(|message| TrackerError::Config {
                field: "score",
                message,
            })?;
        }
        Ok(())
    }

    /// The choices that need the track score, and the field of view.
    fn validate_choices(&self) -> Result<(), TrackerError> {
        require(
            !(self.association.needs_score() && self.score.is_none()),
            "association",
            || {
                format!(
                    "{} needs the radar's P_D and clutter (the track score)",
                    self.association
                )
            },
        )?;
        require(
            !(self.learn_sensor_rates && self.score.is_none()),
            "learn_sensor_rates",
            || "needs the radar's P_D and clutter (the track score) as priors".into(),
        )?;
        if let Some(f) = self.fov {
            Fov::new(f.x_min_m, f.x_max_m, f.y_min_m, f.y_max_m).map_err(|message| {
                TrackerError::Config {
                    field: "fov",
                    message,
                }
            })?;
        }
        Ok(())
    }
}

/// `Ok` if `ok`, else the configuration error of `field` with `message`.
fn require(
    ok: bool,
    field: &'static str,
    message: impl FnOnce() -> String,
) -> Result<(), TrackerError> {
    if ok {
        Ok(())
    } else {
        Err(TrackerError::Config {
            field,
            message: message(),
        })
    }
}

/// One track as reported after a scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackReport {
    /// The track's id (from 1, never reused).
    pub id: u64,
    /// Tentative or confirmed.
    pub status: TrackStatus,
    /// Position, speed and heading.
    pub state: TrackState,
    /// The state's uncertainty, where the track's filter has one.
    pub spread: Option<StateSpread>,
    /// Whether a detection was assigned to it at this scan (a track born at this scan: true).
    pub hit: bool,
    /// Scans since birth, counting the two of the two-point start.
    pub age_scans: u32,
    /// Misses since the last hit.
    pub consecutive_misses: u32,
    /// The probability that the track's target exists, where the association keeps one
    /// ([`Association::Pmbm`]).
    pub existence: Option<f64>,
}

/// One polar radar's scan ([`Tracker::step_sensor`]): what the tracker must know of the radar.
#[derive(Clone, Copy)]
pub struct SensorScan<'a> {
    /// The radar's index (two-point starts pair a radar's scan with its own previous one).
    pub sensor: usize,
    /// Its detection probability.
    pub p_detect: f64,
    /// Its clutter per unit of measurement space (m x rad x m/s), for polar likelihoods.
    pub clutter_density: f64,
    /// Its clutter per m^2 of its view, for the track score of new tracks.
    pub clutter_density_m2: f64,
    /// Whether a world point lies in its view: tracks outside are neither updated nor missed.
    pub in_view: &'a (dyn Fn(f64, f64) -> bool + Sync),
}

/// A radar's leftover detections of its last scan, which the next one's pair with.
#[derive(Debug, Clone, PartialEq)]
struct Seeds {
    /// The radar ([`SensorScan::sensor`]; `usize::MAX` for [`Tracker::step`]).
    key: usize,
    t_s: f64,
    dets: Vec<Detection>,
}

/// Counts of the last scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanStats {
    /// Detections in the scan (finite ones).
    pub n_detections: usize,
    /// Detections skipped for a value that is not finite.
    pub n_non_finite_skipped: usize,
    /// Track-detection pairs inside the gate.
    pub n_gated_pairs: usize,
    /// Connected components of gated pairs.
    pub n_components: usize,
    /// Rows (tracks) of the largest component.
    pub largest_component_rows: usize,
    /// Tracks given a detection.
    pub n_assigned: usize,
    /// Tracks started.
    pub n_born: usize,
    /// Tracks deleted.
    pub n_deleted: usize,
    /// JPDA clusters too large to be exact, solved by belief propagation ([`crate::jpda`]).
    pub n_jpda_approximate: usize,
    /// MHT clusters whose alternatives were kept for the next scan (`mht`).
    pub n_mht_open: usize,
    /// MHT clusters whose decision the next scan overturned (`mht`).
    pub n_mht_revised: usize,
    /// MHT clusters too large for the `k` best, decided at once by the best assignment.
    pub n_mht_decided_at_once: usize,
}

/// One track's association at a scan.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    /// The detection assigned (GNN), or none.
    Hard(Option<u32>),
    /// The gated detections with their marginal probabilities, and that of none (JPDA).
    Soft { hyps: Vec<(u32, f64)>, none: f64 },
}

/// A scan's associations so far: each track's outcome and the detections claimed.
struct ScanAssociation {
    outcome: Vec<Outcome>,
    claimed: Vec<bool>,
    /// (track, detection) pairs of confirmed tracks that gated only each other: the samples of
    /// the detection noise (`meas_noise`).
    isolated: Vec<(usize, u32)>,
    /// Detections that gated with some track (the others are the clutter's evidence,
    /// `sensor_rates`).
    gated: Vec<bool>,
    /// MHT clusters with alternatives worth keeping ([`mht`]).
    open_clusters: Vec<mht::OpenCluster>,
    /// Tracks in the scanning radar's view (all, for a single radar).
    seen: Vec<bool>,
}

/// The gated pairs `(row, col)` whose row gated no other column and whose column no other row.
fn isolated_pairs(
    n_rows: usize,
    n_cols: usize,
    edges: &[Edge],
) -> impl Iterator<Item = (usize, usize)> + '_ {
    let mut row_deg = vec![0u32; n_rows];
    let mut col_deg = vec![0u32; n_cols];
    for e in edges {
        row_deg[e.row as usize] += 1;
        col_deg[e.col as usize] += 1;
    }
    edges
        .iter()
        .filter(move |e| row_deg[e.row as usize] == 1 && col_deg[e.col as usize] == 1)
        .map(|e| (e.row as usize, e.col as usize))
}

/// The tracks and detections of one association, with their gated pairs (rows and columns
/// are the tracks' and detections' indices in the tracker's scan).
struct Candidates<'a> {
    rows: &'a [usize],
    cols: &'a [u32],
    preds: &'a [Prediction],
    dets: &'a [Detection],
    edges: &'a [Edge],
    gate: &'a GateConfig,
    /// GNN's cost of a miss: the gate's threshold for the scan's detections.
    miss_chi2: f64,
}

impl Candidates<'_> {
    /// GNN: the optimal assignment, a miss costing the gate's edge.
    fn by_gnn(&self, scan: &mut ScanAssociation, stats: &mut ScanStats) {
        let miss = vec![self.miss_chi2; self.rows.len()];
        let a = assign::solve(self.rows.len(), self.cols.len(), self.edges, &miss);
        stats.n_components += a.n_components;
        stats.largest_component_rows = stats.largest_component_rows.max(a.largest_component_rows);
        self.take_hard(&a.row_to_col, scan, stats);
    }

    /// JPDA: each track's marginal association probabilities ([`crate::jpda`]).
    fn by_jpda(
        &self,
        sc: &ScoreRules,
        density: f64,
        max_nodes: usize,
        scan: &mut ScanAssociation,
        stats: &mut ScanStats,
    ) {
        let weighted: Vec<WeightedEdge> = self
            .edges
            .iter()
            .map(|e| WeightedEdge {
                row: e.row,
                col: e.col,
                weight: sc.p_detect
                    * log_likelihood_ratio(
                        &self.preds[e.row as usize],
                        &self.dets[e.col as usize],
                        density,
                        self.gate,
                    )
                    .min(700.0)
                    .exp(),
            })
            .collect();
        let none = vec![miss_probability(sc, self.gate); self.rows.len()];
        let (n_rows, n_cols) = (self.rows.len(), self.cols.len());
        let m = jpda::marginals(n_rows, n_cols, &weighted, &none, max_nodes);
        stats.n_components += m.n_clusters;
        stats.n_jpda_approximate += m.n_approximate;
        stats.largest_component_rows = stats.largest_component_rows.max(m.largest_cluster_rows);
        scan.take_marginals(self.rows, self.cols, &weighted, &m, &mut stats.n_assigned);
    }

    /// MHT: each cluster's best hypothesis applied, the open clusters kept ([`mht`]).
    fn by_mht(
        &self,
        sc: &ScoreRules,
        density: f64,
        scan: &mut ScanAssociation,
        stats: &mut ScanStats,
    ) {
        let costs = mht::pair_costs(self.edges, self.preds, self.dets, sc, density, self.gate);
        let miss = vec![mht::miss_cost(sc, self.gate); self.rows.len()];
        let ranked = mht::rank_clusters(self.rows.len(), self.cols.len(), &costs, &miss);
        stats.n_components += ranked.n_clusters;
        stats.n_mht_decided_at_once += ranked.n_too_large;
        stats.largest_component_rows = stats
            .largest_component_rows
            .max(ranked.largest_cluster_rows);
        self.take_hard(&ranked.best, scan, stats);
        scan.open_clusters = ranked
            .open
            .into_iter()
            .map(|c| c.into_global(self.rows, self.cols))
            .collect();
    }

    /// The assignment `row_to_col` as hard outcomes, its detections claimed.
    fn take_hard(
        &self,
        row_to_col: &[Option<u32>],
        scan: &mut ScanAssociation,
        stats: &mut ScanStats,
    ) {
        for (r, c) in row_to_col.iter().enumerate() {
            if let Some(c) = c {
                let j = self.cols[*c as usize];
                scan.outcome[self.rows[r]] = Outcome::Hard(Some(j));
                scan.claimed[j as usize] = true;
                stats.n_assigned += 1;
            }
        }
    }
}

/// A detection whose marginals over the confirmed tracks sum to at least this is theirs, and
/// starts no track.
const CLAIM_PROBABILITY: f64 = 0.5;

impl ScanAssociation {
    fn new(n_tracks: usize, n_dets: usize) -> Self {
        Self {
            outcome: vec![Outcome::Hard(None); n_tracks],
            claimed: vec![false; n_dets],
            isolated: Vec::new(),
            gated: vec![false; n_dets],
            open_clusters: Vec::new(),
            seen: vec![true; n_tracks],
        }
    }

    /// The JPDA marginals `m` of tracks `rows` over detections `cols` (local indices in
    /// `edges`) as soft outcomes; claims the detections the tracks most likely hold.
    fn take_marginals(
        &mut self,
        rows: &[usize],
        cols: &[u32],
        edges: &[WeightedEdge],
        m: &jpda::Marginals,
        n_assigned: &mut usize,
    ) {
        let mut hyps: Vec<Vec<(u32, f64)>> = vec![Vec::new(); rows.len()];
        let mut col_mass = vec![0.0; cols.len()];
        for (e, &beta) in edges.iter().zip(&m.edge) {
            if beta > 0.0 {
                hyps[e.row as usize].push((cols[e.col as usize], beta));
                col_mass[e.col as usize] += beta;
            }
        }
        for (r, h) in hyps.into_iter().enumerate() {
            if m.none[r] < 0.5 {
                *n_assigned += 1;
            }
            self.outcome[rows[r]] = Outcome::Soft {
                hyps: h,
                none: m.none[r],
            };
        }
        for (c, mass) in col_mass.iter().enumerate() {
            if *mass >= CLAIM_PROBABILITY {
                self.claimed[cols[c] as usize] = true;
            }
        }
    }
}

/// A track's filter: the tracker's own until confirmation (module docs, step 6), then the
/// factory's. Both boxed, so that a track's slot stays small (the traffic IMM is kilobytes):
/// the passes over all slots that do not touch the filter (association's, deletion's) stay
/// within the caches.
#[derive(Clone)]
enum SlotFilter<F> {
    Tentative(Box<Tentative>),
    Confirmed(Box<F>),
}

/// A tentative track's filter and what it was given.
#[derive(Clone)]
struct Tentative {
    cv: CvKalman,
    init: TrackInit,
    /// Every scan since the two-point start: its time and detection (None: a miss).
    since: Vec<(f64, Option<Detection>)>,
}

impl<F: TrackFilter> SlotFilter<F> {
    fn predict(&self, t_s: f64) -> Prediction {
        match self {
            SlotFilter::Tentative(t) => t.cv.predict(t_s),
            SlotFilter::Confirmed(f) => f.predict(t_s),
        }
    }

    /// [`TrackFilter::predict_for_update`]: the prediction of a scan whose update follows.
    fn predict_for_update(&mut self, t_s: f64) -> Prediction {
        match self {
            SlotFilter::Tentative(t) => t.cv.predict(t_s),
            SlotFilter::Confirmed(f) => f.predict_for_update(t_s),
        }
    }

    fn update(&mut self, t_s: f64, z: Option<Detection>) -> TrackState {
        match self {
            SlotFilter::Tentative(t) => {
                t.since.push((t_s, z));
                t.cv.update(t_s, z)
            }
            SlotFilter::Confirmed(f) => f.update(t_s, z),
        }
    }

    fn update_weighted(&mut self, t_s: f64, hyps: &[WeightedDetection], none: f64) -> TrackState {
        match self {
            SlotFilter::Tentative(t) => {
                let best = hyps
                    .iter()
                    .filter(|h| h.weight > none)
                    .max_by(|a, b| a.weight.total_cmp(&b.weight))
                    .map(|h| h.detection);
                t.since.push((t_s, best));
                t.cv.update(t_s, best)
            }
            SlotFilter::Confirmed(f) => f.update_weighted(t_s, hyps, none),
        }
    }

    fn spread(&self) -> Option<StateSpread> {
        match self {
            SlotFilter::Tentative(t) => t.cv.spread(),
            SlotFilter::Confirmed(f) => f.spread(),
        }
    }

    fn set_meas_sigma(&mut self, sigma_m: f64) {
        match self {
            SlotFilter::Tentative(t) => t.cv.set_meas_sigma(sigma_m),
            SlotFilter::Confirmed(f) => f.set_meas_sigma(sigma_m),
        }
    }
}

#[derive(Clone)]
struct Slot<F> {
    book: TrackBook,
    filter: SlotFilter<F>,
    state: TrackState,
    hit: bool,
    /// The prediction of the current scan.
    pred: Prediction,
    /// The track score ([`ScoreRules`]; 0 without).
    score: f64,
    /// Misses since the last hit (counted as the radar's misses once a hit follows).
    pending_misses: u32,
    /// The time of its last hit (its start, before one).
    last_hit_t_s: f64,
}

/// What one track's update needs of its scan ([`Slot::apply`]).
struct ScanContext<'a> {
    t_s: f64,
    dets: &'a [Detection],
    density: Option<f64>,
    rules: TrackRules,
    score: Option<ScoreRules>,
    gate: GateConfig,
}

impl<F: TrackFilter> Slot<F> {
    /// The track updated with its association (or coasted), its score and its hit-or-miss
    /// history recorded (step 4).
    fn apply(&mut self, outcome: &Outcome, scan: &ScanContext<'_>) {
        match outcome {
            Outcome::Hard(j) => {
                let z = j.map(|j| scan.dets[j as usize]);
                if let (Some(sc), Some(rho), TrackStatus::Tentative) =
                    (scan.score, scan.density, self.book.status)
                {
                    self.score += match z {
                        Some(z) => {
                            sc.hit_increment(rho, log_likelihood(&self.pred, &z, &scan.gate))
                        }
                        None => sc.miss_increment(),
                    };
                }
                self.state = self.filter.update(scan.t_s, z);
                self.hit = z.is_some();
            }
            Outcome::Soft { hyps, none } => {
                let weighted: Vec<WeightedDetection> = hyps
                    .iter()
                    .map(|&(j, weight)| WeightedDetection {
                        detection: scan.dets[j as usize],
                        weight,
                    })
                    .collect();
                self.state = self.filter.update_weighted(scan.t_s, &weighted, *none);
                self.hit = *none < 0.5;
            }
        }
        if self.hit {
            self.last_hit_t_s = scan.t_s;
        }
        match scan.score {
            None => self.book.record(self.hit, &scan.rules),
            Some(sc) => {
                self.book.record_scan(self.hit);
                if self.book.status == TrackStatus::Tentative
                    && self.book.hits >= scan.rules.confirm_hits
                    && self.score >= sc.confirm_threshold()
                {
                    self.book.confirm();
                }
            }
        }
    }

    /// A copy for an alternative hypothesis ([`mht`]): a confirmed track whose filter forks
    /// ([`TrackFilter::fork`]); `None` otherwise.
    fn fork(&self) -> Option<Self> {
        let SlotFilter::Confirmed(f) = &self.filter else {
            return None;
        };
        Some(Self {
            book: self.book.clone(),
            filter: SlotFilter::Confirmed(Box::new(f.fork()?)),
            state: self.state,
            hit: self.hit,
            pred: self.pred,
            score: self.score,
            pending_misses: self.pending_misses,
            last_hit_t_s: self.last_hit_t_s,
        })
    }
}

/// The multi-target tracker (module docs).
///
/// # Example
///
/// A tracker for a 10 Hz radar with 0.1 m of noise, a detection probability of 0.9 and one
/// false detection per scan ([`TrackerConfig::for_radar`]), each confirmed track running the
/// traffic IMM ([`TrafficImmFactory`](crate::TrafficImmFactory)). Two vehicles pass each other
/// 20 m apart, one eastwards at 10 m/s, one westwards at 8 m/s; every scan has a false
/// detection somewhere else, and the first vehicle is missed at one scan:
///
/// ```
/// use multi_target::{Detection, RadarModel, TrackStatus, Tracker, TrackerConfig, TrafficImmFactory};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let radar = RadarModel {
///     period_s: 0.1,
///     meas_sigma_m: 0.1,
///     p_detect: 0.9,
///     clutter_per_scan: 1.0,
/// };
/// let factory = TrafficImmFactory::new(radar.meas_sigma_m)?;
/// let mut tracker = Tracker::new(TrackerConfig::for_radar(&radar), factory)?;
/// for k in 0..30 {
///     let t_s = 0.1 * f64::from(k);
///     let wobble_m = 0.05 * (f64::from(k) * 2.3).sin();
///     let mut scan = vec![
///         Detection::new(100.0 - 8.0 * t_s, 20.0 - wobble_m),
///         Detection::new(40.0 * (f64::from(k) * 1.3).sin(), -60.0 + 30.0 * (f64::from(k) * 0.7).cos()),
///     ];
///     if k != 12 {
///         scan.push(Detection::new(10.0 * t_s, wobble_m));
///     }
///     tracker.step(t_s, &scan)?;
/// }
/// let mut confirmed: Vec<_> = tracker.confirmed().collect();
/// assert_eq!(confirmed.len(), 2, "{:?}", tracker.tracks());
/// confirmed.sort_by(|a, b| a.state.y_m.total_cmp(&b.state.y_m));
/// let (east, west) = (confirmed[0], confirmed[1]);
/// assert_eq!(east.status, TrackStatus::Confirmed);
/// assert!((east.state.x_m - 29.0).abs() < 0.5, "{east:?}");
/// assert!((east.state.v_mps - 10.0).abs() < 0.5, "{east:?}");
/// assert!((west.state.x_m - (100.0 - 8.0 * 2.9)).abs() < 0.5, "{west:?}");
/// assert!((west.state.v_mps - 8.0).abs() < 0.5, "{west:?}");
/// assert_ne!(east.id, west.id);
/// # Ok(())
/// # }
/// ```
pub struct Tracker<Fa: FilterFactory> {
    cfg: TrackerConfig,
    factory: Fa,
    tracks: Vec<Slot<Fa::Filter>>,
    seeds: Vec<Seeds>,
    next_id: u64,
    last_t_s: Option<f64>,
    reports: Vec<TrackReport>,
    stats: ScanStats,
    extent: Extent,
    noise: MeasNoiseEstimator,
    /// The track score's rules with the learnt P_D and clutter ([`Self::learn_rates`]).
    score: Option<ScoreRules>,
    /// The rules with the deletion rule of the learnt P_D ([`Self::learn_rates`]).
    rules: TrackRules,
    rates: Option<SensorRateEstimator>,
    /// The MHT's open clusters of the last scan ([`mht`]).
    families: Vec<mht::Family<Fa::Filter>>,
    /// The PMBM filter's belief, with [`Association::Pmbm`] (which then runs every scan).
    pmbm: Option<pmbm::Pmbm<Fa::Filter>>,
}

/// A copy with the same tracks, seeds and counters (for benchmarks and what-if runs).
impl<Fa> Clone for Tracker<Fa>
where
    Fa: FilterFactory + Clone,
    Fa::Filter: Clone,
{
    fn clone(&self) -> Self {
        Self {
            cfg: self.cfg,
            factory: self.factory.clone(),
            tracks: self.tracks.clone(),
            seeds: self.seeds.clone(),
            next_id: self.next_id,
            last_t_s: self.last_t_s,
            reports: self.reports.clone(),
            stats: self.stats,
            extent: self.extent.clone(),
            noise: self.noise.clone(),
            score: self.score,
            rules: self.rules,
            rates: self.rates.clone(),
            families: self.families.clone(),
            pmbm: self.pmbm.clone(),
        }
    }
}

impl<Fa: FilterFactory> Tracker<Fa> {
    /// A tracker with no track; `factory` makes the filter of every new track.
    pub fn new(cfg: TrackerConfig, factory: Fa) -> Result<Self, TrackerError> {
        cfg.validate()?;
        let pmbm =
            (cfg.association == Association::Pmbm).then(|| pmbm::Pmbm::new(factory.filters_fork()));
        Ok(Self {
            cfg,
            factory,
            tracks: Vec::new(),
            seeds: Vec::new(),
            next_id: 1,
            last_t_s: None,
            reports: Vec::new(),
            stats: ScanStats::default(),
            extent: Extent::new(3.0 * cfg.meas_sigma_m, cfg.extent_settle_scans),
            noise: MeasNoiseEstimator::new(cfg.meas_sigma_m),
            score: cfg.score,
            rules: cfg.rules,
            rates: cfg
                .score
                .filter(|_| cfg.learn_sensor_rates)
                .map(|sc| SensorRateEstimator::new(sc.p_detect, sc.clutter_per_scan)),
            families: Vec::new(),
            pmbm,
        })
    }

    /// The per-axis detection noise sigma the filters use now: the configured one, or the one
    /// learnt from the innovations ([`TrackerConfig::learn_meas_noise`]).
    pub fn meas_sigma_m(&self) -> f64 {
        self.noise.sigma_m()
    }

    /// The detection probability and clutter per scan the track score uses now: the configured
    /// ones, or the ones learnt from the scans ([`TrackerConfig::learn_sensor_rates`]); `None`
    /// without a track score.
    pub fn sensor_rates(&self) -> Option<(f64, f64)> {
        self.score.map(|sc| (sc.p_detect, sc.clutter_per_scan))
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Every track after the last scan (tentative and confirmed), in id order.
    pub fn tracks(&self) -> &[TrackReport] {
        &self.reports
    }

    /// The confirmed tracks after the last scan, in id order.
    pub fn confirmed(&self) -> impl Iterator<Item = &TrackReport> {
        self.reports
            .iter()
            .filter(|r| r.status == TrackStatus::Confirmed)
    }

    /// Ends every track (tentative or confirmed) whose state after the last scan `ended`
    /// says is to end, and reports the others; returns how many ended. For what only the caller
    /// knows: a fused tracker's tracks that left every radar's view ([`crate::track_polar_csv`]),
    /// which no radar can update or miss any more.
    pub fn end_tracks_where(&mut self, ended: impl Fn(&TrackState) -> bool) -> usize {
        if let Some(p) = self.pmbm.as_mut() {
            let n = p.end_tracks_where(&ended);
            p.report(&mut self.reports);
            return n;
        }
        let before = self.tracks.len();
        self.tracks.retain(|s| !ended(&s.state));
        let n = before - self.tracks.len();
        if n > 0 {
            self.report();
        }
        n
    }

    /// The counts of the last scan.
    pub fn stats(&self) -> &ScanStats {
        &self.stats
    }

    /// Tracks started so far (tentative ones included).
    pub fn tracks_started(&self) -> u64 {
        if let Some(p) = &self.pmbm {
            return p.tracks_started();
        }
        self.next_id - 1
    }

    /// Processes one scan at `t_s` (module docs) and returns every track.
    pub fn step(
        &mut self,
        t_s: f64,
        detections: &[Detection],
    ) -> Result<&[TrackReport], TrackerError> {
        self.step_with(t_s, detections, None)
    }

    /// Processes one polar radar's scan at `t_s` ([`Detection::polar`] detections of that
    /// radar) with the radar's detection probability and clutter density; tracks outside its
    /// view take no part. Scans of several radars, each through this, fuse into one set of
    /// tracks (in time order; radars of one instant in any order).
    pub fn step_sensor(
        &mut self,
        t_s: f64,
        detections: &[Detection],
        sensor: &SensorScan<'_>,
    ) -> Result<&[TrackReport], TrackerError> {
        self.step_with(t_s, detections, Some(sensor))
    }

    fn step_with(
        &mut self,
        t_s: f64,
        detections: &[Detection],
        sensor: Option<&SensorScan<'_>>,
    ) -> Result<&[TrackReport], TrackerError> {
        self.check_time(t_s)?;
        let dets: Vec<Detection> = detections
            .iter()
            .copied()
            .filter(Detection::is_finite)
            .collect();
        let mut stats = ScanStats {
            n_detections: dets.len(),
            n_non_finite_skipped: detections.len() - dets.len(),
            ..ScanStats::default()
        };
        self.extent.add_scan(dets.iter().map(|d| (d.x_m, d.y_m)));
        let (density, birth_density) = match sensor {
            Some(s) => (Some(s.clutter_density), Some(s.clutter_density_m2)),
            None => (self.clutter_density(), self.clutter_density()),
        };
        let stated_score = self.score;
        if let (Some(s), Some(sc)) = (sensor, self.score.as_mut()) {
            sc.p_detect = s.p_detect;
        }
        if self.pmbm.is_some() {
            self.step_pmbm(t_s, &dets, density, sensor, stated_score, &mut stats)?;
            self.stats = stats;
            return Ok(&self.reports);
        }

        self.predict_all(t_s);
        stats.n_mht_revised = self.revisit(t_s, &dets, density);
        let mut scan = ScanAssociation::new(self.tracks.len(), dets.len());
        if let Some(s) = sensor {
            for (seen, t) in scan.seen.iter_mut().zip(&self.tracks) {
                *seen = (s.in_view)(t.pred.x_m, t.pred.y_m);
            }
        }
        let confirmed_by = self.cfg.association;
        self.associate(
            TrackStatus::Confirmed,
            confirmed_by,
            &dets,
            density,
            &mut scan,
            &mut stats,
        );
        self.associate(
            TrackStatus::Tentative,
            Association::Gnn,
            &dets,
            density,
            &mut scan,
            &mut stats,
        );
        self.learn_noise(&dets, &scan.isolated);
        let families = mht::families(t_s, &scan.open_clusters, &self.tracks, &dets);
        stats.n_mht_open = families.len();
        self.update_all(t_s, &dets, density, &scan);
        self.families = families;
        self.score = stated_score;
        self.learn_rates(&scan.gated);
        let key = sensor.map_or(usize::MAX, |s| s.sensor);
        self.initiate(t_s, &dets, &scan.claimed, birth_density, key, &mut stats);
        self.confirm()?;
        stats.n_deleted = self.delete(t_s);
        self.report();
        self.stats = stats;
        Ok(&self.reports)
    }

    /// A scan of the PMBM filter ([`pmbm`]), with the sensor's rates and noise learnt from its
    /// evidence as the other associations learn them.
    fn step_pmbm(
        &mut self,
        t_s: f64,
        dets: &[Detection],
        density: Option<f64>,
        sensor: Option<&SensorScan<'_>>,
        stated_score: Option<ScoreRules>,
        stats: &mut ScanStats,
    ) -> Result<(), TrackerError> {
        let sc_now = self.score;
        self.score = stated_score;
        let (Some(pmbm), Some(sc), Some(rho)) = (self.pmbm.as_mut(), sc_now, density) else {
            return Ok(());
        };
        let area_m2 = self
            .cfg
            .fov
            .map_or_else(|| self.extent.area_m2(), |f| f.area_m2());
        let scan = pmbm::PmbmScan {
            t_s,
            dets,
            p_detect: sc.p_detect,
            clutter_density: rho,
            clutter_per_scan: sc.clutter_per_scan,
            area_m2: area_m2.max(1.0),
            gate: &self.cfg.gate,
            threads: self.cfg.threads,
            meas_sigma_m: self.noise.sigma_m(),
            point_accel_psd_m2ps3: self.cfg.tentative_accel_psd_m2ps3,
            max_speed_mps: self.cfg.max_speed_mps,
            init_margin_m: self.cfg.init_margin_m,
            in_view: sensor.map(|s| s.in_view),
            extent: self.cfg.exit_deletion.then_some(&self.extent),
        };
        let (ps, learn) = pmbm.step(&scan, &self.factory)?;
        stats.n_gated_pairs = ps.n_gated_pairs;
        stats.n_components = ps.n_clusters;
        stats.largest_component_rows = ps.largest_cluster_tracks;
        stats.n_assigned = ps.n_assigned;
        stats.n_deleted = ps.n_ended;
        stats.n_mht_decided_at_once = ps.n_capped;
        stats.n_mht_open = ps.n_hypotheses;
        stats.n_born = pmbm.report(&mut self.reports);
        if self.cfg.learn_meas_noise {
            let r_m2 = self.noise.sigma_m().powi(2);
            for (nu, s) in &learn.isolated {
                self.noise.add(*nu, *s, r_m2);
            }
            if self.noise.refresh() {
                pmbm.set_meas_sigma(self.noise.sigma_m());
            }
        }
        if let (Some(rates), Some(sc)) = (self.rates.as_mut(), self.score.as_mut()) {
            rates.add_scan(learn.hits, learn.misses, learn.ungated);
            sc.p_detect = rates.p_detect();
            sc.clutter_per_scan = rates.clutter_per_scan();
        }
        Ok(())
    }

    /// Refuses a non-finite scan time or one before the last.
    fn check_time(&mut self, t_s: f64) -> Result<(), TrackerError> {
        if !t_s.is_finite() {
            return Err(TrackerError::NonFiniteTime { t_s });
        }
        if let Some(prev_t_s) = self.last_t_s {
            if t_s < prev_t_s {
                return Err(TrackerError::TimeBackwards { t_s, prev_t_s });
            }
        }
        self.last_t_s = Some(t_s);
        Ok(())
    }

    /// The clutter density per m^2 the score and JPDA use: clutter per scan over the field of
    /// view ([`TrackerConfig::fov`]) or, without one, over the detections' extent.
    fn clutter_density(&self) -> Option<f64> {
        let area_m2 = self
            .cfg
            .fov
            .map_or_else(|| self.extent.area_m2(), |f| f.area_m2());
        self.score.map(|sc| sc.clutter_density(area_m2))
    }

    /// Step 1: every track's prediction at `t_s`, over `threads` threads.
    fn predict_all(&mut self, t_s: f64) {
        // (Through `&mut` chunks: filters need only be `Send`, not `Sync`.)
        parallel::for_each_mut(&mut self.tracks, self.cfg.threads, |_, s| {
            s.pred = s.filter.predict_for_update(t_s)
        });
    }

    /// Step 1b (MHT): the last scan's open clusters revisited with this scan's detections
    /// ([`mht`]); returns how many were revised.
    fn revisit(&mut self, t_s: f64, dets: &[Detection], density: Option<f64>) -> usize {
        let families = std::mem::take(&mut self.families);
        let (Some(score), Some(density)) = (self.score, density) else {
            return 0;
        };
        let hindsight = mht::Hindsight {
            t_s,
            dets,
            score: &score,
            density,
            gate: &self.cfg.gate,
            rules: self.rules,
            meas_sigma_m: self.noise.sigma_m(),
        };
        if families.is_empty() {
            return 0;
        }
        let by_id: std::collections::HashMap<u64, usize> = (self.tracks.iter().enumerate())
            .map(|(i, s)| (s.book.id, i))
            .collect();
        families
            .into_iter()
            .map(|f| hindsight.revisit(f, &by_id, &mut self.tracks))
            .filter(|&revised| revised)
            .count()
    }

    /// Steps 2-3: the tracks of `status` against the detections not claimed yet, by `how`.
    fn associate(
        &self,
        status: TrackStatus,
        how: Association,
        dets: &[Detection],
        density: Option<f64>,
        scan: &mut ScanAssociation,
        stats: &mut ScanStats,
    ) {
        let rows: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| self.tracks[i].book.status == status && scan.seen[i])
            .collect();
        let cols: Vec<u32> = (0..dets.len() as u32)
            .filter(|&j| !scan.claimed[j as usize])
            .collect();
        if rows.is_empty() || cols.is_empty() {
            return;
        }
        let row_preds: Vec<Prediction> = rows.iter().map(|&i| self.tracks[i].pred).collect();
        let col_dets: Vec<Detection> = cols.iter().map(|&j| dets[j as usize]).collect();
        let gate = &self.cfg.gate;
        let edges = gated_pairs(&row_preds, &col_dets, gate, self.cfg.threads);
        stats.n_gated_pairs += edges.len();
        for e in &edges {
            scan.gated[cols[e.col as usize] as usize] = true;
        }
        if status == TrackStatus::Confirmed && self.cfg.learn_meas_noise {
            scan.isolated = isolated_pairs(rows.len(), cols.len(), &edges)
                .map(|(r, c)| (rows[r], cols[c]))
                .collect();
        }
        let polar = col_dets.iter().any(|d| d.polar.is_some());
        let c = Candidates {
            miss_chi2: gate.chi2_for(if polar { 3 } else { 2 }),
            rows: &rows,
            cols: &cols,
            preds: &row_preds,
            dets: &col_dets,
            edges: &edges,
            gate,
        };
        match (how, self.score, density) {
            (Association::Mht, Some(sc), Some(rho)) => c.by_mht(&sc, rho, scan, stats),
            (Association::Jpda, Some(sc), Some(rho)) => {
                c.by_jpda(&sc, rho, self.cfg.jpda_max_nodes, scan, stats)
            }
            _ => c.by_gnn(scan, stats),
        }
    }

    /// Step 3b: the isolated pairs' innovations given to the noise estimate; when it has
    /// changed, every track's filter takes it (for the next scan).
    fn learn_noise(&mut self, dets: &[Detection], isolated: &[(usize, u32)]) {
        if !self.cfg.learn_meas_noise {
            return;
        }
        let r_m2 = self.noise.sigma_m().powi(2);
        for &(i, j) in isolated {
            let pred = &self.tracks[i].pred;
            if let Some(s) = pred.innovation_cov_m2 {
                let z = dets[j as usize];
                if z.polar.is_some() {
                    continue;
                }
                self.noise
                    .add([z.x_m - pred.x_m, z.y_m - pred.y_m], s, r_m2);
            }
        }
        if self.noise.refresh() {
            let sigma_m = self.noise.sigma_m();
            for s in &mut self.tracks {
                s.filter.set_meas_sigma(sigma_m);
            }
        }
    }

    /// Step 4b: the confirmed tracks' hits and confirmed misses, and the detections no track
    /// gated, given to the P_D and clutter estimate, whose values the track score takes for the
    /// next scan.
    fn learn_rates(&mut self, gated: &[bool]) {
        let Some(rates) = self.rates.as_mut() else {
            return;
        };
        let (mut hits, mut misses) = (0u64, 0u64);
        for s in &mut self.tracks {
            if s.book.status != TrackStatus::Confirmed {
                continue;
            }
            if s.hit {
                hits += 1;
                misses += u64::from(s.pending_misses);
                s.pending_misses = 0;
            } else {
                s.pending_misses += 1;
            }
        }
        rates.add_scan(hits, misses, gated.iter().filter(|&&g| !g).count());
        if let Some(sc) = self.score.as_mut() {
            sc.p_detect = rates.p_detect();
            sc.clutter_per_scan = rates.clutter_per_scan();
        }
        if let Some(radar) = self.cfg.radar {
            let learnt = RadarModel {
                p_detect: rates.p_detect(),
                ..radar
            };
            self.rules.delete_misses = learnt.delete_misses();
        }
    }

    /// Step 4: every track updated with its association (or coasted), its score and its
    /// hit-or-miss history recorded, over `threads` threads.
    fn update_all(
        &mut self,
        t_s: f64,
        dets: &[Detection],
        density: Option<f64>,
        assoc: &ScanAssociation,
    ) {
        let scan = ScanContext {
            t_s,
            dets,
            density,
            rules: self.rules,
            score: self.score,
            gate: self.cfg.gate,
        };
        parallel::for_each_mut(&mut self.tracks, self.cfg.threads, |i, s| {
            if assoc.seen[i] {
                s.apply(&assoc.outcome[i], &scan)
            } else {
                // Not this radar's to update: reported where it is predicted now.
                s.hit = false;
                if let Some(g) = s.pred.state {
                    s.state = TrackState {
                        x_m: g.x[0],
                        y_m: g.x[1],
                        v_mps: g.x[2].hypot(g.x[3]),
                        psi_rad: g.x[3].atan2(g.x[2]),
                    };
                }
            }
        });
    }

    /// Step 5: the detections no track claimed, paired with the previous scan's seeds of the
    /// same radar (`key`) into tentative tracks; the unpaired ones become its next seeds.
    fn initiate(
        &mut self,
        t_s: f64,
        dets: &[Detection],
        claimed: &[bool],
        density: Option<f64>,
        key: usize,
        stats: &mut ScanStats,
    ) {
        let left: Vec<Detection> = (0..dets.len())
            .filter(|&j| !claimed[j])
            .map(|j| dets[j])
            .collect();
        let mut paired = vec![false; left.len()];
        let (seeds, seeds_t_s) = match self.seeds.iter().position(|s| s.key == key) {
            Some(i) => {
                let s = self.seeds.swap_remove(i);
                (s.dets, s.t_s)
            }
            None => (Vec::new(), f64::NAN),
        };
        let dt = t_s - seeds_t_s;
        if !seeds.is_empty() && !left.is_empty() && dt > 0.0 {
            let radius_m = self.cfg.max_speed_mps * dt + self.cfg.init_margin_m;
            let birth_score = match (self.score, density) {
                (Some(sc), Some(rho)) => sc.birth_score(rho, radius_m),
                _ => 0.0,
            };
            let seed_gate = GateConfig {
                chi2: 1.0,
                distance_m: radius_m,
                max_radius_m: radius_m,
            };
            let seed_preds: Vec<Prediction> = seeds
                .iter()
                .map(|s| Prediction {
                    x_m: s.x_m,
                    y_m: s.y_m,
                    innovation_cov_m2: None,
                    state: None,
                })
                .collect();
            // The pairs by their positions only (a seed is no track to gate polar detections).
            let positions: Vec<Detection> =
                left.iter().map(|d| Detection::new(d.x_m, d.y_m)).collect();
            let edges: Vec<Edge> =
                gated_pairs(&seed_preds, &positions, &seed_gate, self.cfg.threads);
            let a = assign::solve(seeds.len(), left.len(), &edges, &vec![1.0; seeds.len()]);
            for (r, c) in a.row_to_col.iter().enumerate() {
                if let Some(c) = c {
                    paired[*c as usize] = true;
                    let init = TrackInit::two_point(seeds[r], seeds_t_s, left[*c as usize], t_s);
                    self.start_track(init, birth_score);
                    stats.n_born += 1;
                }
            }
        }
        let dets = left
            .iter()
            .zip(&paired)
            .filter(|(_, &p)| !p)
            .map(|(d, _)| *d)
            .collect();
        self.seeds.push(Seeds { key, t_s, dets });
    }

    /// A tentative track from a two-point start, on the tracker's constant-velocity filter.
    fn start_track(&mut self, init: TrackInit, birth_score: f64) {
        // A polar start's position is as uncertain as its converted covariance's widest axis.
        let r_m2 = init
            .second
            .position_var_max_m2(self.noise.sigma_m().powi(2))
            .max(init.first.position_var_max_m2(0.0));
        let cv = CvKalman::from_init(&init, self.cfg.tentative_accel_psd_m2ps3, r_m2);
        let state = cv.state();
        let filter = SlotFilter::Tentative(Box::new(Tentative {
            cv,
            init,
            since: Vec::new(),
        }));
        let book = TrackBook::new(self.next_id, &self.cfg.rules);
        self.next_id += 1;
        self.tracks.push(Slot {
            book,
            filter,
            state,
            hit: true,
            pred: Prediction {
                x_m: state.x_m,
                y_m: state.y_m,
                innovation_cov_m2: None,
                state: None,
            },
            score: birth_score,
            pending_misses: 0,
            last_hit_t_s: init.t_s,
        });
    }

    /// Step 6: every newly confirmed track handed over to the factory's filter, which is given
    /// the track's detections since its start.
    fn confirm(&mut self) -> Result<(), TrackerError> {
        for s in &mut self.tracks {
            if s.book.status != TrackStatus::Confirmed {
                continue;
            }
            let made = match &s.filter {
                SlotFilter::Tentative(tent) => {
                    let mut f = self.factory.create(&tent.init)?;
                    f.set_meas_sigma(self.noise.sigma_m());
                    let mut state = f.state();
                    for &(t, z) in &tent.since {
                        state = f.update(t, z);
                    }
                    Some((f, state))
                }
                SlotFilter::Confirmed(_) => None,
            };
            if let Some((f, state)) = made {
                s.state = state;
                s.filter = SlotFilter::Confirmed(Box::new(f));
            }
        }
        Ok(())
    }

    /// Step 7: the tracks the rules delete, those that left the view and those whose state is
    /// not finite; returns how many.
    fn delete(&mut self, t_s: f64) -> usize {
        let before = self.tracks.len();
        let max_coast_s = self.cfg.max_coast_s;
        let extent = &self.extent;
        let exit = self.cfg.exit_deletion;
        let (score, rules) = (self.score, self.rules);
        self.tracks.retain(|s| {
            let by_rules = match (score, s.book.status) {
                (Some(sc), TrackStatus::Tentative) => {
                    s.score <= sc.drop_threshold() || s.book.age_scans >= sc.max_tentative_scans
                }
                _ => s.book.should_delete(&rules),
            };
            let left_view = exit && !s.hit && s.book.age_scans > 2 && {
                let sd = |a: usize| {
                    s.pred
                        .innovation_cov_m2
                        .map_or(0.0, |c| c[a][a].max(0.0).sqrt())
                };
                extent.beyond_settled_side(s.pred.x_m, s.pred.y_m, [sd(0), sd(1)])
            };
            let coasted_out = max_coast_s.is_some_and(|m| t_s - s.last_hit_t_s > m);
            s.state.is_finite() && !by_rules && !left_view && !coasted_out
        });
        before - self.tracks.len()
    }

    /// The reports of every track after the scan.
    fn report(&mut self) {
        self.reports.clear();
        self.reports.extend(self.tracks.iter().map(|s| TrackReport {
            id: s.book.id,
            status: s.book.status,
            state: s.state,
            spread: s.filter.spread(),
            hit: s.hit,
            age_scans: s.book.age_scans,
            consecutive_misses: s.book.consecutive_misses,
            existence: None,
        }));
    }
}

/// `ln(N(z - z_pred; 0, S) / clutter density)`: how much likelier the detection is the
/// track's than clutter, given that the track's target was detected. With the detection
/// probability it makes the weight of the pair in JPDA and (negated) its cost in the MHT.
fn log_likelihood_ratio(pred: &Prediction, z: &Detection, density: f64, gate: &GateConfig) -> f64 {
    log_likelihood(pred, z, gate) - density.ln()
}

/// The probability that a track's target gives no detection in its gate, `1 - P_D P_G`
/// (at least 1e-6).
fn miss_probability(sc: &ScoreRules, gate: &GateConfig) -> f64 {
    let p_gate = 1.0 - (-0.5 * gate.chi2).exp();
    (1.0 - sc.p_detect * p_gate).max(1e-6)
}

/// `ln N(z - z_pred; 0, S)` per m^2 of a detection in the track's gate; a prediction without a
/// (positive definite) `S` takes the detection as uniform over its distance gate's disk.
fn log_likelihood(pred: &Prediction, z: &Detection, gate: &GateConfig) -> f64 {
    let (dx, dy) = (z.x_m - pred.x_m, z.y_m - pred.y_m);
    if let Some(s) = pred.innovation_cov_m2 {
        let (a, b, c) = (s[0][0], 0.5 * (s[0][1] + s[1][0]), s[1][1]);
        let det = a * c - b * b;
        if a > 0.0 && det > 0.0 && det.is_finite() {
            let d2 = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det;
            return -(2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln() - 0.5 * d2;
        }
    }
    -(std::f64::consts::PI * gate.distance_m * gate.distance_m).ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cv::CvKalman;

    const SIGMA: f64 = 0.5;

    fn radar(clutter_per_scan: f64) -> RadarModel {
        RadarModel {
            period_s: 0.1,
            meas_sigma_m: SIGMA,
            p_detect: 0.95,
            clutter_per_scan,
        }
    }

    fn tracker(cfg: TrackerConfig) -> Tracker<impl FilterFactory> {
        let r = SIGMA * SIGMA;
        Tracker::new(cfg, move |init: &TrackInit| {
            CvKalman::from_init(init, 4.0, r)
        })
        .unwrap()
    }

    /// xorshift64*, uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn gauss(&mut self) -> f64 {
            let (u, v) = (self.next().max(1e-300), self.next());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// One target at 15 m/s along y = 10 m (detected with P_D 0.95, sigma 0.5 m) in 20
    /// clutter per scan over 200 m x 20 m, 100 scans at 10 Hz; returns (confirmed tracks
    /// never within 5 m of the target, scans from the 5th on at which the target is tracked).
    fn clutter_run(cfg: TrackerConfig, seed: u64) -> (usize, usize) {
        let mut tr = tracker(cfg);
        let mut rng = Rng(seed);
        let mut near: std::collections::BTreeMap<u64, bool> = Default::default();
        let mut tracked = 0;
        for k in 0..100 {
            let t = f64::from(k) * 0.1;
            let truth = (10.0 + 15.0 * t, 10.0);
            let mut dets = Vec::new();
            if rng.next() < 0.95 {
                dets.push(Detection::new(
                    truth.0 + SIGMA * rng.gauss(),
                    truth.1 + SIGMA * rng.gauss(),
                ));
            }
            for _ in 0..20 {
                dets.push(Detection::new(200.0 * rng.next(), 20.0 * rng.next()));
            }
            tr.step(t, &dets).unwrap();
            let mut hit = false;
            for r in tr.confirmed() {
                let close = (r.state.x_m - truth.0).hypot(r.state.y_m - truth.1) < 5.0;
                *near.entry(r.id).or_default() |= close;
                hit |= close;
            }
            tracked += usize::from(hit && k >= 5);
        }
        (near.values().filter(|&&n| !n).count(), tracked)
    }

    #[test]
    fn the_track_score_keeps_clutter_tracks_unconfirmed_where_m_of_n_confirms_them() {
        let score_cfg = TrackerConfig::for_radar(&radar(20.0));
        let m_of_n_cfg = TrackerConfig {
            score: None,
            learn_sensor_rates: false,
            ..score_cfg
        };
        let (mut false_score, mut false_mn) = (0, 0);
        for seed in 1..=4 {
            let (f, tracked) = clutter_run(score_cfg, seed);
            false_score += f;
            assert!(
                tracked >= 85,
                "seed {seed}: target tracked at {tracked} of 95 scans"
            );
            false_mn += clutter_run(m_of_n_cfg, seed).0;
        }
        assert!(
            false_mn >= 4 && false_score * 4 <= false_mn,
            "false confirmed tracks: score {false_score}, M of N {false_mn}"
        );
    }

    #[test]
    fn a_wrongly_stated_p_detect_and_clutter_rate_are_learnt_from_the_scans() {
        // Six targets 15 m apart at 10 m/s, detected with P_D 0.8; 10 clutter per scan over
        // 400 m x 100 m; 600 scans at 10 Hz. Stated: P_D 0.4 and 20 clutter per scan.
        let (true_pd, true_clutter) = (0.8, 10.0);
        let stated = RadarModel {
            p_detect: 0.4,
            clutter_per_scan: 20.0,
            ..radar(20.0)
        };
        let mut tr = tracker(TrackerConfig::for_radar(&stated));
        let mut rng = Rng(11);
        for k in 0..600 {
            let t = f64::from(k) * 0.1;
            let mut dets = Vec::new();
            for lane in 0..6 {
                if rng.next() < true_pd {
                    dets.push(Detection::new(
                        10.0 + 0.5 * t + SIGMA * rng.gauss(),
                        10.0 + 15.0 * f64::from(lane) + SIGMA * rng.gauss(),
                    ));
                }
            }
            // Poisson(10) clutter as the count of 1000 Bernoulli(0.01) draws.
            let n_clutter = (0..1000).filter(|_| rng.next() < 0.01).count();
            for _ in 0..n_clutter {
                dets.push(Detection::new(400.0 * rng.next(), 100.0 * rng.next()));
            }
            tr.step(t, &dets).unwrap();
        }
        let (pd, clutter) = tr.sensor_rates().unwrap();
        assert!((pd - true_pd).abs() < 0.05, "P_D learnt {pd}");
        assert!(
            (clutter / true_clutter - 1.0).abs() < 0.15,
            "clutter learnt {clutter}"
        );
        assert_eq!(tr.confirmed().count(), 6);
        // The deletion rule follows the learnt P_D, not the stated one.
        let learnt = RadarModel {
            p_detect: pd,
            ..stated
        };
        assert_eq!(tr.rules.delete_misses, learnt.delete_misses());
        assert!(tr.rules.delete_misses < stated.delete_misses());
    }

    #[test]
    fn without_clutter_the_score_confirms_on_the_third_hit() {
        let mut tr = tracker(TrackerConfig::for_radar(&radar(0.0)));
        for k in 0..3 {
            let t = f64::from(k) * 0.1;
            tr.step(t, &[Detection::new(2.0 * f64::from(k), 0.0)])
                .unwrap();
            assert_eq!(tr.confirmed().count(), usize::from(k == 2), "scan {k}");
        }
    }

    /// A target at 20 m/s along y = 10 m from x = 20 m, detected (without noise) while
    /// x <= 100 m; the extent is 0..100 m x 0..20 m from two detections at the first scan.
    /// Returns the scans at which a confirmed track is reported beyond x = 100.5 m and the
    /// track ids seen.
    fn exit_run(cfg: TrackerConfig) -> (usize, std::collections::BTreeSet<u64>) {
        let mut tr = tracker(cfg);
        let (mut beyond, mut ids) = (0, std::collections::BTreeSet::new());
        for k in 0..60 {
            let t = f64::from(k) * 0.1;
            let x = 20.0 + 20.0 * t;
            let mut dets = Vec::new();
            if k == 0 {
                dets.extend([Detection::new(0.0, 0.0), Detection::new(100.0, 20.0)]);
            }
            if x <= 100.0 + 1e-9 {
                dets.push(Detection::new(x, 10.0));
            }
            tr.step(t, &dets).unwrap();
            for r in tr.confirmed() {
                ids.insert(r.id);
                beyond += usize::from(r.state.x_m > 100.5);
            }
        }
        (beyond, ids)
    }

    #[test]
    fn a_track_leaving_the_settled_extent_is_deleted_at_its_first_miss_outside() {
        let cfg = TrackerConfig::for_radar(&radar(0.0));
        let (beyond, ids) = exit_run(cfg);
        assert_eq!((beyond, ids.len()), (0, 1), "{ids:?}");
        let (beyond, _) = exit_run(TrackerConfig {
            exit_deletion: false,
            ..cfg
        });
        // K = 5 at 10 Hz and P_D 0.95: the half-second coasting floor (the run of misses alone
        // gives 4: 600 (0.05)^4 <= 0.01 < 600 (0.05)^3).
        let k = cfg.rules.delete_misses as usize;
        assert_eq!(k, 5, "the deletion rule at 10 Hz and P_D 0.95");
        assert_eq!(
            beyond,
            k - 1,
            "coasts K - 1 reported scans without exit deletion"
        );
    }

    #[test]
    fn a_target_exploring_beyond_the_extent_keeps_its_track_through_misses() {
        // No clutter: the extent is only where the target has been; it moves the x side
        // outwards every scan, so that side never settles and misses do not delete it.
        let mut tr = tracker(TrackerConfig::for_radar(&radar(0.0)));
        let mut ids = std::collections::BTreeSet::new();
        for k in 0..200 {
            let t = f64::from(k) * 0.1;
            let dets: Vec<Detection> = if k % 5 == 4 {
                Vec::new()
            } else {
                vec![Detection::new(3.0 * t, 5.0)]
            };
            tr.step(t, &dets).unwrap();
            ids.extend(tr.confirmed().map(|r| r.id));
            if k >= 3 {
                assert_eq!(tr.confirmed().count(), 1, "scan {k}");
            }
        }
        assert_eq!(ids.len(), 1, "{ids:?}");
    }

    #[test]
    fn bad_score_rules_are_refused() {
        let mut c = TrackerConfig::for_radar(&radar(1.0));
        c.score.as_mut().unwrap().false_confirm_prob = 0.0;
        assert!(matches!(
            c.validate(),
            Err(TrackerError::Config { field: "score", .. })
        ));
        c = TrackerConfig::for_radar(&radar(1.0));
        c.extent_settle_scans = 0;
        assert!(c.validate().is_err());
    }
}
