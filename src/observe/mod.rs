//! Observers: quantities sampled from the engine on a fixed clock, without perturbing it.

pub mod angle;
pub mod blocks;
pub mod fields;
pub mod flow;
pub mod meridional;
pub mod surface;
pub mod thermo;

pub use blocks::{BlockStats, Drift};
