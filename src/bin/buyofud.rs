//! `buyofud`: the motion-capture database daemon (see `buyofu::daemon` and
//! docs/PROTOCOL.md).

use buyofu::daemon::{self, config::Config};
use buyofu::tracker::Protocol;
use clap::Parser;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tracing_subscriber::prelude::*;

/// Exit code of a configuration that does not validate.
const EXIT_CONFIG: u8 = 2;

#[derive(Parser)]
#[command(
    name = "buyofud",
    version,
    about = "Motion-capture database daemon: capture takes from a Flock of Birds or Liberty, serve them on Unix sockets"
)]
struct Args {
    /// Configuration file (default: /etc/buyofu/buyofu.toml if it exists, else the defaults).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Serial port of the tracker (overrides tracker.port).
    #[arg(long)]
    port: Option<String>,
    /// Tracker protocol, flock or liberty (overrides tracker.protocol).
    #[arg(long)]
    protocol: Option<Protocol>,
    /// Database directory (overrides daemon.db).
    #[arg(long, value_name = "DIR")]
    db: Option<PathBuf>,
    /// Directory of control.sock and query.sock (overrides daemon.run_dir).
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    /// Group of the control socket (overrides daemon.control_group; "" for the daemon's own
    /// group, as when running unprivileged from a checkout).
    #[arg(long, value_name = "GROUP")]
    control_group: Option<String>,
    /// Serve the browser console on ADDR (overrides web.listen): IP:PORT, localhost:PORT or
    /// a port (loopback).
    #[arg(long, value_name = "ADDR")]
    web: Option<String>,
    /// Validate the configuration (with the overrides), print it, and exit.
    #[arg(long)]
    check_config: bool,
}

const JOURNAL_SOCKET: &str = "/run/systemd/journal/socket";

/// Logs to journald when its socket exists, else to standard error.
fn init_logging(filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_env("BUYOFU_LOG")
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(filter))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    if Path::new(JOURNAL_SOCKET).exists() {
        if let Ok(journald) = tracing_journald::layer() {
            tracing_subscriber::registry().with(filter).with(journald.with_syslog_identifier("buyofud".into())).init();
            return;
        }
    }
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
}

fn main() -> ExitCode {
    let args = Args::parse();
    let (mut config, origin) = match Config::load_default(args.config.as_deref()) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("buyofud: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    if let Some(p) = args.port {
        config.tracker.port = p;
    }
    if let Some(p) = args.protocol {
        config.tracker.protocol = p;
    }
    if let Some(d) = args.db {
        config.daemon.db = d;
    }
    if let Some(r) = args.run_dir {
        config.daemon.run_dir = r;
    }
    if let Some(g) = args.control_group {
        config.daemon.control_group = g;
    }
    if let Some(w) = args.web {
        config.web.listen = w;
    }
    let origin = origin.map_or_else(|| "the defaults (no configuration file)".to_string(), |p| p.display().to_string());
    if args.check_config {
        return match config.validate() {
            Ok(()) => {
                println!("# {origin}: valid; the settings in force:");
                match toml::to_string_pretty(&config) {
                    Ok(s) => print!("{s}"),
                    Err(e) => println!("# (cannot print them: {e})"),
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("buyofud: {origin}: {e}");
                ExitCode::from(EXIT_CONFIG)
            }
        };
    }
    if let Err(e) = config.validate() {
        eprintln!("buyofud: {origin}: {e}");
        return ExitCode::from(EXIT_CONFIG);
    }
    init_logging(&config.daemon.log);
    tracing::info!("configuration: {origin}");
    match daemon::run(config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("buyofud: {e:#}");
            ExitCode::FAILURE
        }
    }
}
