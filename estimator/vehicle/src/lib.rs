//! The vehicle side of the tracking problem: everything that describes the *target*, shared by the
//! sensor emulator (which generates truth and radar samples) and the estimators (which run a copy
//! of the model). Nothing here knows about observers or IPC.
//!
//! | module | owns |
//! |---|---|
//! | [`angle`] | heading wrap/unwrap helpers |
//! | [`model`] | kinematic bicycle (eqs 1-5), RK4 step, Jacobians A and B (eqs 32-33) |
//! | [`dynamic`] | linear-tyre dynamic bicycle truth model (slip, low-speed guard) |
//! | [`json_input`] | field paths, line lookup and error parts shared by the JSON input formats |
//! | [`scenario`] | the scenario file format, input profiles and truth integration |
//! | [`noise`] | seeded additive white Gaussian radar noise and its presets |
//! | [`bounded_read`] | readers that refuse overlong lines, short quotations of input in messages |
//! | [`csv_layout`] | the located layout errors of CSV files, columns by name, fields by column |
//! | [`radar_csv`] | reading and writing measurement CSV files (`t,x_meas,y_meas`) with line-numbered errors |

#![warn(missing_docs)]

pub mod angle;
pub mod bounded_read;
pub mod csv_layout;
pub mod dynamic;
pub mod json_input;
pub mod model;
pub mod noise;
pub mod radar_csv;
pub mod scenario;
pub mod state_error;

pub use model::{InputTerms, Inputs, KinematicBicycle, State};
pub use state_error::StateError;
