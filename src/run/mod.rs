//! One state point from a config: build the scene, run it through the shared driver
//! (`driver.rs`: ticks, frames, checks, checkpoints, progress), write the outputs.

pub mod checkpoint;
mod driver;
pub use driver::path_choice;
pub use pan::rederive_waves;
mod floor;
mod pan;
pub mod params;
mod periodic_box;
#[cfg(test)]
mod trace_model;

pub use params::engine_params;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use crate::config::{Config, SceneKind};
use crate::engine::{Engine, EventQueue, FreeFlight, Observer, PairLaw, Walls};
use crate::io::progress::Progress;
use crate::io::xyz::FrameCell;
use crate::io::{hash::state_hash, xyz};
use crate::resources;

/// What a finished run reports (also written as `summary.json`).
pub struct RunOutput {
    pub summary: Value,
    pub out_dir: PathBuf,
}

/// `run_until` for the run protocols: a runaway fails the run with its diagnosis.
pub(crate) fn advance<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue>(
    e: &mut Engine<F, P, W, O, Q>,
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
pub(crate) fn check_invariants<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue>(
    e: &Engine<F, P, W, O, Q>,
    cfg: &Config,
    overlap_tol: f64,
    radius: f64,
    out: &Path,
) -> Result<()> {
    let mut problem = e.fault(overlap_tol).map(|f| f.to_string());
    if problem.is_none() && cfg.run.invariants == crate::config::Invariants::Full {
        problem = e.check_invariants(overlap_tol).err().map(|f| f.to_string());
    }
    let Some(msg) = problem else {
        return Ok(());
    };
    let path = out.join("violation_state.xyz");
    let frame = FrameCell::open(radius).frame(e.states_at(e.time()), e.time());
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

/// Run the configured scene and write `summary.json` and the final state into `out`.
pub fn run(cfg: &Config, out: &Path) -> Result<RunOutput> {
    run_with(cfg, out, &Progress::hidden())
}

/// [`run`] with a progress line (hidden unless stderr is a terminal).
pub fn run_with(cfg: &Config, out: &Path, progress: &Progress) -> Result<RunOutput> {
    let heap = resources::HeapAccount::open();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("config.toml"), cfg.to_toml())?;
    // A fresh run must not leave an older run's checkpoint to be resumed by mistake.
    checkpoint::remove(out)?;
    let summary = match cfg.scene {
        SceneKind::Box => periodic_box::run_box(cfg, out, progress)?,
        SceneKind::Pan => pan::run_pan(cfg, out, progress)?,
        SceneKind::Plate => floor::run_plate(cfg, out, progress)?,
        SceneKind::Ball => floor::run_ball(cfg, out, progress)?,
    };
    progress.finish();
    finish(summary, &heap, out)
}

/// Continue the run in `dir` from its checkpoint (`run.checkpoint_every`), with the
/// config the checkpoint was written under, whatever its scene; `threads` replaces
/// `engine.threads` (the results do not depend on it).
pub fn resume(dir: &Path, progress: &Progress, threads: Option<usize>) -> Result<RunOutput> {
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
    let heap = resources::HeapAccount::open();
    let mut cfg = driver::checkpoint_config(dir)?;
    if let Some(t) = threads {
        cfg.engine.threads = t;
    }
    let summary = match cfg.scene {
        SceneKind::Box => periodic_box::resume_box(&cfg, dir, progress)?,
        SceneKind::Pan => pan::resume_pan(&cfg, dir, progress)?,
        SceneKind::Plate => floor::resume_plate(&cfg, dir, progress)?,
        SceneKind::Ball => floor::resume_ball(&cfg, dir, progress)?,
    };
    progress.finish();
    finish(summary, &heap, dir)
}

/// Whether `dir` holds a checkpoint to resume from.
pub fn can_resume(dir: &Path) -> bool {
    checkpoint::path(dir).exists()
}

/// Write `summary.json` with the run's memory: its own (the heap account's peak, its
/// engine's tables) and the process's peak, which in a sweep also counts the points
/// that ran beside it and before it.
fn finish(mut summary: Value, heap: &resources::HeapAccount, out: &Path) -> Result<RunOutput> {
    summary["heap_peak_bytes"] = json!(heap.peak_bytes());
    summary["process_peak_rss_bytes"] = json!(resources::peak_rss_bytes());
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
pub fn write_final_state<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue>(
    e: &mut Engine<F, P, W, O, Q>,
    out: &Path,
    cell: FrameCell,
) -> Result<(String, PathBuf, f64)> {
    e.sync_all();
    let states = e.states_at(e.time());
    let overlap_max = e.counters().overlap_max.max(e.overlap_scan());
    let hash = state_hash(&states);
    let path = out.join("final_state.xyz");
    xyz::write(&path, &cell.frame(states, e.time()))?;
    Ok((hash, path, overlap_max))
}

/// The fields every scene's summary carries: what ran, how many events of which kind,
/// how fast, how deep the worst overlap, and the final state.
#[allow(clippy::too_many_arguments)]
pub fn common_summary<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue>(
    scene: &str,
    e: &Engine<F, P, W, O, Q>,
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
        "wall_collisions_by_kind": e.walls.names().iter().zip(e.tallies().walls.hits)
            .map(|(k, v)| (k.to_string(), Value::from(v)))
            .collect::<serde_json::Map<_, _>>(),
        "wall_root_iterations_mean": e.tallies().walls.mean_iterations(),
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "collisions_per_cpu_second": c.collisions() as f64 / cpu,
        "events_per_cpu_second": c.events as f64 / cpu,
        "collisions_per_wall_second": c.collisions() as f64 / wall,
        "events_per_wall_second": c.events as f64 / wall,
        "overlap_max": overlap_max,
        "overlapped_collisions": c.overlapped_collisions,
        "roundoff_separations": c.roundoff_separations,
        "engine_path": if e.sector_stats().is_some() {
            "sectors"
        } else {
            "serial"
        },
        "threads": e.threads(),
        "sectors": e.sectors(),
        "sector_engine": e.sector_stats().map(|(z, how)| sector_summary(&z, how)),
        "final_state_hash": hash,
        "final_state": final_path.file_name().map(|s| s.to_string_lossy().to_string()),
        // The engine's own tables (particles, lists, grid, calendar); `finish` adds the
        // run's heap peak and the process's peak RSS.
        "engine_bytes": e.bytes(),
    });
    v.as_object().expect("an object").clone()
}

/// The sector engine's part of `summary.json`: its counts (since the last checkpoint),
/// the cut, and the border fraction and events per superstep that follow.
fn sector_summary(z: &crate::engine::ZoneStats, how: &str) -> Value {
    let mut v = serde_json::to_value(z).expect("plain counts");
    v["layout"] = how.into();
    v["border_fraction"] = (z.border_events as f64 / z.events.max(1) as f64).into();
    v["events_per_superstep"] = (z.events as f64 / z.supersteps.max(1) as f64).into();
    v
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
    if s["engine_path"] == "sectors" {
        let z = &s["sector_engine"];
        out += &format!(
            "\n  sector engine: {} sectors ({}), {} border pieces, on {} thread(s), {:.2} M events/wall-s; \
             border events {:.1}%, {:.1} events per superstep, {} late border and {} late \
             interior entries, {} violations; {} of {} waits parked",
            z["sectors"],
            z["layout"].as_str().unwrap_or("?"),
            z["border_pieces"],
            z["threads"],
            f("events_per_wall_second") / 1e6,
            100.0 * z["border_fraction"].as_f64().unwrap_or(f64::NAN),
            z["events_per_superstep"].as_f64().unwrap_or(f64::NAN),
            z["late_border_events"],
            z["late_interior_events"],
            z["violations"],
            z["parked_waits"],
            z["waits"],
        );
    } else if let Some(why) = s["engine_path_choice"].as_str() {
        out += &format!("\n  engine path: {why}");
    }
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
        // Whether the averaging span was steady: ω (and Ψ's net flux where sampled)
        // compared between its halves.
        let moved: Vec<String> = s["drift"]
            .as_object()
            .into_iter()
            .flatten()
            .filter(|(_, d)| d["steady"] == false)
            .map(|(q, d)| {
                let z = d["change"].as_f64().unwrap_or(f64::NAN)
                    / d["stderr"].as_f64().unwrap_or(f64::NAN);
                let name = match q.as_str() {
                    "psi_net_flux" => "Ψ's net flux".to_string(),
                    q => q.replace("omega_", "ω_"),
                };
                format!("{name} moved {z:+.1} errors between the halves")
            })
            .collect();
        if s["steady"] == false {
            out += &format!("\n  not steady: {}", moved.join(", "));
        }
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
