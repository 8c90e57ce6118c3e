//! The studies: series of runs, each one an `eisph run` child process ([`launch`]) whose
//! results are read back — speed against accuracy (`sweep`) and cost against size
//! (`cost`, from a sweep's points), strong and weak scaling
//! (`scale`), the stability map (`stability`) and the largest problem in a memory budget
//! (`capacity`).

pub mod capacity;
pub mod cost;
pub mod launch;
pub mod planner;
pub mod scale;
pub mod stability;
pub mod sweep;
