//! Short lists in one flat table: row `r` holds up to `cap` entries at
//! `[r·cap, r·cap + len[r])`. Cell members and neighbour lists are both this shape; rows
//! are contiguous so a scan touches one or two cache lines, and the capacity doubles for
//! all rows on the rare overflow. While threads write rows of one table (callers that
//! run parts of the loop on threads) it is *pinned*: it must not move, so a row that would overflow
//! stops the run rather than reallocate under another thread; pinning first doubles the
//! capacity while the fullest row ever seen holds more than half of it.

#[derive(Clone, Debug)]
pub struct SlotTable<T = u32> {
    cap: usize,
    entries: Vec<T>,
    len: Vec<u16>,
    /// The longest any row has been (never lowered): what pinning keeps room for.
    fullest: u16,
    pinned: bool,
}

impl<T: Copy + Default> SlotTable<T> {
    pub fn new(rows: usize, cap: usize) -> Self {
        SlotTable {
            cap,
            entries: vec![T::default(); rows * cap],
            len: vec![0; rows],
            fullest: 0,
            pinned: false,
        }
    }

    pub fn rows(&self) -> usize {
        self.len.len()
    }

    /// The most entries a row holds before the table grows.
    #[inline(always)]
    pub fn row_capacity(&self) -> usize {
        self.cap
    }

    pub fn bytes(&self) -> usize {
        self.entries.len() * std::mem::size_of::<T>() + self.len.len() * 2
    }

    #[inline(always)]
    pub fn row(&self, r: u32) -> &[T] {
        let base = r as usize * self.cap;
        &self.entries[base..base + self.len[r as usize] as usize]
    }

    /// Row `r`'s whole room, `cap` entries of which the first `len` are its own (the rest
    /// stale or default), and `len`, without the bounds checks of [`Self::row`] (the cell
    /// scan's 27 rows, which the rebuild's lanes read in whole groups past the end).
    ///
    /// # Safety
    /// `r` must be a row of the table (`r < self.rows()`).
    #[inline(always)]
    pub unsafe fn room_unchecked(&self, r: u32) -> (&[T], usize) {
        debug_assert!((r as usize) < self.len.len());
        // SAFETY: row `r` exists (the caller's), and its `cap` entries from `r·cap` lie
        // inside `entries`, whose length is `rows · cap`.
        unsafe {
            let len = *self.len.get_unchecked(r as usize) as usize;
            let room = std::slice::from_raw_parts(
                self.entries.as_ptr().add(r as usize * self.cap),
                self.cap,
            );
            (room, len)
        }
    }

    /// Where row `r` starts, for a prefetch (not to be read: the row may be empty, and
    /// `r` is not checked).
    #[inline(always)]
    pub fn row_start(&self, r: u32) -> *const T {
        self.entries.as_ptr().wrapping_add(r as usize * self.cap)
    }

    /// Where row `r`'s length is kept, for a prefetch (`r` is not checked).
    #[inline(always)]
    pub fn len_at(&self, r: u32) -> *const u16 {
        self.len.as_ptr().wrapping_add(r as usize)
    }

    pub fn push(&mut self, r: u32, e: T) {
        if self.len[r as usize] as usize == self.cap {
            self.grow();
        }
        let k = self.len[r as usize] as usize;
        self.entries[r as usize * self.cap + k] = e;
        self.len[r as usize] += 1;
        self.fullest = self.fullest.max(k as u16 + 1);
    }

    /// Where the rows lie (their buffer and capacity): it changes exactly when they move.
    pub fn place(&self) -> (usize, usize) {
        (self.entries.as_ptr() as usize, self.cap)
    }

    /// The longest any row has been.
    pub fn fullest(&self) -> u16 {
        self.fullest
    }

    /// Keep the table where it is until `unpin`, with room for twice the fullest row.
    pub fn pin(&mut self) {
        while 2 * self.fullest as usize > self.cap {
            self.grow();
        }
        self.pinned = true;
    }

    /// Pin a table that shares another's buffer (it must never move; the other keeps
    /// the room).
    pub fn pin_copy(&mut self) {
        self.pinned = true;
    }

    /// Let the table move again; `fullest`: the longest row that copies of it saw while
    /// pinned.
    pub fn unpin(&mut self, fullest: u16) {
        self.pinned = false;
        self.fullest = self.fullest.max(fullest);
    }

    /// Add `k` empty rows at the end.
    pub fn add_rows(&mut self, k: usize) {
        self.entries
            .resize((self.len.len() + k) * self.cap, T::default());
        self.len.resize(self.len.len() + k, 0);
    }

    /// Index in row `r` of the first entry matching `pred`; panics if none: callers keep
    /// their tables consistent, and an inconsistency must not pass silently.
    fn find(&self, r: u32, pred: impl Fn(&T) -> bool, what: &str) -> usize {
        self.row(r)
            .iter()
            .position(pred)
            .unwrap_or_else(|| panic!("{what}"))
    }

    /// Remove the first entry of row `r` matching `pred` (order is not kept).
    pub fn remove_where(&mut self, r: u32, pred: impl Fn(&T) -> bool, what: &str) {
        let k = self.find(r, pred, what);
        let base = r as usize * self.cap;
        let n = self.len[r as usize] as usize;
        self.entries[base + k] = self.entries[base + n - 1];
        self.len[r as usize] -= 1;
    }

    /// Overwrite the first entry of row `r` matching `pred`.
    pub fn replace_where(&mut self, r: u32, pred: impl Fn(&T) -> bool, e: T, what: &str) {
        let k = self.find(r, pred, what);
        self.entries[r as usize * self.cap + k] = e;
    }

    /// The table with its rows in a new order (row `k` is row `order[k]`), each entry
    /// mapped by `map`, the rows' own orders kept.
    pub fn permuted(&self, order: &[u32], map: impl Fn(T) -> T) -> Self {
        let mut out = SlotTable::new(order.len(), self.cap);
        for (k, &r) in order.iter().enumerate() {
            let row = self.row(r);
            let base = k * self.cap;
            for (slot, &e) in out.entries[base..base + row.len()].iter_mut().zip(row) {
                *slot = map(e);
            }
            out.len[k] = row.len() as u16;
        }
        out.fullest = self.fullest;
        out
    }

    /// Map every entry in place, rows and orders kept.
    pub fn map_entries(&mut self, f: impl Fn(&mut T)) {
        for (r, &len) in self.len.iter().enumerate() {
            let base = r * self.cap;
            self.entries[base..base + len as usize]
                .iter_mut()
                .for_each(&f);
        }
    }

    /// Overwrite row `r` with `entries`.
    pub fn set_row(&mut self, r: u32, entries: &[T]) {
        while entries.len() > self.cap {
            self.grow();
        }
        let base = r as usize * self.cap;
        self.entries[base..base + entries.len()].copy_from_slice(entries);
        self.len[r as usize] = entries.len() as u16;
        self.fullest = self.fullest.max(entries.len() as u16);
    }

    #[cold]
    fn grow(&mut self) {
        // Another thread reads and writes other rows of this very table (a row more than
        // doubled within one parallel phase: never seen; the room is twice the fullest).
        assert!(
            !self.pinned,
            "a row outgrew its pinned table ({} entries) while threads shared it",
            self.cap
        );
        let cap = self.cap * 2;
        let mut entries = vec![T::default(); self.len.len() * cap];
        for (r, &n) in self.len.iter().enumerate() {
            let n = n as usize;
            entries[r * cap..r * cap + n]
                .copy_from_slice(&self.entries[r * self.cap..r * self.cap + n]);
        }
        self.entries = entries;
        self.cap = cap;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_grow_remove_and_replace() {
        let mut t = SlotTable::<u32>::new(3, 4);
        for e in 0..40 {
            t.push(1, e);
        }
        t.remove_where(1, |&e| e == 7, "missing");
        t.replace_where(1, |&e| e == 8, 99, "missing");
        assert_eq!(t.row(1).len(), 39);
        assert!(!t.row(1).contains(&7) && t.row(1).contains(&99));
        assert!(t.row(0).is_empty() && t.row(2).is_empty());
        let long: Vec<u32> = (100..200).collect();
        t.set_row(2, &long);
        assert_eq!(t.row(2), &long[..]);
        assert_eq!(t.row(1).len(), 39, "growing keeps the other rows");
    }
}
