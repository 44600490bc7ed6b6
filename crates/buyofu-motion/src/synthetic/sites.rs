//! Where the 15 sensors sit on the body, and sampling them without allocation.
//!
//! A sensor sits on the axis of its segment, in the middle between the segment's joint and
//! the next joint down the chain, and reads that segment's global orientation: upper arm,
//! forearm, hand, thigh, shin as the segment from the joint to its child; the head sensor
//! half a head above the `Head` joint (between it and the crown); the foot sensor at
//! mid-foot (between ankle and toe); the waist sensor at `Hips` and the chest sensor at
//! `Chest`. The recorded-file rig makes the same choice, so that synthetic and recorded
//! takes put sensors in the same places.

use super::actor::{joint, JOINT_NAMES};
use super::performance::{Performance, JOINT_COUNT};
use crate::frame::Pose;
use crate::mocap::skeleton::Skeleton;
use crate::site::Site;
use glam::{Quat, Vec3};

/// One sensor's place: at fraction `along` of the way from joint `joint` to joint `tip`,
/// oriented as `joint`'s segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mount {
    pub joint: usize,
    pub tip: usize,
    pub along: f32,
}

/// The mounts of the 15 default sites, in [`Site::ALL`] order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SiteMounts {
    mounts: [Mount; 15],
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("skeleton has no joint '{0}' for a sensor site")]
pub struct MissingJoint(pub String);

/// The joint names of each site's segment (joint, tip) and the fraction along it.
fn mount_names(site: Site) -> (&'static str, &'static str, f32) {
    let n = |j: usize| JOINT_NAMES[j];
    use joint::*;
    let (j, tip, along) = match site {
        Site::Head => (HEAD, HEAD_END, 0.5),
        Site::Chest => (CHEST, CHEST, 0.0),
        Site::Waist => (HIPS, HIPS, 0.0),
        Site::RightUpperArm => (RIGHT_UPPER_ARM, RIGHT_FOREARM, 0.5),
        Site::RightForearm => (RIGHT_FOREARM, RIGHT_HAND, 0.5),
        Site::RightHand => (RIGHT_HAND, RIGHT_HAND_END, 0.5),
        Site::LeftUpperArm => (LEFT_UPPER_ARM, LEFT_FOREARM, 0.5),
        Site::LeftForearm => (LEFT_FOREARM, LEFT_HAND, 0.5),
        Site::LeftHand => (LEFT_HAND, LEFT_HAND_END, 0.5),
        Site::RightThigh => (RIGHT_THIGH, RIGHT_SHIN, 0.5),
        Site::RightShin => (RIGHT_SHIN, RIGHT_FOOT, 0.5),
        Site::RightFoot => (RIGHT_FOOT, RIGHT_TOE, 0.5),
        Site::LeftThigh => (LEFT_THIGH, LEFT_SHIN, 0.5),
        Site::LeftShin => (LEFT_SHIN, LEFT_FOOT, 0.5),
        Site::LeftFoot => (LEFT_FOOT, LEFT_TOE, 0.5),
    };
    (n(j), n(tip), along)
}

impl SiteMounts {
    /// The mounts on the synthetic skeleton.
    pub fn synthetic() -> SiteMounts {
        let mounts = Site::ALL.map(|site| {
            let (j, tip, along) = mount_names(site);
            let index = |name| JOINT_NAMES.iter().position(|n| *n == name).unwrap_or(joint::HIPS);
            Mount { joint: index(j), tip: index(tip), along }
        });
        SiteMounts { mounts }
    }

    /// The mounts on any skeleton whose joints carry the synthetic skeleton's names
    /// (matched case-insensitively).
    pub fn for_skeleton(skeleton: &Skeleton) -> Result<SiteMounts, MissingJoint> {
        let mut mounts = [Mount { joint: 0, tip: 0, along: 0.0 }; 15];
        for (m, site) in mounts.iter_mut().zip(Site::ALL) {
            let (j, tip, along) = mount_names(site);
            let find = |name: &str| skeleton.find(name).ok_or_else(|| MissingJoint(name.to_string()));
            *m = Mount { joint: find(j)?, tip: find(tip)?, along };
        }
        Ok(SiteMounts { mounts })
    }

    /// The mount of one site.
    pub fn mount(&self, site: Site) -> Mount {
        self.mounts[site.default_index()]
    }
}

/// The 15 site poses (in [`Site::ALL`] order) from the global joint poses of the skeleton
/// the mounts were made for.
pub fn site_poses(mounts: &SiteMounts, joints: &[Pose], out: &mut [Pose; 15]) {
    for (o, m) in out.iter_mut().zip(&mounts.mounts) {
        let (a, b) = (joints[m.joint], joints[m.tip]);
        *o = Pose { pos: a.pos.lerp(b.pos, m.along), rot: a.rot };
    }
}

/// Buffers for sampling a performance at any time without allocating: local rotations,
/// global joint poses and site poses, reused from call to call.
#[derive(Clone, Debug)]
pub struct Sampler {
    mounts: SiteMounts,
    local: [Quat; JOINT_COUNT],
    joints: [Pose; JOINT_COUNT],
    sites: [Pose; 15],
    root: Vec3,
}

impl Default for Sampler {
    fn default() -> Self {
        Sampler::new()
    }
}

impl Sampler {
    pub fn new() -> Sampler {
        Sampler {
            mounts: SiteMounts::synthetic(),
            local: [Quat::IDENTITY; JOINT_COUNT],
            joints: [Pose::IDENTITY; JOINT_COUNT],
            sites: [Pose::IDENTITY; 15],
            root: Vec3::ZERO,
        }
    }

    /// The 15 site poses of `perf` at take time `t` (tracker frame, metres), in
    /// [`Site::ALL`] order.
    pub fn sample(&mut self, perf: &Performance, t: f64) -> &[Pose; 15] {
        self.root = perf.pose_at(t, &mut self.local);
        perf.skeleton().forward(self.root, &self.local, &mut self.joints);
        site_poses(&self.mounts, &self.joints, &mut self.sites);
        &self.sites
    }

    /// Global joint poses of the last sample.
    pub fn joints(&self) -> &[Pose; JOINT_COUNT] {
        &self.joints
    }

    /// Local rotations of the last sample.
    pub fn local(&self) -> &[Quat; JOINT_COUNT] {
        &self.local
    }

    /// Root position of the last sample.
    pub fn root(&self) -> Vec3 {
        self.root
    }

    /// Site poses of the last sample.
    pub fn sites(&self) -> &[Pose; 15] {
        &self.sites
    }
}
