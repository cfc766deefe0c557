//! The modules' layers, as `docs/architecture.md` draws them: each module names only the
//! modules below it. A `crate::X` path in a module's sources that its row does not allow
//! fails here, so the house cannot climb back up unnoticed.

/// Each module (a file or a folder under `src/`) and the modules it may name.
const LAYERS: &[(&str, &[&str])] = &[
    ("state", &[]),
    ("resources", &[]),
    ("config", &[]),
    ("predict", &[]),
    ("collide", &["predict"]),
    ("engine", &["predict", "collide", "state", "resources"]),
    ("io", &["state", "resources"]),
    (
        "scene",
        &["config", "predict", "collide", "engine", "state", "io"],
    ),
    (
        "observe",
        &["config", "predict", "engine", "state", "io", "scene"],
    ),
    ("analysis", &["observe"]),
    (
        "run",
        &[
            "config",
            "predict",
            "collide",
            "engine",
            "state",
            "resources",
            "io",
            "scene",
            "observe",
            "analysis",
        ],
    ),
    ("sweep", &["config", "io", "run", "analysis"]),
    ("boundary", &["config", "io", "run", "sweep", "analysis"]),
    ("bench", &["config", "io", "run"]),
    (
        "figures",
        &["config", "io", "sweep", "boundary", "analysis"],
    ),
];

fn sources(path: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    if path.is_dir() {
        for e in std::fs::read_dir(path).unwrap() {
            sources(&e.unwrap().path(), out);
        }
    } else if path.is_file() && path.extension().is_some_and(|x| x == "rs") {
        out.push(path.to_path_buf());
    }
}

#[test]
fn every_module_names_only_the_modules_below_it() {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut wrong = Vec::new();
    for (module, allowed) in LAYERS {
        let mut files = Vec::new();
        let dir = src.join(module);
        sources(&dir, &mut files);
        sources(&src.join(format!("{module}.rs")), &mut files);
        assert!(!files.is_empty(), "src/{module}: no sources");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (k, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for (at, _) in code.match_indices("crate::") {
                    let name: String = code[at + 7..]
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if name != *module && !allowed.contains(&name.as_str()) {
                        wrong.push(format!("{}:{}: crate::{name}", f.display(), k + 1));
                    }
                }
                assert!(
                    !code.contains("crate::{"),
                    "{}:{}: name modules one by one, so this test reads them",
                    f.display(),
                    k + 1
                );
            }
        }
    }
    // Every module of lib.rs has a row.
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    for line in lib.lines().filter_map(|l| l.strip_prefix("pub mod ")) {
        let m = line.trim_end_matches(';');
        assert!(
            LAYERS.iter().any(|(x, _)| *x == m),
            "src/lib.rs: `{m}` has no row here"
        );
    }
    assert!(
        wrong.is_empty(),
        "names above the module's layer:\n{}",
        wrong.join("\n")
    );
}
