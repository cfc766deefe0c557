//! The tables of `docs/data` against the code as it stands: `docs/data/manifest.toml`
//! names, for each table, the commit and the command that made it and a few of its runs
//! with their `final_state_hash`. A change that moves any of them makes the table stale,
//! and the test says which table and how to make it again.

use panflow::config::Config;
use serde::Deserialize;

const MANIFEST: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/data/manifest.toml");
/// Checks up to this many events run in the default suite; longer ones in the long set.
const CHEAP_EVENTS: u64 = 12_000_000;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    table: Vec<Table>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    file: String,
    commit: String,
    command: String,
    #[serde(default)]
    note: String,
    #[serde(default)]
    check: Vec<Check>,
}

/// One run of the table, as `panflow run [CONFIG] --set ...`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Check {
    #[serde(default)]
    config: String,
    set: Vec<String>,
    events: u64,
    final_state_hash: String,
}

fn manifest() -> Manifest {
    toml::from_str(&std::fs::read_to_string(MANIFEST).unwrap()).unwrap()
}

/// Run every check in `select`; fail naming each stale table and its command.
fn verify(select: impl Fn(&Check) -> bool) {
    let m = manifest();
    let mut stale = Vec::new();
    let mut ran = 0;
    for t in &m.table {
        for c in t.check.iter().filter(|c| select(c)) {
            let path = (!c.config.is_empty())
                .then(|| format!("{}/{}", env!("CARGO_MANIFEST_DIR"), c.config));
            let cfg = Config::load(path.as_deref().map(std::path::Path::new), &c.set).unwrap();
            let dir = super::common::scratch("docs-data");
            let s = panflow::run::run(&cfg, &dir).unwrap().summary;
            let (hash, events) = (
                s["final_state_hash"].as_str().unwrap(),
                s["events"].as_u64().unwrap(),
            );
            ran += 1;
            if hash != c.final_state_hash || events != c.events {
                let run: Vec<&str> = std::iter::once("panflow run")
                    .chain((!c.config.is_empty()).then_some(c.config.as_str()))
                    .chain(c.set.iter().flat_map(|x| ["--set", x.as_str()]))
                    .collect();
                stale.push(format!(
                    "docs/data/{} is stale: `{}` gives {hash} after {events} events, the \
                     table's run gave {} after {} (made at commit {}). Regenerate it with `{}` \
                     and update docs/data/manifest.toml.",
                    t.file,
                    run.join(" "),
                    c.final_state_hash,
                    c.events,
                    t.commit,
                    t.command
                ));
            }
        }
    }
    assert!(ran > 0, "no check selected");
    assert!(stale.is_empty(), "{}", stale.join("\n"));
}

#[test]
fn every_table_in_docs_data_is_in_the_manifest_with_its_command() {
    let m = manifest();
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/data");
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().to_string();
        if name.ends_with(".csv") || name.ends_with(".json") {
            let t = m.table.iter().find(|t| t.file == name);
            let t = t.unwrap_or_else(|| panic!("docs/data/{name} is not in manifest.toml"));
            assert!(
                !t.command.is_empty() && t.commit.len() >= 7,
                "{name}: command and commit"
            );
            assert!(
                !t.check.is_empty() || !t.note.is_empty(),
                "{name}: no check, and no note saying why"
            );
        }
    }
}

#[test]
fn the_cheap_runs_of_docs_data_reproduce() {
    verify(|c| c.events <= CHEAP_EVENTS);
}

#[test]
#[ignore = "long (about 2 min): cargo test --profile ci --test suite -- --ignored"]
fn the_long_runs_of_docs_data_reproduce() {
    verify(|c| c.events > CHEAP_EVENTS);
}
