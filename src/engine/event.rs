//! The one live event each particle carries, and what the loop reports having done.

use super::particles::ParticleId;

pub const NO_PARTNER: u32 = u32::MAX;

/// Who causes an event (the DynamO split): a partner sphere, the cell grid, or a wall.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Cause {
    None,
    Pair,
    Cell,
    Wall,
}

/// A particle's earliest predicted event. `aux` is the face direction of a cell crossing
/// or the wall number; `partner_counter` is the partner's counter at prediction time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub time: f64,
    pub partner: u32,
    pub partner_counter: u32,
    pub cause: Cause,
    pub aux: u8,
}

impl Event {
    pub const NEVER: Event =
        Event { time: f64::INFINITY, partner: NO_PARTNER, partner_counter: 0, cause: Cause::None, aux: 0 };
}

/// What an event did, as recorded in an event log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Processed {
    Pair(ParticleId, ParticleId),
    Cell(ParticleId, u8),
    Wall(ParticleId, u8),
    /// The partner had changed course: the event was only a re-prediction.
    Stale(ParticleId),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogEntry {
    pub time: f64,
    pub what: Processed,
}
