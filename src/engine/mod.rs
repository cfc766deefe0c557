//! The event-driven engine: particles with lazy local times, a cell grid, a calendar of
//! one event per particle, and the loop pop → advance the participants → resolve →
//! re-predict.
//!
//! The engine is generic over the scene's free flight, pair law and walls, so each scene
//! gets its own monomorphised loop. The *reference* engine (the paper's footnote 17)
//! runs the same loop but advances every particle at every event; it exists to check the
//! lazy one and to measure what laziness buys.
//!
//! An engine owns all of its state (no globals), so a sector scheduler can later run one
//! engine per partition.

pub mod calendar;
pub mod cells;
pub mod counters;
pub mod event;
pub mod flight;
pub mod neighbours;
pub mod pair_law;
pub mod particles;
pub mod slots;
pub mod walls;

use glam::DVec3;

pub use calendar::{Calendar, CalendarStats};
pub use cells::CellGrid;
pub use counters::Counters;
pub use event::{Candidate, Cause, Event, LogEntry, NO_PARTNER, Processed};
pub use flight::{FreeFlight, Gravity, Straight};
pub use neighbours::NeighbourLists;
pub use pair_law::{Elastic, Growing, PairLaw, Rough, Smooth};
pub use particles::{Particle, ParticleId, State};
pub use walls::{NoWalls, RECHECK, WallEvent, WallHit, Walls};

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
    /// previous contact conserves energy (0: off). See [`Engine::recent_contact`].
    pub contact_duration: f64,
}

impl Default for EngineParams {
    fn default() -> Self {
        EngineParams {
            kind: EngineKind::Lazy,
            queue: QueueParams::default(),
            shell: DEFAULT_SHELL,
            contact_duration: 0.0,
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
const RUNAWAY_WINDOW: u64 = 1 << 22;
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

/// What a checkpoint keeps of an engine: the synchronised states and the run's tallies.
/// An engine built from `states` at `time` and given the rest by [`Engine::restore`] is
/// the one a rebuild of the original gives, bit for bit, so a run that rebuilds at each
/// checkpoint continues identically whether or not it was killed in between.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    pub time: f64,
    /// In external id order.
    pub states: Vec<State>,
    /// TC memory in external id order (empty without the TC model).
    pub last_contact: Vec<f64>,
    pub counters: Counters,
    watch: Watch,
    virial: f64,
    deepest: (u32, u32, f64),
    /// The wall set's tallies ([`Walls::tallies`]).
    walls: Vec<u64>,
    /// The wall log, if on: the hits not yet taken by an observer.
    wall_log: Option<Vec<WallEvent>>,
}

pub struct Engine<F: FreeFlight, P: PairLaw, W: Walls> {
    pub flight: F,
    pub law: P,
    pub walls: W,
    kind: EngineKind,
    particles: Vec<Particle>,
    spins: Vec<DVec3>,
    /// Time of each particle's last contact, kept only when the TC model is on.
    last_contact: Vec<f64>,
    contact_duration: f64,
    events: Vec<Event>,
    calendar: Calendar,
    cells: CellGrid,
    lists: NeighbourLists,
    /// Shell centres (the positions of the last rebuild). The grid keeps a copy in its
    /// cell rows for neighbour searches; `rebuild_shell` updates both.
    centres: Vec<DVec3>,
    half_width: f64,
    /// Image shifts by code, padded to 32 so that any 5-bit code indexes without a
    /// bounds check in the list scan.
    shifts: [DVec3; 32],
    /// Whether any axis is periodic (else every image shift is zero).
    periodic: bool,
    /// Whether `predict` prefetches its partners' records (large systems only).
    prefetch_partners: bool,
    /// Reused buffer of a rebuild's new list entries.
    scratch: Vec<u32>,
    scratch_old: Vec<u32>,
    marks: neighbours::PartnerMarks,
    queue: QueueParams,
    /// External id of each internal index: particles are stored in cell order so that
    /// neighbours sit close in memory; every input and output uses external ids.
    ids: Vec<u32>,
    time: f64,
    counters: Counters,
    /// Runaway watch (see `runaway`).
    watch: Watch,
    /// Σ over pair collisions of `r_ij · Δp_i / m` (the collision virial).
    virial: f64,
    log: Option<Vec<LogEntry>>,
    /// The first broken invariant seen inside the loop (see [`Engine::fault`]).
    fault: Option<String>,
    /// The deepest overlapped collision: external ids and time.
    deepest: (u32, u32, f64),
    /// Resolved wall hits, when an observer asked for them.
    wall_log: Option<Vec<WallEvent>>,
}

impl<F: FreeFlight, P: PairLaw, W: Walls> Engine<F, P, W> {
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
    ) -> Result<Self, String> {
        let n = states.len();
        if n as u64 > neighbours::INDEX_MASK as u64 {
            return Err(format!(
                "{n} particles exceed the engine's limit of {}",
                neighbours::INDEX_MASK
            ));
        }
        let d = law.max_contact();
        let half_width = params.shell * d;
        // Cells hold the shell reach: CellGrid's own 1e-9 relative margin on the width
        // covers neighbours::SHELL_MARGIN.
        let mut cells = CellGrid::new(
            geometry.origin,
            geometry.extent,
            d + 2.0 * half_width,
            geometry.periodic,
        )?;
        let mut ids: Vec<u32> = (0..n as u32).collect();
        ids.sort_by_key(|&k| cells.cell_of(cells.wrap(states[k as usize].pos)));
        let mut particles = Vec::with_capacity(n);
        let mut centres = Vec::with_capacity(n);
        for (i, s) in ids.iter().map(|&k| &states[k as usize]).enumerate() {
            let pos = cells.wrap(s.pos);
            let mut p = Particle::new(pos, s.vel, t0);
            p.cell = cells.cell_of(pos);
            cells.insert(p.cell, i as u32, pos);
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
        let mut lists = NeighbourLists::new(n);
        for i in 0..n as u32 {
            let xi = centres[i as usize];
            cells.for_each_neighbour(particles[i as usize].cell, |m, shift, code| {
                if m.id != i && neighbours::shells_touch(m.centre + shift - xi, 2.0 * half_width, d)
                {
                    lists.push(i, neighbours::pack(m.id, code));
                }
            });
        }
        let image_shifts = cells.image_shifts();
        let shifts = std::array::from_fn(|k| image_shifts.get(k).copied().unwrap_or_default());
        // Prefetching partners pays only when their records do not stay in L2 (2 MiB per
        // core here, shared with the lists and the calendar): measured in perf/pan.md.
        let prefetch_partners = n * std::mem::size_of::<Particle>() > PREFETCH_ABOVE_BYTES;
        let mut engine = Engine {
            flight,
            law,
            walls,
            kind: params.kind,
            particles,
            spins,
            last_contact,
            contact_duration: params.contact_duration,
            events: vec![Event::NEVER; n],
            // A placeholder without nodes; rebuild_calendar lays out the real one.
            calendar: Calendar::new(0, 1, 1.0, t0, 0.0),
            cells,
            lists,
            centres,
            half_width,
            shifts,
            periodic: shifts.iter().any(|s| *s != DVec3::ZERO),
            prefetch_partners,
            scratch: Vec::new(),
            scratch_old: Vec::new(),
            marks: neighbours::PartnerMarks::new(n),
            queue: params.queue,
            ids,
            time: t0,
            counters: Counters::default(),
            watch: Watch {
                events: 0,
                time: t0,
                start: t0,
            },
            virial: 0.0,
            log: None,
            fault: None,
            deepest: (0, 0, f64::NAN),
            wall_log: None,
        };
        engine.rebuild_calendar();
        Ok(engine)
    }

    /// Re-predict every event and lay out a fresh calendar (after velocities were changed
    /// from outside, e.g. by a thermostat or a restart).
    pub fn rebuild_calendar(&mut self) {
        let queue = self.queue;
        let n = self.particles.len();
        for i in 0..n as u32 {
            self.events[i as usize] = self.predict(i);
        }
        let (sum, count) = self
            .events
            .iter()
            .map(|e| e.time - self.time)
            .filter(|d| d.is_finite())
            .fold((0.0, 0usize), |(s, c), d| (s + d, c + 1));
        let mean = if count == 0 { 1.0 } else { sum / count as f64 };
        let n_buckets = if queue.n_buckets > 0 {
            queue.n_buckets
        } else {
            n.next_power_of_two().max(64)
        };
        // One event per particle, each due after about `mean`: the event rate is n/mean.
        let width = if queue.bucket_width > 0.0 {
            queue.bucket_width
        } else {
            let w = queue.events_per_bucket * mean / n.max(1) as f64;
            if w.is_finite() && w > 0.0 { w } else { 1.0 }
        };
        // Free the old calendar before the new one is allocated (peak memory at large N).
        self.calendar = Calendar::new(0, 1, 1.0, self.time, 0.0);
        self.calendar = Calendar::new(n, n_buckets, width, self.time, queue.events_per_bucket);
        for i in 0..n as u32 {
            self.calendar.schedule(i, self.events[i as usize].time);
        }
    }

    pub fn kind(&self) -> EngineKind {
        self.kind
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn len(&self) -> usize {
        self.particles.len()
    }
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }
    pub fn counters(&self) -> Counters {
        self.counters
    }
    pub fn virial(&self) -> f64 {
        self.virial
    }
    pub fn calendar_stats(&self) -> CalendarStats {
        self.calendar.stats()
    }
    pub fn calendar(&self) -> &Calendar {
        &self.calendar
    }
    pub fn cells(&self) -> &CellGrid {
        &self.cells
    }
    /// Raw lazy particle records (each valid at its own `time`).
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }
    pub fn event_of(&self, i: ParticleId) -> Event {
        self.events[i as usize]
    }

    /// Heap bytes held by the engine's tables.
    pub fn bytes(&self) -> usize {
        self.particles.capacity() * std::mem::size_of::<Particle>()
            + self.spins.capacity() * 24
            + self.last_contact.capacity() * 8
            + self.events.capacity() * std::mem::size_of::<Event>()
            + self.cells.bytes()
            + self.lists.bytes()
            + self.marks.bytes()
            + self.centres.capacity() * 24
            + self.calendar.bytes()
            + self.ids.capacity() * 4
    }

    /// Start recording resolved wall hits (for momentum-transfer maps).
    pub fn enable_wall_log(&mut self) {
        self.wall_log = Some(Vec::new());
    }
    /// Take the wall hits recorded so far, leaving recording on.
    pub fn drain_wall_log(&mut self) -> Vec<WallEvent> {
        self.wall_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Start recording every processed event.
    pub fn enable_log(&mut self) {
        self.log = Some(Vec::new());
    }
    pub fn take_log(&mut self) -> Vec<LogEntry> {
        self.log.take().unwrap_or_default()
    }

    #[inline(always)]
    pub fn position_at(&self, i: ParticleId, t: f64) -> DVec3 {
        let p = &self.particles[i as usize];
        self.flight.position(p.pos, p.vel, t - p.time)
    }
    #[inline(always)]
    pub fn velocity_at(&self, i: ParticleId, t: f64) -> DVec3 {
        let p = &self.particles[i as usize];
        self.flight.velocity(p.vel, t - p.time)
    }
    pub fn spin(&self, i: ParticleId) -> DVec3 {
        if P::SPIN {
            self.spins[i as usize]
        } else {
            DVec3::ZERO
        }
    }

    /// Every particle's state at time `t ≥` each particle's own time, in external id
    /// order, without changing the engine (observers must not perturb the dynamics).
    pub fn states_at(&self, t: f64) -> Vec<State> {
        let mut out = vec![
            State {
                pos: DVec3::ZERO,
                vel: DVec3::ZERO,
                spin: DVec3::ZERO
            };
            self.len()
        ];
        for (i, &id) in self.ids.iter().enumerate() {
            let i = i as u32;
            out[id as usize] = State {
                pos: self.position_at(i, t),
                vel: self.velocity_at(i, t),
                spin: self.spin(i),
            };
        }
        out
    }

    /// External id of internal index `i`.
    pub fn external_id(&self, i: ParticleId) -> u32 {
        self.ids[i as usize]
    }

    /// Bring every particle to the current time (changes the stored state, not the physics).
    pub fn sync_all(&mut self) {
        let t = self.time;
        self.advance_all(t);
    }

    /// Bring every particle to the current time and take what a checkpoint keeps.
    pub fn snapshot(&mut self) -> Snapshot {
        self.sync_all();
        let mut last_contact = vec![0.0; self.last_contact.len()];
        for (&t, &id) in self.last_contact.iter().zip(&self.ids) {
            last_contact[id as usize] = t;
        }
        Snapshot {
            time: self.time,
            states: self.states_at(self.time),
            last_contact,
            counters: self.counters,
            watch: self.watch,
            virial: self.virial,
            deepest: self.deepest,
            walls: self.walls.tallies(),
            wall_log: self.wall_log.clone(),
        }
    }

    /// Give an engine just built from `s.states` at `s.time` the snapshot's tallies and TC
    /// memory. Refuses a snapshot of another size, time or TC setting.
    pub fn restore(&mut self, s: &Snapshot) -> Result<(), String> {
        if s.states.len() != self.len()
            || s.time != self.time
            || s.last_contact.len() != self.last_contact.len()
        {
            return Err(format!(
                "the snapshot ({} particles at t = {}, TC memory {}) does not match the engine \
                 ({} at t = {}, TC memory {})",
                s.states.len(),
                s.time,
                s.last_contact.len(),
                self.len(),
                self.time,
                self.last_contact.len()
            ));
        }
        for (t, &id) in self.last_contact.iter_mut().zip(&self.ids) {
            *t = s.last_contact[id as usize];
        }
        self.counters = s.counters;
        self.watch = s.watch;
        self.virial = s.virial;
        self.deepest = s.deepest;
        self.walls.restore_tallies(&s.walls);
        self.wall_log = s.wall_log.clone();
        // The TC memory enters resolutions only, never predictions: the calendar stands.
        Ok(())
    }

    /// Replace velocities and spins (thermostat, quench): every event is re-predicted.
    /// Velocities and spins are given in external id order.
    pub fn set_velocities(&mut self, vel: &[DVec3], spin: Option<&[DVec3]>) {
        self.sync_all();
        for (p, &id) in self.particles.iter_mut().zip(&self.ids) {
            p.vel = vel[id as usize];
            p.counter = p.counter.wrapping_add(1);
        }
        if let (true, Some(s)) = (P::SPIN, spin) {
            for (w, &id) in self.spins.iter_mut().zip(&self.ids) {
                *w = s[id as usize];
            }
        }
        self.rebuild_calendar();
    }

    /// Process events with time ≤ `t_end`, at most `max_events` of them. On a time stop
    /// the engine's clock is set to `t_end` (no event lies in between).
    pub fn run_until(&mut self, t_end: f64, max_events: u64) -> Stop {
        match self.kind {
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
            let first = match self.calendar.peek() {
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
                self.events[first as usize].partner
            } else {
                NO_PARTNER
            };
            if let Some(k) = self.calendar.peek_next_except(partner) {
                self.prefetch_records_of(k);
            }
            self.step::<REFERENCE>();
            // Large systems: the next event's records arrived during this one; ask for
            // its listed partners, which its scan reads, for its partner's records,
            // which a pair event reads first, and for its second-best partner's record,
            // which a stale pop reads for its fallback.
            if self.prefetch_partners
                && let Some(k) = self.calendar.peek_first()
            {
                self.prefetch_partners_of(k);
                let ev = &self.events[k as usize];
                let (j, alt) = (ev.partner, ev.alt.partner);
                if j != NO_PARTNER {
                    self.prefetch_records_of(j);
                }
                if alt != NO_PARTNER {
                    prefetch(&self.particles[alt as usize]);
                }
            }
            done += 1;
            if self.counters.events & (RUNAWAY_WINDOW - 1) == 0 && self.runaway() {
                return Stop::Runaway;
            }
        }
    }

    /// Whether the last window's event rate diverged: more than `RUNAWAY_FACTOR` times
    /// the run's mean rate before it, or a clock that moved by no more than a few ulps.
    fn runaway(&mut self) -> bool {
        let last = self.watch;
        let window = self.counters.events - last.events;
        let span = self.time - last.time;
        self.watch.events = self.counters.events;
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
        let (t, events) = (self.time, self.counters.events);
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
            .map(|&(i, (p, w))| format!("id {} ({p} pair, {w} wall)", self.ids[i as usize]))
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
        let (i, t) = self.calendar.pop()?;
        if t < self.time {
            self.note_time_reversal(i, t);
        }
        self.time = t;
        if REFERENCE {
            self.advance_all(t);
        }
        let ev = self.events[i as usize];
        self.counters.events += 1;
        let what = match ev.cause {
            Cause::Pair => {
                let j = ev.partner;
                if self.particles[j as usize].counter != ev.partner_counter {
                    self.counters.stale += 1;
                    self.advance(i, t);
                    let alt = ev.alt.partner;
                    let alt_counter =
                        (alt != NO_PARTNER).then(|| self.particles[alt as usize].counter);
                    match ev.fallback(alt_counter) {
                        Some(next) => {
                            self.counters.stale_fallbacks += 1;
                            self.events[i as usize] = next;
                            self.calendar.schedule(i, next.time);
                        }
                        None => self.schedule(i),
                    }
                    Processed::Stale(i)
                } else {
                    self.collide_pair(i, j, t);
                    // Large systems: ask for both scans' partners before the first one,
                    // so that `j`'s wait on memory overlaps `i`'s scan.
                    if self.prefetch_partners {
                        self.prefetch_partners_of(j);
                    }
                    self.schedule(i);
                    self.schedule(j);
                    Processed::Pair(i, j)
                }
            }
            Cause::Shell => {
                self.advance(i, t);
                self.rebuild_shell(i);
                self.schedule(i);
                Processed::Shell(i)
            }
            Cause::Wall => {
                self.advance(i, t);
                let recent = self.recent_contact(i, t);
                let p = &mut self.particles[i as usize];
                let mut no_spin = DVec3::ZERO;
                let spin = if P::SPIN {
                    &mut self.spins[i as usize]
                } else {
                    &mut no_spin
                };
                let hit = self.walls.collide(p, spin, ev.aux, t, recent);
                if hit.is_some() {
                    p.counter = p.counter.wrapping_add(1);
                    self.counters.wall += 1;
                    if self.walls.in_tc_model(ev.aux) {
                        self.touch(i, t);
                    }
                } else {
                    self.counters.wall_rechecks += 1;
                }
                if let (Some(hit), Some(sink)) = (hit, self.wall_log.as_mut()) {
                    let p = &self.particles[i as usize];
                    sink.push(WallEvent {
                        time: t,
                        id: self.ids[i as usize],
                        pos: p.pos,
                        vel: p.vel,
                        hit,
                    });
                }
                self.schedule(i);
                Processed::Wall(i, ev.aux)
            }
            Cause::None => unreachable!("a never-event was popped"),
        };
        if let Some(log) = self.log.as_mut() {
            let id = |k: u32| self.ids[k as usize];
            let external = match what {
                Processed::Pair(a, b) => Processed::Pair(id(a), id(b)),
                Processed::Shell(a) => Processed::Shell(id(a)),
                Processed::Wall(a, w) => Processed::Wall(id(a), w),
                Processed::Stale(a) => Processed::Stale(id(a)),
            };
            log.push(LogEntry {
                time: t,
                what: external,
            });
        }
        Some(what)
    }

    /// A popped event earlier than the clock: a broken calendar or prediction. The run
    /// goes on to the end of its stretch, where [`Engine::fault`] stops it.
    #[cold]
    #[inline(never)]
    fn note_time_reversal(&mut self, i: ParticleId, t: f64) {
        if self.fault.is_none() {
            self.fault = Some(format!(
                "time ran backwards: event {} of particle {} at t = {t:.17e} s precedes the \
                 clock {:.17e} s",
                self.counters.events + 1,
                self.ids[i as usize],
                self.time
            ));
        }
    }

    /// A pair found closer than contact when it collides (resolved at once, per the stable
    /// rule); the deepest is remembered with its particles for the report.
    #[cold]
    #[inline(never)]
    fn note_overlap(&mut self, i: ParticleId, j: ParticleId, depth: f64, t: f64) {
        self.counters.overlapped_collisions += 1;
        if depth > self.counters.overlap_max {
            self.counters.overlap_max = depth;
            self.deepest = (self.ids[i as usize], self.ids[j as usize], t);
        }
    }

    /// The cheap invariants kept inside the loop: the clock never ran backwards, and no
    /// collision was found deeper than `overlap_tol` contact diameters. The first
    /// violation, named by particles (external ids), event and time.
    pub fn fault(&self, overlap_tol: f64) -> Option<String> {
        if let Some(f) = &self.fault {
            return Some(f.clone());
        }
        let c = self.counters;
        (c.overlap_max > overlap_tol).then(|| {
            let (a, b, t) = self.deepest;
            format!(
                "particles {a} and {b} collided overlapping by {:.3e} contact diameters at \
                 t = {t:.17e} s (tolerance {overlap_tol:e}; {} overlapped collisions in all)",
                c.overlap_max, c.overlapped_collisions
            )
        })
    }

    /// The full check (`run.invariants = "full"`), O(N): every state finite and no
    /// particle ahead of the clock; each calendar entry equal to its particle's stored
    /// event and not in the past; no pair closer than `1 − overlap_tol` contact distances.
    /// The first violation, named by particles (external ids) and time.
    pub fn check_invariants(&self, overlap_tol: f64) -> Result<(), String> {
        let t = self.time;
        for (i, p) in self.particles.iter().enumerate() {
            let id = self.ids[i];
            let spin = self.spins.get(i).copied().unwrap_or_default();
            if !(p.pos.is_finite() && p.vel.is_finite() && spin.is_finite() && p.time.is_finite()) {
                return Err(format!(
                    "particle {id} has a non-finite state at t = {t:.17e} s: position {}, \
                     velocity {}, spin {spin}, own time {}",
                    p.pos, p.vel, p.time
                ));
            }
            if p.time > t {
                return Err(format!(
                    "particle {id} is ahead of the clock: own time {:.17e} s > {t:.17e} s",
                    p.time
                ));
            }
            let (ev, queued) = (self.events[i].time, self.calendar.time_of(i as u32));
            if ev.to_bits() != queued.to_bits() {
                return Err(format!(
                    "the calendar holds t = {queued:.17e} s for particle {id}, whose next \
                     event is at {ev:.17e} s"
                ));
            }
            if ev < t {
                return Err(format!(
                    "particle {id}'s next event at {ev:.17e} s lies before the clock {t:.17e} s"
                ));
            }
        }
        let (depth, i, j) = self.deepest_overlap();
        if depth > overlap_tol {
            return Err(format!(
                "particles {} and {} overlap by {depth:.3e} contact diameters at t = {t:.17e} s \
                 (tolerance {overlap_tol:e})",
                self.ids[i as usize], self.ids[j as usize]
            ));
        }
        Ok(())
    }

    /// TC model: whether `i`'s previous contact lies less than `t_c` before `t`. Such a
    /// contact conserves energy, so a particle cannot lose energy faster than once per
    /// `t_c`: this bounds the contact rate of a bed at rest (on the bottom, or pressed
    /// against the orbiting side wall) at about `1/t_c` per particle, where a hard-sphere
    /// bed would otherwise collapse (infinitely many contacts in finite time).
    #[inline(always)]
    fn recent_contact(&self, i: ParticleId, t: f64) -> bool {
        self.contact_duration > 0.0 && t - self.last_contact[i as usize] < self.contact_duration
    }

    #[inline(always)]
    fn touch(&mut self, i: ParticleId, t: f64) {
        if self.contact_duration > 0.0 {
            self.last_contact[i as usize] = t;
        }
    }

    #[inline(always)]
    fn advance(&mut self, i: ParticleId, t: f64) {
        let p = &mut self.particles[i as usize];
        let dt = t - p.time;
        p.pos = self.flight.position(p.pos, p.vel, dt);
        p.vel = self.flight.velocity(p.vel, dt);
        p.time = t;
    }

    fn advance_all(&mut self, t: f64) {
        let flight = self.flight;
        for p in &mut self.particles {
            let dt = t - p.time;
            p.pos = flight.position(p.pos, p.vel, dt);
            p.vel = flight.velocity(p.vel, dt);
            p.time = t;
        }
    }

    /// Re-centre `i`'s shell on its current position and rebuild its list entries (and
    /// its entries in its partners' lists) from the grid.
    fn rebuild_shell(&mut self, i: ParticleId) {
        let iu = i as usize;
        // Keep the old entries aside (the new list is written over them).
        let mut old = std::mem::take(&mut self.scratch_old);
        old.clear();
        old.extend_from_slice(self.lists.of(i));
        let pos = self.cells.wrap(self.particles[iu].pos);
        self.particles[iu].pos = pos;
        self.centres[iu] = pos;
        let c = self.cells.cell_of(pos);
        let was = self.particles[iu].cell;
        if c != was {
            self.cells.remove(was, i);
            self.cells.insert(c, i, pos);
            self.particles[iu].cell = c;
        } else {
            self.cells.recentre(c, i, pos);
        }
        // The cells hold their members' centres: the test reads contiguous rows.
        if self.prefetch_partners {
            self.cells.prefetch_neighbourhood(c);
        }
        let mut found = std::mem::take(&mut self.scratch);
        let k = if self.periodic {
            self.touching_shells::<true>(i, c, pos, &mut found)
        } else {
            self.touching_shells::<false>(i, c, pos, &mut found)
        };
        // Each new entry finds its old one by mark: unchanged partners need no edit of
        // their own lists (the costly part: each is a cache miss).
        self.marks.mark(&old);
        for &e in &found[..k] {
            let (j, image) = neighbours::unpack(e);
            let mirrored = neighbours::pack(i, neighbours::mirror(image as u8));
            match self.marks.take(j) {
                Some(o) if o == e => {}
                Some(_) => self.lists.replace(j, i, mirrored),
                None => self.lists.push(j, mirrored),
            }
        }
        // Our own list in one write (its old entries are in `old`).
        self.lists.set(i, &found[..k]);
        // Partners whose shells no longer touch ours.
        for &o in &old {
            let j = neighbours::unpack(o).0;
            if self.marks.is_marked(j) {
                self.lists.remove(j, i);
            }
        }
        self.scratch = found;
        self.scratch_old = old;
        self.counters.shell += 1;
    }

    /// The list entries of every particle other than `i` whose shell touches a shell
    /// centred at `pos` in cell `c`, written to `found[..k]`; returns `k`.
    ///
    /// Branch-free compaction: every candidate is written, and the count advances only
    /// for touching shells (about one in four, at random: a branch there mispredicted
    /// often). The buffer keeps its length as capacity; entries past `k` are junk.
    /// `PERIODIC = false` skips the image shifts (all zero).
    #[inline(always)]
    fn touching_shells<const PERIODIC: bool>(
        &self,
        i: ParticleId,
        c: u32,
        pos: DVec3,
        found: &mut Vec<u32>,
    ) -> usize {
        let d = self.law.max_contact();
        let two_h = 2.0 * self.half_width;
        let mut k = 0;
        self.cells.for_each_neighbour(c, |m, shift, code| {
            if k == found.len() {
                found.push(0);
            }
            let (dx, code) = if PERIODIC {
                (m.centre + shift - pos, code)
            } else {
                (m.centre - pos, neighbours::SAME_IMAGE)
            };
            found[k] = neighbours::pack(m.id, code);
            let touch = neighbours::shells_touch(dx, two_h, d);
            k += ((m.id != i) & touch) as usize;
        });
        k
    }

    fn collide_pair(&mut self, i: ParticleId, j: ParticleId, t: f64) {
        self.advance(i, t);
        self.advance(j, t);
        let (iu, ju) = (i as usize, j as usize);
        let dr = self
            .cells
            .min_image(self.particles[ju].pos - self.particles[iu].pos);
        let dist = dr.length();
        let n = dr / dist;
        let d = self.law.contact(t);
        if dist < d * (1.0 - 1e-14) {
            self.note_overlap(i, j, (d - dist) / d, t);
        }
        let (wi, wj) = if P::SPIN {
            (self.spins[iu], self.spins[ju])
        } else {
            (DVec3::ZERO, DVec3::ZERO)
        };
        let (vi, vj) = (self.particles[iu].vel, self.particles[ju].vel);
        let imp = if self.recent_contact(i, t) || self.recent_contact(j, t) {
            self.law.collide_conservative(n, vi, vj, wi, wj, t)
        } else {
            self.law.collide(n, vi, vj, wi, wj, t)
        };
        self.touch(i, t);
        self.touch(j, t);
        let (vi, vj) = (vi + imp.dv_i, vj - imp.dv_i);
        self.particles[iu].vel = vi;
        self.particles[ju].vel = vj;
        if dr.dot(vj - vi) < 0.0 {
            self.separate(iu, ju, dr, n);
        }
        if P::SPIN {
            self.spins[iu] += imp.dw;
            self.spins[ju] += imp.dw;
        }
        self.virial += dist * imp.jn;
        self.particles[iu].counter = self.particles[iu].counter.wrapping_add(1);
        self.particles[ju].counter = self.particles[ju].counter.wrapping_add(1);
        self.counters.pair += 1;
    }

    /// Round-off guard after a pair collision. A pair that meets at a relative normal
    /// speed below the resolution of its own velocities (spheres touching at rest with
    /// identical velocities, or `e = 0`) can come out of the impulse still approaching in
    /// floating point, and would collide again at once, forever: a frozen clock. Such a
    /// pair leaves with the smallest equal and opposite normal kick, doubled from one ulp
    /// of its largest velocity component, that makes it separate as `predict` sees it
    /// (the same `dr`, the same subtraction). Momentum is kept to rounding; the energy
    /// change is of order ulp(|v|)·|v|.
    #[cold]
    #[inline(never)]
    fn separate(&mut self, iu: usize, ju: usize, dr: DVec3, n: DVec3) {
        let (vi, vj) = (self.particles[iu].vel, self.particles[ju].vel);
        let scale = vi.abs().max(vj.abs()).max_element().max(f64::MIN_POSITIVE);
        let mut kick = scale * f64::EPSILON;
        for _ in 0..64 {
            let (a, b) = (vi - n * kick, vj + n * kick);
            if dr.dot(b - a) >= 0.0 {
                self.particles[iu].vel = a;
                self.particles[ju].vel = b;
                self.counters.roundoff_separations += 1;
                return;
            }
            kick *= 2.0;
        }
    }

    #[inline(always)]
    fn schedule(&mut self, i: ParticleId) {
        let ev = self.predict(i);
        self.events[i as usize] = ev;
        self.calendar.schedule(i, ev.time);
    }

    /// Hint that `i`'s own records will be read soon: its particle, event and list, and
    /// in large systems its shell centre and calendar entry, which its re-prediction and
    /// rescheduling read.
    #[inline(always)]
    fn prefetch_records_of(&self, i: ParticleId) {
        let iu = i as usize;
        prefetch(&self.particles[iu]);
        prefetch(&self.events[iu]);
        prefetch(self.lists.of(i).as_ptr());
        if self.prefetch_partners {
            prefetch(&self.centres[iu]);
            self.calendar.prefetch_entry(i);
        }
    }

    /// Hint that the records of `i`'s listed partners will be read soon.
    #[inline(always)]
    fn prefetch_partners_of(&self, i: ParticleId) {
        // Pointer arithmetic, not indexing: a prefetch needs no bounds check (it never
        // faults), and the list entries are valid indices anyway.
        let base = self.particles.as_ptr();
        for &e in self.lists.of(i) {
            prefetch(base.wrapping_add(neighbours::unpack(e).0 as usize));
        }
    }

    /// Earliest event of particle `i` from the current time: leaving its shell, a wall,
    /// or a partner from its neighbour list.
    #[inline]
    fn predict(&self, i: ParticleId) -> Event {
        let now = self.time;
        let pi = self.particles[i as usize];
        let (pos, vel) = if pi.time == now {
            (pi.pos, pi.vel)
        } else {
            let dt = now - pi.time;
            (
                self.flight.position(pi.pos, pi.vel, dt),
                self.flight.velocity(pi.vel, dt),
            )
        };
        let x = self.centres[i as usize];
        let h = DVec3::splat(self.half_width);
        let exit = self.flight.cell_exit(pos, vel, x - h, x + h);
        let (mut solo_t, mut solo_cause, mut solo_aux) = (exit.dt, Cause::Shell, exit.dir);
        let here = Particle {
            pos,
            vel,
            time: now,
            ..pi
        };
        if let Some((dt, w)) = self.walls.predict(&here, (x - h, x + h), now, solo_t)
            && dt < solo_t
        {
            (solo_t, solo_cause, solo_aux) = (dt, Cause::Wall, w);
        }
        let scan = Scan {
            particles: &self.particles,
            shifts: &self.shifts,
            flight: self.flight,
            law: self.law,
            now,
            pos,
            vel,
        };
        let list = self.lists.of(i);
        // Ask for every partner's cache line first: the scan's branches would otherwise
        // serialise the misses.
        if self.prefetch_partners {
            self.prefetch_partners_of(i);
        }
        let ((t1, j1), (t2, j2)) = if self.periodic {
            scan.two_earliest::<true>(list, solo_t)
        } else {
            scan.two_earliest::<false>(list, solo_t)
        };
        let particles = &self.particles;
        if solo_t == f64::INFINITY && j1 == NO_PARTNER {
            return Event::NEVER;
        }
        // A select, not a branch (whether a partner exists is a coin toss here): the
        // load reads a valid record either way and the result is masked.
        let last = particles.len() - 1;
        let counter = |j: u32| {
            let c = particles[(j as usize).min(last)].counter;
            if j == NO_PARTNER { 0 } else { c }
        };
        let mut best = Event {
            time: solo_t + now,
            partner: NO_PARTNER,
            partner_counter: 0,
            cause: solo_cause,
            aux: solo_aux,
            solo_cause,
            solo_aux,
            solo_time: solo_t + now,
            alt: Candidate {
                time: t2 + now,
                partner: j2,
                partner_counter: counter(j2),
            },
        };
        if j1 != NO_PARTNER {
            best.time = t1 + now;
            best.partner = j1;
            best.partner_counter = counter(j1);
            best.cause = Cause::Pair;
            best.aux = 0;
        }
        best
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
            for &e in self.lists.of(i) {
                let (j, image) = neighbours::unpack(e);
                if j > i {
                    let dist = (self.position_at(j, t) + self.shifts[image] - ri).length();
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
            self.spins
                .iter()
                .map(|w| 0.5 * inertia * w.length_squared())
                .sum()
        } else {
            0.0
        };
        (tr, rot)
    }
}

/// One particle's neighbour-list scan: what it reads, at the time `now`.
struct Scan<'a, F, P> {
    particles: &'a [Particle],
    shifts: &'a [DVec3; 32],
    flight: F,
    law: P,
    now: f64,
    /// The scanning particle's position and velocity at `now`.
    pos: DVec3,
    vel: DVec3,
}

impl<F: FreeFlight, P: PairLaw> Scan<'_, F, P> {
    /// The two earliest partners of the list before `horizon` (strict `<`, so of equal
    /// times the earlier entry wins), as `((t1, j1), (t2, j2))` offsets from `now`;
    /// `NO_PARTNER` where none. `PERIODIC = false` (no periodic axis, as in the pan)
    /// skips the image shifts, which are all zero there.
    #[inline(always)]
    fn two_earliest<const PERIODIC: bool>(
        &self,
        list: &[u32],
        horizon: f64,
    ) -> ((f64, u32), (f64, u32)) {
        let (now, pos, vel) = (self.now, self.pos, self.vel);
        // The two best partners live in locals so they stay in registers.
        let (mut t1, mut j1, mut t2, mut j2) = (horizon, NO_PARTNER, horizon, NO_PARTNER);
        for &e in list {
            let (j, image) = neighbours::unpack(e);
            let pj = &self.particles[j as usize];
            let dtj = now - pj.time;
            let at = self.flight.position(pj.pos, pj.vel, dtj);
            let dr = if PERIODIC {
                at + self.shifts[image] - pos
            } else {
                at - pos
            };
            let dv = self.flight.velocity(pj.vel, dtj) - vel;
            if self.law.may_hit_within(dr, dv, now, t2)
                && let Some(dt) = self.law.predict(dr, dv, now)
                && dt < t2
            {
                if dt < t1 {
                    (t2, j2, t1, j1) = (t1, j1, dt, j);
                } else {
                    (t2, j2) = (dt, j);
                }
            }
        }
        ((t1, j1), (t2, j2))
    }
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
