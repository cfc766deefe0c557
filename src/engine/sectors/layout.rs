//! How space is cut into sectors: which sector owns each cell of the global grid, and
//! which cells lie in the border zone, where another sector's events can reach.
//!
//! A sector owns the cells it is given. An event reads and writes only within one cell
//! of its particle's cell (a shell touches only shells of adjacent cells, and a rebuild
//! moves a shell into an adjacent cell, whose neighbours it then reads: `trace.rs` names
//! what each kind of event touches, and its test checks this reach). So an event of a
//! particle whose cell lies more than [`HALO`] = 2 cells from every other sector's cells
//! touches nothing another sector's events touch: the sector's interior. The rest is
//! the border zone.
//!
//! The cut depends on the system (its grid and its particles) and the number of sectors,
//! never on the thread count. Periodic scenes are cut by recursive bisection along their
//! longest periodic axis, at the load's median (Miller & Luding's sectors are ranges of
//! Morton-ordered cells; bisection gives the same boxes with fewer border cells). The
//! pan is cut into wedges about its axis, at quantiles of the load, because its flow
//! turns about that axis and its bed is uneven (equal angles are 1.5× out of balance in
//! the laboratory pan, `perf/sectors.md`).

/// Cells of reach around a sector's own cells: two events whose particles' cells are
/// more than this apart touch disjoint items.
pub const HALO: u32 = 2;

/// The most sectors a layout can have (the sectors that reach a cell are a 64-bit mask).
pub const MAX_SECTORS: usize = 64;

/// The cut of a grid into sectors.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub dims: [u32; 3],
    pub periodic: [bool; 3],
    /// The owning sector of each global cell.
    pub owner: Vec<u16>,
    /// Per global cell, the sectors other than its owner with a cell within [`HALO`]
    /// cells of it (none: the cell is in its owner's interior).
    pub reached_by: Vec<u64>,
    /// Sectors cut.
    pub count: usize,
    /// How the cut was made (`summary.json`).
    pub how: &'static str,
}

impl Layout {
    /// Cut a grid of `dims` cells into `count` sectors of equal load, `load` per global
    /// cell (particles, or events): bisection along periodic axes if there are any, else
    /// wedges about the vertical axis through the grid's middle.
    pub fn cut(dims: [u32; 3], periodic: [bool; 3], load: &[f64], count: usize) -> Layout {
        assert!((1..=MAX_SECTORS).contains(&count), "{count} sectors");
        let owner = if periodic.iter().any(|&p| p) {
            bisect(dims, periodic, load, count)
        } else {
            wedges(dims, load, count)
        };
        let how = if periodic.iter().any(|&p| p) {
            "bisection of the periodic axes by load"
        } else {
            "wedges about the vertical axis by load"
        };
        Layout::from_owner(dims, periodic, owner, count, how)
    }

    /// The layout of a given ownership: the reach that follows from it.
    pub fn from_owner(
        dims: [u32; 3],
        periodic: [bool; 3],
        owner: Vec<u16>,
        count: usize,
        how: &'static str,
    ) -> Layout {
        let n = owner.len();
        let mut reached_by = vec![0u64; n];
        let mut mask = vec![false; n];
        for s in 0..count as u16 {
            for (m, &o) in mask.iter_mut().zip(&owner) {
                *m = o == s;
            }
            let reach = dilate(&mask, dims, periodic, HALO);
            for c in 0..n {
                if reach[c] && owner[c] != s {
                    reached_by[c] |= 1 << s;
                }
            }
        }
        Layout {
            dims,
            periodic,
            owner,
            reached_by,
            count,
            how,
        }
    }

    /// The border zone (cells that another sector reaches) in pieces that no event can
    /// join: two zone cells belong to one piece when a chain of zone cells links them,
    /// each within `2 HALO` cells of the next. An event reads and writes only within
    /// `HALO` cells of its particle's cell, so events of different pieces touch disjoint
    /// items (the sector engine runs them at once, `sectors/threads.rs`). Returns each cell's piece
    /// (`None` outside the zone) and the number of pieces.
    pub fn zone_pieces(&self) -> (Vec<Option<u16>>, usize) {
        let n = self.owner.len();
        let zone: Vec<bool> = self.reached_by.iter().map(|&h| h != 0).collect();
        let mut piece = vec![None; n];
        let mut count = 0u16;
        for seed in 0..n {
            if !zone[seed] || piece[seed].is_some() {
                continue;
            }
            let mut mask = vec![false; n];
            mask[seed] = true;
            // Grow by the reach until no zone cell joins.
            loop {
                let grown = dilate(&mask, self.dims, self.periodic, 2 * HALO);
                let mut joined = false;
                for c in 0..n {
                    if grown[c] && zone[c] && !mask[c] {
                        mask[c] = true;
                        joined = true;
                    }
                }
                if !joined {
                    break;
                }
            }
            for c in 0..n {
                if mask[c] {
                    piece[c] = Some(count);
                }
            }
            count += 1;
        }
        (piece, count as usize)
    }

    /// The cells' coordinates from a global cell number.
    pub fn coords(&self, c: u32) -> [u32; 3] {
        let (nx, ny) = (self.dims[0], self.dims[1]);
        [c % nx, (c / nx) % ny, c / (nx * ny)]
    }
}

/// Global cell number of coordinates `k`.
fn linear(dims: [u32; 3], k: [u32; 3]) -> usize {
    (k[0] + dims[0] * (k[1] + dims[1] * k[2])) as usize
}

/// The cells within `r` cells (in each axis) of a marked cell.
fn dilate(mask: &[bool], dims: [u32; 3], periodic: [bool; 3], r: u32) -> Vec<bool> {
    let mut cur = mask.to_vec();
    for a in 0..3 {
        let n = dims[a] as i64;
        let mut next = cur.clone();
        for (c, _) in cur.iter().enumerate().filter(|(_, on)| **on) {
            let k = [
                c as u32 % dims[0],
                (c as u32 / dims[0]) % dims[1],
                c as u32 / (dims[0] * dims[1]),
            ];
            for d in -(r as i64)..=r as i64 {
                let j = k[a] as i64 + d;
                let j = if periodic[a] {
                    j.rem_euclid(n)
                } else if (0..n).contains(&j) {
                    j
                } else {
                    continue;
                };
                let mut kk = k;
                kk[a] = j as u32;
                next[linear(dims, kk)] = true;
            }
        }
        cur = next;
    }
    cur
}

/// Recursive bisection of the periodic axes: each box of cells is cut across its
/// longest periodic axis where the load splits in the ratio of the sectors on each side.
fn bisect(dims: [u32; 3], periodic: [bool; 3], load: &[f64], count: usize) -> Vec<u16> {
    let mut owner = vec![0u16; load.len()];
    let mut next = 0u16;
    cut_box(
        dims, periodic, load, [0; 3], dims, count, &mut next, &mut owner,
    );
    owner
}

#[allow(clippy::too_many_arguments)]
fn cut_box(
    dims: [u32; 3],
    periodic: [bool; 3],
    load: &[f64],
    lo: [u32; 3],
    hi: [u32; 3],
    count: usize,
    next: &mut u16,
    owner: &mut [u16],
) {
    let cells = |lo: [u32; 3], hi: [u32; 3]| {
        (lo[2]..hi[2]).flat_map(move |z| {
            (lo[1]..hi[1]).flat_map(move |y| (lo[0]..hi[0]).map(move |x| [x, y, z]))
        })
    };
    // The longest periodic axis that can still be cut (of equal ones, x). Cutting across
    // z instead, the slowest axis of the cells' numbering, would make a slab one run of
    // records; on the zones' threads its effect was within noise (perf/zones.md).
    let axis = (0..3)
        .filter(|&a| periodic[a] && hi[a] - lo[a] >= 2)
        .max_by_key(|&a| (hi[a] - lo[a], std::cmp::Reverse(a)));
    let Some(a) = axis.filter(|_| count > 1) else {
        let s = *next;
        *next += 1;
        for k in cells(lo, hi) {
            owner[linear(dims, k)] = s;
        }
        return;
    };
    let low = count / 2;
    let mut slabs = vec![0.0f64; (hi[a] - lo[a]) as usize];
    for k in cells(lo, hi) {
        // A little load in every cell, so that empty regions are cut by volume.
        slabs[(k[a] - lo[a]) as usize] += load[linear(dims, k)] + 1e-3;
    }
    let total: f64 = slabs.iter().sum();
    let want = total * low as f64 / count as f64;
    let (mut acc, mut cut) = (0.0, 1usize);
    for (k, w) in slabs.iter().enumerate() {
        if acc + 0.5 * w >= want {
            cut = k.max(1);
            break;
        }
        acc += w;
        cut = k + 1;
    }
    let cut = lo[a] + (cut.min(slabs.len() - 1)) as u32;
    let (mut hi_low, mut lo_high) = (hi, lo);
    hi_low[a] = cut;
    lo_high[a] = cut;
    cut_box(dims, periodic, load, lo, hi_low, low, next, owner);
    cut_box(dims, periodic, load, lo_high, hi, count - low, next, owner);
}

/// Wedges about the vertical axis through the grid's middle, each a range of angles that
/// holds an equal share of the load.
fn wedges(dims: [u32; 3], load: &[f64], count: usize) -> Vec<u16> {
    let (nx, ny) = (dims[0], dims[1]);
    let angle = |x: u32, y: u32| {
        let cx = x as f64 + 0.5 - 0.5 * nx as f64;
        let cy = y as f64 + 0.5 - 0.5 * ny as f64;
        cy.atan2(cx)
    };
    let mut columns: Vec<(f64, u32, u32, f64)> = Vec::with_capacity((nx * ny) as usize);
    for y in 0..ny {
        for x in 0..nx {
            let w: f64 = (0..dims[2])
                .map(|z| load[linear(dims, [x, y, z])] + 1e-3)
                .sum();
            columns.push((angle(x, y), x, y, w));
        }
    }
    columns.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.2, a.1).cmp(&(b.2, b.1))));
    let total: f64 = columns.iter().map(|c| c.3).sum();
    let mut owner = vec![0u16; load.len()];
    let mut acc = 0.0;
    for &(_, x, y, w) in &columns {
        let s = (((acc + 0.5 * w) / total * count as f64) as usize).min(count - 1) as u16;
        acc += w;
        for z in 0..dims[2] {
            owner[linear(dims, [x, y, z])] = s;
        }
    }
    owner
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_balances_and_the_reach_is_two_cells_deep() {
        let dims = [12, 12, 12];
        let load = vec![1.0; 12 * 12 * 12];
        let l = Layout::cut(dims, [true; 3], &load, 2);
        let share = l.owner.iter().filter(|&&o| o == 0).count();
        assert_eq!(share, 6 * 12 * 12, "two slabs of six");
        // Slab 0 is x in 0..6: it reaches x in 6..8 and, across the seam, 10..12.
        for x in 0..12u32 {
            let c = linear(dims, [x, 3, 4]);
            let held = l.reached_by[c] & 1 != 0;
            assert_eq!(
                held,
                (6..8).contains(&x) || (10..12).contains(&x),
                "x = {x}"
            );
        }
    }

    #[test]
    fn the_zone_falls_into_pieces_only_beyond_an_event_reach() {
        // Two slabs of 12: seams at x = 0 and 12, zones x in 10..14 and 22..26 (mod 24),
        // 9 cells apart: two pieces. Slabs of 6: zones 3 cells apart, one piece.
        let whole = |nx: u32| {
            let dims = [nx, 8, 8];
            let load = vec![1.0; (nx * 64) as usize];
            let l = Layout::cut(dims, [true; 3], &load, 2);
            let (piece, count) = l.zone_pieces();
            (l, piece, count)
        };
        let (l, piece, count) = whole(24);
        assert_eq!(count, 2);
        for x in 0..24u32 {
            let p = piece[linear(l.dims, [x, 3, 5])];
            let seam = if (10..14).contains(&x) {
                Some(0)
            } else if !(2..22).contains(&x) {
                Some(1)
            } else {
                None
            };
            assert_eq!(p.is_some(), seam.is_some(), "x = {x}");
            if seam == Some(1) {
                assert_ne!(
                    p,
                    piece[linear(l.dims, [12, 0, 0])],
                    "x = {x}: the other seam"
                );
            }
        }
        assert_eq!(whole(12).2, 1);
    }

    #[test]
    fn wedges_split_the_load_not_the_angle() {
        let dims = [20, 20, 4];
        // All the load in the half x < 10: two wedges must both lie there.
        let load: Vec<f64> = (0..20 * 20 * 4)
            .map(|c| if c % 20 < 10 { 1.0 } else { 0.0 })
            .collect();
        let l = Layout::cut(dims, [false; 3], &load, 2);
        let mut per = [0.0; 2];
        for (c, &o) in l.owner.iter().enumerate() {
            per[o as usize] += load[c];
        }
        assert!((per[0] - per[1]).abs() <= 0.1 * per[0], "{per:?}");
    }
}
