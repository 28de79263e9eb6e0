//! Experiments and jobs: validated settings built from raw configs, runners that report
//! progress, and the serialisable inputs and outputs of the command line.

pub mod fit;
