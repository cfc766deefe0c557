//! A flat floor vibrated vertically under a layer of spheres, periodic in x and y: the
//! pan's bottom law, root search and pair law without the pan's geometry.

use anyhow::{Result, bail};
use glam::DVec3;

use super::init::{self, Rand};
use super::motion::PlateMotion;
use super::pan::PanLaw;
use super::walls::PlateWalls;
use crate::collide::Tangential;
use crate::collide::restitution::{Constant, RestitutionLaw, VelocityDependent};
use crate::config::{Config, FloorLaw};
use crate::engine::{Engine, EngineParams, Geometry, Gravity, Observer, Rough, State};

pub type PlateEngine<O = ()> = Engine<Gravity, PanLaw, PlateWalls, O>;

/// The floor's restitution law from the config (Eq. 7 at |u| or constant).
pub fn floor_law(cfg: &Config) -> RestitutionLaw {
    match cfg.plate.law {
        FloorLaw::Eq7 => RestitutionLaw::Velocity(VelocityDependent::new(
            cfg.collisions.bottom_epsilon,
            cfg.forcing.gravity,
            cfg.particles.diameter,
        )),
        FloorLaw::Constant => RestitutionLaw::Constant(Constant(cfg.collisions.restitution)),
    }
}

#[derive(Clone, Debug)]
pub struct Plate {
    pub n: usize,
    pub sigma: f64,
    pub g: f64,
    pub length: f64,
    pub motion: PlateMotion,
}

impl Plate {
    pub fn from_config(cfg: &Config) -> Plate {
        let sigma = cfg.particles.diameter;
        Plate {
            n: cfg.particles.n,
            sigma,
            g: cfg.forcing.gravity,
            length: cfg.plate.length_over_sigma * sigma,
            motion: PlateMotion {
                amplitude: cfg.plate.amplitude,
                omega: std::f64::consts::TAU * cfg.forcing.frequency_hz,
                phase: cfg.plate.phase_deg.to_radians(),
            },
        }
    }

    pub fn engine<O: Observer>(
        &self,
        cfg: &Config,
        states: Vec<State>,
        params: EngineParams,
        t0: f64,
    ) -> Result<PlateEngine<O>> {
        let tc_speed = 0.5 * self.g * cfg.collisions.wall_tc_time;
        let law = Rough {
            sigma: self.sigma,
            restitution: VelocityDependent::new(cfg.collisions.epsilon, self.g, self.sigma),
            tangential: Tangential::Coulomb {
                mu: cfg.collisions.mu,
                beta0: cfg.collisions.beta0,
            },
        };
        let walls = PlateWalls::new(
            self.motion,
            self.sigma,
            self.g,
            floor_law(cfg),
            tc_speed,
            cfg.engine.root_tolerance,
        );
        let bottom = -(self.motion.amplitude.abs() + self.sigma);
        let geometry = Geometry {
            origin: DVec3::new(0.0, 0.0, bottom),
            extent: DVec3::new(self.length, self.length, 6.0 * self.sigma - bottom),
            periodic: [true, true, false],
        };
        Engine::new(
            Gravity { g: self.g },
            law,
            walls,
            geometry,
            states,
            t0,
            params,
        )
        .map_err(anyhow::Error::msg)
    }

    /// Spheres on a square lattice (spacing 1.05σ) in layers above the plate's top.
    pub fn pour(&self, r: &mut Rand) -> Result<Vec<State>> {
        let a = 1.05 * self.sigma;
        let per_side = (self.length / a).floor() as usize;
        if per_side == 0 {
            bail!("the periodic side {} m holds no sphere", self.length);
        }
        let z0 = self.motion.amplitude.abs() + self.sigma;
        let v0 = 0.05 * (self.g * self.sigma).sqrt();
        Ok((0..self.n)
            .map(|k| {
                let (layer, cell) = (k / (per_side * per_side), k % (per_side * per_side));
                let pos = DVec3::new(
                    (cell % per_side) as f64 * a + 0.5 * a,
                    (cell / per_side) as f64 * a + 0.5 * a,
                    z0 + layer as f64 * a,
                );
                let vel = DVec3::new(init::normal(r), init::normal(r), init::normal(r)) * v0;
                State {
                    pos,
                    vel,
                    spin: DVec3::ZERO,
                }
            })
            .collect())
    }
}
