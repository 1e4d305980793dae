//! The offline lab: one Monte Carlo run of one estimator on one scenario ([`run_one`]), and the
//! experiments built from it.
//!
//! | module | owns |
//! |---|---|
//! | [`metrics`] | RMS, STD, mean frequency (MATLAB `meanfreq`), Welch t-tests, NEES bands |
//! | [`tables`] | the paper's Tables V-IX |
//! | [`overlap`] | each observer alone in the blend overlaps (the counterpart of Tables II-IV) |
//! | [`bump`] | the blend transients |
//! | [`matrix`] | the evaluation matrix: rate x noise x scenario x estimator |
//! | [`plots`] | Figures 7-13 |
//! | [`figure`] | the embedded font and the atomic PNG write every figure shares |
//! | [`bode`] | frequency responses of a design (Figures 3-4), as data and as figures |
//! | [`tradeoff`] | the robust YCOO's RMS against its bandwidth multiplier, as data and figure |
//! | [`paper_values`] | the printed values of Tables V-IX, for comparison |
//! | [`run`] | one Monte Carlo run of one estimator on one scenario, and its errors |
//!

#![warn(missing_docs)]

pub mod bode;
pub mod bump;
pub mod figure;
pub mod matrix;
pub mod metrics;
pub mod overlap;
pub mod paper_values;
pub mod plots;
pub mod run;
pub mod tables;
pub mod tradeoff;

pub use run::{input_oracle, run_one, run_with, LabError, PerState, RunOutcome, RunSetup};
