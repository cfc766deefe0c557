//! Renumbering the records (`engine/serial/order.rs`) is a relabelling: the events after
//! it, and every state, are those of a run that never renumbers, bit for bit.

use panflow::config::Config;
use panflow::engine::{Engine, LogEntry, State};
use panflow::engine::{EngineParams, EventLog, FreeFlight, PairLaw, Walls};
use panflow::scene::init::{rng, uniform};
use panflow::scene::pan::PanEngine;
use panflow::scene::periodic_box;

use crate::common::box_start;

/// Run `a` in stretches of `stretch` events, relabelled between them along the curve and
/// at random, and `b` straight through: same log, same clock, same counters, same
/// states bit for bit.
fn relabelled_runs_agree<F: FreeFlight, P: PairLaw, W: Walls>(
    mut a: Engine<F, P, W, EventLog>,
    mut b: Engine<F, P, W, EventLog>,
    stretch: u64,
) {
    let mut r = rng(7);
    for k in 0..4 {
        a.run_until(f64::INFINITY, stretch);
        if k % 2 == 0 {
            a.renumber_now();
        } else {
            // Fisher–Yates.
            let mut order: Vec<u32> = (0..a.len() as u32).collect();
            for i in (1..order.len()).rev() {
                let j = ((uniform(&mut r) * (i + 1) as f64) as usize).min(i);
                order.swap(i, j);
            }
            a.renumber(&order);
        }
    }
    b.run_until(f64::INFINITY, 4 * stretch);
    assert_eq!(a.counters(), b.counters());
    assert_eq!(a.time().to_bits(), b.time().to_bits());
    let (la, lb): (Vec<LogEntry>, Vec<LogEntry>) =
        (a.take_observer().entries, b.take_observer().entries);
    assert_eq!(la.len() as u64, 4 * stretch);
    let first = la.iter().zip(&lb).position(|(x, y)| x != y);
    assert_eq!(first, None, "the logs part at event {first:?}");
    let t = a.time();
    let bits = |s: &[State]| -> Vec<[u64; 9]> {
        s.iter()
            .map(|s| {
                let v = [s.pos.to_array(), s.vel.to_array(), s.spin.to_array()].concat();
                std::array::from_fn(|k| v[k].to_bits())
            })
            .collect()
    };
    assert_eq!(bits(&a.states_at(t)), bits(&b.states_at(t)));
}

#[test]
fn renumbering_changes_no_bit_in_the_box() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/box.toml")).unwrap();
    let sets = ["particles.n=4000", "box.packing_fraction=0.45"].map(String::from);
    let cfg = Config::from_toml(&text, &sets).unwrap();
    let (states, length) = box_start(&cfg);
    let law = panflow::engine::Smooth {
        sigma: 1.0,
        restitution: panflow::engine::Elastic,
    };
    let mk = || {
        periodic_box::engine::<_, EventLog>(
            law,
            states.clone(),
            length,
            EngineParams::default(),
            0.0,
        )
        .unwrap()
    };
    relabelled_runs_agree(mk(), mk(), 40_000);
}

#[test]
fn renumbering_changes_no_bit_in_the_pan() {
    // The paper's pan: gravity, moving walls, rough spheres with spin, the TC model.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml"))
        .unwrap();
    let cfg = Config::from_toml(&text, &[]).unwrap();
    let (pan, start) = crate::common::pan_start(&cfg);
    let mk = || -> PanEngine<EventLog> {
        pan.engine(
            &cfg,
            pan.motion,
            start.clone(),
            EngineParams::default(),
            0.0,
        )
        .unwrap()
    };
    relabelled_runs_agree(mk(), mk(), 30_000);
}
