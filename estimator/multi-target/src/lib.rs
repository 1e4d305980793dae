//! Multi-target tracking: many vehicles, one radar, noisy detections with misses
//! and clutter. The library is lean (no rayon, no plotting, no IPC) so that it can run inside a
//! real-time process; parallelism is `std::thread::scope` over chunks of tracks.
//!
//! [`Tracker`] is the one tracker of the project; one estimator fed by one radar stream is
//! `estimator_core::intake::SampleIntake`.
//!
//! | module | owns |
//! |---|---|
//! | [`filter`] | the per-track estimator seam [`TrackFilter`] (pure predict with innovation covariance, update or coast) and [`FilterFactory`] |
//! | [`cv`] | the constant-velocity Kalman filter of tentative tracks (and of the tests) |
//! | [`assign`] | optimal sparse assignment with per-row miss costs, split into connected components, each solved by Kuhn-Munkres (`pathfinding`) |
//! | `kbest` (private) | the `k` best assignments of a small problem (Murty's algorithm), for the multi-hypothesis association |
//! | `grid` (private) | the spatial hash grid that finds candidate pairs without comparing all of them |
//! | [`gate`] | gating: chi-square on the innovation covariance, or distance for filters without one; the gated pairs of a scan |
//! | [`track`] | one track: id, confirmed/tentative status, M-of-N history, misses |
//! | [`tracker`] | the multi-target [`Tracker`]: predict, associate (GNN), update, initiate, delete |
//! | [`parallel`] | chunked `std::thread::scope` helpers |
//! | `track_polar_csv` | (feature `csv`) several polar radars of a sensors file fused over a polar detections CSV (`estimator track --sensors`) |
//! | `sensor_rates` (private) | the detection probability and clutter rate learnt online, the stated ones as priors |
//! | [`mod@gospa`] | the GOSPA metric per scan with its localisation, missed and false parts |
//! | [`identity`] | track-identity metrics: ID switches and fragmentations |
//! | `adapter` | (feature `estimator`, default) the project's estimators (`estimator_core`: ekf, imm, ycoo-robust) as [`TrackFilter`]s |
//!
//! Where to start: [`Tracker`] (its example builds one from a [`TrackerConfig`], steps scans of
//! two vehicles and clutter and reads the tracks) and, with the feature `estimator`,
//! `adapter::build_tracker`, the default tracker of a radar. `examples/track_scene.rs` tracks a
//! built-in scene of the `traffic` crate with that default and prints its GOSPA: `cargo run
//! --release -p multi-target --example track_scene -- crossing`.

#![warn(missing_docs)]

#[cfg(feature = "estimator")]
pub mod adapter;
pub mod assign;
pub mod cv;
pub mod filter;
pub mod gate;
pub mod gospa;
mod grid;
pub mod identity;
pub mod jpda;
mod kbest;
mod linear;
mod meas_noise;
pub mod parallel;
mod sensor_rates;
pub mod track;
#[cfg(feature = "csv")]
pub mod track_csv;
#[cfg(feature = "csv")]
pub mod track_polar_csv;
pub mod tracker;
pub mod traffic_imm;

pub use filter::{
    Detection, FilterError, FilterFactory, Prediction, StateSpread, TrackFilter, TrackInit,
    TrackState, WeightedDetection,
};
pub use gospa::{gospa, Gospa, GospaParams};
pub use identity::IdentityMetrics;
pub use track::TrackStatus;
pub use tracker::{
    Association, Fov, RadarModel, TrackReport, Tracker, TrackerConfig, TrackerError,
};
pub use traffic_imm::{TrafficImm, TrafficImmFactory, TrafficMotion};
