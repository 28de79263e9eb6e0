//! Experiments and jobs on top of the library: raw configs → validated settings, runners
//! (synchronous, parallel over independent runs), and the serialisable inputs, outputs and
//! reports of the command line.

pub mod fit;
pub mod metrics;
pub mod pendulum;
