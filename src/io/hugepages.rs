//! Transparent huge pages for the engine's large tables.
//!
//! Every event reads a handful of random particles' records, lists and calendar nodes.
//! Beyond a few MB of tables (N ≳ 10⁴) most of those reads also miss the TLB with 4 KiB
//! pages: at N = 15000 the tables span ~2 600 pages against ~2 000 TLB entries. Linux
//! backs a range marked `MADV_HUGEPAGE` with 2 MiB pages when it is first touched (where
//! THP is in `madvise` mode, as on Debian's default, nothing else gets them). Most of the
//! tables are 0.3–2 MB each at that size, so a block of at least 1 MiB is taken whole
//! huge pages at a time (2 MiB-aligned, its size rounded up: at most 2× for the smallest
//! such block, about 1% for the large ones) and marked before it is first written.
//! Smaller blocks go to the system allocator untouched. Measured in `perf/README.md`.

use std::alloc::{GlobalAlloc, Layout, System};

/// Huge-page size on x86-64 and most aarch64 kernels.
const HUGE: usize = 2 << 20;
/// Smallest block placed on huge pages.
const THRESHOLD: usize = 1 << 20;

/// The system allocator, marking large blocks for transparent huge pages (Linux).
pub struct HugePages;

/// The layout a block is really given: whole huge pages for large blocks. A pure
/// function of the requested layout, so `dealloc` and `realloc` recompute it.
#[inline]
fn placed(layout: Layout) -> Layout {
    if layout.size() < THRESHOLD || !cfg!(target_os = "linux") {
        return layout;
    }
    // Cannot overflow for any size a live Layout holds below isize::MAX − 2 MiB; a
    // larger request keeps its layout.
    match Layout::from_size_align(
        layout.size().next_multiple_of(HUGE),
        layout.align().max(HUGE),
    ) {
        Ok(l) => l,
        Err(_) => layout,
    }
}

/// Mark a large block for huge pages. Advice only: without THP, or with it off, nothing
/// changes, and an error changes nothing either.
fn advise(p: *mut u8, layout: Layout) {
    #[cfg(target_os = "linux")]
    if layout.size() >= THRESHOLD && layout.align() >= HUGE && !p.is_null() {
        // SAFETY: `[p, p + size)` is a live block of ours, aligned to the page size;
        // MADV_HUGEPAGE changes how it is backed, never its contents.
        unsafe {
            libc::madvise(p as *mut libc::c_void, layout.size(), libc::MADV_HUGEPAGE);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (p, layout);
}

// SAFETY: every block comes from `System` with the layout `placed` gives, and goes back
// to it with the same layout (recomputed from the caller's, which Rust guarantees is the
// one it was allocated with).
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let l = placed(layout);
        let p = unsafe { System.alloc(l) };
        advise(p, l);
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let l = placed(layout);
        let p = unsafe { System.alloc_zeroed(l) };
        advise(p, l);
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, placed(layout)) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let (old, new) = (
            placed(layout),
            placed(unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) }),
        );
        if old == new {
            return ptr;
        }
        if old.align() == new.align() {
            let p = unsafe { System.realloc(ptr, old, new.size()) };
            advise(p, new);
            return p;
        }
        // Crossing the threshold changes the alignment: move by hand.
        let p = unsafe { System.alloc(new) };
        if !p.is_null() {
            advise(p, new);
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, p, layout.size().min(new_size));
                System.dealloc(ptr, old);
            }
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_blocks_are_usable_and_keep_their_contents() {
        let a = HugePages;
        let layout = Layout::from_size_align(3 * THRESHOLD + 12_345, 64).unwrap();
        assert_eq!(placed(layout).align(), HUGE);
        assert_eq!(placed(layout).size() % HUGE, 0);
        // SAFETY: the layout is non-zero; each block is freed with the layout it has.
        unsafe {
            let p = a.alloc_zeroed(layout);
            assert!(!p.is_null());
            assert!((0..layout.size()).step_by(4093).all(|k| *p.add(k) == 0));
            for k in (0..layout.size()).step_by(4093) {
                *p.add(k) = (k % 251) as u8;
            }
            let q = a.realloc(p, layout, 2 * layout.size());
            assert!(
                (0..layout.size())
                    .step_by(4093)
                    .all(|k| *q.add(k) == (k % 251) as u8)
            );
            a.dealloc(q, Layout::from_size_align(2 * layout.size(), 64).unwrap());
            // Growing across the threshold moves the block and keeps the bytes.
            let small = Layout::from_size_align(1000, 8).unwrap();
            let s = a.alloc(small);
            assert!(!s.is_null());
            *s.add(999) = 7;
            let big = a.realloc(s, small, THRESHOLD + 1);
            assert_eq!(*big.add(999), 7);
            assert_eq!(big as usize % HUGE, 0);
            let back = a.realloc(
                big,
                Layout::from_size_align(THRESHOLD + 1, 8).unwrap(),
                1000,
            );
            assert_eq!(*back.add(999), 7);
            a.dealloc(back, small);
        }
    }
}
