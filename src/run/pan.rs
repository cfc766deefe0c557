//! One state point of the pan: settle, drive for `run.equilibrate`, then sample the flow
//! on a fixed clock for `run.duration`, with block-average error bars.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::{checkpoint, common_summary, engine_params, fail_on_overlap, write_final_state};
use crate::analysis::state::{classify, tangential};
use crate::config::{Config, Invariants};
use crate::engine::{Snapshot, Stop};
use crate::io::resources;
use crate::io::trajectory::{Mark, Trajectory};
use crate::observe::BlockStats;
use crate::observe::fields::{BottomMap, VelocityField};
use crate::observe::flow::{self, FlowSample};
use crate::predict::motion::WallMotion;
use crate::scene::pan::{Pan, PanEngine};
use crate::scene::walls::BOTTOM;

/// Overlap depth (in σ) and escape depth (in σ) beyond which a pan run fails.
pub const OVERLAP_TOLERANCE: f64 = 1e-9;
pub const ESCAPE_TOLERANCE: f64 = 1e-9;

fn check_escapes(pan: &Pan, e: &PanEngine) -> Result<usize> {
    let t = e.time();
    let esc = flow::escapes(pan, &e.states_at(t), t, ESCAPE_TOLERANCE * pan.sigma);
    if let Some(&(i, depth)) = esc.first() {
        bail!(
            "{} particle(s) outside the pan at t = {t:.6} s; particle {i} by {:.3e} σ: the run failed",
            esc.len(),
            depth / pan.sigma
        );
    }
    Ok(0)
}

/// What a pan run has done besides its engine's state: the clocks of its two phases and
/// the observers' sums. Together with an engine [`Snapshot`] it is the checkpoint.
#[derive(Clone, Serialize, Deserialize)]
struct Progress {
    start: f64,
    /// End of the last equilibration stretch.
    t: f64,
    /// Start of the sampling, once equilibration is over.
    t0: Option<f64>,
    /// Samples taken so far.
    k: u64,
    budget_out: bool,
    block_sums: Vec<FlowSample>,
    acc: FlowSample,
    in_block: u64,
    all: FlowSample,
    taken: u64,
    field: Option<VelocityField>,
    map: Option<BottomMap>,
    /// Simulated time of the next checkpoint (∞: none).
    next_checkpoint: f64,
    /// Simulated time of the next trajectory frame (∞: none), and the frames so far.
    next_frame: f64,
    trajectory: Mark,
    /// Wall and CPU seconds of the processes before this one.
    wall_before: f64,
    cpu_before: f64,
}

/// The checkpoint of a pan run: the config it runs under, its progress, its engine.
#[derive(Serialize, Deserialize)]
struct PanCheckpoint {
    config: Config,
    progress: Progress,
    engine: Snapshot,
    search: [u64; 5],
}

pub fn run_pan(cfg: &Config, out: &Path) -> Result<Value> {
    let pan = Pan::from_config(cfg);
    let params = engine_params(cfg);
    let (states, start) = pan.initial_state(cfg, params)?;
    let e = pan.engine(cfg, pan.motion, states, params, start)?;
    let progress = Progress::new(start, cfg);
    drive(cfg, &pan, e, progress, out)
}

/// Continue the pan run in `dir` from its checkpoint.
pub fn resume_pan(dir: &Path) -> Result<Value> {
    let ck: PanCheckpoint = checkpoint::read(dir)?;
    let cfg = ck.config;
    crate::config::validate(&cfg).context("the checkpoint's config")?;
    let pan = Pan::from_config(&cfg);
    let e = rebuilt(&cfg, &pan, &ck.engine, ck.search, ck.progress.map.is_some())?;
    drive(&cfg, &pan, e, ck.progress, dir)
}

/// An engine built afresh from a snapshot, with its tallies: the same engine whether the
/// snapshot was just taken or read back from a file.
fn rebuilt(
    cfg: &Config,
    pan: &Pan,
    snap: &Snapshot,
    search: [u64; 5],
    wall_log: bool,
) -> Result<PanEngine> {
    let params = engine_params(cfg);
    let mut e = pan.engine(cfg, pan.motion, snap.states.clone(), params, snap.time)?;
    e.restore(snap).map_err(anyhow::Error::msg)?;
    e.walls.search.restore_tallies(search);
    if wall_log {
        e.enable_wall_log();
    }
    Ok(e)
}

/// Write the checkpoint and continue from it exactly as a resumed run will: the engine is
/// rebuilt from the snapshot just written.
fn checkpoint_now(
    cfg: &Config,
    pan: &Pan,
    e: &mut PanEngine,
    p: &mut Progress,
    traj: &mut Option<Trajectory>,
    spent: (f64, f64),
    out: &Path,
) -> Result<()> {
    p.next_checkpoint = next_multiple(p.start, cfg.run.checkpoint_every, e.time());
    if let Some(tr) = traj.as_mut() {
        p.trajectory = tr.flush()?;
    }
    let snap = e.snapshot();
    let search = e.walls.search.tallies();
    *e = rebuilt(cfg, pan, &snap, search, p.map.is_some())?;
    // The file counts the time spent so far; this process keeps counting its own.
    let mut progress = p.clone();
    progress.wall_before += spent.0;
    progress.cpu_before += spent.1;
    checkpoint::write(
        out,
        &PanCheckpoint {
            config: cfg.clone(),
            progress,
            engine: snap,
            search,
        },
    )
}

/// The first multiple of `every` after `now`, counted from `start` (no drift), strictly
/// after `now` even where the division rounds down a step: a clock that returned `now`
/// itself would write the same frame forever.
fn next_multiple(start: f64, every: f64, now: f64) -> f64 {
    let mut k = ((now - start) / every).floor() + 1.0;
    while start + every * k <= now {
        k += 1.0;
    }
    start + every * k
}

/// Write a trajectory frame at `t` if one is due.
fn frame_if_due(
    traj: &mut Option<Trajectory>,
    p: &mut Progress,
    every: f64,
    t: f64,
    states: impl FnOnce() -> Vec<crate::engine::State>,
) -> Result<()> {
    if let Some(tr) = traj.as_mut()
        && t >= p.next_frame
    {
        tr.write(&states(), t)?;
        p.next_frame = next_multiple(p.start, every, t);
    }
    Ok(())
}

impl Progress {
    /// A run starting at `start` under `cfg`'s checkpoint and trajectory clocks.
    fn new(start: f64, cfg: &Config) -> Progress {
        let first = |every: f64, at: f64| if every > 0.0 { at } else { f64::INFINITY };
        Progress {
            start,
            t: start,
            t0: None,
            k: 0,
            budget_out: false,
            block_sums: Vec::new(),
            acc: FlowSample::default(),
            in_block: 0,
            all: FlowSample::default(),
            taken: 0,
            field: None,
            map: None,
            next_checkpoint: first(cfg.run.checkpoint_every, start + cfg.run.checkpoint_every),
            next_frame: first(cfg.output.trajectory_every, start),
            trajectory: Mark::default(),
            wall_before: 0.0,
            cpu_before: 0.0,
        }
    }
}

/// Equilibrate, then sample on the clock, from wherever `p` says the run stands.
fn drive(cfg: &Config, pan: &Pan, mut e: PanEngine, mut p: Progress, out: &Path) -> Result<Value> {
    let max_events = if cfg.run.max_events == 0 {
        u64::MAX
    } else {
        cfg.run.max_events
    };
    let wall0 = Instant::now();
    let cpu0 = resources::thread_cpu_seconds();
    let spent = || {
        (
            wall0.elapsed().as_secs_f64(),
            resources::thread_cpu_seconds() - cpu0,
        )
    };
    let check =
        |e: &PanEngine| super::check_invariants(e, cfg, OVERLAP_TOLERANCE, 0.5 * pan.sigma, out);
    let full = cfg.run.invariants == Invariants::Full;
    let frame_every = cfg.output.trajectory_every;
    let mut traj = (frame_every > 0.0)
        .then(|| {
            Trajectory::open(
                out,
                cfg.output.trajectory_format,
                0.5 * pan.sigma,
                p.trajectory.clone(),
            )
        })
        .transpose()?;

    // Equilibrate, checking the container every 100 samples.
    let dt = cfg.run.sample_every;
    let t_eq = p.start + cfg.run.equilibrate;
    if p.t0.is_none() {
        while p.t < t_eq && !p.budget_out {
            let now = p.t;
            frame_if_due(&mut traj, &mut p, frame_every, now, || e.states_at(now))?;
            // Stretches end at frames too, so that frames fall on their clock.
            p.t = (p.t + 100.0 * dt).min(t_eq).min(p.next_frame);
            let left = max_events.saturating_sub(e.counters().events);
            p.budget_out = left == 0 || super::advance(&mut e, p.t, left)? == Stop::Events;
            check_escapes(pan, &e)?;
            check(&e)?;
            if e.time() >= p.next_checkpoint && !p.budget_out {
                checkpoint_now(cfg, pan, &mut e, &mut p, &mut traj, spent(), out)?;
            }
        }
        if !p.budget_out {
            frame_if_due(&mut traj, &mut p, frame_every, e.time(), || {
                e.states_at(e.time())
            })?;
        }
        // Sample on the clock; blocks of equal length give the error bars.
        p.t0 = Some(e.time());
        let reach = pan.radius + pan.motion.orbit;
        p.field = (cfg.run.field_snapshots > 0)
            .then(|| VelocityField::new(pan.sigma, reach, 3.0 * pan.depth));
        p.map = cfg.run.bottom_map.then(|| {
            e.enable_wall_log();
            BottomMap::new(pan.sigma, reach, pan.motion.omega, cfg.forcing.alpha_deg)
        });
    }
    let t0 = p.t0.expect("set above");
    let samples = (cfg.run.duration / dt).round() as u64;
    let nb = cfg.run.blocks as u64;
    let per_block = (samples / nb).max(1);
    while p.k < samples && !p.budget_out {
        p.k += 1;
        let k = p.k;
        let ts = t0 + k as f64 * dt;
        let left = max_events.saturating_sub(e.counters().events);
        if left == 0 || super::advance(&mut e, ts, left)? == Stop::Events {
            p.budget_out = true;
            break;
        }
        let states = e.states_at(ts);
        let s = flow::sample(pan, &states, ts);
        frame_if_due(&mut traj, &mut p, frame_every, ts, || states.clone())?;
        if let Some(f) = p.field.as_mut()
            && k <= cfg.run.field_snapshots
        {
            f.add(&states, pan.motion.point(ts).0, pan.motion.normal(ts).0);
        }
        if let Some(m) = p.map.as_mut() {
            for (th, pos, hit) in e.drain_wall_log() {
                if hit.wall == BOTTOM {
                    m.add(th, pos - pan.motion.point(th).0, pan.mass * hit.dv.length());
                }
            }
        }
        if full || k.is_multiple_of(100) {
            let esc = flow::escapes(pan, &states, ts, ESCAPE_TOLERANCE * pan.sigma);
            if !esc.is_empty() {
                check_escapes(pan, &e)?;
            }
            check(&e)?;
        }
        for (a, b) in [(&mut p.acc, s), (&mut p.all, s)] {
            a.omega_t += b.omega_t;
            a.omega_r += b.omega_r;
            a.height_mean += b.height_mean;
            a.height_p95 += b.height_p95;
            a.kinetic += b.kinetic;
        }
        p.taken += 1;
        p.in_block += 1;
        if p.in_block == per_block {
            if let Some(map) = p.map.as_mut() {
                map.end_block();
            }
            let m = p.in_block as f64;
            let acc = p.acc;
            p.block_sums.push(FlowSample {
                omega_t: acc.omega_t / m,
                omega_r: acc.omega_r / m,
                height_mean: acc.height_mean / m,
                height_p95: acc.height_p95 / m,
                kinetic: acc.kinetic / m,
            });
            p.acc = FlowSample::default();
            p.in_block = 0;
        }
        if ts >= p.next_checkpoint && p.k < samples {
            checkpoint_now(cfg, pan, &mut e, &mut p, &mut traj, spent(), out)?;
        }
    }
    check(&e)?;
    let frames = match traj.as_mut() {
        Some(tr) => {
            tr.flush()?;
            tr.frames()
        }
        None => 0,
    };
    let Progress {
        block_sums,
        all,
        taken,
        field,
        map,
        budget_out,
        start,
        wall_before,
        cpu_before,
        ..
    } = p;
    let (wall, cpu) = spent();
    let (wall, cpu) = (wall + wall_before, cpu + cpu_before);
    check_escapes(pan, &e)?;

    let stats = |f: fn(&FlowSample) -> f64| {
        BlockStats::from_blocks(&block_sums.iter().map(f).collect::<Vec<_>>())
    };
    let omega_t = stats(|s| s.omega_t);
    let omega_r = stats(|s| s.omega_r);
    let m = taken.max(1) as f64;
    let (h_mean, h_p95, ke) = (all.height_mean / m, all.height_p95 / m, all.kinetic / m);
    let state = classify(omega_r, h_mean / pan.depth).name();
    let mut maps = serde_json::Map::new();
    let write_image = |name: &str, im: &crate::io::vtk::Image| {
        crate::io::vtk::write(&out.join(name), &crate::io::vtk::image_data(im))
    };
    if let Some(f) = &field {
        for (name, im) in f.to_vtk() {
            write_image(name, &im)?;
        }
        crate::io::write_atomic(
            &out.join("velocity_field.json"),
            serde_json::to_string(&f.to_json())?.as_bytes(),
        )?;
        maps.insert("velocity_field_snapshots".into(), f.snapshots.into());
    }
    if let Some(m) = &map {
        let seconds = e.time() - t0;
        write_image("bottom_map.vti", &m.to_vtk(seconds))?;
        crate::io::write_atomic(
            &out.join("bottom_map.json"),
            serde_json::to_string(&m.to_json(seconds))?.as_bytes(),
        )?;
        maps.insert("theta0_deg".into(), m.theta0_deg().into());
        maps.insert("theta0_stderr_deg".into(), m.theta0_stderr_deg().into());
        maps.insert("theta0_eq11_deg".into(), m.theta0_eq11_deg().into());
        maps.insert("bottom_map_anisotropy".into(), m.anisotropy().into());
    }
    let direction = tangential(omega_t);
    let (hash, final_path, overlap_max) =
        write_final_state(&mut e, out, 0.5 * pan.sigma, None, [false; 3])?;
    let mut summary = common_summary("pan", &e, wall, cpu, &hash, &final_path, overlap_max);
    summary.extend(
        json!({
            "frequency_hz": cfg.forcing.frequency_hz,
            "alpha_deg": cfg.forcing.alpha_deg,
            "start_time": start,
            "wall_collisions_by_kind": {
                "bottom": e.walls.search.hits()[0],
                "side": e.walls.search.hits()[1],
                "lid": e.walls.search.hits()[2],
            },
            "escapes": 0,
            "omega_t": omega_t,
            "omega_r": omega_r,
            "state": state,
            "tangential": direction,
            "samples": taken,
            "bed_height_mean_over_sigma": h_mean / pan.sigma,
            "bed_height_p95_over_sigma": h_p95 / pan.sigma,
            "layer_depth_over_sigma": pan.depth / pan.sigma,
            "kinetic_energy": ke,
            "truncated_by_max_events": budget_out,
            "trajectory_frames": frames,
        })
        .as_object()
        .expect("an object")
        .clone(),
    );
    summary.extend(maps);
    fail_on_overlap(Value::Object(summary), out, overlap_max, OVERLAP_TOLERANCE)
}

#[cfg(test)]
mod tests {
    use super::next_multiple;

    #[test]
    fn the_next_tick_is_always_later() {
        for every in [0.01, 0.02, 0.1, 1e-3, 0.3, 1.0 / 3.0] {
            for start in [0.0, 0.5, 2.0, 1e-9] {
                let mut t = start;
                for k in 1..20_000u32 {
                    let next = next_multiple(start, every, t);
                    assert!(
                        next > t,
                        "every {every}, start {start}, step {k}: {next} after {t}"
                    );
                    assert!(next - t <= every * (1.0 + 1e-9), "a tick skipped after {t}");
                    t = next;
                }
            }
        }
    }
}
