//! A standing rest pose for skeletons whose zero pose does not stand.
//!
//! Everything downstream of a reader takes a clip's rest pose (every local rotation the
//! identity) to stand upright facing +X with the limbs straight (a T-pose): sensor
//! orientations are the segments' rotations away from it, and the calibration measures
//! lengths on it. Standard BVH and ASF files are written that way. Files from game and film
//! pipelines often are not: their joints carry the rig's own bone axes (Maya-style joint
//! orients baked into the rotations: every bone along its local +X, the zero pose a tangle
//! along one line), the pelvis hangs below a ground joint that carries the translation, and
//! every joint has position channels.
//!
//! The rebase re-expresses such a motion on a new skeleton rooted at the pelvis whose rest
//! pose is the T-pose, without changing any joint's world position. From the world poses of
//! a reference frame it builds, per joint, a *segment frame* `F` in the T-pose convention: its
//! primary axis along the bone (spine and head up, right arm +Y, left arm −Y, legs down, feet
//! forward) and its roll from the body (the hip or shoulder line for the spine, the body's
//! front for the limbs, down for the feet); joints off those chains (fingers, toes, twist
//! helpers) take their parent's frame. A joint's new global rotation is `G·B` with the
//! constant `B = G_ref⁻¹·F`, so the bone directions are the file's own at every frame and
//! only the roll about each bone is fixed at the reference frame. New offsets are the
//! reference frame's bones in the parent's segment frame. Positions match the file exactly
//! where its bone lengths are fixed; joints above the pelvis are dropped (their motion is
//! in the pelvis's world pose), and translations of joints below the pelvis are those of the
//! reference frame.

use crate::frame::Pose;
use crate::mocap::matcher::Anatomy;
use crate::mocap::skeleton::{Joint, Skeleton};
use glam::{Mat3, Quat, Vec3};

/// How a joint's segment frame is set at the reference frame.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Chain {
    /// Pelvis to head: up, rolled by the hip line (below the chest) or the shoulder line.
    Spine {
        high: bool,
    },
    RightArm,
    LeftArm,
    Leg,
    Foot,
    /// The parent's frame.
    Follow,
}

/// A rebase of one skeleton, planned on a reference frame.
#[derive(Clone, Debug)]
pub struct Rebase {
    /// Original joint index of each new joint.
    keep: Vec<usize>,
    /// New parent (index into `keep`) of each new joint.
    parent: Vec<Option<usize>>,
    /// `B` per new joint.
    bind: Vec<Quat>,
    skeleton: Skeleton,
}

impl Rebase {
    /// Plans the rebase of `s` with anatomy `a` on the world poses `reference` (one per
    /// joint of `s`, tracker axes, any length unit).
    pub fn plan(s: &Skeleton, a: &Anatomy, reference: &[Pose]) -> Rebase {
        let keep: Vec<usize> = (0..s.len()).filter(|&j| s.is_ancestor(a.pelvis, j)).collect();
        let new_of = |j: usize| keep.iter().position(|&k| k == j);
        let body = Body::at(a, reference);
        let mut frames: Vec<Quat> = Vec::with_capacity(keep.len());
        let mut parent = Vec::with_capacity(keep.len());
        let mut joints = Vec::with_capacity(keep.len());
        for &j in &keep {
            let p = s.parent(j).and_then(new_of).filter(|_| j != a.pelvis);
            let parent_frame = p.map_or(Quat::IDENTITY, |k| frames[k]);
            let f = segment_frame(s, a, reference, &body, j, parent_frame);
            let offset = match p {
                None => Vec3::ZERO,
                Some(k) => frames[k].inverse() * (reference[j].pos - reference[keep[k]].pos),
            };
            joints.push(Joint { name: s.joints()[j].name.clone(), parent: p, offset });
            frames.push(f);
            parent.push(p);
        }
        let bind = keep.iter().zip(&frames).map(|(&j, f)| (reference[j].rot.inverse() * *f).normalize()).collect();
        let skeleton = Skeleton::new(joints).expect("the pelvis subtree keeps parents before children");
        Rebase { keep, parent, bind, skeleton }
    }

    /// The new skeleton (rooted at the pelvis, its rest pose the T-pose), in the unit of the
    /// reference poses.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// Scales the new skeleton's offsets (after the unit is known).
    pub fn scale(&mut self, k: f32) {
        let joints = self.skeleton.joints().iter().map(|j| Joint { offset: j.offset * k, ..j.clone() }).collect();
        self.skeleton = Skeleton::new(joints).expect("same tree");
    }

    /// One frame: from the world poses of the original joints to the new root translation
    /// and local rotations (one per new joint). No allocation.
    pub fn frame(&self, world: &[Pose], local: &mut [Quat]) -> Vec3 {
        for (k, (&j, b)) in self.keep.iter().zip(&self.bind).enumerate() {
            let g = world[j].rot * *b;
            local[k] = match self.parent[k] {
                None => g.normalize(),
                Some(p) => (world[self.keep[p]].rot * self.bind[p]).inverse() * g,
            }
            .normalize();
        }
        world[self.keep[0]].pos
    }
}

/// The body's directions at the reference frame (tracker axes: +X forward, +Y right, +Z
/// down).
struct Body {
    right_low: Vec3,
    right_high: Vec3,
    forward: Vec3,
}

impl Body {
    fn at(a: &Anatomy, w: &[Pose]) -> Body {
        let horizontal = |v: Vec3| Vec3::new(v.x, v.y, 0.0).try_normalize();
        let low = horizontal(w[a.legs[0].upper].pos - w[a.legs[1].upper].pos);
        let high = horizontal(w[a.arms[0].upper].pos - w[a.arms[1].upper].pos);
        let right_low = low.or(high).unwrap_or(Vec3::Y);
        let right_high = high.unwrap_or(right_low);
        Body { right_low, right_high, forward: right_low.cross(Vec3::Z) }
    }
}

fn chain_of(s: &Skeleton, a: &Anatomy, j: usize) -> Chain {
    let on = |top: usize, end: usize| s.is_ancestor(j, end) && s.is_ancestor(top, j) && j != top;
    if s.is_ancestor(j, a.head) {
        return Chain::Spine { high: s.is_ancestor(a.chest, j) };
    }
    if on(a.chest, a.arms[0].end) {
        return Chain::RightArm;
    }
    if on(a.chest, a.arms[1].end) {
        return Chain::LeftArm;
    }
    if a.legs.iter().any(|l| l.end == j) {
        return Chain::Foot;
    }
    if a.legs.iter().any(|l| on(a.pelvis, l.end)) {
        return Chain::Leg;
    }
    Chain::Follow
}

/// The next joint along `j`'s chain: towards the chain's end, else its first child.
fn next_on_chain(s: &Skeleton, a: &Anatomy, j: usize, chain: Chain) -> Option<usize> {
    let end = match chain {
        Chain::Spine { .. } => Some(a.head),
        Chain::RightArm => Some(a.arms[0].end),
        Chain::LeftArm => Some(a.arms[1].end),
        Chain::Leg => a.legs.iter().map(|l| l.end).find(|&e| s.is_ancestor(j, e)),
        Chain::Foot | Chain::Follow => None,
    };
    end.and_then(|e| s.child_toward(j, e)).or_else(|| s.children(j).next())
}

fn segment_frame(s: &Skeleton, a: &Anatomy, w: &[Pose], body: &Body, j: usize, parent: Quat) -> Quat {
    let chain = chain_of(s, a, j);
    let (c, c2, side) = match chain {
        Chain::Spine { high } => (Vec3::NEG_Z, Vec3::Y, if high { body.right_high } else { body.right_low }),
        Chain::RightArm => (Vec3::Y, Vec3::X, body.forward),
        Chain::LeftArm => (Vec3::NEG_Y, Vec3::X, body.forward),
        Chain::Leg => (Vec3::Z, Vec3::X, body.forward),
        Chain::Foot => (Vec3::X, Vec3::Z, Vec3::Z),
        Chain::Follow => return parent,
    };
    let bone = next_on_chain(s, a, j, chain).map(|k| w[k].pos - w[j].pos);
    // A foot without toes points forward; other zero-length ends (a head or hand end site
    // at the joint) keep their parent's frame.
    let bone = match (bone.and_then(|b| b.try_normalize()), chain) {
        (Some(b), _) => b,
        (None, Chain::Foot) => body.forward,
        (None, _) => return parent,
    };
    let across = side - bone * bone.dot(side);
    match across.try_normalize().filter(|_| across.length() > 0.2 * side.length()) {
        Some(across) => {
            let world = Mat3::from_cols(bone, across, bone.cross(across));
            let canon = Mat3::from_cols(c, c2, c.cross(c2));
            Quat::from_mat3(&(world * canon.transpose())).normalize()
        }
        // The roll reference runs along the bone: turn the parent's frame onto the bone.
        None => (Quat::from_rotation_arc(parent * c, bone) * parent).normalize(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::matcher::match_skeleton;
    use crate::mocap::rig::tests::{mixamo, skeleton};

    /// The mixamo T-pose turned into a "tangle": every joint's frame rotated by its own
    /// arbitrary rotation, offsets expressed in it, and the motion carrying the inverse, so
    /// that world positions are the T-pose's while the zero pose is not.
    #[test]
    fn a_tangled_rig_rebases_to_the_t_pose_with_every_position_kept() {
        let t = mixamo();
        let n = t.len();
        let twist: Vec<Quat> =
            (0..n).map(|i| Quat::from_euler(glam::EulerRot::ZYX, i as f32, 0.7 * i as f32, 1.3)).collect();
        // Tangled skeleton: offsets in the parent's twisted frame, under a ground root.
        let mut rows: Vec<(String, String, [f32; 3])> = vec![("ground".into(), String::new(), [0.0; 3])];
        for j in t.joints() {
            let (parent, off) = match j.parent {
                None => ("ground".to_string(), Vec3::ZERO),
                Some(p) => (t.joints()[p].name.clone(), twist[p].inverse() * j.offset),
            };
            rows.push((j.name.clone(), parent, off.to_array()));
        }
        let rows_ref: Vec<(&str, &str, [f32; 3])> = rows.iter().map(|(a, b, c)| (a.as_str(), b.as_str(), *c)).collect();
        let tangled = skeleton(&rows_ref);
        // A pose of the T-pose skeleton: the right arm lowered, the hips moved.
        let mut local_t = vec![Quat::IDENTITY; n];
        let arm = t.find("mixamorig:RightArm").unwrap();
        local_t[arm] = Quat::from_rotation_x(1.2);
        let root = Vec3::new(0.3, -0.2, 0.0);
        let mut want = vec![Pose::IDENTITY; n];
        t.forward(root, &local_t, &mut want);
        // The same pose on the tangled skeleton: global rotation G_t·twist.
        let mut world = vec![Pose::IDENTITY; n + 1];
        for i in 0..n {
            world[i + 1] = Pose { pos: want[i].pos + Vec3::new(0.0, 0.0, -1.0), rot: want[i].rot * twist[i] };
        }
        let a = match_skeleton(&tangled).unwrap();
        assert_eq!(a.pelvis, 1);
        let r = Rebase::plan(&tangled, &a, &world);
        assert_eq!(r.skeleton().len(), n);
        // The rest pose is the T-pose: offsets as the original's (up to the reference pose,
        // which had the arm lowered: the T-pose convention undoes it).
        // Toes point straight forward in the T-pose convention: only their length is kept.
        for (new, old) in r.skeleton().joints().iter().zip(t.joints()).skip(1) {
            let same = if new.name.contains("Toe") {
                (new.offset.length() - old.offset.length()).abs() < 1e-4 && new.offset.x > 0.15
            } else {
                (new.offset - old.offset).length() < 1e-4
            };
            assert!(same, "{}: {} vs {}", new.name, new.offset, old.offset);
        }
        // Positions survive; the lowered arm's rotation is the identity in the new frame at
        // the reference frame.
        let mut local = vec![Quat::IDENTITY; n];
        let root_pos = r.frame(&world, &mut local);
        let mut got = vec![Pose::IDENTITY; n];
        r.skeleton().forward(root_pos, &local, &mut got);
        for i in 0..n {
            assert!((got[i].pos - world[i + 1].pos).length() < 1e-4, "{}", t.joints()[i].name);
        }
    }
}
