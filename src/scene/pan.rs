//! The pan of Baran et al. (2007): N rough spheres under gravity in a flat-bottomed
//! cylinder of radius R whose centre orbits with amplitude A_c while its normal precesses
//! at tilt γ with phase shift α, both at ω = 2πf (design.md §1, Table I).

use anyhow::{Context, Result, bail};
use glam::DVec3;

use super::init::{self, Rand};
use super::motion::{Beat, PanMotion};
use super::walls::{PanWalls, Search};
use crate::collide::Tangential;
use crate::collide::restitution::{RestitutionLaw, VelocityDependent};
use crate::config::{Config, InitKind};
use crate::engine::{Engine, EngineParams, Geometry, Gravity, Observer, Rough, State};
use crate::io::progress::Progress;
use crate::io::xyz;
use crate::predict::motion::WallMotion;

pub type PanLaw = Rough<VelocityDependent>;
pub type PanEngine<O = ()> = Engine<Gravity, PanLaw, PanWalls, O>;

/// Everything about the pan that does not change during a run.
#[derive(Clone, Debug)]
pub struct Pan {
    pub n: usize,
    pub sigma: f64,
    pub mass: f64,
    pub g: f64,
    pub radius: f64,
    /// Layer depth H = Nσ³/(6ΦR²) (the paper's definition; H/σ = 4.0 for Table I).
    pub depth: f64,
    pub motion: PanMotion,
    pub lid: Option<f64>,
    pub frequency: f64,
}

impl Pan {
    pub fn from_config(cfg: &Config) -> Pan {
        let sigma = cfg.particles.diameter;
        let radius = cfg.pan.radius_over_sigma * sigma;
        let n = cfg.particles.n;
        let omega = std::f64::consts::TAU * cfg.forcing.frequency_hz;
        Pan {
            n,
            sigma,
            mass: cfg.particles.mass,
            g: cfg.forcing.gravity,
            radius,
            depth: n as f64 * sigma.powi(3) / (6.0 * cfg.pan.volume_fraction * radius * radius),
            motion: PanMotion::new(
                cfg.pan.orbit_over_sigma * sigma,
                cfg.pan.tilt_deg.to_radians(),
                omega,
                cfg.forcing.alpha_deg.to_radians(),
            )
            .with_beat(Beat {
                omega: std::f64::consts::TAU * cfg.forcing.beat_hz,
                depth: cfg.forcing.beat_depth,
                phase: cfg.forcing.beat_phase_rad,
            }),
            lid: (cfg.pan.lid_height > 0.0).then_some(cfg.pan.lid_height),
            frequency: cfg.forcing.frequency_hz,
        }
    }

    /// The particle–particle law: Walton with Eq. 7 (ε = `collisions.epsilon`); the
    /// engine's TC model (`collisions.tc_time`) makes rapid repeat contacts elastic.
    pub fn law(&self, cfg: &Config) -> PanLaw {
        Rough {
            sigma: self.sigma,
            restitution: VelocityDependent::new(cfg.collisions.epsilon, self.g, self.sigma),
            tangential: Tangential::Coulomb {
                mu: cfg.collisions.mu,
                beta0: cfg.collisions.beta0,
            },
        }
    }

    pub fn walls(&self, cfg: &Config, motion: PanMotion) -> PanWalls {
        // A quarter period per search window keeps the derivative bounds tight; a pan at
        // rest has no time scale of its own, so one free-fall time over σ stands in.
        let window = if motion.omega > 0.0 {
            0.25 / self.frequency
        } else {
            (2.0 * self.sigma / self.g).sqrt()
        };
        PanWalls {
            motion,
            radius: self.radius,
            sigma: self.sigma,
            g: self.g,
            bottom_law: RestitutionLaw::Velocity(VelocityDependent::new(
                cfg.collisions.bottom_epsilon,
                self.g,
                self.sigma,
            )),
            min_speed: 0.5 * self.g * cfg.collisions.wall_tc_time,
            wall_restitution: cfg.collisions.wall_restitution,
            wall_tangential: Tangential::Coulomb {
                mu: cfg.collisions.mu,
                beta0: cfg.collisions.beta0,
            },
            bottom_friction: (cfg.collisions.bottom_law == crate::config::BottomLaw::Walton)
                .then_some(Tangential::Coulomb {
                    mu: cfg.collisions.mu,
                    beta0: cfg.collisions.beta0,
                }),
            lid: self.lid,
            search: Search::new(cfg.engine.root_tolerance * self.sigma, window),
        }
    }

    /// The grid covers the swept volume horizontally; its top layer is unbounded, so an
    /// open pan needs no ceiling.
    pub fn geometry(&self) -> Geometry {
        let reach = self.radius + self.motion.max_orbit() + self.sigma;
        let bottom = -(self.radius * self.motion.tan_tilt() + self.sigma);
        let top = self.lid.unwrap_or(3.0 * self.depth).max(4.0 * self.sigma);
        Geometry {
            origin: DVec3::new(-reach, -reach, bottom),
            extent: DVec3::new(2.0 * reach, 2.0 * reach, top - bottom),
            periodic: [false; 3],
        }
    }

    /// An engine with the given wall motion whose clock starts at `t0`.
    pub fn engine<O: Observer>(
        &self,
        cfg: &Config,
        motion: PanMotion,
        states: Vec<State>,
        params: EngineParams,
        t0: f64,
    ) -> Result<PanEngine<O>> {
        Engine::new(
            Gravity { g: self.g },
            self.law(cfg),
            self.walls(cfg, motion),
            self.geometry(),
            states,
            t0,
            params,
        )
        .map_err(anyhow::Error::msg)
    }

    /// Particles outside the container at time `t` (beyond `tol` metres), with their
    /// depth: below the bottom, beyond the side wall or above the lid.
    pub fn escapes(&self, states: &[State], t: f64, tol: f64) -> Vec<(usize, f64)> {
        let (n, _) = self.motion.normal(t);
        let (c, _) = self.motion.point(t);
        let half = 0.5 * self.sigma;
        let mut out = Vec::new();
        for (i, s) in states.iter().enumerate() {
            let below = half - n.dot(s.pos - c);
            let outside = (s.pos - c).truncate().length() - (self.radius - half);
            let above = self
                .lid
                .map_or(f64::NEG_INFINITY, |h| n.dot(s.pos - c) - (h - half));
            let depth = below.max(outside).max(above);
            if depth > tol || !depth.is_finite() {
                out.push((i, depth));
            }
        }
        out
    }

    /// The pan standing still in its t = 0 pose (for settling and for conservation tests).
    pub fn at_rest(&self) -> PanMotion {
        PanMotion::new(self.motion.orbit, self.motion.tilt, 0.0, self.motion.alpha)
    }

    /// Spheres on a square lattice (spacing 1.05σ, alternate layers offset) inside the pan
    /// above the highest point of the bottom, with small random velocities.
    pub fn pour(&self, r: &mut Rand) -> Result<Vec<State>> {
        let a = 1.05 * self.sigma;
        let (c, _) = self.at_rest().point(0.0);
        let inner = self.radius - 0.55 * self.sigma;
        let z0 = self.radius * self.motion.tan_tilt() + self.sigma;
        let v0 = 0.05 * (self.g * self.sigma).sqrt();
        let k = (inner / a).ceil() as i64;
        let mut out = Vec::with_capacity(self.n);
        for layer in 0.. {
            let off = if layer % 2 == 1 { 0.5 * a } else { 0.0 };
            let before = out.len();
            for i in -k..=k {
                for j in -k..=k {
                    let (x, y) = (i as f64 * a + off, j as f64 * a + off);
                    if x * x + y * y > inner * inner || out.len() == self.n {
                        continue;
                    }
                    let pos = DVec3::new(c.x + x, c.y + y, z0 + layer as f64 * a);
                    let vel = DVec3::new(init::normal(r), init::normal(r), init::normal(r)) * v0;
                    out.push(State {
                        pos,
                        vel,
                        spin: DVec3::ZERO,
                    });
                }
            }
            if out.len() == self.n {
                break;
            }
            if out.len() == before {
                bail!("the pan of radius {} m holds no lattice layer", self.radius);
            }
            if let Some(lid) = self.lid
                && z0 + layer as f64 * a > lid - self.sigma
            {
                bail!("{} spheres do not fit below the lid", self.n);
            }
        }
        Ok(out)
    }

    /// The start of a run and its time: poured (and settled in the pan at rest for
    /// `init.settle_time`) at t = 0, or read from `init.file`, continuing at the file's
    /// `Time` so that the pan is in the pose the state was written in. A start with a
    /// particle outside the container is refused.
    pub fn initial_state(
        &self,
        cfg: &Config,
        params: EngineParams,
        progress: &Progress,
    ) -> Result<(Vec<State>, f64)> {
        let (states, t0) = self.initial_state_unchecked(cfg, params, progress)?;
        let esc = self.escapes(&states, t0, 1e-9 * self.sigma);
        if let Some(&(i, depth)) = esc.first() {
            bail!(
                "the initial state has {} particle(s) outside the pan at t = {t0} s (particle {i} by {:.3e} σ)",
                esc.len(),
                depth / self.sigma
            );
        }
        Ok((states, t0))
    }

    fn initial_state_unchecked(
        &self,
        cfg: &Config,
        params: EngineParams,
        progress: &Progress,
    ) -> Result<(Vec<State>, f64)> {
        match cfg.init.kind {
            InitKind::File => {
                let f = xyz::read(std::path::Path::new(&cfg.init.file))?;
                if f.states.len() != self.n {
                    bail!(
                        "{} holds {} particles but `particles.n` = {}",
                        cfg.init.file,
                        f.states.len(),
                        self.n
                    );
                }
                Ok((f.states, f.time))
            }
            InitKind::Pour => {
                progress.phase("pour");
                let mut r = init::rng(cfg.run.seed);
                let poured = self.pour(&mut r)?;
                let mut e: PanEngine = self
                    .engine(cfg, self.at_rest(), poured, params, 0.0)
                    .context("settling the poured bed")?;
                // In stretches, for the progress line (stops change no event).
                let settle = cfg.init.settle_time;
                // A bed poured without settling (`init.settle_time = 0`) shows no phase.
                if settle > 0.0 {
                    progress.phase("settle");
                    progress.span(0.0, settle, "s");
                    for k in 1..=100 {
                        let t = settle * k as f64 / 100.0;
                        if e.run_until(t, u64::MAX) == crate::engine::Stop::Runaway {
                            bail!("settling the poured bed: {}", e.runaway_report());
                        }
                        progress.at(t, e.counters().events);
                        if progress.cancelled() {
                            bail!("interrupted while settling the poured bed");
                        }
                    }
                }
                // The forcing starts at t = 0 from the settled bed.
                Ok((e.states_at(e.time()), 0.0))
            }
            InitKind::Fcc | InitKind::Random => {
                bail!("the pan starts from `init.kind` = \"pour\" or \"file\"")
            }
        }
    }
}
