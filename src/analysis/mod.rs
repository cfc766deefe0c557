//! Reference values and fits the measurements are compared with.

pub mod eos;
pub mod fit;
pub mod phase;
pub mod phase_row;
pub mod replicas;
pub mod state;
pub mod waves;
