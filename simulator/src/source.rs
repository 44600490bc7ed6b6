//! Motion sources: what the emulated sensors measure.

use buyofu::frame::Pose;

/// Sensor poses as a function of device time. Poses are in the world frame of the capture
/// volume (tracker axes, metres, origin on the floor at the volume's centre), one per
/// site in the default sensor order.
pub trait Source: Send {
    /// Sites the source produces (15 for a body).
    fn sensors(&self) -> usize;

    /// Length of one pass in seconds; the simulator loops it.
    fn duration(&self) -> f64;

    /// The poses at `t` seconds into the pass (`out.len()` ≥ `sensors()`). No allocation.
    fn sample(&mut self, t: f64, out: &mut [Pose]);
}

use anyhow::Context;
use buyofu::mocap::{asf, bvh, ReadOptions, SitePlayer};
use std::path::Path;
use std::sync::Arc;

/// A recorded file played through forward kinematics to the 15 sites, resampled to any
/// device time.
pub struct ClipSource {
    player: SitePlayer,
    buf: [Pose; 15],
}

impl ClipSource {
    /// A BVH file; `fps` overrides an unusable frame time.
    pub fn bvh(path: &Path, fps: Option<f32>) -> anyhow::Result<ClipSource> {
        let opts = ReadOptions { fps, ..ReadOptions::default() };
        let clip = bvh::read_with(path, opts)?;
        ClipSource::from_clip(clip, path)
    }

    /// An AMC file with its ASF skeleton.
    pub fn amc(asf_path: &Path, amc_path: &Path, fps: Option<f32>) -> anyhow::Result<ClipSource> {
        let opts = ReadOptions { fps, ..ReadOptions::default() };
        let clip = asf::read_with(asf_path, amc_path, opts)?;
        ClipSource::from_clip(clip, amc_path)
    }

    fn from_clip(clip: buyofu::mocap::Clip, path: &Path) -> anyhow::Result<ClipSource> {
        let player = SitePlayer::detect(Arc::new(clip)).with_context(|| format!("{}: no sensor sites", path.display()))?;
        Ok(ClipSource { player, buf: [Pose::IDENTITY; 15] })
    }
}

impl Source for ClipSource {
    fn sensors(&self) -> usize {
        15
    }

    fn duration(&self) -> f64 {
        self.player.duration()
    }

    fn sample(&mut self, t: f64, out: &mut [Pose]) {
        self.player.sample(t, &mut self.buf);
        let n = out.len().min(15);
        out[..n].copy_from_slice(&self.buf[..n]);
    }
}
