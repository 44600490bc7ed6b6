//! Body sizes: the [`Actor`] and the skeleton built from it.
//!
//! Segment lengths are fractions of standing height after Drillis & Contini / Winter's
//! anthropometric tables, so that an actor of any height is a plausible human. The
//! vertical fractions are normalized to sum to one, so the crown of the head is exactly
//! `height_m` above the floor when the actor stands straight, whatever the proportions.

use crate::mocap::skeleton::{Joint, Skeleton};
use glam::{Vec2, Vec3};

/// Joint indices of the synthetic skeleton (parents before children; 0 is the root).
pub mod joint {
    pub const HIPS: usize = 0;
    pub const SPINE: usize = 1;
    pub const CHEST: usize = 2;
    pub const NECK: usize = 3;
    pub const HEAD: usize = 4;
    pub const HEAD_END: usize = 5;
    pub const RIGHT_SHOULDER: usize = 6;
    pub const RIGHT_UPPER_ARM: usize = 7;
    pub const RIGHT_FOREARM: usize = 8;
    pub const RIGHT_HAND: usize = 9;
    pub const RIGHT_HAND_END: usize = 10;
    pub const LEFT_SHOULDER: usize = 11;
    pub const LEFT_UPPER_ARM: usize = 12;
    pub const LEFT_FOREARM: usize = 13;
    pub const LEFT_HAND: usize = 14;
    pub const LEFT_HAND_END: usize = 15;
    pub const RIGHT_THIGH: usize = 16;
    pub const RIGHT_SHIN: usize = 17;
    pub const RIGHT_FOOT: usize = 18;
    pub const RIGHT_TOE: usize = 19;
    pub const LEFT_THIGH: usize = 20;
    pub const LEFT_SHIN: usize = 21;
    pub const LEFT_FOOT: usize = 22;
    pub const LEFT_TOE: usize = 23;
    /// Number of joints.
    pub const COUNT: usize = 24;
}

/// Joint names in index order ([`joint`]), in the common BVH convention; `…End` and `…Toe`
/// are end joints that give the head, hands and feet a segment to carry a sensor.
pub const JOINT_NAMES: [&str; joint::COUNT] = [
    "Hips",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "HeadEnd",
    "RightShoulder",
    "RightUpperArm",
    "RightForearm",
    "RightHand",
    "RightHandEnd",
    "LeftShoulder",
    "LeftUpperArm",
    "LeftForearm",
    "LeftHand",
    "LeftHandEnd",
    "RightThigh",
    "RightShin",
    "RightFoot",
    "RightToe",
    "LeftThigh",
    "LeftShin",
    "LeftFoot",
    "LeftToe",
];

/// Segment lengths as fractions of standing height.
///
/// The vertical stack (`ankle` … `head`) is renormalized to 1 when a body is built, so these
/// are relative weights; the others (widths, arms, feet) are taken as given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proportions {
    /// Floor → ankle joint.
    pub ankle: f32,
    /// Ankle → knee.
    pub shin: f32,
    /// Knee → hip joint.
    pub thigh: f32,
    /// Hip joints → pelvis centre (the `Hips` joint), vertical.
    pub hip_drop: f32,
    /// Pelvis centre → lumbar joint (`Spine`).
    pub lumbar: f32,
    /// Lumbar → mid-thorax (`Chest`).
    pub spine: f32,
    /// Mid-thorax → base of the neck.
    pub chest: f32,
    /// Base of the neck → atlas (`Head`).
    pub neck: f32,
    /// Atlas → crown.
    pub head: f32,
    /// Lateral distance of each hip joint from the midline.
    pub hip_half_width: f32,
    /// Lateral distance of the sternoclavicular joint (`…Shoulder`) from the midline.
    pub clavicle_root: f32,
    /// Sternoclavicular → glenohumeral joint (`…UpperArm`), lateral.
    pub clavicle: f32,
    /// Shoulder → elbow.
    pub upper_arm: f32,
    /// Elbow → wrist.
    pub forearm: f32,
    /// Wrist → fingertips.
    pub hand: f32,
    /// Ankle → toe tip, forward.
    pub foot: f32,
    /// Ankle → back of the heel.
    pub heel: f32,
}

impl Proportions {
    /// An average adult (Winter, *Biomechanics and Motor Control of Human Movement*,
    /// segment lengths as fractions of height).
    pub const STANDARD: Proportions = Proportions {
        ankle: 0.039,
        shin: 0.246,
        thigh: 0.245,
        hip_drop: 0.030,
        lumbar: 0.070,
        spine: 0.090,
        chest: 0.120,
        neck: 0.050,
        head: 0.110,
        hip_half_width: 0.050,
        clavicle_root: 0.020,
        clavicle: 0.085,
        upper_arm: 0.186,
        forearm: 0.146,
        hand: 0.108,
        foot: 0.110,
        heel: 0.040,
    };

    /// These proportions with the legs, arms and widths scaled (1 = unchanged); the
    /// torso and head take up what the legs give or leave, since height is fixed.
    pub fn scaled(self, legs: f32, arms: f32, width: f32) -> Proportions {
        Proportions {
            ankle: self.ankle * legs,
            shin: self.shin * legs,
            thigh: self.thigh * legs,
            hip_half_width: self.hip_half_width * width,
            clavicle_root: self.clavicle_root * width,
            clavicle: self.clavicle * width,
            upper_arm: self.upper_arm * arms,
            forearm: self.forearm * arms,
            hand: self.hand * arms,
            ..self
        }
    }

    fn vertical_sum(&self) -> f32 {
        self.ankle
            + self.shin
            + self.thigh
            + self.hip_drop
            + self.lumbar
            + self.spine
            + self.chest
            + self.neck
            + self.head
    }
}

impl Default for Proportions {
    fn default() -> Self {
        Proportions::STANDARD
    }
}

/// A performer: body size and where it stands at the start of a take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actor {
    /// Standing height, floor to crown (metres).
    pub height_m: f32,
    pub proportions: Proportions,
    /// Start position of the pelvis on the floor (tracker x, y in metres).
    pub start: Vec2,
    /// Start heading: yaw about the tracker's +Z (down) axis, radians; 0 faces +X and a
    /// positive heading turns the actor to its right (towards +Y).
    pub heading: f32,
    /// Seed of the actor's personal style: which way its postures deviate from the
    /// textbook angles.
    pub style_seed: u64,
    /// Size of those deviations (standard deviation per joint axis, radians); 0 performs
    /// every posture exactly as the vocabulary defines it.
    pub variation_rad: f32,
}

impl Actor {
    /// A textbook actor of the given height at the origin facing +X, without variation.
    pub fn standard(height_m: f32) -> Actor {
        Actor {
            height_m,
            proportions: Proportions::STANDARD,
            start: Vec2::ZERO,
            heading: 0.0,
            style_seed: 0,
            variation_rad: 0.0,
        }
    }

    /// Deterministic, visibly different actors: presets 0–3 are fixed (1.68 m average,
    /// 1.55 m short-legged, 1.80 m long-limbed, 1.72 m broad); from 4 on sizes, places and
    /// headings are drawn from `k`. Each has its own style seed and a 2° variation.
    pub fn preset(k: u32) -> Actor {
        let base = |h: f32, p: Proportions, x: f32, y: f32, heading: f32| Actor {
            height_m: h,
            proportions: p,
            start: Vec2::new(x, y),
            heading,
            style_seed: 0x5eed_0000 + u64::from(k),
            variation_rad: 0.035,
        };
        let s = Proportions::STANDARD;
        match k {
            0 => base(1.68, s, 0.0, 0.0, 0.0),
            1 => base(1.55, s.scaled(0.96, 0.98, 0.95), 0.4, -0.3, 0.35),
            2 => base(1.80, s.scaled(1.04, 1.03, 1.02), -0.3, 0.4, -0.5),
            3 => base(1.72, s.scaled(1.0, 0.97, 1.10), 0.2, 0.2, std::f32::consts::FRAC_PI_2),
            _ => {
                let mut r = super::mix::Mix::new(0xac70_0000 ^ u64::from(k));
                let p = s.scaled(r.range(0.95, 1.05), r.range(0.95, 1.05), r.range(0.92, 1.10));
                let h = r.range(1.50, 1.92);
                let (x, y) = (r.range(-0.5, 0.5), r.range(-0.5, 0.5));
                base(h, p, x, y, r.range(-std::f32::consts::PI, std::f32::consts::PI))
            }
        }
    }

    /// The actor's segment lengths in metres.
    pub fn body(&self) -> Body {
        Body::new(self)
    }

    /// The actor's skeleton ([`JOINT_NAMES`], tracker frame, standing straight at rest).
    pub fn skeleton(&self) -> Skeleton {
        self.body().skeleton()
    }
}

/// An actor's segment lengths in metres (tracker axes: +X forward, +Y right, +Z down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub height: f32,
    pub ankle: f32,
    pub shin: f32,
    pub thigh: f32,
    pub hip_drop: f32,
    pub lumbar: f32,
    pub spine: f32,
    pub chest: f32,
    pub neck: f32,
    pub head: f32,
    pub hip_half_width: f32,
    pub clavicle_root: f32,
    pub clavicle: f32,
    pub upper_arm: f32,
    pub forearm: f32,
    pub hand: f32,
    pub foot: f32,
    pub heel: f32,
}

impl Body {
    fn new(actor: &Actor) -> Body {
        let p = actor.proportions;
        let h = actor.height_m;
        // Vertical segments share the height; the rest scale with it.
        let v = h / p.vertical_sum();
        Body {
            height: h,
            ankle: p.ankle * v,
            shin: p.shin * v,
            thigh: p.thigh * v,
            hip_drop: p.hip_drop * v,
            lumbar: p.lumbar * v,
            spine: p.spine * v,
            chest: p.chest * v,
            neck: p.neck * v,
            head: p.head * v,
            hip_half_width: p.hip_half_width * h,
            clavicle_root: p.clavicle_root * h,
            clavicle: p.clavicle * h,
            upper_arm: p.upper_arm * h,
            forearm: p.forearm * h,
            hand: p.hand * h,
            foot: p.foot * h,
            heel: p.heel * h,
        }
    }

    /// Hip joint height above the floor with straight legs: the unit of stance geometry.
    pub fn leg_length(&self) -> f32 {
        self.ankle + self.shin + self.thigh
    }

    /// Height of the pelvis centre (`Hips`) above the floor when standing straight.
    pub fn hips_height(&self) -> f32 {
        self.leg_length() + self.hip_drop
    }

    /// Rest offset of joint `i` from its parent. The shoulder girdle rises from the chest so
    /// that the glenohumeral joints sit at 81–82 % of height, as measured on people.
    pub fn offset(&self, i: usize) -> Vec3 {
        use joint::*;
        let side = |right: bool| if right { 1.0 } else { -1.0 };
        let up = |d: f32| Vec3::new(0.0, 0.0, -d);
        let down = |d: f32| Vec3::new(0.0, 0.0, d);
        match i {
            HIPS => Vec3::ZERO,
            SPINE => up(self.lumbar),
            CHEST => up(self.spine),
            NECK => up(self.chest),
            HEAD => up(self.neck),
            HEAD_END => up(self.head),
            RIGHT_SHOULDER | LEFT_SHOULDER => {
                let s = side(i == RIGHT_SHOULDER);
                Vec3::new(0.0, s * self.clavicle_root, -0.67 * self.chest)
            }
            RIGHT_UPPER_ARM | LEFT_UPPER_ARM => {
                let s = side(i == RIGHT_UPPER_ARM);
                Vec3::new(0.0, s * self.clavicle, -0.15 * self.chest)
            }
            RIGHT_FOREARM | LEFT_FOREARM => down(self.upper_arm),
            RIGHT_HAND | LEFT_HAND => down(self.forearm),
            RIGHT_HAND_END | LEFT_HAND_END => down(self.hand),
            RIGHT_THIGH | LEFT_THIGH => {
                let s = side(i == RIGHT_THIGH);
                Vec3::new(0.0, s * self.hip_half_width, self.hip_drop)
            }
            RIGHT_SHIN | LEFT_SHIN => down(self.thigh),
            RIGHT_FOOT | LEFT_FOOT => down(self.shin),
            RIGHT_TOE | LEFT_TOE => Vec3::new(self.foot, 0.0, self.ankle),
            _ => Vec3::ZERO,
        }
    }

    /// Parent of joint `i` in the synthetic hierarchy.
    pub fn parent(i: usize) -> Option<usize> {
        use joint::*;
        match i {
            HIPS => None,
            SPINE | RIGHT_THIGH | LEFT_THIGH => Some(HIPS),
            CHEST => Some(SPINE),
            NECK | RIGHT_SHOULDER | LEFT_SHOULDER => Some(CHEST),
            _ => Some(i - 1),
        }
    }

    /// The skeleton: [`JOINT_NAMES`] with these lengths.
    pub fn skeleton(&self) -> Skeleton {
        let joints = JOINT_NAMES
            .iter()
            .enumerate()
            .map(|(i, name)| Joint { name: (*name).to_string(), parent: Body::parent(i), offset: self.offset(i) })
            .collect();
        // The hierarchy is a constant of this module, ordered parents first.
        Skeleton::new(joints).expect("synthetic joint order lists parents first")
    }
}
