//! A recorded file as the pipeline sees it: raw frames at the pipeline's rate, as if a
//! tracker had delivered them, and the actor's calibration from the file's skeleton.
//!
//! BVH and ASF/AMC go through the same forward kinematics and site rig as the simulator,
//! so that importing a file and capturing its performance live give the same frames.

use crate::frame::{Frame, Pose, Sample};
use crate::mocap::{asf, bvh, Clip, MocapError, ReadOptions, RigError, SitePlayer, SiteRig, SitesError, UserSites};
use crate::standardize::{Calibration, StandardizeError};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A file read whole, checked, and resampled.
#[derive(Clone, Debug)]
pub struct Recording {
    pub path: PathBuf,
    /// The file's own frame rate.
    pub source_fps: f32,
    /// The pipeline's frame rate.
    pub fps: f32,
    /// Raw frames at `fps`: 15 sensors in the default site order, tracker frame.
    pub frames: Vec<Frame>,
    pub calibration: Calibration,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(transparent)]
    Mocap(#[from] MocapError),
    #[error("{path}: {source}")]
    Rig { path: String, source: RigError },
    #[error("{path}: {source}")]
    Calibration { path: String, source: StandardizeError },
    #[error("{path}: an AMC file needs its ASF skeleton (skeleton=FILE.asf)")]
    NoSkeleton { path: String },
    #[error("{path}: unknown recording type (expected .bvh or .amc)")]
    UnknownType { path: String },
    #[error("{path}: the recording has no frames")]
    Empty { path: String },
    #[error(transparent)]
    Sites(#[from] SitesError),
}

/// Reads a BVH or an AMC (with its ASF) file whole and resamples it to `fps`.
/// `file_fps` overrides an unusable frame time.
pub fn load(
    path: &Path,
    skeleton: Option<&Path>,
    file_fps: Option<f32>,
    fps: f32,
) -> Result<Recording, RecordingError> {
    load_with_sites(path, skeleton, file_fps, fps, None)
}

/// [`load`] with the user's `--sites` over the detected rig.
pub fn load_with_sites(
    path: &Path,
    skeleton: Option<&Path>,
    file_fps: Option<f32>,
    fps: f32,
    sites: Option<&UserSites>,
) -> Result<Recording, RecordingError> {
    let clip = read_clip(path, skeleton, file_fps)?;
    from_clip_with_sites(clip, path, fps, sites)
}

/// The clip of a BVH or an AMC (with its ASF) file, as recorded.
pub fn read_clip(path: &Path, skeleton: Option<&Path>, file_fps: Option<f32>) -> Result<Clip, RecordingError> {
    let opts = ReadOptions { fps: file_fps, ..ReadOptions::default() };
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let clip = match ext.as_str() {
        "bvh" => bvh::read_with(path, opts)?,
        "amc" => {
            let asf_path = skeleton.ok_or_else(|| RecordingError::NoSkeleton { path: path.display().to_string() })?;
            asf::read_with(asf_path, path, opts)?
        }
        _ => return Err(RecordingError::UnknownType { path: path.display().to_string() }),
    };
    Ok(clip)
}

/// Resamples a clip's sites to `fps` and calibrates from its skeleton.
pub fn from_clip(clip: Clip, path: &Path, fps: f32) -> Result<Recording, RecordingError> {
    from_clip_with_sites(clip, path, fps, None)
}

/// [`from_clip`] with the user's `--sites` over the detected rig ([`SiteRig::detect_with`]).
pub fn from_clip_with_sites(
    clip: Clip,
    path: &Path,
    fps: f32,
    sites: Option<&UserSites>,
) -> Result<Recording, RecordingError> {
    let name = || path.display().to_string();
    if clip.frames() == 0 {
        return Err(RecordingError::Empty { path: name() });
    }
    let rig =
        SiteRig::detect_with(&clip.skeleton, sites).map_err(|source| RecordingError::Rig { path: name(), source })?;
    let mut joints = vec![Pose::IDENTITY; clip.skeleton.len()];
    clip.skeleton.rest_pose(&mut joints);
    let mut rest = [Pose::IDENTITY; 15];
    rig.poses_from_joints(&joints, &mut rest);
    let source_fps = clip.fps;
    let mut player =
        SitePlayer::new(Arc::new(clip), rig).map_err(|source| RecordingError::Rig { path: name(), source })?;
    let n = player.samples_at(fps as f64);
    let mut frames = Vec::with_capacity(n);
    let mut sites = [Pose::IDENTITY; 15];
    for k in 0..n {
        player.sample(k as f64 / fps as f64, &mut sites);
        let mut f = Frame::new(15);
        for (s, p) in f.samples_mut().iter_mut().zip(&sites) {
            *s = Sample::valid(*p);
        }
        frames.push(f);
    }
    let first = {
        let mut f = [Pose::IDENTITY; 15];
        player.frame(0, &mut f);
        f
    };
    let calibration = Calibration::from_rest_and_first(&rest, &first)
        .map_err(|source| RecordingError::Calibration { path: name(), source })?;
    Ok(Recording { path: path.to_path_buf(), source_fps, fps, frames, calibration })
}

impl Recording {
    /// The pipeline frame of the file's own frame `k` (nearest in time).
    pub fn frame_of(&self, k: usize) -> u64 {
        (k as f64 / self.source_fps as f64 * self.fps as f64).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::site::{Site, SiteMap};
    use crate::standardize::{StandardModel, Standardizer, StdFrame, UpperFrame};
    use crate::synthetic::{Actor, Performance};

    #[test]
    fn a_synthetic_clip_standardizes_upright_on_the_floor() {
        let perf = Performance::kata(&Actor::preset(2), 1, 1.0);
        let rec = from_clip(perf.clip(100.0), Path::new("kata.bvh"), 30.0).unwrap();
        assert_eq!(rec.frames.len(), perf.frames(30.0));
        assert_eq!(rec.frame_of(100), 30);
        let mut s =
            Standardizer::new(&StandardModel::default(), rec.calibration, &SiteMap::default(), UpperFrame::Heading);
        let mut out = StdFrame::default();
        s.standardize(&rec.frames[0], &mut out);
        let model = StandardModel::default();
        assert!(out.get(Site::Head).pos.z > 0.5, "{:?}", out.get(Site::Head));
        assert!(out.get(Site::RightFoot).pos.z.abs() < 0.05, "{:?}", out.get(Site::RightFoot));
        assert!(out.get(Site::RightHand).pos.y < 0.0, "right is −Y: {:?}", out.get(Site::RightHand));
        // The feet stand roughly under the waist, at the standard model's scale.
        assert!(out.get(Site::RightFoot).pos.truncate().length() < 0.4 * model.waist_height);
    }
}
