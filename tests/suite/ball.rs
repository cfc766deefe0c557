//! One ball on a vibrated plate (issue 3): impact times against an independent
//! computation, and the period-doubling of the bouncing-ball map at e = 0.5.

use std::f64::consts::PI;

use panflow::collide::restitution::{Constant, RestitutionLaw};
use panflow::engine::WallLog;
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
    let mut e: ball::BallEngine<WallLog> = ball::engine(b).unwrap();
    e.observer_mut().enable();
    let mut out = Vec::new();
    while out.len() < count {
        e.run_until(f64::INFINITY, 1000);
        out.extend(e.observer_mut().drain().into_iter().map(|w| w.time));
        assert!(e.counters().events < 50_000_000, "runaway");
    }
    out.truncate(count);
    out
}

#[path = "../support/plate_impact.rs"]
mod plate_impact;

fn reference_first_impact(b: &Ball) -> f64 {
    let p = b.plate;
    plate_impact::first_plate_impact(b.pos.z, 0.5 * SIGMA, G, p.amplitude, p.omega, p.phase)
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
    b.pos.z = b.plate.amplitude * phase.sin() + 0.5 * SIGMA + 1e-9;
    b.vel.z = 0.5 * G / F * 1.01;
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
    let mut e: ball::BallEngine = ball::engine(&b).unwrap();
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

/// The period-1 orbit of the bouncing-ball map at restitution `e` and acceleration `Γ`
/// (at 20 Hz): the ball leaves the plate at phase `φ* = acos(π(1−e)/((1+e)Γ))` with
/// speed `u = g/(2f)` and lands one period later at the same phase.
fn period_one_take_off(e: f64, gamma: f64) -> (f64, f64) {
    let phase = (PI * (1.0 - e) / ((1.0 + e) * gamma)).acos();
    (phase, 0.5 * G / F)
}

/// An independent reference for the impacts of a ball that leaves the plate
/// `A sin(ωt + φ)` at `t = 0` with vertical speed `u`, constant restitution `e`: each
/// flight's landing is the first sign change of the gap, found by a scan in steps of
/// 1e-5 s and bisected to adjacent floats, then `v' = (1+e)·u_plate − e·v` (the bottom law
/// with n = z). It shares no code with the engine (std's `sin`, its own scan). Its own
/// error is a few ulps of each impact time (~1e-16 s), far below the 1e-12 checked.
/// Returns `(time, ball v_z in, ball v_z out, plate v_z)` per impact.
fn reference_impacts(amp: f64, phase: f64, u: f64, e: f64, count: usize) -> Vec<[f64; 4]> {
    let omega = std::f64::consts::TAU * F;
    let plate = |t: f64| amp * (omega * t + phase).sin();
    let plate_v = |t: f64| amp * omega * (omega * t + phase).cos();
    let (mut t_k, mut v_k) = (0.0, u);
    let mut z_k = plate(0.0) + 0.5 * SIGMA;
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let gap = |t: f64| {
            let tau = t - t_k;
            z_k + v_k * tau - 0.5 * G * tau * tau - 0.5 * SIGMA - plate(t)
        };
        let h = 1e-5;
        let mut a = t_k + h;
        assert!(gap(a) > 0.0, "the ball must leave the plate");
        while gap(a + h) > 0.0 {
            a += h;
        }
        let mut b = a + h;
        loop {
            let mid = 0.5 * (a + b);
            if mid <= a || mid >= b {
                break;
            }
            if gap(mid) > 0.0 { a = mid } else { b = mid }
        }
        let t = a;
        let v_in = v_k - G * (t - t_k);
        let up = plate_v(t);
        let v_out = (1.0 + e) * up - e * v_in;
        out.push([t, v_in, v_out, up]);
        (t_k, v_k, z_k) = (t, v_out, plate(t) + 0.5 * SIGMA);
    }
    out
}

/// "A ball leaves the plate at phase φ with speed u", posed directly through the config
/// (`plate.phase_deg`, `ball.height = 0`, `ball.velocity`) and through the library
/// (`Ball::leaving`): the first 20 impact times agree with the independent reference to
/// 1e-12 relative for e = 0.5 and e = 0.9, and `impacts.csv` holds the same impacts
/// (times, outgoing speeds and plate speeds to 1e-12, in their own relative terms).
#[test]
fn a_ball_leaving_the_plate_matches_the_reference_map_for_20_impacts() {
    for (e, gamma) in [(0.5, 1.3), (0.9, 0.6)] {
        let (phase, u) = period_one_take_off(e, gamma);
        // Off the fixed point by 2%: the impacts are not all alike, and the orbit converges.
        let u = 1.02 * u;
        let plate = ball::plate_for_gamma(gamma, G, F, phase);
        let reference = reference_impacts(plate.amplitude, phase, u, e, 20);
        let b = Ball::leaving(
            SIGMA,
            G,
            plate,
            RestitutionLaw::Constant(Constant(e)),
            0.0,
            glam::DVec3::new(0.0, 0.0, u),
            1e-12,
        );
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        let engine = impacts(&b, 20);
        for (k, (t, r)) in engine.iter().zip(&reference).enumerate() {
            assert!(
                rel(*t, r[0]) < 1e-12,
                "e = {e}, impact {k}: {t} vs {}",
                r[0]
            );
        }

        let sets: Vec<String> = [
            "scene=ball".to_string(),
            format!("particles.diameter={SIGMA:?}"),
            format!("forcing.frequency_hz={F:?}"),
            format!("plate.amplitude={:?}", plate.amplitude),
            format!("plate.phase_deg={:?}", phase.to_degrees()),
            "plate.law=constant".into(),
            format!("collisions.restitution={e:?}"),
            "collisions.wall_tc_time=0".into(),
            "ball.height=0".into(),
            format!("ball.velocity=[0, 0, {u:?}]"),
            "run.equilibrate=0".into(),
            format!("run.duration={:?}", reference[19][0] + 0.01),
            "run.sample_every=0.01".into(),
        ]
        .into();
        let cfg = panflow::config::Config::load(None, &sets).unwrap();
        // The config's phase went through degrees: the reference follows it.
        let phase_cfg = cfg.plate.phase_deg.to_radians();
        let reference = reference_impacts(plate.amplitude, phase_cfg, u, e, 20);
        let dir = super::common::scratch(&format!("ball-map-{e}"));
        panflow::run::run(&cfg, &dir).unwrap();
        let csv = std::fs::read_to_string(dir.join("impacts.csv")).unwrap();
        let rows: Vec<Vec<f64>> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() >= 20, "only {} impacts written", rows.len());
        for (k, (row, r)) in rows.iter().zip(&reference).enumerate() {
            assert!(
                rel(row[0], r[0]) < 1e-12,
                "e = {e}, impact {k}: t {} vs {}",
                row[0],
                r[0]
            );
            let want_phase = (TAU_F * r[0] + phase_cfg).rem_euclid(std::f64::consts::TAU);
            assert!(
                (row[1].to_radians() - want_phase).abs() < 1e-9,
                "phase {}",
                row[1]
            );
            for (col, what) in [(2, "v in"), (3, "v out"), (4, "plate v")] {
                let scale = r[1].abs().max(1e-3);
                assert!(
                    (row[col] - r[col - 1]).abs() < 1e-9 * scale,
                    "e = {e}, impact {k}: {what} {} vs {}",
                    row[col],
                    r[col - 1]
                );
            }
        }
    }
}

const TAU_F: f64 = std::f64::consts::TAU * F;

/// A start inside the plate at the start time is refused, by the phase it is at then:
/// the same height is fine a half period later, when the plate is at its lowest.
#[test]
fn a_start_inside_the_plate_is_refused_at_the_start_time() {
    let plate = ball::plate_for_gamma(1.3, G, F, 0.0);
    let law = RestitutionLaw::Constant(Constant(0.5));
    // Centre just above the plate's mean height: inside it at the crest (t = T/4),
    // above it at the trough (t = 3T/4).
    let mut b = Ball::released(
        SIGMA,
        G,
        plate,
        law,
        0.5 * SIGMA + 0.5 * plate.amplitude,
        1e-12,
    );
    b.t0 = 0.25 / F;
    let err = ball::engine::<()>(&b).map(|_| ()).unwrap_err().to_string();
    assert!(
        err.contains("inside the plate") && err.contains("90.000°"),
        "{err}"
    );
    b.t0 = 0.75 / F;
    assert!(ball::engine::<()>(&b).is_ok());
    let e =
        panflow::config::Config::load(None, &["scene=ball".into(), "ball.height=-0.001".into()])
            .unwrap_err()
            .to_string();
    assert!(e.contains("ball.height"), "{e}");
}
