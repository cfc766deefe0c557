//! The `panflow` command: parses arguments and hands over to the library.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use panflow::config::Config;

/// Large tables on transparent huge pages (see `panflow::io::hugepages`).
#[global_allocator]
static ALLOCATOR: panflow::io::hugepages::HugePages = panflow::io::hugepages::HugePages;

#[derive(Parser)]
#[command(
    name = "panflow",
    version,
    about = "Event-driven MD of granular flow in a vibrating pan"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// No progress line on stderr (it is drawn only on a terminal anyway).
    #[arg(long, short, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run one state point (the embedded default when no config is given).
    Run {
        /// TOML config; without it the embedded default scene runs.
        config: Option<PathBuf>,
        /// Override a field by its dotted name, e.g. --set particles.n=4000.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "panflow-out")]
        out: PathBuf,
        /// Continue the killed run in DIR from its checkpoint (`run.checkpoint_every`),
        /// under the config it was started with.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "out"])]
        resume: Option<PathBuf>,
        /// Threads of the run's event loop (replaces engine.threads; with --resume too:
        /// the results do not depend on it).
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
    },
    /// Run a grid of state points (f, α) in parallel; resumable and shardable.
    Sweep(Box<SweepArgs>),
    /// Draw the paper's figures from a sweep or run folder into DIR/figures or --out (PNG and SVG).
    Figures {
        dir: PathBuf,
        /// Where the images go (default DIR/figures). Drawing from a tracked table
        /// (`perf/`, `docs/data`) into `target/` leaves the tracked files alone.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// A bisection search's boundary.csv (or its folder) to draw over a grid's Figs.
        /// 4 and 7, with Eq. 16 fitted to its onsets.
        #[arg(long, value_name = "CSV")]
        boundary: Option<PathBuf>,
    },
    /// Time the standard workloads, lazy against reference engine from the same start,
    /// and print the table (results also in RESULTS/<workload>.json).
    Bench {
        /// Shorter runs (CI).
        #[arg(long)]
        quick: bool,
        /// Alternate lazy and reference this many times per workload (median reported).
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Only workloads whose name contains this.
        #[arg(long, default_value = "")]
        only: String,
        /// Fail unless the lazy engine is at least 8x the reference on the N = 32000 box.
        #[arg(long)]
        guard: bool,
        /// Instead of the workloads: the sector engine's guard on the N = 256000 box (two
        /// sectors on one thread at least 0.85x the serial loop, the two taking turns on one
        /// core; every hash the serial loop's; two threads reported).
        #[arg(long)]
        sector_guard: bool,
        /// Where the workloads' starts and runs are kept (starts are reused).
        #[arg(long, default_value = "target/panflow-bench")]
        work: PathBuf,
        /// Where the JSON results go (the figures of record in perf/results are refreshed
        /// only when named here).
        #[arg(long, default_value = "target/panflow-bench/results")]
        results: PathBuf,
    },
    /// Print the full config (defaults merged with CONFIG and --set) as TOML.
    Config {
        config: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print the reference of every field instead (docs/config.md).
        #[arg(long, conflicts_with_all = ["config", "set"])]
        reference: bool,
    },
    /// Derive the surface waves, sectors and stream function of finished pan runs again
    /// from their saved series (run.surface_waves, run.stream_function), with today's
    /// analysis; updates their JSON files and summary.json.
    Waves {
        /// Run folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

/// The points of a sweep and its base config.
#[derive(Args)]
struct GridArgs {
    /// Base TOML config (the embedded default when absent).
    config: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Frequencies in Hz: a list `a,b,c` or `START:STOP:COUNT` (ends included).
    #[arg(long, default_value = panflow::sweep::PAPER_FREQUENCIES)]
    frequencies: String,
    /// Phase shifts α_xz in degrees, as for --frequencies.
    #[arg(long, default_value = panflow::sweep::PAPER_ALPHAS)]
    alphas: String,
    /// The documented quick grid: 6 frequencies (10–55 Hz) × 8 phase shifts, 1 s + 0.5 s.
    #[arg(long)]
    quick: bool,
    /// Independent runs per point (replaces sweep.replicas): the table's errors then come
    /// from their spread.
    #[arg(long, value_name = "K")]
    replicas: Option<u32>,
}

impl GridArgs {
    fn resolve(self) -> Result<(Config, Vec<panflow::sweep::Point>)> {
        let mut set = self.set;
        if let Some(k) = self.replicas {
            set.push(format!("sweep.replicas={k}"));
        }
        let (freqs, alphas) = if self.quick {
            set.push(format!(
                "run.equilibrate={}",
                panflow::sweep::QUICK_EQUILIBRATE
            ));
            set.push(format!("run.duration={}", panflow::sweep::QUICK_DURATION));
            (
                panflow::sweep::QUICK_FREQUENCIES,
                panflow::sweep::QUICK_ALPHAS,
            )
        } else {
            (self.frequencies.as_str(), self.alphas.as_str())
        };
        let cfg = Config::load(self.config.as_deref(), &set)?;
        let points = panflow::sweep::grid(
            &panflow::sweep::parse_axis(freqs)?,
            &panflow::sweep::parse_axis(alphas)?,
        );
        Ok((cfg, points))
    }
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    action: Option<SweepAction>,
    #[command(flatten)]
    grid: GridArgs,
    /// Run only the points whose index modulo N is I (0 ≤ I < N).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Output folder: one sub-folder per point under points/, then phase.csv.
    #[arg(long, default_value = "panflow-sweep")]
    out: PathBuf,
}

#[derive(Subcommand)]
enum SweepAction {
    /// Write the plan of a sweep (DIR/manifest.json, DIR/sweep.toml) for a job array.
    Plan {
        #[command(flatten)]
        grid: GridArgs,
        #[arg(long, default_value = "panflow-sweep")]
        out: PathBuf,
    },
    /// Run point K of the sweep planned in DIR (K = $SLURM_ARRAY_TASK_ID in a job array).
    Run {
        dir: PathBuf,
        #[arg(long, value_name = "K")]
        index: usize,
    },
    /// Gather the finished points of DIR into DIR/phase.csv (and with replicas each
    /// run's row into DIR/runs.csv).
    Collect {
        dir: PathBuf,
        /// A phase.csv of the same points' replica 0, for a campaign that adds replicas to
        /// a grid already run (kept as DIR/replica0.csv; a point's own folder wins).
        #[arg(long, value_name = "TABLE")]
        replica0: Option<PathBuf>,
    },
    /// Find the heap → toroidal onset and the toroidal → gas crossover at each α by
    /// bracketing and bisection (DIR/boundary.csv).
    Boundary(BoundaryArgs),
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct BoundaryArgs {
    #[command(subcommand)]
    action: Option<BoundaryAction>,
    #[command(flatten)]
    spec: BoundarySpec,
    #[arg(long, default_value = "panflow-boundary")]
    out: PathBuf,
}

/// The α's and the search of a boundary run.
#[derive(Args)]
struct BoundarySpec {
    /// Base TOML config (the embedded default when absent).
    config: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Phase shifts α_xz in degrees: a list `a,b,c` or `START:STOP:COUNT`.
    #[arg(long, default_value = panflow::sweep::PAPER_ALPHAS)]
    alphas: String,
    /// Lowest frequency searched, Hz. 10 Hz, not the grid's 5: the 5 Hz bed's creep
    /// passes the roll test at some α (docs/reproduction.md) and costs 25 × a probe.
    #[arg(long, default_value_t = panflow::boundary::Search::default().f_min)]
    f_min: f64,
    /// Highest frequency searched, Hz.
    #[arg(long, default_value_t = panflow::boundary::Search::default().f_max)]
    f_max: f64,
    /// Frequencies of the bracketing scan over [f-min, f-max], ends included.
    #[arg(long, default_value_t = panflow::boundary::Search::default().scan)]
    scan: u32,
    /// Final bracket width, Hz.
    #[arg(long, default_value_t = panflow::boundary::Search::default().width)]
    width: f64,
    /// Seeds per α (each brackets the boundaries on its own).
    #[arg(long, default_value_t = panflow::boundary::Search::default().seeds)]
    seeds: u32,
}

impl BoundarySpec {
    fn resolve(self) -> Result<(Config, panflow::boundary::Search, Vec<f64>)> {
        let cfg = Config::load(self.config.as_deref(), &self.set)?;
        let search = panflow::boundary::Search {
            f_min: self.f_min,
            f_max: self.f_max,
            scan: self.scan,
            width: self.width,
            seeds: self.seeds,
        };
        Ok((cfg, search, panflow::sweep::parse_axis(&self.alphas)?))
    }
}

#[derive(Subcommand)]
enum BoundaryAction {
    /// Write the plan (DIR/boundary.toml, DIR/boundary.json) for a job array.
    Plan {
        #[command(flatten)]
        spec: BoundarySpec,
        #[arg(long, default_value = "panflow-boundary")]
        out: PathBuf,
    },
    /// Search α number K of the plan in DIR (a job-array task).
    Run {
        dir: PathBuf,
        #[arg(long, value_name = "K")]
        index: usize,
    },
    /// Gather the searched α's of DIR into DIR/boundary.csv.
    Collect { dir: PathBuf },
}

fn boundary(a: BoundaryArgs) -> Result<()> {
    use panflow::boundary as b;
    let say = |r: &b::Boundary| {
        let f = |e: &b::Estimate| match e.f_hz {
            Some(x) => format!("{x:.2} Hz [{}, {}]", e.f_low_hz, e.f_high_hz),
            None => format!("{:?} the range", e.place),
        };
        println!(
            "α = {:6.1}°: onset {}, gas {}, {} runs",
            r.alpha_deg,
            f(&r.onset),
            f(&r.gas),
            r.runs
        )
    };
    match a.action {
        Some(BoundaryAction::Plan { spec, out }) => {
            let (cfg, search, alphas) = spec.resolve()?;
            let n = b::plan(&cfg, &search, &alphas, &out)?;
            println!(
                "planned {n} phase shifts in {}: run them with `panflow sweep boundary run {} \
                 --index K`, K = 0 … {}",
                out.join("boundary.json").display(),
                out.display(),
                n - 1
            );
        }
        Some(BoundaryAction::Run { dir, index }) => say(&b::run_index(&dir, index)?),
        Some(BoundaryAction::Collect { dir }) => {
            let (path, rows) = b::collect(&dir)?;
            println!("wrote {} ({} phase shifts)", path.display(), rows.len());
        }
        None => {
            let (cfg, search, alphas) = a.spec.resolve()?;
            b::plan(&cfg, &search, &alphas, &a.out)?;
            for r in b::run_all(&a.out)? {
                say(&r);
            }
            println!("wrote {}", a.out.join("boundary.csv").display());
        }
    }
    Ok(())
}

fn sweep(a: SweepArgs, quiet: bool) -> Result<()> {
    match a.action {
        Some(SweepAction::Boundary(b)) => return boundary(b),
        Some(SweepAction::Collect { dir, replica0 }) => {
            if let Some(table) = replica0 {
                std::fs::copy(&table, dir.join(panflow::sweep::REPLICA0_TABLE))
                    .with_context(|| format!("copying {}", table.display()))?;
            }
            let (path, n) = panflow::sweep::collect(&dir)?;
            println!("wrote {} ({n} points)", path.display());
            return Ok(());
        }
        Some(SweepAction::Plan { grid, out }) => {
            let (cfg, points) = grid.resolve()?;
            let n = panflow::sweep::plan(&cfg, &points, &out)?;
            println!(
                "planned {n} runs in {}: run them with `panflow sweep run {} --index K`, K = 0 … {} \
                 (sbatch --array=0-{} configs/slurm/sweep.sbatch)",
                out.join("manifest.json").display(),
                out.display(),
                n - 1,
                n - 1
            );
            return Ok(());
        }
        Some(SweepAction::Run { dir, index }) => {
            let (r, s) = panflow::sweep::run_index(&dir, index)?;
            println!(
                "run {index}: f = {} Hz, α = {}°, replica {}: {}",
                r.point.frequency_hz,
                r.point.alpha_deg,
                r.replica,
                s["state"].as_str().unwrap_or("?")
            );
            return Ok(());
        }
        None => {}
    }
    let (cfg, points) = a.grid.resolve()?;
    let shard = match a.shard.as_deref() {
        Some(s) => panflow::sweep::parse_shard(s)?,
        None => (0, 1),
    };
    let r = panflow::sweep::run_sweep(&cfg, &points, &a.out, shard, !quiet)?;
    println!(
        "ran {} runs ({} already finished) in {:.1} s wall, {} events",
        r.ran, r.skipped, r.wall_seconds, r.events
    );
    let (path, n) = panflow::sweep::collect(&a.out)?;
    println!("wrote {} ({n} points)", path.display());
    if !r.failed.is_empty() {
        anyhow::bail!(
            "{} runs failed (see error.txt in their folders)",
            r.failed.len()
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let progress = panflow::io::progress::Progress::new(!cli.quiet);
    match cli.command.unwrap_or(Command::Run {
        config: None,
        set: vec![],
        out: PathBuf::from("panflow-out"),
        resume: None,
        threads: None,
    }) {
        Command::Run {
            config,
            set,
            out,
            resume,
            threads,
        } => {
            let r = match resume {
                Some(dir) => panflow::run::resume(&dir, &progress, threads)?,
                None => {
                    let mut cfg = Config::load(config.as_deref(), &set)?;
                    if let Some(t) = threads {
                        cfg.engine.threads = t;
                    }
                    if !cli.quiet {
                        eprintln!("engine: {}", panflow::run::path_choice(&cfg));
                    }
                    panflow::run::run_with(&cfg, &out, &progress)?
                }
            };
            println!("{}", panflow::run::human_summary(&r.summary));
            println!("wrote {}", r.out_dir.join("summary.json").display());
        }
        Command::Sweep(a) => sweep(*a, cli.quiet)?,
        Command::Figures { dir, out, boundary } => {
            let boundary = boundary.map(|b| {
                if b.is_dir() {
                    b.join("boundary.csv")
                } else {
                    b
                }
            });
            for p in panflow::figures::draw(&dir, boundary.as_deref(), out.as_deref())? {
                println!("wrote {}", p.display());
            }
        }
        Command::Bench {
            quick,
            rounds,
            only,
            guard,
            sector_guard,
            work,
            results,
        } => {
            if sector_guard {
                println!(
                    "{}",
                    panflow::bench::sector_guard(&std::env::current_exe()?, quick, rounds, &work)?
                );
                return Ok(());
            }
            let r = panflow::bench::run(quick, rounds, &only, &work, &results, &progress)?;
            print!("{}", panflow::bench::table(&r));
            println!("wrote {}/*.json", results.display());
            if guard {
                println!("{}", panflow::bench::guard(&r)?);
            }
        }
        Command::Config {
            config,
            set,
            reference,
        } => {
            if reference {
                print!("{}", panflow::config::reference::markdown());
            } else {
                print!("{}", Config::load(config.as_deref(), &set)?.to_toml());
            }
        }
        Command::Waves { dirs } => {
            for dir in dirs {
                panflow::run::rederive_waves(&dir)?;
                println!("derived {}", dir.display());
            }
        }
    }
    Ok(())
}
