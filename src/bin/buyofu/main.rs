//! `buyofu`: the operator's and the downstream programmer's command.

mod bench;
mod bench_search;
mod boundaries;
mod eval;
mod monitor;
mod offline;
mod words;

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
    /// Show the motion-word dictionary: word pairs, counts, partial vectors (offline).
    Dictionary(words::DictionaryArgs),
    /// Show the motion words of the teacher names, with counts (offline).
    Words(words::WordsArgs),
    /// The paper's Table 1: search every name of a database with a teacher dictionary.
    Eval(eval::Args),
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
        Command::Import(a) => offline::import(a),
        Command::Motions(a) => offline::motions(a),
        Command::Rekey(a) => offline::rekey(a),
        Command::Dictionary(a) => words::dictionary(a),
        Command::Words(a) => words::words(a),
        Command::Eval(a) => eval::run(a),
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
