//! The event-driven engine: what the scenes and runs see of it. [`Engine`] holds the
//! scene's kernels, its observer and the serial core's [`World`] (`serial/`: the store,
//! the neighbourhood, the calendar and the loop pop → advance the participants →
//! resolve → re-predict), and with `engine.sectors ≥ 2` the sector engine
//! (`sectors/`), which cuts the calendar by sectors and runs their interiors on threads
//! through the loop's hook. The serial core never names the sector engine.
//!
//! The engine is generic over the scene's free flight, pair law and walls (and its
//! observer and queue), so each scene gets its own monomorphised loop. The *reference*
//! engine (the paper's footnote 17) runs the same loop but advances every particle at
//! every event; it exists to check the lazy one and to measure what laziness buys.

pub mod sectors;
pub mod serial;
pub mod trace;

pub use serial::{
    calendar, cells, error, event, flight, neighbourhood, observer, order, pair_law, prediction,
    queue, shell_lists, slots, store, tallies, walls,
};

pub use crate::state::State;
pub use calendar::{Calendar, CalendarStats};
pub use cells::CellGrid;
pub use error::{EngineError, Fault};
pub use event::{Candidate, Cause, Event, LogEntry, NO_PARTNER, ParticleId, Processed};
pub use flight::{FreeFlight, Gravity, Straight};
pub use neighbourhood::{ListChange, Neighbourhood, RebuildScratch};
pub use observer::{EventLog, Observer, Virial, WallLog};
pub use pair_law::{Elastic, Growing, PairLaw, Rough, Smooth};
pub use queue::{EventQueue, ReferenceQueue};
pub use sectors::ZoneStats;
pub use serial::{DEFAULT_EVENTS_PER_BUCKET, Geometry, QueueParams, Stop};
pub use shell_lists::NeighbourLists;
pub use store::{Particle, Store};
pub use tallies::{Counters, Deepest, Tallies, WallTally};
pub use walls::{NoWalls, RECHECK, WallEvent, WallHit, Walls};

use glam::DVec3;
use order::OrderWatch;
use prediction::Kernels;
use sectors::layout::{self, Layout};
use serial::{Watch, World, WorldParams};

/// Lazy (Lubachevsky) or reference (advance everybody at every event).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineKind {
    Lazy,
    Reference,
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
    /// The sector engine: 0 or 1 runs the serial loop, k ≥ 2 the sector engine with k
    /// sectors (`sectors/`); the run's rule for 0 is the driver's.
    pub sectors: usize,
    /// Threads of the sector engine (0: all cores).
    pub threads: usize,
    /// Testing the sector engine: how far, in events of one sector, the interior runs
    /// past the earliest border event (0: up to it). A lag lets violations happen.
    pub zone_lag: f64,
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
            zone_lag: 0.0,
        }
    }
}

/// Shell half-width chosen from the measurements in `perf/README.md`.
pub const DEFAULT_SHELL: f64 = 0.2;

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
    observer: O,
    /// The serial loop's state: every particle, the cells, the lists, the calendar.
    world: World<Q>,
    /// The sector engine's calendars over the one sector (two or more sectors).
    zones: Option<Box<sectors::Zones<Q>>>,
    /// The watch over the records' order in memory (large serial lazy worlds only).
    order: Option<OrderWatch>,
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
        let k = Kernels {
            flight,
            law,
            walls: &walls,
        };
        let n = states.len();
        let built = WorldParams {
            queue: params.queue,
            shell: params.shell,
            contact_duration: params.contact_duration,
        };
        let mut whole = World::build(&k, geometry, states, t0, &built)?;
        let count = params.sectors.min(layout::MAX_SECTORS);
        let zones = if count < 2 || params.kind == EngineKind::Reference || n < 2 {
            None
        } else {
            Some(Box::new(Self::cut(&mut whole, geometry, count, &params)))
        };
        let mut engine = Engine {
            flight,
            law,
            walls,
            kind: params.kind,
            observer: O::default(),
            world: whole,
            zones,
            order: None,
        };
        engine.watch_order(true);
        Ok(engine)
    }

    /// The sector engine's calendars over `whole`, cut into `count` sectors.
    fn cut(
        whole: &mut World<Q>,
        geometry: Geometry,
        count: usize,
        params: &EngineParams,
    ) -> sectors::Zones<Q> {
        // Sectors of equal load, the load being particles (events follow them).
        let grid = &whole.nbhd.cells;
        let dims = grid.dims();
        let mut load = vec![0.0; (dims[0] * dims[1] * dims[2]) as usize];
        for p in &whole.store.particles {
            load[p.cell as usize] += 1.0;
        }
        // More threads than cores only adds waits: a descheduled thread stalls whoever
        // waits for it at the next phase.
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = if params.threads == 0 {
            cores
        } else {
            params.threads.min(cores)
        };
        // The calendars (the sectors' and the border's) are named by a 64-bit mask.
        let lay = Layout::cut(dims, geometry.periodic, &load, count.min(63));
        sectors::Zones::split(whole, &lay, params.queue, params.zone_lag, threads)
    }

    /// The scene's kernels as the loop's rules read them, the world and the observer,
    /// borrowed apart.
    pub(crate) fn parts(&mut self) -> (Kernels<'_, F, P, W>, &mut World<Q>, &mut O) {
        let k = Kernels {
            flight: self.flight,
            law: self.law,
            walls: &self.walls,
        };
        (k, &mut self.world, &mut self.observer)
    }

    /// Re-predict every event and lay out a fresh queue (after velocities were changed
    /// from outside, e.g. by a thermostat or a restart).
    pub fn rebuild_queue(&mut self) {
        let (k, world, _) = self.parts();
        world.rebuild_queue(&k);
        if let Some(z) = self.zones.as_deref_mut() {
            z.lay_out(&mut self.world);
        }
    }

    pub fn kind(&self) -> EngineKind {
        self.kind
    }
    pub fn time(&self) -> f64 {
        self.world.time
    }
    pub fn len(&self) -> usize {
        self.world.store.len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn counters(&self) -> Counters {
        self.tallies().counters
    }
    pub fn tallies(&self) -> Tallies {
        self.world.tallies
    }
    /// The serial loop's queue (its layout and statistics; with sectors, the calendar
    /// that ran last).
    pub fn queue(&self) -> &Q {
        &self.world.queue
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
        self.world.bytes()
    }

    /// Every particle's state at time `t ≥` each particle's own time, in external id
    /// order, without changing the engine (observers must not perturb the dynamics).
    pub fn states_at(&self, t: f64) -> Vec<State> {
        self.world.store.states_at(&self.flight, t)
    }

    /// Each particle's TC memory by stable id (empty without the TC model).
    fn last_contacts(&self) -> Vec<f64> {
        let store = &self.world.store;
        if store.last_contact.is_empty() {
            return Vec::new();
        }
        let mut out = vec![0.0; self.len()];
        for (&t, &id) in store.last_contact.iter().zip(&store.ids) {
            out[id as usize] = t;
        }
        out
    }

    /// Bring every particle to the current time (changes the stored state, not the physics).
    pub fn sync_all(&mut self) {
        let t = self.time();
        self.world.sync_to(&self.flight, t);
    }

    /// Bring every particle to the current time and take what a checkpoint keeps.
    pub fn snapshot(&mut self) -> Snapshot<O> {
        self.sync_all();
        Snapshot {
            time: self.time(),
            states: self.states_at(self.time()),
            last_contact: self.last_contacts(),
            tallies: self.tallies(),
            watch: self.world.watch,
            observer: self.observer.clone(),
        }
    }

    /// Give an engine just built from `s.states` at `s.time` the snapshot's tallies, TC
    /// memory and observer. Refuses a snapshot of another size, time or TC setting.
    pub fn restore(&mut self, s: &Snapshot<O>) -> Result<(), EngineError> {
        let tc = if self.world.store.last_contact.is_empty() {
            0
        } else {
            self.len()
        };
        if s.states.len() != self.len() || s.time != self.time() || s.last_contact.len() != tc {
            return Err(EngineError::SnapshotMismatch {
                snapshot: (s.states.len(), s.time, s.last_contact.len()),
                engine: (self.len(), self.time(), tc),
            });
        }
        let store = &mut self.world.store;
        for (t, &id) in store.last_contact.iter_mut().zip(&store.ids) {
            *t = s.last_contact[id as usize];
        }
        self.world.tallies = s.tallies;
        self.world.watch = s.watch;
        self.observer = s.observer.clone();
        // The TC memory enters resolutions only, never predictions: the queue stands.
        Ok(())
    }

    /// Replace velocities and spins (thermostat, quench): every event is re-predicted.
    /// Velocities and spins are given in external id order.
    pub fn set_velocities(&mut self, vel: &[DVec3], spin: Option<&[DVec3]>) {
        self.sync_all();
        let store = &mut self.world.store;
        for (p, &id) in store.particles.iter_mut().zip(&store.ids) {
            if let Some(&v) = vel.get(id as usize) {
                p.vel = v;
                p.counter = p.counter.wrapping_add(1);
            }
        }
        if let (true, Some(s)) = (P::SPIN, spin) {
            for (w, &id) in store.spins.iter_mut().zip(&store.ids) {
                if let Some(&v) = s.get(id as usize) {
                    *w = v;
                }
            }
        }
        self.rebuild_queue();
    }

    /// Process events with time ≤ `t_end`, at most `max_events` of them. On a time stop
    /// the engine's clock is set to `t_end` (no event lies in between).
    pub fn run_until(&mut self, t_end: f64, max_events: u64) -> Stop {
        let kind = self.kind;
        let k = Kernels {
            flight: self.flight,
            law: self.law,
            walls: &self.walls,
        };
        let (world, obs) = (&mut self.world, &mut self.observer);
        if let Some(z) = self.zones.as_deref_mut() {
            return z.run_until(world, &k, obs, t_end, max_events);
        }
        let halt = match (kind, self.order.as_mut()) {
            (EngineKind::Lazy, None) => {
                world
                    .run_loop::<F, P, W, O, (), false>(&k, obs, t_end, max_events, &mut ())
                    .0
            }
            (EngineKind::Lazy, Some(watch)) => {
                // In stretches to the watch's next look.
                let mut left = max_events;
                loop {
                    let events = world.tallies.counters.events;
                    let stretch = left.min(watch.next_look.saturating_sub(events).max(1));
                    let (halt, done) =
                        world.run_loop::<F, P, W, O, (), false>(&k, obs, t_end, stretch, &mut ());
                    left -= done;
                    if world.tallies.counters.events >= watch.next_look {
                        Self::look_at_order(world, watch);
                    }
                    if halt != serial::Halt::Stop(Stop::Events) || left == 0 {
                        break halt;
                    }
                }
            }
            (EngineKind::Reference, _) => {
                world
                    .run_loop::<F, P, W, O, (), true>(&k, obs, t_end, max_events, &mut ())
                    .0
            }
        };
        match halt {
            serial::Halt::Stop(stop) => stop,
            serial::Halt::Bound => unreachable!("the serial loop has no bound"),
        }
    }

    /// Renumber a large world along the space-filling curve when its order has decayed
    /// (`order.rs`), and set the next look.
    fn look_at_order(world: &mut World<Q>, watch: &mut OrderWatch) {
        if order::spread(&world.nbhd) > order::DECAYED * watch.fresh {
            world.renumber(&world.space_filling_order());
            watch.fresh = order::spread(&world.nbhd);
            watch.renumbered += 1;
        }
        watch.looked(world.store.len(), world.tallies.counters.events);
    }

    /// Renumber the particles along the space-filling curve now, whatever the order's
    /// state (for tests and measurements: a relabelling changes no result).
    pub fn renumber_now(&mut self) {
        let order = self.world.space_filling_order();
        self.renumber(&order);
    }

    /// Relabel the particles: the new internal index `k` is the old `order[k]` (a
    /// permutation of `0..len`). Changes no result (`order.rs`). The serial engine's
    /// only: the sector engine keeps indices of its own.
    pub fn renumber(&mut self, order: &[u32]) {
        assert!(self.zones.is_none(), "the sector engine is not renumbered");
        self.world.renumber(order);
        if let Some(w) = self.order.as_mut() {
            w.fresh = order::spread(&self.world.nbhd);
        }
    }

    /// Keep the order watch (serial lazy worlds of at least `order::RENUMBER_ABOVE`
    /// particles, the default) or drop it: for measuring what renumbering buys.
    pub fn watch_order(&mut self, on: bool) {
        let watched = on
            && self.zones.is_none()
            && self.kind == EngineKind::Lazy
            && self.len() >= order::RENUMBER_ABOVE;
        self.order = watched.then(|| {
            OrderWatch::new(
                self.len(),
                order::spread(&self.world.nbhd),
                self.counters().events,
            )
        });
    }

    /// How many times the order watch renumbered the particles (0 without a watch).
    pub fn renumberings(&self) -> u64 {
        self.order.map_or(0, |w| w.renumbered)
    }

    /// The records' spread in memory (`order::spread`), now.
    pub fn order_spread(&self) -> f64 {
        order::spread(&self.world.nbhd)
    }

    /// A diagnosis after [`Stop::Runaway`]: the time, how far the next 10⁴ events move
    /// the clock, and the particles most involved in them (external ids, with their pair
    /// and wall events).
    pub fn runaway_report(&mut self) -> String {
        if self.zones.is_some() {
            let (t, events) = (self.time(), self.counters().events);
            self.run_until(f64::INFINITY, 10_000);
            let span = self.time() - t;
            return format!(
                "runaway event rate at t = {t:.9} s after {events} events: the next 10^4 events \
                 advanced the clock by {span:.3e} s (inelastic collapse, or a particle \
                 chattering at rest; run with engine.sectors = 1 to name the particles). The TC \
                 model (collisions.tc_time, collisions.wall_tc_time) bounds such contact rates."
            );
        }
        let kind = self.kind;
        let (k, sector, obs) = self.parts();
        let (t, events) = (sector.time, sector.tallies.counters.events);
        let mut count: std::collections::HashMap<u32, (u32, u32)> = Default::default();
        for _ in 0..10_000 {
            let processed = match kind {
                EngineKind::Lazy => sector.step::<F, P, W, O, false>(&k, obs),
                EngineKind::Reference => sector.step::<F, P, W, O, true>(&k, obs),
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
        let span = sector.time - t;
        let mut top: Vec<_> = count.into_iter().collect();
        top.sort_by_key(|&(id, (p, w))| (std::cmp::Reverse(p + w), id));
        let who: Vec<String> = top
            .iter()
            .take(5)
            .map(|&(i, (p, w))| format!("id {} ({p} pair, {w} wall)", sector.store.id(i)))
            .collect();
        format!(
            "runaway event rate at t = {t:.9} s after {events} events: the next 10^4 events \
             advanced the clock by {span:.3e} s (inelastic collapse, or a particle chattering \
             at rest). Most involved: {}. The TC model (collisions.tc_time, \
             collisions.wall_tc_time) bounds such contact rates.",
            who.join(", ")
        )
    }

    /// One serial event. Returns what it did (`None` when nothing is left, and on the
    /// sector engine, whose calendars take their events in supersteps).
    pub fn step(&mut self) -> Option<Processed> {
        if self.zones.is_some() {
            return None;
        }
        let kind = self.kind;
        let (k, sector, obs) = self.parts();
        match kind {
            EngineKind::Lazy => sector.step::<F, P, W, O, false>(&k, obs),
            EngineKind::Reference => sector.step::<F, P, W, O, true>(&k, obs),
        }
    }

    /// The cheap invariants kept inside the loop: the clock never ran backwards, and no
    /// collision was found deeper than `overlap_tol` contact diameters. The first
    /// violation, named by particles (external ids), event and time.
    pub fn fault(&self, overlap_tol: f64) -> Option<Fault> {
        // The zones' violation first: what it broke (a time reversal, say) follows from it.
        if let Some(f) = self.zones.as_deref().and_then(|z| z.fault.as_ref()) {
            return Some(f.clone());
        }
        if let Some(f) = self.world.fault() {
            return Some(f.clone());
        }
        let t = self.tallies();
        (t.counters.overlap_max > overlap_tol).then_some(Fault::OverlappedCollision {
            pair: t.deepest.pair,
            depth: t.counters.overlap_max,
            time: t.deepest.time,
            tolerance: overlap_tol,
            count: t.counters.overlapped_collisions,
        })
    }

    /// The full check (`run.invariants = "full"`), O(N): every state finite and no
    /// particle ahead of the clock; each queue entry equal to its particle's stored
    /// event and not in the past; no pair closer than `1 − overlap_tol` contact distances.
    /// The first violation, named by particles (external ids) and time.
    pub fn check_invariants(&self, overlap_tol: f64) -> Result<(), Fault> {
        let w = &self.world;
        match self.zones.as_deref() {
            None => {
                w.check_invariants(&self.flight, &self.law, overlap_tol, |i| w.queue.time_of(i))
            }
            Some(z) => w.check_invariants(&self.flight, &self.law, overlap_tol, |i| {
                z.queued_time(w, i)
            }),
        }
    }

    /// Largest overlap depth between any two particles now, in units of the contact
    /// distance (a scan over the neighbour lists; for checks, not for the hot loop).
    pub fn overlap_scan(&self) -> f64 {
        self.world.deepest_overlap(&self.flight, &self.law).0
    }

    /// Translational and rotational kinetic energy per unit mass at the current time:
    /// `(Σ v²/2, Σ (I/m) ω²/2)`.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let t = self.time();
        let states = self.states_at(t);
        let tr: f64 = states.iter().map(|s| 0.5 * s.vel.length_squared()).sum();
        let d = self.law.contact(t);
        let inertia = crate::collide::walton::INERTIA_SHAPE * d * d / 4.0;
        let rot: f64 = if P::SPIN {
            states
                .iter()
                .map(|s| 0.5 * inertia * s.spin.length_squared())
                .sum()
        } else {
            0.0
        };
        (tr, rot)
    }

    /// Sectors the engine runs (1 on the serial path).
    pub fn sectors(&self) -> usize {
        self.zones.as_deref().map_or(1, |z| z.sectors())
    }

    /// Threads the loop runs on: those asked for, at most the sectors and the cores.
    pub fn threads(&self) -> usize {
        self.zones.as_deref().map_or(1, |z| z.threads())
    }

    /// CPU seconds of the engine's own threads since it was built (0 on the serial path,
    /// where the caller's thread does the work).
    pub fn pool_cpu_seconds(&self) -> f64 {
        self.zones.as_deref().map_or(0.0, |z| z.cpu)
    }

    /// What the sector engine did (`None` on the serial path), with how the cut was made.
    pub fn sector_stats(&self) -> Option<(ZoneStats, &'static str)> {
        self.zones.as_deref().map(|z| (z.stats, z.how))
    }
}
