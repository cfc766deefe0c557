//! `panflow bench`: the standard workloads, each run by the lazy and the reference engine
//! from the same start for the same number of events, alternately, in one process. Only
//! ratios measured in one sitting are compared (the machine is shared and noisy), so the
//! table's absolute rates are for orientation and the guard judges the ratio alone.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde_json::Value;

use crate::config::Config;
use crate::io::progress::Progress;

pub mod sliced;

const BOX_CONFIG: &str = include_str!("../../configs/box.toml");
const LARGE_CONFIG: &str = include_str!("../../configs/large.toml");

/// The CI guard: the lazy engine must beat the reference by at least this factor on the
/// N = 32000 box (issue 5).
pub const GUARD_RATIO: f64 = 8.0;
/// The workload the guard judges.
pub const GUARD_WORKLOAD: &str = "box-32000-eta0.50";

/// One standard workload: how its start is made and how many events each engine runs.
#[derive(Clone, Debug)]
pub struct Workload {
    pub name: &'static str,
    /// Config text the start and the timed runs use.
    config: &'static str,
    /// Overrides for making the start (packing, particle number, forcing time).
    start: Vec<String>,
    /// Events per timed run (lazy and reference alike).
    events: u64,
    /// Events of the lazy-only steady run that gives the table's absolute rates: long
    /// enough (tens of events per particle) that the restart's fresh shells no longer
    /// matter.
    steady: u64,
}

/// The table of issue 5: elastic box N = 32000 at η = 0.30, 0.45, 0.50, the paper pan
/// (N = 2175) and the large pan (N = 15000) at 25.5 Hz, 144°. `quick` shortens every run
/// (and the box starts' equilibration) for CI.
pub fn workloads(quick: bool) -> Vec<Workload> {
    // Each run is several events per particle, so shells and lists are past the restart's
    // transient (a fresh start has every shell centred: no rebuilds for ~N events).
    let events = |full: f64, short: f64| if quick { short } else { full } as u64;
    let boxed = |name, eta: &str| Workload {
        name,
        config: BOX_CONFIG,
        start: vec![
            "particles.n=32000".into(),
            format!("box.packing_fraction={eta}"),
            format!("run.equilibrate={}", if quick { 0.5 } else { 2.0 }),
            "run.duration=0.1".into(),
        ],
        events: events(3e5, 1e5),
        steady: events(3e6, 1e6),
    };
    let pan = |name, config, events| Workload {
        name,
        config,
        start: vec!["run.equilibrate=0.5".into(), "run.duration=0.01".into()],
        events,
        steady: events,
    };
    vec![
        boxed("box-32000-eta0.30", "0.30"),
        boxed("box-32000-eta0.45", "0.45"),
        boxed(GUARD_WORKLOAD, "0.50"),
        pan("pan-2175", crate::config::DEFAULT_CONFIG, events(1e6, 2e5)),
        pan("pan-15000", LARGE_CONFIG, events(2e5, 5e4)),
    ]
}

/// What one engine did in one timed run.
#[derive(Clone, Debug, Serialize)]
pub struct EngineRun {
    pub engine: String,
    pub n: u64,
    pub events: u64,
    pub final_state_hash: String,
    pub cpu_seconds: f64,
    pub events_per_cpu_second: f64,
    pub collisions_per_cpu_second: f64,
    pub pair_collisions: u64,
    pub wall_collisions: u64,
    /// Bottom (or plate), side wall, lid.
    pub wall_collisions_by_kind: Value,
    pub shell_rebuilds: u64,
    pub stale_pops: u64,
    pub stale_fallbacks: u64,
    pub wall_rechecks: u64,
    pub wall_root_iterations_mean: f64,
    pub engine_bytes: u64,
    /// The run's own heap peak (`heap_peak_bytes`; 0 where nothing counted it).
    pub heap_peak_bytes: u64,
    /// The bench process's peak RSS when the run ended (every run before it included).
    pub process_peak_rss_bytes: u64,
}

/// One workload's result: every round's lazy and reference runs and their ratios.
#[derive(Clone, Debug, Serialize)]
pub struct WorkloadResult {
    pub name: String,
    pub n: u64,
    pub events_per_run: u64,
    /// The lazy-only steady run (the table's absolute rates and event mix).
    pub steady: EngineRun,
    pub lazy: Vec<EngineRun>,
    pub reference: Vec<EngineRun>,
    /// Lazy over reference events per CPU-second, per round (same start, same events).
    pub ratios: Vec<f64>,
    pub ratio_median: f64,
    pub bytes_per_particle: f64,
    /// The sector engine (2 sectors) on 2 threads over the serial loop, wall clock, same
    /// start and events, per round (the box workloads; the results are the same on both).
    pub threads_ratios: Vec<f64>,
    pub threads_ratio_median: f64,
}

/// Run the workloads whose names contain `only` (all when empty), `rounds` times each,
/// starts cached under `work`; writes `results/<name>.json`.
pub fn run(
    quick: bool,
    rounds: usize,
    only: &str,
    work: &Path,
    results: &Path,
    progress: &Progress,
) -> Result<Vec<WorkloadResult>> {
    std::fs::create_dir_all(results).with_context(|| format!("creating {}", results.display()))?;
    let mut out = Vec::new();
    let chosen: Vec<Workload> = workloads(quick)
        .into_iter()
        .filter(|w| w.name.contains(only))
        .collect();
    progress.span(0.0, chosen.len() as f64, "workloads");
    for (k, w) in chosen.iter().enumerate() {
        progress.phase(w.name);
        progress.at(k as f64, 0);
        let r = run_workload(w, quick, rounds.max(1), work)?;
        let path = results.join(format!("{}.json", w.name));
        crate::io::write_atomic(&path, (serde_json::to_string_pretty(&r)? + "\n").as_bytes())?;
        out.push(r);
    }
    progress.finish();
    if out.is_empty() {
        bail!("no workload matches {only:?}");
    }
    Ok(out)
}

fn run_workload(w: &Workload, quick: bool, rounds: usize, work: &Path) -> Result<WorkloadResult> {
    let dir = work.join(if quick { "quick" } else { "full" }).join(w.name);
    let start = make_start(w, &dir)?;
    let (mut lazy, mut reference, mut ratios) = (vec![], vec![], vec![]);
    let mut threads_ratios = vec![];
    for round in 0..rounds {
        if w.config == BOX_CONFIG {
            // The serial loop and the sector engine on 2 threads, alternated, wall clock.
            let run = |extra: &[String], name: &str| {
                timed_with(
                    w,
                    &start,
                    "lazy",
                    extra,
                    &dir.join(format!("{name}-{round}")),
                )
            };
            let serial = run(&["engine.sectors=1".to_string()], "serial")?.1;
            let sectors = [
                "engine.sectors=2".to_string(),
                "engine.threads=2".to_string(),
            ];
            threads_ratios.push(serial / run(&sectors, "sectors")?.1);
        }
        let l = timed(w, &start, "lazy", &dir.join(format!("lazy-{round}")))?;
        let r = timed(
            w,
            &start,
            "reference",
            &dir.join(format!("reference-{round}")),
        )?;
        ratios.push(l.events_per_cpu_second / r.events_per_cpu_second);
        lazy.push(l);
        reference.push(r);
    }
    let steady = if w.steady == w.events {
        lazy[0].clone()
    } else {
        let long = Workload {
            events: w.steady,
            ..w.clone()
        };
        timed(&long, &start, "lazy", &dir.join("lazy-steady"))?
    };
    let n = steady.n;
    let ratio_median = median(&ratios);
    let bytes_per_particle = steady.engine_bytes as f64 / n.max(1) as f64;
    Ok(WorkloadResult {
        name: w.name.to_string(),
        n,
        events_per_run: w.events,
        steady,
        lazy,
        reference,
        ratios,
        ratio_median,
        bytes_per_particle,
        threads_ratio_median: median(&threads_ratios),
        threads_ratios,
    })
}

/// The workload's start state, made once and reused (`final_state.xyz` of a short run).
fn make_start(w: &Workload, dir: &Path) -> Result<PathBuf> {
    let start_dir = dir.join("start");
    let path = start_dir.join("final_state.xyz");
    if !path.exists() {
        let cfg = Config::from_toml(w.config, &w.start)?;
        crate::run::run(&cfg, &start_dir)
            .with_context(|| format!("making the start of {}", w.name))?;
    }
    Ok(path)
}

fn timed(w: &Workload, start: &Path, engine: &str, out: &Path) -> Result<EngineRun> {
    timed_with(w, start, engine, &[], out).map(|(r, _)| r)
}

/// The settings of a timed run: from the start, for the workload's events.
fn timed_sets(w: &Workload, start: &Path, engine: &str, extra: &[String]) -> Vec<String> {
    let mut sets = vec![
        "init.kind=file".to_string(),
        format!("init.file={}", start.display()),
        format!("run.max_events={}", w.events),
        // The event cap ends the run, not the clock.
        "run.equilibrate=1e9".into(),
        format!("engine.kind={engine}"),
    ];
    sets.extend_from_slice(extra);
    sets
}

/// A timed run with extra settings; also its wall seconds.
fn timed_with(
    w: &Workload,
    start: &Path,
    engine: &str,
    extra: &[String],
    out: &Path,
) -> Result<(EngineRun, f64)> {
    let cfg = Config::from_toml(w.config, &timed_sets(w, start, engine, extra))?;
    let s = crate::run::run(&cfg, out)?.summary;
    let u = |k: &str| s[k].as_u64().unwrap_or(0);
    let f = |k: &str| s[k].as_f64().unwrap_or(0.0);
    let wall = f("wall_seconds");
    Ok((
        EngineRun {
            engine: engine.to_string(),
            n: u("n"),
            events: u("events"),
            final_state_hash: s["final_state_hash"].as_str().unwrap_or("").to_string(),
            cpu_seconds: f("cpu_seconds"),
            events_per_cpu_second: f("events_per_cpu_second"),
            collisions_per_cpu_second: f("collisions_per_cpu_second"),
            pair_collisions: u("pair_collisions"),
            wall_collisions: u("wall_collisions"),
            wall_collisions_by_kind: s["wall_collisions_by_kind"].clone(),
            shell_rebuilds: u("shell_rebuilds"),
            stale_pops: u("stale_pops"),
            stale_fallbacks: u("stale_fallbacks"),
            wall_rechecks: u("wall_rechecks"),
            wall_root_iterations_mean: f("wall_root_iterations_mean"),
            engine_bytes: u("engine_bytes"),
            heap_peak_bytes: u("heap_peak_bytes"),
            process_peak_rss_bytes: u("process_peak_rss_bytes"),
        },
        wall,
    ))
}

fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        k if k % 2 == 1 => v[k / 2],
        k => 0.5 * (v[k / 2 - 1] + v[k / 2]),
    }
}

/// The printed table: one line per workload. Rates and event mix come from the steady
/// lazy run; the ratio is the median over rounds of same-start, same-events pairs.
pub fn table(results: &[WorkloadResult]) -> String {
    let mut s = format!(
        "{:<18} {:>6} {:>8} {:>9} {:>9} {:>8} {:>9} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}\n",
        "workload",
        "N",
        "steady",
        "lazy ev/s",
        "lazy co/s",
        "same-K",
        "ref ev/s",
        "ratio",
        "pair%",
        "wall%",
        "shell%",
        "stale%",
        "B/part",
        "2thr/ser"
    );
    for r in results {
        let l = &r.steady;
        let pct = |k: u64| 100.0 * k as f64 / l.events.max(1) as f64;
        let rates: Vec<f64> = r
            .reference
            .iter()
            .map(|e| e.events_per_cpu_second)
            .collect();
        s += &format!(
            "{:<18} {:>6} {:>8} {:>8.3}M {:>8.3}M {:>8} {:>8.4}M {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.0} {:>6}\n",
            r.name,
            r.n,
            l.events,
            l.events_per_cpu_second / 1e6,
            l.collisions_per_cpu_second / 1e6,
            r.events_per_run,
            median(&rates) / 1e6,
            r.ratio_median,
            pct(l.pair_collisions),
            pct(l.wall_collisions),
            pct(l.shell_rebuilds),
            pct(l.stale_pops),
            r.bytes_per_particle,
            if r.threads_ratios.is_empty() {
                "—".to_string()
            } else {
                format!("{:.2}", r.threads_ratio_median)
            },
        );
    }
    s
}

/// The guard's verdict on the N = 32000 box: `Err` names the measured ratio when the lazy
/// engine is less than [`GUARD_RATIO`] times the reference (median over rounds).
pub fn guard(results: &[WorkloadResult]) -> Result<String> {
    let Some(r) = results.iter().find(|r| r.name == GUARD_WORKLOAD) else {
        bail!("the guard needs the {GUARD_WORKLOAD} workload");
    };
    let text = format!(
        "{}: lazy/reference = {:.1} (rounds: {:?}), required ≥ {GUARD_RATIO}",
        r.name,
        r.ratio_median,
        r.ratios
            .iter()
            .map(|x| (x * 10.0).round() / 10.0)
            .collect::<Vec<_>>()
    );
    if r.ratio_median >= GUARD_RATIO {
        Ok(format!("guard passed: {text}"))
    } else {
        bail!("guard FAILED: {text}")
    }
}

/// The sector engine's guard (issue 30): on the box N = 256 000, η = 0.45, two sectors
/// on one thread must run at least this fraction of the serial loop's events per
/// CPU-second (the interior at the serial loop's cost), median over rounds. The two take
/// turns on one core in slices ([`sliced`]), so a loaded host slows both alike (wall
/// clocks timed one after the other ran 0.73–1.22 here). Issue 30's target is 0.9; CI
/// measured 0.943 and 0.928 with rounds down to 0.90 (`perf/zones.md`), so the guard
/// keeps 0.85 and fails on a regression of the sector path, not on a slow set.
pub const SECTOR_GUARD_RATIO: f64 = 0.85;
/// What two threads should reach on the same box (issue 30's target; not met on the
/// machines measured so far, `perf/zones.md`): reported beside the guard, not judged.
pub const SECTOR_TARGET_TWO_THREADS: f64 = 1.15;

/// One run of the sector guard: its hash and events (every run must give the serial
/// loop's), and the seconds it is timed by.
struct GuardRun {
    hash: String,
    events: u64,
    seconds: f64,
}

/// The sector engine's guard, over `rounds` rounds from one start, each run for the same
/// events. Judged: the serial loop and two sectors on one thread, as child processes of
/// `bin` (this program) taking turns on one core, by the CPU seconds of their loops.
/// Reported: two sectors on two threads against the serial loop, one after the other in
/// this process, by wall clock. `Err` when a run's hash or events differ from the serial
/// loop's, or when one thread runs below [`SECTOR_GUARD_RATIO`] of the serial loop's speed.
pub fn sector_guard(bin: &Path, quick: bool, rounds: usize, work: &Path) -> Result<String> {
    let w = Workload {
        name: "box-256000-eta0.45",
        config: BOX_CONFIG,
        start: vec![
            "particles.n=256000".into(),
            "box.packing_fraction=0.45".into(),
            "init.kind=fcc".into(),
            "run.equilibrate=0.2".into(),
            "run.duration=0.01".into(),
        ],
        events: if quick { 3_000_000 } else { 10_000_000 },
        steady: 0,
    };
    let dir = work.join("sectors").join(w.name);
    let start = make_start(&w, &dir)?;
    let config = dir.join("box.toml");
    std::fs::write(&config, w.config)?;
    let serial = ["engine.sectors=1", "engine.threads=1"];
    let one = ["engine.sectors=2", "engine.threads=1"];
    let two = ["engine.sectors=2", "engine.threads=2"];
    let sets = |s: &[&str]| -> Vec<String> { s.iter().map(|x| x.to_string()).collect() };
    let mut runs: Vec<(&str, GuardRun)> = Vec::new();
    let (mut one_ratios, mut two_ratios) = (vec![], vec![]);
    let pair = [("serial", &serial), ("1 thread", &one)];
    for round in 0..rounds.max(1) {
        let outs: Vec<PathBuf> = pair
            .iter()
            .map(|(name, _)| dir.join(format!("{}-{round}", name.replace(' ', "-"))))
            .collect();
        let mut cmds: Vec<Command> = pair
            .iter()
            .zip(&outs)
            .map(|((_, s), out)| {
                let mut c = Command::new(bin);
                c.arg("run").arg(&config);
                for set in timed_sets(&w, &start, "lazy", &sets(&s[..])) {
                    c.arg("--set").arg(set);
                }
                c.arg("--out").arg(out).arg("-q").stdout(Stdio::null());
                c
            })
            .collect();
        // Alternate who takes the first turn.
        if round % 2 == 1 {
            cmds.reverse();
        }
        let mut statuses = sliced::run_sliced(&mut cmds, sliced::SLICE)?;
        if round % 2 == 1 {
            statuses.reverse();
        }
        for ((name, _), status) in pair.iter().zip(statuses) {
            if !status.success() {
                bail!("sector guard: the {name} run failed ({status})");
            }
        }
        let (s, o) = (child_run(&outs[0])?, child_run(&outs[1])?);
        one_ratios.push(s.seconds / o.seconds);
        runs.push(("serial", s));
        runs.push(("1 thread", o));
        let wall = |name: &str, set: &[&str]| -> Result<GuardRun> {
            let out = dir.join(format!("{}-wall-{round}", name.replace(' ', "-")));
            let (r, wall) = timed_with(&w, &start, "lazy", &sets(set), &out)?;
            Ok(GuardRun {
                hash: r.final_state_hash,
                events: r.events,
                seconds: wall,
            })
        };
        // The serial loop again, by wall clock beside two threads (the turns' runs are
        // timed by CPU seconds).
        let (s, t) = (wall("serial", &serial)?, wall("2 threads", &two)?);
        two_ratios.push(s.seconds / t.seconds);
        runs.push(("serial", s));
        runs.push(("2 threads", t));
    }
    let first = &runs[0].1;
    if let Some((name, r)) = runs
        .iter()
        .find(|(_, r)| (&r.hash, r.events) != (&first.hash, first.events))
    {
        bail!(
            "sector guard FAILED: {name} gave hash {} after {} events, the serial loop {} \
             after {}",
            r.hash,
            r.events,
            first.hash,
            first.events
        );
    }
    let rounded =
        |x: &[f64]| -> Vec<f64> { x.iter().map(|r| (r * 100.0).round() / 100.0).collect() };
    let text = format!(
        "{}, {} events, the serial loop's hash in every run: two sectors on 1 thread \
         {:.3}x the serial loop's events per CPU-second, the two taking turns on one core \
         (rounds {:?}), required >= {SECTOR_GUARD_RATIO}; on 2 threads {:.2}x by wall \
         clock, one after the other (rounds {:?}; issue 30's target \
         {SECTOR_TARGET_TWO_THREADS} is not judged: perf/zones.md)",
        w.name,
        w.events,
        median(&one_ratios),
        rounded(&one_ratios),
        median(&two_ratios),
        rounded(&two_ratios),
    );
    if median(&one_ratios) >= SECTOR_GUARD_RATIO {
        Ok(format!("sector guard passed: {text}"))
    } else {
        bail!("sector guard FAILED: {text}")
    }
}

/// A guard run done by a child process, from the summary it wrote: timed by its loop's
/// CPU seconds.
fn child_run(out: &Path) -> Result<GuardRun> {
    let path = out.join("summary.json");
    let s: Value = serde_json::from_str(
        &std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?,
    )?;
    Ok(GuardRun {
        hash: s["final_state_hash"].as_str().unwrap_or("").to_string(),
        events: s["events"].as_u64().unwrap_or(0),
        seconds: s["cpu_seconds"].as_f64().unwrap_or(f64::NAN),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workloads_are_the_issue_table_and_parse() {
        let w = workloads(true);
        let names: Vec<_> = w.iter().map(|w| w.name).collect();
        assert_eq!(
            names,
            [
                "box-32000-eta0.30",
                "box-32000-eta0.45",
                GUARD_WORKLOAD,
                "pan-2175",
                "pan-15000"
            ]
        );
        for w in &w {
            let cfg = Config::from_toml(w.config, &w.start).unwrap();
            let n = cfg.particles.n;
            assert!(n == 32000 || n == 2175 || n == 15000, "{}: {n}", w.name);
        }
    }

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
