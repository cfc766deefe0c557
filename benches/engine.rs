//! Whole-engine throughput on the elastic box, and what the monomorphised smooth path
//! gains over the general rough-sphere path with the same physics (β = −1: no
//! tangential impulse, so both produce the same trajectory); and the sector path's
//! scheduler (speculation, commit) against the serial loop on the same events.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use panflow::collide::Tangential;
use panflow::collide::restitution::Constant;
use panflow::config::Config;
use panflow::engine::{Elastic, EngineParams, PairLaw, Rough, Smooth, State};
use panflow::scene::periodic_box;

fn start(n: usize, eta: f64) -> (Vec<State>, f64) {
    let cfg = Config::from_toml(
        "scene = \"box\"\n[init]\nkind = \"random\"\ncompress_rate = 0.05\n",
        &[
            format!("particles.n={n}"),
            format!("box.packing_fraction={eta}"),
        ],
    )
    .unwrap();
    periodic_box::initial_state(
        &cfg,
        panflow::run::engine_params(&cfg),
        &panflow::io::progress::Progress::hidden(),
    )
    .unwrap()
}

fn events<P: PairLaw>(law: P, states: &[State], l: f64, count: u64) -> u64 {
    events_on(law, states, l, count, EngineParams::default())
}

fn events_on<P: PairLaw>(
    law: P,
    states: &[State],
    l: f64,
    count: u64,
    params: EngineParams,
) -> u64 {
    let mut e = periodic_box::engine::<_, ()>(law, states.to_vec(), l, params, 0.0).unwrap();
    e.run_until(f64::INFINITY, count);
    e.counters().pair
}

fn engine(c: &mut Criterion) {
    let (states, l) = start(4000, 0.45);
    let mut g = c.benchmark_group("box N=4000 eta=0.45, 100k events");
    g.sample_size(10);
    g.bench_function("smooth elastic (specialised)", |b| {
        b.iter(|| {
            events(
                Smooth {
                    sigma: 1.0,
                    restitution: Elastic,
                },
                black_box(&states),
                l,
                100_000,
            )
        })
    });
    g.bench_function("rough path, e = 1, beta = -1 (same physics)", |b| {
        let law = Rough {
            sigma: 1.0,
            restitution: Constant(1.0),
            tangential: Tangential::Constant(-1.0),
        };
        b.iter(|| events(law, black_box(&states), l, 100_000))
    });
    g.finish();
    // The sector engine's per-event overhead: two sectors on one thread and on two,
    // against the serial loop, the same 100k events (the results are bit for bit equal).
    let mut g = c.benchmark_group("sector path, box N=4000 eta=0.45, 100k events");
    g.sample_size(10);
    let law = Smooth {
        sigma: 1.0,
        restitution: Elastic,
    };
    for (name, sectors, threads) in [
        ("serial loop", 1, 1),
        ("sector engine, 2 sectors, 1 thread", 2, 1),
        ("sector engine, 2 sectors, 2 threads", 2, 2),
    ] {
        let params = EngineParams {
            sectors,
            threads,
            ..EngineParams::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| events_on(law, black_box(&states), l, 100_000, params))
        });
    }
    g.finish();
}

criterion_group!(benches, engine);
criterion_main!(benches);
