//! Files in and out: extended XYZ states, state hashes, process resource readings.

pub mod hash;
pub mod resources;
pub mod xyz;
