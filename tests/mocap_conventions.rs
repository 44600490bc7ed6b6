//! Small hand-made BVH files in the joint names and tree shapes of other tools (Biovision,
//! Mixamo, MotionBuilder HumanIK, Unreal, Blender rigify, 3ds Max Biped, a Maya-style game
//! rig), the same file in every byte form exporters write (BOM, CRLF, CR, Latin-1 names, …),
//! and bad input. Each convention must read, place the 15 sites on the joints a person would
//! pick, stand in its rest pose in the tracker frame (+Z down, right at +Y) and import as a
//! recording; bad input must be an error naming the file and the problem, never a panic.

use buyofu::frame::Pose;
use buyofu::mocap::{bvh, ReadOptions, SiteRig};
use buyofu::recording;
use buyofu::site::Site;
use glam::{EulerRot, Quat, Vec3};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------
// Building BVH text

/// One joint of a figure: its name, its parent's name ("" for the root), its OFFSET (file
/// units and axes) and its channel count: 0 for an End Site, 3 (`Zrotation Xrotation
/// Yrotation`) or 6 (`Xposition Yposition Zposition Zrotation Xrotation Yrotation`).
#[derive(Clone, Debug)]
struct Row {
    name: String,
    parent: String,
    offset: [f32; 3],
    channels: usize,
}

/// A figure: rows in any order where parents come first.
#[derive(Clone, Debug, Default)]
struct Fig {
    rows: Vec<Row>,
}

impl Fig {
    fn root(name: &str, offset: [f32; 3]) -> Fig {
        Fig { rows: vec![Row { name: name.into(), parent: String::new(), offset, channels: 6 }] }
    }

    fn add(&mut self, name: &str, parent: &str, offset: [f32; 3], channels: usize) -> &mut Fig {
        assert!(self.rows.iter().any(|r| r.name == parent), "{name}: parent {parent} first");
        self.rows.push(Row { name: name.into(), parent: parent.into(), offset, channels });
        self
    }

    /// A joint with three rotation channels.
    fn j(&mut self, name: &str, parent: &str, offset: [f32; 3]) -> &mut Fig {
        self.add(name, parent, offset, 3)
    }

    /// A joint with six channels.
    fn j6(&mut self, name: &str, parent: &str, offset: [f32; 3]) -> &mut Fig {
        self.add(name, parent, offset, 6)
    }

    /// An End Site below `parent` (the reader names it `<parent>_end`).
    fn end(&mut self, parent: &str, offset: [f32; 3]) -> &mut Fig {
        let name = format!("{parent}_end");
        self.add(&name, parent, offset, 0)
    }

    /// Rows in the depth-first order of the written file (the reader's joint order).
    fn dfs(&self) -> Vec<usize> {
        fn walk(f: &Fig, i: usize, out: &mut Vec<usize>) {
            out.push(i);
            for (k, r) in f.rows.iter().enumerate() {
                if r.parent == f.rows[i].name && !f.rows[i].name.is_empty() && k != i {
                    walk(f, k, out);
                }
            }
        }
        let mut out = Vec::new();
        walk(self, 0, &mut out);
        out
    }

    /// The BVH text; `values(frame, row)` gives a row's channel values in channel order.
    fn bvh(&self, frames: usize, frame_time: &str, values: impl Fn(usize, usize) -> Vec<f32>) -> String {
        let mut s = String::from("HIERARCHY\n");
        self.write_joint(0, 0, &mut s);
        s.push_str(&format!("MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n"));
        let order = self.dfs();
        for k in 0..frames {
            let mut line = Vec::new();
            for &i in &order {
                let v = values(k, i);
                assert_eq!(v.len(), self.rows[i].channels, "{}", self.rows[i].name);
                line.extend(v.iter().map(|x| format!("{x:.6}")));
            }
            s.push_str(&line.join(" "));
            s.push('\n');
        }
        s
    }

    fn write_joint(&self, i: usize, depth: usize, s: &mut String) {
        let pad = "  ".repeat(depth);
        let r = &self.rows[i];
        let [x, y, z] = r.offset;
        match (depth, r.channels) {
            (0, _) => s.push_str(&format!("{pad}ROOT {}\n", r.name)),
            (_, 0) => s.push_str(&format!("{pad}End Site\n")),
            _ => s.push_str(&format!("{pad}JOINT {}\n", r.name)),
        }
        s.push_str(&format!("{pad}{{\n{pad}  OFFSET {x:.6} {y:.6} {z:.6}\n"));
        match r.channels {
            6 => {
                s.push_str(&format!("{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"))
            }
            3 => s.push_str(&format!("{pad}  CHANNELS 3 Zrotation Xrotation Yrotation\n")),
            _ => {}
        }
        for (k, c) in self.rows.iter().enumerate() {
            if c.parent == r.name && r.channels != 0 {
                self.write_joint(k, depth + 1, s);
            }
        }
        s.push_str(&format!("{pad}}}\n"));
    }

    /// A plain motion: the root walks along `forward` from `lift` (its translation channels),
    /// every joint turns a few degrees back and forth; six-channel joints below the root keep
    /// their offset as their position (bobbing 0.3 units along the file's y).
    fn wobble(&self, lift: [f32; 3], forward: Vec3) -> impl Fn(usize, usize) -> Vec<f32> + '_ {
        move |k, i| {
            let r = &self.rows[i];
            let kf = k as f32;
            let rot = (0..3).map(|c| 3.0 * (1.3 * i as f32 + 0.7 * kf + 2.1 * c as f32).sin());
            match (i, r.channels) {
                (_, 0) => Vec::new(),
                (0, _) => {
                    let p = Vec3::from_array(lift) + forward * 2.0 * kf;
                    p.to_array().into_iter().chain(rot).collect()
                }
                (_, 6) => {
                    let mut p = r.offset;
                    p[1] += 0.3 * kf.sin();
                    p.into_iter().chain(rot).collect()
                }
                _ => rot.collect(),
            }
        }
    }
}

/// Mirrors a left-side offset to the right for a file whose left is `left` (unit axis).
fn mirror(o: [f32; 3], left: Vec3) -> [f32; 3] {
    let v = Vec3::from_array(o);
    (v - 2.0 * left * v.dot(left)).to_array()
}

/// Adds a limb twice: rows `(left name, right name, parent-left, parent-right, offset of
/// the left side, channels)`; the right side's offset is the left's mirrored.
/// (left name, right name, left parent, right parent, left offset, channels).
type Pair<'a> = (&'a str, &'a str, &'a str, &'a str, [f32; 3], usize);

fn sides(f: &mut Fig, left: Vec3, rows: &[Pair]) {
    for &(l, r, pl, pr, o, ch) in rows {
        f.add(l, pl, o, ch);
        f.add(r, pr, mirror(o, left), ch);
    }
}

// ---------------------------------------------------------------------------------------
// Checking a convention

/// What a person would pick on a convention's skeleton.
struct Expect {
    waist: &'static str,
    head: &'static str,
    chest: &'static str,
    right_upper_arm: &'static str,
    right_forearm: &'static str,
    right_hand: &'static str,
    left_hand: &'static str,
    right_thigh: &'static str,
    right_shin: &'static str,
    right_foot: &'static str,
    left_foot: &'static str,
    rebased: bool,
}

fn at(out: &[Pose; 15], s: Site) -> Vec3 {
    out[s.default_index()].pos
}

/// The sites of `out` stand: head above the waist above both feet (+Z is down), the right
/// side at +Y, of human size.
fn stands(what: &str, out: &[Pose; 15]) {
    let (head, waist) = (at(out, Site::Head).z, at(out, Site::Waist).z);
    for foot in [Site::RightFoot, Site::LeftFoot] {
        let f = at(out, foot).z;
        assert!(waist < f - 0.6, "{what}: waist {waist} not above {foot} {f}");
    }
    assert!(head < waist - 0.4, "{what}: head {head} not above the waist {waist}");
    assert!(at(out, Site::Chest).z < waist && at(out, Site::Chest).z > head, "{what}: chest not between");
    assert!(at(out, Site::RightHand).y > at(out, Site::LeftHand).y + 1.0, "{what}: right hand not at +Y");
    assert!(at(out, Site::RightThigh).y > at(out, Site::LeftThigh).y + 0.1, "{what}: right thigh not at +Y");
    assert!(at(out, Site::RightFoot).y > at(out, Site::LeftFoot).y + 0.1, "{what}: right foot not at +Y");
    assert!(at(out, Site::RightUpperArm).y > at(out, Site::Waist).y, "{what}: right upper arm not at +Y");
}

/// Writes `text` as `dir/file`, reads it and checks it against `e`; returns the load.
fn check(dir: &Path, file: &str, text: &str, frames: usize, e: &Expect) -> bvh::Loaded {
    let path = dir.join(file);
    std::fs::write(&path, text).expect("write");
    let loaded = bvh::load(&path, ReadOptions::default()).unwrap_or_else(|err| panic!("{file}: {err}"));
    assert_eq!(loaded.rebased_on.is_some(), e.rebased, "{file}: rebased {:?}", loaded.rebased_on);
    assert_eq!(loaded.scale, 0.01, "{file}: centimetres");
    let clip = &loaded.clip;
    assert_eq!(clip.frames(), frames, "{file}");
    assert_eq!(clip.fps, 30.0, "{file}");
    let s = &clip.skeleton;
    let rig = SiteRig::detect(s).unwrap_or_else(|err| panic!("{file}: {err}"));
    let name = |site: Site| s.joints()[rig.spec(site).from].name.as_str();
    let want = [
        (Site::Waist, e.waist),
        (Site::Head, e.head),
        (Site::Chest, e.chest),
        (Site::RightUpperArm, e.right_upper_arm),
        (Site::RightForearm, e.right_forearm),
        (Site::RightHand, e.right_hand),
        (Site::LeftHand, e.left_hand),
        (Site::RightThigh, e.right_thigh),
        (Site::RightShin, e.right_shin),
        (Site::RightFoot, e.right_foot),
        (Site::LeftFoot, e.left_foot),
    ];
    for (site, joint) in want {
        assert_eq!(name(site), joint, "{file}: {site}");
    }
    // The waist is on the pelvis, which is the clip's root (a ground root is gone).
    assert_eq!(rig.spec(Site::Waist).from, 0, "{file}: waist not at the root");

    let mut joints = rig.scratch();
    let mut out = [Pose::IDENTITY; 15];
    s.rest_pose(&mut joints);
    rig.poses_from_joints(&joints, &mut out);
    stands(&format!("{file}: rest pose"), &out);
    // Toes (when there are any) point forward in the rest pose.
    for foot in [Site::RightFoot, Site::LeftFoot] {
        let f = rig.spec(foot).from;
        if let Some(toe) = s.children(f).next() {
            assert!(joints[toe].pos.x > joints[f].pos.x + 0.03, "{file}: {foot}: toes not forward");
        }
    }
    for k in 0..clip.frames() {
        rig.poses(clip, k, &mut joints, &mut out);
        assert!(out.iter().all(|p| p.pos.is_finite() && p.rot.is_finite()), "{file}:{k}: not finite");
        let (head, waist) = (at(&out, Site::Head).z, at(&out, Site::Waist).z);
        assert!(head < waist - 0.4 && waist < at(&out, Site::RightFoot).z - 0.6, "{file}: frame {k} does not stand");
    }
    let rec = recording::from_clip(clip.clone(), &path, 30.0).unwrap_or_else(|err| panic!("{file}: {err}"));
    assert!(!rec.frames.is_empty(), "{file}: no recording frames");
    loaded
}

/// y-up files face +z with the left side at +x (standard BVH).
const Y_UP_LEFT: Vec3 = Vec3::X;
const Y_UP_FORWARD: Vec3 = Vec3::Z;

// ---------------------------------------------------------------------------------------
// The conventions

fn biovision() -> Fig {
    let mut f = Fig::root("Hips", [0.0; 3]);
    f.j("Chest", "Hips", [0.0, 12.0, 0.0]).j("Neck", "Chest", [0.0, 40.0, 0.0]).j("Head", "Neck", [0.0, 8.0, 0.0]);
    f.end("Head", [0.0, 18.0, 0.0]);
    sides(
        &mut f,
        Y_UP_LEFT,
        &[
            ("LeftCollar", "RightCollar", "Chest", "Chest", [3.0, 36.0, 0.0], 3),
            ("LeftUpArm", "RightUpArm", "LeftCollar", "RightCollar", [14.0, 0.0, 0.0], 3),
            ("LeftLowArm", "RightLowArm", "LeftUpArm", "RightUpArm", [28.0, 0.0, 0.0], 3),
            ("LeftHand", "RightHand", "LeftLowArm", "RightLowArm", [26.0, 0.0, 0.0], 3),
            ("LeftHand_end", "RightHand_end", "LeftHand", "RightHand", [8.0, 0.0, 0.0], 0),
            ("LeftUpLeg", "RightUpLeg", "Hips", "Hips", [9.0, 0.0, 0.0], 3),
            ("LeftLowLeg", "RightLowLeg", "LeftUpLeg", "RightUpLeg", [0.0, -45.0, 0.0], 3),
            ("LeftFoot", "RightFoot", "LeftLowLeg", "RightLowLeg", [0.0, -42.0, 0.0], 3),
            ("LeftFoot_end", "RightFoot_end", "LeftFoot", "RightFoot", [0.0, -6.0, 12.0], 0),
        ],
    );
    f
}

#[test]
fn biovision_classic_names() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let f = biovision();
    let text = f.bvh(4, "0.0333333", f.wobble([0.0, 95.0, 0.0], Y_UP_FORWARD));
    let e = Expect {
        waist: "Hips",
        head: "Head",
        chest: "Chest",
        right_upper_arm: "RightUpArm",
        right_forearm: "RightLowArm",
        right_hand: "RightHand",
        left_hand: "LeftHand",
        right_thigh: "RightUpLeg",
        right_shin: "RightLowLeg",
        right_foot: "RightFoot",
        left_foot: "LeftFoot",
        rebased: false,
    };
    check(tmp.path(), "biovision.bvh", &text, 4, &e);
}

#[test]
fn mixamo_names() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let m = |s: &str| format!("mixamorig:{s}");
    let mut f = Fig::root(&m("Hips"), [0.0; 3]);
    f.j(&m("Spine"), &m("Hips"), [0.0, 10.0, 0.0])
        .j(&m("Spine1"), &m("Spine"), [0.0, 12.0, 0.0])
        .j(&m("Spine2"), &m("Spine1"), [0.0, 13.0, 0.0])
        .j(&m("Neck"), &m("Spine2"), [0.0, 15.0, 0.0])
        .j(&m("Head"), &m("Neck"), [0.0, 10.0, 0.0])
        .j(&m("HeadTop_End"), &m("Head"), [0.0, 18.0, 0.0])
        .end(&m("HeadTop_End"), [0.0, 0.0, 0.0]);
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        let n = |b: &str| m(&format!("{side}{b}"));
        f.j(&n("Shoulder"), &m("Spine2"), [6.0 * x, 10.0, 0.0])
            .j(&n("Arm"), &n("Shoulder"), [12.0 * x, 0.0, 0.0])
            .j(&n("ForeArm"), &n("Arm"), [27.0 * x, 0.0, 0.0])
            .j(&n("Hand"), &n("ForeArm"), [26.0 * x, 0.0, 0.0])
            .j(&n("HandIndex1"), &n("Hand"), [4.0 * x, 0.0, 1.0])
            .end(&n("HandIndex1"), [3.0 * x, 0.0, 0.0])
            .j(&n("UpLeg"), &m("Hips"), [9.0 * x, -5.0, 0.0])
            .j(&n("Leg"), &n("UpLeg"), [0.0, -42.0, 0.0])
            .j(&n("Foot"), &n("Leg"), [0.0, -40.0, 0.0])
            .j(&n("ToeBase"), &n("Foot"), [0.0, -6.0, 12.0])
            .j(&n("Toe_End"), &n("ToeBase"), [0.0, 0.0, 6.0])
            .end(&n("Toe_End"), [0.0; 3]);
    }
    let text = f.bvh(5, "0.0333333", f.wobble([0.0, 95.0, 0.0], Y_UP_FORWARD));
    let e = Expect {
        waist: "mixamorig:Hips",
        head: "mixamorig:Head",
        chest: "mixamorig:Spine2",
        right_upper_arm: "mixamorig:RightArm",
        right_forearm: "mixamorig:RightForeArm",
        right_hand: "mixamorig:RightHand",
        left_hand: "mixamorig:LeftHand",
        right_thigh: "mixamorig:RightUpLeg",
        right_shin: "mixamorig:RightLeg",
        right_foot: "mixamorig:RightFoot",
        left_foot: "mixamorig:LeftFoot",
        rebased: false,
    };
    check(tmp.path(), "mixamo.bvh", &text, 5, &e);
}

#[test]
fn motionbuilder_humanik_names_under_a_reference_root() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let c = |s: &str| format!("Character1_{s}");
    let mut f = Fig::root(&c("Reference"), [0.0; 3]);
    f.j6(&c("Hips"), &c("Reference"), [0.0, 95.0, 0.0])
        .j(&c("Spine"), &c("Hips"), [0.0, 10.0, 0.0])
        .j(&c("Spine1"), &c("Spine"), [0.0, 12.0, 0.0])
        .j(&c("Spine2"), &c("Spine1"), [0.0, 12.0, 0.0])
        .j(&c("Neck"), &c("Spine2"), [0.0, 16.0, 0.0])
        .j(&c("Head"), &c("Neck"), [0.0, 10.0, 0.0])
        .end(&c("Head"), [0.0, 18.0, 0.0]);
    for (side, s) in [("Left", 1.0), ("Right", -1.0)] {
        let n = |x: &str| c(&format!("{side}{x}"));
        f.j(&n("UpLeg"), &c("Hips"), [9.0 * s, -4.0, 0.0])
            .j(&n("Leg"), &n("UpLeg"), [0.0, -42.0, 0.0])
            .j(&n("Foot"), &n("Leg"), [0.0, -41.0, 0.0])
            .j(&n("ToeBase"), &n("Foot"), [0.0, -6.0, 12.0])
            .end(&n("ToeBase"), [0.0, 0.0, 5.0])
            .j(&n("UpLegRoll"), &n("UpLeg"), [0.0, -20.0, 0.0])
            .end(&n("UpLegRoll"), [0.0, 0.0, 0.0])
            .j(&n("Shoulder"), &c("Spine2"), [5.0 * s, 14.0, 0.0])
            .j(&n("Arm"), &n("Shoulder"), [13.0 * s, 0.0, 0.0])
            .j(&n("ArmRoll"), &n("Arm"), [14.0 * s, 0.0, 0.0])
            .end(&n("ArmRoll"), [0.0, 0.0, 0.0])
            .j(&n("ForeArm"), &n("Arm"), [28.0 * s, 0.0, 0.0])
            .j(&n("ForeArmRoll"), &n("ForeArm"), [13.0 * s, 0.0, 0.0])
            .end(&n("ForeArmRoll"), [0.0, 0.0, 0.0])
            .j(&n("Hand"), &n("ForeArm"), [26.0 * s, 0.0, 0.0])
            .j(&n("HandMiddle1"), &n("Hand"), [5.0 * s, 0.0, 0.0])
            .end(&n("HandMiddle1"), [3.0 * s, 0.0, 0.0]);
    }
    let text = f.bvh(4, "0.0333333", f.wobble([0.0, 0.0, 0.0], Vec3::ZERO));
    let e = Expect {
        waist: "Character1_Hips",
        head: "Character1_Head",
        chest: "Character1_Spine2",
        right_upper_arm: "Character1_RightArm",
        right_forearm: "Character1_RightForeArm",
        right_hand: "Character1_RightHand",
        left_hand: "Character1_LeftHand",
        right_thigh: "Character1_RightUpLeg",
        right_shin: "Character1_RightLeg",
        right_foot: "Character1_RightFoot",
        left_foot: "Character1_LeftFoot",
        rebased: true,
    };
    let loaded = check(tmp.path(), "humanik.bvh", &text, 4, &e);
    assert!(loaded.clip.skeleton.find("Character1_Reference").is_none(), "the ground root is dropped");
}

/// Unreal's mannequin, written z-up facing +y (the right side at +x), with its IK helper
/// bones under the ground `root` beside the pelvis.
#[test]
fn unreal_names_z_up_with_ik_bones() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut f = Fig::root("root", [0.0; 3]);
    f.j6("pelvis", "root", [0.0, 0.0, 95.0])
        .j("spine_01", "pelvis", [0.0, 0.0, 10.0])
        .j("spine_02", "spine_01", [0.0, 0.0, 12.0])
        .j("spine_03", "spine_02", [0.0, 0.0, 13.0])
        .j("neck_01", "spine_03", [0.0, 0.0, 15.0])
        .j("head", "neck_01", [0.0, 0.0, 10.0])
        .end("head", [0.0, 0.0, 18.0]);
    for (s, x) in [("l", -1.0), ("r", 1.0)] {
        let n = |b: &str| format!("{b}_{s}");
        f.j(&n("clavicle"), "spine_03", [5.0 * x, 0.0, 12.0])
            .j(&n("upperarm"), &n("clavicle"), [13.0 * x, 0.0, 0.0])
            .j(&n("upperarm_twist_01"), &n("upperarm"), [10.0 * x, 0.0, 0.0])
            .end(&n("upperarm_twist_01"), [0.0, 0.0, 0.0])
            .j(&n("lowerarm"), &n("upperarm"), [28.0 * x, 0.0, 0.0])
            .j(&n("lowerarm_twist_01"), &n("lowerarm"), [15.0 * x, 0.0, 0.0])
            .end(&n("lowerarm_twist_01"), [0.0, 0.0, 0.0])
            .j(&n("hand"), &n("lowerarm"), [26.0 * x, 0.0, 0.0])
            .j(&n("index_01"), &n("hand"), [5.0 * x, 1.0, 0.0])
            .end(&n("index_01"), [3.0 * x, 0.0, 0.0])
            .j(&n("thigh"), "pelvis", [9.0 * x, 0.0, -4.0])
            .j(&n("calf"), &n("thigh"), [0.0, 0.0, -42.0])
            .j(&n("foot"), &n("calf"), [0.0, 0.0, -41.0])
            .j(&n("ball"), &n("foot"), [0.0, 12.0, -6.0])
            .end(&n("ball"), [0.0, 5.0, 0.0]);
    }
    f.j("ik_foot_root", "root", [0.0; 3])
        .j("ik_foot_l", "ik_foot_root", [-9.0, 0.0, 8.0])
        .end("ik_foot_l", [0.0; 3])
        .j("ik_foot_r", "ik_foot_root", [9.0, 0.0, 8.0])
        .end("ik_foot_r", [0.0; 3])
        .j("ik_hand_root", "root", [0.0; 3])
        .j("ik_hand_gun", "ik_hand_root", [60.0, 0.0, 142.0])
        .j("ik_hand_r", "ik_hand_gun", [0.0; 3])
        .end("ik_hand_r", [0.0; 3])
        .j("ik_hand_l", "ik_hand_gun", [-120.0, 0.0, 0.0])
        .end("ik_hand_l", [0.0; 3]);
    let text = f.bvh(4, "0.0333333", f.wobble([0.0; 3], Vec3::Y));
    let e = Expect {
        waist: "pelvis",
        head: "head",
        chest: "spine_03",
        right_upper_arm: "upperarm_r",
        right_forearm: "lowerarm_r",
        right_hand: "hand_r",
        left_hand: "hand_l",
        right_thigh: "thigh_r",
        right_shin: "calf_r",
        right_foot: "foot_r",
        left_foot: "foot_l",
        rebased: true,
    };
    let loaded = check(tmp.path(), "unreal.bvh", &text, 4, &e);
    assert_eq!(loaded.axes.world.up(), buyofu::mocap::Axis::PosZ, "z-up world");
}

/// Blender rigify's deform bones: every limb segment split in two (`upper_arm.L`,
/// `upper_arm.L.001`), the spine numbered `spine` … `spine.006` with `spine.006` the head.
#[test]
fn rigify_deform_names() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut f = Fig::root("DEF-spine", [0.0; 3]);
    let spine = [10.0, 12.0, 13.0, 15.0, 5.0, 6.0];
    for (k, dy) in spine.iter().enumerate() {
        let parent = if k == 0 { "DEF-spine".to_string() } else { format!("DEF-spine.{k:03}") };
        f.j(&format!("DEF-spine.{:03}", k + 1), &parent, [0.0, *dy, 0.0]);
    }
    f.end("DEF-spine.006", [0.0, 18.0, 0.0]);
    for (s, x) in [("L", 1.0), ("R", -1.0)] {
        let n = |b: &str| format!("DEF-{b}.{s}");
        let n1 = |b: &str| format!("DEF-{b}.{s}.001");
        f.j(&n("pelvis"), "DEF-spine", [5.0 * x, -2.0, 4.0])
            .end(&n("pelvis"), [3.0 * x, 0.0, 4.0])
            .j(&n("thigh"), "DEF-spine", [9.0 * x, -3.0, 0.0])
            .j(&n1("thigh"), &n("thigh"), [0.0, -21.0, 0.0])
            .j(&n("shin"), &n1("thigh"), [0.0, -21.0, 0.0])
            .j(&n1("shin"), &n("shin"), [0.0, -21.0, 0.0])
            .j(&n("foot"), &n1("shin"), [0.0, -21.0, 0.0])
            .j(&n("toe"), &n("foot"), [0.0, -6.0, 10.0])
            .end(&n("toe"), [0.0, 0.0, 5.0])
            .j(&n("shoulder"), "DEF-spine.003", [3.0 * x, 12.0, 0.0])
            .j(&n("upper_arm"), &n("shoulder"), [15.0 * x, 0.0, 0.0])
            .j(&n1("upper_arm"), &n("upper_arm"), [14.0 * x, 0.0, 0.0])
            .j(&n("forearm"), &n1("upper_arm"), [14.0 * x, 0.0, 0.0])
            .j(&n1("forearm"), &n("forearm"), [13.0 * x, 0.0, 0.0])
            .j(&n("hand"), &n1("forearm"), [13.0 * x, 0.0, 0.0])
            .end(&n("hand"), [8.0 * x, 0.0, 0.0]);
    }
    let text = f.bvh(4, "0.0333333", f.wobble([0.0, 95.0, 0.0], Y_UP_FORWARD));
    let e = Expect {
        waist: "DEF-spine",
        head: "DEF-spine.006",
        chest: "DEF-spine.003",
        right_upper_arm: "DEF-upper_arm.R",
        right_forearm: "DEF-forearm.R",
        right_hand: "DEF-hand.R",
        left_hand: "DEF-hand.L",
        right_thigh: "DEF-thigh.R",
        right_shin: "DEF-shin.R",
        right_foot: "DEF-foot.R",
        left_foot: "DEF-foot.L",
        rebased: false,
    };
    check(tmp.path(), "rigify.bvh", &text, 4, &e);
}

/// 3ds Max Biped: `Bip01` above `Bip01 Pelvis`, the thighs on `Bip01 Spine`, the clavicles
/// on `Bip01 Neck`, nubs at the ends.
#[test]
fn max_biped_names() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut f = Fig::root("Bip01", [0.0; 3]);
    f.j("Bip01 Pelvis", "Bip01", [0.0, 0.0, 0.0])
        .j("Bip01 Spine", "Bip01 Pelvis", [0.0, 5.0, 0.0])
        .j("Bip01 Spine1", "Bip01 Spine", [0.0, 15.0, 0.0])
        .j("Bip01 Spine2", "Bip01 Spine1", [0.0, 15.0, 0.0])
        .j("Bip01 Neck", "Bip01 Spine2", [0.0, 15.0, 0.0])
        .j("Bip01 Head", "Bip01 Neck", [0.0, 10.0, 0.0])
        .j("Bip01 HeadNub", "Bip01 Head", [0.0, 18.0, 0.0])
        .end("Bip01 HeadNub", [0.0; 3]);
    for (s, x) in [("L", 1.0), ("R", -1.0)] {
        let n = |b: &str| format!("Bip01 {s} {b}");
        f.j(&n("Thigh"), "Bip01 Spine", [9.0 * x, -8.0, 0.0])
            .j(&n("Calf"), &n("Thigh"), [0.0, -42.0, 0.0])
            .j(&n("Foot"), &n("Calf"), [0.0, -42.0, 0.0])
            .j(&n("Toe0"), &n("Foot"), [0.0, -6.0, 12.0])
            .j(&n("Toe0Nub"), &n("Toe0"), [0.0, 0.0, 5.0])
            .end(&n("Toe0Nub"), [0.0; 3])
            .j(&n("Clavicle"), "Bip01 Neck", [3.0 * x, -2.0, 0.0])
            .j(&n("UpperArm"), &n("Clavicle"), [14.0 * x, 0.0, 0.0])
            .j(&n("Forearm"), &n("UpperArm"), [28.0 * x, 0.0, 0.0])
            .j(&n("Hand"), &n("Forearm"), [26.0 * x, 0.0, 0.0])
            .j(&n("Finger0"), &n("Hand"), [4.0 * x, 0.0, 2.0])
            .j(&n("Finger0Nub"), &n("Finger0"), [3.0 * x, 0.0, 0.0])
            .end(&n("Finger0Nub"), [0.0; 3]);
    }
    let text = f.bvh(4, "0.0333333", f.wobble([0.0, 95.0, 0.0], Y_UP_FORWARD));
    let e = Expect {
        waist: "Bip01 Pelvis",
        head: "Bip01 Head",
        chest: "Bip01 Spine2",
        right_upper_arm: "Bip01 R UpperArm",
        right_forearm: "Bip01 R Forearm",
        right_hand: "Bip01 R Hand",
        left_hand: "Bip01 L Hand",
        right_thigh: "Bip01 R Thigh",
        right_shin: "Bip01 R Calf",
        right_foot: "Bip01 R Foot",
        left_foot: "Bip01 L Foot",
        rebased: true,
    };
    check(tmp.path(), "biped.bvh", &text, 4, &e);
}

// ---------------------------------------------------------------------------------------
// A Maya-style game rig (the Bandai Namco files' shape)

/// The standing T-pose of the game rig: (name, parent, position in the world at rest,
/// y-up centimetres facing +z, left at +x).
fn game_rig_standing() -> Vec<(String, String, Vec3)> {
    let mut rows: Vec<(String, String, Vec3)> = Vec::new();
    let mut add = |n: &str, p: &str, pos: [f32; 3]| rows.push((n.to_string(), p.to_string(), Vec3::from_array(pos)));
    add("joint_Root", "", [0.0, 0.0, 0.0]);
    add("Hips", "joint_Root", [0.0, 95.0, 0.0]);
    add("Spine", "Hips", [0.0, 110.0, -1.0]);
    add("Chest", "Spine", [0.0, 128.0, 0.0]);
    add("Neck", "Chest", [0.0, 148.0, 1.0]);
    add("Head", "Neck", [0.0, 157.0, 2.0]);
    add("Head_end", "Head", [0.0, 157.0, 2.0]);
    for (s, x) in [("L", 1.0), ("R", -1.0)] {
        let n = |b: &str| format!("{b}_{s}");
        let mut add = |b: &str, p: &str, pos: [f32; 3]| rows.push((n(b), p.to_string(), Vec3::from_array(pos)));
        add("Shoulder", "Chest", [4.0 * x, 142.0, 0.0]);
        add("UpperArm", &n("Shoulder"), [17.0 * x, 142.0, -1.0]);
        add("LowerArm", &n("UpperArm"), [45.0 * x, 142.0, -2.0]);
        add("Hand", &n("LowerArm"), [71.0 * x, 142.0, -1.0]);
        add("Hand_end", &n("Hand"), [71.0 * x, 142.0, -1.0]);
        add("UpperLeg", "Hips", [9.0 * x, 91.0, 0.0]);
        add("LowerLeg", &n("UpperLeg"), [9.5 * x, 49.0, 1.0]);
        add("Foot", &n("LowerLeg"), [10.0 * x, 8.0, -2.0]);
        add("Toes", &n("Foot"), [10.0 * x, 2.0, 11.0]);
        add("Toes_end", &n("Toes"), [10.0 * x, 2.0, 17.0]);
    }
    rows
}

/// Local rotations of the standing skeleton at frame `k` (a walk forward, the right arm
/// lowering, the left knee bending, the trunk turning).
fn game_rig_motion(name: &str, k: usize) -> Quat {
    let t = k as f32 / 4.0;
    match name {
        "Hips" => Quat::from_rotation_y(0.2 * t),
        "Chest" => Quat::from_rotation_x(0.15 * t),
        "UpperArm_R" => Quat::from_rotation_z(-0.8 * t),
        "LowerArm_R" => Quat::from_rotation_y(0.5 * t),
        "UpperLeg_L" => Quat::from_rotation_x(-0.3 * t),
        "LowerLeg_L" => Quat::from_rotation_x(0.6 * t),
        "Head" => Quat::from_rotation_y(-0.3 * t),
        _ => Quat::IDENTITY,
    }
}

#[test]
fn maya_style_game_rig_is_rebased_to_the_standing_figure() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let stand = game_rig_standing();
    let n = stand.len();
    let parent: Vec<Option<usize>> = stand.iter().map(|(_, p, _)| stand.iter().position(|(m, _, _)| m == p)).collect();
    let first_child = |i: usize| (0..n).find(|&c| parent[c] == Some(i));
    // Maya-style joint orients: each joint's frame turns its local +X onto the bone to its
    // first child (a leaf keeps its parent's), rolled by an arbitrary angle per joint.
    let mut orient = vec![Quat::IDENTITY; n];
    for i in 1..n {
        let bone = first_child(i).map(|c| stand[c].2 - stand[i].2).and_then(|b| b.try_normalize());
        orient[i] = match bone {
            Some(b) => Quat::from_rotation_arc(Vec3::X, b) * Quat::from_rotation_x(0.9 * i as f32),
            None => orient[parent[i].expect("not the root")],
        };
    }
    // Offsets in the parent's oriented frame: the zero pose is a tangle.
    let offset: Vec<Vec3> = (0..n)
        .map(|i| match parent[i] {
            None => Vec3::ZERO,
            Some(p) => orient[p].inverse() * (stand[i].2 - stand[p].2),
        })
        .collect();
    // World poses of the standing figure per frame (its own rest pose is the T-pose).
    let frames = 5;
    let world: Vec<Vec<(Vec3, Quat)>> = (0..frames)
        .map(|k| {
            let mut w: Vec<(Vec3, Quat)> = vec![(Vec3::ZERO, Quat::IDENTITY); n];
            for i in 0..n {
                let local = game_rig_motion(&stand[i].0, k);
                w[i] = match parent[i] {
                    None => (Vec3::ZERO, local),
                    Some(p) => {
                        let (pp, pr) = w[p];
                        let mut pos = pp + pr * (stand[i].2 - stand[p].2);
                        if stand[i].0 == "Hips" {
                            pos += Vec3::new(0.5 * k as f32, -0.8 * k as f32, 3.0 * k as f32);
                        }
                        (pos, pr * local)
                    }
                };
            }
            w
        })
        .collect();
    // The file's rotation of joint i at frame k: G_parent⁻¹·G_i with G = W·orient.
    let global = |k: usize, i: usize| world[k][i].1 * orient[i];
    let mut f = Fig::root("joint_Root", [0.0; 3]);
    for i in 1..n {
        let (name, p, _) = &stand[i];
        let channels = if name.ends_with("_end") { 0 } else { 6 };
        let mut o = offset[i];
        if name == "Hips" {
            // Its position channels differ from its offset (a Bandai Namco habit).
            o = Vec3::new(0.85, 93.98, -45.2);
        }
        f.add(name, p, o.to_array(), channels);
    }
    let rows = f.rows.clone();
    let index = |name: &str| stand.iter().position(|(m, _, _)| m == name).expect("row");
    let values = |k: usize, r: usize| -> Vec<f32> {
        let row = &rows[r];
        if row.channels == 0 {
            return Vec::new();
        }
        let i = index(&row.name);
        let local = match parent[i] {
            None => global(k, i),
            Some(p) => global(k, p).inverse() * global(k, i),
        };
        let (z, x, y) = local.to_euler(EulerRot::ZXY);
        let back = Quat::from_rotation_z(z) * Quat::from_rotation_x(x) * Quat::from_rotation_y(y);
        assert!(back.dot(local).abs() > 1.0 - 1e-6, "ZXY channels are Rz·Rx·Ry");
        let pos = match parent[i] {
            None => Vec3::ZERO,
            Some(p) => global(k, p).inverse() * (world[k][i].0 - world[k][p].0),
        };
        let pos = if row.name == "Hips" { world[k][i].0 } else { pos };
        [pos.x, pos.y, pos.z, z.to_degrees(), x.to_degrees(), y.to_degrees()].to_vec()
    };
    let text = f.bvh(frames, "0.0333333", values);
    let e = Expect {
        waist: "Hips",
        head: "Head",
        chest: "Chest",
        right_upper_arm: "UpperArm_R",
        right_forearm: "LowerArm_R",
        right_hand: "Hand_R",
        left_hand: "Hand_L",
        right_thigh: "UpperLeg_R",
        right_shin: "LowerLeg_R",
        right_foot: "Foot_R",
        left_foot: "Foot_L",
        rebased: true,
    };
    let loaded = check(tmp.path(), "game.bvh", &text, frames, &e);
    assert_eq!(loaded.rebased_on, Some(0));
    // The zero pose of the file really is a tangle (the test means what it says).
    {
        let mut p = vec![Vec3::ZERO; n];
        for i in 1..n {
            p[i] = p[parent[i].unwrap()] + offset[i];
        }
        let up = p[index("Head")] - p[index("Hips")];
        let leg = p[index("Foot_L")] - p[index("UpperLeg_L")];
        assert!(up.dot(leg) > -0.8 * up.length() * leg.length(), "the zero pose stands: not a test of the rebase");
    }
    // Every site where the standing figure has it, within 1 mm, on every frame.
    let clip = &loaded.clip;
    let s = &clip.skeleton;
    let rig = SiteRig::detect(s).expect("rig");
    let tracker = |v: Vec3| Vec3::new(v.z, -v.x, -v.y) * 0.01;
    let mut joints = rig.scratch();
    let mut out = [Pose::IDENTITY; 15];
    for (k, w) in world.iter().enumerate() {
        rig.poses(clip, k, &mut joints, &mut out);
        for site in Site::ALL {
            let spec = rig.spec(site);
            let from = tracker(w[index(&s.joints()[spec.from].name)].0);
            let to = tracker(w[index(&s.joints()[spec.to].name)].0);
            let want = from.lerp(to, spec.t);
            let got = out[site.default_index()].pos;
            assert!(got.distance(want) < 1e-3, "frame {k}: {site}: {got} vs {want}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Reading bytes, not text

/// The Biovision figure's file, LF line ends, no BOM.
fn small_text() -> String {
    let f = biovision();
    f.bvh(3, "0.0333333", f.wobble([0.0, 95.0, 0.0], Y_UP_FORWARD))
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write");
    path
}

#[test]
fn the_same_file_in_every_byte_form_reads_alike() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = small_text();
    let base = bvh::load(write(tmp.path(), "lf.bvh", text.as_bytes()), ReadOptions::default()).expect("lf").clip;
    let lines: Vec<&str> = text.lines().collect();
    let mixed: String = lines.iter().enumerate().map(|(i, l)| format!("{l}{}", ["\n", "\r\n", "\r"][i % 3])).collect();
    let blanks: String = lines
        .iter()
        .map(|l| {
            let body = l.trim_start();
            let indent = (l.len() - body.len()) / 2;
            format!("{}{body} \t ", "\t".repeat(indent))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let forms: Vec<(&str, Vec<u8>)> = vec![
        ("bom", [b"\xef\xbb\xbf".as_slice(), text.as_bytes()].concat()),
        ("crlf", text.replace('\n', "\r\n").into_bytes()),
        ("cr", text.replace('\n', "\r").into_bytes()),
        ("mixed", mixed.into_bytes()),
        ("blanks", blanks.into_bytes()),
        ("bom-crlf", [b"\xef\xbb\xbf".as_slice(), text.replace('\n', "\r\n").as_bytes()].concat()),
    ];
    for (name, bytes) in &forms {
        let path = write(tmp.path(), &format!("{name}.bvh"), bytes);
        let clip = bvh::load(&path, ReadOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}")).clip;
        assert_eq!(clip, base, "{name}");
    }
    // A Latin-1 (Windows-1252) byte in a joint name: read as 'ü', the clip otherwise the same.
    let latin = text.replace("Chest", "Ch\u{1}st").into_bytes();
    let latin: Vec<u8> = latin.into_iter().map(|b| if b == 1 { 0xfc } else { b }).collect();
    let path = write(tmp.path(), "latin1.bvh", &latin);
    let clip = bvh::load(&path, ReadOptions::default()).unwrap_or_else(|e| panic!("latin1: {e}")).clip;
    let chest = clip.skeleton.find("Chüst").expect("the name decoded as Windows-1252");
    assert_eq!(clip.skeleton.joints()[chest].offset, base.skeleton.joints()[chest].offset);
    assert_eq!((clip.root.clone(), clip.local.clone(), clip.fps), (base.root.clone(), base.local.clone(), base.fps));
    let rig = SiteRig::detect(&clip.skeleton).expect("rig");
    assert_eq!(clip.skeleton.joints()[rig.spec(Site::Chest).from].name, "Chüst");
}

#[test]
fn a_parse_error_in_a_cr_only_file_names_its_line() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = small_text();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let at = lines.iter().position(|l| l.contains("OFFSET") && l.contains("36.0")).expect("LeftCollar offset");
    lines[at] = lines[at].replace("36.000000", "3x6");
    let path = write(tmp.path(), "cr-bad.bvh", lines.join("\r").as_bytes());
    let e = bvh::load(&path, ReadOptions::default()).expect_err("a bad number");
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("{}:{}: ", path.display(), at + 1)), "{msg}");
    assert!(msg.contains("'3x6'"), "{msg}");
    // And in the frames, CRLF.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let last = lines.len() - 1;
    lines[last] = lines[last].replacen(' ', " nan ", 1);
    let path = write(tmp.path(), "crlf-nan.bvh", lines.join("\r\n").as_bytes());
    let e = bvh::load(&path, ReadOptions::default()).expect_err("NaN");
    assert!(e.to_string().starts_with(&format!("{}:{}: ", path.display(), last + 1)), "{e}");
}

// ---------------------------------------------------------------------------------------
// Bad input

/// `text` as a file imported as a recording: must fail, naming the file, with `needle` in
/// the message.
fn refused(dir: &Path, name: &str, text: &str, needle: &[&str]) -> String {
    let path = write(dir, name, text.as_bytes());
    let e = recording::load(&path, None, None, 30.0).expect_err(name);
    let msg = e.to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{name}: {msg}");
    assert!(needle.iter().any(|n| msg.contains(n)), "{name}: {msg}");
    msg
}

#[test]
fn bad_files_are_errors_that_name_the_file_and_the_problem() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let text = small_text();
    // Truncated in the hierarchy, in a frame line, and at a line boundary.
    let cut = text.find("LeftUpLeg").expect("joint");
    refused(dir, "cut-hierarchy.bvh", &text[..cut + 4], &["expected", "end of file"]);
    refused(dir, "cut-frame.bvh", &text[..text.len() - 20], &["values"]);
    let lines: Vec<&str> = text.lines().collect();
    refused(dir, "cut-lines.bvh", &lines[..lines.len() - 1].join("\n"), &["truncated"]);
    refused(dir, "cut-motion.bvh", &text[..text.find("Frames").expect("frames")], &["Frames"]);
    // Frames: larger than the data.
    refused(dir, "frames.bvh", &text.replace("Frames: 3", "Frames: 30"), &["truncated", "3 of the 30"]);
    // A NaN or an infinite value.
    let nan = text.replacen("95.000000", "NaN", 1);
    refused(dir, "nan.bvh", &nan, &["'NaN'"]);
    refused(dir, "inf.bvh", &text.replacen("95.000000", "inf", 1), &["'inf'"]);
    // Frame Time 0 (without an fps override) and negative.
    for (name, ft) in [("ft0.bvh", "0"), ("ftneg.bvh", "-0.0333333"), ("ftnan.bvh", "nan")] {
        let t = text.replace("Frame Time: 0.0333333", &format!("Frame Time: {ft}"));
        let path = write(dir, name, t.as_bytes());
        let e = bvh::load(&path, ReadOptions::default()).expect_err(name);
        let msg = e.to_string();
        assert!(msg.starts_with(&format!("{}:", path.display())), "{msg}");
        assert!(msg.contains("Frame Time") || msg.contains("number"), "{msg}");
        if ft != "nan" {
            assert!(e.is_frame_time_unusable(), "{msg}");
            assert!(bvh::load(&path, ReadOptions::default().with_fps(30.0)).is_ok(), "{name} with an fps");
        }
    }
    // A quadruped: four legs, no arms.
    let mut dog = Fig::root("Hips", [0.0; 3]);
    dog.j("Spine", "Hips", [0.0, 0.0, 40.0]).j("Neck", "Spine", [0.0, 10.0, 10.0]).j("Head", "Neck", [0.0, 5.0, 10.0]);
    dog.end("Head", [0.0, 0.0, 12.0]);
    for (s, x) in [("L", 1.0), ("R", -1.0)] {
        for (pos, parent) in [("Front", "Spine"), ("Back", "Hips")] {
            let leg = format!("{pos}Leg_{s}");
            let shin = format!("{pos}Shin_{s}");
            let foot = format!("{pos}Foot_{s}");
            dog.j(&leg, parent, [8.0 * x, -5.0, 0.0]).j(&shin, &leg, [0.0, -25.0, 0.0]).j(
                &foot,
                &shin,
                [0.0, -25.0, 0.0],
            );
            dog.end(&foot, [0.0, -3.0, 4.0]);
        }
    }
    let t = dog.bvh(3, "0.0333333", dog.wobble([0.0, 55.0, 0.0], Y_UP_FORWARD));
    refused(dir, "dog.bvh", &t, &["hand", "foot"]);
    // A lone root.
    let mut lone = Fig::root("Hips", [0.0; 3]);
    lone.end("Hips", [0.0, 10.0, 0.0]);
    let t = lone.bvh(3, "0.0333333", lone.wobble([0.0, 95.0, 0.0], Y_UP_FORWARD));
    refused(dir, "lone.bvh", &t, &["no joint is named like a head"]);
    // Two figures under one root.
    let mut two = Fig::root("World", [0.0; 3]);
    for (who, dx) in [("A", -100.0), ("B", 100.0)] {
        let one = biovision();
        for r in &one.rows {
            let name = format!("{who}_{}", r.name);
            let (parent, offset) = if r.parent.is_empty() {
                ("World".to_string(), [dx, 95.0, 0.0])
            } else {
                (format!("{who}_{}", r.parent), r.offset)
            };
            two.add(&name, &parent, offset, r.channels);
        }
    }
    let t = two.bvh(3, "0.0333333", two.wobble([0.0; 3], Y_UP_FORWARD));
    refused(dir, "two.bvh", &t, &["two figures"]);
    // An empty file, a binary one, a missing one.
    refused(dir, "empty.bvh", "", &["HIERARCHY"]);
    let path = write(dir, "binary.bvh", &[0u8, 159, 146, 150, 255, 0, 10, 13]);
    let e = recording::load(&path, None, None, 30.0).expect_err("binary");
    assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
    let missing = dir.join("missing.bvh");
    let e = recording::load(&missing, None, None, 30.0).expect_err("missing");
    assert!(e.to_string().starts_with(&missing.display().to_string()), "{e}");
}
