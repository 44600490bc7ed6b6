//! Reads every recorded file of `../shared/data` (BVH and ASF/AMC) and checks that forward
//! kinematics to the 15 sites gives a plausible human: standing, of human size, head above
//! waist above feet, hands within arm's reach of the shoulders, right side at +Y, toes
//! forward in the rest pose. Skips (with a message) when the data folder is absent; the
//! environment variable `BUYOFU_DATA` points elsewhere (e.g. from a worktree).

mod common;

use buyofu::frame::Pose;
use buyofu::mocap::asf::AsfSkeleton;
use buyofu::mocap::rig::Profile;
use buyofu::mocap::{bvh, Clip, FileAxes, ReadOptions, SiteRig};
use buyofu::site::Site;
use std::path::{Path, PathBuf};

/// Files under `dir` ending in `.ext`, sorted.
fn files(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("readable data folder") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == ext) {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// What one clip showed, for the summary.
struct Summary {
    stature: f32,
    first_height: f32,
    facing: glam::Vec3,
    /// Largest hand–shoulder distance over the sampled frames, in arm lengths.
    reach: f32,
}

fn at(out: &[Pose; 15], s: Site) -> glam::Vec3 {
    out[s.default_index()].pos
}

/// The plausibility checks of one clip; panics naming the file.
fn check(name: &str, clip: &Clip, profile: Profile, stature_range: (f32, f32), head_over_waist: f32) -> Summary {
    assert!(clip.frames() > 0, "{name}: no frames");
    assert!((24.0..=240.0).contains(&clip.fps), "{name}: fps {}", clip.fps);
    let rig = SiteRig::detect(&clip.skeleton).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(rig.profile(), profile, "{name}");
    let s = &clip.skeleton;
    let mut joints = rig.scratch();
    let mut out = [Pose::IDENTITY; 15];

    // Rest pose: stature from the head's top to the lowest joint, facing, sides.
    s.rest_pose(&mut joints);
    rig.poses_from_joints(&joints, &mut out);
    let head = rig.spec(Site::Head).from;
    let top = (0..s.len()).filter(|&j| s.is_ancestor(head, j)).map(|j| joints[j].pos.z).fold(f32::INFINITY, f32::min);
    let bottom = joints.iter().map(|p| p.pos.z).fold(f32::NEG_INFINITY, f32::max);
    let stature = bottom - top;
    assert!((stature_range.0..=stature_range.1).contains(&stature), "{name}: rest stature {stature} m");
    assert!(at(&out, Site::RightHand).y > at(&out, Site::LeftHand).y, "{name}: right hand not at +Y");
    assert!(at(&out, Site::RightThigh).y > 0.05 + at(&out, Site::LeftThigh).y, "{name}: right thigh not at +Y");
    for foot in [Site::RightFoot, Site::LeftFoot] {
        let f = rig.spec(foot).from;
        if let Some(toe) = s.children(f).next() {
            assert!(joints[toe].pos.x > joints[f].pos.x + 0.05, "{name}: {foot}: toes not forward");
        }
    }
    let arm = |upper: Site, fore: Site, hand: Site| {
        let (a, b, c) = (rig.spec(upper).from, rig.spec(fore).from, rig.spec(hand).from);
        let len = joints[a].pos.distance(joints[b].pos) + joints[b].pos.distance(joints[c].pos);
        (a, c, len)
    };
    let arms = [
        arm(Site::RightUpperArm, Site::RightForearm, Site::RightHand),
        arm(Site::LeftUpperArm, Site::LeftForearm, Site::LeftHand),
    ];
    for (_, _, len) in arms {
        assert!((0.4..=0.9).contains(&len), "{name}: arm length {len}");
    }

    // Sampled frames: head above waist above the supporting foot, hands within reach.
    let samples = clip.frames().min(40);
    let mut reach = [0f32; 2];
    let mut first_height = 0.0;
    let mut facing = glam::Vec3::ZERO;
    for i in 0..samples {
        let k = i * (clip.frames() - 1) / (samples - 1).max(1);
        rig.poses(clip, k, &mut joints, &mut out);
        assert!(out.iter().all(|p| p.pos.is_finite() && p.rot.is_finite()), "{name}:{k}: not finite");
        let low_foot = at(&out, Site::RightFoot).z.max(at(&out, Site::LeftFoot).z);
        let (head_z, waist_z) = (at(&out, Site::Head).z, at(&out, Site::Waist).z);
        assert!(head_z < waist_z - head_over_waist, "{name}: frame {k}: head {head_z} not above waist {waist_z}");
        assert!(waist_z < low_foot - 0.4, "{name}: frame {k}: waist {waist_z} not above feet {low_foot}");
        for (side, (a, c, len)) in arms.iter().enumerate() {
            let d = joints[*a].pos.distance(joints[*c].pos);
            // Within reach (a suit clip folds an elbow to 6 cm hand–shoulder: no lower bound).
            assert!(d <= 1.001 * len, "{name}: frame {k}: hand {d} m from shoulder, arm {len} m");
            reach[side] = reach[side].max(d / len);
        }
        if i == 0 {
            first_height = low_foot - head_z;
            facing = out[Site::Waist.default_index()].rot * glam::Vec3::X;
        }
    }
    // The first frame stands: the head at least 70 % of the rest stature above the feet.
    let ratio = first_height / stature;
    assert!(
        (0.7..=1.05).contains(&ratio),
        "{name}: first frame head {first_height} m above the feet, {ratio} statures"
    );
    Summary { stature, first_height, facing, reach: reach[0].max(reach[1]) }
}

fn report(kind: &str, summaries: &[Summary]) {
    if summaries.is_empty() {
        return;
    }
    let n = summaries.len() as f32;
    let range = |f: &dyn Fn(&Summary) -> f32| {
        let lo = summaries.iter().map(f).fold(f32::INFINITY, f32::min);
        let hi = summaries.iter().map(f).fold(f32::NEG_INFINITY, f32::max);
        format!("{lo:.2}..{hi:.2}")
    };
    // Somewhere in every data set the arms stretch (strikes, blocks).
    let reach = summaries.iter().map(|s| s.reach).fold(0.0, f32::max);
    assert!(reach > 0.95, "{kind}: no arm ever stretches (at most {reach} arm lengths)");
    let forward = summaries.iter().filter(|s| s.facing.x > 0.7).count();
    let backward = summaries.iter().filter(|s| s.facing.x < -0.7).count();
    println!(
        "{kind}: {n} clips, rest stature {} m, first-frame head above feet {} m, \
         first frame facing +X {forward}, −X {backward}, reach {} arm lengths",
        range(&|s| s.stature),
        range(&|s| s.first_height),
        range(&|s| s.reach),
    );
}

/// What is true of the BVH files of one folder of `../shared/data`.
struct Folder {
    name: &'static str,
    clips: usize,
    axes: FileAxes,
    fps: f32,
    profile: Profile,
    /// The joint the waist sensor sits on.
    waist: &'static str,
    /// Whether the reader rebased the file onto a T-pose (its zero pose does not stand).
    rebased: bool,
    /// The rate to pass when `Frame Time` is unusable.
    fps_override: Option<f32>,
    /// Rest pose from the head's top to the lowest joint, metres.
    stature: (f32, f32),
    /// How far the head stays above the waist on every sampled frame, metres.
    head_over_waist: f32,
}

/// A standing human, head top to soles.
const HUMAN: (f32, f32) = (1.4, 2.1);

const FOLDERS: [Folder; 4] = [
    // DESIGN/README: the Shorin-ryu clips' Frame Time 0.0 means 0.01 s.
    Folder {
        name: "hachaj-shorinryu-techniques",
        clips: 360,
        axes: FileAxes::SUIT,
        fps: 100.0,
        profile: Profile::SuitBvh,
        waist: "Hips",
        rebased: false,
        fps_override: Some(100.0),
        stature: HUMAN,
        head_over_waist: 0.2,
    },
    Folder {
        name: "hachaj-kata-2performers",
        clips: 8,
        axes: FileAxes::SUIT,
        fps: 100.0,
        profile: Profile::SuitBvh,
        waist: "Hips",
        rebased: false,
        fps_override: None,
        stature: HUMAN,
        head_over_waist: 0.2,
    },
    Folder {
        name: "hachaj-rmocap",
        clips: 1,
        axes: FileAxes::SUIT,
        fps: 100.0,
        profile: Profile::SuitBvh,
        waist: "Hips",
        rebased: false,
        fps_override: None,
        stature: HUMAN,
        head_over_waist: 0.2,
    },
    // A game studio's pipeline: a ground joint `joint_Root` above `Hips`, six channels on
    // every joint, Maya-style bone axes (the zero pose lies along one line), y-up world.
    Folder {
        name: "bandai-namco-motion-1",
        clips: 174,
        axes: FileAxes { world: buyofu::mocap::Basis::Y_UP, skeleton: buyofu::mocap::Basis::Y_UP },
        fps: 30.0,
        profile: Profile::Named,
        waist: "Hips",
        rebased: true,
        fps_override: None,
        // No head-top end site (the head's end sits at the head joint, the neck's top) and
        // the lowest joint is the ankle: a 1.55–1.85 m person measures 1.2–1.5 m here.
        stature: (1.2, 1.5),
        // Bows and the dance bend the trunk far forward (the dance's head 2 cm above the waist).
        head_over_waist: 0.0,
    },
];

#[test]
fn mocap_every_bvh_file_reads_and_stands() {
    let Some(dir) = common::shared_data() else { return };
    let all = files(&dir, "bvh");
    assert!(!all.is_empty(), "no BVH files under {}", dir.display());
    let mut summaries: Vec<Vec<Summary>> = FOLDERS.iter().map(|_| Vec::new()).collect();
    for path in &all {
        let name = path.strip_prefix(&dir).unwrap_or(path).display().to_string();
        let k = FOLDERS.iter().position(|f| name.starts_with(f.name)).unwrap_or_else(|| {
            panic!("{name}: a BVH folder this test does not know: say what is true of it in FOLDERS")
        });
        let folder = &FOLDERS[k];
        let info = bvh::probe(path).unwrap_or_else(|e| panic!("{e}"));
        let opts = match (info.frame_time_usable(), folder.fps_override) {
            (true, _) => ReadOptions::default(),
            (false, Some(fps)) => ReadOptions::default().with_fps(fps),
            (false, None) => panic!("{name}: unusable Frame Time"),
        };
        let loaded = bvh::load(path, opts).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(loaded.axes, folder.axes, "{name}: axes");
        assert_eq!(loaded.scale, 0.01, "{name}: units");
        assert_eq!(loaded.rebased_on.is_some(), folder.rebased, "{name}: rebased");
        assert_eq!(loaded.clip.frames(), info.frames, "{name}");
        assert_eq!(loaded.clip.fps, folder.fps, "{name}");
        let summary = check(&name, &loaded.clip, folder.profile, folder.stature, folder.head_over_waist);
        let rig = SiteRig::detect(&loaded.clip.skeleton).expect("rig");
        let waist = &loaded.clip.skeleton.joints()[rig.spec(Site::Waist).from].name;
        assert_eq!(waist, folder.waist, "{name}: waist joint");
        summaries[k].push(summary);
    }
    for (folder, s) in FOLDERS.iter().zip(&summaries) {
        assert_eq!(s.len(), folder.clips, "{}: clips", folder.name);
        report(folder.name, s);
    }
}

#[test]
fn mocap_every_amc_file_reads_and_stands() {
    let Some(dir) = common::shared_data() else { return };
    let asf_path = dir.join("cmu-135-asfamc/135.asf");
    let skeleton = AsfSkeleton::read(&asf_path, ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let all = files(&dir, "amc");
    assert_eq!(all.len(), 10, "CMU 135 takes");
    let mut summaries = Vec::new();
    for path in &all {
        let name = path.strip_prefix(&dir).unwrap_or(path).display().to_string();
        let clip = skeleton.read_amc(path, ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(clip.fps, 120.0);
        summaries.push(check(&name, &clip, Profile::CmuAsf, HUMAN, 0.2));
    }
    report("CMU AMC", &summaries);
}

/// The project's derived kick events (foot-height peaks): at each, the labelled side's
/// foot is far above the other and above the waist, so left and right and the ASF joint
/// math agree with them.
#[test]
fn mocap_cmu_kicks_lift_the_labelled_foot() {
    let Some(dir) = common::shared_data() else { return };
    let events = std::fs::read_to_string(dir.join("cmu-135-asfamc/DERIVED_kick_events.tsv")).expect("events");
    let skeleton =
        AsfSkeleton::read(dir.join("cmu-135-asfamc/135.asf"), ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut clips: Vec<(String, Clip)> = Vec::new();
    let mut checked = 0;
    for line in events.lines().filter(|l| !l.starts_with('#') && !l.starts_with("file")) {
        let cols: Vec<&str> = line.split('\t').collect();
        let (take, frame, side) = (cols[0], cols[1].parse::<usize>().expect("frame"), cols[3]);
        if !clips.iter().any(|(t, _)| t == take) {
            let clip = skeleton
                .read_amc(dir.join(format!("cmu-135-asfamc/{take}.amc")), ReadOptions::default())
                .unwrap_or_else(|e| panic!("{e}"));
            clips.push((take.to_string(), clip));
        }
        let clip = &clips.iter().find(|(t, _)| t == take).expect("clip").1;
        let rig = SiteRig::cmu_asf(&clip.skeleton).expect("rig");
        let mut joints = rig.scratch();
        let mut out = [Pose::IDENTITY; 15];
        rig.poses(clip, frame, &mut joints, &mut out);
        let (kick, stand) = match side {
            "R" => (Site::RightFoot, Site::LeftFoot),
            _ => (Site::LeftFoot, Site::RightFoot),
        };
        let (k, s) = (at(&out, kick).z, at(&out, stand).z);
        assert!(k < s - 0.8, "{take} frame {frame}: {kick} at {k}, {stand} at {s}");
        assert!(k < at(&out, Site::Waist).z, "{take} frame {frame}: kick below the waist");
        checked += 1;
    }
    assert_eq!(checked, 14);
}

#[test]
fn mocap_truncated_copies_name_file_and_line() {
    let Some(dir) = common::shared_data() else { return };
    let tmp = tempfile::tempdir().expect("tempdir");

    let bvh_src = dir.join("hachaj-shorinryu-techniques/ShoriunRiu_1/age_uke_left/sample0.bvh");
    let text = std::fs::read_to_string(&bvh_src).expect("sample");
    let cut = tmp.path().join("cut.bvh");
    std::fs::write(&cut, &text[..text.len() * 2 / 3]).expect("write");
    let e = bvh::read_with(&cut, ReadOptions::default().with_fps(100.0)).expect_err("truncated BVH must fail");
    let msg = e.to_string();
    let line = e.line().expect("a line");
    assert!(msg.starts_with(&format!("{}:{line}: ", cut.display())), "{msg}");
    assert!(msg.contains("values") || msg.contains("truncated"), "{msg}");
    // Cut at a line boundary: whole frames missing.
    let lines: Vec<&str> = text.lines().collect();
    let whole = tmp.path().join("whole.bvh");
    std::fs::write(&whole, lines[..lines.len() - 10].join("\n")).expect("write");
    let e = bvh::read_with(&whole, ReadOptions::default().with_fps(100.0)).expect_err("must fail");
    assert_eq!(e.line(), Some(lines.len() - 9), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");

    let amc_src = dir.join("cmu-135-asfamc/135_08.amc");
    let text = std::fs::read_to_string(&amc_src).expect("amc");
    let cut = tmp.path().join("cut.amc");
    std::fs::write(&cut, &text[..text.len() / 2]).expect("write");
    let skeleton = AsfSkeleton::read(dir.join("cmu-135-asfamc/135.asf"), ReadOptions::default()).expect("asf");
    let e = skeleton.read_amc(&cut, ReadOptions::default()).expect_err("truncated AMC must fail");
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("{}:{}: ", cut.display(), e.line().expect("line"))), "{msg}");
}

#[test]
fn mocap_real_clip_survives_a_bvh_round_trip() {
    let Some(dir) = common::shared_data() else { return };
    let path = dir.join("hachaj-rmocap/heian.nidan.bvh");
    let clip = bvh::read(&path).unwrap_or_else(|e| panic!("{e}"));
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("heian.bvh");
    bvh::write_file(&clip, &out).expect("write");
    let back = bvh::load(&out, ReadOptions::default()).expect("read back");
    assert_eq!(back.axes, FileAxes::STANDARD);
    assert_eq!(back.clip.frames(), clip.frames());
    let rig = SiteRig::detect(&clip.skeleton).expect("rig");
    let (mut ja, mut jb) = (rig.scratch(), rig.scratch());
    let (mut a, mut b) = ([Pose::IDENTITY; 15], [Pose::IDENTITY; 15]);
    for k in (0..clip.frames()).step_by(97) {
        rig.poses(&clip, k, &mut ja, &mut a);
        rig.poses(&back.clip, k, &mut jb, &mut b);
        for (p, q) in a.iter().zip(&b) {
            assert!(p.pos.distance(q.pos) < 1e-4, "frame {k}");
            assert!(p.rot.dot(q.rot).abs() > 1.0 - 1e-5, "frame {k}");
        }
    }
}
