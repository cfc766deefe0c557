//! One state point of the pan: settle, drive for `run.equilibrate`, then sample the flow
//! on a fixed clock for `run.duration`, with block-average error bars.

use std::path::Path;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::driver::{self, Clocks, EngineOf, Protocol, Tick};
use crate::analysis::state::{classify, tangential};
use crate::analysis::waves;
use crate::config::Config;
use crate::engine::{EngineParams, Gravity, State, WallLog};
use crate::io::progress::Progress;
use crate::io::xyz::FrameCell;
use crate::observe::fields::{BottomMap, VelocityField};
use crate::observe::flow::{self, FlowSample};
use crate::observe::meridional::Meridional;
use crate::observe::surface::SurfaceProbe;
use crate::observe::{BlockStats, Drift};
use crate::predict::motion::WallMotion;
use crate::scene::pan::{Pan, PanLaw};
use crate::scene::walls::{BOTTOM, PanWalls};

/// Overlap depth (in σ) and escape depth (in σ) beyond which a pan run fails.
pub const OVERLAP_TOLERANCE: f64 = 1e-9;
pub const ESCAPE_TOLERANCE: f64 = 1e-9;

pub fn run_pan(cfg: &Config, out: &Path, progress: &Progress) -> Result<Value> {
    let run = PanRun::new(cfg);
    let (states, start) = run.pan.initial_state(cfg, run.params, progress)?;
    let e = run.engine(states, start)?;
    let state = PanState {
        start,
        eq_ticks: 0,
        t0: None,
        k: 0,
        block_sums: Vec::new(),
        acc: FlowSample::default(),
        in_block: 0,
        all: FlowSample::default(),
        taken: 0,
        field: None,
        map: None,
        diag: cfg.run.diagnostics.then(|| Diagnostics {
            acc: vec![0.0; flow::DIAGNOSTICS.len()],
            blocks: Vec::new(),
        }),
        surface: None,
        meridional: None,
    };
    driver::drive(cfg, &run, e, state, Clocks::new(start, cfg), out, progress)
}

/// Continue the pan run in `dir` from its checkpoint.
pub fn resume_pan(cfg: &Config, dir: &Path, progress: &Progress) -> Result<Value> {
    driver::resume(cfg, &PanRun::new(cfg), dir, progress)
}

/// The pan's protocol: the pan, its config, and the sampling clock.
struct PanRun {
    pan: Pan,
    cfg: Config,
    params: EngineParams,
}

impl PanRun {
    fn new(cfg: &Config) -> PanRun {
        PanRun {
            pan: Pan::from_config(cfg),
            cfg: cfg.clone(),
            params: super::engine_params(cfg),
        }
    }

    fn samples(&self) -> u64 {
        (self.cfg.run.duration / self.cfg.run.sample_every).round() as u64
    }
}

/// What a pan run has seen so far: where the equilibration and the sampling stand, and
/// the observers' sums.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct PanState {
    /// The time the forcing started at (0 after a pour, a start file's `Time`).
    start: f64,
    /// Equilibration ticks done (one per sample clock tick).
    eq_ticks: u64,
    /// Start of the sampling, once equilibration is over.
    t0: Option<f64>,
    /// Samples taken so far.
    k: u64,
    block_sums: Vec<FlowSample>,
    acc: FlowSample,
    in_block: u64,
    all: FlowSample,
    taken: u64,
    field: Option<VelocityField>,
    map: Option<BottomMap>,
    /// `run.diagnostics`: the current block's sums and the finished blocks' means.
    diag: Option<Diagnostics>,
    /// `run.surface_waves` and `run.stream_function`, from the start of averaging.
    surface: Option<SurfaceProbe>,
    meridional: Option<Meridional>,
}

/// Sums of the diagnostics over the current block, and each finished block's means.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Diagnostics {
    acc: Vec<f64>,
    blocks: Vec<Vec<f64>>,
}

impl Protocol for PanRun {
    type Flight = Gravity;
    type Law = PanLaw;
    type Walls = PanWalls;
    type Observer = WallLog;
    type State = PanState;
    const SCENE: &'static str = "pan";
    const OVERLAP_TOLERANCE: f64 = OVERLAP_TOLERANCE;

    fn engine(&self, states: Vec<State>, t: f64) -> Result<EngineOf<Self>> {
        self.pan
            .engine(&self.cfg, self.pan.motion, states, self.params, t)
    }

    fn cell(&self) -> FrameCell {
        FrameCell::open(0.5 * self.pan.sigma)
    }

    fn end(&self, s: &PanState) -> (f64, &'static str) {
        let run = &self.cfg.run;
        let t = match s.t0 {
            Some(t0) => t0 + run.duration,
            None => s.start + run.equilibrate + run.duration,
        };
        (t, "s")
    }

    fn next_tick(&self, s: &PanState) -> Option<Tick> {
        let dt = self.cfg.run.sample_every;
        match s.t0 {
            None => {
                let start = s.start;
                let t_eq = start + self.cfg.run.equilibrate;
                Some(Tick {
                    time: (start + (s.eq_ticks + 1) as f64 * dt).min(t_eq),
                    phase: "equilibrate",
                })
            }
            Some(t0) if s.k < self.samples() => Some(Tick {
                time: t0 + (s.k + 1) as f64 * dt,
                phase: "average",
            }),
            Some(_) => None,
        }
    }

    fn observe(&self, s: &mut PanState, e: &mut EngineOf<Self>, t: f64) -> Result<()> {
        let (pan, cfg) = (&self.pan, &self.cfg);
        if s.t0.is_none() {
            s.eq_ticks += 1;
            if t >= s.start + cfg.run.equilibrate {
                // Sample on the clock from here; blocks of equal length give the error bars.
                s.t0 = Some(t);
                let reach = pan.radius + pan.motion.max_orbit();
                s.field = (cfg.run.field_snapshots > 0)
                    .then(|| VelocityField::new(pan.sigma, reach, 3.0 * pan.depth));
                s.surface = cfg
                    .run
                    .surface_waves
                    .then(|| SurfaceProbe::new(pan.radius, pan.sigma, pan.depth));
                s.meridional = cfg
                    .run
                    .stream_function
                    .then(|| Meridional::new(pan.sigma, pan.radius, 3.0 * pan.depth));
                s.map = cfg.run.bottom_map.then(|| {
                    e.observer_mut().enable();
                    BottomMap::new(pan.sigma, reach, pan.motion.omega, cfg.forcing.alpha_deg)
                });
            }
            return Ok(());
        }
        s.k += 1;
        let states = e.states_at(t);
        let sample = crate::observe::flow::sample(pan, &states, t);
        if let Some(f) = s.field.as_mut()
            && s.k <= cfg.run.field_snapshots
        {
            f.add(&states, pan.motion.point(t).0, pan.motion.normal(t).0);
        }
        if let Some(m) = s.map.as_mut() {
            for w in e.observer_mut().drain() {
                if w.hit.wall == BOTTOM {
                    m.add(
                        w.time,
                        w.pos - pan.motion.point(w.time).0,
                        pan.mass * w.hit.dv.length(),
                    );
                }
            }
        }
        if s.surface.is_some() || s.meridional.is_some() {
            let (normal, point) = pan.motion.pose(t);
            if let Some(p) = s.surface.as_mut() {
                p.add(&states, t, point.0);
            }
            if let Some(m) = s.meridional.as_mut() {
                m.add(&states, normal, point);
            }
        }
        if let Some(d) = s.diag.as_mut() {
            for (a, x) in d.acc.iter_mut().zip(flow::diagnostics(pan, &states, t)) {
                *a += x;
            }
        }
        for a in [&mut s.acc, &mut s.all] {
            a.omega_t += sample.omega_t;
            a.omega_r += sample.omega_r;
            a.height_mean += sample.height_mean;
            a.height_p95 += sample.height_p95;
            a.kinetic += sample.kinetic;
        }
        s.taken += 1;
        s.in_block += 1;
        let per_block = (self.samples() / cfg.run.blocks as u64).max(1);
        if s.in_block == per_block {
            if let Some(map) = s.map.as_mut() {
                map.end_block();
            }
            if let Some(m) = s.meridional.as_mut() {
                m.end_block();
            }
            let m = s.in_block as f64;
            let acc = s.acc;
            s.block_sums.push(FlowSample {
                omega_t: acc.omega_t / m,
                omega_r: acc.omega_r / m,
                height_mean: acc.height_mean / m,
                height_p95: acc.height_p95 / m,
                kinetic: acc.kinetic / m,
            });
            s.acc = FlowSample::default();
            if let Some(d) = s.diag.as_mut() {
                d.blocks.push(d.acc.iter().map(|x| x / m).collect());
                d.acc.iter_mut().for_each(|x| *x = 0.0);
            }
            s.in_block = 0;
        }
        Ok(())
    }

    fn now(&self, _s: &PanState, e: &EngineOf<Self>) -> Value {
        let t = e.time();
        let sample = flow::sample(&self.pan, &e.states_at(t), t);
        json!({ "time": t, "omega_t": sample.omega_t, "omega_r": sample.omega_r })
    }

    fn check_contained(&self, e: &EngineOf<Self>) -> Result<()> {
        let t = e.time();
        let esc = self
            .pan
            .escapes(&e.states_at(t), t, ESCAPE_TOLERANCE * self.pan.sigma);
        if let Some(&(i, depth)) = esc.first() {
            bail!(
                "{} particle(s) outside the pan at t = {t:.6} s; particle {i} by {:.3e} σ: the \
                 run failed",
                esc.len(),
                depth / self.pan.sigma
            );
        }
        Ok(())
    }

    fn report(
        &self,
        s: PanState,
        e: &mut EngineOf<Self>,
        out: &Path,
    ) -> Result<serde_json::Map<String, Value>> {
        let (pan, cfg) = (&self.pan, &self.cfg);
        let stats = |f: fn(&FlowSample) -> f64| {
            BlockStats::from_blocks(&s.block_sums.iter().map(f).collect::<Vec<_>>())
        };
        let omega_t = stats(|s| s.omega_t);
        let omega_r = stats(|s| s.omega_r);
        // Steady before averaged: ω_t and ω_r compared between the halves of the span
        // (`judge_steadiness`).
        let drift =
            |f: fn(&FlowSample) -> f64| Drift::of(&s.block_sums.iter().map(f).collect::<Vec<_>>());
        let (drift_t, drift_r) = (drift(|s| s.omega_t), drift(|s| s.omega_r));
        let m = s.taken.max(1) as f64;
        let all = s.all;
        let (h_mean, h_p95, ke) = (all.height_mean / m, all.height_p95 / m, all.kinetic / m);
        let state = classify(omega_r, h_mean / pan.depth).name();
        let mut fields = serde_json::Map::new();
        let write_image = |name: &str, im: &crate::io::vtk::Image| {
            crate::io::vtk::write(&out.join(name), &crate::io::vtk::image_data(im))
        };
        if let Some(f) = &s.field {
            for (name, im) in f.to_vtk() {
                write_image(name, &im)?;
            }
            crate::io::write_atomic(
                &out.join("velocity_field.json"),
                serde_json::to_string(&f.to_json())?.as_bytes(),
            )?;
            fields.insert("velocity_field_snapshots".into(), f.snapshots.into());
        }
        if let (Some(m), Some(t0)) = (&s.map, s.t0) {
            let seconds = e.time() - t0;
            write_image("bottom_map.vti", &m.to_vtk(seconds))?;
            crate::io::write_atomic(
                &out.join("bottom_map.json"),
                serde_json::to_string(&m.to_json(seconds))?.as_bytes(),
            )?;
            fields.insert("theta0_deg".into(), m.theta0_deg().into());
            fields.insert("theta0_stderr_deg".into(), m.theta0_stderr_deg().into());
            fields.insert("theta0_eq11_deg".into(), m.theta0_eq11_deg().into());
            fields.insert("bottom_map_anisotropy".into(), m.anisotropy().into());
        }
        if let Some(d) = &s.diag {
            let stats: serde_json::Map<String, Value> = flow::DIAGNOSTICS
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let vals: Vec<f64> = d.blocks.iter().map(|b| b[k]).collect();
                    (name.to_string(), json!(BlockStats::from_blocks(&vals)))
                })
                .collect();
            fields.insert("diagnostics".into(), Value::Object(stats));
            // Each block's means too: a drift (a heap turning, a creep that slows) shows
            // only in the series.
            let series: serde_json::Map<String, Value> = flow::DIAGNOSTICS
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let vals: Vec<f64> = d.blocks.iter().map(|b| b[k]).collect();
                    (name.to_string(), json!(vals))
                })
                .collect();
            fields.insert("diagnostics_blocks".into(), Value::Object(series));
        }
        let mut psi_drift = None;
        if s.surface.is_some() || s.meridional.is_some() {
            // The raw series, so that the measures can be derived again without the run
            // (`panflow waves DIR`).
            crate::io::write_atomic(
                &out.join(SERIES),
                &postcard::to_stdvec(&(&s.surface, &s.meridional))?,
            )?;
            let (waves, drift) =
                write_waves(pan, cfg, s.surface.as_ref(), s.meridional.as_ref(), out)?;
            fields.extend(waves);
            psi_drift = drift;
        }
        let v = json!({
            "frequency_hz": cfg.forcing.frequency_hz,
            "alpha_deg": cfg.forcing.alpha_deg,
            "escapes": 0,
            "omega_t": omega_t,
            "omega_r": omega_r,
            "state": state,
            "tangential": tangential(omega_t),
            "samples": s.taken,
            "bed_height_mean_over_sigma": h_mean / pan.sigma,
            "bed_height_p95_over_sigma": h_p95 / pan.sigma,
            "layer_depth_over_sigma": pan.depth / pan.sigma,
            "kinetic_energy": ke,
            "drift": { "omega_t": drift_json(drift_t), "omega_r": drift_json(drift_r) },
        });
        fields.extend(v.as_object().expect("an object").clone());
        judge_steadiness(&mut fields, s.meridional.is_some().then_some(psi_drift));
        Ok(fields)
    }
}

/// A drift in `summary.json`: its change and error, and whether it was steady (null
/// with too few blocks for a verdict).
fn drift_json(d: Option<Drift>) -> Value {
    d.map_or(
        Value::Null,
        |d| json!({ "change": d.change, "stderr": d.stderr, "steady": d.steady() }),
    )
}

/// Steady before averaged: `steady` is every drift's verdict in the summary's `drift`
/// (ω_t and ω_r, and Ψ's net flux as `psi_net_flux` where the stream function was
/// sampled: `psi` is `Some`; a drift without a verdict, too few blocks, does not count).
fn judge_steadiness(summary: &mut serde_json::Map<String, Value>, psi: Option<Option<Drift>>) {
    let drift = summary
        .entry("drift")
        .or_insert_with(|| json!({}))
        .as_object_mut()
        .expect("the drift is an object");
    if let Some(d) = psi {
        drift.insert("psi_net_flux".into(), drift_json(d));
    }
    let steady = drift
        .values()
        .all(|d| d["steady"].as_bool().unwrap_or(true));
    summary.insert("steady".into(), steady.into());
}

/// The open question's series of a pan run, as it left them.
const SERIES: &str = "open_question_series.postcard";

/// surface_waves.json and stream_function.json from the series, and the summary's
/// entries for them.
fn write_waves(
    pan: &Pan,
    cfg: &Config,
    surface: Option<&SurfaceProbe>,
    meridional: Option<&Meridional>,
    out: &Path,
) -> Result<(serde_json::Map<String, Value>, Option<Drift>)> {
    let (mut fields, mut psi_drift) = (serde_json::Map::new(), None);
    if let Some(p) = surface {
        let blocks = cfg.run.blocks as usize;
        let report = waves::surface(p, pan.frequency, cfg.run.sample_every, blocks);
        crate::io::write_atomic(
            &out.join("surface_waves.json"),
            serde_json::to_string(&report)?.as_bytes(),
        )?;
        fields.insert("surface_waves".into(), waves::digest(&report));
    }
    if let Some(m) = meridional {
        let report = waves::stream(m, pan.radius, pan.depth);
        crate::io::write_atomic(
            &out.join("stream_function.json"),
            serde_json::to_string(&report)?.as_bytes(),
        )?;
        fields.insert(
            "roll_cells".into(),
            json!({"file": "stream_function.json", "cells": report.cells,
                "top_flux_sigmas": report.top_flux_sigmas, "continuity": report.continuity,
                "net_flux": report.net_flux, "net_flux_stderr": report.net_flux_stderr}),
        );
        psi_drift = report.net_flux_drift;
    }
    Ok((fields, psi_drift))
}

/// Derive the open question's measures of the finished pan run in `dir` again from its
/// series (after a change to `analysis::waves`), and update its summary.json's entries.
pub fn rederive_waves(dir: &Path) -> Result<()> {
    use anyhow::Context;
    let cfg = Config::from_toml(
        &std::fs::read_to_string(dir.join("config.toml")).context("config.toml of the run")?,
        &[],
    )?;
    let bytes = std::fs::read(dir.join(SERIES)).with_context(|| {
        format!(
            "no {SERIES} in {}: run with run.surface_waves or run.stream_function",
            dir.display()
        )
    })?;
    let (surface, meridional): (Option<SurfaceProbe>, Option<Meridional>) =
        postcard::from_bytes(&bytes).context("decoding the series")?;
    let (fields, psi_drift) = write_waves(
        &Pan::from_config(&cfg),
        &cfg,
        surface.as_ref(),
        meridional.as_ref(),
        dir,
    )?;
    let path = dir.join("summary.json");
    let mut summary: serde_json::Map<String, Value> =
        serde_json::from_str(&std::fs::read_to_string(&path).context("summary.json of the run")?)?;
    summary.extend(fields);
    judge_steadiness(&mut summary, meridional.is_some().then_some(psi_drift));
    crate::io::write_atomic(
        &path,
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )
}
