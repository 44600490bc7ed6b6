//! `buyofu`: the operator's and the downstream programmer's command.

mod bench;
mod boundaries;
mod monitor;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "buyofu", version, about = "Motion-capture database: check the rig, import, search by motion name")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check the rig: decode and print frames from a tracker (like gpsd's gpsmon).
    Monitor(monitor::Args),
    /// Benchmarks, reported as ratios to a baseline measured in the same run.
    #[command(subcommand)]
    Bench(bench::Bench),
    /// Boundary F1 of the motion detector on synthetic truth and joined Shorin-ryu clips.
    EvalBoundaries(boundaries::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("BUYOFU_LOG").unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Monitor(a) => monitor::run(a),
        Command::Bench(b) => bench::run(b),
        Command::EvalBoundaries(a) => boundaries::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("buyofu: {e:#}");
            ExitCode::FAILURE
        }
    }
}
