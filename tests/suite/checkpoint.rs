//! Checkpoint and restart (issues 6 and 15): a run of any scene killed with SIGKILL at
//! any moment leaves a whole checkpoint or none, and its resumption ends with the same
//! events, `final_state_hash`, maps, trajectory and logs as the run that was never
//! interrupted.

use std::path::Path;

use super::common::Scratch;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use panflow::io::hash::{FNV_START, fnv1a};
use panflow::run::checkpoint;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_panflow");

/// The paper's pan, short: 0.6 s simulated with a checkpoint every 0.05 s (12 of them,
/// in equilibration and in sampling).
const ARGS: &[&str] = &[
    "--set",
    "run.equilibrate=0.3",
    "--set",
    "run.duration=0.3",
    "--set",
    "run.checkpoint_every=0.05",
    "--set",
    "run.bottom_map=true",
    "--set",
    "run.field_snapshots=100",
    "--set",
    "output.trajectory_every=0.02",
];

fn scratch(name: &str) -> Scratch {
    super::common::scratch(&format!("ckpt-{name}"))
}

fn finish(args: &[String]) {
    let st = Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success(), "panflow {args:?} failed");
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The facts a resumed run must reproduce exactly (the maps and the trajectory by a hash
/// of their text: a resumed trajectory has every frame once).
fn outcome(dir: &Path) -> (String, u64, u64, String, u64) {
    let s = summary(dir);
    let bottom_map = std::fs::read_to_string(dir.join("bottom_map.json")).unwrap();
    let field = std::fs::read_to_string(dir.join("velocity_field.json")).unwrap();
    let frames = std::fs::read_to_string(dir.join("trajectory.xyz")).unwrap();
    assert_eq!(
        frames.matches("Properties=").count(),
        31,
        "frames 0, 0.02, …, 0.6"
    );
    (
        s["final_state_hash"].as_str().unwrap().to_string(),
        s["events"].as_u64().unwrap(),
        s["wall_collisions"].as_u64().unwrap(),
        format!("{} {}", s["omega_t"], s["omega_r"]),
        fnv1a(FNV_START, format!("{bottom_map}{field}{frames}").as_bytes()),
    )
}

/// Start a run, SIGKILL it after `delay`, and return whether it was still running then.
fn start_and_kill(args: &[String], delay: Duration) -> bool {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap_or(()); // SIGKILL on Unix
    child.wait().unwrap();
    running
}

/// Start `args`, wait for its first checkpoint in `dir` (written atomically, so it is
/// whole once it exists), then `extra` more, and SIGKILL it. True when the kill landed
/// on a running process that had written a checkpoint: a kill timed from the run's
/// start alone misses every checkpoint when the machine is loaded (the sector engine's
/// wall time swings most under load).
fn kill_after_a_checkpoint(args: &[String], dir: &Path, extra: Duration) -> bool {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    while !checkpoint::path(dir).exists() && child.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(extra);
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap_or(()); // SIGKILL on Unix
    child.wait().unwrap();
    running && checkpoint::path(dir).exists()
}

/// Run `args` whole; then start, SIGKILL at spread moments (before the first checkpoint,
/// during writes), kill each resumption once more, finish it, and compare what
/// `outcome` reads of each folder with the whole run's. At least `min_resumed` kills must
/// land after a checkpoint.
fn kill_and_resume<T: PartialEq + std::fmt::Debug>(
    name: &str,
    args: &[&str],
    outcome: impl Fn(&Path) -> T,
    kills: usize,
    min_resumed: usize,
) {
    let with_out = |out: &Path| {
        let mut a = vec!["run".to_string()];
        a.extend(args.iter().map(|s| s.to_string()));
        a.extend(["--out".into(), out.display().to_string()]);
        a
    };
    let whole = scratch(&format!("{name}-whole"));
    let t0 = Instant::now();
    finish(&with_out(&whole));
    let span = t0.elapsed();
    let expected = outcome(&whole);
    assert!(
        !checkpoint::path(&whole).exists(),
        "a finished run leaves no checkpoint"
    );
    let mut resumed = 0;
    for k in 1..=kills {
        let dir = scratch(&format!("{name}-kill{k}"));
        let killed = start_and_kill(&with_out(&dir), span.mul_f64(k as f64 / (kills + 1) as f64));
        if !killed {
            continue; // this machine ran it faster than the reference run
        }
        if !checkpoint::path(&dir).exists() {
            continue; // killed before the first checkpoint: nothing to resume, nothing lost
        }
        checkpoint::verify(&dir).unwrap();
        // Kill the resumed run once more, then let it finish.
        let again = vec![
            "run".to_string(),
            "--resume".into(),
            dir.display().to_string(),
        ];
        start_and_kill(&again, span.mul_f64(0.3));
        if checkpoint::path(&dir).exists() {
            checkpoint::verify(&dir).unwrap();
            finish(&again);
        }
        assert_eq!(outcome(&dir), expected, "{name}: kill {k}");
        resumed += 1;
    }
    assert!(
        resumed >= min_resumed,
        "{name}: only {resumed} kills landed after a checkpoint"
    );
}

/// A file's text, hashed (a resumed file must hold every line once).
fn text_hash(dir: &Path, file: &str) -> u64 {
    let text = std::fs::read_to_string(dir.join(file)).unwrap();
    fnv1a(FNV_START, text.as_bytes())
}

#[test]
fn killed_runs_resume_to_the_uninterrupted_result() {
    kill_and_resume("pan", ARGS, outcome, 8, 3);
}

/// The box with a trajectory and checkpoints (the command of issue 15, at N = 1000 and
/// shorter): the resumed run has the uninterrupted run's events, hash, pressure and
/// frames (every frame once, with the periodic cell).
#[test]
fn killed_box_runs_resume_to_the_uninterrupted_result() {
    let args = [
        "configs/box.toml",
        "--set",
        "particles.n=1000",
        // An instant start: the kills land in the run, not in a compression.
        "--set",
        "init.kind=fcc",
        "--set",
        "run.equilibrate=10",
        "--set",
        "run.duration=20",
        "--set",
        "output.trajectory_every=1",
        "--set",
        "run.checkpoint_every=3",
    ];
    let outcome = |dir: &Path| {
        let s = summary(dir);
        let frames = std::fs::read_to_string(dir.join("trajectory.xyz")).unwrap();
        assert_eq!(
            frames.matches("Properties=").count(),
            31,
            "frames 0, 1, …, 30 τ"
        );
        assert!(frames.contains("Lattice=") && frames.contains("pbc=\"T T T\""));
        (
            s["final_state_hash"].as_str().unwrap().to_string(),
            s["events"].as_u64().unwrap(),
            format!("{} {}", s["pressure_z"], s["collision_rate"]),
            text_hash(dir, "trajectory.xyz"),
        )
    };
    kill_and_resume("box", &args, outcome, 5, 2);
}

/// The ball on its plate, chattering under the TC model for long enough to be killed:
/// the resumed run has the same events, hash, trajectory and impact log.
#[test]
fn killed_ball_runs_resume_to_the_uninterrupted_result() {
    let args = [
        "--set",
        "scene=ball",
        "--set",
        "plate.amplitude=0.0004",
        "--set",
        "forcing.frequency_hz=25",
        "--set",
        "run.equilibrate=20",
        "--set",
        "run.duration=100",
        "--set",
        "output.trajectory_every=0.5",
        "--set",
        "run.checkpoint_every=7",
    ];
    let outcome = |dir: &Path| {
        let s = summary(dir);
        assert_eq!(s["trajectory_frames"], 241, "frames 0, 0.5, …, 120 s");
        (
            s["final_state_hash"].as_str().unwrap().to_string(),
            s["events"].as_u64().unwrap(),
            s["impacts"].as_u64().unwrap(),
            text_hash(dir, "trajectory.xyz"),
            text_hash(dir, "impacts.csv"),
        )
    };
    kill_and_resume("ball", &args, outcome, 4, 2);
}

#[test]
fn a_damaged_or_missing_checkpoint_is_refused_by_name() {
    let dir = scratch("damaged");
    std::fs::create_dir_all(&dir).unwrap();
    let resume = |d: &Path| {
        let o = Command::new(BIN)
            .args(["run", "--resume", &d.display().to_string()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    assert!(resume(&dir).contains("holds no checkpoint"));
    std::fs::write(checkpoint::path(&dir), b"PFCKPT03 truncated").unwrap();
    let e = resume(&dir);
    assert!(e.contains("checkpoint.bin") && e.contains("hash"), "{e}");
}

/// A checkpoint written on the sector engine with 2 threads resumes with 3 threads, or on
/// the serial loop, to the hash of the uninterrupted run (issues 16, 21): the thread
/// count decides nothing the checkpoint or the events depend on.
#[test]
#[ignore = "long (kills and resumes on the sector engine): cargo test --profile ci --test suite -- --ignored"]
fn checkpoints_resume_with_any_thread_count() {
    let args = |threads: &str, out: &Path| -> Vec<String> {
        [
            "run",
            "configs/box.toml",
            "--set",
            "particles.n=2000",
            "--set",
            "init.kind=fcc",
            "--set",
            "run.equilibrate=10",
            "--set",
            "run.duration=10",
            "--set",
            "run.checkpoint_every=2",
            "--set",
            "engine.sectors=4",
            "--threads",
            threads,
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
    };
    let whole = scratch("threads-whole");
    finish(&args("2", &whole));
    let expected = summary(&whole)["final_state_hash"].clone();
    let serial = scratch("threads-serial");
    let mut a = args("1", &serial);
    a.extend(["--set".into(), "engine.sectors=1".into()]);
    finish(&a);
    assert_eq!(
        summary(&serial)["final_state_hash"],
        expected,
        "serial path"
    );
    let span = {
        let t0 = Instant::now();
        finish(&args("2", &scratch("threads-timing")));
        t0.elapsed()
    };
    let mut resumed = 0;
    for k in 1..=4 {
        let dir = scratch(&format!("threads-kill{k}"));
        if !kill_after_a_checkpoint(&args("2", &dir), &dir, span.mul_f64((k - 1) as f64 / 8.0)) {
            continue;
        }
        finish(&[
            "run".into(),
            "--resume".into(),
            dir.display().to_string(),
            "--threads".into(),
            (1 + k % 3).to_string(),
        ]);
        assert_eq!(summary(&dir)["final_state_hash"], expected, "kill {k}");
        resumed += 1;
    }
    assert!(
        resumed >= 2,
        "only {resumed} kills landed after a checkpoint"
    );
}
