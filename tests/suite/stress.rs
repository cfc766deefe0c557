//! Stress scenes (issue 6). Each runs to completion with zero escapes and no overlap
//! beyond tolerance under the full invariant check, or ends with its specific diagnosis.
//! CI runs short versions; `PANFLOW_STRESS_LONG=1` runs each for ten times longer (the
//! figures of record are in perf/stability.md and perf/campaign.sh).

use glam::DVec3;
use panflow::collide::restitution::Constant;
use panflow::config::Config;
use panflow::engine::{EngineParams, Smooth, State, Stop};
use panflow::predict::motion::WallMotion;
use panflow::scene::pan::{Pan, PanEngine};
use panflow::scene::periodic_box;
use serde_json::Value;

/// Overlap and escape tolerances of the pan runs (in σ).
const TOL: f64 = 1e-9;

/// Simulated seconds of each phase of a scene.
fn seconds() -> f64 {
    if std::env::var_os("PANFLOW_STRESS_LONG").is_some() {
        1.0
    } else {
        0.1
    }
}

fn config(sets: &[String]) -> Config {
    Config::load(None, sets).unwrap()
}

/// The paper's pan with the full invariant check through the real pipeline.
fn scene(name: &str, sets: &[&str]) -> Value {
    let s = seconds();
    let mut all: Vec<String> = vec![
        format!("run.equilibrate={s}"),
        format!("run.duration={s}"),
        "run.invariants=full".into(),
    ];
    all.extend(sets.iter().map(|x| x.to_string()));
    let cfg = config(&all);
    let dir = super::common::scratch(&format!("stress-{name}"));
    let out = panflow::run::run(&cfg, &dir).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    let v = out.summary;
    assert_eq!(v["escapes"], 0, "{name}");
    let overlap = v["overlap_max"].as_f64().unwrap();
    assert!(overlap < TOL, "{name}: overlap {overlap:e}");
    eprintln!(
        "{name}: {} events, t = {:.3} s, overlap {overlap:.1e}, state {}",
        v["events"], v["sim_time"], v["state"]
    );
    v
}

#[test]
fn heap_at_5_hz() {
    scene("heap-5Hz", &["forcing.frequency_hz=5"]);
}

#[test]
fn gas_at_55_hz_under_a_lid() {
    scene(
        "gas-55Hz-lid",
        &["forcing.frequency_hz=55", "pan.lid_height=0.115"],
    );
}

#[test]
fn extreme_but_legal_parameters() {
    scene("flat-gamma0", &["pan.tilt_deg=0"]);
    scene("no-orbit", &["pan.orbit_over_sigma=0"]);
    scene("at-rest-f0", &["forcing.frequency_hz=0"]);
    scene("fast-1kHz", &["forcing.frequency_hz=1000"]);
}

/// The pan scenes on the sector engine (issues 21, 30), under the same full check, with the
/// serial loop's hash, on 2 and 4 threads (4 sectors).
fn on_threads(threads: &[usize], scenes: &[(&str, &[&str])]) {
    for &(name, sets) in scenes {
        let serial = scene(&format!("{name}-serial"), sets);
        for &t in threads {
            let mut with: Vec<&str> = sets.to_vec();
            let threads = format!("engine.threads={t}");
            with.extend(["engine.sectors=4", threads.as_str()]);
            let v = scene(&format!("{name}-{t}-threads"), &with);
            assert_eq!(v["engine_path"], "sectors", "{name}");
            assert_eq!(
                (&v["final_state_hash"], &v["events"]),
                (&serial["final_state_hash"], &serial["events"]),
                "{name} on {t} threads"
            );
        }
    }
}

#[test]
#[ignore = "long (every stress scene on the sector engine; the default run keeps the 1 kHz pan under the full check): cargo test --profile ci --test suite -- --ignored"]
fn stress_scenes_on_two_and_four_threads() {
    on_threads(
        &[2, 4],
        &[
            ("heap-5Hz", &["forcing.frequency_hz=5"]),
            (
                "gas-55Hz-lid",
                &["forcing.frequency_hz=55", "pan.lid_height=0.115"],
            ),
            ("flat-gamma0", &["pan.tilt_deg=0"]),
            ("no-orbit", &["pan.orbit_over_sigma=0"]),
            ("at-rest-f0", &["forcing.frequency_hz=0"]),
            ("fast-1kHz", &["forcing.frequency_hz=1000"]),
        ],
    );
}

/// The paper's pan, with its config.
fn paper_pan() -> (Config, Pan) {
    let cfg = config(&[]);
    let pan = Pan::from_config(&cfg);
    (cfg, pan)
}

/// A pan engine over `states` at t = 0; `at_rest` stops the pan in its t = 0 pose.
fn pan_engine(states: Vec<State>, at_rest: bool) -> (Pan, PanEngine) {
    let (cfg, mut pan) = paper_pan();
    if at_rest {
        pan.motion = pan.at_rest();
    }
    let params = panflow::run::engine_params(&cfg);
    let e = pan.engine(&cfg, pan.motion, states, params, 0.0).unwrap();
    (pan, e)
}

/// Run to `t_end` in steps of 1 ms under the full check; the number of events.
fn run_checked(name: &str, pan: &Pan, e: &mut PanEngine, t_end: f64) -> u64 {
    let mut t = 0.0;
    while t < t_end {
        t = (t + 1e-3).min(t_end);
        let stop = e.run_until(t, 50_000_000);
        assert_eq!(stop, Stop::Time, "{name}: {}", e.runaway_report());
        e.check_invariants(TOL)
            .unwrap_or_else(|m| panic!("{name}: {m}"));
        assert!(e.fault(TOL).is_none(), "{name}: {:?}", e.fault(TOL));
        let out = pan.escapes(&e.states_at(t), t, TOL * pan.sigma);
        assert!(out.is_empty(), "{name}: escaped at t = {t}: {out:?}");
    }
    e.counters().events
}

#[test]
fn densest_lattice_with_every_neighbour_touching_at_start() {
    // A simple cubic lattice at spacing exactly σ (η = π/6 in the bulk), as many spheres
    // as fit in the pan in 8 layers, every neighbour pair at contact (to rounding), at rest.
    let (_, pan) = paper_pan();
    let s = pan.sigma;
    let (c, _) = pan.motion.point(0.0);
    let inner = pan.radius - 0.5 * s - pan.motion.orbit - 1e-6 * s;
    let z0 = pan.radius * pan.motion.tilt.tan() + s;
    let k = (inner / s).ceil() as i64;
    let mut states = Vec::new();
    for layer in 0..8 {
        for i in -k..=k {
            for j in -k..=k {
                let (x, y) = (i as f64 * s, j as f64 * s);
                if x * x + y * y <= inner * inner {
                    states.push(State {
                        pos: DVec3::new(c.x + x, c.y + y, z0 + layer as f64 * s),
                        vel: DVec3::ZERO,
                        spin: DVec3::ZERO,
                    });
                }
            }
        }
    }
    let n = states.len();
    let (pan, mut e) = pan_engine(states, false);
    let events = run_checked("touching-lattice", &pan, &mut e, 2.0 * seconds());
    eprintln!("touching lattice: N = {n}, {events} events");
    assert!(n > 3000 && events > 100_000, "N = {n}, {events} events");
}

#[test]
fn grazing_the_side_wall_and_the_bottom() {
    let (_, pan) = paper_pan();
    let s = pan.sigma;
    let (c, _) = pan.motion.point(0.0);
    let v = (pan.g * s).sqrt();
    let reach = pan.radius - 0.5 * s;
    let z = pan.radius * pan.motion.tilt.tan() + 2.0 * s;
    let mut states = Vec::new();
    // Side wall: chords of the circle the centres can reach, at distance reach·(1 − δ)
    // from the axis, each sphere starting at its chord's midpoint and moving along it: it
    // meets the wall at the grazing angle acos(1 − δ), down to δ = 0 (starting in
    // contact, moving tangentially). Each sphere has its own height band.
    for (k, off) in [1e-3, 1e-6, 1e-9, 1e-12, 1e-15, 0.0].iter().enumerate() {
        let phi = 0.7 * k as f64;
        let (dir, radial) = (
            DVec3::new(-phi.sin(), phi.cos(), 0.0),
            DVec3::new(phi.cos(), phi.sin(), 0.0),
        );
        states.push(State {
            pos: c + radial * (reach * (1.0 - off)) + DVec3::new(0.0, 0.0, z + 1.2 * s * k as f64),
            vel: dir * v,
            spin: DVec3::ZERO,
        });
    }
    // Bottom: spheres placed touching the bottom plane (its normal distance exactly σ/2)
    // sliding along it, and one skimming just above it.
    let (nrm, _) = pan.at_rest().normal(0.0);
    let along = nrm.cross(DVec3::Z).normalize_or(DVec3::X);
    for (k, lift) in [0.0, 1e-15, 1e-12].iter().enumerate() {
        let p = c + DVec3::new(0.2 * s * k as f64, -3.0 * s * k as f64, 0.0);
        // Move p onto the plane through c with normal nrm, then out by σ/2 + lift.
        let on = p - nrm * nrm.dot(p - c);
        states.push(State {
            pos: on + nrm * (0.5 + lift) * s,
            vel: along * v,
            spin: DVec3::ZERO,
        });
    }
    for at_rest in [true, false] {
        let (pan, mut e) = pan_engine(states.clone(), at_rest);
        let name = if at_rest {
            "grazing, pan at rest"
        } else {
            "grazing, pan moving"
        };
        let events = run_checked(name, &pan, &mut e, 2.0 * seconds());
        assert!(e.counters().wall > 0, "{name}: no wall contact at all");
        eprintln!("{name}: {events} events, {} wall", e.counters().wall);
    }
}

/// Ten spheres on a line through the periodic box, converging on their middle with no net
/// momentum, e = 0.3: beyond the 1-d collapse threshold (1 − e ≈ π/N), the cluster comes
/// to rest only after infinitely many collisions in finite time. Returns how the run
/// stopped, the runaway report, and the kinetic energy left over the initial.
fn ring(tc_time: f64) -> (Stop, String, f64) {
    let length = 30.0;
    let states: Vec<State> = (0..10)
        .map(|k| State {
            pos: DVec3::new(1.5 * k as f64 + 5.0, 0.5 * length, 0.5 * length),
            vel: DVec3::new(-0.2 * (k as f64 - 4.5), 0.0, 0.0),
            spin: DVec3::ZERO,
        })
        .collect();
    let kinetic = |s: &[State]| s.iter().map(|s| s.vel.length_squared()).sum::<f64>();
    let k0 = kinetic(&states);
    let law = Smooth {
        sigma: 1.0,
        restitution: Constant(0.3),
    };
    let params = EngineParams {
        contact_duration: tc_time,
        ..Default::default()
    };
    let mut e = periodic_box::engine::<_, ()>(law, states, length, params, 0.0).unwrap();
    let stop = e.run_until(1e3, 100_000_000);
    let left = kinetic(&e.states_at(e.time())) / k0;
    let report = if stop == Stop::Runaway {
        e.runaway_report()
    } else {
        String::new()
    };
    assert!(e.fault(1e-10).is_none(), "{:?}", e.fault(1e-10));
    eprintln!(
        "ring, TC {tc_time}: {stop:?} at t = {}, {} events, kinetic energy left {left:.1e}",
        e.time(),
        e.counters().events
    );
    (stop, report, left)
}

/// The collapse, without the TC model, ends one of two ways, both at the collapse time:
/// the clock stops and the runaway watch names it, or the collisions at one instant are
/// resolved to rest (every event at the time of the one that made it comes one
/// generation later, so such a cascade runs breadth-first and converges: the cluster
/// keeps less than 10⁻²⁴ of its energy). With TC the ring does neither.
#[test]
fn inelastic_collapse_is_detected_and_tc_prevents_it() {
    let (stop, report, left) = ring(0.0);
    match stop {
        Stop::Runaway => assert!(
            report.contains("runaway") && report.contains("id "),
            "{report}"
        ),
        Stop::Time => assert!(left < 1e-24, "no collapse: {left:e} of the energy left"),
        other => panic!("the ring stopped by {other:?}"),
    }
    let (stop, _, tc_left) = ring(1e-3);
    assert_eq!(
        stop,
        Stop::Time,
        "the TC model keeps the ring from collapsing"
    );
    assert!(
        tc_left > 1e6 * left.max(1e-300),
        "with TC the ring keeps {tc_left:e} of its energy, without {left:e}"
    );
}

#[test]
fn a_broken_invariant_stops_the_run_naming_it_and_writes_the_state() {
    // A small poured bed, then particle 7 pushed half a diameter into particle 3.
    let base = super::common::scratch("violation");
    let small = [
        "particles.n=50",
        "run.equilibrate=0.01",
        "run.duration=0.01",
    ];
    let cfg = config(&small.map(String::from));
    panflow::run::run(&cfg, &base.join("start")).unwrap();
    let mut frame = panflow::io::xyz::read(&base.join("start/final_state.xyz")).unwrap();
    frame.states[7].pos = frame.states[3].pos + DVec3::new(0.5 * cfg.particles.diameter, 0.0, 0.0);
    frame.states[7].vel = frame.states[3].vel;
    let file = base.join("broken.xyz");
    panflow::io::xyz::write(&file, &frame).unwrap();

    let mut sets: Vec<String> = small.map(String::from).to_vec();
    sets.extend([
        "init.kind=file".to_string(),
        format!("init.file=\"{}\"", file.display()),
        "run.invariants=full".to_string(),
    ]);
    let out = base.join("run");
    let err = format!(
        "{:#}",
        match panflow::run::run(&config(&sets), &out) {
            Ok(_) => panic!("the broken start ran"),
            Err(e) => e,
        }
    );
    assert!(
        err.contains("invariant violated")
            && (err.contains("particles 3 and 7") || err.contains("particles 7 and 3"))
            && err.contains("overlap"),
        "{err}"
    );
    let written = panflow::io::xyz::read(&out.join("violation_state.xyz")).unwrap();
    assert_eq!(written.states.len(), 50);
}
