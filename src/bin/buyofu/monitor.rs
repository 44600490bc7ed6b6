//! `buyofu monitor`: the operator's check of the rig.

use anyhow::Context;
use buyofu::frame::Frame;
use buyofu::link::{self, DeviceNotice, LinkConfig, LinkEvent};
use buyofu::site::SiteMap;
use buyofu::tracker::{Mode, Protocol, TrackerError, Waits};
use buyofu::units::{euler_deg_from_quat, CM};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Exit code when the link budget refuses the configuration.
const EXIT_BUDGET: u8 = 3;

#[derive(clap::Args)]
pub struct Args {
    /// Serial port (or the simulator's --link path).
    #[arg(long)]
    port: String,
    /// Device protocol: flock or liberty.
    #[arg(long)]
    protocol: Protocol,
    /// Receivers (Flock) or stations (Liberty).
    #[arg(long, default_value_t = 15)]
    sensors: usize,
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// Frames per second when polling.
    #[arg(long, default_value_t = 30.0)]
    rate: f64,
    /// poll (the host is the clock) or stream (the device's rate).
    #[arg(long, default_value = "poll")]
    mode: Mode,
    /// Short start-up waits (for a simulator).
    #[arg(long)]
    fast: bool,
    /// Stop after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// One JSON object per frame, then a summary object.
    #[arg(long)]
    json: bool,
    /// Record every byte received into a raw byte log.
    #[arg(long)]
    log: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut cfg = LinkConfig::new(a.port.clone(), a.protocol, a.sensors);
    cfg.baud = a.baud;
    cfg.fps = a.rate;
    cfg.mode = a.mode;
    cfg.log = a.log.clone();
    if a.fast {
        cfg.waits = Waits::short();
    }
    if let Err(e) = cfg.check_budget() {
        eprintln!("buyofu monitor: {e}");
        return Ok(ExitCode::from(EXIT_BUDGET));
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().context("tokio runtime")?;
    rt.block_on(monitor(cfg, a))
}

async fn monitor(cfg: LinkConfig, a: Args) -> anyhow::Result<ExitCode> {
    let sites = SiteMap::default_for(cfg.sensors);
    let (tx, rx) = crossbeam_channel::bounded(1024);
    let handle = link::spawn(cfg, tx)?;
    let stats = handle.stats.clone();
    let (ftx, mut frx) = tokio::sync::mpsc::channel(1024);
    // Crossbeam is blocking: bridge it to the async side on a thread of its own.
    std::thread::spawn(move || {
        while let Ok(ev) = rx.recv() {
            if ftx.blocking_send(ev).is_err() {
                break;
            }
        }
    });
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut printer = Printer { sites, json: a.json, seq: 0, t0: None };
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    let mut finished = None;
    loop {
        tokio::select! {
            ev = frx.recv() => match ev {
                Some(LinkEvent::Frame(f)) => {
                    printer.frame(&mut out, &f)?;
                    if a.frames.is_some_and(|n| printer.seq >= n) {
                        break;
                    }
                }
                Some(LinkEvent::Device(n)) => printer.notice(&n),
                None => break,
            },
            _ = &mut ctrl_c => break,
            _ = tokio::time::sleep(Duration::from_millis(200)), if handle.is_finished() => {
                finished = Some(());
                break;
            }
        }
    }
    out.flush()?;
    drop(out);
    let snap = stats.snapshot();
    let result = if finished.is_some() { handle.join().await } else { handle.stop().await };
    let summary = serde_json::json!({"summary": {
        "frames": printer.seq,
        "discarded_bytes": snap.discarded_bytes,
        "rejected_records": snap.rejected_records,
        "implausible_samples": snap.implausible_samples,
        "reconnects": snap.reconnects,
    }});
    if a.json {
        println!("{summary}");
    } else {
        eprintln!(
            "{} frames, {} bytes discarded, {} records rejected, {} samples implausible, {} reconnects",
            printer.seq, snap.discarded_bytes, snap.rejected_records, snap.implausible_samples, snap.reconnects
        );
    }
    match result {
        Err(TrackerError::Budget(e)) => {
            eprintln!("buyofu monitor: {e}");
            Ok(ExitCode::from(EXIT_BUDGET))
        }
        Err(e) => Err(e.into()),
        Ok(()) => Ok(ExitCode::SUCCESS),
    }
}

struct Printer {
    sites: SiteMap,
    json: bool,
    seq: u64,
    t0: Option<u64>,
}

impl Printer {
    fn frame(&mut self, out: &mut impl Write, f: &Frame) -> std::io::Result<()> {
        let t0 = *self.t0.get_or_insert(f.received_ns);
        let t = (f.received_ns.saturating_sub(t0)) as f64 / 1e9;
        if self.json {
            let sensors: Vec<_> = f
                .samples()
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    let p = s.pose.pos / CM;
                    let e = euler_deg_from_quat(s.pose.rot);
                    serde_json::json!({
                        "site": self.sites.site(i).map(|s| s.name()).unwrap_or("unmapped"),
                        "valid": s.valid,
                        "pos": [round2(p.x), round2(p.y), round2(p.z)],
                        "euler": [round2(e[0]), round2(e[1]), round2(e[2])],
                    })
                })
                .collect();
            writeln!(out, "{}", serde_json::json!({"seq": self.seq, "t": round3(t), "sensors": sensors}))?;
        } else {
            write!(out, "#{:06} t={t:8.3}s {:2}/{} valid", self.seq, f.valid_count(), f.len())?;
            for (i, s) in f.samples().iter().enumerate() {
                let name = self.sites.site(i).map(|s| s.name()).unwrap_or("?");
                if s.valid {
                    let p = s.pose.pos / CM;
                    write!(out, " | {name} {:6.1} {:6.1} {:6.1} cm", p.x, p.y, p.z)?;
                } else {
                    write!(out, " | {name} --")?;
                }
            }
            writeln!(out)?;
        }
        self.seq += 1;
        Ok(())
    }

    fn notice(&self, n: &DeviceNotice) {
        match n {
            DeviceNotice::Connected { port, detail } => eprintln!("connected: {port}: {detail}"),
            DeviceNotice::Lost { port, reason } => eprintln!("lost: {port}: {reason}"),
            DeviceNotice::Reconnected { port } => eprintln!("reconnected: {port}"),
        }
    }
}

fn round2(v: f32) -> f64 {
    (v as f64 * 100.0).round() / 100.0
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
