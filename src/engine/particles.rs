//! Particle state with lazy local times (Lubachevsky 1991).

use glam::DVec3;

/// Index of a particle in its engine.
pub type ParticleId = u32;

/// One sphere: position and velocity *at its own time* `time`, its cell and its counter.
///
/// The state is exact only at `time`; anybody reading it at another time must extrapolate
/// with the scene's free flight (`Engine::position_at`). `counter` changes whenever the
/// trajectory changes (a collision), so an event predicted against an older counter is
/// known to be stale without being searched for. Spins live apart (`Engine::spins`) so that
/// scenes without rotation carry none. 64 bytes, aligned: one cache line per particle.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Particle {
    pub pos: DVec3,
    pub vel: DVec3,
    pub time: f64,
    pub cell: u32,
    pub counter: u32,
}

impl Particle {
    pub fn new(pos: DVec3, vel: DVec3, time: f64) -> Self {
        Particle {
            pos,
            vel,
            time,
            cell: 0,
            counter: 0,
        }
    }
}

/// A particle's state at one instant, as handed to and from scenes, files and observers.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    pub pos: DVec3,
    pub vel: DVec3,
    pub spin: DVec3,
}
