//! The constant-velocity Kalman filter of the tests and the bench: the library's own
//! (`multi_target::cv`), which the tracker also runs for tentative tracks.

#![allow(unused_imports)]

pub use multi_target::cv::CvKalman;
