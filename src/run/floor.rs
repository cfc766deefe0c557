//! The `ball` and `plate` scenes: spheres above a vibrated floor. They report the event
//! counts, the height above the plate and the impacts per plate period; the ball also
//! writes every impact to `impacts.csv` (what a bouncing-ball map is compared with).

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::driver::{self, Clocks, EngineOf, Protocol, Tick};
use crate::config::Config;
use crate::engine::{Elastic, Engine, EngineParams, Gravity, PairLaw, Smooth, State, WallLog};
use crate::io::append::Appender;
use crate::io::progress::Progress;
use crate::io::xyz::FrameCell;
use crate::predict::motion::WallMotion;
use crate::scene::ball::{self, Ball};
use crate::scene::init;
use crate::scene::motion::PlateMotion;
use crate::scene::pan::PanLaw;
use crate::scene::plate::Plate;
use crate::scene::walls::PlateWalls;

/// The impact log of the ball scene: one line per resolved impact.
pub const IMPACTS_FILE: &str = "impacts.csv";
const IMPACTS_HEADER: &str = "time_s,plate_phase_deg,ball_vz_in,ball_vz_out,plate_vz\n";

/// What differs between the floor scenes: the engine and the cell.
trait Floor {
    type Law: PairLaw;
    const SCENE: &'static str;
    /// Whether each impact goes to `impacts.csv` (one ball: a few lines per period).
    const IMPACT_LOG: bool;
    fn engine(
        &self,
        states: Vec<State>,
        t: f64,
    ) -> Result<Engine<Gravity, Self::Law, PlateWalls, WallLog>>;
    fn plate(&self) -> PlateMotion;
    fn sigma(&self) -> f64;
    fn cell(&self) -> FrameCell;
}

impl Floor for Ball {
    type Law = Smooth<Elastic>;
    const SCENE: &'static str = "ball";
    const IMPACT_LOG: bool = true;
    fn engine(&self, states: Vec<State>, t: f64) -> Result<ball::BallEngine<WallLog>> {
        ball::engine_from(self, states, t)
    }
    fn plate(&self) -> PlateMotion {
        self.plate
    }
    fn sigma(&self) -> f64 {
        self.sigma
    }
    fn cell(&self) -> FrameCell {
        FrameCell::open(0.5 * self.sigma)
    }
}

/// The plate scene with what its engine is built from.
struct PlateScene {
    plate: Plate,
    cfg: Config,
    params: EngineParams,
}

impl Floor for PlateScene {
    type Law = PanLaw;
    const SCENE: &'static str = "plate";
    const IMPACT_LOG: bool = false;
    fn engine(
        &self,
        states: Vec<State>,
        t: f64,
    ) -> Result<Engine<Gravity, PanLaw, PlateWalls, WallLog>> {
        self.plate.engine(&self.cfg, states, self.params, t)
    }
    fn plate(&self) -> PlateMotion {
        self.plate.motion
    }
    fn sigma(&self) -> f64 {
        self.plate.sigma
    }
    fn cell(&self) -> FrameCell {
        let l = self.plate.length;
        FrameCell {
            radius: 0.5 * self.plate.sigma,
            lattice: Some(glam::DVec3::new(l, l, 0.0)),
            pbc: [true, true, false],
        }
    }
}

pub fn run_ball(cfg: &Config, out: &Path, progress: &Progress) -> Result<Value> {
    let b = Ball::from_config(cfg);
    let e = ball::engine(&b)?;
    start(cfg, FloorRun::new(cfg, b, out), e, out, progress)
}

pub fn resume_ball(cfg: &Config, dir: &Path, progress: &Progress) -> Result<Value> {
    driver::resume(
        cfg,
        &FloorRun::new(cfg, Ball::from_config(cfg), dir),
        dir,
        progress,
    )
}

fn plate_scene(cfg: &Config) -> PlateScene {
    PlateScene {
        plate: Plate::from_config(cfg),
        cfg: cfg.clone(),
        params: super::engine_params(cfg),
    }
}

pub fn run_plate(cfg: &Config, out: &Path, progress: &Progress) -> Result<Value> {
    let scene = plate_scene(cfg);
    progress.phase("pour");
    let states = scene.plate.pour(&mut init::rng(cfg.run.seed))?;
    let e = scene.engine(states, cfg.run.start_time)?;
    start(cfg, FloorRun::new(cfg, scene, out), e, out, progress)
}

pub fn resume_plate(cfg: &Config, dir: &Path, progress: &Progress) -> Result<Value> {
    driver::resume(
        cfg,
        &FloorRun::new(cfg, plate_scene(cfg), dir),
        dir,
        progress,
    )
}

fn start<S: Floor>(
    cfg: &Config,
    run: FloorRun<S>,
    mut e: EngineOf<FloorRun<S>>,
    out: &Path,
    progress: &Progress,
) -> Result<Value> {
    e.observer_mut().enable();
    if S::IMPACT_LOG {
        std::fs::write(out.join(IMPACTS_FILE), IMPACTS_HEADER)?;
    }
    let state = FloorState {
        ticks: 0,
        heights: (0.0, 0),
        impacts: 0,
        impacts_averaged: 0,
        log_bytes: if S::IMPACT_LOG {
            IMPACTS_HEADER.len() as u64
        } else {
            0
        },
    };
    driver::drive(
        cfg,
        &run,
        e,
        state,
        Clocks::new(run.start, cfg),
        out,
        progress,
    )
}

/// A floor scene's protocol: ticks on the sample clock from the start to the end of
/// equilibration and averaging.
struct FloorRun<S> {
    floor: S,
    start: f64,
    equilibrate: f64,
    duration: f64,
    dt: f64,
    g: f64,
    out: PathBuf,
    /// The open impact log (ball), continued from the state's mark.
    log: RefCell<Option<Appender>>,
}

impl<S: Floor> FloorRun<S> {
    fn new(cfg: &Config, floor: S, out: &Path) -> FloorRun<S> {
        FloorRun {
            floor,
            start: cfg.run.start_time,
            equilibrate: cfg.run.equilibrate,
            duration: cfg.run.duration,
            dt: cfg.run.sample_every,
            g: cfg.forcing.gravity,
            out: out.to_path_buf(),
            log: RefCell::new(None),
        }
    }

    fn end_time(&self) -> f64 {
        self.start + self.equilibrate + self.duration
    }

    /// Every particle above the plate (to 1e-9 σ), or the first one below named.
    fn check_above(&self, states: &[State], t: f64) -> Result<()> {
        let sigma = self.floor.sigma();
        let p = self.floor.plate().point(t).0;
        for (i, s) in states.iter().enumerate() {
            let gap = s.pos.z - p.z - 0.5 * sigma;
            if gap < -1e-9 * sigma || !gap.is_finite() {
                bail!(
                    "particle {i} is {:.3e} σ below the plate at t = {t:.6} s: the run failed",
                    -gap / sigma
                );
            }
        }
        Ok(())
    }
}

/// What a floor run has seen so far.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct FloorState {
    ticks: u64,
    /// Sum over averaging samples of the mean height above the plate, and their count.
    heights: (f64, u64),
    /// Resolved impacts in all, and during averaging.
    impacts: u64,
    impacts_averaged: u64,
    /// Length of `impacts.csv` written so far (ball).
    log_bytes: u64,
}

impl<S: Floor> Protocol for FloorRun<S> {
    type Flight = Gravity;
    type Law = S::Law;
    type Walls = PlateWalls;
    type Observer = WallLog;
    type State = FloorState;
    const SCENE: &'static str = S::SCENE;
    const OVERLAP_TOLERANCE: f64 = super::pan::OVERLAP_TOLERANCE;

    fn engine(&self, states: Vec<State>, t: f64) -> Result<EngineOf<Self>> {
        self.floor.engine(states, t)
    }

    fn cell(&self) -> FrameCell {
        self.floor.cell()
    }

    fn end(&self, _s: &FloorState) -> (f64, &'static str) {
        (self.end_time(), "s")
    }

    fn next_tick(&self, s: &FloorState) -> Option<Tick> {
        let end = self.end_time();
        let t = (self.start + (s.ticks + 1) as f64 * self.dt).min(end);
        let last = (self.start + s.ticks as f64 * self.dt).min(end);
        (s.ticks == 0 || last < end).then_some(Tick {
            time: t,
            phase: if t > self.start + self.equilibrate {
                "average"
            } else {
                "equilibrate"
            },
        })
    }

    fn observe(&self, s: &mut FloorState, e: &mut EngineOf<Self>, t: f64) -> Result<()> {
        s.ticks += 1;
        let states = e.states_at(t);
        self.check_above(&states, t)?;
        let plate = self.floor.plate();
        let averaging = t > self.start + self.equilibrate;
        if averaging {
            let z = plate.point(t).0.z;
            s.heights.0 += states.iter().map(|s| s.pos.z - z).sum::<f64>() / states.len() as f64;
            s.heights.1 += 1;
        }
        let hits = e.observer_mut().drain();
        s.impacts += hits.len() as u64;
        if averaging {
            s.impacts_averaged += hits.len() as u64;
        }
        if S::IMPACT_LOG && !hits.is_empty() {
            let mut log = self.log.borrow_mut();
            if log.is_none() {
                *log = Some(Appender::open(&self.out.join(IMPACTS_FILE), s.log_bytes)?);
            }
            let log = log.as_mut().expect("opened above");
            let mut text = String::new();
            for w in hits {
                let (_, u) = plate.point(w.time);
                let phase = (plate.omega * w.time + plate.phase).rem_euclid(std::f64::consts::TAU);
                // Shortest round-trip numbers: the file gives back the engine's bits.
                text += &format!(
                    "{:?},{:?},{:?},{:?},{:?}\n",
                    w.time,
                    phase.to_degrees(),
                    w.vel.z - w.hit.dv.z,
                    w.vel.z,
                    u.z
                );
            }
            log.write(&text)?;
            s.log_bytes += text.len() as u64;
        }
        Ok(())
    }

    fn check_contained(&self, e: &EngineOf<Self>) -> Result<()> {
        self.check_above(&e.states_at(e.time()), e.time())
    }

    fn before_checkpoint(&self, s: &mut FloorState) -> Result<()> {
        if let Some(log) = self.log.borrow_mut().as_mut() {
            s.log_bytes = log.flush()?;
        }
        Ok(())
    }

    fn report(
        &self,
        s: FloorState,
        e: &mut EngineOf<Self>,
        _out: &Path,
    ) -> Result<serde_json::Map<String, Value>> {
        if let Some(log) = self.log.borrow_mut().as_mut() {
            log.flush()?;
        }
        let plate = self.floor.plate();
        let period = if plate.omega != 0.0 {
            std::f64::consts::TAU / plate.omega.abs()
        } else {
            f64::NAN
        };
        let sigma = self.floor.sigma();
        let mean_height = s.heights.0 / s.heights.1.max(1) as f64;
        let mut v = json!({
            "gamma": ball::gamma(&plate, self.g),
            "plate_phase_deg": plate.phase.to_degrees(),
            "escapes": 0,
            "height_above_plate_over_sigma": mean_height / sigma,
            "impacts": s.impacts,
            "impacts_per_period": s.impacts_averaged as f64 * period / self.duration / e.len() as f64,
        });
        if S::IMPACT_LOG {
            v["impacts_file"] = IMPACTS_FILE.into();
        }
        Ok(v.as_object().expect("an object").clone())
    }
}
