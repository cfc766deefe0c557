//! What a sector counts as it runs (the serial loop is one sector), with a `merge` that
//! adds two tallies into the tally of both: event counts by kind (`Counters`, what every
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

/// What one event counted, small enough to keep per journal entry: the counts by kind
/// (an event adds at most two to any), the wall searches, and an overlap if there was one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TallyDelta {
    counts: [u8; 12],
    searches: u32,
    iterations: u32,
    deepest: Option<Deepest>,
}

impl TallyDelta {
    /// The delta of a tally that started from zero.
    pub fn of(t: &Tallies) -> TallyDelta {
        let c = &t.counters;
        let n = |x: u64| x as u8;
        TallyDelta {
            counts: [
                n(c.events),
                n(c.pair),
                n(c.shell),
                n(c.wall),
                n(c.wall_rechecks),
                n(c.stale),
                n(c.stale_fallbacks),
                n(c.overlapped_collisions),
                n(c.roundoff_separations),
                n(t.walls.hits[0]),
                n(t.walls.hits[1]),
                n(t.walls.hits[2]),
            ],
            searches: t.walls.searches as u32,
            iterations: t.walls.iterations as u32,
            deepest: (c.overlapped_collisions > 0).then_some(t.deepest),
        }
    }

    /// Add this delta into `t`.
    pub fn add_to(&self, t: &mut Tallies) {
        let [e, p, sh, w, r, st, f, o, ro, h0, h1, h2] = self.counts.map(u64::from);
        let c = &mut t.counters;
        c.events += e;
        c.pair += p;
        c.shell += sh;
        c.wall += w;
        c.wall_rechecks += r;
        c.stale += st;
        c.stale_fallbacks += f;
        c.overlapped_collisions += o;
        c.roundoff_separations += ro;
        t.walls.hits[0] += h0;
        t.walls.hits[1] += h1;
        t.walls.hits[2] += h2;
        t.walls.searches += self.searches as u64;
        t.walls.iterations += self.iterations as u64;
    }

    /// Fold an overlap this delta found into `t`'s deepest.
    pub fn add_overlap_to(&self, t: &mut Tallies) {
        if let Some(d) = self.deepest {
            let mut one = Tallies::default();
            one.counters.overlap_max = d.depth;
            one.deepest = d;
            let mut merged = *t;
            merged.merge(&one);
            // `merge` added the counts of `one`, which are zero but for the overlap.
            t.counters.overlap_max = merged.counters.overlap_max;
            t.deepest = merged.deepest;
        }
    }

    /// Whether this delta found an overlap.
    pub fn overlapped(&self) -> bool {
        self.deepest.is_some()
    }

    /// Take this delta's counts back out of `t` (an undone entry; an overlap it found
    /// stays in `t`'s deepest, so overlaps are taken from the entries at commit).
    pub fn take_from(&self, t: &mut Tallies) {
        let [e, p, sh, w, r, st, f, o, ro, h0, h1, h2] = self.counts.map(u64::from);
        let c = &mut t.counters;
        c.events -= e;
        c.pair -= p;
        c.shell -= sh;
        c.wall -= w;
        c.wall_rechecks -= r;
        c.stale -= st;
        c.stale_fallbacks -= f;
        c.overlapped_collisions -= o;
        c.roundoff_separations -= ro;
        t.walls.hits[0] -= h0;
        t.walls.hits[1] -= h1;
        t.walls.hits[2] -= h2;
        t.walls.searches -= self.searches as u64;
        t.walls.iterations -= self.iterations as u64;
    }

    /// Events counted (0 or 1).
    pub fn events(&self) -> u64 {
        self.counts[0] as u64
    }
}

impl Tallies {
    /// Add these live counts into `t` (the counts only; see `TallyDelta::add_overlap_to`).
    pub fn fold_into(&self, t: &mut Tallies) {
        let mut counts = *self;
        counts.deepest = Deepest::default();
        counts.counters.overlap_max = 0.0;
        let (max, deepest) = (t.counters.overlap_max, t.deepest);
        t.merge(&counts);
        t.counters.overlap_max = max;
        t.deepest = deepest;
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
