//! What every run reports: events by kind, stale pops, overlaps, clamps.

use serde::Serialize;

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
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
}

impl Counters {
    /// Collisions of any kind (pair and wall).
    pub fn collisions(&self) -> u64 {
        self.pair + self.wall
    }
}
