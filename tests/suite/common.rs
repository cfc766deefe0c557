//! Shared helpers for the integration tests: run a config through the real pipeline.

use std::path::Path;

use panflow::config::Config;
use serde_json::Value;

/// A test's folder under the system's temporary folder, removed when the test ends, also
/// when it fails (the panic unwinds through the guard's drop).
pub struct Scratch(tempfile::TempDir);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

/// A fresh, empty folder named `panflow-NAME-…`.
pub fn scratch(name: &str) -> Scratch {
    Scratch(
        tempfile::Builder::new()
            .prefix(&format!("panflow-{name}-"))
            .tempdir()
            .expect("a temporary folder"),
    )
}

/// Run `configs/box.toml` with overrides into a fresh temporary folder; return summary.json.
pub fn run_box(name: &str, overrides: &[&str]) -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/box.toml")).unwrap();
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let cfg = Config::from_toml(&text, &sets).unwrap();
    let dir = scratch(name);
    panflow::run::run(&cfg, &dir).unwrap().summary
}

/// A box config's start (its states and box length), made as a run makes it.
pub fn box_start(cfg: &Config) -> (Vec<panflow::engine::State>, f64) {
    panflow::scene::periodic_box::initial_state(
        cfg,
        panflow::run::engine_params(cfg),
        &panflow::io::progress::Progress::hidden(),
    )
    .unwrap()
}

/// A pan config's pan and start, made as the tests' engines take it (default parameters).
pub fn pan_start(cfg: &Config) -> (panflow::scene::pan::Pan, Vec<panflow::engine::State>) {
    let pan = panflow::scene::pan::Pan::from_config(cfg);
    let (start, _) = pan
        .initial_state(
            cfg,
            panflow::engine::EngineParams::default(),
            &panflow::io::progress::Progress::hidden(),
        )
        .unwrap();
    (pan, start)
}

pub fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}
