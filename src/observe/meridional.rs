//! The azimuthally averaged flow in the pan's r–z plane (`run.stream_function`): on
//! annular cells of σ/2 × σ/2 about the pan's axis (distance ρ from the centre c(t),
//! height ζ = n·(r − c) above the bottom), block by block, the sums over samples of the
//! spheres' radial and vertical velocities in the pan's frame: u = v − c',
//! `u_ρ = u·ρ̂`, `u_ζ = dζ/dt = n·u + n'·(r − c)`.
//!
//! A cell's sum over spheres of u_ρ per sample, over Δρ, is exactly the particle flux
//! through the part of the cylinder at the cell's centre radius that the cell spans
//! (its volume is 2πρΔρΔζ): `analysis::waves::stream` sums it up from the bottom into the
//! stream function.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::state::State;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Meridional {
    /// Cell size (σ/2), radial and vertical cell counts.
    pub cell: f64,
    pub nr: usize,
    pub nz: usize,
    /// The current block: per cell, Σ u_ρ, Σ u_ζ and the count, over its samples.
    acc: Vec<[f64; 3]>,
    in_block: u64,
    /// Each finished block's sums per sample, `[block][cell][u_ρ, u_ζ, count]`; cell
    /// `k·nr + i` is radial cell i, vertical cell k.
    pub blocks: Vec<Vec<[f64; 3]>>,
}

impl Meridional {
    /// Cells out to `radius` and up to `height` above the bottom.
    pub fn new(sigma: f64, radius: f64, height: f64) -> Self {
        let cell = 0.5 * sigma;
        let (nr, nz) = (
            (radius / cell).ceil() as usize,
            (height / cell).ceil() as usize,
        );
        Meridional {
            cell,
            nr,
            nz,
            acc: vec![[0.0; 3]; nr * nz],
            in_block: 0,
            blocks: Vec::new(),
        }
    }

    /// One sample: the bottom's normal `n`, its rate `dn`, the centre `c` and its
    /// velocity `dc`.
    pub fn add(&mut self, states: &[State], (n, dn): (DVec3, DVec3), (c, dc): (DVec3, DVec3)) {
        for s in states {
            let d = s.pos - c;
            let rho = d.truncate().length();
            let zeta = n.dot(d);
            let (i, k) = ((rho / self.cell).floor(), (zeta / self.cell).floor());
            if rho == 0.0 || i >= self.nr as f64 || k < 0.0 || k >= self.nz as f64 {
                continue;
            }
            let u = s.vel - dc;
            let rhat = DVec3::new(d.x / rho, d.y / rho, 0.0);
            let a = &mut self.acc[k as usize * self.nr + i as usize];
            a[0] += u.dot(rhat);
            a[1] += n.dot(u) + dn.dot(d);
            a[2] += 1.0;
        }
        self.in_block += 1;
    }

    /// Close the current block.
    pub fn end_block(&mut self) {
        let m = self.in_block.max(1) as f64;
        self.blocks
            .push(self.acc.iter().map(|a| a.map(|x| x / m)).collect());
        self.acc.iter_mut().for_each(|a| *a = [0.0; 3]);
        self.in_block = 0;
    }
}
