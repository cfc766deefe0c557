//! Sweeps over state points (f, α): the grid, per-point seeds, parallel runs that resume
//! and shard, and the collected table `phase.csv`.
//!
//! A point may be run K times (`sweep.replicas`, `--replicas K`): independent runs
//! (replicas) whose seeds differ, so that the table's errors come from their spread. A
//! run's result depends only on the base config, its point's coordinates and its
//! replica's index: its seed is derived from the base seed, (f, α) and the index, never
//! from K, from which other runs run or in which order, so a resumed, sharded or
//! reordered sweep gives the same table. Replica 0 keeps the point's own seed and folder,
//! so a sweep of one replica is the sweep as it was, and a campaign adds only the others.
//! On a cluster, `panflow sweep plan` writes the runs (`manifest.json`) and the base
//! config (`sweep.toml`) once; each job-array task runs one by its index
//! (`panflow sweep run DIR --index $SLURM_ARRAY_TASK_ID`); `panflow sweep collect DIR`
//! gathers the table. The same runs, seeds and folders as `panflow sweep`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde_json::Value;

use crate::analysis::phase_row::{PHASE_HEADER, PhaseRow, Steadiness, combine, phase_row};
use crate::config::Config;

/// One state point: driving frequency (Hz) and phase shift α_xz (degrees).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Point {
    pub frequency_hz: f64,
    pub alpha_deg: f64,
}

/// The documented quick grid (`panflow sweep --quick`): 6 frequencies × 8 phase shifts,
/// with 1 s of equilibration and 0.5 s of averaging per point.
pub const QUICK_FREQUENCIES: &str = "10:55:6";
pub const QUICK_ALPHAS: &str = "0:315:8";
pub const QUICK_EQUILIBRATE: f64 = 1.0;
pub const QUICK_DURATION: f64 = 0.5;

/// The paper's grid: 15 frequencies from 5 to 55 Hz × 20 phase shifts over 0–360°.
pub const PAPER_FREQUENCIES: &str = "5:55:15";
pub const PAPER_ALPHAS: &str = "0:342:20";

/// Values of one axis: a comma-separated list, or `START:STOP:COUNT` (both ends included).
pub fn parse_axis(spec: &str) -> Result<Vec<f64>> {
    let num = |s: &str| -> Result<f64> {
        let x: f64 = s
            .trim()
            .parse()
            .with_context(|| format!("`{s}` in `{spec}` is not a number"))?;
        if !x.is_finite() {
            bail!("`{s}` in `{spec}` is not finite");
        }
        Ok(x)
    };
    let parts: Vec<&str> = spec.split(':').collect();
    let values = match parts.as_slice() {
        [list] => list.split(',').map(num).collect::<Result<Vec<_>>>()?,
        [start, stop, count] => {
            let (a, b) = (num(start)?, num(stop)?);
            let n: usize = count
                .trim()
                .parse()
                .with_context(|| format!("COUNT `{count}` in `{spec}` is not a whole number"))?;
            match n {
                0 => bail!("COUNT in `{spec}` must be at least 1"),
                1 => vec![a],
                _ => (0..n)
                    .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
                    .collect(),
            }
        }
        _ => bail!("`{spec}` is neither a list `a,b,c` nor `START:STOP:COUNT`"),
    };
    if values.is_empty() {
        bail!("`{spec}` gives no values");
    }
    Ok(values)
}

/// Every (f, α) pair, frequency-major.
pub fn grid(frequencies: &[f64], alphas: &[f64]) -> Vec<Point> {
    frequencies
        .iter()
        .flat_map(|&f| {
            alphas.iter().map(move |&a| Point {
                frequency_hz: f,
                alpha_deg: a,
            })
        })
        .collect()
}

/// SplitMix64 finaliser (Steele, Lea & Flood 2014): a bijective mixer of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of a point from the base seed and the point's coordinates alone, in 63 bits
/// so that the point's `config.toml` reads back (TOML integers are signed 64-bit).
pub fn point_seed(base: u64, p: Point) -> u64 {
    mix(mix(mix(base) ^ p.frequency_hz.to_bits()) ^ p.alpha_deg.to_bits()) >> 1
}

/// Folder of a point inside a sweep folder (its replica 0's).
pub fn point_dir(out: &Path, p: Point) -> PathBuf {
    out.join("points")
        .join(format!("f{:07.3}_a{:07.3}", p.frequency_hz, p.alpha_deg))
}

/// One run of a sweep: a point and its replica's index (0: the point's own seed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Run {
    #[serde(flatten)]
    pub point: Point,
    #[serde(default)]
    pub replica: u32,
}

/// Every run of `replicas` replicas of each point, point by point.
pub fn runs(points: &[Point], replicas: u32) -> Vec<Run> {
    points
        .iter()
        .flat_map(|&point| (0..replicas.max(1)).map(move |replica| Run { point, replica }))
        .collect()
}

/// A run's seed: the point's for replica 0, else from the point's seed and the index
/// alone (63 bits, as [`point_seed`]).
pub fn run_seed(base: u64, r: Run) -> u64 {
    let point = point_seed(base, r.point);
    match r.replica {
        0 => point,
        k => mix(mix(point) ^ k as u64) >> 1,
    }
}

/// Folder of a run: its point's for replica 0, with `_rK` appended for replica K.
pub fn run_dir(out: &Path, r: Run) -> PathBuf {
    let dir = point_dir(out, r.point);
    match r.replica {
        0 => dir,
        k => dir.with_file_name(format!(
            "{}_r{k}",
            dir.file_name().expect("a point's folder").to_string_lossy()
        )),
    }
}

/// The replica index that a run folder's name carries (0 without a suffix).
fn replica_of(dir: &Path) -> u32 {
    dir.file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.rsplit_once("_r"))
        .and_then(|(_, k)| k.parse().ok())
        .unwrap_or(0)
}

/// A point's summary, if its run finished (a killed run leaves none, or a partial file
/// that does not parse).
pub fn finished_summary(dir: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    if v.get("failed").is_some() {
        return None;
    }
    v.get("omega_r")?.get("stderr")?;
    Some(v)
}

/// The config of one point: the base with the point's f, α and seed.
pub fn point_config(base: &Config, p: Point) -> Config {
    run_config(
        base,
        Run {
            point: p,
            replica: 0,
        },
    )
}

/// The config of one run: the base with its point's f, α and the run's seed.
pub fn run_config(base: &Config, r: Run) -> Config {
    let mut cfg = base.clone();
    cfg.forcing.frequency_hz = r.point.frequency_hz;
    cfg.forcing.alpha_deg = r.point.alpha_deg;
    cfg.run.seed = run_seed(base.run.seed, r);
    cfg
}

/// `I/N`: this shard runs the points whose index modulo N is I (0 ≤ I < N).
pub fn parse_shard(spec: &str) -> Result<(usize, usize)> {
    let (i, n) = spec
        .split_once('/')
        .with_context(|| format!("shard `{spec}` is not of the form I/N"))?;
    let (i, n): (usize, usize) = (
        i.trim().parse().context("shard index I")?,
        n.trim().parse().context("shard count N")?,
    );
    if n == 0 || i >= n {
        bail!("shard `{spec}`: need 0 ≤ I < N");
    }
    Ok((i, n))
}

/// Write the plan of a sweep into `out`: the base config (`sweep.toml`, whose
/// `sweep.replicas` is K) and every run, K per point, with its index, replica, seed and
/// folder (`manifest.json`). Returns the number of runs.
pub fn plan(base: &Config, points: &[Point], out: &Path) -> Result<usize> {
    let all = runs(points, base.sweep.replicas);
    let entries: Vec<Value> = all
        .iter()
        .enumerate()
        .map(|(k, &r)| {
            serde_json::json!({
                "index": k,
                "frequency_hz": r.point.frequency_hz,
                "alpha_deg": r.point.alpha_deg,
                "replica": r.replica,
                "seed": run_seed(base.run.seed, r),
                "dir": run_dir(Path::new(""), r),
            })
        })
        .collect();
    let manifest = serde_json::json!({
        "count": all.len(),
        "replicas": base.sweep.replicas.max(1),
        "points": entries,
    });
    write_plan_files(out, "sweep.toml", base, "manifest.json", &manifest)?;
    Ok(all.len())
}

/// A job-array plan in `out`: the base config (`toml`) and what the tasks share (`json`).
/// The sweep's and the boundary search's plans are both written this way.
pub(crate) fn write_plan_files(
    out: &Path,
    toml: &str,
    base: &Config,
    json: &str,
    value: &impl serde::Serialize,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_atomic(&out.join(toml), base.to_toml().as_bytes())?;
    crate::io::write_atomic(
        &out.join(json),
        (serde_json::to_string_pretty(value)? + "\n").as_bytes(),
    )
}

/// Read back a plan of [`write_plan_files`]: the base config and the JSON's text. `plan`
/// names the command that writes it, for the error.
pub(crate) fn read_plan_files(
    out: &Path,
    toml: &str,
    json: &str,
    plan: &str,
) -> Result<(Config, String)> {
    let base = Config::load(Some(&out.join(toml)), &[])
        .with_context(|| format!("{} has no usable {toml} (run `{plan}`)", out.display()))?;
    let text = std::fs::read_to_string(out.join(json))
        .with_context(|| format!("reading {}/{json}", out.display()))?;
    Ok((base, text))
}

/// The base config and the runs of a planned sweep (a plan written before replicas
/// reads as replica 0 of each point).
pub fn read_plan(out: &Path) -> Result<(Config, Vec<Run>)> {
    let (base, text) = read_plan_files(out, "sweep.toml", "manifest.json", "panflow sweep plan")?;
    let v: Value = serde_json::from_str(&text).context("manifest.json is not JSON")?;
    let points = v["points"]
        .as_array()
        .context("manifest.json has no points")?
        .iter()
        .map(|e| serde_json::from_value::<Run>(e.clone()).context("a manifest entry"))
        .collect::<Result<Vec<_>>>()?;
    Ok((base, points))
}

/// Run `index` of the sweep planned in `out` (resuming it from a checkpoint, or doing
/// nothing if it has finished). Returns the run and its summary.
pub fn run_index(out: &Path, index: usize) -> Result<(Run, Value)> {
    let (base, all) = read_plan(out)?;
    let &r = all.get(index).with_context(|| {
        format!(
            "index {index} is outside the plan's {} runs (0 … {})",
            all.len(),
            all.len().saturating_sub(1)
        )
    })?;
    if let Some(done) = finished_summary(&run_dir(out, r)) {
        return Ok((r, done));
    }
    Ok((r, run_one(&base, r, out)?.summary))
}

/// One run of a sweep: from its checkpoint if it was killed after one, afresh otherwise.
/// A failure is written to the run's `error.txt`.
fn run_one(base: &Config, r: Run, out: &Path) -> Result<crate::run::RunOutput> {
    run_in(&run_config(base, r), &run_dir(out, r))
}

/// Run `cfg` in `dir`, from its checkpoint if a killed run left one there (its own
/// config then); a failure is written to `dir/error.txt`.
pub fn run_in(cfg: &Config, dir: &Path) -> Result<crate::run::RunOutput> {
    let result = if crate::run::can_resume(dir) {
        crate::run::resume(dir, &crate::io::progress::Progress::hidden(), None)
    } else {
        crate::run::run(cfg, dir)
    };
    if let Err(e) = &result {
        let _ = std::fs::create_dir_all(dir);
        let _ = std::fs::write(dir.join("error.txt"), format!("{e:#}"));
    }
    result
}

/// A line above the bar, or on stderr when there is no bar (not a terminal, or hidden):
/// a sweep's log must say what finished either way.
fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// What a sweep did.
#[derive(Debug, Default)]
pub struct SweepReport {
    pub ran: usize,
    pub skipped: usize,
    pub events: u64,
    pub wall_seconds: f64,
    pub failed: Vec<(Run, String)>,
}

/// Run the runs of this shard (`sweep.replicas` per point) that have not finished yet,
/// in parallel on all cores (one run per thread); a run that fails is reported and the
/// others go on.
pub fn run_sweep(
    base: &Config,
    points: &[Point],
    out: &Path,
    shard: (usize, usize),
    progress: bool,
) -> Result<SweepReport> {
    plan(base, points, out)?;
    let mine: Vec<Run> = runs(points, base.sweep.replicas)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % shard.1 == shard.0)
        .map(|(_, r)| r)
        .collect();
    let todo: Vec<Run> = mine
        .iter()
        .copied()
        .filter(|&r| finished_summary(&run_dir(out, r)).is_none())
        .collect();
    let skipped = mine.len() - todo.len();
    let bar = if progress {
        ProgressBar::new(todo.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} runs ({msg}), {elapsed_precise} elapsed, ETA {eta}",
        )
        .expect("a valid template"),
    );
    if skipped > 0 {
        say(&bar, format!("{skipped} runs already finished: skipped"));
    }
    let t0 = Instant::now();
    let events = AtomicU64::new(0);
    let failed = Mutex::new(Vec::new());
    todo.par_iter().for_each(|&r| {
        let (p, replica) = (r.point, r.replica);
        let which = if base.sweep.replicas > 1 {
            format!(", replica {replica}")
        } else {
            String::new()
        };
        match run_one(base, r, out) {
            Ok(done) => {
                let ev = done.summary["events"].as_u64().unwrap_or(0);
                let total = events.fetch_add(ev, Ordering::Relaxed) + ev;
                bar.set_message(format!(
                    "{:.2} M events/s",
                    total as f64 / t0.elapsed().as_secs_f64() / 1e6
                ));
                say(
                    &bar,
                    format!(
                        "f = {:6.2} Hz, α = {:5.1}°{which}: {}",
                        p.frequency_hz,
                        p.alpha_deg,
                        done.summary["state"].as_str().unwrap_or("?")
                    ),
                );
            }
            Err(e) => {
                let msg = format!("{e:#}");
                say(
                    &bar,
                    format!(
                        "f = {} Hz, α = {}°{which}: FAILED: {msg}",
                        p.frequency_hz, p.alpha_deg
                    ),
                );
                failed.lock().expect("no panics hold it").push((r, msg));
            }
        }
        bar.inc(1);
    });
    bar.finish_and_clear();
    Ok(SweepReport {
        ran: todo.len(),
        skipped,
        events: events.into_inner(),
        wall_seconds: t0.elapsed().as_secs_f64(),
        failed: failed.into_inner().expect("no panics hold it"),
    })
}

/// A table of replica 0's rows kept in a sweep folder (`panflow sweep collect DIR
/// --replica0 TABLE`): a campaign that adds replicas to a grid already run takes the
/// grid's own rows as replica 0 instead of running it again.
pub const REPLICA0_TABLE: &str = "replica0.csv";

/// Read the rows of a `phase.csv`.
fn read_table(path: &Path) -> Result<Vec<PhaseRow>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| PhaseRow::from_csv(l).with_context(|| format!("in {}", path.display())))
        .collect()
}

/// Every finished run under `out` with its row, sorted by (f, α, replica); replica 0 of
/// a point without its own folder from the folder's [`REPLICA0_TABLE`], if it has one.
pub fn run_rows(out: &Path) -> Result<Vec<(u32, PhaseRow)>> {
    let dir = out.join("points");
    let mut rows = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if let Some(s) = finished_summary(&path) {
            let row = phase_row(&s).with_context(|| format!("in {}", path.display()))?;
            rows.push((replica_of(&path), row));
        }
    }
    let table = out.join(REPLICA0_TABLE);
    if table.is_file() {
        for row in read_table(&table)? {
            let at = (row.frequency_hz, row.alpha_deg);
            let own = rows
                .iter()
                .any(|(k, r)| *k == 0 && (r.frequency_hz, r.alpha_deg) == at);
            if !own {
                rows.push((0, row));
            }
        }
    }
    rows.sort_by(|(ka, a), (kb, b)| {
        (a.frequency_hz, a.alpha_deg, ka)
            .partial_cmp(&(b.frequency_hz, b.alpha_deg, kb))
            .expect("finite coordinates")
    });
    Ok(rows)
}

/// Every finished point under `out`, sorted by (f, α): one run's row, or the row its
/// replicas combine to (`analysis::phase_row::combine`) when the sweep has replicas.
/// A folder without `points/` but with a `phase.csv` is read from the table.
pub fn rows(out: &Path) -> Result<Vec<PhaseRow>> {
    let dir = out.join("points");
    // A sweep kept as its table alone (docs/data) is read from it.
    if !dir.is_dir() && out.join("phase.csv").is_file() {
        return read_table(&out.join("phase.csv"));
    }
    let runs = run_rows(out)?;
    if runs.iter().all(|(k, _)| *k == 0) {
        return Ok(runs.into_iter().map(|(_, r)| r).collect());
    }
    Ok(runs
        .chunk_by(|(_, a), (_, b)| (a.frequency_hz, a.alpha_deg) == (b.frequency_hz, b.alpha_deg))
        .map(|point| combine(&point.iter().map(|(_, r)| r.clone()).collect::<Vec<_>>()))
        .collect())
}

/// Rows of one shape: where some report their drift, those that do not (older runs) get
/// NaN for it, so that every line has the header's columns.
fn one_shape(rows: &mut [PhaseRow]) {
    if rows.iter().any(|r| r.steadiness.is_some()) {
        for r in rows.iter_mut().filter(|r| r.steadiness.is_none()) {
            r.steadiness = Some(Steadiness {
                steady: f64::NAN,
                omega_t_drift_sigmas: f64::NAN,
                omega_r_drift_sigmas: f64::NAN,
            });
        }
    }
}

/// A table of rows of one shape, with its header.
fn table(rows: &mut [PhaseRow], prefix: impl Fn(usize) -> String) -> String {
    one_shape(rows);
    let header = rows
        .first()
        .map_or(PHASE_HEADER.to_string(), |r| r.header());
    let mut text = prefix(usize::MAX) + &header + "\n";
    for (k, r) in rows.iter().enumerate() {
        text += &(prefix(k) + &r.csv() + "\n");
    }
    text
}

/// Gather the finished points into `out/phase.csv`, and with replicas each run's row into
/// `out/runs.csv` (with its replica's index first); returns the table's path and rows.
pub fn collect(out: &Path) -> Result<(PathBuf, usize)> {
    let mut rows = rows(out)?;
    let replicated = rows.iter().any(|r| r.replicas.is_some());
    let path = out.join("phase.csv");
    crate::io::write_atomic(&path, table(&mut rows, |_| String::new()).as_bytes())?;
    if replicated {
        let runs = run_rows(out)?;
        let index: Vec<u32> = runs.iter().map(|(k, _)| *k).collect();
        let mut rows: Vec<PhaseRow> = runs.into_iter().map(|(_, r)| r).collect();
        let text = table(&mut rows, |k| match index.get(k) {
            Some(i) => format!("{i},"),
            None => "replica,".to_string(),
        });
        crate::io::write_atomic(&out.join("runs.csv"), text.as_bytes())?;
    }
    Ok((path, rows.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_lists_and_ranges() {
        assert_eq!(parse_axis("5,10.5").unwrap(), vec![5.0, 10.5]);
        assert_eq!(parse_axis("0:90:4").unwrap(), vec![0.0, 30.0, 60.0, 90.0]);
        assert_eq!(parse_axis("25.5:40:1").unwrap(), vec![25.5]);
        let paper = parse_axis(PAPER_FREQUENCIES).unwrap();
        assert_eq!((paper.len(), paper[0], paper[14]), (15, 5.0, 55.0));
        let alphas = parse_axis(PAPER_ALPHAS).unwrap();
        assert_eq!((alphas.len(), alphas[1], alphas[19]), (20, 18.0, 342.0));
        for bad in ["", "a", "1:2", "1:2:0", "1:2:x", "nan", "1:2:3:4"] {
            assert!(parse_axis(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn seeds_depend_on_the_point_alone() {
        let p = Point {
            frequency_hz: 25.5,
            alpha_deg: 144.0,
        };
        let q = Point {
            frequency_hz: 144.0,
            alpha_deg: 25.5,
        };
        assert_eq!(point_seed(1, p), point_seed(1, p));
        assert_ne!(point_seed(1, p), point_seed(1, q));
        assert_ne!(point_seed(1, p), point_seed(2, p));
    }

    #[test]
    fn shards_split_the_grid() {
        assert_eq!(parse_shard("1/4").unwrap(), (1, 4));
        for bad in ["4/4", "1", "a/2", "0/0"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
