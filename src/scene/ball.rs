//! One sphere bouncing on a sinusoidally vibrated flat plate: the moving wall in
//! isolation, with the pan's kernels (plane root search, bottom law).

use glam::DVec3;

use super::motion::PlateMotion;
use super::walls::{PlateWalls, Search};
use crate::collide::restitution::RestitutionLaw;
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
}

pub type BallEngine = Engine<Gravity, Smooth<Elastic>, PlateWalls>;

/// Dimensionless acceleration `Γ = A ω² / g` of a plate.
pub fn gamma(plate: &PlateMotion, g: f64) -> f64 {
    plate.amplitude * plate.omega * plate.omega / g
}

pub fn engine(b: &Ball) -> Result<BallEngine, String> {
    let period = std::f64::consts::TAU / b.plate.omega.abs().max(f64::MIN_POSITIVE);
    let walls = PlateWalls {
        motion: b.plate,
        sigma: b.sigma,
        g: b.g,
        law: b.law,
        elastic_below: 0.0,
        search: Search::new(b.root_tolerance * b.sigma, 0.25 * period),
    };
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
