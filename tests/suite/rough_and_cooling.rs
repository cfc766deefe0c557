//! Rough spheres and inelastic cooling (issue 2).

use crate::common;
use common::{f, run_box};
use panflow::analysis::eos::haff_temperature;
use panflow::collide::restitution::Constant;
use panflow::config::Config;
use panflow::engine::{EngineParams, Smooth};
use panflow::observe::thermo::temperatures;
use panflow::scene::periodic_box;

/// Perfectly rough elastic spheres (e = 1, β = +1) conserve energy, and spins that start
/// at rest take up their share: T_rot = T_tr in equilibrium.
#[test]
fn rough_elastic_spheres_conserve_energy_and_reach_equipartition() {
    let s = run_box(
        "rough",
        &[
            "particles.n=4000",
            "box.packing_fraction=0.30",
            "collisions.model=rough",
            "collisions.beta0=1.0",
            "run.equilibrate=5",
            "run.duration=20",
            "run.sample_every=0.5",
            "run.seed=21",
        ],
    );
    let drift = f(&s, &["energy_drift"]);
    assert!(drift.abs() < 1e-10, "energy drift {drift:e}");
    let ratio = f(&s, &["temperature_rot"]) / f(&s, &["temperature"]);
    eprintln!("rough: T_rot/T_tr = {ratio}, drift {drift:e}");
    assert!((ratio - 1.0).abs() < 0.01, "T_rot/T_tr = {ratio}");
    // The spins start at rest with kT_tr = 1: equipartition over six degrees of freedom
    // per sphere leaves kT = 1/2 in each.
    let kt = f(&s, &["temperature"]);
    assert!((kt - 0.5).abs() < 0.01, "kT_tr = {kt}");
}

/// Smooth spheres at constant e = 0.9 cool by Haff's law in collision count over the
/// first 20 collisions per particle, within 2%.
#[test]
fn homogeneous_cooling_follows_haff_in_collision_count() {
    let cfg = Config::from_toml(
        "scene = \"box\"\n[init]\nkind = \"random\"\n",
        &[
            "particles.n=4000".into(),
            "box.packing_fraction=0.10".into(),
            "run.seed=31".into(),
        ],
    )
    .unwrap();
    let (states, l) = super::common::box_start(&cfg);
    let e = 0.9;
    let law = Smooth {
        sigma: 1.0,
        restitution: Constant(e),
    };
    let mut eng =
        periodic_box::engine::<_, ()>(law, states.clone(), l, EngineParams::default(), 0.0)
            .unwrap();
    let n = states.len() as f64;
    let (t0, _) = temperatures(&eng);
    let mut worst: f64 = 0.0;
    for target in 1..=20 {
        // Run to `target` collisions per particle (each collision counts for two).
        let goal = (target as f64 * n / 2.0) as u64;
        while eng.counters().pair < goal {
            eng.run_until(f64::INFINITY, goal - eng.counters().pair);
        }
        let c = 2.0 * eng.counters().pair as f64 / n;
        let (t, _) = temperatures(&eng);
        let rel = t / haff_temperature(t0, e, c) - 1.0;
        worst = worst.max(rel.abs());
    }
    eprintln!(
        "Haff: largest deviation {:.3}% at T/T0 down to {:.3}",
        100.0 * worst,
        temperatures(&eng).0 / t0
    );
    assert!(
        worst < 0.02,
        "largest deviation from Haff's law: {:.2}%",
        100.0 * worst
    );
    assert!(eng.counters().overlap_max <= 1e-10);
}

/// The TC model: a contact within t_c of a participant's previous contact conserves
/// energy. With t_c = ∞ only each particle's first contact may dissipate, so once every
/// sphere has touched another the energy of strongly inelastic rough spheres (e = 0.5,
/// μ = 0.5) stays constant to round-off; with t_c = 0 (the control) the same run cools.
#[test]
fn tc_model_makes_repeat_contacts_conserve_energy() {
    use panflow::collide::Tangential;
    use panflow::engine::Rough;
    let cfg = Config::from_toml(
        "scene = \"box\"\n[init]\nkind = \"random\"\n",
        &[
            "particles.n=500".into(),
            "box.packing_fraction=0.30".into(),
            "run.seed=41".into(),
        ],
    )
    .unwrap();
    let (states, l) = super::common::box_start(&cfg);
    let law = Rough {
        sigma: 1.0,
        restitution: Constant(0.5),
        tangential: Tangential::Coulomb {
            mu: 0.5,
            beta0: 0.35,
        },
    };
    let energy_ratio = |contact_duration: f64| {
        let params = EngineParams {
            contact_duration,
            ..EngineParams::default()
        };
        let mut eng = periodic_box::engine::<_, ()>(law, states.clone(), l, params, 0.0).unwrap();
        // 20 contacts per particle on average: every sphere has touched one (the chance
        // that one has not is about N e^{−20}).
        let run_pairs = |eng: &mut panflow::engine::Engine<_, _, _>, pairs: u64| {
            let goal = eng.counters().pair + pairs;
            while eng.counters().pair < goal {
                eng.run_until(f64::INFINITY, goal - eng.counters().pair);
            }
            let (tr, rot) = eng.kinetic_energy();
            tr + rot
        };
        let e1 = run_pairs(&mut eng, 5000);
        let e2 = run_pairs(&mut eng, 5000);
        e2 / e1
    };
    let tc = energy_ratio(f64::INFINITY);
    let off = energy_ratio(0.0);
    eprintln!("TC: E2/E1 = {tc} with t_c = ∞, {off} with t_c = 0");
    assert!(
        (tc - 1.0).abs() < 1e-12,
        "t_c = ∞: E2/E1 − 1 = {:e}",
        tc - 1.0
    );
    assert!(off < 0.5, "t_c = 0 should cool: E2/E1 = {off}");
}
