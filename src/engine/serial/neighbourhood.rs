//! The neighbourhood: the cell grid of shell centres, every particle's neighbour list,
//! the centres themselves and the image shifts. A shell rebuild is planned without
//! writing anything (`plan_rebuild`: the particle's new list and the partners gained,
//! lost or re-imaged, as [`ListChange`]s, the way rapier's broad phase hands pair events
//! to its narrow phase), and applied by the loop that owns the neighbourhood
//! (`apply_rebuild`), so no rebuild edits other particles' rows behind the loop's back.

use glam::DVec3;

use super::Geometry;
use super::cells::CellGrid;
use super::error::EngineError;
use super::lanes::{self, ImageShift};
use super::shell_lists::{self, NeighbourLists, PartnerMarks};

/// What a rebuild of particle `i` does to a partner's list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ListChange {
    /// `partner` now lists `i` with this entry (their shells came to touch).
    Gained { partner: u32, entry: u32 },
    /// `partner` lists `i` under another periodic image: this entry replaces the old one.
    Reimaged { partner: u32, entry: u32 },
    /// `partner` no longer lists `i` (their shells no longer touch).
    Lost { partner: u32 },
}

impl ListChange {
    /// The partner whose list the change edits.
    pub fn partner(&self) -> u32 {
        match *self {
            ListChange::Gained { partner, .. }
            | ListChange::Reimaged { partner, .. }
            | ListChange::Lost { partner } => partner,
        }
    }
}

/// The workspace of rebuild plans (one per thread that plans them).
#[derive(Clone, Debug)]
pub struct RebuildScratch {
    marks: PartnerMarks,
    /// The new list in `found[..len]` (entries past it are junk).
    found: Vec<u32>,
    len: usize,
    old: Vec<u32>,
    changes: Vec<ListChange>,
}

impl RebuildScratch {
    pub fn new(n: usize) -> Self {
        RebuildScratch {
            marks: PartnerMarks::new(n),
            found: Vec::new(),
            len: 0,
            old: Vec::new(),
            changes: Vec::new(),
        }
    }

    pub fn bytes(&self) -> usize {
        self.marks.bytes() + 4 * (self.found.capacity() + self.old.capacity())
    }

    /// Room for particles `0..n`.
    pub fn grow(&mut self, n: usize) {
        self.marks.grow(n);
    }

    /// The planned list.
    pub fn list(&self) -> &[u32] {
        &self.found[..self.len]
    }

    /// The planned edits of partners' lists, in the order they apply.
    pub fn changes(&self) -> &[ListChange] {
        &self.changes
    }
}

/// A planned rebuild: where the particle's shell goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rebuild {
    /// The wrapped position: the new shell centre.
    pub centre: DVec3,
    pub from: u32,
    pub to: u32,
}

#[derive(Clone, Debug)]
pub struct Neighbourhood {
    pub(crate) cells: CellGrid,
    pub(crate) lists: NeighbourLists,
    /// Shell centres (the positions of the last rebuild). The grid keeps a copy in its
    /// cell rows for neighbour searches; `apply_rebuild` updates both.
    pub(crate) centres: Vec<DVec3>,
    pub(crate) half_width: f64,
    /// Image shifts by code, padded to 32 codes so that any 5-bit code indexes without
    /// a bounds check in the list scan, each shift padded to 32 bytes for the lanes.
    pub(crate) shifts: [ImageShift; 32],
    /// Whether any axis is periodic (else every image shift is zero).
    pub(crate) periodic: bool,
    /// The largest contact distance (shells touch within it).
    contact: f64,
}

impl Neighbourhood {
    /// The grid over `geometry` for shells of half-width `shell · contact`, with the
    /// centres `centres` (internal order, wrapped) inserted in that order, and every list.
    pub fn build(
        geometry: Geometry,
        contact: f64,
        shell: f64,
        centres: Vec<DVec3>,
        cell_of: &[u32],
    ) -> Result<Neighbourhood, EngineError> {
        let half_width = shell * contact;
        let cells = CellGrid::new(
            geometry.origin,
            geometry.extent,
            contact + 2.0 * half_width,
            geometry.periodic,
        )
        .map_err(EngineError::Grid)?;
        Ok(Self::with_cells(
            cells, contact, half_width, centres, cell_of,
        ))
    }

    /// The cell grid a geometry and shell give (to sort particles by cell before
    /// [`Neighbourhood::build`]).
    pub fn grid(geometry: Geometry, contact: f64, shell: f64) -> Result<CellGrid, EngineError> {
        let half_width = shell * contact;
        CellGrid::new(
            geometry.origin,
            geometry.extent,
            contact + 2.0 * half_width,
            geometry.periodic,
        )
        .map_err(EngineError::Grid)
    }

    fn with_cells(
        mut cells: CellGrid,
        contact: f64,
        half_width: f64,
        centres: Vec<DVec3>,
        cell_of: &[u32],
    ) -> Neighbourhood {
        let n = centres.len();
        for (i, &pos) in centres.iter().enumerate() {
            cells.insert(cell_of[i], i as u32, pos);
        }
        let mut lists = NeighbourLists::new(n);
        for i in 0..n as u32 {
            let xi = centres[i as usize];
            cells.for_each_neighbour(cell_of[i as usize], |m, shift, code| {
                if m.id != i
                    && shell_lists::shells_touch(m.centre + shift - xi, 2.0 * half_width, contact)
                {
                    lists.push(i, shell_lists::pack(m.id, code));
                }
            });
        }
        let image_shifts = cells.image_shifts();
        let shifts: [DVec3; 32] =
            std::array::from_fn(|k| image_shifts.get(k).copied().unwrap_or_default());
        Neighbourhood {
            cells,
            lists,
            centres,
            half_width,
            shifts: lanes::image_shifts(&shifts),
            periodic: shifts.iter().any(|s| *s != DVec3::ZERO),
            contact,
        }
    }

    pub fn cells(&self) -> &CellGrid {
        &self.cells
    }

    #[inline(always)]
    pub fn list(&self, i: u32) -> &[u32] {
        self.lists.of(i)
    }

    #[inline(always)]
    pub fn centre(&self, i: u32) -> DVec3 {
        self.centres[i as usize]
    }

    pub fn bytes(&self) -> usize {
        self.cells.bytes() + self.lists.bytes() + self.centres.capacity() * 24
    }

    /// Relabel the particles (`World::renumber`): centres and lists in the new order, the
    /// cell rows' members renamed where they stand, every order kept.
    pub(crate) fn renumber(&mut self, order: &[u32], new_of: &[u32]) {
        self.centres = order.iter().map(|&o| self.centres[o as usize]).collect();
        self.lists = self.lists.renumbered(order, new_of);
        self.cells
            .table()
            .map_entries(|m| m.id = new_of[m.id as usize]);
    }

    /// Keep the rows where they are while threads share them (see `slots.rs`).
    pub(crate) fn pin(&mut self) {
        self.lists.table().pin();
        self.cells.table().pin();
    }

    /// Pin a neighbourhood whose tables share another's buffers: it must never move them.
    pub(crate) fn pin_copy(&mut self) {
        self.lists.table().pin_copy();
        self.cells.table().pin_copy();
    }

    /// Where the lists' and the cell rows' tables lie (see `SlotTable::place`).
    pub(crate) fn place(&mut self) -> [(usize, usize); 2] {
        [self.lists.table().place(), self.cells.table().place()]
    }

    /// The longest list and cell row this neighbourhood (or a copy of it) has seen.
    pub(crate) fn fullest(&self) -> [u16; 2] {
        [self.lists.fullest(), self.cells.fullest()]
    }

    /// Let the rows move again, knowing the longest rows the copies saw while pinned.
    pub(crate) fn unpin(&mut self, fullest: [u16; 2]) {
        self.lists.table().unpin(fullest[0]);
        self.cells.table().unpin(fullest[1]);
    }

    /// Plan the rebuild of `i`'s shell at its position `pos` (not yet wrapped), its cell
    /// now `was`: the new centre and cell, `i`'s new list (`s.list()`) and the edits of its
    /// partners' lists (`s.changes()`). Reads only.
    ///
    /// The scan sees the cell rows as [`Neighbourhood::apply_rebuild`] will leave them
    /// before it writes the list: a move out of a cell is a swap-remove there (the row's
    /// last member takes `i`'s slot) and an append to the new cell. So the list's order,
    /// which decides ties between partners, is the order of a scan after the move.
    pub fn plan_rebuild(
        &self,
        i: u32,
        pos: DVec3,
        was: u32,
        prefetch: bool,
        s: &mut RebuildScratch,
    ) -> Rebuild {
        let centre = self.cells.wrap(pos);
        let to = self.cells.cell_of(centre);
        // The cells hold their members' centres: the scan reads contiguous rows.
        if prefetch {
            self.cells.prefetch_neighbourhood(to);
        }
        s.old.clear();
        s.old.extend_from_slice(self.lists.of(i));
        s.len = if self.periodic {
            self.touching_shells::<true>(i, to, was, centre, &mut s.found)
        } else {
            self.touching_shells::<false>(i, to, was, centre, &mut s.found)
        };
        // Each new entry finds its old one by mark: unchanged partners need no edit of
        // their own lists (the costly part: each is a cache miss).
        s.marks.mark(&s.old);
        s.changes.clear();
        for &e in &s.found[..s.len] {
            let (j, image) = shell_lists::unpack(e);
            let entry = shell_lists::pack(i, shell_lists::mirror(image as u8));
            match s.marks.take(j) {
                Some(o) if o == e => {}
                Some(_) => s.changes.push(ListChange::Reimaged { partner: j, entry }),
                None => s.changes.push(ListChange::Gained { partner: j, entry }),
            }
        }
        // Partners whose shells no longer touch ours.
        for &o in &s.old {
            let j = shell_lists::unpack(o).0;
            if s.marks.is_marked(j) {
                s.changes.push(ListChange::Lost { partner: j });
            }
        }
        Rebuild {
            centre,
            from: was,
            to,
        }
    }

    /// Apply a planned rebuild of `i`: move its centre (and cell), write its list, edit
    /// its partners' lists. A row or list that lacks what the plan removes is a broken
    /// table and panics.
    pub fn apply_rebuild(&mut self, i: u32, r: Rebuild, s: &RebuildScratch) {
        self.centres[i as usize] = r.centre;
        if r.to != r.from {
            self.cells.remove(r.from, i);
            self.cells.insert(r.to, i, r.centre);
        } else {
            self.cells.recentre(r.to, i, r.centre);
        }
        for &c in &s.changes {
            match c {
                ListChange::Gained { partner, entry } => self.lists.push(partner, entry),
                ListChange::Reimaged { partner, entry } => self.lists.replace(partner, i, entry),
                ListChange::Lost { partner } => self.lists.remove(partner, i),
            }
        }
        self.lists.set(i, s.list());
    }

    /// The list entries of every particle other than `i` whose shell touches a shell
    /// centred at `pos` in cell `c`, written to `found[..k]`; returns `k`. The rows are
    /// read as if `i` had moved from `was` to `c` (see [`Neighbourhood::plan_rebuild`]).
    ///
    /// Branch-free compaction: every candidate is written, and the count advances only
    /// for touching shells (about one in four, at random: a branch there mispredicted
    /// often). The buffer keeps its length as capacity; entries past `k` are junk.
    /// `PERIODIC = false` skips the image shifts (all zero).
    #[inline(always)]
    fn touching_shells<const PERIODIC: bool>(
        &self,
        i: u32,
        c: u32,
        was: u32,
        pos: DVec3,
        found: &mut Vec<u32>,
    ) -> usize {
        let d = self.contact;
        let two_h = 2.0 * self.half_width;
        let mut k = 0;
        let mut visit = |m: &super::cells::Member, shift: DVec3, code: u8| {
            if k == found.len() {
                found.push(0);
            }
            let (dx, code) = if PERIODIC {
                (m.centre + shift - pos, code)
            } else {
                (m.centre - pos, shell_lists::SAME_IMAGE)
            };
            found[k] = shell_lists::pack(m.id, code);
            let touch = shell_lists::shells_touch(dx, two_h, d);
            k += ((m.id != i) & touch) as usize;
        };
        if was == c {
            self.cells.for_each_neighbour(c, visit);
        } else {
            // The old cell's row after a swap-remove of `i`; `i`'s append to its new
            // cell is not listed anyway.
            self.cells
                .for_each_neighbour_row_of(c, |cell, row, shift, code| {
                    if cell != was {
                        for m in row {
                            visit(m, shift, code);
                        }
                        return;
                    }
                    let Some(slot) = row.iter().position(|m| m.id == i) else {
                        for m in row {
                            visit(m, shift, code);
                        }
                        return;
                    };
                    let last = row.len() - 1;
                    for (k, m) in row[..last].iter().enumerate() {
                        visit(if k == slot { &row[last] } else { m }, shift, code);
                    }
                });
        }
        k
    }
}
