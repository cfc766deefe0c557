//! The native half of the `panflow` Python package (`panflow._panflow`): configs as TOML
//! text checked by the crate's own loader, runs, resumes and sweeps on a thread of their
//! own while the caller's thread, without the GIL, watches for Ctrl-C, and frames as
//! numpy arrays. The Python half (`pysrc/panflow/__init__.py`) shapes these into the
//! documented API; `_panflow.pyi` types them.

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use panflow::config::{Config, reference};
use panflow::io::progress::{Answer, Ask, Hold, Paused, Progress, Reached};
use panflow::run::RunOutput;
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

/// A job on a thread of its own, its result sent back when it ends.
fn spawn<T: Send + 'static>(
    job: impl FnOnce() -> anyhow::Result<T> + Send + 'static,
) -> std::sync::mpsc::Receiver<std::thread::Result<anyhow::Result<T>>> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job));
        let _ = tx.send(r);
    });
    rx
}

/// A run thread's end as Python sees it: its value, its error, or a panic.
fn outcome<T>(r: std::thread::Result<anyhow::Result<T>>) -> PyResult<T> {
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(PanflowError::new_err(format!("{e:#}"))),
        Err(_) => Err(PanflowError::new_err(
            "the run panicked (a bug: please report it)",
        )),
    }
}

/// Wait for `work` without the GIL, looking for Ctrl-C every 50 ms (the run's thread is
/// woken by nothing meanwhile): a signal asks the run to stop (`Progress::cancel`), waits
/// for it (it stops at its next stretch, well within a second) and raises the signal's
/// exception (KeyboardInterrupt).
fn wait<T: Send + 'static>(
    py: Python<'_>,
    mut work: std::sync::mpsc::Receiver<std::thread::Result<anyhow::Result<T>>>,
    progress: &Progress,
) -> PyResult<T> {
    use std::sync::mpsc::RecvTimeoutError;
    loop {
        // The receiver goes into the GIL-free closure and comes back (it is Send, not Sync).
        let (got, back) = py.detach(move || (work.recv_timeout(Duration::from_millis(50)), work));
        work = back;
        match got {
            Ok(r) => return outcome(r),
            // The thread sends before it ends, even after a panic (caught): gone without
            // a word, it can only have been killed.
            Err(RecvTimeoutError::Disconnected) => return outcome(Err(Box::new(()))),
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = py.check_signals() {
                    progress.cancel();
                    let _ = py.detach(move || work.recv());
                    return Err(e);
                }
            }
        }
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
        spawn(move || panflow::run::run_with(&cfg, &out, &p))
    };
    let r = wait(py, work, &p)?;
    Ok(r.summary.to_string())
}

/// Continue the killed or interrupted run in the folder `path` from its checkpoint.
#[pyfunction]
#[pyo3(signature = (path, threads=None, progress=true))]
fn resume(
    py: Python<'_>,
    path: PathBuf,
    threads: Option<usize>,
    progress: bool,
) -> PyResult<String> {
    let p = Progress::new(progress);
    let work = {
        let p = p.clone();
        spawn(move || panflow::run::resume(&path, &p, threads))
    };
    let r = wait(py, work, &p)?;
    Ok(r.summary.to_string())
}

/// Run the grid `frequencies` × `alphas` over `config` (`sweep.replicas` runs per point)
/// into `out` (resuming what is there) and return the path of its phase.csv. The runs go
/// on all cores; Ctrl-C is seen when the sweep returns (a rerun skips every finished run).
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
        let (r, msg) = &report.failed[0];
        return Err(PanflowError::new_err(format!(
            "{} of {} runs failed; the first, f = {} Hz, α = {}°, replica {}: {msg}",
            report.failed.len(),
            points.len() * cfg.sweep.replicas.max(1) as usize,
            r.point.frequency_hz,
            r.point.alpha_deg,
            r.replica
        )));
    }
    Ok(csv.display().to_string())
}

/// Every particle at the clock: (time, positions, velocities, spins).
type Clocked<'py> = (
    f64,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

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

/// A run stepped from Python: the run's own thread, held by the caller at the times it
/// asks for (`Hold`). Stopping the engine at a time changes no event, so stepping in
/// pieces ends with the hash of the run in one piece.
#[pyclass(module = "panflow._panflow")]
struct Stepper {
    work: Option<JoinHandle<anyhow::Result<RunOutput>>>,
    hold: std::sync::Arc<Hold>,
    progress: Progress,
    at: Option<Paused>,
    /// The finished run's summary.json text.
    summary: Option<String>,
}

impl Stepper {
    fn start(
        py: Python<'_>,
        progress: bool,
        job: impl FnOnce(&Progress) -> anyhow::Result<RunOutput> + Send + 'static,
    ) -> PyResult<Stepper> {
        let hold = Hold::new();
        let p = Progress::new(progress).with_hold(hold.clone());
        let work = {
            let (p, hold) = (p.clone(), hold.clone());
            std::thread::spawn(move || {
                let r = job(&p);
                hold.end();
                r
            })
        };
        let mut s = Stepper {
            work: Some(work),
            hold,
            progress: p,
            at: None,
            summary: None,
        };
        // The engine is built (a pour first): the run pauses at its start.
        s.go_to(py, f64::NEG_INFINITY)?;
        Ok(s)
    }

    /// Let the run go on to `t`; Ctrl-C stops it (for good) and raises.
    fn go_to(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        if self.summary.is_some() {
            return Ok(());
        }
        loop {
            let hold = self.hold.clone();
            match py.detach(move || hold.go_to(t, Duration::from_millis(50))) {
                Reached::Paused(p) => {
                    self.at = Some(p);
                    return Ok(());
                }
                Reached::Ended => return self.join(py),
                Reached::NotYet => {
                    if let Err(e) = py.check_signals() {
                        self.stop(py);
                        return Err(e);
                    }
                }
            }
        }
    }

    fn join(&mut self, py: Python<'_>) -> PyResult<()> {
        let Some(work) = self.work.take() else {
            return Ok(());
        };
        let r = py.detach(|| work.join());
        self.at = None;
        self.summary = Some(outcome(r)?.summary.to_string());
        Ok(())
    }

    /// Ask the run to end where it stands (no summary; its checkpoints stay) and hand
    /// back its thread to join.
    fn release(&mut self) -> Option<JoinHandle<anyhow::Result<RunOutput>>> {
        self.progress.cancel();
        self.hold.end();
        self.at = None;
        self.work.take()
    }

    /// End the run where it stands and wait for its thread.
    fn stop(&mut self, py: Python<'_>) {
        if let Some(work) = self.release() {
            let _ = py.detach(|| work.join());
        }
    }

    fn ask(&self, py: Python<'_>, a: Ask) -> PyResult<Answer> {
        if self.at.is_none() {
            return Err(PanflowError::new_err(
                "the simulation is not running (it finished or was stopped)",
            ));
        }
        let hold = self.hold.clone();
        py.detach(move || hold.ask(a))
            .ok_or_else(|| PanflowError::new_err("the run ended while asked"))
    }
}

#[pymethods]
impl Stepper {
    #[new]
    #[pyo3(signature = (config, out, threads=None, progress=false))]
    fn new(
        py: Python<'_>,
        config: &str,
        out: PathBuf,
        threads: Option<usize>,
        progress: bool,
    ) -> PyResult<Stepper> {
        let mut cfg = parse(config, &[])?;
        if let Some(t) = threads {
            cfg.engine.threads = t;
        }
        Stepper::start(py, progress, move |p| panflow::run::run_with(&cfg, &out, p))
    }

    /// Continue the run in the folder `path` from its checkpoint, held.
    #[staticmethod]
    #[pyo3(signature = (path, threads=None, progress=false))]
    fn resume(
        py: Python<'_>,
        path: PathBuf,
        threads: Option<usize>,
        progress: bool,
    ) -> PyResult<Stepper> {
        Stepper::start(py, progress, move |p| {
            panflow::run::resume(&path, p, threads)
        })
    }

    /// Run on to simulated time `t` (or to the protocol's end, if that comes first).
    fn run_until(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!(
                "run_until: t = {t} is not finite"
            )));
        }
        self.go_to(py, t)
    }

    /// Run to the protocol's end; the summary.json text.
    fn finish(&mut self, py: Python<'_>) -> PyResult<String> {
        self.go_to(py, f64::INFINITY)?;
        self.join(py)?;
        self.summary
            .clone()
            .ok_or_else(|| PanflowError::new_err("the simulation was stopped"))
    }

    /// (time, events, collisions) where the run is held; None once it has ended.
    fn paused(&self) -> Option<(f64, u64, u64)> {
        self.at.map(|p| (p.time, p.events, p.collisions))
    }

    /// The finished run's summary.json text, once it has ended.
    fn summary(&self) -> Option<String> {
        self.summary.clone()
    }

    /// Every particle at the clock: (time, positions, velocities, spins).
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Clocked<'py>> {
        let t = self.at.map_or(f64::NAN, |p| p.time);
        match self.ask(py, Ask::States)? {
            Answer::States(s) => Ok((
                t,
                column(py, &s, |x| x.pos.to_array())?,
                column(py, &s, |x| x.vel.to_array())?,
                column(py, &s, |x| x.spin.to_array())?,
            )),
            _ => Err(PanflowError::new_err("unexpected answer")),
        }
    }

    /// The protocol's instantaneous observables as JSON (the pan's ω_t, ω_r; else null).
    fn now(&self, py: Python<'_>) -> PyResult<String> {
        match self.ask(py, Ask::Now)? {
            Answer::Now(v) => Ok(v.to_string()),
            _ => Err(PanflowError::new_err("unexpected answer")),
        }
    }

    /// Write a checkpoint into the run's folder now.
    fn checkpoint(&self, py: Python<'_>) -> PyResult<()> {
        match self.ask(py, Ask::Checkpoint)? {
            Answer::Done(Ok(())) => Ok(()),
            Answer::Done(Err(e)) => Err(PanflowError::new_err(e)),
            _ => Err(PanflowError::new_err("unexpected answer")),
        }
    }

    /// End the run where it stands (no summary; checkpoints stay).
    fn close(&mut self, py: Python<'_>) {
        if self.summary.is_none() {
            self.stop(py);
        }
    }
}

impl Drop for Stepper {
    fn drop(&mut self) {
        if let Some(w) = self.release() {
            let _ = w.join();
        }
    }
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
    m.add_class::<Stepper>()?;
    Ok(())
}
