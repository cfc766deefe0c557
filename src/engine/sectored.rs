//! The sector engine's side of a sector: its ghosts, its journal and its messages.
//!
//! Each step takes the sector's earliest item, an own event or a received message, in the
//! order of their stamps, and makes a journal entry of it: the old values of what it is
//! about to write, what it reads, what it writes and what it sends. An own event runs the
//! rules of [`Sector::process`] (the serial loop's, with the `SECTORED` hooks); a message
//! applies what another sector's event did to what this sector owns or mirrors.
//!
//! An item stamped before the sector's latest one (a message that arrives late, or an
//! event redone after an undo) first makes room: the entries after its stamp that read
//! what it will write, or wrote what it will read or write, are undone, with what depends
//! on them (`journal.rs`). A cheap test on the items' latest stamps spares the journal
//! scan when nothing after the stamp touched them, which is most of the time.

use std::sync::Arc;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::border::{
    Body, Change, DEAD, GHOST, IdMap, Message, Migrant, OWN, Pending, SectorStats, Stamp,
};
use super::cells::Member;
use super::event::{Cause, Event, LogEntry, NO_PARTNER, Processed};
use super::flight::FreeFlight;
use super::journal::{self, Item, Journal, Origin, Undo};
use super::layout::Layout;
use super::neighbourhood::{ListChange, Rebuild};
use super::observer::Observer;
use super::pair_law::PairLaw;
use super::prediction::Kernels;
use super::queue::EventQueue;
use super::sector::{Sector, pair_collision};
use super::shell_lists::{self, INDEX_BITS, INDEX_MASK};
use super::tallies::{Tallies, TallyDelta};
use super::walls::{WallEvent, Walls};

/// A slot no particle uses (free for the next round's ghosts).
pub const FREE: u8 = 3;

/// A stamp as the trackers keep it (a total order).
type Key = (u64, u64);
const NEVER_KEY: Key = (0, 0);

/// What the observer is told, kept per event until the round is committed.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Recorder {
    /// Which of pairs, walls and log entries the engine's observer wants.
    pub want: [bool; 3],
    pub pairs: Vec<(f64, f64, f64)>,
    pub walls: Vec<WallEvent>,
    pub logs: Vec<LogEntry>,
}

impl Recorder {
    fn lens(&self) -> [u32; 3] {
        [
            self.pairs.len() as u32,
            self.walls.len() as u32,
            self.logs.len() as u32,
        ]
    }

    fn clear(&mut self) {
        self.pairs.clear();
        self.walls.clear();
        self.logs.clear();
    }
}

impl Observer for Recorder {
    #[inline(always)]
    fn pair(&mut self, time: f64, distance: f64, impulse: f64) {
        if self.want[0] {
            self.pairs.push((time, distance, impulse));
        }
    }
    #[inline(always)]
    fn wall(&mut self, hit: &WallEvent) {
        if self.want[1] {
            self.walls.push(*hit);
        }
    }
    #[inline(always)]
    fn processed(&mut self, entry: &LogEntry) {
        if self.want[2] {
            self.logs.push(*entry);
        }
    }
    fn fork(&self) -> Self {
        Recorder {
            want: self.want,
            ..Recorder::default()
        }
    }
    fn absorb(&mut self, fork: &mut Self) {
        self.pairs.append(&mut fork.pairs);
        self.walls.append(&mut fork.walls);
        self.logs.append(&mut fork.logs);
    }
    const LOGS: bool = true;
}

/// A sector's border state.
pub(crate) struct Border {
    pub index: u16,
    pub layout: Arc<Layout>,
    /// What each slot holds: OWN, GHOST, DEAD or FREE.
    pub kinds: Vec<u8>,
    pub slot_of: IdMap<u32, u32>,
    pub free: Vec<u32>,
    /// Per local cell: its owner, and the other sectors that read its particles' records
    /// (those with an own cell next to it).
    pub cell_owner: Vec<u16>,
    pub cell_near: Vec<u64>,
    pub journal: Journal,
    /// The stamp of the entry being made, and what it writes.
    stamp: Stamp,
    writes: Vec<Item>,
    /// Messages of the entry being made, then sent: receiver and message.
    out: Vec<(u16, Body)>,
    pub outbox: Vec<(u16, Message)>,
    pub pending: Pending,
    seq: u64,
    /// The latest stamp applied.
    pub high: Stamp,
    /// Per slot, the latest stamp that wrote its record or its list; per local cell, the
    /// latest that wrote or read its row. They only grow (an undo leaves them): a test on
    /// them can only find a conflict that is not there, which the journal then clears.
    wstamp: Vec<Key>,
    /// The latest stamp that read each record, directly or by a scan of a list holding
    /// it: the readers of a ghost are found here, where the ghost's own list in this
    /// sector need not name them.
    rstamp: Vec<Key>,
    lstamp: Vec<Key>,
    cstamp: Vec<Key>,
    crstamp: Vec<Key>,
    pub recorder: Recorder,
    /// List entries removed this round, both ways, by slot: a scan may have read them
    /// before. Indexed, since the closure asks for a slot's at every dirty record.
    lost: super::border::IdMap<u32, Vec<u32>>,
    /// What this sector's committed events counted, and what its live entries count.
    pub committed: Tallies,
    live: Tallies,
    pub stats: SectorStats,
}

impl Border {
    pub fn new(
        index: u16,
        layout: Arc<Layout>,
        kinds: Vec<u8>,
        slot_of: IdMap<u32, u32>,
        cell_owner: Vec<u16>,
        cell_near: Vec<u64>,
        want: [bool; 3],
    ) -> Self {
        let (n, cells) = (kinds.len(), cell_owner.len());
        let free = (0..n as u32)
            .rev()
            .filter(|&s| kinds[s as usize] == FREE)
            .collect();
        Border {
            index,
            layout,
            kinds,
            slot_of,
            free,
            cell_owner,
            cell_near,
            journal: Journal::default(),
            stamp: Stamp::FIRST,
            writes: Vec::new(),
            out: Vec::new(),
            outbox: Vec::new(),
            pending: Pending::default(),
            seq: 0,
            high: Stamp::FIRST,
            wstamp: vec![NEVER_KEY; n],
            rstamp: vec![NEVER_KEY; n],
            lstamp: vec![NEVER_KEY; n],
            cstamp: vec![NEVER_KEY; cells],
            crstamp: vec![NEVER_KEY; cells],
            recorder: Recorder {
                want,
                ..Recorder::default()
            },
            lost: Default::default(),
            committed: Tallies::default(),
            live: Tallies::default(),
            stats: SectorStats::default(),
        }
    }

    /// The sectors in a mask, lowest first.
    fn bits(mut m: u64) -> impl Iterator<Item = u16> {
        std::iter::from_fn(move || {
            (m != 0).then(|| {
                let s = m.trailing_zeros() as u16;
                m &= m - 1;
                s
            })
        })
    }
}

/// A list entry with the partner given by stable id.
fn with_id(ids: &[u32], e: u32) -> u32 {
    let (j, image) = shell_lists::unpack(e);
    ids[j as usize] | (image as u32) << INDEX_BITS
}

impl<Q: EventQueue> Sector<Q> {
    #[inline(always)]
    fn b(&mut self) -> &mut Border {
        self.border
            .as_deref_mut()
            .expect("a sector of the sector engine")
    }

    #[inline(always)]
    fn bref(&self) -> &Border {
        self.border
            .as_deref()
            .expect("a sector of the sector engine")
    }

    /// Whether slot `j` is another sector's particle (a ghost here).
    #[inline(always)]
    pub(crate) fn is_ghost(&self, j: u32) -> bool {
        self.border
            .as_deref()
            .is_some_and(|b| b.kinds[j as usize] != OWN)
    }

    /// Whether a planned rebuild moves its particle's shell into another sector's cell.
    #[inline(always)]
    pub(crate) fn migrates(&self, plan: Rebuild) -> bool {
        let b = self.bref();
        b.cell_owner[plan.to as usize] != b.index
    }

    /// The sector that owns the particle in slot `j` (by the cell of its centre).
    fn owner(&self, j: u32) -> u16 {
        self.bref().cell_owner[self.store.particles[j as usize].cell as usize]
    }

    /// Whether the store keeps spins or TC memory (saved with a record).
    fn has_extras(&self) -> bool {
        !self.store.spins.is_empty() || !self.store.last_contact.is_empty()
    }

    // ---- saving what an entry writes -------------------------------------------------

    fn save_slot(&mut self, x: u32, queued: f64) {
        let xu = x as usize;
        let (rec, ev) = (self.store.particles[xu], self.store.events[xu]);
        let extras = self.has_extras().then(|| Undo::Spin {
            slot: x,
            spin: self.store.spin(x),
            lc: self.store.last_contact.get(xu).copied().unwrap_or(0.0),
        });
        let rank = self.queue.rank_of(x);
        let b = self.b();
        let at = b.journal.recs.len() as u32;
        b.journal.recs.push(rec);
        b.journal.events.push(ev);
        b.journal.undo.push(Undo::Slot {
            slot: x,
            at,
            queued,
            rank,
        });
        if let Some(u) = extras {
            b.journal.undo.push(u);
        }
        b.writes.push(journal::rec(x));
    }

    fn save_list(&mut self, x: u32) {
        let b = self.border.as_deref_mut().expect("sector engine");
        let row = self.nbhd.lists.of(x);
        let at = b.journal.rows.len() as u32;
        b.journal.rows.extend_from_slice(row);
        b.journal.undo.push(Undo::List {
            slot: x,
            at,
            len: row.len() as u32,
        });
        b.writes.push(journal::list(x));
        b.journal.read(journal::list(x));
    }

    fn save_row(&mut self, c: u32) {
        let b = self.border.as_deref_mut().expect("sector engine");
        let row = self.nbhd.cells.members(c);
        let at = b.journal.members.len() as u32;
        b.journal.members.extend_from_slice(row);
        b.journal.undo.push(Undo::Row {
            cell: c,
            at,
            len: row.len() as u32,
        });
        b.writes.push(journal::row(c));
        b.journal.read(journal::row(c));
    }

    fn save_centre(&mut self, x: u32) {
        let centre = self.nbhd.centres[x as usize];
        self.b().journal.undo.push(Undo::Centre { slot: x, centre });
    }

    fn save_kind(&mut self, x: u32) {
        let b = self.b();
        let kind = b.kinds[x as usize];
        b.journal.undo.push(Undo::Kind { slot: x, kind });
    }

    /// Read `x`'s list and every partner's record in it (a prediction's scan).
    fn read_list(&mut self, x: u32) {
        self.b().journal.read(journal::scan(x));
    }

    /// `a` and `b` no longer list each other.
    fn note_lost(&mut self, a: u32, b: u32) {
        let lost = &mut self.b().lost;
        lost.entry(a).or_default().push(b);
        lost.entry(b).or_default().push(a);
    }

    /// A rebuild's plan is about to be applied: save the lists and rows it writes and
    /// name the rows it read.
    pub(crate) fn save_rebuild(&mut self, i: u32, plan: Rebuild) {
        self.save_list(i);
        for c in 0..self.scratch.changes().len() {
            let ch = self.scratch.changes()[c];
            self.save_list(ch.partner());
            if let ListChange::Lost { partner } = ch {
                self.note_lost(i, partner);
            }
        }
        self.save_row(plan.from);
        if plan.to != plan.from {
            self.save_row(plan.to);
        }
        self.save_centre(i);
        let b = self.border.as_deref_mut().expect("sector engine");
        let key = b.stamp.key();
        self.nbhd
            .cells
            .for_each_neighbour_row_of(plan.to, |c, _, _, _| {
                b.journal.read(journal::row(c));
                let r = &mut b.crstamp[c as usize];
                *r = (*r).max(key);
            });
    }

    // ---- sending ---------------------------------------------------------------------

    #[inline]
    fn send(&mut self, to: u16, body: Body) {
        self.b().out.push((to, body));
    }

    /// `x` (own) changed: its state to every sector that mirrors it, but those in
    /// `except` (which computed it themselves).
    fn notify_state(&mut self, x: u32, except: u64) {
        let xu = x as usize;
        let mask = self.bref().cell_near[self.store.particles[xu].cell as usize] & !except;
        if mask == 0 {
            return;
        }
        let (id, rec, spin) = (
            self.store.ids[xu],
            self.store.particles[xu],
            self.store.spin(x),
        );
        let lc = self.store.last_contact.get(xu).copied().unwrap_or(0.0);
        for s in Border::bits(mask) {
            self.send(s, Body::State { id, rec, spin, lc });
        }
    }

    /// A rebuild of own `i` has been applied and `i` re-predicted: tell the sectors that
    /// mirror its old or new cell, the owners of partners whose lists changed, and, if
    /// its shell moved into another sector's cell, hand it over.
    pub(crate) fn after_rebuild(&mut self, i: u32, plan: Rebuild) {
        let iu = i as usize;
        let me = self.bref().index;
        let layout = self.bref().layout.clone();
        let (gf, gt) = (
            self.nbhd.cells.global_cell(plan.from),
            self.nbhd.cells.global_cell(plan.to),
        );
        let dest = self.bref().cell_owner[plan.to as usize];
        let mut mask = (layout.holders[gf as usize] | layout.holders[gt as usize]) & !(1 << me);
        let (id, rec, spin) = (
            self.store.ids[iu],
            self.store.particles[iu],
            self.store.spin(i),
        );
        let lc = self.store.last_contact.get(iu).copied().unwrap_or(0.0);
        let centre = self.nbhd.centres[iu];
        if dest == me {
            // What its prediction read.
            self.read_list(i);
        } else {
            // Its new owner predicts it: only there are all its partners' records kept.
            mask &= !(1 << dest);
            let ids = &self.store.ids;
            let list = self
                .nbhd
                .lists
                .of(i)
                .iter()
                .map(|&e| with_id(ids, e))
                .collect();
            self.send(
                dest,
                Body::Migrate(Box::new(Migrant {
                    id,
                    rec,
                    spin,
                    lc,
                    list,
                    centre,
                    from: gf,
                    to: gt,
                })),
            );
            self.demote(i);
            self.b().stats.migrations += 1;
        }
        for s in Border::bits(mask) {
            self.send(
                s,
                Body::Moved {
                    id,
                    from: gf,
                    to: gt,
                    centre,
                    rec,
                    spin,
                    lc,
                },
            );
        }
        for c in 0..self.scratch.changes().len() {
            let ch = self.scratch.changes()[c];
            let p = ch.partner();
            // Whose list it is follows from the partner's record (its kind and cell).
            self.read_rec(p);
            if self.bref().kinds[p as usize] == OWN {
                continue;
            }
            let change = match ch {
                ListChange::Gained { entry, .. } => {
                    Change::Gained(shell_lists::unpack(entry).1 as u8)
                }
                ListChange::Reimaged { entry, .. } => {
                    Change::Reimaged(shell_lists::unpack(entry).1 as u8)
                }
                ListChange::Lost { .. } => Change::Lost,
            };
            let (owner, partner) = (self.owner(p), self.store.ids[p as usize]);
            self.send(
                owner,
                Body::List {
                    partner,
                    of: id,
                    change,
                },
            );
        }
    }

    /// Own `i` now belongs to another sector: it stays here as a ghost, without an event,
    /// listed only with this sector's own particles.
    fn demote(&mut self, i: u32) {
        self.queue.remove(i);
        self.save_kind(i);
        let row: Vec<u32> = self.nbhd.lists.of(i).to_vec();
        let mut kept = Vec::with_capacity(row.len());
        for e in row {
            let q = e & INDEX_MASK;
            if self.bref().kinds[q as usize] == OWN {
                kept.push(e);
            } else {
                self.save_list(q);
                self.nbhd.lists.try_remove(q, i);
                self.note_lost(i, q);
            }
        }
        self.save_list(i);
        self.nbhd.lists.set(i, &kept);
        self.b().kinds[i as usize] = GHOST;
    }

    // ---- stepping --------------------------------------------------------------------

    /// The stamp of the sector's earliest item: its next event or pending message.
    pub(crate) fn next_stamp(&mut self) -> Option<Stamp> {
        let q = self.queue.peek().map(|(i, t)| Stamp {
            time: t,
            rank: self.queue.rank_of(i),
        });
        let p = self.b().pending.first();
        match (q, p) {
            (Some(a), Some(b)) => Some(if b.key() <= a.key() { b } else { a }),
            (a, b) => a.or(b),
        }
    }

    /// Apply the earliest item (messages before events of the same stamp: they come from
    /// the event that made this particle's next one).
    pub(crate) fn step_sectored<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
    ) {
        let q = self.queue.peek().map(|(i, t)| Stamp {
            time: t,
            rank: self.queue.rank_of(i),
        });
        let p = self.b().pending.first();
        let message = match (q, p) {
            (Some(a), Some(b)) => b.key() <= a.key(),
            (None, Some(_)) => true,
            _ => false,
        };
        if message {
            let m = self.b().pending.pop().expect("a pending message");
            self.apply_message(k, m);
        } else {
            let (i, t) = self.queue.pop().expect("an event");
            self.own_event(k, i, t);
        }
    }

    /// Open an entry at `stamp`: the clock at its time, counts and records afresh.
    fn open(&mut self, stamp: Stamp) {
        self.time = stamp.time;
        self.generation = (stamp.rank >> 32) as u32;
        self.tallies.reset();
        let b = self.b();
        b.stamp = stamp;
        b.writes.clear();
        b.journal.begin();
    }

    /// Close the entry: send its messages, make it live, move the trackers.
    fn close(&mut self, origin: Origin, payload: [(u32, u32); 3], border: bool) -> u32 {
        let tally = TallyDelta::of(&self.tallies);
        let b = self.border.as_deref_mut().expect("sector engine");
        tally.add_to(&mut b.live);
        let border = border || !b.out.is_empty();
        let stamp = b.stamp;
        let Border {
            out,
            outbox,
            journal,
            seq,
            stats,
            index,
            ..
        } = b;
        for (to, body) in out.drain(..) {
            *seq += 1;
            journal.sent.push((to, *seq));
            stats.messages += 1;
            outbox.push((
                to,
                Message {
                    stamp,
                    from: *index,
                    seq: *seq,
                    body,
                },
            ));
        }
        let writes = std::mem::take(&mut b.writes);
        let key = stamp.key();
        for &x in &writes {
            let (kind, ix) = journal::split(x);
            let t = match kind {
                0 => &mut b.wstamp[ix as usize],
                journal::LIST => &mut b.lstamp[ix as usize],
                journal::ROW => &mut b.cstamp[ix as usize],
                _ => continue,
            };
            *t = (*t).max(key);
        }
        for &x in journal.open_reads() {
            let (kind, ix) = journal::split(x);
            match kind {
                0 => b.rstamp[ix as usize] = b.rstamp[ix as usize].max(key),
                journal::SCAN => {
                    for &m in self.nbhd.lists.of(ix) {
                        let r = &mut b.rstamp[(m & INDEX_MASK) as usize];
                        *r = (*r).max(key);
                    }
                }
                _ => {}
            }
        }
        let e = b
            .journal
            .end(stamp, origin, &writes, tally, payload, border);
        b.writes = writes;
        if b.high.before(stamp) {
            b.high = stamp;
        }
        e
    }

    /// An own event (popped at `t`) as a journal entry.
    fn own_event<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
        i: u32,
        t: f64,
    ) {
        let stamp = Stamp {
            time: t,
            rank: self.queue.rank_of(i),
        };
        if stamp.before(self.bref().high) {
            // A redone event: what it may touch must hold its values at `stamp`.
            self.queue.schedule(i, t);
            loop {
                let (w, r) = self.own_sets(k, i, t);
                if !self.make_room(stamp, &w, &r) {
                    break;
                }
            }
            // Making room can have undone the event itself (a later entry it depended
            // on restored an earlier state): then it is not this event any more.
            if self.queue.time_of(i) != t || self.store.events[i as usize].time != t {
                return;
            }
            self.queue.remove(i);
        }
        self.open(stamp);
        self.save_slot(i, t);
        let ev = self.store.events[i as usize];
        let j = ev.partner;
        let valid = ev.cause == Cause::Pair
            && self.store.particles[j as usize].counter == ev.partner_counter;
        if valid {
            let qj = self.queue.time_of(j);
            self.save_slot(j, qj);
        }
        let mut rec = std::mem::take(&mut self.b().recorder);
        let marks = rec.lens();
        let what = self.process::<F, P, W, Recorder, false, true>(k, &mut rec, i, t);
        let after = rec.lens();
        self.b().recorder = rec;
        let payload = std::array::from_fn(|n| (marks[n], after[n]));
        let mut ghost_read = false;
        match what {
            Processed::Pair(i, j) => {
                self.read_rec(i);
                self.read_rec(j);
                self.read_list(i);
                self.read_list(j);
                if self.is_ghost(j) {
                    ghost_read = true;
                    let owner = self.owner(j);
                    let (ii, jj) = (self.store.ids[i as usize], self.store.ids[j as usize]);
                    self.send(
                        owner,
                        Body::Pair {
                            i: ii,
                            j: jj,
                            counter: ev.partner_counter,
                        },
                    );
                    self.notify_state(i, 1 << owner);
                } else {
                    self.notify_state(i, 0);
                    self.notify_state(j, 0);
                }
            }
            Processed::Stale(i) => {
                self.read_rec(i);
                self.read_rec(ev.partner);
                if ev.alt.partner != NO_PARTNER {
                    self.read_rec(ev.alt.partner);
                }
                if self.tallies.counters.stale_fallbacks == 0 {
                    self.read_list(i);
                }
                self.notify_state(i, 0);
            }
            Processed::Shell(i) => self.read_rec(i),
            Processed::Wall(i, _) => {
                self.read_rec(i);
                self.read_list(i);
                self.notify_state(i, 0);
            }
        }
        self.close(Origin::Own { slot: i }, payload, ghost_read);
    }

    fn read_rec(&mut self, x: u32) {
        self.b().journal.read(journal::rec(x));
    }

    /// What own `i`'s event at `t` may write and read, at most (its event record names
    /// its kind and partners; a rebuild's rows and lists are bounded by its new cell's
    /// neighbourhood).
    fn own_sets<F: FreeFlight, P: PairLaw, W: Walls>(
        &self,
        k: &Kernels<F, P, W>,
        i: u32,
        t: f64,
    ) -> (Vec<Item>, Vec<Item>) {
        let ev = self.store.events[i as usize];
        let mut w = vec![journal::rec(i)];
        let mut r = vec![journal::rec(i), journal::scan(i)];
        match ev.cause {
            Cause::Pair => {
                let j = ev.partner;
                w.push(journal::rec(j));
                r.push(journal::rec(j));
                r.push(journal::scan(j));
                if ev.alt.partner != NO_PARTNER {
                    r.push(journal::rec(ev.alt.partner));
                }
            }
            Cause::Shell => {
                let p = &self.store.particles[i as usize];
                let pos = k.flight.position(p.pos, p.vel, t - p.time);
                let cells = &self.nbhd.cells;
                let to = cells.cell_of(cells.wrap(pos));
                w.push(journal::list(i));
                w.push(journal::row(p.cell));
                for &e in self.nbhd.lists.of(i) {
                    w.push(journal::list(e & INDEX_MASK));
                }
                cells.for_each_neighbour_row_of(to, |c, row, _, _| {
                    w.push(journal::row(c));
                    r.push(journal::row(c));
                    for m in row {
                        w.push(journal::list(m.id));
                    }
                });
            }
            _ => {}
        }
        (w, r)
    }

    // ---- messages in -----------------------------------------------------------------

    /// A message from another sector's inbox: pending until its stamp comes, or, for a
    /// cancellation, the message it cancels is taken back.
    pub(crate) fn receive(&mut self, m: Message) {
        let Body::Cancel { seq } = m.body else {
            self.b().pending.insert(m);
            return;
        };
        let b = self.b();
        if b.pending.remove(m.from, seq).is_some() {
            return;
        }
        let e = b.journal.applied(m.from, seq).unwrap_or_else(|| {
            panic!(
                "a cancel for message {seq} of sector {}, never received",
                m.from
            )
        });
        let start = b.journal.position(e) + 1;
        let entry = &b.journal.entries[e as usize];
        let dirty: Vec<Item> = b.journal.writes(entry).to_vec();
        b.stats.undo_episodes += 1;
        let mut undone = self.closure(start, &dirty, &[]);
        undone.push(e);
        undone.sort_unstable();
        self.undo(&undone, Some((m.from, seq)));
    }

    /// What a message writes and reads, for making room before it.
    fn message_sets(&self, m: &Message) -> (Vec<Item>, Vec<Item>) {
        let b = self.bref();
        let slot = |id: u32| b.slot_of.get(&id).copied();
        let halo_row = |g: u32| -> Option<u32> {
            self.mirrored(g)
                .or_else(|| self.nbhd.cells.local_of(self.nbhd.cells.split_global(g)))
        };
        let (mut w, mut r) = (Vec::new(), Vec::new());
        match &m.body {
            Body::State { id, .. } => w.extend(slot(*id).map(journal::rec)),
            Body::Moved { id, from, to, .. } => {
                w.extend(slot(*id).map(journal::rec));
                w.push(journal::ident(*id));
                for c in [halo_row(*from), halo_row(*to)].into_iter().flatten() {
                    w.push(journal::row(c));
                    r.push(journal::row(c));
                }
            }
            Body::List { partner, of, .. } => {
                for s in [slot(*partner), slot(*of)].into_iter().flatten() {
                    w.push(journal::list(s));
                    r.push(journal::list(s));
                }
            }
            Body::Pair { i, j, .. } => {
                for x in [slot(*i), slot(*j)].into_iter().flatten() {
                    w.push(journal::rec(x));
                    r.push(journal::rec(x));
                }
                if let Some(j) = slot(*j) {
                    r.push(journal::scan(j));
                }
            }
            Body::Migrate(mg) => {
                let Some(g) = slot(mg.id) else {
                    return (w, r);
                };
                w.extend([journal::rec(g), journal::list(g)]);
                r.extend([journal::list(g), journal::scan(g)]);
                for c in [halo_row(mg.from), halo_row(mg.to)].into_iter().flatten() {
                    w.push(journal::row(c));
                    r.push(journal::row(c));
                }
                // The migrant's prediction here scans the list it brings.
                for &e in &mg.list {
                    if let Some(q) = slot(e & INDEX_MASK) {
                        w.push(journal::list(q));
                        r.push(journal::rec(q));
                    }
                }
            }
            Body::Cancel { .. } => unreachable!("cancellations are taken on receipt"),
        }
        (w, r)
    }

    /// Apply a message at its stamp as a journal entry.
    fn apply_message<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
        m: Message,
    ) {
        let s = m.stamp;
        if s.before(self.bref().high) {
            let b = self.b();
            b.stats.late_arrivals += 1;
            b.stats.lag_entries += b.journal.count_after(s) as u64;
            let mut undid = false;
            loop {
                let (w, r) = self.message_sets(&m);
                if !self.make_room(s, &w, &r) {
                    break;
                }
                undid = true;
            }
            if !undid {
                self.b().stats.late_in_place += 1;
            }
        }
        self.open(s);
        match &m.body {
            Body::State { id, rec, spin, lc } => self.apply_state(*id, *rec, *spin, *lc),
            Body::Moved {
                id,
                from,
                to,
                centre,
                rec,
                spin,
                lc,
            } => self.apply_moved(*id, *from, *to, *centre, *rec, *spin, *lc),
            Body::List {
                partner,
                of,
                change,
            } => self.apply_list(*partner, *of, *change),
            Body::Pair { i, j, counter } => {
                self.apply_pair_message(k, m.from, *i, *j, *counter, s.time)
            }
            Body::Migrate(mg) => self.apply_migrate(k, mg),
            Body::Cancel { .. } => unreachable!("cancellations are taken on receipt"),
        }
        let journal = &mut self.b().journal;
        journal.messages.push(m);
        let at = (journal.messages.len() - 1) as u32;
        self.close(Origin::Message(at), [(0, 0); 3], true);
    }

    /// The slot of particle `id`, if this sector holds it.
    fn slot(&self, id: u32) -> Option<u32> {
        self.bref().slot_of.get(&id).copied()
    }

    /// The slot of `id` if it holds a particle of kind `kind`; the lookup is a read of
    /// the particle's record (its kind is part of it).
    fn slot_as(&mut self, id: u32, kind: u8) -> Option<u32> {
        let s = self.slot(id)?;
        self.read_rec(s);
        (self.bref().kinds[s as usize] == kind).then_some(s)
    }

    fn set_extras(&mut self, x: u32, spin: DVec3, lc: f64) {
        let xu = x as usize;
        if !self.store.spins.is_empty() {
            self.store.spins[xu] = spin;
        }
        if !self.store.last_contact.is_empty() {
            self.store.last_contact[xu] = lc;
        }
    }

    // A message applies to what the receiver holds at its stamp. One sent from a
    // computation that will be undone can contradict it (name an entry that is not
    // there, a ghost that is not mirrored): it changes nothing then, and reads what would
    // have made it apply, so that a correction of those re-applies it. Its sender's undo
    // cancels it in any case.

    fn apply_state(&mut self, id: u32, rec: super::store::Particle, spin: DVec3, lc: f64) {
        let Some(g) = self.slot_as(id, GHOST) else {
            return;
        };
        self.save_slot(g, f64::INFINITY);
        let cell = self.store.particles[g as usize].cell;
        self.store.particles[g as usize] = super::store::Particle { cell, ..rec };
        self.set_extras(g, spin, lc);
    }

    /// This sector's local number of global cell `g`, if it mirrors it (its halo).
    fn mirrored(&self, g: u32) -> Option<u32> {
        let b = self.bref();
        (b.layout.holders[g as usize] >> b.index & 1 == 1)
            .then(|| self.nbhd.cells.local_of(self.nbhd.cells.split_global(g)))
            .flatten()
    }

    /// A fresh or revived slot for ghost `id`.
    fn ghost_for(&mut self, id: u32) -> u32 {
        if let Some(s) = self.slot(id) {
            return s;
        }
        let s = match self.b().free.pop() {
            Some(s) => s,
            None => {
                self.grow_slots();
                self.b().free.pop().expect("grown")
            }
        };
        let b = self.b();
        b.kinds[s as usize] = DEAD;
        b.slot_of.insert(id, s);
        self.store.ids[s as usize] = id;
        self.nbhd.lists.set(s, &[]);
        self.queue.set_rank(s, id as u64);
        s
    }

    /// Room for more slots: every per-slot table grows by half.
    fn grow_slots(&mut self) {
        let old = self.store.particles.len();
        let n = old + old / 2 + 64;
        let st = &mut self.store;
        st.particles.resize(
            n,
            super::store::Particle::new(DVec3::ZERO, DVec3::ZERO, 0.0),
        );
        if !st.spins.is_empty() {
            st.spins.resize(n, DVec3::ZERO);
        }
        if !st.last_contact.is_empty() {
            st.last_contact.resize(n, f64::NEG_INFINITY);
        }
        st.events.resize(n, Event::NEVER);
        st.ids.resize(n, u32::MAX);
        self.nbhd.centres.resize(n, DVec3::ZERO);
        self.nbhd.lists.add_rows(n - old);
        self.queue.grow(n);
        self.scratch.grow(n);
        let b = self.b();
        b.kinds.resize(n, FREE);
        b.wstamp.resize(n, NEVER_KEY);
        b.rstamp.resize(n, NEVER_KEY);
        b.lstamp.resize(n, NEVER_KEY);
        b.free.extend((old as u32..n as u32).rev());
    }

    #[allow(clippy::too_many_arguments)]
    fn apply_moved(
        &mut self,
        id: u32,
        from: u32,
        to: u32,
        centre: DVec3,
        rec: super::store::Particle,
        spin: DVec3,
        lc: f64,
    ) {
        let (lf, lt) = (self.mirrored(from), self.mirrored(to));
        let fresh = self.slot(id).is_none();
        let g = self.ghost_for(id);
        let kind = self.bref().kinds[g as usize];
        self.read_rec(g);
        if kind == OWN {
            return;
        }
        if fresh || kind == DEAD {
            self.b().writes.push(journal::ident(id));
        }
        self.save_kind(g);
        self.save_slot(g, f64::INFINITY);
        self.save_centre(g);
        for c in [lf, lt].into_iter().flatten() {
            self.save_row(c);
        }
        match (lf, lt) {
            (Some(a), Some(b)) if a == b => {
                if !self.nbhd.cells.try_recentre(a, g, centre) {
                    self.nbhd.cells.insert(a, g, centre);
                }
            }
            _ => {
                if let Some(a) = lf {
                    self.nbhd.cells.try_remove(a, g);
                }
                if let Some(b) = lt
                    && !self.nbhd.cells.contains(b, g)
                {
                    self.nbhd.cells.insert(b, g, centre);
                }
            }
        }
        let cell = lt.unwrap_or(self.store.particles[g as usize].cell);
        self.store.particles[g as usize] = super::store::Particle { cell, ..rec };
        self.set_extras(g, spin, lc);
        self.nbhd.centres[g as usize] = centre;
        self.b().kinds[g as usize] = if lt.is_some() { GHOST } else { DEAD };
    }

    fn apply_list(&mut self, partner: u32, of: u32, change: Change) {
        let Some(p) = self.slot_as(partner, OWN) else {
            return;
        };
        let Some(g) = self.slot(of) else {
            self.b().journal.read(journal::ident(of));
            return;
        };
        self.read_rec(g);
        let mirror_too = self.bref().kinds[g as usize] != OWN;
        self.save_list(p);
        if mirror_too {
            self.save_list(g);
        }
        let l = &mut self.nbhd.lists;
        match change {
            Change::Gained(code) => {
                if !l.contains(p, g) {
                    l.push(p, shell_lists::pack(g, code));
                }
                if mirror_too && !l.contains(g, p) {
                    l.push(g, shell_lists::pack(p, shell_lists::mirror(code)));
                }
            }
            Change::Reimaged(code) => {
                l.try_replace(p, g, shell_lists::pack(g, code));
                if mirror_too {
                    l.try_replace(g, p, shell_lists::pack(p, shell_lists::mirror(code)));
                }
            }
            Change::Lost => {
                l.try_remove(p, g);
                if mirror_too {
                    l.try_remove(g, p);
                }
                self.note_lost(p, g);
            }
        }
    }

    /// The other sector's `i` collided with own `j`, if `j` is still what it saw: the same
    /// collision computed here, then `j` re-predicted. Counted where the event was.
    #[allow(clippy::too_many_arguments)]
    fn apply_pair_message<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
        from: u16,
        i: u32,
        j: u32,
        counter: u32,
        t: f64,
    ) {
        let (Some(i), Some(j)) = (self.slot_as(i, GHOST), self.slot_as(j, OWN)) else {
            return;
        };
        if self.store.particles[j as usize].counter != counter {
            // Its partner's view was out of date: that sector will undo the event.
            return;
        }
        self.save_slot(i, f64::INFINITY);
        let qj = self.queue.time_of(j);
        self.save_slot(j, qj);
        let r = pair_collision(k.flight, k.law, &self.nbhd, &self.store, i, j, t);
        self.write_pair::<P>(i, j, t, &r);
        self.schedule(k, j);
        self.read_list(j);
        self.notify_state(j, 1 << from);
    }

    fn apply_migrate<F: FreeFlight, P: PairLaw, W: Walls>(
        &mut self,
        k: &Kernels<F, P, W>,
        mg: &Migrant,
    ) {
        let Some(g) = self.slot_as(mg.id, GHOST) else {
            return;
        };
        // Every partner must be mirrored here (they lie next to its new cell, which is
        // this sector's); one that is not is a message still on its way.
        let mut complete = true;
        for &e in &mg.list {
            let id = e & INDEX_MASK;
            self.b().journal.read(journal::ident(id));
            complete &= self.slot(id).is_some();
        }
        if !complete {
            return;
        }
        let (lf, lt) = (
            self.mirrored(mg.from),
            self.nbhd
                .cells
                .local_of(self.nbhd.cells.split_global(mg.to)),
        );
        let lt = lt.expect("a migrant's new cell is this sector's");
        self.save_kind(g);
        self.save_slot(g, f64::INFINITY);
        self.save_centre(g);
        self.save_list(g);
        if let Some(c) = lf {
            self.save_row(c);
            self.nbhd.cells.try_remove(c, g);
        }
        self.save_row(lt);
        if !self.nbhd.cells.contains(lt, g) {
            self.nbhd.cells.insert(lt, g, mg.centre);
        }
        self.b().kinds[g as usize] = OWN;
        self.store.particles[g as usize] = super::store::Particle { cell: lt, ..mg.rec };
        self.set_extras(g, mg.spin, mg.lc);
        self.nbhd.centres[g as usize] = mg.centre;
        let list: Vec<u32> = mg
            .list
            .iter()
            .map(|&e| {
                let (id, image) = shell_lists::unpack(e);
                shell_lists::pack(self.slot(id).expect("checked"), image as u8)
            })
            .collect();
        for &e in &list {
            let (q, image) = shell_lists::unpack(e);
            if self.bref().kinds[q as usize] != OWN && !self.nbhd.lists.contains(q, g) {
                self.save_list(q);
                self.nbhd
                    .lists
                    .push(q, shell_lists::pack(g, shell_lists::mirror(image as u8)));
            }
        }
        self.nbhd.lists.set(g, &list);
        self.schedule(k, g);
        self.read_list(g);
    }

    // ---- making room: undo ------------------------------------------------------------

    /// Undo what must go before something at `s` that writes `w` and reads `r` can be
    /// applied. Whether anything was undone.
    fn make_room(&mut self, s: Stamp, w: &[Item], r: &[Item]) -> bool {
        if self.quick_clear(s, w, r) {
            return false;
        }
        let start = self.bref().journal.after(s);
        let undone = self.closure(start, w, r);
        if undone.is_empty() {
            return false;
        }
        self.b().stats.undo_episodes += 1;
        self.undo(&undone, None);
        true
    }

    /// The slots whose scan reads record `y`: itself and its list now, and the slots it
    /// stopped listing this round.
    fn readers_of(&self, y: u32, into: &mut super::border::IdSet<u32>) {
        into.insert(y);
        into.extend(self.nbhd.lists.of(y).iter().map(|&e| e & INDEX_MASK));
        if let Some(l) = self.bref().lost.get(&y) {
            into.extend(l.iter().copied());
        }
    }

    /// The live entries from position `start` of the order on that must be undone before
    /// something that writes `dirty` and reads `touched` can be applied before them: those
    /// that read a changed item or wrote one that is changed or read, and, transitively,
    /// those that depend on an undone one the same way (an undone entry is redone, so what
    /// it read must again hold its value). A scan reads the records of its slot's list
    /// (`readers_of`). Returns entry indices in the order applied.
    fn closure(&self, start: usize, dirty: &[Item], touched: &[Item]) -> Vec<u32> {
        use super::border::IdSet;
        let mut dirt: IdSet<Item> = IdSet::default();
        // Slots whose scan reads a changed record.
        let mut readers: IdSet<u32> = IdSet::default();
        let mut read: IdSet<Item> = IdSet::default();
        let add_dirty = |x: Item, dirt: &mut IdSet<Item>, readers: &mut IdSet<u32>| {
            let (kind, ix) = journal::split(x);
            if kind == 0 {
                self.readers_of(ix, readers);
            }
            dirt.insert(x);
        };
        let add_read = |x: Item, read: &mut IdSet<Item>| {
            let (kind, ix) = journal::split(x);
            if kind == journal::SCAN {
                // A scan read the list and every record in it.
                read.insert(journal::list(ix));
                let mut r = IdSet::default();
                self.readers_of(ix, &mut r);
                read.extend(r.into_iter().map(journal::rec));
            } else {
                read.insert(x);
            }
        };
        for &x in dirty {
            add_dirty(x, &mut dirt, &mut readers);
        }
        for &x in touched {
            add_read(x, &mut read);
        }
        let j = &self.bref().journal;
        let mut out = Vec::new();
        for &e in &j.order[start..] {
            let entry = &j.entries[e as usize];
            let hit = j.reads(entry).iter().any(|&x| {
                let (kind, ix) = journal::split(x);
                if kind == journal::SCAN {
                    // By the changed record's side, or the scanner's: a ghost's list
                    // here need not name every slot that scans it.
                    readers.contains(&ix)
                        || dirt.contains(&journal::list(ix))
                        || self
                            .nbhd
                            .lists
                            .of(ix)
                            .iter()
                            .any(|&m| dirt.contains(&journal::rec(m & INDEX_MASK)))
                        || self
                            .bref()
                            .lost
                            .get(&ix)
                            .is_some_and(|l| l.iter().any(|&m| dirt.contains(&journal::rec(m))))
                } else {
                    dirt.contains(&x)
                }
            }) || j
                .writes(entry)
                .iter()
                .any(|x| dirt.contains(x) || read.contains(x));
            if hit {
                out.push(e);
                for &x in j.writes(entry) {
                    add_dirty(x, &mut dirt, &mut readers);
                }
                for &x in j.reads(entry) {
                    add_read(x, &mut read);
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Whether no entry after `s` can have touched `w` or written `r`, by the trackers.
    fn quick_clear(&self, s: Stamp, w: &[Item], r: &[Item]) -> bool {
        let b = self.bref();
        let key = s.key();
        let after = |t: Key| t > key;
        for &x in w {
            let (kind, ix) = journal::split(x);
            let ixu = ix as usize;
            match kind {
                0 => {
                    // Written after, or read after (by itself, a neighbour's scan or a
                    // message), or a rebuild near it (which may have dropped it from a
                    // list that read it before).
                    if after(b.wstamp[ixu]) || after(b.rstamp[ixu]) {
                        return false;
                    }
                    if self
                        .nbhd
                        .lists
                        .of(ix)
                        .iter()
                        .any(|&e| after(b.wstamp[(e & INDEX_MASK) as usize]))
                    {
                        return false;
                    }
                    let mut near = false;
                    self.nbhd.cells.for_each_neighbour_row_of(
                        self.store.particles[ixu].cell,
                        |c, _, _, _| {
                            near |= after(b.cstamp[c as usize]);
                        },
                    );
                    if near {
                        return false;
                    }
                }
                journal::LIST => {
                    if after(b.lstamp[ixu]) || after(b.wstamp[ixu]) {
                        return false;
                    }
                }
                journal::ROW => {
                    if after(b.cstamp[ixu]) || after(b.crstamp[ixu]) {
                        return false;
                    }
                }
                // Who read a particle's existence is only in the journal.
                _ => return false,
            }
        }
        for &x in r {
            let (kind, ix) = journal::split(x);
            let t = match kind {
                0 => b.wstamp[ix as usize],
                journal::LIST => b.lstamp[ix as usize],
                journal::ROW => b.cstamp[ix as usize],
                journal::SCAN => {
                    // Its list, and every record in it, as of now or lost since (a
                    // rebuild nearby, which the cells' stamps show).
                    if after(b.lstamp[ix as usize])
                        || self
                            .nbhd
                            .lists
                            .of(ix)
                            .iter()
                            .any(|&e| after(b.wstamp[(e & INDEX_MASK) as usize]))
                    {
                        return false;
                    }
                    let mut near = false;
                    self.nbhd.cells.for_each_neighbour_row_of(
                        self.store.particles[ix as usize].cell,
                        |c, _, _, _| near |= after(b.cstamp[c as usize]),
                    );
                    if near {
                        return false;
                    }
                    continue;
                }
                _ => return false,
            };
            if after(t) {
                return false;
            }
        }
        true
    }

    /// Undo entries (indices in the order they were applied), latest first: restore what
    /// they wrote, cancel what they sent, return undone messages to the pending ones
    /// (`drop` is being cancelled and goes).
    pub(crate) fn undo(&mut self, entries: &[u32], drop: Option<(u16, u64)>) {
        for &e in entries.iter().rev() {
            let (range, sent, stamp) = {
                let en = &self.bref().journal.entries[e as usize];
                (en.undo, en.sent, en.stamp)
            };
            for u in (range.0..range.1).rev() {
                let undo = self.bref().journal.undo[u as usize];
                self.restore(undo);
            }
            let b = self.b();
            for s in sent.0..sent.1 {
                let (to, seq) = b.journal.sent[s as usize];
                b.stats.cancels += 1;
                b.stats.messages += 1;
                b.seq += 1;
                b.outbox.push((
                    to,
                    Message {
                        stamp,
                        from: b.index,
                        seq: b.seq,
                        body: Body::Cancel { seq },
                    },
                ));
            }
            b.journal.entries[e as usize].tally.take_from(&mut b.live);
            match b.journal.entries[e as usize].origin {
                Origin::Own { .. } => b.stats.undone_events += 1,
                Origin::Message(at) => {
                    b.stats.undone_messages += 1;
                    let m = &b.journal.messages[at as usize];
                    if drop != Some((m.from, m.seq)) {
                        b.pending.insert(m.clone());
                    }
                }
            }
        }
        self.b().journal.retire(entries);
    }

    fn restore(&mut self, u: Undo) {
        match u {
            Undo::Slot {
                slot,
                at,
                queued,
                rank,
            } => {
                let j = &self.bref().journal;
                let (rec, ev) = (j.recs[at as usize], j.events[at as usize]);
                self.store.particles[slot as usize] = rec;
                self.store.events[slot as usize] = ev;
                if queued.is_finite() {
                    self.queue.schedule_ranked(slot, queued, rank);
                } else {
                    self.queue.remove(slot);
                    self.queue.set_rank(slot, rank);
                }
            }
            Undo::Spin { slot, spin, lc } => self.set_extras(slot, spin, lc),
            Undo::Centre { slot, centre } => self.nbhd.centres[slot as usize] = centre,
            Undo::Kind { slot, kind } => self.b().kinds[slot as usize] = kind,
            Undo::List { slot, at, len } => {
                let b = self.border.as_deref().expect("sector engine");
                let row = &b.journal.rows[at as usize..(at + len) as usize];
                self.nbhd.lists.set(slot, row);
            }
            Undo::Row { cell, at, len } => {
                let b = self.border.as_deref().expect("sector engine");
                let row: &[Member] = &b.journal.members[at as usize..(at + len) as usize];
                self.nbhd.cells.set_row(cell, row);
            }
        }
    }

    // ---- the round's end ---------------------------------------------------------------

    /// Undo every entry stamped after `s` (a run cut short at an event budget): nothing
    /// is cancelled, since every sector undoes its own tail at once.
    pub(crate) fn undo_tail(&mut self, s: Stamp) {
        let b = self.b();
        let tail = b.journal.tail(s);
        b.pending.drop_after(s);
        for &e in tail.iter().rev() {
            let b = self.b();
            b.journal.entries[e as usize].tally.take_from(&mut b.live);
            let range = self.bref().journal.entries[e as usize].undo;
            for u in (range.0..range.1).rev() {
                let undo = self.bref().journal.undo[u as usize];
                self.restore(undo);
            }
        }
        let b = self.b();
        b.journal.retire(&tail);
        b.outbox.clear();
    }

    /// The stamps of the live own events, in order, with their observer records.
    pub(crate) fn committed_events(&self, out: &mut Vec<(Stamp, [(u32, u32); 3])>) {
        let b = self.bref();
        out.extend(
            b.journal
                .order
                .iter()
                .map(|&e| &b.journal.entries[e as usize])
                .filter(|e| matches!(e.origin, Origin::Own { .. }))
                .map(|e| (e.stamp, e.payload)),
        );
    }

    /// Everything in the journal is final: count it and start a new round. Ghosts that
    /// left the halo free their slots.
    pub(crate) fn commit_round(&mut self) {
        let b = self.b();
        let mut total = b.committed;
        b.live.fold_into(&mut total);
        b.live = Tallies::default();
        b.stats.events += b.journal.own_live;
        for &e in &b.journal.order {
            let en = &b.journal.entries[e as usize];
            if en.border && matches!(en.origin, Origin::Own { .. }) {
                b.stats.border_events += 1;
            }
            en.tally.add_overlap_to(&mut total);
        }
        b.committed = total;
        b.journal.clear();
        b.recorder.clear();
        b.lost.clear();
        debug_assert!(b.pending.is_empty() && b.outbox.is_empty());
        let dead: Vec<(u32, u32)> = b
            .slot_of
            .iter()
            .filter(|&(_, &s)| b.kinds[s as usize] == DEAD)
            .map(|(&id, &s)| (id, s))
            .collect();
        for (id, s) in dead {
            b.slot_of.remove(&id);
            b.kinds[s as usize] = FREE;
            b.free.push(s);
        }
    }
}
