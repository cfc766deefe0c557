//! The lag model of `perf/sectors.md`: traces of real scenes (`engine::trace`) fed to a
//! model of sectors that run ahead by a lag. A measurement, run by hand:
//! `PANFLOW_TRACE="CONFIG|SKIP|EVENTS|set1;set2" cargo test --profile ci --lib trace_model -- --ignored --nocapture`.

use crate::config::{Config, SceneKind};
use crate::engine::trace::*;
use crate::engine::{Engine, EventQueue, FreeFlight, Observer, PairLaw, Walls};
use crate::io::progress::Progress;
use std::collections::{HashMap, HashSet};

struct Trace {
    events: Vec<Traced>,
    dims: [u32; 3],
    origin: glam::DVec3,
    width: glam::DVec3,
    /// Sector-independent: each particle's cell at the trace's start (by external id).
    cells0: Vec<u32>,
    scene: SceneKind,
}

fn record<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue>(
    e: &mut Engine<F, P, W, O, Q>,
    skip: u64,
    m: usize,
    scene: SceneKind,
) -> Trace {
    e.run_until(f64::INFINITY, skip);
    let cells0 = e.cells_by_id().0;
    let mut events = Vec::with_capacity(m);
    let mut t = Traced::default();
    let t0 = std::time::Instant::now();
    for _ in 0..m {
        if !e.step_traced(&mut t) {
            break;
        }
        events.push(t.clone());
    }
    eprintln!(
        "traced {} events in {:.1} s",
        events.len(),
        t0.elapsed().as_secs_f64()
    );
    let g = e.cells_by_id().1;
    Trace {
        events,
        dims: g.dims(),
        // The outer cells of a bounded axis reach to infinity: the first cell's upper face.
        origin: g.bounds(0).1 - g.cell_width(),
        width: g.cell_width(),
        cells0,
        scene,
    }
}

/// A layout: the sector of each cell.
fn layouts(tr: &Trace) -> Vec<(String, usize, Vec<u32>)> {
    let d = tr.dims;
    let n = (d[0] * d[1] * d[2]) as usize;
    let coords = |c: u32| [c % d[0], (c / d[0]) % d[1], c / (d[0] * d[1])];
    let mut out = Vec::new();
    let slab = |p: u32| {
        (0..n as u32)
            .map(|c| coords(c)[0] * p / d[0])
            .collect::<Vec<_>>()
    };
    match tr.scene {
        SceneKind::Box => {
            for p in [2, 4, 8] {
                out.push((format!("slabs x {p}"), p as usize, slab(p)));
            }
            let kd = |sx: u32, sy: u32, sz: u32| {
                (0..n as u32)
                    .map(|c| {
                        let k = coords(c);
                        k[0] * sx / d[0] + sx * (k[1] * sy / d[1] + sy * (k[2] * sz / d[2]))
                    })
                    .collect::<Vec<_>>()
            };
            out.push(("k-d 2x2".into(), 4, kd(2, 2, 1)));
            out.push(("k-d 2x2x2".into(), 8, kd(2, 2, 2)));
        }
        _ => {
            for p in [2u32, 3, 4, 8] {
                // Wedges about the pan's axis (x = y = 0), by the cell centre's angle;
                // the outer cells reach to infinity: their centre is taken one cell in.
                let w: Vec<u32> = (0..n as u32)
                    .map(|c| {
                        let k = coords(c);
                        let x = tr.origin.x + (k[0] as f64 + 0.5) * tr.width.x;
                        let y = tr.origin.y + (k[1] as f64 + 0.5) * tr.width.y;
                        let a = y.atan2(x) + std::f64::consts::PI;
                        ((a / std::f64::consts::TAU * p as f64) as u32).min(p - 1)
                    })
                    .collect();
                out.push((format!("wedges {p}"), p as usize, w));
            }
        }
    }
    out
}

fn analyse(tr: &Trace, name: &str, p: usize, sector_of_cell: &[u32]) {
    let ev = &tr.events;
    let m = ev.len();
    // Each event's sector: its particle's cell's when popped.
    let sec: Vec<u32> = ev.iter().map(|e| sector_of_cell[e.cell as usize]).collect();
    // Item owners as the trace goes (particles by their cell), for the border counts.
    let mut cell_of: Vec<u32> = tr.cells0.clone();
    let mut border = 0u64;
    let mut cross_writes = 0u64;
    let mut per_sector = vec![0u64; p];
    for (k, e) in ev.iter().enumerate() {
        let s = sec[k];
        per_sector[s as usize] += 1;
        let owner = |x: Item, cell_of: &[u32]| -> u32 {
            let v = (x & 0xffff_ffff) as u32;
            match x >> 32 {
                CELL => sector_of_cell[v as usize],
                _ => sector_of_cell[cell_of[v as usize] as usize],
            }
        };
        let foreign_read = e.reads.iter().any(|&x| owner(x, &cell_of) != s);
        let foreign_write = e.writes.iter().any(|&x| owner(x, &cell_of) != s);
        if foreign_read || foreign_write {
            border += 1;
        }
        if foreign_write {
            cross_writes += 1;
        }
        if e.kind == 2 {
            cell_of[e.who as usize] = e.to;
        }
    }
    let span = ev[m - 1].time - ev[0].time;
    let rate = m as f64 / span / p as f64;
    // Per item, its accesses in order: (event, is_write).
    let mut acc: HashMap<Item, Vec<(u32, bool)>> = HashMap::new();
    for (k, e) in ev.iter().enumerate() {
        for &x in &e.writes {
            acc.entry(x).or_default().push((k as u32, true));
        }
        for &x in &e.reads {
            acc.entry(x).or_default().push((k as u32, false));
        }
    }
    // Events of each sector in order, for counting and for the taint walk.
    let mut of_sector: Vec<Vec<u32>> = vec![Vec::new(); p];
    for (k, &s) in sec.iter().enumerate() {
        of_sector[s as usize].push(k as u32);
    }
    let mut line = format!(
        "{name:>12}: {:5.1}% border events, {:5.2}% write across, imbalance {:.3};",
        100.0 * border as f64 / m as f64,
        100.0 * cross_writes as f64 / m as f64,
        *per_sector.iter().max().unwrap() as f64 * p as f64 / m as f64
    );
    for lag in [16.0, 64.0, 256.0, 1024.0] {
        let delta = lag / rate;
        // Conflicts: a write by G at t' read by L ≠ G in (t', t' + δ].
        let mut conflicts: HashSet<(u32, u32)> = HashSet::new();
        for list in acc.values() {
            for (a, &(g, w)) in list.iter().enumerate() {
                if !w {
                    continue;
                }
                let (tg, sg) = (ev[g as usize].time, sec[g as usize]);
                for &(l, _) in &list[a + 1..] {
                    let tl = ev[l as usize].time;
                    if tl > tg + delta {
                        break;
                    }
                    let sl = sec[l as usize];
                    if sl != sg && tl > tg {
                        conflicts.insert((g, sl));
                    }
                }
            }
        }
        let (mut whole, mut reached) = (0u64, 0u64);
        for &(g, l) in &conflicts {
            let tg = ev[g as usize].time;
            let evs = &of_sector[l as usize];
            let from = evs.partition_point(|&k| ev[k as usize].time <= tg);
            let to = evs.partition_point(|&k| ev[k as usize].time <= tg + delta);
            whole += (to - from) as u64;
            // Undone: an event that read a changed item, or that wrote an item an
            // undone event read (it must be redone from the value that one saw).
            let mut tainted: HashSet<Item> = ev[g as usize].writes.iter().copied().collect();
            let mut touched: HashSet<Item> = HashSet::new();
            for &k in &evs[from..to] {
                let e = &ev[k as usize];
                if e.reads.iter().any(|x| tainted.contains(x))
                    || e.writes.iter().any(|x| touched.contains(x))
                {
                    reached += 1;
                    tainted.extend(e.writes.iter().copied());
                    touched.extend(e.reads.iter().copied());
                }
            }
        }
        // Each ordered pair leads half of the time.
        let f = 0.5 / m as f64;
        line += &format!(
            "  lag {lag:>4}: {:.4} conflicts/ev, undo whole {:.4}, reached {:.4}",
            conflicts.len() as f64 * f,
            whole as f64 * f,
            reached as f64 * f
        );
    }
    println!("{line}");
}

#[test]
#[ignore = "a measurement for perf/sectors.md, minutes: PANFLOW_TRACE=\"CONFIG|SKIP|EVENTS|sets\" cargo test --profile ci --lib trace_model -- --ignored --nocapture (trace_model_runs_on_a_small_box checks the same code in the default run)"]
fn trace_model() {
    let spec = std::env::var("PANFLOW_TRACE").unwrap_or_else(|_| {
        "box.toml|2000000|400000|particles.n=256000;box.packing_fraction=0.45;init.kind=fcc".into()
    });
    measure(&spec);
}

/// The measurement's code on a small box, so that it keeps working between its runs:
/// it traces what it was asked to.
#[test]
fn trace_model_runs_on_a_small_box() {
    let traced =
        measure("box.toml|2000|3000|particles.n=4000;box.packing_fraction=0.45;init.kind=fcc");
    assert_eq!(traced, 3000);
}

/// Trace `spec` (`CONFIG|SKIP|EVENTS|set1;set2`) and print the model's table for each
/// layout; returns the events traced.
fn measure(spec: &str) -> usize {
    let parts: Vec<&str> = spec.split('|').collect();
    let path = format!("{}/configs/{}", env!("CARGO_MANIFEST_DIR"), parts[0]);
    let sets: Vec<String> = parts[3]
        .split(';')
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    let cfg = Config::load(Some(std::path::Path::new(&path)), &sets).unwrap();
    let (skip, m): (u64, usize) = (parts[1].parse().unwrap(), parts[2].parse().unwrap());
    let params = crate::engine::EngineParams {
        sectors: 1,
        ..super::engine_params(&cfg)
    };
    let tr = match cfg.scene {
        SceneKind::Box => {
            let (states, l) =
                crate::scene::periodic_box::initial_state(&cfg, params, &Progress::hidden())
                    .unwrap();
            let law = crate::engine::Smooth {
                sigma: 1.0,
                restitution: crate::engine::Elastic,
            };
            let mut e: Engine<_, _, _> =
                crate::scene::periodic_box::engine(law, states, l, params, 0.0).unwrap();
            record(&mut e, skip, m, cfg.scene)
        }
        _ => {
            let pan = crate::scene::pan::Pan::from_config(&cfg);
            let (states, t) = pan
                .initial_state(&cfg, params, &Progress::hidden())
                .unwrap();
            let mut e: crate::scene::pan::PanEngine<()> =
                pan.engine(&cfg, pan.motion, states, params, t).unwrap();
            record(&mut e, skip, m, cfg.scene)
        }
    };
    println!("{spec}: {} events", tr.events.len());
    for (name, p, map) in layouts(&tr) {
        analyse(&tr, &name, p, &map);
    }
    tr.events.len()
}
