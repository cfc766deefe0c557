//! The cost per event against the events run, with and without renumbering the records
//! along the space-filling curve (issue 32, item 3; perf/order.md): the elastic box at
//! N = 4·63³ = 1 000 188, η = 0.45, from an FCC lattice with Maxwell velocities, in
//! stretches of 10⁷ events. One line per stretch: events so far, CPU nanoseconds per
//! event over the stretch, the records' spread (`order::spread`) and the renumberings so
//! far, then the final state's hash (the same with and without); `every` also gives each
//! renumbering's CPU time on stderr.
//!
//! `on`: the engine's watch renumbers when the order has decayed (the default); `off`:
//! never; `every`: after every stretch, from the start (what the best order buys).
//!
//!     cargo run --release --example order_decay -- [on|off|every] [EVENTS] [N]

use panflow::config::Config;
use panflow::engine::{Elastic, EngineParams, Smooth};
use panflow::scene::periodic_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map_or("on", |a| a.as_str());
    let on = mode == "on";
    let every = mode == "every";
    let events: u64 = args.get(2).map_or(1e8, |a| a.parse::<f64>().unwrap()) as u64;
    let n: usize = args.get(3).map_or(1_000_188, |a| a.parse().unwrap());
    let text = include_str!("../configs/box.toml");
    let sets = [
        format!("particles.n={n}"),
        "box.packing_fraction=0.45".into(),
        "init.kind=fcc".into(),
    ];
    let cfg = Config::from_toml(text, &sets).unwrap();
    let hidden = panflow::io::progress::Progress::hidden();
    let (states, length) =
        periodic_box::initial_state(&cfg, EngineParams::default(), &hidden).unwrap();
    let law = Smooth {
        sigma: 1.0,
        restitution: Elastic,
    };
    let mut e =
        periodic_box::engine::<_, ()>(law, states, length, EngineParams::default(), 0.0).unwrap();
    e.watch_order(on);
    if every {
        e.renumber_now();
    }
    println!("events,ns_per_event,spread,renumberings");
    let stretch = 10_000_000u64;
    let mut done = 0;
    while done < events {
        let cpu0 = panflow::resources::thread_cpu_seconds();
        e.run_until(f64::INFINITY, stretch.min(events - done));
        let cpu = panflow::resources::thread_cpu_seconds() - cpu0;
        if every {
            let cpu0 = panflow::resources::thread_cpu_seconds();
            e.renumber_now();
            let took = panflow::resources::thread_cpu_seconds() - cpu0;
            eprintln!("# renumbered in {took:.3} CPU s");
        }
        let ran = e.counters().events - done;
        done = e.counters().events;
        println!(
            "{done},{:.1},{:.0},{}",
            1e9 * cpu / ran as f64,
            e.order_spread(),
            e.renumberings()
        );
    }
    let t = e.time();
    println!("# hash {}", panflow::io::hash::state_hash(&e.states_at(t)));
}
