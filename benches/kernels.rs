//! Micro-benchmarks of the prediction and collision kernels and the calendar.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use panflow::collide::bottom::bottom_bounce_at;
use panflow::collide::{Tangential, VelocityDependent, walton_pair};
use panflow::engine::Calendar;
use panflow::predict::motion::WallMotion;
use panflow::predict::root::RootSearch;
use panflow::predict::sphere_cylinder::sphere_cylinder_time;
use panflow::predict::sphere_plane::sphere_plane_time;
use panflow::predict::trig::sin_cos;
use panflow::predict::{exit_gravity, exit_linear, pair_hits_within, pair_time};
use panflow::scene::motion::PanMotion;

const SIGMA: f64 = 0.0115;
const G: f64 = 9.81;

/// The paper's pan at 25.5 Hz, 144°.
fn pan() -> PanMotion {
    PanMotion::new(
        0.5 * SIGMA,
        1.5f64.to_radians(),
        std::f64::consts::TAU * 25.5,
        144f64.to_radians(),
    )
}

/// Offset of a search's outcome (what a caller keeps), so nothing is optimised away.
fn offset(r: RootSearch) -> f64 {
    match r {
        RootSearch::Root { t, .. } | RootSearch::Resume { t, .. } => t,
        RootSearch::None { iterations } => iterations as f64,
    }
}

/// Reproducible inputs without an RNG dependency in the benches.
fn inputs(n: usize) -> Vec<(DVec3, DVec3)> {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..n)
        .map(|_| (DVec3::new(r(), r(), r()) * 1.5, DVec3::new(r(), r(), r())))
        .collect()
}

fn kernels(c: &mut Criterion) {
    let pairs = inputs(1024);
    c.bench_function("pair_time (1024 pairs)", |b| {
        b.iter(|| {
            let mut best = f64::INFINITY;
            for &(dr, dv) in &pairs {
                if let Some(t) = pair_time(black_box(dr), black_box(dv), 1.0) {
                    best = best.min(t);
                }
            }
            best
        })
    });
    c.bench_function("pair_hits_within sieve (1024 pairs)", |b| {
        b.iter(|| {
            pairs
                .iter()
                .filter(|&&(dr, dv)| pair_hits_within(black_box(dr), black_box(dv), 1.0, 0.05))
                .count()
        })
    });
    c.bench_function("exit_linear (1024 particles)", |b| {
        b.iter(|| {
            pairs
                .iter()
                .map(|&(p, v)| {
                    exit_linear(
                        black_box(p * 0.1),
                        black_box(v),
                        DVec3::splat(-0.2),
                        DVec3::splat(0.2),
                    )
                    .dt
                })
                .sum::<f64>()
        })
    });
    c.bench_function("exit_gravity (1024 particles)", |b| {
        b.iter(|| {
            pairs
                .iter()
                .map(|&(p, v)| {
                    exit_gravity(
                        black_box(p * 0.1),
                        black_box(v),
                        9.81,
                        DVec3::splat(-0.2),
                        DVec3::splat(0.2),
                    )
                    .dt
                })
                .sum::<f64>()
        })
    });
    c.bench_function("sin_cos (1024 angles)", |b| {
        b.iter(|| {
            pairs
                .iter()
                .map(|&(p, _)| sin_cos(black_box(p.x * 300.0)).0)
                .sum::<f64>()
        })
    });
    // Wall searches: spheres in the bottom layer of the paper's pan, moving at bed speeds,
    // searched over a shell-exit-like horizon.
    let m = pan();
    let walls: Vec<(DVec3, DVec3, f64)> = pairs
        .iter()
        .map(|&(p, v)| {
            let xy = p.truncate() * 0.08;
            let ((n, _), (c, _)) = m.pose(0.3);
            let z = c.z - (n.x * (xy.x - c.x) + n.y * (xy.y - c.y)) / n.z;
            let r = DVec3::new(xy.x, xy.y, z + 0.5 * SIGMA / n.z + 0.2 * SIGMA * p.z.abs());
            (r, v * 0.3, 0.3)
        })
        .collect();
    let tol = 1e-12 * SIGMA;
    // The bottom (centre above the plane, σ/2 from it) and a lid 1.5σ above the bottom
    // (centre below it) are the same search with a side and an offset.
    for (name, side, offset_h) in [
        ("bottom root search (1024 spheres)", 1.0, 0.5 * SIGMA),
        ("lid root search (1024 spheres)", -1.0, 1.5 * SIGMA),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                walls
                    .iter()
                    .map(|&(r, v, t0)| {
                        offset(sphere_plane_time(
                            &m,
                            black_box(r),
                            black_box(v),
                            G,
                            t0,
                            side,
                            offset_h,
                            0.005,
                            0.01,
                            tol,
                        ))
                    })
                    .sum::<f64>()
            })
        });
    }
    c.bench_function("side-wall root search (1024 spheres)", |b| {
        let a = 12.0 * SIGMA;
        b.iter(|| {
            walls
                .iter()
                .map(|&(r, v, t0)| {
                    offset(sphere_cylinder_time(
                        &m,
                        black_box(r * 1.7),
                        black_box(v),
                        t0,
                        a,
                        0.005,
                        0.01,
                        tol,
                    ))
                })
                .sum::<f64>()
        })
    });
    let law = VelocityDependent::new(0.8, G, SIGMA);
    c.bench_function("bottom law (1024 bounces)", |b| {
        b.iter(|| {
            let mut acc = DVec3::ZERO;
            for &(r, v, t0) in &walls {
                let (n, _) = m.normal(t0);
                let u = m.velocity_at(r, t0);
                let un = (v - u).dot(n).min(-1e-3);
                acc += bottom_bounce_at(black_box(v), u, n, un, &law, 1e-4 * G / 2.0);
            }
            acc
        })
    });
    let tang = Tangential::Coulomb {
        mu: 0.5,
        beta0: 0.35,
    };
    c.bench_function("walton_pair (1024 collisions)", |b| {
        b.iter(|| {
            let mut acc = DVec3::ZERO;
            for &(a, v) in &pairs {
                let n = a.normalize_or(DVec3::X);
                let imp = walton_pair(black_box(n), (v + n, a), (v - n, -a), 1.0, 0.6, tang);
                acc += imp.dv_i + imp.dw;
            }
            acc
        })
    });
    c.bench_function("calendar schedule+pop (4096 live, 4096 steps)", |b| {
        let n = 4096;
        let times: Vec<f64> = inputs(2 * n).iter().map(|(p, _)| p.x.abs()).collect();
        b.iter_batched(
            || {
                let mut cal = Calendar::new(n, n, 2.0 / n as f64, 0.0, 2.0);
                for i in 0..n as u32 {
                    cal.schedule(i, times[i as usize]);
                }
                cal
            },
            |mut cal| {
                for k in 0..n {
                    let (id, t) = cal.pop().unwrap();
                    cal.schedule(id, t + times[n + k]);
                }
                cal
            },
            criterion::BatchSize::LargeInput,
        )
    });
}

criterion_group!(benches, kernels);
criterion_main!(benches);
