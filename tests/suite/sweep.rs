//! Sweeps (issue 4): a grid run as two shards and collected gives the same table as one
//! unsharded run, a rerun resumes without running anything again, and a planned sweep
//! run point by point by index (a job array; issue 7) gives the same table too; with
//! replicas (issue 31) likewise, and each replica's row is the same whatever K and the
//! shard.

use panflow::config::Config;
use panflow::sweep::{collect, grid, parse_axis, plan, run_index, run_sweep};

/// A table's lines without the wall time, the one column that depends on the machine's
/// load.
fn file_without_timing(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|&c| c == "wall_seconds").unwrap();
    text.lines()
        .map(|l| {
            let mut c: Vec<&str> = l.split(',').collect();
            c.remove(wall);
            c.join(",")
        })
        .collect()
}

fn table_without_timing(dir: &std::path::Path) -> Vec<String> {
    file_without_timing(&dir.join("phase.csv"))
}

/// A small pan, quick to run, with `extra` settings.
fn small_pan(extra: &[&str]) -> Config {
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
    .chain(extra)
    .map(|s| s.to_string())
    .collect();
    Config::from_toml(&text, &sets).unwrap()
}

#[test]
fn two_shards_collect_to_the_unsharded_table() {
    let cfg = small_pan(&[]);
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
        let (r, _) = run_index(&planned, k).unwrap();
        assert_eq!((r.point, r.replica), (points[k], 0));
    }
    assert!(run_index(&planned, 6).is_err());
    collect(&planned).unwrap();
    assert_eq!(table_without_timing(&planned), a);
}

/// Replicas (issue 31): three runs per point through the one-command sweep and through
/// plan/run/collect give one table, whose rows carry the replicas' columns; each run's
/// row (runs.csv) is the same with K = 2 run as two shards, and replica 0 is the point as
/// a sweep without replicas runs it.
#[test]
fn replicas_give_one_table_whatever_the_path_and_a_run_whatever_k() {
    let points = grid(&parse_axis("25").unwrap(), &parse_axis("0,120").unwrap());
    let root = super::common::scratch("sweep-replicas");
    let three = small_pan(&["sweep.replicas=3"]);
    let whole = root.join("whole");
    let r = run_sweep(&three, &points, &whole, (0, 1), false).unwrap();
    assert_eq!((r.ran, r.failed.len()), (6, 0));
    assert_eq!(collect(&whole).unwrap().1, 2);
    let table = table_without_timing(&whole);
    assert!(
        table[0].ends_with(panflow::analysis::phase_row::REPLICA_HEADER),
        "{}",
        table[0]
    );
    let text = std::fs::read_to_string(whole.join("phase.csv")).unwrap();
    for line in text.lines().skip(1) {
        let row = panflow::analysis::phase_row::PhaseRow::from_csv(line).unwrap();
        let rep = row.replicas.expect("a replicated row");
        assert_eq!(rep.count, 3);
        assert!(
            [1.0, 2.0 / 3.0, 1.0 / 3.0].contains(&rep.state_agreement),
            "{rep:?}"
        );
        assert!(row.omega_t.stderr.is_finite() && rep.omega_t_block_stderr > 0.0);
    }
    // The replicas are independent runs: their seeds, and so their ω, differ.
    let runs = file_without_timing(&whole.join("runs.csv"));
    let omega_t = |l: &String| l.split(',').nth(3).unwrap().to_string();
    assert_ne!(omega_t(&runs[1]), omega_t(&runs[2]), "{runs:?}");
    // The job array: every run by its index, in any order.
    let planned = root.join("planned");
    assert_eq!(plan(&three, &points, &planned).unwrap(), 6);
    for k in [4, 1, 5, 0, 2, 3] {
        let (r, _) = run_index(&planned, k).unwrap();
        assert_eq!((r.point, r.replica), (points[k / 3], (k % 3) as u32));
    }
    collect(&planned).unwrap();
    assert_eq!(table_without_timing(&planned), table);
    assert_eq!(
        file_without_timing(&planned.join("runs.csv")),
        file_without_timing(&whole.join("runs.csv"))
    );
    // K = 2 in two shards: its runs are the first two replicas of K = 3, bit for bit.
    let two = small_pan(&["sweep.replicas=2"]);
    let sharded = root.join("two");
    for i in 0..2 {
        run_sweep(&two, &points, &sharded, (i, 2), false).unwrap();
    }
    collect(&sharded).unwrap();
    let of_three: Vec<String> = file_without_timing(&whole.join("runs.csv"))
        .into_iter()
        .filter(|l| !l.starts_with("2,"))
        .collect();
    assert_eq!(file_without_timing(&sharded.join("runs.csv")), of_three);
    // Replica 0 is the sweep without replicas: today's seeds, folders and rows.
    let single = root.join("single");
    run_sweep(&small_pan(&[]), &points, &single, (0, 1), false).unwrap();
    collect(&single).unwrap();
    let zeros: Vec<String> = of_three
        .iter()
        .filter(|l| l.starts_with("0,"))
        .map(|l| l[2..].to_string())
        .collect();
    assert_eq!(table_without_timing(&single)[1..], zeros[..]);
    // A campaign over a grid already run: replicas 1 and 2 by index, replica 0 from the
    // grid's table, collect to the same K = 3 table.
    let campaign = root.join("campaign");
    plan(&three, &points, &campaign).unwrap();
    for k in [1, 2, 4, 5] {
        run_index(&campaign, k).unwrap();
    }
    std::fs::copy(
        single.join("phase.csv"),
        campaign.join(panflow::sweep::REPLICA0_TABLE),
    )
    .unwrap();
    collect(&campaign).unwrap();
    assert_eq!(table_without_timing(&campaign), table);
}
