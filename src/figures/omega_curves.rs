//! Fig. 3: ω_t and ω_r against α at several f, with the sinusoid fits of `analysis::fit`.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Figure;
use crate::analysis::fit::fit_sine;
use crate::analysis::phase_row::PhaseRow;
use crate::analysis::state::FlowState;

pub(super) struct OmegaCurves<'a>(pub(super) &'a [PhaseRow]);

impl Figure for OmegaCurves<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        omega_curves(root, self.0)
    }
}

/// Frequencies drawn in Fig. 3: up to four, spread over those where at least a quarter of
/// the phase shifts roll (a few creeping points at 5 Hz do not make a roll).
pub fn fig3_frequencies(rows: &[PhaseRow]) -> Vec<f64> {
    let mut fs: Vec<f64> = rows.iter().map(|r| r.frequency_hz).collect();
    fs.sort_by(f64::total_cmp);
    fs.dedup();
    fs.retain(|&f| {
        let (n, rolling) = rows
            .iter()
            .filter(|r| r.frequency_hz == f)
            .fold((0, 0), |(n, k), r| {
                let roll = matches!(
                    r.state,
                    FlowState::ToroidalInward | FlowState::ToroidalOutward
                );
                (n + 1, k + roll as usize)
            });
        4 * rolling >= n
    });
    if fs.len() <= 4 {
        return fs;
    }
    (0..4).map(|k| fs[k * (fs.len() - 1) / 3]).collect()
}

/// Mean and standard error of one measure of a row.
pub(super) type Getter = fn(&PhaseRow) -> (f64, f64);

/// Fig. 3: ω_t and ω_r against α at several f, points with their errors (the replicas'
/// when the sweep has them, as the caller gives them: `analysis::replicas::pooled`; else
/// each run's block errors) and the fitted sinusoids (ω_r drawn ×3 to share the axis, as the paper scales its curves). What each mark is goes
/// in the caption: a legend in the panel would cover data.
pub(super) fn omega_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[PhaseRow],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    root.fill(&WHITE).map_err(err)?;
    let freqs = fig3_frequencies(rows);
    let errors = if rows.iter().all(|r| r.replicas.is_some_and(|x| x.count > 1)) {
        "the replicas' errors, pooled by regime"
    } else {
        "block errors"
    };
    // What each mark is, once over all panels: a caption per panel would not fit.
    let body = root
        .titled(
            &format!("ω_t (blue) and 3 ω_r (red) against α, ± {errors}; lines: sine fits"),
            ("sans-serif", 16),
        )
        .map_err(err)?;
    let panels = body.split_evenly((2, 2));
    for (k, panel) in panels.iter().enumerate() {
        let Some(&f) = freqs.get(k) else {
            continue;
        };
        let at_f: Vec<&PhaseRow> = rows.iter().filter(|r| r.frequency_hz == f).collect();
        let ymax = at_f
            .iter()
            .flat_map(|r| [r.omega_t.mean.abs(), 3.0 * r.omega_r.mean.abs()])
            .fold(0.5, f64::max)
            * 1.15;
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("f = {f:.2} Hz"), ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..360.0, -ymax..ymax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("α_xz (degrees)")
            .y_desc("rad/s")
            .x_labels(7)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        let series: [(RGBColor, f64, Getter); 2] = [
            (RGBColor(30, 90, 200), 1.0, |r| {
                (r.omega_t.mean, r.omega_t.stderr)
            }),
            (RGBColor(210, 50, 40), 3.0, |r| {
                (r.omega_r.mean, r.omega_r.stderr)
            }),
        ];
        for (color, scale, get) in series {
            chart
                .draw_series(at_f.iter().map(|r| {
                    let (y, e) = get(r);
                    ErrorBar::new_vertical(
                        r.alpha_deg,
                        scale * (y - e),
                        scale * y,
                        scale * (y + e),
                        color.filled(),
                        6,
                    )
                }))
                .map_err(err)?;
            let pts: Vec<_> = at_f
                .iter()
                .map(|r| {
                    let (y, e) = get(r);
                    (r.alpha_deg, y, e)
                })
                .collect();
            if let Ok(fit) = fit_sine(&pts) {
                chart
                    .draw_series(LineSeries::new(
                        (0..=360).map(|a| (a as f64, scale * fit.at(a as f64))),
                        color.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}
