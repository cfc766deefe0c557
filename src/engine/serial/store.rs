//! The particle store: every particle's lazy record (position and velocity at its own
//! time, its cell and counter), its spin, its TC memory, its next event and its
//! external id. Records are indexed by the engine's internal index; every input and
//! output speaks external ids. A record's time is its own (Lubachevsky 1991).

use glam::DVec3;

use super::event::{Event, NO_PARTNER, ParticleId};
use super::flight::FreeFlight;
use crate::state::State;

/// One sphere: position and velocity *at its own time* `time`, its cell and its counter.
///
/// The state is exact only at `time`; anybody reading it at another time must extrapolate
/// with the scene's free flight (`Engine::position_at`). `counter` changes whenever the
/// trajectory changes (a collision), so an event predicted against an older counter is
/// known to be stale without being searched for. Spins live apart (`Engine::spins`) so that
/// scenes without rotation carry none. 64 bytes, aligned: one cache line per particle.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Particle {
    pub pos: DVec3,
    pub vel: DVec3,
    pub time: f64,
    pub cell: u32,
    pub counter: u32,
}

impl Particle {
    pub fn new(pos: DVec3, vel: DVec3, time: f64) -> Self {
        Particle {
            pos,
            vel,
            time,
            cell: 0,
            counter: 0,
        }
    }
}

/// Every particle's record, spin, TC memory, event and id.
#[derive(Clone, Debug)]
pub struct Store {
    pub(crate) particles: Vec<Particle>,
    /// Spins, kept only when the pair law has spin.
    pub(crate) spins: Vec<DVec3>,
    /// Time of each particle's last contact, kept only when the TC model is on.
    pub(crate) last_contact: Vec<f64>,
    pub(crate) contact_duration: f64,
    pub(crate) events: Vec<Event>,
    /// External id of each internal index.
    pub(crate) ids: Vec<u32>,
}

impl Store {
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// Raw lazy records (each valid at its own `time`).
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    pub fn event(&self, i: ParticleId) -> Event {
        self.events[i as usize]
    }

    /// External id of internal index `i`.
    pub fn id(&self, i: ParticleId) -> u32 {
        self.ids[i as usize]
    }

    #[inline(always)]
    pub fn position_at(&self, flight: &impl FreeFlight, i: ParticleId, t: f64) -> DVec3 {
        let p = &self.particles[i as usize];
        flight.position(p.pos, p.vel, t - p.time)
    }

    #[inline(always)]
    pub fn velocity_at(&self, flight: &impl FreeFlight, i: ParticleId, t: f64) -> DVec3 {
        let p = &self.particles[i as usize];
        flight.velocity(p.vel, t - p.time)
    }

    /// Spin of `i` (zero for laws without spin).
    #[inline(always)]
    pub fn spin(&self, i: ParticleId) -> DVec3 {
        self.spins.get(i as usize).copied().unwrap_or_default()
    }

    /// Bring `i` to time `t` by its free flight.
    #[inline(always)]
    pub fn advance(&mut self, flight: &impl FreeFlight, i: ParticleId, t: f64) {
        let p = &mut self.particles[i as usize];
        let dt = t - p.time;
        p.pos = flight.position(p.pos, p.vel, dt);
        p.vel = flight.velocity(p.vel, dt);
        p.time = t;
    }

    /// Bring every particle to time `t`.
    pub fn advance_all(&mut self, flight: &impl FreeFlight, t: f64) {
        for p in &mut self.particles {
            let dt = t - p.time;
            p.pos = flight.position(p.pos, p.vel, dt);
            p.vel = flight.velocity(p.vel, dt);
            p.time = t;
        }
    }

    /// Every particle's state at `t`, in external id order.
    pub fn states_at(&self, flight: &impl FreeFlight, t: f64) -> Vec<State> {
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
                pos: self.position_at(flight, i, t),
                vel: self.velocity_at(flight, i, t),
                spin: self.spin(i),
            };
        }
        out
    }

    /// TC model: whether `i`'s previous contact lies less than `t_c` before `t`. Such a
    /// contact conserves energy, so a particle cannot lose energy faster than once per
    /// `t_c`: this bounds the contact rate of a bed at rest (on the bottom, or pressed
    /// against the orbiting side wall) at about `1/t_c` per particle, where a hard-sphere
    /// bed would otherwise collapse (infinitely many contacts in finite time).
    #[inline(always)]
    pub fn recent_contact(&self, i: ParticleId, t: f64) -> bool {
        self.contact_duration > 0.0 && t - self.last_contact[i as usize] < self.contact_duration
    }

    /// Remember a TC contact of `i` at `t`.
    #[inline(always)]
    pub fn touch(&mut self, i: ParticleId, t: f64) {
        if self.contact_duration > 0.0 {
            self.last_contact[i as usize] = t;
        }
    }

    /// Relabel the particles (`World::renumber`): record `k` is `order[k]`'s, and the
    /// partners its event names are renamed by `new_of`.
    pub(crate) fn renumber(&mut self, order: &[u32], new_of: &[u32]) {
        fn permuted<T: Copy>(v: &[T], order: &[u32]) -> Vec<T> {
            if v.is_empty() {
                return Vec::new();
            }
            order.iter().map(|&o| v[o as usize]).collect()
        }
        let name = |j: u32| {
            if j == NO_PARTNER {
                j
            } else {
                new_of[j as usize]
            }
        };
        self.particles = permuted(&self.particles, order);
        self.spins = permuted(&self.spins, order);
        self.last_contact = permuted(&self.last_contact, order);
        self.ids = permuted(&self.ids, order);
        self.events = order
            .iter()
            .map(|&o| {
                let mut e = self.events[o as usize];
                e.partner = name(e.partner);
                e.runner_up.partner = name(e.runner_up.partner);
                e
            })
            .collect();
    }

    pub fn bytes(&self) -> usize {
        self.particles.capacity() * std::mem::size_of::<Particle>()
            + self.spins.capacity() * 24
            + self.last_contact.capacity() * 8
            + self.events.capacity() * std::mem::size_of::<Event>()
            + self.ids.capacity() * 4
    }
}
