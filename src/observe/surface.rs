//! The bed's surface and its azimuthal modes (`run.surface_waves`): at each sample, in
//! [`BINS`] sectors of each of the [`RINGS`] about the pan's centre c(t),
//!
//! - the surface elevation h(θ, t): the mean lab height z of the sector's top layer, its
//!   highest ⌈n σ/H⌉ of n centres (one layer's worth at the nominal depth H);
//! - the mean tangential velocity v_θ(θ, t) of all the sector's spheres about c, relative
//!   to the whole bed's mean horizontal velocity: a bed sliding as one body (against the
//!   orbiting pan, or with it) is a uniform velocity, which would read as m = 1;
//!
//! reduced to the complex Fourier modes `a_m = (1/B) Σ_j h_j e^{−imθ_j}`, m = 0…[`M_MAX`],
//! with the shot noise of one sector's value (the variance of its mean) averaged over the
//! sectors: with B independent sectors, `|a_m|²` of a bed without any pattern averages
//! that over B, the modes' noise floor. `analysis::waves` turns the series into spectra,
//! persistent patterns and their lifetimes.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::state::State;

/// Rings (inner, outer radius over R) about the pan's centre.
pub const RINGS: [(f64, f64); 3] = [(0.25, 0.5), (0.5, 0.75), (0.75, 1.0)];
/// Sectors per ring: twice the highest mode and more, so m ≤ 8 alias nothing.
pub const BINS: usize = 32;
/// The highest azimuthal mode.
pub const M_MAX: usize = 8;
/// The two sampled fields, in the order of the series.
pub const QUANTITIES: [&str; 2] = ["height", "v_theta"];

const MODES: usize = M_MAX + 1;

/// The series of one run: per sample, ring and quantity, the modes and the noise.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SurfaceProbe {
    radius: f64,
    /// One layer over the nominal depth, σ/H: the top layer's share of a sector.
    layer_share: f64,
    pub times: Vec<f64>,
    /// `[sample][ring][quantity][m][re, im]`, flattened.
    modes: Vec<f64>,
    /// `[sample][ring][quantity]`: a sector's shot-noise variance, averaged over sectors.
    noise: Vec<f64>,
}

impl SurfaceProbe {
    pub fn new(radius: f64, sigma: f64, depth: f64) -> Self {
        SurfaceProbe {
            radius,
            layer_share: (sigma / depth).min(1.0),
            ..SurfaceProbe::default()
        }
    }

    pub fn samples(&self) -> usize {
        self.times.len()
    }

    /// `a_m` of `quantity` on `ring` at sample `k`, as (re, im).
    pub fn mode(&self, k: usize, ring: usize, quantity: usize, m: usize) -> (f64, f64) {
        let at = (((k * RINGS.len() + ring) * 2 + quantity) * MODES + m) * 2;
        (self.modes[at], self.modes[at + 1])
    }

    /// The mean shot-noise variance of one sector's value of `quantity` at sample `k`.
    pub fn noise(&self, k: usize, ring: usize, quantity: usize) -> f64 {
        self.noise[(k * RINGS.len() + ring) * 2 + quantity]
    }

    /// One sample at time `t` with the pan's centre `c`.
    pub fn add(&mut self, states: &[State], t: f64, c: DVec3) {
        let vc = states.iter().map(|s| s.vel).sum::<DVec3>() / states.len().max(1) as f64;
        let cells = RINGS.len() * BINS;
        let mut heights: Vec<Vec<f64>> = vec![Vec::new(); cells];
        let mut speeds: Vec<Vec<f64>> = vec![Vec::new(); cells];
        for s in states {
            let d = (s.pos - c).truncate();
            let rho = d.length() / self.radius;
            let Some(ring) = RINGS.iter().position(|&(lo, hi)| rho >= lo && rho < hi) else {
                continue;
            };
            let theta = d.y.atan2(d.x).rem_euclid(std::f64::consts::TAU);
            let bin = ((theta / std::f64::consts::TAU * BINS as f64) as usize).min(BINS - 1);
            let u = (s.vel - vc).truncate();
            heights[ring * BINS + bin].push(s.pos.z);
            speeds[ring * BINS + bin].push((d.x * u.y - d.y * u.x) / d.length());
        }
        self.times.push(t);
        for ring in 0..RINGS.len() {
            let cells = ring * BINS..(ring + 1) * BINS;
            let h: Vec<Option<(f64, f64)>> = heights[cells.clone()]
                .iter_mut()
                .map(|z| top_layer(z, self.layer_share))
                .collect();
            let v: Vec<Option<(f64, f64)>> = speeds[cells].iter().map(|x| mean(x)).collect();
            for values in [h, v] {
                let (modes, noise) = modes_of(&values);
                for (re, im) in modes {
                    self.modes.extend([re, im]);
                }
                self.noise.push(noise);
            }
        }
    }
}

/// The mean of the highest `share` of `z` (at least one) and its variance as a mean:
/// the variance of the highest max(k, 2) over k.
fn top_layer(z: &mut [f64], share: f64) -> Option<(f64, f64)> {
    if z.is_empty() {
        return None;
    }
    z.sort_by(|a, b| b.total_cmp(a));
    let k = ((z.len() as f64 * share).ceil() as usize).clamp(1, z.len());
    let top = &z[..k.max(2).min(z.len())];
    let m = z[..k].iter().sum::<f64>() / k as f64;
    let spread = mean(top).map_or(0.0, |(_, var_of_mean)| var_of_mean * top.len() as f64);
    Some((m, spread / k as f64))
}

/// The mean of `x` and the variance of that mean (0 for a single value).
fn mean(x: &[f64]) -> Option<(f64, f64)> {
    if x.is_empty() {
        return None;
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = if x.len() > 1 {
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    Some((m, var / n))
}

/// The modes m = 0…M_MAX of one ring's sector values (an empty sector takes the mean of
/// the others) and the mean shot noise of the sectors that hold spheres.
fn modes_of(values: &[Option<(f64, f64)>]) -> ([(f64, f64); MODES], f64) {
    let full: Vec<(f64, f64)> = values.iter().flatten().copied().collect();
    let mut out = [(0.0, 0.0); MODES];
    if full.is_empty() {
        return (out, 0.0);
    }
    let fill = full.iter().map(|x| x.0).sum::<f64>() / full.len() as f64;
    let noise = full.iter().map(|x| x.1).sum::<f64>() / full.len() as f64;
    for (m, o) in out.iter_mut().enumerate() {
        let (mut re, mut im) = (0.0, 0.0);
        for (j, v) in values.iter().enumerate() {
            let x = v.map_or(fill, |v| v.0);
            let phase = m as f64 * sector_angle(j);
            re += x * phase.cos();
            im -= x * phase.sin();
        }
        *o = (re / BINS as f64, im / BINS as f64);
    }
    (out, noise)
}

/// The centre angle of sector `j`.
pub fn sector_angle(j: usize) -> f64 {
    (j as f64 + 0.5) * std::f64::consts::TAU / BINS as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bed of columns whose top layer follows `h(θ)`: `layers` spheres per point of a
    /// fine polar lattice, the top one at h(θ).
    fn bed(radius: f64, h: impl Fn(f64) -> f64, v: impl Fn(f64) -> f64) -> Vec<State> {
        let mut out = Vec::new();
        for i in 0..40 {
            let rho = radius * (0.26 + 0.73 * i as f64 / 39.0);
            for j in 0..720 {
                let th = (j as f64 + 0.25) * std::f64::consts::TAU / 720.0;
                let rhat = DVec3::new(th.cos(), th.sin(), 0.0);
                for layer in 0..4 {
                    out.push(State {
                        pos: rho * rhat + DVec3::Z * (h(th) - layer as f64 * 0.01),
                        vel: v(th) * DVec3::Z.cross(rhat),
                        spin: DVec3::ZERO,
                    });
                }
            }
        }
        out
    }

    #[test]
    fn a_modulated_surface_gives_its_mode_and_no_other() {
        let radius = 0.1;
        let (a, phase) = (0.003, 0.7);
        let states = bed(radius, |th| 0.05 + a * (3.0 * th - phase).cos(), |_| 0.0);
        let mut p = SurfaceProbe::new(radius, 0.01, 0.04);
        p.add(&states, 0.0, DVec3::ZERO);
        for ring in 0..RINGS.len() {
            let (re0, _) = p.mode(0, ring, 0, 0);
            assert!((re0 - 0.05).abs() < 2e-5, "{re0}");
            // h = a cos(3θ − φ) has a_3 = (a/2) e^{−iφ}; sectors of 2π/32 average it
            // by sinc(3π/32).
            let x = 3.0 * std::f64::consts::PI / BINS as f64;
            let want = 0.5 * a * x.sin() / x;
            let (re, im) = p.mode(0, ring, 0, 3);
            assert!(
                (re.hypot(im) - want).abs() < 0.02 * want,
                "{}",
                re.hypot(im)
            );
            assert!((im.atan2(re) + phase).abs() < 0.02);
            for m in [1, 2, 4, 5, 6, 7, 8] {
                let (re, im) = p.mode(0, ring, 0, m);
                assert!(re.hypot(im) < 0.02 * want, "m = {m}: {}", re.hypot(im));
            }
            // The sector's top layer spans a slice of the wave: a little spread.
            assert!(p.noise(0, ring, 0) > 0.0 && p.noise(0, ring, 0) < 1e-3 * want * want);
        }
    }

    #[test]
    fn tangential_velocity_is_taken_relative_to_the_beds_drift() {
        let radius = 0.1;
        let states = bed(radius, |_| 0.05, |th| 0.2 + 0.1 * (2.0 * th).sin());
        let mut p = SurfaceProbe::new(radius, 0.01, 0.04);
        // The bed sliding along x as one body adds nothing: its mean velocity is taken off
        // (the rotation's own mean over the full rings is nearly 0).
        let drift = DVec3::new(0.3, 0.0, 0.0);
        let moved: Vec<State> = states
            .iter()
            .map(|s| State {
                vel: s.vel + drift,
                ..*s
            })
            .collect();
        p.add(&moved, 0.0, DVec3::ZERO);
        let (re0, _) = p.mode(0, 1, 1, 0);
        assert!((re0 - 0.2).abs() < 1e-12);
        // A flat top layer has no spread; the velocity within a sector has some.
        assert!(p.noise(0, 1, 0) < 1e-30);
        assert!(p.noise(0, 1, 1) > 0.0);
        // 0.1 sin 2θ (no mean velocity): a_2 = −0.05 i (times the sectors' sinc).
        let (re, im) = p.mode(0, 1, 1, 2);
        assert!(re.abs() < 1e-4 && (im + 0.05).abs() < 1e-3, "{re} {im}");
    }
}
