//! Frames and samples: what a tracker delivers, in the units of the Conventions.
//!
//! Positions are metres (`f32`) in the *tracker frame* (+X forward, +Y right, +Z down),
//! orientations unit quaternions rotating sensor coordinates into tracker coordinates.
//! A [`Frame`] is a fixed-size value (no heap) so that it can cross threads per frame
//! without allocation.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// The most sensors one frame can hold (Flock expanded addressing: 15 receivers + ERC;
/// Liberty: 16 stations).
pub const MAX_SENSORS: usize = 16;

/// A position and orientation in the tracker frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Metres, tracker frame.
    pub pos: Vec3,
    /// Sensor → tracker rotation.
    pub rot: Quat,
}

impl Pose {
    pub const IDENTITY: Pose = Pose { pos: Vec3::ZERO, rot: Quat::IDENTITY };
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

/// One sensor's reading within a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub pose: Pose,
    /// False when the record for this sensor was rejected or missing in this frame.
    pub valid: bool,
    /// True when a position word sat at ±full scale (the device could not represent it).
    pub saturated: bool,
}

impl Sample {
    pub const INVALID: Sample = Sample { pose: Pose::IDENTITY, valid: false, saturated: false };

    pub fn valid(pose: Pose) -> Sample {
        Sample { pose, valid: true, saturated: false }
    }
}

impl Default for Sample {
    fn default() -> Self {
        Sample::INVALID
    }
}

/// N samples taken together, with the device's own counter where the protocol has one
/// and the host's monotonic receive time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    len: u8,
    samples: [Sample; MAX_SENSORS],
    /// The device's own frame counter (Liberty item 9), if any. Kept beside, never a key.
    pub device_counter: Option<u32>,
    /// Host monotonic time (ns, [`monotonic_ns`]) when the frame's last byte arrived.
    pub received_ns: u64,
}

impl Frame {
    /// A frame of `n` invalid samples. Panics if `n > MAX_SENSORS` (a configuration error
    /// caught at start-up, never input).
    pub fn new(n: usize) -> Frame {
        assert!(n <= MAX_SENSORS, "at most {MAX_SENSORS} sensors");
        Frame { len: n as u8, samples: [Sample::INVALID; MAX_SENSORS], device_counter: None, received_ns: 0 }
    }

    pub fn len(&self) -> usize {
        self.len as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn samples(&self) -> &[Sample] {
        &self.samples[..self.len as usize]
    }

    pub fn samples_mut(&mut self) -> &mut [Sample] {
        &mut self.samples[..self.len as usize]
    }

    /// Number of valid samples.
    pub fn valid_count(&self) -> usize {
        self.samples().iter().filter(|s| s.valid).count()
    }

    /// Marks every sample invalid, keeping the length (reuse without allocation).
    pub fn clear(&mut self) {
        for s in self.samples_mut() {
            *s = Sample::INVALID;
        }
        self.device_counter = None;
        self.received_ns = 0;
    }
}

/// A frame numbered within its take (0, 1, 2, … in arrival order, across reconnects).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeqFrame {
    pub seq: u64,
    pub frame: Frame,
}

/// Host monotonic clock in nanoseconds (CLOCK_MONOTONIC): comparable across threads
/// and processes of one boot.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
