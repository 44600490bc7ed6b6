//! Calibrating an actor from live frames: the pipeline thread's `calibrate` job.
//!
//! The operator asks; the actor stands still in the reference pose. The newest frames are
//! kept in a window as long as the configured stillness stretch; the first full window in
//! which every sensor is valid and still (position and angle within the configured limits)
//! and whose mean pose is a reference pose ([`Calibration::from_frames`]) calibrates the
//! actor. Until then the window slides, and why the last full window was refused is kept
//! for the operator (`status`, the timeout's message).

use super::event::Answer;
use super::protocol::{Code, ProtoError};
use crate::frame::{Frame, MAX_SENSORS};
use crate::site::SiteMap;
use crate::standardize::Calibration;
use crate::time::utc_now_ms;
use crossbeam_channel::Sender;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How still "still" is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stillness {
    /// The stretch, seconds, and in frames.
    pub seconds: f64,
    pub frames: usize,
    /// Largest distance of a sensor from its mean position, metres.
    pub position_m: f32,
    /// Largest turn of a sensor from its first orientation, degrees.
    pub angle_deg: f32,
}

/// A pending `calibrate`.
pub struct Calibrating {
    pub actor: String,
    pub uid: Option<u32>,
    /// UTC ms when it was asked for.
    pub since_ms: i64,
    deadline: Instant,
    window: VecDeque<Frame>,
    still: Stillness,
    /// Why the latest full window was not taken (empty: none was full yet).
    pub why_not: String,
    /// Where the reply goes when it ends.
    pub reply: Sender<Answer>,
}

impl Calibrating {
    pub fn new(actor: String, uid: Option<u32>, still: Stillness, timeout: Duration, reply: Sender<Answer>) -> Self {
        Calibrating {
            actor,
            uid,
            since_ms: utc_now_ms(),
            deadline: Instant::now() + timeout,
            window: VecDeque::with_capacity(still.frames + 1),
            still,
            why_not: String::new(),
            reply,
        }
    }

    /// Takes the next frame; the calibration once a full window is still and a reference
    /// pose.
    pub fn frame(&mut self, f: &Frame, sites: &SiteMap) -> Option<Calibration> {
        self.window.push_back(*f);
        while self.window.len() > self.still.frames {
            self.window.pop_front();
        }
        if self.window.len() < self.still.frames {
            return None;
        }
        let frames = self.window.make_contiguous();
        if let Err(why) = still(frames, self.still.position_m, self.still.angle_deg, sites) {
            self.why_not = why;
            return None;
        }
        match Calibration::from_frames(frames, sites) {
            Ok(cal) => Some(cal),
            Err(e) => {
                self.why_not = format!("still, but not a reference pose: {e}");
                None
            }
        }
    }

    pub fn expired(&self, now: Instant) -> bool {
        now >= self.deadline
    }

    /// The error a `calibrate` that timed out gets.
    pub fn timeout_error(&self, timeout_s: f64) -> ProtoError {
        let why = if self.why_not.is_empty() { "no frames came" } else { &self.why_not };
        let stretch = self.still.seconds;
        ProtoError::new(
            Code::Timeout,
            format!(
                "calibrate {}: no still stretch of {stretch} s within {timeout_s} s (last: {why}); stand still, arms down, and try again",
                self.actor
            ),
        )
    }
}

/// Whether every sensor is valid and still over `frames`; else why not.
pub fn still(frames: &[Frame], max_dist: f32, max_angle_deg: f32, sites: &SiteMap) -> Result<(), String> {
    let n = frames.first().map_or(0, |f| f.len()).min(MAX_SENSORS);
    let name = |i: usize| sites.site(i).map_or_else(|| format!("sensor {i}"), |s| s.name().to_string());
    let max_angle = max_angle_deg.to_radians();
    for i in 0..n {
        let mut mean = glam::Vec3::ZERO;
        for f in frames {
            let s = f.samples().get(i).filter(|s| s.valid).ok_or_else(|| format!("{} has no valid sample", name(i)))?;
            mean += s.pose.pos;
        }
        mean /= frames.len() as f32;
        let first = frames[0].samples()[i].pose.rot;
        for f in frames {
            let s = &f.samples()[i];
            let d = s.pose.pos.distance(mean);
            if d > max_dist {
                return Err(format!("{} moved {:.1} cm", name(i), d * 100.0));
            }
            let q = first.inverse() * s.pose.rot;
            let angle = 2.0 * glam::Vec3::new(q.x, q.y, q.z).length().atan2(q.w.abs());
            if angle > max_angle {
                return Err(format!("{} turned {:.1}°", name(i), angle.to_degrees()));
            }
        }
    }
    if n == 0 {
        return Err("the frames have no sensors".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::from_clip;
    use crate::synthetic::{Actor, Performance};
    use std::path::Path;

    /// The synthetic performer's first frame: standing in the reference pose.
    fn standing() -> Frame {
        let perf = Performance::kata(&Actor::preset(0), 1, 1.0);
        from_clip(perf.clip(100.0), Path::new("kata.bvh"), 30.0).unwrap().frames[0]
    }

    fn pending(frames: usize) -> Calibrating {
        let (tx, _rx) = crossbeam_channel::bounded(1);
        let still = Stillness { seconds: frames as f64 / 30.0, frames, position_m: 0.01, angle_deg: 2.0 };
        Calibrating::new("ann".into(), Some(7), still, Duration::from_secs(5), tx)
    }

    #[test]
    fn a_full_still_window_calibrates_and_not_before() {
        let f = standing();
        let mut c = pending(10);
        let sites = SiteMap::default();
        for _ in 0..9 {
            assert!(c.frame(&f, &sites).is_none());
        }
        assert!(c.why_not.is_empty(), "no full window yet");
        let cal = c.frame(&f, &sites).expect("calibrated at the 10th frame");
        assert!((0.5..1.3).contains(&cal.waist_height), "{cal:?}");
    }

    #[test]
    fn a_moving_or_missing_sensor_says_which() {
        let f = standing();
        let sites = SiteMap::default();
        let mut c = pending(4);
        for k in 0..4 {
            let mut g = f;
            g.samples_mut()[5].pose.pos.x += 0.02 * k as f32;
            assert!(c.frame(&g, &sites).is_none());
        }
        assert!(c.why_not.starts_with("right_hand moved"), "{}", c.why_not);
        let mut g = f;
        g.samples_mut()[0].valid = false;
        assert!(c.frame(&g, &sites).is_none());
        assert_eq!(c.why_not, "head has no valid sample");
        // The window slides: four good frames later it calibrates.
        assert!((0..4).filter_map(|_| c.frame(&f, &sites)).count() == 1);
    }

    #[test]
    fn the_timeout_says_why_the_last_window_was_refused() {
        let mut c = pending(2);
        assert!(!c.expired(Instant::now()));
        assert!(c.expired(Instant::now() + Duration::from_secs(6)));
        let e = c.timeout_error(5.0);
        assert_eq!(e.code, Code::Timeout);
        assert!(e.message.contains("no frames came"), "{e}");
        let mut f = standing();
        f.samples_mut()[2].pose.pos.z += 0.5;
        c.frame(&standing(), &SiteMap::default());
        c.frame(&f, &SiteMap::default());
        assert!(c.timeout_error(5.0).message.contains("waist moved"), "{}", c.why_not);
    }
}
