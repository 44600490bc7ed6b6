//! Joint names of other tools, read as words: side and body segment.
//!
//! Exporters name the same bone in many ways (`mixamorig:LeftForeArm`, `Bip01 L Forearm`,
//! `lowerarm_l`, `forearm.L`, `LeftLowArm`, `lradius`, `LowerArm_L`). A name is split into
//! lower-case tokens at separators (`_ . - :` and blanks), camelCase humps and digit runs;
//! tool prefixes (`mixamorig`, `Bip01`, `Character1`, `joint`, rigify's `DEF`/`ORG`/`MCH`)
//! are dropped; a token `l`/`left` or `r`/`right` anywhere gives the side (a CMU-style
//! glued side letter, `lfemur`, too); the rest, joined, is matched against segment
//! synonyms. A token `ik`, `ctrl`, `control`, `target`, `pole`, `goal` or `locator` makes
//! the joint a [`Segment::Control`], whatever else it says. The [`super::matcher`] decides from the hierarchy; names only tell sides and
//! settle ambiguity.

/// Left or right, as the name says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

/// The body segment a name speaks of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Segment {
    Pelvis,
    Spine,
    Neck,
    Head,
    /// A head's end marker (`HeadTop_End`, `head_nub`): not the head.
    HeadEnd,
    Clavicle,
    UpperArm,
    Forearm,
    Hand,
    /// `wrist`: the hand where there is no `hand`, the forearm's end where there is.
    Wrist,
    Thigh,
    Shin,
    Foot,
    Toe,
    /// Twist or roll helpers beside the chain (`upperarm_twist_01_l`, `LeftForeArmRoll`).
    Twist,
    /// IK targets, poles and controls (`ik_foot_l`, `ik_hand_gun`, `foot_ctrl.L`): named
    /// like a body part but not on the body's chains (Unreal hangs them off its ground root).
    Control,
}

/// What a joint's name tells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NameInfo {
    /// The tokens left after tool prefixes and the side, joined.
    pub core: String,
    pub side: Option<Side>,
    pub segment: Option<Segment>,
}

/// Tool prefixes that say nothing about the bone.
const PREFIXES: [&str; 12] =
    ["mixamorig", "bip", "character", "joint", "jnt", "def", "org", "mch", "bone", "bn", "b", "biped"];

/// Words that make a joint an IK target or a control, not a bone of the body.
const CONTROL: [&str; 8] = ["ik", "ctrl", "control", "target", "pole", "goal", "locator", "effector"];

/// Words that may follow a glued CMU-style side letter (`lfemur`, `rhand`).
const GLUED: [&str; 16] = [
    "femur", "tibia", "foot", "toes", "humerus", "radius", "wrist", "hand", "clavicle", "hipjoint", "fingers", "thumb",
    "shoulder", "arm", "leg", "collar",
];

/// Splits a name into lower-case tokens (see the module doc).
pub fn tokens(name: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut cur = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if !c.is_alphanumeric() {
            flush(&mut cur, &mut out);
            continue;
        }
        if let Some(&p) = i.checked_sub(1).and_then(|k| chars.get(k)) {
            let next_lower = chars.get(i + 1).is_some_and(|n| n.is_lowercase());
            let hump = (p.is_lowercase() && c.is_uppercase())
                || (p.is_uppercase() && c.is_uppercase() && next_lower)
                || (p.is_alphabetic() != c.is_alphabetic());
            if hump && p.is_alphanumeric() {
                flush(&mut cur, &mut out);
            }
        }
        cur.extend(c.to_lowercase());
    }
    flush(&mut cur, &mut out);
    out
}

fn flush(cur: &mut String, out: &mut Vec<String>) {
    if !cur.is_empty() {
        out.push(std::mem::take(cur));
    }
}

/// Reads a joint name.
pub fn info(name: &str) -> NameInfo {
    let mut side = None;
    let mut core = String::new();
    let toks = tokens(name);
    for (i, t) in toks.iter().enumerate() {
        let is_digits = t.chars().all(|c| c.is_ascii_digit());
        // A prefix word only counts as one before the first real word.
        if (PREFIXES.contains(&t.as_str()) && core.is_empty() && i + 1 < toks.len()) || is_digits {
            continue;
        }
        match t.as_str() {
            "l" | "left" if side.is_none() => side = Some(Side::Left),
            "r" | "right" if side.is_none() => side = Some(Side::Right),
            w if side.is_none() && core.is_empty() && (w.starts_with("left") || w.starts_with("right")) => {
                let (s, rest) = match w.strip_prefix("left") {
                    Some(rest) => (Side::Left, rest),
                    None => (Side::Right, w.strip_prefix("right").unwrap_or(w)),
                };
                side = Some(s);
                core.push_str(rest);
            }
            _ => {
                // Split only at an ASCII side letter (a byte index on a char boundary).
                let glued = (t.len() > 3 && (t.starts_with('l') || t.starts_with('r')))
                    .then(|| t.split_at(1))
                    .filter(|(_, rest)| GLUED.iter().any(|g| rest.starts_with(g)));
                match glued {
                    Some((s, rest)) if side.is_none() && core.is_empty() => {
                        side = Some(if s == "l" { Side::Left } else { Side::Right });
                        core.push_str(rest);
                    }
                    _ => core.push_str(t),
                }
            }
        }
    }
    let control = toks.iter().any(|t| CONTROL.contains(&t.as_str()));
    let segment = if control { Some(Segment::Control) } else { segment_of(&core, side.is_some()) };
    NameInfo { core, side, segment }
}

/// The segment of a name's core (its tokens without prefixes and side, joined).
fn segment_of(core: &str, sided: bool) -> Option<Segment> {
    let has = |w: &str| core.contains(w);
    let any = |ws: &[&str]| ws.iter().any(|w| core.contains(w));
    if any(&["twist", "roll"]) {
        return Some(Segment::Twist);
    }
    if has("head") {
        return Some(if any(&["top", "end", "nub", "tip", "site"]) { Segment::HeadEnd } else { Segment::Head });
    }
    if has("neck") {
        return Some(Segment::Neck);
    }
    if any(&["toe", "ball"]) {
        return Some(Segment::Toe);
    }
    if any(&["forearm", "lowarm", "lowerarm", "radius", "elbow"]) {
        return Some(Segment::Forearm);
    }
    if any(&["uparm", "upperarm", "humerus"]) {
        return Some(Segment::UpperArm);
    }
    if any(&["clavicle", "collar", "shoulder"]) {
        return Some(Segment::Clavicle);
    }
    if any(&["hand", "palm"]) && !any(&["finger", "thumb", "index", "middle", "ring", "pinky"]) {
        return Some(Segment::Hand);
    }
    if has("wrist") {
        return Some(Segment::Wrist);
    }
    if any(&["upleg", "upperleg", "thigh", "femur"]) {
        return Some(Segment::Thigh);
    }
    if any(&["lowleg", "lowerleg", "shin", "calf", "tibia", "knee"]) {
        return Some(Segment::Shin);
    }
    if any(&["foot", "ankle"]) {
        return Some(Segment::Foot);
    }
    if core.ends_with("arm") {
        return Some(Segment::UpperArm);
    }
    if core.ends_with("leg") {
        return Some(if sided { Segment::Shin } else { Segment::Spine });
    }
    if any(&["pelvis", "hips"]) || (core == "hip" && !sided) {
        return Some(Segment::Pelvis);
    }
    if has("hip") {
        return Some(Segment::Thigh);
    }
    if any(&["spine", "chest", "thorax", "torso", "abdomen", "back", "waist"]) {
        return Some(Segment::Spine);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(name: &str) -> (Option<Side>, Option<Segment>) {
        let i = info(name);
        (i.side, i.segment)
    }

    #[test]
    fn tokens_split_at_humps_separators_and_digits() {
        assert_eq!(tokens("mixamorig:LeftForeArm"), ["mixamorig", "left", "fore", "arm"]);
        assert_eq!(tokens("Bip01 L UpperArm"), ["bip", "01", "l", "upper", "arm"]);
        assert_eq!(tokens("upper_arm.L"), ["upper", "arm", "l"]);
        assert_eq!(tokens("spine_03"), ["spine", "03"]);
        assert_eq!(tokens("HTMLParser"), ["html", "parser"]);
    }

    #[test]
    fn every_convention_gives_side_and_segment() {
        use Segment::*;
        use Side::*;
        let cases: &[(&str, Side, Segment)] = &[
            ("LeftUpArm", Left, UpperArm),
            ("LeftLowArm", Left, Forearm),
            ("LeftCollar", Left, Clavicle),
            ("LeftUpLeg", Left, Thigh),
            ("LeftLowLeg", Left, Shin),
            ("UpperArm_L", Left, UpperArm),
            ("LowerLeg_R", Right, Shin),
            ("lhumerus", Left, UpperArm),
            ("rradius", Right, Forearm),
            ("rwrist", Right, Wrist),
            ("lfemur", Left, Thigh),
            ("ltibia", Left, Shin),
            ("rfoot", Right, Foot),
            ("mixamorig:RightArm", Right, UpperArm),
            ("mixamorig:RightLeg", Right, Shin),
            ("mixamorig:RightToeBase", Right, Toe),
            ("Character1_LeftForeArm", Left, Forearm),
            ("upperarm_l", Left, UpperArm),
            ("lowerarm_r", Right, Forearm),
            ("calf_r", Right, Shin),
            ("thigh_l", Left, Thigh),
            ("clavicle_l", Left, Clavicle),
            ("upperarm_twist_01_l", Left, Twist),
            ("upper_arm.L", Left, UpperArm),
            ("forearm.R", Right, Forearm),
            ("shin.R", Right, Shin),
            ("thigh.L", Left, Thigh),
            ("shoulder.L", Left, Clavicle),
            ("DEF-hand.L", Left, Hand),
            ("Bip01 L UpperArm", Left, UpperArm),
            ("Bip01 R Calf", Right, Shin),
            ("Bip01 L Clavicle", Left, Clavicle),
            ("Bip01 R Foot", Right, Foot),
            ("Bip01 L Toe0", Left, Toe),
            ("LeftForeArmRoll", Left, Twist),
            ("RightHip", Right, Thigh),
            ("Foot_L", Left, Foot),
            ("Toes_R", Right, Toe),
            ("Hand_L", Left, Hand),
            ("RightThigh", Right, Thigh),
            ("LeftForearm", Left, Forearm),
            ("leftupleg", Left, Thigh),
        ];
        for &(name, side, segment) in cases {
            assert_eq!(seg(name), (Some(side), Some(segment)), "{name}");
        }
        for (name, segment) in [
            ("Hips", Pelvis),
            ("pelvis", Pelvis),
            ("Bip01 Pelvis", Pelvis),
            ("spine_03", Spine),
            ("Spine2", Spine),
            ("Chest", Spine),
            ("thorax", Spine),
            ("neck_01", Neck),
            ("mixamorig:Head", Head),
            ("HeadTop_End", HeadEnd),
            ("Head_end", HeadEnd),
            ("joint_Root", Segment::Spine),
        ] {
            if name == "joint_Root" {
                assert_eq!(seg(name), (None, None), "{name}");
                continue;
            }
            assert_eq!(seg(name), (None, Some(segment)), "{name}");
        }
    }

    #[test]
    fn ik_targets_and_controls_are_not_body_parts() {
        for name in ["ik_foot_l", "ik_foot_root", "ik_hand_gun", "ik_hand_r", "foot_ctrl.L", "HandIK_R", "KneePole_L"] {
            assert_eq!(info(name).segment, Some(Segment::Control), "{name}");
        }
        // Words that merely contain the letters stay body parts.
        assert_eq!(info("Spike_L").segment, None);
        assert_eq!(info("hand_l").segment, Some(Segment::Hand));
    }

    #[test]
    fn names_in_latin_1_or_any_script_do_not_panic() {
        for name in ["Épaule_G", "腕_L", "", "___", "L", "1234", "Ωmega"] {
            let _ = info(name);
        }
        assert_eq!(info("Épaule_G").side, None);
    }
}
