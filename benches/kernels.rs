//! Micro-benchmarks of the prediction and collision kernels and the calendar.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use panflow::collide::{Tangential, walton_pair};
use panflow::engine::Calendar;
use panflow::predict::{exit_linear, pair_hits_within, pair_time};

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
