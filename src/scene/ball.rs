//! One sphere bouncing on a sinusoidally vibrated flat plate: the moving wall in
//! isolation, with the pan's kernels (plane root search, bottom law).

use glam::DVec3;

use super::motion::PlateMotion;
use super::plate::floor_law;
use super::walls::PlateWalls;
use crate::collide::restitution::RestitutionLaw;
use crate::config::Config;
use crate::engine::{Elastic, Engine, EngineParams, Geometry, Gravity, Smooth, State};

#[derive(Clone, Copy, Debug)]
pub struct Ball {
    pub sigma: f64,
    pub g: f64,
    pub plate: PlateMotion,
    pub law: RestitutionLaw,
    /// Initial height of the centre above z = 0, and vertical velocity.
    pub height: f64,
    pub velocity: f64,
    /// Contact tolerance in units of σ (`engine.root_tolerance`).
    pub root_tolerance: f64,
    /// TC speed of the floor (`g t_c / 2`; 0: off). Without it a ball on the chattering
    /// attractor collapses onto the plate: infinitely many impacts in finite time.
    pub tc_speed: f64,
}

pub type BallEngine = Engine<Gravity, Smooth<Elastic>, PlateWalls>;

impl Ball {
    /// The `ball` scene of a config: the plate of `[plate]` at `forcing.frequency_hz`.
    pub fn from_config(cfg: &Config) -> Ball {
        Ball {
            sigma: cfg.particles.diameter,
            g: cfg.forcing.gravity,
            plate: PlateMotion {
                amplitude: cfg.plate.amplitude,
                omega: std::f64::consts::TAU * cfg.forcing.frequency_hz,
                phase: 0.0,
            },
            law: floor_law(cfg),
            height: cfg.plate.ball_height,
            velocity: 0.0,
            root_tolerance: cfg.engine.root_tolerance,
            tc_speed: 0.5 * cfg.forcing.gravity * cfg.collisions.wall_tc_time,
        }
    }

    /// A ball released at rest from `height` above `plate`, without the TC model (the
    /// setting of the bouncing-ball theory and the impact-time checks).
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
            height,
            velocity: 0.0,
            root_tolerance,
            tc_speed: 0.0,
        }
    }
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

pub fn engine(b: &Ball) -> Result<BallEngine, String> {
    let walls = PlateWalls::new(b.plate, b.sigma, b.g, b.law, b.tc_speed, b.root_tolerance);
    // A single cell, unbounded on every side: one particle needs no neighbours.
    let geometry = Geometry {
        origin: DVec3::splat(-b.sigma),
        extent: DVec3::splat(2.0 * b.sigma),
        periodic: [false; 3],
    };
    let state = State {
        pos: DVec3::new(0.0, 0.0, b.height),
        vel: DVec3::new(0.0, 0.0, b.velocity),
        spin: DVec3::ZERO,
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
        vec![state],
        0.0,
        EngineParams::default(),
    )
}
