//! The lazy engine and the paper's reference engine (advance everybody at every event)
//! produce the same events from the same start (issue 2).
//!
//! Horizon: the two engines round differently (the reference one adds many small
//! displacements), and hard-sphere dynamics amplify a perturbation by a factor of order
//! e per collision per particle. 10³ events in N = 1000 is about one collision per
//! particle, so an initial difference of ~1e-15 grows to ~1e-14: far inside the 1e-9
//! tolerance, while a wrong event (a missed collision, a bad partner) shows up as an
//! O(1) difference at once.

use panflow::config::Config;
use panflow::engine::{Elastic, Engine, EngineKind, EngineParams, EventLog, Processed, Smooth};
use panflow::scene::periodic_box;

fn start(eta: f64) -> (Vec<panflow::engine::State>, f64) {
    let cfg = Config::from_toml(
        "scene = \"box\"\n[init]\nkind = \"random\"\n",
        &[
            "particles.n=1000".into(),
            format!("box.packing_fraction={eta}"),
            "run.seed=5".into(),
        ],
    )
    .unwrap();
    super::common::box_start(&cfg)
}

fn compare(eta: f64) {
    let (states, l) = start(eta);
    let law = Smooth {
        sigma: 1.0,
        restitution: Elastic,
    };
    let mk = |kind| {
        let params = EngineParams {
            kind,
            ..EngineParams::default()
        };
        let mut e: Engine<_, _, _, EventLog> =
            periodic_box::engine(law, states.clone(), l, params, 0.0).unwrap();
        e.run_until(f64::INFINITY, 1000);
        e
    };
    let mut lazy = mk(EngineKind::Lazy);
    let mut reference = mk(EngineKind::Reference);
    // Physical events only, pairs unordered: when both partners hold the same collision,
    // which copy pops first is decided by round-off, and the other becomes a stale pop.
    let physical = |log: Vec<panflow::engine::LogEntry>| -> Vec<_> {
        log.into_iter()
            .filter(|e| !matches!(e.what, Processed::Stale(_)))
            .map(|mut e| {
                if let Processed::Pair(i, j) = e.what {
                    e.what = Processed::Pair(i.min(j), i.max(j));
                }
                e
            })
            .collect()
    };
    let (a, b) = (
        physical(lazy.take_observer().entries),
        physical(reference.take_observer().entries),
    );
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 600, "{} physical events", a.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x.what, y.what, "event {k} differs");
        assert!(
            (x.time - y.time).abs() <= 1e-12 * x.time.max(1.0),
            "event {k} time"
        );
    }
    let collisions = a
        .iter()
        .filter(|e| matches!(e.what, Processed::Pair(..)))
        .count();
    assert!(
        collisions > 300,
        "the horizon must hold real collisions ({collisions})"
    );
    // The last event's time itself differs by round-off; compare at the later one.
    let t = lazy.time().max(reference.time());
    assert!((lazy.time() - reference.time()).abs() <= 1e-12 * t);
    let (sa, sb) = (lazy.states_at(t), reference.states_at(t));
    let vmax = sa.iter().map(|s| s.vel.length()).fold(0.0, f64::max);
    for (p, q) in sa.iter().zip(&sb) {
        assert!(
            (p.pos - q.pos).length() <= 1e-9 * l,
            "positions differ: {} vs {}",
            p.pos,
            q.pos
        );
        assert!((p.vel - q.vel).length() <= 1e-9 * vmax, "velocities differ");
    }
}

#[test]
fn lazy_and_reference_agree_in_a_dilute_box() {
    compare(0.2);
}

#[test]
fn lazy_and_reference_agree_in_a_dense_box() {
    compare(0.45);
}

/// Every engine × every queue on one exact case (DynamO's scheduler × sorter matrix): the
/// bucketed calendar and the sorted-set reference queue give the same event log, event
/// for event and bit for bit, for the lazy and the reference engine alike, in 10⁴
/// events of a dense box (where ties and reschedules are common).
#[test]
fn every_engine_with_every_queue_gives_the_same_events() {
    use panflow::engine::{Calendar, EventQueue, NoWalls, ReferenceQueue, Straight};
    let (states, l) = start(0.45);
    let law = Smooth {
        sigma: 1.0,
        restitution: Elastic,
    };
    fn log<Q: EventQueue>(
        kind: EngineKind,
        law: Smooth<Elastic>,
        states: &[panflow::engine::State],
        l: f64,
    ) -> (Vec<panflow::engine::LogEntry>, String) {
        let params = EngineParams {
            kind,
            ..EngineParams::default()
        };
        let mut e: Engine<_, _, _, EventLog, Q> = Engine::new(
            Straight,
            law,
            NoWalls,
            periodic_box::geometry(l),
            states.to_vec(),
            0.0,
            params,
        )
        .unwrap();
        e.run_until(f64::INFINITY, 10_000);
        let hash = panflow::io::hash::state_hash(&e.states_at(e.time()));
        (e.take_observer().entries, hash)
    }
    for kind in [EngineKind::Lazy, EngineKind::Reference] {
        let (a, ha) = log::<Calendar>(kind, law, &states, l);
        let (b, hb) = log::<ReferenceQueue>(kind, law, &states, l);
        assert_eq!(a.len(), 10_000);
        assert!(a == b, "{kind:?}: the queues disagree");
        assert_eq!(ha, hb, "{kind:?}: final states differ");
    }
}
