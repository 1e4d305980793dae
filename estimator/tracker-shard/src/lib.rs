//! Sharding the multi-target tracker past one process: K tracker processes (shards) each own a
//! vertical stripe of the scene's x range, and the union of what they report has each vehicle
//! once, with one id from the scan it was first reported to the scan it left.
//!
//! The pure logic of it, apart from any IPC (the processes are `tracker-run --shard I/K` and the
//! monitor, which merges the shards' lists):
//!
//! | module | owns |
//! |---|---|
//! | [`layout`] | `--shard I/K` ([`ShardSpec`]), the stripes and their zones ([`Layout`]): core, margin (detections), report band, hand-over zone; the default margin from physics |
//! | [`handover`] | the ids a shard reports ([`Labeller`]): its own id space (`local * K + I`), adopted from a neighbour's hand-over list for the same vehicle (matched by position within a gate) |
//! | [`merge`] | the shards' names on the wire ([`shard_name`], [`parse_shard_name`]), the lists of one scan collected from every shard ([`Merger`]) and their union without a repeated id ([`union_by_id`]) |
//!
//! # The scheme
//!
//! The x range `[x_min, x_max)` is cut into K stripes of equal width `w`; shard I's **core** is
//! `[x_min + I w, x_min + (I + 1) w)` (the first core reaches to minus infinity, the last to plus
//! infinity, so every position has exactly one core owner). Stripes, not a grid: one border
//! direction, at most two neighbours, and the scenes' x and y ranges are alike.
//!
//! 1. **Split.** Shard I tracks the detections in its core widened by the **margin** `m` on each
//!    side. The default margin ([`default_margin_m`]) is the distance the fastest vehicle covers
//!    in [`HANDOVER_SCANS`] scan periods plus the gate: a vehicle that enters a stripe's margin is
//!    tracked and confirmed there before it reaches the core.
//! 2. **Report.** A shard reports its confirmed tracks in its core widened by the **band** `b`
//!    (a few metres, the hand-over gate), with their global ids. The band makes the two shards'
//!    reports overlap at a border, so that a vehicle whose two estimates straddle the border the
//!    wrong way round is not lost; the union removes the repeated id.
//! 3. **Ids.** Each shard draws fresh ids from its own space, `local * K + I`, so ids never
//!    collide across shards. A track is given an id when it is first in the report zone: the id
//!    of the neighbour's track of the same vehicle if the neighbour's latest hand-over list holds
//!    one within the gate (its position predicted to the scan's time by its speed and heading,
//!    nearest pairs first, each id once), else, in its own core only, a fresh one. A track keeps
//!    its id for its life; if two shards gave one vehicle two fresh ids (born on the border, seen
//!    by both at once), both see the pair in the next hand-over and keep the smaller id.
//! 4. **Hand-over.** After each scan a shard publishes the tracks it reported within the margin of
//!    a border to a neighbour: the neighbour adopts their ids as its tracks of those vehicles
//!    enter its report zone.
//! 5. **Union.** The lists of one scan from all K shards are concatenated in shard order; an id
//!    seen twice (a vehicle in the band of both shards) is kept once, from the lower shard.

#![warn(missing_docs)]

pub mod handover;
pub mod layout;
pub mod merge;

pub use handover::{HandoverParams, Labeller};
pub use layout::{default_margin_m, Layout, ShardError, ShardSpec, HANDOVER_SCANS, MAX_SHARDS};
pub use merge::{parse_shard_name, shard_name, union_by_id, Merger};

/// One track as the shards exchange and report it (the fields of the wire's track entry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// The track's id (a tracker's local id, or the global id once labelled).
    pub id: u64,
    /// X, m.
    pub x_m: f64,
    /// Y, m.
    pub y_m: f64,
    /// Speed, m/s.
    pub v_mps: f64,
    /// Heading, counter-clockwise from +x, rad.
    pub psi_rad: f64,
}

impl Track {
    /// The position `dt_s` later at constant speed and heading.
    pub fn predicted(&self, dt_s: f64) -> (f64, f64) {
        let (s, c) = self.psi_rad.sin_cos();
        (
            self.x_m + self.v_mps * c * dt_s,
            self.y_m + self.v_mps * s * dt_s,
        )
    }
}
