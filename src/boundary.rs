//! Phase boundaries by bracketing and bisection instead of a grid (issue 17): for each
//! α, the heap → toroidal onset f_c(α) and the toroidal → gas crossover f_g(α).
//!
//! A *probe* is one run at (f, α) with one seed, labelled by the state classifier
//! (`analysis::state`: its 3σ test on ω_r with a floor, and the bed height for the gas).
//! The onset is where the label leaves "heap"; the crossover where it becomes "gas".
//! Each seed brackets each boundary on its own: the ends of `[f_min, f_max]` are probed
//! first (a boundary outside the range is reported as such), then the bracket is halved
//! at its midpoint until it is no wider than `width`. A seed's estimate is its bracket's
//! midpoint; the boundary is the mean over seeds, with the seeds' spread (their standard
//! deviation) and the union of their brackets. This assumes one crossing in the range per
//! seed (the label changes once): the grid of `docs/reproduction.md` has that shape at
//! every α; a non-monotone seed would show as a spread far beyond the width.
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
use crate::sweep::{Point, point_config, point_seed, run_in};

/// How a search runs: the frequency range, the final bracket width and the seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Search {
    pub f_min: f64,
    pub f_max: f64,
    /// Stop when a bracket is no wider than this (Hz).
    pub width: f64,
    pub seeds: u32,
}

impl Default for Search {
    fn default() -> Self {
        Search {
            f_min: 10.0,
            f_max: 55.0,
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
    events: u64,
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
        self.events += summary["events"].as_u64().unwrap_or(0);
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

/// One seed's bracket of the boundary where `past` first holds, inside `[lo, hi]`.
fn bisect(
    probes: &mut Probes,
    mut lo: f64,
    mut hi: f64,
    width: f64,
    past: impl Fn(Side) -> bool,
) -> Result<(f64, f64, Place)> {
    if past(probes.at(lo)?) {
        return Ok((lo, lo, Place::Below));
    }
    if !past(probes.at(hi)?) {
        return Ok((hi, hi, Place::Above));
    }
    while hi - lo > width {
        let mid = 0.5 * (lo + hi);
        if past(probes.at(mid)?) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo, hi, Place::Inside))
}

/// The seeds' brackets as one estimate.
fn combine(brackets: &[(f64, f64, Place)]) -> Estimate {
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
    }
}

/// Search both boundaries at `alpha` (probe folders under `out`).
pub fn search_alpha(base: &Config, s: &Search, alpha: f64, out: &Path) -> Result<Boundary> {
    let (mut onsets, mut gases) = (Vec::new(), Vec::new());
    let (mut runs, mut events) = (0, 0);
    for seed in 0..s.seeds {
        let mut probes = Probes {
            base,
            dir: out
                .join("probes")
                .join(format!("a{alpha:07.3}"))
                .join(format!("s{seed}")),
            alpha,
            seed,
            events: 0,
        };
        let onset = bisect(&mut probes, s.f_min, s.f_max, s.width, |x| x != Side::Heap)?;
        // The crossover lies above the onset: its search starts there.
        let gas_lo = if onset.2 == Place::Above {
            s.f_max
        } else {
            onset.1
        };
        let gas = bisect(&mut probes, gas_lo, s.f_max, s.width, |x| x == Side::Gas)?;
        onsets.push(onset);
        gases.push(gas);
        // Probes at the same frequency are one run (read back): count distinct folders.
        runs += std::fs::read_dir(&probes.dir)
            .map(|d| d.filter_map(|e| e.ok()).count() as u64)
            .unwrap_or(0);
        events += probes.events;
    }
    Ok(Boundary {
        alpha_deg: alpha,
        onset: combine(&onsets),
        gas: combine(&gases),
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
    if !(s.width > 0.0 && s.f_min < s.f_max && s.seeds > 0) {
        bail!(
            "a boundary search needs f_min < f_max, a positive width and a seed (got {} … {} Hz, \
             width {}, {} seeds)",
            s.f_min,
            s.f_max,
            s.width,
            s.seeds
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_atomic(&out.join("boundary.toml"), base.to_toml().as_bytes())?;
    let plan = Plan {
        search: *s,
        alphas: alphas.to_vec(),
    };
    crate::io::write_atomic(
        &out.join("boundary.json"),
        (serde_json::to_string_pretty(&plan)? + "\n").as_bytes(),
    )?;
    Ok(alphas.len())
}

fn read_plan(out: &Path) -> Result<(Config, Plan)> {
    let base = Config::load(Some(&out.join("boundary.toml")), &[]).with_context(|| {
        format!(
            "{} has no usable boundary.toml (run `panflow sweep boundary plan`)",
            out.display()
        )
    })?;
    let text = std::fs::read_to_string(out.join("boundary.json"))
        .with_context(|| format!("reading {}/boundary.json", out.display()))?;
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
gas_hz,gas_low_hz,gas_high_hz,gas_spread_hz,gas_place,runs,events";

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
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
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
            b.events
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
            if c.len() != 13 {
                bail!("a boundary.csv row with {} columns: {l}", c.len());
            }
            let x = |k: usize| -> Result<f64> {
                c[k].parse().with_context(|| format!("column {k} of {l}"))
            };
            let est = |k: usize| -> Result<Estimate> {
                Ok(Estimate {
                    f_hz: Some(x(k)?).filter(|v| v.is_finite()),
                    f_low_hz: x(k + 1)?,
                    f_high_hz: x(k + 2)?,
                    spread_hz: x(k + 3)?,
                    place: place(c[k + 4])?,
                })
            };
            Ok(Boundary {
                alpha_deg: x(0)?,
                onset: est(1)?,
                gas: est(6)?,
                runs: x(11)? as u64,
                events: x(12)? as u64,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_combine_into_a_mean_a_union_and_a_spread() {
        let e = combine(&[(20.0, 20.5, Place::Inside), (21.0, 21.5, Place::Inside)]);
        assert_eq!(e.f_hz, Some(20.75));
        assert_eq!((e.f_low_hz, e.f_high_hz), (20.0, 21.5));
        assert!((e.spread_hz - 0.5f64.sqrt() * 1.0).abs() < 1e-12);
        let none = combine(&[(55.0, 55.0, Place::Above), (55.0, 55.0, Place::Above)]);
        assert!(none.f_hz.is_none() && none.place == Place::Above);
    }
}
