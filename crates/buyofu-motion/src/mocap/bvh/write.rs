//! The BVH writer: a tracker-frame clip as standard y-up BVH in centimetres.

use crate::mocap::axes::Basis;
use crate::mocap::skeleton::Clip;
use crate::mocap::MocapError;
use crate::units::CM;
use glam::{DQuat, EulerRot, Quat, Vec3};
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// A rotation this close to the identity in every frame counts as "never rotates".
const IDENTITY_EPS: f32 = 1e-6;

/// Writes `clip` as BVH to `out`: y-up, facing +z (tracker +X → +z, +Y → −x, +Z → −y),
/// centimetres, Euler angles `Zrotation Yrotation Xrotation` in degrees.
/// Fails with [`io::ErrorKind::InvalidInput`] for a clip without frames or with an unusable
/// rate (such a file could not be read back).
pub fn write(clip: &Clip, out: &mut impl Write) -> io::Result<()> {
    if clip.frames() == 0 {
        return Err(invalid("a clip without frames cannot be written as BVH"));
    }
    if !crate::mocap::fps_usable(clip.fps as f64) {
        return Err(invalid(&format!("clip rate {} fps is not usable", clip.fps)));
    }
    let plan = Plan::new(clip);
    let mut w = BufWriter::new(out);
    writeln!(w, "HIERARCHY")?;
    write_hierarchy(&mut w, clip, &plan)?;
    writeln!(w, "MOTION")?;
    writeln!(w, "Frames: {}", clip.frames())?;
    writeln!(w, "Frame Time: {}", 1.0 / clip.fps as f64)?;
    let n = clip.skeleton.len();
    let to_file = Basis::Y_UP.to_tracker().inverse();
    let mut line = String::new();
    for k in 0..clip.frames() {
        line.clear();
        for &j in &plan.order {
            if plan.end_site[j] {
                continue;
            }
            if j == 0 {
                let p = to_file * clip.root[k] / CM;
                push_values(&mut line, &[p.x, p.y, p.z]);
            }
            // Root and joints alike: file axes on both sides (standard BVH: world = skeleton).
            let q = to_file * clip.local[k * n + j] * to_file.inverse();
            let (z, y, x) = as_f64(q).to_euler(EulerRot::ZYX);
            push_values(&mut line, &[z.to_degrees() as f32, y.to_degrees() as f32, x.to_degrees() as f32]);
        }
        writeln!(w, "{}", line.trim_end())?;
    }
    w.flush()
}

/// [`write`] to a file (created or truncated).
pub fn write_file(clip: &Clip, path: impl AsRef<Path>) -> Result<(), MocapError> {
    let path = path.as_ref();
    let io_err = |error| MocapError::Io { file: path.to_path_buf(), error };
    let mut file = std::fs::File::create(path).map_err(io_err)?;
    write(clip, &mut file).map_err(io_err)?;
    file.sync_all().map_err(io_err)
}

/// The depth-first order of the joints and which of them are written as End Sites.
struct Plan {
    order: Vec<usize>,
    children: Vec<Vec<usize>>,
    end_site: Vec<bool>,
}

impl Plan {
    fn new(clip: &Clip) -> Plan {
        let s = &clip.skeleton;
        let n = s.len();
        let mut children = vec![Vec::new(); n];
        for (i, j) in s.joints().iter().enumerate() {
            if let Some(p) = j.parent {
                children[p].push(i);
            }
        }
        let end_site = (0..n)
            .map(|i| {
                let j = &s.joints()[i];
                let Some(p) = j.parent else { return false };
                children[i].is_empty()
                    && j.name == format!("{}_end", s.joints()[p].name)
                    && (0..clip.frames()).all(|k| is_identity(clip.local[k * n + i]))
            })
            .collect();
        let mut order = Vec::with_capacity(n);
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            order.push(i);
            stack.extend(children[i].iter().rev());
        }
        Plan { order, children, end_site }
    }
}

/// The HIERARCHY body, depth first without recursion (a skeleton read from a file may be
/// arbitrarily deep).
fn write_hierarchy(w: &mut impl Write, clip: &Clip, plan: &Plan) -> io::Result<()> {
    enum Step {
        Open(usize, usize),
        Close(usize),
    }
    let to_file = Basis::Y_UP.to_tracker().inverse();
    let mut stack = vec![Step::Open(0, 0)];
    while let Some(step) = stack.pop() {
        let (i, depth) = match step {
            Step::Close(depth) => {
                writeln!(w, "{}}}", "\t".repeat(depth))?;
                continue;
            }
            Step::Open(i, depth) => (i, depth),
        };
        let pad = "\t".repeat(depth);
        let offset: Vec3 = to_file * clip.skeleton.joints()[i].offset / CM;
        if plan.end_site[i] {
            writeln!(w, "{pad}End Site")?;
        } else if i == 0 {
            writeln!(w, "{pad}ROOT {}", name_of(clip, i))?;
        } else {
            writeln!(w, "{pad}JOINT {}", name_of(clip, i))?;
        }
        writeln!(w, "{pad}{{")?;
        writeln!(w, "{pad}\tOFFSET {} {} {}", offset.x, offset.y, offset.z)?;
        if i == 0 {
            writeln!(w, "{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")?;
        } else if !plan.end_site[i] {
            writeln!(w, "{pad}\tCHANNELS 3 Zrotation Yrotation Xrotation")?;
        }
        stack.push(Step::Close(depth));
        stack.extend(plan.children[i].iter().rev().map(|&c| Step::Open(c, depth + 1)));
    }
    Ok(())
}

/// A joint's name as BVH can hold it: one line, not empty.
fn name_of(clip: &Clip, i: usize) -> String {
    let name = clip.skeleton.joints()[i].name.replace(['\n', '\r'], " ");
    let name = name.trim();
    if name.is_empty() {
        format!("joint{i}")
    } else {
        name.to_string()
    }
}

fn is_identity(q: Quat) -> bool {
    q.w.abs() >= 1.0 - IDENTITY_EPS
}

fn as_f64(q: Quat) -> DQuat {
    DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64).normalize()
}

fn push_values(line: &mut String, values: &[f32]) {
    use std::fmt::Write as _;
    for v in values {
        // `{}` of an f32 is its shortest exact decimal, never in exponent form.
        let _ = write!(line, "{} ", v + 0.0);
    }
}

fn invalid(msg: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg.to_string())
}
