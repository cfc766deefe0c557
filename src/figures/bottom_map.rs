//! Fig. 6: the momentum map of the bottom layer, with the heap's orientation.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, legend};

/// Fig. 6: momentum given to the bottom per σ² per second in the frame rotating with ωt
/// (ωt along +x), with the measured direction θ₀ of the zone of contact and Eq. 11's.
pub(super) struct BottomMapFigure<'a> {
    pub(super) sigma: f64,
    pub(super) cells: &'a [[f64; 3]],
    pub(super) theta0: f64,
    pub(super) theta0_eq11: f64,
    pub(super) alpha: f64,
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
