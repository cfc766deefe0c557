//! LAMMPS `dump custom` text frames (`id type x y z vx vy vz omegax omegay omegaz
//! radius`, with `ITEM: TIME`), which LAMMPS tools and OVITO read as they read LAMMPS's own.

use std::fmt::Write as _;

use glam::DVec3;

use crate::engine::State;

/// One frame: `step` is the frame's number, ids count from 1 as in LAMMPS, every sphere
/// has type 1, and the box is the particles' bounding box (the pan is not periodic).
pub fn frame(states: &[State], radius: f64, time: f64, step: u64) -> String {
    let (lo, hi) = states.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), s| (lo.min(s.pos - radius), hi.max(s.pos + radius)),
    );
    let (lo, hi) = if states.is_empty() {
        (DVec3::ZERO, DVec3::ZERO)
    } else {
        (lo, hi)
    };
    let mut out = String::with_capacity(states.len() * 200 + 256);
    let _ = write!(
        out,
        "ITEM: TIMESTEP\n{step}\nITEM: TIME\n{time:?}\nITEM: NUMBER OF ATOMS\n{}\n\
         ITEM: BOX BOUNDS ff ff ff\n{:?} {:?}\n{:?} {:?}\n{:?} {:?}\n\
         ITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius\n",
        states.len(),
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
