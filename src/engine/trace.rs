//! What each event reads and writes, for the sector engine's cost model (issue 21).
//!
//! `Engine::step_traced` runs one serial event and names the items it read and wrote: a
//! particle's record, its neighbour list, a cell row. `perf/sectors.md` feeds such a
//! trace to a model of sectors that run ahead of each other by a lag and must undo what a
//! late write from a neighbour proves wrong.

use super::Engine;
use super::cells::CellGrid;
use super::event::{Cause, NO_PARTNER, Processed};
use super::flight::FreeFlight;
use super::observer::Observer;
use super::pair_law::PairLaw;
use super::prediction::Kernels;
use super::queue::EventQueue;
use super::serial::World;
use super::shell_lists;
use super::walls::Walls;

/// An item an event touches: kind in the top bits, an external id or a cell below.
pub type Item = u64;
pub const RECORD: u64 = 0;
pub const LIST: u64 = 1;
pub const CELL: u64 = 2;

pub fn item(kind: u64, x: u32) -> Item {
    kind << 32 | x as u64
}

/// One traced event: its time, the cell of its particle when it was popped, what it did,
/// and the items it read and wrote.
#[derive(Clone, Debug, Default)]
pub struct Traced {
    pub time: f64,
    /// External id of the popped particle, its cell before and after.
    pub who: u32,
    pub cell: u32,
    pub to: u32,
    pub kind: u8,
    pub reads: Vec<Item>,
    pub writes: Vec<Item>,
}

impl<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue> Engine<F, P, W, O, Q> {
    /// One serial event, traced into `out`. False when nothing is left.
    pub fn step_traced(&mut self, out: &mut Traced) -> bool {
        let (k, world, obs) = self.parts();
        world.step_traced(&k, obs, out)
    }

    /// A trace's start (the serial loop): each particle's cell by external id, and the
    /// grid the cells index.
    pub fn cells_by_id(&self) -> (Vec<u32>, &CellGrid) {
        let store = &self.world.store;
        let mut cells = vec![0; store.particles.len()];
        for (k, p) in store.particles.iter().enumerate() {
            cells[store.ids[k] as usize] = p.cell;
        }
        (cells, &self.world.nbhd.cells)
    }
}

impl<Q: EventQueue> World<Q> {
    fn step_traced<F: FreeFlight, P: PairLaw, W: Walls, O: Observer>(
        &mut self,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        out: &mut Traced,
    ) -> bool {
        let Some((i, t)) = self.queue.pop() else {
            return false;
        };
        out.reads.clear();
        out.writes.clear();
        out.time = t;
        out.cell = self.store.particles[i as usize].cell;
        out.who = self.store.ids[i as usize];
        let ev = self.store.events[i as usize];
        let fallbacks = self.tallies.counters.stale_fallbacks;
        let old_list: Vec<u32> = self
            .nbhd
            .lists
            .of(i)
            .iter()
            .map(|&e| shell_lists::unpack(e).0)
            .collect();
        let what = self.process::<F, P, W, O, false>(k, obs, i, t);
        let id = |k: u32| self.store.ids[k as usize];
        let rec = |k: u32| item(RECORD, id(k));
        let predicted = |k: u32, reads: &mut Vec<Item>| {
            reads.push(item(LIST, id(k)));
            for &e in self.nbhd.lists.of(k) {
                reads.push(rec(shell_lists::unpack(e).0));
            }
        };
        match what {
            Processed::Pair(a, b) => {
                out.kind = 0;
                out.writes.extend([rec(a), rec(b)]);
                out.reads.extend([rec(a), rec(b)]);
                predicted(a, &mut out.reads);
                predicted(b, &mut out.reads);
            }
            Processed::Stale(a) => {
                out.kind = 1;
                out.writes.push(rec(a));
                out.reads.extend([rec(a), rec(ev.partner)]);
                if ev.runner_up.partner != NO_PARTNER {
                    out.reads.push(rec(ev.runner_up.partner));
                }
                if self.tallies.counters.stale_fallbacks == fallbacks {
                    predicted(a, &mut out.reads);
                }
            }
            Processed::Shell(a) => {
                out.kind = 2;
                let to = self.store.particles[a as usize].cell;
                out.writes.extend([
                    rec(a),
                    item(LIST, id(a)),
                    item(CELL, out.cell),
                    item(CELL, to),
                ]);
                let new: Vec<u32> = self
                    .nbhd
                    .lists
                    .of(a)
                    .iter()
                    .map(|&e| shell_lists::unpack(e).0)
                    .collect();
                for &j in old_list.iter().filter(|j| !new.contains(j)) {
                    out.writes.push(item(LIST, id(j)));
                }
                for &j in new.iter().filter(|j| !old_list.contains(j)) {
                    out.writes.push(item(LIST, id(j)));
                }
                out.reads.push(rec(a));
                self.nbhd
                    .cells
                    .for_each_neighbour_row_of(to, |c, _, _, _| out.reads.push(item(CELL, c)));
                predicted(a, &mut out.reads);
            }
            Processed::Wall(a, _) => {
                out.kind = 3;
                out.writes.push(rec(a));
                out.reads.push(rec(a));
                predicted(a, &mut out.reads);
            }
        }
        debug_assert!(ev.cause != Cause::None);
        out.to = self.store.particles[i as usize].cell;
        true
    }
}
