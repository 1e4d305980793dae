//! The Poisson multi-Bernoulli mixture filter ([`super::Association::Pmbm`]): the conjugate
//! prior of multi-target tracking with the standard point-target model (Williams, "Marginal
//! multi-Bernoulli filters: RFS derivation of MHT, JIPDA, and association-based MeMBer", IEEE
//! TAES 2015; García-Fernández, Williams, Granström and Svensson, "Poisson multi-Bernoulli
//! mixture filter: direct derivation and implementation", IEEE TAES 2018), track-oriented.
//!
//! The belief over the vehicles is the union of
//! * a **Poisson** intensity of the vehicles never detected: uniform over the watched area (the
//!   field of view, or the detections' extent), with `N_u` of them expected;
//! * **Bernoulli tracks**, one per detection that could have been a new vehicle's first. Each has
//!   single-target hypotheses (*locals*): an existence probability `r` and a state, one per
//!   history of detections it may have taken;
//! * **global hypotheses**: which local of every track holds together (no detection taken twice),
//!   each with a weight.
//!
//! Tracks that never share a gated detection are independent, so the global hypotheses are kept
//! per **cluster** of tracks: a scan's clusters are the connected components of the old clusters
//! and the detections their locals gate, merged (their hypotheses multiplied, the
//! [`MAX_HYPOTHESES`] best kept); a track whose local is the same in every hypothesis of its
//! cluster leaves it for a cluster of its own, so clusters stay as small as the ambiguity.
//!
//! One scan ([`Pmbm::step`]):
//! 1. **Predict**: every local to the scan time; `r` times the survival `exp(-dt /`
//!    [`INTERIOR_LIFE_S`]`)`, or [`EXIT_SURVIVAL`] when the local lies beyond a settled side of
//!    the detections' extent (it has left the view). The Poisson part: `N_u`
//!    survives alike and gains [`BIRTHS_PER_S`] `dt`.
//! 2. **Gate** every living local against the detections (chi-square on its own innovation
//!    covariance, as every association here).
//! 3. **Cluster** and, per global hypothesis, rank the **k best assignments** (Murty's
//!    algorithm, `kbest`) of its tracks' locals to the detections: a local with existence `r`
//!    taking detection `z` weighs `r P_D N(z; z_pred, S)`, a miss `1 - r P_D P_G`, and a
//!    detection no track takes is the first of a new vehicle or clutter, `e(z) + lambda`, with
//!    `e(z) = P_D N_u / A` the Poisson intensity's and `lambda` the clutter density. Each
//!    hypothesis of weight `w` gets `ceil(MAX_HYPOTHESES w)` assignments.
//! 4. **Update** the locals each new hypothesis needs (a local shared by several is forked,
//!    [`TrackFilter::fork`]): a miss leaves `r (1 - P_D P_G) / (1 - r P_D P_G)` and a coast, a
//!    detection `r = 1` and a filter update. A detection's new track is absent (`r = 0`) where
//!    another track took it and born where none did: `r = e / (e + lambda)`, at the detection's
//!    position with a velocity of zero and sigma [`BIRTH_SPEED_SIGMA_MPS`]; at a later
//!    detection far enough in time ([`START_SPEED_SIGMA_MPS`]) the factory's filter is made from
//!    the two-point start. `N_u` times `1 - P_D`.
//! 5. **Prune**: hypotheses below [`PRUNE_WEIGHT`] of their cluster's total, beyond the
//!    [`MAX_HYPOTHESES`] best, locals no hypothesis uses, tracks with every local's existence
//!    below [`MIN_EXISTENCE`]; then split the clusters (above).
//! 6. **Report** each cluster's best hypothesis: its tracks with `r >= `[`REPORT_EXISTENCE`]
//!    (where the expected GOSPA of reporting a track falls below that of leaving it out). A track
//!    gets its id the first time it is reported.
//!
//! Clusters of more than [`MAX_CLUSTER_TRACKS`] tracks rank one assignment per hypothesis (the
//! best, counted in the scan's statistics): the filter then degrades to a multi-Bernoulli
//! tracker with GNN-like decisions there, and never explodes.

use std::collections::HashMap;

use super::{log_likelihood, TrackReport};
use crate::assign::{Dsu, Edge};
use crate::cv::CvKalman;
use crate::filter::{
    Detection, FilterError, FilterFactory, Prediction, TrackFilter, TrackInit, TrackState,
};
use crate::gate::{gated_pairs, GateConfig};
use crate::kbest;
use crate::track::{Extent, TrackStatus};

/// Global hypotheses kept per cluster.
pub const MAX_HYPOTHESES: usize = 16;
/// A hypothesis whose weight is below this fraction of its cluster's total is dropped.
pub const PRUNE_WEIGHT: f64 = 1e-4;
/// A track whose every local's existence probability is below this is dropped.
pub const MIN_EXISTENCE: f64 = 1e-4;
/// A track is reported when its existence probability in the best hypothesis is at least this.
pub const REPORT_EXISTENCE: f64 = 0.5;
/// Per-axis velocity sigma of a vehicle seen once, m/s: zero mean, and 2 sigma = 30 m/s covers
/// every speed of urban traffic and most of a highway's along either axis.
pub const BIRTH_SPEED_SIGMA_MPS: f64 = 15.0;
/// Vehicles entering the watched area per second, expected (the Poisson birth): a busy road's
/// lane carries about half a vehicle per second, and a view has a few lanes entering it. What
/// matters is the ratio to the clutter, and only for the first two detections of a track.
pub const BIRTHS_PER_S: f64 = 1.0;
/// Mean time before a vehicle inside the view leaves the watched roads other than across the
/// view's edge (it parks, turns into a driveway), s: the survival `exp(-dt / INTERIOR_LIFE_S)`
/// per scan. Leaving across the edge is [`EXIT_SURVIVAL`]'s. A real car is missed at random
/// (P_D), not removed, so a miss must not make it likely to have vanished: with this survival
/// a car stays reported through 3 misses in a row at 10 Hz and P_D 0.9 (2 with 60 s).
pub const INTERIOR_LIFE_S: f64 = 600.0;
/// Survival of a local predicted beyond a settled side of the detections' extent.
pub const EXIT_SURVIVAL: f64 = 0.05;
/// Two locals of a track whose states differ by less than this many sigmas are one
/// ([`Local::same_as`]).
pub const MERGE_SIGMAS: f64 = 0.1;
/// ... and whose existence probabilities differ by less than this.
pub const MERGE_EXISTENCE: f64 = 1e-3;
/// A one-point track's second detection starts the factory's filter from the two points when
/// their velocity is known to this sigma, m/s (two-thirds of the birth's
/// [`BIRTH_SPEED_SIGMA_MPS`]): 7 m/s at 10 Hz and 0.5 m; two radars' detections of one car a
/// few milliseconds apart would imply any speed, and update the one-point filter instead.
pub const START_SPEED_SIGMA_MPS: f64 = 10.0;
/// A track's innovations sample the detection noise from this age on (scans since its first
/// detection): after the two-point start's transient, as the other associations sample
/// confirmed tracks only.
pub const NOISE_SAMPLE_MIN_AGE_SCANS: u32 = 5;
/// Clusters with more tracks than this rank one assignment per hypothesis (module docs).
pub const MAX_CLUSTER_TRACKS: usize = 16;

/// What one scan's update needs of the tracker.
pub(super) struct PmbmScan<'a> {
    pub t_s: f64,
    pub dets: &'a [Detection],
    pub p_detect: f64,
    /// Clutter density per m^2 (position detections) or per unit of the polar measurement
    /// space (m x rad x m/s).
    pub clutter_density: f64,
    /// Clutter per scan (the first scan's count of undetected vehicles).
    pub clutter_per_scan: f64,
    /// The watched area, m^2 (the Poisson intensity's support).
    pub area_m2: f64,
    pub gate: &'a GateConfig,
    pub threads: usize,
    /// The detection noise sigma the filters take.
    pub meas_sigma_m: f64,
    /// The fastest vehicle: a one-point track takes no detection that would imply a faster one
    /// (plus `init_margin_m` for the noise).
    pub max_speed_mps: f64,
    pub init_margin_m: f64,
    /// The acceleration density of a one-point track's constant-velocity filter.
    pub point_accel_psd_m2ps3: f64,
    /// Whether a point lies in the scanning radar's view (`None`: everywhere).
    pub in_view: Option<&'a (dyn Fn(f64, f64) -> bool + Sync)>,
    /// The detections' extent, for the exit survival (`None`: no exit rule).
    pub extent: Option<&'a Extent>,
}

/// What a scan tells the tracker's estimators of the sensor (the best hypotheses' reported
/// tracks).
#[derive(Debug, Default)]
pub(super) struct PmbmLearn {
    /// Reported tracks hit at this scan.
    pub hits: u64,
    /// Misses of reported tracks that this scan's hits showed to be misses.
    pub misses: u64,
    /// Detections gated by no local likely to exist.
    pub ungated: usize,
    /// Innovations and innovation covariances of reported tracks and detections that gated only
    /// each other (the detection noise's samples).
    pub isolated: Vec<([f64; 2], [[f64; 2]; 2])>,
}

/// The counts of a scan.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct PmbmStats {
    pub n_gated_pairs: usize,
    pub n_clusters: usize,
    pub largest_cluster_tracks: usize,
    pub n_capped: usize,
    pub n_ended: usize,
    pub n_assigned: usize,
    pub n_hypotheses: usize,
}

/// A local's filter.
#[derive(Clone)]
enum Stage<F> {
    /// The detection that made the track was another's or clutter: no vehicle.
    Absent,
    /// Seen once: a constant-velocity filter from the point.
    Point {
        cv: Box<CvKalman>,
        first: Detection,
        first_t_s: f64,
    },
    /// Seen twice or more: the factory's filter.
    Full(Box<F>),
}

/// What is known of a local besides its filter.
#[derive(Debug, Clone, Copy)]
struct Book {
    r: f64,
    pred: Prediction,
    state: TrackState,
    hit: bool,
    age_scans: u32,
    misses: u32,
    /// Misses since the last hit, counted as the radar's misses when a hit follows.
    pending_misses: u32,
    /// The misses this scan's hit showed to be misses (the sensor-rate estimate's).
    misses_shown: u32,
    /// In the scanning radar's view at this scan.
    seen: bool,
}

/// One single-target hypothesis of a track.
#[derive(Clone)]
struct Local<F> {
    book: Book,
    stage: Stage<F>,
    /// This scan's gated detections and their log-likelihoods.
    gated: Vec<(u32, f64)>,
}

/// What a hypothesis does with a local at a scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Outcome {
    /// Not in view, or absent: unchanged.
    Keep,
    Miss,
    /// Takes the detection (the scan's index).
    Take(u32),
}

/// A track: its reported id (from its first report on) and its locals.
#[derive(Clone)]
struct Bern<F> {
    id: Option<u64>,
    locals: Vec<Local<F>>,
}

/// A global hypothesis of a cluster: its log-weight and the local of each of its tracks.
#[derive(Debug, Clone, PartialEq)]
struct Global {
    log_w: f64,
    pick: Vec<u32>,
}

/// Tracks with their global hypotheses.
#[derive(Clone)]
struct Cluster<F> {
    berns: Vec<Bern<F>>,
    hyps: Vec<Global>,
}

/// The filter's belief (module docs).
#[derive(Clone)]
pub(super) struct Pmbm<F> {
    clusters: Vec<Cluster<F>>,
    /// Expected number of vehicles never detected (the Poisson part), `None` before the first
    /// scan.
    undetected: Option<f64>,
    last_t_s: Option<f64>,
    next_id: u64,
    /// Global hypotheses kept per cluster: [`MAX_HYPOTHESES`], or 1 for filters that cannot
    /// fork (every local then has one outcome and is never copied).
    max_hypotheses: usize,
    /// The last report, and its time.
    last_reports: Vec<TrackReport>,
    last_report_t_s: f64,
    /// Tracks reported recently and not since, whose id a new track may take ([`Pmbm::report`]).
    recent: Vec<Recent>,
}

/// A track reported at `t_s` and not since.
#[derive(Debug, Clone, Copy)]
struct Recent {
    id: u64,
    t_s: f64,
    state: TrackState,
    /// Its position's larger variance, m^2.
    var_m2: f64,
}

/// The ids of `reports`.
fn reported_ids(reports: &[TrackReport]) -> std::collections::HashSet<u64> {
    reports.iter().map(|r| r.id).collect()
}

/// The larger of a report's position variances (the detection noise's order when it has none).
fn position_var(r: &TrackReport) -> f64 {
    r.spread.map_or(1.0, |s| s.var_x_m2.max(s.var_y_m2))
}

/// The id of the track of `recent` nearest to where `report` is, within its gate
/// ([`Pmbm::report`]), taken out of `recent`.
fn take_nearest(recent: &mut Vec<Recent>, report: &TrackReport, t_s: f64) -> Option<u64> {
    let var_new = position_var(report);
    let (x, y) = (report.state.x_m, report.state.y_m);
    let best = recent
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let dt = t_s - r.t_s;
            let (c, s) = (r.state.psi_rad.cos(), r.state.psi_rad.sin());
            let px = r.state.x_m + r.state.v_mps * c * dt;
            let py = r.state.y_m + r.state.v_mps * s * dt;
            let d = (x - px).hypot(y - py);
            let gate = 3.0 * (r.var_m2 + var_new).sqrt() + 1.5 * dt * dt;
            (d <= gate).then_some((d, i))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    Some(recent.swap_remove(best.1).id)
}

/// `ln sum exp(v)` (`-inf` for none).
fn log_sum_exp(v: impl Iterator<Item = f64> + Clone) -> f64 {
    let m = v.clone().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + v.map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// The hypotheses `hyps` restricted to the tracks `cols`, in their order: equal restrictions
/// merged into one, their weights summed.
fn projected(hyps: &[Global], cols: &[usize]) -> Vec<Global> {
    let mut seen: HashMap<Vec<u32>, usize> = HashMap::new();
    let mut out: Vec<Global> = Vec::with_capacity(hyps.len());
    for h in hyps {
        let pick: Vec<u32> = cols.iter().map(|&i| h.pick[i]).collect();
        match seen.get(&pick) {
            Some(&k) => {
                let w = &mut out[k].log_w;
                *w = log_sum_exp([*w, h.log_w].into_iter());
            }
            None => {
                seen.insert(pick.clone(), out.len());
                out.push(Global {
                    log_w: h.log_w,
                    pick,
                });
            }
        }
    }
    out
}

/// `ln` of the density of detection `z` under prediction `pred`: in the polar measurement space
/// for a polar detection of a filter with a state, else of its position.
fn pair_log_likelihood(pred: &Prediction, z: &Detection, gate: &GateConfig) -> f64 {
    if let (Some(o), Some(g)) = (&z.polar, &pred.state) {
        if let Some(ll) = crate::linear::polar_innovation(g, o)
            .and_then(|(nu, s)| crate::linear::log_normal(&nu, &s))
        {
            return ll;
        }
    }
    log_likelihood(pred, z, gate)
}

impl<F: TrackFilter> Local<F> {
    fn absent() -> Self {
        Self {
            book: Book {
                r: 0.0,
                pred: Prediction {
                    x_m: f64::NAN,
                    y_m: f64::NAN,
                    innovation_cov_m2: None,
                    state: None,
                },
                state: TrackState::default(),
                hit: false,
                age_scans: 0,
                misses: 0,
                pending_misses: 0,
                misses_shown: 0,
                seen: false,
            },
            stage: Stage::Absent,
            gated: Vec::new(),
        }
    }

    /// A vehicle seen once, at `z` (module docs, step 4).
    fn born(z: &Detection, r: f64, scan: &PmbmScan<'_>) -> Self {
        let cv = CvKalman::from_point(
            z,
            scan.t_s,
            scan.point_accel_psd_m2ps3,
            scan.meas_sigma_m * scan.meas_sigma_m,
            BIRTH_SPEED_SIGMA_MPS,
        );
        let mut local = Self::absent();
        local.book.r = r;
        local.book.state = cv.state();
        local.book.pred = cv.predict(scan.t_s);
        local.book.hit = true;
        local.book.age_scans = 1;
        local.book.seen = true;
        local.stage = Stage::Point {
            cv: Box::new(cv),
            first: *z,
            first_t_s: scan.t_s,
        };
        local
    }

    fn alive(&self) -> bool {
        self.book.r > 0.0 && !matches!(self.stage, Stage::Absent)
    }

    fn fork(&self) -> Result<Self, FilterError> {
        let stage = match &self.stage {
            Stage::Full(f) => Stage::Full(Box::new(f.fork().ok_or_else(|| {
                FilterError("the pmbm association needs a track filter that forks".into())
            })?)),
            Stage::Point {
                cv,
                first,
                first_t_s,
            } => Stage::Point {
                cv: cv.clone(),
                first: *first,
                first_t_s: *first_t_s,
            },
            Stage::Absent => Stage::Absent,
        };
        Ok(Self {
            book: self.book,
            stage,
            gated: self.gated.clone(),
        })
    }

    /// Step 1 for one local: its prediction, whether the radar sees it, its survival.
    fn predict(&mut self, scan: &PmbmScan<'_>, survival: f64) {
        self.gated.clear();
        let pred = match &mut self.stage {
            Stage::Absent => return,
            Stage::Point { cv, .. } => cv.predict(scan.t_s),
            Stage::Full(f) => f.predict_for_update(scan.t_s),
        };
        let sd = |a: usize| {
            pred.innovation_cov_m2
                .map_or(0.0, |c| c[a][a].max(0.0).sqrt())
        };
        self.book.seen = scan.in_view.is_none_or(|v| v(pred.x_m, pred.y_m));
        // Only a radar that looks there can tell that the vehicle has left.
        let exit = self.book.seen
            && scan
                .extent
                .is_some_and(|e| e.beyond_settled_side(pred.x_m, pred.y_m, [sd(0), sd(1)]));
        self.book.r *= if exit {
            survival * EXIT_SURVIVAL
        } else {
            survival
        };
        self.book.pred = pred;
    }

    /// Step 4 for one local: `outcome` applied (`pdg` = P_D P_G).
    fn apply<Fa: FilterFactory<Filter = F>>(
        &mut self,
        outcome: Outcome,
        scan: &PmbmScan<'_>,
        pdg: f64,
        factory: &Fa,
    ) -> Result<(), FilterError> {
        let alive = self.alive();
        let b = &mut self.book;
        b.misses_shown = 0;
        match outcome {
            Outcome::Keep => {
                b.hit = false;
                if let Some(g) = b.pred.state.filter(|_| alive) {
                    b.state = TrackState {
                        x_m: g.x[0],
                        y_m: g.x[1],
                        v_mps: g.x[2].hypot(g.x[3]),
                        psi_rad: g.x[3].atan2(g.x[2]),
                    };
                }
            }
            Outcome::Miss => {
                b.r = b.r * (1.0 - pdg) / (1.0 - b.r * pdg);
                b.hit = false;
                b.misses += 1;
                b.pending_misses += 1;
                b.age_scans += 1;
                b.state = match &mut self.stage {
                    Stage::Absent => b.state,
                    Stage::Point { cv, .. } => cv.update(scan.t_s, None),
                    Stage::Full(f) => f.update(scan.t_s, None),
                };
            }
            Outcome::Take(j) => {
                let z = scan.dets[j as usize];
                b.r = 1.0;
                b.hit = true;
                b.misses = 0;
                b.misses_shown = b.pending_misses;
                b.pending_misses = 0;
                b.age_scans += 1;
                let made = match &mut self.stage {
                    Stage::Absent => None,
                    Stage::Point {
                        cv,
                        first,
                        first_t_s,
                    } => {
                        let r_m2 = scan.meas_sigma_m * scan.meas_sigma_m;
                        let var_m2 = first.position_var_max_m2(r_m2) + z.position_var_max_m2(r_m2);
                        let dt = scan.t_s - *first_t_s;
                        if dt > 0.0 && var_m2.sqrt() <= START_SPEED_SIGMA_MPS * dt {
                            let init = TrackInit::two_point(*first, *first_t_s, z, scan.t_s);
                            let mut f = factory.create(&init)?;
                            f.set_meas_sigma(scan.meas_sigma_m);
                            b.state = f.state();
                            Some(f)
                        } else {
                            b.state = cv.update(scan.t_s, Some(z));
                            None
                        }
                    }
                    Stage::Full(f) => {
                        b.state = f.update(scan.t_s, Some(z));
                        None
                    }
                };
                if let Some(f) = made {
                    self.stage = Stage::Full(Box::new(f));
                }
            }
        }
        Ok(())
    }

    /// Whether two locals of one track are the same for every purpose to come: both absent, or
    /// of one stage with existence within [`MERGE_EXISTENCE`] and states within
    /// [`MERGE_SIGMAS`] of their sigmas (histories that differ in a detection long ago, whose
    /// effect has faded).
    fn same_as(&self, other: &Self) -> bool {
        match (&self.stage, &other.stage) {
            (Stage::Absent, Stage::Absent) => return true,
            (Stage::Point { .. }, Stage::Point { .. }) | (Stage::Full(_), Stage::Full(_)) => {}
            _ => return false,
        }
        if (self.book.r - other.book.r).abs() > MERGE_EXISTENCE {
            return false;
        }
        let (Some(a), Some(b)) = (self.spread(), other.spread()) else {
            return false;
        };
        let (s, o) = (&self.book.state, &other.book.state);
        let var_pos = a.var_x_m2.max(a.var_y_m2).min(b.var_x_m2.max(b.var_y_m2));
        let dpos2 = (s.x_m - o.x_m).powi(2) + (s.y_m - o.y_m).powi(2);
        let vel = |t: &TrackState| (t.v_mps * t.psi_rad.cos(), t.v_mps * t.psi_rad.sin());
        let ((ax, ay), (bx, by)) = (vel(s), vel(o));
        let dv2 = (ax - bx).powi(2) + (ay - by).powi(2);
        let var_v = a.v_sigma_mps.min(b.v_sigma_mps).powi(2);
        let k2 = MERGE_SIGMAS * MERGE_SIGMAS;
        dpos2 <= k2 * var_pos && dv2 <= k2 * var_v
    }

    fn spread(&self) -> Option<crate::filter::StateSpread> {
        match &self.stage {
            Stage::Absent => None,
            Stage::Point { cv, .. } => cv.spread(),
            Stage::Full(f) => f.spread(),
        }
    }

    fn set_meas_sigma(&mut self, sigma_m: f64) {
        match &mut self.stage {
            Stage::Absent => {}
            Stage::Point { cv, .. } => cv.set_meas_sigma(sigma_m),
            Stage::Full(f) => f.set_meas_sigma(sigma_m),
        }
    }
}

/// The hypotheses of a cluster's scan before its locals are made: per new hypothesis its
/// log-weight, each old track's outcome, and which of the group's detections it took.
struct Ranking {
    from: Vec<usize>,
    log_w: Vec<f64>,
    outcomes: Vec<Vec<Outcome>>,
    taken: Vec<Vec<bool>>,
    /// Which of the new tracks (the old ones, then one per detection) depend on each other:
    /// they competed for a detection in some hypothesis, or were uncertain together before.
    links: Dsu,
}

/// What a group's update needs beside the cluster.
struct GroupScan<'a, 'b> {
    scan: &'a PmbmScan<'b>,
    /// The group's detections (the scan's indices, sorted).
    dets: &'a [u32],
    /// Per detection of the scan: the Poisson birth's intensity `e(z)`.
    birth_e: &'a [f64],
    pdg: f64,
    max_hypotheses: usize,
}

impl GroupScan<'_, '_> {
    /// `ln(e(z) + lambda)` of the scan's detection `j`.
    fn birth_log(&self, j: u32) -> f64 {
        (self.birth_e[j as usize] + self.scan.clutter_density).ln()
    }

    /// Steps 3-4 for the groups most scans are made of, without ranking (the same result as
    /// ranking them): a detection no local gated (a new track); one hypothesis and no detection
    /// (every track missed or out of view); one hypothesis of one track with one local that
    /// gated the group's one detection, where the other hypothesis (a miss, and the detection a
    /// new track or clutter) would be pruned. `None` for any other group (`parts` untouched).
    fn simple<F: TrackFilter, Fa: FilterFactory<Filter = F>>(
        &self,
        parts: &mut Vec<Cluster<F>>,
        factory: &Fa,
    ) -> Option<Result<Cluster<F>, FilterError>> {
        match (parts.len(), self.dets) {
            (0, &[j]) => {
                let e = self.birth_e[j as usize];
                let r = e / (e + self.scan.clutter_density);
                let z = self.scan.dets[j as usize];
                Some(Ok(Cluster {
                    berns: vec![Bern {
                        id: None,
                        locals: vec![Local::born(&z, r, self.scan)],
                    }],
                    hyps: vec![Global {
                        log_w: 0.0,
                        pick: vec![0],
                    }],
                }))
            }
            (1, &[]) if parts[0].hyps.len() == 1 => {
                let mut c = parts.pop()?;
                let pick = c.hyps[0].pick.clone();
                for (b, &l) in c.berns.iter_mut().zip(&pick) {
                    let loc = &mut b.locals[l as usize];
                    let outcome = if loc.alive() && loc.book.seen {
                        Outcome::Miss
                    } else {
                        Outcome::Keep
                    };
                    if let Err(e) = loc.apply(outcome, self.scan, self.pdg, factory) {
                        return Some(Err(e));
                    }
                }
                Some(Ok(c))
            }
            (1, &[j]) if parts[0].hyps.len() == 1 && parts[0].berns.len() == 1 => {
                let c = &parts[0];
                let loc = &c.berns[0].locals[c.hyps[0].pick[0] as usize];
                let &(_, ll) = loc.gated.iter().find(|g| g.0 == j)?;
                let r = loc.book.r;
                let log_take = (r * self.scan.p_detect).ln() + ll;
                let log_alt = (1.0 - r * self.pdg).max(1e-300).ln() + self.birth_log(j);
                let alt_share = 1.0 / (1.0 + (log_take - log_alt).exp());
                if !(alt_share < PRUNE_WEIGHT && loc.book.seen) {
                    return None;
                }
                let mut c = parts.pop()?;
                let l = c.hyps[0].pick[0] as usize;
                Some(
                    c.berns[0].locals[l]
                        .apply(Outcome::Take(j), self.scan, self.pdg, factory)
                        .map(|()| c),
                )
            }
            _ => None,
        }
    }

    /// Step 3 for one cluster: the k best assignments of each of its hypotheses.
    fn rank<F: TrackFilter>(
        &self,
        cluster: &Cluster<F>,
        correlated: &[Vec<u32>],
        stats: &mut PmbmStats,
    ) -> Ranking {
        let (n_rows, n_cols) = (cluster.berns.len(), self.dets.len());
        let total = log_sum_exp(cluster.hyps.iter().map(|h| h.log_w));
        let mut out = Ranking {
            from: Vec::new(),
            log_w: Vec::new(),
            outcomes: Vec::new(),
            taken: Vec::new(),
            links: Dsu::new(n_rows + n_cols),
        };
        for group in correlated {
            for w in group.windows(2) {
                out.links.union(w[0], w[1]);
            }
        }
        let (mut edges, mut miss) = (Vec::new(), Vec::new());
        for (hi, h) in cluster.hyps.iter().enumerate() {
            edges.clear();
            miss.clear();
            let mut live = vec![false; n_rows];
            for (i, b) in cluster.berns.iter().enumerate() {
                let loc = &b.locals[h.pick[i] as usize];
                if !loc.alive() || !loc.book.seen {
                    miss.push(0.0);
                    continue;
                }
                live[i] = true;
                let r = loc.book.r;
                miss.push(-(1.0 - r * self.pdg).max(1e-300).ln());
                for &(j, ll) in &loc.gated {
                    if let Ok(c) = self.dets.binary_search(&j) {
                        edges.push(Edge {
                            row: i as u32,
                            col: c as u32,
                            cost: -(r.ln() + self.scan.p_detect.ln() + ll) + self.birth_log(j),
                        });
                    }
                }
            }
            let share = (h.log_w - total).exp();
            let max = self.max_hypotheses;
            let k = ((max as f64 * share).ceil() as usize).clamp(1, max);
            let max_rows = MAX_CLUSTER_TRACKS;
            let (ranked, comps, capped) =
                kbest::k_best_by_component(n_rows, n_cols, &edges, &miss, k, max_rows);
            stats.n_capped += capped;
            for comp in &comps {
                let first = comp.rows[0];
                for &r in &comp.rows[1..] {
                    out.links.union(first, r);
                }
                for &c in &comp.cols {
                    out.links.union(first, (n_rows + c as usize) as u32);
                }
            }
            for a in ranked {
                let mut taken = vec![false; n_cols];
                let outcomes = (0..n_rows)
                    .map(|i| match (live[i], a.row_to_col[i]) {
                        (false, _) => Outcome::Keep,
                        (true, None) => Outcome::Miss,
                        (true, Some(c)) => {
                            taken[c as usize] = true;
                            Outcome::Take(self.dets[c as usize])
                        }
                    })
                    .collect();
                out.from.push(hi);
                out.log_w.push(h.log_w - a.cost);
                out.outcomes.push(outcomes);
                out.taken.push(taken);
            }
        }
        out
    }

    /// Step 4 for one cluster: the locals its new hypotheses need, and the hypotheses; the
    /// group's detections' new tracks appended.
    fn update<F: TrackFilter, Fa: FilterFactory<Filter = F>>(
        &self,
        mut cluster: Cluster<F>,
        ranking: Ranking,
        factory: &Fa,
    ) -> Result<(Cluster<F>, Dsu), FilterError> {
        let n_old = cluster.berns.len();
        let n_hyps = ranking.log_w.len();
        let mut picks: Vec<Vec<u32>> = vec![Vec::with_capacity(n_old + self.dets.len()); n_hyps];
        let mut berns = Vec::with_capacity(n_old + self.dets.len());
        for (i, old) in cluster.berns.iter_mut().enumerate() {
            // The distinct (old local, outcome) pairs, in order, and each hypothesis's.
            let mut need: Vec<(u32, Outcome)> = Vec::new();
            let mut index: HashMap<(u32, Outcome), u32> = HashMap::new();
            for (h, pick) in picks.iter_mut().enumerate() {
                let key = (
                    cluster.hyps[ranking.from[h]].pick[i],
                    ranking.outcomes[h][i],
                );
                let next = need.len() as u32;
                let at = *index.entry(key).or_insert_with(|| {
                    need.push(key);
                    next
                });
                pick.push(at);
            }
            let mut uses = vec![0u32; old.locals.len()];
            for &(l, _) in &need {
                uses[l as usize] += 1;
            }
            let mut locals = Vec::with_capacity(need.len());
            for (l, outcome) in need {
                uses[l as usize] -= 1;
                let mut local = if uses[l as usize] == 0 {
                    std::mem::replace(&mut old.locals[l as usize], Local::absent())
                } else {
                    old.locals[l as usize].fork()?
                };
                local.apply(outcome, self.scan, self.pdg, factory)?;
                locals.push(local);
            }
            berns.push(Bern { id: old.id, locals });
        }
        for (c, &j) in self.dets.iter().enumerate() {
            let e = self.birth_e[j as usize];
            let r = e / (e + self.scan.clutter_density);
            let z = self.scan.dets[j as usize];
            berns.push(Bern {
                id: None,
                locals: vec![Local::absent(), Local::born(&z, r, self.scan)],
            });
            for (h, pick) in picks.iter_mut().enumerate() {
                pick.push(u32::from(!ranking.taken[h][c]));
            }
        }
        let hyps = ranking
            .log_w
            .into_iter()
            .zip(picks)
            .map(|(log_w, pick)| Global { log_w, pick })
            .collect();
        Ok((Cluster { berns, hyps }, ranking.links))
    }
}

impl<F> Cluster<F> {
    /// The clusters of `parts` as one: their tracks side by side, their hypotheses multiplied,
    /// the [`MAX_HYPOTHESES`] best kept.
    /// Also returns, per part, its tracks whose local differs between its hypotheses (they
    /// depend on each other), in the merged cluster's indices.
    fn merged(parts: Vec<Cluster<F>>, max_hypotheses: usize) -> (Cluster<F>, Vec<Vec<u32>>) {
        let mut correlated = Vec::new();
        let mut offset = 0u32;
        for p in &parts {
            let varies = (0..p.berns.len())
                .filter(|&i| p.hyps.iter().any(|h| h.pick[i] != p.hyps[0].pick[i]))
                .map(|i| offset + i as u32)
                .collect::<Vec<u32>>();
            if varies.len() > 1 {
                correlated.push(varies);
            }
            offset += p.berns.len() as u32;
        }
        let mut it = parts.into_iter();
        let Some(mut acc) = it.next() else {
            let empty = Cluster {
                berns: Vec::new(),
                hyps: vec![Global {
                    log_w: 0.0,
                    pick: Vec::new(),
                }],
            };
            return (empty, correlated);
        };
        for next in it {
            let mut hyps: Vec<Global> = Vec::with_capacity(acc.hyps.len() * next.hyps.len());
            for a in &acc.hyps {
                for b in &next.hyps {
                    let mut pick = a.pick.clone();
                    pick.extend_from_slice(&b.pick);
                    hyps.push(Global {
                        log_w: a.log_w + b.log_w,
                        pick,
                    });
                }
            }
            hyps.sort_by(|x, y| y.log_w.total_cmp(&x.log_w));
            hyps.truncate(max_hypotheses);
            acc.berns.extend(next.berns);
            acc.hyps = hyps;
        }
        (acc, correlated)
    }
}

impl<F: TrackFilter> Cluster<F> {
    /// Step 5: the hypotheses normalised and pruned; unused locals and dead tracks dropped
    /// (returns the reported ids that ended, and the kept tracks' indices before); equal
    /// hypotheses merged.
    fn prune(&mut self, max_hypotheses: usize) -> (usize, Vec<usize>) {
        let total = log_sum_exp(self.hyps.iter().map(|h| h.log_w));
        for h in &mut self.hyps {
            h.log_w -= total;
        }
        self.hyps.sort_by(|a, b| b.log_w.total_cmp(&a.log_w));
        let floor = PRUNE_WEIGHT.ln();
        let keep = self
            .hyps
            .iter()
            .take(max_hypotheses)
            .take_while(|h| h.log_w >= floor)
            .count()
            .max(1);
        self.hyps.truncate(keep);
        let mut ended = 0;
        let mut kept_cols = Vec::with_capacity(self.berns.len());
        let berns = std::mem::take(&mut self.berns);
        let mut new_berns = Vec::with_capacity(berns.len());
        for (i, mut b) in berns.into_iter().enumerate() {
            // The locals the hypotheses use, heaviest first, each one the same as an earlier
            // one merged into it.
            let mut map = vec![u32::MAX; b.locals.len()];
            let mut used: Vec<usize> = Vec::new();
            for h in &self.hyps {
                let l = h.pick[i] as usize;
                if map[l] == u32::MAX {
                    map[l] = match used.iter().position(|&u| b.locals[u].same_as(&b.locals[l])) {
                        Some(k) => k as u32,
                        None => {
                            used.push(l);
                            (used.len() - 1) as u32
                        }
                    };
                }
            }
            if used.iter().all(|&l| b.locals[l].book.r < MIN_EXISTENCE) {
                ended += usize::from(b.id.is_some());
                continue;
            }
            let mut slots: Vec<Option<Local<F>>> = b.locals.drain(..).map(Some).collect();
            b.locals = used.iter().filter_map(|&l| slots[l].take()).collect();
            for h in &mut self.hyps {
                h.pick[i] = map[h.pick[i] as usize];
            }
            kept_cols.push(i);
            new_berns.push(b);
        }
        self.berns = new_berns;
        self.hyps = projected(&self.hyps, &kept_cols);
        (ended, kept_cols)
    }

    /// Step 5b: the tracks in groups that do not depend on each other (`links`, over the
    /// indices before pruning, `kept`), each group's hypotheses its projection of the cluster's
    /// (the weights of equal projections summed); then [`Cluster::split_fixed`].
    fn split(mut self, links: &mut Dsu, kept: &[usize], out: &mut Vec<Cluster<F>>) {
        let mut group_of: HashMap<u32, usize> = HashMap::new();
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (i, &before) in kept.iter().enumerate() {
            let root = links.find(before as u32);
            let g = *group_of.entry(root).or_insert_with(|| {
                groups.push(Vec::new());
                groups.len() - 1
            });
            groups[g].push(i);
        }
        if groups.len() <= 1 {
            self.split_fixed(out);
            return;
        }
        let mut berns: Vec<Option<Bern<F>>> = self.berns.drain(..).map(Some).collect();
        for g in groups {
            let hyps = projected(&self.hyps, &g);
            let part = Cluster {
                berns: g.iter().filter_map(|&i| berns[i].take()).collect(),
                hyps,
            };
            part.split_fixed(out);
        }
    }

    /// Every track whose local is the same in all hypotheses, as a cluster of its own; the rest
    /// stay together.
    fn split_fixed(mut self, out: &mut Vec<Cluster<F>>) {
        let n = self.berns.len();
        if n == 0 {
            return;
        }
        let fixed: Vec<bool> = (0..n)
            .map(|i| self.hyps.iter().all(|h| h.pick[i] == self.hyps[0].pick[i]))
            .collect();
        if fixed.iter().all(|&f| !f) {
            out.push(self);
            return;
        }
        let berns = std::mem::take(&mut self.berns);
        let mut rest = Vec::new();
        for (i, mut b) in berns.into_iter().enumerate() {
            if fixed[i] {
                let l = self.hyps[0].pick[i] as usize;
                let local = b.locals.swap_remove(l);
                out.push(Cluster {
                    berns: vec![Bern {
                        id: b.id,
                        locals: vec![local],
                    }],
                    hyps: vec![Global {
                        log_w: 0.0,
                        pick: vec![0],
                    }],
                });
            } else {
                rest.push(b);
            }
        }
        if !rest.is_empty() {
            for h in &mut self.hyps {
                h.pick = (0..n).filter(|&i| !fixed[i]).map(|i| h.pick[i]).collect();
            }
            out.push(Cluster {
                berns: rest,
                hyps: self.hyps,
            });
        }
    }

    /// The best hypothesis.
    fn best(&self) -> Option<&Global> {
        self.hyps.iter().max_by(|a, b| a.log_w.total_cmp(&b.log_w))
    }
}

impl<F: TrackFilter> Pmbm<F> {
    /// An empty belief; `filters_fork`: whether the tracks' filters fork
    /// ([`TrackFilter::fork`]; without, one hypothesis per cluster).
    pub fn new(filters_fork: bool) -> Self {
        Self {
            max_hypotheses: if filters_fork { MAX_HYPOTHESES } else { 1 },
            clusters: Vec::new(),
            undetected: None,
            last_t_s: None,
            next_id: 1,
            last_reports: Vec::new(),
            last_report_t_s: 0.0,
            recent: Vec::new(),
        }
    }

    /// Tracks that were ever reported.
    pub fn tracks_started(&self) -> u64 {
        self.next_id - 1
    }

    /// One scan (module docs).
    pub fn step<Fa: FilterFactory<Filter = F>>(
        &mut self,
        scan: &PmbmScan<'_>,
        factory: &Fa,
    ) -> Result<(PmbmStats, PmbmLearn), FilterError> {
        let mut stats = PmbmStats::default();
        let pdg = scan.p_detect * scan.gate.probability();
        let dt = self.last_t_s.map_or(0.0, |t| (scan.t_s - t).max(0.0));
        self.last_t_s = Some(scan.t_s);
        let survival = (-dt / INTERIOR_LIFE_S).exp();
        let n_u = match self.undetected {
            Some(n) => n * survival + BIRTHS_PER_S * dt,
            // Before any scan every vehicle in view is undetected: as many as the first scan's
            // detections that are not clutter.
            None => (scan.dets.len() as f64 - scan.clutter_per_scan).max(1.0) / scan.p_detect,
        };
        for c in &mut self.clusters {
            for b in &mut c.berns {
                for l in &mut b.locals {
                    l.predict(scan, survival);
                }
            }
        }
        let birth_e: Vec<f64> = scan
            .dets
            .iter()
            .map(|z| birth_intensity(z, scan.p_detect * n_u / scan.area_m2))
            .collect();
        let det_gates = self.gate(scan, &birth_e, pdg, &mut stats);
        let groups = self.groups(scan.dets.len());
        let mut old: Vec<Option<Cluster<F>>> = std::mem::take(&mut self.clusters)
            .into_iter()
            .map(Some)
            .collect();
        let mut next = Vec::with_capacity(old.len() + scan.dets.len());
        for (cs, ds) in groups {
            let mut parts: Vec<Cluster<F>> = cs.iter().filter_map(|&c| old[c].take()).collect();
            stats.n_clusters += 1;
            let g = GroupScan {
                scan,
                dets: &ds,
                birth_e: &birth_e,
                pdg,
                max_hypotheses: self.max_hypotheses,
            };
            if let Some(simple) = g.simple(&mut parts, factory) {
                let mut done = simple?;
                stats.n_ended += done.prune(self.max_hypotheses).0;
                done.split_fixed(&mut next);
                continue;
            }
            let (merged, correlated) = Cluster::merged(parts, self.max_hypotheses);
            stats.largest_cluster_tracks = stats.largest_cluster_tracks.max(merged.berns.len());
            let ranking = g.rank(&merged, &correlated, &mut stats);
            let (mut updated, mut links) = g.update(merged, ranking, factory)?;
            let (ended, kept) = updated.prune(self.max_hypotheses);
            stats.n_ended += ended;
            updated.split(&mut links, &kept, &mut next);
        }
        self.clusters = next;
        self.undetected = Some(n_u * (1.0 - pdg));
        stats.n_hypotheses = self.clusters.iter().map(|c| c.hyps.len()).sum();
        let learn = self.learn(scan, &det_gates, &mut stats);
        Ok((stats, learn))
    }

    /// Step 2: every living local in view gated against the detections; returns how many locals
    /// likely to exist (`r >= REPORT_EXISTENCE`) gated each detection.
    ///
    /// A pair is kept only if its weight against the local's miss is at least [`PRUNE_WEIGHT`]
    /// of the detection's strongest claim (the likeliest local's, or a new track's or
    /// clutter's): any hypothesis with a weaker pair is about that much less likely than the
    /// same hypothesis with the claimant taking the detection, and would be pruned. This keeps
    /// a one-point track of a clutter detection, whose gate is wide, from linking the tight
    /// clusters of real tracks it overlaps.
    fn gate(
        &mut self,
        scan: &PmbmScan<'_>,
        birth_e: &[f64],
        pdg: f64,
        stats: &mut PmbmStats,
    ) -> Vec<u32> {
        let mut at: Vec<(usize, usize, usize)> = Vec::new();
        let mut preds: Vec<Prediction> = Vec::new();
        for (c, cl) in self.clusters.iter().enumerate() {
            for (b, bern) in cl.berns.iter().enumerate() {
                for (l, loc) in bern.locals.iter().enumerate() {
                    if loc.alive() && loc.book.seen {
                        at.push((c, b, l));
                        preds.push(loc.book.pred);
                    }
                }
            }
        }
        let edges = gated_pairs(&preds, scan.dets, scan.gate, scan.threads);
        let mut claim: Vec<f64> = birth_e
            .iter()
            .map(|e| (e + scan.clutter_density).ln())
            .collect();
        let scored: Vec<(f64, f64)> = edges
            .iter()
            .map(|e| {
                let (c, b, l) = at[e.row as usize];
                let loc = &self.clusters[c].berns[b].locals[l];
                let z = &scan.dets[e.col as usize];
                if let Stage::Point {
                    first, first_t_s, ..
                } = &loc.stage
                {
                    let reach_m = scan.max_speed_mps * (scan.t_s - first_t_s) + scan.init_margin_m;
                    if (z.x_m - first.x_m).hypot(z.y_m - first.y_m) > reach_m {
                        return (f64::NAN, f64::NEG_INFINITY);
                    }
                }
                let ll = pair_log_likelihood(&loc.book.pred, z, scan.gate);
                let r = loc.book.r;
                let score = (r * scan.p_detect).ln() + ll - (1.0 - r * pdg).max(1e-300).ln();
                claim[e.col as usize] = claim[e.col as usize].max(score);
                (ll, score)
            })
            .collect();
        let floor = PRUNE_WEIGHT.ln();
        let mut per_det = vec![0u32; scan.dets.len()];
        // The last track counted for each detection (a track's locals count once).
        let mut counted = vec![(usize::MAX, usize::MAX); scan.dets.len()];
        for (e, (ll, score)) in edges.iter().zip(scored) {
            if score.is_nan() || score < claim[e.col as usize] + floor {
                continue;
            }
            stats.n_gated_pairs += 1;
            let (c, b, l) = at[e.row as usize];
            let loc = &mut self.clusters[c].berns[b].locals[l];
            loc.gated.push((e.col, ll));
            if loc.book.r >= REPORT_EXISTENCE && counted[e.col as usize] != (c, b) {
                counted[e.col as usize] = (c, b);
                per_det[e.col as usize] += 1;
            }
        }
        per_det
    }

    /// Step 3's grouping: the connected components of clusters and the detections their locals
    /// gated, as (clusters, sorted detections); every cluster and detection in one.
    fn groups(&self, n_dets: usize) -> Vec<(Vec<usize>, Vec<u32>)> {
        let n_c = self.clusters.len();
        let mut dsu = Dsu::new(n_c + n_dets);
        for (c, cl) in self.clusters.iter().enumerate() {
            for b in &cl.berns {
                for l in &b.locals {
                    for &(j, _) in &l.gated {
                        dsu.union(c as u32, (n_c + j as usize) as u32);
                    }
                }
            }
        }
        let mut slot: HashMap<u32, usize> = HashMap::new();
        let mut groups: Vec<(Vec<usize>, Vec<u32>)> = Vec::new();
        for node in 0..(n_c + n_dets) {
            let root = dsu.find(node as u32);
            let g = *slot.entry(root).or_insert_with(|| {
                groups.push((Vec::new(), Vec::new()));
                groups.len() - 1
            });
            if node < n_c {
                groups[g].0.push(node);
            } else {
                groups[g].1.push((node - n_c) as u32);
            }
        }
        groups
    }

    /// The sensor's evidence of the scan (module docs of [`PmbmLearn`]), and the ids new this
    /// scan counted as born.
    fn learn(
        &mut self,
        scan: &PmbmScan<'_>,
        det_gates: &[u32],
        stats: &mut PmbmStats,
    ) -> PmbmLearn {
        let mut learn = PmbmLearn {
            ungated: det_gates.iter().filter(|&&n| n == 0).count(),
            ..PmbmLearn::default()
        };
        for c in &self.clusters {
            let Some(best) = c.best() else { continue };
            for (b, &l) in c.berns.iter().zip(&best.pick) {
                let loc = &b.locals[l as usize];
                if loc.book.r < REPORT_EXISTENCE || b.id.is_none() {
                    continue;
                }
                if !loc.book.hit {
                    continue;
                }
                stats.n_assigned += 1;
                learn.hits += 1;
                learn.misses += u64::from(loc.book.misses_shown);
                // A sample of the noise needs a filter past its start, whose predicted
                // covariance describes its error.
                let isolated =
                    loc.gated.len() == 1 && loc.book.age_scans >= NOISE_SAMPLE_MIN_AGE_SCANS;
                // (`det_gates` counts the likely locals only: a detection in a likely track's
                // gate and in a one-point track's is still a sample.)
                if let (true, Some(s), Stage::Full(_)) =
                    (isolated, loc.book.pred.innovation_cov_m2, &loc.stage)
                {
                    let (j, _) = loc.gated[0];
                    let z = scan.dets[j as usize];
                    if det_gates[j as usize] == 1 && z.polar.is_none() {
                        learn
                            .isolated
                            .push(([z.x_m - loc.book.pred.x_m, z.y_m - loc.book.pred.y_m], s));
                    }
                }
            }
        }
        learn
    }

    /// Step 6: the tracks of each cluster's best hypothesis with `r >= REPORT_EXISTENCE`, in id
    /// order; returns how many ids are new.
    ///
    /// A track reported the first time, or again after a gap, takes the id of a track reported within the last
    /// [`super::MIN_COAST_S`] and not now, where that one would be now (extrapolated at its
    /// velocity, within 3 sigma of both positions plus half of 3 m/s^2 over the gap): two
    /// hypotheses that differ only in which Bernoulli holds a vehicle (its first detection was
    /// the vehicle's or clutter; a vehicle lost for some scans and born again) are the same
    /// vehicle, and keep its id when the best hypothesis changes between them.
    pub fn report(&mut self, out: &mut Vec<TrackReport>) -> usize {
        out.clear();
        let t_s = self.last_t_s.unwrap_or(0.0);
        let mut unnamed: Vec<(usize, usize, TrackReport)> = Vec::new();
        let mut named = std::collections::HashSet::new();
        for (ci, c) in self.clusters.iter_mut().enumerate() {
            let Some(best) = c.best() else {
                continue;
            };
            let pick = best.pick.clone();
            for (bi, (b, &l)) in c.berns.iter_mut().zip(&pick).enumerate() {
                let loc = &b.locals[l as usize];
                if loc.book.r < REPORT_EXISTENCE || !loc.alive() {
                    continue;
                }
                // An id another track of this report holds already (one it handed over) is
                // not this one's any more.
                if b.id.is_some_and(|id| !named.insert(id)) {
                    b.id = None;
                }
                let report = TrackReport {
                    id: b.id.unwrap_or(0),
                    status: TrackStatus::Confirmed,
                    state: loc.book.state,
                    spread: loc.spread(),
                    hit: loc.book.hit,
                    age_scans: loc.book.age_scans,
                    consecutive_misses: loc.book.misses,
                    existence: Some(loc.book.r),
                };
                let returning =
                    b.id.is_some_and(|id| !self.last_reports.iter().any(|r| r.id == id));
                match b.id {
                    Some(_) if !returning => out.push(report),
                    _ => unnamed.push((ci, bi, report)),
                }
            }
        }
        let now: std::collections::HashSet<u64> = out.iter().map(|r| r.id).collect();
        for last in self.last_reports.drain(..) {
            if !now.contains(&last.id) {
                self.recent.push(Recent {
                    id: last.id,
                    t_s: self.last_report_t_s,
                    state: last.state,
                    var_m2: position_var(&last),
                });
            }
        }
        self.recent
            .retain(|r| !now.contains(&r.id) && t_s - r.t_s <= super::MIN_COAST_S);
        let mut born = 0;
        let mut taken = reported_ids(out);
        for (ci, bi, mut report) in unnamed {
            let own = self.clusters[ci].berns[bi]
                .id
                .filter(|id| !taken.contains(id));
            let id = match (take_nearest(&mut self.recent, &report, t_s), own) {
                (Some(id), _) | (None, Some(id)) => id,
                (None, None) => {
                    born += 1;
                    self.next_id += 1;
                    self.next_id - 1
                }
            };
            self.recent.retain(|r| r.id != id);
            taken.insert(id);
            self.clusters[ci].berns[bi].id = Some(id);
            report.id = id;
            out.push(report);
        }
        out.sort_by_key(|r| r.id);
        let reported: std::collections::HashSet<u64> = out.iter().map(|r| r.id).collect();
        self.recent.retain(|r| !reported.contains(&r.id));
        self.last_reports.extend_from_slice(out);
        self.last_report_t_s = t_s;
        born
    }

    /// Every local's filter takes a new detection noise sigma.
    pub fn set_meas_sigma(&mut self, sigma_m: f64) {
        for c in &mut self.clusters {
            for b in &mut c.berns {
                for l in &mut b.locals {
                    l.set_meas_sigma(sigma_m);
                }
            }
        }
    }

    /// Ends every reported track whose state `ended` says is to end (all its locals); returns
    /// how many.
    pub fn end_tracks_where(&mut self, ended: &impl Fn(&TrackState) -> bool) -> usize {
        let mut n = 0;
        for c in &mut self.clusters {
            let Some(best) = c.best().cloned() else {
                continue;
            };
            for (b, &l) in c.berns.iter_mut().zip(&best.pick) {
                let loc = &b.locals[l as usize];
                if b.id.is_some() && loc.alive() && ended(&loc.book.state) {
                    n += 1;
                    for l in &mut b.locals {
                        l.book.r = 0.0;
                        l.stage = Stage::Absent;
                    }
                }
            }
        }
        n
    }
}

/// The Poisson birth's intensity `e(z)` of detection `z` in its measurement space, from the
/// undetected vehicles' density `p_d_density` (P_D N_u / A, per m^2): per m^2 for a position
/// detection; for a polar one per m x rad x m/s, the area element `range` and the range rate
/// of a velocity of zero and sigma [`BIRTH_SPEED_SIGMA_MPS`] with the detection's noise.
fn birth_intensity(z: &Detection, p_d_density: f64) -> f64 {
    match &z.polar {
        None => p_d_density,
        Some(o) => {
            let var = BIRTH_SPEED_SIGMA_MPS.powi(2) + o.sigma_range_rate_mps.powi(2);
            let rr = (-0.5 * o.range_rate_mps.powi(2) / var).exp()
                / (2.0 * std::f64::consts::PI * var).sqrt();
            p_d_density * o.range_m * rr
        }
    }
}
