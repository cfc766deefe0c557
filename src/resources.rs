//! CPU time of the calling thread and peak memory of this process (Linux, via
//! clock_gettime / getrusage).

/// CPU seconds used by the calling thread.
pub fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Peak resident memory of this process in bytes.
pub fn peak_rss_bytes() -> u64 {
    // SAFETY: getrusage fills the struct we own.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    if rc != 0 {
        return 0;
    }
    ru.ru_maxrss as u64 * 1024
}

// ---------------------------------------------------------------------------------------
// Heap accounts: what one run's threads allocate, in a process that runs several at once
// (a sweep). The process's peak RSS counts every point alive at the time; an account
// counts the bytes its own threads allocated and have not freed, and keeps the peak.
// Only a counting global allocator feeds it (the `panflow` binary's, `io::hugepages`);
// elsewhere an account sees nothing and reports no peak.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};

/// Accounts open at once; a run beyond them is not counted (reports no peak).
const ACCOUNTS: usize = 64;
/// A thread outside every account.
const NONE: usize = usize::MAX;

/// One account's counts, each on its own cache line (two runs never share one).
#[repr(align(64))]
struct Slot {
    taken: AtomicBool,
    live: AtomicI64,
    peak: AtomicI64,
}

#[allow(clippy::declare_interior_mutable_const)]
const EMPTY: Slot = Slot {
    taken: AtomicBool::new(false),
    live: AtomicI64::new(0),
    peak: AtomicI64::new(0),
};
static SLOTS: [Slot; ACCOUNTS] = [EMPTY; ACCOUNTS];

thread_local! {
    // Const-initialised and without a destructor: safe to read inside the allocator.
    static CURRENT: Cell<usize> = const { Cell::new(NONE) };
}

/// The calling thread's account, if any.
fn current() -> usize {
    CURRENT.try_with(Cell::get).unwrap_or(NONE)
}

/// A counting allocator's report of `bytes` allocated by the calling thread.
#[inline]
pub fn count_alloc(bytes: usize) {
    let k = current();
    if k != NONE {
        let s = &SLOTS[k];
        let live = s.live.fetch_add(bytes as i64, Ordering::Relaxed) + bytes as i64;
        s.peak.fetch_max(live, Ordering::Relaxed);
    }
}

/// A counting allocator's report of `bytes` freed by the calling thread.
#[inline]
pub fn count_free(bytes: usize) {
    let k = current();
    if k != NONE {
        SLOTS[k].live.fetch_sub(bytes as i64, Ordering::Relaxed);
    }
}

/// An account open on the calling thread until it drops: what the thread (and the
/// threads that [`enter`] it) allocate from now on.
pub struct HeapAccount {
    slot: usize,
    outer: usize,
}

impl HeapAccount {
    pub fn open() -> HeapAccount {
        let slot = (0..ACCOUNTS)
            .find(|&k| {
                SLOTS[k]
                    .taken
                    .compare_exchange(false, true, Ordering::AcqRel, Ordering::Relaxed)
                    .is_ok()
            })
            .unwrap_or(NONE);
        if slot != NONE {
            SLOTS[slot].live.store(0, Ordering::Relaxed);
            SLOTS[slot].peak.store(0, Ordering::Relaxed);
        }
        let outer = current();
        let _ = CURRENT.try_with(|c| c.set(slot));
        HeapAccount { slot, outer }
    }

    /// The most bytes allocated and not yet freed at any moment since the account
    /// opened; `None` without a counting allocator (nothing was ever counted).
    pub fn peak_bytes(&self) -> Option<u64> {
        let p = SLOTS.get(self.slot)?.peak.load(Ordering::Relaxed);
        (p > 0).then_some(p as u64)
    }
}

impl Drop for HeapAccount {
    fn drop(&mut self) {
        let _ = CURRENT.try_with(|c| c.set(self.outer));
        if let Some(s) = SLOTS.get(self.slot) {
            s.taken.store(false, Ordering::Release);
        }
    }
}

/// The calling thread's account, to hand to a thread it spawns.
#[derive(Clone, Copy, Debug)]
pub struct AccountId(usize);

pub fn account() -> AccountId {
    AccountId(current())
}

/// Count the calling thread's allocations in `id` until the guard drops.
pub fn enter(id: AccountId) -> Entered {
    let outer = current();
    let _ = CURRENT.try_with(|c| c.set(id.0));
    Entered(outer)
}

pub struct Entered(usize);

impl Drop for Entered {
    fn drop(&mut self) {
        let _ = CURRENT.try_with(|c| c.set(self.0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_account_keeps_the_peak_of_its_threads_live_bytes() {
        let a = HeapAccount::open();
        count_alloc(1000);
        count_alloc(500);
        count_free(1000);
        let id = account();
        std::thread::scope(|s| {
            s.spawn(|| {
                let _in = enter(id);
                count_alloc(2000);
                count_free(2000);
            });
            // A thread outside the account counts nowhere.
            s.spawn(|| count_alloc(1 << 30));
        });
        assert_eq!(a.peak_bytes(), Some(2500));
        drop(a);
        // Closed: the thread is outside every account again.
        count_alloc(1 << 30);
        let b = HeapAccount::open();
        assert_eq!(b.peak_bytes(), None);
    }
}
