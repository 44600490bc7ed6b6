//! Finding the body in a joint tree: the skeleton matcher.
//!
//! Files from other tools agree on the shape of a human skeleton, not on its names. The
//! matcher therefore reads the hierarchy: the **pelvis** is the joint where the legs and the
//! spine branch (the lowest common ancestor of the head and both feet, whatever root lies
//! above it: a ground joint, a `Bip01`); the **chest** is where the arms branch; each limb is
//! the chain from its branch point down to its end (hand, foot), and its segments are counted
//! back from the end: the forearm is the hand's parent, the upper arm the forearm's, the
//! shin the foot's, the thigh the shin's. Names ([`super::names`]) only pick the three kinds
//! of end joint (head, hands, feet), tell left from right, skip twist and roll helpers that
//! sit in a chain, and settle the one real ambiguity (a CMU `wrist` between forearm and
//! hand: the named forearm wins over the hand's parent). A segment split in numbered parts
//! (rigify's `upper_arm.L`, `upper_arm.L.001`) counts from its first part; a skeleton that
//! names no head (rigify's head is `DEF-spine.006`) takes the top of the one unbranched
//! chain above where the arms branch; IK targets and controls (`ik_foot_l`) are never ends.
//!
//! Every choice is recorded with its reason, for `buyofu inspect`.

use crate::mocap::names::{self, NameInfo, Segment, Side};
use crate::mocap::skeleton::Skeleton;
use crate::site::Site;

/// A limb: the joints that carry its three sites.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limb {
    /// Upper arm or thigh.
    pub upper: usize,
    /// Forearm or shin.
    pub middle: usize,
    /// Hand or foot.
    pub end: usize,
}

/// The joints a human skeleton is made of, as the sites need them.
#[derive(Clone, Debug, PartialEq)]
pub struct Anatomy {
    pub pelvis: usize,
    pub chest: usize,
    pub head: usize,
    /// Right, then left.
    pub arms: [Limb; 2],
    /// Right, then left.
    pub legs: [Limb; 2],
    /// Why each site's joint was chosen, in [`Site::ALL`] order.
    pub why: [String; 15],
}

/// Why a skeleton is not a (single) human one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{reason}")]
pub struct MatchError {
    pub reason: String,
    /// The joints that came closest to what was missing (names).
    pub candidates: Vec<String>,
}

fn fail(reason: impl Into<String>) -> MatchError {
    MatchError { reason: reason.into(), candidates: Vec::new() }
}

struct Tree<'a> {
    s: &'a Skeleton,
    info: Vec<NameInfo>,
    depth: Vec<usize>,
}

impl<'a> Tree<'a> {
    fn new(s: &'a Skeleton) -> Tree<'a> {
        let info = s.joints().iter().map(|j| names::info(&j.name)).collect();
        let mut depth = vec![0; s.len()];
        for (i, j) in s.joints().iter().enumerate() {
            depth[i] = j.parent.map_or(0, |p| depth[p] + 1);
        }
        Tree { s, info, depth }
    }

    fn name(&self, i: usize) -> &str {
        &self.s.joints()[i].name
    }

    fn lca(&self, mut a: usize, mut b: usize) -> usize {
        while a != b {
            if self.depth[a] >= self.depth[b] {
                a = self.s.parent(a).unwrap_or(0);
            } else {
                b = self.s.parent(b).unwrap_or(0);
            }
        }
        a
    }

    /// The joints strictly between `top` and its descendant `bottom`, top down, without
    /// twist and roll helpers.
    fn between(&self, top: usize, bottom: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut k = self.s.parent(bottom);
        while let Some(i) = k {
            if i == top {
                break;
            }
            if self.info[i].segment != Some(Segment::Twist) {
                path.push(i);
            }
            k = self.s.parent(i);
        }
        path.reverse();
        path
    }

    /// The topmost joints of `segment` (on `side`, if given): none of them below another.
    fn topmost(&self, segment: Segment, side: Option<Side>) -> Vec<usize> {
        let all: Vec<usize> = (0..self.s.len())
            .filter(|&i| self.info[i].segment == Some(segment) && (side.is_none() || self.info[i].side == side))
            .collect();
        all.iter().copied().filter(|&i| !all.iter().any(|&a| a != i && self.s.is_ancestor(a, i))).collect()
    }

    /// The one topmost joint of `segment` on `side`; an error names what was seen.
    fn one(&self, segment: Segment, side: Option<Side>, what: &str) -> Result<Option<usize>, MatchError> {
        let found = self.topmost(segment, side);
        match found.as_slice() {
            [] => Ok(None),
            [one] => Ok(Some(*one)),
            many => Err(MatchError {
                reason: format!("{} joints could be the {what} (two figures?)", many.len()),
                candidates: many.iter().map(|&i| self.name(i).to_string()).collect(),
            }),
        }
    }

    /// A leaf that only marks a segment's end: a BVH End Site (`<parent>_end`) or a name
    /// ending in `end`, `nub`, `tip` or `top` (`HeadTop_End`, `Bip01 HeadNub`).
    fn end_marker(&self, i: usize) -> bool {
        let leaf = self.s.children(i).next().is_none();
        let last = names::tokens(self.name(i)).pop().unwrap_or_default();
        leaf && (matches!(last.as_str(), "end" | "nub" | "tip" | "top")
            || self.s.parent(i).is_some_and(|p| self.name(i) == format!("{}_end", self.name(p))))
    }

    /// Joints whose name says no known segment: the likely misses.
    fn unplaced(&self) -> Vec<String> {
        (0..self.s.len()).filter(|&i| self.info[i].segment.is_none()).map(|i| self.name(i).to_string()).collect()
    }

    fn missing(&self, what: &str) -> MatchError {
        MatchError { reason: format!("no joint is named like a {what}"), candidates: self.unplaced() }
    }

    fn end(&self, segment: Segment, alt: Option<Segment>, side: Side, what: &str) -> Result<usize, MatchError> {
        if let Some(i) = self.one(segment, Some(side), what)? {
            return Ok(i);
        }
        if let Some(alt) = alt {
            if let Some(i) = self.one(alt, Some(side), what)? {
                return Ok(i);
            }
        }
        Err(self.missing(what))
    }
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Right => "right",
        Side::Left => "left",
    }
}

/// Finds the body's joints in `s`.
pub fn match_skeleton(s: &Skeleton) -> Result<Anatomy, MatchError> {
    let t = Tree::new(s);
    let named_head = t.one(Segment::Head, None, "head")?;
    let sides = [Side::Right, Side::Left];
    let mut hands = [0; 2];
    let mut feet = [0; 2];
    for (k, side) in sides.into_iter().enumerate() {
        let sn = side_name(side);
        // Without a head, the hands and feet decide nothing: say the head is missing.
        let no_head = |e: MatchError| {
            if named_head.is_none() && e.reason.starts_with("no joint") {
                t.missing("head")
            } else {
                e
            }
        };
        hands[k] = t.end(Segment::Hand, Some(Segment::Wrist), side, &format!("{sn} hand")).map_err(no_head)?;
        feet[k] = t.end(Segment::Foot, None, side, &format!("{sn} foot")).map_err(no_head)?;
    }
    let (head, head_why) = match named_head {
        Some(h) => (h, format!("'{}': the topmost joint named like a head", t.name(h))),
        None => {
            let h = spine_top(&t, hands, feet).ok_or_else(|| t.missing("head"))?;
            (
                h,
                format!(
                    "'{}': the top of the spine above where the arms branch (no joint is named like a head)",
                    t.name(h)
                ),
            )
        }
    };
    let (pelvis, pelvis_why) = pelvis(&t, head, feet)?;
    let (chest, chest_why) = chest(&t, pelvis, head, hands)?;
    let mut why: [String; 15] = Default::default();
    let mut arms = [Limb { upper: 0, middle: 0, end: 0 }; 2];
    let mut legs = arms;
    for (k, side) in sides.into_iter().enumerate() {
        let sn = side_name(side);
        let (arm, arm_why) = limb(&t, chest, hands[k], Segment::Forearm, &format!("{sn} arm"))?;
        let (leg, leg_why) = limb(&t, pelvis, feet[k], Segment::Shin, &format!("{sn} leg"))?;
        arms[k] = arm;
        legs[k] = leg;
        let (arm_sites, leg_sites) = if side == Side::Right {
            (
                [Site::RightUpperArm, Site::RightForearm, Site::RightHand],
                [Site::RightThigh, Site::RightShin, Site::RightFoot],
            )
        } else {
            ([Site::LeftUpperArm, Site::LeftForearm, Site::LeftHand], [Site::LeftThigh, Site::LeftShin, Site::LeftFoot])
        };
        for (sites, whys) in [(arm_sites, arm_why), (leg_sites, leg_why)] {
            for (site, w) in sites.into_iter().zip(whys) {
                why[site.default_index()] = w;
            }
        }
    }
    why[Site::Head.default_index()] = head_why;
    why[Site::Chest.default_index()] = chest_why;
    why[Site::Waist.default_index()] = pelvis_why;
    Ok(Anatomy { pelvis, chest, head, arms, legs, why })
}

/// The head of a skeleton that names none (rigify's `DEF-spine.006`): from where the arms
/// branch, the one branch that leads to neither a hand nor a foot, followed up while it does
/// not branch, end markers (`…_end`, `…Nub`) aside.
fn spine_top(t: &Tree, hands: [usize; 2], feet: [usize; 2]) -> Option<usize> {
    let limbs = [hands[0], hands[1], feet[0], feet[1]];
    let body = |c: usize| !t.end_marker(c);
    let c = t.lca(hands[0], hands[1]);
    let up: Vec<usize> =
        t.s.children(c).filter(|&k| body(k) && !limbs.iter().any(|&e| t.s.is_ancestor(k, e))).collect();
    let [mut h] = up.as_slice() else { return None };
    loop {
        let next: Vec<usize> = t.s.children(h).filter(|&k| body(k)).collect();
        match next.as_slice() {
            [one] => h = *one,
            _ => return Some(h),
        }
    }
}

/// The pelvis: where the spine (towards the head) and both legs branch.
fn pelvis(t: &Tree, head: usize, feet: [usize; 2]) -> Result<(usize, String), MatchError> {
    let mut p = t.lca(t.lca(head, feet[0]), feet[1]);
    if p == head || feet.contains(&p) {
        return Err(fail(format!("the head and the feet are not on separate branches (at '{}')", t.name(p))));
    }
    let mut why = format!("'{}': where the spine and both legs branch", t.name(p));
    // 3ds Max Biped hangs the thighs off `Bip01 Spine`, below `Bip01 Pelvis`.
    if t.info[p].segment != Some(Segment::Pelvis) {
        if let Some(q) = s_parent(t, p).filter(|&q| t.info[q].segment == Some(Segment::Pelvis)) {
            why = format!("'{}': the pelvis just above '{}', where the spine and legs branch", t.name(q), t.name(p));
            p = q;
        }
    }
    if p != 0 {
        why.push_str(&format!(" (below the root '{}')", t.name(0)));
    }
    Ok((p, why))
}

fn s_parent(t: &Tree, i: usize) -> Option<usize> {
    t.s.parent(i)
}

/// The chest: where the arms branch, on the spine between pelvis and head.
fn chest(t: &Tree, pelvis: usize, head: usize, hands: [usize; 2]) -> Result<(usize, String), MatchError> {
    let mut c = t.lca(hands[0], hands[1]);
    let mut why = format!("'{}': where the arms branch", t.name(c));
    // Biped hangs the clavicles off the neck: the chest is the spine joint below it.
    if t.info[c].segment == Some(Segment::Neck) {
        if let Some(q) = s_parent(t, c).filter(|&q| q != pelvis && t.s.is_ancestor(pelvis, q)) {
            why = format!("'{}': the spine joint below the neck '{}', where the arms branch", t.name(q), t.name(c));
            c = q;
        }
    }
    if !t.s.is_ancestor(c, head) || !t.s.is_ancestor(pelvis, c) || c == head {
        return Err(fail(format!(
            "the arms branch at '{}', which is not on the spine from '{}' to '{}'",
            t.name(c),
            t.name(pelvis),
            t.name(head)
        )));
    }
    Ok((c, why))
}

/// A limb from its branch point `top` to its `end`: the middle segment is the joint named
/// as `middle` on the way (the last such), else the end's parent; the upper segment is the
/// joint before the middle one.
fn limb(t: &Tree, top: usize, end: usize, middle: Segment, what: &str) -> Result<(Limb, [String; 3]), MatchError> {
    let path = t.between(top, end);
    let named = path.iter().rposition(|&i| t.info[i].segment == Some(middle));
    let Some(m) = named.or(path.len().checked_sub(1)) else {
        return Err(fail(format!("the {what} has no joints between '{}' and '{}'", t.name(top), t.name(end))));
    };
    // A segment split in numbered parts (rigify's `forearm.L`, `forearm.L.001`: the same
    // name but for digits): its first part.
    let first_of_run = |mut k: usize| {
        let same = |a: &NameInfo, b: &NameInfo| a.segment.is_some() && a.segment == b.segment && a.core == b.core;
        while k > 0 && same(&t.info[path[k]], &t.info[path[k - 1]]) {
            k -= 1;
        }
        k
    };
    let named = named.map(first_of_run);
    let m = named.unwrap_or(m);
    let Some(u) = m.checked_sub(1).map(first_of_run) else {
        return Err(fail(format!(
            "the {what} is too short: only '{}' between '{}' and '{}'",
            t.name(path[m]),
            t.name(top),
            t.name(end)
        )));
    };
    let (upper, mid) = (path[u], path[m]);
    let mid_why = if named == Some(m) {
        format!("'{}': named so, on the chain to '{}'", t.name(mid), t.name(end))
    } else {
        format!("'{}': the parent of '{}'", t.name(mid), t.name(end))
    };
    let why = [
        format!("'{}': the joint above '{}'", t.name(upper), t.name(mid)),
        mid_why,
        format!("'{}': the {what}'s end, named so", t.name(end)),
    ];
    Ok((Limb { upper, middle: mid, end }, why))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::rig::tests::skeleton;

    /// (name, parent) rows → a skeleton with unit offsets.
    fn tree(rows: &[(&str, &str)]) -> Skeleton {
        let rows: Vec<(&str, &str, [f32; 3])> = rows.iter().map(|&(n, p)| (n, p, [0.0, 0.0, -0.1])).collect();
        skeleton(&rows)
    }

    fn names(s: &Skeleton, a: &Anatomy) -> Vec<String> {
        let n = |i: usize| s.joints()[i].name.clone();
        let mut out = vec![n(a.pelvis), n(a.chest), n(a.head)];
        for l in a.arms.iter().chain(&a.legs) {
            out.extend([n(l.upper), n(l.middle), n(l.end)]);
        }
        out
    }

    #[test]
    fn a_ground_root_above_the_hips_is_not_the_pelvis() {
        let s = tree(&[
            ("joint_Root", ""),
            ("Hips", "joint_Root"),
            ("Spine", "Hips"),
            ("Chest", "Spine"),
            ("Neck", "Chest"),
            ("Head", "Neck"),
            ("Shoulder_L", "Chest"),
            ("UpperArm_L", "Shoulder_L"),
            ("LowerArm_L", "UpperArm_L"),
            ("Hand_L", "LowerArm_L"),
            ("Shoulder_R", "Chest"),
            ("UpperArm_R", "Shoulder_R"),
            ("LowerArm_R", "UpperArm_R"),
            ("Hand_R", "LowerArm_R"),
            ("UpperLeg_L", "Hips"),
            ("LowerLeg_L", "UpperLeg_L"),
            ("Foot_L", "LowerLeg_L"),
            ("Toes_L", "Foot_L"),
            ("UpperLeg_R", "Hips"),
            ("LowerLeg_R", "UpperLeg_R"),
            ("Foot_R", "LowerLeg_R"),
            ("Toes_R", "Foot_R"),
        ]);
        let a = match_skeleton(&s).expect("match");
        assert_eq!(
            names(&s, &a),
            [
                "Hips",
                "Chest",
                "Head",
                "UpperArm_R",
                "LowerArm_R",
                "Hand_R",
                "UpperArm_L",
                "LowerArm_L",
                "Hand_L",
                "UpperLeg_R",
                "LowerLeg_R",
                "Foot_R",
                "UpperLeg_L",
                "LowerLeg_L",
                "Foot_L"
            ]
        );
        assert!(a.why[Site::Waist.default_index()].contains("below the root 'joint_Root'"), "{:?}", a.why);
    }

    #[test]
    fn biped_thighs_on_the_spine_and_clavicles_on_the_neck() {
        let s = tree(&[
            ("Bip01", ""),
            ("Bip01 Pelvis", "Bip01"),
            ("Bip01 Spine", "Bip01 Pelvis"),
            ("Bip01 L Thigh", "Bip01 Spine"),
            ("Bip01 L Calf", "Bip01 L Thigh"),
            ("Bip01 L Foot", "Bip01 L Calf"),
            ("Bip01 R Thigh", "Bip01 Spine"),
            ("Bip01 R Calf", "Bip01 R Thigh"),
            ("Bip01 R Foot", "Bip01 R Calf"),
            ("Bip01 Spine1", "Bip01 Spine"),
            ("Bip01 Neck", "Bip01 Spine1"),
            ("Bip01 Head", "Bip01 Neck"),
            ("Bip01 L Clavicle", "Bip01 Neck"),
            ("Bip01 L UpperArm", "Bip01 L Clavicle"),
            ("Bip01 L Forearm", "Bip01 L UpperArm"),
            ("Bip01 L Hand", "Bip01 L Forearm"),
            ("Bip01 R Clavicle", "Bip01 Neck"),
            ("Bip01 R UpperArm", "Bip01 R Clavicle"),
            ("Bip01 R Forearm", "Bip01 R UpperArm"),
            ("Bip01 R Hand", "Bip01 R Forearm"),
        ]);
        let a = match_skeleton(&s).expect("match");
        let n = names(&s, &a);
        assert_eq!(&n[..3], ["Bip01 Pelvis", "Bip01 Spine1", "Bip01 Head"]);
        assert_eq!(&n[3..6], ["Bip01 R UpperArm", "Bip01 R Forearm", "Bip01 R Hand"]);
        assert_eq!(&n[12..], ["Bip01 L Thigh", "Bip01 L Calf", "Bip01 L Foot"]);
    }

    #[test]
    fn cmu_wrist_between_forearm_and_hand_keeps_the_named_forearm() {
        let s = tree(&[
            ("root", ""),
            ("lhipjoint", "root"),
            ("lfemur", "lhipjoint"),
            ("ltibia", "lfemur"),
            ("lfoot", "ltibia"),
            ("rhipjoint", "root"),
            ("rfemur", "rhipjoint"),
            ("rtibia", "rfemur"),
            ("rfoot", "rtibia"),
            ("lowerback", "root"),
            ("upperback", "lowerback"),
            ("thorax", "upperback"),
            ("lowerneck", "thorax"),
            ("upperneck", "lowerneck"),
            ("head", "upperneck"),
            ("lclavicle", "thorax"),
            ("lhumerus", "lclavicle"),
            ("lradius", "lhumerus"),
            ("lwrist", "lradius"),
            ("lhand", "lwrist"),
            ("rclavicle", "thorax"),
            ("rhumerus", "rclavicle"),
            ("rradius", "rhumerus"),
            ("rwrist", "rradius"),
            ("rhand", "rwrist"),
        ]);
        let a = match_skeleton(&s).expect("match");
        let n = names(&s, &a);
        assert_eq!(
            n,
            [
                "root", "thorax", "head", "rhumerus", "rradius", "rhand", "lhumerus", "lradius", "lhand", "rfemur",
                "rtibia", "rfoot", "lfemur", "ltibia", "lfoot"
            ]
        );
    }

    #[test]
    fn rigify_split_segments_and_a_head_named_spine() {
        let mut rows = vec![("DEF-spine", "")];
        let spine =
            ["DEF-spine.001", "DEF-spine.002", "DEF-spine.003", "DEF-spine.004", "DEF-spine.005", "DEF-spine.006"];
        let mut parent = "DEF-spine";
        for j in spine {
            rows.push((j, parent));
            parent = j;
        }
        rows.push(("DEF-spine.006_end", "DEF-spine.006"));
        let limbs = [
            ("DEF-pelvis.L", "DEF-spine"),
            ("DEF-thigh.L", "DEF-spine"),
            ("DEF-thigh.L.001", "DEF-thigh.L"),
            ("DEF-shin.L", "DEF-thigh.L.001"),
            ("DEF-shin.L.001", "DEF-shin.L"),
            ("DEF-foot.L", "DEF-shin.L.001"),
            ("DEF-toe.L", "DEF-foot.L"),
            ("DEF-shoulder.L", "DEF-spine.003"),
            ("DEF-upper_arm.L", "DEF-shoulder.L"),
            ("DEF-upper_arm.L.001", "DEF-upper_arm.L"),
            ("DEF-forearm.L", "DEF-upper_arm.L.001"),
            ("DEF-forearm.L.001", "DEF-forearm.L"),
            ("DEF-hand.L", "DEF-forearm.L.001"),
            ("DEF-hand.L_end", "DEF-hand.L"),
        ];
        let right: Vec<(String, String)> =
            limbs.iter().map(|(n, p)| (n.replace(".L", ".R"), p.replace(".L", ".R"))).collect();
        rows.extend(limbs);
        rows.extend(right.iter().map(|(n, p)| (n.as_str(), p.as_str())));
        let s = tree(&rows);
        let a = match_skeleton(&s).expect("match");
        assert_eq!(
            names(&s, &a),
            [
                "DEF-spine",
                "DEF-spine.003",
                "DEF-spine.006",
                "DEF-upper_arm.R",
                "DEF-forearm.R",
                "DEF-hand.R",
                "DEF-upper_arm.L",
                "DEF-forearm.L",
                "DEF-hand.L",
                "DEF-thigh.R",
                "DEF-shin.R",
                "DEF-foot.R",
                "DEF-thigh.L",
                "DEF-shin.L",
                "DEF-foot.L"
            ]
        );
        assert!(a.why[Site::Head.default_index()].contains("no joint is named like a head"), "{:?}", a.why);
    }

    #[test]
    fn unreal_ik_bones_beside_the_body_are_not_hands_or_feet() {
        let mut rows = vec![
            ("root", ""),
            ("pelvis", "root"),
            ("spine_01", "pelvis"),
            ("spine_02", "spine_01"),
            ("neck_01", "spine_02"),
            ("head", "neck_01"),
        ];
        let limbs = [
            ("clavicle_l", "spine_02"),
            ("upperarm_l", "clavicle_l"),
            ("upperarm_twist_01_l", "upperarm_l"),
            ("lowerarm_l", "upperarm_l"),
            ("hand_l", "lowerarm_l"),
            ("thigh_l", "pelvis"),
            ("calf_l", "thigh_l"),
            ("foot_l", "calf_l"),
            ("ball_l", "foot_l"),
            ("ik_foot_l", "ik_foot_root"),
            ("ik_hand_l", "ik_hand_gun"),
        ];
        rows.extend([("ik_foot_root", "root"), ("ik_hand_root", "root"), ("ik_hand_gun", "ik_hand_root")]);
        let right: Vec<(String, String)> =
            limbs.iter().map(|(n, p)| (n.replace("_l", "_r"), p.replace("_l", "_r"))).collect();
        // Parents first: the IK roots were pushed above.
        let all: Vec<(&str, &str)> =
            limbs.iter().copied().chain(right.iter().map(|(n, p)| (n.as_str(), p.as_str()))).collect();
        rows.extend(all);
        let s = tree(&rows);
        let a = match_skeleton(&s).expect("match");
        let n = names(&s, &a);
        assert_eq!(&n[..3], ["pelvis", "spine_02", "head"]);
        assert_eq!(&n[3..6], ["upperarm_r", "lowerarm_r", "hand_r"]);
        assert_eq!(&n[12..], ["thigh_l", "calf_l", "foot_l"]);
    }

    #[test]
    fn non_humans_are_refused_with_a_reason() {
        let lone = tree(&[("root", "")]);
        let e = match_skeleton(&lone).unwrap_err();
        assert!(e.reason.contains("head"), "{e}");
        // A quadruped: four feet, no hands.
        let dog = tree(&[
            ("Hips", ""),
            ("Spine", "Hips"),
            ("Neck", "Spine"),
            ("Head", "Neck"),
            ("FrontLeg_L", "Spine"),
            ("FrontFoot_L", "FrontLeg_L"),
            ("FrontLeg_R", "Spine"),
            ("FrontFoot_R", "FrontLeg_R"),
            ("BackLeg_L", "Hips"),
            ("BackFoot_L", "BackLeg_L"),
            ("BackLeg_R", "Hips"),
            ("BackFoot_R", "BackLeg_R"),
        ]);
        let e = match_skeleton(&dog).unwrap_err();
        assert!(e.reason.contains("foot") || e.reason.contains("hand"), "{e}");
        // Two figures under one root.
        let mut rows = vec![("World", "")];
        let a = ["A_Hips", "A_Head", "A_Hand_L", "A_Hand_R", "A_Foot_L", "A_Foot_R"];
        let b = ["B_Hips", "B_Head", "B_Hand_L", "B_Hand_R", "B_Foot_L", "B_Foot_R"];
        for f in [a, b] {
            rows.push((f[0], "World"));
            for j in &f[1..] {
                rows.push((j, f[0]));
            }
        }
        let e = match_skeleton(&tree(&rows)).unwrap_err();
        assert!(e.reason.contains("two figures"), "{e}");
        assert_eq!(e.candidates, ["A_Head", "B_Head"]);
    }
}
