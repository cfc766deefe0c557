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
pub mod pair_law;
pub mod particles;
pub mod walls;

use glam::DVec3;

pub use calendar::{Calendar, CalendarStats};
pub use cells::CellGrid;
pub use counters::Counters;
pub use event::{Cause, Event, LogEntry, Processed, NO_PARTNER};
pub use flight::{FreeFlight, Straight};
pub use pair_law::{Elastic, Growing, PairLaw, Rough, Smooth};
pub use particles::{Particle, ParticleId, State};
pub use walls::{NoWalls, Walls};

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
        QueueParams { n_buckets: 0, bucket_width: 0.0, events_per_bucket: 2.0 }
    }
}

/// Why `run_until` returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    Time,
    Events,
    /// Nothing left to happen.
    Exhausted,
}

pub struct Engine<F: FreeFlight, P: PairLaw, W: Walls> {
    pub flight: F,
    pub law: P,
    pub walls: W,
    kind: EngineKind,
    particles: Vec<Particle>,
    spins: Vec<DVec3>,
    events: Vec<Event>,
    calendar: Calendar,
    cells: CellGrid,
    time: f64,
    counters: Counters,
    /// Σ over pair collisions of `r_ij · Δp_i / m` (the collision virial).
    virial: f64,
    log: Option<Vec<LogEntry>>,
}

impl<F: FreeFlight, P: PairLaw, W: Walls> Engine<F, P, W> {
    /// Build an engine at time `t0` from states; every particle gets its cell and its
    /// first event. Spins are dropped when the law has none.
    pub fn new(
        flight: F,
        law: P,
        walls: W,
        mut cells: CellGrid,
        states: &[State],
        t0: f64,
        kind: EngineKind,
        queue: QueueParams,
    ) -> Self {
        let n = states.len();
        let mut particles = Vec::with_capacity(n);
        for (i, s) in states.iter().enumerate() {
            let mut p = Particle::new(s.pos, s.vel, t0);
            p.cell = cells.cell_of(s.pos);
            cells.insert(p.cell, i as u32);
            particles.push(p);
        }
        let spins = if P::SPIN { states.iter().map(|s| s.spin).collect() } else { Vec::new() };
        let mut engine = Engine {
            flight,
            law,
            walls,
            kind,
            particles,
            spins,
            events: vec![Event::NEVER; n],
            calendar: Calendar::new(n, 1, 1.0, t0, 0.0),
            cells,
            time: t0,
            counters: Counters::default(),
            virial: 0.0,
            log: None,
        };
        engine.rebuild_calendar(queue);
        engine
    }

    /// Re-predict every event and lay out a fresh calendar (after velocities were changed
    /// from outside, e.g. by a thermostat or a restart).
    pub fn rebuild_calendar(&mut self, queue: QueueParams) {
        let n = self.particles.len();
        for i in 0..n as u32 {
            self.events[i as usize] = self.predict(i);
        }
        let finite: Vec<f64> =
            self.events.iter().map(|e| e.time - self.time).filter(|d| d.is_finite()).collect();
        let mean = if finite.is_empty() { 1.0 } else { finite.iter().sum::<f64>() / finite.len() as f64 };
        let n_buckets = if queue.n_buckets > 0 { queue.n_buckets } else { n.next_power_of_two().max(64) };
        // One event per particle, each due after about `mean`: the event rate is n/mean.
        let width = if queue.bucket_width > 0.0 {
            queue.bucket_width
        } else {
            let w = queue.events_per_bucket * mean / n.max(1) as f64;
            if w.is_finite() && w > 0.0 { w } else { 1.0 }
        };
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
            + self.events.capacity() * std::mem::size_of::<Event>()
            + self.cells.bytes()
            + self.particles.len() * 28
            + self.calendar.n_buckets() * 4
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
        if P::SPIN { self.spins[i as usize] } else { DVec3::ZERO }
    }

    /// Every particle's state at time `t ≥` each particle's own time, without changing
    /// the engine (observers must not perturb the dynamics).
    pub fn states_at(&self, t: f64) -> Vec<State> {
        (0..self.len() as u32)
            .map(|i| State { pos: self.position_at(i, t), vel: self.velocity_at(i, t), spin: self.spin(i) })
            .collect()
    }

    /// Bring every particle to the current time (changes the stored state, not the physics).
    pub fn sync_all(&mut self) {
        let t = self.time;
        self.advance_all(t);
    }

    /// Replace velocities and spins (thermostat, quench): every event is re-predicted.
    pub fn set_velocities(&mut self, vel: &[DVec3], spin: Option<&[DVec3]>, queue: QueueParams) {
        self.sync_all();
        for (p, v) in self.particles.iter_mut().zip(vel) {
            p.vel = *v;
            p.counter = p.counter.wrapping_add(1);
        }
        if let (true, Some(s)) = (P::SPIN, spin) {
            self.spins.copy_from_slice(s);
        }
        self.rebuild_calendar(queue);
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
            match self.calendar.peek() {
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
                Some(_) => {}
            }
            self.step::<REFERENCE>();
            done += 1;
        }
    }

    /// One event. Returns what it did.
    #[inline]
    pub fn step<const REFERENCE: bool>(&mut self) -> Option<Processed> {
        let (i, t) = self.calendar.pop()?;
        debug_assert!(t >= self.time, "time went backwards: {t} < {}", self.time);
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
                    self.schedule(i);
                    Processed::Stale(i)
                } else {
                    self.collide_pair(i, j, t);
                    self.schedule(i);
                    self.schedule(j);
                    Processed::Pair(i, j)
                }
            }
            Cause::Cell => {
                self.advance(i, t);
                self.cross(i, ev.aux);
                self.schedule(i);
                Processed::Cell(i, ev.aux)
            }
            Cause::Wall => {
                self.advance(i, t);
                let p = &mut self.particles[i as usize];
                let mut dummy = DVec3::ZERO;
                let spin = if P::SPIN { &mut self.spins[i as usize] } else { &mut dummy };
                self.walls.collide(p, spin, ev.aux, t);
                p.counter = p.counter.wrapping_add(1);
                self.counters.wall += 1;
                self.schedule(i);
                Processed::Wall(i, ev.aux)
            }
            Cause::None => unreachable!("a never-event was popped"),
        };
        if let Some(log) = self.log.as_mut() {
            log.push(LogEntry { time: t, what });
        }
        Some(what)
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

    fn cross(&mut self, i: ParticleId, dir: u8) {
        let p = &mut self.particles[i as usize];
        let (c2, shift) = self.cells.neighbour_through(p.cell, dir);
        self.cells.remove(p.cell, i);
        self.cells.insert(c2, i);
        p.cell = c2;
        p.pos += shift;
        self.counters.cell += 1;
    }

    fn collide_pair(&mut self, i: ParticleId, j: ParticleId, t: f64) {
        self.advance(i, t);
        self.advance(j, t);
        let (iu, ju) = (i as usize, j as usize);
        let dr = self.cells.min_image(self.particles[ju].pos - self.particles[iu].pos);
        let dist = dr.length();
        let n = dr / dist;
        let d = self.law.contact(t);
        if dist < d * (1.0 - 1e-14) {
            self.counters.overlapped_collisions += 1;
            self.counters.overlap_max = self.counters.overlap_max.max((d - dist) / d);
        }
        let (wi, wj) = if P::SPIN { (self.spins[iu], self.spins[ju]) } else { (DVec3::ZERO, DVec3::ZERO) };
        let imp = self.law.collide(n, self.particles[iu].vel, self.particles[ju].vel, wi, wj, t);
        self.particles[iu].vel += imp.dv_i;
        self.particles[ju].vel -= imp.dv_i;
        if P::SPIN {
            self.spins[iu] += imp.dw;
            self.spins[ju] += imp.dw;
        }
        self.virial += dist * imp.jn;
        self.particles[iu].counter = self.particles[iu].counter.wrapping_add(1);
        self.particles[ju].counter = self.particles[ju].counter.wrapping_add(1);
        self.counters.pair += 1;
    }

    #[inline(always)]
    fn schedule(&mut self, i: ParticleId) {
        let ev = self.predict(i);
        self.events[i as usize] = ev;
        self.calendar.schedule(i, ev.time);
    }

    /// Earliest event of particle `i`, which must be at the current time.
    #[inline]
    fn predict(&self, i: ParticleId) -> Event {
        let now = self.time;
        let pi = self.particles[i as usize];
        let (pos, vel) = if pi.time == now {
            (pi.pos, pi.vel)
        } else {
            let dt = now - pi.time;
            (self.flight.position(pi.pos, pi.vel, dt), self.flight.velocity(pi.vel, dt))
        };
        let (lo, hi) = self.cells.bounds(pi.cell);
        let exit = self.flight.cell_exit(pos, vel, lo, hi);
        let mut best =
            Event { time: exit.dt, partner: NO_PARTNER, partner_counter: 0, cause: Cause::Cell, aux: exit.dir };
        let here = Particle { pos, vel, time: now, ..pi };
        if let Some((dt, w)) = self.walls.predict(&here, now)
            && dt < best.time
        {
            best = Event { time: dt, partner: NO_PARTNER, partner_counter: 0, cause: Cause::Wall, aux: w };
        }
        let particles = &self.particles;
        let flight = self.flight;
        let law = self.law;
        self.cells.for_each_neighbour(pi.cell, |j, shift| {
            if j == i {
                return;
            }
            let pj = &particles[j as usize];
            let dtj = now - pj.time;
            let rj = flight.position(pj.pos, pj.vel, dtj) + shift;
            let vj = flight.velocity(pj.vel, dtj);
            if let Some(dt) = law.predict(rj - pos, vj - vel, now)
                && dt < best.time
            {
                best = Event { time: dt, partner: j, partner_counter: pj.counter, cause: Cause::Pair, aux: 0 };
            }
        });
        if best.cause == Cause::Cell && best.time == f64::INFINITY {
            return Event::NEVER;
        }
        best.time += now;
        best
    }

    /// Largest overlap depth between any two particles now, in units of the contact
    /// distance (a scan over the cell grid; for checks, not for the hot loop).
    pub fn overlap_scan(&self) -> f64 {
        let t = self.time;
        let d = self.law.contact(t);
        let mut worst: f64 = 0.0;
        for i in 0..self.len() as u32 {
            let ri = self.position_at(i, t);
            self.cells.for_each_neighbour(self.particles[i as usize].cell, |j, shift| {
                if j > i {
                    let dist = (self.position_at(j, t) + shift - ri).length();
                    worst = worst.max((d - dist) / d);
                }
            });
        }
        worst
    }

    /// Translational and rotational kinetic energy per unit mass at the current time:
    /// `(Σ v²/2, Σ (I/m) ω²/2)`.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let t = self.time;
        let tr: f64 = (0..self.len() as u32).map(|i| 0.5 * self.velocity_at(i, t).length_squared()).sum();
        let d = self.law.contact(t);
        let inertia = crate::collide::walton::INERTIA_SHAPE * d * d / 4.0;
        let rot: f64 = if P::SPIN { self.spins.iter().map(|w| 0.5 * inertia * w.length_squared()).sum() } else { 0.0 };
        (tr, rot)
    }
}
