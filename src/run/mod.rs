//! One state point from a config: build the scene, run, observe, write the outputs.

pub mod checkpoint;
mod floor;
mod pan;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use crate::analysis::eos;
use crate::collide::Tangential;
use crate::collide::restitution::Constant;
use crate::config::{CollisionModel, Config, SceneKind};
use crate::engine::{
    Elastic, Engine, EngineParams, NoWalls, PairLaw, QueueParams, Rough, Smooth, State, Straight,
};
use crate::io::{hash::state_hash, resources, xyz};
use crate::observe::BlockStats;
use crate::observe::thermo::{Mark, collision_rate, compressibility, temperatures};
use crate::scene::periodic_box::{self, SIGMA};

/// What a finished run reports (also written as `summary.json`).
pub struct RunOutput {
    pub summary: Value,
    pub out_dir: PathBuf,
}

/// `run_until` for the run protocols: a runaway fails the run with its diagnosis.
pub(crate) fn advance<F: crate::engine::FreeFlight, P: PairLaw, W: crate::engine::Walls>(
    e: &mut Engine<F, P, W>,
    t: f64,
    budget: u64,
) -> Result<crate::engine::Stop> {
    match e.run_until(t, budget) {
        crate::engine::Stop::Runaway => bail!("{}", e.runaway_report()),
        stop => Ok(stop),
    }
}

/// Between stretches of a run: the loop's cheap invariants and, with `run.invariants =
/// "full"`, the engine's full check. A violation writes the state beside the outputs
/// (`violation_state.xyz`, for a bug report) and stops the run, naming what broke.
pub(crate) fn check_invariants<
    F: crate::engine::FreeFlight,
    P: PairLaw,
    W: crate::engine::Walls,
>(
    e: &Engine<F, P, W>,
    cfg: &Config,
    overlap_tol: f64,
    radius: f64,
    out: &Path,
) -> Result<()> {
    let mut problem = e.fault(overlap_tol);
    if problem.is_none() && cfg.run.invariants == crate::config::Invariants::Full {
        problem = e.check_invariants(overlap_tol).err();
    }
    let Some(msg) = problem else {
        return Ok(());
    };
    let path = out.join("violation_state.xyz");
    let frame = xyz::Frame {
        states: e.states_at(e.time()),
        radius,
        time: e.time(),
        lattice: None,
        pbc: [false; 3],
    };
    let written = match xyz::write(&path, &frame) {
        Ok(()) => format!("the state is in {} for a bug report", path.display()),
        Err(err) => format!("writing the state failed too: {err:#}"),
    };
    bail!(
        "invariant violated after {} events at t = {:.9} s: {msg}; {written}",
        e.counters().events,
        e.time()
    )
}

pub fn engine_params(cfg: &Config) -> EngineParams {
    EngineParams {
        kind: cfg.engine.kind,
        queue: QueueParams {
            n_buckets: cfg.engine.n_buckets,
            bucket_width: cfg.engine.bucket_width,
            events_per_bucket: cfg.engine.events_per_bucket,
        },
        shell: cfg.engine.shell,
        contact_duration: cfg.collisions.tc_time,
    }
}

/// Run the configured scene and write `summary.json` and the final state into `out`.
pub fn run(cfg: &Config, out: &Path) -> Result<RunOutput> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("config.toml"), cfg.to_toml())?;
    // A fresh run must not leave an older run's checkpoint to be resumed by mistake.
    checkpoint::remove(out)?;
    let summary = match cfg.scene {
        SceneKind::Box => run_box(cfg, out)?,
        SceneKind::Pan => pan::run_pan(cfg, out)?,
        SceneKind::Plate => floor::run_plate(cfg, out)?,
        SceneKind::Ball => floor::run_ball(cfg, out)?,
    };
    finish(summary, out)
}

/// Continue the run in `dir` from its checkpoint (`run.checkpoint_every`), with the
/// config the checkpoint was written under.
pub fn resume(dir: &Path) -> Result<RunOutput> {
    if !can_resume(dir) {
        if dir.join("summary.json").exists() {
            bail!(
                "the run in {} has finished (summary.json): nothing to resume",
                dir.display()
            );
        }
        bail!(
            "{} holds no checkpoint: the run was not started with `run.checkpoint_every` > 0, \
             or was killed before its first checkpoint (start it again)",
            dir.display()
        );
    }
    let summary = pan::resume_pan(dir)?;
    finish(summary, dir)
}

/// Whether `dir` holds a checkpoint to resume from.
pub fn can_resume(dir: &Path) -> bool {
    checkpoint::path(dir).exists()
}

fn finish(summary: Value, out: &Path) -> Result<RunOutput> {
    crate::io::write_atomic(
        &out.join("summary.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    // The run is whole: its checkpoint is spent.
    checkpoint::remove(out)?;
    Ok(RunOutput {
        summary,
        out_dir: out.to_path_buf(),
    })
}

fn run_box(cfg: &Config, out: &Path) -> Result<Value> {
    let (states, length) = periodic_box::initial_state(cfg)?;
    let c = &cfg.collisions;
    // One monomorphised loop per law: the smooth elastic box carries no spin and no
    // restitution law.
    match c.model {
        CollisionModel::Smooth if c.restitution == 1.0 => box_with(
            cfg,
            out,
            Smooth {
                sigma: SIGMA,
                restitution: Elastic,
            },
            states,
            length,
        ),
        CollisionModel::Smooth => box_with(
            cfg,
            out,
            Smooth {
                sigma: SIGMA,
                restitution: Constant(c.restitution),
            },
            states,
            length,
        ),
        CollisionModel::Rough => box_with(
            cfg,
            out,
            Rough {
                sigma: SIGMA,
                restitution: Constant(c.restitution),
                tangential: Tangential::Constant(c.beta0),
            },
            states,
            length,
        ),
        CollisionModel::Walton => box_with(
            cfg,
            out,
            Rough {
                sigma: SIGMA,
                restitution: Constant(c.restitution),
                tangential: Tangential::Coulomb {
                    mu: c.mu,
                    beta0: c.beta0,
                },
            },
            states,
            length,
        ),
    }
}

/// Overlap depth (in σ) beyond which a run is failed, not reported.
pub const OVERLAP_TOLERANCE: f64 = 1e-10;

fn box_with<P: PairLaw>(
    cfg: &Config,
    out: &Path,
    law: P,
    states: Vec<State>,
    length: f64,
) -> Result<Value> {
    let n = states.len();
    let mut e = periodic_box::engine(law, states, length, engine_params(cfg))?;
    let initial_overlap = e.overlap_scan();
    if initial_overlap > OVERLAP_TOLERANCE {
        bail!(
            "the initial state overlaps by {initial_overlap:.3e} σ (tolerance {OVERLAP_TOLERANCE:e})"
        );
    }
    let energy0 = total_energy(&e);
    let max_events = if cfg.run.max_events == 0 {
        u64::MAX
    } else {
        cfg.run.max_events
    };
    let wall0 = Instant::now();
    let cpu0 = resources::thread_cpu_seconds();

    advance(&mut e, cfg.run.equilibrate, max_events)?;

    // Averaging: blocks for Z and the collision rate, a clock for temperatures.
    let t0 = e.time();
    let t1 = t0 + cfg.run.duration;
    let nb = cfg.run.blocks as usize;
    let mut z_blocks = Vec::with_capacity(nb);
    let mut rate_blocks = Vec::with_capacity(nb);
    let (mut kt_sum, mut ktr_sum, mut samples) = (0.0, 0.0, 0usize);
    let mut next_sample = t0;
    let mut mark = Mark::take(&e);
    let mut block_kt = (0.0, 0usize);
    for b in 1..=nb {
        let t_block = t0 + cfg.run.duration * b as f64 / nb as f64;
        loop {
            let t_stop = next_sample.min(t_block);
            let budget = max_events.saturating_sub(e.counters().events);
            if budget == 0 || advance(&mut e, t_stop, budget)? == crate::engine::Stop::Events {
                break;
            }
            if e.time() >= next_sample {
                let (kt, ktr) = temperatures(&e);
                kt_sum += kt;
                ktr_sum += ktr;
                samples += 1;
                block_kt.0 += kt;
                block_kt.1 += 1;
                next_sample += cfg.run.sample_every;
            }
            if e.time() >= t_block {
                break;
            }
        }
        let now = Mark::take(&e);
        if now.time <= mark.time {
            break; // event budget exhausted
        }
        let kt = if block_kt.1 > 0 {
            block_kt.0 / block_kt.1 as f64
        } else {
            temperatures(&e).0
        };
        z_blocks.push(compressibility(mark, now, n, kt));
        rate_blocks.push(collision_rate(mark, now, n));
        mark = now;
        block_kt = (0.0, 0);
        if e.time() < t_block {
            break;
        }
    }
    let _ = t1;
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = resources::thread_cpu_seconds() - cpu0;

    let engine_bytes = e.bytes();
    let (hash, final_path, overlap_max) = write_final_state(
        &mut e,
        out,
        0.5 * SIGMA,
        Some(glam::DVec3::splat(length)),
        [true; 3],
    )?;
    let (kt_end, ktr_end) = temperatures(&e);
    let eta = n as f64 * std::f64::consts::PI / (6.0 * length.powi(3));
    let z = BlockStats::from_blocks(&z_blocks);
    let rate = BlockStats::from_blocks(&rate_blocks);
    let mut summary = common_summary("box", &e, wall, cpu, &hash, &final_path, overlap_max);
    summary.extend(
        json!({
            "packing_fraction": eta,
            "box_length": length,
            "pressure_z": z,
            "collision_rate": rate,
            "temperature": if samples > 0 { kt_sum / samples as f64 } else { kt_end },
            "temperature_rot": if samples > 0 { ktr_sum / samples as f64 } else { ktr_end },
            "temperature_end": kt_end,
            "energy_drift": (total_energy(&e) - energy0) / energy0,
            "reference": {
                "z_hansen_goos": eos::z_hansen_goos(eta),
                "collision_rate_enskog": eos::enskog_rate(eta, SIGMA, kt_end),
            },
            "calendar": {
                "buckets": e.calendar().n_buckets(),
                "bucket_width": e.calendar().width(),
                "stats": format!("{:?}", e.calendar_stats()),
            },
            "engine_bytes_per_particle": engine_bytes as f64 / n as f64,
        })
        .as_object()
        .expect("an object")
        .clone(),
    );
    fail_on_overlap(Value::Object(summary), out, overlap_max, OVERLAP_TOLERANCE)
}

/// A run whose deepest overlap exceeds `tolerance` (in contact diameters) has failed:
/// its summary is written for the record and the run ends with an error.
pub fn fail_on_overlap(
    summary: Value,
    out: &Path,
    overlap_max: f64,
    tolerance: f64,
) -> Result<Value> {
    if overlap_max > tolerance {
        let mut summary = summary;
        summary["failed"] = Value::from("overlap");
        crate::io::write_atomic(
            &out.join("summary.json"),
            (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
        )?;
        bail!(
            "overlap of {overlap_max:.3e} σ exceeds the tolerance {tolerance:e}: the run failed (summary written)"
        );
    }
    Ok(summary)
}

/// Bring every particle to the end time, write `final_state.xyz` (full precision) and
/// return the state hash, the file and the deepest overlap seen (in contact diameters).
pub fn write_final_state<F: crate::engine::FreeFlight, P: PairLaw, W: crate::engine::Walls>(
    e: &mut Engine<F, P, W>,
    out: &Path,
    radius: f64,
    lattice: Option<glam::DVec3>,
    pbc: [bool; 3],
) -> Result<(String, PathBuf, f64)> {
    e.sync_all();
    let states = e.states_at(e.time());
    let overlap_max = e.counters().overlap_max.max(e.overlap_scan());
    let hash = state_hash(&states);
    let path = out.join("final_state.xyz");
    xyz::write(
        &path,
        &xyz::Frame {
            states,
            radius,
            time: e.time(),
            lattice,
            pbc,
        },
    )?;
    Ok((hash, path, overlap_max))
}

/// The fields every scene's summary carries: what ran, how many events of which kind,
/// how fast, how deep the worst overlap, and the final state.
#[allow(clippy::too_many_arguments)]
pub fn common_summary<F: crate::engine::FreeFlight, P: PairLaw, W: crate::engine::Walls>(
    scene: &str,
    e: &Engine<F, P, W>,
    wall: f64,
    cpu: f64,
    hash: &str,
    final_path: &Path,
    overlap_max: f64,
) -> serde_json::Map<String, Value> {
    let c = e.counters();
    let v = json!({
        "scene": scene,
        "engine": e.kind(),
        "n": e.len(),
        "sim_time": e.time(),
        "events": c.events,
        "collisions": c.collisions(),
        "pair_collisions": c.pair,
        "wall_collisions": c.wall,
        "wall_rechecks": c.wall_rechecks,
        "shell_rebuilds": c.shell,
        "stale_pops": c.stale,
        "stale_fallbacks": c.stale_fallbacks,
        "wall_root_iterations_mean": e.walls.mean_iterations(),
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "collisions_per_cpu_second": c.collisions() as f64 / cpu,
        "events_per_cpu_second": c.events as f64 / cpu,
        "overlap_max": overlap_max,
        "overlapped_collisions": c.overlapped_collisions,
        "roundoff_separations": c.roundoff_separations,
        "final_state_hash": hash,
        "final_state": final_path.file_name().map(|s| s.to_string_lossy().to_string()),
        "peak_rss_bytes": resources::peak_rss_bytes(),
        // The engine's own tables (particles, lists, grid, calendar): per run, where the
        // process-wide peak above also counts whatever ran before in the same process.
        "engine_bytes": e.bytes(),
    });
    v.as_object().expect("an object").clone()
}

/// Kinetic energy, translational plus rotational, per unit mass.
fn total_energy<P: PairLaw>(e: &Engine<Straight, P, NoWalls>) -> f64 {
    let (tr, rot) = e.kinetic_energy();
    tr + rot
}

/// A few lines for a person: what ran, what came out, how fast.
pub fn human_summary(s: &Value) -> String {
    let f = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    let mut out = format!(
        "{} ({} engine), N = {}, t = {:.3}: {} events, {} collisions, {:.3} M collisions/CPU-s, overlap_max {:.1e}",
        s["scene"].as_str().unwrap_or("?"),
        s["engine"].as_str().unwrap_or("?"),
        s["n"],
        f("sim_time"),
        s["events"],
        s["collisions"],
        f("collisions_per_cpu_second") / 1e6,
        f("overlap_max"),
    );
    if s["scene"] == "pan" {
        let m = |k: &str, q: &str| s[k][q].as_f64().unwrap_or(f64::NAN);
        out += &format!(
            "\n  f = {} Hz, α = {}°: state {}; ω_t = {:.4} ± {:.4} rad/s, ω_r = {:.4} ± {:.4} rad/s; bed height {:.2} σ; {} wall collisions, {} escapes; {:.2} M events/CPU-s",
            s["frequency_hz"],
            s["alpha_deg"],
            s["state"].as_str().unwrap_or("?"),
            m("omega_t", "mean"),
            m("omega_t", "stderr"),
            m("omega_r", "mean"),
            m("omega_r", "stderr"),
            f("bed_height_mean_over_sigma"),
            s["wall_collisions"],
            s["escapes"],
            f("events_per_cpu_second") / 1e6,
        );
    }
    if s["scene"] == "box" {
        out += &format!(
            "\n  Z = {:.5} ± {:.5} (Hansen-Goos {:.5}); collision rate {:.4} ± {:.4} (Enskog {:.4}); kT = {:.6}, kT_rot = {:.6}",
            s["pressure_z"]["mean"].as_f64().unwrap_or(f64::NAN),
            s["pressure_z"]["stderr"].as_f64().unwrap_or(f64::NAN),
            s["reference"]["z_hansen_goos"].as_f64().unwrap_or(f64::NAN),
            s["collision_rate"]["mean"].as_f64().unwrap_or(f64::NAN),
            s["collision_rate"]["stderr"].as_f64().unwrap_or(f64::NAN),
            s["reference"]["collision_rate_enskog"]
                .as_f64()
                .unwrap_or(f64::NAN),
            f("temperature"),
            f("temperature_rot"),
        );
    }
    out
}
