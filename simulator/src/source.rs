//! Motion sources: what the emulated sensors measure.

use buyofu_tracker::frame::Pose;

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
use buyofu_motion::mocap::{asf, bvh, ReadOptions, SitePlayer};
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

    fn from_clip(clip: buyofu_motion::mocap::Clip, path: &Path) -> anyhow::Result<ClipSource> {
        let player =
            SitePlayer::detect(Arc::new(clip)).with_context(|| format!("{}: no sensor sites", path.display()))?;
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

/// Another source with the performer standing still for `still` seconds first, in the pose
/// of the inner source's start: the stretch `calibrate` takes as the reference pose, so
/// that an operator session can calibrate before the performance begins.
pub struct StillFirst {
    inner: Box<dyn Source>,
    still: f64,
}

impl StillFirst {
    pub fn new(inner: Box<dyn Source>, still: f64) -> anyhow::Result<StillFirst> {
        anyhow::ensure!(still.is_finite() && still >= 0.0, "--still {still}: seconds, a number ≥ 0");
        Ok(StillFirst { inner, still })
    }
}

impl Source for StillFirst {
    fn sensors(&self) -> usize {
        self.inner.sensors()
    }

    fn duration(&self) -> f64 {
        self.still + self.inner.duration()
    }

    fn sample(&mut self, t: f64, out: &mut [Pose]) {
        self.inner.sample((t - self.still).max(0.0), out)
    }
}

use buyofu_motion::mocap::SiteRig;
use buyofu_motion::synthetic::{write_truth, Actor, Performance, JOINT_COUNT};
use glam::Quat;
use std::path::PathBuf;

/// Frame rate of the recordings the synthetic performer writes (`--write-bvh`, `--truth`).
pub const WRITTEN_FPS: f32 = 30.0;

/// The built-in performer: `K` actors of different sizes, start places and headings
/// performing the same kata one after another. Sensors sit where the recorded-file rig
/// puts them ([`SiteRig`]), so that the live stream and the written BVH, imported, agree.
pub struct Synthetic {
    /// Each actor's performance, its site rig and its start time in the pass.
    acts: Vec<(Performance, SiteRig, f64)>,
    local: [Quat; JOINT_COUNT],
    joints: Vec<Pose>,
    sites: [Pose; 15],
    total: f64,
}

impl Synthetic {
    pub fn new(actors: usize, seed: u64, tempo: f64) -> anyhow::Result<Synthetic> {
        anyhow::ensure!((1..=16).contains(&actors), "--actors {actors}: 1 to 16");
        anyhow::ensure!(tempo.is_finite() && tempo > 0.0, "--tempo {tempo}: must be positive");
        let mut acts = Vec::with_capacity(actors);
        let mut t = 0.0;
        for k in 0..actors {
            let p = Performance::kata(&Actor::preset(k as u32), seed, tempo);
            let rig = SiteRig::detect(p.skeleton()).context("the synthetic skeleton's sites")?;
            let d = p.duration();
            acts.push((p, rig, t));
            t += d;
        }
        Ok(Synthetic {
            acts,
            local: [Quat::IDENTITY; JOINT_COUNT],
            joints: vec![Pose::IDENTITY; JOINT_COUNT],
            sites: [Pose::IDENTITY; 15],
            total: t,
        })
    }

    /// The performances, in order, with their start times in the pass.
    pub fn performances(&self) -> impl Iterator<Item = (&Performance, f64)> {
        self.acts.iter().map(|(p, _, t)| (p, *t))
    }

    /// Where actor `k`'s BVH goes for `--write-bvh FILE`: FILE itself for one actor,
    /// `FILE-a<k>.bvh` beside it for several.
    pub fn bvh_path(&self, file: &Path, k: usize) -> PathBuf {
        if self.acts.len() == 1 {
            return file.to_path_buf();
        }
        let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("performance");
        file.with_file_name(format!("{stem}-a{k}.bvh"))
    }

    /// Writes the BVH of every actor and, if asked, the ground truth referring to them.
    pub fn write_outputs(&self, truth: Option<&Path>, bvh: Option<&Path>) -> anyhow::Result<()> {
        let Some(bvh) = bvh else {
            anyhow::ensure!(
                truth.is_none(),
                "--truth needs --write-bvh: the truth's frames are those of the written recordings"
            );
            return Ok(());
        };
        let mut rows_out = Vec::new();
        for (k, (perf, _, _)) in self.acts.iter().enumerate() {
            let path = self.bvh_path(bvh, k);
            buyofu_motion::mocap::bvh::write_file(&perf.clip(WRITTEN_FPS), &path)
                .with_context(|| format!("writing {}", path.display()))?;
            if let Some(t) = truth {
                let rel = relative_to(&path, t.parent().unwrap_or(Path::new(".")));
                write_truth(&perf.truth(WRITTEN_FPS), &rel, &mut rows_out)?;
            }
        }
        if let Some(t) = truth {
            std::fs::write(t, rows_out).with_context(|| format!("writing {}", t.display()))?;
        }
        Ok(())
    }
}

/// `path` relative to `dir` when it lies inside it, else absolute.
fn relative_to(path: &Path, dir: &Path) -> String {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, d) = (abs(path), abs(dir));
    p.strip_prefix(&d).map(|r| r.to_path_buf()).unwrap_or(p).display().to_string()
}

impl Source for Synthetic {
    fn sensors(&self) -> usize {
        15
    }

    fn duration(&self) -> f64 {
        self.total
    }

    fn sample(&mut self, t: f64, out: &mut [Pose]) {
        let i = self.acts.iter().rposition(|(_, _, start)| *start <= t).unwrap_or(0);
        let (perf, rig, start) = &self.acts[i];
        let root = perf.pose_at(t - start, &mut self.local);
        perf.skeleton().forward(root, &self.local, &mut self.joints);
        rig.poses_from_joints(&self.joints, &mut self.sites);
        let n = out.len().min(15);
        out[..n].copy_from_slice(&self.sites[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn still_first_holds_the_first_pose_then_plays_the_source() {
        let inner = || Box::new(Synthetic::new(1, 3, 2.0).unwrap());
        let mut plain = inner();
        let mut s = StillFirst::new(inner(), 1.5).unwrap();
        assert!((s.duration() - (plain.duration() + 1.5)).abs() < 1e-9);
        let (mut a, mut b) = ([Pose::IDENTITY; 15], [Pose::IDENTITY; 15]);
        plain.sample(0.0, &mut a);
        for t in [0.0, 0.7, 1.5] {
            s.sample(t, &mut b);
            assert_eq!(a, b, "at {t} s the performer stands in the first pose");
        }
        plain.sample(2.0, &mut a);
        s.sample(3.5, &mut b);
        assert_eq!(a, b, "after the still stretch the source plays, shifted");
        assert!(StillFirst::new(inner(), -1.0).is_err());
        assert!(StillFirst::new(inner(), f64::NAN).is_err());
    }

    #[test]
    fn synthetic_live_sites_equal_the_written_bvh_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let bvh = dir.path().join("kata.bvh");
        let truth = dir.path().join("truth.tsv");
        let mut s = Synthetic::new(2, 3, 2.0).unwrap();
        s.write_outputs(Some(&truth), Some(&bvh)).unwrap();
        let rows = buyofu_motion::labels::read(&truth).unwrap();
        assert!(rows.iter().any(|r| r.file.ends_with("kata-a1.bvh")));
        assert!(rows.iter().all(|r| r.range.is_some() && r.part.is_some() && r.name.contains(" > ")));
        // Actor 1's frame 40 live and from the file agree.
        let mut file = ClipSource::bvh(&s.bvh_path(&bvh, 1), None).unwrap();
        let (_, start) = s.performances().nth(1).unwrap();
        let t = 40.0 / WRITTEN_FPS as f64;
        let (mut a, mut b) = ([Pose::IDENTITY; 15], [Pose::IDENTITY; 15]);
        s.sample(start + t, &mut a);
        file.sample(t, &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x.pos - y.pos).length() < 1e-3, "{:?} vs {:?}", x.pos, y.pos);
            assert!(x.rot.dot(y.rot).abs() > 0.9999);
        }
    }
}
