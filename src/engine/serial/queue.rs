//! The event queue behind an interface (DynamO's `FEL`): one entry per particle, keyed by
//! its next event's time, the earliest popped first, ties by particle index. The bucketed
//! [`Calendar`] is the engine's queue; [`ReferenceQueue`], a sorted set, is the exact and
//! slow one the calendar is tested against, inside and outside the engine.

use std::collections::BTreeSet;

use super::QueueParams;
use super::calendar::Calendar;

/// A future-event list with one live entry per particle id.
pub trait EventQueue: Send + Clone {
    /// A queue for ids `0..n` at time `now`, laid out for events `mean` apart per
    /// particle (what the bucketed queue tunes its width to).
    fn laid_out(n: usize, params: QueueParams, now: f64, mean: f64) -> Self;
    /// Schedule `id` at `t`, replacing its previous entry.
    fn schedule(&mut self, id: u32, t: f64);
    /// Break `id`'s ties by `rank` (independent of storage); `id` must not be scheduled.
    /// Until set, an id's rank is the id.
    fn set_rank(&mut self, id: u32, rank: u64);
    /// Schedule `id` at `t` with ties broken by `rank`, replacing its previous entry.
    fn schedule_ranked(&mut self, id: u32, t: f64, rank: u64);
    /// `id`'s rank.
    fn rank_of(&self, id: u32) -> u64;
    /// The earliest finite entry, without removing it.
    fn peek(&mut self) -> Option<(u32, f64)>;
    /// Remove and return the earliest finite entry.
    fn pop(&mut self) -> Option<(u32, f64)>;
    /// Remove `id`'s entry, if it has one.
    fn remove(&mut self, id: u32);
    /// Make room for ids `0..n` (new ids are unscheduled, ranked by themselves).
    fn grow(&mut self, n: usize);
    /// The scheduled time of `id` (∞ if absent).
    fn time_of(&self, id: u32) -> f64;
    /// Heap bytes of the queue's tables.
    fn bytes(&self) -> usize;
    /// A hint: the earliest entry, if known without work (for prefetching).
    #[inline(always)]
    fn peek_first(&self) -> Option<u32> {
        None
    }
    /// A hint: the entry after the earliest other than `skip`, if known without work.
    #[inline(always)]
    fn peek_next_except(&self, _skip: u32) -> Option<u32> {
        None
    }
    /// A hint that `id`'s entry will be touched soon.
    #[inline(always)]
    fn prefetch_entry(&self, _id: u32) {}
}

impl EventQueue for Calendar {
    fn laid_out(n: usize, params: QueueParams, now: f64, mean: f64) -> Self {
        let n_buckets = params.buckets_for(n);
        // One event per particle, each due after about `mean`: the event rate is n/mean.
        let width = if params.bucket_width > 0.0 {
            params.bucket_width
        } else {
            let w = params.events_per_bucket * mean / n.max(1) as f64;
            if w.is_finite() && w > 0.0 { w } else { 1.0 }
        };
        Calendar::new(n, n_buckets, width, now, params.events_per_bucket)
    }
    #[inline(always)]
    fn schedule(&mut self, id: u32, t: f64) {
        Calendar::schedule(self, id, t)
    }
    fn set_rank(&mut self, id: u32, rank: u64) {
        Calendar::set_rank(self, id, rank)
    }
    #[inline(always)]
    fn schedule_ranked(&mut self, id: u32, t: f64, rank: u64) {
        Calendar::schedule_ranked(self, id, t, rank)
    }
    #[inline(always)]
    fn rank_of(&self, id: u32) -> u64 {
        Calendar::rank_of(self, id)
    }
    #[inline(always)]
    fn peek(&mut self) -> Option<(u32, f64)> {
        Calendar::peek(self)
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<(u32, f64)> {
        Calendar::pop(self)
    }
    fn time_of(&self, id: u32) -> f64 {
        Calendar::time_of(self, id)
    }
    fn remove(&mut self, id: u32) {
        Calendar::remove(self, id)
    }
    fn grow(&mut self, n: usize) {
        Calendar::grow(self, n)
    }
    fn bytes(&self) -> usize {
        Calendar::bytes(self)
    }
    #[inline(always)]
    fn peek_first(&self) -> Option<u32> {
        Calendar::peek_first(self)
    }
    #[inline(always)]
    fn peek_next_except(&self, skip: u32) -> Option<u32> {
        Calendar::peek_next_except(self, skip)
    }
    #[inline(always)]
    fn prefetch_entry(&self, id: u32) {
        Calendar::prefetch_entry(self, id)
    }
}

/// Time as a totally ordered key (finite and infinite times; no NaN is ever scheduled).
#[derive(Clone, Copy, Debug)]
struct Key(f64);
impl PartialEq for Key {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o).is_eq()
    }
}
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Key {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// The exact reference queue: a sorted set of (time, rank, id), O(log n) everything.
#[derive(Clone, Debug, Default)]
pub struct ReferenceQueue {
    set: BTreeSet<(Key, u64, u32)>,
    times: Vec<f64>,
    ranks: Vec<u64>,
}

impl EventQueue for ReferenceQueue {
    fn laid_out(n: usize, _params: QueueParams, _now: f64, _mean: f64) -> Self {
        ReferenceQueue {
            set: BTreeSet::new(),
            times: vec![f64::NAN; n],
            ranks: (0..n as u64).collect(),
        }
    }
    fn schedule(&mut self, id: u32, t: f64) {
        let (old, rank) = (self.times[id as usize], self.ranks[id as usize]);
        if !old.is_nan() {
            self.set.remove(&(Key(old), rank, id));
        }
        self.times[id as usize] = t;
        self.set.insert((Key(t), rank, id));
    }
    fn set_rank(&mut self, id: u32, rank: u64) {
        debug_assert!(self.times[id as usize].is_nan());
        self.ranks[id as usize] = rank;
    }
    fn schedule_ranked(&mut self, id: u32, t: f64, rank: u64) {
        self.remove(id);
        self.ranks[id as usize] = rank;
        self.schedule(id, t);
    }
    fn rank_of(&self, id: u32) -> u64 {
        self.ranks[id as usize]
    }
    fn peek(&mut self) -> Option<(u32, f64)> {
        self.set
            .first()
            .filter(|(k, _, _)| k.0.is_finite())
            .map(|&(k, _, id)| (id, k.0))
    }
    fn pop(&mut self) -> Option<(u32, f64)> {
        let (id, t) = self.peek()?;
        self.set.remove(&(Key(t), self.ranks[id as usize], id));
        self.times[id as usize] = f64::NAN;
        Some((id, t))
    }
    fn time_of(&self, id: u32) -> f64 {
        let t = self.times[id as usize];
        if t.is_nan() { f64::INFINITY } else { t }
    }
    fn remove(&mut self, id: u32) {
        let (t, rank) = (self.times[id as usize], self.ranks[id as usize]);
        if !t.is_nan() {
            self.set.remove(&(Key(t), rank, id));
            self.times[id as usize] = f64::NAN;
        }
    }
    fn grow(&mut self, n: usize) {
        let old = self.times.len();
        if n > old {
            self.times.resize(n, f64::NAN);
            self.ranks.extend(old as u64..n as u64);
        }
    }
    fn bytes(&self) -> usize {
        self.times.len() * 12 + self.set.len() * 32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every queue against the reference on one random workload: schedules, reschedules,
    /// infinities and pops interleaved, the same sequence out.
    fn drain<Q: EventQueue>(n: usize) -> Vec<(u32, f64)> {
        let mut q = Q::laid_out(n, QueueParams::default(), 0.0, 1.0);
        let mut s = 0x2545_F491_4F6C_DD1D_u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut now = 0.0;
        for id in 0..n as u32 {
            let t = if id % 17 == 0 {
                f64::INFINITY
            } else {
                3.0 * next()
            };
            q.schedule(id, t);
        }
        let mut out = Vec::new();
        while let Some((id, t)) = q.pop() {
            assert!(t >= now);
            now = t;
            out.push((id, t));
            if out.len() < 5 * n {
                // Reschedule the popped one and a random other one at later times.
                q.schedule(id, now + 2.0 * next());
                let other = (next() * n as f64) as u32 % n as u32;
                if q.time_of(other).is_finite() {
                    q.schedule(other, now + next());
                }
            }
        }
        out
    }

    #[test]
    fn the_calendar_pops_what_the_reference_pops() {
        for n in [1, 7, 64, 1000] {
            assert_eq!(drain::<Calendar>(n), drain::<ReferenceQueue>(n), "n = {n}");
        }
    }
}
