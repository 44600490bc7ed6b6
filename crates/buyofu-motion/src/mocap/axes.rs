//! How a file's space maps into the tracker frame: axes, units, heading.
//!
//! A motion file has two coordinate conventions that need not agree:
//! - its **world** axes, in which the root moves (the root's translation channels and the
//!   target of the root's rotation), and
//! - its **skeleton** axes, in which the joint offsets of the rest pose are written (the
//!   rest pose is what FK gives with every rotation zero).
//!
//! Standard BVH and ASF/AMC use one y-up convention for both. The inertial suit of the
//! Hachaj recordings does not: its offsets stand a person up along +z (legs along −z, toes
//! along −y) while its root translation is y-up (y = hip height) and the root's rotation
//! (about −90° about x) stands the z-up skeleton up in the y-up world.
//!
//! A [`Basis`] names which file axis is *up* and which is *forward* (the way the face
//! points); right is then fixed (right-handed files). [`FileAxes`] holds one basis for the
//! world and one for the skeleton. Converting with both (see [`FileAxes::world_to_tracker`]
//! and [`FileAxes::skeleton_to_tracker`]) gives a [`Clip`](super::skeleton::Clip) whose rest
//! pose stands upright (head −Z), faces +X with the right side at +Y, whatever the file did.

use crate::frame::Pose;
use crate::mocap::skeleton::{Clip, Skeleton};
use crate::units::{CM, INCH};
use glam::{Mat3, Quat, Vec3};
use std::fmt;
use std::str::FromStr;

/// A signed coordinate axis of a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    PosX,
    NegX,
    PosY,
    NegY,
    PosZ,
    NegZ,
}

impl Axis {
    pub const ALL: [Axis; 6] = [Axis::PosX, Axis::NegX, Axis::PosY, Axis::NegY, Axis::PosZ, Axis::NegZ];

    /// The unit vector of this axis.
    pub fn vec(self) -> Vec3 {
        match self {
            Axis::PosX => Vec3::X,
            Axis::NegX => Vec3::NEG_X,
            Axis::PosY => Vec3::Y,
            Axis::NegY => Vec3::NEG_Y,
            Axis::PosZ => Vec3::Z,
            Axis::NegZ => Vec3::NEG_Z,
        }
    }

    /// The axis closest to the direction of `v` (None for a zero or non-finite vector).
    pub fn nearest(v: Vec3) -> Option<Axis> {
        if !v.is_finite() || v.length_squared() == 0.0 {
            return None;
        }
        Axis::ALL.into_iter().max_by(|a, b| a.vec().dot(v).total_cmp(&b.vec().dot(v)))
    }

    fn name(self) -> &'static str {
        match self {
            Axis::PosX => "+x",
            Axis::NegX => "-x",
            Axis::PosY => "+y",
            Axis::NegY => "-y",
            Axis::PosZ => "+z",
            Axis::NegZ => "-z",
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An axis name that is not one of `+x -x +y -y +z -z` (`x` alone means `+x`).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown axis '{0}' (expected +x, -x, +y, -y, +z or -z)")]
pub struct UnknownAxis(pub String);

impl FromStr for Axis {
    type Err = UnknownAxis;
    fn from_str(s: &str) -> Result<Axis, UnknownAxis> {
        match s.trim().to_ascii_lowercase().as_str() {
            "+x" | "x" => Ok(Axis::PosX),
            "-x" => Ok(Axis::NegX),
            "+y" | "y" => Ok(Axis::PosY),
            "-y" => Ok(Axis::NegY),
            "+z" | "z" => Ok(Axis::PosZ),
            "-z" => Ok(Axis::NegZ),
            _ => Err(UnknownAxis(s.to_string())),
        }
    }
}

/// Which file axis points up and which points forward (out of the face). The file is taken
/// as right-handed, so right = forward × down follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Basis {
    up: Axis,
    forward: Axis,
}

/// Up and forward along one line: no basis.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("up {up} and forward {forward} are not perpendicular")]
pub struct NotPerpendicular {
    pub up: Axis,
    pub forward: Axis,
}

impl Basis {
    /// Standard BVH and ASF/AMC (CMU): +y up, facing +z (the left side at +x).
    pub const Y_UP: Basis = Basis { up: Axis::PosY, forward: Axis::PosZ };
    /// The z-up convention (Blender, 3ds Max, the suit's offsets): +z up, facing −y (the left
    /// side at +x).
    pub const Z_UP: Basis = Basis { up: Axis::PosZ, forward: Axis::NegY };

    pub fn new(up: Axis, forward: Axis) -> Result<Basis, NotPerpendicular> {
        if up.vec().dot(forward.vec()) != 0.0 {
            return Err(NotPerpendicular { up, forward });
        }
        Ok(Basis { up, forward })
    }

    /// The conventional forward for a world whose up is `up`: +z for y-up worlds, −y for
    /// z-up worlds; otherwise the first of +z, −y perpendicular to `up`. A world's heading
    /// cannot be seen in the data (a performer may start facing anywhere), so it is a
    /// convention, the one of the common tools.
    pub fn conventional(up: Axis) -> Basis {
        let forward = if up.vec().dot(Vec3::Z) == 0.0 { Axis::PosZ } else { Axis::NegY };
        Basis { up, forward }
    }

    pub fn up(self) -> Axis {
        self.up
    }

    pub fn forward(self) -> Axis {
        self.forward
    }

    /// The rotation that takes file coordinates in this basis to tracker coordinates
    /// (forward → +X, right → +Y, down → +Z).
    pub fn to_tracker(self) -> Quat {
        let forward = self.forward.vec();
        let down = -self.up.vec();
        let right = down.cross(forward);
        Quat::from_mat3(&Mat3::from_cols(forward, right, down).transpose()).normalize()
    }
}

impl fmt::Display for Basis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "up {} forward {}", self.up, self.forward)
    }
}

/// A file's two conventions: the world (root motion) and the skeleton (rest offsets).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FileAxes {
    pub world: Basis,
    pub skeleton: Basis,
}

impl FileAxes {
    /// Standard BVH and ASF/AMC: y-up, facing +z, for both.
    pub const STANDARD: FileAxes = FileAxes { world: Basis::Y_UP, skeleton: Basis::Y_UP };
    /// The Hachaj inertial suit: y-up world (root y = hip height), z-up offsets facing −y.
    pub const SUIT: FileAxes = FileAxes { world: Basis::Y_UP, skeleton: Basis::Z_UP };

    /// File world → tracker (`A`): applied to root translations and root offsets, and on the
    /// left of the root's rotation.
    pub fn world_to_tracker(self) -> Quat {
        self.world.to_tracker()
    }

    /// File skeleton axes → tracker (`C`): applied to joint offsets; local rotations become
    /// `C·L·C⁻¹`, the root's `A·R·C⁻¹`.
    pub fn skeleton_to_tracker(self) -> Quat {
        self.skeleton.to_tracker()
    }
}

impl fmt::Display for FileAxes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "world {}, skeleton {}", self.world, self.skeleton)
    }
}

/// Whether to turn the world about the vertical after reading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Heading {
    /// Keep the file's heading: the performer faces wherever the world convention says.
    #[default]
    AsRecorded,
    /// Turn the world about the vertical through the origin so that the first frame faces
    /// exactly +X (the facing is taken from the left/right joints' line).
    FirstFrameForward,
}

/// The unit vector of coordinate axis 0, 1 or 2 (x, y, z; anything else is z).
pub(crate) fn axis_unit(axis: usize) -> Vec3 {
    match axis {
        0 => Vec3::X,
        1 => Vec3::Y,
        _ => Vec3::Z,
    }
}

/// A joint name without a namespace prefix (`mixamorig:Hips` → `hips`), lower case.
pub(crate) fn plain_name(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    base.trim().to_ascii_lowercase()
}

/// The first joint whose name contains "head" (DFS order puts the head before its end).
pub(crate) fn head_joint(skeleton: &Skeleton) -> Option<usize> {
    skeleton.joints().iter().position(|j| plain_name(&j.name).contains("head"))
}

/// Pairs (left, right) of joints whose names differ only by a side marker: `Left…`/`Right…`,
/// `l…`/`r…` (CMU: `lfemur`/`rfemur`), `…_l`/`…_r`, `….L`/`….R`.
pub(crate) fn side_pairs(skeleton: &Skeleton) -> Vec<(usize, usize)> {
    let names: Vec<String> = skeleton.joints().iter().map(|j| plain_name(&j.name)).collect();
    let find = |n: &str| names.iter().position(|m| m == n);
    let mut pairs = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let mut candidates = Vec::new();
        if let Some(k) = name.find("left") {
            candidates.push(format!("{}right{}", &name[..k], &name[k + 4..]));
        }
        if let Some(rest) = name.strip_prefix('l') {
            candidates.push(format!("r{rest}"));
        }
        if let Some(rest) = name.strip_suffix('l') {
            candidates.push(format!("{rest}r"));
        }
        if let Some(j) = candidates.iter().find_map(|c| find(c)) {
            if j != i {
                pairs.push((i, j));
            }
        }
    }
    pairs
}

/// Sum of (left − right) positions over the side pairs: points to the body's left.
fn leftward(pairs: &[(usize, usize)], poses: &[Pose]) -> Vec3 {
    pairs.iter().map(|&(l, r)| poses[l].pos - poses[r].pos).sum()
}

/// Detects the basis of one pose set (rest pose or sampled frames): up from the root to the
/// head, forward from the side pairs (left × up, projected off the up axis); forward falls
/// back to the convention for that up when there are no side pairs. None without a head.
fn basis_of(skeleton: &Skeleton, poses: &[&[Pose]]) -> Option<Basis> {
    let head = head_joint(skeleton)?;
    let up_vec: Vec3 = poses.iter().map(|p| p[head].pos - p[0].pos).sum();
    let up = Axis::nearest(up_vec)?;
    let pairs = side_pairs(skeleton);
    let left: Vec3 = poses.iter().map(|p| leftward(&pairs, p)).sum();
    let left = left - up.vec() * left.dot(up.vec());
    let forward = Some(left)
        .filter(|l| l.length() > 1e-3 * up_vec.length())
        .and_then(|l| Axis::nearest(l.cross(up.vec())))
        .filter(|f| f.vec().dot(up.vec()) == 0.0)
        .unwrap_or(Basis::conventional(up).forward);
    Basis::new(up, forward).ok()
}

/// Detects a file's axes from its skeleton in file coordinates: the skeleton basis from the
/// rest pose (`rest`), the world's up from sampled frames (`frames`) with the conventional
/// forward for that up. Without a joint named like a head, the standard y-up axes.
pub(crate) fn detect(skeleton: &Skeleton, rest: &[Pose], frames: &[&[Pose]]) -> FileAxes {
    let Some(skel) = basis_of(skeleton, &[rest]) else {
        return FileAxes::STANDARD;
    };
    let world = head_joint(skeleton)
        .and_then(|head| {
            let up_vec: Vec3 = frames.iter().map(|p| p[head].pos - p[0].pos).sum();
            Axis::nearest(up_vec)
        })
        .map(Basis::conventional)
        .unwrap_or(Basis::conventional(skel.up));
    FileAxes { world, skeleton: skel }
}

/// Metres per file unit guessed from the rest pose's size: of metres, inches, centimetres
/// and millimetres, the unit that makes the largest extent of the rest pose closest (in
/// ratio) to 1.7 m. A standing human is 1.4–2.1 m, so the four readings (≈1.7, 67, 170,
/// 1700) are far apart; the boundaries sit at extents 10.7, 107 and 537. A rest pose with no
/// extent gives centimetres (the BVH habit).
pub(crate) fn detect_scale(rest: &[Pose]) -> f32 {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in rest {
        lo = lo.min(p.pos);
        hi = hi.max(p.pos);
    }
    let extent = (hi - lo).max_element();
    if !extent.is_finite() || extent <= 0.0 {
        return CM;
    }
    let target = 1.7f32.ln();
    [1.0, INCH, CM, 0.001]
        .into_iter()
        .min_by(|a, b| {
            let da = ((extent * a).ln() - target).abs();
            let db = ((extent * b).ln() - target).abs();
            da.total_cmp(&db)
        })
        .unwrap_or(CM)
}

/// The yaw (about tracker +Z) by which a tracker-frame pose set faces away from +X, from the
/// side pairs; None when the skeleton has no side pairs or they are vertical.
pub(crate) fn facing_yaw(skeleton: &Skeleton, poses: &[Pose]) -> Option<f32> {
    let pairs = side_pairs(skeleton);
    let left = leftward(&pairs, poses);
    // Tracker: up is −Z, and forward = left × up.
    let forward = left.cross(Vec3::NEG_Z);
    let horizontal = Vec3::new(forward.x, forward.y, 0.0);
    if horizontal.length_squared() < 1e-12 {
        return None;
    }
    Some(horizontal.y.atan2(horizontal.x))
}

/// File space → tracker frame for one file: the two rotations of its [`FileAxes`] and its
/// length scale, applied the way FK needs them (see the module doc).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Conversion {
    world: Quat,
    skeleton: Quat,
    skeleton_inv: Quat,
    scale: f32,
}

impl Conversion {
    /// Metres per file length unit.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    pub fn new(axes: FileAxes, scale: f32) -> Conversion {
        let skeleton = axes.skeleton_to_tracker();
        Conversion { world: axes.world_to_tracker(), skeleton, skeleton_inv: skeleton.inverse(), scale }
    }

    /// A root translation or the root's offset (world axes).
    pub fn world_point(&self, v: Vec3) -> Vec3 {
        self.world * v * self.scale
    }

    /// A joint's offset from its parent (skeleton axes).
    pub fn offset(&self, v: Vec3) -> Vec3 {
        self.skeleton * v * self.scale
    }

    /// The root's rotation: skeleton axes → world axes in the file, so `A·R·C⁻¹`.
    pub fn root_rotation(&self, r: Quat) -> Quat {
        (self.world * r * self.skeleton_inv).normalize()
    }

    /// A non-root local rotation: skeleton axes on both sides, so `C·L·C⁻¹`.
    pub fn rotation(&self, l: Quat) -> Quat {
        (self.skeleton * l * self.skeleton_inv).normalize()
    }
}

/// Applies `heading` to a clip in the tracker frame: for [`Heading::FirstFrameForward`] the
/// whole world (root translations and root rotations) turns about +Z through the origin so
/// that frame 0 faces +X. No-op when the facing cannot be told (no side pairs).
pub(crate) fn apply_heading(clip: &mut Clip, heading: Heading) {
    if heading == Heading::AsRecorded || clip.frames() == 0 {
        return;
    }
    let mut poses = vec![Pose::IDENTITY; clip.skeleton.len()];
    clip.forward(0, &mut poses);
    let Some(yaw) = facing_yaw(&clip.skeleton, &poses) else {
        return;
    };
    let turn = Quat::from_rotation_z(-yaw);
    let offset = clip.skeleton.joints()[0].offset;
    let n = clip.skeleton.len();
    for k in 0..clip.frames() {
        // The root's global position is root + offset; turn that, keep the offset.
        clip.root[k] = turn * (clip.root[k] + offset) - offset;
        clip.local[k * n] = (turn * clip.local[k * n]).normalize();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::skeleton::Joint;

    #[test]
    fn y_up_faces_plus_z_with_left_at_plus_x() {
        let q = Basis::Y_UP.to_tracker();
        assert!((q * Vec3::Z - Vec3::X).length() < 1e-6, "forward");
        assert!((q * Vec3::Y - Vec3::NEG_Z).length() < 1e-6, "up");
        assert!((q * Vec3::X - Vec3::NEG_Y).length() < 1e-6, "left");
    }

    #[test]
    fn z_up_faces_minus_y_with_left_at_plus_x() {
        let q = Basis::Z_UP.to_tracker();
        assert!((q * Vec3::NEG_Y - Vec3::X).length() < 1e-6, "forward");
        assert!((q * Vec3::Z - Vec3::NEG_Z).length() < 1e-6, "up");
        assert!((q * Vec3::X - Vec3::NEG_Y).length() < 1e-6, "left");
    }

    #[test]
    fn every_perpendicular_basis_is_a_rotation() {
        for up in Axis::ALL {
            for fwd in Axis::ALL {
                if let Ok(b) = Basis::new(up, fwd) {
                    let q = b.to_tracker();
                    assert!((q * up.vec() - Vec3::NEG_Z).length() < 1e-6, "{b}");
                    assert!((q * fwd.vec() - Vec3::X).length() < 1e-6, "{b}");
                }
            }
        }
        assert!(Basis::new(Axis::PosY, Axis::NegY).is_err());
    }

    #[test]
    fn axis_names_parse() {
        assert_eq!("-z".parse::<Axis>(), Ok(Axis::NegZ));
        assert_eq!("Y".parse::<Axis>(), Ok(Axis::PosY));
        assert!("up".parse::<Axis>().is_err());
    }

    fn j(name: &str, parent: Option<usize>, offset: Vec3) -> Joint {
        Joint { name: name.into(), parent, offset }
    }

    #[test]
    fn side_pairs_match_common_markers() {
        let s = Skeleton::new(vec![
            j("root", None, Vec3::ZERO),
            j("lfemur", Some(0), Vec3::X),
            j("rfemur", Some(0), Vec3::NEG_X),
            j("mixamorig:LeftArm", Some(0), Vec3::X),
            j("mixamorig:RightArm", Some(0), Vec3::NEG_X),
            j("hand_l", Some(0), Vec3::X),
            j("hand_r", Some(0), Vec3::NEG_X),
            j("lowerback", Some(0), Vec3::Y),
        ])
        .unwrap();
        assert_eq!(side_pairs(&s), vec![(1, 2), (3, 4), (5, 6)]);
    }

    #[test]
    fn z_up_rest_pose_is_detected() {
        // Hips, a head above along +z, thighs at ±x: the suit's layout.
        let s = Skeleton::new(vec![
            j("Hips", None, Vec3::ZERO),
            j("Head", Some(0), Vec3::new(0.0, 0.0, 60.0)),
            j("LeftThigh", Some(0), Vec3::new(9.0, 0.0, -6.0)),
            j("RightThigh", Some(0), Vec3::new(-9.0, 0.0, -6.0)),
        ])
        .unwrap();
        let mut rest = vec![Pose::IDENTITY; 4];
        s.forward(Vec3::ZERO, &[Quat::IDENTITY; 4], &mut rest);
        // Frames stood up by the root: −90° about x takes +z to +y.
        let stand = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
        let mut frame = vec![Pose::IDENTITY; 4];
        let mut local = [Quat::IDENTITY; 4];
        local[0] = stand;
        s.forward(Vec3::new(0.0, 93.0, 0.0), &local, &mut frame);
        assert_eq!(detect(&s, &rest, &[&frame]), FileAxes::SUIT);
    }

    #[test]
    fn scale_is_guessed_from_size() {
        let rest = |h: f32| vec![Pose::IDENTITY, Pose { pos: Vec3::new(0.0, h, 0.0), rot: Quat::IDENTITY }];
        assert_eq!(detect_scale(&rest(1.75)), 1.0);
        assert_eq!(detect_scale(&rest(68.0)), INCH);
        assert_eq!(detect_scale(&rest(163.0)), CM);
        assert_eq!(detect_scale(&rest(1800.0)), 0.001);
        assert_eq!(detect_scale(&rest(0.0)), CM);
    }
}
