//! The one live event each particle carries, and what the loop reports having done.

use super::store::ParticleId;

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

/// A particle's earliest predicted event. `aux` is the face through which the shell is
/// left (`2·axis + positive`) or the wall number; `partner_counter` is the partner's
/// counter at prediction time.
///
/// Two fallbacks spare a full re-prediction when the partner turns out to have changed
/// course (a stale event): `solo` is the earliest event without a partner (shell or wall),
/// and `alt` the second-best partner. Every partner other than `partner` meets the
/// particle no earlier than `alt.time` (a lower bound when `alt.partner` is `NO_PARTNER`),
/// and partners that changed course have re-predicted against this particle themselves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub time: f64,
    pub partner: u32,
    pub partner_counter: u32,
    pub cause: Cause,
    pub aux: u8,
    pub solo_cause: Cause,
    pub solo_aux: u8,
    pub solo_time: f64,
    pub alt: Candidate,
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
        aux: 0,
        solo_cause: Cause::None,
        solo_aux: 0,
        solo_time: f64::INFINITY,
        alt: Candidate {
            time: f64::INFINITY,
            partner: NO_PARTNER,
            partner_counter: 0,
        },
    };

    /// The event that replaces this one when its partner is found stale, if the
    /// fallbacks decide it without a new scan.
    #[inline]
    pub fn fallback(&self, alt_counter_now: Option<u32>) -> Option<Event> {
        if self.solo_time <= self.alt.time {
            return Some(Event {
                time: self.solo_time,
                partner: NO_PARTNER,
                partner_counter: 0,
                cause: self.solo_cause,
                aux: self.solo_aux,
                ..*self
            });
        }
        match alt_counter_now {
            Some(c) if c == self.alt.partner_counter => Some(Event {
                time: self.alt.time,
                partner: self.alt.partner,
                partner_counter: c,
                cause: Cause::Pair,
                aux: 0,
                // Nothing else is known before this time: a bound, no partner.
                alt: Candidate {
                    time: self.alt.time,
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
