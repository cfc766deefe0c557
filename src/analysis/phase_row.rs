//! One row of a sweep's `phase.csv`: a state point's circulation, bed height and label,
//! read from its `summary.json` (the table the phase-diagram analysis and the figures
//! work from), or combined from the rows of its independent runs (replicas): their mean,
//! the standard error from their spread, the mean block error beside it, and how many
//! agree on the state and on the tangential direction.

use anyhow::{Context, Result};
use serde_json::Value;

use super::state::{FlowState, classify, tangential};
use crate::observe::BlockStats;

/// One row of `phase.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseRow {
    pub frequency_hz: f64,
    pub alpha_deg: f64,
    pub omega_t: BlockStats,
    pub omega_r: BlockStats,
    pub bed_height_over_sigma: f64,
    pub bed_height_p95_over_sigma: f64,
    pub layer_depth_over_sigma: f64,
    pub state: FlowState,
    pub tangential: &'static str,
    pub events: u64,
    pub wall_seconds: f64,
    /// Whether the averaging span was steady (`summary.json`'s `drift`), where the run
    /// says; `None` in tables made before runs did.
    pub steadiness: Option<Steadiness>,
    /// For a point of several runs (`combine`): what the replicas' spread says. `None`
    /// for one run, whose errors are its block errors.
    pub replicas: Option<ReplicaStats>,
}

/// How steady a point's averaging span was: ω_t's and ω_r's change between the span's
/// halves in units of its error (`observe::Drift`), and whether both stayed within
/// `observe::blocks::STEADY_WITHIN` of them (for replicas: the fraction of runs that
/// did, and the drifts of the run that moved most).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steadiness {
    pub steady: f64,
    pub omega_t_drift_sigmas: f64,
    pub omega_r_drift_sigmas: f64,
}

/// What a point's replicas say beside their mean (the row's ω errors are then the
/// standard errors of the replicas' means, from their spread).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplicaStats {
    /// Runs combined.
    pub count: usize,
    /// The mean of the runs' own block errors of ω_t and ω_r.
    pub omega_t_block_stderr: f64,
    pub omega_r_block_stderr: f64,
    /// Fraction of the runs whose state is the row's (the most common one), and whose
    /// tangential direction is the row's.
    pub state_agreement: f64,
    pub tangential_agreement: f64,
}

impl ReplicaStats {
    /// Whether the replicas disagree on the state: the point is labelled mixed.
    pub fn mixed(&self) -> bool {
        self.state_agreement < 1.0
    }
}

pub const PHASE_HEADER: &str = "frequency_hz,alpha_deg,omega_t,omega_t_stderr,omega_r,omega_r_stderr,bed_height_over_sigma,bed_height_p95_over_sigma,layer_depth_over_sigma,state,tangential,events,wall_seconds";
/// The columns a table of runs that report their drift adds.
pub const STEADY_HEADER: &str = "steady,omega_t_drift_sigmas,omega_r_drift_sigmas";
/// The columns a table of replicated points adds: the runs, their mean block errors,
/// the agreements, and the label (the state, or `mixed` with the fraction that agrees).
pub const REPLICA_HEADER: &str =
    "replicas,omega_t_block_stderr,omega_r_block_stderr,state_agreement,tangential_agreement,label";
const PLAIN_COLUMNS: usize = 13;
const STEADY_COLUMNS: usize = 3;
const REPLICA_COLUMNS: usize = 6;

fn stats(v: &Value) -> Result<BlockStats> {
    let f = |k: &str| v[k].as_f64().with_context(|| format!("`{k}` missing"));
    Ok(BlockStats {
        mean: f("mean")?,
        stderr: f("stderr")?,
        blocks: v["blocks"].as_u64().unwrap_or(0) as usize,
    })
}

/// A row from a point's summary; the state is classified anew from the stored numbers
/// (`analysis::state`), so a changed classifier needs no rerun.
pub fn phase_row(s: &Value) -> Result<PhaseRow> {
    let f = |k: &str| s[k].as_f64().with_context(|| format!("`{k}` missing"));
    let omega_t = stats(&s["omega_t"])?;
    let omega_r = stats(&s["omega_r"])?;
    let p95 = f("bed_height_p95_over_sigma")?;
    let mean = f("bed_height_mean_over_sigma")?;
    let depth = f("layer_depth_over_sigma")?;
    Ok(PhaseRow {
        frequency_hz: f("frequency_hz")?,
        alpha_deg: f("alpha_deg")?,
        omega_t,
        omega_r,
        bed_height_over_sigma: mean,
        bed_height_p95_over_sigma: p95,
        layer_depth_over_sigma: depth,
        state: classify(omega_r, mean / depth),
        tangential: tangential(omega_t),
        events: s["events"].as_u64().unwrap_or(0),
        wall_seconds: f("wall_seconds")?,
        steadiness: steadiness(s),
        replicas: None,
    })
}

/// A run's steadiness from its summary (`None` before runs reported it).
fn steadiness(s: &Value) -> Option<Steadiness> {
    let sigmas = |q: &str| {
        let d = &s["drift"][q];
        match (d["change"].as_f64(), d["stderr"].as_f64()) {
            (Some(c), Some(e)) => c / e,
            // Too few blocks for a verdict.
            _ => f64::NAN,
        }
    };
    Some(Steadiness {
        steady: if s["steady"].as_bool()? { 1.0 } else { 0.0 },
        omega_t_drift_sigmas: sigmas("omega_t"),
        omega_r_drift_sigmas: sigmas("omega_r"),
    })
}

/// The most common of `labels` (ties to the first in `order`) and the fraction that is it.
fn majority<T: PartialEq + Copy>(labels: &[T], order: &[T]) -> (T, f64) {
    let count = |x: T| labels.iter().filter(|&&y| y == x).count();
    let best = order
        .iter()
        .copied()
        .max_by_key(|&x| {
            (
                count(x),
                std::cmp::Reverse(order.iter().position(|&y| y == x)),
            )
        })
        .expect("an order of labels");
    (best, count(best) as f64 / labels.len() as f64)
}

/// One point's row from the rows of its runs (the replicas of one (f, α), any order):
/// ω's mean and standard error over the replicas' means (`BlockStats::from_blocks`:
/// the spread over √K), the bed heights' means, the events and wall time summed, the
/// most common state and tangential direction with the fraction of runs that agree.
/// A point of one finished run (its other replicas still to come) keeps that run's
/// block errors as its errors, there being no spread yet.
pub fn combine(runs: &[PhaseRow]) -> PhaseRow {
    assert!(!runs.is_empty(), "a point with no runs");
    let k = runs.len() as f64;
    let over = |get: fn(&PhaseRow) -> BlockStats| match runs {
        [one] => BlockStats {
            blocks: 1,
            ..get(one)
        },
        _ => BlockStats::from_blocks(&runs.iter().map(|r| get(r).mean).collect::<Vec<_>>()),
    };
    let mean = |get: fn(&PhaseRow) -> f64| runs.iter().map(get).sum::<f64>() / k;
    let states: Vec<FlowState> = runs.iter().map(|r| r.state).collect();
    let (state, state_agreement) = majority(&states, &FlowState::ALL);
    let directions: Vec<&'static str> = runs.iter().map(|r| r.tangential).collect();
    let (tangential, tangential_agreement) = majority(&directions, &["against", "with", "none"]);
    PhaseRow {
        frequency_hz: runs[0].frequency_hz,
        alpha_deg: runs[0].alpha_deg,
        omega_t: over(|r| r.omega_t),
        omega_r: over(|r| r.omega_r),
        bed_height_over_sigma: mean(|r| r.bed_height_over_sigma),
        bed_height_p95_over_sigma: mean(|r| r.bed_height_p95_over_sigma),
        layer_depth_over_sigma: mean(|r| r.layer_depth_over_sigma),
        state,
        tangential,
        events: runs.iter().map(|r| r.events).sum(),
        wall_seconds: runs.iter().map(|r| r.wall_seconds).sum(),
        steadiness: steadiness_of(runs),
        replicas: Some(ReplicaStats {
            count: runs.len(),
            omega_t_block_stderr: mean(|r| r.omega_t.stderr),
            omega_r_block_stderr: mean(|r| r.omega_r.stderr),
            state_agreement,
            tangential_agreement,
        }),
    }
}

/// The replicas' steadiness: of the runs that report it (a grid's replica 0 taken from
/// an older table may not), the fraction that were steady, and the drifts of the one
/// whose larger drift is largest; `None` when none does.
fn steadiness_of(runs: &[PhaseRow]) -> Option<Steadiness> {
    let all: Vec<Steadiness> = runs
        .iter()
        .filter_map(|r| r.steadiness)
        .filter(|s| s.steady.is_finite())
        .collect();
    let worst = |s: &Steadiness| {
        s.omega_t_drift_sigmas
            .abs()
            .max(s.omega_r_drift_sigmas.abs())
    };
    let most = all
        .iter()
        .copied()
        .max_by(|a, b| worst(a).total_cmp(&worst(b)))?;
    Some(Steadiness {
        steady: all.iter().map(|s| s.steady).sum::<f64>() / all.len() as f64,
        ..most
    })
}

impl PhaseRow {
    /// A row read back from `phase.csv` (the inverse of [`PhaseRow::csv`]; a single
    /// run's state and tangential label are classified anew, as [`phase_row`] does; a
    /// replicated point's are its runs', as written). Block counts are not in the table
    /// and read as 0.
    pub fn from_csv(line: &str) -> Result<PhaseRow> {
        let c: Vec<&str> = line.trim().split(',').collect();
        let extra = c.len().checked_sub(PLAIN_COLUMNS);
        let (steady, replicated) = match extra.unwrap_or(usize::MAX) {
            0 => (false, false),
            STEADY_COLUMNS => (true, false),
            REPLICA_COLUMNS => (false, true),
            e if e == STEADY_COLUMNS + REPLICA_COLUMNS => (true, true),
            _ => anyhow::bail!(
                "a phase.csv row has {PLAIN_COLUMNS} columns (and {STEADY_COLUMNS} with the \
                 drift, {REPLICA_COLUMNS} with replicas), this one {}: {line}",
                c.len()
            ),
        };
        let x = |k: usize| -> Result<f64> {
            c[k].parse()
                .with_context(|| format!("column {} of `{line}`", k + 1))
        };
        let stats = |k: usize| -> Result<BlockStats> {
            Ok(BlockStats {
                mean: x(k)?,
                stderr: x(k + 1)?,
                blocks: 0,
            })
        };
        let (omega_t, omega_r) = (stats(2)?, stats(4)?);
        let (mean, depth) = (x(6)?, x(8)?);
        let steadiness = if steady {
            Some(Steadiness {
                steady: x(13)?,
                omega_t_drift_sigmas: x(14)?,
                omega_r_drift_sigmas: x(15)?,
            })
        } else {
            None
        };
        let at = if steady { 16 } else { 13 };
        let replicas = if replicated {
            Some(ReplicaStats {
                count: c[at]
                    .parse()
                    .with_context(|| format!("column {} of `{line}`", at + 1))?,
                omega_t_block_stderr: x(at + 1)?,
                omega_r_block_stderr: x(at + 2)?,
                state_agreement: x(at + 3)?,
                tangential_agreement: x(at + 4)?,
            })
        } else {
            None
        };
        let (state, tangential) = match replicas {
            None => (classify(omega_r, mean / depth), tangential(omega_t)),
            Some(_) => (
                FlowState::from_name(c[9])
                    .with_context(|| format!("state `{}` in `{line}`", c[9]))?,
                ["against", "with", "none"]
                    .into_iter()
                    .find(|&d| d == c[10])
                    .with_context(|| format!("tangential `{}` in `{line}`", c[10]))?,
            ),
        };
        Ok(PhaseRow {
            frequency_hz: x(0)?,
            alpha_deg: x(1)?,
            omega_t,
            omega_r,
            bed_height_over_sigma: mean,
            bed_height_p95_over_sigma: x(7)?,
            layer_depth_over_sigma: depth,
            state,
            tangential,
            events: c[11]
                .parse()
                .with_context(|| format!("column 12 of `{line}`"))?,
            wall_seconds: x(12)?,
            steadiness,
            replicas,
        })
    }

    /// The point's label: its state, or `mixed` with the fraction of replicas that agree
    /// on the most common state (named).
    pub fn label(&self) -> String {
        match self.replicas {
            Some(r) if r.mixed() => format!(
                "mixed {:.0}% {}",
                100.0 * r.state_agreement,
                self.state.name()
            ),
            _ => self.state.name().to_string(),
        }
    }

    /// The row as a line of `phase.csv`: the plain columns, then the drift's and the
    /// replicas' where the row has them (see [`PhaseRow::header`]).
    pub fn csv(&self) -> String {
        let mut line = format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.frequency_hz,
            self.alpha_deg,
            self.omega_t.mean,
            self.omega_t.stderr,
            self.omega_r.mean,
            self.omega_r.stderr,
            self.bed_height_over_sigma,
            self.bed_height_p95_over_sigma,
            self.layer_depth_over_sigma,
            self.state.name(),
            self.tangential,
            self.events,
            self.wall_seconds
        );
        if let Some(d) = self.steadiness {
            line += &format!(
                ",{},{},{}",
                d.steady, d.omega_t_drift_sigmas, d.omega_r_drift_sigmas
            );
        }
        if let Some(r) = self.replicas {
            line += &format!(
                ",{},{},{},{},{},{}",
                r.count,
                r.omega_t_block_stderr,
                r.omega_r_block_stderr,
                r.state_agreement,
                r.tangential_agreement,
                self.label()
            );
        }
        line
    }

    /// The header of a table of rows shaped like this one.
    pub fn header(&self) -> String {
        let mut h = PHASE_HEADER.to_string();
        if self.steadiness.is_some() {
            h += &format!(",{STEADY_HEADER}");
        }
        if self.replicas.is_some() {
            h += &format!(",{REPLICA_HEADER}");
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_reads_back_from_its_csv_line_bit_for_bit() {
        let text = include_str!("../../docs/data/phase.csv");
        let lines: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(lines.len(), 300);
        for line in lines {
            let row = PhaseRow::from_csv(line).unwrap();
            // Written back, the same text: every float round-trips, and the state the
            // classifier gives from the stored numbers is the one the grid recorded.
            assert_eq!(row.csv(), line);
        }
        let e = PhaseRow::from_csv("1,2,3").unwrap_err().to_string();
        assert!(e.contains("13 columns"), "{e}");
    }

    fn run(omega_t: f64, omega_r: f64, stderr: f64, state: FlowState) -> PhaseRow {
        let b = |mean| BlockStats {
            mean,
            stderr,
            blocks: 20,
        };
        PhaseRow {
            frequency_hz: 25.5,
            alpha_deg: 144.0,
            omega_t: b(omega_t),
            omega_r: b(omega_r),
            bed_height_over_sigma: 3.0,
            bed_height_p95_over_sigma: 5.0,
            layer_depth_over_sigma: 2.0,
            state,
            tangential: tangential(b(omega_t)),
            events: 10,
            wall_seconds: 1.0,
            steadiness: Some(Steadiness {
                steady: if omega_r > 0.035 { 0.0 } else { 1.0 },
                omega_t_drift_sigmas: 0.5,
                omega_r_drift_sigmas: -100.0 * omega_r,
            }),
            replicas: None,
        }
    }

    /// Synthetic replicas of known spread: the row's error is the spread of their means
    /// over √K (not their block errors), the block error is kept beside it, and a point
    /// whose replicas disagree is mixed, with the fraction, and reads back as written.
    #[test]
    fn replicas_combine_to_their_spread_and_agreement() {
        let means = [-0.30, -0.20, -0.25, -0.35];
        let runs: Vec<PhaseRow> = means
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let state = if k == 3 {
                    FlowState::Heap
                } else {
                    FlowState::ToroidalOutward
                };
                run(m, 0.01 * (k as f64 + 1.0), 0.01, state)
            })
            .collect();
        let row = combine(&runs);
        let mean = -0.275;
        let sd = (means.iter().map(|m| (m - mean) * (m - mean)).sum::<f64>() / 3.0).sqrt();
        assert!((row.omega_t.mean - mean).abs() < 1e-15);
        assert!(
            (row.omega_t.stderr - sd / 2.0).abs() < 1e-15,
            "{}",
            row.omega_t.stderr
        );
        let r = row.replicas.unwrap();
        assert_eq!(r.count, 4);
        assert_eq!(r.omega_t_block_stderr, 0.01);
        assert_eq!(
            (row.state, r.state_agreement),
            (FlowState::ToroidalOutward, 0.75)
        );
        assert_eq!((row.tangential, r.tangential_agreement), ("against", 1.0));
        assert!(r.mixed());
        assert_eq!(row.label(), "mixed 75% toroidal-outward");
        assert_eq!((row.events, row.wall_seconds), (40, 4.0));
        // One of four was not steady; the drifts are the run's that moved most.
        let d = row.steadiness.unwrap();
        assert_eq!((d.steady, d.omega_r_drift_sigmas), (0.75, -4.0));
        // A single run's row with its drift reads back with it (16 columns).
        let line = runs[3].csv();
        assert_eq!(line.split(',').count(), 16);
        assert_eq!(
            PhaseRow::from_csv(&line).unwrap().steadiness,
            runs[3].steadiness
        );
        assert!(runs[3].header().ends_with(STEADY_HEADER));
        let back = PhaseRow::from_csv(&row.csv()).unwrap();
        assert_eq!(back.csv(), row.csv());
        assert_eq!(back.state, row.state);
        // One run keeps its block errors, and agrees with itself.
        let one = combine(&runs[..1]);
        assert_eq!(
            (one.omega_t, one.omega_r.stderr),
            (
                BlockStats {
                    blocks: 1,
                    ..runs[0].omega_t
                },
                0.01
            )
        );
        assert_eq!(one.replicas.unwrap().state_agreement, 1.0);
        // Agreeing replicas are not mixed.
        let same = combine(&runs[..3]);
        assert!(!same.replicas.unwrap().mixed());
        assert_eq!(same.label(), "toroidal-outward");
    }
}
