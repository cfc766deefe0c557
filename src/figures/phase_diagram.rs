//! Figs. 4 and 7: the phase diagram in the f–α plane (heap, toroidal inward and outward,
//! gas; with or against the pan's rotation), the boundaries found by bisection over it,
//! and Eq. 16's model.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::Figure;
use crate::analysis::phase_row::PhaseRow;
use crate::analysis::state::FlowState;
use crate::boundary::{Boundary, Estimate};

/// The model's onset curve: a colour of its own, apart from the bisected onset's black.
const MODEL: RGBColor = RGBColor(230, 120, 0);

/// Eq. 16's model to draw over a diagram (Fig. 7): its constant, with its error where it
/// was fitted, and where the constant came from.
#[derive(Clone, Copy)]
pub(super) struct Model {
    pub(super) k_hz: f64,
    pub(super) k_err_hz: Option<f64>,
    pub(super) source: &'static str,
}

/// Grid rows, the boundaries found by bisection (`boundary.csv`) and the model, each
/// optional.
pub(super) struct PhaseDiagram<'a> {
    pub(super) rows: &'a [PhaseRow],
    pub(super) boundary: &'a [Boundary],
    pub(super) model: Option<Model>,
}

impl Figure for PhaseDiagram<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        phase_diagram(root, self)
    }
}

pub(super) fn state_style(s: FlowState) -> (RGBColor, &'static str) {
    match s {
        FlowState::Heap => (RGBColor(120, 120, 120), "heap"),
        FlowState::ToroidalInward => (RGBColor(30, 90, 200), "toroidal, inward"),
        FlowState::ToroidalOutward => (RGBColor(210, 50, 40), "toroidal, outward"),
        FlowState::Gas => (RGBColor(40, 160, 60), "gas"),
    }
}

/// Fig. 4: one marker per state point, coloured by state; filled when the tangential
/// flow runs against the pan's rotation, open when with it, a cross when neither.
pub(super) fn phase_diagram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &PhaseDiagram,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (rows, model) = (d.rows, d.model);
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    root.fill(&WHITE).map_err(err)?;
    let ends = d.boundary.iter().flat_map(|b| {
        [b.onset, b.gas]
            .into_iter()
            .flat_map(|e| [e.f_low_hz, e.f_high_hz])
    });
    let freqs = || rows.iter().map(|r| r.frequency_hz).chain(ends.clone());
    let fmax = freqs().fold(0.0, f64::max) + 3.0;
    let fmin = (freqs().fold(f64::INFINITY, f64::min) - 3.0).max(0.0);
    let caption = match model {
        None if rows.is_empty() => "Phase boundaries by bisection (Fig. 4)".to_string(),
        None => "Phase diagram (Fig. 4): filled = tangential flow against the pan, open = with it"
            .to_string(),
        Some(Model {
            k_hz,
            k_err_hz: Some(e),
            source,
        }) => format!("Model (Fig. 7, Eq. 16): K = {k_hz:.2} ± {e:.2} Hz fitted to {source}"),
        Some(Model { k_hz, source, .. }) => {
            format!("Model (Fig. 7, Eq. 16): K = {k_hz:.1} Hz, the {source}")
        }
    };
    // The legend goes to the right of the axes, never over the data.
    let (plot, side) = root.split_horizontally(root.dim_in_pixel().0 - LEGEND_WIDTH);
    let mut chart = ChartBuilder::on(&plot)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-10.0..370.0, fmin..fmax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("phase shift α_xz (degrees)")
        .y_desc("frequency f (Hz)")
        .x_labels(10)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    let mixed = |r: &PhaseRow| r.replicas.is_some_and(|x| x.mixed());
    for state in FlowState::ALL {
        let (color, name) = state_style(state);
        let pts: Vec<&PhaseRow> = rows
            .iter()
            .filter(|r| r.state == state && !mixed(r))
            .collect();
        chart
            .draw_series(pts.iter().map(|r| {
                let at = (r.alpha_deg, r.frequency_hz);
                let style = match r.tangential {
                    "against" => color.filled(),
                    "with" => color.stroke_width(2),
                    _ => color.stroke_width(1),
                };
                EmptyElement::at(at) + Circle::new((0, 0), 7, style)
            }))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| Circle::new((x, y), 6, color.filled()));
    }
    // Points whose replicas disagree on the state: not any one replica's colour.
    let disputed: Vec<&PhaseRow> = rows.iter().filter(|r| mixed(r)).collect();
    if !disputed.is_empty() {
        let ink = RGBColor(150, 60, 170);
        chart
            .draw_series(disputed.iter().map(|r| {
                let at = (r.alpha_deg, r.frequency_hz);
                EmptyElement::at(at) + Cross::new((0, 0), 7, ink.stroke_width(2))
            }))
            .map_err(err)?
            .label("mixed (replicas disagree)")
            .legend(move |(x, y)| Cross::new((x, y), 6, ink.stroke_width(2)));
    }
    // The tangential reversal lines (open circles joined, as in the paper's Fig. 4): one
    // line for the crossings to "with", one for those to "against"; a line is broken where
    // it wraps through 0°/360°.
    let reversals = crate::analysis::phase::tangential_reversals(rows);
    for pick in [0usize, 1] {
        let pts: Vec<(f64, f64)> = reversals
            .iter()
            .flat_map(|(f, up, down)| {
                let side = if pick == 0 { up } else { down };
                side.iter().map(move |&a| (a, *f))
            })
            .collect();
        let mut segment: Vec<(f64, f64)> = Vec::new();
        let mut segments = Vec::new();
        for p in pts {
            if segment
                .last()
                .is_some_and(|q: &(f64, f64)| (q.0 - p.0).abs() > 90.0)
            {
                segments.push(std::mem::take(&mut segment));
            }
            segment.push(p);
        }
        segments.push(segment);
        for seg in segments.into_iter().filter(|s| !s.is_empty()) {
            chart
                .draw_series(LineSeries::new(seg.clone(), BLACK.stroke_width(1)))
                .map_err(err)?;
            chart
                .draw_series(
                    seg.iter()
                        .map(|&p| Circle::new(p, 3, BLACK.stroke_width(1))),
                )
                .map_err(err)?;
        }
    }
    boundary_overlay(&mut chart, d.boundary)?;
    if let Some(Model { k_hz, .. }) = model {
        // Onset of the roll (solid) and the tangential reversals at α = 0°, 180°, 360°
        // where v_p,t = −A_c ω sin α changes sign (dotted).
        let curve: Vec<(f64, f64)> = (0..=3600)
            .map(|k| k as f64 * 0.1)
            .map(|a| (a, crate::analysis::phase::model_onset(k_hz, a)))
            .collect();
        for part in curve.split(|p| p.1 > fmax) {
            if part.len() > 1 {
                chart
                    .draw_series(LineSeries::new(part.to_vec(), MODEL.stroke_width(3)))
                    .map_err(err)?;
            }
        }
        for a in [0.0, 180.0, 360.0] {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(a, fmin), (a, fmax)],
                    6,
                    4,
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?;
        }
    }
    // The legend, beside the axes: every kind of mark the diagram draws.
    let mut entries: Vec<(Mark, &str)> = FlowState::ALL
        .iter()
        .map(|&st| {
            let (color, name) = state_style(st);
            (Mark::Dot(color), name)
        })
        .collect();
    entries.push((Mark::Ring(BLACK), "open: flow with the pan"));
    if rows.iter().any(mixed) {
        entries.push((
            Mark::Cross(RGBColor(150, 60, 170)),
            "mixed (replicas disagree)",
        ));
    }
    if !reversals.is_empty() {
        entries.push((Mark::Line(BLACK, 1), "tangential reversal"));
    }
    if d.boundary.iter().any(|b| b.onset.f_hz.is_some()) {
        entries.push((Mark::Line(BLACK, 2), "onset f_c by bisection"));
    }
    if d.boundary.iter().any(|b| b.gas.f_hz.is_some()) {
        entries.push((
            Mark::Line(RGBColor(0, 110, 40), 2),
            "gas crossover by bisection",
        ));
    }
    if model.is_some() {
        entries.push((Mark::Line(MODEL, 3), "model onset (Eq. 16)"));
        entries.push((Mark::Dashed(BLACK), "model ω_t reversal"));
    }
    for (k, (mark, name)) in entries.iter().enumerate() {
        let y = 60 + 26 * k as i32;
        match *mark {
            Mark::Dot(c) => side.draw(&Circle::new((16, y), 6, c.filled())),
            Mark::Ring(c) => side.draw(&Circle::new((16, y), 6, c.stroke_width(2))),
            Mark::Cross(c) => side.draw(&Cross::new((16, y), 6, c.stroke_width(2))),
            Mark::Line(c, w) => {
                side.draw(&PathElement::new(vec![(6, y), (26, y)], c.stroke_width(w)))
            }
            Mark::Dashed(c) => side
                .draw(&PathElement::new(vec![(6, y), (12, y)], c.stroke_width(2)))
                .and_then(|_| {
                    side.draw(&PathElement::new(vec![(18, y), (24, y)], c.stroke_width(2)))
                }),
        }
        .map_err(err)?;
        side.draw(&Text::new(*name, (34, y - 8), ("sans-serif", 15)))
            .map_err(err)?;
    }
    Ok(())
}

/// A legend's mark: a filled or open circle, a cross, a line of a width, a dashed line.
#[derive(Clone, Copy)]
enum Mark {
    Dot(RGBColor),
    Ring(RGBColor),
    Cross(RGBColor),
    Line(RGBColor, u32),
    Dashed(RGBColor),
}

/// Pixels right of the axes kept for the legend.
const LEGEND_WIDTH: u32 = 215;

/// The boundaries of a bisection search over a diagram: each estimate inside the range as
/// a marker with its bracket (the union of the seeds' brackets) as an error bar, the
/// onset's joined by a line, the crossover's by a dashed one.
pub(super) fn boundary_overlay<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    boundary: &[Boundary],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    type Pick = fn(&Boundary) -> Estimate;
    let kinds: [(&str, RGBColor, Pick); 2] = [
        ("onset f_c by bisection", BLACK, |b| b.onset),
        ("gas crossover by bisection", RGBColor(0, 110, 40), |b| {
            b.gas
        }),
    ];
    for (name, color, pick) in kinds {
        let pts: Vec<(f64, Estimate)> = boundary
            .iter()
            .filter_map(|b| pick(b).f_hz.map(|_| (b.alpha_deg, pick(b))))
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(pts.iter().map(|(a, e)| {
                ErrorBar::new_vertical(
                    *a,
                    e.f_low_hz,
                    e.f_hz.unwrap_or(e.f_low_hz),
                    e.f_high_hz,
                    color.stroke_width(2),
                    10,
                )
            }))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x - 8, y), (x + 8, y)], color.stroke_width(2))
            });
        // A line is broken where a boundary lies outside the range (no estimate there).
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for b in boundary {
            match pick(b).f_hz {
                Some(f) => segments
                    .last_mut()
                    .expect("one at least")
                    .push((b.alpha_deg, f)),
                None => segments.push(Vec::new()),
            }
        }
        for seg in segments.iter().filter(|s| s.len() > 1) {
            if name.starts_with("gas") {
                chart
                    .draw_series(DashedLineSeries::new(
                        seg.to_vec(),
                        8,
                        5,
                        color.stroke_width(2),
                    ))
                    .map_err(err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(seg.to_vec(), color.stroke_width(2)))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Eq. 16 fitted to the onsets of a bisection search; each point weighs by its bracket,
/// read as a uniform distribution over the union of the seeds' brackets (σ = width/√12),
/// so that both the resolution and the seeds' disagreement count.
pub fn model_fit_of(boundary: &[Boundary]) -> Option<crate::analysis::phase::ModelFit> {
    let pts: Vec<(f64, f64, f64)> = boundary
        .iter()
        .filter_map(|b| {
            let e = b.onset;
            e.f_hz
                .map(|f| (b.alpha_deg, f, (e.f_high_hz - e.f_low_hz) / 12f64.sqrt()))
        })
        .collect();
    crate::analysis::phase::fit_model_constant(&pts)
}
