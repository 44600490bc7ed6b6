//! BVH (Biovision Hierarchy): reading into a tracker-frame [`Clip`] and writing one back.
//!
//! # Reading
//! The grammar: `HIERARCHY`, one `ROOT name { … }` with nested `JOINT name { … }` and
//! `End Site { OFFSET … }`, each joint an `OFFSET x y z` and `CHANNELS n …` of
//! `Xposition Yposition Zposition Xrotation Yrotation Zrotation` in any order (case is
//! ignored); then `MOTION`, `Frames: N`, `Frame Time: t` and one line of values per frame.
//! Angles are degrees. A joint's local rotation is the product of its rotation channels in
//! the order listed (`Zrotation Yrotation Xrotation` gives `Rz·Ry·Rx`). The root's position
//! channels add to its `OFFSET`; position channels of other joints are read and ignored
//! (the skeleton keeps fixed bone lengths). An `End Site` becomes a joint named
//! `<parent>_end` with the identity rotation, so that FK reaches segment ends (head top,
//! toes).
//!
//! # Axis mapping
//! A BVH file's world and rest-pose axes are detected unless
//! [`ReadOptions::axes`](super::ReadOptions) says them ([`super::axes`] explains the two):
//! - skeleton axes from the rest pose: *up* is the file axis nearest the root → head
//!   direction (the first joint named like `head`); *forward* is the axis nearest
//!   left × up, where *left* is the sum of (left − right) over joint pairs named alike
//!   (`LeftArm`/`RightArm`, `lfemur`/`rfemur`, …);
//! - world axes from up to 16 sampled frames: *up* the axis nearest root → head; *forward* by
//!   convention, +z for a y-up world, −y for a z-up one (a world's heading is not in the
//!   data).
//!
//! Standard BVH (y-up, facing +z, left +x) thus maps +z → +X, −x → +Y, −y → +Z for offsets
//! and motion alike. The Hachaj suit files (kata, RMoCap, Shorin-ryu) are detected as
//! [`FileAxes::SUIT`](super::FileAxes::SUIT): offsets z-up facing −y (their toes point
//! along −y, the left thigh sits at +x), world y-up (the root's y is the hip height, 93 cm),
//! so offsets map −y → +X, −x → +Y, −z → +Z and root motion +z → +X, −x → +Y, −y → +Z; the
//! root rotation (about −90° about x) then cancels out and the converted rest pose stands
//! facing +X. A file without a head-like joint is read as standard.
//!
//! # Units
//! Metres per file unit come from [`ReadOptions::scale`](super::ReadOptions) or are guessed
//! from the rest pose's largest extent: the unit among metres, inches, centimetres and
//! millimetres that makes it closest to 1.7 m (the suit: 158–190 cm → centimetres).
//!
//! # Rate
//! `fps = 1 / Frame Time`. A `Frame Time` of 0 (most Shorin-ryu clips), an absurd one or none
//! is an error ([`MocapError::is_frame_time_unusable`]) unless
//! [`ReadOptions::fps`](super::ReadOptions) gives the rate; [`probe`] tells beforehand.
//!
//! # Writing
//! [`write`] emits standard BVH: y-up, facing +z, centimetres, root channels
//! `Xposition Yposition Zposition Zrotation Yrotation Xrotation`, others
//! `Zrotation Yrotation Xrotation`; a leaf joint named `<parent>_end` that never rotates
//! becomes an `End Site`. Reading that file back gives the same clip (to float precision)
//! whenever the clip's joints are in depth-first order and its rest pose stands upright
//! facing +X, as every reader here and the synthetic performer produce; for other clips read
//! it back with [`ReadOptions::standard_writer`].

mod read;
#[cfg(test)]
mod tests;
mod write;

pub use read::{load, load_str, parse, parse_with, probe, probe_text, read, read_with, BvhInfo, Loaded};
pub use write::{write, write_file};

use crate::mocap::{FileAxes, ReadOptions};
use crate::units::CM;

impl ReadOptions {
    /// The axes and units [`write`] uses (standard y-up, centimetres): reads any written
    /// file back exactly, without detection.
    pub fn standard_writer() -> ReadOptions {
        ReadOptions::default().with_axes(FileAxes::STANDARD).with_scale(CM)
    }
}
