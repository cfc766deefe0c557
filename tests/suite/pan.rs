//! The pan scene (issue 3): lazy = reference from the same start, and energy bookkeeping
//! with every dissipation switched off and the pan at rest.

use panflow::config::Config;
use panflow::engine::{EngineKind, EngineParams, EventLog, Processed};
use panflow::scene::pan::{Pan, PanEngine};

fn config(sets: &[&str]) -> Config {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml"))
        .unwrap();
    Config::from_toml(
        &text,
        &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    )
    .unwrap()
}

/// Physical events only, pairs unordered (see tests/engine_equivalence.rs).
fn physical(e: &mut PanEngine<EventLog>) -> Vec<(f64, Processed)> {
    e.take_observer()
        .entries
        .into_iter()
        .filter(|x| {
            !matches!(
                x.what,
                Processed::Stale(_) | Processed::Wall(_, panflow::engine::RECHECK)
            )
        })
        .map(|x| match x.what {
            Processed::Pair(i, j) => (x.time, Processed::Pair(i.min(j), i.max(j))),
            w => (x.time, w),
        })
        .collect()
}

/// Horizon as in the box: 10³ events in N = 2175 is well under one collision per sphere,
/// so round-off growth stays far below the 1e-9 tolerance.
#[test]
fn lazy_and_reference_engines_agree_in_the_pan() {
    agree(&[]);
}

/// A strong beat (20% of A_c and γ, 0.2 rad of phase at 5 Hz) moves the bottom's tilt
/// and the orbit's radius within the horizon: both engines see the same walls.
#[test]
fn lazy_and_reference_engines_agree_in_a_beating_pan() {
    agree(&[
        "forcing.beat_hz=5",
        "forcing.beat_depth=0.2",
        "forcing.beat_phase_rad=0.2",
    ]);
}

/// A beating pan keeps every sphere inside and apart: the full invariants (overlaps,
/// escapes, the calendar) at every sample of a short run, and the run differs from the
/// pure one (the beat reaches the physics).
#[test]
fn a_beating_pan_keeps_its_invariants() {
    let short = [
        "run.equilibrate=0.2",
        "run.duration=0.1",
        "run.invariants=full",
    ];
    let beat = [
        "forcing.beat_hz=3",
        "forcing.beat_depth=0.1",
        "forcing.beat_phase_rad=0.1",
    ];
    let pure = config(&short);
    let beating = config(&[&short[..], &beat[..]].concat());
    let (a, b) = (
        crate::common::scratch("pure"),
        crate::common::scratch("beat"),
    );
    let sa = panflow::run::run(&pure, &a).unwrap().summary;
    let sb = panflow::run::run(&beating, &b).unwrap().summary;
    assert_eq!(sb["escapes"], 0);
    assert_ne!(sa["final_state_hash"], sb["final_state_hash"]);
}

fn agree(sets: &[&str]) {
    let cfg = config(sets);
    let (pan, start) = crate::common::pan_start(&cfg);
    // Start from a moving bed: let it fall and hit the moving bottom first.
    let mut warm: PanEngine = pan
        .engine(&cfg, pan.motion, start, EngineParams::default(), 0.0)
        .unwrap();
    warm.run_until(0.05, u64::MAX);
    let t0 = warm.time();
    let states = warm.states_at(t0);
    let mk = |kind| {
        let params = EngineParams {
            kind,
            ..EngineParams::default()
        };
        let mut e: PanEngine<EventLog> = pan
            .engine(&cfg, pan.motion, states.clone(), params, t0)
            .unwrap();
        e.run_until(f64::INFINITY, 1000);
        e
    };
    let (mut lazy, mut reference) = (mk(EngineKind::Lazy), mk(EngineKind::Reference));
    let (a, b) = (physical(&mut lazy), physical(&mut reference));
    assert!(a.len() > 500);
    let n = a.len().min(b.len());
    for k in 0..n {
        assert_eq!(a[k].1, b[k].1, "event {k} differs");
        assert!((a[k].0 - b[k].0).abs() < 1e-12, "event {k} time");
    }
    let walls = a
        .iter()
        .filter(|x| matches!(x.1, Processed::Wall(..)))
        .count();
    let pairs = a
        .iter()
        .filter(|x| matches!(x.1, Processed::Pair(..)))
        .count();
    assert!(
        walls > 50 && pairs > 50,
        "the horizon must hold both kinds ({walls} wall, {pairs} pair)"
    );
    let t = lazy.time().max(reference.time());
    let (sa, sb) = (lazy.states_at(t), reference.states_at(t));
    let vmax = sa.iter().map(|s| s.vel.length()).fold(0.0, f64::max);
    let length = 2.0 * pan.radius;
    for (p, q) in sa.iter().zip(&sb) {
        assert!((p.pos - q.pos).length() <= 1e-9 * length);
        assert!((p.vel - q.vel).length() <= 1e-9 * vmax);
    }
}

fn total_energy(e: &PanEngine, pan: &Pan) -> f64 {
    let t = e.time();
    let inertia = 0.1 * pan.mass * pan.sigma * pan.sigma;
    e.states_at(t)
        .iter()
        .map(|s| {
            0.5 * pan.mass * s.vel.length_squared()
                + 0.5 * inertia * s.spin.length_squared()
                + pan.mass * pan.g * s.pos.z
        })
        .sum()
}

/// Every restitution 1, μ = 0, pan at rest: kinetic + potential energy is conserved to
/// 1e-9 relative over 10⁶ events.
#[test]
fn energy_is_conserved_without_dissipation_in_a_pan_at_rest() {
    let cfg = config(&[
        "forcing.frequency_hz=0",
        "collisions.epsilon=1",
        "collisions.bottom_epsilon=1",
        "collisions.wall_restitution=1",
        "collisions.mu=0",
        "particles.n=600",
    ]);
    let (pan, start) = crate::common::pan_start(&cfg);
    let mut e = pan
        .engine(&cfg, pan.motion, start, EngineParams::default(), 0.0)
        .unwrap();
    let e0 = total_energy(&e, &pan);
    e.run_until(f64::INFINITY, 1_000_000);
    let c = e.counters();
    assert_eq!(c.events, 1_000_000);
    assert!(c.wall > 10_000 && c.pair > 10_000, "{c:?}");
    let drift = (total_energy(&e, &pan) - e0) / e0;
    eprintln!(
        "energy drift {drift:e} over {} events ({} wall, {} pair)",
        c.events, c.wall, c.pair
    );
    assert!(drift.abs() < 1e-9, "energy drift {drift:e}");
    assert!(c.overlap_max < 1e-9);
}

/// The open question's observers on a short run of the paper's pan: they leave the run's
/// bits alone, their files hold every ring, field and mode, the stream function's mass
/// balance and its two estimates (radial and vertical flux) agree within their errors,
/// its net flux joins the steady test, and `panflow waves` derives the same files again
/// from the saved series.
#[test]
fn the_open_question_measures_balance_and_derive_again() {
    let base = ["run.equilibrate=1", "run.duration=1"];
    let on = ["run.surface_waves=true", "run.stream_function=true"];
    let (a, b) = (
        crate::common::scratch("plain"),
        crate::common::scratch("waves"),
    );
    let plain = panflow::run::run(&config(&base), &a).unwrap().summary;
    let with = panflow::run::run(&config(&[&base[..], &on[..]].concat()), &b)
        .unwrap()
        .summary;
    assert_eq!(plain["final_state_hash"], with["final_state_hash"]);
    let read = |name: &str| std::fs::read_to_string(b.join(name)).unwrap();
    let surface: serde_json::Value = serde_json::from_str(&read("surface_waves.json")).unwrap();
    let rings = surface["rings"].as_array().unwrap();
    assert_eq!(rings.len(), 3);
    for ring in rings {
        for field in ring["fields"].as_array().unwrap() {
            assert_eq!(field["modes"].as_array().unwrap().len(), 8);
            assert_eq!(field["power"].as_array().unwrap().len(), 9);
        }
    }
    // The heap follows the orbit: the outer ring's m = 1 is fixed in the orbit's frame.
    let m1 = &rings[2]["fields"][0]["modes"][0];
    assert_eq!(m1["orbit"]["resolved"], true, "{m1}");
    let cells = &with["roll_cells"];
    assert!(
        crate::common::f(cells, &["top_flux_sigmas"]) < 4.0,
        "{cells}"
    );
    assert!(crate::common::f(cells, &["continuity"]) < 2.0, "{cells}");
    // The default point rolls inward (ω_r < 0): its strongest cell flows inward on top.
    assert_eq!(cells["cells"][0]["top_flows"], "inward", "{cells}");
    // Ψ's net flux joins the steady test: its drift between the halves is in the
    // summary beside ω's, and `steady` is every drift's verdict, before and after the
    // measures are derived again.
    let verdict = |s: &serde_json::Value| {
        let d = s["drift"].as_object().unwrap();
        assert_eq!(d.len(), 3, "{}", s["drift"]);
        let psi = &d["psi_net_flux"];
        assert!(psi["stderr"].as_f64().unwrap() > 0.0, "{psi}");
        assert_eq!(
            s["steady"],
            d.values().all(|q| q["steady"] == true),
            "{}",
            s["drift"]
        );
        psi["change"].as_f64().unwrap()
    };
    let change = verdict(&with);
    let (before_s, before_m) = (read("surface_waves.json"), read("stream_function.json"));
    panflow::run::rederive_waves(&b).unwrap();
    assert_eq!(read("surface_waves.json"), before_s);
    assert_eq!(read("stream_function.json"), before_m);
    let again: serde_json::Value = serde_json::from_str(&read("summary.json")).unwrap();
    assert_eq!(verdict(&again), change);
}
