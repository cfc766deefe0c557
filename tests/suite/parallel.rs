//! The sector path (issue 16): one run on any number of threads gives the serial run's
//! events, bit for bit. Each case runs the serial path and the sector path (at least
//! four sectors) on 1, 2, 3, 4 and 8 threads through the real pipeline, and asserts from
//! `summary.json` that the sector path ran, that events crossed sector borders, and that
//! `final_state_hash` and the collision count are the serial run's.

use panflow::config::Config;
use serde_json::Value;

fn run(name: &str, config: Option<&str>, sets: &[String]) -> Value {
    let path = config.map(|c| format!("{}/configs/{c}", env!("CARGO_MANIFEST_DIR")));
    let cfg = Config::load(path.as_deref().map(std::path::Path::new), sets).unwrap();
    let dir = std::env::temp_dir().join(format!("panflow-par-{name}-{}", std::process::id()));
    let s = panflow::run::run(&cfg, &dir)
        .unwrap_or_else(|e| panic!("{name}: {e:#}"))
        .summary;
    let _ = std::fs::remove_dir_all(&dir);
    s
}

/// The serial run's hash and collisions, then the same on the sector path at each
/// thread count.
fn same_on_every_thread_count(name: &str, config: Option<&str>, sets: &[&str]) {
    let base: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let with = |extra: &[String]| {
        let mut v = base.clone();
        v.extend_from_slice(extra);
        v
    };
    let serial = run(
        &format!("{name}-serial"),
        config,
        &with(&["engine.sectors=1".into()]),
    );
    assert_eq!(serial["engine_path"], "serial");
    let key = |s: &Value| {
        (
            s["final_state_hash"].as_str().unwrap().to_string(),
            s["collisions"].as_u64().unwrap(),
            s["events"].as_u64().unwrap(),
        )
    };
    let want = key(&serial);
    for threads in [1, 2, 3, 4, 8] {
        let s = run(
            &format!("{name}-{threads}"),
            config,
            &with(&[
                "engine.sectors=4".into(),
                format!("engine.threads={threads}"),
            ]),
        );
        assert_eq!(
            s["engine_path"], "sectors",
            "{name}: the sector path did not run"
        );
        assert_eq!(s["threads"], threads);
        assert!(s["sectors"].as_u64().unwrap() >= 4);
        let p = &s["sector_path"];
        assert!(p["batches"].as_u64().unwrap() > 0, "{name}: no batch");
        assert!(
            p["cross_sector"].as_u64().unwrap() > 0,
            "{name}: no event crossed a sector border"
        );
        assert_eq!(key(&s), want, "{name} on {threads} threads");
        eprintln!(
            "{name}, {threads} threads: {} events, {} written as computed, {} across borders",
            s["events"], p["committed"], p["cross_sector"]
        );
    }
}

#[test]
fn the_dense_box_is_the_same_on_every_thread_count() {
    same_on_every_thread_count(
        "box-32000",
        Some("box.toml"),
        &[
            "particles.n=32000",
            "box.packing_fraction=0.45",
            "init.kind=fcc",
            "run.equilibrate=1e9",
            "run.max_events=150000",
        ],
    );
}

#[test]
fn the_rough_inelastic_box_is_the_same_on_every_thread_count() {
    same_on_every_thread_count(
        "box-rough",
        Some("box.toml"),
        &[
            "particles.n=4000",
            "box.packing_fraction=0.30",
            "init.kind=fcc",
            "collisions.model=rough",
            "collisions.restitution=0.9",
            "collisions.beta0=0.2",
            "run.equilibrate=1",
            "run.duration=1",
        ],
    );
}

#[test]
fn the_paper_pan_is_the_same_on_every_thread_count() {
    same_on_every_thread_count("pan", None, &["run.equilibrate=0.2", "run.duration=0.1"]);
}

#[test]
fn the_large_pan_is_the_same_on_every_thread_count() {
    same_on_every_thread_count(
        "pan-large",
        Some("large.toml"),
        &["run.equilibrate=0.02", "run.duration=0.01"],
    );
}
