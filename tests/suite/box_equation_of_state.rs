//! The elastic smooth box against the hard-sphere fluid's equation of state (Hansen-Goos
//! 2016), Enskog's collision rate, and energy conservation (issue 2).

use crate::common;
use common::{f, run_box};
use panflow::analysis::eos;

/// Z within 0.3% (plus two standard errors) of Hansen-Goos, the collision rate within
/// 0.5% of Enskog's, no overlap beyond 1e-10 σ.
fn check_state_point(eta: f64, s: &serde_json::Value) {
    let z = f(s, &["pressure_z", "mean"]);
    let z_err = f(s, &["pressure_z", "stderr"]);
    let z_ref = eos::z_hansen_goos(eta);
    assert!(
        (z - z_ref).abs() <= 0.003 * z_ref + 2.0 * z_err,
        "η = {eta}: Z = {z} ± {z_err}, Hansen-Goos {z_ref}"
    );
    let rate = f(s, &["collision_rate", "mean"]);
    let rate_err = f(s, &["collision_rate", "stderr"]);
    let rate_ref = eos::enskog_rate(eta, 1.0, f(s, &["temperature"]));
    assert!(
        (rate - rate_ref).abs() <= 0.005 * rate_ref + 2.0 * rate_err,
        "η = {eta}: Γ = {rate} ± {rate_err}, Enskog {rate_ref}"
    );
    eprintln!(
        "η = {eta}: Z = {z:.5} ± {z_err:.5} (HG {z_ref:.5}), Γ = {rate:.4} ± {rate_err:.4} (Enskog {rate_ref:.4}), overlap_max {:e}, energy drift {:e}",
        f(s, &["overlap_max"]),
        f(s, &["energy_drift"])
    );
    assert!(
        f(s, &["overlap_max"]) <= 1e-10,
        "overlap {}",
        f(s, &["overlap_max"])
    );
    // Precision worth the name: the error bar is far below the tolerance.
    assert!(
        z_err < 0.001 * z_ref,
        "Z error bar {z_err} too large for a 0.3% test"
    );
}

#[test]
fn dilute_fluid_eta_010() {
    let s = run_box(
        "eos010",
        &[
            "particles.n=4000",
            "box.packing_fraction=0.10",
            "run.equilibrate=20",
            "run.duration=400",
            "run.seed=11",
        ],
    );
    check_state_point(0.10, &s);
}

#[test]
fn moderate_fluid_eta_030() {
    let s = run_box(
        "eos030",
        &[
            "particles.n=4000",
            "box.packing_fraction=0.30",
            "run.equilibrate=20",
            "run.duration=100",
            "run.seed=12",
        ],
    );
    check_state_point(0.30, &s);
}

/// η = 0.45, run for 10⁷ collisions: the equation of state there, and kinetic energy
/// conserved to 1e-10 relative over the whole run.
#[test]
fn dense_fluid_eta_045_and_energy_over_ten_million_collisions() {
    let s = run_box(
        "eos045",
        &[
            "particles.n=4000",
            "box.packing_fraction=0.45",
            "run.equilibrate=10",
            "run.duration=170",
            "run.seed=13",
        ],
    );
    check_state_point(0.45, &s);
    let collisions = f(&s, &["collisions"]);
    assert!(collisions >= 1e7, "only {collisions} collisions");
    let drift = f(&s, &["energy_drift"]);
    assert!(
        drift.abs() < 1e-10,
        "kinetic energy drift {drift:e} over {collisions} collisions"
    );
    // The calendar's bucketed path carried the load in a real run.
    let stats = s["calendar"]["stats"].as_str().unwrap();
    assert!(stats.contains("to_bucket"), "{stats}");
}

/// Replica errors against block errors (issue 31): K independent runs of one box state
/// (seeds differ, nothing else) scatter their collision rates as their block errors say
/// when the blocks are longer than the correlations, as in the box. So the replicas'
/// standard deviation over the mean block error is about 1 (with K = 8 it scatters by
/// about a quarter), and the replicas' standard error of the mean is that spread over √K.
#[test]
fn replicas_of_the_box_scatter_as_their_block_errors_say() {
    use panflow::observe::BlockStats;
    let k = 8;
    let runs: Vec<(f64, f64)> = (1..=k)
        .map(|seed| {
            let s = run_box(
                &format!("replica{seed}"),
                &[
                    "particles.n=1000",
                    "box.packing_fraction=0.30",
                    "init.kind=fcc",
                    "run.equilibrate=10",
                    "run.duration=40",
                    "run.blocks=10",
                    &format!("run.seed={seed}"),
                ],
            );
            (
                f(&s, &["collision_rate", "mean"]),
                f(&s, &["collision_rate", "stderr"]),
            )
        })
        .collect();
    let means: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let spread = BlockStats::from_blocks(&means);
    let sd = spread.stderr * (k as f64).sqrt();
    let block = runs.iter().map(|r| r.1).sum::<f64>() / k as f64;
    eprintln!(
        "collision rate over {k} replicas: {:.5} ± {:.5} (sd {sd:.5}); mean block error {block:.5}; ratio {:.2}",
        spread.mean,
        spread.stderr,
        sd / block
    );
    assert!(
        means.windows(2).any(|w| w[0] != w[1]),
        "the seeds changed nothing"
    );
    assert!(
        (0.45..2.2).contains(&(sd / block)),
        "replicas scatter {:.2} block errors",
        sd / block
    );
}
