//! The command line (clap): `run`, `check`, `bench`.

pub mod bench;
pub mod check;
pub mod report;
pub mod scale;
pub mod stability;
