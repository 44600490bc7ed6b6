//! Standardization: method step 2 — the same motion by any actor gives the same data.
//!
//! Per frame, in a right-handed frame with +Z up (the *world-up* frame W: +X forward,
//! +Y left, +Z up, which is the tracker frame turned 180° about X):
//! - head, arms and trunk relative to the waist: origin at the waist sensor, axes of the
//!   waist sensor ([`UpperFrame::Waist`], the paper's choice) or of the waist's heading
//!   ([`UpperFrame::Heading`]: yaw only, vertical kept, robust to pelvis tilt);
//! - legs in the waist's heading frame with its origin on the floor below the waist sensor,
//!   +X the body's front projected on the floor;
//! - every chain scaled from the actor's lengths to the standard model's: the trunk
//!   (waist → chest → head) about the waist, each arm about the chest, the legs (heights
//!   included) about the floor point, each by one factor per chain.
//!
//! A sample's orientation is the sensor's relative to its part's frame.

use crate::frame::{Frame, Pose};
use crate::site::{Site, SiteMap};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default standard model: `config/standard-model.toml`, built in.
pub const STANDARD_MODEL_TOML: &str = include_str!("../config/standard-model.toml");

/// The standard model's chain lengths (metres), see `config/standard-model.toml`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StandardModel {
    pub waist_height: f32,
    pub trunk_length: f32,
    pub arm_length: f32,
}

#[derive(Debug, thiserror::Error)]
pub enum StandardizeError {
    #[error("{path}: {msg}")]
    Model { path: String, msg: String },
    #[error("calibration: {0}")]
    Calibration(String),
}

impl StandardModel {
    /// Parses a standard-model file's text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<StandardModel, StandardizeError> {
        let m: StandardModel =
            toml::from_str(text).map_err(|e| StandardizeError::Model { path: origin.into(), msg: e.to_string() })?;
        for (k, v) in [("waist_height", m.waist_height), ("trunk_length", m.trunk_length), ("arm_length", m.arm_length)]
        {
            if !(v.is_finite() && v > 0.05 && v < 3.0) {
                return Err(StandardizeError::Model {
                    path: origin.into(),
                    msg: format!("{k} = {v}: not a plausible length in metres"),
                });
            }
        }
        Ok(m)
    }

    pub fn load(path: &Path) -> Result<StandardModel, StandardizeError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| StandardizeError::Model { path: path.display().to_string(), msg: e.to_string() })?;
        StandardModel::parse(&text, &path.display().to_string())
    }
}

impl Default for StandardModel {
    fn default() -> Self {
        StandardModel::parse(STANDARD_MODEL_TOML, "config/standard-model.toml")
            .expect("the built-in standard model is valid")
    }
}

/// Which frame head, arms and trunk are expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UpperFrame {
    /// The waist sensor's own axes (the paper).
    Waist,
    /// The waist's heading: yaw removed, vertical kept.
    #[default]
    Heading,
}

/// Tracker frame (+Z down) → world-up frame W (+Z up): a half turn about X.
pub fn to_world_up(p: Pose) -> Pose {
    let m = Quat::from_xyzw(1.0, 0.0, 0.0, 0.0);
    Pose { pos: Vec3::new(p.pos.x, -p.pos.y, -p.pos.z), rot: (m * p.rot * m).normalize() }
}

/// An actor's body as the standardizer needs it, from a reference pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Floor height in W (the foot sensors' height in the reference pose).
    pub floor_z: f32,
    /// The body's front in the waist sensor's own axes (W convention).
    pub front_local: Vec3,
    /// Waist sensor height above the floor.
    pub waist_height: f32,
    /// Waist → chest → head.
    pub trunk_length: f32,
    pub right_arm_length: f32,
    pub left_arm_length: f32,
}

impl Calibration {
    /// Calibration from one reference pose (standing, arms straight), poses per site in
    /// the tracker frame. Frames may be averaged by the caller first.
    pub fn from_pose(site_pose: impl Fn(Site) -> Option<Pose>) -> Result<Calibration, StandardizeError> {
        let get = |s: Site| {
            site_pose(s).map(to_world_up).ok_or_else(|| StandardizeError::Calibration(format!("no valid {s} sample")))
        };
        let waist = get(Site::Waist)?;
        let (rf, lf) = (get(Site::RightFoot)?.pos, get(Site::LeftFoot)?.pos);
        let floor_z = 0.5 * (rf.z + lf.z);
        let right = get(Site::RightThigh)?.pos - get(Site::LeftThigh)?.pos;
        let right_h = Vec3::new(right.x, right.y, 0.0);
        if right_h.length() < 0.02 {
            return Err(StandardizeError::Calibration(
                "the thigh sensors are not side by side: cannot tell the body's front".into(),
            ));
        }
        let front = Vec3::Z.cross(right_h).normalize();
        let chain = |sites: &[Site]| -> Result<f32, StandardizeError> {
            let mut len = 0.0;
            for w in sites.windows(2) {
                len += (get(w[1])?.pos - get(w[0])?.pos).length();
            }
            Ok(len)
        };
        let cal = Calibration {
            floor_z,
            front_local: waist.rot.inverse() * front,
            waist_height: waist.pos.z - floor_z,
            trunk_length: chain(&[Site::Waist, Site::Chest, Site::Head])?,
            right_arm_length: chain(&[Site::RightUpperArm, Site::RightForearm, Site::RightHand])?,
            left_arm_length: chain(&[Site::LeftUpperArm, Site::LeftForearm, Site::LeftHand])?,
        };
        for (k, v) in [
            ("waist height", cal.waist_height),
            ("trunk", cal.trunk_length),
            ("right arm", cal.right_arm_length),
            ("left arm", cal.left_arm_length),
        ] {
            if !(v.is_finite() && v > 0.05) {
                return Err(StandardizeError::Calibration(format!(
                    "{k} measures {v:.3} m: not a standing reference pose"
                )));
            }
        }
        Ok(cal)
    }

    /// Calibration of a recording: lengths and the body's front from the skeleton's rest
    /// pose (limbs straight), the floor from the feet of the first frame (the take's own
    /// world, where the rest pose does not stand). Poses per site, tracker frame.
    pub fn from_rest_and_first(rest: &[Pose; 15], first: &[Pose; 15]) -> Result<Calibration, StandardizeError> {
        let mut cal = Calibration::from_pose(|s| Some(rest[s as usize]))?;
        // Waist height stays the rest pose's (standing straight, from its own floor).
        let foot = |s: Site| to_world_up(first[s as usize]).pos.z;
        cal.floor_z = 0.5 * (foot(Site::RightFoot) + foot(Site::LeftFoot));
        Ok(cal)
    }

    /// Calibration from the average of several frames of a still reference pose.
    pub fn from_frames(frames: &[Frame], sites: &SiteMap) -> Result<Calibration, StandardizeError> {
        let mean = |s: Site| -> Option<Pose> {
            let i = sites.index_of(s)?;
            let valid: Vec<Pose> = frames
                .iter()
                .map(|f| f.samples().get(i).copied())
                .filter_map(|x| x.filter(|x| x.valid).map(|x| x.pose))
                .collect();
            let first = valid.first()?;
            let pos = valid.iter().map(|p| p.pos).sum::<Vec3>() / valid.len() as f32;
            // Quaternions near each other: sign-aligned sum, normalized.
            let q = valid.iter().fold(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0), |acc, p| {
                let r = if p.rot.dot(first.rot) < 0.0 { -p.rot } else { p.rot };
                acc + r
            });
            Some(Pose { pos, rot: q.normalize() })
        };
        Calibration::from_pose(mean)
    }
}

/// One standardized sample.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct StdSample {
    pub pos: Vec3,
    pub rot: Quat,
    pub valid: bool,
}

/// A standardized frame: one sample per site (indexed by `Site as usize`), and the root.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct StdFrame {
    pub samples: [StdSample; 15],
    /// The body's place in the take's world: the floor point below the waist sensor (world
    /// up frame, scaled like the legs, so that a step of the standard model is a step) and
    /// the waist's heading (a turn about +Z). Every site above is relative to the body, so
    /// without this a walk forward and a walk backward are one motion; [`crate::travel`]
    /// compares it between the frames of a motion.
    pub root: StdSample,
}

impl StdFrame {
    pub fn get(&self, s: Site) -> &StdSample {
        &self.samples[s as usize]
    }
}

/// Scale factors of the chains, actor → standard.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Scales {
    legs: f32,
    trunk: f32,
    right_arm: f32,
    left_arm: f32,
}

/// Turns raw frames of one actor into standardized frames. No allocation per frame.
#[derive(Clone, Debug)]
pub struct Standardizer {
    cal: Calibration,
    scales: Scales,
    upper: UpperFrame,
    /// Sensor index per site (`None`: the rig has no such sensor).
    index: [Option<usize>; 15],
    /// Last good heading, kept when the waist's front points straight up or down.
    heading: f32,
}

const ARM_SITES: [[Site; 3]; 2] = [
    [Site::RightUpperArm, Site::RightForearm, Site::RightHand],
    [Site::LeftUpperArm, Site::LeftForearm, Site::LeftHand],
];
const LEG_SITES: [Site; 6] =
    [Site::RightThigh, Site::RightShin, Site::RightFoot, Site::LeftThigh, Site::LeftShin, Site::LeftFoot];

impl Standardizer {
    pub fn new(model: &StandardModel, cal: Calibration, sites: &SiteMap, upper: UpperFrame) -> Standardizer {
        let scales = Scales {
            legs: model.waist_height / cal.waist_height,
            trunk: model.trunk_length / cal.trunk_length,
            right_arm: model.arm_length / cal.right_arm_length,
            left_arm: model.arm_length / cal.left_arm_length,
        };
        let mut index = [None; 15];
        for s in Site::ALL {
            index[s as usize] = sites.index_of(s);
        }
        Standardizer { cal, scales, upper, index, heading: 0.0 }
    }

    pub fn calibration(&self) -> &Calibration {
        &self.cal
    }

    fn raw(&self, f: &Frame, s: Site) -> Option<Pose> {
        let i = self.index[s as usize]?;
        f.samples().get(i).filter(|x| x.valid).map(|x| to_world_up(x.pose))
    }

    /// Standardizes `f` into `out`. Without a valid waist sample nothing can be placed and
    /// every sample of `out` is invalid.
    pub fn standardize(&mut self, f: &Frame, out: &mut StdFrame) {
        out.samples = [StdSample::default(); 15];
        out.root = StdSample::default();
        let Some(waist) = self.raw(f, Site::Waist) else { return };
        let front = waist.rot * self.cal.front_local;
        if Vec3::new(front.x, front.y, 0.0).length() > 1e-3 {
            self.heading = front.y.atan2(front.x);
        }
        let heading = Quat::from_rotation_z(self.heading);
        let upper = match self.upper {
            UpperFrame::Waist => waist.rot,
            UpperFrame::Heading => heading,
        };
        let upper_inv = upper.inverse();
        let rel = |p: Pose| StdSample {
            pos: upper_inv * (p.pos - waist.pos),
            rot: (upper_inv * p.rot).normalize(),
            valid: true,
        };
        out.samples[Site::Waist as usize] =
            StdSample { pos: Vec3::ZERO, rot: (upper_inv * waist.rot).normalize(), valid: true };
        // Trunk chain about the waist.
        for s in [Site::Chest, Site::Head] {
            if let Some(p) = self.raw(f, s) {
                let mut x = rel(p);
                x.pos *= self.scales.trunk;
                out.samples[s as usize] = x;
            }
        }
        // Arms about the chest (raw chest position as the chain's root, placed where the
        // scaled trunk put it).
        if let Some(chest) = self.raw(f, Site::Chest) {
            let chest_raw = upper_inv * (chest.pos - waist.pos);
            let chest_std = out.samples[Site::Chest as usize].pos;
            for (sites, k) in ARM_SITES.iter().zip([self.scales.right_arm, self.scales.left_arm]) {
                for &s in sites {
                    if let Some(p) = self.raw(f, s) {
                        let mut x = rel(p);
                        x.pos = chest_std + (x.pos - chest_raw) * k;
                        out.samples[s as usize] = x;
                    }
                }
            }
        }
        // Legs in the heading frame about the floor point below the waist.
        let heading_inv = heading.inverse();
        let origin = Vec3::new(waist.pos.x, waist.pos.y, self.cal.floor_z);
        let height = waist.pos.z - self.cal.floor_z;
        out.root = StdSample {
            pos: Vec3::new(waist.pos.x, waist.pos.y, height) * self.scales.legs,
            rot: heading,
            valid: true,
        };
        for s in LEG_SITES {
            if let Some(p) = self.raw(f, s) {
                out.samples[s as usize] = StdSample {
                    pos: heading_inv * (p.pos - origin) * self.scales.legs,
                    rot: (heading_inv * p.rot).normalize(),
                    valid: true,
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Sample;

    /// A stick figure standing at `at` facing `yaw` (tracker frame, radians), scaled by `k`.
    fn figure(k: f32, at: Vec3, yaw: f32, arm_raise: f32) -> Frame {
        // Site positions of a 1.70 m figure in a body frame: +X front, +Y right, +Z down,
        // origin on the floor.
        let body: [(Site, Vec3); 15] = [
            (Site::Head, Vec3::new(0.0, 0.0, -1.59)),
            (Site::Chest, Vec3::new(0.05, 0.0, -1.22)),
            (Site::Waist, Vec3::new(0.0, 0.0, -0.90)),
            (Site::RightUpperArm, Vec3::new(0.0, 0.22, -1.23)),
            (Site::RightForearm, Vec3::new(0.0, 0.22, -0.95)),
            (Site::RightHand, Vec3::new(0.0, 0.22, -0.73)),
            (Site::LeftUpperArm, Vec3::new(0.0, -0.22, -1.23)),
            (Site::LeftForearm, Vec3::new(0.0, -0.22, -0.95)),
            (Site::LeftHand, Vec3::new(0.0, -0.22, -0.73)),
            (Site::RightThigh, Vec3::new(0.0, 0.09, -0.69)),
            (Site::RightShin, Vec3::new(0.0, 0.09, -0.28)),
            (Site::RightFoot, Vec3::new(0.05, 0.09, -0.03)),
            (Site::LeftThigh, Vec3::new(0.0, -0.09, -0.69)),
            (Site::LeftShin, Vec3::new(0.0, -0.09, -0.28)),
            (Site::LeftFoot, Vec3::new(0.05, -0.09, -0.03)),
        ];
        let turn = Quat::from_rotation_z(yaw);
        let shoulder = body[3].1;
        let raise = Quat::from_rotation_y(arm_raise);
        let mut f = Frame::new(15);
        for (i, (site, p)) in body.iter().enumerate() {
            let mut p = *p;
            let mut rot = Quat::IDENTITY;
            if matches!(site, Site::RightForearm | Site::RightHand) {
                p = shoulder + raise * (p - shoulder);
                rot = raise;
            }
            f.samples_mut()[i] = Sample::valid(Pose { pos: at + turn * (p * k), rot: turn * rot });
        }
        f
    }

    fn standardized(k: f32, at: Vec3, yaw: f32, raise: f32, upper: UpperFrame) -> StdFrame {
        let sites = SiteMap::default();
        let cal = Calibration::from_frames(&[figure(k, at, yaw, 0.0)], &sites).unwrap();
        let mut s = Standardizer::new(&StandardModel::default(), cal, &sites, upper);
        let mut out = StdFrame::default();
        s.standardize(&figure(k, at, yaw, raise), &mut out);
        out
    }

    #[test]
    fn size_position_and_heading_do_not_matter() {
        for upper in [UpperFrame::Waist, UpperFrame::Heading] {
            let a = standardized(1.0, Vec3::ZERO, 0.0, 0.8, upper);
            let b = standardized(1.15, Vec3::new(1.5, -0.7, -0.02), 2.1, 0.8, upper);
            for s in Site::ALL {
                let (x, y) = (a.get(s), b.get(s));
                assert!(x.valid && y.valid, "{s}");
                assert!((x.pos - y.pos).length() < 1e-4, "{s}: {:?} vs {:?}", x.pos, y.pos);
                assert!(x.rot.dot(y.rot).abs() > 1.0 - 1e-6, "{s}");
            }
        }
    }

    #[test]
    fn frame_is_z_up_front_x_and_scaled_to_the_standard_model() {
        let a = standardized(1.2, Vec3::ZERO, 0.7, 0.0, UpperFrame::Heading);
        // Head above the waist, right side is −Y in a right-handed +Z-up frame.
        assert!(a.get(Site::Head).pos.z > 0.5);
        assert!(a.get(Site::RightHand).pos.y < -0.1);
        assert!(a.get(Site::LeftHand).pos.y > 0.1);
        // Feet on the floor, waist at the standard height.
        assert!(a.get(Site::RightFoot).pos.z.abs() < 1e-4);
        let model = StandardModel::default();
        let trunk = a.get(Site::Chest).pos.length() + (a.get(Site::Head).pos - a.get(Site::Chest).pos).length();
        assert!((trunk - model.trunk_length).abs() < 1e-3, "{trunk}");
        // A raised arm moves the hand forward.
        let b = standardized(1.2, Vec3::ZERO, 0.7, 1.2, UpperFrame::Heading);
        assert!(b.get(Site::RightHand).pos.x > a.get(Site::RightHand).pos.x + 0.2);
    }

    #[test]
    fn the_root_is_where_the_body_stands_and_faces_scaled_like_the_legs() {
        let sites = SiteMap::default();
        let model = StandardModel::default();
        let cal = Calibration::from_frames(&[figure(1.2, Vec3::ZERO, 0.0, 0.0)], &sites).unwrap();
        let mut s = Standardizer::new(&model, cal, &sites, UpperFrame::Heading);
        let mut out = StdFrame::default();
        // Tracker frame: 1 m forward (+X) and 0.5 m right (+Y), turned 90° (yaw about +Z down).
        s.standardize(&figure(1.2, Vec3::new(1.0, 0.5, 0.0), 0.7, 0.0), &mut out);
        let k = model.waist_height / cal.waist_height;
        assert!(out.root.valid);
        // World-up frame: +Y is left, so 0.5 m right is y = −0.5; the height is the waist's.
        let want = Vec3::new(1.0, -0.5, cal.waist_height) * k;
        assert!((out.root.pos - want).length() < 1e-4, "{:?} vs {want:?}", out.root.pos);
        let f = out.root.rot * Vec3::X;
        assert!((f.y.atan2(f.x) + 0.7).abs() < 1e-4, "a turn to the right is a negative heading");
        // Without a waist, no root.
        let mut f = figure(1.2, Vec3::ZERO, 0.0, 0.0);
        f.samples_mut()[2].valid = false;
        s.standardize(&f, &mut out);
        assert!(!out.root.valid);
    }

    #[test]
    fn missing_waist_leaves_everything_invalid() {
        let sites = SiteMap::default();
        let cal = Calibration::from_frames(&[figure(1.0, Vec3::ZERO, 0.0, 0.0)], &sites).unwrap();
        let mut s = Standardizer::new(&StandardModel::default(), cal, &sites, UpperFrame::Heading);
        let mut f = figure(1.0, Vec3::ZERO, 0.0, 0.0);
        f.samples_mut()[2].valid = false;
        let mut out = StdFrame::default();
        s.standardize(&f, &mut out);
        assert!(out.samples.iter().all(|x| !x.valid));
    }

    #[test]
    fn bad_model_files_are_refused() {
        assert!(StandardModel::parse("waist_height = 0.9\ntrunk_length = 0.7\n", "m.toml").is_err());
        assert!(StandardModel::parse("waist_height = -1\ntrunk_length = 0.7\narm_length = 0.5\n", "m.toml").is_err());
        assert!(StandardModel::parse("waist_height = 0.9\ntrunk_length = 0.7\narm_length = 0.5\nneck = 1\n", "m.toml")
            .is_err());
    }
}
