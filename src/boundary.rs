//! Phase boundaries by bracketing and bisection instead of a fine grid (issue 17): for
//! each α, the heap → toroidal onset f_c(α) and the toroidal → gas crossover f_g(α).
//!
//! A *probe* is one run at (f, α) with one seed, labelled by the state classifier
//! (`analysis::state`: its 3σ test on ω_r with a floor, and the bed height for the gas).
//! The onset is the lowest frequency where the label leaves "heap"; the crossover the
//! lowest where it becomes "gas". Each seed searches on its own:
//!
//! 1. **Bracketing:** a coarse scan of `scan` evenly spaced frequencies over
//!    `[f_min, f_max]`. The label is not monotone in f everywhere: at α ≈ 0°–18° an
//!    outward roll lies below a heap band below the inward roll, so a bisection of the
//!    whole range can land on the upper crossing and miss the lower one. The scan finds
//!    the lowest interval where the label changes; a boundary outside the range is
//!    reported as such, and the number of changes the scan saw is kept (more than one:
//!    a re-entrant label, worth a look at the grid).
//! 2. **Bisection** of that interval until it is no wider than `width`. Inside it, one
//!    crossing is assumed; a band narrower than the scan's step can still hide there.
//!
//! A seed's estimate is its bracket's midpoint; the boundary is the mean over seeds, with
//! the seeds' spread (their standard deviation) and the union of their brackets.
//!
//! A probe's seed derives from the base seed, the seed's number and (f, α) alone, and
//! seed 0 is the grid's own seed for the point, so probes are reproducible, resumable
//! (each is a run folder, `DIR/probes/a{α}/s{k}/f{f}`; a finished one is read back) and
//! independent of order. On a cluster: `panflow sweep boundary plan` writes the plan,
//! `panflow sweep boundary run DIR --index K` searches α number K (a job-array task),
//! `panflow sweep boundary collect DIR` writes `DIR/boundary.csv`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::config::Config;
use crate::sweep::{Point, point_config, point_seed, read_plan_files, run_in, write_plan_files};

/// How a search runs: the frequency range, the coarse scan, the final bracket width and
/// the seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Search {
    pub f_min: f64,
    pub f_max: f64,
    /// Frequencies of the bracketing scan, ends included (at least 2).
    pub scan: u32,
    /// Stop when a bracket is no wider than this (Hz).
    pub width: f64,
    pub seeds: u32,
}

impl Default for Search {
    /// 13 scan points over 10–55 Hz are 3.75 Hz apart, about the paper's grid step;
    /// three halvings then reach 0.47 Hz.
    fn default() -> Self {
        Search {
            f_min: 10.0,
            f_max: 55.0,
            scan: 13,
            width: 0.5,
            seeds: 2,
        }
    }
}

/// One boundary at one α: the estimate, the union of the seeds' brackets, their spread,
/// and whether it lies inside the range at all.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Mean over seeds of the bracket midpoints (`None` when outside the range).
    pub f_hz: Option<f64>,
    pub f_low_hz: f64,
    pub f_high_hz: f64,
    /// Standard deviation of the seeds' midpoints (0 for one seed).
    pub spread_hz: f64,
    /// `below`, `inside` or `above` the search range.
    pub place: Place,
    /// The most label changes any seed's scan saw (1 for a clean boundary).
    pub crossings: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Place {
    Below,
    Inside,
    Above,
}

/// What the search at one α found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Boundary {
    pub alpha_deg: f64,
    pub onset: Estimate,
    pub gas: Estimate,
    /// Probes run (distinct runs) and their events.
    pub runs: u64,
    pub events: u64,
}

/// The label of a probe that matters to a boundary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Heap,
    Flowing,
    Gas,
}

/// The probe runs of one α and seed: a run folder per frequency, read back if finished.
struct Probes<'a> {
    base: &'a Config,
    dir: PathBuf,
    alpha: f64,
    seed: u32,
    /// The frequencies probed, and their events (a frequency asked twice counts once).
    seen: Vec<(f64, u64)>,
}

impl Probes<'_> {
    fn at(&mut self, f: f64) -> Result<Side> {
        let p = Point {
            frequency_hz: f,
            alpha_deg: self.alpha,
        };
        let dir = self.dir.join(format!("f{f:09.5}"));
        let summary = match crate::sweep::finished_summary(&dir) {
            Some(s) => s,
            None => {
                let mut cfg = point_config(self.base, p);
                // Seed 0 is the grid's seed of the point; others are mixed in.
                if self.seed > 0 {
                    cfg.run.seed = point_seed(self.base.run.seed ^ (self.seed as u64) << 32, p);
                }
                run_in(&cfg, &dir)?.summary
            }
        };
        if !self.seen.iter().any(|x| x.0 == f) {
            self.seen.push((f, summary["events"].as_u64().unwrap_or(0)));
        }
        side(&summary)
    }
}

fn side(s: &Value) -> Result<Side> {
    Ok(
        match s["state"].as_str().context("a probe without a state")? {
            "heap" => Side::Heap,
            "gas" => Side::Gas,
            _ => Side::Flowing,
        },
    )
}

/// One seed's bracket of the lowest crossing into `past` over the scan `fs` (ascending,
/// with their labels), halved until no wider than `width`; and the number of label
/// changes the scan saw.
fn bracket(
    mut probe: impl FnMut(f64) -> Result<Side>,
    scan: &[(f64, Side)],
    width: f64,
    past: impl Fn(Side) -> bool,
) -> Result<((f64, f64, Place), u32)> {
    let changes = scan
        .windows(2)
        .filter(|w| past(w[0].1) != past(w[1].1))
        .count() as u32;
    let (first, last) = (scan[0], scan[scan.len() - 1]);
    if past(first.1) {
        return Ok(((first.0, first.0, Place::Below), changes));
    }
    let Some(k) = scan.windows(2).position(|w| past(w[1].1)) else {
        return Ok(((last.0, last.0, Place::Above), changes));
    };
    let (mut lo, mut hi) = (scan[k].0, scan[k + 1].0);
    while hi - lo > width {
        let mid = 0.5 * (lo + hi);
        if past(probe(mid)?) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(((lo, hi, Place::Inside), changes))
}

/// The seeds' brackets as one estimate.
fn combine(brackets: &[(f64, f64, Place)], crossings: u32) -> Estimate {
    let place = if brackets.iter().all(|b| b.2 == Place::Below) {
        Place::Below
    } else if brackets.iter().all(|b| b.2 == Place::Above) {
        Place::Above
    } else {
        Place::Inside
    };
    let mids: Vec<f64> = brackets.iter().map(|b| 0.5 * (b.0 + b.1)).collect();
    let n = mids.len() as f64;
    let mean = mids.iter().sum::<f64>() / n;
    let spread = if mids.len() > 1 {
        (mids.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Estimate {
        f_hz: (place == Place::Inside).then_some(mean),
        f_low_hz: brackets.iter().map(|b| b.0).fold(f64::INFINITY, f64::min),
        f_high_hz: brackets
            .iter()
            .map(|b| b.1)
            .fold(f64::NEG_INFINITY, f64::max),
        spread_hz: spread,
        place,
        crossings,
    }
}

/// Search both boundaries at `alpha` (probe folders under `out`).
pub fn search_alpha(base: &Config, s: &Search, alpha: f64, out: &Path) -> Result<Boundary> {
    let (mut onsets, mut gases) = (Vec::new(), Vec::new());
    let (mut onset_changes, mut gas_changes) = (0, 0);
    let (mut runs, mut events) = (0, 0);
    let n = s.scan.max(2);
    for seed in 0..s.seeds {
        let mut probes = Probes {
            base,
            dir: out
                .join("probes")
                .join(format!("a{alpha:07.3}"))
                .join(format!("s{seed}")),
            alpha,
            seed,
            seen: Vec::new(),
        };
        let scan = (0..n)
            .map(|k| {
                let f = s.f_min + (s.f_max - s.f_min) * k as f64 / (n - 1) as f64;
                probes.at(f).map(|side| (f, side))
            })
            .collect::<Result<Vec<_>>>()?;
        let (onset, c) = bracket(|f| probes.at(f), &scan, s.width, |x| x != Side::Heap)?;
        onsets.push(onset);
        onset_changes = onset_changes.max(c);
        let (gas, c) = bracket(|f| probes.at(f), &scan, s.width, |x| x == Side::Gas)?;
        gases.push(gas);
        gas_changes = gas_changes.max(c);
        runs += probes.seen.len() as u64;
        events += probes.seen.iter().map(|x| x.1).sum::<u64>();
    }
    Ok(Boundary {
        alpha_deg: alpha,
        onset: combine(&onsets, onset_changes),
        gas: combine(&gases, gas_changes),
        runs,
        events,
    })
}

/// The plan of a boundary search: base config, search settings and the α's.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Plan {
    search: Search,
    alphas: Vec<f64>,
}

/// Write the plan into `out` (`boundary.toml`: the base; `boundary.json`: the rest).
pub fn plan(base: &Config, s: &Search, alphas: &[f64], out: &Path) -> Result<usize> {
    if !(s.width > 0.0 && s.f_min < s.f_max && s.seeds > 0 && s.scan >= 2) {
        bail!(
            "a boundary search needs f_min < f_max, a scan of at least 2 frequencies, a \
             positive width and a seed (got {} … {} Hz, scan {}, width {}, {} seeds)",
            s.f_min,
            s.f_max,
            s.scan,
            s.width,
            s.seeds
        );
    }
    let plan = Plan {
        search: *s,
        alphas: alphas.to_vec(),
    };
    write_plan_files(out, "boundary.toml", base, "boundary.json", &plan)?;
    Ok(alphas.len())
}

fn read_plan(out: &Path) -> Result<(Config, Plan)> {
    let (base, text) = read_plan_files(
        out,
        "boundary.toml",
        "boundary.json",
        "panflow sweep boundary plan",
    )?;
    Ok((base, serde_json::from_str(&text).context("boundary.json")?))
}

/// Search α number `index` of the plan in `out`; its result goes to
/// `out/alphas/a{α}.json` for `collect`.
pub fn run_index(out: &Path, index: usize) -> Result<Boundary> {
    let (base, plan) = read_plan(out)?;
    let &alpha = plan.alphas.get(index).with_context(|| {
        format!(
            "index {index} is outside the plan's {} phase shifts",
            plan.alphas.len()
        )
    })?;
    let b = search_alpha(&base, &plan.search, alpha, out)?;
    let dir = out.join("alphas");
    std::fs::create_dir_all(&dir)?;
    crate::io::write_atomic(
        &dir.join(format!("a{alpha:07.3}.json")),
        (serde_json::to_string_pretty(&b)? + "\n").as_bytes(),
    )?;
    Ok(b)
}

/// Search every α of the plan in `out`, one per core, then collect.
pub fn run_all(out: &Path) -> Result<Vec<Boundary>> {
    let (_, plan) = read_plan(out)?;
    (0..plan.alphas.len())
        .into_par_iter()
        .map(|k| run_index(out, k))
        .collect::<Result<Vec<_>>>()?;
    collect(out).map(|(_, b)| b)
}

pub const BOUNDARY_HEADER: &str = "alpha_deg,fc_hz,f_low_hz,f_high_hz,fc_spread_hz,fc_place,\
gas_hz,gas_low_hz,gas_high_hz,gas_spread_hz,gas_place,runs,events,fc_crossings,gas_crossings";

/// Gather the searched α's of `out` into `out/boundary.csv`.
pub fn collect(out: &Path) -> Result<(PathBuf, Vec<Boundary>)> {
    let dir = out.join("alphas");
    let mut all: Vec<Boundary> = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        let text = std::fs::read_to_string(&path)?;
        all.push(serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?);
    }
    all.sort_by(|a, b| a.alpha_deg.total_cmp(&b.alpha_deg));
    let place = |p: Place| match p {
        Place::Below => "below",
        Place::Inside => "inside",
        Place::Above => "above",
    };
    let opt = |x: Option<f64>| x.map_or("nan".to_string(), |v| v.to_string());
    let mut text = String::from(BOUNDARY_HEADER);
    text.push('\n');
    for b in &all {
        let (o, g) = (&b.onset, &b.gas);
        text += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            b.alpha_deg,
            opt(o.f_hz),
            o.f_low_hz,
            o.f_high_hz,
            o.spread_hz,
            place(o.place),
            opt(g.f_hz),
            g.f_low_hz,
            g.f_high_hz,
            g.spread_hz,
            place(g.place),
            b.runs,
            b.events,
            o.crossings,
            g.crossings
        );
    }
    let path = out.join("boundary.csv");
    crate::io::write_atomic(&path, text.as_bytes())?;
    Ok((path, all))
}

/// The rows of a `boundary.csv`.
pub fn read_csv(path: &Path) -> Result<Vec<Boundary>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let place = |s: &str| -> Result<Place> {
        Ok(match s {
            "below" => Place::Below,
            "inside" => Place::Inside,
            "above" => Place::Above,
            other => bail!("`{other}` is not a place"),
        })
    };
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            if c.len() != 15 {
                bail!("a boundary.csv row with {} columns, not 15: {l}", c.len());
            }
            let x = |k: usize| -> Result<f64> {
                c[k].parse().with_context(|| format!("column {k} of {l}"))
            };
            let est = |k: usize, crossings: usize| -> Result<Estimate> {
                Ok(Estimate {
                    f_hz: Some(x(k)?).filter(|v| v.is_finite()),
                    f_low_hz: x(k + 1)?,
                    f_high_hz: x(k + 2)?,
                    spread_hz: x(k + 3)?,
                    place: place(c[k + 4])?,
                    crossings: x(crossings)? as u32,
                })
            };
            Ok(Boundary {
                alpha_deg: x(0)?,
                onset: est(1, 13)?,
                gas: est(6, 14)?,
                runs: x(11)? as u64,
                events: x(12)? as u64,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The label at α ≈ 18° in the paper's grid, re-entrant: heap, outward roll, a heap
    /// band, the inward roll, gas.
    fn reentrant(f: f64) -> Side {
        match f {
            f if f < 18.3 => Side::Heap,
            f if f < 26.0 => Side::Flowing,
            f if f < 35.3 => Side::Heap,
            f if f < 44.1 => Side::Flowing,
            _ => Side::Gas,
        }
    }

    #[test]
    fn the_scan_finds_the_lowest_crossing_of_a_reentrant_label() {
        let s = Search::default();
        let n = s.scan;
        let scan: Vec<(f64, Side)> = (0..n)
            .map(|k| s.f_min + (s.f_max - s.f_min) * k as f64 / (n - 1) as f64)
            .map(|f| (f, reentrant(f)))
            .collect();
        let mut probed = Vec::new();
        let mut probe = |f: f64| {
            probed.push(f);
            Ok(reentrant(f))
        };
        let ((lo, hi, place), changes) =
            bracket(&mut probe, &scan, s.width, |x| x != Side::Heap).unwrap();
        assert_eq!(place, Place::Inside);
        assert!(lo < 18.3 && 18.3 <= hi && hi - lo <= s.width, "{lo} … {hi}");
        assert_eq!(changes, 3, "heap → roll → heap → roll");
        // Three halvings of the 3.75 Hz step, all inside it.
        assert_eq!(probed.len(), 3);
        assert!(probed.iter().all(|&f| (17.5..=21.25).contains(&f)));
        // A bisection of the whole range would have gone up: its first midpoint, 32.5 Hz,
        // is in the heap band.
        assert_eq!(reentrant(0.5 * (s.f_min + s.f_max)), Side::Heap);
        let ((lo, hi, _), changes) =
            bracket(|f| Ok(reentrant(f)), &scan, s.width, |x| x == Side::Gas).unwrap();
        assert!(lo < 44.1 && 44.1 <= hi && hi - lo <= s.width);
        assert_eq!(changes, 1);
        // Outside the range: below when the first scan point is past, above when none is.
        let all_gas: Vec<(f64, Side)> = scan.iter().map(|&(f, _)| (f, Side::Gas)).collect();
        let ((_, _, place), _) =
            bracket(|_| Ok(Side::Gas), &all_gas, s.width, |x| x != Side::Heap).unwrap();
        assert_eq!(place, Place::Below);
        let all_heap: Vec<(f64, Side)> = scan.iter().map(|&(f, _)| (f, Side::Heap)).collect();
        let ((_, _, place), changes) =
            bracket(|_| Ok(Side::Heap), &all_heap, s.width, |x| x == Side::Gas).unwrap();
        assert_eq!((place, changes), (Place::Above, 0));
    }

    #[test]
    fn seeds_combine_into_a_mean_a_union_and_a_spread() {
        let e = combine(
            &[(20.0, 20.5, Place::Inside), (21.0, 21.5, Place::Inside)],
            1,
        );
        assert_eq!(e.f_hz, Some(20.75));
        assert_eq!((e.f_low_hz, e.f_high_hz), (20.0, 21.5));
        assert!((e.spread_hz - 0.5f64.sqrt() * 1.0).abs() < 1e-12);
        let none = combine(&[(55.0, 55.0, Place::Above), (55.0, 55.0, Place::Above)], 0);
        assert!(none.f_hz.is_none() && none.place == Place::Above);
    }
}
