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

/// The engine's own house (`docs/architecture.md`): the serial core (`engine/serial`)
/// never names the sector engine or the engine above it, only its own files and the
/// leaves below the engine; the sector engine (`engine/sectors`) may name the core.
#[test]
fn the_serial_core_never_names_the_sector_engine() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine/serial");
    let mut files = Vec::new();
    sources(&dir, &mut files);
    assert!(files.len() > 10, "src/engine/serial: {} files", files.len());
    let mut wrong = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (k, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for above in ["super::super", "crate::engine", "sectors::", "trace::"] {
                if code.contains(above) {
                    wrong.push(format!("{}:{}: {above}", f.display(), k + 1));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "the serial core names what lies above it:\n{}",
        wrong.join("\n")
    );
}

/// No two files of the engine name each other, directly or around a circle: each
/// `super::X` (or `super::super::X`) that a file of a folder names is an edge to the
/// sibling file X, and the graph of every folder must have no cycle.
#[test]
fn the_engines_files_name_each_other_without_circles() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine");
    for folder in ["serial", "sectors"] {
        let dir = root.join(folder);
        let mut files = Vec::new();
        sources(&dir, &mut files);
        let name = |p: &std::path::Path| p.file_stem().unwrap().to_string_lossy().to_string();
        let names: Vec<String> = files.iter().map(|p| name(p)).collect();
        // Edges: file → the siblings it names (mod.rs is the folder's own module and
        // names its children; a child naming `super::X` for an item of mod.rs is an
        // edge to mod).
        let mut edges: Vec<(String, String)> = Vec::new();
        for f in &files {
            let from = name(f);
            let text = std::fs::read_to_string(f).unwrap();
            for line in text.lines() {
                let code = line.split("//").next().unwrap_or("");
                if from == "mod" {
                    continue;
                }
                for (at, _) in code.match_indices("super::") {
                    let rest: String = code[at + 7..]
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    let to = if names.contains(&rest) && rest != "mod" {
                        rest
                    } else {
                        "mod".to_string()
                    };
                    if to != from && !edges.contains(&(from.clone(), to.clone())) {
                        edges.push((from.clone(), to));
                    }
                }
            }
        }
        // mod.rs names its children only through `use child::…`; it is the root, so
        // edges into it from children close no circle among the files but through
        // mod itself: drop them and look for cycles among the children.
        let edges: Vec<_> = edges.into_iter().filter(|(_, to)| to != "mod").collect();
        let mut state = std::collections::HashMap::<String, u8>::new();
        fn visit(
            n: &str,
            edges: &[(String, String)],
            state: &mut std::collections::HashMap<String, u8>,
            path: &mut Vec<String>,
        ) -> Option<Vec<String>> {
            match state.get(n) {
                Some(1) => {
                    let at = path.iter().position(|p| p == n).unwrap();
                    let mut c = path[at..].to_vec();
                    c.push(n.to_string());
                    return Some(c);
                }
                Some(_) => return None,
                None => {}
            }
            state.insert(n.to_string(), 1);
            path.push(n.to_string());
            for (_, to) in edges.iter().filter(|(f, _)| f == n) {
                if let Some(c) = visit(to, edges, state, path) {
                    return Some(c);
                }
            }
            path.pop();
            state.insert(n.to_string(), 2);
            None
        }
        for n in &names {
            let mut path = Vec::new();
            if let Some(c) = visit(n, &edges, &mut state, &mut path) {
                panic!(
                    "src/engine/{folder}: files name each other in a circle: {}",
                    c.join(" → ")
                );
            }
        }
    }
}
