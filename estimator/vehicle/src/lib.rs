//! The vehicle side of the tracking problem: everything that describes the *target*, shared by the
//! sensor emulator (which generates truth and radar samples) and the estimators (which run a copy
//! of the model). Nothing here knows about observers or IPC.
//!
//! | module | owns |
//! |---|---|
//! | [`angle`] | heading wrap/unwrap helpers |
//! | [`model`] | kinematic bicycle (eqs 1-5), RK4 step, Jacobians A and B (eqs 32-33) |
//! | [`dynamic`] | linear-tyre dynamic bicycle truth model (slip, low-speed guard) |
//! | [`scenario`] | the scenario file format, input profiles and truth integration |
//! | [`noise`] | seeded additive white Gaussian radar noise and its presets |
//! | [`radar_csv`] | reading and writing measurement CSV files (`t,x_meas,y_meas`) with line-numbered errors |

pub mod angle;
pub mod bounded_read;
pub mod dynamic;
pub mod model;
pub mod noise;
pub mod radar_csv;
pub mod scenario;
pub mod state_error;

pub use model::{InputTerms, Inputs, KinematicBicycle, State};
pub use state_error::StateError;
