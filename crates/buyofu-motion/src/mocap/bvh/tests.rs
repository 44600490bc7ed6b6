//! BVH reader and writer tests on small hand-written files.

use super::*;
use crate::frame::Pose;
use crate::mocap::{Clip, Heading, MocapError, ReadOptions, SiteRig};
use crate::site::Site;
use glam::{EulerRot, Quat, Vec3};

/// A standard y-up T-pose skeleton in centimetres (left at +x, facing +z): hips at the
/// origin, the head joint 60 cm and its top 80 cm above them, shoulders at 45 cm, arms
/// straight out, ankles 90 cm below, toes forward.
const TPOSE: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Chest
    {
      OFFSET 0 20 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT Neck
      {
        OFFSET 0 20 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT Head
        {
          OFFSET 0 10 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 0 20 0
          }
        }
      }
      JOINT RightArm
      {
        OFFSET -20 15 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT RightForeArm
        {
          OFFSET -30 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT RightHand
          {
            OFFSET -25 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET -10 0 0
            }
          }
        }
      }
      JOINT LeftArm
      {
        OFFSET 20 15 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT LeftForeArm
        {
          OFFSET 30 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT LeftHand
          {
            OFFSET 25 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET 10 0 0
            }
          }
        }
      }
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT RightLeg
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT RightFoot
      {
        OFFSET 0 -45 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -5 15
        }
      }
    }
  }
  JOINT LeftUpLeg
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -45 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftFoot
      {
        OFFSET 0 -45 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -5 15
        }
      }
    }
  }
}
MOTION
";

/// Joints with channels in file order (for building frame lines).
const MOVING: [&str; 17] = [
    "Hips",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
];

const CHANNELS: usize = 6 + 16 * 3;

/// One frame line: root position, then `(joint, [z, x, y] degrees)` overrides (all else 0).
fn frame_line(root: [f32; 3], rots: &[(&str, [f32; 3])]) -> String {
    let mut v = vec![root[0], root[1], root[2]];
    for j in MOVING {
        let r = rots.iter().find(|(n, _)| *n == j).map(|r| r.1).unwrap_or([0.0; 3]);
        v.extend_from_slice(&r);
    }
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ")
}

fn tpose_file(frames: &[String], frame_time: &str) -> String {
    format!("{TPOSE}Frames: {}\nFrame Time: {frame_time}\n{}\n", frames.len(), frames.join("\n"))
}

/// Two frames: the T-pose at hip height 95 cm, then moved 10 cm forward with the right arm
/// turned down (+90° about the file's z).
fn two_frames() -> String {
    tpose_file(
        &[frame_line([0.0, 95.0, 0.0], &[]), frame_line([0.0, 95.0, 10.0], &[("RightArm", [90.0, 0.0, 0.0])])],
        "0.0333333",
    )
}

fn sites(clip: &Clip, frame: usize) -> [Pose; 15] {
    let rig = SiteRig::detect(&clip.skeleton).expect("rig");
    let mut scratch = rig.scratch();
    let mut out = [Pose::IDENTITY; 15];
    rig.poses(clip, frame, &mut scratch, &mut out);
    out
}

fn at(out: &[Pose; 15], s: Site) -> Vec3 {
    out[s.default_index()].pos
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-4
}

#[test]
fn tpose_sites_are_in_the_tracker_frame() {
    let l = load_text(&two_frames());
    assert_eq!(l.axes, crate::mocap::FileAxes::STANDARD);
    assert_eq!(l.scale, 0.01);
    let clip = l.clip;
    assert_eq!(clip.frames(), 2);
    assert!((clip.fps - 30.0).abs() < 1e-3);
    let s = sites(&clip, 0);
    let expect = [
        (Site::Waist, Vec3::new(0.0, 0.0, -0.95)),
        (Site::Head, Vec3::new(0.0, 0.0, -1.65)),
        (Site::Chest, Vec3::new(0.0, 0.0, -1.35)),
        (Site::RightUpperArm, Vec3::new(0.0, 0.35, -1.40)),
        (Site::RightForearm, Vec3::new(0.0, 0.625, -1.40)),
        (Site::RightHand, Vec3::new(0.0, 0.75, -1.40)),
        (Site::LeftHand, Vec3::new(0.0, -0.75, -1.40)),
        (Site::RightThigh, Vec3::new(0.0, 0.10, -0.725)),
        (Site::RightShin, Vec3::new(0.0, 0.10, -0.275)),
        (Site::RightFoot, Vec3::new(0.0, 0.10, -0.05)),
        (Site::LeftFoot, Vec3::new(0.0, -0.10, -0.05)),
    ];
    for (site, p) in expect {
        assert!(close(at(&s, site), p), "{site}: {} vs {p}", at(&s, site));
    }
    // Toes point forward: the foot's end site lies at +X of the ankle.
    let mut joints = vec![Pose::IDENTITY; clip.skeleton.len()];
    clip.forward(0, &mut joints);
    let toe = clip.skeleton.find("RightFoot_end").expect("end site joint");
    assert!(close(joints[toe].pos, Vec3::new(0.15, 0.10, 0.0)));
    // Rest orientations are the identity.
    assert!(s.iter().all(|p| p.rot.abs_diff_eq(Quat::IDENTITY, 1e-6)));
}

#[test]
fn root_moves_forward_and_the_arm_turns_down() {
    let clip = parse(&two_frames(), "t.bvh").expect("parse");
    let s = sites(&clip, 1);
    assert!(close(at(&s, Site::Waist), Vec3::new(0.10, 0.0, -0.95)));
    // The right arm hangs from the shoulder at (0.10, 0.20, −1.40).
    assert!(close(at(&s, Site::RightHand), Vec3::new(0.10, 0.20, -0.85)));
    // +90° about the file's z (= tracker +X): the hand's right (+Y) turns to down (+Z).
    let rot = s[Site::RightHand.default_index()].rot;
    assert!(close(rot * Vec3::Y, Vec3::Z));
    assert!(at(&s, Site::Head).z < at(&s, Site::Waist).z);
}

#[test]
fn rotations_compose_in_channel_order() {
    let text = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n \
                JOINT b\n {\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  \
                End Site\n  {\n   OFFSET 1 0 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n\
                10 20 30 10 20 30\n";
    let opts = ReadOptions::standard_writer();
    let clip = parse_with(text, "t.bvh", opts).expect("parse");
    let (x, y, z) = (10f32.to_radians(), 20f32.to_radians(), 30f32.to_radians());
    let a = Quat::from_rotation_x(x) * Quat::from_rotation_y(y) * Quat::from_rotation_z(z);
    let b = Quat::from_rotation_z(x) * Quat::from_rotation_y(y) * Quat::from_rotation_x(z);
    // Back into file axes to compare with the file's own product.
    let to_file = crate::mocap::Basis::Y_UP.to_tracker().inverse();
    let file = |q: Quat| to_file * q * to_file.inverse();
    assert!(file(clip.local_of(0)[0]).abs_diff_eq(a, 1e-5));
    assert!(file(clip.local_of(0)[1]).abs_diff_eq(b, 1e-5));
}

/// The same T-pose written the suit's way: offsets z-up facing −y, the root stood up by
/// −90° about x in a y-up world.
fn suit_file() -> String {
    let mut out = String::new();
    for line in TPOSE.lines() {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix("OFFSET ") {
            let v: Vec<f32> = rest.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let indent = &line[..line.len() - t.len()];
            out.push_str(&format!("{indent}OFFSET {} {} {}\n", v[0], -v[2], v[1]));
        } else if t.starts_with("CHANNELS 6") {
            out.push_str("  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n");
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    let frame = |z: f32| {
        let mut v = vec![0.0, 95.0, z, -90.0, 0.0, 0.0];
        v.extend(std::iter::repeat_n(0.0, 48));
        v.iter().map(|x: &f32| x.to_string()).collect::<Vec<_>>().join(" ")
    };
    format!("{out}Frames: 2\nFrame Time: 0.01\n\n{}\n{}\n", frame(0.0), frame(10.0))
}

#[test]
fn suit_axes_are_detected_and_stand_the_rest_pose_up() {
    let l = load_text(&suit_file());
    assert_eq!(l.axes, crate::mocap::FileAxes::SUIT);
    assert_eq!(l.scale, 0.01);
    let standard = parse(&two_frames(), "t.bvh").expect("standard");
    // Offsets come out as the standard file's: the rest pose stands, facing +X.
    for (a, b) in l.clip.skeleton.joints().iter().zip(standard.skeleton.joints()) {
        assert!(close(a.offset, b.offset), "{}: {} vs {}", a.name, a.offset, b.offset);
    }
    // The root's −90° turn is absorbed: frame 0 is the rest pose.
    assert!(l.clip.local_of(0)[0].abs_diff_eq(Quat::IDENTITY, 1e-5));
    let s = sites(&l.clip, 0);
    let t = sites(&standard, 0);
    for site in Site::ALL {
        assert!(close(at(&s, site), at(&t, site)), "{site}");
    }
    assert!(close(at(&sites(&l.clip, 1), Site::Waist), Vec3::new(0.10, 0.0, -0.95)));
}

#[test]
fn units_are_guessed_from_size() {
    // The T-pose in metres and in inches reads as the same skeleton.
    let scale_offsets = |f: f32| {
        two_frames()
            .lines()
            .map(|line| {
                let t = line.trim_start();
                match t.strip_prefix("OFFSET ") {
                    Some(rest) => {
                        let v: Vec<String> =
                            rest.split_whitespace().map(|x| (x.parse::<f32>().unwrap() * f).to_string()).collect();
                        format!("OFFSET {}", v.join(" "))
                    }
                    None => line.to_string(),
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let cm = load_text(&two_frames());
    let m = load_text(&scale_offsets(0.01));
    let inch = load_text(&scale_offsets(1.0 / 2.54));
    assert_eq!(m.scale, 1.0);
    assert_eq!(inch.scale, crate::units::INCH);
    for (a, b) in cm.clip.skeleton.joints().iter().zip(m.clip.skeleton.joints()) {
        assert!(close(a.offset, b.offset));
    }
    for (a, b) in cm.clip.skeleton.joints().iter().zip(inch.clip.skeleton.joints()) {
        assert!(close(a.offset, b.offset));
    }
}

#[test]
fn heading_option_turns_the_first_frame_forward() {
    // Frame 0 turned 90° about the file's up (y): the performer faces +x, tracker −Y.
    let text = tpose_file(&[frame_line([0.0, 95.0, 0.0], &[("Hips", [0.0, 0.0, 90.0])])], "0.01");
    let as_recorded = parse(&text, "t.bvh").expect("parse");
    let waist = |c: &Clip| sites(c, 0)[Site::Waist.default_index()].rot * Vec3::X;
    assert!(close(waist(&as_recorded), Vec3::NEG_Y), "{}", waist(&as_recorded));
    let opts = ReadOptions::default().with_heading(Heading::FirstFrameForward);
    let turned = parse_with(&text, "t.bvh", opts).expect("parse");
    assert!(close(waist(&turned), Vec3::X), "{}", waist(&turned));
}

#[test]
fn frame_time_zero_needs_an_fps() {
    let text = tpose_file(&[frame_line([0.0, 95.0, 0.0], &[])], "0.0");
    let e = parse(&text, "clip.bvh").unwrap_err();
    assert!(e.is_frame_time_unusable(), "{e}");
    let msg = e.to_string();
    let line = TPOSE.lines().count() + 2;
    assert!(msg.starts_with(&format!("clip.bvh:{line}: Frame Time '0.0'")), "{msg}");
    let info = probe_text(&text, "clip.bvh").expect("probe");
    assert!(!info.frame_time_usable());
    assert_eq!((info.frames, info.channels, info.joints), (1, CHANNELS, 22));
    let clip = parse_with(&text, "clip.bvh", ReadOptions::default().with_fps(100.0)).expect("fps given");
    assert_eq!(clip.fps, 100.0);
}

#[test]
fn frame_time_missing_needs_an_fps() {
    let text = format!("{TPOSE}Frames: 1\n{}\n", frame_line([0.0, 95.0, 0.0], &[]));
    let e = parse(&text, "clip.bvh").unwrap_err();
    assert!(e.is_frame_time_unusable(), "{e}");
    let clip = parse_with(&text, "clip.bvh", ReadOptions::default().with_fps(120.0)).expect("fps given");
    assert_eq!(clip.frames(), 1);
}

fn load_text(text: &str) -> Loaded {
    load_str(text, "t.bvh", ReadOptions::default()).expect("parse")
}

/// The message of a parse error, checked to name `file:line:`.
fn error_at(text: &str, line: usize) -> String {
    let e = parse(text, "bad.bvh").expect_err("must fail");
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("bad.bvh:{line}: ")), "expected line {line}: {msg}");
    assert_eq!(e.line(), Some(line));
    msg
}

#[test]
fn malformed_files_name_file_and_line() {
    let hierarchy_lines = TPOSE.lines().count();
    let ok = two_frames();
    // Fewer frames than announced: the error points past the last line.
    let truncated = ok.replace("Frames: 2", "Frames: 3");
    let total = truncated.lines().count();
    let msg = error_at(&truncated, total + 1);
    assert!(msg.contains("2 of the 3 frames"), "{msg}");
    // A short last line (the file cut mid-frame).
    let cut = &ok[..ok.trim_end().len() - 8];
    let msg = error_at(cut, total);
    assert!(msg.contains("frame 1: expected 54 values"), "{msg}");
    // A bad number in frame 0.
    let bad = ok.replacen(" 95 ", " 9x5 ", 1);
    let msg = error_at(&bad, hierarchy_lines + 3);
    assert!(msg.contains("'9x5'"), "{msg}");
    // An unknown channel.
    let msg = error_at(&ok.replacen("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation", 1), 5);
    assert!(msg.contains("unknown channel 'Wrotation'"), "{msg}");
    // No MOTION section.
    let msg = error_at(TPOSE.trim_end().trim_end_matches("MOTION"), hierarchy_lines);
    assert!(msg.contains("expected 'MOTION', found end of file"), "{msg}");
    // A garbled Frames line.
    let msg = error_at(&ok.replace("Frames: 2", "Frames two"), hierarchy_lines + 1);
    assert!(msg.contains("'Frames: N'"), "{msg}");
    // Missing closing brace: the hierarchy runs into MOTION.
    let unclosed = ok.replacen("}\nMOTION", "MOTION", 1);
    let msg = error_at(&unclosed, hierarchy_lines - 1);
    assert!(msg.contains("found 'MOTION'"), "{msg}");
    // Not a BVH at all.
    let msg = error_at("hello", 1);
    assert!(msg.contains("expected 'HIERARCHY'"), "{msg}");
    // An End Site without an OFFSET: the head's (line 24) is gone, its '}' moves up.
    let msg = error_at(&ok.replacen("            OFFSET 0 20 0\n", "", 1), 24);
    assert!(msg.contains("OFFSET in 'Head_end'"), "{msg}");
    // More frame lines than announced.
    let extra = ok.replace("Frames: 2", "Frames: 1");
    let msg = error_at(&extra, hierarchy_lines + 4);
    assert!(msg.contains("more frame lines"), "{msg}");
    // Frames: 0.
    error_at(&ok.replace("Frames: 2", "Frames: 0"), hierarchy_lines + 1);
}

#[test]
fn file_errors_name_the_path() {
    let e = read("/nonexistent/dir/x.bvh").unwrap_err();
    assert!(matches!(e, MocapError::Io { .. }));
    assert!(e.to_string().starts_with("/nonexistent/dir/x.bvh: "), "{e}");
}

fn assert_same_clip(a: &Clip, b: &Clip) {
    assert_eq!(a.frames(), b.frames());
    assert!((a.fps - b.fps).abs() < 1e-3 * a.fps, "{} vs {}", a.fps, b.fps);
    assert_eq!(a.skeleton.len(), b.skeleton.len());
    for (x, y) in a.skeleton.joints().iter().zip(b.skeleton.joints()) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.parent, y.parent);
        assert!((x.offset - y.offset).length() < 1e-5, "{}: {} vs {}", x.name, x.offset, y.offset);
    }
    for (x, y) in a.root.iter().zip(&b.root) {
        assert!((*x - *y).length() < 1e-5, "{x} vs {y}");
    }
    for (i, (x, y)) in a.local.iter().zip(&b.local).enumerate() {
        assert!(x.dot(*y).abs() > 1.0 - 1e-6, "local {i}: {x} vs {y}");
    }
}

fn written(clip: &Clip) -> String {
    let mut buf = Vec::new();
    write(clip, &mut buf).expect("write");
    String::from_utf8(buf).expect("utf-8")
}

#[test]
fn write_then_read_gives_the_same_clip() {
    // Realistic motion: the root turns about the vertical and tilts a little, limbs swing.
    let mut frames = Vec::new();
    for k in 0..40 {
        let a = k as f32 * 9.0;
        frames.push(frame_line(
            [k as f32 * 1.5, 95.0 + (a.to_radians()).sin() * 3.0, -(k as f32)],
            &[
                ("Hips", [5.0, -8.0, a]),
                ("RightArm", [a - 170.0, 30.0, -60.0]),
                ("LeftForeArm", [-a, 89.9, 10.0]),
                ("RightUpLeg", [10.0, -a / 2.0, 0.0]),
                ("Head", [0.0, 45.0, -a]),
            ],
        ));
    }
    let original = parse(&tpose_file(&frames, "0.01"), "t.bvh").expect("parse");
    let text = written(&original);
    let back = load_text(&text);
    assert_eq!(back.axes, crate::mocap::FileAxes::STANDARD);
    assert_eq!(back.scale, 0.01);
    assert_same_clip(&original, &back.clip);
    // End sites stay end sites.
    assert_eq!(text.matches("End Site").count(), 5);
    assert_eq!(written(&back.clip).matches("End Site").count(), 5);
}

#[test]
fn suit_clip_written_reads_back_as_standard() {
    let suit = parse(&suit_file(), "s.bvh").expect("parse");
    let back = load_text(&written(&suit));
    assert_eq!(back.axes, crate::mocap::FileAxes::STANDARD);
    assert_same_clip(&suit, &back.clip);
}

#[test]
fn writer_refuses_unreadable_clips() {
    let mut clip = parse(&two_frames(), "t.bvh").expect("parse");
    clip.fps = 0.0;
    assert!(write(&clip, &mut Vec::new()).is_err());
    clip.fps = 30.0;
    clip.root.clear();
    clip.local.clear();
    assert!(write(&clip, &mut Vec::new()).is_err());
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    fn angle() -> impl Strategy<Value = f32> {
        -180.0f32..180.0
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Any rotations at all (even upside down) survive a write and a read with the
        /// writer's own axes and units.
        #[test]
        fn any_clip_round_trips(
            rots in proptest::collection::vec((angle(), angle(), angle()), 17 * 3),
            root in proptest::collection::vec((-500.0f32..500.0, -500.0f32..500.0, -500.0f32..500.0), 3),
        ) {
            let frames: Vec<String> = (0..3)
                .map(|k| {
                    let r: Vec<(&str, [f32; 3])> = MOVING
                        .iter()
                        .enumerate()
                        .map(|(j, n)| { let (a, b, c) = rots[k * 17 + j]; (*n, [a, b, c]) })
                        .collect();
                    frame_line([root[k].0, root[k].1, root[k].2], &r)
                })
                .collect();
            let original = parse_with(&tpose_file(&frames, "0.008333"), "p.bvh", ReadOptions::standard_writer()).expect("parse");
            let back = parse_with(&written(&original), "w.bvh", ReadOptions::standard_writer()).expect("read back");
            assert_same_clip(&original, &back);
            // The FK agrees too (global poses, not just locals).
            let mut a = vec![Pose::IDENTITY; original.skeleton.len()];
            let mut b = a.clone();
            for k in 0..3 {
                original.forward(k, &mut a);
                back.forward(k, &mut b);
                for (p, q) in a.iter().zip(&b) {
                    prop_assert!((p.pos - q.pos).length() < 1e-4);
                }
            }
        }
    }

    #[test]
    fn euler_convention_is_rz_ry_rx() {
        let q = Quat::from_euler(EulerRot::ZYX, 0.3, -0.2, 0.1);
        let r = Quat::from_rotation_z(0.3) * Quat::from_rotation_y(-0.2) * Quat::from_rotation_x(0.1);
        assert!(q.abs_diff_eq(r, 1e-6));
    }
}

#[test]
fn no_prefix_or_garbling_panics() {
    // Every prefix of a valid file, and the file with each line doubled or dropped, gives
    // a clip or an error, never a panic.
    let text = two_frames();
    for cut in (0..text.len()).filter(|&c| text.is_char_boundary(c)) {
        let _ = parse_with(&text[..cut], "p.bvh", ReadOptions::default().with_fps(30.0));
    }
    let lines: Vec<&str> = text.lines().collect();
    for k in 0..lines.len() {
        let mut dropped = lines.clone();
        dropped.remove(k);
        let _ = parse(&dropped.join("\n"), "d.bvh");
        let mut doubled = lines.clone();
        doubled.insert(k, lines[k]);
        let _ = parse(&doubled.join("\n"), "d.bvh");
    }
    for junk in
        ["HIERARCHY\nROOT ÿ\n{\nOFFSET 1 2 3\nCHANNELS 1 ÿposition\n}", "HIERARCHY\nROOT a\n{\nOFFSET 1e39 0 0\n}"]
    {
        assert!(parse(junk, "j.bvh").is_err());
    }
}

/// Broken files (issue 11, fuzzing): refused with an error that names the file, or read
/// and played at the sites as an import would, never a panic.
mod fuzz {
    use super::*;
    use crate::mocap::mutate::{self, play};
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
        #[test]
        fn broken_bvh_is_refused_or_read(edits in mutate::edits(), heading in any::<bool>()) {
            let text = mutate::apply(&two_frames(), &edits);
            let _ = probe_text(&text, "f.bvh");
            let opts = ReadOptions::default().with_heading(if heading { Heading::FirstFrameForward } else { Heading::AsRecorded });
            match parse_with(&text, "f.bvh", opts) {
                Ok(clip) => play(clip),
                Err(e) => prop_assert!(e.to_string().starts_with("f.bvh"), "{e}"),
            }
        }
    }
}
