//! Figures of the paper from sweep outputs, as PNG and SVG (plotters; the text font is
//! embedded, so no system font library is needed).
//!
//! - Fig. 3: ω_t and ω_r against α at several f, with the sinusoid fits of
//!   `analysis::fit`.
//! - Fig. 4: the phase diagram in the f–α plane: heap, toroidal inward/outward and gas
//!   domains, and where the tangential flow runs with or against the pan's rotation.
//! - Figs. 2 and 5 (velocity fields of a run with `run.field_snapshots`) and Fig. 6 (the
//!   momentum map of a run with `run.bottom_map`).

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::analysis::fit::fit_sine;
use crate::analysis::phase_row::PhaseRow;
use crate::analysis::state::FlowState;
use crate::boundary::{Boundary, Estimate};

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| ())
            .expect("the embedded DejaVu Sans is a valid font");
    });
}

const SIZE: (u32, u32) = (960, 720);

/// A figure drawable on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draw `fig` into `stem.png` and `stem.svg`.
fn both(stem: &Path, fig: &impl Figure) -> Result<Vec<PathBuf>> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        fig.draw(&root)?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        fig.draw(&root)?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(vec![png, svg])
}

/// Eq. 16's model to draw over a diagram (Fig. 7): its constant, with its error where it
/// was fitted, and where the constant came from.
#[derive(Clone, Copy)]
struct Model {
    k_hz: f64,
    k_err_hz: Option<f64>,
    source: &'static str,
}

/// Grid rows, the boundaries found by bisection (`boundary.csv`) and the model, each
/// optional.
struct PhaseDiagram<'a> {
    rows: &'a [PhaseRow],
    boundary: &'a [Boundary],
    model: Option<Model>,
}
struct OmegaCurves<'a>(&'a [PhaseRow]);

impl Figure for PhaseDiagram<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        phase_diagram(root, self)
    }
}

impl Figure for OmegaCurves<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        omega_curves(root, self.0)
    }
}

/// The series legend every figure uses: a framed, nearly opaque box.
fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    background: RGBAColor,
    font: u32,
    position: SeriesLabelPosition,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(background)
        .border_style(BLACK)
        .label_font(("sans-serif", font))
        .position(position)
        .draw()
        .map_err(|e| anyhow!("{e:?}"))
}

fn state_style(s: FlowState) -> (RGBColor, &'static str) {
    match s {
        FlowState::Heap => (RGBColor(120, 120, 120), "heap"),
        FlowState::ToroidalInward => (RGBColor(30, 90, 200), "toroidal, inward"),
        FlowState::ToroidalOutward => (RGBColor(210, 50, 40), "toroidal, outward"),
        FlowState::Gas => (RGBColor(40, 160, 60), "gas"),
    }
}

/// Fig. 4: one marker per state point, coloured by state; filled when the tangential
/// flow runs against the pan's rotation, open when with it, a cross when neither.
fn phase_diagram<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PhaseDiagram) -> Result<()>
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
    let mut chart = ChartBuilder::on(root)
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
    for state in [
        FlowState::Heap,
        FlowState::ToroidalInward,
        FlowState::ToroidalOutward,
        FlowState::Gas,
    ] {
        let (color, name) = state_style(state);
        let pts: Vec<&PhaseRow> = rows.iter().filter(|r| r.state == state).collect();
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
                    .draw_series(LineSeries::new(part.to_vec(), BLACK.stroke_width(3)))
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
    legend(
        &mut chart,
        WHITE.mix(0.85),
        16,
        SeriesLabelPosition::UpperRight,
    )?;
    Ok(())
}

/// The boundaries of a bisection search over a diagram: each estimate inside the range as
/// a marker with its bracket (the union of the seeds' brackets) as an error bar, the
/// onset's joined by a line, the crossover's by a dashed one.
fn boundary_overlay<'a, DB: DrawingBackend + 'a>(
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
type Getter = fn(&PhaseRow) -> (f64, f64);

/// Fig. 3: ω_t and ω_r against α at several f, points with block errors and the fitted
/// sinusoids (ω_r drawn ×3 to share the axis, as the paper scales its curves).
fn omega_curves<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rows: &[PhaseRow]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    root.fill(&WHITE).map_err(err)?;
    let freqs = fig3_frequencies(rows);
    let panels = root.split_evenly((2, 2));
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
            .caption(format!("f = {f:.2} Hz"), ("sans-serif", 18))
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
        let series: [(&str, RGBColor, f64, Getter); 2] = [
            ("ω_t", RGBColor(30, 90, 200), 1.0, |r| {
                (r.omega_t.mean, r.omega_t.stderr)
            }),
            ("3 ω_r", RGBColor(210, 50, 40), 3.0, |r| {
                (r.omega_r.mean, r.omega_r.stderr)
            }),
        ];
        for (name, color, scale, get) in series {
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
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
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
        legend(
            &mut chart,
            WHITE.mix(0.85),
            13,
            SeriesLabelPosition::MiddleRight,
        )?;
    }
    Ok(())
}

/// One arrow field: cells `(x, y, vx, vy)` in metres and m/s, drawn in units of σ.
struct Quiver<'a> {
    title: String,
    x_desc: &'static str,
    y_desc: &'static str,
    sigma: f64,
    cells: &'a [[f64; 4]],
}

impl Figure for Quiver<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
        root.fill(&WHITE).map_err(err)?;
        let s = self.sigma;
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let mut vmax: f64 = 0.0;
        for c in self.cells {
            x0 = x0.min(c[0] / s);
            x1 = x1.max(c[0] / s);
            y0 = y0.min(c[1] / s);
            y1 = y1.max(c[1] / s);
            vmax = vmax.max(c[2].hypot(c[3]));
        }
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{} (longest arrow {:.3} m/s)", self.title, vmax),
                ("sans-serif", 18),
            )
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((x0 - 1.0)..(x1 + 1.0), (y0 - 1.0)..(y1 + 1.0))
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.x_desc)
            .y_desc(self.y_desc)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        // The longest arrow spans 1.4 cells.
        let k = if vmax > 0.0 { 1.4 / vmax } else { 0.0 };
        let color = RGBColor(30, 60, 160);
        chart
            .draw_series(self.cells.iter().flat_map(|c| {
                let (x, y) = (c[0] / s, c[1] / s);
                let (dx, dy) = (c[2] * k, c[3] * k);
                let (tx, ty) = (x + dx, y + dy);
                // Arrow head: two short strokes back from the tip at ±25°.
                let (len, ang) = (dx.hypot(dy), dy.atan2(dx));
                let h = 0.3 * len;
                let head = |a: f64| (tx - h * (ang + a).cos(), ty - h * (ang + a).sin());
                [
                    PathElement::new(vec![(x, y), (tx, ty)], color.stroke_width(1)),
                    PathElement::new(
                        vec![head(0.45), (tx, ty), head(-0.45)],
                        color.stroke_width(1),
                    ),
                ]
            }))
            .map_err(err)?;
        Ok(())
    }
}

/// Fig. 6: momentum given to the bottom per σ² per second in the frame rotating with ωt
/// (ωt along +x), with the measured direction θ₀ of the zone of contact and Eq. 11's.
struct BottomMapFigure<'a> {
    sigma: f64,
    cells: &'a [[f64; 3]],
    theta0: f64,
    theta0_eq11: f64,
    alpha: f64,
}

impl Figure for BottomMapFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
        root.fill(&WHITE).map_err(err)?;
        let s = self.sigma;
        let r = self
            .cells
            .iter()
            .map(|c| c[0].hypot(c[1]) / s)
            .fold(0.0, f64::max)
            + 1.0;
        let vmax = self.cells.iter().map(|c| c[2]).fold(0.0, f64::max);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Momentum to the bottom, frame rotating with ωt (along +x), α = {:.0}°: θ₀ = {:.0}° (Eq. 11: {:.0}°)",
                    self.alpha, self.theta0, self.theta0_eq11
                ),
                ("sans-serif", 16),
            )
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-r..r, -r..r)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x / σ")
            .y_desc("y / σ")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(self.cells.iter().map(|c| {
                let (x, y) = (c[0] / s, c[1] / s);
                let v = if vmax > 0.0 { c[2] / vmax } else { 0.0 };
                Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    ViridisRGB::get_color(v).filled(),
                )
            }))
            .map_err(err)?;
        // n: the horizontal projection of the pan normal, where the bottom is lowest
        // (at ωt − α in the lab, −α here); −n where it is highest.
        let n_deg = -self.alpha;
        for (deg, color, name) in [
            (self.theta0, RED, "θ₀ measured"),
            (self.theta0_eq11, WHITE, "θ₀ of Eq. 11"),
            (0.0, BLACK, "ωt"),
            (n_deg, MAGENTA, "n"),
            (n_deg + 180.0, CYAN, "−n"),
        ] {
            let a = deg.to_radians();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, 0.0), (0.95 * r * a.cos(), 0.95 * r * a.sin())],
                    color.stroke_width(3),
                )))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
        }
        // v_p: the bottom's horizontal velocity A_c ω (−sin ωt, cos ωt), along +y here,
        // drawn at the zone of contact.
        let t0 = self.theta0.to_radians();
        let (px, py) = (0.6 * r * t0.cos(), 0.6 * r * t0.sin());
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (px, py),
                    (px, py + 0.3 * r),
                    (px - 0.04 * r, py + 0.24 * r),
                    (px, py + 0.3 * r),
                    (px + 0.04 * r, py + 0.24 * r),
                ],
                RGBColor(255, 140, 0).stroke_width(3),
            )))
            .map_err(err)?
            .label("v_p (pushing velocity)")
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(255, 140, 0).stroke_width(3),
                )
            });
        legend(
            &mut chart,
            RGBColor(200, 200, 200).mix(0.9),
            14,
            SeriesLabelPosition::MiddleRight,
        )?;
        Ok(())
    }
}

fn rows_of<const K: usize>(v: &serde_json::Value) -> Vec<[f64; K]> {
    v["cells"]
        .as_array()
        .map(|cells| {
            cells
                .iter()
                .filter_map(|c| {
                    let mut out = [0.0; K];
                    for (k, o) in out.iter_mut().enumerate() {
                        *o = c.get(k)?.as_f64()?;
                    }
                    Some(out)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Draw the maps a single run wrote (velocity fields, bottom map) into `dir/figures`.
pub fn draw_run_figures(dir: &Path) -> Result<Vec<PathBuf>> {
    let read = |name: &str| -> Result<Option<serde_json::Value>> {
        let p = dir.join(name);
        if !p.exists() {
            return Ok(None);
        }
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        Ok(Some(serde_json::from_str(&text)?))
    };
    let summary =
        read("summary.json")?.with_context(|| format!("no summary.json in {}", dir.display()))?;
    let sigma = crate::config::Config::from_toml(
        &std::fs::read_to_string(dir.join("config.toml")).context("config.toml of the run")?,
        &[],
    )?
    .particles
    .diameter;
    let (f, a) = (
        summary["frequency_hz"].as_f64().unwrap_or(0.0),
        summary["alpha_deg"].as_f64().unwrap_or(0.0),
    );
    let out = dir.join("figures");
    std::fs::create_dir_all(&out)?;
    let mut written = Vec::new();
    if let Some(v) = read("velocity_field.json")? {
        let n = v["snapshots"].as_u64().unwrap_or(0);
        // Cells visited in fewer than a tenth of the snapshots (the odd particle high
        // above the bed) are left out: their means are a few fast flights, not flow.
        let keep = |cells: Vec<[f64; 5]>| -> Vec<[f64; 4]> {
            cells
                .into_iter()
                .filter(|c| c[4] >= 0.1 * n as f64)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect()
        };
        let bottom = keep(rows_of::<5>(&v["bottom_layer"]));
        let plane = keep(rows_of::<5>(&v["vertical_plane"]));
        written.extend(both(
            &out.join("velocity_bottom_layer"),
            &Quiver {
                title: format!("Bottom layer, f = {f} Hz, α = {a}°, {n} snapshots"),
                x_desc: "x / σ (from the pan centre)",
                y_desc: "y / σ",
                sigma,
                cells: &bottom,
            },
        )?);
        written.extend(both(
            &out.join("velocity_vertical_plane"),
            &Quiver {
                title: format!("Vertical plane through the centre, f = {f} Hz, α = {a}°"),
                x_desc: "x / σ (from the pan centre)",
                y_desc: "height above the bottom / σ",
                sigma,
                cells: &plane,
            },
        )?);
    }
    if let Some(m) = read("bottom_map.json")? {
        let cells = rows_of::<3>(&m);
        written.extend(both(
            &out.join("bottom_map"),
            &BottomMapFigure {
                sigma,
                cells: &cells,
                theta0: m["theta0_deg"].as_f64().unwrap_or(f64::NAN),
                theta0_eq11: m["theta0_eq11_deg"].as_f64().unwrap_or(f64::NAN),
                alpha: a,
            },
        )?);
    }
    Ok(written)
}

/// Figures of a folder: a sweep's (it has `points/`, or only its `phase.csv`; with a bisection search's
/// `boundary.csv` over it when given), a bisection search's (it has `boundary.csv`), the
/// scaling table of `perf/` (it has `scaling.csv`), or a single run's.
pub fn draw(dir: &Path, boundary: Option<&Path>) -> Result<Vec<PathBuf>> {
    if dir.join("points").is_dir() || dir.join("phase.csv").is_file() {
        draw_sweep_figures(dir, boundary)
    } else if dir.join("boundary.csv").is_file() {
        draw_boundary_figures(dir)
    } else if dir.join("scaling.csv").is_file() {
        draw_scaling(dir)
    } else {
        draw_run_figures(dir)
    }
}

/// Draw every figure that the sweep in `dir` supports into `dir/figures`, with the
/// boundaries of `boundary` (a `boundary.csv`) over Figs. 4 and 7 when given.
pub fn draw_sweep_figures(dir: &Path, boundary: Option<&Path>) -> Result<Vec<PathBuf>> {
    let rows = crate::sweep::rows(dir)?;
    if rows.is_empty() {
        anyhow::bail!("no finished points under {}", dir.display());
    }
    let boundary = match boundary {
        Some(p) => crate::boundary::read_csv(p)?,
        None => Vec::new(),
    };
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let analysis = crate::analysis::phase::summary(&rows);
    crate::io::write_atomic(
        &dir.join("analysis.json"),
        (serde_json::to_string_pretty(&analysis)? + "\n").as_bytes(),
    )?;
    let mut written = vec![dir.join("analysis.json")];
    written.extend(both(
        &out.join("fig4_phase_diagram"),
        &PhaseDiagram {
            rows: &rows,
            boundary: &boundary,
            model: None,
        },
    )?);
    written.extend(both(&out.join("fig3_omega_vs_alpha"), &OmegaCurves(&rows))?);
    let model = match model_fit_of(&boundary) {
        Some(fit) => Some(Model {
            k_hz: fit.k_hz,
            k_err_hz: Some(fit.k_err_hz),
            source: "the bisected onsets",
        }),
        None => analysis["minimum_onset"]["frequency_hz"]
            .as_f64()
            .map(|k_hz| Model {
                k_hz,
                k_err_hz: None,
                source: "grid's minimum onset",
            }),
    };
    if let Some(model) = model {
        written.extend(both(
            &out.join("fig7_model"),
            &PhaseDiagram {
                rows: &rows,
                boundary: &boundary,
                model: Some(model),
            },
        )?);
    }
    Ok(written)
}

/// Figures of a bisection search alone (`dir/boundary.csv`): its boundaries (Fig. 4) and
/// Eq. 16 fitted to them (Fig. 7), into `dir/figures`; the fit also in `dir/model_fit.json`.
pub fn draw_boundary_figures(dir: &Path) -> Result<Vec<PathBuf>> {
    let boundary = crate::boundary::read_csv(&dir.join("boundary.csv"))?;
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let diagram = |model| PhaseDiagram {
        rows: &[],
        boundary: &boundary,
        model,
    };
    let mut written = both(&out.join("fig4_boundary"), &diagram(None))?;
    if let Some(fit) = model_fit_of(&boundary) {
        let json = serde_json::json!({
            "k_hz": fit.k_hz, "k_err_hz": fit.k_err_hz, "chi2_dof": fit.chi2_dof,
            "points": fit.points,
        });
        let path = dir.join("model_fit.json");
        crate::io::write_atomic(
            &path,
            (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
        )?;
        written.push(path);
        written.extend(both(
            &out.join("fig7_boundary_model"),
            &diagram(Some(Model {
                k_hz: fit.k_hz,
                k_err_hz: Some(fit.k_err_hz),
                source: "the bisected onsets",
            })),
        )?);
    }
    Ok(written)
}

/// One line of `perf/scaling.csv` (written by `perf/scaling.sh`).
struct ScalingRow {
    system: String,
    n: f64,
    engine: String,
    ns_per_event: f64,
}

/// Cost per event against N, lazy and reference engines, box and pan (log–log).
struct Scaling(Vec<ScalingRow>);

impl Figure for Scaling {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
        root.fill(&WHITE).map_err(err)?;
        let (nmin, nmax) = self.0.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
            (a.min(r.n), b.max(r.n))
        });
        let (tmin, tmax) = self.0.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
            (a.min(r.ns_per_event), b.max(r.ns_per_event))
        });
        let mut chart = ChartBuilder::on(root)
            .caption("cost per event against N", ("sans-serif", 26))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (nmin / 1.5..nmax * 1.5).log_scale(),
                (tmin / 2.0..tmax * 2.0).log_scale(),
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("N (particles)")
            .y_desc("CPU time per event (ns)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        let series = [
            ("box", "lazy", RGBColor(30, 90, 200), "box, lazy"),
            ("box", "reference", RGBColor(30, 90, 200), "box, reference"),
            ("pan", "lazy", RGBColor(210, 50, 40), "pan, lazy"),
            ("pan", "reference", RGBColor(210, 50, 40), "pan, reference"),
        ];
        for (system, engine, colour, label) in series {
            let mut pts: Vec<(f64, f64)> = self
                .0
                .iter()
                .filter(|r| r.system == system && r.engine == engine)
                .map(|r| (r.n, r.ns_per_event))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let style = if engine == "lazy" {
                ShapeStyle::from(&colour).stroke_width(3)
            } else {
                ShapeStyle::from(&colour.mix(0.6)).stroke_width(2)
            };
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, style.filled())))
                .map_err(err)?;
        }
        legend(
            &mut chart,
            WHITE.mix(0.9),
            16,
            SeriesLabelPosition::UpperLeft,
        )
    }
}

/// `dir/scaling.png` and `.svg` from `dir/scaling.csv`.
pub fn draw_scaling(dir: &Path) -> Result<Vec<PathBuf>> {
    let path = dir.join("scaling.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || anyhow!("{}:{}: not a scaling row: {line}", path.display(), k + 1);
        if f.len() < 6 {
            return Err(bad());
        }
        rows.push(ScalingRow {
            system: f[0].to_string(),
            n: f[1].parse().map_err(|_| bad())?,
            engine: f[2].to_string(),
            ns_per_event: f[5].parse().map_err(|_| bad())?,
        });
    }
    if rows.is_empty() {
        anyhow::bail!("{} has no rows", path.display());
    }
    both(&dir.join("scaling"), &Scaling(rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_table_draws_and_bad_rows_are_named() {
        let dir = std::env::temp_dir().join(format!("panflow-scaling-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let header =
            "system,n,engine,events,cpu_seconds,ns_per_event,engine_bytes,bytes_per_particle\n";
        let rows = "box,1000,lazy,20000,0.01,465,439216,439\nbox,1000,reference,21000,0.03,1550,439216,439\n\
                    box,100000,lazy,2000000,3.9,1946,46029614,460\nbox,100000,reference,1200,0.29,239457,46029614,460\n";
        std::fs::write(dir.join("scaling.csv"), format!("{header}{rows}")).unwrap();
        let written = draw(&dir, None).unwrap();
        assert_eq!(written.len(), 2);
        assert!(
            written
                .iter()
                .all(|p| std::fs::metadata(p).unwrap().len() > 1000)
        );
        std::fs::write(
            dir.join("scaling.csv"),
            format!("{header}box,many,lazy,1,1,1,1,1\n"),
        )
        .unwrap();
        let e = draw(&dir, None).unwrap_err().to_string();
        assert!(e.contains("scaling.csv:2"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_boundary_table_draws_with_eq16_fitted_to_its_onsets() {
        let dir = std::env::temp_dir().join(format!("panflow-bfig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Onsets on K = 16 Hz exactly, brackets 0.5 Hz wide; 90° above the range.
        let mut csv = String::from(crate::boundary::BOUNDARY_HEADER) + "\n";
        for a in [0.0f64, 36.0, 144.0, 180.0] {
            let f = crate::analysis::phase::model_onset(16.0, a);
            csv += &format!(
                "{a},{f},{},{},0,inside,40,39.75,40.25,0,inside,20,1000,1,1\n",
                f - 0.25,
                f + 0.25
            );
        }
        csv += "90,nan,55,55,0,above,nan,55,55,0,above,4,100,0,0\n";
        std::fs::write(dir.join("boundary.csv"), csv).unwrap();
        let written = draw(&dir, None).unwrap();
        assert_eq!(written.len(), 5, "{written:?}");
        let fit: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("model_fit.json")).unwrap())
                .unwrap();
        assert!((fit["k_hz"].as_f64().unwrap() - 16.0).abs() < 1e-9, "{fit}");
        assert_eq!(fit["points"], 4);
        // σ = 0.5/√12 per point: K's error is that over √(Σ 1/|cos α|).
        let g2: f64 = [0.0f64, 36.0, 144.0, 180.0]
            .iter()
            .map(|a| 1.0 / a.to_radians().cos().abs())
            .sum();
        let want = 0.5 / 12f64.sqrt() / g2.sqrt();
        assert!((fit["k_err_hz"].as_f64().unwrap() - want).abs() < 1e-12);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
