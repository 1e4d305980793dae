//! The estimation mathematics, with no IPC and no plotting: the one trait every algorithm
//! implements, the single-target [`intake::SampleIntake`] shared by replay, the lab and the live
//! process, the design algebra of the paper's section 3.2, and the algorithms.
//!
//! Layering (a module only imports modules above it in this table):
//!
//! | module | owns |
//! |---|---|
//! | [`estimate`] | the [`Estimator`] trait, its input/output types, [`Algo`], [`RadarHints`] |
//! | [`substep`] | splitting the interval between radar samples into internal observer steps |
//! | `supervision` (private) | what the Kalman-type filters share around predict and update: gate threshold, re-acquisition, step status |
//! | `line_fit` (private) | the least-squares line through the first samples (heading and speed acquisition) |
//! | [`poly`] | real polynomials: arithmetic, roots, gcd-by-root-cancellation |
//! | [`rational`] | rational functions and 2x2 rational matrices |
//! | [`lti`] | state-space systems, realisation of SISO transfer functions, exact ZOH discretisation |
//! | [`youla`] | the Youla design of section 3.2 (G_p, Smith-McMillan, M_T, Y, T_y, S_y, G_c) |
//! | [`blend`] | the bumpless-transfer weights (paper Tables I-IV, eqs 78-80, and a smooth variant) |
//! | [`ycoo`] | the Youla controller output observer |
//! | [`ycoo_robust`] | the YCOO made to survive a real radar |
//! | [`luenberger`] | the switched nonlinear Luenberger observer (eqs 13, 24-27) |
//! | [`ekf`] | extended Kalman filter on the kinematic bicycle |
//! | [`imm`] | interacting multiple model filter (constant velocity + coordinated turn) |
//! | [`registry`] | building any estimator by name: the only module that knows every algorithm |
//! | [`intake`] | one estimator fed by a measurement stream: start-up, the input gate, counters |
//!
//! Where to start: the [`Estimator`] trait (its example builds an EKF and steps it) and
//! [`registry::build`] (every algorithm by name). `examples/compare.rs` runs every algorithm on
//! one scenario with a noisy radar and prints their RMS errors: `cargo run --release -p
//! estimator-core --example compare -- lane_change 100 0.05`.

#![warn(missing_docs)]

pub mod blend;
pub mod ekf;
pub mod estimate;
pub mod imm;
pub mod intake;
mod line_fit;
pub mod lti;
pub mod luenberger;
pub mod poly;
pub mod rational;
pub mod registry;
pub mod substep;
mod supervision;
pub mod ycoo;
pub mod ycoo_discrete;
pub mod ycoo_robust;
pub mod youla;

pub use estimate::{
    Algo, EstimateStatus, Estimator, Inputs, Position, RadarHints, State, StateEstimate,
};
pub use supervision::AcquisitionTuning;
