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

/// Bode data of the Youla design's matrices.
pub mod bode;
/// Bumps of the blend at the overlap edges.
pub mod bump;
/// Figures: the embedded font and the atomic PNG writer.
pub mod figure;
/// The evaluation matrix: rates x noises x scenarios x algorithms.
pub mod matrix;
/// RMS, standard deviation, mean frequency and the t-tests.
pub mod metrics;
/// Tables II-IV: each observer alone in the overlaps.
pub mod overlap;
/// The paper's printed values, for comparison.
pub mod paper_values;
/// The lab's plots.
pub mod plots;
/// One Monte Carlo run ([`run_one`]).
pub mod run;
/// Tables V-IX.
pub mod tables;
/// The robust YCOO's bandwidth trade-off.
pub mod tradeoff;

pub use run::{input_oracle, run_one, run_with, LabError, PerState, RunOutcome, RunSetup};
