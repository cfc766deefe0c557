//! The boundary search (issue 17), small and coarse: two phase shifts, one seed, a scan of
//! four frequencies (16 Hz apart) halved once to brackets of 8 Hz, on short runs. It checks the search's own promises, not the paper's numbers
//! (docs/reproduction.md has those): every bracket inside the range is no wider than the
//! width, its lower end's probe is on the heap side and its upper end's past the
//! boundary, the crossover lies above the onset, and a second invocation runs nothing new
//! and writes the same table.

use std::path::Path;

const BIN: &str = env!("CARGO_BIN_EXE_panflow");

fn search(out: &Path) -> String {
    let st = std::process::Command::new(BIN)
        .args([
            "sweep",
            "boundary",
            "--alphas",
            "144,270",
            "--f-min",
            "10",
            "--f-max",
            "58",
            "--scan",
            "4",
            "--width",
            "8",
            "--seeds",
            "1",
            "--set",
            "run.equilibrate=0.4",
            "--set",
            "run.duration=0.2",
            "--out",
            &out.display().to_string(),
        ])
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    std::fs::read_to_string(out.join("boundary.csv")).unwrap()
}

fn state_at(out: &Path, alpha: f64, f: f64) -> String {
    let dir = out
        .join("probes")
        .join(format!("a{alpha:07.3}"))
        .join("s0")
        .join(format!("f{f:09.5}"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s["state"].as_str().unwrap().to_string()
}

#[test]
fn a_coarse_search_brackets_both_boundaries_and_resumes() {
    let out = super::common::scratch("boundary");
    let table = search(&out);
    let rows = panflow::boundary::read_csv(&out.join("boundary.csv")).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        for (e, past) in [(&r.onset, "not heap"), (&r.gas, "gas")] {
            if let Some(f) = e.f_hz {
                assert!(e.f_high_hz - e.f_low_hz <= 8.0 + 1e-12, "{r:?}");
                assert!(e.f_low_hz <= f && f <= e.f_high_hz);
                let (lo, hi) = (
                    state_at(&out, r.alpha_deg, e.f_low_hz),
                    state_at(&out, r.alpha_deg, e.f_high_hz),
                );
                let crossed = |s: &str| {
                    if past == "gas" {
                        s == "gas"
                    } else {
                        s != "heap"
                    }
                };
                assert!(
                    !crossed(&lo) && crossed(&hi),
                    "{past}: {lo} at {}, {hi} at {}",
                    e.f_low_hz,
                    e.f_high_hz
                );
            }
        }
        if let (Some(a), Some(b)) = (r.onset.f_hz, r.gas.f_hz) {
            assert!(a < b, "the crossover lies above the onset: {r:?}");
        }
        assert!(r.runs >= 4 && r.events > 0, "the scan alone is four runs");
        for e in [&r.onset, &r.gas] {
            if e.f_hz.is_some() {
                assert!(e.crossings >= 1, "{r:?}");
            }
        }
    }
    // Every probe is a finished run folder: a second search runs none and agrees.
    let probes = |out: &Path| {
        walk(&out.join("probes"))
            .into_iter()
            .filter(|p| p.ends_with("summary.json"))
            .map(|p| std::fs::metadata(p).unwrap().modified().unwrap())
            .collect::<Vec<_>>()
    };
    let before = probes(&out);
    assert_eq!(search(&out), table);
    assert_eq!(probes(&out), before, "the second search reran probes");
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}
