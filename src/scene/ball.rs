//! One sphere bouncing on a sinusoidally vibrated flat plate: the moving wall in
//! isolation, with the pan's kernels (plane root search, bottom law). The textbook
//! problem "a ball leaves the plate at phase φ with speed u" is posed directly: the plate's
//! phase, the start time and the ball's velocity are the scene's own parameters.

use anyhow::{Result, bail};
use glam::DVec3;

use super::motion::PlateMotion;
use super::plate::floor_law;
use super::walls::PlateWalls;
use crate::collide::restitution::RestitutionLaw;
use crate::config::Config;
use crate::engine::{Elastic, Engine, EngineParams, Geometry, Gravity, Observer, Smooth, State};
use crate::predict::motion::WallMotion;

#[derive(Clone, Copy, Debug)]
pub struct Ball {
    pub sigma: f64,
    pub g: f64,
    pub plate: PlateMotion,
    pub law: RestitutionLaw,
    /// The clock at the start.
    pub t0: f64,
    /// The centre's position and velocity at `t0`.
    pub pos: DVec3,
    pub vel: DVec3,
    /// Contact tolerance in units of σ (`engine.root_tolerance`).
    pub root_tolerance: f64,
    /// TC speed of the floor (`g t_c / 2`; 0: off). Without it a ball on the chattering
    /// attractor collapses onto the plate: infinitely many impacts in finite time.
    pub tc_speed: f64,
}

pub type BallEngine<O = ()> = Engine<Gravity, Smooth<Elastic>, PlateWalls, O>;

impl Ball {
    /// The `ball` scene of a config: the plate of `[plate]` at `forcing.frequency_hz`,
    /// the ball of `[ball]` at `run.start_time`.
    pub fn from_config(cfg: &Config) -> Ball {
        let plate = PlateMotion {
            amplitude: cfg.plate.amplitude,
            omega: std::f64::consts::TAU * cfg.forcing.frequency_hz,
            phase: cfg.plate.phase_deg.to_radians(),
        };
        let sigma = cfg.particles.diameter;
        let t0 = cfg.run.start_time;
        Ball {
            sigma,
            g: cfg.forcing.gravity,
            plate,
            law: floor_law(cfg),
            t0,
            pos: DVec3::new(0.0, 0.0, surface(&plate, t0, sigma) + cfg.ball.height),
            vel: DVec3::from_array(cfg.ball.velocity),
            root_tolerance: cfg.engine.root_tolerance,
            tc_speed: 0.5 * cfg.forcing.gravity * cfg.collisions.wall_tc_time,
        }
    }

    /// A ball released at rest at t = 0 with its centre at `height` above z = 0, without
    /// the TC model (the setting of the bouncing-ball theory and the impact-time checks).
    pub fn released(
        sigma: f64,
        g: f64,
        plate: PlateMotion,
        law: RestitutionLaw,
        height: f64,
        root_tolerance: f64,
    ) -> Ball {
        Ball {
            sigma,
            g,
            plate,
            law,
            t0: 0.0,
            pos: DVec3::new(0.0, 0.0, height),
            vel: DVec3::ZERO,
            root_tolerance,
            tc_speed: 0.0,
        }
    }

    /// A ball that leaves the plate at `t0` with velocity `vel` (touching it then), without
    /// the TC model.
    pub fn leaving(
        sigma: f64,
        g: f64,
        plate: PlateMotion,
        law: RestitutionLaw,
        t0: f64,
        vel: DVec3,
        root_tolerance: f64,
    ) -> Ball {
        Ball {
            t0,
            pos: DVec3::new(0.0, 0.0, surface(&plate, t0, sigma)),
            vel,
            ..Ball::released(sigma, g, plate, law, 0.0, root_tolerance)
        }
    }

    /// Gap between the ball's lowest point and the plate at time `t`, for a centre at
    /// height `z` (negative: inside the plate).
    pub fn gap(&self, z: f64, t: f64) -> f64 {
        z - surface(&self.plate, t, self.sigma)
    }
}

/// Height of a touching ball's centre over the plate at time `t`.
fn surface(plate: &PlateMotion, t: f64, sigma: f64) -> f64 {
    plate.point(t).0.z + 0.5 * sigma
}

/// The plate of dimensionless acceleration `Γ` at `frequency_hz` (the inverse of [`gamma`]).
pub fn plate_for_gamma(gamma: f64, g: f64, frequency_hz: f64, phase: f64) -> PlateMotion {
    let omega = std::f64::consts::TAU * frequency_hz;
    PlateMotion {
        amplitude: gamma * g / (omega * omega),
        omega,
        phase,
    }
}

/// Dimensionless acceleration `Γ = A ω² / g` of a plate.
pub fn gamma(plate: &PlateMotion, g: f64) -> f64 {
    plate.amplitude * plate.omega * plate.omega / g
}

/// The ball's engine from `states` (one) at `t`; a start inside the plate at `t` is
/// refused (touching it, to the contact tolerance, is allowed).
pub fn engine_from<O: Observer>(b: &Ball, states: Vec<State>, t: f64) -> Result<BallEngine<O>> {
    let z = states.first().map_or(0.0, |s| s.pos.z);
    let gap = b.gap(z, t);
    if gap < -b.root_tolerance * b.sigma || !gap.is_finite() {
        bail!(
            "the ball starts {:.3e} m inside the plate at t = {t} s (plate phase {:.3}°)",
            -gap,
            (b.plate.omega * t + b.plate.phase)
                .to_degrees()
                .rem_euclid(360.0)
        );
    }
    let walls = PlateWalls::new(b.plate, b.sigma, b.g, b.law, b.tc_speed, b.root_tolerance);
    // A single cell, unbounded on every side: one particle needs no neighbours.
    let geometry = Geometry {
        origin: DVec3::splat(-b.sigma),
        extent: DVec3::splat(2.0 * b.sigma),
        periodic: [false; 3],
    };
    let law = Smooth {
        sigma: b.sigma,
        restitution: Elastic,
    };
    Engine::new(
        Gravity { g: b.g },
        law,
        walls,
        geometry,
        states,
        t,
        EngineParams::default(),
    )
    .map_err(anyhow::Error::msg)
}

/// The ball's engine at its start.
pub fn engine<O: Observer>(b: &Ball) -> Result<BallEngine<O>> {
    let state = State {
        pos: b.pos,
        vel: b.vel,
        spin: DVec3::ZERO,
    };
    engine_from(b, vec![state], b.t0)
}
