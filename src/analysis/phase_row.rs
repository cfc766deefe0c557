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
