//! One state point of the pan: settle, drive for `run.equilibrate`, then sample the flow
//! on a fixed clock for `run.duration`, with block-average error bars.

use std::path::Path;
use std::time::Instant;

use anyhow::{Result, bail};
use serde_json::{Value, json};

use super::{common_summary, engine_params, fail_on_overlap, write_final_state};
use crate::analysis::state::{classify, tangential};
use crate::config::Config;
use crate::engine::Stop;
use crate::io::resources;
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

pub fn run_pan(cfg: &Config, out: &Path) -> Result<Value> {
    let pan = Pan::from_config(cfg);
    let params = engine_params(cfg);
    let (states, start) = pan.initial_state(cfg, params)?;
    let mut e = pan.engine(cfg, pan.motion, states, params, start)?;
    let max_events = if cfg.run.max_events == 0 {
        u64::MAX
    } else {
        cfg.run.max_events
    };
    let wall0 = Instant::now();
    let cpu0 = resources::thread_cpu_seconds();

    // Equilibrate, checking the container every 100 samples.
    let dt = cfg.run.sample_every;
    let mut t = start;
    let mut k = 0u64;
    let mut budget_out = false;
    let t_eq = start + cfg.run.equilibrate;
    while t < t_eq && !budget_out {
        t = (t + 100.0 * dt).min(t_eq);
        let left = max_events.saturating_sub(e.counters().events);
        budget_out = left == 0 || super::advance(&mut e, t, left)? == Stop::Events;
        check_escapes(&pan, &e)?;
    }

    // Sample on the clock; blocks of equal length give the error bars.
    let t0 = e.time();
    let reach = pan.radius + pan.motion.orbit;
    let mut field = (cfg.run.field_snapshots > 0)
        .then(|| VelocityField::new(pan.sigma, reach, 3.0 * pan.depth));
    let mut map = cfg.run.bottom_map.then(|| {
        e.enable_wall_log();
        BottomMap::new(pan.sigma, reach, pan.motion.omega, cfg.forcing.alpha_deg)
    });
    let samples = (cfg.run.duration / dt).round() as u64;
    let nb = cfg.run.blocks as u64;
    let per_block = (samples / nb).max(1);
    let mut block_sums: Vec<FlowSample> = Vec::new();
    let mut acc = FlowSample::default();
    let mut in_block = 0u64;
    let mut all = FlowSample::default();
    let mut taken = 0u64;
    while k < samples && !budget_out {
        k += 1;
        let ts = t0 + k as f64 * dt;
        let left = max_events.saturating_sub(e.counters().events);
        if left == 0 || super::advance(&mut e, ts, left)? == Stop::Events {
            budget_out = true;
            break;
        }
        let states = e.states_at(ts);
        let s = flow::sample(&pan, &states, ts);
        if let Some(f) = field.as_mut()
            && k <= cfg.run.field_snapshots
        {
            f.add(&states, pan.motion.point(ts).0, pan.motion.normal(ts).0);
        }
        if let Some(m) = map.as_mut() {
            for (th, pos, hit) in e.drain_wall_log() {
                if hit.wall == BOTTOM {
                    m.add(th, pos - pan.motion.point(th).0, pan.mass * hit.dv.length());
                }
            }
        }
        if k.is_multiple_of(100) {
            let esc = flow::escapes(&pan, &states, ts, ESCAPE_TOLERANCE * pan.sigma);
            if !esc.is_empty() {
                check_escapes(&pan, &e)?;
            }
        }
        for (a, b) in [(&mut acc, s), (&mut all, s)] {
            a.omega_t += b.omega_t;
            a.omega_r += b.omega_r;
            a.height_mean += b.height_mean;
            a.height_p95 += b.height_p95;
            a.kinetic += b.kinetic;
        }
        taken += 1;
        in_block += 1;
        if in_block == per_block {
            if let Some(map) = map.as_mut() {
                map.end_block();
            }
            let m = in_block as f64;
            block_sums.push(FlowSample {
                omega_t: acc.omega_t / m,
                omega_r: acc.omega_r / m,
                height_mean: acc.height_mean / m,
                height_p95: acc.height_p95 / m,
                kinetic: acc.kinetic / m,
            });
            acc = FlowSample::default();
            in_block = 0;
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = resources::thread_cpu_seconds() - cpu0;
    check_escapes(&pan, &e)?;

    let stats = |f: fn(&FlowSample) -> f64| {
        BlockStats::from_blocks(&block_sums.iter().map(f).collect::<Vec<_>>())
    };
    let omega_t = stats(|s| s.omega_t);
    let omega_r = stats(|s| s.omega_r);
    let m = taken.max(1) as f64;
    let (h_mean, h_p95, ke) = (all.height_mean / m, all.height_p95 / m, all.kinetic / m);
    let state = classify(omega_r, h_mean / pan.depth).name();
    let mut maps = serde_json::Map::new();
    if let Some(f) = &field {
        crate::io::write_atomic(
            &out.join("velocity_field.json"),
            serde_json::to_string(&f.to_json())?.as_bytes(),
        )?;
        maps.insert("velocity_field_snapshots".into(), f.snapshots.into());
    }
    if let Some(m) = &map {
        let seconds = e.time() - t0;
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
        })
        .as_object()
        .expect("an object")
        .clone(),
    );
    summary.extend(maps);
    fail_on_overlap(Value::Object(summary), out, overlap_max, OVERLAP_TOLERANCE)
}
