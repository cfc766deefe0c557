//! LAMMPS `dump custom` text frames (`id type x y z vx vy vz omegax omegay omegaz
//! radius`, with `ITEM: TIME`), which LAMMPS tools and OVITO read as they read LAMMPS's own.

use std::fmt::Write as _;

use glam::DVec3;

use super::xyz::FrameCell;
use crate::state::State;

/// One frame: `step` is the frame's number, ids count from 1 as in LAMMPS, every sphere
/// has type 1. The box is the scene's cell (`pp` on its periodic axes), and on the axes
/// without one the particles' bounding box (`ff`).
pub fn frame(states: &[State], cell: &FrameCell, time: f64, step: u64) -> String {
    let radius = cell.radius;
    let (mut lo, mut hi) = states.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), s| (lo.min(s.pos - radius), hi.max(s.pos + radius)),
    );
    if states.is_empty() {
        (lo, hi) = (DVec3::ZERO, DVec3::ZERO);
    }
    let mut flags = ["ff"; 3];
    if let Some(l) = cell.lattice {
        for a in 0..3 {
            if cell.pbc[a] {
                (lo[a], hi[a], flags[a]) = (0.0, l[a], "pp");
            }
        }
    }
    let mut out = String::with_capacity(states.len() * 200 + 256);
    let _ = write!(
        out,
        "ITEM: TIMESTEP\n{step}\nITEM: TIME\n{time:?}\nITEM: NUMBER OF ATOMS\n{}\n\
         ITEM: BOX BOUNDS {} {} {}\n{:?} {:?}\n{:?} {:?}\n{:?} {:?}\n\
         ITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius\n",
        states.len(),
        flags[0],
        flags[1],
        flags[2],
        lo.x,
        hi.x,
        lo.y,
        hi.y,
        lo.z,
        hi.z
    );
    for (i, s) in states.iter().enumerate() {
        let (p, v, w) = (s.pos, s.vel, s.spin);
        let _ = writeln!(
            out,
            "{} 1 {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {radius:?}",
            i + 1,
            p.x,
            p.y,
            p.z,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    out
}
