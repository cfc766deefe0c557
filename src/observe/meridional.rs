//! The azimuthally averaged flow in the pan's r–z plane (`run.stream_function`): on
//! annular cells of σ/2 × σ/2 about the pan's axis (distance ρ from the centre c(t),
//! height ζ = n·(r − c) above the bottom), block by block, the sums over samples of the
//! spheres' radial and vertical velocities in the pan's frame: u = v − c',
//! `u_ρ = u·ρ̂`, `u_ζ = dζ/dt = n·u + n'·(r − c)`.
//!
//! A cell's sum over spheres of u_ρ per sample, over Δρ, is the particle flux through
//! the part of the cylinders in it that the cell spans, averaged over its radii:
//! `analysis::waves::stream` sums it up from the bottom into the stream function. The
//! same sums weighted by where each sphere sits in its cell (the share of the cell above
//! it, outside it) give the cell's average of Ψ from the radial flux and from the
//! vertical flux exactly, so the two can be checked against each other (a layered bed
//! makes fluxes jump within a cell, which any interpolation would miss).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::state::State;

/// Per cell: Σ u_ρ, Σ u_ζ, the count, Σ u_ρ w_ζ and Σ u_ζ w_ρ, where w_ζ is the share of
/// the cell's height above the sphere and w_ρ the share of its width outside it.
pub const SUMS: usize = 5;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Meridional {
    /// Cell size (σ/2), radial and vertical cell counts.
    pub cell: f64,
    pub nr: usize,
    pub nz: usize,
    /// The current block: per cell, the sums of [`SUMS`] over its samples.
    acc: Vec<[f64; SUMS]>,
    in_block: u64,
    /// Each finished block's sums per sample, `[block][cell][sum]`; cell `k·nr + i` is
    /// radial cell i, vertical cell k.
    pub blocks: Vec<Vec<[f64; SUMS]>>,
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
            acc: vec![[0.0; SUMS]; nr * nz],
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
            let (u_rho, u_zeta) = (u.dot(rhat), n.dot(u) + dn.dot(d));
            a[0] += u_rho;
            a[1] += u_zeta;
            a[2] += 1.0;
            a[3] += u_rho * (k + 1.0 - zeta / self.cell);
            a[4] += u_zeta * (i + 1.0 - rho / self.cell);
        }
        self.in_block += 1;
    }

    /// Close the current block.
    pub fn end_block(&mut self) {
        let m = self.in_block.max(1) as f64;
        self.blocks
            .push(self.acc.iter().map(|a| a.map(|x| x / m)).collect());
        self.acc.iter_mut().for_each(|a| *a = [0.0; SUMS]);
        self.in_block = 0;
    }
}
