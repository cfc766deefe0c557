//! A shell rebuild's member test four cell members at a time (AVX: four f64 lanes).
//!
//! A rebuild tests every member of the 27 cells around the new shell centre
//! (`shell_lists::shells_within`) and lists those whose shells touch, in row order. Here a
//! row is read in groups of four members (`cells::Member` is one 32-byte row
//! `[x, y, z, id]`, transposed into lanes like the prediction lanes' records), every lane
//! computes what the scalar test computes, the same operations in the same order
//! (`(|Δ| − 2h).max(0)`, then `(x² + y²) + z²` against the squared reach), and the lanes
//! that pass are packed to the front of the group by a shuffle from a table of the 16
//! masks and stored at once. So the list is the scalar loop's, entry for entry and in its
//! order; only the cost differs (the scalar loop is 24 instructions a member).
//!
//! Rows' rooms are whole groups of four (four members at first, doubled as they grow),
//! so a group reads past a row's end only into its own room: stale members there are
//! computed and masked off.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use glam::DVec3;

use super::cells::Member;
use super::shell_lists;

/// What every group of a rebuild shares: the new shell centre, `2h` and the squared
/// reach, one per lane.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub struct Reach {
    pos: [__m256d; 3],
    two_h: __m256d,
    reach2: __m256d,
}

#[cfg(target_arch = "x86_64")]
impl Reach {
    /// # Safety
    /// The processor must have AVX (`lanes::enabled`).
    #[target_feature(enable = "avx")]
    #[inline]
    pub unsafe fn new(pos: DVec3, two_h: f64, reach2: f64) -> Reach {
        let all = _mm256_set1_pd;
        Reach {
            pos: [all(pos.x), all(pos.y), all(pos.z)],
            two_h: all(two_h),
            reach2: all(reach2),
        }
    }
}

/// For each mask of four lanes, the lanes set in ascending order (the rest zero): the
/// control that packs them to the front (`_mm_permutevar_ps`).
const PACK: [[i32; 4]; 16] = {
    let mut t = [[0; 4]; 16];
    let mut m = 0;
    while m < 16 {
        let (mut k, mut n) = (0, 0);
        while k < 4 {
            if m >> k & 1 == 1 {
                t[m][n] = k;
                n += 1;
            }
            k += 1;
        }
        m += 1;
    }
    t
};

/// The lanes a mask sets.
const COUNT: [u8; 16] = {
    let mut t = [0; 16];
    let mut m = 0;
    while m < 16 {
        t[m] = (m as u32).count_ones() as u8;
        m += 1;
    }
    t
};

/// The lanes of a group holding members, by how many of the row remain (four or more:
/// all).
const LIVE: [usize; 5] = [0b0000, 0b0001, 0b0011, 0b0111, 0b1111];

/// The first `len` members of `room` (a cell row's whole room) whose shells touch the
/// shell at `r`, written as list entries of image `code` to `found` from `k`; returns
/// the new count. What lies past the count is junk, as in the scalar loop
/// (`neighbourhood::touching_in`, whose entries and order these are). `PERIODIC =
/// false`: no shift, the same image. Nothing is checked here: this is the rebuild's
/// innermost loop but one, run for each of the 27 rows.
///
/// # Safety
/// The processor must have AVX (`lanes::enabled`); `room`'s length is a multiple of four
/// and at least `len`; `found` has room for `k + len` rounded up to four.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
#[allow(clippy::too_many_arguments)]
pub unsafe fn touching_row<const PERIODIC: bool>(
    r: &Reach,
    room: &[Member],
    len: usize,
    shift: DVec3,
    code: u8,
    found: &mut [u32],
    mut k: usize,
) -> usize {
    debug_assert!(room.len().is_multiple_of(4) && len <= room.len());
    debug_assert!(k + len.next_multiple_of(4) <= found.len());
    let (add, sub, mul, max) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_max_pd);
    let all = _mm256_set1_pd;
    let (sx, sy, sz) = (all(shift.x), all(shift.y), all(shift.z));
    let code = if PERIODIC {
        code
    } else {
        shell_lists::SAME_IMAGE
    };
    let image = _mm_set1_epi32(shell_lists::pack(0, code) as i32);
    let sign = all(-0.0);
    let zero = _mm256_setzero_pd();
    let mut four = room.as_ptr();
    let mut left = len;
    while left > 0 {
        // SAFETY: the group lies in the room (a multiple of four members, the caller's);
        // a member is 32 bytes, `[x, y, z, id]` (`cells::Member`).
        let load = |k: usize| unsafe { _mm256_loadu_pd(four.add(k) as *const f64) };
        let [x, y, z, ids] = super::lanes::transpose([load(0), load(1), load(2), load(3)]);
        // `m.centre + shift − pos` (or `m.centre − pos`), then `shells_within`.
        let d = if PERIODIC {
            [
                sub(add(x, sx), r.pos[0]),
                sub(add(y, sy), r.pos[1]),
                sub(add(z, sz), r.pos[2]),
            ]
        } else {
            [sub(x, r.pos[0]), sub(y, r.pos[1]), sub(z, r.pos[2])]
        };
        // glam's `max` is `a > b ? a : b`, as `maxpd` is; `abs` clears the sign bit.
        let gap = |d: __m256d| max(sub(_mm256_andnot_pd(sign, d), r.two_h), zero);
        let [gx, gy, gz] = d.map(gap);
        let g2 = add(add(mul(gx, gx), mul(gy, gy)), mul(gz, gz));
        let within = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(g2, r.reach2)) as usize;
        let mask = within & LIVE[left.min(4)];
        // Each id is the low half of its lane's last word: the four side by side.
        let words = _mm256_castpd_ps(ids);
        let ids = _mm_shuffle_ps::<0b10_00_10_00>(
            _mm256_castps256_ps128(words),
            _mm256_extractf128_ps::<1>(words),
        );
        let entries = _mm_or_ps(ids, _mm_castsi128_ps(image));
        // SAFETY: `PACK` rows are 16 bytes; the store lands in `found`'s room for this
        // group (the caller's).
        unsafe {
            let control = _mm_loadu_si128(PACK[mask].as_ptr() as *const __m128i);
            let packed = _mm_permutevar_ps(entries, control);
            _mm_storeu_ps(found.as_mut_ptr().add(k) as *mut f32, packed);
            four = four.add(4);
        }
        left = left.saturating_sub(4);
        k += COUNT[mask] as usize;
    }
    k
}
