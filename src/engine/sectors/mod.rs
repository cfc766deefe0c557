//! The sector engine: sectors whose interior runs the serial loop's own code (issue 30),
//! the "zones" of this file: the cut, the calendars and the order of events. On one
//! thread here; the phases on threads in `threads.rs`.
//!
//! The system stays one store, one neighbourhood and one [`World`] (the serial loop's).
//! Space is cut into sectors that own ranges of cells (`layout.rs`). A cell is in the
//! *border zone* when another sector's cell lies within [`layout::HALO`] cells of it.
//! An event of particle `p` predicted while `p`'s shell centre is in cell `c` touches
//! only items within two cells of `c` (`engine/trace.rs` names them; its partners' records, their lists and the rows
//! a rebuild reads and writes all lie in the 27 cells about `c` or about the next cell
//! its shell moves to), so when `c` is not in the zone the event touches its own
//! sector's items alone: two such events of different sectors commute. Those are the
//! *interior* events; each sector keeps them in a calendar of its own. The events of
//! particles in the zone are *border* events, in the border calendar of their piece of
//! the zone (`Layout::zone_pieces`: pieces lie more than four cells apart, so events of
//! two pieces touch disjoint items and commute; two slabs of a periodic box have two).
//!
//! Each particle's one pending event lives in its home calendar, chosen by the zone test
//! on its cell when it is scheduled (`home`); its cell changes only in its own shell
//! event, after which it is scheduled anew, so the home of its entry is always that of
//! its cell. After each event the participants whose home is not the running calendar
//! are handed over (`HandOver::after`): the only extra work of an interior event is
//! that test and the comparison of its time with the bound.
//!
//! The order is Marín's superstep (Comput. Phys. Commun. 102, 81, 1997): every sector
//! runs its interior events up to the earliest border event (the bound follows the
//! border calendars as entries move into them), then each piece's border events run in
//! time order until an interior event is the earliest again. Interior events of
//! different sectors commute, and so do border events of different pieces, so this is
//! the serial history in another order of commuting steps, except
//! when an interior event predicts a border event earlier than what another sector has
//! already run in the same superstep: such a *late* border event may read a state that
//! the other sector has moved past. It is counted, and the border calendar then checks
//! each event and what it read against the lazy clock (`HandOver::check_near`): a
//! sphere past the event's time is a *violation*. Without a lag there is no checkpoint,
//! and a violation is the engine's fault (none has been seen: late border events are
//! about one in 10⁷ events and all have been harmless). Likewise a piece's border event
//! may hand an interior calendar an entry earlier than what another piece already ran:
//! a *late interior* entry, after which the interior calendars check in the same way.
//! Under the test lag
//! (`engine.zone_lag`) the interior runs past the bound on purpose; the state at each
//! stretch's start is copied, and a violation is repaired by restoring it and redoing
//! the span in the merged order past everything run since. After a complete superstep
//! the events run are a prefix of the serial order, which is where an event budget is
//! cut: its last stretch runs in the merged order (each event the earliest of every
//! calendar). The observer hears the events in the order they ran: its sums of
//! floating-point terms (the virial) may differ from the serial loop's in the last bits;
//! the final state, the events and every count do not.

use super::serial::error::Fault;
use super::serial::event::ParticleId;
use super::serial::event::Processed;
use super::serial::flight::FreeFlight;
use super::serial::neighbourhood::Neighbourhood;
use super::serial::observer::Observer;
use super::serial::pair_law::PairLaw;
use super::serial::prediction::Kernels;
use super::serial::queue::EventQueue;
use super::serial::shell_lists;
use super::serial::store::Store;
use super::serial::tallies::Tallies;
use super::serial::walls::Walls;
use super::serial::{Halt, LoopHook, World};
use super::serial::{QueueParams, Stop, Watch};
use layout::Layout;
use std::sync::atomic::Ordering::Relaxed;

pub mod layout;
mod threads;

/// An event's place in the serial order: time, then rank (generation and stable id).
type Key = (f64, u64);

const NO_KEY: Key = (f64::INFINITY, u64::MAX);

/// Events left to a budget below which the loop leaves supersteps for the merged order,
/// so that the cut falls on the serial event: far more than a superstep holds (tens to
/// thousands of events in the systems measured).
const MERGED_TAIL: u64 = 1 << 16;

/// What the zones did, for the gate's report and `summary.json`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ZoneStats {
    /// Sectors cut.
    pub sectors: usize,
    /// Events the zones ran, net of repairs: since the engine was built, which a run
    /// does anew at each checkpoint, so every count here covers the run since its last
    /// checkpoint.
    pub events: u64,
    /// Events run in a border calendar.
    pub border_events: u64,
    /// Entries handed from the running calendar to another (a prediction whose home is
    /// not the running calendar).
    pub handovers: u64,
    /// Supersteps run.
    pub supersteps: u64,
    /// Border events predicted earlier than what another sector had run in the same
    /// superstep (possible violations of the serial order; see the module's header).
    pub late_border_events: u64,
    /// Events run in the merged order (an event budget's last stretch).
    pub merged_events: u64,
    /// Pieces of the border zone, each with its border calendar (`Layout::zone_pieces`).
    pub border_pieces: usize,
    /// Entries handed to an interior calendar by border events earlier than what
    /// another piece's border events had run (checked as late border events are).
    pub late_interior_events: u64,
    /// Violations found by the lazy clock in the border calendar: a border event whose
    /// particle or partner, or a re-prediction whose listed partner, is already past the
    /// event's time (an interior event ran ahead of it).
    pub violations: u64,
    /// Of those, the ones whose sphere ahead lives in a sector's interior (the others'
    /// lives in the border zone).
    pub violations_interior: u64,
    /// Repairs: a checkpoint restored and its span redone in the serial order.
    pub repairs: u64,
    /// Events run and then undone by the repairs.
    pub events_undone: u64,
    /// Threads the phases run on (`threads.rs`; 1: every calendar on the caller's).
    pub threads: usize,
    /// The test lag (`engine.zone_lag`): events of one sector by which the interiors
    /// run past the bound (0: none, the serial order kept without repair).
    pub lag: f64,
    /// Phases (a group of calendars: the interiors, or the border pieces) that ran on
    /// more than one thread.
    pub parallel_phases: u64,
    /// Waits of a thread for another (a helper for its share, the caller for the
    /// helpers), and of them the ones that outlasted the spin and parked.
    pub waits: u64,
    pub parked_waits: u64,
}

/// The sectors' calendars and the zone map over the one shared [`World`].
pub(crate) struct Zones<Q: EventQueue> {
    /// Per global cell, the calendar its particles' events live in: the owning sector's,
    /// or for a cell of the zone the border calendar of its piece (`sectors + piece`).
    home: std::sync::Arc<[u16]>,
    sectors: usize,
    /// Border calendars: one per piece of the zone (`Layout::zone_pieces`), whose events
    /// touch disjoint items.
    borders: usize,
    /// Every calendar, the sectors' and then the border's. The running one is lent to
    /// the [`World`]; an empty placeholder stands in its place here.
    queues: Vec<Q>,
    /// Each calendar's clock (the time of its last event), lent with it.
    clocks: Vec<f64>,
    running: usize,
    params: QueueParams,
    /// Testing: how far past the earliest border event the interior runs, in events of
    /// one sector (0: to the border event, the superstep). Lets violations happen.
    lag: f64,
    /// The interior calendars check against the lazy clock while their clock is below
    /// this: the latest time a border calendar had run when another handed an interior
    /// calendar an earlier entry (border pieces run apart, one after another or at once).
    check_interior_until: f64,
    /// The border calendar checks against the lazy clock while its clock is below this:
    /// the latest time a sector had run when a late border event was predicted (with no
    /// lag, only a late border event can find a sphere ahead of it; always, with one).
    check_until: f64,
    /// A violation was found in the stretch that just ran (it stops at once).
    violated: bool,
    /// A violation that no checkpoint could repair (`Engine::fault` reports it).
    pub(crate) fault: Option<Fault>,
    pub(crate) stats: ZoneStats,
    pub(crate) how: &'static str,
    /// Threads for the interior (`threads.rs`); 1 runs every calendar on the caller's.
    threads: usize,
    /// A helper thread's view (`threads.rs`): entries it hands to a calendar it does not
    /// hold go to `outbox`, and `handed` names them; the caller moves them home.
    view: bool,
    outbox: Q,
    handed: Vec<ParticleId>,
    /// The earliest entry handed from one group of calendars (interior, border) to the
    /// other in the phase that runs.
    earliest_handed: f64,
    /// CPU seconds of the helper threads.
    pub(crate) cpu: f64,
    /// Per cell, the time of the latest rebuild that changed its row (`f64` bits; -∞
    /// before any): the lazy clock of what a rebuild reads (`HandOver::check_near`).
    /// Shared with the helpers' views; each thread writes only its own cells' clocks.
    row_clock: std::sync::Arc<[std::sync::atomic::AtomicU64]>,
}

impl<Q: EventQueue> Zones<Q> {
    /// Split the whole sector's queue by the cut of `layout` into one calendar per sector
    /// and the border calendar, each laid out for the events it holds.
    pub(crate) fn split(
        world: &mut World<Q>,
        layout: &Layout,
        params: QueueParams,
        lag: f64,
        threads: usize,
    ) -> Self {
        let sectors = layout.count;
        let (piece, pieces) = layout.zone_pieces();
        // Threads take the phases only without the test lag (whose repair is the one
        // thread's), and never more than there are sectors.
        let threads = if lag > 0.0 {
            1
        } else {
            threads.clamp(1, sectors)
        };
        // Pieces run at once on threads; on one they would only add calendars to switch
        // between (+2.3% instructions per event on the 256 000 box, perf/zones.md). The
        // calendars are named by a 64-bit mask: past it the zone is one piece.
        let borders = if threads > 1 && sectors + pieces <= 64 {
            pieces
        } else {
            1
        };
        let home: std::sync::Arc<[u16]> = layout
            .owner
            .iter()
            .zip(&piece)
            .map(|(&o, p)| match p {
                Some(p) if borders > 1 => (sectors + *p as usize) as u16,
                Some(_) => sectors as u16,
                None => o,
            })
            .collect();
        let mut zones = Zones {
            home,
            sectors,
            borders: borders.max(1),
            queues: Vec::new(),
            clocks: vec![world.time; sectors + borders.max(1)],
            running: 0,
            params,
            lag,
            check_interior_until: f64::NEG_INFINITY,
            check_until: f64::NEG_INFINITY,
            violated: false,
            fault: None,
            stats: ZoneStats {
                sectors,
                border_pieces: borders.max(1),
                threads,
                lag,
                ..ZoneStats::default()
            },
            how: layout.how,
            threads,
            view: false,
            outbox: Q::laid_out(0, params, world.time, 1.0),
            handed: Vec::new(),
            earliest_handed: f64::INFINITY,
            cpu: 0.0,
            row_clock: (0..layout.owner.len())
                .map(|_| std::sync::atomic::AtomicU64::new(f64::NEG_INFINITY.to_bits()))
                .collect(),
        };
        zones.lay_out(world);
        zones
    }

    /// Calendars from the sector's queue as it stands (at build, and after every
    /// `rebuild_queue`): each entry to its home, with its rank.
    pub(crate) fn lay_out(&mut self, world: &mut World<Q>) {
        let params = self.params;
        let n = world.store.len();
        let count = self.calendars();
        let mut held = vec![0usize; count];
        let mut spans = vec![(0.0, 0usize); count];
        for i in 0..n as u32 {
            let c = self.home_of(world, i);
            held[c] += 1;
            let d = world.store.events[i as usize].time - world.time;
            if d.is_finite() {
                spans[c].0 += d;
                spans[c].1 += 1;
            }
        }
        self.queues.clear();
        for c in 0..count {
            let (sum, finite) = spans[c];
            let mean = if finite == 0 {
                1.0
            } else {
                sum / finite as f64
            };
            let own = held[c].max(1);
            // Laid out for the entries it holds: the buckets for `own` entries and the
            // width for their rate (laid_out divides by the ids it is sized for).
            let p = QueueParams {
                n_buckets: params.buckets_for(own),
                ..params
            };
            let mut q = Q::laid_out(n, p, world.time, mean * n as f64 / own as f64);
            for i in 0..n as u32 {
                q.set_rank(i, world.queue.rank_of(i));
            }
            self.queues.push(q);
        }
        for i in 0..n as u32 {
            let t = world.queue.time_of(i);
            if t.is_finite() {
                let c = self.home_of(world, i);
                self.queues[c].schedule_ranked(i, t, world.queue.rank_of(i));
            }
        }
        self.clocks.iter_mut().for_each(|c| *c = world.time);
        // Lend calendar 0; a placeholder without entries stands in for it.
        self.running = 0;
        world.queue = Q::laid_out(0, params, world.time, 1.0);
        std::mem::swap(&mut world.queue, &mut self.queues[0]);
    }

    /// Sectors of the cut.
    pub(crate) fn sectors(&self) -> usize {
        self.sectors
    }

    /// Threads the interior runs on.
    pub(crate) fn threads(&self) -> usize {
        self.threads
    }

    /// Every calendar: the sectors' (interior), then the borders'.
    fn calendars(&self) -> usize {
        self.sectors + self.borders
    }

    fn is_border(&self, c: usize) -> bool {
        c >= self.sectors
    }

    /// The interior calendars as a mask.
    fn interior_mask(&self) -> u64 {
        low_bits(self.sectors)
    }

    /// The border calendars as a mask.
    fn border_mask(&self) -> u64 {
        low_bits(self.calendars()) & !low_bits(self.sectors)
    }

    /// The earliest head of the calendars in `mask`.
    fn earliest(&mut self, world: &mut World<Q>, mask: u64) -> Key {
        (0..self.calendars())
            .filter(|&c| mask >> c & 1 == 1)
            .map(|c| self.head(world, c))
            .fold(NO_KEY, min_key)
    }

    /// The calendar particle `i`'s events live in.
    #[inline(always)]
    fn home_of(&self, world: &World<Q>, i: ParticleId) -> usize {
        self.home[world.store.particles[i as usize].cell as usize] as usize
    }

    /// Make calendar `c` the running one (the sector's queue and clock).
    fn lend(&mut self, world: &mut World<Q>, c: usize) {
        if c == self.running {
            return;
        }
        let r = self.running;
        std::mem::swap(&mut world.queue, &mut self.queues[r]);
        self.clocks[r] = world.time;
        std::mem::swap(&mut world.queue, &mut self.queues[c]);
        world.time = self.clocks[c];
        self.running = c;
        // Under a test lag a border event may hand a calendar an entry earlier than its
        // clock (counted as a violation): its clock goes back to it rather than stop the
        // run as a time reversal. Without a lag that is a fault, and the loop says so.
        if self.lag > 0.0
            && let Some((_, t)) = world.queue.peek()
        {
            world.time = world.time.min(t);
        }
    }

    /// The head of calendar `c` (the running one included) as a key.
    fn head(&mut self, world: &mut World<Q>, c: usize) -> Key {
        let q = if c == self.running {
            &mut world.queue
        } else {
            &mut self.queues[c]
        };
        match q.peek() {
            Some((i, t)) => (t, q.rank_of(i)),
            None => NO_KEY,
        }
    }

    /// The time and the entry in the queue (running or not) of `i`, as its whole key.
    fn key_in(q: &Q, i: ParticleId) -> Key {
        (q.time_of(i), q.rank_of(i))
    }

    /// The queued time of `i` in whichever calendar holds it (∞ if none does).
    pub(crate) fn queued_time(&self, world: &World<Q>, i: ParticleId) -> f64 {
        let c = self.home_of(world, i);
        if c == self.running {
            world.queue.time_of(i)
        } else {
            self.queues[c].time_of(i)
        }
    }

    /// Events with time ≤ `t_end`, at most `max_events` of them, in supersteps (see the
    /// module's header); the last `MERGED_TAIL` of a budget in the merged order. Under a
    /// test lag the state at entry is kept, and a violation is repaired from it: the
    /// span is redone in the merged order up to the latest time any calendar had run,
    /// and the supersteps go on from there with a new checkpoint. Without a lag there is
    /// no checkpoint, and a violation becomes the engine's fault.
    pub(crate) fn run_until<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        max_events: u64,
    ) -> Stop
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let start = world.tallies.counters.events;
        let stop = if self.threads > 1 {
            self.run_on_threads(world, k, obs, t_end, max_events)
        } else {
            self.run_repaired(world, k, obs, t_end, max_events, None)
        };
        self.stats.events += world.tallies.counters.events - start;
        stop
    }

    fn run_repaired<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        max_events: u64,
        mut crew: Option<&mut threads::Crew<'_, Q, O>>,
    ) -> Stop
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let start = world.tallies.counters.events;
        let mut saved = (self.lag > 0.0).then(|| self.checkpoint(world, obs));
        loop {
            let done = world.tallies.counters.events - start;
            let left = max_events - done;
            let stop = match crew.as_deref_mut() {
                Some(crew) => self.superstep_on_threads(crew, world, k, obs, t_end, left),
                None => self.superstep(world, k, obs, t_end, left),
            };
            if !self.violated {
                match stop {
                    Some(stop) => return stop,
                    None => continue,
                }
            }
            self.violated = false;
            let Some(cp) = saved.take() else {
                self.fault.get_or_insert(Fault::OrderViolation {
                    count: self.stats.violations,
                    time: world.time,
                });
                match stop {
                    Some(stop) => return stop,
                    None => continue,
                }
            };
            // Redo from the checkpoint, in the serial order, past everything run since.
            let reached = self.latest(world);
            let before = world.tallies.counters.events;
            self.restore(world, obs, &cp);
            self.stats.repairs += 1;
            self.stats.events_undone += before - world.tallies.counters.events;
            let done = world.tallies.counters.events - start;
            let stop = self.run_merged(world, k, obs, reached.min(t_end), max_events - done);
            if stop != Stop::Time || reached >= t_end {
                return stop;
            }
            saved = Some(self.checkpoint(world, obs));
        }
    }

    /// One superstep with at most `left` events: `None` to go on, or why the run stops.
    fn superstep<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        left: u64,
    ) -> Option<Stop>
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        if left < MERGED_TAIL {
            return Some(self.run_merged(world, k, obs, t_end, left));
        }
        // Keep a merged tail's worth of budget for the cut (a superstep is far smaller: a
        // phase that spends its part ends the superstep early).
        let mut budget = left - MERGED_TAIL / 2;
        let mut progress = 0u64;
        let mut ahead = f64::NEG_INFINITY;
        self.stats.supersteps += 1;
        let lead = self.lead(world);
        let borders = self.border_mask();
        for s in 0..self.sectors {
            // Bounded by the stretch's end too, so that a calendar's clock is never set
            // to `t_end` while another may still hand it an earlier entry.
            let bound = self.earliest(world, borders);
            let bound = min_key((bound.0 + lead, bound.1), (t_end, u64::MAX));
            if self.head(world, s) >= bound {
                continue; // nothing to run: no calendar is lent
            }
            let stretch = Stretch {
                calendar: s,
                bound,
                lead,
                watched: borders,
                ahead,
            };
            let (halt, n) = self.phase(world, k, obs, t_end, budget, stretch);
            if n > 0 {
                ahead = ahead.max(world.time);
            }
            progress += n;
            budget -= n;
            match halt {
                Halt::Stop(Stop::Runaway) => return Some(Stop::Runaway),
                Halt::Stop(Stop::Events) => break,
                _ => {}
            }
        }
        // The border pieces in turn, each up to the earliest interior event (which the
        // pieces before it may have moved earlier). A piece that hands an interior
        // calendar an entry earlier than what a piece before it ran is late.
        let interior = self.interior_mask();
        let mut ran = f64::NEG_INFINITY;
        for b in self.sectors..self.calendars() {
            let bound = min_key(self.earliest(world, interior), (t_end, u64::MAX));
            if self.violated || self.head(world, b) >= bound {
                continue;
            }
            self.earliest_handed = f64::INFINITY;
            let stretch = Stretch::after(b, bound, interior);
            let (halt, n) = self.phase(world, k, obs, t_end, budget, stretch);
            self.stats.border_events += n;
            progress += n;
            budget -= n;
            self.note_late_interior(ran);
            if n > 0 {
                ran = ran.max(world.time);
            }
            match halt {
                Halt::Stop(Stop::Runaway) => return Some(Stop::Runaway),
                Halt::Stop(Stop::Events) => break,
                _ => {}
            }
        }
        (progress == 0).then(|| self.finish(world, t_end))
    }

    /// After border events ran: an entry they handed an interior calendar earlier than
    /// `ran` (what another piece had run) is late, and the interior calendars check their
    /// events against the lazy clock until they pass `ran`.
    fn note_late_interior(&mut self, ran: f64) {
        if self.earliest_handed <= ran {
            self.stats.late_interior_events += 1;
            self.check_interior_until = self.check_interior_until.max(ran);
        }
    }

    /// The latest clock of any calendar.
    fn latest(&self, world: &World<Q>) -> f64 {
        self.clocks
            .iter()
            .enumerate()
            .map(|(c, &t)| if c == self.running { world.time } else { t })
            .fold(world.time, f64::max)
    }

    /// The state a repair goes back to: the sector's records, lists, calendar and counts,
    /// every other calendar, and the observer.
    fn checkpoint<O: Observer>(&self, world: &World<Q>, obs: &O) -> Checkpoint<Q, O> {
        Checkpoint {
            store: world.store.clone(),
            nbhd: world.nbhd.clone(),
            queue: world.queue.clone(),
            time: world.time,
            tallies: world.tallies,
            watch: world.watch,
            generation: world.generation,
            queues: self.queues.clone(),
            clocks: self.clocks.clone(),
            running: self.running,
            check_until: self.check_until,
            check_interior_until: self.check_interior_until,
            row_clock: self.row_clock.iter().map(|c| c.load(Relaxed)).collect(),
            observer: obs.clone(),
        }
    }

    fn restore<O: Observer>(&mut self, world: &mut World<Q>, obs: &mut O, cp: &Checkpoint<Q, O>) {
        world.store.clone_from(&cp.store);
        world.nbhd.clone_from(&cp.nbhd);
        world.queue.clone_from(&cp.queue);
        world.time = cp.time;
        world.tallies = cp.tallies;
        world.watch = cp.watch;
        world.generation = cp.generation;
        self.queues.clone_from(&cp.queues);
        self.clocks.clone_from(&cp.clocks);
        self.running = cp.running;
        self.check_until = cp.check_until;
        self.check_interior_until = cp.check_interior_until;
        for (c, &t) in self.row_clock.iter().zip(&cp.row_clock) {
            c.store(t, Relaxed);
        }
        obs.clone_from(&cp.observer);
    }

    /// The time the interior runs past the earliest border event (`lag` events of one
    /// sector at the run's mean rate so far; 0 without a lag).
    fn lead(&self, world: &World<Q>) -> f64 {
        if self.lag <= 0.0 {
            return 0.0;
        }
        let span = world.time - world.watch.start;
        let events = world.tallies.counters.events as f64;
        if span > 0.0 && events > 0.0 {
            self.lag * self.sectors as f64 * span / events
        } else {
            0.0
        }
    }

    /// One calendar's stretch (see [`Stretch`]): the serial loop on its calendar while
    /// its head comes before the bound. The border calendar's stretches check every
    /// event and re-prediction against the lazy clock after a late border event (or
    /// always, under a lag).
    fn phase<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        budget: u64,
        stretch: Stretch,
    ) -> (Halt, u64)
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let c = stretch.calendar;
        self.lend(world, c);
        // Under the test lag every calendar checks (the interior's check is the one a late
        // interior entry turns on, tested there).
        let check = self.lag > 0.0
            || if self.is_border(c) {
                world.time < self.check_until
            } else {
                world.time < self.check_interior_until
            };
        let overtakes = !self.is_border(c) && self.lag > 0.0;
        let mut hook = HandOver {
            zones: self,
            bound: stretch.bound,
            lead: stretch.lead,
            watched: stretch.watched,
            ahead: stretch.ahead,
            check,
            overtakes,
            checks: check || overtakes,
            before: 0,
        };
        world.run_loop::<F, P, W, O, _, false>(k, obs, t_end, budget, &mut hook)
    }

    /// An event budget's last stretch: each event the earliest of every calendar, so
    /// that the run stops on the serial loop's event.
    fn run_merged<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        mut left: u64,
    ) -> Stop
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let count = self.calendars();
        loop {
            let heads: Vec<Key> = (0..count).map(|c| self.head(world, c)).collect();
            let c = (0..count).fold(0, |b, c| if heads[c] < heads[b] { c } else { b });
            if heads[c] == NO_KEY || heads[c].0 > t_end {
                return self.finish(world, t_end);
            }
            if left == 0 {
                self.settle_clocks(world, None);
                return Stop::Events;
            }
            let bound = (0..count)
                .filter(|&o| o != c)
                .map(|o| heads[o])
                .fold(NO_KEY, min_key);
            let stretch = Stretch::after(c, bound, low_bits(count) & !(1 << c));
            let (halt, n) = self.phase(world, k, obs, t_end, left, stretch);
            self.stats.merged_events += n;
            if self.is_border(c) {
                self.stats.border_events += n;
            }
            left -= n;
            match halt {
                Halt::Stop(Stop::Runaway) => return Stop::Runaway,
                Halt::Stop(Stop::Events) => {
                    self.settle_clocks(world, None);
                    return Stop::Events;
                }
                _ => {}
            }
        }
    }

    /// Every calendar's head lies past `t_end` (or none is left): the clocks to `t_end`.
    fn finish(&mut self, world: &mut World<Q>, t_end: f64) -> Stop {
        let any = (0..self.calendars()).any(|c| self.head(world, c) != NO_KEY);
        let stop = if any { Stop::Time } else { Stop::Exhausted };
        let end = if stop == Stop::Time || t_end.is_finite() {
            Some(t_end)
        } else {
            None
        };
        self.settle_clocks(world, end);
        stop
    }

    /// Every calendar's clock to `t` (or to the latest of them): the run is at one time.
    fn settle_clocks(&mut self, world: &mut World<Q>, t: Option<f64>) {
        self.clocks[self.running] = world.time;
        let latest = self
            .clocks
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let t = t.map_or(latest, |t| t.max(latest));
        self.clocks.iter_mut().for_each(|c| *c = t);
        world.time = t;
    }
}

/// What a repair restores (see [`Zones::checkpoint`]).
struct Checkpoint<Q, O> {
    store: Store,
    nbhd: Neighbourhood,
    queue: Q,
    time: f64,
    tallies: Tallies,
    watch: Watch,
    generation: u32,
    queues: Vec<Q>,
    clocks: Vec<f64>,
    running: usize,
    check_until: f64,
    check_interior_until: f64,
    row_clock: Vec<u64>,
    observer: O,
}

/// What one calendar's stretch runs under.
struct Stretch {
    calendar: usize,
    /// Its head must come before this: the earliest head of the `watched` calendars, plus
    /// `lead`, followed as entries move into them.
    bound: Key,
    lead: f64,
    /// The calendars whose heads bound it, as a mask.
    watched: u64,
    /// The latest time another sector has run in this superstep: a border event
    /// predicted before it is late.
    ahead: f64,
}

impl Stretch {
    /// A stretch with no lead, when no sector has run ahead (the border's, the merged
    /// order's).
    fn after(calendar: usize, bound: Key, watched: u64) -> Self {
        Stretch {
            calendar,
            bound,
            lead: 0.0,
            watched,
            ahead: f64::NEG_INFINITY,
        }
    }
}

/// The lowest `n` bits (`n` ≤ 64).
fn low_bits(n: usize) -> u64 {
    if n >= 64 { u64::MAX } else { (1u64 << n) - 1 }
}

fn min_key(a: Key, b: Key) -> Key {
    if b < a { b } else { a }
}

/// The hook of one calendar's stretch: its bound, and the hand-over of entries whose
/// home is another calendar.
struct HandOver<'a, Q: EventQueue> {
    zones: &'a mut Zones<Q>,
    bound: Key,
    /// Added to a watched calendar's new entry before it bounds this stretch.
    lead: f64,
    /// The calendars whose heads bound the stretch, as a mask.
    watched: u64,
    ahead: f64,
    /// Check each event and re-prediction against the lazy clock (the border calendar).
    check: bool,
    /// Check that no interior event overtakes its zone partner's border event (an
    /// interior calendar's stretches under a lag; without one the bound forbids it).
    overtakes: bool,
    /// Either of the two: the one test the loop makes of them on each event.
    checks: bool,
    /// The cell of the particle whose event runs, before it ran (a rebuild changes the
    /// rows of this cell and of the new one).
    before: u32,
}

impl<Q: EventQueue> HandOver<'_, Q> {
    #[inline(always)]
    fn place(&mut self, world: &mut World<Q>, i: ParticleId) {
        let home = self.zones.home_of(world, i);
        if home == self.zones.running {
            return;
        }
        self.hand_over(world, i, home);
    }

    #[cold]
    #[inline(never)]
    fn hand_over(&mut self, world: &mut World<Q>, i: ParticleId, home: usize) {
        let key = Zones::key_in(&world.queue, i);
        world.queue.remove(i);
        let zones = &mut *self.zones;
        if zones.view {
            zones.outbox.schedule_ranked(i, key.0, key.1);
            zones.handed.push(i);
        } else {
            zones.queues[home].schedule_ranked(i, key.0, key.1);
        }
        zones.stats.handovers += 1;
        if zones.is_border(home) != zones.is_border(zones.running) {
            zones.earliest_handed = zones.earliest_handed.min(key.0);
        }
        let bounds = (key.0 + self.lead, key.1);
        if self.watched >> home & 1 == 1 && bounds < self.bound {
            self.bound = bounds;
        }
        if self.zones.is_border(home) && key.0 <= self.ahead {
            self.zones.stats.late_border_events += 1;
            self.zones.check_until = self.zones.check_until.max(self.ahead);
        }
        // An entry earlier than what its calendar already ran: that sector ran past an
        // event it must now take first.
        if key.0 < self.zones.clocks[home] {
            self.violation(world, i);
        }
    }

    /// A sphere past the clock `t`: a violation, counted by where the sphere lives.
    #[cold]
    #[inline(never)]
    fn violation(&mut self, world: &World<Q>, i: ParticleId) {
        self.zones.violated = true;
        self.bound = (f64::NEG_INFINITY, 0);
        self.zones.stats.violations += 1;
        if !self.zones.is_border(self.zones.home_of(world, i)) {
            self.zones.stats.violations_interior += 1;
        }
    }

    /// The tests before an event of `i` at `t` runs; whether one failed (the event then
    /// does not run).
    #[cold]
    #[inline(never)]
    fn check_before(&mut self, world: &World<Q>, i: ParticleId, t: f64) -> bool {
        let ev = &world.store.events[i as usize];
        let parts = world.store.particles.as_slice();
        let j = ev.partner;
        let pair = ev.cause == super::serial::event::Cause::Pair;
        if self.check {
            // The event's particle and its partner: neither may be past the event.
            if parts[i as usize].time > t {
                self.violation(world, i);
            }
            // A stale pair event does not touch its old partner (which may have moved far
            // off, into another thread's cells): only a live partner is tested.
            if pair && parts[j as usize].counter == ev.partner_counter && parts[j as usize].time > t
            {
                self.violation(world, j);
            }
        }
        // Under a lag, an interior event may reach a zone partner whose own border event
        // comes first in the serial order: it would overtake it.
        if self.overtakes && pair && {
            let home = self.zones.home_of(world, j);
            self.zones.is_border(home) && self.zones.queues[home].time_of(j) < t
        } {
            self.violation(world, j);
        }
        self.zones.violated
    }

    /// The lazy clock's test of what an event of `i` at `t` read, with a few loads: no
    /// listed partner of `i` (its re-prediction read their records) and no cell row
    /// within a cell of `i`'s (what a rebuild of `i` read, and where every sphere it
    /// lists has its shell centre) may be past `t`. A sphere whose rebuild after `t` took
    /// it off `i`'s list, or moved it into or out of a row `i`'s rebuild read, set that
    /// row's clock (its old row lies within a cell of `i`'s: their shells touched). So
    /// this sees what the scan of every sphere within two cells saw (80 500 instructions
    /// per border event, `perf/zones.md`), at the cost of one list and 27 clocks.
    fn check_near(&mut self, world: &World<Q>, i: ParticleId, t: f64) {
        let parts = world.store.particles.as_slice();
        let mut ahead = world
            .nbhd
            .lists
            .of(i)
            .iter()
            .map(|&e| shell_lists::unpack(e).0)
            .find(|&p| parts[p as usize].time > t);
        if ahead.is_none() {
            let cells = &world.nbhd.cells;
            let clocks = &self.zones.row_clock;
            cells.for_each_neighbour_row_of(parts[i as usize].cell, |c, _, _, _| {
                if f64::from_bits(clocks[c as usize].load(Relaxed)) > t {
                    ahead = Some(i);
                }
            });
        }
        if let Some(j) = ahead {
            self.violation(world, j);
        }
    }
}

impl<Q: EventQueue> LoopHook<Q> for HandOver<'_, Q> {
    #[inline(always)]
    fn beyond_bound(&mut self, world: &World<Q>, head: Option<(ParticleId, f64)>) -> bool {
        // After a violation the bound is -∞: the stretch stops at once, and the caller
        // repairs.
        let beyond = match head {
            None => self.bound != NO_KEY,
            Some((i, t)) => {
                t > self.bound.0 || (t == self.bound.0 && world.queue.rank_of(i) > self.bound.1)
            }
        };
        if !beyond && let Some((i, t)) = head {
            self.before = world.store.particles[i as usize].cell;
            if self.checks {
                return self.check_before(world, i, t);
            }
        }
        beyond
    }

    #[inline(always)]
    fn after(&mut self, world: &mut World<Q>, what: Option<Processed>) {
        if let Some(Processed::Shell(i)) = what {
            // The rows the rebuild changed (the cells are the global grid's, as `home`).
            let t = world.time.to_bits();
            let now = world.store.particles[i as usize].cell;
            self.zones.row_clock[self.before as usize].store(t, Relaxed);
            self.zones.row_clock[now as usize].store(t, Relaxed);
        }
        if self.check {
            let t = world.time;
            match what {
                Some(Processed::Pair(i, j)) => {
                    self.check_near(world, i, t);
                    self.check_near(world, j, t);
                }
                Some(Processed::Shell(i) | Processed::Wall(i, _) | Processed::Stale(i)) => {
                    self.check_near(world, i, t)
                }
                None => {}
            }
        }
        match what {
            Some(Processed::Pair(i, j)) => {
                self.place(world, i);
                self.place(world, j);
            }
            Some(Processed::Shell(i) | Processed::Wall(i, _) | Processed::Stale(i)) => {
                self.place(world, i)
            }
            None => {}
        }
    }
}
