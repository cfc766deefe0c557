//! Initial states: lattices, Maxwell velocities, Lubachevsky–Stillinger compression.

use anyhow::{Result, bail};
use glam::DVec3;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::engine::{Engine, EngineParams, Geometry, Growing, NoWalls, State, Straight};

pub type Rand = Xoshiro256PlusPlus;

pub fn rng(seed: u64) -> Rand {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// Uniform in [0, 1) with 53 random bits.
pub fn uniform(r: &mut Rand) -> f64 {
    (r.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Standard normal by Box–Muller (one of the pair; simple and exact enough).
pub fn normal(r: &mut Rand) -> f64 {
    let u1 = 1.0 - uniform(r); // (0, 1]
    let u2 = uniform(r);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Maxwell velocities with zero total momentum, rescaled to exactly `kT/m` with `3(N−1)`
/// degrees of freedom.
pub fn maxwell_velocities(n: usize, kt_over_m: f64, r: &mut Rand) -> Vec<DVec3> {
    let mut v: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(normal(r), normal(r), normal(r)))
        .collect();
    rescale_to(&mut v, kt_over_m);
    v
}

/// Remove the mean and scale to `kT/m` (with 3(N−1) degrees of freedom).
pub fn rescale_to(v: &mut [DVec3], kt_over_m: f64) {
    let n = v.len();
    if n < 2 {
        return;
    }
    let mean = v.iter().copied().sum::<DVec3>() / n as f64;
    for x in v.iter_mut() {
        *x -= mean;
    }
    let sum2: f64 = v.iter().map(|x| x.length_squared()).sum();
    let s = (3.0 * (n - 1) as f64 * kt_over_m / sum2).sqrt();
    for x in v.iter_mut() {
        *x *= s;
    }
}

/// The first `n` sites of the smallest FCC lattice with at least `n` sites filling a cube
/// of side `length`; fails if its nearest-neighbour distance is below `sigma`.
pub fn fcc(n: usize, length: f64, sigma: f64) -> Result<Vec<DVec3>> {
    let mut k = 1usize;
    while 4 * k * k * k < n {
        k += 1;
    }
    let a = length / k as f64;
    if a / 2f64.sqrt() < sigma {
        bail!(
            "FCC with {k}³ cells does not fit {n} spheres of diameter {sigma} in a box of side {length:.4}"
        );
    }
    let basis = [
        DVec3::ZERO,
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.0, 0.5, 0.5),
    ];
    let mut out = Vec::with_capacity(n);
    'outer: for ix in 0..k {
        for iy in 0..k {
            for iz in 0..k {
                for b in basis {
                    if out.len() == n {
                        break 'outer;
                    }
                    // A quarter-cell offset keeps every site off the cell faces.
                    out.push(
                        (DVec3::new(ix as f64, iy as f64, iz as f64) + b + DVec3::splat(0.25)) * a,
                    );
                }
            }
        }
    }
    Ok(out)
}

/// Random fluid by Lubachevsky–Stillinger compression: random points (diameter 0) grow
/// at `rate` (σ per τ) until the diameter reaches `sigma`, with velocities rescaled to
/// `kT = 1` every τ against the heating of the growth. Returns positions in `[0, L)³`
/// at the final diameter with fresh Maxwell velocities.
pub fn compress_random(
    n: usize,
    length: f64,
    sigma: f64,
    rate: f64,
    params: EngineParams,
    r: &mut Rand,
    progress: &crate::io::progress::Progress,
) -> Result<Vec<State>> {
    let pos: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(uniform(r), uniform(r), uniform(r)) * length)
        .collect();
    let vel = maxwell_velocities(n, 1.0, r);
    let states: Vec<State> = pos
        .iter()
        .zip(&vel)
        .map(|(&p, &v)| State {
            pos: p,
            vel: v,
            spin: DVec3::ZERO,
        })
        .collect();
    let geometry = Geometry {
        origin: DVec3::ZERO,
        extent: DVec3::splat(length),
        periodic: [true; 3],
    };
    let law = Growing {
        d0: 0.0,
        rate,
        d_max: sigma,
    };
    let params = EngineParams {
        kind: crate::engine::EngineKind::Lazy,
        contact_duration: 0.0,
        ..params
    };
    drop((pos, vel));
    let mut e: Engine<_, _, _> = Engine::new(Straight, law, NoWalls, geometry, states, 0.0, params)
        .map_err(anyhow::Error::msg)?;
    let t_end = sigma / rate;
    progress.phase("compress");
    progress.span(0.0, t_end, "τ");
    let mut t = 0.0;
    while t < t_end {
        t = (t + 1.0).min(t_end);
        if e.run_until(t, u64::MAX) == crate::engine::Stop::Runaway {
            anyhow::bail!("compressing the start: {}", e.runaway_report());
        }
        progress.at(t, e.counters().events);
        if progress.cancelled() {
            anyhow::bail!("interrupted while compressing the start");
        }
        let mut v: Vec<DVec3> = e.states_at(t).iter().map(|s| s.vel).collect();
        rescale_to(&mut v, 1.0);
        e.set_velocities(&v, None);
    }
    let mut out = e.states_at(t_end);
    for s in out.iter_mut() {
        s.pos = wrap(s.pos, length);
    }
    let v = maxwell_velocities(n, 1.0, r);
    for (s, v) in out.iter_mut().zip(v) {
        s.vel = v;
    }
    Ok(out)
}

/// Wrap a position into `[0, L)³`.
pub fn wrap(p: DVec3, length: f64) -> DVec3 {
    let mut q = p - (p / length).floor() * length;
    for a in 0..3 {
        if q[a] >= length {
            q[a] = 0.0;
        }
    }
    q
}
