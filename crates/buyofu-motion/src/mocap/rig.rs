//! Where the 15 sensors sit on a skeleton: the site rig.
//!
//! A sensor strapped to a body segment moves with that segment. Each [`Site`] is therefore
//! tied to one joint of the skeleton whose global rotation is the sensor's orientation
//! (the segment's rotation: identity when the segment is as in the clip's rest pose, which
//! stands facing +X in every reader's output), and to a point on the segment for its
//! position. The choice, per site:
//!
//! | site | position | orientation |
//! |---|---|---|
//! | head | middle of the head (head joint → its end) | head |
//! | chest | middle of the chest segment (chest joint → the next joint towards the head) | chest |
//! | waist | the root (pelvis) | root |
//! | upper arm | middle of the upper arm (shoulder → elbow) | upper arm |
//! | forearm | middle of the forearm (elbow → wrist) | forearm (CMU: `rwrist`, which carries the forearm's twist) |
//! | hand | the wrist (the hand joint) | hand |
//! | thigh | middle of the thigh (hip → knee) | thigh |
//! | shin | middle of the shin (knee → ankle) | shin |
//! | foot | the ankle (the foot joint) | foot |
//!
//! Straps sit mid-segment on the limbs, where they are least disturbed by muscle and the
//! joint's skin; hands and feet use the joint itself because several recordings (the
//! Shorin-ryu clips, the suit's hands) have no end site to define a segment's middle, and
//! one placement for all files keeps them comparable.
//!
//! Profiles name the joints: [`SiteRig::cmu_asf`] (CMU ASF bones), [`SiteRig::suit_bvh`] (the
//! Hachaj suit), and [`SiteRig::named`] for every other skeleton: the hierarchy
//! [`matcher`](super::matcher) finds pelvis, chest, head and the limb chains from the joint
//! tree, names only telling sides and ends. [`SiteRig::detect`] picks one by the names
//! present.

use crate::frame::Pose;
use crate::mocap::axes::plain_name;
use crate::mocap::matcher::{match_skeleton, Anatomy, Limb, MatchError};
use crate::mocap::skeleton::{Clip, Skeleton};
use crate::mocap::user_sites::UserSites;
use crate::site::Site;
use std::fmt;

/// How one site is computed from the global joint poses: the position is
/// `lerp(joints[from], joints[to], t)`, the orientation `joints[orient].rot`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SiteSpec {
    pub orient: usize,
    pub from: usize,
    pub to: usize,
    pub t: f32,
}

/// Which naming a rig was built from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Profile {
    CmuAsf,
    SuitBvh,
    Named,
    /// A file `buyofu export` wrote: joints named after the 15 sites, each site at its joint.
    Export,
    /// Every site from the user's `--sites` file.
    User,
}

impl fmt::Display for Profile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Profile::CmuAsf => "CMU ASF",
            Profile::SuitBvh => "suit BVH",
            Profile::Named => "hierarchy",
            Profile::Export => "buyofu export",
            Profile::User => "--sites",
        })
    }
}

/// The skeleton does not fit a profile.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RigError {
    #[error("skeleton does not fit the {profile} site profile: missing {}", .missing.join("; "))]
    Missing {
        profile: Profile,
        /// One entry per site: the site and the joint names that would do.
        missing: Vec<String>,
    },
    #[error("{profile} site profile: {site} runs from joint '{from}' to '{to}', which is not below it")]
    NotAChain { profile: Profile, site: Site, from: String, to: String },
    #[error("cannot place the 15 sites on this skeleton: {0}")]
    Unmatched(#[from] MatchError),
    #[error("the rig was built for a skeleton of {rig} joints, the clip has {clip}")]
    Mismatch { rig: usize, clip: usize },
    #[error("{0}")]
    Sites(String),
    #[error("{source}; {path} places only {given} of the 15 sites (give all 15 when the skeleton cannot be matched)")]
    Incomplete { path: String, given: usize, source: Box<RigError> },
}

/// Where a segment's far end is.
#[derive(Clone, Copy)]
enum End {
    /// No segment: the joint itself.
    Joint,
    /// The joint's first child (an end site), or the joint itself when it has none.
    FirstChild,
    /// The child of this joint on the way to the head site's joint.
    TowardHead,
    /// The joint of another site (its `from`).
    Site(Site),
}

/// One row of a profile: the site, joint name candidates (first found wins) for the
/// segment's start, for the orientation (None: the same joint), the end and the fraction.
struct Row {
    site: Site,
    from: &'static [&'static str],
    orient: Option<&'static [&'static str]>,
    end: End,
    t: f32,
}

const fn row(site: Site, from: &'static [&'static str], end: End, t: f32) -> Row {
    Row { site, from, orient: None, end, t }
}

const MID: f32 = 0.5;

const CMU: [Row; 15] = [
    row(Site::Head, &["head"], End::FirstChild, MID),
    row(Site::Chest, &["thorax"], End::TowardHead, MID),
    row(Site::Waist, &["root"], End::Joint, 0.0),
    row(Site::RightUpperArm, &["rhumerus"], End::Site(Site::RightForearm), MID),
    Row {
        site: Site::RightForearm,
        from: &["rradius"],
        orient: Some(&["rwrist"]),
        end: End::Site(Site::RightHand),
        t: MID,
    },
    row(Site::RightHand, &["rhand"], End::Joint, 0.0),
    row(Site::LeftUpperArm, &["lhumerus"], End::Site(Site::LeftForearm), MID),
    Row {
        site: Site::LeftForearm,
        from: &["lradius"],
        orient: Some(&["lwrist"]),
        end: End::Site(Site::LeftHand),
        t: MID,
    },
    row(Site::LeftHand, &["lhand"], End::Joint, 0.0),
    row(Site::RightThigh, &["rfemur"], End::Site(Site::RightShin), MID),
    row(Site::RightShin, &["rtibia"], End::Site(Site::RightFoot), MID),
    row(Site::RightFoot, &["rfoot"], End::Joint, 0.0),
    row(Site::LeftThigh, &["lfemur"], End::Site(Site::LeftShin), MID),
    row(Site::LeftShin, &["ltibia"], End::Site(Site::LeftFoot), MID),
    row(Site::LeftFoot, &["lfoot"], End::Joint, 0.0),
];

const SUIT: [Row; 15] = [
    row(Site::Head, &["head"], End::FirstChild, MID),
    row(Site::Chest, &["chest"], End::TowardHead, MID),
    row(Site::Waist, &["hips"], End::Joint, 0.0),
    row(Site::RightUpperArm, &["rightarm"], End::Site(Site::RightForearm), MID),
    row(Site::RightForearm, &["rightforearm"], End::Site(Site::RightHand), MID),
    row(Site::RightHand, &["righthand"], End::Joint, 0.0),
    row(Site::LeftUpperArm, &["leftarm"], End::Site(Site::LeftForearm), MID),
    row(Site::LeftForearm, &["leftforearm"], End::Site(Site::LeftHand), MID),
    row(Site::LeftHand, &["lefthand"], End::Joint, 0.0),
    row(Site::RightThigh, &["rightthigh"], End::Site(Site::RightShin), MID),
    row(Site::RightShin, &["rightleg"], End::Site(Site::RightFoot), MID),
    row(Site::RightFoot, &["rightfoot"], End::Joint, 0.0),
    row(Site::LeftThigh, &["leftthigh"], End::Site(Site::LeftShin), MID),
    row(Site::LeftShin, &["leftleg"], End::Site(Site::LeftFoot), MID),
    row(Site::LeftFoot, &["leftfoot"], End::Joint, 0.0),
];

/// The 15 sites of [`Site::ALL`] on one skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteRig {
    profile: Profile,
    specs: [SiteSpec; 15],
    joints: usize,
    /// Why each site sits where it does, in [`Site::ALL`] order (for `buyofu inspect`).
    why: [String; 15],
}

impl SiteRig {
    /// CMU ASF bone names (`root`, `thorax`, `head`, `rhumerus`, `rradius`, `rwrist`,
    /// `rhand`, `rfemur`, `rtibia`, `rfoot`, and the `l…` side).
    pub fn cmu_asf(skeleton: &Skeleton) -> Result<SiteRig, RigError> {
        build(Profile::CmuAsf, &CMU, skeleton)
    }

    /// The Hachaj suit's names (`Hips`, `Chest`, `Neck`, `Head`, `RightArm`, `RightForearm`,
    /// `RightHand`, `RightThigh`, `RightLeg`, `RightFoot`, and the `Left…` side).
    pub fn suit_bvh(skeleton: &Skeleton) -> Result<SiteRig, RigError> {
        build(Profile::SuitBvh, &SUIT, skeleton)
    }

    /// Any humanoid skeleton, by its hierarchy ([`matcher`](super::matcher)).
    pub fn named(skeleton: &Skeleton) -> Result<SiteRig, RigError> {
        SiteRig::from_anatomy(&match_skeleton(skeleton)?, skeleton)
    }

    /// The rig on the joints the matcher found: mid-segment straps on the limbs, the head
    /// from its joint to its first child, the chest from its joint to the next joint
    /// towards the head, as in the table above.
    pub fn from_anatomy(a: &Anatomy, skeleton: &Skeleton) -> Result<SiteRig, RigError> {
        let at = |from: usize, to: usize, t: f32| SiteSpec { orient: from, from, to, t };
        let joint = |j: usize| at(j, j, 0.0);
        let head_end = skeleton.children(a.head).next().unwrap_or(a.head);
        let chest_end = skeleton.child_toward(a.chest, a.head).unwrap_or(a.chest);
        let limb = |l: &Limb, upper: Site, middle: Site, end: Site| {
            [(upper, at(l.upper, l.middle, MID)), (middle, at(l.middle, l.end, MID)), (end, joint(l.end))]
        };
        let [ra, la] = &a.arms;
        let [rl, ll] = &a.legs;
        let mut specs = [joint(0); 15];
        let rows = [
            (Site::Head, at(a.head, head_end, MID)),
            (Site::Chest, at(a.chest, chest_end, MID)),
            (Site::Waist, joint(a.pelvis)),
        ]
        .into_iter()
        .chain(limb(ra, Site::RightUpperArm, Site::RightForearm, Site::RightHand))
        .chain(limb(la, Site::LeftUpperArm, Site::LeftForearm, Site::LeftHand))
        .chain(limb(rl, Site::RightThigh, Site::RightShin, Site::RightFoot))
        .chain(limb(ll, Site::LeftThigh, Site::LeftShin, Site::LeftFoot));
        for (site, spec) in rows {
            if !skeleton.is_ancestor(spec.from, spec.to) {
                let name = |i: usize| skeleton.joints()[i].name.clone();
                return Err(RigError::NotAChain {
                    profile: Profile::Named,
                    site,
                    from: name(spec.from),
                    to: name(spec.to),
                });
            }
            specs[site.default_index()] = spec;
        }
        Ok(SiteRig { profile: Profile::Named, specs, joints: skeleton.len(), why: a.why.clone() })
    }

    /// The rig of a file `buyofu export` wrote: joints named exactly after the 15 sites,
    /// each site at its own joint, turning with it.
    pub fn export(skeleton: &Skeleton) -> Option<SiteRig> {
        let mut specs = [SiteSpec { orient: 0, from: 0, to: 0, t: 0.0 }; 15];
        let mut why: [String; 15] = Default::default();
        for (k, site) in Site::ALL.into_iter().enumerate() {
            let j = skeleton.joints().iter().position(|j| j.name == site.name())?;
            specs[k] = SiteSpec { orient: j, from: j, to: j, t: 0.0 };
            why[k] = format!("profile buyofu export: named '{}'", site.name());
        }
        Some(SiteRig { profile: Profile::Export, specs, joints: skeleton.len(), why })
    }

    /// [`SiteRig::detect`], then the user's sites over it: the sites `user` gives replace the
    /// detected ones; when detection fails, `user` must give all 15.
    pub fn detect_with(skeleton: &Skeleton, user: Option<&UserSites>) -> Result<SiteRig, RigError> {
        let Some(user) = user else { return SiteRig::detect(skeleton) };
        let resolved = user.resolve(skeleton).map_err(|e| RigError::Sites(e.to_string()))?;
        let mut rig = match SiteRig::detect(skeleton) {
            Ok(r) => r,
            Err(_) if user.complete() => SiteRig {
                profile: Profile::User,
                specs: [SiteSpec { orient: 0, from: 0, to: 0, t: 0.0 }; 15],
                joints: skeleton.len(),
                why: Default::default(),
            },
            Err(e) => {
                return Err(RigError::Incomplete {
                    path: user.path.display().to_string(),
                    given: user.sites.len(),
                    source: Box::new(e),
                })
            }
        };
        for (r, u) in resolved.iter().zip(&user.sites) {
            let k = r.site.default_index();
            rig.specs[k] = SiteSpec { orient: r.orient, from: r.from, to: r.to, t: r.t };
            rig.why[k] = user.why(u);
        }
        Ok(rig)
    }

    /// Picks the profile by the names present: CMU when `rhumerus` and `thorax` exist, the
    /// suit when `SpineLow` and `RightThigh` exist, else the common names.
    pub fn detect(skeleton: &Skeleton) -> Result<SiteRig, RigError> {
        let has = |n: &str| find(skeleton, &[n]).is_some();
        if let Some(rig) = SiteRig::export(skeleton) {
            Ok(rig)
        } else if has("rhumerus") && has("thorax") {
            SiteRig::cmu_asf(skeleton)
        } else if has("spinelow") && has("rightthigh") {
            SiteRig::suit_bvh(skeleton)
        } else {
            SiteRig::named(skeleton)
        }
    }

    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// The joints of the skeleton the rig was built for.
    pub fn joint_count(&self) -> usize {
        self.joints
    }

    /// Why `site` sits where it does: the matcher's reason, the profile's joint name or the
    /// `--sites` line.
    pub fn why(&self, site: Site) -> &str {
        &self.why[site.default_index()]
    }

    /// How `site` is computed.
    pub fn spec(&self, site: Site) -> SiteSpec {
        self.specs[site.default_index()]
    }

    /// A scratch buffer for [`SiteRig::poses`] (one pose per joint); make it once.
    pub fn scratch(&self) -> Vec<Pose> {
        vec![Pose::IDENTITY; self.joints]
    }

    /// The 15 site poses of frame `frame` of `clip`, in [`Site::ALL`] order. `scratch`
    /// receives the global joint poses (one per joint). No allocation.
    ///
    /// Panics if `clip` is not of the rig's skeleton size, `scratch` is of another length or
    /// `frame` is out of range (programming errors, not input).
    pub fn poses(&self, clip: &Clip, frame: usize, scratch: &mut [Pose], out: &mut [Pose; 15]) {
        assert_eq!(clip.skeleton.len(), self.joints, "rig and clip skeletons differ");
        clip.forward(frame, scratch);
        self.poses_from_joints(scratch, out);
    }

    /// The 15 site poses from global joint poses (for callers that run FK themselves).
    pub fn poses_from_joints(&self, joints: &[Pose], out: &mut [Pose; 15]) {
        assert_eq!(joints.len(), self.joints, "one joint pose per joint");
        for (o, s) in out.iter_mut().zip(self.specs.iter()) {
            *o = Pose { pos: joints[s.from].pos.lerp(joints[s.to].pos, s.t), rot: joints[s.orient].rot };
        }
    }
}

/// The first joint whose plain name is one of `names` (in the order of `names`).
fn find(skeleton: &Skeleton, names: &[&str]) -> Option<usize> {
    let plain: Vec<String> = skeleton.joints().iter().map(|j| plain_name(&j.name)).collect();
    names.iter().find_map(|n| plain.iter().position(|p| p == n))
}

fn build(profile: Profile, rows: &[Row; 15], skeleton: &Skeleton) -> Result<SiteRig, RigError> {
    let mut from = [None; 15];
    let mut orient = [None; 15];
    let mut missing = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        from[k] = find(skeleton, r.from);
        orient[k] = match r.orient {
            Some(names) => find(skeleton, names),
            None => from[k],
        };
        for (found, names) in [(from[k], Some(r.from)), (orient[k], r.orient)] {
            if let (None, Some(names)) = (found, names) {
                missing.push(format!("{} (one of {})", r.site, names.join(", ")));
            }
        }
    }
    missing.dedup();
    if !missing.is_empty() {
        return Err(RigError::Missing { profile, missing });
    }
    let at = |site: Site| from[site.default_index()].unwrap_or(0);
    let head = at(Site::Head);
    let mut specs = [SiteSpec { orient: 0, from: 0, to: 0, t: 0.0 }; 15];
    let mut why: [String; 15] = Default::default();
    for (k, r) in rows.iter().enumerate() {
        let a = from[k].unwrap_or(0);
        let to = match r.end {
            End::Joint => a,
            End::FirstChild => skeleton.children(a).next().unwrap_or(a),
            End::TowardHead => skeleton.child_toward(a, head).unwrap_or(a),
            End::Site(s) => at(s),
        };
        if !skeleton.is_ancestor(a, to) {
            let name = |i: usize| skeleton.joints()[i].name.clone();
            return Err(RigError::NotAChain { profile, site: r.site, from: name(a), to: name(to) });
        }
        specs[k] = SiteSpec { orient: orient[k].unwrap_or(a), from: a, to, t: r.t };
        let o = orient[k].unwrap_or(a);
        why[k] = format!("profile {profile}: named '{}'", skeleton.joints()[a].name);
        if o != a {
            why[k].push_str(&format!(", turning with '{}'", skeleton.joints()[o].name));
        }
    }
    Ok(SiteRig { profile, specs, joints: skeleton.len(), why })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::mocap::skeleton::Joint;
    use glam::{Quat, Vec3};

    /// A skeleton from (name, parent name, offset) rows in the tracker frame.
    pub(crate) fn skeleton(rows: &[(&str, &str, [f32; 3])]) -> Skeleton {
        let mut joints: Vec<Joint> = Vec::new();
        for (name, parent, offset) in rows {
            let parent = joints.iter().position(|j| j.name == *parent);
            joints.push(Joint { name: name.to_string(), parent, offset: Vec3::from_array(*offset) });
        }
        Skeleton::new(joints).expect("valid skeleton")
    }

    /// A mixamo-named T-pose in the tracker frame (metres), hips 1 m up.
    pub(crate) fn mixamo() -> Skeleton {
        skeleton(&[
            ("mixamorig:Hips", "", [0.0, 0.0, -1.0]),
            ("mixamorig:Spine", "mixamorig:Hips", [0.0, 0.0, -0.1]),
            ("mixamorig:Spine1", "mixamorig:Spine", [0.0, 0.0, -0.1]),
            ("mixamorig:Spine2", "mixamorig:Spine1", [0.0, 0.0, -0.1]),
            ("mixamorig:Neck", "mixamorig:Spine2", [0.0, 0.0, -0.2]),
            ("mixamorig:Head", "mixamorig:Neck", [0.0, 0.0, -0.1]),
            ("mixamorig:HeadTop_End", "mixamorig:Head", [0.0, 0.0, -0.2]),
            ("mixamorig:RightShoulder", "mixamorig:Spine2", [0.0, 0.05, -0.15]),
            ("mixamorig:RightArm", "mixamorig:RightShoulder", [0.0, 0.15, 0.0]),
            ("mixamorig:RightForeArm", "mixamorig:RightArm", [0.0, 0.3, 0.0]),
            ("mixamorig:RightHand", "mixamorig:RightForeArm", [0.0, 0.25, 0.0]),
            ("mixamorig:LeftShoulder", "mixamorig:Spine2", [0.0, -0.05, -0.15]),
            ("mixamorig:LeftArm", "mixamorig:LeftShoulder", [0.0, -0.15, 0.0]),
            ("mixamorig:LeftForeArm", "mixamorig:LeftArm", [0.0, -0.3, 0.0]),
            ("mixamorig:LeftHand", "mixamorig:LeftForeArm", [0.0, -0.25, 0.0]),
            ("mixamorig:RightUpLeg", "mixamorig:Hips", [0.0, 0.1, 0.0]),
            ("mixamorig:RightLeg", "mixamorig:RightUpLeg", [0.0, 0.0, 0.45]),
            ("mixamorig:RightFoot", "mixamorig:RightLeg", [0.0, 0.0, 0.45]),
            ("mixamorig:RightToeBase", "mixamorig:RightFoot", [0.15, 0.0, 0.05]),
            ("mixamorig:LeftUpLeg", "mixamorig:Hips", [0.0, -0.1, 0.0]),
            ("mixamorig:LeftLeg", "mixamorig:LeftUpLeg", [0.0, 0.0, 0.45]),
            ("mixamorig:LeftFoot", "mixamorig:LeftLeg", [0.0, 0.0, 0.45]),
            ("mixamorig:LeftToeBase", "mixamorig:LeftFoot", [0.15, 0.0, 0.05]),
        ])
    }

    #[test]
    fn profile_rows_follow_the_sensor_order() {
        for rows in [&CMU, &SUIT] {
            for (r, site) in rows.iter().zip(Site::ALL) {
                assert_eq!(r.site, site);
            }
        }
    }

    #[test]
    fn mixamo_names_pick_the_upper_arm_not_the_clavicle() {
        let s = mixamo();
        let rig = SiteRig::detect(&s).expect("rig");
        assert_eq!(rig.profile(), Profile::Named);
        let name = |i: usize| s.joints()[i].name.as_str();
        let arm = rig.spec(Site::RightUpperArm);
        assert_eq!((name(arm.from), name(arm.to)), ("mixamorig:RightArm", "mixamorig:RightForeArm"));
        let chest = rig.spec(Site::Chest);
        assert_eq!((name(chest.from), name(chest.to)), ("mixamorig:Spine2", "mixamorig:Neck"));
        let head = rig.spec(Site::Head);
        assert_eq!(name(head.to), "mixamorig:HeadTop_End");
    }

    #[test]
    fn sites_sit_mid_segment_and_at_hands_and_feet() {
        let s = mixamo();
        let rig = SiteRig::named(&s).expect("rig");
        let mut joints = rig.scratch();
        s.rest_pose(&mut joints);
        let mut out = [Pose::IDENTITY; 15];
        rig.poses_from_joints(&joints, &mut out);
        let at = |site: Site| out[site.default_index()].pos;
        let close = |a: Vec3, b: [f32; 3]| (a - Vec3::from_array(b)).length() < 1e-6;
        assert!(close(at(Site::Waist), [0.0, 0.0, -1.0]));
        assert!(close(at(Site::Chest), [0.0, 0.0, -1.4]));
        assert!(close(at(Site::Head), [0.0, 0.0, -1.7]));
        assert!(close(at(Site::RightUpperArm), [0.0, 0.35, -1.45]));
        assert!(close(at(Site::RightForearm), [0.0, 0.625, -1.45]));
        assert!(close(at(Site::RightHand), [0.0, 0.75, -1.45]));
        assert!(close(at(Site::LeftThigh), [0.0, -0.1, -0.775]));
        assert!(close(at(Site::LeftShin), [0.0, -0.1, -0.325]));
        assert!(close(at(Site::LeftFoot), [0.0, -0.1, -0.1]));
    }

    #[test]
    fn orientation_is_the_segment_rotation() {
        let s = mixamo();
        let rig = SiteRig::named(&s).expect("rig");
        let n = s.len();
        let turn = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let mut local = vec![Quat::IDENTITY; n];
        let arm = s.find("mixamorig:RightArm").expect("arm");
        local[arm] = turn;
        let mut joints = rig.scratch();
        s.forward(Vec3::ZERO, &local, &mut joints);
        let mut out = [Pose::IDENTITY; 15];
        rig.poses_from_joints(&joints, &mut out);
        for site in [Site::RightUpperArm, Site::RightForearm, Site::RightHand] {
            assert!(out[site.default_index()].rot.abs_diff_eq(turn, 1e-6), "{site}");
        }
        assert!(out[Site::LeftHand.default_index()].rot.abs_diff_eq(Quat::IDENTITY, 1e-6));
        // The arm turned from +Y to +Z (down): the hand hangs 0.55 m below the shoulder.
        let hand = out[Site::RightHand.default_index()].pos;
        assert!((hand - Vec3::new(0.0, 0.2, -1.45 + 0.55)).length() < 1e-5, "{hand}");
    }

    #[test]
    fn missing_joints_are_listed() {
        let s = skeleton(&[
            ("Hips", "", [0.0; 3]),
            ("Spine", "Hips", [0.0, 0.0, -0.3]),
            ("Head", "Spine", [0.0, 0.0, -0.3]),
            ("RightArm", "Spine", [0.0, 0.2, 0.0]),
            ("Thing_R", "RightArm", [0.0, 0.2, 0.0]),
        ]);
        let e = SiteRig::detect(&s).unwrap_err();
        let msg = e.to_string();
        assert_eq!(msg, "cannot place the 15 sites on this skeleton: no joint is named like a right hand", "{msg}");
        let RigError::Unmatched(m) = e else { panic!("{e}") };
        assert_eq!(m.candidates, ["Thing_R"]);
        assert!(SiteRig::cmu_asf(&s).unwrap_err().to_string().contains("CMU ASF"));
    }

    #[test]
    fn an_arm_without_an_upper_segment_is_refused() {
        // The hand hangs straight off the chest's child: no upper arm, no forearm.
        let mut rows: Vec<(&str, &str, [f32; 3])> = Vec::new();
        for (n, p) in [
            ("Hips", ""),
            ("Chest", "Hips"),
            ("Neck", "Chest"),
            ("Head", "Neck"),
            ("RightForeArm", "Chest"),
            ("RightHand", "RightForeArm"),
            ("LeftArm", "Chest"),
            ("LeftForeArm", "LeftArm"),
            ("LeftHand", "LeftForeArm"),
            ("RightUpLeg", "Hips"),
            ("RightLeg", "RightUpLeg"),
            ("RightFoot", "RightLeg"),
            ("LeftUpLeg", "Hips"),
            ("LeftLeg", "LeftUpLeg"),
            ("LeftFoot", "LeftLeg"),
        ] {
            rows.push((n, p, [0.0, 0.0, -0.1]));
        }
        let e = SiteRig::named(&skeleton(&rows)).unwrap_err();
        assert!(e.to_string().contains("right arm is too short"), "{e}");
    }

    #[test]
    fn detect_knows_cmu_and_suit_names() {
        let cmu: Vec<(&str, &str, [f32; 3])> = [
            ("root", ""),
            ("lowerback", "root"),
            ("thorax", "lowerback"),
            ("lowerneck", "thorax"),
            ("head", "lowerneck"),
            ("rhumerus", "thorax"),
            ("rradius", "rhumerus"),
            ("rwrist", "rradius"),
            ("rhand", "rwrist"),
            ("lhumerus", "thorax"),
            ("lradius", "lhumerus"),
            ("lwrist", "lradius"),
            ("lhand", "lwrist"),
            ("rfemur", "root"),
            ("rtibia", "rfemur"),
            ("rfoot", "rtibia"),
            ("lfemur", "root"),
            ("ltibia", "lfemur"),
            ("lfoot", "ltibia"),
        ]
        .iter()
        .map(|&(n, p)| (n, p, [0.0, 0.0, -0.1]))
        .collect();
        let s = skeleton(&cmu);
        let rig = SiteRig::detect(&s).expect("cmu");
        assert_eq!(rig.profile(), Profile::CmuAsf);
        let forearm = rig.spec(Site::RightForearm);
        let name = |i: usize| s.joints()[i].name.as_str();
        assert_eq!((name(forearm.from), name(forearm.to), name(forearm.orient)), ("rradius", "rhand", "rwrist"));
        assert_eq!(name(rig.spec(Site::Chest).to), "lowerneck");

        let suit: Vec<(&str, &str, [f32; 3])> = [
            ("Hips", ""),
            ("LeftThigh", "Hips"),
            ("LeftLeg", "LeftThigh"),
            ("LeftFoot", "LeftLeg"),
            ("RightThigh", "Hips"),
            ("RightLeg", "RightThigh"),
            ("RightFoot", "RightLeg"),
            ("SpineLow", "Hips"),
            ("SpineMid", "SpineLow"),
            ("Chest", "SpineMid"),
            ("LeftShoulder", "Chest"),
            ("LeftArm", "LeftShoulder"),
            ("LeftForearm", "LeftArm"),
            ("LeftHand", "LeftForearm"),
            ("RightShoulder", "Chest"),
            ("RightArm", "RightShoulder"),
            ("RightForearm", "RightArm"),
            ("RightHand", "RightForearm"),
            ("Neck", "Chest"),
            ("Head", "Neck"),
            ("Head_end", "Head"),
        ]
        .iter()
        .map(|&(n, p)| (n, p, [0.0, 0.0, -0.1]))
        .collect();
        let s = skeleton(&suit);
        let rig = SiteRig::detect(&s).expect("suit");
        assert_eq!(rig.profile(), Profile::SuitBvh);
        assert_eq!(s.joints()[rig.spec(Site::RightUpperArm).from].name, "RightArm");
        assert_eq!(s.joints()[rig.spec(Site::Head).to].name, "Head_end");
    }
}
