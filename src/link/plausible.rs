//! Plausibility: a sample counts only if a body could have produced it.
//!
//! Neither protocol has a checksum, so a byte corrupted on the line can decode into a
//! well-formed record whose values are wrong. Before a frame leaves the link each valid
//! sample is checked against the device's range (finite, each axis within the range, a unit
//! quaternion) and against the sensor's last accepted sample: a move faster than
//! [`Plausibility::max_speed_m_s`] or a turn faster than
//! [`Plausibility::max_angular_speed_deg_s`] over the time between them is a jump no body
//! makes. Such a sample is marked invalid (the pipeline then treats it as a sensor without
//! a record in that frame) and counted. A sensor that really did jump (a sensor moved to
//! another body during a pause, a first sample that was itself corrupted) is re-anchored
//! after [`REANCHOR_FRAMES`] consecutive samples that agree with each other.

use crate::frame::{Frame, Sample, MAX_SENSORS};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// Consecutive mutually consistent samples after which a sensor's reference moves to them.
pub const REANCHOR_FRAMES: u32 = 3;
/// Allowance for measurement noise on top of the speed limits, whatever the interval.
const NOISE_M: f32 = 0.005;
const NOISE_RAD: f32 = 1.0 * std::f32::consts::PI / 180.0;
/// How far a unit quaternion's norm may be off (f32 and 14-bit rounding stay far inside).
const NORM_TOLERANCE: f32 = 0.02;

/// `[tracker.plausibility]`: the limits a sample must meet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Plausibility {
    /// Fastest a sensor on the body moves, m/s. Default 20: the fastest body segments in
    /// sport — a kicking foot, a striking fist, a pitching hand — peak at roughly 10 to 20
    /// m/s in published motion-capture studies; 20 keeps every real movement and still
    /// refuses a jump of a metre within one frame at 30 fps.
    pub max_speed_m_s: f32,
    /// Fastest a sensor turns, degrees/s. Default 3000: striking and throwing segments
    /// turn at up to about 2000–3000 °/s (only the long-axis spin of a pitcher's upper arm
    /// is known to be faster, about 7000 °/s, and no sensor of the suit sits there alone).
    pub max_angular_speed_deg_s: f32,
    /// Farthest from the transmitter a sample may lie along any axis, metres. Default
    /// 3.66: the longest range of either device, the Flock's 144 in full scale (per axis)
    /// with an extended-range transmitter (a Flock without one is held to its own, shorter
    /// full scale too).
    pub max_range_m: f32,
}

impl Default for Plausibility {
    fn default() -> Self {
        Plausibility { max_speed_m_s: 20.0, max_angular_speed_deg_s: 3000.0, max_range_m: 3.66 }
    }
}

impl Plausibility {
    /// Checks the limits themselves; `Err` names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_angular_speed_deg_s", self.max_angular_speed_deg_s),
            ("max_range_m", self.max_range_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("tracker.plausibility.{name} = {v}: must be positive"));
            }
        }
        Ok(())
    }
}

/// A sensor's last accepted sample.
#[derive(Clone, Copy, Debug)]
struct Anchor {
    pos: Vec3,
    rot: Quat,
    ns: u64,
}

/// The checker of one link: per-sensor references, no allocation per frame.
#[derive(Clone, Debug)]
pub struct Checker {
    limits: Plausibility,
    range_m: f32,
    /// The shortest time between two measurements (the poll or stream period): frames
    /// that arrive closer together were still measured this far apart.
    min_interval_ns: u64,
    anchors: [Option<Anchor>; MAX_SENSORS],
    /// Rejected samples that agree with each other, and how many in a row.
    candidates: [Option<(Anchor, u32)>; MAX_SENSORS],
}

impl Checker {
    /// `range_m`: the device's own range (the Flock's full scale), capped by the limits'.
    pub fn new(limits: &Plausibility, range_m: f32, min_interval_s: f64) -> Checker {
        Checker {
            range_m: range_m.min(limits.max_range_m),
            limits: limits.clone(),
            min_interval_ns: (min_interval_s.max(0.0) * 1e9) as u64,
            anchors: [None; MAX_SENSORS],
            candidates: [None; MAX_SENSORS],
        }
    }

    /// Marks every implausible sample of `frame` invalid (it must carry its receive
    /// time); returns how many.
    pub fn check(&mut self, frame: &mut Frame) -> u64 {
        let ns = frame.received_ns;
        let mut rejected = 0;
        for (i, s) in frame.samples_mut().iter_mut().enumerate() {
            if s.valid && !self.accept(i, s, ns) {
                s.valid = false;
                rejected += 1;
            }
        }
        rejected
    }

    fn in_range(&self, s: &Sample) -> bool {
        let p = s.pose.pos;
        let q = s.pose.rot;
        p.is_finite()
            && p.abs().max_element() <= self.range_m
            && q.is_finite()
            && (q.length() - 1.0).abs() <= NORM_TOLERANCE
    }

    /// Whether `to` could follow `from`.
    fn reachable(&self, from: &Anchor, to: &Anchor) -> bool {
        let dt = (to.ns.saturating_sub(from.ns).max(self.min_interval_ns)) as f32 * 1e-9;
        let moved = from.pos.distance(to.pos);
        let turned = angle(from.rot, to.rot);
        moved <= self.limits.max_speed_m_s * dt + NOISE_M
            && turned <= self.limits.max_angular_speed_deg_s.to_radians() * dt + NOISE_RAD
    }

    fn accept(&mut self, i: usize, s: &Sample, ns: u64) -> bool {
        if !self.in_range(s) {
            return false;
        }
        let here = Anchor { pos: s.pose.pos, rot: s.pose.rot.normalize(), ns };
        let ok = match &self.anchors[i] {
            None => true,
            Some(a) => self.reachable(a, &here),
        };
        if ok {
            self.anchors[i] = Some(here);
            self.candidates[i] = None;
            return true;
        }
        let run = match &self.candidates[i] {
            Some((c, n)) if self.reachable(c, &here) => n + 1,
            _ => 1,
        };
        if run >= REANCHOR_FRAMES {
            self.anchors[i] = Some(here);
            self.candidates[i] = None;
            return true;
        }
        self.candidates[i] = Some((here, run));
        false
    }
}

/// The angle of the rotation between two unit quaternions, radians in [0, π].
fn angle(a: Quat, b: Quat) -> f32 {
    let d = a.conjugate() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Pose;
    use proptest::prelude::*;

    const FRAME_NS: u64 = 33_333_333;

    fn frame(pos: Vec3, rot: Quat, k: u64) -> Frame {
        let mut f = Frame::new(1);
        f.samples_mut()[0] = Sample::valid(Pose { pos, rot });
        f.received_ns = k * FRAME_NS;
        f
    }

    fn checker() -> Checker {
        Checker::new(&Plausibility::default(), 3.66, 1.0 / 30.0)
    }

    #[test]
    fn a_jump_no_body_makes_is_refused_then_a_real_move_reanchors() {
        let mut c = checker();
        let p = Vec3::new(0.5, 0.2, 1.0);
        assert_eq!(c.check(&mut frame(p, Quat::IDENTITY, 0)), 0);
        // 10 m/s for a frame: fine.
        assert_eq!(c.check(&mut frame(p + Vec3::X * 0.33, Quat::IDENTITY, 1)), 0);
        // 2.4 m in one frame: no body does that.
        let mut f = frame(p + Vec3::new(0.33, 0.0, 2.4), Quat::IDENTITY, 2);
        assert_eq!(c.check(&mut f), 1);
        assert!(!f.samples()[0].valid);
        // A turn of 150° in a frame is refused, 50° (1500 °/s) is not.
        assert_eq!(c.check(&mut frame(p + Vec3::X * 0.33, Quat::IDENTITY, 3)), 0);
        assert_eq!(c.check(&mut frame(p + Vec3::X * 0.33, Quat::from_rotation_z(150f32.to_radians()), 4)), 1);
        assert_eq!(c.check(&mut frame(p + Vec3::X * 0.33, Quat::from_rotation_z(50f32.to_radians()), 5)), 0);
        // The sensor really moved elsewhere: after three agreeing samples it counts again.
        let q = Quat::from_rotation_z(50f32.to_radians());
        let there = Vec3::new(-1.0, 1.0, 0.5);
        let rejected: Vec<u64> = (6..10).map(|k| c.check(&mut frame(there, q, k))).collect();
        assert_eq!(rejected, [1, 1, 0, 0]);
    }

    #[test]
    fn out_of_range_and_malformed_values_are_refused() {
        let mut c = checker();
        for (pos, rot) in [
            (Vec3::new(0.0, 0.0, 93.0), Quat::IDENTITY),
            (Vec3::new(f32::NAN, 0.0, 0.0), Quat::IDENTITY),
            (Vec3::ZERO, Quat::from_xyzw(0.0, 0.0, 0.0, 0.5)),
        ] {
            assert_eq!(c.check(&mut frame(pos, rot, 0)), 1, "{pos:?} {rot:?}");
        }
        assert_eq!(
            Checker::new(&Plausibility::default(), 0.9144, 0.01).check(&mut frame(Vec3::X, Quat::IDENTITY, 0)),
            1
        );
    }

    #[test]
    fn frames_arriving_in_a_burst_were_still_measured_a_period_apart() {
        let mut c = checker();
        let mut a = frame(Vec3::ZERO, Quat::IDENTITY, 0);
        let mut b = frame(Vec3::X * 0.5, Quat::IDENTITY, 0);
        b.received_ns = a.received_ns + 1_000;
        assert_eq!(c.check(&mut a) + c.check(&mut b), 0, "15 m/s over the poll period");
    }

    proptest! {
        /// Any motion within the limits passes, sampled at any rate from 10 to 240 Hz.
        #[test]
        fn motion_within_the_limits_always_passes(
            hz in 10.0f64..240.0,
            v in proptest::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 2..60),
        ) {
            let lim = Plausibility::default();
            let dt = 1.0 / hz;
            let mut c = Checker::new(&lim, 3.66, dt);
            let mut pos = Vec3::new(0.0, 0.0, 1.0);
            let mut rot = Quat::IDENTITY;
            for (k, (x, y, z, w)) in v.into_iter().enumerate() {
                let step = Vec3::new(x, y, z).clamp_length_max(1.0) * lim.max_speed_m_s * 0.95 * dt as f32;
                pos = (pos + step).clamp_length_max(3.0);
                rot = (rot * Quat::from_rotation_x(w * lim.max_angular_speed_deg_s.to_radians() * 0.95 * dt as f32))
                    .normalize();
                let mut f = Frame::new(1);
                f.samples_mut()[0] = Sample::valid(Pose { pos, rot });
                f.received_ns = (k as f64 * dt * 1e9) as u64;
                prop_assert_eq!(c.check(&mut f), 0);
            }
        }
    }
}
