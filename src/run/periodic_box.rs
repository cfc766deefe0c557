//! One state point of the periodic box: equilibrate for `run.equilibrate`, then average
//! for `run.duration` in `run.blocks` blocks: the pressure from the collision virial and
//! the collision rate per block, the temperatures on the `run.sample_every` clock.

use std::path::Path;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::driver::{self, Clocks, EngineOf, Protocol, Tick};
use crate::analysis::eos;
use crate::collide::Tangential;
use crate::collide::restitution::Constant;
use crate::config::{CollisionModel, Config};
use crate::engine::{
    Elastic, EngineParams, NoWalls, PairLaw, Rough, Smooth, State, Straight, Virial,
};
use crate::io::progress::Progress;
use crate::io::xyz::FrameCell;
use crate::observe::BlockStats;
use crate::observe::thermo::{Mark, collision_rate, compressibility, temperatures};
use crate::scene::periodic_box::{self, SIGMA};

/// Overlap depth (in σ) beyond which a box run is failed, not reported.
pub const OVERLAP_TOLERANCE: f64 = 1e-10;

/// How a run of the box begins: from the configured start, or from the checkpoint in a
/// folder.
enum Start<'a> {
    Fresh(Vec<State>),
    Resume(&'a Path),
}

pub fn run_box(cfg: &Config, out: &Path, progress: &Progress) -> Result<Value> {
    progress.phase("start");
    let (states, length) = periodic_box::initial_state(cfg, super::engine_params(cfg), progress)?;
    with_law(cfg, out, length, Start::Fresh(states), progress)
}

pub fn resume_box(cfg: &Config, dir: &Path, progress: &Progress) -> Result<Value> {
    // The cube's side is the checkpointed state's: the start is not made again.
    let length = periodic_box::box_length(cfg.particles.n, cfg.box_.packing_fraction);
    let length = match cfg.init.kind {
        crate::config::InitKind::File => periodic_box::file_length(cfg)?,
        _ => length,
    };
    with_law(cfg, dir, length, Start::Resume(dir), progress)
}

/// One monomorphised loop per law: the smooth elastic box carries no spin and no
/// restitution law.
fn with_law(
    cfg: &Config,
    out: &Path,
    length: f64,
    start: Start,
    progress: &Progress,
) -> Result<Value> {
    let c = &cfg.collisions;
    match c.model {
        CollisionModel::Smooth if c.restitution == 1.0 => {
            let law = Smooth {
                sigma: SIGMA,
                restitution: Elastic,
            };
            box_with(cfg, out, law, length, start, progress)
        }
        CollisionModel::Smooth => {
            let law = Smooth {
                sigma: SIGMA,
                restitution: Constant(c.restitution),
            };
            box_with(cfg, out, law, length, start, progress)
        }
        CollisionModel::Rough => {
            let law = Rough {
                sigma: SIGMA,
                restitution: Constant(c.restitution),
                tangential: Tangential::Constant(c.beta0),
            };
            box_with(cfg, out, law, length, start, progress)
        }
        CollisionModel::Walton => {
            let law = Rough {
                sigma: SIGMA,
                restitution: Constant(c.restitution),
                tangential: Tangential::Coulomb {
                    mu: c.mu,
                    beta0: c.beta0,
                },
            };
            box_with(cfg, out, law, length, start, progress)
        }
    }
}

fn box_with<P: PairLaw>(
    cfg: &Config,
    out: &Path,
    law: P,
    length: f64,
    start: Start,
    progress: &Progress,
) -> Result<Value> {
    let run = BoxRun {
        law,
        length,
        params: super::engine_params(cfg),
        start: cfg.run.start_time,
        equilibrate: cfg.run.equilibrate,
        duration: cfg.run.duration,
        blocks: cfg.run.blocks,
        dt: cfg.run.sample_every,
    };
    match start {
        Start::Resume(dir) => driver::resume(cfg, &run, dir, progress),
        Start::Fresh(states) => {
            let e = run.engine(states, run.start)?;
            let initial_overlap = e.overlap_scan();
            if initial_overlap > OVERLAP_TOLERANCE {
                bail!(
                    "the initial state overlaps by {initial_overlap:.3e} σ (tolerance \
                     {OVERLAP_TOLERANCE:e})"
                );
            }
            let (tr, rot) = e.kinetic_energy();
            let state = BoxState {
                equilibrated: None,
                eq_ticks: 0,
                samples: 0,
                blocks: 0,
                mark: Mark::take(&e),
                z_blocks: Vec::new(),
                rate_blocks: Vec::new(),
                kt: Sums::default(),
                block_kt: Sums::default(),
                energy0: tr + rot,
            };
            let clocks = Clocks::new(run.start, cfg);
            driver::drive(cfg, &run, e, state, clocks, out, progress)
        }
    }
}

/// The box's protocol: its law, its cube and its clocks.
struct BoxRun<P> {
    law: P,
    length: f64,
    params: EngineParams,
    start: f64,
    equilibrate: f64,
    duration: f64,
    blocks: u32,
    dt: f64,
}

/// Sums of temperature samples `(kT, kT_rot, count)`.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct Sums {
    kt: f64,
    kt_rot: f64,
    count: u64,
}

/// What the box run has seen so far.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct BoxState {
    /// Start of averaging, once equilibration is over.
    equilibrated: Option<f64>,
    eq_ticks: u64,
    /// Temperature samples taken in averaging (the next is at `t0 + samples·dt`).
    samples: u64,
    /// Blocks finished.
    blocks: u32,
    /// The running totals at the start of the current block.
    mark: Mark,
    z_blocks: Vec<f64>,
    rate_blocks: Vec<f64>,
    /// All samples of the averaging, and the current block's.
    kt: Sums,
    block_kt: Sums,
    /// Kinetic energy at the start (per unit mass), for the drift.
    energy0: f64,
}

impl<P: PairLaw> BoxRun<P> {
    fn block_end(&self, t0: f64, b: u32) -> f64 {
        t0 + self.duration * b as f64 / self.blocks as f64
    }

    /// Close the block from the mark to now: Z with the block's mean temperature.
    fn close_block(&self, s: &mut BoxState, e: &EngineOf<Self>) {
        let now = Mark::take(e);
        let kt = if s.block_kt.count > 0 {
            s.block_kt.kt / s.block_kt.count as f64
        } else {
            temperatures(e).0
        };
        s.z_blocks.push(compressibility(s.mark, now, e.len(), kt));
        s.rate_blocks.push(collision_rate(s.mark, now, e.len()));
        s.mark = now;
        s.block_kt = Sums::default();
        s.blocks += 1;
    }
}

impl<P: PairLaw> Protocol for BoxRun<P> {
    type Flight = Straight;
    type Law = P;
    type Walls = NoWalls;
    type Observer = Virial;
    type State = BoxState;
    const SCENE: &'static str = "box";
    const OVERLAP_TOLERANCE: f64 = OVERLAP_TOLERANCE;

    fn engine(&self, states: Vec<State>, t: f64) -> Result<EngineOf<Self>> {
        periodic_box::engine(self.law, states, self.length, self.params, t)
    }

    fn cell(&self) -> FrameCell {
        FrameCell {
            radius: 0.5 * SIGMA,
            lattice: Some(glam::DVec3::splat(self.length)),
            pbc: [true; 3],
        }
    }

    fn end(&self, _s: &BoxState) -> (f64, &'static str) {
        (self.start + self.equilibrate + self.duration, "τ")
    }

    fn next_tick(&self, s: &BoxState) -> Option<Tick> {
        let Some(t0) = s.equilibrated else {
            let t_eq = self.start + self.equilibrate;
            let t = (self.start + (s.eq_ticks + 1) as f64 * self.dt).min(t_eq);
            return Some(Tick {
                time: t,
                phase: "equilibrate",
            });
        };
        if s.blocks >= self.blocks {
            return None;
        }
        let sample = t0 + s.samples as f64 * self.dt;
        let block = self.block_end(t0, s.blocks + 1);
        Some(Tick {
            time: sample.min(block),
            phase: "average",
        })
    }

    fn observe(&self, s: &mut BoxState, e: &mut EngineOf<Self>, t: f64) -> Result<()> {
        let Some(t0) = s.equilibrated else {
            s.eq_ticks += 1;
            if t >= self.start + self.equilibrate {
                s.equilibrated = Some(t);
                s.mark = Mark::take(e);
            }
            return Ok(());
        };
        if t == t0 + s.samples as f64 * self.dt {
            let (kt, kt_rot) = temperatures(e);
            for sums in [&mut s.kt, &mut s.block_kt] {
                sums.kt += kt;
                sums.kt_rot += kt_rot;
                sums.count += 1;
            }
            s.samples += 1;
        }
        if t == self.block_end(t0, s.blocks + 1) {
            self.close_block(s, e);
        }
        Ok(())
    }

    fn check_contained(&self, _e: &EngineOf<Self>) -> Result<()> {
        // A periodic cube has no outside.
        Ok(())
    }

    fn report(
        &self,
        mut s: BoxState,
        e: &mut EngineOf<Self>,
        _out: &Path,
    ) -> Result<serde_json::Map<String, Value>> {
        // An event budget that ran out inside a block closes it where it stopped.
        if s.equilibrated.is_some() && s.blocks < self.blocks && e.time() > s.mark.time {
            self.close_block(&mut s, e);
        }
        let n = e.len();
        let (kt_end, ktr_end) = temperatures(e);
        let eta = n as f64 * std::f64::consts::PI / (6.0 * self.length.powi(3));
        let (tr, rot) = e.kinetic_energy();
        let mean = |x: f64, end: f64| {
            if s.kt.count > 0 {
                x / s.kt.count as f64
            } else {
                end
            }
        };
        let v = json!({
            "packing_fraction": eta,
            "box_length": self.length,
            "pressure_z": BlockStats::from_blocks(&s.z_blocks),
            "collision_rate": BlockStats::from_blocks(&s.rate_blocks),
            "temperature": mean(s.kt.kt, kt_end),
            "temperature_rot": mean(s.kt.kt_rot, ktr_end),
            "temperature_end": kt_end,
            "energy_drift": (tr + rot - s.energy0) / s.energy0,
            "reference": {
                "z_hansen_goos": eos::z_hansen_goos(eta),
                "collision_rate_enskog": eos::enskog_rate(eta, SIGMA, kt_end),
            },
            "calendar": {
                "buckets": e.queue().n_buckets(),
                "bucket_width": e.queue().width(),
                "stats": format!("{:?}", e.queue().stats()),
            },
            "engine_bytes_per_particle": e.bytes() as f64 / n as f64,
        });
        Ok(v.as_object().expect("an object").clone())
    }
}
