//! Free flight between events: how a particle's state extrapolates in time.

use glam::DVec3;

use crate::predict::{CellExit, exit_gravity, exit_linear};

/// A motion law between events, chosen once per scene (monomorphised).
pub trait FreeFlight: Copy + Send + Sync + 'static {
    const GRAVITY: bool;
    fn position(&self, pos: DVec3, vel: DVec3, dt: f64) -> DVec3;
    fn velocity(&self, vel: DVec3, dt: f64) -> DVec3;
    fn cell_exit(&self, pos: DVec3, vel: DVec3, lo: DVec3, hi: DVec3) -> CellExit;
    /// The field along −z, `None` without one (the prediction lanes extrapolate with it
    /// as `position` and `velocity` do).
    fn gravity(&self) -> Option<f64>;
}

/// Straight lines: no external field.
#[derive(Clone, Copy, Debug, Default)]
pub struct Straight;

impl FreeFlight for Straight {
    const GRAVITY: bool = false;
    #[inline(always)]
    fn position(&self, pos: DVec3, vel: DVec3, dt: f64) -> DVec3 {
        pos + vel * dt
    }
    #[inline(always)]
    fn velocity(&self, vel: DVec3, _dt: f64) -> DVec3 {
        vel
    }
    #[inline(always)]
    fn cell_exit(&self, pos: DVec3, vel: DVec3, lo: DVec3, hi: DVec3) -> CellExit {
        exit_linear(pos, vel, lo, hi)
    }
    #[inline(always)]
    fn gravity(&self) -> Option<f64> {
        None
    }
}

/// Parabolas under gravity `g` along −z. Pair motion stays linear (both fall alike).
#[derive(Clone, Copy, Debug)]
pub struct Gravity {
    pub g: f64,
}

impl FreeFlight for Gravity {
    const GRAVITY: bool = true;
    #[inline(always)]
    fn position(&self, pos: DVec3, vel: DVec3, dt: f64) -> DVec3 {
        DVec3::new(
            pos.x + vel.x * dt,
            pos.y + vel.y * dt,
            pos.z + (vel.z - 0.5 * self.g * dt) * dt,
        )
    }
    #[inline(always)]
    fn velocity(&self, vel: DVec3, dt: f64) -> DVec3 {
        DVec3::new(vel.x, vel.y, vel.z - self.g * dt)
    }
    #[inline(always)]
    fn cell_exit(&self, pos: DVec3, vel: DVec3, lo: DVec3, hi: DVec3) -> CellExit {
        exit_gravity(pos, vel, self.g, lo, hi)
    }
    #[inline(always)]
    fn gravity(&self) -> Option<f64> {
        Some(self.g)
    }
}
