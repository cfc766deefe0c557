//! The parallel event loop: speculation with in-order commit (after Khan & Herbordt,
//! J. Comput. Phys. 230, 6563 (2011)), in bulk-synchronous batches.
//!
//! Each batch takes the next `B` events off the queue, in the queue's order. In the
//! *speculation* phase the pool's threads compute every batch event's outcome (the
//! collision, the rebuild plan, the new predictions) from the engine as it stands, reading
//! it and writing nothing but their own buffers. In the *commit* phase one thread walks
//! the batch in order and, for each event, either writes its outcome or, when the outcome
//! may be out of date, runs the serial step instead.
//!
//! **Why the result is the serial engine's, bit for bit, whatever the thread count.** The
//! commit phase is the serial loop: it processes the globally earliest event each time.
//! The batch holds the earliest events at the batch's start; an event created during the
//! commit (a re-prediction) that comes before the next batch entry, in the queue's own
//! order of (time, index), is taken from the queue and run serially first; a batch entry
//! whose particle was rescheduled by an earlier commit no longer exists in the serial run
//! (its particle has a new event in the queue) and is skipped. What each event then does
//! is the serial step's, because an outcome is written only if nothing it read has been
//! written since the batch began: the outcome is a deterministic function of what it
//! read, the very function the serial step computes (the same kernels: `pair_collision`,
//! `plan_rebuild`, `predict`, the walls' `collide`), so equal inputs give equal bits.
//! "Written since the batch began" is tracked by stamps: every write of the commit phase
//! stamps the particles whose record, event or list row it changes and the cells whose
//! rows it changes, with the batch's number. An outcome reads the records of its
//! participants, of their list partners (predictions) and of a stale event's fallback
//! partner, the participants' lists, and for a rebuild the rows of the 27 cells around
//! the new cell; it is valid iff none of those is stamped. Nothing else is read: the wall
//! sets, the laws and the grid's layout do not change during a run, and wall searches
//! count into the outcome's own tally, which is added only when the outcome is written.
//! Ties: the batch is in the queue's order, and the merge with new events uses the same
//! order, so equal times resolve as in the serial loop. The thread count decides only who
//! computes an outcome, never what is written: the results cannot depend on it, and the
//! tests check that they do not (`tests/suite/engine_equivalence.rs`).
//!
//! Why rayon: a batch is one fork-join over a read-only borrow of the engine, the shape
//! rayon gives safely (no `unsafe`, no hand-made barriers); its workers spin briefly
//! between batches, so the fork costs microseconds. The whole loop runs inside the pool.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cells::CellGrid;
use super::event::{Cause, Event, NO_PARTNER, Processed};
use super::flight::FreeFlight;
use super::neighbourhood::{ListChange, Neighbourhood, Rebuild, RebuildScratch};
use super::neighbours;
use super::observer::Observer;
use super::pair_law::PairLaw;
use super::particles::{Particle, ParticleId};
use super::prediction::{Kernels, Overlay, predict};
use super::queue::EventQueue;
use super::store::Store;
use super::tallies::WallTally;
use super::walls::{WallEvent, WallHit, Walls};
use super::{Engine, EngineKind, PairResult, RUNAWAY_WINDOW, Stop, pair_collision};

/// What the batched loop did: events taken in batches, their outcomes written as
/// computed or recomputed serially, batch entries found void, events run inline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BatchStats {
    pub batches: u64,
    /// Events whose outcome was computed in parallel.
    pub speculated: u64,
    /// Of those, written as computed.
    pub committed: u64,
    /// Recomputed serially: something they read had been written.
    pub invalid: u64,
    /// Batch entries whose particle an earlier event of the batch had rescheduled.
    pub void: u64,
    /// Events created during a commit and run at once (earlier than the next entry).
    pub inline: u64,
    /// Committed events that involved two sectors: a pair across a border, a rebuild
    /// that edits lists or moves the particle across one.
    pub cross_sector: u64,
    /// Wall seconds in the speculation and the commit phases.
    pub speculate_seconds: f64,
    pub commit_seconds: f64,
}

/// The stamps of the commit phase: which particles and cells the current batch wrote. A
/// bit per particle (N/8 bytes: the validation's sixty reads per event stay in L1), and
/// the list of set bits, so a new batch clears only what the last one set.
#[derive(Clone, Debug)]
pub(crate) struct Stamps {
    bits: Vec<u64>,
    set: Vec<u32>,
    cells: Vec<u64>,
    cells_set: Vec<u32>,
}

impl Stamps {
    fn new(n: usize, cells: usize) -> Self {
        Stamps {
            bits: vec![0; n.div_ceil(64)],
            set: Vec::new(),
            cells: vec![0; cells.div_ceil(64)],
            cells_set: Vec::new(),
        }
    }

    /// A new batch: nothing is stamped.
    fn next_batch(&mut self) {
        for &i in &self.set {
            self.bits[(i >> 6) as usize] = 0;
        }
        for &c in &self.cells_set {
            self.cells[(c >> 6) as usize] = 0;
        }
        self.set.clear();
        self.cells_set.clear();
    }

    #[inline(always)]
    fn particle(&mut self, i: u32) {
        self.bits[(i >> 6) as usize] |= 1 << (i & 63);
        self.set.push(i);
    }

    #[inline(always)]
    fn cell(&mut self, c: u32) {
        self.cells[(c >> 6) as usize] |= 1 << (c & 63);
        self.cells_set.push(c);
    }

    #[inline(always)]
    fn written(&self, i: u32) -> bool {
        self.bits[(i >> 6) as usize] >> (i & 63) & 1 != 0
    }

    #[inline(always)]
    fn cell_written(&self, c: u32) -> bool {
        self.cells[(c >> 6) as usize] >> (c & 63) & 1 != 0
    }
}

/// The thread pool and the batches' buffers.
pub(crate) struct Parallel {
    pool: std::sync::Arc<rayon::ThreadPool>,
    threads: usize,
    batch: usize,
    entries: Vec<(u32, f64)>,
    chunks: Vec<Chunk>,
    /// Which chunk computes each batch entry (its sector's thread).
    owner: Vec<u32>,
    layout: Sectors,
    pub(crate) stats: BatchStats,
}

/// The sectors: blocks of whole cells of the horizontal plane, `sx × sy` of them, as
/// square as the grid allows, at least the number asked for. They depend on the system
/// (its grid) and the request, never on the thread count; a thread computes the outcomes
/// of the events in its run of consecutive sectors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sectors {
    dims: [u32; 3],
    sx: u32,
    sy: u32,
}

impl Sectors {
    pub fn new(dims: [u32; 3], at_least: usize) -> Sectors {
        let k = at_least.max(1) as u32;
        // The most square split with sx · sy ≥ k, neither side finer than the cells.
        let (mut best, mut sx, mut sy) = (u32::MAX, k.min(dims[0]).max(1), 1);
        for a in 1..=k.min(dims[0]) {
            let b = k.div_ceil(a);
            if b > dims[1] {
                continue;
            }
            let waste = a * b - k + a.abs_diff(b);
            if waste < best {
                (best, sx, sy) = (waste, a, b);
            }
        }
        Sectors { dims, sx, sy }
    }

    pub fn count(&self) -> usize {
        (self.sx * self.sy) as usize
    }

    /// The sector of a cell with coordinates `k`.
    #[inline]
    pub fn of(&self, k: [u32; 3]) -> u32 {
        let x = (k[0] as u64 * self.sx as u64 / self.dims[0] as u64) as u32;
        let y = (k[1] as u64 * self.sy as u64 / self.dims[1] as u64) as u32;
        x + self.sx * y
    }
}

/// One thread's share of a batch: its workspace and its outcomes.
struct Chunk {
    scratch: RebuildScratch,
    /// Indices into the batch of the entries this chunk computes.
    picks: Vec<u32>,
    outcomes: Vec<Outcome>,
    lists: Vec<u32>,
    changes: Vec<ListChange>,
}

/// A batch event's outcome as the serial step would write it.
#[derive(Clone, Copy, Debug)]
struct Outcome {
    /// Its particle's record after the event, and its next event.
    pi: Particle,
    ev_i: Event,
    /// The wall searches its predictions made.
    walls: WallTally,
    kind: Kind,
}

// Outcomes live in reused vectors, one batch at a time: boxing the pair variant would
// allocate per event.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
enum Kind {
    Pair {
        j: u32,
        r: PairResult,
        ev_j: Event,
    },
    Stale {
        fallback: bool,
    },
    Shell {
        plan: Rebuild,
        list: (u32, u32),
        changes: (u32, u32),
    },
    Wall {
        spin: DVec3,
        hit: Option<WallHit>,
    },
}

impl Parallel {
    pub(crate) fn new(
        threads: usize,
        batch: usize,
        n: usize,
        layout: Sectors,
    ) -> Result<Self, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|k| format!("panflow-engine-{k}"))
            .build()
            .map_err(|e| format!("starting {threads} engine threads: {e}"))?;
        Ok(Parallel {
            pool: std::sync::Arc::new(pool),
            threads,
            batch,
            entries: Vec::with_capacity(batch),
            chunks: (0..threads)
                .map(|_| Chunk {
                    scratch: RebuildScratch::new(n),
                    picks: Vec::new(),
                    outcomes: Vec::new(),
                    lists: Vec::new(),
                    changes: Vec::new(),
                })
                .collect(),
            owner: Vec::with_capacity(batch),
            layout,
            stats: BatchStats::default(),
        })
    }

    pub(crate) fn threads(&self) -> usize {
        self.threads
    }

    pub(crate) fn bytes(&self) -> usize {
        self.chunks.iter().map(|c| c.scratch.bytes()).sum()
    }

    /// CPU seconds the pool's threads have used since they started.
    fn cpu_seconds(&self) -> f64 {
        self.pool
            .broadcast(|_| crate::io::resources::thread_cpu_seconds())
            .iter()
            .sum()
    }
}

/// Batch size: large enough that a fork-join is a small part of a batch, small enough
/// that few outcomes find their inputs written (each of the `B` events writes about
/// three particles and reads about sixty: at `B = N/256` about one in ten finds one).
pub(crate) fn batch_size(n: usize) -> usize {
    (n / 256).clamp(32, 1024)
}

impl<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue> Engine<F, P, W, O, Q> {
    /// Run this engine's loop on the sector path: the batched loop over at least
    /// `sectors` sectors on `threads` threads (0: all cores). `sectors` ≤ 1 (or the
    /// reference engine) is the serial loop.
    pub fn set_parallel(&mut self, sectors: usize, threads: usize) -> Result<(), String> {
        if sectors <= 1 || self.kind == EngineKind::Reference {
            self.parallel = None;
            self.stamps = None;
            return Ok(());
        }
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        let n = self.len();
        let layout = Sectors::new(self.nbhd.cells.dims(), sectors);
        self.parallel = Some(Box::new(Parallel::new(threads, batch_size(n), n, layout)?));
        self.stamps = Some(Stamps::new(n, self.nbhd.cells.n_cells()));
        Ok(())
    }

    /// Sectors of the sector path (1 on the serial path).
    pub fn sectors(&self) -> usize {
        self.parallel.as_ref().map_or(1, |p| p.layout.count())
    }

    /// Threads the loop runs on.
    pub fn threads(&self) -> usize {
        self.parallel.as_ref().map_or(1, |p| p.threads())
    }

    /// CPU seconds of the sector path's threads since the engine was built (0 on the
    /// serial path, where the caller's thread does the work).
    pub fn pool_cpu_seconds(&self) -> f64 {
        self.parallel.as_ref().map_or(0.0, |p| p.cpu_seconds())
    }

    /// What the batched loop did so far (zeros on one thread).
    pub fn batch_stats(&self) -> BatchStats {
        self.parallel.as_ref().map(|p| p.stats).unwrap_or_default()
    }

    #[inline(always)]
    pub(crate) fn stamp(&mut self, i: u32) {
        if let Some(s) = self.stamps.as_mut() {
            s.particle(i);
        }
    }

    /// Stamp what a rebuild writes: the partners whose rows change and the two cells.
    pub(crate) fn stamp_rebuild(&mut self, r: Rebuild) {
        if let Some(s) = self.stamps.as_mut() {
            for c in self.scratch.changes() {
                s.particle(c.partner());
            }
            s.cell(r.from);
            s.cell(r.to);
        }
    }

    /// [`Engine::run_until`] in batches on the pool (lazy engine, two or more threads).
    pub(crate) fn run_batched(&mut self, t_end: f64, max_events: u64) -> Stop {
        let mut par = self.parallel.take().expect("a pool");
        let pool = par.pool.clone();
        let stop = pool.install(|| self.batches(&mut par, t_end, max_events));
        self.parallel = Some(par);
        stop
    }

    fn batches(&mut self, par: &mut Parallel, t_end: f64, max_events: u64) -> Stop {
        let mut done = 0u64;
        loop {
            // Take the batch: the next events up to t_end, within the event budget.
            par.entries.clear();
            let room = (max_events - done).min(par.batch as u64) as usize;
            while par.entries.len() < room {
                match self.queue.peek() {
                    Some((i, t)) if t <= t_end => {
                        self.queue.pop();
                        par.entries.push((i, t));
                    }
                    _ => break,
                }
            }
            if par.entries.is_empty() {
                if done >= max_events {
                    return Stop::Events;
                }
                return match self.queue.peek() {
                    None => {
                        if t_end.is_finite() {
                            self.time = self.time.max(t_end);
                        }
                        Stop::Exhausted
                    }
                    Some(_) => {
                        self.time = t_end;
                        Stop::Time
                    }
                };
            }
            par.stats.batches += 1;
            let t0 = std::time::Instant::now();
            self.speculate(par);
            let t1 = std::time::Instant::now();
            self.stamps.as_mut().expect("stamps").next_batch();
            let stop = self.commit(par, &mut done, max_events);
            par.stats.speculate_seconds += (t1 - t0).as_secs_f64();
            par.stats.commit_seconds += t1.elapsed().as_secs_f64();
            if let Some(stop) = stop {
                return stop;
            }
        }
    }

    /// Every batch entry's outcome, computed on the pool from the engine as it stands.
    fn speculate(&self, par: &mut Parallel) {
        let (threads, sectors) = (par.threads as u64, par.layout.count() as u64);
        par.owner.clear();
        for c in &mut par.chunks {
            c.picks.clear();
        }
        for (k, &(i, _)) in par.entries.iter().enumerate() {
            let cell = self.store.particles[i as usize].cell;
            let sector = par.layout.of(self.nbhd.cells.coords(cell)) as u64;
            let owner = (sector * threads / sectors) as u32;
            par.owner.push(owner);
            par.chunks[owner as usize].picks.push(k as u32);
        }
        par.stats.speculated += par.entries.len() as u64;
        let view = View {
            k: Kernels {
                flight: self.flight,
                law: self.law,
                walls: &self.walls,
            },
            store: &self.store,
            nbhd: &self.nbhd,
            cells: &self.nbhd.cells,
            prefetch: self.prefetch_partners,
        };
        let entries = &par.entries;
        par.chunks.par_iter_mut().for_each(|c| {
            c.outcomes.clear();
            c.lists.clear();
            c.changes.clear();
            for n in 0..c.picks.len() {
                // Software pipelining as in the serial loop: the next entry's records
                // load while this one is computed.
                if let Some(&next) = c.picks.get(n + 1) {
                    view.prefetch_records_of(entries[next as usize].0);
                }
                let (i, t) = entries[c.picks[n] as usize];
                let o = view.outcome(i, t, c);
                c.outcomes.push(o);
            }
        });
    }

    /// Walk the batch in order: merge in earlier new events, skip void entries, write
    /// valid outcomes, recompute the others. `Some(stop)` ends the run here.
    fn commit(&mut self, par: &mut Parallel, done: &mut u64, max_events: u64) -> Option<Stop> {
        let mut next_of = vec![0usize; par.threads];
        let n_entries = par.entries.len();
        for k in 0..n_entries {
            let (i, t) = par.entries[k];
            let owner = par.owner[k] as usize;
            let slot = next_of[owner];
            next_of[owner] += 1;
            // New events that come first, in the queue's own order (time, then index).
            while let Some((q, tq)) = self.queue.peek()
                && (tq < t || (tq == t && q < i))
            {
                if *done >= max_events {
                    self.requeue(par, k);
                    return Some(Stop::Events);
                }
                self.queue.pop();
                par.stats.inline += 1;
                self.process::<false, true>(q, tq);
                *done += 1;
                if self.runaway_due() {
                    self.requeue(par, k);
                    return Some(Stop::Runaway);
                }
            }
            if *done >= max_events {
                self.requeue(par, k);
                return Some(Stop::Events);
            }
            // Rescheduled by an earlier event of this batch: not an event any more (only
            // a written particle can have been; the stamp spares the queue lookup).
            if self.stamps.as_ref().expect("stamps").written(i) && self.queue.time_of(i).is_finite()
            {
                par.stats.void += 1;
                continue;
            }
            let c = &par.chunks[owner];
            let o = &c.outcomes[slot];
            if self.valid(i, o, c) {
                par.stats.committed += 1;
                if self.crosses(par, i, o, c) {
                    par.stats.cross_sector += 1;
                }
                self.write(i, t, o, c);
            } else {
                par.stats.invalid += 1;
                self.process::<false, true>(i, t);
            }
            *done += 1;
            if self.runaway_due() {
                self.requeue(par, k + 1);
                return Some(Stop::Runaway);
            }
        }
        None
    }

    /// Whether the runaway watch, due after every `RUNAWAY_WINDOW` events as in the
    /// serial loop, finds a runaway now.
    fn runaway_due(&mut self) -> bool {
        self.tallies.counters.events & (RUNAWAY_WINDOW - 1) == 0 && self.runaway()
    }

    /// Put the batch's entries from `k` on back into the queue (the run stops here).
    fn requeue(&mut self, par: &Parallel, k: usize) {
        for &(i, t) in &par.entries[k..] {
            if !self.queue.time_of(i).is_finite() {
                self.queue.schedule(i, t);
            }
        }
    }

    /// Whether a written outcome involves two sectors (a pair across a border, a
    /// rebuild editing another sector's lists or moving the particle into one).
    fn crosses(&self, par: &Parallel, i: u32, o: &Outcome, c: &Chunk) -> bool {
        let sector = |p: u32| {
            let cell = self.store.particles[p as usize].cell;
            par.layout.of(self.nbhd.cells.coords(cell))
        };
        let home = sector(i);
        match o.kind {
            Kind::Pair { j, .. } => sector(j) != home,
            Kind::Shell { plan, changes, .. } => {
                let coords = |cell| par.layout.of(self.nbhd.cells.coords(cell));
                coords(plan.to) != coords(plan.from)
                    || c.changes[changes.0 as usize..changes.1 as usize]
                        .iter()
                        .any(|ch| sector(ch.partner()) != home)
            }
            _ => false,
        }
    }

    /// Whether nothing the outcome read has been written in this batch.
    fn valid(&self, i: u32, o: &Outcome, c: &Chunk) -> bool {
        let s = self.stamps.as_ref().expect("stamps");
        let lists_clean = |x: u32| {
            self.nbhd
                .lists
                .of(x)
                .iter()
                .all(|&e| !s.written(neighbours::unpack(e).0))
        };
        if s.written(i) {
            return false;
        }
        let ev = self.store.events[i as usize];
        match o.kind {
            Kind::Pair { j, .. } => !s.written(j) && lists_clean(i) && lists_clean(j),
            Kind::Stale { fallback } => {
                let alt = ev.alt.partner;
                !s.written(ev.partner)
                    && (alt == NO_PARTNER || !s.written(alt))
                    && (fallback || lists_clean(i))
            }
            Kind::Shell { plan, list, .. } => {
                let mut clean = true;
                self.nbhd
                    .cells
                    .for_each_neighbour_row_of(plan.to, |cell, _, _, _| {
                        clean &= !s.cell_written(cell);
                    });
                clean
                    && c.lists[list.0 as usize..list.1 as usize]
                        .iter()
                        .all(|&e| !s.written(neighbours::unpack(e).0))
            }
            Kind::Wall { .. } => lists_clean(i),
        }
    }

    /// Write an outcome as the serial step would have written it.
    fn write(&mut self, i: u32, t: f64, o: &Outcome, c: &Chunk) {
        let iu = i as usize;
        if t < self.time {
            self.note_time_reversal(i, t);
        }
        self.time = t;
        self.tallies.counters.events += 1;
        self.tallies.walls.merge(&o.walls);
        self.stamp(i);
        let what = match o.kind {
            Kind::Pair { j, r, ev_j } => {
                self.stamp(j);
                self.apply_pair(i, j, t, &r);
                self.store.events[iu] = o.ev_i;
                self.queue.schedule(i, o.ev_i.time);
                self.store.events[j as usize] = ev_j;
                self.queue.schedule(j, ev_j.time);
                Processed::Pair(i, j)
            }
            Kind::Stale { fallback } => {
                self.tallies.counters.stale += 1;
                if fallback {
                    self.tallies.counters.stale_fallbacks += 1;
                }
                self.store.particles[iu] = o.pi;
                self.store.events[iu] = o.ev_i;
                self.queue.schedule(i, o.ev_i.time);
                Processed::Stale(i)
            }
            Kind::Shell {
                plan,
                list,
                changes,
            } => {
                let changes = &c.changes[changes.0 as usize..changes.1 as usize];
                if let Some(s) = self.stamps.as_mut() {
                    for ch in changes {
                        s.particle(ch.partner());
                    }
                    s.cell(plan.from);
                    s.cell(plan.to);
                }
                let list = &c.lists[list.0 as usize..list.1 as usize];
                self.nbhd.apply_planned(i, plan, list, changes);
                self.store.particles[iu] = o.pi;
                self.tallies.counters.shell += 1;
                self.store.events[iu] = o.ev_i;
                self.queue.schedule(i, o.ev_i.time);
                Processed::Shell(i)
            }
            Kind::Wall { spin, hit } => {
                let wall = self.store.events[iu].aux;
                self.store.particles[iu] = o.pi;
                if P::SPIN {
                    self.store.spins[iu] = spin;
                }
                match hit {
                    Some(h) => {
                        self.tallies.counters.wall += 1;
                        if let Some(c) = self.tallies.walls.hits.get_mut(h.wall as usize) {
                            *c += 1;
                        }
                        if self.walls.in_tc_model(wall) {
                            self.store.touch(i, t);
                        }
                        let p = &self.store.particles[iu];
                        let event = WallEvent {
                            time: t,
                            id: self.store.ids[iu],
                            pos: p.pos,
                            vel: p.vel,
                            hit: h,
                        };
                        self.observer.wall(&event);
                    }
                    None => self.tallies.counters.wall_rechecks += 1,
                }
                self.store.events[iu] = o.ev_i;
                self.queue.schedule(i, o.ev_i.time);
                Processed::Wall(i, wall)
            }
        };
        if O::LOGS {
            self.log(what, t);
        }
    }
}

/// What speculation reads: the kernels, the store and the neighbourhood, shared.
struct View<'a, F, P, W> {
    k: Kernels<'a, F, P, W>,
    store: &'a Store,
    nbhd: &'a Neighbourhood,
    cells: &'a CellGrid,
    /// Whether predictions prefetch partners (large systems).
    prefetch: bool,
}

impl<F: FreeFlight, P: PairLaw, W: Walls> View<'_, F, P, W> {
    /// Hint that `i`'s records (particle, event, list) and its event partner's will be
    /// read soon.
    #[inline(always)]
    fn prefetch_records_of(&self, i: ParticleId) {
        let iu = i as usize;
        super::prefetch(&self.store.particles[iu]);
        super::prefetch(&self.store.events[iu]);
        super::prefetch(self.nbhd.list(i).as_ptr());
        if self.prefetch {
            super::prefetch(&self.nbhd.centres[iu]);
            let j = self.store.events[iu].partner;
            if j != NO_PARTNER {
                super::prefetch(&self.store.particles[j as usize]);
                super::prefetch(self.nbhd.list(j).as_ptr());
            }
        }
    }

    /// The outcome of `i`'s event at `t`, as `Engine::process` would write it now.
    fn outcome(&self, i: ParticleId, t: f64, c: &mut Chunk) -> Outcome {
        let store = self.store;
        let iu = i as usize;
        let ev = store.events[iu];
        let mut walls = WallTally::default();
        let advanced = |p: Particle| {
            let dt = t - p.time;
            Particle {
                pos: self.k.flight.position(p.pos, p.vel, dt),
                vel: self.k.flight.velocity(p.vel, dt),
                time: t,
                ..p
            }
        };
        let alone = |pi: Particle, centre: DVec3, list: &[u32], walls: &mut WallTally| {
            let records = Overlay {
                base: &store.particles,
                a: (i, pi),
                b: (NO_PARTNER, pi),
            };
            predict(
                &self.k,
                &records,
                self.nbhd,
                i,
                centre,
                list,
                t,
                self.prefetch,
                walls,
            )
        };
        match ev.cause {
            Cause::Pair => {
                let j = ev.partner;
                if store.particles[j as usize].counter != ev.partner_counter {
                    let pi = advanced(store.particles[iu]);
                    let alt = ev.alt.partner;
                    let alt_counter =
                        (alt != NO_PARTNER).then(|| store.particles[alt as usize].counter);
                    let (ev_i, fallback) = match ev.fallback(alt_counter) {
                        Some(next) => (next, true),
                        None => (
                            alone(pi, self.nbhd.centre(i), self.nbhd.list(i), &mut walls),
                            false,
                        ),
                    };
                    return Outcome {
                        pi,
                        ev_i,
                        walls,
                        kind: Kind::Stale { fallback },
                    };
                }
                let r = pair_collision(self.k.flight, self.k.law, self.cells, store, i, j, t);
                let records = Overlay {
                    base: &store.particles,
                    a: (i, r.pi),
                    b: (j, r.pj),
                };
                // Both partners re-predicted over the overlay, i first as the serial loop.
                let mut next = |k: u32| {
                    predict(
                        &self.k,
                        &records,
                        self.nbhd,
                        k,
                        self.nbhd.centre(k),
                        self.nbhd.list(k),
                        t,
                        self.prefetch,
                        &mut walls,
                    )
                };
                let ev_i = next(i);
                let ev_j = next(j);
                Outcome {
                    pi: r.pi,
                    ev_i,
                    walls,
                    kind: Kind::Pair { j, r, ev_j },
                }
            }
            Cause::Shell => {
                let mut pi = advanced(store.particles[iu]);
                let plan =
                    self.nbhd
                        .plan_rebuild(i, pi.pos, pi.cell, self.prefetch, &mut c.scratch);
                pi.pos = plan.centre;
                pi.cell = plan.to;
                let list = (c.lists.len() as u32, 0);
                c.lists.extend_from_slice(c.scratch.list());
                let list = (list.0, c.lists.len() as u32);
                let changes = (c.changes.len() as u32, 0);
                c.changes.extend_from_slice(c.scratch.changes());
                let changes = (changes.0, c.changes.len() as u32);
                let ev_i = alone(
                    pi,
                    plan.centre,
                    &c.lists[list.0 as usize..list.1 as usize],
                    &mut walls,
                );
                Outcome {
                    pi,
                    ev_i,
                    walls,
                    kind: Kind::Shell {
                        plan,
                        list,
                        changes,
                    },
                }
            }
            Cause::Wall => {
                let mut pi = advanced(store.particles[iu]);
                let recent = store.recent_contact(i, t);
                let mut spin = store.spin(i);
                let hit = self.k.walls.collide(&mut pi, &mut spin, ev.aux, t, recent);
                if hit.is_some() {
                    pi.counter = pi.counter.wrapping_add(1);
                }
                let ev_i = alone(pi, self.nbhd.centre(i), self.nbhd.list(i), &mut walls);
                Outcome {
                    pi,
                    ev_i,
                    walls,
                    kind: Kind::Wall { spin, hit },
                }
            }
            Cause::None => unreachable!("a never-event was popped"),
        }
    }
}
