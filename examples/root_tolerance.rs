//! Moving-wall root tolerance against accuracy and cost (perf/accuracy.md): the first
//! impact of a ball dropped onto a sinusoidal plate, found by the engine at each
//! `engine.root_tolerance`, against a bisection to the last bit that shares nothing with
//! the engine's search.
//!
//!     cargo run --release --example root_tolerance

use std::f64::consts::PI;

use panflow::collide::restitution::{Constant, RestitutionLaw};
use panflow::engine::WallLog;
use panflow::scene::ball::{self, Ball};

const G: f64 = 9.81;
const SIGMA: f64 = 0.0115;
const F: f64 = 25.5;

fn ball(gamma: f64, height: f64, phase: f64, tol: f64) -> Ball {
    let plate = ball::plate_for_gamma(gamma, G, F, phase);
    Ball::released(
        SIGMA,
        G,
        plate,
        RestitutionLaw::Constant(Constant(0.8)),
        height,
        tol,
    )
}

/// The engine's first impact and its mean root-search iterations.
fn engine_impact(b: &Ball) -> (f64, f64) {
    let mut e: ball::BallEngine<WallLog> = ball::engine(b).unwrap();
    e.observer_mut().enable();
    loop {
        e.run_until(f64::INFINITY, 1);
        if let Some(w) = e.observer_mut().drain().first() {
            return (w.time, e.tallies().walls.mean_iterations());
        }
    }
}

#[path = "../tests/support/plate_impact.rs"]
mod plate_impact;

fn reference_impact(b: &Ball) -> f64 {
    let p = b.plate;
    plate_impact::first_plate_impact(b.pos.z, 0.5 * SIGMA, G, p.amplitude, p.omega, p.phase)
}

fn main() {
    // Drops from 1 to 20 σ above the plate at Γ from 0.5 to 4 and assorted phases.
    let cases: Vec<(f64, f64, f64)> = (0..120)
        .map(|k| {
            let gamma = 0.5 + 3.5 * ((k * 37) % 120) as f64 / 120.0;
            let height = SIGMA * (1.0 + 19.0 * ((k * 53) % 120) as f64 / 120.0);
            let phase = 2.0 * PI * ((k * 71) % 120) as f64 / 120.0;
            (gamma, height, phase)
        })
        .collect();
    let references: Vec<f64> = cases
        .iter()
        .map(|&(g, h, p)| reference_impact(&ball(g, h, p, 1e-12)))
        .collect();
    println!(
        "| root_tolerance (σ) | worst early (s) | worst late (s) | worst relative | mean iterations per search |"
    );
    println!("|---|---|---|---|---|");
    for tol in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14] {
        let (mut early, mut late, mut rel, mut iters) = (0.0f64, 0.0f64, 0.0f64, 0.0);
        for (&(g, h, p), &r) in cases.iter().zip(&references) {
            let (t, it) = engine_impact(&ball(g, h, p, tol));
            early = early.max(r - t);
            late = late.max(t - r);
            rel = rel.max((t - r).abs() / r);
            iters += it;
        }
        println!(
            "| {tol:.0e} | {early:.1e} | {late:.1e} | {rel:.1e} | {:.2} |",
            iters / cases.len() as f64
        );
    }
}
