//! Objects acting on one particle at a time (DynamO's "locals"): walls, floors, lids.

use glam::DVec3;

use super::particles::Particle;

/// Result of a wall collision, for counters and observers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallHit {
    /// Momentum change of the particle, per unit mass.
    pub dv: DVec3,
}

/// The walls of a scene. `predict` sees the particle at the current time and its cell,
/// and returns the offset to the earliest wall contact and the wall's number.
pub trait Walls: Send + Sync {
    fn predict(&self, p: &Particle, now: f64) -> Option<(f64, u8)>;
    fn collide(&self, p: &mut Particle, spin: &mut glam::DVec3, wall: u8, now: f64) -> WallHit;
}

/// No walls (periodic box).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoWalls;

impl Walls for NoWalls {
    #[inline(always)]
    fn predict(&self, _p: &Particle, _now: f64) -> Option<(f64, u8)> {
        None
    }
    fn collide(&self, _p: &mut Particle, _spin: &mut DVec3, _wall: u8, _now: f64) -> WallHit {
        unreachable!("a scene without walls has no wall events")
    }
}
