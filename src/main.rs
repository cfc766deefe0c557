//! The `panflow` command: parses arguments and hands over to the library.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

use panflow::config::Config;

#[derive(Parser)]
#[command(
    name = "panflow",
    version,
    about = "Event-driven MD of granular flow in a vibrating pan"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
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
    },
    /// Print the full config (defaults merged with CONFIG and --set) as TOML.
    Config {
        config: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command.unwrap_or(Command::Run {
        config: None,
        set: vec![],
        out: PathBuf::from("panflow-out"),
    }) {
        Command::Run { config, set, out } => {
            let cfg = Config::load(config.as_deref(), &set)?;
            let r = panflow::run::run(&cfg, &out)?;
            println!("{}", panflow::run::human_summary(&r.summary));
            println!("wrote {}", r.out_dir.join("summary.json").display());
        }
        Command::Config { config, set } => {
            print!("{}", Config::load(config.as_deref(), &set)?.to_toml());
        }
    }
    Ok(())
}
