//! Figs. 2 and 5: a velocity field (the bottom layer, or the vertical plane through the
//! centre) as arrows.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Figure;

/// One arrow field: cells `(x, y, vx, vy)` in metres and m/s, drawn in units of σ.
pub(super) struct Quiver<'a> {
    pub(super) title: String,
    pub(super) x_desc: &'static str,
    pub(super) y_desc: &'static str,
    pub(super) sigma: f64,
    pub(super) cells: &'a [[f64; 4]],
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
