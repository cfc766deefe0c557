//! The event-driven engine: particles with lazy local times, a cell grid, a queue of one
//! event per particle, and the loop pop → advance the participants → resolve →
//! re-predict.
//!
//! Its parts each own one thing: the particle store (`store.rs`: records, spins, TC
//! memory, events, ids), the neighbourhood (`neighbourhood.rs`: cells, lists, centres;
//! a rebuild is planned, then applied), the event queue behind a trait (`queue.rs`,
//! the bucketed `Calendar` and an exact reference queue), prediction as a function of
//! store, neighbourhood and time (`prediction.rs`), the tallies with their merge
//! (`tallies.rs`) and the observers the loop reports to (`observer.rs`, `()` for none).
//! The loop here composes them.
//!
//! The engine is generic over the scene's free flight, pair law and walls (and its
//! observer and queue), so each scene gets its own monomorphised loop. The *reference*
//! engine (the paper's footnote 17) runs the same loop but advances every particle at
//! every event; it exists to check the lazy one and to measure what laziness buys.

pub mod batch;
pub mod calendar;
pub mod cells;
pub mod counters;
pub mod error;
pub mod event;
pub mod flight;
pub mod neighbourhood;
pub mod neighbours;
pub mod observer;
pub mod pair_law;
pub mod particles;
pub mod prediction;
pub mod queue;
pub mod slots;
pub mod store;
pub mod tallies;
pub mod trace;
pub mod walls;

use glam::DVec3;

pub use calendar::{Calendar, CalendarStats};
pub use cells::CellGrid;
pub use counters::Counters;
pub use error::{EngineError, Fault};
pub use event::{Candidate, Cause, Event, LogEntry, NO_PARTNER, Processed};
pub use flight::{FreeFlight, Gravity, Straight};
pub use neighbourhood::{ListChange, Neighbourhood, RebuildScratch};
pub use neighbours::NeighbourLists;
pub use observer::{EventLog, Observer, Virial, WallLog};
pub use pair_law::{Elastic, Growing, PairLaw, Rough, Smooth};
pub use particles::{Particle, ParticleId, State};
pub use queue::{EventQueue, ReferenceQueue};
pub use store::Store;
pub use tallies::{Deepest, Tallies, WallTally};
pub use walls::{NoWalls, RECHECK, WallEvent, WallHit, Walls};

use prediction::{Kernels, prefetch_partners};

/// Lazy (Lubachevsky) or reference (advance everybody at every event).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineKind {
    Lazy,
    Reference,
}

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

/// Events per calendar bucket, from the measurements in `perf/accuracy.md`: fewer mean
/// smaller heaps (fewer instructions), and the calendar keeps two entries in its heap
/// whatever the width, so the loop's guess of the next event holds at any setting.
pub const DEFAULT_EVENTS_PER_BUCKET: f64 = 2.0;

/// The region the particles live in: a grid over `[origin, origin + extent)`, periodic
/// or bounded per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    pub origin: DVec3,
    pub extent: DVec3,
    pub periodic: [bool; 3],
}

/// Everything about the engine that is not physics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EngineParams {
    pub kind: EngineKind,
    pub queue: QueueParams,
    /// Half-width of the neighbour shell, in contact diameters.
    pub shell: f64,
    /// TC model (Luding & McNamara 1998): a contact within this time of a participant's
    /// previous contact conserves energy (0: off). See [`Store::recent_contact`].
    pub contact_duration: f64,
    /// The sector path: 0 or 1 runs the serial loop, k ≥ 2 the batched loop over at
    /// least k sectors (`batch.rs`).
    pub sectors: usize,
    /// Threads of the batched loop (0: all cores).
    pub threads: usize,
}

impl Default for EngineParams {
    fn default() -> Self {
        EngineParams {
            kind: EngineKind::Lazy,
            queue: QueueParams::default(),
            shell: DEFAULT_SHELL,
            contact_duration: 0.0,
            sectors: 0,
            threads: 0,
        }
    }
}

/// Shell half-width chosen from the measurements in `perf/README.md`.
pub const DEFAULT_SHELL: f64 = 0.2;

/// Particle tables larger than this get their partners prefetched in `predict`.
const PREFETCH_ABOVE_BYTES: usize = 1 << 20;

/// Why `run_until` returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    Time,
    Events,
    /// Nothing left to happen.
    Exhausted,
    /// The event rate diverged in vanishing simulated time (inelastic collapse, a
    /// particle chattering at rest): see [`Engine::runaway_report`].
    Runaway,
}

/// Events between runaway checks (a power of two: the check is a mask).
pub(crate) const RUNAWAY_WINDOW: u64 = 1 << 22;
/// A window whose event rate exceeds the run's earlier mean rate by this factor is a
/// runaway. Healthy runs change their rate by far less (a settling pour, the onset of
/// a gas: factors of 10–100); a collapse or a stopped clock diverges without bound.
const RUNAWAY_FACTOR: f64 = 1e6;

/// Where the runaway watch last looked: event count and time, and the run's start time.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Watch {
    events: u64,
    time: f64,
    start: f64,
}

/// What a checkpoint keeps of an engine: the synchronised states, the tallies and the
/// observer. An engine built from `states` at `time` and given the rest by
/// [`Engine::restore`] is the one a rebuild of the original gives, bit for bit, so a run
/// that rebuilds at each checkpoint continues identically whether or not it was killed in
/// between.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(bound = "O: Observer")]
pub struct Snapshot<O: Observer = ()> {
    pub time: f64,
    /// In external id order.
    pub states: Vec<State>,
    /// TC memory in external id order (empty without the TC model).
    pub last_contact: Vec<f64>,
    pub tallies: Tallies,
    watch: Watch,
    pub observer: O,
}

pub struct Engine<F: FreeFlight, P: PairLaw, W: Walls, O: Observer = (), Q: EventQueue = Calendar> {
    pub flight: F,
    pub law: P,
    pub walls: W,
    kind: EngineKind,
    store: Store,
    nbhd: Neighbourhood,
    queue: Q,
    queue_params: QueueParams,
    /// Whether the loop prefetches partners' records (large systems only).
    prefetch_partners: bool,
    /// The rebuild plans' workspace.
    scratch: RebuildScratch,
    time: f64,
    tallies: Tallies,
    /// Runaway watch (see `runaway`).
    watch: Watch,
    /// The first broken invariant seen inside the loop (see [`Engine::fault`]).
    fault: Option<Fault>,
    observer: O,
    /// The pool and buffers of the batched loop (`batch.rs`), with two or more threads.
    parallel: Option<Box<batch::Parallel>>,
    stamps: Option<batch::Stamps>,
}

impl<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue> Engine<F, P, W, O, Q> {
    /// Build an engine at time `t0` from states: every particle gets its shell, its
    /// neighbour list and its first event. Spins are dropped when the law has none.
    pub fn new(
        flight: F,
        law: P,
        walls: W,
        geometry: Geometry,
        states: Vec<State>,
        t0: f64,
        params: EngineParams,
    ) -> Result<Self, EngineError> {
        let n = states.len();
        if n as u64 > neighbours::INDEX_MASK as u64 {
            return Err(EngineError::TooManyParticles {
                n,
                limit: neighbours::INDEX_MASK as usize,
            });
        }
        let d = law.max_contact();
        // Cells hold the shell reach: CellGrid's own 1e-9 relative margin on the width
        // covers neighbours::SHELL_MARGIN. Particles are stored in cell order so that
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
        // Prefetching partners pays only when their records do not stay in L2 (2 MiB per
        // core here, shared with the lists and the calendar): measured in perf/pan.md.
        let prefetch_partners = n * std::mem::size_of::<Particle>() > PREFETCH_ABOVE_BYTES;
        let mut engine = Engine {
            flight,
            law,
            walls,
            kind: params.kind,
            store: Store {
                particles,
                spins,
                last_contact,
                contact_duration: params.contact_duration,
                events: vec![Event::NEVER; n],
                ids,
            },
            nbhd,
            // A placeholder without entries; rebuild_queue lays out the real one.
            queue: Q::laid_out(0, params.queue, t0, 1.0),
            queue_params: params.queue,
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
            observer: O::default(),
            parallel: None,
            stamps: None,
        };
        engine.rebuild_queue();
        if params.sectors >= 2 {
            engine
                .set_parallel(params.sectors, params.threads)
                .map_err(EngineError::Grid)?;
        }
        Ok(engine)
    }

    /// Re-predict every event and lay out a fresh queue (after velocities were changed
    /// from outside, e.g. by a thermostat or a restart).
    pub fn rebuild_queue(&mut self) {
        let n = self.store.len();
        for i in 0..n as u32 {
            let ev = self.predict(i);
            self.store.events[i as usize] = ev;
        }
        let (sum, count) = self
            .store
            .events
            .iter()
            .map(|e| e.time - self.time)
            .filter(|d| d.is_finite())
            .fold((0.0, 0usize), |(s, c), d| (s + d, c + 1));
        let mean = if count == 0 { 1.0 } else { sum / count as f64 };
        // Free the old queue before the new one is allocated (peak memory at large N).
        self.queue = Q::laid_out(0, self.queue_params, self.time, 1.0);
        self.queue = Q::laid_out(n, self.queue_params, self.time, mean);
        for i in 0..n as u32 {
            self.queue.set_rank(i, self.store.ids[i as usize]);
        }
        for i in 0..n as u32 {
            self.queue.schedule(i, self.store.events[i as usize].time);
        }
    }

    pub fn kind(&self) -> EngineKind {
        self.kind
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn len(&self) -> usize {
        self.store.len()
    }
    pub fn is_empty(&self) -> bool {
        self.store.is_empty()
    }
    pub fn counters(&self) -> Counters {
        self.tallies.counters
    }
    pub fn tallies(&self) -> &Tallies {
        &self.tallies
    }
    pub fn queue(&self) -> &Q {
        &self.queue
    }
    pub fn store(&self) -> &Store {
        &self.store
    }
    pub fn neighbourhood(&self) -> &Neighbourhood {
        &self.nbhd
    }
    pub fn observer(&self) -> &O {
        &self.observer
    }
    pub fn observer_mut(&mut self) -> &mut O {
        &mut self.observer
    }
    /// Take the observer's record, leaving a fresh one.
    pub fn take_observer(&mut self) -> O {
        std::mem::take(&mut self.observer)
    }

    /// Heap bytes held by the engine's tables.
    pub fn bytes(&self) -> usize {
        self.store.bytes()
            + self.nbhd.bytes()
            + self.scratch.bytes()
            + self.queue.bytes()
            + self.parallel.as_ref().map_or(0, |p| p.bytes())
    }

    #[inline(always)]
    pub fn position_at(&self, i: ParticleId, t: f64) -> DVec3 {
        self.store.position_at(&self.flight, i, t)
    }
    #[inline(always)]
    pub fn velocity_at(&self, i: ParticleId, t: f64) -> DVec3 {
        self.store.velocity_at(&self.flight, i, t)
    }
    pub fn spin(&self, i: ParticleId) -> DVec3 {
        self.store.spin(i)
    }

    /// Every particle's state at time `t ≥` each particle's own time, in external id
    /// order, without changing the engine (observers must not perturb the dynamics).
    pub fn states_at(&self, t: f64) -> Vec<State> {
        self.store.states_at(&self.flight, t)
    }

    /// Bring every particle to the current time (changes the stored state, not the physics).
    pub fn sync_all(&mut self) {
        let t = self.time;
        self.store.advance_all(&self.flight, t);
    }

    /// Bring every particle to the current time and take what a checkpoint keeps.
    pub fn snapshot(&mut self) -> Snapshot<O> {
        self.sync_all();
        let mut last_contact = vec![0.0; self.store.last_contact.len()];
        for (&t, &id) in self.store.last_contact.iter().zip(&self.store.ids) {
            last_contact[id as usize] = t;
        }
        Snapshot {
            time: self.time,
            states: self.states_at(self.time),
            last_contact,
            tallies: self.tallies,
            watch: self.watch,
            observer: self.observer.clone(),
        }
    }

    /// Give an engine just built from `s.states` at `s.time` the snapshot's tallies, TC
    /// memory and observer. Refuses a snapshot of another size, time or TC setting.
    pub fn restore(&mut self, s: &Snapshot<O>) -> Result<(), EngineError> {
        let tc = self.store.last_contact.len();
        if s.states.len() != self.len() || s.time != self.time || s.last_contact.len() != tc {
            return Err(EngineError::SnapshotMismatch {
                snapshot: (s.states.len(), s.time, s.last_contact.len()),
                engine: (self.len(), self.time, tc),
            });
        }
        for (t, &id) in self.store.last_contact.iter_mut().zip(&self.store.ids) {
            *t = s.last_contact[id as usize];
        }
        self.tallies = s.tallies;
        self.watch = s.watch;
        self.observer = s.observer.clone();
        // The TC memory enters resolutions only, never predictions: the queue stands.
        Ok(())
    }

    /// Replace velocities and spins (thermostat, quench): every event is re-predicted.
    /// Velocities and spins are given in external id order.
    pub fn set_velocities(&mut self, vel: &[DVec3], spin: Option<&[DVec3]>) {
        self.sync_all();
        let store = &mut self.store;
        for (p, &id) in store.particles.iter_mut().zip(&store.ids) {
            p.vel = vel[id as usize];
            p.counter = p.counter.wrapping_add(1);
        }
        if let (true, Some(s)) = (P::SPIN, spin) {
            for (w, &id) in store.spins.iter_mut().zip(&store.ids) {
                *w = s[id as usize];
            }
        }
        self.rebuild_queue();
    }

    /// Process events with time ≤ `t_end`, at most `max_events` of them. On a time stop
    /// the engine's clock is set to `t_end` (no event lies in between).
    pub fn run_until(&mut self, t_end: f64, max_events: u64) -> Stop {
        match self.kind {
            EngineKind::Lazy if self.parallel.is_some() => self.run_batched(t_end, max_events),
            EngineKind::Lazy => self.run_loop::<false>(t_end, max_events),
            EngineKind::Reference => self.run_loop::<true>(t_end, max_events),
        }
    }

    fn run_loop<const REFERENCE: bool>(&mut self, t_end: f64, max_events: u64) -> Stop {
        let mut done = 0u64;
        loop {
            if done >= max_events {
                return Stop::Events;
            }
            let first = match self.queue.peek() {
                None => {
                    if t_end.is_finite() {
                        self.time = self.time.max(t_end);
                    }
                    return Stop::Exhausted;
                }
                Some((_, t)) if t > t_end => {
                    self.time = t_end;
                    return Stop::Time;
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
            if let Some(k) = self.queue.peek_next_except(partner) {
                self.prefetch_records_of(k);
            }
            self.step::<REFERENCE>();
            // Large systems: the next event's records arrived during this one; ask for
            // its listed partners, which its scan reads, for its partner's records,
            // which a pair event reads first, and for its second-best partner's record,
            // which a stale pop reads for its fallback.
            if self.prefetch_partners
                && let Some(k) = self.queue.peek_first()
            {
                prefetch_partners(&self.store.particles, self.nbhd.lists.of(k));
                let ev = &self.store.events[k as usize];
                let (j, alt) = (ev.partner, ev.alt.partner);
                if j != NO_PARTNER {
                    self.prefetch_records_of(j);
                }
                if alt != NO_PARTNER {
                    prefetch(&self.store.particles[alt as usize]);
                }
            }
            done += 1;
            if self.tallies.counters.events & (RUNAWAY_WINDOW - 1) == 0 && self.runaway() {
                return Stop::Runaway;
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

    /// A diagnosis after [`Stop::Runaway`]: the time, how far the next 10⁴ events move
    /// the clock, and the particles most involved in them (external ids, with their pair
    /// and wall events).
    pub fn runaway_report(&mut self) -> String {
        let (t, events) = (self.time, self.tallies.counters.events);
        let mut count: std::collections::HashMap<u32, (u32, u32)> = Default::default();
        for _ in 0..10_000 {
            let processed = match self.kind {
                EngineKind::Lazy => self.step::<false>(),
                EngineKind::Reference => self.step::<true>(),
            };
            match processed {
                Some(Processed::Pair(a, b)) => {
                    count.entry(a).or_default().0 += 1;
                    count.entry(b).or_default().0 += 1;
                }
                Some(Processed::Wall(a, _)) => count.entry(a).or_default().1 += 1,
                Some(_) => {}
                None => break,
            }
        }
        let span = self.time - t;
        let mut top: Vec<_> = count.into_iter().collect();
        top.sort_by_key(|&(id, (p, w))| (std::cmp::Reverse(p + w), id));
        let who: Vec<String> = top
            .iter()
            .take(5)
            .map(|&(i, (p, w))| format!("id {} ({p} pair, {w} wall)", self.store.id(i)))
            .collect();
        format!(
            "runaway event rate at t = {t:.9} s after {events} events: the next 10^4 events \
             advanced the clock by {span:.3e} s (inelastic collapse, or a particle chattering \
             at rest). Most involved: {}. The TC model (collisions.tc_time, \
             collisions.wall_tc_time) bounds such contact rates.",
            who.join(", ")
        )
    }

    /// One event. Returns what it did. Always inlined into the run loop: with its cold
    /// second caller (`runaway_report`) LLVM kept it out of line (+1.3% instructions).
    #[inline(always)]
    pub fn step<const REFERENCE: bool>(&mut self) -> Option<Processed> {
        let (i, t) = self.queue.pop()?;
        Some(self.process::<REFERENCE, false>(i, t))
    }

    /// The event of `i` at `t`, just popped from the queue. `STAMP`: mark everything it
    /// writes for the batched loop's validation (`batch.rs`).
    #[inline(always)]
    pub(crate) fn process<const REFERENCE: bool, const STAMP: bool>(
        &mut self,
        i: ParticleId,
        t: f64,
    ) -> Processed {
        if STAMP {
            self.stamp(i);
        }
        if t < self.time {
            self.note_time_reversal(i, t);
        }
        self.time = t;
        if REFERENCE {
            self.store.advance_all(&self.flight, t);
        }
        let ev = self.store.events[i as usize];
        self.tallies.counters.events += 1;
        let what = match ev.cause {
            Cause::Pair => {
                let j = ev.partner;
                if self.store.particles[j as usize].counter != ev.partner_counter {
                    self.tallies.counters.stale += 1;
                    self.store.advance(&self.flight, i, t);
                    let alt = ev.alt.partner;
                    let alt_counter =
                        (alt != NO_PARTNER).then(|| self.store.particles[alt as usize].counter);
                    match ev.fallback(alt_counter) {
                        Some(next) => {
                            self.tallies.counters.stale_fallbacks += 1;
                            self.store.events[i as usize] = next;
                            self.queue.schedule(i, next.time);
                        }
                        None => self.schedule(i),
                    }
                    Processed::Stale(i)
                } else {
                    if STAMP {
                        self.stamp(j);
                    }
                    self.collide_pair(i, j, t);
                    // Large systems: ask for both scans' partners before the first one,
                    // so that `j`'s wait on memory overlaps `i`'s scan.
                    if self.prefetch_partners {
                        prefetch_partners(&self.store.particles, self.nbhd.lists.of(j));
                    }
                    self.schedule(i);
                    self.schedule(j);
                    Processed::Pair(i, j)
                }
            }
            Cause::Shell => {
                self.store.advance(&self.flight, i, t);
                self.rebuild_shell::<STAMP>(i);
                self.schedule(i);
                Processed::Shell(i)
            }
            Cause::Wall => {
                self.store.advance(&self.flight, i, t);
                let recent = self.store.recent_contact(i, t);
                let store = &mut self.store;
                let p = &mut store.particles[i as usize];
                let mut no_spin = DVec3::ZERO;
                let spin = if P::SPIN {
                    &mut store.spins[i as usize]
                } else {
                    &mut no_spin
                };
                let hit = self.walls.collide(p, spin, ev.aux, t, recent);
                if let Some(h) = hit {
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
                    if self.walls.in_tc_model(ev.aux) {
                        self.store.touch(i, t);
                    }
                    self.observer.wall(&event);
                } else {
                    self.tallies.counters.wall_rechecks += 1;
                }
                self.schedule(i);
                Processed::Wall(i, ev.aux)
            }
            Cause::None => unreachable!("a never-event was popped"),
        };
        if O::LOGS {
            self.log(what, t);
        }
        what
    }

    /// Tell the observer what an event did, in external ids.
    pub(crate) fn log(&mut self, what: Processed, t: f64) {
        let id = |k: u32| self.store.ids[k as usize];
        let external = match what {
            Processed::Pair(a, b) => Processed::Pair(id(a), id(b)),
            Processed::Shell(a) => Processed::Shell(id(a)),
            Processed::Wall(a, w) => Processed::Wall(id(a), w),
            Processed::Stale(a) => Processed::Stale(id(a)),
        };
        self.observer.processed(&LogEntry {
            time: t,
            what: external,
        });
    }

    /// A popped event earlier than the clock: a broken queue or prediction. The run
    /// goes on to the end of its stretch, where [`Engine::fault`] stops it.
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

    /// The cheap invariants kept inside the loop: the clock never ran backwards, and no
    /// collision was found deeper than `overlap_tol` contact diameters. The first
    /// violation, named by particles (external ids), event and time.
    pub fn fault(&self, overlap_tol: f64) -> Option<Fault> {
        if let Some(f) = &self.fault {
            return Some(f.clone());
        }
        let c = self.tallies.counters;
        (c.overlap_max > overlap_tol).then(|| {
            let d = self.tallies.deepest;
            Fault::OverlappedCollision {
                pair: d.pair,
                depth: c.overlap_max,
                time: d.time,
                tolerance: overlap_tol,
                count: c.overlapped_collisions,
            }
        })
    }

    /// The full check (`run.invariants = "full"`), O(N): every state finite and no
    /// particle ahead of the clock; each queue entry equal to its particle's stored
    /// event and not in the past; no pair closer than `1 − overlap_tol` contact distances.
    /// The first violation, named by particles (external ids) and time.
    pub fn check_invariants(&self, overlap_tol: f64) -> Result<(), Fault> {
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
            let (ev, queued) = (store.events[i].time, self.queue.time_of(i as u32));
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
        let (depth, i, j) = self.deepest_overlap();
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

    /// Re-center `i`'s shell on its current position and rebuild its list entries (and
    /// its entries in its partners' lists) from the grid: planned, then applied.
    fn rebuild_shell<const STAMP: bool>(&mut self, i: ParticleId) {
        let iu = i as usize;
        let was = self.store.particles[iu].cell;
        let pos = self.store.particles[iu].pos;
        let r = self
            .nbhd
            .plan_rebuild(i, pos, was, self.prefetch_partners, &mut self.scratch);
        if STAMP {
            self.stamp_rebuild(r);
        }
        self.nbhd.apply_rebuild(i, r, &self.scratch);
        let p = &mut self.store.particles[iu];
        p.pos = r.centre;
        p.cell = r.to;
        self.tallies.counters.shell += 1;
    }

    fn collide_pair(&mut self, i: ParticleId, j: ParticleId, t: f64) {
        let r = pair_collision(
            self.flight,
            self.law,
            &self.nbhd.cells,
            &self.store,
            i,
            j,
            t,
        );
        self.apply_pair(i, j, t, &r);
    }

    /// Write a pair collision's result: records, spins, TC memory, tallies, observer.
    #[inline(always)]
    pub(crate) fn apply_pair(&mut self, i: ParticleId, j: ParticleId, t: f64, r: &PairResult) {
        let (iu, ju) = (i as usize, j as usize);
        if r.depth > 0.0 {
            self.note_overlap(i, j, r.depth, t);
        }
        self.store.particles[iu] = r.pi;
        self.store.particles[ju] = r.pj;
        if P::SPIN {
            self.store.spins[iu] = r.wi;
            self.store.spins[ju] = r.wj;
        }
        self.store.touch(i, t);
        self.store.touch(j, t);
        if r.roundoff {
            self.tallies.counters.roundoff_separations += 1;
        }
        self.observer.pair(t, r.dist, r.jn);
        self.tallies.counters.pair += 1;
    }

    #[inline(always)]
    fn schedule(&mut self, i: ParticleId) {
        let ev = self.predict(i);
        self.store.events[i as usize] = ev;
        self.queue.schedule(i, ev.time);
    }

    /// `i`'s earliest event from now (see `prediction::predict`).
    #[inline]
    fn predict(&mut self, i: ParticleId) -> Event {
        let k = Kernels {
            flight: self.flight,
            law: self.law,
            walls: &self.walls,
        };
        prediction::predict(
            &k,
            &self.store.particles[..],
            &self.nbhd,
            i,
            self.nbhd.centres[i as usize],
            self.nbhd.lists.of(i),
            self.time,
            self.prefetch_partners,
            &mut self.tallies.walls,
        )
    }

    /// Hint that `i`'s own records will be read soon: its particle, event and list, and
    /// in large systems its shell centre and queue entry, which its re-prediction and
    /// rescheduling read.
    #[inline(always)]
    fn prefetch_records_of(&self, i: ParticleId) {
        let iu = i as usize;
        prefetch(&self.store.particles[iu]);
        prefetch(&self.store.events[iu]);
        prefetch(self.nbhd.lists.of(i).as_ptr());
        if self.prefetch_partners {
            prefetch(&self.nbhd.centres[iu]);
            self.queue.prefetch_entry(i);
        }
    }

    /// Largest overlap depth between any two particles now, in units of the contact
    /// distance (a scan over the cell grid; for checks, not for the hot loop).
    pub fn overlap_scan(&self) -> f64 {
        self.deepest_overlap().0
    }

    /// The deepest overlap now (in contact diameters, 0 if none) and its pair (internal).
    fn deepest_overlap(&self) -> (f64, u32, u32) {
        let t = self.time;
        let d = self.law.contact(t);
        let mut worst = (0.0, 0, 0);
        // Any two particles closer than d have touching shells, so they are listed.
        for i in 0..self.len() as u32 {
            let ri = self.position_at(i, t);
            for &e in self.nbhd.lists.of(i) {
                let (j, image) = neighbours::unpack(e);
                if j > i {
                    let dist = (self.position_at(j, t) + self.nbhd.shifts[image] - ri).length();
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

    /// Translational and rotational kinetic energy per unit mass at the current time:
    /// `(Σ v²/2, Σ (I/m) ω²/2)`.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let t = self.time;
        let tr: f64 = (0..self.len() as u32)
            .map(|i| 0.5 * self.velocity_at(i, t).length_squared())
            .sum();
        let d = self.law.contact(t);
        let inertia = crate::collide::walton::INERTIA_SHAPE * d * d / 4.0;
        let rot: f64 = if P::SPIN {
            self.store
                .spins
                .iter()
                .map(|w| 0.5 * inertia * w.length_squared())
                .sum()
        } else {
            0.0
        };
        (tr, rot)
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
    cells: &CellGrid,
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
    let dr = cells.min_image(pj.pos - pi.pos);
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
