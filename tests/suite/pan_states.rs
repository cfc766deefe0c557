//! The paper's flow states from the real pipeline (issue 3): the default run is toroidal
//! with clockwise tangential and inward radial flow (Fig. 2); f = 27 Hz, α = 0° turns the
//! radial flow outward (Fig. 5); f = 5 Hz is a heap. Each a full 2 s + 1 s run (a few
//! seconds of wall time each, about 100 s at 5 Hz).

use panflow::config::Config;
use serde_json::Value;

fn run(name: &str, sets: &[&str]) -> Value {
    let cfg = Config::load(
        None,
        &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    )
    .unwrap();
    let dir = super::common::scratch(name);
    let s = panflow::run::run(&cfg, &dir).unwrap().summary;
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

/// f = 5 Hz: the bed rests on the bottom (Γ < 1) and is pushed around by the orbiting
/// side wall, the regime where hard spheres used to stop the clock (a sphere at rest on a
/// wall). The full 2 s + 1 s run must finish with the bed at rest (mean centre height
/// about H/2) and no roll: |ω_r| below the classifier's floor (`analysis::state`).
/// About 220 s of CPU: the resting bed costs about 4·10⁷ events per simulated second.
/// The default suite runs the short version below; `.ci/run` runs this one.
#[test]
#[ignore = "long (about 4 min): cargo test --profile ci --test suite -- --ignored"]
fn five_hertz_is_a_heap() {
    five_hertz_heap(&["forcing.frequency_hz=5"]);
}

/// The same checks on 0.3 s + 0.2 s (about 20 s): the bed has settled onto the bottom
/// and shows no roll. It cannot tell a heap that starts to flow after a second (the long
/// run does), but it fails on everything else the long run fails on: a bed that does not
/// settle, a runaway, an escape, an overlap, a wrong label. Measured on this sitting's
/// binary: ω_r = 0.256 ± 0.040 rad/s (floor 0.35), mean height 0.477 H.
#[test]
fn five_hertz_settles_into_a_heap() {
    five_hertz_heap(&[
        "forcing.frequency_hz=5",
        "run.equilibrate=0.3",
        "run.duration=0.2",
    ]);
}

fn five_hertz_heap(sets: &[&str]) {
    let s = run(&format!("heap-{}", sets.len()), sets);
    let (wr, er) = mean_err(&s, "omega_r");
    let rise = s["bed_height_mean_over_sigma"].as_f64().unwrap()
        / s["layer_depth_over_sigma"].as_f64().unwrap();
    eprintln!(
        "5 Hz, 144°: ω_r = {wr:.4} ± {er:.4}, mean height {rise:.3} H, {} events, {}",
        s["events"], s["state"]
    );
    assert!(
        rise < 0.55,
        "the bed must rest on the bottom: mean height {rise} H"
    );
    assert!(
        wr.abs() < panflow::analysis::state::OMEGA_R_FLOOR,
        "no roll at 5 Hz: ω_r = {wr} ± {er}"
    );
    assert_eq!(s["state"], "heap");
}

/// Steady before averaged (issue 31, item 3): ω_t and ω_r compared between the two halves
/// of the averaging span, within 3 of their errors. The laboratory pan 0.1 s after its
/// pour, still spinning up, is flagged; the paper's pan after 4 s of forcing passes.
#[test]
#[ignore = "long (the laboratory pan spinning up, 20 s): cargo test --profile ci --test suite -- --ignored"]
fn a_run_still_spinning_up_is_not_steady_and_a_settled_one_is() {
    let run = |name: &str, config: Option<&str>, sets: &[&str]| {
        let path = config.map(|c| format!("{}/configs/{c}", env!("CARGO_MANIFEST_DIR")));
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = panflow::config::Config::load(path.as_deref().map(std::path::Path::new), &sets)
            .unwrap();
        let dir = super::common::scratch(name);
        panflow::run::run(&cfg, &dir).unwrap().summary
    };
    let z = |s: &serde_json::Value, q: &str| {
        s["drift"][q]["change"].as_f64().unwrap() / s["drift"][q]["stderr"].as_f64().unwrap()
    };
    let lab = run(
        "steady-lab",
        Some("experiment.toml"),
        &["run.equilibrate=0.1", "run.duration=0.1"],
    );
    eprintln!(
        "laboratory pan at 0.1 s: ω_t {:+.2}, ω_r {:+.2} errors",
        z(&lab, "omega_t"),
        z(&lab, "omega_r")
    );
    assert_eq!(lab["steady"], false, "{}", lab["drift"]);
    let settled = run("steady-paper", None, &["run.equilibrate=4"]);
    eprintln!(
        "paper's pan after 4 s: ω_t {:+.2}, ω_r {:+.2} errors",
        z(&settled, "omega_t"),
        z(&settled, "omega_r")
    );
    assert_eq!(settled["steady"], true, "{}", settled["drift"]);
}
