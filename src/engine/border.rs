//! What crosses a sector border: the stamp that orders every event and message, the
//! messages a sector sends its neighbours, and a sector's border state (its ghosts, its
//! journal, its inbox order).
//!
//! A sector owns the particles whose shell centre lies in its cells and mirrors, as
//! *ghosts*, those within two cells of them (`layout.rs`). An event is computed by the
//! sector that owns its particle. What it changes that a neighbour mirrors, or that a
//! neighbour owns, goes to that neighbour as a message stamped with the event's stamp:
//!
//! - `State`: a mirrored particle's record, spin or TC memory changed;
//! - `Moved`: a mirrored particle's shell moved (a rebuild), to a cell the receiver may or
//!   may not mirror (a ghost comes, moves or goes);
//! - `List`: a rebuild changed the neighbour list of one of the receiver's particles;
//! - `Pair`: a collision of the sender's particle with one of the receiver's; the receiver
//!   computes the same collision (the same function of the same records) for its own;
//! - `Migrate`: a particle's shell moved into one of the receiver's cells: it is the
//!   receiver's from then on, with its list and its event;
//! - `Cancel`: an earlier message was sent by an event that has since been undone.
//!
//! Messages between two sectors arrive in the order they were sent. A message is applied
//! at its stamp in the receiver's own order of events; one that arrives after the receiver
//! has passed its stamp (a *straggler*) first undoes what it proves wrong (`journal.rs`).

use std::collections::HashMap;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::store::Particle;

/// When an event happens: its time and its rank, which breaks ties as the serial loop's
/// queue does: the event's generation at that time (an event scheduled for the very time
/// of the event that scheduled it comes one generation later), then the stable id of the
/// particle whose event it is (`Sector::rank_for`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamp {
    pub time: f64,
    pub rank: u64,
}

impl Stamp {
    pub const FIRST: Stamp = Stamp {
        time: f64::NEG_INFINITY,
        rank: 0,
    };

    /// A total order: time, then rank.
    #[inline(always)]
    pub fn key(self) -> (u64, u64) {
        (order_bits(self.time), self.rank)
    }

    #[inline(always)]
    pub fn before(self, o: Stamp) -> bool {
        self.key() < o.key()
    }
}

/// The bits of a time, mapped so that unsigned comparison is `f64::total_cmp`.
#[inline(always)]
pub fn order_bits(t: f64) -> u64 {
    let b = t.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

/// A message between sectors: its stamp, sender, the sender's sequence number (unique per
/// sender) and what it says. Ids are stable particle ids; cells are global cell numbers.
#[derive(Clone, Debug)]
pub struct Message {
    pub stamp: Stamp,
    pub from: u16,
    pub seq: u64,
    pub body: Body,
}

#[derive(Clone, Debug)]
pub enum Body {
    State {
        id: u32,
        rec: Particle,
        spin: DVec3,
        lc: f64,
    },
    Moved {
        id: u32,
        from: u32,
        to: u32,
        centre: DVec3,
        rec: Particle,
        spin: DVec3,
        lc: f64,
    },
    List {
        partner: u32,
        of: u32,
        change: Change,
    },
    Pair {
        i: u32,
        j: u32,
        counter: u32,
    },
    Migrate(Box<Migrant>),
    Cancel {
        seq: u64,
    },
}

/// A rebuild's change to one list, as a message states it: the image code is the
/// partner's view of the rebuilt particle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Change {
    Gained(u8),
    Reimaged(u8),
    Lost,
}

/// Everything a particle is, handed to the sector whose cell its shell moved into.
#[derive(Clone, Debug)]
pub struct Migrant {
    pub id: u32,
    pub rec: Particle,
    pub spin: DVec3,
    pub lc: f64,
    /// Its neighbour list: stable ids packed with image codes, in order.
    pub list: Vec<u32>,
    pub centre: DVec3,
    /// The global cells it left and entered.
    pub from: u32,
    pub to: u32,
}

/// What a slot of a sector's store holds.
pub const OWN: u8 = 0;
pub const GHOST: u8 = 1;
/// A ghost that left the halo this round; its slot is freed when the round ends, so that
/// within a round a particle keeps one slot whatever is undone.
pub const DEAD: u8 = 2;

/// What the sector engine did, per sector and summed (`summary.json`'s `sector_engine`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SectorStats {
    /// Events of this sector's particles, as committed.
    pub events: u64,
    /// Own events and message applications undone (each then redone).
    pub undone_events: u64,
    pub undone_messages: u64,
    /// Times a late message or a redone event had to undo something.
    pub undo_episodes: u64,
    /// Late arrivals that undid nothing (applied in place).
    pub late_in_place: u64,
    /// Committed events that sent a message or read a ghost.
    pub border_events: u64,
    /// Messages sent (cancellations included).
    pub messages: u64,
    pub cancels: u64,
    /// Particles that moved into another sector.
    pub migrations: u64,
    /// Sum over late arrivals of how many journal entries they arrived behind.
    pub lag_entries: u64,
    pub late_arrivals: u64,
}

impl SectorStats {
    pub fn merge(&mut self, o: &SectorStats) {
        self.events += o.events;
        self.undone_events += o.undone_events;
        self.undone_messages += o.undone_messages;
        self.undo_episodes += o.undo_episodes;
        self.late_in_place += o.late_in_place;
        self.border_events += o.border_events;
        self.messages += o.messages;
        self.cancels += o.cancels;
        self.migrations += o.migrations;
        self.lag_entries += o.lag_entries;
        self.late_arrivals += o.late_arrivals;
    }
}

/// A message's sender and sequence number as one key.
pub fn message_key(from: u16, seq: u64) -> u64 {
    debug_assert!(seq < 1 << 48);
    (from as u64) << 48 | seq
}

/// A pending message's place in the receiver's order: its stamp, then its sender and
/// sequence (messages of one event from one sender keep their order).
pub type PendingKey = ((u64, u64), u16, u64);

/// The messages a sector has received and not yet applied, in the order it applies them:
/// a heap of keys over a slab of messages, so that receiving allocates nothing once the
/// slab has grown. A cancelled message leaves a tombstone that its key skips.
#[derive(Debug, Default)]
pub struct Pending {
    heap: std::collections::BinaryHeap<std::cmp::Reverse<(PendingKey, u32)>>,
    slab: Vec<Option<Message>>,
    free: Vec<u32>,
    live: usize,
    /// Each pending message's slab place, by sender and sequence (for cancellations).
    by_message: IdMap<u64, u32>,
}

impl Pending {
    pub fn insert(&mut self, m: Message) {
        let key = (m.stamp.key(), m.from, m.seq);
        let (m_from, m_seq) = (m.from, m.seq);
        let at = match self.free.pop() {
            Some(k) => {
                self.slab[k as usize] = Some(m);
                k
            }
            None => {
                self.slab.push(Some(m));
                (self.slab.len() - 1) as u32
            }
        };
        self.heap.push(std::cmp::Reverse((key, at)));
        self.by_message.insert(message_key(m_from, m_seq), at);
        self.live += 1;
    }

    /// Drop tombstones off the top of the heap.
    fn settle(&mut self) {
        while let Some(std::cmp::Reverse((_, at))) = self.heap.peek().copied() {
            if self.slab[at as usize].is_some() {
                return;
            }
            self.heap.pop();
            self.free.push(at);
        }
    }

    /// The earliest message's stamp.
    pub fn first(&mut self) -> Option<Stamp> {
        self.settle();
        let std::cmp::Reverse((_, at)) = *self.heap.peek()?;
        self.slab[at as usize].as_ref().map(|m| m.stamp)
    }

    pub fn pop(&mut self) -> Option<Message> {
        self.settle();
        let std::cmp::Reverse(((_, from, seq), at)) = self.heap.pop()?;
        self.free.push(at);
        self.live -= 1;
        self.by_message.remove(&message_key(from, seq));
        self.slab[at as usize].take()
    }

    /// Remove the message `seq` of `from`, if it is pending (a cancellation).
    pub fn remove(&mut self, from: u16, seq: u64) -> Option<Message> {
        let at = self.by_message.remove(&message_key(from, seq))?;
        self.live -= 1;
        self.slab[at as usize].take()
    }

    /// Drop every message stamped after `s`.
    pub fn drop_after(&mut self, s: Stamp) {
        for m in self.slab.iter_mut() {
            if let Some(x) = m.as_ref().filter(|x| s.before(x.stamp)) {
                self.by_message.remove(&message_key(x.from, x.seq));
                *m = None;
                self.live -= 1;
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.live == 0
    }

    pub fn len(&self) -> usize {
        self.live
    }
}

/// A hash for stable ids and sequence numbers: one multiply (SipHash's resistance to
/// crafted keys buys nothing here, and it cost about 430 instructions an event).
#[derive(Clone, Copy, Debug, Default)]
pub struct IdHasher(u64);

impl std::hash::Hasher for IdHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    #[inline]
    fn write_u16(&mut self, x: u16) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn write_u32(&mut self, x: u32) {
        self.write_u64(x as u64);
    }
    #[inline]
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.0 ^ self.0 >> 32
    }
}

pub type IdMap<K, V> = HashMap<K, V, std::hash::BuildHasherDefault<IdHasher>>;
pub type IdSet<K> = std::collections::HashSet<K, std::hash::BuildHasherDefault<IdHasher>>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_bits_is_total_cmp() {
        let xs = [
            f64::NEG_INFINITY,
            -1e300,
            -1.0,
            -0.0,
            0.0,
            1e-300,
            1.0,
            2.0,
            f64::INFINITY,
        ];
        for a in xs {
            for b in xs {
                assert_eq!(
                    order_bits(a).cmp(&order_bits(b)),
                    a.total_cmp(&b),
                    "{a} {b}"
                );
            }
        }
    }
}
