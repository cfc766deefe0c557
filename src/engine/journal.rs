//! A sector's journal: every event and message application since the round began, in
//! stamp order, with what it read, what it wrote, the old values of what it wrote and the
//! messages it sent. It is what lets a sector that ran ahead undo exactly the work that a
//! late message proves wrong, and nothing else (`perf/sectors.md`: undoing what a change
//! reached costs one to two events per conflict, undoing the whole sector the lag's worth).
//!
//! **Why a partial undo leaves a valid history.** Every item (a particle's record, a
//! neighbour list, a cell row) is written by live entries in stamp order, which is also the
//! order they were applied in: an entry that would write at a stamp earlier than a live
//! entry that already wrote or read the same item first undoes that entry ([`Journal::
//! closure`]). The entries undone together are therefore, for every item they wrote, the
//! last writers of it, and undoing them in the reverse of the order they were applied
//! restores each item to its value before the first of them. An entry survives only if it
//! read nothing an undone entry wrote and wrote nothing an undone entry read, so what it
//! computed still holds. The closure is taken over the stored read and write sets, so it
//! is exact: no read escapes it.
//!
//! Nothing is freed within a round: the round's end is a time below which every sector
//! has finished and no message is in flight (GVT), where the journal is committed and
//! cleared (`parallel.rs`).

use glam::DVec3;

use super::border::{Message, Stamp};
use super::cells::Member;
use super::event::Event;
use super::store::Particle;
use super::tallies::TallyDelta;

/// An item an entry reads or writes: a slot's record (its particle, spin, TC memory,
/// centre, kind, event and queue entry), a slot's neighbour list, a cell's row, whether
/// a particle is mirrored at all (by stable id: a ghost is made by a message), or a
/// *scan*: a prediction's read of a slot's list and of every record in it.
///
/// A scan is kept as one item, not as the records it read: lists are symmetric within a
/// sector (a ghost's row holds its own partners), so the scans that read record `y` are
/// those of `y` and of the slots in `y`'s list now or removed from it this round
/// (`Border::lost`); the closure expands them from there.
pub type Item = u32;
const KIND: u32 = 7 << 29;
pub const LIST: u32 = 1 << 29;
pub const ROW: u32 = 2 << 29;
pub const IDENT: u32 = 3 << 29;
pub const SCAN: u32 = 4 << 29;

#[inline(always)]
pub fn rec(slot: u32) -> Item {
    slot
}
#[inline(always)]
pub fn list(slot: u32) -> Item {
    LIST | slot
}
#[inline(always)]
pub fn row(cell: u32) -> Item {
    ROW | cell
}
#[inline(always)]
pub fn ident(id: u32) -> Item {
    IDENT | id
}
#[inline(always)]
pub fn scan(slot: u32) -> Item {
    SCAN | slot
}
/// The item's kind bits and index.
#[inline(always)]
pub fn split(x: Item) -> (u32, u32) {
    (x & KIND, x & !KIND)
}

/// The old value of something an entry wrote.
#[derive(Clone, Copy, Debug)]
pub enum Undo {
    /// A record and its event (kept in `recs[at]`, `events[at]`) and its queue entry
    /// (∞: not queued). The records live apart: a 64-byte-aligned record inside the enum
    /// made every undo record 192 bytes.
    Slot {
        slot: u32,
        at: u32,
        queued: f64,
        rank: u64,
    },
    Spin {
        slot: u32,
        spin: DVec3,
        lc: f64,
    },
    Centre {
        slot: u32,
        centre: DVec3,
    },
    /// What the slot held (own, ghost or dead).
    Kind {
        slot: u32,
        kind: u8,
    },
    /// A list row, kept in `rows[at..at + len]`.
    List {
        slot: u32,
        at: u32,
        len: u32,
    },
    /// A cell row, kept in `members[at..at + len]`.
    Row {
        cell: u32,
        at: u32,
        len: u32,
    },
}

/// Whose work an entry is.
#[derive(Clone, Copy, Debug)]
pub enum Origin {
    /// The event of an own particle (its slot when popped).
    Own { slot: u32 },
    /// A message applied, kept in `messages` so that an undo can return it to the
    /// pending ones.
    Message(u32),
}

/// One event or message application.
#[derive(Clone, Debug)]
pub struct Entry {
    pub stamp: Stamp,
    pub live: bool,
    pub origin: Origin,
    pub reads: (u32, u32),
    pub writes: (u32, u32),
    pub undo: (u32, u32),
    pub sent: (u32, u32),
    /// What it counted.
    pub tally: TallyDelta,
    /// Its observer records in the sector's recorder: pairs, walls, log entries.
    pub payload: [(u32, u32); 3],
    /// Whether it read a ghost or sent a message.
    pub border: bool,
}

#[derive(Debug, Default)]
pub struct Journal {
    pub entries: Vec<Entry>,
    /// The live entries by stamp (then by when they were applied).
    pub order: Vec<u32>,
    pub items: Vec<Item>,
    pub undo: Vec<Undo>,
    pub rows: Vec<u32>,
    pub members: Vec<Member>,
    /// Messages sent: receiver and sequence number.
    pub sent: Vec<(u16, u64)>,
    /// Messages applied.
    pub messages: Vec<Message>,
    /// Saved records and events.
    pub recs: Vec<Particle>,
    pub events: Vec<Event>,
    /// Live own events.
    pub own_live: u64,
    /// The live entry that applied each message, by its sender and sequence number (a
    /// cancellation finds it here: a scan of the order made heavy undo quadratic).
    by_message: super::border::IdMap<u64, u32>,
    /// The entry being made: where its reads began, and its writes (written after them).
    open: Option<Open>,
}

#[derive(Clone, Copy, Debug)]
struct Open {
    reads: u32,
    undo: u32,
    sent: u32,
}

impl Journal {
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    pub fn clear(&mut self) {
        self.entries.clear();
        self.order.clear();
        self.items.clear();
        self.undo.clear();
        self.rows.clear();
        self.members.clear();
        self.sent.clear();
        self.messages.clear();
        self.recs.clear();
        self.events.clear();
        self.own_live = 0;
        self.by_message.clear();
        self.open = None;
    }

    /// Start an entry: reads, undo records and sends accumulate until [`Journal::end`].
    #[inline]
    pub fn begin(&mut self) {
        debug_assert!(self.open.is_none());
        self.open = Some(Open {
            reads: self.items.len() as u32,
            undo: self.undo.len() as u32,
            sent: self.sent.len() as u32,
        });
    }

    #[inline(always)]
    /// What the entry being made has read so far.
    pub fn open_reads(&self) -> &[Item] {
        let o = self.open.as_ref().expect("an open entry");
        &self.items[o.reads as usize..]
    }

    pub fn read(&mut self, x: Item) {
        self.items.push(x);
    }

    /// Close the entry, naming what it wrote; it becomes live at its place in stamp order.
    pub fn end(
        &mut self,
        stamp: Stamp,
        origin: Origin,
        writes: &[Item],
        tally: TallyDelta,
        payload: [(u32, u32); 3],
        border: bool,
    ) -> u32 {
        let o = self.open.take().expect("an open entry");
        let r_end = self.items.len() as u32;
        self.items.extend_from_slice(writes);
        let e = self.entries.len() as u32;
        self.entries.push(Entry {
            stamp,
            live: true,
            origin,
            reads: (o.reads, r_end),
            writes: (r_end, self.items.len() as u32),
            undo: (o.undo, self.undo.len() as u32),
            sent: (o.sent, self.sent.len() as u32),
            tally,
            payload,
            border,
        });
        match origin {
            Origin::Own { .. } => self.own_live += 1,
            Origin::Message(m) => {
                let m = &self.messages[m as usize];
                self.by_message
                    .insert(super::border::message_key(m.from, m.seq), e);
            }
        }
        // In order, the entry goes last; a late one goes after every live entry of a
        // smaller or equal stamp.
        let at = self.after(stamp);
        self.order.insert(at, e);
        e
    }

    /// Where entries stamped after `s` begin in `order`.
    pub fn after(&self, s: Stamp) -> usize {
        let key = s.key();
        // Fast path: in order.
        match self.order.last() {
            None => return 0,
            Some(&last) if self.entries[last as usize].stamp.key() <= key => {
                return self.order.len();
            }
            _ => {}
        }
        self.order
            .partition_point(|&e| self.entries[e as usize].stamp.key() <= key)
    }

    pub fn reads(&self, e: &Entry) -> &[Item] {
        &self.items[e.reads.0 as usize..e.reads.1 as usize]
    }

    pub fn writes(&self, e: &Entry) -> &[Item] {
        &self.items[e.writes.0 as usize..e.writes.1 as usize]
    }

    /// The live entry that applied message `seq` of `from` (a cancellation: rare, so a
    /// scan).
    pub fn applied(&self, from: u16, seq: u64) -> Option<u32> {
        self.by_message
            .get(&super::border::message_key(from, seq))
            .copied()
    }

    /// The position of live entry `e` in the order.
    pub fn position(&self, e: u32) -> usize {
        let key = self.entries[e as usize].stamp.key();
        let from = self
            .order
            .partition_point(|&x| self.entries[x as usize].stamp.key() < key);
        from + self.order[from..]
            .iter()
            .position(|&x| x == e)
            .expect("a live entry is in the order")
    }

    /// The live entries stamped after `s` (for a tail undo), in the order applied.
    pub fn tail(&self, s: Stamp) -> Vec<u32> {
        let mut out: Vec<u32> = self.order[self.after(s)..].to_vec();
        out.sort_unstable();
        out
    }

    /// Take entries out of the live order (after their undo).
    pub fn retire(&mut self, undone: &[u32]) {
        let mut first = (u64::MAX, u64::MAX);
        for &e in undone {
            let en = &mut self.entries[e as usize];
            en.live = false;
            first = first.min(en.stamp.key());
            match en.origin {
                Origin::Own { .. } => self.own_live -= 1,
                Origin::Message(m) => {
                    let m = &self.messages[m as usize];
                    self.by_message
                        .remove(&super::border::message_key(m.from, m.seq));
                }
            }
        }
        // Only the order from the earliest undone stamp on can change (undo is mostly
        // near the end of the order).
        let entries = &self.entries;
        let from = self
            .order
            .partition_point(|&x| entries[x as usize].stamp.key() < first);
        let mut keep = from;
        for k in from..self.order.len() {
            let e = self.order[k];
            if entries[e as usize].live {
                self.order[keep] = e;
                keep += 1;
            }
        }
        self.order.truncate(keep);
    }

    /// How many live entries are stamped after `s`.
    pub fn count_after(&self, s: Stamp) -> usize {
        self.order.len() - self.after(s)
    }
}
