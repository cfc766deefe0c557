//! `perf/`'s figure: the cost per event against N, lazy and reference engines, box and pan.
use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, both, legend, marked_line, table_rows};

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
            marked_line(&mut chart, pts, style, 4, label)?;
        }
        legend(
            &mut chart,
            WHITE.mix(0.9),
            16,
            SeriesLabelPosition::UpperLeft,
        )
    }
}

/// `out/scaling.png` and `.svg` from `dir/scaling.csv`.
pub(super) fn draw_scaling(dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let rows = table_rows(&dir.join("scaling.csv"), "a scaling row", |f| {
        (f.len() >= 6).then_some(())?;
        Some(ScalingRow {
            system: f[0].to_string(),
            n: f[1].parse().ok()?,
            engine: f[2].to_string(),
            ns_per_event: f[5].parse().ok()?,
        })
    })?;
    both(&out.join("scaling"), &Scaling(rows))
}
