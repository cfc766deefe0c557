//! What an engine (and later each of its sectors) counts as it runs, with a `merge` that
//! adds two tallies into the tally of both: event counts by kind, the wall searches and
//! hits, and the deepest overlapped collision.

use serde::{Deserialize, Serialize};

use super::counters::Counters;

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
