//! The periodic box: hard spheres without gravity, reduced units σ = m = kT = 1.

use anyhow::{Context, Result, bail};
use glam::DVec3;

use super::init;
use crate::config::{Config, InitKind};
use crate::engine::{Engine, EngineParams, Geometry, NoWalls, Observer, PairLaw, State, Straight};
use crate::io::xyz;

pub const SIGMA: f64 = 1.0;

/// Side of the cube holding `n` spheres of diameter σ at packing fraction `eta`.
pub fn box_length(n: usize, eta: f64) -> f64 {
    (n as f64 * std::f64::consts::PI * SIGMA.powi(3) / (6.0 * eta)).cbrt()
}

/// The cube's side of a start read from `init.file` (its `Lattice`).
pub fn file_length(cfg: &Config) -> Result<f64> {
    let f = xyz::read(std::path::Path::new(&cfg.init.file))?;
    cube_side(cfg, f.lattice)
}

fn cube_side(cfg: &Config, lattice: Option<DVec3>) -> Result<f64> {
    let l = lattice.context("a box start file needs a cubic Lattice")?;
    if (l.x - l.y).abs() > 1e-12 * l.x || (l.x - l.z).abs() > 1e-12 * l.x {
        bail!("the box scene is a cube; {} has Lattice {l}", cfg.init.file);
    }
    Ok(l.x)
}

/// Initial positions, velocities and spins, and the box side.
pub fn initial_state(
    cfg: &Config,
    params: EngineParams,
    progress: &crate::io::progress::Progress,
) -> Result<(Vec<State>, f64)> {
    let mut r = init::rng(cfg.run.seed);
    let n = cfg.particles.n;
    match cfg.init.kind {
        InitKind::Fcc => {
            let l = box_length(n, cfg.box_.packing_fraction);
            let pos = init::fcc(n, l, SIGMA)?;
            let vel = init::maxwell_velocities(n, 1.0, &mut r);
            Ok((
                pos.into_iter()
                    .zip(vel)
                    .map(|(p, v)| State {
                        pos: p,
                        vel: v,
                        spin: DVec3::ZERO,
                    })
                    .collect(),
                l,
            ))
        }
        InitKind::Random => {
            let l = box_length(n, cfg.box_.packing_fraction);
            let s = init::compress_random(
                n,
                l,
                SIGMA,
                cfg.init.compress_rate,
                params,
                &mut r,
                progress,
            )?;
            Ok((s, l))
        }
        InitKind::Pour => bail!("the box starts from fcc, random or file"),
        InitKind::File => {
            let f = xyz::read(std::path::Path::new(&cfg.init.file))?;
            let l = cube_side(cfg, f.lattice)?;
            let states = f
                .states
                .into_iter()
                .map(|s| State {
                    pos: init::wrap(s.pos, l),
                    ..s
                })
                .collect();
            Ok((states, l))
        }
    }
}

/// The periodic cube of side `length`.
pub fn geometry(length: f64) -> Geometry {
    Geometry {
        origin: DVec3::ZERO,
        extent: DVec3::splat(length),
        periodic: [true; 3],
    }
}

/// An engine for the box: straight flight, no walls, the given pair law, from time `t0`.
pub fn engine<P: PairLaw, O: Observer>(
    law: P,
    states: Vec<State>,
    length: f64,
    params: EngineParams,
    t0: f64,
) -> Result<Engine<Straight, P, NoWalls, O>> {
    Engine::new(Straight, law, NoWalls, geometry(length), states, t0, params)
        .map_err(anyhow::Error::msg)
}
