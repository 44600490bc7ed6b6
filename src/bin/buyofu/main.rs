//! `buyofu`: the operator's and the downstream programmer's command.

mod bench;
mod bench_faults;
mod bench_search;
mod boundaries;
mod client;
mod demo;
mod eval;
mod export;
mod folds;
mod inspect;
mod monitor;
mod offline;
mod online;
mod search;
mod show;
mod table;
mod web_url;
mod words;

use clap::{Parser, Subcommand};
use client::{exit, ClientError, Socket, SocketArgs};
use std::process::ExitCode;

const EXIT_CODES: &str = "\
Commands without --db talk to a running buyofud over control.sock and query.sock in
--socket-dir, else $BUYOFU_RUN_DIR, else the run_dir of --config (default
/etc/buyofu/buyofu.toml if it exists, else /run/buyofu).

Exit codes:
  0  done
  1  failed (bad input, files, anything else)
  2  bad command line
  3  no buyofud answers on the socket
  4  permission denied on the socket (join its group)
  5  buyofud refused the request (printed as buyofu: <code>: <message>)
  6  buyofud sent something this buyofu does not understand (another release?)
  7  --db names a database that a running buyofud holds";

#[derive(Parser)]
#[command(
    name = "buyofu",
    version,
    about = "Motion-capture database: check the rig, record takes, import, search by motion name",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    sockets: SocketArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Check the rig: decode and print frames from a tracker (like gpsd's gpsmon).
    Monitor(monitor::Args),
    /// The whole method on a simulated rig in under a minute: start here.
    Demo(demo::Args),
    /// Takes: start, stop, discard, purge (control socket).
    Take(online::TakeArgs),
    /// A boundary now, for one part or all (control socket).
    Mark(online::MarkArgs),
    /// Name a basic motion, or supply a named range of a take (control socket).
    Name(online::NameArgs),
    /// Take an actor's reference pose: the next still second (control socket).
    Calibrate(online::CalibrateArgs),
    /// The daemon's state: device, open take, actors, parameters (control socket).
    Status(online::PlainArgs),
    /// Make every frame of the open take durable now (control socket).
    Flush(online::PlainArgs),
    /// The tracker's link: rate, utilization, errors (query socket).
    Devices(online::PlainArgs),
    /// Every take (query socket).
    Takes(online::PlainArgs),
    /// One basic motion, its name history and optionally its frames (query socket).
    Motion(online::MotionArgs),
    /// The latest frame (query socket).
    Poll(online::PollArgs),
    /// Frames, motions and device notices as they happen (query socket).
    Watch(online::WatchArgs),
    /// The browser console's URL, with the token that lets the page run control commands.
    WebUrl,
    /// Search by motion name, by example (--like) or by key (query socket, or --db offline).
    Search(SearchArgs),
    /// Import BVH or ASF/AMC files into a database (offline: no daemon on it).
    Import(offline::ImportArgs),
    /// A take, a frame range or a basic motion as BVH or CSV (query socket, or --db offline).
    Export(export::Args),
    /// What a BVH or ASF/AMC file is made of: joints, where the 15 sites go and why, units, axes.
    Inspect(inspect::Args),
    /// List basic motions (query socket, or --db offline).
    Motions(offline::MotionsArgs),
    /// Recompute every key from the raw frames with new n and m (control socket, or --db offline).
    Rekey(offline::RekeyArgs),
    /// The motion-word dictionary: its entries, or `dictionary rebuild` (daemon, or offline with --db).
    Dictionary(words::DictionaryArgs),
    /// The motion words of the teacher names, with counts (query socket, or --db offline).
    Words(words::WordsArgs),
    /// The paper's Table 1: search every name of a database with a teacher dictionary.
    Eval(Box<eval::Args>),
    /// Benchmarks, reported as ratios to a baseline measured in the same run.
    #[command(subcommand)]
    Bench(bench::Bench),
    /// Boundary F1 of the motion detector on synthetic truth and joined Shorin-ryu clips.
    EvalBoundaries(boundaries::Args),
    /// Leave-styles-out label files of a styled dataset (Bandai Namco's), for `eval`.
    EvalFolds(folds::Args),
}

#[derive(clap::Args)]
struct SearchArgs {
    /// The motion name: `Start Posture > End Posture`.
    name: Option<String>,
    /// A part (head, right_arm, left_arm, trunk, legs) or body.
    #[arg(long)]
    part: Option<String>,
    /// exact, within:K, ranked:K, nearest[:R] (the default), knn[:K], or ranges[:R] (time
    /// ranges of the stored takes, body only).
    #[arg(long)]
    mode: Option<String>,
    /// With --mode ranges: search this take only.
    #[arg(long, value_name = "ID")]
    take: Option<u64>,
    /// Search by example: the motions nearest to this motion's key.
    #[arg(long, value_name = "ID", conflicts_with_all = ["name", "key"])]
    like: Option<u64>,
    /// Search with a key given as letters ('-' for any), for --part.
    #[arg(long, conflicts_with = "name")]
    key: Option<String>,
    /// At most this many hits.
    #[arg(long)]
    limit: Option<usize>,
    /// Database directory (offline); without it, the daemon's query socket answers.
    #[arg(long)]
    db: Option<std::path::PathBuf>,
    /// The SEARCH object as one JSON line.
    #[arg(long)]
    json: bool,
    /// Export every hit into this directory (offline with --db, else through the daemon): a
    /// motion per part hit, the frame range per body hit.
    #[arg(long, value_name = "DIR")]
    export: Option<std::path::PathBuf>,
    /// The format of --export: bvh or csv.
    #[arg(long, default_value = "bvh", requires = "export")]
    export_format: buyofu::export::Format,
    /// The frame of --export: raw or standardized.
    #[arg(long, default_value = "raw", requires = "export")]
    export_frame: buyofu::export::FrameKind,
}

fn run(command: Command, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    use online::{simple, MotionsQuery, SearchQuery};
    match command {
        Command::Monitor(a) => monitor::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Take(a) => online::take(a, s),
        Command::Mark(a) => online::mark(a, s),
        Command::Name(a) => online::name(a, s),
        Command::Calibrate(a) => online::calibrate(a, s),
        Command::Status(a) => simple("status", Socket::Control, a, s, show::status),
        Command::Flush(a) => simple("flush", Socket::Control, a, s, show::ack),
        Command::Devices(a) => simple("devices", Socket::Query, a, s, show::devices),
        Command::Takes(a) => simple("takes", Socket::Query, a, s, show::takes),
        Command::Motion(a) => online::motion(a, s),
        Command::Poll(a) => online::poll(a, s),
        Command::Watch(a) => online::watch(a, s),
        Command::WebUrl => web_url::run(s),
        Command::Search(a) => {
            let q = SearchQuery {
                name: a.name,
                like: a.like,
                key: a.key,
                take: a.take,
                part: a.part,
                mode: a.mode,
                limit: a.limit,
                json: a.json,
            };
            match (a.db, a.export) {
                (Some(db), Some(dir)) => {
                    search::run_export(&db, q, &dir, a.export_format, a.export_frame, s.config.as_deref())
                }
                (Some(db), None) => search::run(&db, q, s.config.as_deref()),
                (None, Some(dir)) => online::search_export(q, s, &dir, a.export_format, a.export_frame),
                (None, None) => online::search(q, s),
            }
        }
        Command::Import(a) => offline::import(a, s.config.as_deref()),
        Command::Inspect(a) => inspect::run(a),
        Command::Export(a) => export::run(a, s),
        Command::Motions(a) => match a.db.clone() {
            Some(db) => offline::motions(&db, a),
            None => online::motions(
                MotionsQuery { take: a.take, name: a.name, part: a.part, limit: a.limit, json: a.json },
                s,
            ),
        },
        Command::Rekey(a) => match a.db.clone() {
            Some(db) => offline::rekey(&db, a, s.config.as_deref()),
            None => online::rekey(a.n, a.m, a.json, s),
        },
        Command::Dictionary(a) => match (&a.db, a.action) {
            (Some(_), _) => words::dictionary(a),
            (None, Some(words::DictionaryAction::Rebuild)) => online::dictionary_rebuild(a.json, s),
            (None, None) => online::dictionary(a.part, a.json, s),
        },
        Command::Words(a) => match &a.db {
            Some(_) => words::words(a),
            None => online::words(a.json, s),
        },
        Command::Eval(a) => eval::run(*a),
        Command::Bench(b) => bench::run(b),
        Command::EvalBoundaries(a) => boundaries::run(a),
        Command::EvalFolds(a) => folds::run(a),
    }
}

/// The exit code of an error (see [`EXIT_CODES`]).
fn exit_code(e: &anyhow::Error) -> u8 {
    if let Some(c) = e.downcast_ref::<ClientError>() {
        c.exit_code()
    } else if e.downcast_ref::<offline::DbHeld>().is_some() {
        exit::DB_HELD
    } else {
        exit::FAILURE
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("BUYOFU_LOG").unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    match run(cli.command, &cli.sockets) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("buyofu: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}
