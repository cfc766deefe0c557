//! The loop every scene's run shares.
//!
//! A scene's [`Protocol`] says when it looks at the system (its *ticks*, each in a named
//! phase) and what it does there. The driver runs the engine from tick to tick and, on the
//! way, writes trajectory frames on their own clock, checks the invariants and the
//! container, writes checkpoints and draws the progress line. So every scene has the same
//! outputs, checks and restart, and a new scene writes only what it observes.
//!
//! Everything a protocol has seen is in its state (`Protocol::State`), which the
//! checkpoint keeps beside the driver's own clocks and the engine's snapshot. At every
//! checkpoint the engine is rebuilt from the snapshot just written, so a run resumed from
//! a checkpoint is the same computation as the run that was never interrupted, bit for
//! bit. Stopping the engine at a tick, a frame or a checkpoint time changes no event (the
//! engine advances no particle at a stop), so the ticks a protocol chooses and the output
//! clocks leave the physics alone; only checkpoints (their rebuilds) enter it.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::{checkpoint, common_summary, write_final_state};
use crate::config::{Config, Invariants};
use crate::engine::{Engine, FreeFlight, Observer, PairLaw, Snapshot, State, Stop, Walls};
use crate::io::progress::{Answer, Ask, Paused, Progress, Wake};
use crate::io::trajectory::{Mark, Trajectory};
use crate::io::xyz::FrameCell;
use crate::resources;

/// The engine a protocol drives.
pub(crate) type EngineOf<R> = Engine<
    <R as Protocol>::Flight,
    <R as Protocol>::Law,
    <R as Protocol>::Walls,
    <R as Protocol>::Observer,
>;

/// A time at which the protocol looks at the system, and the phase it belongs to (shown
/// on the progress line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Tick {
    pub time: f64,
    pub phase: &'static str,
}

/// A scene's run: its engine, its ticks, what it observes and what it reports.
pub(crate) trait Protocol {
    type Flight: FreeFlight;
    type Law: PairLaw;
    type Walls: Walls;
    /// What the engine reports to as it runs (a wall log, the virial).
    type Observer: Observer;
    /// What the run has seen so far (serialised into checkpoints).
    type State: Clone + Serialize + DeserializeOwned;
    /// The scene's name (`summary.json`'s `scene`).
    const SCENE: &'static str;
    /// Deepest overlap, in contact diameters, beyond which the run fails.
    const OVERLAP_TOLERANCE: f64;

    /// An engine from `states` at time `t`: the start, and every checkpoint's rebuild.
    fn engine(&self, states: Vec<State>, t: f64) -> Result<EngineOf<Self>>;
    /// Sphere radius and periodic cell of the trajectory frames and the final state.
    fn cell(&self) -> FrameCell;
    /// The simulated time the run ends at, for the progress line, and its unit.
    fn end(&self, s: &Self::State) -> (f64, &'static str);
    /// The next tick, or `None` when the protocol is done. A function of the state
    /// alone, so that a resumed run asks for the same ticks.
    fn next_tick(&self, s: &Self::State) -> Option<Tick>;
    /// The engine stands at the tick `t` (the last one `next_tick` gave).
    fn observe(&self, s: &mut Self::State, e: &mut EngineOf<Self>, t: f64) -> Result<()>;
    /// Every particle inside the container, or the first one outside named (the scene's
    /// physics objects check their own containment).
    fn check_contained(&self, e: &EngineOf<Self>) -> Result<()>;
    /// Instantaneous observables at the engine's clock, for a caller stepping the run
    /// (the pan's ω_t and ω_r); none by default.
    fn now(&self, _s: &Self::State, _e: &EngineOf<Self>) -> Value {
        Value::Null
    }
    /// Make everything the protocol has written so far durable: a checkpoint follows.
    fn before_checkpoint(&self, _s: &mut Self::State) -> Result<()> {
        Ok(())
    }
    /// The scene's own fields of `summary.json`, at the end of the run.
    fn report(
        &self,
        s: Self::State,
        e: &mut EngineOf<Self>,
        out: &Path,
    ) -> Result<serde_json::Map<String, Value>>;
}

/// Ticks between container and invariant checks (every tick under `run.invariants =
/// "full"`); the loop's own cheap invariants are read at every tick.
const CHECK_EVERY: u64 = 100;

/// The driver's own state: its clocks, where the trajectory stands, and the time spent
/// by the processes before this one (a resumed run reports the whole run's time).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Clocks {
    /// Simulated time the run started at (frames count from it).
    pub start: f64,
    next_frame: f64,
    next_checkpoint: f64,
    trajectory: Mark,
    ticks: u64,
    /// Whether `run.max_events` cut the run short.
    pub budget_out: bool,
    wall_before: f64,
    cpu_before: f64,
}

impl Clocks {
    /// A run starting at `start` under `cfg`'s frame and checkpoint clocks.
    pub fn new(start: f64, cfg: &Config) -> Clocks {
        let first = |every: f64, at: f64| if every > 0.0 { at } else { f64::INFINITY };
        Clocks {
            start,
            next_frame: first(cfg.output.trajectory_every, start),
            next_checkpoint: first(cfg.run.checkpoint_every, start + cfg.run.checkpoint_every),
            trajectory: Mark::default(),
            ticks: 0,
            budget_out: false,
            wall_before: 0.0,
            cpu_before: 0.0,
        }
    }
}

/// What a checkpoint file holds: the config the run runs under (first, so that a resume
/// can read it before it knows the scene), the driver's clocks, the protocol's state and
/// the engine's snapshot.
#[derive(Serialize, Deserialize)]
#[serde(bound = "S: Serialize + DeserializeOwned, O: Observer")]
struct Checkpoint<S, O: Observer> {
    config: Config,
    clocks: Clocks,
    state: S,
    engine: Snapshot<O>,
}

/// The config of the checkpoint in `dir` (to choose the scene that resumes it).
pub(crate) fn checkpoint_config(dir: &Path) -> Result<Config> {
    let cfg: Config = checkpoint::read_prefix(dir)?;
    crate::config::validate(&cfg).context("the checkpoint's config")?;
    Ok(cfg)
}

/// Resume the run in `dir` under the protocol `r` (built from the checkpoint's config).
pub(crate) fn resume<R: Protocol>(
    cfg: &Config,
    r: &R,
    dir: &Path,
    progress: &Progress,
) -> Result<Value> {
    let ck: Checkpoint<R::State, R::Observer> = checkpoint::read(dir)?;
    let e = rebuilt(r, &ck.engine)?;
    drive(cfg, r, e, ck.state, ck.clocks, dir, progress)
}

/// An engine built afresh from a snapshot, with its tallies: the same engine whether the
/// snapshot was just taken or read back from a file.
fn rebuilt<R: Protocol>(r: &R, snap: &Snapshot<R::Observer>) -> Result<EngineOf<R>> {
    let mut e = r.engine(snap.states.clone(), snap.time)?;
    e.restore(snap)?;
    Ok(e)
}

/// Run the protocol `r` from the engine `e`, its state `s` and the clocks `c` to the end;
/// write `final_state.xyz` and return the summary (not yet written).
pub(crate) fn drive<R: Protocol>(
    cfg: &Config,
    r: &R,
    mut e: EngineOf<R>,
    mut s: R::State,
    mut c: Clocks,
    out: &Path,
    progress: &Progress,
) -> Result<Value> {
    let max_events = if cfg.run.max_events == 0 {
        u64::MAX
    } else {
        cfg.run.max_events
    };
    let wall0 = Instant::now();
    // CPU time: this thread's and the engine pool's (whose threads are the run's own, so a
    // sweep's points running side by side in one process do not count each other).
    // A checkpoint rebuilds the engine and its pool: `pools` keeps what finished pools used.
    let cpu0 = resources::thread_cpu_seconds() - e.pool_cpu_seconds();
    let mut pools = 0.0;
    let spent = |c: &Clocks, e: &EngineOf<R>, pools: f64| {
        (
            c.wall_before + wall0.elapsed().as_secs_f64(),
            c.cpu_before + resources::thread_cpu_seconds() + e.pool_cpu_seconds() + pools - cpu0,
        )
    };
    let full = cfg.run.invariants == Invariants::Full;
    let check = |e: &EngineOf<R>, contained: bool| -> Result<()> {
        if contained {
            r.check_contained(e)?;
        }
        super::check_invariants(e, cfg, R::OVERLAP_TOLERANCE, r.cell().radius, out)
    };
    let frame_every = cfg.output.trajectory_every;
    let mut traj = (frame_every > 0.0)
        .then(|| {
            Trajectory::open(
                out,
                super::params::trajectory_format(cfg.output.trajectory_format),
                r.cell(),
                c.trajectory.clone(),
            )
        })
        .transpose()?;
    let (end, unit) = r.end(&s);
    progress.span(c.start, end, unit);

    'run: while !c.budget_out {
        let Some(tick) = r.next_tick(&s) else {
            break;
        };
        anyhow::ensure!(
            tick.time >= e.time(),
            "the {} protocol asked for a tick at t = {} before the clock {}",
            R::SCENE,
            tick.time,
            e.time()
        );
        progress.phase(tick.phase);
        // Stretches to the tick, ending at frames and checkpoints on the way.
        loop {
            let held = progress
                .hold()
                .map_or(f64::INFINITY, |h| h.until().max(e.time()));
            let stop = tick.time.min(c.next_frame).min(c.next_checkpoint).min(held);
            let left = max_events.saturating_sub(e.counters().events);
            if left == 0 || super::advance(&mut e, stop, left)? == Stop::Events {
                c.budget_out = true;
                break 'run;
            }
            if !progress.is_hidden()
                && let Some((z, _)) = e.sector_stats()
            {
                progress.detail(format!(
                    "; sectors on {} thread(s): {:.1}% border, {:.1} events per superstep, {} late, \
                     {} violations, {} repairs, {} of {} waits parked",
                    z.threads,
                    100.0 * z.border_events as f64 / z.events.max(1) as f64,
                    z.events as f64 / z.supersteps.max(1) as f64,
                    z.late_border_events + z.late_interior_events,
                    z.violations,
                    z.repairs,
                    z.parked_waits,
                    z.waits
                ) + &if z.lag > 0.0 {
                    format!(", test lag {} events", z.lag)
                } else {
                    String::new()
                });
            }
            progress.at(e.time(), e.counters().events);
            if progress.cancelled() {
                // Nothing is written: the last checkpoint (if any) is where a resumed
                // run continues, the same computation as one never stopped.
                anyhow::bail!(
                    "interrupted at t = {:.6} after {} events{}",
                    e.time(),
                    e.counters().events,
                    if crate::run::can_resume(out) {
                        "; the run resumes from its last checkpoint (`panflow run --resume DIR`)"
                    } else {
                        ""
                    }
                );
            }
            if let Some(h) = progress.hold()
                && e.time() >= h.until()
            {
                // Held here by a caller stepping the run: answer until it moves on.
                loop {
                    let p = Paused {
                        time: e.time(),
                        events: e.counters().events,
                        collisions: e.counters().collisions(),
                    };
                    let answer = match h.pause(p) {
                        Wake::Go => break,
                        Wake::Ask(Ask::States) => Answer::States(e.states_at(e.time())),
                        Wake::Ask(Ask::Now) => Answer::Now(r.now(&s, &e)),
                        Wake::Ask(Ask::Checkpoint) => {
                            let spent = spent(&c, &e, pools);
                            pools += e.pool_cpu_seconds();
                            let written = checkpoint_now(
                                cfg, r, &mut e, &mut s, &mut c, &mut traj, spent, out, false,
                            );
                            Answer::Done(written.map_err(|e| format!("{e:#}")))
                        }
                    };
                    h.answer(answer);
                }
                if progress.cancelled() {
                    anyhow::bail!("interrupted at t = {:.6}", e.time());
                }
            }
            if let Some(tr) = traj.as_mut()
                && e.time() >= c.next_frame
            {
                tr.write(&e.states_at(e.time()), e.time())?;
                c.next_frame = next_multiple(c.start, frame_every, e.time());
            }
            if stop == tick.time {
                break;
            }
            if e.time() >= c.next_checkpoint {
                let spent = spent(&c, &e, pools);
                pools += e.pool_cpu_seconds();
                checkpoint_now(cfg, r, &mut e, &mut s, &mut c, &mut traj, spent, out, true)?;
            }
        }
        r.observe(&mut s, &mut e, tick.time)?;
        c.ticks += 1;
        check(&e, full || c.ticks.is_multiple_of(CHECK_EVERY))?;
        if e.time() >= c.next_checkpoint && r.next_tick(&s).is_some() {
            let spent = spent(&c, &e, pools);
            pools += e.pool_cpu_seconds();
            checkpoint_now(cfg, r, &mut e, &mut s, &mut c, &mut traj, spent, out, true)?;
        }
    }
    check(&e, true)?;
    let frames = match traj.as_mut() {
        Some(tr) => {
            tr.flush()?;
            tr.frames()
        }
        None => 0,
    };
    let (wall, cpu) = spent(&c, &e, pools);
    let mut fields = r.report(s, &mut e, out)?;
    let cell = r.cell();
    let (hash, final_path, overlap_max) = write_final_state(&mut e, out, cell)?;
    let mut summary = common_summary(R::SCENE, &e, wall, cpu, &hash, &final_path, overlap_max);
    summary.insert("start_time".into(), c.start.into());
    summary.insert("engine_path_choice".into(), path_choice(cfg).into());
    summary.insert("threads_requested".into(), cfg.engine.threads.into());
    summary.insert("truncated_by_max_events".into(), c.budget_out.into());
    summary.insert("trajectory_frames".into(), frames.into());
    summary.append(&mut fields);
    super::fail_on_overlap(
        Value::Object(summary),
        out,
        overlap_max,
        R::OVERLAP_TOLERANCE,
    )
}

/// Why the run took the path it took (`engine.sectors`).
pub fn path_choice(cfg: &Config) -> &'static str {
    match cfg.engine.sectors {
        // The measured rule: on 2 threads the sector engine ran at 0.89-1.02x the serial
        // loop on every workload but the large pan (1.29x, rounds 0.98-1.52;
        // perf/zones.md), so the rule picks the serial loop for every N, scene and core
        // count until a measurement says otherwise.
        0 => {
            "chosen: the serial loop (on 2 threads the sector engine ran at 0.89-1.29x the \
             serial loop, no workload reliably faster: perf/zones.md)"
        }
        1 => "set: the serial loop (engine.sectors = 1)",
        _ => {
            "set: the sector engine (engine.sectors >= 2), its phases on engine.threads \
             threads"
        }
    }
}

/// Write the checkpoint and continue from it exactly as a resumed run will: the engine is
/// rebuilt from the snapshot just written. `reschedule` sets the clock of the next one
/// (the regular checkpoints); a checkpoint asked for by a caller leaves it alone.
#[allow(clippy::too_many_arguments)]
fn checkpoint_now<R: Protocol>(
    cfg: &Config,
    r: &R,
    e: &mut EngineOf<R>,
    s: &mut R::State,
    c: &mut Clocks,
    traj: &mut Option<Trajectory>,
    spent: (f64, f64),
    out: &Path,
    reschedule: bool,
) -> Result<()> {
    if reschedule {
        c.next_checkpoint = next_multiple(c.start, cfg.run.checkpoint_every, e.time());
    }
    r.before_checkpoint(s)?;
    if let Some(tr) = traj.as_mut() {
        c.trajectory = tr.flush()?;
    }
    let snap = e.snapshot();
    *e = rebuilt(r, &snap)?;
    // The file counts the time spent so far; this process keeps counting its own.
    let mut clocks = c.clone();
    clocks.wall_before = spent.0;
    clocks.cpu_before = spent.1;
    checkpoint::write(
        out,
        &Checkpoint {
            config: cfg.clone(),
            clocks,
            state: s.clone(),
            engine: snap,
        },
    )
}

/// The first multiple of `every` after `now`, counted from `start` (no drift), strictly
/// after `now` even where the division rounds down a step: a clock that returned `now`
/// itself would write the same frame forever.
pub(crate) fn next_multiple(start: f64, every: f64, now: f64) -> f64 {
    let mut k = ((now - start) / every).floor() + 1.0;
    while start + every * k <= now {
        k += 1.0;
    }
    start + every * k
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
