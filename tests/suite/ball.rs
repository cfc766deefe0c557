//! One ball on a vibrated plate (issue 3): impact times against an independent
//! computation, and the period-doubling of the bouncing-ball map at e = 0.5.

use std::f64::consts::PI;

use panflow::collide::restitution::{Constant, RestitutionLaw};
use panflow::scene::ball::{self, Ball};

const G: f64 = 9.81;
const SIGMA: f64 = 0.01;
const F: f64 = 20.0;

fn setup(gamma: f64, e: f64, height: f64) -> Ball {
    let plate = ball::plate_for_gamma(gamma, G, F, 0.0);
    Ball::released(
        SIGMA,
        G,
        plate,
        RestitutionLaw::Constant(Constant(e)),
        height,
        1e-12,
    )
}

/// Times of the first `count` plate impacts.
fn impacts(b: &Ball, count: usize) -> Vec<f64> {
    let mut e = ball::engine(b).unwrap();
    e.enable_wall_log();
    let mut out = Vec::new();
    while out.len() < count {
        e.run_until(f64::INFINITY, 1000);
        out.extend(e.drain_wall_log().into_iter().map(|(t, _, _)| t));
        assert!(e.counters().events < 50_000_000, "runaway");
    }
    out.truncate(count);
    out
}

#[path = "support/plate_impact.rs"]
mod plate_impact;

fn reference_first_impact(b: &Ball) -> f64 {
    let p = b.plate;
    plate_impact::first_plate_impact(b.height, 0.5 * SIGMA, G, p.amplitude, p.omega, p.phase)
}

#[test]
fn impact_time_matches_an_independent_computation() {
    for (gamma, height) in [(1.3, 0.05), (3.0, 0.021), (0.5, 0.2)] {
        let b = setup(gamma, 0.5, height);
        let t = impacts(&b, 1)[0];
        let reference = reference_first_impact(&b);
        let rel = (t - reference).abs() / reference;
        eprintln!("Γ = {gamma}: impact {t:.15} vs {reference:.15}, relative {rel:.1e}");
        assert!(rel < 1e-12, "relative error {rel:e}");
        assert!(
            t <= reference + 1e-15,
            "the contact must not be reported late"
        );
    }
}

/// Flight times between impacts, in plate periods, after a transient. The ball starts
/// near the period-1 orbit (from arbitrary heights a ball at small Γ can also chatter
/// down onto the plate, a different attractor): take-off speed `gT/2` at the phase
/// `cos φ* = π(1−e)/((1+e)Γ)` that restitutes it, with the plate decelerating.
fn flights(gamma: f64, skip: usize, keep: usize) -> Vec<f64> {
    let e = 0.5;
    let mut b = setup(gamma, e, 0.0);
    let phase = (PI * (1.0 - e) / ((1.0 + e) * gamma)).min(1.0).acos();
    b.plate.phase = phase;
    b.height = b.plate.amplitude * phase.sin() + 0.5 * SIGMA + 1e-9;
    b.velocity = 0.5 * G / F * 1.01;
    let t = impacts(&b, skip + keep + 1);
    t.windows(2).skip(skip).map(|w| (w[1] - w[0]) * F).collect()
}

fn gamma_bounds(e: f64) -> (f64, f64) {
    let g1 = PI * (1.0 - e) / (1.0 + e);
    let g2 = (g1 * g1 + 4.0 * (1.0 + e * e).powi(2) / (1.0 + e).powi(4)).sqrt();
    (g1, g2)
}

#[test]
fn period_one_orbit_is_stable_between_gamma1_and_gamma2() {
    let (g1, g2) = gamma_bounds(0.5);
    for gamma in [g1 + 0.1 * (g2 - g1), 0.5 * (g1 + g2), g2 - 0.03 * (g2 - g1)] {
        let f = flights(gamma, 400, 50);
        let worst = f.iter().map(|x| (x - 1.0).abs()).fold(0.0, f64::max);
        eprintln!(
            "Γ = {gamma:.4} (Γ₁ = {g1:.4}, Γ₂ = {g2:.4}): flight times within {worst:.1e} of one period"
        );
        assert!(worst < 1e-6, "not period 1 at Γ = {gamma}: {:?}", &f[..4]);
    }
}

#[test]
fn period_two_just_above_gamma2() {
    let (_, g2) = gamma_bounds(0.5);
    let gamma = g2 * 1.03;
    let f = flights(gamma, 2000, 40);
    // Alternating flights, summing to two periods, repeating every second impact.
    let split = (f[0] - f[1]).abs();
    eprintln!("Γ = {gamma:.4}: flights {:.6}, {:.6} periods", f[0], f[1]);
    assert!(split > 1e-2, "no period doubling: {:?}", &f[..4]);
    for w in f.windows(3) {
        assert!((w[0] - w[2]).abs() < 1e-6, "not period 2: {w:?}");
        assert!((w[0] + w[1] - 2.0).abs() < 1e-6);
    }
}

/// A ball dropped onto a plate at rest with constant e bounces infinitely often before
/// `t* = t₀ (1 + 2e/(1 − e))` (inelastic collapse of one particle): the engine must stop
/// there and say so, not run on with a frozen clock.
#[test]
fn inelastic_collapse_of_a_bouncing_ball_is_detected_at_its_time() {
    let (e_rest, height) = (0.5, 0.05);
    let b = setup(0.0, e_rest, height);
    let mut e = ball::engine(&b).unwrap();
    let stop = e.run_until(f64::INFINITY, 100_000_000);
    assert_eq!(stop, panflow::engine::Stop::Runaway, "at t = {}", e.time());
    let t0 = (2.0 * (height - 0.5 * SIGMA) / G).sqrt();
    let t_star = t0 * (1.0 + 2.0 * e_rest / (1.0 - e_rest));
    // Each impact is reported up to root_tolerance·σ/v early, which grows as the bounces
    // die out (v → 0): the last of them resolve t* to about 1e-8 s (3e-8 relative).
    assert!(
        (e.time() - t_star).abs() < 1e-6 * t_star,
        "stopped at {} s, collapse at {t_star} s",
        e.time()
    );
    let report = e.runaway_report();
    assert!(report.contains("id 0 (0 pair,"), "{report}");
}
