//! The simulator's command line, shared by the binary and by tests that start a
//! simulator in-process with the same options a user would type.

use crate::device::Device;
use crate::flock::{FlockDevice, FlockDeviceConfig};
use crate::liberty::{LibertyDevice, LibertyDeviceConfig};
use crate::sim::{self, Feed, Noise, Pace, SimConfig, SimHandle};
use crate::source;
use anyhow::{bail, Context};
use buyofu_tracker::rawlog::RawLog;
use buyofu_tracker::tracker::Protocol;
use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Parser, Debug, Clone)]
#[command(
    name = "buyofu-sim",
    version,
    about = "A Flock of Birds or Polhemus Liberty, byte for byte, on a pseudo-terminal"
)]
pub struct Options {
    /// Device to emulate: flock or liberty.
    #[arg(long, default_value = "flock")]
    pub protocol: Protocol,
    /// Receivers (Flock) or stations (Liberty).
    #[arg(long, default_value_t = 15)]
    pub sensors: usize,
    /// Flock: FBB address of the extended-range controller (transmitter only), or `none`.
    #[arg(long)]
    pub erc: Option<String>,
    /// The device's own measurement rate in Hz (default 100 Flock, 240 Liberty).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Run device time this many times faster than the wall clock.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// As fast as the reader takes (lock step: each measurement is the next period), and
    /// not held to the line rate.
    #[arg(long)]
    pub max: bool,
    /// Line rate: the device's bytes leave at baud / 10 per second (8N1), scaled by
    /// --speed; --max lifts it.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Line errors: each byte sent is corrupted, dropped or preceded by an extra byte with
    /// this probability (seeded by --seed).
    #[arg(long, default_value_t = 0.0)]
    pub line_errors: f64,
    /// Unplug the adapter every S seconds (for --unplug-for each time).
    #[arg(long, value_name = "S")]
    pub unplug_every: Option<f64>,
    /// How long each --unplug-every unplug lasts, seconds.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub unplug_for: f64,
    /// Stop after this many measurements; otherwise loop.
    #[arg(long)]
    pub frames: Option<u64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Symlink to point at the pseudo-terminal (repointed when it is re-created).
    #[arg(long)]
    pub link: Option<PathBuf>,
    /// `synthetic`, FILE.bvh, FILE.amc (with --skeleton FILE.asf) or FILE.log.
    #[arg(long, default_value = "synthetic")]
    pub source: String,
    /// ASF skeleton for an AMC source.
    #[arg(long)]
    pub skeleton: Option<PathBuf>,
    /// Frame rate for source files whose frame time is unusable.
    #[arg(long)]
    pub fps: Option<f32>,
    /// Synthetic: number of actors, performing one after another.
    #[arg(long, default_value_t = 1)]
    pub actors: usize,
    /// Sensor noise as a multiple of 1 mm and 0.1° (0: none).
    #[arg(long, default_value_t = 1.0)]
    pub noise: f32,
    /// Synthetic: perform the same sequence this many times faster.
    #[arg(long, default_value_t = 1.0)]
    pub tempo: f64,
    /// Stand still this many seconds, in the source's first pose, before each pass (time to
    /// `calibrate`; the truth's frames then start this many seconds into the pass).
    #[arg(long, default_value_t = 0.0)]
    pub still: f64,
    /// Synthetic: write the ground truth as a label file.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Synthetic: write the performance as BVH (one file per actor when --actors > 1).
    #[arg(long)]
    pub write_bvh: Option<PathBuf>,
}

impl Options {
    pub fn erc_given(&self) -> bool {
        self.erc.is_some()
    }

    /// The ERC address: default 1, `none` for no ERC.
    pub fn erc_address(&self) -> anyhow::Result<Option<u8>> {
        match self.erc.as_deref() {
            None => Ok(Some(1)),
            Some("none") => Ok(None),
            Some(s) => {
                let a: u8 = s.parse().with_context(|| format!("--erc {s}: an FBB address 1–30 or `none`"))?;
                if !(1..=30).contains(&a) {
                    bail!("--erc {a}: FBB addresses are 1–30");
                }
                Ok(Some(a))
            }
        }
    }

    pub fn rate_hz(&self) -> f64 {
        self.rate.unwrap_or(match self.protocol {
            Protocol::Flock => 100.0,
            Protocol::Liberty => 240.0,
        })
    }

    fn device(&self) -> anyhow::Result<Box<dyn Device>> {
        let rate = self.rate_hz() as f32;
        Ok(match self.protocol {
            Protocol::Flock => {
                let erc = self.erc_address()?;
                let units = self.sensors + usize::from(erc.is_some());
                if self.sensors == 0 || units > 30 {
                    bail!("--sensors {}: a flock has 1–30 units, ERC included", self.sensors);
                }
                Box::new(FlockDevice::new(FlockDeviceConfig { sensors: self.sensors, erc, rate_hz: rate }))
            }
            Protocol::Liberty => {
                if !(1..=16).contains(&self.sensors) {
                    bail!("--sensors {}: a Liberty has 1–16 stations", self.sensors);
                }
                let reset = Duration::from_secs(10).div_f64(if self.max { 1000.0 } else { self.speed.max(1e-3) });
                Box::new(LibertyDevice::new(LibertyDeviceConfig {
                    sensors: self.sensors,
                    rate_hz: rate,
                    reset,
                    ..Default::default()
                }))
            }
        })
    }

    fn feed(&self) -> anyhow::Result<Feed> {
        Ok(match self.source_feed()? {
            Feed::Motion(m) if self.still != 0.0 => Feed::Motion(Box::new(source::StillFirst::new(m, self.still)?)),
            Feed::Replay(_) if self.still != 0.0 => bail!("--still: a replayed byte log has no poses to hold"),
            f => f,
        })
    }

    fn source_feed(&self) -> anyhow::Result<Feed> {
        let src = &self.source;
        if src == "synthetic" {
            let s = source::Synthetic::new(self.actors, self.seed, self.tempo)?;
            s.write_outputs(self.truth.as_deref(), self.write_bvh.as_deref())?;
            return Ok(Feed::Motion(Box::new(s)));
        }
        if self.truth.is_some() || self.write_bvh.is_some() {
            bail!("--truth and --write-bvh need --source synthetic");
        }
        let path = PathBuf::from(src);
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "log" => Ok(Feed::Replay(RawLog::read(&path)?)),
            "bvh" => Ok(Feed::Motion(Box::new(source::ClipSource::bvh(&path, self.fps)?))),
            "amc" => {
                let asf = self.skeleton.as_ref().context("--source FILE.amc needs --skeleton FILE.asf")?;
                Ok(Feed::Motion(Box::new(source::ClipSource::amc(asf, &path, self.fps)?)))
            }
            _ => bail!("--source {src}: expected `synthetic`, a .bvh, .amc or .log file"),
        }
    }

    /// The run-loop settings.
    pub fn sim_config(&self) -> SimConfig {
        SimConfig {
            rate_hz: self.rate_hz(),
            pace: if self.max { Pace::Max } else { Pace::Speed(self.speed) },
            frames: self.frames,
            seed: self.seed,
            noise: Noise::scaled(self.noise),
            link: self.link.clone(),
            baud: self.baud,
            line_errors: self.line_errors,
            unplug_every: self
                .unplug_every
                .map(|e| (Duration::from_secs_f64(e), Duration::from_secs_f64(self.unplug_for))),
        }
    }
}

/// Starts a simulator as the options say.
pub fn start(opts: &Options) -> anyhow::Result<SimHandle> {
    if opts.speed <= 0.0 || !opts.speed.is_finite() {
        bail!("--speed {}: must be positive", opts.speed);
    }
    if opts.rate_hz() <= 0.0 || !opts.rate_hz().is_finite() {
        bail!("--rate: must be positive");
    }
    if opts.baud == 0 {
        bail!("--baud 0: must be positive");
    }
    if !(0.0..=1.0).contains(&opts.line_errors) {
        bail!("--line-errors {}: a probability, 0 to 1", opts.line_errors);
    }
    if let Some(e) = opts.unplug_every {
        if !(e.is_finite() && e > 0.0 && opts.unplug_for.is_finite() && opts.unplug_for >= 0.0 && opts.unplug_for < e) {
            bail!("--unplug-every {e} --unplug-for {}: need 0 ≤ unplug-for < unplug-every", opts.unplug_for);
        }
    }
    let device = opts.device()?;
    let feed = opts.feed()?;
    Ok(sim::spawn(opts.sim_config(), device, feed)?)
}
