//! The sector engine (issues 21, 30): each sector's interior events run on the serial
//! loop's own code from a calendar of its own, the border zone's events apart, and give
//! the serial loop's events, bit for bit, on any sector and thread count. Each system
//! runs the serial loop and the sector engine through the real pipeline and asserts from
//! `summary.json` that the sector engine ran, that events crossed its border zone, and
//! that the hash, events and collisions are the serial loop's. The default run takes
//! every system on a short matrix of sector and thread counts (`SHORT_CASES`); the long
//! runs of `.ci/run` take the full one (`CASES`: 2, 3, 4 and 8 sectors over 1, 2, 3, 4
//! and 8 threads). The lag test is the hold-back schedule's successor: it makes the
//! interiors run past their bound so that violations happen, and asserts their repair.

use panflow::config::Config;
use serde_json::Value;

fn run(name: &str, config: Option<&str>, sets: &[String]) -> Value {
    let path = config.map(|c| format!("{}/configs/{c}", env!("CARGO_MANIFEST_DIR")));
    let cfg = Config::load(path.as_deref().map(std::path::Path::new), sets).unwrap();
    let dir = super::common::scratch(&format!("par-{name}"));
    panflow::run::run(&cfg, &dir)
        .unwrap_or_else(|e| panic!("{name}: {e:#}"))
        .summary
}

/// What must not depend on the schedule.
fn key(s: &Value) -> (String, u64, u64) {
    (
        s["final_state_hash"].as_str().unwrap().to_string(),
        s["collisions"].as_u64().unwrap(),
        s["events"].as_u64().unwrap(),
    )
}

/// Sector count and threads asked for. Threads beyond the cores run as the cores
/// (`Engine::threads`), so on a small machine 3, 4 and 8 threads check that the count
/// asked for changes nothing.
const CASES: [(usize, usize); 8] = [
    (2, 1),
    (2, 2),
    (3, 2),
    (3, 3),
    (4, 1),
    (4, 4),
    (8, 2),
    (8, 8),
];

/// The default run's matrix: each sector count on two threads (the phases on both: even
/// shares, 2 + 1 and 4 + 4 sectors), and two sectors on one (the one-thread superstep;
/// the long set's resumed checkpoints run four sectors on one, two and three threads).
const SHORT_CASES: [(usize, usize); 5] = [(2, 1), (2, 2), (3, 2), (4, 2), (8, 2)];

/// A system every sector path is checked on: its name, config file and settings.
type System = (&'static str, Option<&'static str>, &'static [&'static str]);

const DENSE_BOX: System = (
    "box-32000",
    Some("box.toml"),
    &[
        "particles.n=32000",
        "box.packing_fraction=0.45",
        "init.kind=fcc",
        "run.equilibrate=1e9",
        "run.max_events=150000",
    ],
);
const ROUGH_BOX: System = (
    "box-rough",
    Some("box.toml"),
    &[
        "particles.n=4000",
        "box.packing_fraction=0.30",
        "init.kind=fcc",
        "collisions.model=rough",
        "collisions.restitution=0.9",
        "collisions.beta0=0.2",
        "run.equilibrate=1",
        "run.duration=1",
    ],
);
const PAPER_PAN: System = ("pan", None, &["run.equilibrate=0.2", "run.duration=0.1"]);
const LARGE_PAN: System = (
    "pan-large",
    Some("large.toml"),
    &["run.equilibrate=0.02", "run.duration=0.01"],
);
/// The laboratory pan (N = 33 300) from its pour: the bed falls into the pan, so spheres
/// cross from one sector's interior into another's from the first events on.
const LABORATORY_PAN: System = (
    "pan-experiment",
    Some("experiment.toml"),
    &["run.equilibrate=0.05", "run.duration=0.01"],
);
/// The busiest border (the 1 kHz pan) under the full invariant check, which reads every
/// calendar.
const FAST_PAN_CHECKED: System = (
    "pan-1kHz-full",
    None,
    &[
        "forcing.frequency_hz=1000",
        "run.equilibrate=0.02",
        "run.duration=0.02",
        "run.invariants=full",
    ],
);
/// A box that checkpoints, whose engine is rebuilt and cut again at each checkpoint as a
/// resumed run's is.
const CHECKPOINTED_BOX: System = (
    "box-checkpoints",
    Some("box.toml"),
    &[
        "particles.n=2000",
        "init.kind=fcc",
        "run.equilibrate=2",
        "run.duration=2",
        "run.checkpoint_every=1",
    ],
);

/// The serial loop's hash, events and collisions, then the same from each of `cases`,
/// with what the sector engine counted checked on the way.
fn same_on((name, config, sets): System, cases: &[(usize, usize)]) -> Vec<Value> {
    let with = |extra: &[String]| -> Vec<String> {
        sets.iter()
            .map(|s| s.to_string())
            .chain(extra.iter().cloned())
            .collect()
    };
    let serial = run(
        &format!("{name}-serial"),
        config,
        &with(&["engine.sectors=1".into()]),
    );
    assert_eq!(serial["engine_path"], "serial");
    assert!(serial["sector_engine"].is_null());
    let want = key(&serial);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = Vec::new();
    for &(sectors, threads) in cases {
        let label = format!("{name}: {sectors} sectors, {threads} threads");
        let s = run(
            &format!("{name}-{sectors}-{threads}"),
            config,
            &with(&[
                format!("engine.sectors={sectors}"),
                format!("engine.threads={threads}"),
            ]),
        );
        assert_eq!(s["engine_path"], "sectors", "{label}");
        assert_eq!(s["threads_requested"], threads, "{label}");
        let ran = s["threads"].as_u64().unwrap() as usize;
        assert!(
            (1..=threads.min(cores)).contains(&ran),
            "{label}: {ran} threads"
        );
        let z = &s["sector_engine"];
        assert_eq!(z["sectors"], sectors, "{label}");
        let phases = z["parallel_phases"].as_u64().unwrap();
        if ran == 1 {
            assert_eq!(phases, 0, "{label}");
        } else if sectors == 2 {
            // Two sectors have an interior on every system: both threads ran in it.
            assert!(phases > 0, "{label}: no phase ran on two threads");
        }
        let (border, steps, events) = (
            z["border_events"].as_u64().unwrap(),
            z["supersteps"].as_u64().unwrap(),
            s["events"].as_u64().unwrap(),
        );
        assert!(
            border > 0 && border < events && steps > 1,
            "{label}: {border} border events of {events} in {steps} supersteps"
        );
        assert_eq!(
            (z["violations"].as_u64(), z["repairs"].as_u64()),
            (Some(0), Some(0)),
            "{label}: without a lag nothing runs past its bound"
        );
        assert_eq!(key(&s), want, "{label}");
        eprintln!(
            "{label}: {events} events, {:.1}% border in {} pieces, {:.1} events per \
             superstep, {} late border and {} late interior entries, {} parallel phases, \
             {} of {} waits parked",
            100.0 * z["border_fraction"].as_f64().unwrap(),
            z["border_pieces"],
            z["events_per_superstep"].as_f64().unwrap(),
            z["late_border_events"],
            z["late_interior_events"],
            z["parallel_phases"],
            z["parked_waits"],
            z["waits"]
        );
        out.push(s);
    }
    out
}

/// Every system on the short matrix: each sector count, on one thread and on two.
#[test]
fn the_sector_engine_gives_the_serial_events_on_every_system() {
    for system in [
        DENSE_BOX,
        ROUGH_BOX,
        PAPER_PAN,
        LARGE_PAN,
        LABORATORY_PAN,
        FAST_PAN_CHECKED,
        CHECKPOINTED_BOX,
    ] {
        same_on(system, &SHORT_CASES);
    }
}

#[test]
#[ignore = "long (the full thread-count matrix; the default run keeps a short one): cargo test --profile ci --test suite -- --ignored"]
fn the_boxes_are_the_same_on_every_count() {
    for system in [DENSE_BOX, ROUGH_BOX, CHECKPOINTED_BOX] {
        same_on(system, &CASES);
    }
}

#[test]
#[ignore = "long (the full thread-count matrix; the default run keeps a short one): cargo test --profile ci --test suite -- --ignored"]
fn the_pans_are_the_same_on_every_count() {
    for system in [PAPER_PAN, LARGE_PAN, FAST_PAN_CHECKED] {
        same_on(system, &CASES);
    }
    let runs = same_on(LABORATORY_PAN, &CASES);
    assert!(
        runs.iter()
            .all(|s| s["sector_engine"]["handovers"].as_u64().unwrap() > 0),
        "no sphere's event was handed from one calendar to another"
    );
}

/// An elastic box of `n` spheres at η = 0.45 from its FCC start: the law, the states and
/// the box's side.
fn elastic_fcc_box(
    n: usize,
) -> (
    panflow::engine::Smooth<panflow::engine::Elastic>,
    Vec<panflow::engine::State>,
    f64,
) {
    let cfg = Config::load(
        Some(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/configs/box.toml"
        ))),
        &[
            format!("particles.n={n}"),
            "box.packing_fraction=0.45".into(),
            "init.kind=fcc".into(),
        ],
    )
    .unwrap();
    let (states, l) = super::common::box_start(&cfg);
    let law = panflow::engine::Smooth {
        sigma: 1.0,
        restitution: panflow::engine::Elastic,
    };
    (law, states, l)
}

/// The sector engine's test knob (issue 30, item 3): a lag lets each sector's interior run past
/// the earliest border event, so border events find spheres that ran ahead of them. The
/// border calendar's lazy-clock test must see each one, and the repair (the checkpoint
/// taken at the stretch's start, its span redone in the serial order) must give back
/// the serial loop's events exactly. With no lag nothing is found and nothing repaired.
#[test]
fn a_lag_past_the_border_is_caught_and_repaired() {
    use panflow::engine::{Engine, EngineParams};
    use panflow::scene::periodic_box;
    let (law, states, l) = elastic_fcc_box(8000);
    let direct = |sectors: usize, lag: f64| {
        let params = EngineParams {
            sectors,
            zone_lag: lag,
            ..EngineParams::default()
        };
        let mut e: Engine<_, _, _> =
            periodic_box::engine(law, states.clone(), l, params, 0.0).unwrap();
        e.run_until(f64::INFINITY, 200_000);
        let out = (
            panflow::io::hash::state_hash(&e.states_at(e.time())),
            e.counters().events,
            e.counters().collisions(),
        );
        (out, e.sector_stats().map(|(z, _)| z), e.fault(1e-10))
    };
    let (serial, none, _) = direct(1, 0.0);
    assert!(none.is_none());
    let (exact, z, fault) = direct(2, 0.0);
    let z = z.expect("the sector engine ran");
    assert_eq!((z.violations, z.repairs), (0, 0), "without a lag");
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(exact, serial, "the sector engine without a lag");
    let (lagged, z, fault) = direct(2, 256.0);
    let z = z.expect("the sector engine ran");
    eprintln!(
        "lag 256: {} violations ({} of interior spheres), {} repairs, {} events undone, {} late \
         border events",
        z.violations, z.violations_interior, z.repairs, z.events_undone, z.late_border_events
    );
    assert!(
        z.violations > 0 && z.repairs > 0,
        "a lag of 256 events broke nothing"
    );
    assert!(z.events_undone > 0);
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(lagged, serial, "the repaired run");
    // Through the pipeline, with samples between stretches and the pan's walls.
    let pan = |name: &str, extra: &[&str]| {
        let sets: Vec<String> = ["run.equilibrate=0.1", "run.duration=0.05"]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
        run(name, None, &sets)
    };
    let serial = pan("lag-serial", &["engine.sectors=1"]);
    let lagged = pan("lag-sectors", &["engine.sectors=2", "engine.zone_lag=64"]);
    let z = &lagged["sector_engine"];
    assert!(z["repairs"].as_u64().unwrap() > 0, "the pan: no repair");
    assert_eq!(key(&lagged), key(&serial), "the pan's repaired run");
}

/// The one statement of what each kind of event reads and writes is `engine/trace.rs`;
/// the sector engine's cut rests on its reach (`layout::HALO`): an event touches no
/// record, list or cell row farther than `HALO` cells from its particle's cell, so two
/// events whose cells lie farther apart than that from each other's sector commute.
/// Traced on a dense box, every item of every event lies within the reach.
#[test]
fn every_event_touches_only_what_lies_within_the_sectors_reach() {
    use panflow::engine::sectors::layout::HALO;
    use panflow::engine::trace::{CELL, LIST, RECORD, Traced};
    use panflow::engine::{Engine, EngineParams};
    use panflow::scene::periodic_box;
    let (law, states, l) = elastic_fcc_box(4000);
    let mut e: Engine<_, _, _> =
        periodic_box::engine(law, states, l, EngineParams::default(), 0.0).unwrap();
    let mut t = Traced::default();
    let (mut kinds, mut farthest) = ([0u64; 4], 0u32);
    for _ in 0..20_000 {
        assert!(e.step_traced(&mut t));
        let (cells, grid) = e.cells_by_id();
        let dims = grid.dims();
        // Cells apart along the worst axis, the box being periodic.
        let apart = |a: u32, b: u32| {
            let (ka, kb) = (grid.coords(a), grid.coords(b));
            (0..3)
                .map(|x| {
                    let d = ka[x].abs_diff(kb[x]);
                    d.min(dims[x] - d)
                })
                .max()
                .unwrap()
        };
        for &item in t.reads.iter().chain(&t.writes) {
            let (kind, x) = (item >> 32, item as u32);
            let cell = match kind {
                RECORD | LIST => cells[x as usize],
                CELL => x,
                _ => unreachable!("item kind {kind}"),
            };
            let d = apart(t.cell, cell);
            farthest = farthest.max(d);
            assert!(
                d <= HALO,
                "a {} event of id {} in cell {} touches item {item:#x} {d} cells away",
                ["pair", "stale", "shell", "wall"][t.kind as usize],
                t.who,
                t.cell
            );
        }
        kinds[t.kind as usize] += 1;
    }
    eprintln!("events by kind {kinds:?}; the farthest item {farthest} cells away");
    assert!(kinds[0] > 0 && kinds[1] > 0 && kinds[2] > 0, "{kinds:?}");
    assert_eq!(
        farthest, HALO,
        "the reach is exactly HALO: a rebuild's new rows"
    );
}
