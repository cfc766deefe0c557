//! The native half of the `panflow` Python package (`panflow._panflow`): configs as TOML
//! text checked by the crate's own loader, runs, resumes and sweeps on a thread of their
//! own while the caller's thread, without the GIL, watches for Ctrl-C, and frames as
//! numpy arrays. The Python half (`pysrc/panflow/__init__.py`) shapes these into the
//! documented API; `_panflow.pyi` types them.

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use panflow::config::{Config, reference};
use panflow::io::progress::Progress;
use panflow::state::State;

/// The binary's allocator: large tables on huge pages and each run's own heap peak
/// (`heap_peak_bytes`), so that a run from Python is the CLI's run.
#[global_allocator]
static ALLOCATOR: panflow::io::hugepages::HugePages = panflow::io::hugepages::HugePages;

pyo3::create_exception!(
    _panflow,
    ConfigError,
    PyValueError,
    "A config was refused: an unknown field, a wrong type or a value out of range. The \
     message names the dotted field."
);
pyo3::create_exception!(
    _panflow,
    PanflowError,
    PyRuntimeError,
    "A run failed (an overlap beyond tolerance, an escape, a runaway, a file it could \
     not write); the message says why."
);

fn config_error(e: anyhow::Error) -> PyErr {
    ConfigError::new_err(format!("{e:#}"))
}

fn parse(text: &str, sets: &[String]) -> PyResult<Config> {
    Config::from_toml(text, sets).map_err(config_error)
}

/// The embedded default config (the paper's toroidal point), every field written out.
#[pyfunction]
fn default_toml() -> PyResult<String> {
    Ok(Config::load(None, &[]).map_err(config_error)?.to_toml())
}

/// The config in `path`, checked, every field written out.
#[pyfunction]
fn config_load(path: PathBuf) -> PyResult<String> {
    if !path.is_file() {
        return Err(PyFileNotFoundError::new_err(format!(
            "no config file at {}",
            path.display()
        )));
    }
    Ok(Config::load(Some(&path), &[])
        .map_err(config_error)?
        .to_toml())
}

/// `text` with `key=value` overrides applied and checked, every field written out.
#[pyfunction]
fn config_check(text: &str, sets: Vec<String>) -> PyResult<String> {
    Ok(parse(text, &sets)?.to_toml())
}

/// One field's value, as JSON.
#[pyfunction]
fn config_get(text: &str, key: &str) -> PyResult<String> {
    let tree: toml::Value =
        toml::from_str(text).map_err(|e| ConfigError::new_err(e.to_string()))?;
    let v = reference::lookup(&tree, key)
        .filter(|_| reference::FIELDS.iter().any(|f| f.name == key))
        .ok_or_else(|| PyKeyError::new_err(format!("no config field `{key}`")))?;
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// A field of the reference: (name, unit, default as JSON, allowed values, meaning).
type FieldRow = (String, String, String, String, String);

/// Every field of the config.
#[pyfunction]
fn config_reference() -> PyResult<Vec<FieldRow>> {
    let defaults = toml::Value::try_from(Config::default())
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    reference::FIELDS
        .iter()
        .map(|f| {
            let d = reference::lookup(&defaults, f.name)
                .map(|v| serde_json::to_string(v).unwrap_or_default())
                .unwrap_or_default();
            Ok((
                f.name.to_string(),
                f.unit.to_string(),
                d,
                f.allowed.describe(),
                f.doc.to_string(),
            ))
        })
        .collect()
}

/// Wait for `work` without the GIL, looking for Ctrl-C every 50 ms: a signal asks the
/// run to stop (`Progress::cancel`), waits for it (it stops at its next stretch, well
/// within a second) and raises the signal's exception (KeyboardInterrupt).
fn wait<T: Send + 'static>(
    py: Python<'_>,
    work: JoinHandle<anyhow::Result<T>>,
    progress: &Progress,
) -> PyResult<T> {
    loop {
        let done = py.detach(|| {
            let t0 = Instant::now();
            while !work.is_finished() && t0.elapsed() < Duration::from_millis(50) {
                std::thread::sleep(Duration::from_millis(2));
            }
            work.is_finished()
        });
        if done {
            break;
        }
        if let Err(e) = py.check_signals() {
            progress.cancel();
            let _ = py.detach(|| work.join());
            return Err(e);
        }
    }
    match work.join() {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(PanflowError::new_err(format!("{e:#}"))),
        Err(_) => Err(PanflowError::new_err(
            "the run panicked (a bug: please report it)",
        )),
    }
}

/// Run `config` into `out` and return its summary.json text.
#[pyfunction]
#[pyo3(signature = (config, out, threads=None, progress=true))]
fn run(
    py: Python<'_>,
    config: &str,
    out: PathBuf,
    threads: Option<usize>,
    progress: bool,
) -> PyResult<String> {
    let mut cfg = parse(config, &[])?;
    if let Some(t) = threads {
        cfg.engine.threads = t;
    }
    let p = Progress::new(progress);
    let work = {
        let p = p.clone();
        std::thread::spawn(move || panflow::run::run_with(&cfg, &out, &p))
    };
    let r = wait(py, work, &p)?;
    Ok(r.summary.to_string())
}

/// Continue the killed or interrupted run in `dir` from its checkpoint.
#[pyfunction]
#[pyo3(signature = (dir, threads=None, progress=true))]
fn resume(
    py: Python<'_>,
    dir: PathBuf,
    threads: Option<usize>,
    progress: bool,
) -> PyResult<String> {
    let p = Progress::new(progress);
    let work = {
        let p = p.clone();
        std::thread::spawn(move || panflow::run::resume(&dir, &p, threads))
    };
    let r = wait(py, work, &p)?;
    Ok(r.summary.to_string())
}

/// Run the grid `frequencies` × `alphas` over `config` into `out` (resuming what is
/// there) and return the path of its phase.csv. The points run on all cores; Ctrl-C is
/// seen when the sweep returns (a rerun skips every finished point).
#[pyfunction]
fn sweep(
    py: Python<'_>,
    config: &str,
    frequencies: Vec<f64>,
    alphas: Vec<f64>,
    out: PathBuf,
) -> PyResult<String> {
    let cfg = parse(config, &[])?;
    let points = panflow::sweep::grid(&frequencies, &alphas);
    let r = py.detach(
        || -> anyhow::Result<(panflow::sweep::SweepReport, PathBuf)> {
            let report = panflow::sweep::run_sweep(&cfg, &points, &out, (0, 1), false)?;
            let (csv, _) = panflow::sweep::collect(&out)?;
            Ok((report, csv))
        },
    );
    let (report, csv) = r.map_err(|e| PanflowError::new_err(format!("{e:#}")))?;
    if !report.failed.is_empty() {
        let (p, msg) = &report.failed[0];
        return Err(PanflowError::new_err(format!(
            "{} of {} points failed; the first, f = {} Hz, α = {}°: {msg}",
            report.failed.len(),
            points.len(),
            p.frequency_hz,
            p.alpha_deg
        )));
    }
    Ok(csv.display().to_string())
}

type Arrays<'py> = (
    f64,
    f64,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

fn column<'py>(
    py: Python<'py>,
    s: &[State],
    f: impl Fn(&State) -> [f64; 3],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = s.iter().flat_map(&f).collect();
    flat.into_pyarray(py).reshape([s.len(), 3])
}

/// Every frame of an extended XYZ file: (time, radius, positions, velocities, spins),
/// each array (N, 3) float64, rows in id order.
#[pyfunction]
fn read_xyz(py: Python<'_>, path: PathBuf) -> PyResult<Vec<Arrays<'_>>> {
    let text = std::fs::read_to_string(&path)
        .map_err(|e| PyFileNotFoundError::new_err(format!("{}: {e}", path.display())))?;
    let frames = py
        .detach(|| panflow::io::xyz::parse_frames(&text))
        .map_err(|e| PanflowError::new_err(format!("{}: {e:#}", path.display())))?;
    frames
        .into_iter()
        .map(|f| {
            Ok((
                f.time,
                f.radius,
                column(py, &f.states, |s| s.pos.to_array())?,
                column(py, &f.states, |s| s.vel.to_array())?,
                column(py, &f.states, |s| s.spin.to_array())?,
            ))
        })
        .collect()
}

/// ids 0..n as int64 (the files list particles in id order).
#[pyfunction]
fn ids(py: Python<'_>, n: usize) -> Bound<'_, PyArray1<i64>> {
    (0..n as i64).collect::<Vec<_>>().into_pyarray(py)
}

/// The final state of the run in `dir`.
#[pyfunction]
fn final_state(py: Python<'_>, dir: PathBuf) -> PyResult<Arrays<'_>> {
    let path = Path::new(&dir).join("final_state.xyz");
    read_xyz(py, path)?
        .pop()
        .ok_or_else(|| PanflowError::new_err("final_state.xyz holds no frame"))
}

#[pymodule]
fn _panflow(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("PanflowError", m.py().get_type::<PanflowError>())?;
    m.add_function(wrap_pyfunction!(default_toml, m)?)?;
    m.add_function(wrap_pyfunction!(config_load, m)?)?;
    m.add_function(wrap_pyfunction!(config_check, m)?)?;
    m.add_function(wrap_pyfunction!(config_get, m)?)?;
    m.add_function(wrap_pyfunction!(config_reference, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(read_xyz, m)?)?;
    m.add_function(wrap_pyfunction!(final_state, m)?)?;
    m.add_function(wrap_pyfunction!(ids, m)?)?;
    Ok(())
}
