//! Experiments on top of the library: configuration → validated settings, runners (sync,
//! parallel over independent runs), and report types.

pub mod metrics;
pub mod pendulum;
