//! The AMC parser: frames of dof values → root translations and local rotations in the
//! tracker frame, against a parsed ASF.

use super::bones::Dof;
use super::{conjugate, AsfSkeleton};
use crate::mocap::axes::axis_unit;
use crate::mocap::error::Source;
use crate::mocap::{MocapError, ParseError};
use glam::{Quat, Vec3};

pub(super) struct Motion {
    pub root: Vec<Vec3>,
    pub local: Vec<Quat>,
}

/// Per-frame state: the current values (held over frames when not fully specified) and
/// which bones the current frame has given.
struct State {
    root: Vec3,
    local: Vec<Quat>,
    seen: Vec<bool>,
    frame: Option<(i64, usize)>,
}

pub(super) fn parse(text: &str, src: &Source, skel: &AsfSkeleton) -> Result<Motion, MocapError> {
    let asf = &skel.asf;
    let n = skel.skeleton.len();
    let mut degrees = asf.degrees;
    let mut fully_specified = false;
    let mut motion = Motion { root: Vec::new(), local: Vec::new() };
    let mut st =
        State { root: Vec3::ZERO, local: vec![Quat::IDENTITY; n], seen: vec![false; asf.bones.len()], frame: None };
    let mut last_line = 0;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        last_line = line;
        let content = raw.trim().trim_start_matches('\u{feff}');
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        if let Some(keyword) = content.strip_prefix(':') {
            if st.frame.is_some() {
                return Err(src.expected(line, "a bone line or a frame number", &format!("':{keyword}'")));
            }
            match keyword.trim().to_ascii_uppercase().as_str() {
                "FULLY-SPECIFIED" => fully_specified = true,
                "DEGREES" => degrees = true,
                "RADIANS" => degrees = false,
                _ => {}
            }
            continue;
        }
        let mut tokens = content.split_whitespace();
        let first = tokens.next().unwrap_or_default();
        if first.bytes().all(|b| b.is_ascii_digit()) {
            if tokens.next().is_some() {
                return Err(src.expected(line, "a frame number alone on its line", &format!("'{content}'")));
            }
            let number: i64 =
                first.parse().map_err(|_| src.err(line, ParseError::BadNumber { token: first.to_string() }))?;
            if let Some((prev, _)) = st.frame {
                if prev.checked_add(1) != Some(number) {
                    return Err(src.expected(
                        line,
                        &format!("frame {}", prev.saturating_add(1)),
                        &format!("frame {number}"),
                    ));
                }
                end_frame(&mut st, &mut motion, src, skel, fully_specified, line, &format!("frame {number}"))?;
            }
            st.frame = Some((number, line));
            continue;
        }
        if st.frame.is_none() {
            return Err(src.expected(line, "a frame number", &format!("'{first}'")));
        }
        let bone =
            *asf.index.get(first).ok_or_else(|| src.err(line, ParseError::UnknownBone { name: first.to_string() }))?;
        if st.seen[bone] {
            return Err(src.invalid(line, format!("bone '{first}' appears twice in one frame")));
        }
        st.seen[bone] = true;
        let dofs = &asf.bones[bone].dofs;
        let mut values = [0f32; 7];
        let mut count = 0;
        for t in tokens {
            if count < values.len() {
                values[count] = src.number(line, t)? as f32;
            }
            count += 1;
        }
        if count != dofs.len() {
            return Err(src.err(
                line,
                ParseError::ValueCount {
                    what: format!("bone '{first}' ({} dof)", dofs.len()),
                    expected: dofs.len(),
                    found: count,
                },
            ));
        }
        let mut m = Quat::IDENTITY;
        let mut t = Vec3::ZERO;
        for (d, &v) in dofs.iter().zip(values.iter()) {
            match *d {
                Dof::Rot(a) => {
                    let angle = if degrees { v.to_radians() } else { v };
                    m = Quat::from_axis_angle(axis_unit(a), angle) * m;
                }
                Dof::Trans(a) => t[a] = v,
                Dof::Length => {}
            }
        }
        let joint = skel.joint_of_bone[bone];
        let local = conjugate(asf.bones[bone].c, m);
        if bone == 0 {
            st.root = skel.conv.world_point(t);
            st.local[joint] = skel.conv.root_rotation(local);
        } else {
            st.local[joint] = skel.conv.rotation(local);
        }
    }
    if st.frame.is_none() {
        return Err(src.err(
            last_line + 1,
            ParseError::MissingSection { section: "frames (a frame number and bone lines)".to_string() },
        ));
    }
    end_frame(&mut st, &mut motion, src, skel, fully_specified, last_line + 1, "end of file")?;
    Ok(motion)
}

/// Closes the current frame at `line` (where `next` begins): checks that a fully specified
/// file gave every moving bone, then stores the frame.
fn end_frame(
    st: &mut State,
    motion: &mut Motion,
    src: &Source,
    skel: &AsfSkeleton,
    fully_specified: bool,
    line: usize,
    next: &str,
) -> Result<(), MocapError> {
    if fully_specified {
        let bones = &skel.asf.bones;
        if let Some(b) = (0..bones.len()).find(|&b| !st.seen[b] && !bones[b].dofs.is_empty()) {
            let frame = st.frame.map(|f| f.0).unwrap_or_default();
            return Err(src.expected(
                line,
                &format!("a line for bone '{}' in frame {frame} (the file is :FULLY-SPECIFIED)", bones[b].name),
                next,
            ));
        }
    }
    motion.root.push(st.root);
    motion.local.extend_from_slice(&st.local);
    st.seen.iter_mut().for_each(|s| *s = false);
    Ok(())
}
