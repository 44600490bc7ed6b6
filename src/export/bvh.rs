//! The 15 sites as a BVH skeleton.
//!
//! The skeleton: `waist` is the root; chains `waist → chest → head`, `chest → right_upper_arm
//! → right_forearm → right_hand` (and the left), `waist → right_thigh → right_shin →
//! right_foot` (and the left); End Sites above the head, beyond the hands and before the
//! feet. Joint names are the site names, so that `buyofu import` reads the file back with
//! each site at its own joint (the `buyofu export` profile of [`crate::mocap::rig`]).
//!
//! Standard BVH: y-up, facing +z, centimetres, degrees. Every joint has six channels,
//! `Xposition Yposition Zposition Zrotation Yrotation Xrotation`: the rotation is the joint's
//! local rotation, parent site's orientation⁻¹ × site orientation (the root's: the waist's
//! orientation), and the position channels are the site's position in its parent site's
//! frame (the root's: the waist's position), which replace the joint's `OFFSET` as BVH
//! readers (Blender's among them) take them. So forward kinematics puts every joint exactly
//! on its site, frame by frame, even where the sensors do not keep rigid distances. The
//! `OFFSET`s are a rest pose standing upright, built from the actor's calibration (waist
//! height, trunk and arm lengths, the body's front): the frames do not depend on them.
//!
//! Raw frames map from the tracker frame as [`crate::mocap::bvh::write`] does (+X → +z,
//! +Y → −x, +Z → −y); standardized frames (+Z up, +X front, +Y left) go to +z front, +x left,
//! +y up.

use super::{FrameKind, SiteFrames};
use crate::frame::Pose;
use crate::mocap::Basis;
use crate::site::Site;
use crate::standardize::{to_world_up, Calibration};
use crate::units::CM;
use glam::{DQuat, EulerRot, Quat, Vec3};
use std::io::{self, Write};

/// The parent of each site in the exported skeleton ([`Site::ALL`] order; the waist has none).
pub fn parent(site: Site) -> Option<Site> {
    use Site::*;
    match site {
        Waist => None,
        Chest | RightThigh | LeftThigh => Some(Waist),
        Head | RightUpperArm | LeftUpperArm => Some(Chest),
        RightForearm => Some(RightUpperArm),
        RightHand => Some(RightForearm),
        LeftForearm => Some(LeftUpperArm),
        LeftHand => Some(LeftForearm),
        RightShin => Some(RightThigh),
        RightFoot => Some(RightShin),
        LeftShin => Some(LeftThigh),
        LeftFoot => Some(LeftShin),
    }
}

/// Depth-first order of the skeleton.
pub const ORDER: [Site; 15] = [
    Site::Waist,
    Site::Chest,
    Site::Head,
    Site::RightUpperArm,
    Site::RightForearm,
    Site::RightHand,
    Site::LeftUpperArm,
    Site::LeftForearm,
    Site::LeftHand,
    Site::RightThigh,
    Site::RightShin,
    Site::RightFoot,
    Site::LeftThigh,
    Site::LeftShin,
    Site::LeftFoot,
];

fn children(site: Site) -> impl Iterator<Item = Site> {
    ORDER.into_iter().filter(move |&s| parent(s) == Some(site))
}

/// A pose in file axes (y-up, facing +z) and centimetres.
fn to_file(p: Pose, kind: FrameKind) -> Pose {
    let tracker = match kind {
        FrameKind::Raw => p,
        // The half turn about X is its own inverse: standardized (+Z up) → tracker-like.
        FrameKind::Standardized => to_world_up(p),
    };
    let c = Basis::Y_UP.to_tracker().inverse();
    Pose { pos: c * tracker.pos / CM, rot: (c * tracker.rot * c.inverse()).normalize() }
}

/// The rest pose's offsets (file axes, centimetres) of every site from its parent, and the
/// End Sites' of head, hands and feet, standing upright facing the calibration's front.
fn rest(cal: Option<&Calibration>, kind: FrameKind) -> ([Vec3; 15], [Option<Vec3>; 15]) {
    let (h, trunk, ra, la) = match cal {
        Some(c) => (c.waist_height, c.trunk_length, c.right_arm_length, c.left_arm_length),
        None => (1.0, 0.6, 0.6, 0.6),
    };
    // The front, as the figure faces it in file axes: a raw take's calibration front (in the
    // waist sensor's W axes, the waist at rest turned as the tracker), a standardized +z.
    let yaw = match (cal, kind) {
        (Some(c), FrameKind::Raw) => {
            let f_tracker = Vec3::new(c.front_local.x, -c.front_local.y, 0.0);
            let f = Basis::Y_UP.to_tracker().inverse() * f_tracker;
            if f.length() > 1e-3 {
                f.x.atan2(f.z)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    let turn = Quat::from_rotation_y(yaw);
    let m = |x: f32, y: f32, z: f32| turn * Vec3::new(x, y, z) / CM;
    let mut off = [Vec3::ZERO; 15];
    let mut end = [None; 15];
    let shoulder = 0.35 * trunk;
    for (site, v) in [
        (Site::Chest, m(0.0, 0.5 * trunk, 0.0)),
        (Site::Head, m(0.0, 0.5 * trunk, 0.0)),
        (Site::RightUpperArm, m(-shoulder, 0.1 * trunk, 0.0)),
        (Site::RightForearm, m(-0.5 * ra, 0.0, 0.0)),
        (Site::RightHand, m(-0.5 * ra, 0.0, 0.0)),
        (Site::LeftUpperArm, m(shoulder, 0.1 * trunk, 0.0)),
        (Site::LeftForearm, m(0.5 * la, 0.0, 0.0)),
        (Site::LeftHand, m(0.5 * la, 0.0, 0.0)),
        // Ankles exactly one waist height below the waist: the calibration reads it back.
        (Site::RightThigh, m(-0.1 * h, -0.25 * h, 0.0)),
        (Site::RightShin, m(0.0, -0.45 * h, 0.0)),
        (Site::RightFoot, m(0.0, -0.3 * h, 0.0)),
        (Site::LeftThigh, m(0.1 * h, -0.25 * h, 0.0)),
        (Site::LeftShin, m(0.0, -0.45 * h, 0.0)),
        (Site::LeftFoot, m(0.0, -0.3 * h, 0.0)),
    ] {
        off[site.default_index()] = v;
    }
    end[Site::Head.default_index()] = Some(m(0.0, 0.12, 0.0));
    end[Site::RightHand.default_index()] = Some(m(-0.08, 0.0, 0.0));
    end[Site::LeftHand.default_index()] = Some(m(0.08, 0.0, 0.0));
    end[Site::RightFoot.default_index()] = Some(m(0.0, 0.0, 0.12));
    end[Site::LeftFoot.default_index()] = Some(m(0.0, 0.0, 0.12));
    (off, end)
}

/// Writes the frames as BVH (see the module doc).
pub fn write(frames: &SiteFrames, out: &mut impl Write) -> io::Result<()> {
    if frames.is_empty() {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "no frames to export"));
    }
    let (offsets, ends) = rest(frames.calibration.as_ref(), frames.kind);
    writeln!(out, "HIERARCHY")?;
    hierarchy(out, Site::Waist, 0, &offsets, &ends)?;
    writeln!(out, "MOTION")?;
    writeln!(out, "Frames: {}", frames.len())?;
    writeln!(out, "Frame Time: {}", 1.0 / frames.fps as f64)?;
    let mut line = String::new();
    for poses in &frames.poses {
        line.clear();
        let file: [Pose; 15] = std::array::from_fn(|k| to_file(poses[k], frames.kind));
        for site in ORDER {
            let p = file[site.default_index()];
            let (t, q) = match parent(site) {
                None => (p.pos, p.rot),
                Some(par) => {
                    let pp = file[par.default_index()];
                    let inv = pp.rot.inverse();
                    (inv * (p.pos - pp.pos), (inv * p.rot).normalize())
                }
            };
            let (z, y, x) = as_f64(q).to_euler(EulerRot::ZYX);
            push(&mut line, &[t.x, t.y, t.z, z.to_degrees() as f32, y.to_degrees() as f32, x.to_degrees() as f32]);
        }
        writeln!(out, "{}", line.trim_end())?;
    }
    out.flush()
}

fn hierarchy(
    out: &mut impl Write,
    site: Site,
    depth: usize,
    offsets: &[Vec3; 15],
    ends: &[Option<Vec3>; 15],
) -> io::Result<()> {
    let pad = "\t".repeat(depth);
    let o = offsets[site.default_index()];
    let kind = if depth == 0 { "ROOT" } else { "JOINT" };
    writeln!(out, "{pad}{kind} {}", site.name())?;
    writeln!(out, "{pad}{{")?;
    writeln!(out, "{pad}\tOFFSET {} {} {}", o.x + 0.0, o.y + 0.0, o.z + 0.0)?;
    writeln!(out, "{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")?;
    for c in children(site) {
        hierarchy(out, c, depth + 1, offsets, ends)?;
    }
    if let Some(e) = ends[site.default_index()] {
        writeln!(out, "{pad}\tEnd Site")?;
        writeln!(out, "{pad}\t{{")?;
        writeln!(out, "{pad}\t\tOFFSET {} {} {}", e.x + 0.0, e.y + 0.0, e.z + 0.0)?;
        writeln!(out, "{pad}\t}}")?;
    }
    writeln!(out, "{pad}}}")
}

fn as_f64(q: Quat) -> DQuat {
    DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64).normalize()
}

fn push(line: &mut String, values: &[f32]) {
    use std::fmt::Write as _;
    for v in values {
        // `{}` of an f32 is its shortest exact decimal, never in exponent form.
        let _ = write!(line, "{} ", v + 0.0);
    }
}
