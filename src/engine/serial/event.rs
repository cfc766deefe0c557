//! The one live event each particle carries, and what the loop reports having done.

/// Index of a particle in its engine.
pub type ParticleId = u32;

pub const NO_PARTNER: u32 = u32::MAX;

/// Who causes an event (the DynamO split): a partner sphere, the neighbour shell (the
/// counterpart of a cell crossing), or a wall.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Cause {
    None,
    Pair,
    Shell,
    Wall,
}

/// A particle's earliest predicted event. `face_or_wall` is the face through which the
/// shell is left (`2·axis + positive`) or the wall number; `partner_counter` is the
/// partner's counter at prediction time.
///
/// Two fallbacks spare a full re-prediction when the partner turns out to have changed
/// course (a stale event): `unpaired_*` is the earliest event without a partner (shell or
/// wall), and `runner_up` the second-best partner. Every partner other than `partner`
/// meets the particle no earlier than `runner_up.time` (a lower bound when
/// `runner_up.partner` is `NO_PARTNER`), and partners that changed course have
/// re-predicted against this particle themselves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub time: f64,
    pub partner: u32,
    pub partner_counter: u32,
    pub cause: Cause,
    pub face_or_wall: u8,
    pub unpaired_cause: Cause,
    pub unpaired_face_or_wall: u8,
    pub unpaired_time: f64,
    pub runner_up: Candidate,
}

/// A possible pair event: when, with whom, against which counter of the partner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub time: f64,
    pub partner: u32,
    pub partner_counter: u32,
}

impl Event {
    pub const NEVER: Event = Event {
        time: f64::INFINITY,
        partner: NO_PARTNER,
        partner_counter: 0,
        cause: Cause::None,
        face_or_wall: 0,
        unpaired_cause: Cause::None,
        unpaired_face_or_wall: 0,
        unpaired_time: f64::INFINITY,
        runner_up: Candidate {
            time: f64::INFINITY,
            partner: NO_PARTNER,
            partner_counter: 0,
        },
    };

    /// The event that replaces this one when its partner is found stale, if the
    /// fallbacks decide it without a new scan.
    #[inline]
    pub fn fallback(&self, runner_up_counter_now: Option<u32>) -> Option<Event> {
        if self.unpaired_time <= self.runner_up.time {
            return Some(Event {
                time: self.unpaired_time,
                partner: NO_PARTNER,
                partner_counter: 0,
                cause: self.unpaired_cause,
                face_or_wall: self.unpaired_face_or_wall,
                ..*self
            });
        }
        match runner_up_counter_now {
            Some(c) if c == self.runner_up.partner_counter => Some(Event {
                time: self.runner_up.time,
                partner: self.runner_up.partner,
                partner_counter: c,
                cause: Cause::Pair,
                face_or_wall: 0,
                // Nothing else is known before this time: a bound, no partner.
                runner_up: Candidate {
                    time: self.runner_up.time,
                    partner: NO_PARTNER,
                    partner_counter: 0,
                },
                ..*self
            }),
            _ => None,
        }
    }
}

/// What an event did, as recorded in an event log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Processed {
    Pair(ParticleId, ParticleId),
    Shell(ParticleId),
    Wall(ParticleId, u8),
    /// The partner had changed course: the event was only a re-prediction.
    Stale(ParticleId),
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LogEntry {
    pub time: f64,
    pub what: Processed,
}
