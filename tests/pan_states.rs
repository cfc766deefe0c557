//! The paper's flow states from the real pipeline (issue 3): the default run is toroidal
//! with clockwise tangential and inward radial flow (Fig. 2); f = 27 Hz, α = 0° turns the
//! radial flow outward (Fig. 5). Each a full 2 s + 1 s run (a few seconds of wall time).

use panflow::config::Config;
use serde_json::Value;

fn run(name: &str, sets: &[&str]) -> Value {
    let cfg = Config::load(
        None,
        &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("panflow-test-{name}-{}", std::process::id()));
    let s = panflow::run::run(&cfg, &dir).unwrap().summary;
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(s["escapes"], 0);
    assert!(s["overlap_max"].as_f64().unwrap() < 1e-9);
    s
}

fn mean_err(s: &Value, k: &str) -> (f64, f64) {
    (
        s[k]["mean"].as_f64().unwrap(),
        s[k]["stderr"].as_f64().unwrap(),
    )
}

#[test]
fn default_run_is_toroidal_clockwise_and_inward() {
    let s = run("default", &[]);
    let (wt, et) = mean_err(&s, "omega_t");
    let (wr, er) = mean_err(&s, "omega_r");
    eprintln!(
        "25.5 Hz, 144°: ω_t = {wt:.4} ± {et:.4}, ω_r = {wr:.4} ± {er:.4}, {}",
        s["state"]
    );
    assert!(
        wt < -3.0 * et,
        "tangential flow must be clockwise: {wt} ± {et}"
    );
    assert!(wr < -3.0 * er, "radial flow must be inward: {wr} ± {er}");
    assert_eq!(s["state"], "toroidal-inward");
}

#[test]
fn zero_phase_at_27_hz_flows_outward() {
    let s = run(
        "outward",
        &["forcing.frequency_hz=27", "forcing.alpha_deg=0"],
    );
    let (wr, er) = mean_err(&s, "omega_r");
    eprintln!("27 Hz, 0°: ω_r = {wr:.4} ± {er:.4}, {}", s["state"]);
    assert!(wr > 3.0 * er, "radial flow must be outward: {wr} ± {er}");
    assert_eq!(s["state"], "toroidal-outward");
}
