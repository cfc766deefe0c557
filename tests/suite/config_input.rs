//! Bad input (issue 6): every field refuses NaN, infinities and wrong types by name, and
//! no text whatever makes the config loader panic (a property-based fuzz target; CI runs
//! the default 256 cases per property, `PROPTEST_CASES=100000` runs a long campaign).

use panflow::config::Config;
use proptest::prelude::*;

/// Every leaf of the default config as (dotted name, value).
fn leaves() -> Vec<(String, toml::Value)> {
    fn walk(t: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
        for (k, v) in t {
            let name = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(sub) => walk(sub, &name, out),
                v => out.push((name, v.clone())),
            }
        }
    }
    let v = toml::Value::try_from(Config::default()).unwrap();
    let mut out = Vec::new();
    walk(v.as_table().unwrap(), "", &mut out);
    out
}

fn refusal(set: &str) -> Option<String> {
    Config::from_toml("", &[set.to_string()])
        .err()
        .map(|e| format!("{e:#}"))
}

#[test]
fn every_field_refuses_non_finite_and_mistyped_values_by_name() {
    let leaves = leaves();
    assert!(leaves.len() > 40, "only {} fields found", leaves.len());
    for (name, v) in &leaves {
        let bad: &[&str] = match v {
            toml::Value::Float(_) => &["nan", "inf", "-inf", "\"fast\"", "true"],
            toml::Value::Integer(_) => &["-1", "0.5", "nan", "\"many\"", "1e400"],
            toml::Value::Boolean(_) => &["3", "\"yes please\""],
            toml::Value::String(_) => &["3", "[1, 2]"],
            toml::Value::Array(_) => &[
                "[nan, 0, 0]",
                "[0, inf, 0]",
                "[1, 2]",
                "[1, 2, 3, 4]",
                "3",
                "[\"up\", 0, 0]",
            ],
            other => panic!("field {name} has an unexpected kind {other:?}"),
        };
        for b in bad {
            let set = format!("{name}={b}");
            let err = refusal(&set).unwrap_or_else(|| panic!("--set {set} was accepted"));
            let leaf = name.rsplit('.').next().unwrap();
            assert!(
                err.contains(name.as_str()) || err.contains(leaf),
                "--set {set}: the message does not name the field: {err}"
            );
        }
    }
}

#[test]
fn impossible_systems_are_refused_before_any_work() {
    for (set, names) in [
        ("particles.diameter=-0.01", "particles.diameter"),
        ("particles.n=0", "particles.n"),
        ("pan.radius_over_sigma=0.2", "pan.radius_over_sigma"),
        ("collisions.epsilon=1.5", "collisions.epsilon"),
        ("pan.tilt_deg=90", "pan.tilt_deg"),
        ("run.sample_every=0", "run.sample_every"),
        ("forcing.beat_depth=0.03", "forcing.beat_hz"),
        ("forcing.beat_phase_rad=0.03", "forcing.beat_hz"),
        ("forcing.beat_hz=30", "forcing.beat_hz"),
        ("forcing.beat_depth=0.6", "forcing.beat_depth"),
        ("forcing.beat_phase_rad=2", "forcing.beat_phase_rad"),
    ] {
        let err = refusal(set).unwrap_or_else(|| panic!("{set} was accepted"));
        assert!(err.contains(names), "{set}: {err}");
    }
    // 20000 spheres of 11.5 mm cannot fit below a lid 5σ above a pan of radius 12.5σ.
    let err = Config::from_toml(
        "",
        &["particles.n=20000".into(), "pan.lid_height=0.0575".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("particles.n") && err.contains("lid"), "{err}");
}

#[test]
fn the_reference_documents_every_field_the_loader_accepts() {
    use panflow::config::reference::{Allowed, FIELDS, markdown};
    use std::collections::BTreeSet;
    let loaded: BTreeSet<String> = leaves().into_iter().map(|(n, _)| n).collect();
    let listed: BTreeSet<String> = FIELDS.iter().map(|f| f.name.to_string()).collect();
    let undocumented: Vec<_> = loaded.difference(&listed).collect();
    let stale: Vec<_> = listed.difference(&loaded).collect();
    assert!(
        undocumented.is_empty(),
        "fields without an entry in src/config/reference.rs: {undocumented:?}"
    );
    assert!(
        stale.is_empty(),
        "listed fields the loader does not have: {stale:?}"
    );
    for f in FIELDS {
        assert!(!f.doc.is_empty(), "{} has no description", f.name);
        if let Allowed::Choice(words) = f.allowed {
            for w in words {
                if let Some(e) = refusal(&format!("{}={w}", f.name)) {
                    assert!(!e.contains("unknown variant"), "{}: {w}: {e}", f.name);
                }
            }
        }
    }
    let page =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/config.md")).unwrap();
    assert!(
        page == markdown(),
        "docs/config.md is out of date: run `panflow config --reference > docs/config.md`"
    );
}

/// TOML-ish text: known section and key names, values of every kind, and noise.
fn toml_text() -> impl Strategy<Value = String> {
    let names: Vec<String> = leaves().into_iter().map(|(n, _)| n).collect();
    let key = prop::sample::select(names).prop_map(|n| n.to_string());
    let value = prop_oneof![
        any::<i64>().prop_map(|x| x.to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        any::<bool>().prop_map(|b| b.to_string()),
        "[a-z\"\\[\\]{}=., 0-9]{0,12}",
        "\"[^\"\\\\]{0,8}\"",
    ];
    let line = prop_oneof![
        (key.clone(), value.clone()).prop_map(|(k, v)| format!("{k} = {v}")),
        key.clone().prop_map(|k| format!("[{k}]")),
        "[a-z_]{1,8}".prop_map(|k| format!("[{k}]")),
        (key, value).prop_map(|(k, v)| {
            // A dotted key inside its own section: `[run]` then `seed = ...`.
            let (sec, leaf) = k.rsplit_once('.').unwrap_or(("", &k)).to_owned();
            format!("[{sec}]\n{leaf} = {v}")
        }),
        "\\PC{0,20}",
    ];
    prop::collection::vec(line, 0..8).prop_map(|lines| lines.join("\n"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn the_loader_never_panics(text in toml_text(), set in "\\PC{0,30}") {
        // Errors are fine; panics (and accepting what validation forbids) are not.
        if let Ok(cfg) = Config::from_toml(&text, &[set]) {
            panflow::config::validate(&cfg).unwrap();
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = Config::from_toml(&text, &[]);
    }

    /// `--set` overrides of every real key and of made-up ones, with arbitrary values.
    #[test]
    fn overrides_never_panic(
        key in prop_oneof![
            prop::sample::select(leaves().into_iter().map(|(n, _)| n).collect::<Vec<_>>()),
            prop::sample::select(vec!["no.such".to_string(), "pan".into(), "".into(), "run.".into()]),
        ],
        value in prop_oneof![
            "\\PC{0,20}".boxed(),
            any::<f64>().prop_map(|x| format!("{x:e}")).boxed(),
            any::<i64>().prop_map(|x| x.to_string()).boxed(),
            Just("nan".to_string()).boxed(),
            Just("inf".to_string()).boxed(),
        ],
    ) {
        if let Ok(cfg) = Config::from_toml("", &[format!("{key}={value}")]) {
            panflow::config::validate(&cfg).unwrap();
        }
    }
}

/// The laboratory pan's config (issue 17) is the paper's Table I "Expt." row: R/σ = 33.1,
/// a 30 kg load of 0.9 g spheres (N ≈ 33 300) giving H/σ = 8.7 at Φ = 0.58, and a point
/// inside the experiment's window.
#[test]
fn the_experiment_config_is_table_one() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiment.toml");
    let cfg = Config::load(Some(std::path::Path::new(path)), &[]).unwrap();
    let pan = panflow::scene::pan::Pan::from_config(&cfg);
    assert_eq!(cfg.pan.radius_over_sigma, 33.1);
    assert!((pan.radius - 0.381).abs() < 1e-3, "R = {}", pan.radius);
    let load = cfg.particles.n as f64 * cfg.particles.mass;
    assert!((load - 30.0).abs() < 0.1, "load {load} kg");
    assert!(
        ((pan.depth / pan.sigma) - 8.7).abs() < 0.05,
        "H/σ = {}",
        pan.depth / pan.sigma
    );
    assert!((0.09..=0.17).contains(&cfg.pan.orbit_over_sigma));
    assert!((0.15..=0.60).contains(&cfg.pan.tilt_deg));
    assert!((10.0..=20.0).contains(&cfg.forcing.frequency_hz));
    assert!((0.0..=150.0).contains(&cfg.forcing.alpha_deg));
}
