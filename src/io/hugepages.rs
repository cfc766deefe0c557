//! Transparent huge pages for the engine's large tables, and the heap accounts' counts.
//!
//! Every event reads a handful of random particles' records, lists and calendar nodes.
//! Beyond a few MB of tables (N ≳ 10⁴) most of those reads also miss the TLB with 4 KiB
//! pages: at N = 15000 the tables span ~2 600 pages against ~2 000 TLB entries. Linux
//! backs a range marked `MADV_HUGEPAGE` with 2 MiB pages when it is first touched (where
//! THP is in `madvise` mode, as on Debian's default, nothing else gets them). Most of the
//! tables are 0.3–2 MB each at that size, so a block of at least 1 MiB is given whole
//! huge pages (2 MiB-aligned, its size rounded up: at most 2× for the smallest such
//! block, about 1% for the large ones), marked before it is first written. Measured in
//! `perf/README.md`.
//!
//! Such a block is mapped on its own (`mmap`) and unmapped when freed, never taken from
//! or given back to malloc's heaps. Through `System` it was: after the first large free,
//! glibc's sliding mmap threshold serves large blocks from the heaps, and a heap range
//! once marked for huge pages backs every later small allocation in it with a whole
//! 2 MiB page. A sweep's two points at N = 33 300 peaked at 512 MiB that way, against
//! 80 MiB for one run alone (`perf/memory.md`). Smaller blocks go to the system
//! allocator untouched. Every block is counted in the calling thread's heap account
//! (`resources::HeapAccount`), so a point of a sweep reports its own memory.

use std::alloc::{GlobalAlloc, Layout, System};

use crate::resources::{count_alloc, count_free};

/// Huge-page size on x86-64 and most aarch64 kernels.
const HUGE: usize = 2 << 20;
/// Smallest block placed on huge pages.
const THRESHOLD: usize = 1 << 20;

/// The system allocator, with large blocks mapped on their own and marked for
/// transparent huge pages (Linux), and every block counted in its thread's heap account.
pub struct HugePages;

/// Whether a block is mapped on its own: a pure function of the requested layout, so
/// `dealloc` and `realloc` recompute it. An alignment beyond a huge page stays with
/// `System`.
#[inline]
fn mapped(layout: Layout) -> bool {
    cfg!(target_os = "linux") && layout.size() >= THRESHOLD && layout.align() <= HUGE
}

/// The length of a mapped block: whole huge pages.
#[inline]
fn mapped_len(size: usize) -> usize {
    size.next_multiple_of(HUGE)
}

/// Map `len` bytes (a multiple of HUGE) at a 2 MiB-aligned address, zeroed and marked
/// for huge pages; null when the kernel refuses.
#[cfg(target_os = "linux")]
fn map(len: usize) -> *mut u8 {
    // Over-map by one huge page and cut the misaligned head and the tail away.
    let Some(span) = len.checked_add(HUGE) else {
        return std::ptr::null_mut();
    };
    // SAFETY: an anonymous private mapping; the address is the kernel's choice.
    let raw = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            span,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
            -1,
            0,
        )
    };
    if raw == libc::MAP_FAILED {
        return std::ptr::null_mut();
    }
    let raw = raw as usize;
    let start = raw.next_multiple_of(HUGE);
    let (head, tail) = (start - raw, raw + span - (start + len));
    // SAFETY: both ranges lie inside the mapping just made and outside the block kept;
    // MADV_HUGEPAGE changes how the block is backed, never its contents (advice only: an
    // error changes nothing).
    unsafe {
        if head > 0 {
            libc::munmap(raw as *mut libc::c_void, head);
        }
        if tail > 0 {
            libc::munmap((start + len) as *mut libc::c_void, tail);
        }
        libc::madvise(start as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
    }
    start as *mut u8
}

#[cfg(not(target_os = "linux"))]
fn map(_len: usize) -> *mut u8 {
    unreachable!("blocks are mapped on Linux only")
}

/// Give a mapped block back to the kernel.
fn unmap(p: *mut u8, len: usize) {
    #[cfg(target_os = "linux")]
    // SAFETY: `[p, p + len)` is a whole mapping of ours (`map`), no longer used.
    unsafe {
        libc::munmap(p as *mut libc::c_void, len);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (p, len);
}

// SAFETY: a mapped block comes from `map` with the length `mapped_len` gives and goes
// back to `unmap` with the same length, recomputed from the caller's layout (which Rust
// guarantees is the one it was allocated with); every other block is `System`'s, with
// the caller's layout. Mapped memory is page-aligned (so aligned to any `align <= HUGE`)
// and zeroed.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = if mapped(layout) {
            map(mapped_len(layout.size()))
        } else {
            unsafe { System.alloc(layout) }
        };
        if !p.is_null() {
            count_alloc(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = if mapped(layout) {
            map(mapped_len(layout.size()))
        } else {
            unsafe { System.alloc_zeroed(layout) }
        };
        if !p.is_null() {
            count_alloc(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count_free(layout.size());
        if mapped(layout) {
            unmap(ptr, mapped_len(layout.size()));
        } else {
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller guarantees `new_size`, rounded to the alignment, is a valid
        // layout size.
        let new = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        let p = match (mapped(layout), mapped(new)) {
            (false, false) => unsafe { System.realloc(ptr, layout, new_size) },
            (true, true) if mapped_len(new_size) == mapped_len(layout.size()) => ptr,
            (true, true) if mapped_len(new_size) < mapped_len(layout.size()) => {
                // Shrink in place: give the tail's huge pages back.
                let (keep, old) = (mapped_len(new_size), mapped_len(layout.size()));
                unmap(unsafe { ptr.add(keep) }, old - keep);
                ptr
            }
            _ => {
                // Grow a mapped block, or cross the threshold: move by hand.
                let p = unsafe { self.alloc(new) };
                if !p.is_null() {
                    unsafe {
                        std::ptr::copy_nonoverlapping(ptr, p, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                    // The moves counted the new block and freed the old: nothing more.
                    return p;
                }
                p
            }
        };
        if !p.is_null() {
            count_free(layout.size());
            count_alloc(new_size);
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
        assert!(mapped(layout));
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
            // Shrinking a mapped block keeps its address and bytes.
            let five = Layout::from_size_align(5 * HUGE, 8).unwrap();
            let p = a.alloc(five);
            *p.add(HUGE + 5) = 9;
            let q = a.realloc(p, five, 2 * HUGE);
            assert_eq!((q, *q.add(HUGE + 5)), (p, 9));
            a.dealloc(q, Layout::from_size_align(2 * HUGE, 8).unwrap());
            // Every block is counted in the thread's account.
            let account = crate::resources::HeapAccount::open();
            let p = a.alloc(five);
            let s = a.alloc(small);
            a.dealloc(p, five);
            a.dealloc(s, small);
            assert_eq!(account.peak_bytes(), Some(5 * HUGE as u64 + 1000));
        }
    }
}
