//! The sector engine (issue 21): sectors that own their particles run ahead of each
//! other on their threads and undo what a border proves wrong, and give the serial loop's
//! events, bit for bit, on any sector and thread count. Each system runs the serial loop
//! and the sector engine on 2, 3, 4 and 8 sectors over 1, 2, 3, 4 and 8 threads through
//! the real pipeline, plus one schedule that holds a sector back on purpose (the default
//! run keeps this matrix for the dense box and the large pan, a short one for the paper's
//! pan, and leaves the rest to the long runs of `.ci/run`), and asserts
//! from `summary.json` that the sector engine ran, that events crossed borders, that the
//! held-back schedule undid work, and that the hash, events and collisions are the serial
//! loop's.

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

/// Sector count, threads asked for, held-back seed (0: a free schedule). Threads beyond
/// the cores run as the cores (`Engine::threads`), so on a small machine 3, 4 and 8
/// threads check that the count asked for changes nothing.
const CASES: [(usize, usize, u64); 7] = [
    (2, 2, 0),
    (3, 3, 0),
    (4, 1, 0),
    (4, 4, 0),
    (8, 8, 0),
    (8, 2, 0),
    (3, 1, 7),
];

/// The short matrix of the default run: two sectors on two threads, four on one, and a
/// held-back schedule on one thread (the full matrix is `CASES`, in the long runs).
const SHORT_CASES: [(usize, usize, u64); 3] = [(2, 2, 0), (4, 1, 0), (3, 1, 7)];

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
/// cross wedge borders and migrate from the first events on.
const LABORATORY_PAN: System = (
    "pan-experiment",
    Some("experiment.toml"),
    &["run.equilibrate=0.05", "run.duration=0.01"],
);

/// The serial loop's hash, events and collisions, then the same from each case.
fn same_on_every_count(name: &str, config: Option<&str>, sets: &[&str]) -> Vec<Value> {
    same_on(name, config, sets, &CASES)
}

/// The serial loop's hash, events and collisions, then the same from each of `cases`.
fn same_on(
    name: &str,
    config: Option<&str>,
    sets: &[&str],
    cases: &[(usize, usize, u64)],
) -> Vec<Value> {
    let base: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let with = |extra: &[String]| {
        let mut v = base.clone();
        v.extend_from_slice(extra);
        v
    };
    let serial = run(
        &format!("{name}-serial"),
        config,
        &with(&["engine.sectors=1".into()]),
    );
    assert_eq!(serial["engine_path"], "serial");
    assert!(serial["sector_engine"].is_null());
    let want = key(&serial);
    let mut out = Vec::new();
    for &(sectors, threads, hold) in cases {
        let label = format!("{name}: {sectors} sectors, {threads} threads, held back {hold}");
        let s = run(
            &format!("{name}-{sectors}-{threads}-{hold}"),
            config,
            &with(&[
                format!("engine.sectors={sectors}"),
                format!("engine.threads={threads}"),
                format!("engine.hold_back={hold}"),
            ]),
        );
        assert_eq!(
            s["engine_path"], "sectors",
            "{label}: not the sector engine"
        );
        assert_eq!(s["threads_requested"], threads, "{label}");
        let ran = s["threads"].as_u64().unwrap() as usize;
        assert!((1..=threads).contains(&ran), "{label}: {ran} threads");
        let e = &s["sector_engine"];
        assert!(
            e["sectors"].as_u64().unwrap() as usize >= sectors,
            "{label}"
        );
        let per: Vec<u64> = e["events_per_sector"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(per.len() as u64, e["sectors"].as_u64().unwrap(), "{label}");
        assert_eq!(
            per.iter().sum::<u64>(),
            want.2,
            "{label}: events per sector do not add up to the run's"
        );
        assert!(e["load_imbalance"].as_f64().unwrap() >= 1.0, "{label}");
        assert!(
            e["border_events"].as_u64().unwrap() > 0 && e["messages"].as_u64().unwrap() > 0,
            "{label}: nothing crossed a border"
        );
        if hold != 0 {
            assert!(
                e["events_undone"].as_u64().unwrap() > 0
                    && e["undo_episodes"].as_u64().unwrap() > 0,
                "{label}: the held-back schedule undid nothing"
            );
        }
        assert_eq!(key(&s), want, "{label}");
        eprintln!(
            "{label}: {} events, {} on borders, {} undone in {} episodes, imbalance {:.2}",
            s["events"],
            e["border_events"],
            e["events_undone"],
            e["undo_episodes"],
            e["load_imbalance"].as_f64().unwrap()
        );
        out.push(s);
    }
    out
}

#[test]
fn the_dense_box_is_the_same_on_every_count() {
    let (name, config, sets) = DENSE_BOX;
    same_on_every_count(name, config, sets);
}

#[test]
#[ignore = "long (the full thread-count matrix; the default run keeps one size of it): cargo test --profile ci --test suite -- --ignored"]
fn the_rough_inelastic_box_is_the_same_on_every_count() {
    let (name, config, sets) = ROUGH_BOX;
    same_on_every_count(name, config, sets);
}

/// The pan's border traffic in the default run: the paper's pan over a short span on the
/// short matrix (the full one is a long run).
#[test]
fn the_paper_pan_is_the_same_on_a_short_span() {
    same_on(
        "pan-short",
        None,
        &["run.equilibrate=0.1", "run.duration=0.05"],
        &SHORT_CASES,
    );
}

#[test]
#[ignore = "long (the full thread-count matrix; the default run keeps one size of it): cargo test --profile ci --test suite -- --ignored"]
fn the_paper_pan_is_the_same_on_every_count() {
    let (name, config, sets) = PAPER_PAN;
    same_on_every_count(name, config, sets);
}

#[test]
fn the_large_pan_is_the_same_on_every_count() {
    let (name, config, sets) = LARGE_PAN;
    same_on_every_count(name, config, sets);
}

#[test]
#[ignore = "long (the full thread-count matrix; the default run keeps one size of it): cargo test --profile ci --test suite -- --ignored"]
fn the_laboratory_pan_is_the_same_on_every_count() {
    let (name, config, sets) = LABORATORY_PAN;
    let runs = same_on_every_count(name, config, sets);
    assert!(
        runs.iter()
            .any(|s| s["sector_engine"]["migrations"].as_u64().unwrap() > 0),
        "no sphere crossed a wedge border"
    );
}

/// Heavy undo on purpose: sector 0 is held back and messages wait in their inboxes, on
/// one thread and on two, so that most border messages arrive after their receiver ran
/// past them. Every undo must give back exactly the serial loop's events.
#[test]
fn a_held_back_sector_undoes_much_and_changes_nothing() {
    let sets = |extra: &[&str]| -> Vec<String> {
        ["run.equilibrate=0.2", "run.duration=0.1"]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect()
    };
    let serial = run("held-serial", None, &sets(&["engine.sectors=1"]));
    for (threads, seed) in [(1, 3), (2, 5)] {
        let t = format!("engine.threads={threads}");
        let h = format!("engine.hold_back={seed}");
        let s = run(
            &format!("held-{threads}"),
            None,
            &sets(&["engine.sectors=8", &t, &h]),
        );
        let e = &s["sector_engine"];
        let (undone, events) = (
            e["events_undone"].as_u64().unwrap(),
            s["events"].as_u64().unwrap(),
        );
        eprintln!(
            "held back on {threads} threads: {undone} of {events} events undone, {} late messages of {}",
            e["late_messages"], e["messages"]
        );
        assert!(
            undone * 100 > events,
            "{threads} threads: only {undone} of {events} events undone"
        );
        assert!(e["late_messages"].as_u64().unwrap() * 4 > e["messages"].as_u64().unwrap());
        assert_eq!(key(&s), key(&serial), "held back on {threads} threads");
    }
}

/// The zones of issue 30 (`engine.scheme = "zones"`, one thread): each sector's interior
/// events from its own calendar on the serial loop's code, up to the earliest border
/// event, then the border events. On each system and sector count they give the serial
/// loop's hash, events and collisions (an event budget is cut on the serial event: the
/// dense box stops on one), with border events and supersteps counted.
#[test]
fn the_zones_give_the_serial_events_on_every_sector_count() {
    // The busiest border (the 1 kHz pan) under the full invariant check, which reads
    // every calendar; and a box that checkpoints, whose engine is rebuilt and cut again
    // at each checkpoint as a resumed run's is.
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
    for (name, config, sets) in [
        DENSE_BOX,
        ROUGH_BOX,
        PAPER_PAN,
        LARGE_PAN,
        LABORATORY_PAN,
        FAST_PAN_CHECKED,
        CHECKPOINTED_BOX,
    ] {
        let with = |extra: &[String]| -> Vec<String> {
            sets.iter()
                .map(|s| s.to_string())
                .chain(extra.iter().cloned())
                .collect()
        };
        let serial = run(
            &format!("zones-{name}-serial"),
            config,
            &with(&["engine.sectors=1".into()]),
        );
        // Each count on two threads (the phases on both: even shares, 2 + 1 and 4 + 4
        // sectors), and two sectors on one (the one-thread superstep; the long set's
        // resumed checkpoints run four sectors on one, two and three threads).
        for (sectors, threads) in [(2, 1), (2, 2), (3, 2), (4, 2), (8, 2)] {
            let label = format!("{name}: zones, {sectors} sectors, {threads} threads");
            let s = run(
                &format!("zones-{name}-{sectors}-{threads}"),
                config,
                &with(&[
                    format!("engine.sectors={sectors}"),
                    format!("engine.threads={threads}"),
                    "engine.scheme=zones".into(),
                ]),
            );
            assert_eq!(s["engine_path"], "zones", "{label}");
            let z = &s["zones"];
            assert_eq!(z["sectors"], sectors, "{label}");
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let phases = z["parallel_phases"].as_u64().unwrap();
            if threads == 1 {
                assert_eq!(phases, 0, "{label}");
            } else if threads <= cores && sectors == 2 {
                // Two sectors have an interior on every system: both threads ran in it.
                assert_eq!(s["threads"], threads, "{label}");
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
            assert_eq!(key(&s), key(&serial), "{label}");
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
        }
    }
}

/// The zones' test knob (issue 30, item 3): a lag lets each sector's interior run past
/// the earliest border event, so border events find spheres that ran ahead of them. The
/// border calendar's lazy-clock test must see each one, and the repair (the checkpoint
/// taken at the stretch's start, its span redone in the serial order) must give back
/// the serial loop's events exactly. With no lag nothing is found and nothing repaired.
#[test]
fn a_lag_past_the_border_is_caught_and_repaired() {
    use panflow::engine::{Elastic, Engine, EngineParams, SectorScheme, Smooth};
    use panflow::scene::periodic_box;
    let cfg = Config::load(
        Some(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/configs/box.toml"
        ))),
        &[
            "particles.n=8000".into(),
            "box.packing_fraction=0.45".into(),
            "init.kind=fcc".into(),
        ],
    )
    .unwrap();
    let (states, l) = super::common::box_start(&cfg);
    let law = Smooth {
        sigma: 1.0,
        restitution: Elastic,
    };
    let direct = |sectors: usize, lag: f64| {
        let params = EngineParams {
            sectors,
            scheme: SectorScheme::Zones,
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
        (out, e.zone_stats().map(|(z, _)| z), e.fault(1e-10))
    };
    let (serial, none, _) = direct(1, 0.0);
    assert!(none.is_none());
    let (exact, z, fault) = direct(2, 0.0);
    let z = z.expect("the zones ran");
    assert_eq!((z.violations, z.repairs), (0, 0), "without a lag");
    assert!(fault.is_none(), "{fault:?}");
    assert_eq!(exact, serial, "the zones without a lag");
    let (lagged, z, fault) = direct(2, 256.0);
    let z = z.expect("the zones ran");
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
    let lagged = pan(
        "lag-zones",
        &[
            "engine.sectors=2",
            "engine.scheme=zones",
            "engine.zone_lag=64",
        ],
    );
    let z = &lagged["zones"];
    assert!(z["repairs"].as_u64().unwrap() > 0, "the pan: no repair");
    assert_eq!(key(&lagged), key(&serial), "the pan's repaired run");
}
