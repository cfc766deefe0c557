//! Shared helpers for the integration tests: run a config through the real pipeline.

use panflow::config::Config;
use serde_json::Value;

/// Run `configs/box.toml` with overrides into a fresh temporary folder; return summary.json.
pub fn run_box(name: &str, overrides: &[&str]) -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/box.toml")).unwrap();
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let cfg = Config::from_toml(&text, &sets).unwrap();
    let dir = std::env::temp_dir().join(format!("panflow-test-{name}-{}", std::process::id()));
    let out = panflow::run::run(&cfg, &dir).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    out.summary
}

pub fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}
