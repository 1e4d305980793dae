//! Multi-target traffic: many vehicles driven by the `vehicle` crate's scenario
//! engine, seen by one radar with noise, missed detections and clutter.
//!
//! | module | owns |
//! |---|---|
//! | [`scene`] | the validated scene types ([`Scene`], [`Radar`], [`SceneVehicle`]), their bounds and the truth grid |
//! | [`fov`] | the radar's field of view: rectangle or range/azimuth sector, containment, area, uniform sampling |
//! | [`scene_json`] | the `scenes-v1` JSON file format: reading with file/line/field errors, writing |
//! | [`generate`] | the seeded generator of scenes of any size (random manoeuvres, entries, exits, close passes) |
//! | [`builtin`] | the built-in scenes `crossing`, `highway`, `intersection`, `stop-and-go` and the scale scenes ([`builtin::scale_scene`]) |
//! | [`intersection`] | the `intersection` scene: a signalised four-way junction with queues and turns |
//! | [`stop_and_go`] | the `stop-and-go` scene: a three-lane road crossed by moving jam waves |
//! | `plan` (crate-private) | closed-form longitudinal plans (constant-acceleration pulses) shared by those two |
//! | [`simulate`] | the streaming scan generator ([`ScanStream`]): detections, clutter, truth rows per scan |
//! | [`sensors`] | the sensors file (`SENSORS.toml`): polar radars with their pose, field of view, rate, phase, noise, P_D and clutter |
//! | [`polar`] | several polar radars scanning a scene at their own rates and phases: range, azimuth, range rate, clutter |
//! | [`toml_place`] | TOML files whose every error has a place (`FILE:LINE:COLUMN: key: message`) |
//! | [`csv_io`] | the detections, truth and tracks CSV formats (readers and writers) |
//! | [`fcd`] | traffic from the SUMO simulator: its FCD output read into trajectories, seen by the same radar |
//!
//! Nothing here knows about trackers: the `multi-target` crate consumes [`simulate::Scan`]s (or the
//! detections CSV) and its tracks are written with [`csv_io::TracksWriter`].

#![warn(missing_docs)]

pub mod builtin;
pub mod csv_io;
pub mod fcd;
pub mod fov;
pub mod generate;
pub mod intersection;
pub(crate) mod plan;
pub mod polar;
pub mod scene;
pub mod scene_json;
pub mod sensors;
pub mod simulate;
pub mod stop_and_go;
pub mod toml_place;

pub use fov::FieldOfView;
pub use scene::{Radar, Scene, SceneError, SceneVehicle};
pub use simulate::{Detection, RadarSampler, Scan, ScanStream, TruthRow};
