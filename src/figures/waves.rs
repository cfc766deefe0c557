//! The open question's figure (issue 24), one per run with `run.surface_waves` and
//! `run.stream_function`: (a) the outer ring's space–time spectrum of the surface height,
//! P_m(f) over its floor; (b, c) the time mean of each mode (sectors) in the lab and the
//! orbit's frame against three errors and the shot-noise floor, for the height and the
//! tangential velocity; (d) the stream function Ψ(ρ, ζ) with its roll cells.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Figure;
use crate::analysis::waves::{FieldReport, StreamReport, SurfaceReport};

pub(super) struct OpenQuestion<'a> {
    pub(super) title: String,
    pub(super) sigma: f64,
    pub(super) radius: f64,
    pub(super) depth: f64,
    pub(super) surface: Option<&'a SurfaceReport>,
    pub(super) stream: Option<&'a StreamReport>,
}

impl Figure for OpenQuestion<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(&self.title, ("sans-serif", 16)).map_err(err)?;
        let panels = root.split_evenly((2, 2));
        if let Some(s) = self.surface
            && let Some(outer) = s.rings.last()
        {
            let (ring, h, v) = (outer, &outer.fields[0], &outer.fields[1]);
            let name = format!("{:.2}–{:.2}R", ring.inner, ring.outer);
            spectrum(&panels[0], h, s.drive_hz, &name)?;
            sectors(&panels[1], h, 1.0 / self.sigma, "height / σ", &name)?;
            sectors(&panels[2], v, 1.0, "v_θ (m/s)", &name)?;
        }
        if let Some(st) = self.stream {
            stream(&panels[3], st, self.sigma, self.radius, self.depth)?;
        }
        Ok(())
    }
}

/// log₁₀ of P_m(f) over each mode's floor (the median away from f = 0), 0–3, with the
/// line f = m·f_drive of a pattern fixed in the orbit's frame (named in the caption:
/// a legend would cover the spectrum).
fn spectrum<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    field: &FieldReport,
    drive_hz: f64,
    ring: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    let f = &field.frequencies_hz;
    if f.len() < 2 {
        return Ok(());
    }
    let df = f[1] - f[0];
    let reach = (3.5 * drive_hz).min(-f[0]);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("(a) height, {ring}: log₁₀ P/floor (0–3); white line f = m·f_drive"),
            ("sans-serif", 13),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(30)
        .build_cartesian_2d(-reach..reach, -0.5..8.5)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("f (Hz), > 0 counter-clockwise")
        .y_desc("m")
        .y_labels(19)
        .y_label_formatter(&integer_ticks)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err)?;
    for (m, p) in field.power.iter().enumerate() {
        let mut sorted: Vec<f64> = p.clone();
        sorted.sort_by(f64::total_cmp);
        let floor = sorted[sorted.len() / 2].max(f64::MIN_POSITIVE);
        chart
            .draw_series(
                f.iter()
                    .zip(p)
                    .filter(|(x, _)| x.abs() <= reach)
                    .map(|(&x, &v)| {
                        let c = ((v / floor).log10() / 3.0).clamp(0.0, 1.0);
                        Rectangle::new(
                            [
                                (x - 0.5 * df, m as f64 - 0.5),
                                (x + 0.5 * df, m as f64 + 0.5),
                            ],
                            ViridisRGB::get_color(c).filled(),
                        )
                    }),
            )
            .map_err(err)?;
    }
    // A pattern fixed in the orbit's frame lies on f = m f_drive.
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, 0.0), (8.0 * drive_hz, 8.0)],
            WHITE.stroke_width(1),
        )))
        .map_err(err)?;
    Ok(())
}

/// Tick labels of an integer quantity (the mode m): whole values only.
fn integer_ticks(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{}", v.round() as i64)
    } else {
        String::new()
    }
}

/// |ā_m| in the lab (blue) and the orbit's frame (red) with three errors, and the
/// shot-noise rms of |a_m| (grey), scaled by `scale`.
fn sectors<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    field: &FieldReport,
    scale: f64,
    unit: &str,
    ring: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    let top = field
        .modes
        .iter()
        .flat_map(|m| {
            [
                m.lab.amplitude + 3.0 * m.lab.stderr,
                m.orbit.amplitude + 3.0 * m.orbit.stderr,
                m.noise_rms,
            ]
        })
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max)
        * scale
        * 1.1;
    let label = if field.name == "height" { "(b)" } else { "(c)" };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{label} {}, {ring}: |ā_m| lab (blue), orbit frame (red), noise (grey)",
                field.name
            ),
            ("sans-serif", 13),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.5..8.5, 0.0..top.max(f64::MIN_POSITIVE))
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("m")
        .x_labels(17)
        .x_label_formatter(&integer_ticks)
        .y_desc(unit)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err)?;
    for (shift, color, frame) in [(-0.12, BLUE, 0usize), (0.12, RED, 1)] {
        chart
            .draw_series(field.modes.iter().map(|m| {
                let p = if frame == 0 { m.lab } else { m.orbit };
                let x = m.m as f64 + shift;
                let (a, e) = (p.amplitude * scale, 3.0 * p.stderr * scale);
                ErrorBar::new_vertical(x, (a - e).max(0.0), a, a + e, color.filled(), 6)
            }))
            .map_err(err)?;
    }
    chart
        .draw_series(field.modes.iter().map(|m| {
            let x = m.m as f64;
            PathElement::new(
                vec![
                    (x - 0.35, m.noise_rms * scale),
                    (x + 0.35, m.noise_rms * scale),
                ],
                RGBColor(128, 128, 128).stroke_width(2),
            )
        }))
        .map_err(err)?;
    Ok(())
}

/// Ψ(ρ, ζ): red > 0 (inward on top), blue < 0 (outward on top), white within two errors;
/// the roll cells' extrema marked.
fn stream<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    st: &StreamReport,
    sigma: f64,
    radius: f64,
    depth: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    let c = st.cell / sigma;
    let top = st.psi.iter().map(|x| x.abs()).fold(0.0, f64::max);
    // The two strongest cells by where their top flows, and their strength: a third
    // would run the title past the panel.
    let mut cells: Vec<String> = st
        .cells
        .iter()
        .take(2)
        .map(|r| {
            let top = if r.top_flows == "inward" { "in" } else { "out" };
            format!("{top} {:.2}", r.strength)
        })
        .collect();
    if st.cells.len() > 2 {
        cells.push("…".into());
    }
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "(d) Ψ(ρ, ζ), |Ψ| ≤ {top:.0}/s, line ζ = H; {} cells (dots): {}",
                st.cells.len(),
                cells.join(", ")
            ),
            ("sans-serif", 13),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(30)
        .build_cartesian_2d(0.0..st.nr as f64 * c, 0.0..st.nz as f64 * c)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("ρ / σ")
        .y_desc("ζ / σ")
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err)?;
    chart
        .draw_series((0..st.nr * st.nz).map(|k| {
            let (i, j) = ((k % st.nr) as f64, (k / st.nr) as f64);
            let (v, e) = (st.psi[k], st.psi_stderr[k]);
            let w = if top > 0.0 && v.abs() > 2.0 * e {
                (v.abs() / top).sqrt()
            } else {
                0.0
            };
            let fade = |x: f64| (255.0 * (1.0 - w) + x * w) as u8;
            let color = if v > 0.0 {
                RGBColor(fade(200.0), fade(30.0), fade(30.0))
            } else {
                RGBColor(fade(30.0), fade(60.0), fade(200.0))
            };
            Rectangle::new(
                [(i * c, j * c), ((i + 1.0) * c, (j + 1.0) * c)],
                color.filled(),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(st.cells.iter().map(|r| {
            Circle::new(
                (r.rho_over_r * radius / sigma, r.zeta_over_h * depth / sigma),
                4,
                BLACK.filled(),
            )
        }))
        .map_err(err)?;
    // The bed's nominal surface, ζ = H.
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, depth / sigma), (st.nr as f64 * c, depth / sigma)],
            BLACK.stroke_width(1),
        )))
        .map_err(err)?;
    Ok(())
}
