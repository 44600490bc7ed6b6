//! ASF/AMC tests on a small hand-written skeleton with CMU's bone names.

use super::*;
use crate::frame::Pose;
use crate::mocap::rig::Profile;
use crate::mocap::{Basis, SiteRig};
use crate::site::Site;
use glam::Vec3;

/// Units: lengths are inches × 0.45, as CMU's. A T-pose: the spine straight up from the
/// root, arms along ∓x, legs down from hip joints at ∓2, feet pointing forward (+z).
/// The arms' own frames are turned 90° about z (`axis 0 0 ±90`), so their `rx` swings them
/// about the world's y axis.
const ASF: &str = "# a test skeleton
:version 1.10
:name test
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
  free text: even with colons
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lhipjoint
     direction 1 0 0
     length 2
     axis 0 0 0  XYZ
  end
  begin
     id 2
     name lfemur
     direction 0 -1 0
     length 7
     axis 0 0 0 XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     name ltibia
     direction 0 -1 0
     length 7
     axis 0 0 0 XYZ
    dof rx
  end
  begin
     name lfoot
     direction 0 0 1
     length 2
     axis 0 0 0 XYZ
    dof rx rz
  end
  begin
     name rhipjoint
     direction -1 0 0
     length 2
     axis 0 0 0 XYZ
  end
  begin
     name rfemur
     direction 0 -1 0
     length 7
     axis 0 0 0 XYZ
    dof rx ry rz
  end
  begin
     name rtibia
     direction 0 -1 0
     length 7
     axis 0 0 0 XYZ
    dof rx
  end
  begin
     name rfoot
     direction 0 0 1
     length 2
     axis 0 0 0 XYZ
    dof rx rz
  end
  begin
     name lowerback
     direction 0 1 0
     length 4
     axis 0 0 0 XYZ
    dof rx ry rz
  end
  begin
     name thorax
     direction 0 1 0
     length 4
     axis 0 0 0 XYZ
    dof rx ry rz
  end
  begin
     name head
     direction 0 1 0
     length 3
     axis 0 0 0 XYZ
    dof rx ry rz
  end
  begin
     name rhumerus
     direction -1 0 0
     length 5
     axis 0 0 90 XYZ
    dof rx ry rz
  end
  begin
     name rradius
     direction -1 0 0
     length 4
     axis 0 0 90 XYZ
    dof rx
  end
  begin
     name rwrist
     direction -1 0 0
     length 1
     axis 0 0 90 XYZ
    dof ry
  end
  begin
     name rhand
     direction -1 0 0
     length 1
     axis 0 0 90 XYZ
    dof rx rz
  end
  begin
     name lhumerus
     direction 1 0 0
     length 5
     axis 0 0 -90 XYZ
    dof rx ry rz
  end
  begin
     name lradius
     direction 1 0 0
     length 4
     axis 0 0 -90 XYZ
    dof rx
  end
  begin
     name lwrist
     direction 1 0 0
     length 1
     axis 0 0 -90 XYZ
    dof ry
  end
  begin
     name lhand
     direction 1 0 0
     length 1
     axis 0 0 -90 XYZ
    dof rx rz
  end
:hierarchy
  begin
    root lhipjoint rhipjoint lowerback
    lhipjoint lfemur
    lfemur ltibia
    ltibia lfoot
    rhipjoint rfemur
    rfemur rtibia
    rtibia rfoot
    lowerback thorax
    thorax head rhumerus lhumerus
    rhumerus rradius
    rradius rwrist
    rwrist rhand
    lhumerus lradius
    lradius lwrist
    lwrist lhand
  end
";

/// Bones with dof, in a frame's order, with their value counts.
const MOVING: [(&str, usize); 18] = [
    ("root", 6),
    ("lowerback", 3),
    ("thorax", 3),
    ("head", 3),
    ("rhumerus", 3),
    ("rradius", 1),
    ("rwrist", 1),
    ("rhand", 2),
    ("lhumerus", 3),
    ("lradius", 1),
    ("lwrist", 1),
    ("lhand", 2),
    ("rfemur", 3),
    ("rtibia", 1),
    ("rfoot", 2),
    ("lfemur", 3),
    ("ltibia", 1),
    ("lfoot", 2),
];

/// One AMC frame: zeros except the root at `root` (TX TY TZ) and the given bone lines.
fn amc_frame(number: usize, root: [f32; 3], set: &[(&str, &str)]) -> String {
    let mut s = format!("{number}\n");
    for (bone, n) in MOVING {
        let values = match set.iter().find(|(b, _)| *b == bone) {
            Some((_, v)) => v.to_string(),
            None if bone == "root" => format!("{} {} {} 0 0 0", root[0], root[1], root[2]),
            None => vec!["0"; n].join(" "),
        };
        s.push_str(&format!("{bone} {values}\n"));
    }
    s
}

fn amc(frames: &[String]) -> String {
    format!("# test motion\n:FULLY-SPECIFIED\n:DEGREES\n{}", frames.concat())
}

/// Frame 1: the T-pose with the root 17 units up. Frame 2: 10 units forward, the right
/// upper arm swung by rx = 90°.
fn two_frames() -> String {
    amc(&[amc_frame(1, [0.0, 17.0, 0.0], &[]), amc_frame(2, [0.0, 17.0, 10.0], &[("rhumerus", "90 0 0")])])
}

/// Metres per unit.
const U: f32 = 0.0254 / 0.45;

fn sites(clip: &Clip, frame: usize) -> [Pose; 15] {
    let rig = SiteRig::detect(&clip.skeleton).expect("rig");
    assert_eq!(rig.profile(), Profile::CmuAsf);
    let mut scratch = rig.scratch();
    let mut out = [Pose::IDENTITY; 15];
    rig.poses(clip, frame, &mut scratch, &mut out);
    out
}

fn at(out: &[Pose; 15], s: Site) -> Vec3 {
    out[s.default_index()].pos
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-5
}

#[test]
fn tpose_sites_are_in_the_tracker_frame() {
    let clip = parse(ASF, "t.asf", &two_frames(), "t.amc").expect("parse");
    assert_eq!(clip.frames(), 2);
    assert_eq!(clip.fps, CMU_FPS);
    // Joints: 19 bones + root, and an end joint for each of the 5 leaves.
    assert_eq!(clip.skeleton.len(), 25);
    let s = sites(&clip, 0);
    let expect = [
        (Site::Waist, Vec3::new(0.0, 0.0, -17.0)),
        (Site::Chest, Vec3::new(0.0, 0.0, -23.0)),
        (Site::Head, Vec3::new(0.0, 0.0, -26.5)),
        (Site::RightUpperArm, Vec3::new(0.0, 2.5, -25.0)),
        (Site::RightForearm, Vec3::new(0.0, 7.5, -25.0)),
        (Site::RightHand, Vec3::new(0.0, 10.0, -25.0)),
        (Site::LeftHand, Vec3::new(0.0, -10.0, -25.0)),
        (Site::RightThigh, Vec3::new(0.0, 2.0, -13.5)),
        (Site::RightShin, Vec3::new(0.0, 2.0, -6.5)),
        (Site::RightFoot, Vec3::new(0.0, 2.0, -3.0)),
        (Site::LeftFoot, Vec3::new(0.0, -2.0, -3.0)),
    ];
    for (site, p) in expect {
        assert!(close(at(&s, site), p * U), "{site}: {} vs {}", at(&s, site), p * U);
    }
    // The foot's end (toe) lies forward of the ankle.
    let mut joints = vec![Pose::IDENTITY; clip.skeleton.len()];
    clip.forward(0, &mut joints);
    let toe = clip.skeleton.find("rfoot_end").expect("end joint");
    assert!(close(joints[toe].pos, Vec3::new(2.0, 2.0, -3.0) * U));
}

#[test]
fn dof_rotations_turn_about_the_bone_axis_frame() {
    // rx of the right humerus is about C·x = world y (C = Rz(90°)): the arm swings from the
    // right (+Y) to the front (+X). Without C it would not move; with C⁻¹·M·C it would
    // swing backwards.
    let clip = parse(ASF, "t.asf", &two_frames(), "t.amc").expect("parse");
    let s = sites(&clip, 1);
    assert!(close(at(&s, Site::Waist), Vec3::new(10.0, 0.0, -17.0) * U));
    assert!(close(at(&s, Site::RightHand), Vec3::new(20.0, 0.0, -25.0) * U), "{}", at(&s, Site::RightHand));
    assert!(close(at(&s, Site::RightUpperArm), Vec3::new(12.5, 0.0, -25.0) * U));
    // The arm's segment rotation takes its rest direction (+Y) to forward (+X).
    let rot = s[Site::RightUpperArm.default_index()].rot;
    assert!(close(rot * Vec3::Y, Vec3::X), "{}", rot * Vec3::Y);
    // The left arm did not move.
    assert!(close(at(&s, Site::LeftHand), Vec3::new(10.0, -10.0, -25.0) * U));
}

#[test]
fn dof_values_apply_in_dof_order() {
    // lfoot has `dof rx rz`: M = Rz·Rx (rx first). C is the identity.
    let motion = amc(&[amc_frame(1, [0.0, 17.0, 0.0], &[("lfoot", "30 40")])]);
    let clip = parse(ASF, "t.asf", &motion, "t.amc").expect("parse");
    let foot = clip.skeleton.find("lfoot").expect("lfoot");
    let m = Quat::from_rotation_z(40f32.to_radians()) * Quat::from_rotation_x(30f32.to_radians());
    let a = Basis::Y_UP.to_tracker();
    let expected = a * m * a.inverse();
    assert!(clip.local_of(0)[foot].abs_diff_eq(expected, 1e-5));
}

#[test]
fn radians_and_a_length_override() {
    let motion = two_frames().replace(":DEGREES", ":RADIANS").replace("rhumerus 90 0 0", "rhumerus 1.5707964 0 0");
    let opts = ReadOptions::default().with_scale(0.01).with_fps(60.0);
    let clip = parse_with(ASF, "t.asf", &motion, "t.amc", opts).expect("parse");
    assert_eq!(clip.fps, 60.0);
    let s = sites(&clip, 1);
    assert!(close(at(&s, Site::RightHand), Vec3::new(20.0, 0.0, -25.0) * 0.01));
}

#[test]
fn one_asf_serves_several_amcs() {
    let skel = AsfSkeleton::parse(ASF, "t.asf", ReadOptions::default()).expect("asf");
    let a = skel.parse_amc(&two_frames(), "a.amc", ReadOptions::default()).expect("a");
    let b = skel.parse_amc(&amc(&[amc_frame(1, [0.0, 17.0, 0.0], &[])]), "b.amc", ReadOptions::default()).expect("b");
    assert_eq!(a.skeleton, b.skeleton);
    assert_eq!(b.frames(), 1);
}

#[test]
fn not_fully_specified_holds_missing_bones() {
    let frame2 = "2\nroot 0 17 10 0 0 0\n";
    let motion = format!(":DEGREES\n{}{frame2}", amc_frame(1, [0.0, 17.0, 0.0], &[("rhumerus", "90 0 0")]));
    let clip = parse(ASF, "t.asf", &motion, "t.amc").expect("parse");
    let h = clip.skeleton.find("rhumerus").expect("rhumerus");
    assert_eq!(clip.local_of(1)[h], clip.local_of(0)[h]);
}

/// The message of an error, checked to name `file:line:`.
fn error_at(result: Result<Clip, MocapError>, file: &str, line: usize) -> String {
    let e = result.expect_err("must fail");
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("{file}:{line}: ")), "expected {file}:{line}: {msg}");
    msg
}

fn amc_error(motion: &str, line: usize) -> String {
    error_at(parse(ASF, "t.asf", motion, "t.amc"), "t.amc", line)
}

fn asf_error(asf: &str, line: usize) -> String {
    error_at(parse(asf, "t.asf", &two_frames(), "t.amc"), "t.asf", line)
}

#[test]
fn malformed_amc_names_file_and_line() {
    let ok = two_frames();
    let lines = ok.lines().count();
    // Header is 3 lines, frame 1's number on line 4, its root on 5, lowerback on 6.
    let msg = amc_error(&ok.replacen("lowerback 0 0 0", "lowerback 0 zero 0", 1), 6);
    assert!(msg.contains("'zero'"), "{msg}");
    let msg = amc_error(&ok.replacen("rradius 0", "rradius 0 0", 1), 10);
    assert!(msg.contains("expected 1 values, found 2"), "{msg}");
    let msg = amc_error(&ok.replacen("lowerback 0 0 0", "lowback 0 0 0", 1), 6);
    assert!(msg.contains("bone 'lowback' is not defined"), "{msg}");
    // Truncated: the last frame lacks its last bones.
    let cut: String = ok.lines().take(lines - 3).map(|l| format!("{l}\n")).collect();
    let msg = amc_error(&cut, lines - 2);
    assert!(msg.contains("bone 'lfemur' in frame 2") && msg.contains("end of file"), "{msg}");
    // A short last line.
    let short = ok.trim_end().trim_end_matches(" 0").to_string();
    let msg = amc_error(&short, lines);
    assert!(msg.contains("lfoot"), "{msg}");
    // Frame numbers out of sequence.
    let msg = amc_error(&ok.replacen("\n2\n", "\n3\n", 1), 23);
    assert!(msg.contains("expected frame 2, found frame 3"), "{msg}");
    // A bone line before any frame number.
    let msg = amc_error(":FULLY-SPECIFIED\nroot 0 0 0 0 0 0\n", 2);
    assert!(msg.contains("expected a frame number"), "{msg}");
    // No frames at all.
    let msg = amc_error(":FULLY-SPECIFIED\n:DEGREES\n", 3);
    assert!(msg.contains("missing frames"), "{msg}");
    // A bone twice in one frame.
    amc_error(&ok.replacen("thorax 0 0 0\n", "thorax 0 0 0\nthorax 0 0 0\n", 1), 8);
}

fn asf_line(pattern: &str) -> usize {
    ASF.lines().position(|l| l.contains(pattern)).expect("pattern") + 1
}

#[test]
fn malformed_asf_names_file_and_line() {
    let hierarchy = asf_line(":hierarchy");
    let end = ASF.lines().count() + 1;
    let msg = asf_error(&ASF[..ASF.find(":hierarchy").expect("section")], hierarchy);
    assert!(msg.contains("missing section :hierarchy"), "{msg}");
    let msg = asf_error(&ASF.replace(":bonedata", ":bonesdata"), end);
    assert!(msg.contains("missing section :bonedata"), "{msg}");
    let msg = asf_error(&ASF.replacen("direction 0 -1 0", "direction 0 -1 O", 1), asf_line("direction 0 -1 0"));
    assert!(msg.contains("'O'"), "{msg}");
    let msg = asf_error(&ASF.replacen("     length 7\n", "", 1), asf_line("name lfemur") + 7);
    assert!(msg.contains("'length' in the bone begun at line"), "{msg}");
    let msg = asf_error(&ASF.replace("ltibia lfoot", "ltibia lfeet"), asf_line("ltibia lfoot"));
    assert!(msg.contains("bone 'lfeet' is not defined"), "{msg}");
    let msg = asf_error(&ASF.replacen("axis 0 0 90 XYZ", "axis 0 0 90 XXY", 1), asf_line("axis 0 0 90 XYZ"));
    assert!(msg.contains("axis order"), "{msg}");
    let msg = asf_error(&ASF.replace("name rradius", "name rhumerus"), asf_line("name rradius") - 1);
    assert!(msg.contains("defined twice"), "{msg}");
    let msg = asf_error(&ASF.replace("    rwrist rhand\n", ""), asf_line("name rhand") - 1);
    assert!(msg.contains("not attached"), "{msg}");
    let msg = asf_error(&ASF.replace("    lwrist lhand\n  end\n", "    lwrist lhand\n"), end - 1);
    assert!(msg.contains("expected 'end' of :hierarchy"), "{msg}");
    let msg = asf_error(&ASF.replace("angle deg", "angle grad"), asf_line("angle deg"));
    assert!(msg.contains("deg or rad"), "{msg}");
}

#[test]
fn file_errors_name_the_path() {
    let e = read("/nonexistent/135.asf", "/nonexistent/135_01.amc").unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/135.asf: "), "{e}");
}

#[test]
fn no_prefix_panics() {
    for cut in (0..ASF.len()).step_by(7) {
        let _ = parse(&ASF[..cut], "p.asf", &two_frames(), "t.amc");
    }
    let motion = two_frames();
    for cut in 0..motion.len() {
        let _ = parse(ASF, "t.asf", &motion[..cut], "p.amc");
    }
    let huge = motion.replacen("\n2\n", "\n9223372036854775807\n", 1);
    assert!(parse(ASF, "t.asf", &huge, "h.amc").is_err());
}

/// Broken skeletons and motions (issue 11, fuzzing): refused with an error that names the
/// file, or read and played at the sites as an import would, never a panic.
mod fuzz {
    use super::*;
    use crate::mocap::mutate::{self, play};
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
        #[test]
        fn broken_asf_or_amc_is_refused_or_read(asf_edits in mutate::edits(), amc_edits in mutate::edits(), which in 0u8..3) {
            let asf = if which != 1 { mutate::apply(ASF, &asf_edits) } else { ASF.to_string() };
            let amc = if which != 0 { mutate::apply(&two_frames(), &amc_edits) } else { two_frames() };
            match parse(&asf, "f.asf", &amc, "f.amc") {
                Ok(clip) => play(clip),
                Err(e) => {
                    let e = e.to_string();
                    prop_assert!(e.starts_with("f.asf") || e.starts_with("f.amc"), "{}", e);
                }
            }
        }
    }
}
