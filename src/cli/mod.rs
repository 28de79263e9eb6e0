//! The command line's modules: clap flags mapped to the library's configurations.

pub mod reproduce;
