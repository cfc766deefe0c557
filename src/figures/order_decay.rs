//! `perf/`'s figure of the records' order (issue 32): CPU time per event against the
//! events run at N = 10⁶, with and without renumbering (`perf/order.md`).
use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, both, legend, marked_line, table_rows};

/// The stretches of one run: a sitting and a mode (`on`, `off`, `every`).
struct Run {
    name: String,
    /// (events run, CPU nanoseconds per event over the stretch).
    points: Vec<(f64, f64)>,
}

/// Cost per event against the events run, a line per run.
struct OrderDecay(Vec<Run>);

impl Figure for OrderDecay {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
        root.fill(&WHITE).map_err(err)?;
        let all = || self.0.iter().flat_map(|r| r.points.iter());
        let x_max = all().map(|p| p.0).fold(0.0, f64::max);
        let (y_lo, y_hi) = all().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
        let pad = 0.1 * (y_hi - y_lo).max(1.0);
        let mut chart = ChartBuilder::on(root)
            .caption(
                "cost per event against events run (renumbering along the curve)",
                ("sans-serif", 22),
            )
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x_max * 1.02, (y_lo - pad)..(y_hi + 2.0 * pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("events run")
            .y_desc("CPU time per event (ns)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        let colours = [
            RGBColor(30, 90, 200),
            RGBColor(210, 50, 40),
            RGBColor(40, 150, 60),
            RGBColor(230, 130, 20),
        ];
        for (k, run) in self.0.iter().enumerate() {
            let style = ShapeStyle::from(&colours[k % colours.len()]).stroke_width(2);
            marked_line(&mut chart, run.points.clone(), style, 3, &run.name)?;
        }
        legend(
            &mut chart,
            WHITE.mix(0.9),
            16,
            SeriesLabelPosition::UpperLeft,
        )
    }
}

/// `out/order_decay.png` and `.svg` from `dir/order_decay.csv` (written from
/// `examples/order_decay.rs`'s lines: sitting, mode, events, ns_per_event, …).
pub(super) fn draw_order_decay(dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let rows = table_rows(&dir.join("order_decay.csv"), "an order row", |f| {
        (f.len() >= 4).then_some(())?;
        let name = format!("sitting {}, {}", f[0], f[1]);
        Some((name, (f[2].parse().ok()?, f[3].parse().ok()?)))
    })?;
    let mut runs: Vec<Run> = Vec::new();
    for (name, point) in rows {
        match runs.iter_mut().find(|r| r.name == name) {
            Some(r) => r.points.push(point),
            None => runs.push(Run {
                name,
                points: vec![point],
            }),
        }
    }
    both(&out.join("order_decay"), &OrderDecay(runs))
}
