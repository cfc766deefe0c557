//! Figures of the paper from sweep outputs, as PNG and SVG (plotters; the text font is
//! embedded, so no system font library is needed). One file per figure:
//!
//! - Fig. 3 (`omega_curves.rs`): ω_t and ω_r against α at several f, with the sinusoid
//!   fits of `analysis::fit`.
//! - Figs. 4 and 7 (`phase_diagram.rs`): the phase diagram in the f–α plane: heap,
//!   toroidal inward/outward and gas domains, where the tangential flow runs with or
//!   against the pan's rotation, the boundaries by bisection and Eq. 16's model.
//! - Figs. 2 and 5 (`quiver.rs`): velocity fields of a run with `run.field_snapshots`.
//! - Fig. 6 (`bottom_map.rs`): the momentum map of a run with `run.bottom_map`.
//! - `waves.rs`: the open question's measures of a run with `run.surface_waves` and
//!   `run.stream_function` (spectrum, sectors, stream function).
//! - `scaling.rs`: `perf/`'s cost per event against N.
//!
//! This file holds what they share and which folder gets which figures.

mod bottom_map;
mod omega_curves;
mod order_decay;
mod phase_diagram;
mod quiver;
mod scaling;
mod waves;

pub use omega_curves::fig3_frequencies;
use order_decay::draw_order_decay;
pub use phase_diagram::model_fit_of;
use scaling::draw_scaling;

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use bottom_map::BottomMapFigure;
use omega_curves::OmegaCurves;
use phase_diagram::{Model, PhaseDiagram};
use quiver::Quiver;
use waves::OpenQuestion;

use crate::analysis::waves::{StreamReport, SurfaceReport};

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| ())
            .expect("the embedded DejaVu Sans is a valid font");
    });
}

const SIZE: (u32, u32) = (960, 720);

/// A figure drawable on any plotters backend.
pub(super) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draw `fig` into `stem.png` and `stem.svg`.
pub(super) fn both(stem: &Path, fig: &impl Figure) -> Result<Vec<PathBuf>> {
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

/// A line through `points` with a dot on each, labelled for the legend.
pub(super) fn marked_line<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    dot: i32,
    label: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e:?}");
    chart
        .draw_series(points.iter().map(|&p| Circle::new(p, dot, style.filled())))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(points, style))
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    Ok(())
}

/// The rows of a small comma-separated table of `perf/` (a header line, no quoting),
/// each read by `row` from its fields; a row it refuses (`None`) is an error that names
/// the file and line, and so is a table without rows.
pub(super) fn table_rows<T>(
    path: &Path,
    what: &str,
    row: impl Fn(&[&str]) -> Option<T>,
) -> Result<Vec<T>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        let r = row(&fields)
            .ok_or_else(|| anyhow!("{}:{}: not {what}: {line}", path.display(), k + 1))?;
        rows.push(r);
    }
    if rows.is_empty() {
        anyhow::bail!("{} has no rows", path.display());
    }
    Ok(rows)
}

/// The series legend every figure uses: a framed, nearly opaque box.
pub(super) fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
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

/// Draw the maps a single run wrote (velocity fields, bottom map) into `out`.
fn draw_run_figures(dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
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
    let cfg = crate::config::Config::from_toml(
        &std::fs::read_to_string(dir.join("config.toml")).context("config.toml of the run")?,
        &[],
    )?;
    let sigma = cfg.particles.diameter;
    let (f, a) = (
        summary["frequency_hz"].as_f64().unwrap_or(0.0),
        summary["alpha_deg"].as_f64().unwrap_or(0.0),
    );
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
        let views = [
            (
                "bottom_layer",
                format!("Bottom layer, f = {f} Hz, α = {a}°, {n} snapshots"),
                "y / σ",
            ),
            (
                "vertical_plane",
                format!("Vertical plane through the centre, f = {f} Hz, α = {a}°"),
                "height above the bottom / σ",
            ),
        ];
        for (key, title, y_desc) in views {
            let cells = keep(rows_of::<5>(&v[key]));
            written.extend(both(
                &out.join(format!("velocity_{key}")),
                &Quiver {
                    title,
                    x_desc: "x / σ (from the pan centre)",
                    y_desc,
                    sigma,
                    cells: &cells,
                },
            )?);
        }
    }
    let surface: Option<SurfaceReport> = read("surface_waves.json")?
        .map(serde_json::from_value)
        .transpose()?;
    let stream: Option<StreamReport> = read("stream_function.json")?
        .map(serde_json::from_value)
        .transpose()?;
    if surface.is_some() || stream.is_some() {
        let beat = &cfg.forcing;
        let drive = if beat.beat_depth > 0.0 || beat.beat_phase_rad > 0.0 {
            format!(
                ", beat {} Hz ({:.0}%, {:.2} rad)",
                beat.beat_hz,
                100.0 * beat.beat_depth,
                beat.beat_phase_rad
            )
        } else {
            String::new()
        };
        let depth = summary["layer_depth_over_sigma"]
            .as_f64()
            .unwrap_or(f64::NAN)
            * sigma;
        written.extend(both(
            &out.join("open_question"),
            &OpenQuestion {
                title: format!(
                    "N = {}, R = {}σ, H = {:.1}σ, f = {f} Hz, α = {a}°{drive}: {}",
                    cfg.particles.n,
                    cfg.pan.radius_over_sigma,
                    depth / sigma,
                    summary["state"].as_str().unwrap_or("?")
                ),
                sigma,
                radius: cfg.pan.radius_over_sigma * sigma,
                depth,
                surface: surface.as_ref(),
                stream: stream.as_ref(),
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
/// tables of `perf/` (it has `scaling.csv` or `order_decay.csv`: each one's figure), or
/// a single run's. The images go to
/// `out` (default `dir/figures`), so that drawing from a tracked table (`perf/`,
/// `docs/data`) into `target/` overwrites nothing; copying them back is a deliberate step.
pub fn draw(dir: &Path, boundary: Option<&Path>, out: Option<&Path>) -> Result<Vec<PathBuf>> {
    let out = out.map_or_else(|| dir.join("figures"), Path::to_path_buf);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    if dir.join("points").is_dir() || dir.join("phase.csv").is_file() {
        draw_sweep_figures(dir, boundary, &out)
    } else if dir.join("boundary.csv").is_file() {
        draw_boundary_figures(dir, &out)
    } else if dir.join("scaling.csv").is_file() || dir.join("order_decay.csv").is_file() {
        let mut written = Vec::new();
        if dir.join("scaling.csv").is_file() {
            written.extend(draw_scaling(dir, &out)?);
        }
        if dir.join("order_decay.csv").is_file() {
            written.extend(draw_order_decay(dir, &out)?);
        }
        Ok(written)
    } else {
        draw_run_figures(dir, &out)
    }
}

/// Draw every figure that the sweep in `dir` supports into `out`, with the boundaries of
/// `boundary` (a `boundary.csv`) over Figs. 4 and 7 when given; `dir/analysis.json`.
fn draw_sweep_figures(dir: &Path, boundary: Option<&Path>, out: &Path) -> Result<Vec<PathBuf>> {
    let rows = crate::sweep::rows(dir)?;
    if rows.is_empty() {
        anyhow::bail!("no finished points under {}", dir.display());
    }
    let boundary = match boundary {
        Some(p) => crate::boundary::read_csv(p)?,
        None => Vec::new(),
    };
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
    // Replicated points with their errors pooled by regime, as the analysis reads them.
    let pooled = crate::analysis::replicas::pooled(&rows);
    written.extend(both(
        &out.join("fig3_omega_vs_alpha"),
        &OmegaCurves(&pooled),
    )?);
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
/// Eq. 16 fitted to them (Fig. 7), into `out`; the fit also in `dir/model_fit.json`.
fn draw_boundary_figures(dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let boundary = crate::boundary::read_csv(&dir.join("boundary.csv"))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `perf/`'s tables: each draws its PNG and SVG (both, when both are in the folder),
    /// and a row that does not parse is named by file and line.
    #[test]
    fn perf_tables_draw_and_bad_rows_are_named() {
        let tables = [
            (
                "scaling.csv",
                "system,n,engine,events,cpu_seconds,ns_per_event,engine_bytes,bytes_per_particle",
                "box,1000,lazy,20000,0.01,465,439216,439\nbox,1000,reference,21000,0.03,1550,439216,439\n\
                 box,100000,lazy,2000000,3.9,1946,46029614,460\nbox,100000,reference,1200,0.29,239457,46029614,460\n",
                "box,many,lazy,1,1,1,1,1\n",
            ),
            (
                "order_decay.csv",
                "sitting,mode,events,ns_per_event,spread,renumberings",
                "1,on,10000000,1097.5,10787,0\n1,on,20000000,1177.2,11147,0\n\
                 1,off,10000000,1105.0,10787,0\n1,off,20000000,1236.1,11147,0\n",
                "1,on,many,1,1,0\n",
            ),
        ];
        let tmp = tempfile::Builder::new()
            .prefix("panflow-perf-")
            .tempdir()
            .unwrap();
        let dir = tmp.path();
        for (k, (file, header, rows, _)) in tables.iter().enumerate() {
            std::fs::write(dir.join(file), format!("{header}\n{rows}")).unwrap();
            let written = draw(dir, None, None).unwrap();
            assert_eq!(written.len(), 2 * (k + 1));
            assert!(
                written
                    .iter()
                    .all(|p| std::fs::metadata(p).unwrap().len() > 1000)
            );
        }
        for (file, header, rows, bad) in tables {
            std::fs::write(dir.join(file), format!("{header}\n{bad}")).unwrap();
            let e = draw(dir, None, None).unwrap_err().to_string();
            assert!(e.contains(&format!("{file}:2")), "{e}");
            std::fs::write(dir.join(file), format!("{header}\n{rows}")).unwrap();
        }
    }

    #[test]
    fn a_boundary_table_draws_with_eq16_fitted_to_its_onsets() {
        let tmp = tempfile::Builder::new()
            .prefix("panflow-bfig-")
            .tempdir()
            .unwrap();
        let dir = tmp.path();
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
        let written = draw(dir, None, None).unwrap();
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
    }
}
