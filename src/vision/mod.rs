//! The vision core: pure functions and buffers, no clocks, devices or threads.

pub mod blur;
pub mod circle;
pub mod classifier;
pub mod classify;
pub mod detect;
pub mod filter;
pub mod hough;
pub mod image;
pub mod lut;
pub mod morphology;
pub mod plane;
pub mod refine;
pub mod svm;
pub mod verifier;
pub mod white;
