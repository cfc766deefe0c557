//! Sweeps (issue 4): a grid run as two shards and collected gives the same table as one
//! unsharded run, a rerun resumes without running anything again, and a planned sweep
//! run point by point by index (a job array; issue 7) gives the same table too.

use panflow::config::Config;
use panflow::sweep::{collect, grid, parse_axis, plan, run_index, run_sweep};

fn table_without_timing(dir: &std::path::Path) -> Vec<String> {
    // Wall time is the one column that depends on the machine's load.
    std::fs::read_to_string(dir.join("phase.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn two_shards_collect_to_the_unsharded_table() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml"))
        .unwrap();
    let sets: Vec<String> = [
        "particles.n=300",
        "pan.radius_over_sigma=6",
        "run.equilibrate=0.05",
        "run.duration=0.05",
        "run.blocks=5",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let cfg = Config::from_toml(&text, &sets).unwrap();
    let points = grid(
        &parse_axis("20,30").unwrap(),
        &parse_axis("0:180:3").unwrap(),
    );
    let root = super::common::scratch("sweep");
    let (whole, sharded) = (root.join("whole"), root.join("sharded"));
    let r = run_sweep(&cfg, &points, &whole, (0, 1), false).unwrap();
    assert_eq!((r.ran, r.skipped, r.failed.len()), (6, 0, 0));
    collect(&whole).unwrap();
    for i in 0..2 {
        let r = run_sweep(&cfg, &points, &sharded, (i, 2), false).unwrap();
        assert_eq!((r.ran, r.failed.len()), (3, 0));
    }
    let (_, rows) = collect(&sharded).unwrap();
    assert_eq!(rows, 6);
    let (a, b) = (table_without_timing(&whole), table_without_timing(&sharded));
    assert_eq!(a.len(), 7);
    assert_eq!(a, b);
    // Resume: everything is finished, nothing runs again.
    let r = run_sweep(&cfg, &points, &sharded, (0, 1), false).unwrap();
    assert_eq!((r.ran, r.skipped), (0, 6));
    // A job array: the plan, each point by its index in any order, then collect.
    let planned = root.join("planned");
    assert_eq!(plan(&cfg, &points, &planned).unwrap(), 6);
    for k in [5, 0, 3, 1, 4, 2] {
        let (p, _) = run_index(&planned, k).unwrap();
        assert_eq!(p, points[k]);
    }
    assert!(run_index(&planned, 6).is_err());
    collect(&planned).unwrap();
    assert_eq!(table_without_timing(&planned), a);
}
