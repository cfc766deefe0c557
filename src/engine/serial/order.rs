//! The order of the records in memory, and when to renew it (issue 32, item 3).
//!
//! The engine stores its particles sorted by cell when it is built, so that a sphere's
//! listed partners lie near it in memory. Particles wander, and the records stay where
//! they were: after enough motion a scan's partners are scattered over the tables (the
//! records, events, lists, centres and calendar nodes) and each costs a cache and TLB
//! miss of its own. At large N the serial loop therefore renumbers the particles along a
//! space-filling curve (Morton order of their shell centres' cells) when a measured
//! criterion says that the order has decayed, as LAMMPS's `atom_modify sort` and
//! HOOMD's sorter do on a fixed period.
//!
//! Renumbering is a relabelling and nothing else (`World::renumber`): every table is
//! permuted and every stored index renamed in place, with the cell rows' and the lists'
//! orders kept, and ties in the calendar go by stable id. The events that follow are
//! the same computation under new names: the results, the hash included, are those of
//! a run that never renumbers (`tests/suite/order.rs`).
//!
//! The criterion: the mean distance in memory, in records, between a particle and its
//! listed partners (`spread`), against what it was right after the last sort. It costs
//! one pass over the lists (a few milliseconds at N = 10⁶) and is looked at every
//! `CHECK_EVERY` events per particle.

use super::neighbourhood::Neighbourhood;

/// Below this many particles the tables stay in the caches: no watch.
pub const RENUMBER_ABOVE: usize = 100_000;

/// Events per particle between two looks at the spread.
pub const CHECK_EVERY: u64 = 16;

/// Renumber when the spread has grown by this factor since the last sort.
pub const DECAYED: f64 = 1.5;

/// The watch over the order of a large serial world.
#[derive(Clone, Copy, Debug)]
pub struct OrderWatch {
    /// The spread right after the last sort (or the build's).
    pub fresh: f64,
    /// The event count of the next look.
    pub next_look: u64,
    /// How many times the world was renumbered.
    pub renumbered: u64,
}

impl OrderWatch {
    /// A watch for a world of `n` particles whose spread is `fresh` after `events`
    /// events.
    pub fn new(n: usize, fresh: f64, events: u64) -> Self {
        let mut w = OrderWatch {
            fresh,
            next_look: 0,
            renumbered: 0,
        };
        w.looked(n, events);
        w
    }

    /// Set the next look, [`CHECK_EVERY`] events per particle after `events`.
    pub fn looked(&mut self, n: usize, events: u64) {
        self.next_look = events + CHECK_EVERY * n as u64;
    }
}

/// The mean of |i − j| over every list entry (i listing j): how far, in records, a
/// sphere's partners lie from it in memory.
pub fn spread(nbhd: &Neighbourhood) -> f64 {
    let n = nbhd.centres.len() as u32;
    let (mut sum, mut count) = (0u64, 0u64);
    for i in 0..n {
        for &e in nbhd.lists.of(i) {
            sum += (e & super::shell_lists::INDEX_MASK).abs_diff(i) as u64;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        sum as f64 / count as f64
    }
}

/// The Morton code of a cell's coordinates (each below 2²¹): the bits interleaved, so
/// that cells close along the curve are close in space.
pub fn morton(c: [u32; 3]) -> u64 {
    // Spread the low 21 bits of x two zeros apart.
    fn spread3(x: u32) -> u64 {
        let mut x = x as u64 & 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        x = (x | x << 2) & 0x1249249249249249;
        x
    }
    spread3(c[0]) | spread3(c[1]) << 1 | spread3(c[2]) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_the_bits() {
        assert_eq!(morton([1, 0, 0]), 1);
        assert_eq!(morton([0, 1, 0]), 2);
        assert_eq!(morton([0, 0, 1]), 4);
        assert_eq!(morton([3, 0, 0]), 0b1001);
        assert_eq!(morton([0x1f_ffff, 0x1f_ffff, 0x1f_ffff]), (1u64 << 63) - 1);
        // Within each 2×2×2 block the eight cells come in a row.
        let mut codes: Vec<u64> = (0..8)
            .map(|k| morton([k & 1, k >> 1 & 1, k >> 2 & 1]))
            .collect();
        codes.sort();
        assert_eq!(codes, (0..8).collect::<Vec<_>>());
    }
}
