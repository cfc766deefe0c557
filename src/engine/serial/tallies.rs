//! What the loop counts as it runs, with a `merge` that adds two tallies (say, those of
//! two threads) into the tally of both: event counts by kind (`Counters`, what every
//! run reports), the wall searches and hits, and the deepest overlapped collision.

use serde::{Deserialize, Serialize};

/// What every run reports: events by kind, stale pops, overlaps, clamps.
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

/// Root searches and resolved hits of a wall set (walls are numbered by the scene: the
/// pan's bottom, side wall and lid; the plate).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WallTally {
    pub searches: u64,
    pub iterations: u64,
    pub hits: [u64; 3],
}

impl WallTally {
    pub fn merge(&mut self, o: &WallTally) {
        self.searches += o.searches;
        self.iterations += o.iterations;
        for (a, b) in self.hits.iter_mut().zip(o.hits) {
            *a += b;
        }
    }

    /// Mean root-search iterations per search (0 before the first).
    pub fn mean_iterations(&self) -> f64 {
        if self.searches == 0 {
            0.0
        } else {
            self.iterations as f64 / self.searches as f64
        }
    }
}

/// The deepest overlapped collision: its depth (in contact diameters), its particles
/// (external ids) and its time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Deepest {
    pub depth: f64,
    pub pair: (u32, u32),
    pub time: f64,
}

impl Default for Deepest {
    fn default() -> Self {
        Deepest {
            depth: 0.0,
            pair: (0, 0),
            time: f64::NAN,
        }
    }
}

/// Everything an engine counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tallies {
    pub counters: Counters,
    pub walls: WallTally,
    pub deepest: Deepest,
}

impl Tallies {
    /// Zero, field by field (a whole-struct default is a memset call per event).
    #[inline(always)]
    pub fn reset(&mut self) {
        let c = &mut self.counters;
        c.events = 0;
        c.pair = 0;
        c.shell = 0;
        c.wall = 0;
        c.wall_rechecks = 0;
        c.stale = 0;
        c.stale_fallbacks = 0;
        c.overlapped_collisions = 0;
        c.overlap_max = 0.0;
        c.roundoff_separations = 0;
        self.walls.searches = 0;
        self.walls.iterations = 0;
        self.walls.hits = [0; 3];
    }

    /// Add `o` into `self`. The deepest overlap is the deeper one; of equal depths the
    /// earlier, then the smaller pair, so a merge gives the same answer in any order.
    pub fn merge(&mut self, o: &Tallies) {
        let (a, b) = (&mut self.counters, &o.counters);
        a.events += b.events;
        a.pair += b.pair;
        a.shell += b.shell;
        a.wall += b.wall;
        a.wall_rechecks += b.wall_rechecks;
        a.stale += b.stale;
        a.stale_fallbacks += b.stale_fallbacks;
        a.overlapped_collisions += b.overlapped_collisions;
        a.roundoff_separations += b.roundoff_separations;
        a.overlap_max = a.overlap_max.max(b.overlap_max);
        self.walls.merge(&o.walls);
        let (d, e) = (self.deepest, o.deepest);
        let key = |x: &Deepest| (-x.depth, x.time, x.pair);
        if e.depth > 0.0
            && (d.depth == 0.0 || key(&e).partial_cmp(&key(&d)) == Some(std::cmp::Ordering::Less))
        {
            self.deepest = e;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merging_is_the_same_in_either_order() {
        let mut a = Tallies::default();
        a.counters.events = 5;
        a.counters.overlap_max = 1e-12;
        a.walls.hits = [1, 2, 3];
        a.deepest = Deepest {
            depth: 1e-12,
            pair: (3, 4),
            time: 2.0,
        };
        let mut b = Tallies::default();
        b.counters.events = 7;
        b.counters.overlap_max = 1e-12;
        b.walls.searches = 9;
        b.deepest = Deepest {
            depth: 1e-12,
            pair: (1, 2),
            time: 1.0,
        };
        let (mut ab, mut ba) = (a, b);
        ab.merge(&b);
        ba.merge(&a);
        assert_eq!(ab, ba);
        assert_eq!(ab.counters.events, 12);
        assert_eq!(ab.deepest.pair, (1, 2), "equal depths: the earlier");
        assert_eq!(ab.walls.hits, [1, 2, 3]);
    }
}
