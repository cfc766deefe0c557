//! `perf/`'s figure: the cost per event against N, lazy and reference engines, box and pan.
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, both, legend};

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

/// `out/scaling.png` and `.svg` from `dir/scaling.csv`.
pub(super) fn draw_scaling(dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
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
    both(&out.join("scaling"), &Scaling(rows))
}

#[cfg(test)]
mod tests {
    use crate::figures::draw;

    #[test]
    fn scaling_table_draws_and_bad_rows_are_named() {
        let tmp = tempfile::Builder::new()
            .prefix("panflow-scaling-")
            .tempdir()
            .unwrap();
        let dir = tmp.path();
        let header =
            "system,n,engine,events,cpu_seconds,ns_per_event,engine_bytes,bytes_per_particle\n";
        let rows = "box,1000,lazy,20000,0.01,465,439216,439\nbox,1000,reference,21000,0.03,1550,439216,439\n\
                    box,100000,lazy,2000000,3.9,1946,46029614,460\nbox,100000,reference,1200,0.29,239457,46029614,460\n";
        std::fs::write(dir.join("scaling.csv"), format!("{header}{rows}")).unwrap();
        let written = draw(dir, None, None).unwrap();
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
        let e = draw(dir, None, None).unwrap_err().to_string();
        assert!(e.contains("scaling.csv:2"), "{e}");
    }
}
