//! A particle's state at one instant: the type that scenes, the engine, observers and
//! files hand each other. A leaf: it depends on nothing in the crate.

use glam::DVec3;

/// A particle's position, velocity and spin at one instant.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    pub pos: DVec3,
    pub vel: DVec3,
    pub spin: DVec3,
}
