//! The serial core: particles with lazy local times, a cell grid, a queue of one event
//! per particle, and the loop pop → advance the participants → resolve → re-predict.
//!
//! Its parts each own one thing: the particle store (`store.rs`: records, spins, TC
//! memory, events, ids), the neighbourhood (`neighbourhood.rs`: cells, lists, centres;
//! a rebuild is planned, then applied), the event queue behind a trait (`queue.rs`,
//! the bucketed `Calendar` and an exact reference queue), prediction as a function of
//! store, neighbourhood and time (`prediction.rs`), the tallies with their merge
//! (`tallies.rs`) and the observers the loop reports to (`observer.rs`, `()` for none).
//! [`World`] here holds them, and its [`World::process`] states the rules of the four
//! kinds of event (pair, stale, shell, wall) once, for every caller of the loop.
//!
//! The core knows nothing of sectors: a caller that cuts the calendar (the sector engine
//! of `engine/sectors`) bounds the loop and hears of each event through a [`LoopHook`];
//! the serial path's hook is `()`, which inlines to nothing (`tests/suite/layers.rs`
//! checks that nothing here names the sector engine or the engine above it).

pub mod calendar;
pub mod cell_lanes;
pub mod cells;
pub mod error;
pub mod event;
pub mod flight;
pub mod lanes;
pub mod neighbourhood;
pub mod observer;
pub mod order;
pub mod pair_law;
pub mod prediction;
pub mod queue;
pub mod shell_lists;
pub mod slots;
pub mod store;
pub mod tallies;
pub mod walls;

use glam::DVec3;

use crate::state::State;
use error::{EngineError, Fault};
use event::{Cause, Event, LogEntry, NO_PARTNER, ParticleId, Processed};
use flight::FreeFlight;
use neighbourhood::{Neighbourhood, RebuildScratch};
use observer::Observer;
use pair_law::PairLaw;
use prediction::{Kernels, prefetch_partners};
use queue::EventQueue;
use store::{Particle, Store};
use tallies::{Deepest, Tallies};
use walls::{WallEvent, Walls};

/// Tuning of the calendar; zero means "choose from the initial state".
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueueParams {
    pub n_buckets: usize,
    pub bucket_width: f64,
    pub events_per_bucket: f64,
}

impl Default for QueueParams {
    fn default() -> Self {
        QueueParams {
            n_buckets: 0,
            bucket_width: 0.0,
            events_per_bucket: DEFAULT_EVENTS_PER_BUCKET,
        }
    }
}

impl QueueParams {
    /// The buckets of a calendar for `entries` entries: `n_buckets`, or by default one
    /// per entry, [`BUCKETS_PER_ENTRY_LARGE`] in large systems, rounded up to a power of
    /// two.
    pub fn buckets_for(&self, entries: usize) -> usize {
        if self.n_buckets > 0 {
            return self.n_buckets;
        }
        let per = if is_large(entries) {
            BUCKETS_PER_ENTRY_LARGE
        } else {
            1
        };
        (per * entries).next_power_of_two().max(64)
    }
}

/// Calendar buckets per entry in large systems (`is_large`). With the width set for
/// [`DEFAULT_EVENTS_PER_BUCKET`], a year then spans 16 of a particle's mean times
/// between events, and 4% of the inserts land past it in the overflow (19% at one
/// bucket per entry), whose walk at each turn of the year reads one random node after
/// another from main memory. The box N = 10^6 (η = 0.45, 4·10^7 events): 4 per entry
/// ran 1.038x 1, and 8 ran 1.002x 4; the box N = 32 000 tied. The pan (N = 2 175, not
/// large) keeps one: 4 cost it 4% more instructions and ran 0.992x (perf/README.md).
pub const BUCKETS_PER_ENTRY_LARGE: usize = 4;

/// Events per calendar bucket, from the measurements in `perf/accuracy.md` and
/// `perf/README.md`: fewer mean smaller heaps (fewer instructions), more mean fewer turns
/// of the bucket and of the year; the calendar keeps two entries in its heap whatever
/// the width, so the loop's guess of the next event holds at any setting. With the
/// calendar's walk ahead through its lists, 4 beat 2 in large systems (the walks hide
/// the misses of a longer list, not the work of more turns) and tied in the pan.
pub const DEFAULT_EVENTS_PER_BUCKET: f64 = 4.0;

/// The region the particles live in: a grid over `[origin, origin + extent)`, periodic
/// or bounded per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    pub origin: DVec3,
    pub extent: DVec3,
    pub periodic: [bool; 3],
}

/// Particle tables larger than this get their partners prefetched in `predict`.
pub(crate) const PREFETCH_ABOVE_BYTES: usize = 1 << 20;

/// Whether `n` particles make a large system, whose records do not stay in L2: the
/// event loop prefetches partners (`World::prefetch_partners`), the calendar walks
/// its lists ahead (`Calendar::ahead`) and has four buckets per entry
/// (`QueueParams::buckets_for`) only then.
#[inline]
pub(crate) fn is_large(n: usize) -> bool {
    n * std::mem::size_of::<Particle>() > PREFETCH_ABOVE_BYTES
}

/// Why `run_until` returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    Time,
    Events,
    /// Nothing left to happen.
    Exhausted,
    /// The event rate diverged in vanishing simulated time (inelastic collapse, a
    /// particle chattering at rest): see the engine's `runaway_report`.
    Runaway,
}

/// Events between runaway checks (a power of two: the check is a mask).
pub(crate) const RUNAWAY_WINDOW: u64 = 1 << 22;
/// A window whose event rate exceeds the run's earlier mean rate by this factor is a
/// runaway. Healthy runs change their rate by far less (a settling pour, the onset of
/// a gas: factors of 10–100); a collapse or a stopped clock diverges without bound.
pub(crate) const RUNAWAY_FACTOR: f64 = 1e6;

/// Where the runaway watch last looked: event count and time, and the run's start time.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Watch {
    pub(crate) events: u64,
    pub(crate) time: f64,
    pub(crate) start: f64,
}

/// Hint that `p` will be read soon (a no-op where the target has no prefetch instruction).
#[inline(always)]
pub(crate) fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching is a hint; it never faults, whatever the address.
    unsafe {
        core::arch::x86_64::_mm_prefetch(p as *const i8, core::arch::x86_64::_MM_HINT_T0);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Hint that `items[k]` will be read soon: the address without a bounds check (a hint
/// never faults, and `k` is a valid index wherever it is asked). An item that may
/// straddle two cache lines (not a power of two in size within its alignment: the
/// 48-byte events, the 24-byte centres, the calendar's 32-byte nodes at 8-byte
/// alignment) is asked for by its first and its last byte.
#[inline(always)]
pub(crate) fn prefetch_at<T>(items: &[T], k: usize) {
    let p = items.as_ptr().wrapping_add(k);
    prefetch(p);
    if may_straddle::<T>() {
        prefetch((p as *const u8).wrapping_add(std::mem::size_of::<T>() - 1));
    }
}

/// Whether an item of `T` in an array may lie across a cache line's end: unless its
/// size is a power of two no larger than its alignment (a constant, folded).
const fn may_straddle<T>() -> bool {
    let (size, align) = (std::mem::size_of::<T>(), std::mem::align_of::<T>());
    size > 1 && !(size.is_power_of_two() && size <= align)
}

/// What a [`World`] is built with besides its states: the calendar's tuning, the
/// neighbour shell's half-width (contact diameters) and the TC model's contact duration
/// (0: off).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldParams {
    pub queue: QueueParams,
    pub shell: f64,
    pub contact_duration: f64,
}

/// Everything the serial loop runs over: the particles' records, the cells and lists,
/// the calendar, the clock and the tallies.
pub(crate) struct World<Q: EventQueue> {
    pub(crate) store: Store,
    pub(crate) nbhd: Neighbourhood,
    pub(crate) queue: Q,
    pub(crate) queue_params: QueueParams,
    /// Whether the loop prefetches partners' records (large systems only).
    pub(crate) prefetch_partners: bool,
    /// The rebuild plans' workspace.
    pub(crate) scratch: RebuildScratch,
    pub(crate) time: f64,
    pub(crate) tallies: Tallies,
    /// Runaway watch (see `runaway`).
    pub(crate) watch: Watch,
    /// The first broken invariant seen inside the loop (see [`World::fault`]).
    pub(crate) fault: Option<Fault>,
    /// The generation of the event being processed (see [`World::rank_for`]).
    pub(crate) generation: u32,
}

/// Why [`World::run_loop`] returned: a stop of the run, or the hook's bound (another
/// calendar holds the earlier event).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Halt {
    Stop(Stop),
    Bound,
}

/// What a caller of the serial loop adds to it: a bound on the events it may run, and a
/// look at each event after it ran. The serial loop's own hook is `()`, which does
/// nothing and inlines to nothing.
pub(crate) trait LoopHook<Q: EventQueue> {
    /// Whether the queue's head (`None`: empty) lies at or past the bound; a head that
    /// does not will run next.
    #[inline(always)]
    fn beyond_bound(&mut self, _world: &World<Q>, _head: Option<(ParticleId, f64)>) -> bool {
        false
    }
    /// After each event, with what it did.
    #[inline(always)]
    fn after(&mut self, _world: &mut World<Q>, _what: Option<Processed>) {}
}

impl<Q: EventQueue> LoopHook<Q> for () {}

impl<Q: EventQueue> World<Q> {
    /// The whole system at time `t0`: every particle gets its shell, its
    /// neighbour list and its first event. Spins are dropped when the law has none.
    pub(crate) fn build<F: FreeFlight, P: PairLaw, W: Walls>(
        k: &Kernels<F, P, W>,
        geometry: Geometry,
        states: Vec<State>,
        t0: f64,
        params: &WorldParams,
    ) -> Result<Self, EngineError> {
        let n = states.len();
        if n as u64 > shell_lists::INDEX_MASK as u64 {
            return Err(EngineError::TooManyParticles {
                n,
                limit: shell_lists::INDEX_MASK as usize,
            });
        }
        let d = k.law.max_contact();
        // Cells hold the shell reach: CellGrid's own 1e-9 relative margin on the width
        // covers shell_lists::SHELL_MARGIN. Particles are stored in cell order so that
        // neighbours sit close in memory.
        let grid = Neighbourhood::grid(geometry, d, params.shell)?;
        let mut ids: Vec<u32> = (0..n as u32).collect();
        ids.sort_by_key(|&k| grid.cell_of(grid.wrap(states[k as usize].pos)));
        let mut particles = Vec::with_capacity(n);
        let mut centres = Vec::with_capacity(n);
        let mut cell_of = Vec::with_capacity(n);
        for s in ids.iter().map(|&k| &states[k as usize]) {
            let pos = grid.wrap(s.pos);
            let mut p = Particle::new(pos, s.vel, t0);
            p.cell = grid.cell_of(pos);
            cell_of.push(p.cell);
            particles.push(p);
            centres.push(pos);
        }
        let spins = if P::SPIN {
            ids.iter().map(|&k| states[k as usize].spin).collect()
        } else {
            Vec::new()
        };
        let last_contact = if params.contact_duration > 0.0 {
            vec![f64::NEG_INFINITY; n]
        } else {
            Vec::new()
        };
        // The input is no longer needed: free it before the big tables are allocated.
        drop(states);
        drop(grid);
        let nbhd = Neighbourhood::build(geometry, d, params.shell, centres, &cell_of)?;
        let mut world = World::assemble(
            Store {
                particles,
                spins,
                last_contact,
                contact_duration: params.contact_duration,
                events: vec![Event::NEVER; n],
                ids,
            },
            nbhd,
            params.queue,
            t0,
        );
        world.rebuild_queue(k);
        Ok(world)
    }

    /// A world from its parts, with an empty queue (`rebuild_queue` or the caller
    /// schedules) and fresh tallies.
    pub(crate) fn assemble(store: Store, nbhd: Neighbourhood, queue: QueueParams, t0: f64) -> Self {
        let n = store.len();
        // Prefetching partners pays only when their records do not stay in L2 (2 MiB per
        // core here, shared with the lists and the calendar): measured in perf/pan.md.
        let prefetch_partners = is_large(n);
        World {
            store,
            nbhd,
            // A placeholder without entries; rebuild_queue lays out the real one.
            queue: Q::laid_out(0, queue, t0, 1.0),
            queue_params: queue,
            prefetch_partners,
            scratch: RebuildScratch::new(n),
            time: t0,
            tallies: Tallies::default(),
            watch: Watch {
                events: 0,
                time: t0,
                start: t0,
            },
            fault: None,
            generation: 0,
        }
    }

    /// Re-predict every event and lay out a fresh queue (after velocities were changed
    /// from outside, e.g. by a thermostat or a restart).
    pub(crate) fn rebuild_queue<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
    ) {
        let n = self.store.len();
        for i in 0..n as u32 {
            let ev = self.predict(k, i);
            self.store.events[i as usize] = ev;
        }
        let mean = self.mean_offset();
        let ids = std::mem::take(&mut self.store.ids);
        self.lay_out_queue(mean, |i| ids[i as usize] as u64);
        self.store.ids = ids;
    }

    /// The mean offset from now of the stored events that will happen.
    fn mean_offset(&self) -> f64 {
        let (sum, count) = (self.store.events.iter())
            .map(|e| e.time - self.time)
            .filter(|d| d.is_finite())
            .fold((0.0, 0usize), |(s, c), d| (s + d, c + 1));
        if count == 0 { 1.0 } else { sum / count as f64 }
    }

    /// A fresh calendar for the stored events, laid out for a mean offset `mean`, with
    /// `i`'s ties broken by `rank(i)`.
    fn lay_out_queue(&mut self, mean: f64, rank: impl Fn(u32) -> u64) {
        let n = self.store.len();
        // Free the old queue before the new one is allocated (peak memory at large N).
        self.queue = Q::laid_out(0, self.queue_params, self.time, 1.0);
        self.queue = Q::laid_out(n, self.queue_params, self.time, mean);
        for i in 0..n as u32 {
            self.queue.set_rank(i, rank(i));
            self.queue.schedule(i, self.store.events[i as usize].time);
        }
    }

    /// Relabel the particles: the new index `k` is the old `order[k]` (a permutation).
    /// Every table is permuted and every stored index renamed, with the orders of the
    /// cell rows and the lists kept and each calendar entry's time and rank carried
    /// over, so the events that follow are the same computation under new names, bit
    /// for bit (`order.rs`). Between events only.
    pub(crate) fn renumber(&mut self, order: &[u32]) {
        let n = self.store.len();
        assert_eq!(order.len(), n, "a renumbering names every particle");
        let mut new_of = vec![u32::MAX; n];
        for (k, &o) in order.iter().enumerate() {
            new_of[o as usize] = k as u32;
        }
        assert!(
            new_of.iter().all(|&k| k != u32::MAX),
            "a renumbering is a permutation"
        );
        let ranks: Vec<u64> = order.iter().map(|&o| self.queue.rank_of(o)).collect();
        self.store.renumber(order, &new_of);
        self.nbhd.renumber(order, &new_of);
        // The calendar's layout is its own affair: its order is that of (time, rank).
        let mean = self.mean_offset();
        self.lay_out_queue(mean, |k| ranks[k as usize]);
    }

    /// The particles in Morton order of their shell centres' cells (ties: as they are).
    pub(crate) fn space_filling_order(&self) -> Vec<u32> {
        let cells = &self.nbhd.cells;
        let mut keyed: Vec<(u64, u32)> = (0..self.store.len() as u32)
            .map(|i| {
                let cell = self.store.particles[i as usize].cell;
                (order::morton(cells.coords(cell)), i)
            })
            .collect();
        keyed.sort_unstable();
        keyed.into_iter().map(|(_, i)| i).collect()
    }

    /// Heap bytes held by the world's tables.
    pub(crate) fn bytes(&self) -> usize {
        self.store.bytes() + self.nbhd.bytes() + self.scratch.bytes() + self.queue.bytes()
    }

    /// Bring every particle to time `t` (changes the stored state, not the physics).
    pub(crate) fn sync_to<F: FreeFlight>(&mut self, flight: &F, t: f64) {
        self.store.advance_all(flight, t);
    }

    /// The serial loop: events with time ≤ `t_end`, at most `max_events` of them. On a
    /// time stop the clock is set to `t_end` (no event lies in between). The hook bounds
    /// it and hears of each event (`()`: nothing, at no cost; a caller that splits the
    /// calendar: another calendar's head, and the hand-over of entries to it). Returns why it
    /// stopped and the events it ran.
    pub(crate) fn run_loop<F, P, W, O, H, const REFERENCE: bool>(
        &mut self,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        max_events: u64,
        hook: &mut H,
    ) -> (Halt, u64)
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
        H: LoopHook<Q>,
    {
        let mut done = 0u64;
        loop {
            if done >= max_events {
                return (Halt::Stop(Stop::Events), done);
            }
            let head = self.queue.peek();
            if hook.beyond_bound(self, head) {
                return (Halt::Bound, done);
            }
            let first = match head {
                None => {
                    if t_end.is_finite() {
                        self.time = self.time.max(t_end);
                    }
                    return (Halt::Stop(Stop::Exhausted), done);
                }
                Some((_, t)) if t > t_end => {
                    self.time = t_end;
                    return (Halt::Stop(Stop::Time), done);
                }
                Some((i, _)) => i,
            };
            // Software pipelining: start loading the following event's records while
            // this one is processed. The first event's partner usually comes second, at
            // the same time, and the collision reschedules it: large systems skip it
            // (small ones need not wait for the load that names it).
            let partner = if self.prefetch_partners {
                self.store.events[first as usize].partner
            } else {
                NO_PARTNER
            };
            if let Some(n) = self.queue.peek_next_except(partner) {
                self.prefetch_records_of(n);
            }
            let what = self.step::<F, P, W, O, REFERENCE>(k, obs);
            hook.after(self, what);
            // Large systems: the next event's records arrived during this one; ask for
            // its listed partners, which its scan reads, for its partner's records,
            // which a pair event reads first, and for its second-best partner's record,
            // which a stale pop reads for its fallback.
            if self.prefetch_partners
                && let Some(n) = self.queue.peek_first()
            {
                prefetch_partners(&self.store.particles, self.nbhd.lists.of(n));
                let ev = &self.store.events[n as usize];
                let (j, runner_up) = (ev.partner, ev.runner_up.partner);
                if j != NO_PARTNER {
                    self.prefetch_records_of(j);
                }
                if runner_up != NO_PARTNER {
                    prefetch_at(&self.store.particles, runner_up as usize);
                }
            }
            done += 1;
            if self.tallies.counters.events & (RUNAWAY_WINDOW - 1) == 0 && self.runaway() {
                return (Halt::Stop(Stop::Runaway), done);
            }
        }
    }

    /// Whether the last window's event rate diverged: more than `RUNAWAY_FACTOR` times
    /// the run's mean rate before it, or a clock that moved by no more than a few ulps.
    pub(crate) fn runaway(&mut self) -> bool {
        let last = self.watch;
        let events = self.tallies.counters.events;
        let window = events - last.events;
        let span = self.time - last.time;
        self.watch.events = events;
        self.watch.time = self.time;
        let stopped = span <= 64.0 * f64::EPSILON * self.time.abs().max(f64::MIN_POSITIVE);
        let before = last.time - last.start;
        let diverged = last.events > 0
            && before > 0.0
            && (window as f64) * before > RUNAWAY_FACTOR * (last.events as f64) * span;
        stopped || diverged
    }

    /// One event. Returns what it did. Always inlined into the run loop: with its cold
    /// second caller (`runaway_report`) LLVM kept it out of line (+1.3% instructions).
    #[inline(always)]
    pub(crate) fn step<F, P, W, O, const REFERENCE: bool>(
        &mut self,
        k: &Kernels<F, P, W>,
        obs: &mut O,
    ) -> Option<Processed>
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let (i, t) = self.queue.pop()?;
        self.generation = (self.queue.rank_of(i) >> 32) as u32;
        Some(self.process::<F, P, W, O, REFERENCE>(k, obs, i, t))
    }

    /// The event of `i` at `t`, just popped from the queue: the rules of the four kinds.
    #[inline(always)]
    pub(crate) fn process<F, P, W, O, const REFERENCE: bool>(
        &mut self,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        i: ParticleId,
        t: f64,
    ) -> Processed
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        if t < self.time {
            self.note_time_reversal(i, t);
        }
        self.time = t;
        if REFERENCE {
            self.store.advance_all(&k.flight, t);
        }
        let ev = self.store.events[i as usize];
        self.tallies.counters.events += 1;
        let what = match ev.cause {
            Cause::Pair => {
                let j = ev.partner;
                if self.store.particles[j as usize].counter != ev.partner_counter {
                    self.tallies.counters.stale += 1;
                    self.store.advance(&k.flight, i, t);
                    let runner_up = ev.runner_up.partner;
                    let runner_up_counter = (runner_up != NO_PARTNER)
                        .then(|| self.store.particles[runner_up as usize].counter);
                    match ev.fallback(runner_up_counter) {
                        Some(next) => {
                            self.tallies.counters.stale_fallbacks += 1;
                            self.store.events[i as usize] = next;
                            let rank = self.rank_for(i, next.time);
                            self.queue.schedule_ranked(i, next.time, rank);
                        }
                        None => self.schedule(k, i),
                    }
                    Processed::Stale(i)
                } else {
                    self.collide_pair(k, obs, i, j, t);
                    // Large systems: ask for `j`'s partners once `i`'s scan is done. Its
                    // list was asked for with its records only as this event began; read
                    // before `i`'s scan, the list's load held up the event (the fluid box
                    // 1.038x, perf/README.md).
                    self.schedule(k, i);
                    if self.prefetch_partners {
                        prefetch_partners(&self.store.particles, self.nbhd.lists.of(j));
                    }
                    self.schedule(k, j);
                    Processed::Pair(i, j)
                }
            }
            Cause::Shell => {
                self.store.advance(&k.flight, i, t);
                self.rebuild_shell(i);
                self.schedule(k, i);
                Processed::Shell(i)
            }
            Cause::Wall => {
                self.store.advance(&k.flight, i, t);
                self.collide_wall(k, obs, i, ev.face_or_wall, t);
                self.schedule(k, i);
                Processed::Wall(i, ev.face_or_wall)
            }
            Cause::None => unreachable!("a never-event was popped"),
        };
        if O::LOGS {
            self.log(obs, what, t);
        }
        what
    }

    /// A wall event of `i` (already at `t`) against wall `wall`: the scene's law, or a
    /// re-check of an unfinished root search.
    #[inline(always)]
    fn collide_wall<F, P, W, O>(
        &mut self,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        i: ParticleId,
        wall: u8,
        t: f64,
    ) where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let recent = self.store.recent_contact(i, t);
        let store = &mut self.store;
        let p = &mut store.particles[i as usize];
        let mut no_spin = DVec3::ZERO;
        let spin = if P::SPIN {
            &mut store.spins[i as usize]
        } else {
            &mut no_spin
        };
        match k.walls.collide(p, spin, wall, t, recent) {
            Some(h) => {
                p.counter = p.counter.wrapping_add(1);
                self.tallies.counters.wall += 1;
                if let Some(c) = self.tallies.walls.hits.get_mut(h.wall as usize) {
                    *c += 1;
                }
                let event = WallEvent {
                    time: t,
                    id: store.ids[i as usize],
                    pos: p.pos,
                    vel: p.vel,
                    hit: h,
                };
                if k.walls.in_tc_model(wall) {
                    self.store.touch(i, t);
                }
                obs.wall(&event);
            }
            None => self.tallies.counters.wall_rechecks += 1,
        }
    }

    /// Tell the observer what an event did, in external ids.
    pub(crate) fn log<O: Observer>(&self, obs: &mut O, what: Processed, t: f64) {
        let id = |k: u32| self.store.ids[k as usize];
        let external = match what {
            Processed::Pair(a, b) => Processed::Pair(id(a), id(b)),
            Processed::Shell(a) => Processed::Shell(id(a)),
            Processed::Wall(a, w) => Processed::Wall(id(a), w),
            Processed::Stale(a) => Processed::Stale(id(a)),
        };
        obs.processed(&LogEntry {
            time: t,
            what: external,
        });
    }

    /// A popped event earlier than the clock: a broken queue or prediction. The run
    /// goes on to the end of its stretch, where [`World::fault`] stops it.
    #[cold]
    #[inline(never)]
    pub(crate) fn note_time_reversal(&mut self, i: ParticleId, t: f64) {
        if self.fault.is_none() {
            self.fault = Some(Fault::TimeReversal {
                event: self.tallies.counters.events + 1,
                particle: self.store.id(i),
                time: t,
                clock: self.time,
            });
        }
    }

    /// A pair found closer than contact when it collides (resolved at once, per the stable
    /// rule); the deepest is remembered with its particles for the report.
    #[cold]
    #[inline(never)]
    fn note_overlap(&mut self, i: ParticleId, j: ParticleId, depth: f64, t: f64) {
        let c = &mut self.tallies.counters;
        c.overlapped_collisions += 1;
        if depth > c.overlap_max {
            c.overlap_max = depth;
            self.tallies.deepest = Deepest {
                depth,
                pair: (self.store.id(i), self.store.id(j)),
                time: t,
            };
        }
    }

    /// The time reversal noted inside the loop, if any.
    pub(crate) fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// Re-center `i`'s shell on its current position and rebuild its list entries (and
    /// its entries in its partners' lists) from the grid: planned, then applied.
    fn rebuild_shell(&mut self, i: ParticleId) {
        let iu = i as usize;
        let was = self.store.particles[iu].cell;
        let pos = self.store.particles[iu].pos;
        let r = self
            .nbhd
            .plan_rebuild(i, pos, was, self.prefetch_partners, &mut self.scratch);
        self.nbhd.apply_rebuild(i, r, &self.scratch);
        let p = &mut self.store.particles[iu];
        p.pos = r.centre;
        p.cell = r.to;
        self.tallies.counters.shell += 1;
    }

    #[inline(always)]
    fn collide_pair<F, P, W, O>(
        &mut self,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        i: ParticleId,
        j: ParticleId,
        t: f64,
    ) where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let r = pair_collision(k.flight, k.law, &self.nbhd, &self.store, i, j, t);
        self.apply_pair::<P, O>(obs, i, j, t, &r);
    }

    /// Write a pair collision's result: records, spins, TC memory, tallies, observer.
    #[inline(always)]
    pub(crate) fn apply_pair<P: PairLaw, O: Observer>(
        &mut self,
        obs: &mut O,
        i: ParticleId,
        j: ParticleId,
        t: f64,
        r: &PairResult,
    ) {
        if r.depth > 0.0 {
            self.note_overlap(i, j, r.depth, t);
        }
        self.write_pair::<P>(i, j, t, r);
        if r.roundoff {
            self.tallies.counters.roundoff_separations += 1;
        }
        obs.pair(t, r.dist, r.jn);
        self.tallies.counters.pair += 1;
    }

    /// The pair's new records, spins and TC memory (the state; the counts are the caller's).
    #[inline(always)]
    pub(crate) fn write_pair<P: PairLaw>(
        &mut self,
        i: ParticleId,
        j: ParticleId,
        t: f64,
        r: &PairResult,
    ) {
        let (iu, ju) = (i as usize, j as usize);
        self.store.particles[iu] = r.pi;
        self.store.particles[ju] = r.pj;
        if P::SPIN {
            self.store.spins[iu] = r.wi;
            self.store.spins[ju] = r.wj;
        }
        self.store.touch(i, t);
        self.store.touch(j, t);
    }

    #[inline(always)]
    pub(crate) fn schedule<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
        i: ParticleId,
    ) {
        let ev = self.predict(k, i);
        self.store.events[i as usize] = ev;
        let rank = self.rank_for(i, ev.time);
        self.queue.schedule_ranked(i, ev.time, rank);
    }

    /// The rank of `i`'s event at `t`, scheduled by the event being processed: ties at
    /// one time go by generation, then stable id. An event at the very time of the one
    /// that schedules it is one generation later, so it comes after it whatever its id,
    /// and the order of events is a fixed function of their times and ranks, which a
    /// caller that splits the calendar can test against without knowing its order of
    /// work.
    #[inline(always)]
    pub(crate) fn rank_for(&self, i: ParticleId, t: f64) -> u64 {
        let generation = if t == self.time {
            self.generation + 1
        } else {
            0
        };
        (generation as u64) << 32 | self.store.ids[i as usize] as u64
    }

    /// `i`'s earliest event from now (see `prediction::predict`).
    #[inline(always)]
    pub(crate) fn predict<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
        i: ParticleId,
    ) -> Event {
        // Two instantiations, so that the lanes' dispatch costs the scalar scan nothing
        // (inside one, it cost the periodic box 3% more instructions per event).
        let (records, centre, list) = (
            &self.store.particles[..],
            self.nbhd.centres[i as usize],
            self.nbhd.lists.of(i),
        );
        let (now, prefetch, walls) = (self.time, self.prefetch_partners, &mut self.tallies.walls);
        if lanes::use_for::<P>() {
            prediction::predict::<F, P, W, _, true>(
                k, records, &self.nbhd, i, centre, list, now, prefetch, walls,
            )
        } else {
            prediction::predict::<F, P, W, _, false>(
                k, records, &self.nbhd, i, centre, list, now, prefetch, walls,
            )
        }
    }

    /// Hint that `i`'s own records will be read soon: its particle, event and list, and
    /// in large systems its shell centre, queue entry and stable id, which its
    /// re-prediction and rescheduling read.
    #[inline(always)]
    fn prefetch_records_of(&self, i: ParticleId) {
        let iu = i as usize;
        prefetch_at(&self.store.particles, iu);
        prefetch_at(&self.store.events, iu);
        prefetch(self.nbhd.lists.start_of(i));
        if self.prefetch_partners {
            prefetch_at(&self.nbhd.centres, iu);
            self.queue.prefetch_entry(i);
            // The stable id, which the rank of `i`'s next event reads: 4 bytes a
            // particle, in no cache at N = 10^6 (1.012x there, 1.006x at N = 32 000).
            prefetch_at(&self.store.ids, iu);
        }
    }

    /// The full check (`run.invariants = "full"`), O(N): every state finite and no
    /// particle ahead of the clock; each queue entry equal to its particle's stored
    /// event and not in the past; no pair closer than `1 − overlap_tol` contact distances.
    /// The first violation, named by particles (external ids) and time.
    pub(crate) fn check_invariants<F: FreeFlight, P: PairLaw>(
        &self,
        flight: &F,
        law: &P,
        overlap_tol: f64,
        queued: impl Fn(ParticleId) -> f64,
    ) -> Result<(), Fault> {
        let t = self.time;
        let store = &self.store;
        for (i, p) in store.particles.iter().enumerate() {
            let id = store.ids[i];
            let spin = store.spins.get(i).copied().unwrap_or_default();
            if !(p.pos.is_finite() && p.vel.is_finite() && spin.is_finite() && p.time.is_finite()) {
                return Err(Fault::NonFinite {
                    particle: id,
                    time: t,
                    detail: format!(
                        "position {}, velocity {}, spin {spin}, own time {}",
                        p.pos, p.vel, p.time
                    ),
                });
            }
            if p.time > t {
                return Err(Fault::AheadOfClock {
                    particle: id,
                    own: p.time,
                    clock: t,
                });
            }
            let (ev, queued) = (store.events[i].time, queued(i as u32));
            if ev.to_bits() != queued.to_bits() {
                return Err(Fault::QueueMismatch {
                    particle: id,
                    queued,
                    event: ev,
                });
            }
            if ev < t {
                return Err(Fault::EventInPast {
                    particle: id,
                    event: ev,
                    clock: t,
                });
            }
        }
        let (depth, i, j) = self.deepest_overlap(flight, law);
        if depth > overlap_tol {
            return Err(Fault::Overlap {
                pair: (store.id(i), store.id(j)),
                depth,
                time: t,
                tolerance: overlap_tol,
            });
        }
        Ok(())
    }

    /// The deepest overlap now (in contact diameters, 0 if none) and its pair (internal).
    pub(crate) fn deepest_overlap<F: FreeFlight, P: PairLaw>(
        &self,
        flight: &F,
        law: &P,
    ) -> (f64, u32, u32) {
        let t = self.time;
        let d = law.contact(t);
        let mut worst = (0.0, 0, 0);
        // Any two particles closer than d have touching shells, so they are listed.
        for i in 0..self.store.len() as u32 {
            let ri = self.store.position_at(flight, i, t);
            for &e in self.nbhd.lists.of(i) {
                let (j, image) = shell_lists::unpack(e);
                // Each pair once.
                if j > i {
                    let dist =
                        (self.store.position_at(flight, j, t) + self.nbhd.shifts[image].vec() - ri)
                            .length();
                    let depth = (d - dist) / d;
                    // NaN compares false: a NaN distance is the finiteness check's to name.
                    if depth > worst.0 {
                        worst = (depth, i, j);
                    }
                }
            }
        }
        worst
    }
}

/// A pair collision's result before it is written: both records advanced to the time and
/// with their new velocities and counters, the spins, the centre distance and normal
/// impulse (the virial's terms), the overlap depth found (0: none) and whether the
/// round-off guard acted.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairResult {
    pub pi: Particle,
    pub pj: Particle,
    pub wi: DVec3,
    pub wj: DVec3,
    pub dist: f64,
    pub jn: f64,
    pub depth: f64,
    pub roundoff: bool,
}

/// The collision of `i` and `j` at `t`, computed from the store without writing it.
#[inline(always)]
pub(crate) fn pair_collision<F: FreeFlight, P: PairLaw>(
    flight: F,
    law: P,
    nbhd: &Neighbourhood,
    store: &Store,
    i: ParticleId,
    j: ParticleId,
    t: f64,
) -> PairResult {
    let (iu, ju) = (i as usize, j as usize);
    let advanced = |p: Particle| {
        let dt = t - p.time;
        Particle {
            pos: flight.position(p.pos, p.vel, dt),
            vel: flight.velocity(p.vel, dt),
            time: t,
            ..p
        }
    };
    let (mut pi, mut pj) = (advanced(store.particles[iu]), advanced(store.particles[ju]));
    let dr = nbhd.cells.min_image(pj.pos - pi.pos);
    let dist = dr.length();
    let n = dr / dist;
    let d = law.contact(t);
    let depth = if dist < d * (1.0 - 1e-14) {
        (d - dist) / d
    } else {
        0.0
    };
    let (wi, wj) = if P::SPIN {
        (store.spins[iu], store.spins[ju])
    } else {
        (DVec3::ZERO, DVec3::ZERO)
    };
    let (vi, vj) = (pi.vel, pj.vel);
    let imp = if store.recent_contact(i, t) || store.recent_contact(j, t) {
        law.collide_conservative(n, vi, vj, wi, wj, t)
    } else {
        law.collide(n, vi, vj, wi, wj, t)
    };
    let (mut vi, mut vj) = (vi + imp.dv_i, vj - imp.dv_i);
    let roundoff = dr.dot(vj - vi) < 0.0 && separate(&mut vi, &mut vj, dr, n);
    pi.vel = vi;
    pj.vel = vj;
    pi.counter = pi.counter.wrapping_add(1);
    pj.counter = pj.counter.wrapping_add(1);
    PairResult {
        pi,
        pj,
        wi: wi + imp.dw,
        wj: wj + imp.dw,
        dist,
        jn: imp.jn,
        depth,
        roundoff,
    }
}

/// Round-off guard after a pair collision. A pair that meets at a relative normal speed
/// below the resolution of its own velocities (spheres touching at rest with identical
/// velocities, or `e = 0`) can come out of the impulse still approaching in floating
/// point, and would collide again at once, forever: a frozen clock. Such a pair leaves
/// with the smallest equal and opposite normal kick, doubled from one ulp of its largest
/// velocity component, that makes it separate as `predict` sees it (the same `dr`, the
/// same subtraction). Momentum is kept to rounding; the energy change is of order
/// ulp(|v|)·|v|. Returns whether it acted.
#[cold]
#[inline(never)]
fn separate(vi: &mut DVec3, vj: &mut DVec3, dr: DVec3, n: DVec3) -> bool {
    let (a0, b0) = (*vi, *vj);
    let scale = a0.abs().max(b0.abs()).max_element().max(f64::MIN_POSITIVE);
    let mut kick = scale * f64::EPSILON;
    for _ in 0..64 {
        let (a, b) = (a0 - n * kick, b0 + n * kick);
        if dr.dot(b - a) >= 0.0 {
            *vi = a;
            *vj = b;
            return true;
        }
        kick *= 2.0;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_that_may_straddle_a_line_are_asked_for_by_both_ends() {
        // One line each: the 64-byte aligned particles, the ids.
        assert!(!may_straddle::<Particle>() && !may_straddle::<u32>() && !may_straddle::<u8>());
        // The 48-byte events (every other one), the 24-byte centres (every third) and
        // the calendar's 32-byte nodes at 8-byte alignment lie across a line's end.
        assert!(may_straddle::<Event>() && may_straddle::<DVec3>() && may_straddle::<[u64; 4]>());
        // The second of two events from a line's start ends past it.
        assert!(2 * std::mem::size_of::<Event>() > 64 && std::mem::size_of::<Event>() < 64);
    }
}
