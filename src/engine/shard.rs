//! Cutting the whole system (one sector that owns everything) into the sectors of a
//! layout, exactly: every record, event, list and cell row is carried over bit for bit
//! and in its order, so the sectors hold the serial engine's state in pieces. The sector
//! engine starts from the serial engine's build this way, and so its events are the
//! serial engine's events.

use std::sync::Arc;

use super::border::{GHOST, IdMap, OWN};
use super::event::{Event, NO_PARTNER};
use super::layout::Layout;
use super::queue::EventQueue;
use super::sector::Sector;
use super::sectored::{Border, FREE};
use super::shell_lists::{self, NeighbourLists};
use super::store::Store;

const NONE: u32 = u32::MAX;

/// The sectors of `layout` holding `whole`'s state. `want` says which observer records
/// the sectors keep (pairs, walls, log entries).
pub(crate) fn shard<Q: EventQueue>(
    whole: &Sector<Q>,
    layout: Arc<Layout>,
    want: [bool; 3],
) -> Vec<Sector<Q>> {
    (0..layout.count())
        .map(|s| part(whole, layout.clone(), s as u16, want))
        .collect()
}

fn part<Q: EventQueue>(
    whole: &Sector<Q>,
    layout: Arc<Layout>,
    s: u16,
    want: [bool; 3],
) -> Sector<Q> {
    let n = whole.store.len();
    let wg = &whole.nbhd.cells;
    let (lo, dims) = layout.windows[s as usize];
    let mut cells = wg.window(lo, dims);
    let held = |c: u32| layout.owner[c as usize] == s || layout.holders[c as usize] >> s & 1 == 1;
    // Own particles first, then ghosts, each in the whole's order (its cells' order).
    let mut slots: Vec<u32> = (0..n as u32)
        .filter(|&x| layout.owner[whole.store.particles[x as usize].cell as usize] == s)
        .collect();
    let own = slots.len();
    slots.extend((0..n as u32).filter(|&x| {
        let c = whole.store.particles[x as usize].cell;
        layout.owner[c as usize] != s && layout.holders[c as usize] >> s & 1 == 1
    }));
    let used = slots.len();
    let cap = used + used / 4 + 64;
    let mut local = vec![NONE; n];
    for (k, &x) in slots.iter().enumerate() {
        local[x as usize] = k as u32;
    }
    // The store, centres and kinds, slot by slot.
    let ws = &whole.store;
    let mut store = Store {
        particles: Vec::with_capacity(cap),
        spins: Vec::new(),
        last_contact: Vec::new(),
        contact_duration: ws.contact_duration,
        events: Vec::with_capacity(cap),
        ids: Vec::with_capacity(cap),
    };
    let mut centres = Vec::with_capacity(cap);
    let mut kinds = Vec::with_capacity(cap);
    let mut slot_of = IdMap::with_capacity_and_hasher(used, Default::default());
    for (k, &x) in slots.iter().enumerate() {
        let xu = x as usize;
        let mut p = ws.particles[xu];
        p.cell = cells
            .local_of(wg.global_coords(p.cell))
            .expect("a held cell is in the window");
        store.particles.push(p);
        if !ws.spins.is_empty() {
            store.spins.push(ws.spins[xu]);
        }
        if !ws.last_contact.is_empty() {
            store.last_contact.push(ws.last_contact[xu]);
        }
        let ev = if k < own {
            let mut ev = ws.events[xu];
            for p in [&mut ev.partner, &mut ev.alt.partner] {
                if *p != NO_PARTNER {
                    *p = local[*p as usize];
                    assert_ne!(*p, NONE, "an event's partner is held by its sector");
                }
            }
            ev
        } else {
            Event::NEVER
        };
        store.events.push(ev);
        store.ids.push(ws.ids[xu]);
        centres.push(whole.nbhd.centres[xu]);
        kinds.push(if k < own { OWN } else { GHOST });
        slot_of.insert(ws.ids[xu], k as u32);
    }
    // Room to grow: free slots at the end.
    let pad = cap - used;
    store.particles.resize(
        cap,
        super::store::Particle::new(glam::DVec3::ZERO, glam::DVec3::ZERO, 0.0),
    );
    if !store.spins.is_empty() {
        store.spins.resize(cap, glam::DVec3::ZERO);
    }
    if !store.last_contact.is_empty() {
        store.last_contact.resize(cap, f64::NEG_INFINITY);
    }
    store.events.resize(cap, Event::NEVER);
    store.ids.resize(cap, u32::MAX);
    centres.resize(cap, glam::DVec3::ZERO);
    kinds.resize(cap, FREE);
    debug_assert_eq!(kinds.len(), used + pad);
    // Cell rows of every held cell, in the whole's order.
    let ncell = {
        let d = cells.dims();
        (d[0] * d[1] * d[2]) as usize
    };
    let mut cell_owner = vec![u16::MAX; ncell];
    let mut cell_near = vec![0u64; ncell];
    for c in 0..ncell as u32 {
        let g = cells.global_cell(c);
        cell_owner[c as usize] = layout.owner[g as usize];
        cell_near[c as usize] = layout.near[g as usize];
        if !held(g) {
            continue;
        }
        for m in wg.members(g) {
            cells.insert(c, local[m.id as usize], m.centre);
        }
    }
    // Lists: an own particle's whole list; a ghost's partners among the own ones.
    let mut lists = NeighbourLists::new(cap);
    let mut row = Vec::new();
    for (k, &x) in slots.iter().enumerate() {
        row.clear();
        for &e in whole.nbhd.lists.of(x) {
            let (j, image) = shell_lists::unpack(e);
            let lj = local[j as usize];
            if k < own {
                assert_ne!(lj, NONE, "a listed partner is held by its sector");
                row.push(shell_lists::pack(lj, image as u8));
            } else if lj != NONE && (lj as usize) < own {
                row.push(shell_lists::pack(lj, image as u8));
            }
        }
        lists.set(k as u32, &row);
    }
    let nbhd = whole.nbhd.with_parts(cells, lists, centres);
    let mut sector = Sector::assemble(store, nbhd, whole.queue_params, whole.time);
    // The queue: own particles at their events, ties by stable id.
    let (sum, count) = (0..own)
        .map(|k| sector.store.events[k].time - whole.time)
        .filter(|d| d.is_finite())
        .fold((0.0, 0usize), |(s, c), d| (s + d, c + 1));
    let mean = if count == 0 { 1.0 } else { sum / count as f64 };
    sector.queue = Q::laid_out(cap, whole.queue_params, whole.time, mean);
    for k in 0..cap as u32 {
        let rank = match slots.get(k as usize) {
            Some(&x) => whole.queue.rank_of(x),
            None => k as u64,
        };
        sector.queue.set_rank(k, rank);
    }
    for k in 0..own as u32 {
        sector
            .queue
            .schedule(k, sector.store.events[k as usize].time);
    }
    sector.watch = whole.watch;
    sector.border = Some(Box::new(Border::new(
        s, layout, kinds, slot_of, cell_owner, cell_near, want,
    )));
    sector
}
