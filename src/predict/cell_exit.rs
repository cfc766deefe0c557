//! Time at which a particle leaves its cell.
//!
//! Cells are axis-aligned boxes `[lo, hi)`; an unbounded face (`±∞`) is never crossed,
//! which is how the outermost layer of a non-periodic grid holds particles that fly
//! beyond it. Along each axis the exit time is a single division (linear motion), exact
//! to half an ulp of the distance over speed; a position a round-off outside its cell
//! gives a slightly negative offset, clamped to zero.

use glam::DVec3;

use super::pick;

/// The earliest face crossing: offset, and direction code `2·axis + (1 if towards +)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellExit {
    pub dt: f64,
    pub dir: u8,
}

/// Exit along one axis for linear motion. Returns `(offset, towards_plus)`: through the
/// face ahead, `((face − x) / v).max(0)`, or never for `v = 0` (or NaN). Written without
/// branches (the signs are coin tosses; cachegrind counted 2.4 mispredicted branches an
/// event in the cell exits, of about 30): the face is picked, the quotient formed
/// whatever `v` (a quotient by zero is discarded), and the result picked; its bits are
/// those of the branch taken.
#[inline(always)]
fn axis_exit(x: f64, v: f64, lo: f64, hi: f64) -> (f64, bool) {
    let plus = v > 0.0;
    let moving = plus | (v < 0.0);
    let t = ((pick(plus, hi, lo) - x) / v).max(0.0);
    (pick(moving, t, f64::INFINITY), plus)
}

/// The earliest of the three axis exits, with its direction code (of equal times the
/// first axis), by picks rather than branches.
#[inline(always)]
fn earliest_face(x: (f64, bool), y: (f64, bool), z: (f64, bool)) -> CellExit {
    let y_first = y.0 < x.0;
    let dt = pick(y_first, y.0, x.0);
    let dir = if y_first { 2 + y.1 as u8 } else { x.1 as u8 };
    let z_first = z.0 < dt;
    CellExit {
        dt: pick(z_first, z.0, dt),
        dir: if z_first { 4 + z.1 as u8 } else { dir },
    }
}

/// Exit of a cell under straight-line motion.
#[inline(always)]
pub fn exit_linear(pos: DVec3, vel: DVec3, lo: DVec3, hi: DVec3) -> CellExit {
    let (tx, px) = axis_exit(pos.x, vel.x, lo.x, hi.x);
    let (ty, py) = axis_exit(pos.y, vel.y, lo.y, hi.y);
    let (tz, pz) = axis_exit(pos.z, vel.z, lo.z, hi.z);
    earliest_face((tx, px), (ty, py), (tz, pz))
}

/// Offset at which `z(t) = z + v t − g t²/2` first leaves `[lo, hi)` (g > 0), and whether
/// through the top. Both roots are written without cancellation: the top face at
/// `2(hi − z)/(v + √(v² − 2g(hi − z)))`, reached only if the apex `z + v²/2g` gets there;
/// the bottom face at `(v + s)/g` for `v ≥ 0` and `2(z − lo)/(s − v)` for `v < 0`, with
/// `s = √(v² + 2g(z − lo))`. Near the apex `v² − 2g(hi − z)` is a difference of nearly
/// equal terms, so a grazing top crossing may be found or missed by a round-off: the
/// error is of the order of ulps of the apex height, which neighbour shells absorb (a
/// shell exit only re-centres the shell; see `engine::shell_lists::SHELL_MARGIN`).
#[inline(always)]
pub fn exit_vertical(z: f64, v: f64, g: f64, lo: f64, hi: f64) -> (f64, bool) {
    let up = hi - z;
    let top = if v > 0.0 && hi.is_finite() {
        if up <= 0.0 {
            0.0
        } else {
            let disc = v * v - 2.0 * g * up;
            if disc >= 0.0 {
                2.0 * up / (v + disc.sqrt())
            } else {
                f64::INFINITY
            }
        }
    } else {
        f64::INFINITY
    };
    let down = z - lo;
    let bottom = if !lo.is_finite() {
        f64::INFINITY
    } else if down <= 0.0 {
        0.0 // a round-off below the face: leave now
    } else {
        let s = (v * v + 2.0 * g * down).sqrt();
        if v >= 0.0 {
            (v + s) / g
        } else {
            2.0 * down / (s - v)
        }
    };
    if top <= bottom {
        (top, true)
    } else {
        (bottom, false)
    }
}

/// Exit of a box under gravity along −z: linear in x and y, parabolic in z.
#[inline(always)]
pub fn exit_gravity(pos: DVec3, vel: DVec3, g: f64, lo: DVec3, hi: DVec3) -> CellExit {
    let (tx, px) = axis_exit(pos.x, vel.x, lo.x, hi.x);
    let (ty, py) = axis_exit(pos.y, vel.y, lo.y, hi.y);
    let (tz, pz) = exit_vertical(pos.z, vel.z, g, lo.z, hi.z);
    earliest_face((tx, px), (ty, py), (tz, pz))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The exit along one axis by branches, as it was written before the picks: the
    /// oracle of `the_picks_are_the_branches_bit_for_bit`.
    fn axis_exit_branches(x: f64, v: f64, lo: f64, hi: f64) -> (f64, bool) {
        if v > 0.0 {
            (((hi - x) / v).max(0.0), true)
        } else if v < 0.0 {
            (((lo - x) / v).max(0.0), false)
        } else {
            (f64::INFINITY, false)
        }
    }

    fn earliest_face_branches(x: (f64, bool), y: (f64, bool), z: (f64, bool)) -> CellExit {
        let mut best = CellExit {
            dt: x.0,
            dir: x.1 as u8,
        };
        if y.0 < best.dt {
            best = CellExit {
                dt: y.0,
                dir: 2 + y.1 as u8,
            };
        }
        if z.0 < best.dt {
            best = CellExit {
                dt: z.0,
                dir: 4 + z.1 as u8,
            };
        }
        best
    }

    /// A velocity component: at random, or one of the cases a branch would tell apart
    /// (both zeros, the smallest subnormal, a NaN, infinities).
    fn speed() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -3.0..3.0f64,
            1 => prop::sample::select(vec![
                0.0,
                -0.0,
                f64::from_bits(1),
                -f64::from_bits(1),
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                1e300,
            ]),
        ]
    }

    /// A position in `[lo, hi)` of a unit cell, on a face, or a round-off outside it.
    fn place() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => 0.0..1.0f64,
            1 => prop::sample::select(vec![0.0, -0.0, 1.0, 1.0 + 1e-16, -1e-300, 0.5]),
        ]
    }

    /// A cell's bounds along an axis: the unit cell, or one face unbounded.
    fn bounds() -> impl Strategy<Value = (f64, f64)> {
        prop::sample::select(vec![
            (0.0, 1.0),
            (0.0, f64::INFINITY),
            (f64::NEG_INFINITY, 1.0),
            (f64::NEG_INFINITY, f64::INFINITY),
        ])
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// The exits by picks are the exits by branches, to the bit and the face: each
        /// axis alone, and the earliest of three (whose ties go to the first axis; equal
        /// times come from equal components).
        #[test]
        fn the_picks_are_the_branches_bit_for_bit(
            x in prop::array::uniform3(place()),
            v in prop::array::uniform3(speed()),
            b in prop::array::uniform3(bounds()),
            copy in 0..3usize,
        ) {
            let (mut x, mut v, mut b) = (x, v, b);
            // Ties on purpose: an axis a copy of the one before it (0: none).
            if copy > 0 {
                (x[copy], v[copy], b[copy]) = (x[copy - 1], v[copy - 1], b[copy - 1]);
            }
            let picks: Vec<(f64, bool)> =
                (0..3).map(|k| axis_exit(x[k], v[k], b[k].0, b[k].1)).collect();
            let branches: Vec<(f64, bool)> =
                (0..3).map(|k| axis_exit_branches(x[k], v[k], b[k].0, b[k].1)).collect();
            for (p, q) in picks.iter().zip(&branches) {
                prop_assert_eq!((p.0.to_bits(), p.1), (q.0.to_bits(), q.1));
            }
            let e = earliest_face(branches[0], branches[1], branches[2]);
            let f = earliest_face_branches(branches[0], branches[1], branches[2]);
            prop_assert_eq!((e.dt.to_bits(), e.dir), (f.dt.to_bits(), f.dir));
            let (lo, hi) = (
                DVec3::new(b[0].0, b[1].0, b[2].0),
                DVec3::new(b[0].1, b[1].1, b[2].1),
            );
            let e = exit_linear(DVec3::from_array(x), DVec3::from_array(v), lo, hi);
            prop_assert_eq!((e.dt.to_bits(), e.dir), (f.dt.to_bits(), f.dir));
        }
    }

    #[test]
    fn picks_earliest_face() {
        let e = exit_linear(
            DVec3::new(0.5, 0.5, 0.5),
            DVec3::new(1.0, -2.0, 0.0),
            DVec3::ZERO,
            DVec3::ONE,
        );
        assert_eq!(e.dir, 2); // −y face
        assert_eq!(e.dt, 0.25);
    }

    #[test]
    fn unbounded_face_is_never_crossed() {
        let e = exit_linear(
            DVec3::new(0.5, 0.5, 0.5),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::ZERO,
            DVec3::new(1.0, 1.0, f64::INFINITY),
        );
        assert_eq!(e.dt, f64::INFINITY);
    }

    /// The parabola at the returned time sits on the face, to round-off.
    #[test]
    fn parabolic_exits_land_on_the_face() {
        let g = 9.81;
        for (z, v) in [
            (0.5, 3.0),
            (0.5, 0.1),
            (0.5, -2.0),
            (0.999, 1e-3),
            (0.0001, -1e-6),
            (0.5, 0.0),
        ] {
            let (t, up) = exit_vertical(z, v, g, 0.0, 1.0);
            let zt = z + v * t - 0.5 * g * t * t;
            let face = if up { 1.0 } else { 0.0 };
            assert!(
                (zt - face).abs() < 1e-13,
                "z = {z}, v = {v}: z(t) = {zt}, face {face}"
            );
            // No earlier crossing: the path stays inside before t.
            for k in 1..1000 {
                let s = t * k as f64 / 1000.0;
                let zs = z + v * s - 0.5 * g * s * s;
                assert!((-1e-13..=1.0 + 1e-13).contains(&zs));
            }
        }
        // Apex just below the top face: it falls back to the bottom instead.
        let v = (2.0 * g * 0.5).sqrt() * (1.0 - 1e-9);
        assert!(!exit_vertical(0.5, v, g, 0.0, 1.0).1);
        // Unbounded top layer.
        assert!(!exit_vertical(0.5, 100.0, g, 0.0, f64::INFINITY).1);
    }

    #[test]
    fn outside_by_roundoff_exits_now() {
        let e = exit_linear(
            DVec3::new(1.0 + 1e-16, 0.5, 0.5),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::ZERO,
            DVec3::ONE,
        );
        assert_eq!(e.dt, 0.0);
        assert_eq!(e.dir, 1);
    }
}
