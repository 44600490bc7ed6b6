//! Site poses at any time: a clip played at another rate.
//!
//! A recording's rate (100 fps suit, 120 fps CMU) is rarely the rate wanted: the daemon
//! samples at 30 fps, a simulated device streams at 100 or 240 Hz. [`SitePlayer`] gives the
//! 15 site poses at any time `t` by interpolating the site poses of the two frames around
//! it: positions linearly, rotations by slerp along the shorter arc. The two frames' poses
//! are cached, so playing at a higher rate than the clip's costs one FK per clip frame, and
//! nothing is allocated per sample.

use crate::frame::Pose;
use crate::mocap::rig::{RigError, SiteRig};
use crate::mocap::skeleton::Clip;
use std::sync::Arc;

/// Site poses of one clip frame.
#[derive(Clone, Debug)]
struct Cached {
    frame: Option<usize>,
    poses: [Pose; 15],
}

impl Cached {
    const EMPTY: Cached = Cached { frame: None, poses: [Pose::IDENTITY; 15] };
}

/// Plays a clip's site poses at arbitrary times.
#[derive(Clone, Debug)]
pub struct SitePlayer {
    clip: Arc<Clip>,
    rig: SiteRig,
    scratch: Vec<Pose>,
    a: Cached,
    b: Cached,
}

impl SitePlayer {
    /// A player of `clip` with `rig`; fails when the rig was built for another skeleton.
    pub fn new(clip: Arc<Clip>, rig: SiteRig) -> Result<SitePlayer, RigError> {
        if rig.joint_count() != clip.skeleton.len() {
            return Err(RigError::Mismatch { rig: rig.joint_count(), clip: clip.skeleton.len() });
        }
        let scratch = rig.scratch();
        Ok(SitePlayer { clip, rig, scratch, a: Cached::EMPTY, b: Cached::EMPTY })
    }

    /// A player with the rig [`SiteRig::detect`] finds for the clip's skeleton.
    pub fn detect(clip: Arc<Clip>) -> Result<SitePlayer, RigError> {
        let rig = SiteRig::detect(&clip.skeleton)?;
        SitePlayer::new(clip, rig)
    }

    pub fn clip(&self) -> &Clip {
        &self.clip
    }

    pub fn rig(&self) -> &SiteRig {
        &self.rig
    }

    /// The clip's duration in seconds (frames / fps, as [`Clip::duration`]).
    pub fn duration(&self) -> f64 {
        self.clip.duration()
    }

    /// The time of the last frame, (frames − 1) / fps: times past it hold the last frame.
    pub fn last_time(&self) -> f64 {
        self.clip.frames().saturating_sub(1) as f64 / self.clip.fps as f64
    }

    /// How many samples at `rate` Hz fit in [0, last_time]: times k / rate for k below this.
    pub fn samples_at(&self, rate: f64) -> usize {
        if self.clip.frames() == 0 || !(rate > 0.0 && rate.is_finite()) {
            return 0;
        }
        // A hair of tolerance so that a sample landing on the last frame counts.
        (self.last_time() * rate + 1e-9).floor() as usize + 1
    }

    /// The site poses at time `t` seconds, in [`Site::ALL`](crate::site::Site::ALL) order.
    /// Times before 0 hold the first frame, after [`SitePlayer::last_time`] the last; a NaN
    /// time gives the first frame; a clip without frames gives identity poses.
    pub fn sample(&mut self, t: f64, out: &mut [Pose; 15]) {
        let frames = self.clip.frames();
        if frames == 0 {
            *out = [Pose::IDENTITY; 15];
            return;
        }
        let f = t * self.clip.fps as f64;
        let f = if f.is_nan() { 0.0 } else { f.clamp(0.0, (frames - 1) as f64) };
        let k = (f.floor() as usize).min(frames - 1);
        let w = (f - k as f64) as f32;
        self.load(k, frames);
        if w <= 0.0 || k + 1 >= frames {
            *out = self.a.poses;
            return;
        }
        for (o, (p, q)) in out.iter_mut().zip(self.a.poses.iter().zip(self.b.poses.iter())) {
            *o = Pose { pos: p.pos.lerp(q.pos, w), rot: p.rot.slerp(q.rot, w).normalize() };
        }
    }

    /// The site poses of clip frame `k` (clamped to the last frame).
    pub fn frame(&mut self, k: usize, out: &mut [Pose; 15]) {
        let frames = self.clip.frames();
        if frames == 0 {
            *out = [Pose::IDENTITY; 15];
            return;
        }
        let k = k.min(frames - 1);
        self.load(k, frames);
        *out = self.a.poses;
    }

    /// Makes `a` hold frame `k` and `b` frame `k + 1` (when it exists), reusing what is cached.
    fn load(&mut self, k: usize, frames: usize) {
        if self.a.frame != Some(k) {
            if self.b.frame == Some(k) {
                std::mem::swap(&mut self.a, &mut self.b);
            } else {
                self.compute_a(k);
            }
        }
        let next = k + 1;
        if next < frames && self.b.frame != Some(next) {
            self.rig.poses(&self.clip, next, &mut self.scratch, &mut self.b.poses);
            self.b.frame = Some(next);
        }
    }

    fn compute_a(&mut self, k: usize) {
        self.rig.poses(&self.clip, k, &mut self.scratch, &mut self.a.poses);
        self.a.frame = Some(k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::rig::tests::mixamo;
    use crate::site::Site;
    use glam::{Quat, Vec3};

    /// Three frames at 10 fps: the root walks 0.1 m per frame along +X and turns about the
    /// vertical by `yaw[k]`.
    fn clip(yaw: [f32; 3]) -> Arc<Clip> {
        let skeleton = mixamo();
        let n = skeleton.len();
        let mut local = vec![Quat::IDENTITY; 3 * n];
        for (k, y) in yaw.iter().enumerate() {
            local[k * n] = Quat::from_rotation_z(y.to_radians());
        }
        Arc::new(Clip {
            skeleton,
            fps: 10.0,
            root: (0..3).map(|k| Vec3::new(0.1 * k as f32, 0.0, 0.0)).collect(),
            local,
            moves: None,
        })
    }

    fn waist(out: &[Pose; 15]) -> Pose {
        out[Site::Waist.default_index()]
    }

    #[test]
    fn frame_times_give_the_frames() {
        let c = clip([0.0, 30.0, 60.0]);
        let mut p = SitePlayer::detect(c.clone()).expect("player");
        let rig = p.rig().clone();
        let mut scratch = rig.scratch();
        let (mut a, mut b) = ([Pose::IDENTITY; 15], [Pose::IDENTITY; 15]);
        for k in 0..3 {
            p.sample(k as f64 / 10.0, &mut a);
            rig.poses(&c, k, &mut scratch, &mut b);
            for (x, y) in a.iter().zip(&b) {
                assert!((x.pos - y.pos).length() < 1e-6);
                assert!(x.rot.abs_diff_eq(y.rot, 1e-6));
            }
        }
    }

    #[test]
    fn between_frames_positions_lerp_and_rotations_slerp() {
        let mut p = SitePlayer::detect(clip([0.0, 30.0, 60.0])).expect("player");
        let mut out = [Pose::IDENTITY; 15];
        p.sample(0.125, &mut out);
        let w = waist(&out);
        assert!((w.pos - Vec3::new(0.125, 0.0, -1.0)).length() < 1e-6, "{}", w.pos);
        assert!(w.rot.abs_diff_eq(Quat::from_rotation_z(37.5f32.to_radians()), 1e-5));
    }

    #[test]
    fn rotations_take_the_shorter_arc() {
        // 170° then 190° (= −170°): halfway is 180°, not 0°.
        let mut p = SitePlayer::detect(clip([170.0, -170.0, -170.0])).expect("player");
        let mut out = [Pose::IDENTITY; 15];
        p.sample(0.05, &mut out);
        let half = Quat::from_rotation_z(std::f32::consts::PI);
        assert!(waist(&out).rot.dot(half).abs() > 1.0 - 1e-6, "{}", waist(&out).rot);
    }

    #[test]
    fn times_outside_hold_the_ends() {
        let mut p = SitePlayer::detect(clip([0.0, 30.0, 60.0])).expect("player");
        let mut out = [Pose::IDENTITY; 15];
        p.sample(-1.0, &mut out);
        assert!(waist(&out).pos.x.abs() < 1e-6);
        p.sample(f64::NAN, &mut out);
        assert!(waist(&out).pos.x.abs() < 1e-6);
        p.sample(5.0, &mut out);
        assert!((waist(&out).pos.x - 0.2).abs() < 1e-6);
        assert!((p.last_time() - 0.2).abs() < 1e-9);
        assert!((p.duration() - 0.3).abs() < 1e-9);
        // 30 Hz over [0, 0.2]: 0, 1/30, …, 6/30.
        assert_eq!(p.samples_at(30.0), 7);
        assert_eq!(p.samples_at(0.0), 0);
    }

    #[test]
    fn cache_does_not_change_results() {
        let c = clip([0.0, 50.0, -20.0]);
        let mut fresh_out = [Pose::IDENTITY; 15];
        let mut out = [Pose::IDENTITY; 15];
        let mut player = SitePlayer::detect(c.clone()).expect("player");
        for t in [0.01, 0.19, 0.11, 0.02, 0.15, 0.15, 0.0, 0.2, 0.07] {
            player.sample(t, &mut out);
            SitePlayer::detect(c.clone()).expect("player").sample(t, &mut fresh_out);
            assert_eq!(out, fresh_out, "t = {t}");
        }
    }

    #[test]
    fn a_rig_of_another_skeleton_is_refused() {
        let c = clip([0.0; 3]);
        let rig = SiteRig::detect(&c.skeleton).expect("rig");
        let mut other = (*c).clone();
        let mut joints = other.skeleton.joints().to_vec();
        joints.pop();
        other.skeleton = crate::mocap::Skeleton::new(joints).expect("skeleton");
        assert!(matches!(SitePlayer::new(Arc::new(other), rig), Err(RigError::Mismatch { .. })));
    }
}
