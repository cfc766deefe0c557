//! What every run reports: events by kind, stale pops, overlaps, clamps.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    pub events: u64,
    pub pair: u64,
    /// Neighbour-shell rebuilds (the particle left its shell).
    pub shell: u64,
    pub wall: u64,
    /// Wall events that only re-started an unfinished root search.
    pub wall_rechecks: u64,
    pub stale: u64,
    /// Stale events settled from the stored fallbacks, without a new scan.
    pub stale_fallbacks: u64,
    /// Collisions found at a centre distance below contact (resolved at once, per the
    /// stable rule) and the deepest such overlap, in units of the contact distance.
    pub overlapped_collisions: u64,
    pub overlap_max: f64,
    /// Pair collisions whose impulse was lost to rounding and that were made to separate
    /// by the smallest kick instead (see `Engine::separate`).
    pub roundoff_separations: u64,
}

impl Counters {
    /// Collisions of any kind (pair and wall).
    pub fn collisions(&self) -> u64 {
        self.pair + self.wall
    }
}
