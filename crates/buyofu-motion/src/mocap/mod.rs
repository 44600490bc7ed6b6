//! Recorded motion files and forward kinematics to the tracker's sites.
//!
//! `buyofu import` and the simulator share this code: a file becomes a [`skeleton::Clip`]
//! in the tracker frame (metres; +X forward, +Y right, +Z down), and a [`rig::SiteRig`] turns
//! its joints into the poses of the 15 sensors; [`resample::SitePlayer`] plays those poses
//! at any rate.
//!
//! - [`bvh`]: BVH reader and writer (any channel order; y-up files and the z-up suit).
//! - [`asf`]: ASF skeleton + AMC motion (CMU).
//! - [`axes`]: how a file's axes, units and heading map into the tracker frame.
//! - [`names`]: joint names of other tools read as side and segment.
//! - [`matcher`]: pelvis, chest, head and limb chains found from the joint tree.
//! - [`rebase`]: a standing rest pose for files whose zero pose does not stand.
//! - [`rig`]: which joint carries which of the 15 sensors.
//! - [`user_sites`]: the user's own mapping (`--sites FILE.toml`).
//! - [`resample`]: site poses at any time, interpolated between frames.

pub mod asf;
pub mod axes;
pub mod bvh;
mod error;
pub mod matcher;
#[cfg(test)]
mod mutate;
pub mod names;
pub mod rebase;
pub mod resample;
pub mod rig;
pub mod skeleton;
mod text;
pub mod user_sites;

pub use axes::{Axis, Basis, FileAxes, Heading};
pub use error::{decode_text, MocapError, ParseError};
pub use resample::SitePlayer;
pub use rig::{RigError, SiteRig};
pub use skeleton::{Clip, Joint, Skeleton};
pub use user_sites::{SitesError, UserSites};

/// Choices a reader cannot always make from the file alone. The default reads everything
/// from the file and detects the rest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReadOptions {
    /// Frames per second. BVH: overrides `Frame Time` (needed when it is 0, as in the
    /// Shorin-ryu clips: pass 100). AMC: the rate (the file has none; default 120, CMU's).
    pub fps: Option<f32>,
    /// Metres per file length unit. BVH default: guessed from the skeleton's size (see
    /// [`axes`]); ASF default: `0.0254 / length` of `:units` (Acclaim lengths are inches
    /// times `length`; CMU's 0.45 gives 0.0564).
    pub scale: Option<f32>,
    /// The file's axes. BVH default: detected (see [`bvh`]); ASF/AMC default:
    /// [`FileAxes::STANDARD`] (only `world` is used: ASF offsets are world-aligned).
    pub axes: Option<FileAxes>,
    /// Whether to turn the world so that the first frame faces +X.
    pub heading: Heading,
}

impl ReadOptions {
    pub fn with_fps(mut self, fps: f32) -> ReadOptions {
        self.fps = Some(fps);
        self
    }

    pub fn with_scale(mut self, metres_per_unit: f32) -> ReadOptions {
        self.scale = Some(metres_per_unit);
        self
    }

    pub fn with_axes(mut self, axes: FileAxes) -> ReadOptions {
        self.axes = Some(axes);
        self
    }

    pub fn with_heading(mut self, heading: Heading) -> ReadOptions {
        self.heading = heading;
        self
    }
}

/// True for a usable rate: finite, 0.1 to 100 000 frames per second.
pub(crate) fn fps_usable(fps: f64) -> bool {
    fps.is_finite() && (0.1..=100_000.0).contains(&fps)
}
