//! Time-averaged maps of the pan (Figs. 2, 5 and 6 of the paper).
//!
//! - [`VelocityField`]: mean velocity on σ-sized cells, in the layer nearest the bottom
//!   (top view, centre heights below 1.5σ above the bottom plane) and in the vertical
//!   plane through the pan centre (|y − c_y| < σ/2; horizontal position against height
//!   above the bottom). Positions are taken relative to the pan centre c(t), velocities in
//!   the lab frame.
//! - [`BottomMap`]: momentum given to the bottom per σ² square per second, in the frame
//!   rotating with ωt (the snapshot at time t is turned by −ωt about the pan centre, so
//!   the direction θ = ωt lies along +x), and the direction θ₀ of the zone of contact:
//!   the phase of the first angular harmonic of the momentum transfer,
//!   `arg Σ |Δp| e^{iθ}`. Eq. 11 predicts θ₀ = −α_xz − 90° in this frame.

use glam::{DVec2, DVec3};
use serde_json::{Value, json};

use crate::io::vtk::Image;
use crate::state::State;

/// Sums of velocity components and counts on a regular 2-d grid.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct Grid {
    origin: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    sum: Vec<DVec2>,
    count: Vec<u64>,
}

impl Grid {
    fn new(origin: DVec2, cell: f64, nx: usize, ny: usize) -> Self {
        Grid {
            origin,
            cell,
            nx,
            ny,
            sum: vec![DVec2::ZERO; nx * ny],
            count: vec![0; nx * ny],
        }
    }

    fn add(&mut self, at: DVec2, v: DVec2) {
        let k = ((at - self.origin) / self.cell).floor();
        if k.x >= 0.0 && k.y >= 0.0 && (k.x as usize) < self.nx && (k.y as usize) < self.ny {
            let i = k.y as usize * self.nx + k.x as usize;
            self.sum[i] += v;
            self.count[i] += 1;
        }
    }

    /// The grid as a VTK image whose cells carry the first `components` of
    /// `value(sum, count)` as `name` and the count as `count_name`; `vertical` lays the
    /// grid's second axis along z (a vertical plane through the axis) instead of y.
    fn image(
        &self,
        vertical: bool,
        (name, components): (&str, usize),
        count_name: &str,
        value: impl Fn(DVec2, u64) -> DVec3,
    ) -> Image {
        let mut v = Vec::with_capacity(components * self.sum.len());
        for (&s, &c) in self.sum.iter().zip(&self.count) {
            v.extend_from_slice(&value(s, c).to_array()[..components]);
        }
        let (origin, dims) = if vertical {
            (
                DVec3::new(self.origin.x, -0.5 * self.cell, self.origin.y),
                [self.nx, 1, self.ny],
            )
        } else {
            (self.origin.extend(0.0), [self.nx, self.ny, 1])
        };
        Image {
            origin,
            spacing: self.cell,
            dims,
            arrays: vec![
                (name.to_string(), components, v),
                (
                    count_name.to_string(),
                    1,
                    self.count.iter().map(|&c| c as f64).collect(),
                ),
            ],
        }
    }

    /// Cell means where at least `min_count` samples fell, as JSON (metres, m/s).
    fn to_json(&self, min_count: u64) -> Value {
        let cells: Vec<Value> = (0..self.nx * self.ny)
            .filter(|&i| self.count[i] >= min_count)
            .map(|i| {
                let (ix, iy) = (i % self.nx, i / self.nx);
                let c = self.origin + (DVec2::new(ix as f64, iy as f64) + 0.5) * self.cell;
                let m = self.sum[i] / self.count[i] as f64;
                json!([c.x, c.y, m.x, m.y, self.count[i]])
            })
            .collect();
        json!({
            "cell": self.cell,
            "columns": ["x", "y", "vx", "vy", "samples"],
            "cells": cells,
        })
    }
}

/// Velocity fields of the bottom layer and the central vertical plane.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct VelocityField {
    sigma: f64,
    bottom: Grid,
    plane: Grid,
    pub snapshots: u64,
}

impl VelocityField {
    /// Grids for a pan of radius `reach` (radius plus orbit) and bed height up to `top`.
    pub fn new(sigma: f64, reach: f64, top: f64) -> Self {
        let n = (2.0 * reach / sigma).ceil() as usize;
        let nz = (top / sigma).ceil().max(1.0) as usize;
        VelocityField {
            sigma,
            bottom: Grid::new(DVec2::splat(-0.5 * n as f64 * sigma), sigma, n, n),
            plane: Grid::new(DVec2::new(-0.5 * n as f64 * sigma, 0.0), sigma, n, nz),
            snapshots: 0,
        }
    }

    /// Add one snapshot: `centre` is the pan centre, `normal` the bottom normal.
    pub fn add(&mut self, states: &[State], centre: DVec3, normal: DVec3) {
        for s in states {
            let d = s.pos - centre;
            let height = normal.dot(d);
            if height < 1.5 * self.sigma {
                self.bottom.add(d.truncate(), s.vel.truncate());
            }
            if d.y.abs() < 0.5 * self.sigma {
                self.plane
                    .add(DVec2::new(d.x, height), DVec2::new(s.vel.x, s.vel.z));
            }
        }
        self.snapshots += 1;
    }

    /// The bottom layer (x, y) and the vertical plane (x, z) as VTK images of the mean
    /// velocity (m/s), with the samples per cell; cells under 10 samples read 0.
    pub fn to_vtk(&self) -> [(&'static str, Image); 2] {
        // A cell mean from fewer than 10 samples is noise, not flow.
        let mean = |s: DVec2, c: u64| if c >= 10 { s / c as f64 } else { DVec2::ZERO };
        [
            (
                "velocity_bottom_layer.vti",
                self.bottom
                    .image(false, ("velocity", 3), "samples", |s, c| {
                        mean(s, c).extend(0.0)
                    }),
            ),
            (
                "velocity_vertical_plane.vti",
                self.plane.image(true, ("velocity", 3), "samples", |s, c| {
                    let m = mean(s, c);
                    DVec3::new(m.x, 0.0, m.y)
                }),
            ),
        ]
    }

    pub fn to_json(&self) -> Value {
        // A cell mean from fewer than 10 samples is noise, not flow.
        json!({
            "snapshots": self.snapshots,
            "bottom_layer": self.bottom.to_json(10),
            "vertical_plane": self.plane.to_json(10),
        })
    }
}

/// Momentum transfer to the bottom in the frame rotating with ωt.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct BottomMap {
    grid: Grid,
    omega: f64,
    alpha_deg: f64,
    /// Σ |Δp| e^{iθ} over the hits of each finished block of the run, as (cos, sin) sums,
    /// and over the current block.
    blocks: Vec<DVec2>,
    block: DVec2,
    total: f64,
    hits: u64,
}

impl BottomMap {
    pub fn new(sigma: f64, reach: f64, omega: f64, alpha_deg: f64) -> Self {
        let n = (2.0 * reach / sigma).ceil() as usize;
        BottomMap {
            grid: Grid::new(DVec2::splat(-0.5 * n as f64 * sigma), sigma, n, n),
            omega,
            alpha_deg,
            blocks: Vec::new(),
            block: DVec2::ZERO,
            total: 0.0,
            hits: 0,
        }
    }

    /// One bottom hit at time `t`, point `at` relative to the pan centre, momentum change
    /// `dp` (kg m/s, magnitude).
    pub fn add(&mut self, t: f64, at: DVec3, dp: f64) {
        let (s, c) = (-self.omega * t).sin_cos();
        let q = DVec2::new(c * at.x - s * at.y, s * at.x + c * at.y);
        // The grid's x component carries |Δp|; y is unused (0).
        self.grid.add(q, DVec2::new(dp, 0.0));
        let len = q.length();
        if len > 0.0 {
            self.block += dp * q / len;
        }
        self.total += dp;
        self.hits += 1;
    }

    /// Close a block of the run (the flow's error blocks), for θ₀'s standard error.
    pub fn end_block(&mut self) {
        self.blocks.push(std::mem::take(&mut self.block));
    }

    /// Standard error of θ₀ (degrees) from the spread of the blocks' directions about
    /// the whole run's; NaN with fewer than two blocks.
    pub fn theta0_stderr_deg(&self) -> f64 {
        let n = self.blocks.len();
        if n < 2 {
            return f64::NAN;
        }
        let mean = self.theta0_deg();
        let var = self
            .blocks
            .iter()
            .map(|b| {
                let d = super::angle::phase_difference(b.y.atan2(b.x).to_degrees(), mean);
                d * d
            })
            .sum::<f64>()
            / (n - 1) as f64;
        (var / n as f64).sqrt()
    }

    /// Σ |Δp| e^{iθ} over every hit so far.
    fn harmonic(&self) -> DVec2 {
        self.blocks.iter().sum::<DVec2>() + self.block
    }

    /// Direction of the zone of contact (degrees, in (−180, 180]).
    pub fn theta0_deg(&self) -> f64 {
        let h = self.harmonic();
        h.y.atan2(h.x).to_degrees()
    }

    /// Eq. 11 in the rotating frame: θ₀ − ωt = −α − 90°, folded into (−180, 180].
    pub fn theta0_eq11_deg(&self) -> f64 {
        super::angle::phase_difference(-self.alpha_deg - 90.0, 0.0)
    }

    /// Strength of the first harmonic relative to the total: 0 for a uniform ring, 1 for
    /// all transfer in one direction.
    pub fn anisotropy(&self) -> f64 {
        if self.total > 0.0 {
            self.harmonic().length() / self.total
        } else {
            0.0
        }
    }

    /// The map as a VTK image in the rotating frame: momentum given per cell per second
    /// (kg m/s²) and the hits per cell.
    pub fn to_vtk(&self, seconds: f64) -> Image {
        self.grid
            .image(false, ("momentum_per_second", 1), "hits", |s, _| {
                DVec3::new(s.x / seconds, 0.0, 0.0)
            })
    }

    /// Momentum per square per second over `seconds` of sampling.
    pub fn to_json(&self, seconds: f64) -> Value {
        let g = &self.grid;
        let cells: Vec<Value> = (0..g.nx * g.ny)
            .filter(|&i| g.count[i] > 0)
            .map(|i| {
                let (ix, iy) = (i % g.nx, i / g.nx);
                let c = g.origin + (DVec2::new(ix as f64, iy as f64) + 0.5) * g.cell;
                json!([c.x, c.y, g.sum[i].x / seconds, g.count[i]])
            })
            .collect();
        json!({
            "cell": g.cell,
            "seconds": seconds,
            "hits": self.hits,
            "alpha_deg": self.alpha_deg,
            "columns": ["x", "y", "momentum_per_second", "hits"],
            "cells": cells,
            "theta0_deg": self.theta0_deg(),
            "theta0_stderr_deg": self.theta0_stderr_deg(),
            "theta0_eq11_deg": self.theta0_eq11_deg(),
            "anisotropy": self.anisotropy(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bottom_map_finds_the_direction_of_the_pushing_zone() {
        // Hits concentrated at angle 126° in the rotating frame, sampled at many times:
        // in the lab they sit at 126° + ωt.
        let omega = 10.0;
        let mut m = BottomMap::new(0.01, 0.15, omega, 144.0);
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            let lab = (126f64.to_radians() + omega * t).sin_cos();
            m.add(t, DVec3::new(0.1 * lab.1, 0.1 * lab.0, 0.0), 1.0);
        }
        assert!((m.theta0_deg() - 126.0).abs() < 1e-9, "{}", m.theta0_deg());
        // Eq. 11 at α = 144°: −234° ≡ 126°.
        assert!((m.theta0_eq11_deg() - 126.0).abs() < 1e-12);
        assert!((m.anisotropy() - 1.0).abs() < 1e-12);
        assert!(m.theta0_stderr_deg().is_nan());
        m.end_block();
        m.add(2.0, DVec3::new(0.1, 0.0, 0.0), 1.0);
        m.end_block();
        assert!(m.theta0_stderr_deg() > 0.0);
    }
}
