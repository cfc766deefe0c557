//! Time at which a particle leaves its cell.
//!
//! Cells are axis-aligned boxes `[lo, hi)`; an unbounded face (`±∞`) is never crossed,
//! which is how the outermost layer of a non-periodic grid holds particles that fly
//! beyond it. Along each axis the exit time is a single division (linear motion), exact
//! to half an ulp of the distance over speed; a position a round-off outside its cell
//! gives a slightly negative offset, clamped to zero.

use glam::DVec3;

/// The earliest face crossing: offset, and direction code `2·axis + (1 if towards +)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellExit {
    pub dt: f64,
    pub dir: u8,
}

/// Exit along one axis for linear motion. Returns `(offset, towards_plus)`.
#[inline(always)]
fn axis_exit(x: f64, v: f64, lo: f64, hi: f64) -> (f64, bool) {
    if v > 0.0 {
        (((hi - x) / v).max(0.0), true)
    } else if v < 0.0 {
        (((lo - x) / v).max(0.0), false)
    } else {
        (f64::INFINITY, false)
    }
}

/// Exit of a cell under straight-line motion.
#[inline(always)]
pub fn exit_linear(pos: DVec3, vel: DVec3, lo: DVec3, hi: DVec3) -> CellExit {
    let (tx, px) = axis_exit(pos.x, vel.x, lo.x, hi.x);
    let (ty, py) = axis_exit(pos.y, vel.y, lo.y, hi.y);
    let (tz, pz) = axis_exit(pos.z, vel.z, lo.z, hi.z);
    let mut best = CellExit {
        dt: tx,
        dir: px as u8,
    };
    if ty < best.dt {
        best = CellExit {
            dt: ty,
            dir: 2 + py as u8,
        };
    }
    if tz < best.dt {
        best = CellExit {
            dt: tz,
            dir: 4 + pz as u8,
        };
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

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
