//! Bucketed calendar queue with one live entry per particle (Marín, Risso & Cordero 1993;
//! Paul, J. Comput. Phys. 221, 615 (2007)).
//!
//! Time is cut into `n_buckets` buckets of width `width`, together a *year*. Future buckets
//! are unsorted intrusive doubly linked lists (O(1) insert and remove); the current bucket
//! is an indexed binary heap (sorted on entry); events past the year wait unsorted in an
//! overflow list that is redistributed when the year turns. Because the nodes are indexed
//! by particle, rescheduling a particle removes its old entry in O(1): there are no stale
//! entries to skip, and stale *partners* are caught by counters in the event loop.
//!
//! At each year boundary the width is re-tuned from the event rate of the year just
//! finished (`events_per_bucket` per bucket); nothing is in the buckets then, so re-tuning
//! is free.
//!
//! What the event loop calls per event (peek, pop, schedule and the heap's moves) is
//! `#[inline(always)]`: LLVM kept them as calls. Inlined, as a profile-guided build also
//! inlines them, they and the pan's wall prediction and `World::predict` cost the pan
//! 5.4% fewer instructions per event (`perf/README.md`).

use super::is_large;

const NIL: u32 = u32::MAX;
/// Location codes for `loc[id]` besides a bucket index.
const IN_HEAP: u32 = u32::MAX - 1;
const IN_OVERFLOW: u32 = u32::MAX - 2;
const ABSENT: u32 = u32::MAX - 3;

/// Where inserts went; used to show the bucketed path carries the load.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CalendarStats {
    pub to_heap: u64,
    pub to_bucket: u64,
    pub to_overflow: u64,
    pub max_heap_len: usize,
    pub years: u64,
    pub retunes: u64,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    key: f64,
    next: u32,
    prev: u32,
    loc: u32,
    heap_pos: u32,
    /// What breaks ties between equal times (`set_rank`, `schedule_ranked`; the id itself
    /// until set): the engine's event generation and stable id, never where a particle
    /// is stored.
    rank: u64,
}

/// A heap entry: the time, the id and the id's rank (ties), kept together so that a
/// comparison reads one entry.
#[derive(Clone, Copy, Debug)]
struct HeapEntry {
    key: f64,
    id: u32,
    rank: u64,
}

#[derive(Clone, Debug)]
pub struct Calendar {
    width: f64,
    inv_width: f64,
    events_per_bucket: f64,
    year_start: f64,
    current: usize,
    heads: Vec<u32>,
    overflow: u32,
    /// Per-id node, one struct so that touching an id costs one cache line.
    nodes: Vec<Node>,
    heap: Vec<HeapEntry>,
    /// The lists of the next two buckets walked ahead of `advance_bucket`, one node of
    /// each a pop: the node whose load was started last (`NIL`: none, or the list's end).
    /// A bucket's walk starts two buckets early and goes on when it is next. A hint
    /// only: a node moved meanwhile leads a walk astray, never out of `nodes` (links are
    /// ids or `NIL`).
    ahead: [u32; 2],
    len: usize,
    finite: usize,
    pops_this_year: u64,
    stats: CalendarStats,
}

impl Calendar {
    /// A calendar for ids `0..n`, starting at time `t0`. `width` is the bucket width;
    /// `n_buckets` the buckets per year.
    pub fn new(n: usize, n_buckets: usize, width: f64, t0: f64, events_per_bucket: f64) -> Self {
        assert!(n_buckets >= 1 && width > 0.0 && width.is_finite());
        let mut cal = Calendar {
            width,
            inv_width: 1.0 / width,
            events_per_bucket,
            year_start: t0,
            current: 0,
            heads: vec![NIL; n_buckets],
            overflow: NIL,
            nodes: vec![
                Node {
                    key: f64::INFINITY,
                    next: NIL,
                    prev: NIL,
                    loc: ABSENT,
                    heap_pos: NIL,
                    rank: 0,
                };
                n
            ],
            heap: Vec::with_capacity(64),
            ahead: [NIL; 2],
            len: 0,
            finite: 0,
            pops_this_year: 0,
            stats: CalendarStats::default(),
        };
        for (k, node) in cal.nodes.iter_mut().enumerate() {
            node.rank = k as u64;
        }
        cal
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Make room for ids `0..n`: new ids are unscheduled and ranked by themselves.
    pub fn grow(&mut self, n: usize) {
        let old = self.nodes.len();
        for k in old..n {
            self.nodes.push(Node {
                key: f64::INFINITY,
                next: NIL,
                prev: NIL,
                loc: ABSENT,
                heap_pos: NIL,
                rank: k as u64,
            });
        }
    }

    /// Break `id`'s ties by `rank` from now on. Only for an id that is not scheduled (a
    /// rank never changes under a live entry).
    pub fn set_rank(&mut self, id: u32, rank: u64) {
        debug_assert_eq!(self.nodes[id as usize].loc, ABSENT);
        self.nodes[id as usize].rank = rank;
    }

    /// `id`'s rank (its entry's, if scheduled).
    pub fn rank_of(&self, id: u32) -> u64 {
        self.nodes[id as usize].rank
    }

    /// Schedule `id` at `t` with ties broken by `rank`, replacing its previous entry.
    #[inline(always)]
    pub fn schedule_ranked(&mut self, id: u32, t: f64, rank: u64) {
        self.remove(id);
        self.nodes[id as usize].rank = rank;
        self.insert(id, t);
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn width(&self) -> f64 {
        self.width
    }

    pub fn n_buckets(&self) -> usize {
        self.heads.len()
    }

    /// Heap bytes of the calendar's tables.
    pub fn bytes(&self) -> usize {
        self.heads.len() * 4
            + self.nodes.len() * std::mem::size_of::<Node>()
            + self.heap.capacity() * 16
    }

    pub fn stats(&self) -> CalendarStats {
        self.stats
    }

    /// The scheduled time of `id` (∞ if absent).
    pub fn time_of(&self, id: u32) -> f64 {
        if self.nodes[id as usize].loc == ABSENT {
            f64::INFINITY
        } else {
            self.nodes[id as usize].key
        }
    }

    /// Schedule `id` at `t`, replacing its previous entry.
    #[inline(always)]
    pub fn schedule(&mut self, id: u32, t: f64) {
        self.remove(id);
        self.insert(id, t);
    }

    /// `id`'s node without a bounds check, for the calendar's own moves: every id the heap
    /// and the lists hold, and every id past `remove`'s checked read, indexes `nodes`,
    /// which never shrinks. The checks cost the box 53 and the pan 59 instructions an
    /// event (2%; `perf/README.md`).
    #[inline(always)]
    fn at(&mut self, id: u32) -> &mut Node {
        debug_assert!((id as usize) < self.nodes.len());
        // SAFETY: above.
        unsafe { self.nodes.get_unchecked_mut(id as usize) }
    }

    #[inline(always)]
    fn insert(&mut self, id: u32, t: f64) {
        debug_assert!(!t.is_nan());
        self.at(id).key = t;
        self.len += 1;
        if t.is_finite() {
            self.finite += 1;
        }
        let rel = (t - self.year_start) * self.inv_width;
        if rel < (self.current + 1) as f64 {
            self.stats.to_heap += 1;
            self.heap_push(id, t);
        } else if rel < self.heads.len() as f64 {
            self.stats.to_bucket += 1;
            self.list_push(rel as u32, id);
        } else {
            self.stats.to_overflow += 1;
            self.list_push(IN_OVERFLOW, id);
        }
    }

    /// Remove `id` if scheduled.
    #[inline(always)]
    pub fn remove(&mut self, id: u32) {
        // The checked read of an id from outside (`schedule` and `schedule_ranked` come
        // through here first): past it, `at` may skip the check.
        match self.nodes[id as usize].loc {
            ABSENT => return,
            IN_HEAP => self.heap_remove(id),
            _ => self.list_unlink(id),
        }
        self.forget(id);
    }

    /// Bookkeeping of an entry just taken out of its heap or list.
    #[inline]
    fn forget(&mut self, id: u32) {
        self.at(id).loc = ABSENT;
        self.len -= 1;
        if self.at(id).key.is_finite() {
            self.finite -= 1;
        }
    }

    /// The earliest entry, without removing it; `None` when no finite time is scheduled.
    #[inline(always)]
    pub fn peek(&mut self) -> Option<(u32, f64)> {
        if self.finite == 0 {
            return None;
        }
        // Two entries in the heap while later ones exist, so that `peek_next_except` names
        // the next event (the event loop prefetches it an event ahead). Taking the next bucket
        // in early is safe: all its times are ≥ those left in the heap, and inserts before
        // the new bucket's end go to the heap. The heap holds only finite times, so
        // `finite > heap.len()` means a later entry exists and the loop ends.
        while self.heap.len() < 2 && self.finite > self.heap.len() {
            self.advance_bucket();
        }
        let e = self.heap[0];
        Some((e.id, e.key))
    }

    /// The earliest entry if the current bucket holds it (a hint for prefetching; `peek`
    /// is the exact answer).
    #[inline]
    pub fn peek_first(&self) -> Option<u32> {
        self.heap.first().map(|e| e.id)
    }

    /// The earliest entry after the first one other than `skip`, if the heap holds it:
    /// a hint for prefetching (it may change once the earliest is processed). `skip` is
    /// the first one's partner, whose pair event usually comes second at the same time
    /// and is rescheduled by the collision.
    #[inline]
    pub fn peek_next_except(&self, skip: u32) -> Option<u32> {
        let h = &self.heap;
        let n = h.len();
        if n < 2 {
            return None;
        }
        // The second entry is a child of the root (which one is a coin toss: index
        // arithmetic, not a branch).
        let second = 1 + (n > 2 && Self::less(h[2], h[1])) as usize;
        if h[second].id != skip {
            return Some(h[second].id);
        }
        // The third is the root's other child or a child of the second.
        let mut best: Option<HeapEntry> = None;
        for k in [3 - second, 2 * second + 1, 2 * second + 2] {
            if k < n && best.is_none_or(|b| Self::less(h[k], b)) {
                best = Some(h[k]);
            }
        }
        best.map(|e| e.id)
    }

    /// Hint that `id`'s entry will be touched soon.
    #[inline(always)]
    pub fn prefetch_entry(&self, id: u32) {
        super::prefetch_at(&self.nodes, id as usize);
    }

    /// Remove and return the earliest entry.
    #[inline(always)]
    pub fn pop(&mut self) -> Option<(u32, f64)> {
        let (id, t) = self.peek()?;
        // The heap's root: `remove` without asking where the entry lives.
        self.heap_remove(id);
        self.forget(id);
        self.pops_this_year += 1;
        // One step of each walk ahead through the next buckets' lists, whose node loads
        // were `advance_bucket`'s chase through random nodes (the calendar's one wait on
        // memory in large systems): the node named last was asked for a pop ago.
        for w in 0..2 {
            let a = self.ahead[w];
            if a != NIL {
                let next = self.at(a).next;
                self.ahead[w] = next;
                // At the list's end, the node just read (no prefetch outside `nodes`).
                super::prefetch_at(&self.nodes, if next != NIL { next } else { a } as usize);
            }
        }
        Some((id, t))
    }

    fn advance_bucket(&mut self) {
        self.current += 1;
        if self.current == self.heads.len() {
            self.new_year();
        }
        let mut id = self.heads[self.current];
        self.heads[self.current] = NIL;
        while id != NIL {
            let nx = self.at(id).next;
            let t = self.at(id).key;
            self.heap_push(id, t);
            id = nx;
        }
        // The walk through the next bucket goes on; start one through the bucket after
        // (`pop` takes their steps).
        // Only in large systems (`is_large`): in small ones the nodes stay in L2,
        // and the walk would only cost the pops.
        if is_large(self.nodes.len()) {
            self.ahead[0] = self.ahead[1];
            self.ahead[1] = self.heads.get(self.current + 2).copied().unwrap_or(NIL);
            if self.ahead[1] != NIL {
                super::prefetch_at(&self.nodes, self.ahead[1] as usize);
            }
        }
    }

    /// All buckets are empty: move the year forward (re-tuning the width), jump over empty
    /// years, and distribute the overflow list.
    fn new_year(&mut self) {
        self.stats.years += 1;
        let span = self.width * self.heads.len() as f64;
        let year_end = self.year_start + span;
        if self.pops_this_year > 0 && self.events_per_bucket > 0.0 {
            let rate = self.pops_this_year as f64 / span;
            let w = self.events_per_bucket / rate;
            // Retune only on a real change, so a steady run keeps a steady layout.
            if w.is_finite() && w > 0.0 && !(0.7..1.4).contains(&(w / self.width)) {
                self.width = w;
                self.inv_width = 1.0 / w;
                self.stats.retunes += 1;
            }
        }
        self.pops_this_year = 0;
        // Earliest pending time decides where the new year starts.
        let mut tmin = f64::INFINITY;
        let mut id = self.overflow;
        while id != NIL {
            tmin = tmin.min(self.at(id).key);
            id = self.at(id).next;
        }
        self.year_start = if tmin.is_finite() && tmin > year_end {
            tmin
        } else {
            year_end
        };
        self.current = 0;
        let mut id = self.overflow;
        self.overflow = NIL;
        while id != NIL {
            let nx = self.at(id).next;
            let t = self.at(id).key;
            let rel = (t - self.year_start) * self.inv_width;
            if rel < 1.0 {
                self.heap_push(id, t);
            } else if rel < self.heads.len() as f64 {
                self.list_push(rel as u32, id);
            } else {
                self.list_push(IN_OVERFLOW, id);
            }
            id = nx;
        }
    }

    fn list_push(&mut self, bucket: u32, id: u32) {
        let head = if bucket == IN_OVERFLOW {
            &mut self.overflow
        } else {
            &mut self.heads[bucket as usize]
        };
        let old = *head;
        *head = id;
        self.at(id).next = old;
        // `old`'s back link is `id`; into an empty list (a coin toss at two entries a
        // bucket), `id`'s own, put right below: a pick of the node, not a branch.
        let back = if old != NIL { old } else { id };
        self.at(back).prev = id;
        self.at(id).prev = NIL;
        self.at(id).loc = bucket;
    }

    fn list_unlink(&mut self, id: u32) {
        let (p, n) = (self.at(id).prev, self.at(id).next);
        if p != NIL {
            self.at(p).next = n;
        } else if self.at(id).loc == IN_OVERFLOW {
            self.overflow = n;
        } else {
            let bucket = self.at(id).loc as usize;
            self.heads[bucket] = n;
        }
        // `n`'s back link, or at the end of the list `id`'s own, which is `p` already.
        let fwd = if n != NIL { n } else { id };
        self.at(fwd).prev = p;
    }

    #[inline(always)]
    fn heap_push(&mut self, id: u32, t: f64) {
        self.at(id).loc = IN_HEAP;
        let rank = self.at(id).rank;
        self.heap.push(HeapEntry { key: t, id, rank });
        let k = self.heap.len() - 1;
        self.at(id).heap_pos = k as u32;
        self.sift_up(k);
        self.stats.max_heap_len = self.stats.max_heap_len.max(self.heap.len());
    }

    #[inline(always)]
    fn heap_remove(&mut self, id: u32) {
        let k = self.at(id).heap_pos as usize;
        let last = self.heap.len() - 1;
        self.heap.swap(k, last);
        self.heap.pop();
        if k < self.heap.len() {
            self.at(self.heap[k].id).heap_pos = k as u32;
            // The last entry, put in the hole, belongs either below it or above it: when
            // it sank, the child that rose in its place is already above its parent (and
            // the root has none).
            if !self.sift_down(k) && k > 0 {
                self.sift_up(k);
            }
        }
    }

    #[inline]
    fn less(a: HeapEntry, b: HeapEntry) -> bool {
        // Ties broken by rank so the order is a total, reproducible one that does not
        // depend on where a particle is stored. Bitwise operators: the tie test is rarely
        // needed, and short-circuiting it cost a branch.
        (a.key < b.key) | ((a.key == b.key) & (a.rank < b.rank))
    }

    #[inline(always)]
    fn sift_up(&mut self, mut k: usize) {
        let item = self.heap[k];
        while k > 0 {
            let parent = (k - 1) / 2;
            if !Self::less(item, self.heap[parent]) {
                break;
            }
            self.heap[k] = self.heap[parent];
            self.at(self.heap[k].id).heap_pos = k as u32;
            k = parent;
        }
        self.heap[k] = item;
        self.at(item.id).heap_pos = k as u32;
    }

    /// Sink the entry at `k` to its place; returns whether it moved.
    #[inline(always)]
    fn sift_down(&mut self, mut k: usize) -> bool {
        let n = self.heap.len();
        let start = k;
        let item = self.heap[k];
        loop {
            let l = 2 * k + 1;
            if l >= n {
                break;
            }
            // The smaller child by index arithmetic (which one is a coin toss); without a
            // right child the left is compared with itself.
            let r = l + 1;
            let c = l + ((r < n) & Self::less(self.heap[r.min(n - 1)], self.heap[l])) as usize;
            if !Self::less(self.heap[c], item) {
                break;
            }
            self.heap[k] = self.heap[c];
            self.at(self.heap[k].id).heap_pos = k as u32;
            k = c;
        }
        self.heap[k] = item;
        self.at(item.id).heap_pos = k as u32;
        k != start
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift for reproducible test times.
    fn times(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed | 1;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect()
    }

    #[test]
    fn pops_in_time_order_through_reschedules_and_years() {
        let n = 500;
        let mut cal = Calendar::new(n, 64, 0.01, 0.0, 2.0);
        let mut now = 0.0;
        let ts = times(200_000, 7);
        let mut k = 0;
        for id in 0..n as u32 {
            cal.schedule(id, now + 3.0 * ts[k]);
            k += 1;
        }
        for _ in 0..50_000 {
            let (id, t) = cal.pop().unwrap();
            assert!(t >= now, "time went backwards: {t} < {now}");
            now = t;
            // Reschedule the popped one and disturb a random other one.
            cal.schedule(id, now + 3.0 * ts[k] * ts[k + 1]);
            let other = (ts[k + 2] * n as f64) as u32;
            cal.schedule(other, now + 5.0 * ts[k + 3]);
            k += 4;
            if k + 4 >= ts.len() {
                k = 0;
            }
        }
        assert_eq!(cal.len(), n);
        assert!(cal.stats().years > 1 && cal.stats().to_overflow > 0);
    }

    #[test]
    fn the_next_event_hint_is_the_second_or_the_third_entry() {
        let n = 300;
        let mut cal = Calendar::new(n, 32, 0.01, 0.0, 2.0);
        let ts = times(40_000, 11);
        let mut shadow = vec![0.0; n];
        for id in 0..n as u32 {
            shadow[id as usize] = 2.0 * ts[id as usize];
            cal.schedule(id, shadow[id as usize]);
        }
        let (mut k, mut thirds) = (n, 0);
        for _ in 0..10_000 {
            let (first, _) = cal.peek().unwrap();
            let mut order: Vec<(f64, u32)> =
                (0..n as u32).map(|i| (shadow[i as usize], i)).collect();
            order.sort_by(|a, b| a.partial_cmp(b).unwrap());
            assert_eq!(order[0].1, first);
            // Not skipping the second: the hint is the second, always (two in the heap).
            assert_eq!(cal.peek_next_except(u32::MAX), Some(order[1].1));
            // Skipping it: the third, when the heap holds it.
            if let Some(h) = cal.peek_next_except(order[1].1) {
                assert_eq!(h, order[2].1);
                thirds += 1;
            }
            let (id, t) = cal.pop().unwrap();
            let dt = 0.5 * ts[k % ts.len()];
            shadow[id as usize] = t + dt;
            cal.schedule(id, t + dt);
            k += 1;
        }
        assert!(
            thirds > 5_000,
            "the third entry was named only {thirds} times"
        );
    }

    #[test]
    fn the_walks_ahead_leave_the_order_alone_through_moved_nodes() {
        // In a large system the pops walk the next buckets' lists. Reschedules
        // and removals of other ids move nodes under the walks, which must stay hints:
        // every pop is the shadow's earliest (time, id), and a walk that wrote a link or
        // strayed out of `nodes` (a debug assertion in `at`) would show.
        let n = 17_384;
        assert!(is_large(n));
        // A year of about one time unit: the run turns it five times.
        let mut cal = Calendar::new(n, 4096, 4.0 / n as f64, 0.0, 4.0);
        let ts = times(600_000, 5);
        let mut k = 0;
        let mut draw = || {
            k = (k + 1) % ts.len();
            ts[k]
        };
        // Keyed by the times' bits, which order positive times as the times.
        let mut shadow = std::collections::BTreeSet::<(u64, u32)>::new();
        let mut at = vec![f64::INFINITY; n];
        let mut put =
            |cal: &mut Calendar, shadow: &mut std::collections::BTreeSet<_>, id, t: f64| {
                shadow.remove(&(at[id as usize].to_bits(), id));
                if t.is_finite() {
                    cal.schedule(id, t);
                    shadow.insert((t.to_bits(), id));
                } else {
                    cal.remove(id);
                }
                at[id as usize] = t;
            };
        for id in 0..n as u32 {
            let t = 2.0 * draw();
            put(&mut cal, &mut shadow, id, t);
        }
        for step in 0..150_000 {
            let (id, t) = cal.pop().unwrap();
            let &(bits, sid) = shadow.first().unwrap();
            assert_eq!((id, t.to_bits()), (sid, bits), "pop {step}");
            shadow.pop_first();
            put(&mut cal, &mut shadow, id, t + 2.0 * draw() * draw());
            let other = (draw() * n as f64) as u32;
            let later = if step % 5 == 0 {
                f64::INFINITY
            } else {
                t + 3.0 * draw()
            };
            put(&mut cal, &mut shadow, other, later);
        }
        assert_eq!(cal.len(), shadow.len());
        assert!(cal.stats().years >= 3, "{:?}", cal.stats());
    }

    #[test]
    fn bucketed_path_carries_the_load() {
        // One event per id spread over time: the bulk must go through the unsorted buckets,
        // with a small sorted current bucket — not degenerate into one big heap.
        let n = 4096;
        // Mean offset 0.5, so n/0.5 events per unit time: width 2/n holds ~4 per bucket.
        let mut cal = Calendar::new(n, 4096, 2.0 / 4096.0, 0.0, 2.0);
        let ts = times(4 * n, 3);
        for id in 0..n as u32 {
            cal.schedule(id, ts[id as usize]);
        }
        let mut now = 0.0;
        for step in 0..3 * n {
            let (id, t) = cal.pop().unwrap();
            assert!(t >= now);
            now = t;
            cal.schedule(id, now + ts[n + step]);
        }
        let s = cal.stats();
        let total = s.to_heap + s.to_bucket + s.to_overflow;
        assert!(s.to_bucket as f64 > 0.7 * total as f64, "{s:?}");
        assert!(
            s.max_heap_len < 32,
            "current bucket grew to {}",
            s.max_heap_len
        );
    }

    #[test]
    fn infinite_entries_never_pop_and_empty_years_are_skipped() {
        let mut cal = Calendar::new(3, 8, 1.0, 0.0, 0.0);
        cal.schedule(0, f64::INFINITY);
        cal.schedule(1, 1e9);
        assert_eq!(cal.pop(), Some((1, 1e9)));
        assert_eq!(cal.pop(), None);
        assert!(cal.stats().years < 10);
    }

    #[test]
    fn remove_from_every_location() {
        let mut cal = Calendar::new(4, 4, 1.0, 0.0, 0.0);
        cal.schedule(0, 0.5); // heap
        cal.schedule(1, 2.5); // bucket
        cal.schedule(2, 100.0); // overflow
        cal.schedule(3, 0.7);
        cal.remove(0);
        cal.remove(1);
        cal.remove(2);
        assert_eq!(cal.pop(), Some((3, 0.7)));
        assert!(cal.is_empty());
    }
}
