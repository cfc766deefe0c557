//! The `ball` and `plate` scenes: spheres above a vibrated floor. They report the event
//! counts, the height above the plate and, for the ball, the impacts per plate period.

use std::path::Path;
use std::time::Instant;

use anyhow::{Result, bail};
use serde_json::{Value, json};

use super::{common_summary, engine_params, fail_on_overlap, write_final_state};
use crate::config::Config;
use crate::engine::{Engine, Gravity, PairLaw, Stop};
use crate::io::resources;
use crate::predict::motion::WallMotion;
use crate::scene::ball::{self, Ball};
use crate::scene::init;
use crate::scene::motion::PlateMotion;
use crate::scene::plate::Plate;
use crate::scene::walls::PlateWalls;

pub fn run_ball(cfg: &Config, out: &Path) -> Result<Value> {
    let b = Ball::from_config(cfg);
    let e = ball::engine(&b).map_err(anyhow::Error::msg)?;
    run_floor(cfg, out, e, b.plate, b.sigma, "ball", None)
}

pub fn run_plate(cfg: &Config, out: &Path) -> Result<Value> {
    let p = Plate::from_config(cfg);
    let states = p.pour(&mut init::rng(cfg.run.seed))?;
    let e = p.engine(cfg, states, engine_params(cfg))?;
    run_floor(cfg, out, e, p.motion, p.sigma, "plate", Some(p.length))
}

fn run_floor<P: PairLaw>(
    cfg: &Config,
    out: &Path,
    mut e: Engine<Gravity, P, PlateWalls>,
    plate: PlateMotion,
    sigma: f64,
    scene: &str,
    length: Option<f64>,
) -> Result<Value> {
    let max_events = if cfg.run.max_events == 0 {
        u64::MAX
    } else {
        cfg.run.max_events
    };
    let (wall0, cpu0) = (Instant::now(), resources::thread_cpu_seconds());
    e.enable_wall_log();
    let end = cfg.run.equilibrate + cfg.run.duration;
    let dt = cfg.run.sample_every;
    let (mut heights, mut impacts) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    while t < end {
        t = (t + dt).min(end);
        let left = max_events.saturating_sub(e.counters().events);
        if left == 0 || super::advance(&mut e, t, left)? == Stop::Events {
            break;
        }
        let (p, _) = plate.point(t);
        let states = e.states_at(t);
        for (i, s) in states.iter().enumerate() {
            let gap = s.pos.z - p.z - 0.5 * sigma;
            if gap < -1e-9 * sigma || !gap.is_finite() {
                bail!(
                    "particle {i} is {:.3e} σ below the plate at t = {t:.6} s: the run failed",
                    -gap / sigma
                );
            }
        }
        if t > cfg.run.equilibrate {
            heights.push(states.iter().map(|s| s.pos.z - p.z).sum::<f64>() / states.len() as f64);
            impacts.extend(e.drain_wall_log().into_iter().map(|(ti, _, _)| ti));
        } else {
            e.drain_wall_log();
        }
    }
    let (wall, cpu) = (
        wall0.elapsed().as_secs_f64(),
        resources::thread_cpu_seconds() - cpu0,
    );
    let lattice = length.map(|l| glam::DVec3::new(l, l, 0.0));
    let (hash, final_path, overlap_max) = write_final_state(
        &mut e,
        out,
        0.5 * sigma,
        lattice,
        [length.is_some(), length.is_some(), false],
    )?;
    let period = if plate.omega != 0.0 {
        std::f64::consts::TAU / plate.omega.abs()
    } else {
        f64::NAN
    };
    let mean_height = heights.iter().sum::<f64>() / heights.len().max(1) as f64;
    let mut summary = common_summary(scene, &e, wall, cpu, &hash, &final_path, overlap_max);
    summary.extend(
        json!({
            "gamma": ball::gamma(&plate, cfg.forcing.gravity),
            "escapes": 0,
            "height_above_plate_over_sigma": mean_height / sigma,
            "impacts_per_period": impacts.len() as f64 * period / cfg.run.duration / e.len() as f64,
        })
        .as_object()
        .expect("an object")
        .clone(),
    );
    fail_on_overlap(
        Value::Object(summary),
        out,
        overlap_max,
        super::pan::OVERLAP_TOLERANCE,
    )
}
