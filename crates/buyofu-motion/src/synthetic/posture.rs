//! The karate vocabulary: named postures per part and the joint rotations they stand for.
//!
//! A posture name is one or more *motion words* written CamelCase (`SeikenChudanTsuki` =
//! Seiken, Chudan, Tsuki), the form of DESIGN.md's examples; [`motion_words`] splits it.
//! Words recur across postures (Chudan, Jodan, Gedan, Uke, Tsuki, Shuto, Migi, Hidari,
//! Dachi, Muku, Hanmi …) so that the motion-word dictionary has pairs shared by several
//! names. `Migi`/`Hidari` (right/left) in a stance name is the foot in front.
//!
//! Angles are in the tracker axes of the parent segment (+X forward, +Y right, +Z down):
//! a positive yaw turns to the right, a positive pitch raises the nose, a rotation about
//! +Y by a positive angle swings a hanging segment forward. Every posture is given in
//! the terms a teacher would use (where the upper arm and forearm point, which way the
//! palm faces; where the feet stand and how low the hips are) and converted here to local
//! joint rotations, so that the geometry is always anatomically consistent.

use super::actor::Body;
use glam::{Mat3, Quat, Vec3};

/// Declares a vocabulary enum whose variant names are the posture names.
macro_rules! vocabulary {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $v:ident),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum $name { $($(#[$vm])* $v),+ }

        impl $name {
            /// Every posture of this part.
            pub const ALL: &'static [$name] = &[$($name::$v),+];

            /// The posture name: motion words in CamelCase.
            pub fn name(self) -> &'static str {
                match self { $($name::$v => stringify!($v)),+ }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

vocabulary! {
    /// Head postures (`Neck`, `Head`), relative to the chest.
    HeadPosture {
        /// Face to the front.
        ShomenMuku,
        /// Look right: yaw +70°, chin slightly down.
        MigiMuku,
        /// Look left: yaw −70°, chin slightly down.
        HidariMuku,
        /// Look up: pitch +25°.
        UeMuku,
        /// Look down: pitch −30°.
        ShitaMuku,
    }
}

vocabulary! {
    /// Trunk postures (`Spine`, `Chest`), relative to the pelvis.
    TrunkPosture {
        /// Chest square to the front.
        Shomen,
        /// Right shoulder forward: chest turned 40° to the left.
        MigiHanmi,
        /// Left shoulder forward: chest turned 40° to the right.
        HidariHanmi,
        /// Leaning forward 25°.
        MaeKagami,
        /// Leaning back 18° (as when kicking).
        UshiroSori,
    }
}

vocabulary! {
    /// Arm postures (`…Shoulder`, `…UpperArm`, `…Forearm`, `…Hand`). The same names serve
    /// both arms; the left arm's rotations mirror the right arm's.
    ArmPosture {
        /// Ready: fists in front of the thighs, palms towards the body.
        Yoi,
        /// Pulling hand: fist chambered at the hip, palm up, elbow behind the body.
        Hikite,
        /// Fore-fist punch to the solar plexus, arm nearly straight, palm down.
        SeikenChudanTsuki,
        /// Fore-fist punch to the face.
        SeikenJodanTsuki,
        /// Spear-hand thrust to the middle, hand vertical (palm inwards).
        NukiteChudanTsuki,
        /// Rising block: forearm slanted above the forehead, palm forwards.
        JodanAgeUke,
        /// Outside block: forearm upright in front of the shoulder, palm to the face.
        ChudanSotoUke,
        /// Side block: forearm upright out at the side, palm inwards.
        ChudanYokoUke,
        /// Downward sweep: arm extended down and out above the front knee, palm down.
        GedanBarai,
        /// Knife-hand block: open hand at shoulder height, forearm slanted, palm out.
        ShutoUke,
        /// Knife-hand guard of the rear hand: open hand before the solar plexus, palm up.
        ShutoKamae,
        /// Knife-hand strike to the neck: arm extended forwards and out, palm up.
        ShutoJodanUchi,
        /// Back-fist strike to the side at face height.
        UrakenJodanUchi,
        /// Grab and pull: fist drawn in before the belly, wrist bent as if holding.
        TsukamiHikiyose,
        /// Middle guard: fist forward at chest height, vertical.
        ChudanKamae,
    }
}

vocabulary! {
    /// Leg postures (`…Thigh`, `…Shin`, `…Foot` of both legs, and the pelvis height).
    LegPosture {
        /// Formal attention: heels together, toes out 30°, legs straight.
        MusubiDachi,
        /// Parallel stance: feet under the hips, legs straight.
        HeikoDachi,
        /// Horse stance: feet wide and parallel, knees bent and pressed out.
        KibaDachi,
        /// Sumo stance: as wide as Kiba, lower, toes out 45°.
        ShikoDachi,
        /// Front stance, right foot forward: front knee bent, back leg straight.
        MigiZenkutsuDachi,
        /// Front stance, left foot forward.
        HidariZenkutsuDachi,
        /// Back stance, right foot forward: weight on the bent back leg, back foot across.
        MigiKokutsuDachi,
        /// Back stance, left foot forward.
        HidariKokutsuDachi,
        /// Cat stance, right foot forward on its ball, heel raised.
        MigiNekoashiDachi,
        /// Cat stance, left foot forward.
        HidariNekoashiDachi,
        /// Right front kick, extended: thigh raised forward, foot at middle height.
        MigiMaeGeri,
        /// Left front kick, extended.
        HidariMaeGeri,
    }
}

/// The motion words of a posture name: CamelCase split before each capital
/// (`"SeikenChudanTsuki"` → `Seiken`, `Chudan`, `Tsuki`). No allocation.
pub fn motion_words(name: &str) -> impl Iterator<Item = &str> {
    let mut rest = name;
    std::iter::from_fn(move || {
        let first = rest.chars().next()?;
        let cut =
            rest[first.len_utf8()..].find(|c: char| c.is_uppercase()).map_or(rest.len(), |i| i + first.len_utf8());
        let (word, tail) = rest.split_at(cut);
        rest = tail;
        Some(word)
    })
}

// ---------------------------------------------------------------------------------------
// Head and trunk: yaw, pitch, roll split over two joints.

/// A rotation given as yaw (about +Z, + to the right), pitch (about +Y, + nose up) and
/// roll, in degrees: the tracker's intrinsic Z-Y-X.
fn ypr(yaw: f32, pitch: f32, roll: f32) -> Quat {
    crate::units::quat_from_euler_deg(yaw, pitch, roll)
}

/// Head angles (yaw, pitch) in degrees.
fn head_angles(p: HeadPosture) -> (f32, f32) {
    match p {
        HeadPosture::ShomenMuku => (0.0, 0.0),
        HeadPosture::MigiMuku => (70.0, -5.0),
        HeadPosture::HidariMuku => (-70.0, -5.0),
        HeadPosture::UeMuku => (0.0, 25.0),
        HeadPosture::ShitaMuku => (0.0, -30.0),
    }
}

/// Trunk angles (yaw, pitch) in degrees.
fn trunk_angles(p: TrunkPosture) -> (f32, f32) {
    match p {
        TrunkPosture::Shomen => (0.0, 0.0),
        TrunkPosture::MigiHanmi => (-40.0, 0.0),
        TrunkPosture::HidariHanmi => (40.0, 0.0),
        TrunkPosture::MaeKagami => (0.0, -25.0),
        TrunkPosture::UshiroSori => (0.0, 18.0),
    }
}

/// Share of a head or trunk rotation taken by the lower joint (`Neck`, `Spine`); the upper
/// one takes the rest, as the cervical and thoracic spine share a turn unevenly.
const LOWER_SHARE: f32 = 0.4;

/// Local rotations of `Neck` and `Head`.
pub(crate) fn head_rotations(p: HeadPosture) -> [Quat; 2] {
    split(head_angles(p))
}

/// Local rotations of `Spine` and `Chest`.
pub(crate) fn trunk_rotations(p: TrunkPosture) -> [Quat; 2] {
    split(trunk_angles(p))
}

fn split((yaw, pitch): (f32, f32)) -> [Quat; 2] {
    let (a, b) = (LOWER_SHARE, 1.0 - LOWER_SHARE);
    [ypr(a * yaw, a * pitch, 0.0), ypr(b * yaw, b * pitch, 0.0)]
}

// ---------------------------------------------------------------------------------------
// Arms: directions of the upper arm and forearm, palm facing, in the chest's frame.

/// A right-arm posture as a teacher describes it. Directions are (azimuth, elevation) in
/// degrees in the chest's frame: azimuth 0 forward, +90 out to the right, negative across
/// the body; elevation −90 hanging, 0 horizontal, +90 straight up.
struct ArmSpec {
    upper: (f32, f32),
    fore: (f32, f32),
    /// The way the palm faces (chest frame), need not be unit or exactly perpendicular.
    palm: Vec3,
    /// Wrist flexion towards the palm, degrees.
    wrist: f32,
    /// Shoulder girdle raised, degrees.
    shrug: f32,
}

fn arm_spec(p: ArmPosture) -> ArmSpec {
    use ArmPosture::*;
    let s = |upper, fore, palm: [f32; 3], wrist, shrug| ArmSpec { upper, fore, palm: Vec3::from(palm), wrist, shrug };
    match p {
        Yoi => s((12.0, -80.0), (-20.0, -60.0), [-1.0, -0.2, 0.0], 0.0, 0.0),
        Hikite => s((175.0, -55.0), (5.0, -15.0), [0.0, 0.0, -1.0], 0.0, 0.0),
        SeikenChudanTsuki => s((-10.0, -22.0), (-13.0, -15.0), [0.0, 0.0, 1.0], 0.0, 3.0),
        SeikenJodanTsuki => s((-10.0, 3.0), (-13.0, 10.0), [0.0, 0.0, 1.0], 0.0, 5.0),
        NukiteChudanTsuki => s((-8.0, -20.0), (-11.0, -13.0), [0.0, -1.0, 0.0], 0.0, 3.0),
        JodanAgeUke => s((25.0, 40.0), (-75.0, 22.0), [1.0, 0.2, 0.0], 0.0, 10.0),
        ChudanSotoUke => s((15.0, -15.0), (-10.0, 72.0), [-0.6, -0.8, 0.0], 0.0, 0.0),
        ChudanYokoUke => s((75.0, -20.0), (60.0, 58.0), [-0.3, -1.0, 0.0], 0.0, 0.0),
        GedanBarai => s((35.0, -50.0), (30.0, -44.0), [-0.3, 0.0, 1.0], 0.0, 0.0),
        ShutoUke => s((45.0, -20.0), (15.0, 45.0), [0.9, 0.3, 0.0], 0.0, 0.0),
        ShutoKamae => s((10.0, -80.0), (-50.0, 10.0), [0.0, 0.0, -1.0], 0.0, 0.0),
        ShutoJodanUchi => s((35.0, -2.0), (33.0, 6.0), [0.0, 0.0, -1.0], 0.0, 3.0),
        UrakenJodanUchi => s((80.0, 5.0), (85.0, 20.0), [0.3, 0.0, 1.0], 0.0, 5.0),
        TsukamiHikiyose => s((20.0, -60.0), (-40.0, 0.0), [0.0, 0.0, 1.0], 35.0, 0.0),
        ChudanKamae => s((10.0, -45.0), (-10.0, 25.0), [0.0, -1.0, 0.0], 0.0, 0.0),
    }
}

/// Unit direction of (azimuth, elevation) in degrees, tracker axes (+Z down).
fn direction((az, el): (f32, f32)) -> Vec3 {
    let (a, e) = (az.to_radians(), el.to_radians());
    Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), -e.sin())
}

/// The unit component of `v` perpendicular to the unit `axis`, if there is one.
pub(crate) fn perpendicular(v: Vec3, axis: Vec3) -> Option<Vec3> {
    (v - axis * v.dot(axis)).try_normalize()
}

/// The rotation taking +Z to `z` and +X to `x` (orthonormal).
pub(crate) fn frame(x: Vec3, z: Vec3) -> Quat {
    Quat::from_mat3(&Mat3::from_cols(x, z.cross(x), z)).normalize()
}

/// Local rotations of `RightShoulder`, `RightUpperArm`, `RightForearm`, `RightHand`.
///
/// At rest the arm hangs (+Z) with the palm towards the thigh (−Y) and the thumb forward
/// (+X); the elbow flexes about the upper arm's +Y, swinging the forearm towards its +X.
/// The shoulder's rotation puts the upper arm along its direction with the elbow's plane
/// of flexion through the forearm's; the forearm then turns about its own axis
/// (supination positive) until the palm faces as asked.
pub(crate) fn right_arm_rotations(p: ArmPosture) -> [Quat; 4] {
    let spec = arm_spec(p);
    let girdle = Quat::from_rotation_x(-spec.shrug.to_radians());
    let upper = direction(spec.upper);
    let fore = direction(spec.fore);
    let flex = upper.angle_between(fore);
    // A straight arm leaves the plane open: let the elbow point down, as in a punch.
    let bend = perpendicular(fore, upper)
        .filter(|_| flex > 1e-3)
        .or_else(|| perpendicular(Vec3::NEG_Z, upper))
        .unwrap_or(Vec3::X);
    let shoulder = frame(bend, upper);
    let flexed = shoulder * Quat::from_rotation_y(flex);
    let palm = flexed.inverse() * spec.palm;
    let twist = palm.x.atan2(-palm.y);
    [
        girdle,
        girdle.inverse() * shoulder,
        Quat::from_rotation_y(flex) * Quat::from_rotation_z(twist),
        Quat::from_rotation_x(spec.wrist.to_radians()),
    ]
}

/// The mirror image of a rotation across the body's sagittal (XZ) plane: the left side's
/// counterpart of a right-side joint rotation.
pub(crate) fn mirror(q: Quat) -> Quat {
    Quat::from_xyzw(-q.x, q.y, -q.z, q.w)
}

/// Local rotations of the left arm's joints for a posture: the right arm's, mirrored.
pub(crate) fn left_arm_rotations(p: ArmPosture) -> [Quat; 4] {
    right_arm_rotations(p).map(mirror)
}

// ---------------------------------------------------------------------------------------
// Legs: stance geometry solved into joint angles for each body.

/// Where a foot stands, in units of the straight leg length (hip joint to floor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Place {
    /// Ankle this far forward of the pelvis (negative: behind).
    At(f32),
    /// As far forward (or back) as leaves the knee bent by this many degrees.
    Reach { forward: bool, knee_deg: f32 },
}

/// One foot of a stance; lateral and toe-out are measured outwards from the midline, so
/// the same numbers describe either foot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FootSpec {
    pub place: Place,
    /// Ankle distance from the midline, × leg length.
    pub lateral: f32,
    /// Toes turned out, degrees.
    pub toe_out: f32,
    /// Heel raised with the ball of the foot on the floor, degrees.
    pub heel_raise: f32,
    /// Knee pressed out beyond the line of the toes, degrees.
    pub knee_out: f32,
}

/// A leg posture's geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum LegSpec {
    /// Both feet on the floor; hip joints `pelvis` × leg length above it.
    Stance { pelvis: f32, right: FootSpec, left: FootSpec },
    /// One leg raised in a kick with these joint angles (degrees); the other stands with
    /// its knee bent by `support_knee`, which sets the pelvis height.
    Kick { right_kicks: bool, support: FootSpec, support_knee: f32, hip_flex: f32, knee: f32, ankle_point: f32 },
}

impl LegSpec {
    /// The same posture with left and right exchanged.
    fn mirrored(self) -> LegSpec {
        match self {
            LegSpec::Stance { pelvis, right, left } => LegSpec::Stance { pelvis, right: left, left: right },
            LegSpec::Kick { right_kicks, support, support_knee, hip_flex, knee, ankle_point } => {
                LegSpec::Kick { right_kicks: !right_kicks, support, support_knee, hip_flex, knee, ankle_point }
            }
        }
    }
}

/// `pelvis` of a stance that stands as tall as its nearly straight (`Reach`) legs allow.
const STRAIGHT: f32 = 1.0;

fn foot(place: Place, lateral: f32, toe_out: f32) -> FootSpec {
    FootSpec { place, lateral, toe_out, heel_raise: 0.0, knee_out: 0.0 }
}

/// The geometry of a leg posture (right-forward forms; the `Hidari` ones are mirrored).
pub(crate) fn leg_spec(p: LegPosture) -> LegSpec {
    use LegPosture::*;
    let straight = |lateral, toe_out| foot(Place::Reach { forward: false, knee_deg: 4.0 }, lateral, toe_out);
    let symmetric = |pelvis, f: FootSpec| LegSpec::Stance { pelvis, right: f, left: f };
    let zenkutsu = LegSpec::Stance {
        pelvis: 0.80,
        right: foot(Place::At(0.40), 0.13, 0.0),
        left: foot(Place::Reach { forward: false, knee_deg: 6.0 }, 0.13, 25.0),
    };
    let kokutsu = LegSpec::Stance {
        pelvis: 0.80,
        right: foot(Place::Reach { forward: true, knee_deg: 15.0 }, 0.06, 0.0),
        left: foot(Place::At(-0.22), 0.02, 90.0),
    };
    let nekoashi = LegSpec::Stance {
        pelvis: 0.82,
        right: FootSpec { heel_raise: 35.0, ..foot(Place::At(0.20), 0.07, 0.0) },
        left: foot(Place::At(-0.06), 0.07, 30.0),
    };
    let mae_geri = LegSpec::Kick {
        right_kicks: true,
        support: foot(Place::At(-0.02), 0.08, 20.0),
        support_knee: 15.0,
        hip_flex: 85.0,
        knee: 10.0,
        ankle_point: 60.0,
    };
    match p {
        MusubiDachi => symmetric(STRAIGHT, straight(0.045, 30.0)),
        HeikoDachi => symmetric(STRAIGHT, straight(0.11, 0.0)),
        KibaDachi => symmetric(0.80, FootSpec { knee_out: 20.0, ..foot(Place::At(0.0), 0.42, 0.0) }),
        ShikoDachi => symmetric(0.74, foot(Place::At(0.0), 0.45, 45.0)),
        MigiZenkutsuDachi => zenkutsu,
        HidariZenkutsuDachi => zenkutsu.mirrored(),
        MigiKokutsuDachi => kokutsu,
        HidariKokutsuDachi => kokutsu.mirrored(),
        MigiNekoashiDachi => nekoashi,
        HidariNekoashiDachi => nekoashi.mirrored(),
        MigiMaeGeri => mae_geri,
        HidariMaeGeri => mae_geri.mirrored(),
    }
}

/// Perturbs a leg posture by a performer's deviation (`amount` ≈ radians): pelvis height
/// and foot placement by a fraction of leg length, toe-out by an angle. Keeps both feet on
/// the floor, which perturbing joint angles would not.
pub(crate) fn jitter_legs(spec: LegSpec, amount: f32, m: &mut super::mix::Mix) -> LegSpec {
    let f = |s: FootSpec, m: &mut super::mix::Mix| FootSpec {
        place: match s.place {
            Place::At(x) => Place::At(x + m.sym(0.4 * amount)),
            Place::Reach { forward, knee_deg } => {
                Place::Reach { forward, knee_deg: (knee_deg + m.sym(amount.to_degrees())).max(1.0) }
            }
        },
        lateral: (s.lateral + m.sym(0.3 * amount)).max(0.03),
        toe_out: s.toe_out + m.sym(amount.to_degrees()),
        ..s
    };
    match spec {
        LegSpec::Stance { pelvis, right, left } => {
            let pelvis = if pelvis >= STRAIGHT { pelvis } else { pelvis + m.sym(0.3 * amount) };
            LegSpec::Stance { pelvis, right: f(right, m), left: f(left, m) }
        }
        LegSpec::Kick { right_kicks, support, support_knee, hip_flex, knee, ankle_point } => {
            let d = amount.to_degrees();
            LegSpec::Kick {
                right_kicks,
                support: f(support, m),
                support_knee,
                hip_flex: hip_flex + m.sym(2.0 * d),
                knee: (knee + m.sym(2.0 * d)).max(0.0),
                ankle_point,
            }
        }
    }
}

/// Local rotations of the legs: right thigh, shin, foot, then left thigh, shin, foot.
pub(crate) fn leg_rotations(spec: LegSpec, body: &Body) -> [Quat; 6] {
    let (right, left) = match spec {
        LegSpec::Stance { pelvis, right, left } => {
            let h = stance_height(pelvis, &right, &left, body);
            (solve_leg(body, 1.0, h, &right), solve_leg(body, -1.0, h, &left))
        }
        LegSpec::Kick { right_kicks, support, support_knee, hip_flex, knee, ankle_point } => {
            let s = if right_kicks { -1.0 } else { 1.0 };
            let h = support_height(body, s, &support, support_knee);
            let stand = solve_leg(body, s, h, &support);
            let kick = [
                Quat::from_rotation_y(hip_flex.to_radians()),
                Quat::from_rotation_y(-knee.to_radians()),
                Quat::from_rotation_y(-ankle_point.to_radians()),
            ];
            if right_kicks {
                (kick, stand)
            } else {
                (stand, kick)
            }
        }
    };
    [right[0], right[1], right[2], left[0], left[1], left[2]]
}

/// Hip joint height (metres) of a stance. [`STRAIGHT`] means as high as the lower of the
/// two (nearly straight, `Reach`) legs allows.
fn stance_height(pelvis: f32, right: &FootSpec, left: &FootSpec, body: &Body) -> f32 {
    if pelvis < STRAIGHT {
        return pelvis * body.leg_length();
    }
    let reach = |f: &FootSpec, s: f32| match f.place {
        Place::Reach { knee_deg, .. } => support_height(body, s, &FootSpec { place: Place::At(0.0), ..*f }, knee_deg),
        Place::At(_) => body.leg_length(),
    };
    reach(right, 1.0).min(reach(left, -1.0))
}

/// Hip–ankle distance of a leg whose knee is bent by `knee_deg`.
fn reach_of(body: &Body, knee_deg: f32) -> f32 {
    let (t, s) = (body.thigh, body.shin);
    (t * t + s * s + 2.0 * t * s * knee_deg.to_radians().cos()).sqrt()
}

/// Hip joint height (metres) at which the leg on side `s` (+1 right), standing where
/// `foot` says (`At`), has its knee bent by `knee_deg`.
fn support_height(body: &Body, s: f32, foot: &FootSpec, knee_deg: f32) -> f32 {
    let l = body.leg_length();
    let ankle = ankle_floor_offset(body, s, foot);
    let x = match foot.place {
        Place::At(x) => x * l,
        Place::Reach { .. } => 0.0,
    } + ankle.x;
    let y = s * foot.lateral * l + ankle.y - s * body.hip_half_width;
    let d = reach_of(body, knee_deg);
    (d * d - x * x - y * y).max(0.0).sqrt() - ankle.z
}

/// The foot's rotation in the pelvis frame: toes turned out, heel raised.
fn foot_rotation(s: f32, f: &FootSpec) -> Quat {
    Quat::from_rotation_z(s * f.toe_out.to_radians()) * Quat::from_rotation_y(-f.heel_raise.to_radians())
}

/// Ankle position relative to the foot's floor point (x, y where a flat foot's ankle would
/// be, z = 0 on the floor): up by the ankle height, and for a raised heel moved so that the
/// toes stay where a flat foot's toes would be.
fn ankle_floor_offset(body: &Body, s: f32, f: &FootSpec) -> Vec3 {
    let toe = Vec3::new(body.foot, 0.0, body.ankle);
    let flat = Quat::from_rotation_z(s * f.toe_out.to_radians()) * toe;
    Vec3::new(0.0, 0.0, -body.ankle) + flat - foot_rotation(s, f) * toe
}

/// Two-bone inverse kinematics of one leg (side `s`: +1 right, −1 left) for a hip joint
/// `hip_height` metres above the floor: local rotations of thigh, shin and foot.
///
/// The knee bends in the plane through hip and ankle that contains the direction the knee
/// points (over the toes, or further out); the shin flexes backwards about the thigh's +Y;
/// the ankle turns the foot to lie as the stance asks (flat, toes out, heel raised).
fn solve_leg(body: &Body, s: f32, hip_height: f32, f: &FootSpec) -> [Quat; 3] {
    let (t, sh, l) = (body.thigh, body.shin, body.leg_length());
    let hip = Vec3::new(0.0, s * body.hip_half_width, 0.0);
    let lift = ankle_floor_offset(body, s, f);
    let floor = hip_height; // floor z relative to the hip joint (z down)
    let y = s * f.lateral * l + lift.y;
    let z = floor + lift.z;
    let x = match f.place {
        Place::At(x) => x * l + lift.x,
        Place::Reach { forward, knee_deg } => {
            let d = reach_of(body, knee_deg);
            let dy = y - hip.y;
            let ax = (d * d - dy * dy - z * z).max(0.0).sqrt();
            if forward {
                ax
            } else {
                -ax
            }
        }
    };
    let v = Vec3::new(x, y, z) - hip;
    let d = v.length().clamp(1e-4, t + sh);
    let dir = v / v.length().max(1e-6);
    let knee = std::f32::consts::PI - ((t * t + sh * sh - d * d) / (2.0 * t * sh)).clamp(-1.0, 1.0).acos();
    let at_hip = ((t * t + d * d - sh * sh) / (2.0 * t * d)).clamp(-1.0, 1.0).acos();
    let hint = Quat::from_rotation_z(s * (f.toe_out + f.knee_out).to_radians()) * Vec3::X;
    let front = perpendicular(hint, dir).unwrap_or(Vec3::X);
    let thigh_dir = dir * at_hip.cos() + front * at_hip.sin();
    // The knee's front: away from the shin, perpendicular to the thigh.
    let shin_dir = (dir * d - thigh_dir * t) / sh;
    let kneecap = perpendicular(-shin_dir, thigh_dir).filter(|_| knee > 1e-3).unwrap_or(front);
    let thigh = frame(kneecap, thigh_dir);
    let shin = Quat::from_rotation_y(-knee);
    let ankle = (thigh * shin).inverse() * foot_rotation(s, f);
    [thigh, shin, ankle.normalize()]
}
