//! One row of a sweep's `phase.csv`: a state point's circulation, bed height and label,
//! read from its `summary.json` (the table the phase-diagram analysis and the figures
//! work from).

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
}

pub const PHASE_HEADER: &str = "frequency_hz,alpha_deg,omega_t,omega_t_stderr,omega_r,omega_r_stderr,bed_height_over_sigma,bed_height_p95_over_sigma,layer_depth_over_sigma,state,tangential,events,wall_seconds";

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
    })
}

impl PhaseRow {
    /// A row read back from `phase.csv` (the inverse of [`PhaseRow::csv`]; the state and
    /// tangential label are classified anew, as [`phase_row`] does). Block counts are not
    /// in the table and read as 0.
    pub fn from_csv(line: &str) -> Result<PhaseRow> {
        let c: Vec<&str> = line.trim().split(',').collect();
        if c.len() != 13 {
            anyhow::bail!(
                "a phase.csv row has 13 columns, this one {}: {line}",
                c.len()
            );
        }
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
        Ok(PhaseRow {
            frequency_hz: x(0)?,
            alpha_deg: x(1)?,
            omega_t,
            omega_r,
            bed_height_over_sigma: mean,
            bed_height_p95_over_sigma: x(7)?,
            layer_depth_over_sigma: depth,
            state: classify(omega_r, mean / depth),
            tangential: tangential(omega_t),
            events: c[11]
                .parse()
                .with_context(|| format!("column 12 of `{line}`"))?,
            wall_seconds: x(12)?,
        })
    }

    pub fn csv(&self) -> String {
        format!(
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
        )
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
}
