//! The stream function of the azimuthally averaged flow, `Ψ(ρ, ζ)`, from the meridional
//! blocks: the particle flux outward through the cylinder of radius ρ below height ζ,
//! its roll cells (4-connected regions of one sign beyond two errors whose peak lies
//! beyond four) and the continuity check from the vertical flux.

use serde::{Deserialize, Serialize};

use super::{null_as_nan, nulls_as_nan};
use crate::observe::meridional::Meridional;
use crate::observe::{BlockStats, Drift};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StreamReport {
    /// The cells' size (m) and counts; Ψ on `[k][i]` at radius `(i + ½)·cell` and
    /// height `(k + 1)·cell` (the top of vertical cell k), flattened as `k·nr + i`.
    pub cell: f64,
    pub nr: usize,
    pub nz: usize,
    pub psi: Vec<f64>,
    #[serde(deserialize_with = "nulls_as_nan")]
    pub psi_stderr: Vec<f64>,
    /// The largest |Ψ| at the top over its error: the net flux through each cylinder,
    /// zero in a steady bed, so this checks the measure (≲ 3).
    pub top_flux_sigmas: f64,
    /// Ψ's net flux: Ψ at the top averaged over the radii, `(1/R) ∫ Ψ_top dρ` (particles
    /// per second), which is `(1/R) d/dt Σ ρ_j`, the rate at which the bed spreads
    /// outward; zero in a steady bed. Its mean over the blocks, and its drift between the
    /// halves of the span (`observe::Drift`: the steady test of `summary.json`; `None`
    /// with too few blocks, and in reports written before it was measured).
    #[serde(default, deserialize_with = "null_as_nan")]
    pub net_flux: f64,
    #[serde(default, deserialize_with = "null_as_nan")]
    pub net_flux_stderr: f64,
    #[serde(default)]
    pub net_flux_drift: Option<Drift>,
    /// The same Ψ from the vertical flux (upward through the disc of radius ρ at height
    /// ζ, Ψ_z = −Ψ in a steady bed), against it: the rms over the cells of their
    /// averages' sum over its block error, about 1 where they agree. An independent
    /// check, from the other velocity component.
    #[serde(deserialize_with = "null_as_nan")]
    pub continuity: f64,
    /// The roll cells, strongest first.
    pub cells: Vec<RollCell>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RollCell {
    /// "outward" or "inward": where the top of the cell flows.
    pub top_flows: String,
    /// Ψ at the cell's extremum (particles per second) and its error.
    pub peak: f64,
    #[serde(deserialize_with = "null_as_nan")]
    pub stderr: f64,
    /// Where the extremum sits: ρ/R and ζ/H.
    pub rho_over_r: f64,
    pub zeta_over_h: f64,
    /// How many σ/2 cells the roll spans.
    pub area_cells: usize,
    /// |peak| over the strongest roll's.
    pub strength: f64,
}

/// Ψ of the meridional blocks, for a pan of radius `radius` and depth `depth`.
pub fn stream(mer: &Meridional, radius: f64, depth: f64) -> StreamReport {
    let (nr, nz, cell) = (mer.nr, mer.nz, mer.cell);
    let per_block: Vec<Vec<f64>> = mer
        .blocks
        .iter()
        .map(|b| {
            let mut psi = vec![0.0; nr * nz];
            for i in 0..nr {
                let mut acc = 0.0;
                for k in 0..nz {
                    acc += b[k * nr + i][0] / cell;
                    psi[k * nr + i] = acc;
                }
            }
            psi
        })
        .collect();
    let nb = per_block.len();
    let mut psi = vec![0.0; nr * nz];
    let mut se = vec![f64::NAN; nr * nz];
    for c in 0..nr * nz {
        let vals: Vec<f64> = per_block.iter().map(|b| b[c]).collect();
        let s = BlockStats::from_blocks(&vals);
        psi[c] = if nb > 0 { s.mean } else { 0.0 };
        se[c] = s.stderr;
    }
    let top_flux_sigmas = (0..nr)
        .map(|i| {
            let c = (nz - 1) * nr + i;
            if se[c] > 0.0 {
                psi[c].abs() / se[c]
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    // Each block's net flux: its top row averaged over the columns, each cell·Δρ of R.
    let net: Vec<f64> = per_block
        .iter()
        .map(|b| b[(nz - 1) * nr..].iter().sum::<f64>() * cell / radius)
        .collect();
    let net_stats = BlockStats::from_blocks(&net);
    let continuity = continuity(mer, &per_block);
    let mut cells = roll_cells(&psi, &se, nr, nz);
    let strongest = cells.first().map_or(1.0, |c| c.2.abs());
    let mut out: Vec<RollCell> = cells
        .drain(..)
        .map(|(area, at, peak)| RollCell {
            top_flows: if peak < 0.0 { "outward" } else { "inward" }.to_string(),
            peak,
            stderr: se[at],
            rho_over_r: ((at % nr) as f64 + 0.5) * cell / radius,
            zeta_over_h: ((at / nr) as f64 + 1.0) * cell / depth,
            area_cells: area,
            strength: peak.abs() / strongest,
        })
        .collect();
    out.sort_by(|a, b| b.strength.total_cmp(&a.strength));
    StreamReport {
        cell,
        nr,
        nz,
        psi,
        psi_stderr: se,
        top_flux_sigmas,
        net_flux: net_stats.mean,
        net_flux_stderr: net_stats.stderr,
        net_flux_drift: Drift::of(&net),
        continuity,
        cells: out,
    }
}

/// Each cell's average of Ψ from the radial flux against Ψ_z from the vertical flux, in
/// each block: `⟨Ψ⟩ = Ψ(ρ_i, ζ_k) + Σ u_ρ w_ζ / Δρ` (the flux below the cell's floor,
/// then each sphere's share of the heights above it) and `⟨Ψ_z⟩ = Ψ_z(ρ_i, ζ) +
/// Σ u_ζ w_ρ / Δζ` (the discs inside the cell, then each sphere's share of the radii
/// beyond it); Ψ_z = −Ψ in a steady bed. Returns the rms over the cells that hold spheres
/// of the blocks' mean of ⟨Ψ⟩ + ⟨Ψ_z⟩ over its error: about 1 where the two agree.
fn continuity(mer: &Meridional, per_block: &[Vec<f64>]) -> f64 {
    let (nr, nz, cell) = (mer.nr, mer.nz, mer.cell);
    let diffs: Vec<Vec<f64>> = mer
        .blocks
        .iter()
        .zip(per_block)
        .map(|(b, psi)| {
            let mut out = vec![0.0; nr * nz];
            for k in 0..nz {
                let mut inside = 0.0;
                for i in 0..nr {
                    let c = k * nr + i;
                    let below = if k > 0 { psi[c - nr] } else { 0.0 };
                    let radial = below + b[c][3] / cell;
                    let vertical = inside + b[c][4] / cell;
                    inside += b[c][1] / cell;
                    out[c] = radial + vertical;
                }
            }
            out
        })
        .collect();
    let (mut sum, mut count) = (0.0, 0usize);
    for c in 0..nr * nz {
        if mer.blocks.iter().all(|b| b[c][2] == 0.0) {
            continue;
        }
        let vals: Vec<f64> = diffs.iter().map(|d| d[c]).collect();
        let s = BlockStats::from_blocks(&vals);
        if s.stderr > 0.0 {
            sum += (s.mean / s.stderr).powi(2);
            count += 1;
        }
    }
    if count > 0 {
        (sum / count as f64).sqrt()
    } else {
        f64::NAN
    }
}

/// Regions of one sign beyond two errors (4-connected), kept when their extremum lies
/// beyond four: (cells, index of the extremum, Ψ there), strongest first.
fn roll_cells(psi: &[f64], se: &[f64], nr: usize, nz: usize) -> Vec<(usize, usize, f64)> {
    let sign = |c: usize| -> i8 {
        if se[c].is_nan() || se[c] <= 0.0 || psi[c].abs() <= 2.0 * se[c] {
            0
        } else if psi[c] > 0.0 {
            1
        } else {
            -1
        }
    };
    let mut seen = vec![false; nr * nz];
    let mut out = Vec::new();
    for start in 0..nr * nz {
        let s = sign(start);
        if s == 0 || seen[start] {
            continue;
        }
        let (mut stack, mut area, mut best) = (vec![start], 0, start);
        seen[start] = true;
        while let Some(c) = stack.pop() {
            area += 1;
            if psi[c].abs() > psi[best].abs() {
                best = c;
            }
            let (i, k) = (c % nr, c / nr);
            let mut near = Vec::with_capacity(4);
            if i > 0 {
                near.push(c - 1);
            }
            if i + 1 < nr {
                near.push(c + 1);
            }
            if k > 0 {
                near.push(c - nr);
            }
            if k + 1 < nz {
                near.push(c + nr);
            }
            for d in near {
                if !seen[d] && sign(d) == s {
                    seen[d] = true;
                    stack.push(d);
                }
            }
        }
        if psi[best].abs() > 4.0 * se[best] {
            out.push((area, best, psi[best]));
        }
    }
    out.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    out
}

#[cfg(test)]
mod tests {
    use super::super::noise;
    use super::*;
    use crate::observe::meridional::SUMS;

    #[test]
    fn a_stream_of_one_block_reads_back_without_errors() {
        // One block: no errors, NaN, written as null.
        let mut mer = rolls(0.1, 0.04, |z| (std::f64::consts::PI * z / 0.04).sin());
        mer.blocks.truncate(1);
        let s = stream(&mer, 0.1, 0.04);
        assert!(s.psi_stderr.iter().all(|e| e.is_nan()));
        let back: StreamReport = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert!(back.psi_stderr.iter().all(|e| e.is_nan()) && back.continuity.is_nan());
    }

    /// Blocks of a steady flow Ψ = sin(πρ/R) g(ζ), with a little noise on the radial
    /// flux: per sample, a cell's Σu_ρ is Δρ times the rise over it of Ψ averaged over the
    /// cell's radii, its Σu_ζ −Δζ times the rise across it of Ψ averaged over its heights,
    /// and the weighted sums bring each to the cell's average of Ψ.
    fn rolls(radius: f64, height: f64, g: impl Fn(f64) -> f64) -> Meridional {
        let mut mer = Meridional::new(0.01, radius, height);
        let (nr, nz, cell) = (mer.nr, mer.nz, mer.cell);
        let psi = |rho: f64, z: f64| (std::f64::consts::PI * rho / radius).sin() * g(z);
        // Midpoint averages over a cell's radii (at height z), heights (at radius ρ), both.
        let q = 16;
        let mid = |j: usize| (j as f64 + 0.5) / q as f64 * cell;
        let over_radii = |i: usize, z: f64| {
            (0..q)
                .map(|j| psi(i as f64 * cell + mid(j), z))
                .sum::<f64>()
                / q as f64
        };
        let over_heights = |rho: f64, k: usize| {
            (0..q)
                .map(|j| psi(rho, k as f64 * cell + mid(j)))
                .sum::<f64>()
                / q as f64
        };
        let over_cell = |i: usize, k: usize| {
            (0..q)
                .map(|j| over_radii(i, k as f64 * cell + mid(j)))
                .sum::<f64>()
                / q as f64
        };
        for b in 0..20 {
            let mut block = vec![[0.0; SUMS]; nr * nz];
            for k in 0..nz {
                for i in 0..nr {
                    let (z0, z1) = (k as f64 * cell, (k + 1) as f64 * cell);
                    let (r0, r1) = (i as f64 * cell, (i + 1) as f64 * cell);
                    let c = over_cell(i, k);
                    block[k * nr + i] = [
                        cell * (over_radii(i, z1) - over_radii(i, z0))
                            + 0.005 * noise(b * 1000 + k * nr + i),
                        -cell * (over_heights(r1, k) - over_heights(r0, k)),
                        10.0,
                        cell * (c - over_radii(i, z0)),
                        cell * (over_heights(r0, k) - c),
                    ];
                }
            }
            mer.blocks.push(block);
        }
        mer
    }

    #[test]
    fn a_bed_that_starts_to_spread_is_not_steady_by_its_net_flux() {
        let (radius, height) = (0.1, 0.04);
        let pi = std::f64::consts::PI;
        let roll = || rolls(radius, height, |z| 50.0 * (pi * z / height).sin());
        // A steady roll: Ψ closes at the top, its net flux is zero within its error and
        // does not move between the halves.
        let s = stream(&roll(), radius, height);
        assert!(s.net_flux.abs() < 3.0 * s.net_flux_stderr, "{s:?}");
        assert!(s.net_flux_drift.unwrap().steady(), "{:?}", s.net_flux_drift);
        // The same roll with an outward flux of 2 particles/s in every column's top cell
        // in the second half (a bed still spreading): caught.
        let mut spreading = roll();
        let nr = spreading.nr;
        let top = (spreading.nz - 1) * nr;
        let cell = spreading.cell;
        for b in spreading.blocks.iter_mut().skip(10) {
            b[top..].iter_mut().for_each(|c| c[0] += 2.0 * cell);
        }
        let s = stream(&spreading, radius, height);
        let d = s.net_flux_drift.unwrap();
        // Each column's Ψ at the top rises by 2/s; averaged over the radii, by 2 × nr·Δρ/R.
        let expect = 2.0 * nr as f64 * cell / radius;
        assert!(
            (d.change - expect).abs() < 3.0 * d.stderr,
            "{d:?} against {expect}"
        );
        assert!(!d.steady(), "{d:?}");
    }

    #[test]
    fn one_roll_gives_one_cell_of_the_right_sense_and_mass_balance() {
        let (radius, height) = (0.1, 0.04);
        let pi = std::f64::consts::PI;
        // Outward below, inward on top: Ψ > 0.
        let s = stream(
            &rolls(radius, height, |z| 50.0 * (pi * z / height).sin()),
            radius,
            height,
        );
        assert_eq!(s.cells.len(), 1, "{:?}", s.cells);
        let c = &s.cells[0];
        assert_eq!(c.top_flows, "inward");
        assert!((c.peak - 50.0).abs() < 1.0, "{}", c.peak);
        assert!((c.rho_over_r - 0.5).abs() < 0.06 && (c.zeta_over_h - 0.5).abs() < 0.07);
        assert!(s.top_flux_sigmas < 5.0, "{}", s.top_flux_sigmas);
        // The vertical flux tells the same Ψ within the noise; without it, it does not.
        assert!(s.continuity < 2.0, "{}", s.continuity);
        let mut flat = rolls(radius, height, |z| 50.0 * (pi * z / height).sin());
        flat.blocks
            .iter_mut()
            .flatten()
            .for_each(|c| (c[1], c[4]) = (0.0, 0.0));
        assert!(stream(&flat, radius, height).continuity > 20.0);
        // A weaker counter-roll stacked above it: found, ranked second, outward on top.
        let stacked = |z: f64| {
            let x = (2.0 * pi * z / height).sin();
            if x > 0.0 { 50.0 * x } else { 10.0 * x }
        };
        let s = stream(&rolls(radius, height, stacked), radius, height);
        assert_eq!(s.cells.len(), 2, "{:?}", s.cells);
        assert_eq!(s.cells[0].top_flows, "inward");
        assert_eq!(s.cells[1].top_flows, "outward");
        assert!((s.cells[1].strength - 0.2).abs() < 0.02 && s.cells[1].zeta_over_h > 0.5);
    }
}
