//! Spatial cell grid: which particles can be touched within one cell-crossing time.
//!
//! The grid indexes neighbour-shell centres (see `neighbours`). Cells are at least one
//! shell-contact distance wide, so two shells can only touch if their centres lie in
//! neighbouring cells: the 27 around a cell. On a periodic axis the grid wraps (and a
//! neighbour across the seam carries the image shift); on a bounded axis the outermost
//! cells extend to ±∞, so no centre is ever outside the grid.
//!
//! Each cell row stores its members' shell centres next to their ids, so a shell rebuild
//! tests the 27 cells' members in contiguous memory instead of gathering scattered
//! per-particle centres (callgrind: ~95 instructions per candidate before, see
//! `perf/README.md`).

use glam::DVec3;

#[cfg(test)]
use super::shell_lists;
use super::slots::SlotTable;

/// A particle listed in a cell: its id and its shell centre. Laid out as four 8-byte
/// words, `[x, y, z, id]` (the id in the low half of the last), so that the rebuild's
/// lanes (`cell_lanes`) load a member as one 32-byte row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Member {
    pub centre: DVec3,
    pub id: u32,
    /// Zero: the lanes load the whole last word, and padding bytes would be undefined.
    pad: u32,
}

impl Member {
    pub fn new(centre: DVec3, id: u32) -> Member {
        Member { centre, id, pad: 0 }
    }
}

const _: () =
    assert!(std::mem::size_of::<Member>() == 32 && std::mem::offset_of!(Member, id) == 24);

/// A neighbour along one axis, as the cell scan adds it up: its part of the linear cell
/// index (coordinate times the axis's stride), of the image code (`(offset + 1)` times
/// 1, 3 or 9) and of the image shift.
#[derive(Clone, Copy, Debug, Default)]
struct AxisStep {
    offset: u32,
    code: u8,
    shift: f64,
}

/// The neighbours of one coordinate along an axis, in the order −1, 0, +1, those that
/// exist first (a bounded axis's outermost cells have two): the scan visits them without
/// a test for a missing one.
#[derive(Clone, Copy, Debug, Default)]
struct AxisSteps {
    steps: [AxisStep; 3],
    len: usize,
}

impl AxisSteps {
    #[inline(always)]
    fn as_slice(&self) -> &[AxisStep] {
        &self.steps[..self.len]
    }
}

/// A grid of cells over the whole region, numbered x fastest, with each cell's 27
/// neighbours (and the periodic image they lie in) tabled per axis.
#[derive(Clone, Debug)]
pub struct CellGrid {
    /// The cells along each axis.
    dims: [u32; 3],
    origin: DVec3,
    width: DVec3,
    periodic: [bool; 3],
    period: DVec3,
    members: SlotTable<Member>,
    nbr: [Vec<AxisSteps>; 3],
    /// Per cell: whether its 27 neighbours all lie in the same image (none across a
    /// periodic seam), so every list entry of a shell there has the same-image code.
    seamless: Vec<bool>,
}

impl CellGrid {
    /// A grid over `[origin, origin + extent)` with cells at least `min_width` wide.
    /// Periodic axes need at least three cells so the 27 neighbours are distinct.
    pub fn new(
        origin: DVec3,
        extent: DVec3,
        min_width: f64,
        periodic: [bool; 3],
    ) -> Result<Self, String> {
        let mut dims = [0u32; 3];
        let mut width = DVec3::ZERO;
        for a in 0..3 {
            // A hair of margin: a cell exactly σ wide would let round-off at a face hide a
            // partner two cells away.
            let n = ((extent[a] / (min_width * (1.0 + 1e-9))).floor() as u32).max(1);
            if periodic[a] && n < 3 {
                return Err(format!(
                    "periodic length {:.4} along axis {a} holds fewer than 3 cells of width {min_width}",
                    extent[a]
                ));
            }
            dims[a] = n;
            width[a] = extent[a] / n as f64;
        }
        let strides = [1, dims[0], dims[0] * dims[1]];
        let nbr: [Vec<AxisSteps>; 3] = std::array::from_fn(|a| {
            let n = dims[a] as i64;
            (0..n)
                .map(|k| {
                    let mut out = AxisSteps::default();
                    for d in [-1i64, 0, 1] {
                        // The neighbour's coordinate, and whether reaching it crosses the
                        // periodic seam (its members then carry the shift).
                        let j = k + d;
                        let crosses = !(0..n).contains(&j);
                        if crosses && !periodic[a] {
                            continue;
                        }
                        let image = if crosses { d } else { 0 };
                        out.steps[out.len] = AxisStep {
                            offset: j.rem_euclid(n) as u32 * strides[a],
                            code: ((image + 1) * [1, 3, 9][a]) as u8,
                            shift: image as f64 * extent[a],
                        };
                        out.len += 1;
                    }
                    out
                })
                .collect()
        });
        let ncell = dims.iter().map(|&d| d as usize).product::<usize>();
        let mut grid = CellGrid {
            dims,
            origin,
            width,
            periodic,
            period: extent,
            // Whole groups of four: the rebuild's lanes read a row's room in fours.
            members: SlotTable::new(ncell, 4),
            nbr,
            seamless: Vec::new(),
        };
        grid.seamless = (0..ncell as u32)
            .map(|c| {
                let k = grid.coords(c);
                (0..3).all(|a| {
                    grid.nbr[a][k[a] as usize]
                        .as_slice()
                        .iter()
                        .all(|s| s.shift == 0.0)
                })
            })
            .collect();
        Ok(grid)
    }

    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// Whether cell `c`'s 27 neighbours all lie in the same image: a shell centred there
    /// lists every partner with the same-image code (`shell_lists::SAME_IMAGE`), and its
    /// partners list it so (they are reached from it without a seam, and it from them).
    #[inline(always)]
    pub fn seamless(&self, c: u32) -> bool {
        self.seamless[c as usize]
    }

    pub fn n_cells(&self) -> usize {
        self.members.rows()
    }

    /// The rows of members (pinned while threads share them).
    pub(crate) fn table(&mut self) -> &mut SlotTable<Member> {
        &mut self.members
    }

    pub(crate) fn fullest(&self) -> u16 {
        self.members.fullest()
    }

    /// The most members the 27 cells around any cell can hold (room for a scan of them).
    #[inline(always)]
    pub fn neighbourhood_capacity(&self) -> usize {
        27 * self.row_room()
    }

    /// The room of every row (`for_each_neighbour_room_of`).
    #[inline(always)]
    pub fn row_room(&self) -> usize {
        self.members.row_capacity()
    }

    pub fn cell_width(&self) -> DVec3 {
        self.width
    }

    pub fn bytes(&self) -> usize {
        self.members.bytes()
    }

    #[inline(always)]
    pub fn coords(&self, c: u32) -> [u32; 3] {
        let nx = self.dims[0];
        let ny = self.dims[1];
        [c % nx, (c / nx) % ny, c / (nx * ny)]
    }

    #[inline(always)]
    fn linear(&self, k: [u32; 3]) -> u32 {
        k[0] + self.dims[0] * (k[1] + self.dims[1] * k[2])
    }

    /// The cell containing `pos` (clamped into the grid on bounded axes).
    pub fn cell_of(&self, pos: DVec3) -> u32 {
        let mut k = [0u32; 3];
        for a in 0..3 {
            // `as u32` truncates and saturates (negative and NaN give 0): a floor for the
            // values that matter, without a libm call on baseline x86-64.
            let f = (pos[a] - self.origin[a]) / self.width[a];
            k[a] = (f as u32).min(self.dims[a] - 1);
        }
        self.linear(k)
    }

    /// Faces of cell `c`; outer faces on bounded axes are at ±∞.
    #[inline(always)]
    pub fn bounds(&self, c: u32) -> (DVec3, DVec3) {
        let k = self.coords(c);
        let mut lo = DVec3::ZERO;
        let mut hi = DVec3::ZERO;
        for a in 0..3 {
            lo[a] = self.origin[a] + k[a] as f64 * self.width[a];
            hi[a] = self.origin[a] + (k[a] + 1) as f64 * self.width[a];
            if !self.periodic[a] {
                if k[a] == 0 {
                    lo[a] = f64::NEG_INFINITY;
                }
                if k[a] + 1 == self.dims[a] {
                    hi[a] = f64::INFINITY;
                }
            }
        }
        (lo, hi)
    }

    #[inline(always)]
    pub fn members(&self, c: u32) -> &[Member] {
        self.members.row(c)
    }

    pub fn insert(&mut self, c: u32, id: u32, centre: DVec3) {
        self.members.push(c, Member::new(centre, id));
    }

    pub fn remove(&mut self, c: u32, id: u32) {
        self.members
            .remove_where(c, |m| m.id == id, "particle not in its cell");
    }

    /// Whether cell `c` lists `id`.
    pub fn contains(&self, c: u32, id: u32) -> bool {
        self.members(c).iter().any(|m| m.id == id)
    }

    /// Move `id`'s shell centre within cell `c`.
    pub fn recentre(&mut self, c: u32, id: u32, centre: DVec3) {
        self.members.replace_where(
            c,
            |m| m.id == id,
            Member::new(centre, id),
            "particle not in its cell",
        );
    }

    /// Visit every member of the 27 cells around `c` with the image shift of its cell
    /// and that image's code (`(ix+1) + 3(iy+1) + 9(iz+1)` for offsets in periods).
    #[inline(always)]
    pub fn for_each_neighbour(&self, c: u32, mut f: impl FnMut(&Member, DVec3, u8)) {
        self.for_each_neighbour_row(c, |row, shift, code| {
            for m in row {
                f(m, shift, code);
            }
        });
    }

    /// Ask for the member rows of the 27 cells around `c` (large systems, where they are
    /// not in cache: the rows are then loaded together rather than one after another).
    #[inline(always)]
    pub fn prefetch_neighbourhood(&self, c: u32) {
        // The rows and their lengths, which the scan reads first.
        self.for_each_neighbour_cell(c, |cell, _, _| {
            super::prefetch(self.members.row_start(cell));
            super::prefetch(self.members.len_at(cell));
        });
    }

    /// The 27 cells' member rows, with each cell's image shift and code.
    #[inline(always)]
    fn for_each_neighbour_row(&self, c: u32, mut f: impl FnMut(&[Member], DVec3, u8)) {
        self.for_each_neighbour_row_of(c, |_, row, shift, code| f(row, shift, code));
    }

    /// The same with each cell's index: `f(cell, row, shift, code)`.
    #[inline(always)]
    pub fn for_each_neighbour_row_of(&self, c: u32, mut f: impl FnMut(u32, &[Member], DVec3, u8)) {
        self.for_each_neighbour_room_of(c, |cell, row, _, shift, code| f(cell, row, shift, code));
    }

    /// The same with each row's whole room beside it, `f(cell, row, room, shift, code)`:
    /// for scans that read a row in whole groups of four. A row's room is a multiple of
    /// four members (four at first, doubled as it grows).
    #[inline(always)]
    pub fn for_each_neighbour_room_of(
        &self,
        c: u32,
        mut f: impl FnMut(u32, &[Member], &[Member], DVec3, u8),
    ) {
        self.for_each_neighbour_cell(c, |cell, shift, code| {
            // SAFETY: `for_each_neighbour_cell` names cells of the grid only; a row's
            // length is within its room (`push` grows first).
            let (room, len) = unsafe { self.members.room_unchecked(cell) };
            f(
                cell,
                unsafe { room.get_unchecked(..len) },
                room,
                shift,
                code,
            )
        });
    }

    /// The 27 cells around `c` (fewer at a bounded axis's end), each with its image shift
    /// and code, in the order x fastest and −1, 0, +1 along each axis: `f(cell, shift,
    /// code)`. Every cell named is one of the grid's: `c` indexes the tables (checked),
    /// and their steps are coordinates below their axis's count.
    #[inline(always)]
    fn for_each_neighbour_cell(&self, c: u32, mut f: impl FnMut(u32, DVec3, u8)) {
        let k = self.coords(c);
        let (xs, ys, zs) = (
            self.nbr[0][k[0] as usize].as_slice(),
            self.nbr[1][k[1] as usize].as_slice(),
            self.nbr[2][k[2] as usize].as_slice(),
        );
        for z in zs {
            for y in ys {
                let (row, code_yz) = (z.offset + y.offset, z.code + y.code);
                for x in xs {
                    f(
                        row + x.offset,
                        DVec3::new(x.shift, y.shift, z.shift),
                        code_yz + x.code,
                    );
                }
            }
        }
    }

    /// Image shifts by code (see `for_each_neighbour`).
    pub fn image_shifts(&self) -> [DVec3; 27] {
        std::array::from_fn(|code| {
            let d = [
                (code % 3) as f64 - 1.0,
                ((code / 3) % 3) as f64 - 1.0,
                (code / 9) as f64 - 1.0,
            ];
            let mut s = DVec3::ZERO;
            for a in 0..3 {
                if self.periodic[a] {
                    s[a] = d[a] * self.period[a];
                }
            }
            s
        })
    }

    /// Wrap a position into the grid's periodic range (bounded axes unchanged).
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let (lo, l) = (self.origin[a], self.period[a]);
                // A particle leaves the period by less than one period between rebuilds;
                // the general formula is for positions read from files.
                if p[a] < lo {
                    p[a] += l;
                } else if p[a] >= lo + l {
                    p[a] -= l;
                }
                if !(lo..lo + l).contains(&p[a]) {
                    p[a] -= ((p[a] - lo) / l).floor() * l;
                    if p[a] >= lo + l {
                        p[a] = lo;
                    }
                }
            }
        }
        p
    }

    /// Minimum-image separation on periodic axes (each pair collision asks for one).
    ///
    /// Stored positions are wrapped, so a separation is at most about one period off: it
    /// is shifted by one period, which is exact for `|d| ≤ 2L` (Sterbenz) and equals
    /// `d − L·round(d/L)`; only a separation beyond 1.5 periods takes that slower general
    /// form (without SSE4.1 `round` is a library call). At exactly half a period both
    /// images are equally near.
    #[inline]
    pub fn min_image(&self, mut d: DVec3) -> DVec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.period[a];
                if d[a] >= 0.5 * l {
                    d[a] -= l;
                } else if d[a] <= -0.5 * l {
                    d[a] += l;
                }
                if d[a].abs() > 0.5 * l {
                    d[a] -= l * (d[a] / l).round();
                }
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_image_equals_the_rounding_form_bit_for_bit() {
        let l = 32.239_839_080_329_39;
        let g =
            CellGrid::new(DVec3::ZERO, DVec3::new(l, l, 7.0), 1.4, [true, true, false]).unwrap();
        let mut s = 0x9E37_79B9_7F4A_7C15_u64;
        for _ in 0..100_000 {
            let mut x = [0.0; 3];
            for v in &mut x {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                // Mostly within one period, some up to three periods off.
                *v = ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 6.0 * l;
            }
            let d = DVec3::from_array(x);
            let got = g.min_image(d);
            for a in 0..2 {
                let want = d[a] - l * (d[a] / l).round();
                // At exactly half a period either image is right.
                if want.abs() != 0.5 * l {
                    assert_eq!(got[a].to_bits(), want.to_bits(), "{d}");
                }
                assert!(got[a].abs() <= 0.5 * l);
            }
            assert_eq!(got.z, d.z, "the bounded axis is left alone");
        }
    }

    #[test]
    fn periodic_neighbours_are_27_distinct_with_shifts() {
        let mut g = CellGrid::new(DVec3::ZERO, DVec3::splat(3.5), 1.0, [true; 3]).unwrap();
        assert_eq!(g.dims(), [3, 3, 3]);
        for c in 0..27 {
            g.insert(c, c, DVec3::ZERO);
        }
        let shifts = g.image_shifts();
        let mut seen = vec![];
        g.for_each_neighbour(0, |m, s, code| {
            assert_eq!(shifts[code as usize], s);
            seen.push((m.id, s));
        });
        seen.sort_by_key(|x| x.0);
        assert_eq!(seen.len(), 27);
        assert!(seen.windows(2).all(|w| w[0].0 != w[1].0));
        // Cell 2 is at x-index 2, reached from cell 0 across the −x seam: shift −3.5.
        assert_eq!(seen[2].1, DVec3::new(-3.5, 0.0, 0.0));
    }

    /// A cell is seamless exactly when no neighbour of it carries a shift: on periodic
    /// axes its index is neither first nor last, bounded axes have no seam. So a grid
    /// has Π (nₐ − 2) over its periodic axes times Π nₐ over its bounded ones.
    #[test]
    fn seamless_cells_are_those_off_every_periodic_face() {
        for periodic in [[true; 3], [true, true, false], [false; 3]] {
            let mut g =
                CellGrid::new(DVec3::ZERO, DVec3::new(4.5, 6.5, 3.5), 1.0, periodic).unwrap();
            assert_eq!(g.dims(), [4, 6, 3]);
            let n = g.n_cells() as u32;
            for c in 0..n {
                g.insert(c, c, DVec3::ZERO);
            }
            let mut count = 0;
            for c in 0..n {
                let mut shifted = false;
                g.for_each_neighbour(c, |_, s, code| {
                    shifted |= s != DVec3::ZERO || code != shell_lists::SAME_IMAGE;
                });
                assert_eq!(g.seamless(c), !shifted, "cell {c} of {periodic:?}");
                count += g.seamless(c) as usize;
            }
            let want: usize = (0..3)
                .map(|a| g.dims()[a] as usize - if periodic[a] { 2 } else { 0 })
                .product();
            assert_eq!(count, want, "{periodic:?}");
        }
    }

    #[test]
    fn bounded_axes_have_infinite_outer_faces_and_no_wrap() {
        let g = CellGrid::new(
            DVec3::ZERO,
            DVec3::new(3.3, 3.3, 3.3),
            1.0,
            [true, true, false],
        )
        .unwrap();
        let c = g.cell_of(DVec3::new(2.5, 0.5, 0.5));
        let (lo, hi) = g.bounds(c);
        assert_eq!(lo.z, f64::NEG_INFINITY);
        assert!(hi.z.is_finite());
        assert_eq!(
            g.wrap(DVec3::new(3.4, -0.1, 7.0)),
            DVec3::new(3.4 - 3.3, 3.3 - 0.1, 7.0)
        );
        let mut n = 0;
        g.for_each_neighbour(g.cell_of(DVec3::new(0.5, 0.5, 0.5)), |_, _, _| n += 1);
        assert_eq!(n, 0);
    }

    #[test]
    fn full_cells_grow() {
        let mut g = CellGrid::new(DVec3::ZERO, DVec3::splat(3.3), 1.0, [true; 3]).unwrap();
        for id in 0..20 {
            g.insert(4, id, DVec3::splat(id as f64));
        }
        g.remove(4, 7);
        g.recentre(4, 8, DVec3::ONE);
        let m = g.members(4);
        assert_eq!(m.len(), 19);
        assert!(m.iter().all(|m| m.id != 7));
        assert!(m.iter().any(|m| m.id == 8 && m.centre == DVec3::ONE));
        assert!(m.iter().any(|m| m.id == 9 && m.centre == DVec3::splat(9.0)));
    }
}
