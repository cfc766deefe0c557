//! Per-particle neighbour lists over shells (Smallenburg, Eur. Phys. J. E 45, 22 (2022)).
//!
//! Each particle is confined to a *shell*: the axis-aligned box of half-width `h` around
//! its shell centre `X_i`, fixed at its last rebuild. Two particles can touch before either
//! leaves its shell only if their boxes come within one contact distance `d`; such pairs
//! are listed in both particles' lists. Leaving the shell is an event (the counterpart of
//! a cell crossing); it re-centres the shell and rebuilds the particle's entries from the
//! cell grid, which indexes shell centres. Between rebuilds, prediction scans only the list.
//!
//! An entry packs the partner index (low 27 bits) and the periodic image of the partner as
//! seen from the owner (a code 0..27 in the high 5 bits).

use super::slots::SlotTable;

pub const INDEX_BITS: u32 = 27;
pub const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;
/// Image code of "same image" (offsets 0,0,0).
pub const SAME_IMAGE: u8 = 13;

#[inline(always)]
pub fn pack(j: u32, image: u8) -> u32 {
    debug_assert!(j <= INDEX_MASK && image < 27);
    j | (image as u32) << INDEX_BITS
}

#[inline(always)]
pub fn unpack(e: u32) -> (u32, usize) {
    (e & INDEX_MASK, (e >> INDEX_BITS) as usize)
}

/// The image code seen from the other side: offsets negated.
#[inline(always)]
pub fn mirror(image: u8) -> u8 {
    26 - image
}

/// Relative margin on the contact distance when listing pairs. A shell exit is predicted
/// to within a few ulps, so a particle can sit outside its shell by ~1e-15 of the box
/// size; 1e-9 covers that with room to spare and lists at most a hair more pairs.
pub const SHELL_MARGIN: f64 = 1e-9;

/// Whether two shells (boxes of half-width `h` around centres `dx` apart) come within
/// distance `d` (plus the margin): `Σ max(|Δx_a| − 2h, 0)² ≤ (d(1 + margin))²`, exact for
/// axis-aligned boxes.
#[inline(always)]
pub fn shells_touch(dx: glam::DVec3, two_h: f64, d: f64) -> bool {
    shells_within(dx, two_h, shell_reach2(d))
}

/// The square of the distance within which shells touch, for contact distance `d`.
#[inline(always)]
pub fn shell_reach2(d: f64) -> f64 {
    let reach = d * (1.0 + SHELL_MARGIN);
    reach * reach
}

/// [`shells_touch`] with the squared reach given (`shell_reach2`), for loops that hoist it.
#[inline(always)]
pub fn shells_within(dx: glam::DVec3, two_h: f64, reach2: f64) -> bool {
    let g = (dx.abs() - glam::DVec3::splat(two_h)).max(glam::DVec3::ZERO);
    g.length_squared() <= reach2
}

/// Every particle's neighbour entries, one row each.
#[derive(Clone, Debug)]
pub struct NeighbourLists(SlotTable);

impl NeighbourLists {
    pub fn new(n: usize) -> Self {
        NeighbourLists(SlotTable::new(n, 32))
    }

    pub fn bytes(&self) -> usize {
        self.0.bytes()
    }

    /// Add `k` empty rows.
    pub fn add_rows(&mut self, k: usize) {
        self.0.add_rows(k);
    }

    /// The lists relabelled (`World::renumber`): particle `k`'s list is `order[k]`'s,
    /// each partner `j` named `new_of[j]` with its image, in the same order.
    pub fn renumbered(&self, order: &[u32], new_of: &[u32]) -> Self {
        NeighbourLists(self.0.permuted(order, |e| {
            e & !INDEX_MASK | new_of[(e & INDEX_MASK) as usize]
        }))
    }

    /// The table of rows itself (pinned while threads share it).
    pub(crate) fn table(&mut self) -> &mut SlotTable {
        &mut self.0
    }

    pub(crate) fn fullest(&self) -> u16 {
        self.0.fullest()
    }

    #[inline(always)]
    pub fn of(&self, i: u32) -> &[u32] {
        self.0.row(i)
    }

    /// Where `i`'s list starts, for a prefetch (`i` is not checked).
    #[inline(always)]
    pub fn start_of(&self, i: u32) -> *const u32 {
        self.0.row_start(i)
    }

    pub fn push(&mut self, i: u32, e: u32) {
        self.0.push(i, e);
    }

    /// Remove partner `j` from `i`'s list.
    pub fn remove(&mut self, i: u32, j: u32) {
        self.0
            .remove_where(i, |&e| e & INDEX_MASK == j, "neighbour lists are symmetric");
    }

    /// Replace the entry for partner `j` in `i`'s list.
    pub fn replace(&mut self, i: u32, j: u32, e: u32) {
        self.0.replace_where(
            i,
            |&x| x & INDEX_MASK == j,
            e,
            "neighbour lists are symmetric",
        );
    }

    /// Whether `i` lists `j`.
    pub fn contains(&self, i: u32, j: u32) -> bool {
        self.0.row(i).iter().any(|&e| e & INDEX_MASK == j)
    }

    /// Replace `i`'s whole list.
    pub fn set(&mut self, i: u32, entries: &[u32]) {
        self.0.set_row(i, entries);
    }
}

/// A rebuild's old partners, marked by particle so that each new entry finds its old one
/// in O(1): searching the old list per new entry cost O(k²) comparisons and, at its
/// random exit, about one branch mispredict per partner (cachegrind: ~45 per rebuild).
#[derive(Clone, Debug)]
pub struct PartnerMarks {
    stamp: u32,
    /// Per particle: the stamp of the rebuild that marked it, and its old entry.
    marks: Vec<[u32; 2]>,
}

impl PartnerMarks {
    pub fn new(n: usize) -> Self {
        PartnerMarks {
            stamp: 0,
            marks: vec![[0; 2]; n],
        }
    }

    pub fn bytes(&self) -> usize {
        self.marks.len() * 8
    }

    /// Room for particles `0..n`.
    pub fn grow(&mut self, n: usize) {
        if n > self.marks.len() {
            self.marks.resize(n, [0; 2]);
        }
    }

    /// Start a rebuild whose old list is `old`: every listed partner is marked.
    #[inline]
    pub fn mark(&mut self, old: &[u32]) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // After 2³² rebuilds: clear, so no stale mark can match again.
            self.marks.iter_mut().for_each(|m| m[0] = 0);
            self.stamp = 1;
        }
        for &o in old {
            self.marks[(o & INDEX_MASK) as usize] = [self.stamp, o];
        }
    }

    /// The old entry of partner `j` if it was marked by this rebuild; the mark is
    /// consumed, so what stays marked afterwards is the partners lost.
    #[inline]
    pub fn take(&mut self, j: u32) -> Option<u32> {
        let m = &mut self.marks[j as usize];
        (m[0] == self.stamp).then(|| {
            m[0] = 0;
            m[1]
        })
    }

    /// Whether partner `j` is still marked (listed before this rebuild, not since).
    #[inline]
    pub fn is_marked(&self, j: u32) -> bool {
        self.marks[j as usize][0] == self.stamp
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn packing_round_trips() {
        let e = pack(INDEX_MASK, 26);
        assert_eq!(unpack(e), (INDEX_MASK, 26));
        assert_eq!(mirror(SAME_IMAGE), SAME_IMAGE);
        assert_eq!(mirror(0), 26);
    }

    #[test]
    fn shell_contact_is_box_distance() {
        // Centres 1.3 apart on x, half-width 0.1 each: closest points 1.1 apart.
        assert!(!shells_touch(DVec3::new(1.3, 0.0, 0.0), 0.2, 1.0));
        assert!(shells_touch(DVec3::new(1.2, 0.0, 0.0), 0.2, 1.0));
        // Diagonal: gaps (0.6, 0.6, 0.6) → 1.039 > 1.
        assert!(!shells_touch(DVec3::splat(0.8), 0.2, 1.0));
    }

    #[test]
    fn marks_tell_kept_from_lost_partners() {
        let mut m = PartnerMarks::new(10);
        m.mark(&[pack(3, 13), pack(7, 4)]);
        assert_eq!(m.take(7), Some(pack(7, 4)));
        assert_eq!(m.take(7), None, "a mark is taken once");
        assert_eq!(m.take(5), None);
        assert!(m.is_marked(3) && !m.is_marked(7));
        // The next rebuild forgets the last one's marks.
        m.mark(&[pack(5, 13)]);
        assert!(!m.is_marked(3) && m.is_marked(5));
    }

    #[test]
    fn lists_grow_and_remove() {
        let mut l = NeighbourLists::new(3);
        for j in 0..40 {
            l.push(1, pack(j, 13));
        }
        l.remove(1, 5);
        assert_eq!(l.of(1).len(), 39);
        assert!(l.of(1).iter().all(|&e| unpack(e).0 != 5));
    }
}
