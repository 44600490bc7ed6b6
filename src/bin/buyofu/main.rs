//! `buyofu`: the operator's and the downstream programmer's command.

mod bench;
mod bench_search;
mod monitor;
mod offline;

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
    /// Import BVH or ASF/AMC files into a database (offline: no daemon on it).
    Import(offline::ImportArgs),
    /// List the basic motions of a database (offline).
    Motions(offline::MotionsArgs),
    /// Recompute every key from the raw frames with new n and m (offline).
    Rekey(offline::RekeyArgs),
    /// Benchmarks, reported as ratios to a baseline measured in the same run.
    #[command(subcommand)]
    Bench(bench::Bench),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("BUYOFU_LOG").unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Monitor(a) => monitor::run(a),
        Command::Import(a) => offline::import(a),
        Command::Motions(a) => offline::motions(a),
        Command::Rekey(a) => offline::rekey(a),
        Command::Bench(b) => bench::run(b),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("buyofu: {e:#}");
            ExitCode::FAILURE
        }
    }
}
