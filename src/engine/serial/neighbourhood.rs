//! The neighbourhood: the cell grid of shell centres, every particle's neighbour list,
//! the centres themselves and the image shifts. A shell rebuild is planned without
//! writing anything (`plan_rebuild`: the particle's new list and the partners gained,
//! lost or re-imaged, as [`ListChange`]s, the way rapier's broad phase hands pair events
//! to its narrow phase), and applied by the loop that owns the neighbourhood
//! (`apply_rebuild`), so no rebuild edits other particles' rows behind the loop's back.

use glam::DVec3;

use super::Geometry;
#[cfg(target_arch = "x86_64")]
use super::cell_lanes;
use super::cells::{CellGrid, Member};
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

/// The particle a rebuild scans for: `i`, its new shell centre `pos` in cell `c`, and
/// the cell `was` it leaves (`c` itself if it stays).
#[derive(Clone, Copy)]
struct Mover {
    i: u32,
    c: u32,
    was: u32,
    pos: DVec3,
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

    /// Whether a shell centred in cell `c` may list partners in another periodic image.
    /// Where not, its lists' images are all the same one, and the scans that read or
    /// write them take the path without shifts: adding the zero shift changes at most
    /// the sign of a zero, which no list or contact time can show. In the rebuild `|Δ|`
    /// hides it. In a prediction only `b = Δr·Δv` can turn −0 for +0 (squares lose the
    /// sign): the sieve reads `b`'s sign bit and may then pass a partner the other path
    /// fails, but the contact time's `b ≥ 0` gives no contact for either zero, so the
    /// horizon, the partners and the times are the same bits.
    #[inline(always)]
    pub fn across_seams(&self, c: u32) -> bool {
        self.periodic && !self.cells.seamless(c)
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
        let mover = Mover {
            i,
            c: to,
            was,
            pos: centre,
        };
        s.len = self.touching_shells(mover, &mut s.found);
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

    /// The list entries of every particle other than `m.i` whose shell touches a shell
    /// centred at `m.pos` in cell `m.c`, written to `found[..k]`; returns `k`. The rows are
    /// read as if `i` had moved from `m.was` to `m.c` (see [`Neighbourhood::plan_rebuild`]).
    /// Where the processor has AVX (`lanes::enabled`), the rows other than `was`'s are
    /// tested four members at a time (`cell_lanes`), with the same entries in the same
    /// order. A seamless cell's scan adds no image shifts (`across_seams`).
    #[inline(always)]
    fn touching_shells(&self, m: Mover, found: &mut Vec<u32>) -> usize {
        let periodic = self.across_seams(m.c);
        #[cfg(target_arch = "x86_64")]
        if lanes::enabled() {
            // SAFETY: the processor has AVX.
            return unsafe {
                if periodic {
                    self.touching_shells_avx::<true>(m, found)
                } else {
                    self.touching_shells_avx::<false>(m, found)
                }
            };
        }
        if periodic {
            self.touching_shells_in::<true, false>(m, found)
        } else {
            self.touching_shells_in::<false, false>(m, found)
        }
    }

    /// [`Self::touching_shells`] compiled for AVX, with the lanes.
    ///
    /// # Safety
    /// The processor must have AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn touching_shells_avx<const PERIODIC: bool>(
        &self,
        m: Mover,
        found: &mut Vec<u32>,
    ) -> usize {
        self.touching_shells_in::<PERIODIC, true>(m, found)
    }

    /// The scan of [`Self::touching_shells`]; `LANES`: the rows other than `was`'s go
    /// through `cell_lanes` (the caller has checked AVX).
    ///
    /// Branch-free compaction: every candidate is written, and the count advances only
    /// for touching shells (about one in four, at random: a branch there mispredicted
    /// often). The buffer keeps its length as capacity, room for the 27 cells' most
    /// members, so no member checks it; entries past `k` are junk. `i` itself is left out
    /// by slicing `was`'s row around it, the one row that holds it, rather than by a test
    /// of every member: 35 → 26 instructions a member (callgrind, the pan).
    /// `PERIODIC = false` skips the image shifts (all zero).
    #[inline(always)]
    fn touching_shells_in<const PERIODIC: bool, const LANES: bool>(
        &self,
        m: Mover,
        found: &mut Vec<u32>,
    ) -> usize {
        let Mover { i, c, was, pos } = m;
        let reach2 = shell_lists::shell_reach2(self.contact);
        let two_h = 2.0 * self.half_width;
        let room = self.cells.neighbourhood_capacity();
        if found.len() < room {
            found.resize(room, 0);
        }
        // The lanes read rows in whole groups of four within their rooms.
        assert!(!LANES || self.cells.row_room().is_multiple_of(4));
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `LANES` only where the processor has AVX (the caller's).
        let reach = LANES.then(|| unsafe { cell_lanes::Reach::new(pos, two_h, reach2) });
        let mut k = 0;
        // A run of members; for a whole row, its room too (for the lanes).
        let mut visit = |run: &[Member], room: Option<&[Member]>, shift: DVec3, code: u8| {
            #[cfg(target_arch = "x86_64")]
            if let (Some(r), Some(room)) = (&reach, room) {
                // SAFETY: AVX as `reach`; `room` is the row's, a multiple of four (checked
                // above) holding its `run.len()` members; `found` holds the 27 rows' rooms
                // and the scan writes at most a row's room rounded to four a row, so `k`
                // plus this row's fours stays within it.
                k = unsafe {
                    cell_lanes::touching_row::<PERIODIC>(r, room, run.len(), shift, code, found, k)
                };
                return;
            }
            let _ = room;
            k = touching_in::<PERIODIC>(run, shift, code, pos, two_h, reach2, found, k);
        };
        self.cells
            .for_each_neighbour_room_of(c, |cell, row, room, shift, code| {
                let slot = if cell == was {
                    row.iter().position(|m| m.id == i)
                } else {
                    None
                };
                let Some(slot) = slot else {
                    return visit(row, Some(room), shift, code);
                };
                let mut visit = |run: &[Member]| visit(run, None, shift, code);
                visit(&row[..slot]);
                if was == c {
                    // `i` stays in its cell: its row without it.
                    visit(&row[slot + 1..]);
                } else {
                    // `i` leaves: the row after a swap-remove, its last member in `i`'s
                    // slot; `i`'s append to its new cell is not listed anyway.
                    let last = row.len() - 1;
                    if slot < last {
                        visit(&row[last..]);
                        visit(&row[slot + 1..last]);
                    }
                }
            });
        k
    }
}

/// One run of cell members into `found` from `k` (room for all of them there): each
/// written, the count advanced for those whose shells touch; returns the new count. Its
/// own function, with the count and the constants as locals, so that the loop keeps them
/// in registers (as a closure's captures they were reloaded for every member).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn touching_in<const PERIODIC: bool>(
    run: &[Member],
    shift: DVec3,
    code: u8,
    pos: DVec3,
    two_h: f64,
    reach2: f64,
    found: &mut [u32],
    mut k: usize,
) -> usize {
    // Checked once per run instead of at every write: the count advances at most once a
    // member, so every write below lands before `k + run.len()`.
    assert!(
        k + run.len() <= found.len(),
        "room for the 27 cells' members"
    );
    for m in run {
        let (dx, code) = if PERIODIC {
            (m.centre + shift - pos, code)
        } else {
            (m.centre - pos, shell_lists::SAME_IMAGE)
        };
        // SAFETY: `k` is below the checked end (above).
        unsafe { *found.get_unchecked_mut(k) = shell_lists::pack(m.id, code) };
        k += shell_lists::shells_within(dx, two_h, reach2) as usize;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Every entry whose shell touches `i`'s, found by trying the images of every other
    /// particle (at most one image of a partner can touch: a period holds three cells).
    fn touching_by_brute_force(nb: &Neighbourhood, g: &Geometry, i: u32) -> Vec<u32> {
        let n = nb.centres.len() as u32;
        let xi = nb.centre(i);
        let mut out = vec![];
        for j in (0..n).filter(|&j| j != i) {
            for code in 0..27u8 {
                let o = [code % 3, (code / 3) % 3, code / 9].map(|k| k as f64 - 1.0);
                if (0..3).any(|a| o[a] != 0.0 && !g.periodic[a]) {
                    continue;
                }
                let shift = DVec3::from(o) * g.extent;
                let dx = nb.centre(j) + shift - xi;
                if shell_lists::shells_touch(dx, 2.0 * nb.half_width, nb.contact) {
                    out.push(shell_lists::pack(j, code));
                }
            }
        }
        out.sort_unstable();
        out
    }

    #[cfg(target_arch = "x86_64")]
    fn member() -> impl Strategy<Value = (DVec3, u32)> {
        let c = -2.0..2.0f64;
        ((c.clone(), c.clone(), c), 0..shell_lists::INDEX_MASK)
            .prop_map(|((x, y, z), id)| (DVec3::new(x, y, z), id))
    }

    #[cfg(target_arch = "x86_64")]
    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// The lanes list a row's touching members as the scalar loop does, entry for
        /// entry: random members, members exactly at the reach along an axis and in a
        /// corner (touching, to the last bit of the test), stale members past the row's
        /// end, rows of every length up to two groups, in an image and in none.
        #[test]
        fn the_lane_row_test_is_the_scalar_loop(
            members in proptest::collection::vec(member(), 8),
            len in 0..=8usize,
            at_reach in proptest::collection::vec(0..4u8, 8),
            pos in (-0.5..0.5f64, -0.5..0.5f64, -0.5..0.5f64),
            shift in 0..27u8,
            k in 0..4usize,
        ) {
            if !lanes::enabled() {
                return Ok(());
            }
            let (contact, two_h) = (1.0, 0.4);
            let reach2 = shell_lists::shell_reach2(contact);
            let pos = DVec3::new(pos.0, pos.1, pos.2);
            let image = DVec3::new(
                (shift % 3) as f64 - 1.0,
                ((shift / 3) % 3) as f64 - 1.0,
                (shift / 9) as f64 - 1.0,
            ) * 4.0;
            let room: Vec<Member> = members
                .iter()
                .zip(&at_reach)
                .map(|(&(centre, id), &how)| {
                    // A gap of exactly the reach: along x, or split over a corner.
                    let reach = contact * (1.0 + shell_lists::SHELL_MARGIN) + two_h;
                    let off = match how {
                        0 => DVec3::new(reach, 0.0, 0.0),
                        1 => DVec3::splat(two_h + (reach - two_h) / 3f64.sqrt()),
                        _ => centre,
                    };
                    let centre = if how < 2 { pos + off - image } else { centre };
                    Member::new(centre, id)
                })
                .collect();
            for periodic in [false, true] {
                let mut want = vec![0u32; 16];
                let mut got = vec![0u32; 16];
                let n = if periodic {
                    touching_in::<true>(&room[..len], image, shift, pos, two_h, reach2, &mut want, k)
                } else {
                    touching_in::<false>(&room[..len], image, shift, pos, two_h, reach2, &mut want, k)
                };
                let m = unsafe {
                    let r = cell_lanes::Reach::new(pos, two_h, reach2);
                    if periodic {
                        cell_lanes::touching_row::<true>(&r, &room, len, image, shift, &mut got, k)
                    } else {
                        cell_lanes::touching_row::<false>(&r, &room, len, image, shift, &mut got, k)
                    }
                };
                prop_assert_eq!(m, n);
                prop_assert_eq!(&got[k..m], &want[k..n]);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]

        /// Shell exits, each a move by at most the shell's half-width per axis, rebuilt
        /// one at a time: the mover's list is the touching shells found by brute force,
        /// each partner lists the mover back with the mirrored image, and no one else
        /// lists it. Seen failing with `i`'s own slot visited in a row it stays in (a
        /// list naming itself) and with the swap-removed member left out.
        #[test]
        fn rebuilds_list_exactly_the_touching_shells(
            seed in any::<u64>(),
            periodic_z in any::<bool>(),
        ) {
            use rand_core::{Rng, SeedableRng};
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            let g = Geometry {
                origin: DVec3::new(-1.0, 0.5, -2.0),
                extent: DVec3::new(5.0, 4.7, 4.4),
                periodic: [true, true, periodic_z],
            };
            let (contact, shell) = (1.0, 0.2);
            let n = 60;
            let grid = Neighbourhood::grid(g, contact, shell).unwrap();
            let centres: Vec<DVec3> = (0..n)
                .map(|_| g.origin + DVec3::new(unit(), unit(), unit()) * g.extent)
                .collect();
            let mut cell: Vec<u32> = centres.iter().map(|&x| grid.cell_of(x)).collect();
            let mut nb = Neighbourhood::build(g, contact, shell, centres, &cell).unwrap();
            let mut scratch = RebuildScratch::new(n);
            let h = nb.half_width;
            for _ in 0..300 {
                let i = (unit() * n as f64) as u32 % n as u32;
                let step = DVec3::new(unit(), unit(), unit()) * (2.0 * h) - DVec3::splat(h);
                let mut to = nb.centre(i) + step;
                if !periodic_z {
                    to.z = to.z.clamp(g.origin.z, g.origin.z + g.extent.z);
                }
                let r = nb.plan_rebuild(i, to, cell[i as usize], false, &mut scratch);
                nb.apply_rebuild(i, r, &scratch);
                cell[i as usize] = r.to;
                let mut listed = nb.list(i).to_vec();
                listed.sort_unstable();
                prop_assert_eq!(&listed, &touching_by_brute_force(&nb, &g, i));
                for j in (0..n as u32).filter(|&j| j != i) {
                    let back: Vec<u32> = nb
                        .list(j)
                        .iter()
                        .copied()
                        .filter(|&e| shell_lists::unpack(e).0 == i)
                        .collect();
                    let mine = listed.iter().find(|&&e| shell_lists::unpack(e).0 == j);
                    let want: Vec<u32> = mine
                        .map(|&e| {
                            let image = shell_lists::unpack(e).1 as u8;
                            shell_lists::pack(i, shell_lists::mirror(image))
                        })
                        .into_iter()
                        .collect();
                    prop_assert_eq!(back, want, "partner {} of {}", j, i);
                }
                // A shell in a seamless cell lists every partner in the same image, so
                // its scans may skip the shifts (`across_seams`).
                for j in 0..n as u32 {
                    if !nb.across_seams(cell[j as usize]) {
                        let images: Vec<usize> =
                            nb.list(j).iter().map(|&e| shell_lists::unpack(e).1).collect();
                        prop_assert!(
                            images.iter().all(|&m| m == shell_lists::SAME_IMAGE as usize),
                            "{} in cell {} lists images {:?}", j, cell[j as usize], images
                        );
                    }
                }
            }
        }
    }
}
