//! The BVH reader (see the module doc of [`super`] for the format, axes and units).

use crate::frame::Pose;
use crate::mocap::axes::{self, axis_unit, Axis, Basis, Conversion, FileAxes};
use crate::mocap::error::{found, read_text, Source};
use crate::mocap::matcher::{match_skeleton, Anatomy};
use crate::mocap::rebase::Rebase;
use crate::mocap::skeleton::{Clip, Joint, Skeleton};
use crate::mocap::text::Cursor;
use crate::mocap::{fps_usable, MocapError, ParseError, ReadOptions};
use glam::{Quat, Vec3};
use std::path::Path;

/// What the header of a BVH file says, without its frames.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhInfo {
    /// Joints including end sites.
    pub joints: usize,
    /// Values per frame.
    pub channels: usize,
    /// `Frames:`.
    pub frames: usize,
    /// `Frame Time:` in seconds, None when the line is missing.
    pub frame_time: Option<f64>,
}

impl BvhInfo {
    /// False when `Frame Time` is missing, 0 or gives an absurd rate: read with an fps
    /// override then (the Shorin-ryu clips: 100).
    pub fn frame_time_usable(&self) -> bool {
        self.fps().is_some()
    }

    /// `1 / Frame Time` when usable.
    pub fn fps(&self) -> Option<f32> {
        let t = self.frame_time?;
        let fps = 1.0 / t;
        fps_usable(fps).then_some(fps as f32)
    }
}

/// A clip and the mapping it was read with.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded {
    pub clip: Clip,
    /// The axes used (detected or given).
    pub axes: FileAxes,
    /// Metres per file unit used (guessed or given).
    pub scale: f32,
    /// The file's zero pose did not stand, or its pelvis was not its root: the clip is the
    /// [`rebase`](crate::mocap::rebase) of it onto a T-pose rooted at the pelvis, planned on
    /// this frame of the file.
    pub rebased_on: Option<usize>,
}

/// Reads a BVH file with the default options.
pub fn read(path: impl AsRef<Path>) -> Result<Clip, MocapError> {
    read_with(path, ReadOptions::default())
}

/// Reads a BVH file.
pub fn read_with(path: impl AsRef<Path>, opts: ReadOptions) -> Result<Clip, MocapError> {
    load(path, opts).map(|l| l.clip)
}

/// Reads a BVH file and reports the axes and scale it was read with.
pub fn load(path: impl AsRef<Path>, opts: ReadOptions) -> Result<Loaded, MocapError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    decode(&text, &Source::new(path.display().to_string()), opts)
}

/// Parses BVH text; `name` stands for the file in errors.
pub fn parse(text: &str, name: &str) -> Result<Clip, MocapError> {
    parse_with(text, name, ReadOptions::default())
}

/// Parses BVH text with options; `name` stands for the file in errors.
pub fn parse_with(text: &str, name: &str, opts: ReadOptions) -> Result<Clip, MocapError> {
    decode(text, &Source::new(name), opts).map(|l| l.clip)
}

/// Parses BVH text and reports the axes and scale it was read with; `name` stands for the
/// file in errors.
pub fn load_str(text: &str, name: &str, opts: ReadOptions) -> Result<Loaded, MocapError> {
    decode(text, &Source::new(name), opts)
}

/// Reads the hierarchy and motion header of a BVH file, not its frames.
pub fn probe(path: impl AsRef<Path>) -> Result<BvhInfo, MocapError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    probe_text(&text, &path.display().to_string())
}

/// [`probe`] on text.
pub fn probe_text(text: &str, name: &str) -> Result<BvhInfo, MocapError> {
    let src = Source::new(name);
    let mut cur = Cursor::new(text);
    let h = parse_hierarchy(&mut cur, &src)?;
    let header = parse_header(&mut cur, &src)?;
    Ok(BvhInfo {
        joints: h.joints.len(),
        channels: h.channels,
        frames: header.frames,
        frame_time: header.frame_time.map(|f| f.value),
    })
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Channel {
    Position(usize),
    Rotation(usize),
}

impl Channel {
    fn parse(name: &str) -> Option<Channel> {
        match name.to_ascii_lowercase().as_str() {
            "xposition" => Some(Channel::Position(0)),
            "yposition" => Some(Channel::Position(1)),
            "zposition" => Some(Channel::Position(2)),
            "xrotation" => Some(Channel::Rotation(0)),
            "yrotation" => Some(Channel::Rotation(1)),
            "zrotation" => Some(Channel::Rotation(2)),
            _ => None,
        }
    }
}

struct RawJoint {
    name: String,
    parent: Option<usize>,
    offset: Option<Vec3>,
    channels: Vec<Channel>,
    /// Index of this joint's first value within a frame line.
    first: usize,
    end_site: bool,
}

struct Hierarchy {
    joints: Vec<RawJoint>,
    channels: usize,
}

/// The most channels one joint may list (6 is the most that make sense; a little slack).
const MAX_JOINT_CHANNELS: usize = 12;

fn expect(cur: &mut Cursor, src: &Source, word: &str) -> Result<usize, MocapError> {
    match cur.next_token() {
        Some((t, line)) if t.eq_ignore_ascii_case(word) => Ok(line),
        Some((t, line)) => Err(src.expected(line, &format!("'{word}'"), &found(Some(t)))),
        None => Err(src.expected(cur.end_line(), &format!("'{word}'"), &found(None))),
    }
}

fn number(cur: &mut Cursor, src: &Source, what: &str) -> Result<f64, MocapError> {
    match cur.next_token() {
        Some((t, line)) => src.number(line, t),
        None => Err(src.expected(cur.end_line(), what, &found(None))),
    }
}

/// Opens a ROOT or JOINT: its name is the rest of the line (a `{` glued to it opens the
/// block), then `{`.
fn open_joint(
    cur: &mut Cursor,
    src: &Source,
    joints: &mut Vec<RawJoint>,
    parent: Option<usize>,
) -> Result<usize, MocapError> {
    let (rest, line) = cur.rest_of_line();
    let (name, brace) = match rest.strip_suffix('{') {
        Some(n) => (n.trim(), true),
        None => (rest, false),
    };
    if name.is_empty() {
        return Err(src.expected(line, "a joint name", "end of line"));
    }
    if !brace {
        expect(cur, src, "{")?;
    }
    joints.push(RawJoint {
        name: name.to_string(),
        parent,
        offset: None,
        channels: Vec::new(),
        first: 0,
        end_site: false,
    });
    Ok(joints.len() - 1)
}

fn parse_hierarchy(cur: &mut Cursor, src: &Source) -> Result<Hierarchy, MocapError> {
    expect(cur, src, "HIERARCHY")?;
    expect(cur, src, "ROOT")?;
    let mut joints = Vec::new();
    let root = open_joint(cur, src, &mut joints, None)?;
    let mut stack = vec![root];
    let mut channels = 0usize;
    while let Some(&top) = stack.last() {
        let Some((tok, line)) = cur.next_token() else {
            return Err(src.expected(cur.end_line(), &format!("'}}' closing '{}'", joints[top].name), &found(None)));
        };
        let end_site = joints[top].end_site;
        match tok.to_ascii_uppercase().as_str() {
            "OFFSET" => {
                if joints[top].offset.is_some() {
                    return Err(src.invalid(line, format!("second OFFSET in '{}'", joints[top].name)));
                }
                let x = number(cur, src, "the OFFSET's x")?;
                let y = number(cur, src, "the OFFSET's y")?;
                let z = number(cur, src, "the OFFSET's z")?;
                joints[top].offset = Some(Vec3::new(x as f32, y as f32, z as f32));
            }
            "CHANNELS" if !end_site => {
                if !joints[top].channels.is_empty() {
                    return Err(src.invalid(line, format!("second CHANNELS in '{}'", joints[top].name)));
                }
                let (t, l) =
                    cur.next_token().ok_or_else(|| src.expected(cur.end_line(), "a channel count", &found(None)))?;
                let n: usize = t.parse().ok().filter(|&n| n <= MAX_JOINT_CHANNELS).ok_or_else(|| {
                    src.expected(l, &format!("a channel count 0..={MAX_JOINT_CHANNELS}"), &found(Some(t)))
                })?;
                joints[top].first = channels;
                for _ in 0..n {
                    let (name, l) =
                        cur.next_token().ok_or_else(|| src.expected(cur.end_line(), "a channel name", &found(None)))?;
                    let ch = Channel::parse(name)
                        .ok_or_else(|| src.err(l, ParseError::UnknownChannel { name: name.to_string() }))?;
                    joints[top].channels.push(ch);
                }
                channels += n;
            }
            "JOINT" if !end_site => {
                let j = open_joint(cur, src, &mut joints, Some(top))?;
                stack.push(j);
            }
            "END" if !end_site => {
                let (t, l) = cur.next_token().ok_or_else(|| src.expected(cur.end_line(), "'Site'", &found(None)))?;
                if !t.eq_ignore_ascii_case("Site") {
                    return Err(src.expected(l, "'Site' after 'End'", &found(Some(t))));
                }
                expect(cur, src, "{")?;
                joints.push(RawJoint {
                    name: format!("{}_end", joints[top].name),
                    parent: Some(top),
                    offset: None,
                    channels: Vec::new(),
                    first: channels,
                    end_site: true,
                });
                stack.push(joints.len() - 1);
            }
            "}" => {
                if joints[top].offset.is_none() {
                    return Err(src.expected(
                        line,
                        &format!("OFFSET in '{}' before '}}'", joints[top].name),
                        &found(Some(tok)),
                    ));
                }
                stack.pop();
            }
            _ => {
                let expected =
                    if end_site { "OFFSET or '}' in an End Site" } else { "OFFSET, CHANNELS, JOINT, End Site or '}'" };
                return Err(src.expected(line, expected, &found(Some(tok))));
            }
        }
    }
    Ok(Hierarchy { joints, channels })
}

struct FrameTime {
    value: f64,
    text: String,
    line: usize,
}

struct Header {
    frames: usize,
    frames_line: usize,
    frame_time: Option<FrameTime>,
}

/// Splits `Key words: value` into the key (spaces squeezed, lower case) and the value.
fn key_value(line: &str) -> Option<(String, &str)> {
    let (key, value) = line.split_once(':')?;
    let key = key.split_whitespace().collect::<Vec<_>>().join(" ");
    Some((key.to_ascii_lowercase(), value.trim()))
}

fn parse_header(cur: &mut Cursor, src: &Source) -> Result<Header, MocapError> {
    expect(cur, src, "MOTION")?;
    if let Err((rest, line)) = cur.finish_line() {
        return Err(src.expected(line, "end of line after MOTION", &found(Some(rest))));
    }
    let (line_text, line) = cur.next_line().ok_or_else(|| src.expected(cur.end_line(), "'Frames: N'", &found(None)))?;
    let frames = match key_value(line_text) {
        Some((key, value)) if key == "frames" => value
            .parse::<usize>()
            .map_err(|_| src.expected(line, "a frame count after 'Frames:'", &found(Some(value))))?,
        _ => return Err(src.expected(line, "'Frames: N'", &found(Some(line_text)))),
    };
    if frames == 0 {
        return Err(src.invalid(line, "Frames: 0 (a clip needs at least one frame)"));
    }
    // `Frame Time:` may be missing; then the next line is already a frame.
    let before = cur.clone();
    let frame_time = match cur.next_line() {
        Some((text, l)) => match key_value(text) {
            Some((key, value)) if key == "frame time" => {
                Some(FrameTime { value: src.number(l, value)?, text: value.to_string(), line: l })
            }
            _ => {
                *cur = before;
                None
            }
        },
        None => None,
    };
    Ok(Header { frames, frames_line: line, frame_time })
}

/// Reads `frames` lines of `channels` values each.
fn parse_frames(cur: &mut Cursor, src: &Source, header: &Header, channels: usize) -> Result<Vec<f32>, MocapError> {
    let mut values = Vec::with_capacity(header.frames.saturating_mul(channels).min(1 << 26));
    for k in 0..header.frames {
        let Some((text, line)) = cur.next_line() else {
            return Err(src.err(cur.end_line(), ParseError::Truncated { expected: header.frames, found: k }));
        };
        let mut count = 0;
        for tok in text.split_ascii_whitespace() {
            count += 1;
            if count <= channels {
                values.push(src.number(line, tok)? as f32);
            }
        }
        if count != channels {
            return Err(
                src.err(line, ParseError::ValueCount { what: format!("frame {k}"), expected: channels, found: count })
            );
        }
    }
    if let Some((_, line)) = cur.next_line() {
        return Err(src.invalid(
            line,
            format!("more frame lines than the {} of 'Frames:' (line {})", header.frames, header.frames_line),
        ));
    }
    Ok(values)
}

fn decode(text: &str, src: &Source, opts: ReadOptions) -> Result<Loaded, MocapError> {
    let mut cur = Cursor::new(text);
    let h = parse_hierarchy(&mut cur, src)?;
    let header = parse_header(&mut cur, src)?;
    let fps = match (opts.fps, &header.frame_time) {
        (Some(fps), _) if fps_usable(fps as f64) => fps,
        (Some(fps), _) => return Err(src.invalid(0, format!("fps option {fps} is not a usable rate"))),
        (None, Some(ft)) if fps_usable(1.0 / ft.value) => whole_rate(1.0 / ft.value),
        (None, Some(ft)) => return Err(src.err(ft.line, ParseError::FrameTimeUnusable { value: ft.text.clone() })),
        (None, None) => {
            return Err(src.err(header.frames_line + 1, ParseError::FrameTimeUnusable { value: "missing".to_string() }))
        }
    };
    let values = parse_frames(&mut cur, src, &header, h.channels)?;
    build(h, header.frames, fps, &values, src, opts)
}

/// A rate from a printed `Frame Time`: exporters print 1/30 s as `0.0333333`, which is
/// 30.00003 fps; a rate within 0.01 % of a whole number is that number (29.97 stays).
fn whole_rate(fps: f64) -> f32 {
    let whole = fps.round();
    if (fps - whole).abs() <= 1e-4 * whole {
        whole as f32
    } else {
        fps as f32
    }
}

/// File-space skeleton and motion → tracker-frame clip.
fn build(
    h: Hierarchy,
    frames: usize,
    fps: f32,
    values: &[f32],
    src: &Source,
    opts: ReadOptions,
) -> Result<Loaded, MocapError> {
    let n = h.joints.len();
    let file_skeleton = Skeleton::new(
        h.joints
            .iter()
            .map(|j| Joint { name: j.name.clone(), parent: j.parent, offset: j.offset.unwrap_or(Vec3::ZERO) })
            .collect(),
    )
    .map_err(|e| src.invalid(1, e.to_string()))?;

    // A file buyofu exported carries the 15 sites as its joints, moving by their position
    // channels: kept as they are (no rebase), so that it reads back exactly.
    let export = crate::mocap::rig::SiteRig::export(&file_skeleton).is_some();
    let mut root = vec![Vec3::ZERO; frames];
    let mut local = vec![Quat::IDENTITY; frames * n];
    let mut moves = if export { vec![Vec3::ZERO; frames * n] } else { Vec::new() };
    for k in 0..frames {
        let row = &values[k * h.channels..(k + 1) * h.channels];
        for (j, joint) in h.joints.iter().enumerate() {
            let mut q = Quat::IDENTITY;
            let mut t = file_skeleton.joints()[j].offset;
            for (c, ch) in joint.channels.iter().enumerate() {
                let v = row[joint.first + c];
                match *ch {
                    Channel::Position(a) if j == 0 => root[k][a] = v,
                    Channel::Position(a) => t[a] = v,
                    Channel::Rotation(a) => q *= Quat::from_axis_angle(axis_unit(a), v.to_radians()),
                }
            }
            local[k * n + j] = q;
            if export {
                moves[k * n + j] = t;
            }
        }
    }

    if let Some(s) = opts.scale.filter(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(src.invalid(0, format!("scale option {s} is not a positive length")));
    }
    let mut rest = vec![Pose::IDENTITY; n];
    file_skeleton.rest_pose(&mut rest);
    if let Some(a) =
        match_skeleton(&file_skeleton).ok().filter(|a| !export && needs_rebase(&h, &file_skeleton, a, &rest, values))
    {
        let file = File { h: &h, s: &file_skeleton, values, frames };
        return Ok(file.rebased(&a, fps, opts));
    }
    let axes = match opts.axes {
        Some(a) => a,
        // What the exporter writes: standard y-up BVH in centimetres.
        None if export => FileAxes::STANDARD,
        None => {
            let samples = frames.min(16);
            let mut sampled = vec![vec![Pose::IDENTITY; n]; samples];
            for (s, poses) in sampled.iter_mut().enumerate() {
                let k = s * (frames - 1) / (samples - 1).max(1);
                file_skeleton.forward(root[k], &local[k * n..(k + 1) * n], poses);
            }
            let refs: Vec<&[Pose]> = sampled.iter().map(|p| p.as_slice()).collect();
            axes::detect(&file_skeleton, &rest, &refs)
        }
    };
    let scale = match opts.scale {
        Some(s) => s,
        None if export => crate::units::CM,
        None => axes::detect_scale(&rest),
    };

    let conv = Conversion::new(axes, scale);
    let skeleton = Skeleton::new(
        file_skeleton
            .joints()
            .iter()
            .map(|j| Joint {
                name: j.name.clone(),
                parent: j.parent,
                offset: match j.parent {
                    None => conv.world_point(j.offset),
                    Some(_) => conv.offset(j.offset),
                },
            })
            .collect(),
    )
    .map_err(|e| src.invalid(1, e.to_string()))?;
    for r in &mut root {
        *r = conv.world_point(*r);
    }
    for (i, q) in local.iter_mut().enumerate() {
        *q = if i % n == 0 { conv.root_rotation(*q) } else { conv.rotation(*q) };
    }
    for t in &mut moves {
        *t = conv.offset(*t);
    }
    let moves = export.then_some(moves);
    let mut clip = Clip { skeleton, fps, root, local, moves };
    axes::apply_heading(&mut clip, opts.heading);
    Ok(Loaded { clip, axes, scale, rebased_on: None })
}

/// True when the file's own rest pose cannot serve: the pelvis is not the root (a ground
/// joint above it), a joint below the root moves by its position channels, or the zero pose
/// does not stand (legs not pointing away from the head).
fn needs_rebase(h: &Hierarchy, s: &Skeleton, a: &Anatomy, rest: &[Pose], values: &[f32]) -> bool {
    if a.pelvis != 0 {
        return true;
    }
    let moving = h.joints.iter().enumerate().skip(1).any(|(j, joint)| {
        let offset = s.joints()[j].offset;
        joint.channels.iter().enumerate().any(|(c, ch)| match *ch {
            Channel::Position(axis) => values
                .chunks_exact(h.channels.max(1))
                .any(|row| (row[joint.first + c] - offset[axis]).abs() > 1e-4 * (1.0 + offset[axis].abs())),
            Channel::Rotation(_) => false,
        })
    });
    let up = rest[a.head].pos - rest[a.pelvis].pos;
    let stands = a.legs.iter().all(|l| {
        let down = rest[l.end].pos - rest[l.upper].pos;
        up.dot(down) < -0.8 * up.length() * down.length()
    });
    moving || !stands
}

/// A parsed file, for forward kinematics with every channel.
struct File<'a> {
    h: &'a Hierarchy,
    s: &'a Skeleton,
    values: &'a [f32],
    frames: usize,
}

impl File<'_> {
    /// World poses of frame `k` in file axes and units: every joint's rotation channels in
    /// their order; position channels replace the offset's coordinates (the root's add to
    /// it, as everywhere in this reader).
    fn world(&self, k: usize, out: &mut [Pose]) {
        let row = &self.values[k * self.h.channels..(k + 1) * self.h.channels];
        for (j, joint) in self.h.joints.iter().enumerate() {
            let mut q = Quat::IDENTITY;
            let mut t = self.s.joints()[j].offset;
            for (c, ch) in joint.channels.iter().enumerate() {
                let v = row[joint.first + c];
                match *ch {
                    Channel::Position(a) if j == 0 => t[a] += v,
                    Channel::Position(a) => t[a] = v,
                    Channel::Rotation(a) => q *= Quat::from_axis_angle(axis_unit(a), v.to_radians()),
                }
            }
            out[j] = match joint.parent {
                None => Pose { pos: t, rot: q },
                Some(p) => Pose { pos: out[p].pos + out[p].rot * t, rot: (out[p].rot * q).normalize() },
            };
        }
    }

    /// The world's up from up to 16 sampled frames (pelvis → head), with the conventional
    /// forward for it.
    fn world_basis(&self, a: &Anatomy, scratch: &mut [Pose]) -> Basis {
        let samples = self.frames.min(16);
        let mut up = Vec3::ZERO;
        for i in 0..samples {
            self.world(i * (self.frames - 1) / (samples - 1).max(1), scratch);
            up += scratch[a.head].pos - scratch[a.pelvis].pos;
        }
        Basis::conventional(Axis::nearest(up).unwrap_or(Axis::PosY))
    }

    /// The clip rebased onto a T-pose rooted at the pelvis, planned on frame 0.
    fn rebased(&self, a: &Anatomy, fps: f32, opts: ReadOptions) -> Loaded {
        let mut world = vec![Pose::IDENTITY; self.s.len()];
        let basis = opts.axes.map(|x| x.world).unwrap_or_else(|| self.world_basis(a, &mut world));
        let turn = basis.to_tracker();
        let tracker = |k: usize, world: &mut [Pose]| {
            self.world(k, world);
            for p in world.iter_mut() {
                *p = Pose { pos: turn * p.pos, rot: (turn * p.rot).normalize() };
            }
        };
        tracker(0, &mut world);
        let mut plan = Rebase::plan(self.s, a, &world);
        let mut rest = vec![Pose::IDENTITY; plan.skeleton().len()];
        plan.skeleton().rest_pose(&mut rest);
        let scale = opts.scale.unwrap_or_else(|| axes::detect_scale(&rest));
        plan.scale(scale);
        let m = plan.skeleton().len();
        let mut root = Vec::with_capacity(self.frames);
        let mut local = vec![Quat::IDENTITY; self.frames * m];
        for (k, l) in local.chunks_exact_mut(m).enumerate() {
            tracker(k, &mut world);
            root.push(plan.frame(&world, l) * scale);
        }
        let mut clip = Clip { skeleton: plan.skeleton().clone(), fps, root, local, moves: None };
        axes::apply_heading(&mut clip, opts.heading);
        Loaded { clip, axes: FileAxes { world: basis, skeleton: basis }, scale, rebased_on: Some(0) }
    }
}
