//! `buyofu-sim`: a Flock of Birds or Polhemus Liberty on a pseudo-terminal.

use anyhow::{bail, Context};
use buyofu_sim::cli::Options;
use buyofu_tracker::tracker::Protocol;
use clap::Parser;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

static STOP: AtomicBool = AtomicBool::new(false);
static UNPLUG: AtomicBool = AtomicBool::new(false);

extern "C" fn on_stop(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

extern "C" fn on_unplug(_: libc::c_int) {
    UNPLUG.store(true, Ordering::Relaxed);
}

fn main() -> anyhow::Result<()> {
    let opts = Options::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("BUYOFU_LOG").unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    if opts.protocol == Protocol::Liberty && opts.erc_given() {
        bail!("--erc applies to --protocol flock only");
    }
    let sim = buyofu_sim::cli::start(&opts).context("starting the simulator")?;
    // SAFETY: the handlers only store to atomics.
    unsafe {
        libc::signal(libc::SIGINT, on_stop as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_stop as *const () as libc::sighandler_t);
        libc::signal(libc::SIGUSR1, on_unplug as *const () as libc::sighandler_t);
    }
    eprintln!(
        "buyofu-sim: {} with {} sensors on {}{} (SIGUSR1 unplugs for 1 s)",
        opts.protocol,
        opts.sensors,
        sim.slave_path().display(),
        opts.link.as_ref().map(|l| format!(", linked from {}", l.display())).unwrap_or_default()
    );
    while !STOP.load(Ordering::Relaxed) && !sim.is_done() {
        if UNPLUG.swap(false, Ordering::Relaxed) {
            eprintln!("buyofu-sim: unplugged");
            sim.unplug(Duration::from_secs(1));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let report = sim.stop()?;
    eprintln!(
        "buyofu-sim: {} measurements, {} bytes sent, {} received",
        report.measurements, report.bytes_out, report.bytes_in
    );
    Ok(())
}
