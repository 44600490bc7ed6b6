//! A joint hierarchy and its motion, in the tracker frame, and forward kinematics.
//!
//! Every recorded-file reader (BVH, ASF/AMC) and the synthetic performer produce a
//! [`Clip`]: the readers convert their file's axes and units into the tracker frame
//! (metres; +X forward, +Y right, +Z down) once, at read time, so that forward
//! kinematics, the site rig and everything downstream see one frame only.

use crate::frame::Pose;
use glam::{Quat, Vec3};

/// One joint: its parent and its offset from the parent at rest (metres, in the parent's
/// frame, tracker axes).
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: Vec3,
}

/// Joints in an order where every parent comes before its children; joint 0 is the root.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    joints: Vec<Joint>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SkeletonError {
    #[error("skeleton has no joints")]
    Empty,
    #[error("joint {0} ('{1}') comes before its parent")]
    Order(usize, String),
    #[error("joint 0 ('{0}') must be the root")]
    Root(String),
}

impl Skeleton {
    pub fn new(joints: Vec<Joint>) -> Result<Skeleton, SkeletonError> {
        let first = joints.first().ok_or(SkeletonError::Empty)?;
        if first.parent.is_some() {
            return Err(SkeletonError::Root(first.name.clone()));
        }
        for (i, j) in joints.iter().enumerate().skip(1) {
            match j.parent {
                Some(p) if p < i => {}
                _ => return Err(SkeletonError::Order(i, j.name.clone())),
            }
        }
        Ok(Skeleton { joints })
    }

    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Index of the joint called `name` (case-insensitive).
    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name.eq_ignore_ascii_case(name))
    }

    /// Indices of the children of joint `i`.
    pub fn children(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints.iter().enumerate().filter(move |(_, j)| j.parent == Some(i)).map(|(k, _)| k)
    }

    /// The parent of joint `i` (None for the root or an index out of range).
    pub fn parent(&self, i: usize) -> Option<usize> {
        self.joints.get(i).and_then(|j| j.parent)
    }

    /// True when `a` is `b` or one of `b`'s ancestors.
    pub fn is_ancestor(&self, a: usize, b: usize) -> bool {
        let mut k = Some(b);
        while let Some(i) = k {
            if i == a {
                return true;
            }
            k = self.parent(i);
        }
        false
    }

    /// The child of `a` on the way down to its descendant `b` (None unless `b` lies strictly
    /// below `a`).
    pub fn child_toward(&self, a: usize, b: usize) -> Option<usize> {
        let mut k = b;
        while let Some(p) = self.parent(k) {
            if p == a {
                return Some(k);
            }
            k = p;
        }
        None
    }

    /// Global poses of the rest pose (every local rotation the identity, root at the origin
    /// plus its offset). `out` must have one entry per joint. No allocation.
    pub fn rest_pose(&self, out: &mut [Pose]) {
        debug_assert_eq!(out.len(), self.joints.len());
        for (i, j) in self.joints.iter().enumerate() {
            out[i] = match j.parent {
                None => Pose { pos: j.offset, rot: Quat::IDENTITY },
                Some(p) => Pose { pos: out[p].pos + j.offset, rot: Quat::IDENTITY },
            };
        }
    }

    /// Global poses of every joint for a root translation and per-joint local rotations.
    /// `out` must have one entry per joint. No allocation.
    pub fn forward(&self, root: Vec3, local: &[Quat], out: &mut [Pose]) {
        debug_assert_eq!(local.len(), self.joints.len());
        debug_assert_eq!(out.len(), self.joints.len());
        for (i, j) in self.joints.iter().enumerate() {
            out[i] = match j.parent {
                None => Pose { pos: root + j.offset, rot: local[i] },
                Some(p) => {
                    let parent = out[p];
                    Pose { pos: parent.pos + parent.rot * j.offset, rot: (parent.rot * local[i]).normalize() }
                }
            };
        }
    }
}

/// A skeleton's motion: per frame a root translation and a local rotation per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    pub skeleton: Skeleton,
    /// Frames per second of the clip.
    pub fps: f32,
    /// Root translation per frame (metres, tracker frame).
    pub root: Vec<Vec3>,
    /// Local rotations, `frames × joints`, frame-major.
    pub local: Vec<Quat>,
    /// Local translations, `frames × joints`, frame-major, replacing the joints' offsets
    /// (the root's entry is unused: `root` moves it), or `None`: fixed offsets. Only a file
    /// whose joints carry the sites themselves keeps them (a BVH `buyofu export` wrote, with
    /// position channels on every joint); every other reader has fixed bone lengths.
    pub moves: Option<Vec<Vec3>>,
}

impl Clip {
    pub fn frames(&self) -> usize {
        self.root.len()
    }

    /// The local rotations of frame `k`.
    pub fn local_of(&self, k: usize) -> &[Quat] {
        let n = self.skeleton.len();
        &self.local[k * n..(k + 1) * n]
    }

    /// Global joint poses of frame `k` into `out` (one per joint).
    pub fn forward(&self, k: usize, out: &mut [Pose]) {
        let Some(moves) = &self.moves else {
            self.skeleton.forward(self.root[k], self.local_of(k), out);
            return;
        };
        let n = self.skeleton.len();
        let (local, moves) = (self.local_of(k), &moves[k * n..(k + 1) * n]);
        for (i, j) in self.skeleton.joints().iter().enumerate() {
            out[i] = match j.parent {
                None => Pose { pos: self.root[k] + j.offset, rot: local[i] },
                Some(p) => {
                    let parent = out[p];
                    Pose { pos: parent.pos + parent.rot * moves[i], rot: (parent.rot * local[i]).normalize() }
                }
            };
        }
    }

    /// Duration in seconds (frames / fps).
    pub fn duration(&self) -> f64 {
        self.frames() as f64 / self.fps as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> Skeleton {
        Skeleton::new(vec![
            Joint { name: "root".into(), parent: None, offset: Vec3::ZERO },
            Joint { name: "shoulder".into(), parent: Some(0), offset: Vec3::new(0.0, 0.2, 0.0) },
            Joint { name: "elbow".into(), parent: Some(1), offset: Vec3::new(0.3, 0.0, 0.0) },
        ])
        .unwrap()
    }

    #[test]
    fn forward_kinematics_composes_parent_rotations() {
        let s = arm();
        let turn = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        let mut out = [Pose::IDENTITY; 3];
        s.forward(Vec3::new(1.0, 0.0, 0.0), &[Quat::IDENTITY, turn, Quat::IDENTITY], &mut out);
        assert!((out[1].pos - Vec3::new(1.0, 0.2, 0.0)).length() < 1e-6);
        // The shoulder's turn carries the elbow's offset from +X to +Y.
        assert!((out[2].pos - Vec3::new(1.0, 0.5, 0.0)).length() < 1e-6);
    }

    #[test]
    fn order_is_checked() {
        let bad = vec![
            Joint { name: "root".into(), parent: None, offset: Vec3::ZERO },
            Joint { name: "a".into(), parent: Some(2), offset: Vec3::ZERO },
            Joint { name: "b".into(), parent: Some(0), offset: Vec3::ZERO },
        ];
        assert_eq!(Skeleton::new(bad), Err(SkeletonError::Order(1, "a".into())));
    }
}
