//! The built-in synthetic performer: a karate kata on a parametric human.
//!
//! The device simulator, tests, benchmarks and the evaluation use it when no recording is
//! given. An [`Actor`] (body size, start place and heading) performs a [`Performance`]: a
//! seeded kata of named full-body steps, each part moving from one named posture of the
//! vocabulary ([`HeadPosture`], [`ArmPosture`], [`TrunkPosture`], [`LegPosture`]) to the
//! next with a minimum-jerk profile and holding still in between. Everything is in the
//! tracker frame (+X forward, +Y right, +Z down, metres, floor at Z = 0).
//!
//! - [`Performance::pose_at`] / [`Sampler::sample`]: the skeleton or the 15 site poses at
//!   any time, without allocation; [`Performance::clip`]: a whole [`Clip`] at any rate.
//! - [`Performance::truth`] / [`write_truth`]: the basic motions (`Start > End` per part)
//!   as frame ranges and as a label file. A basic motion is one posture change of one part
//!   (`Hikite > SeikenChudanTsuki`, posture names in CamelCase motion words, split by
//!   [`motion_words`]); a part that holds still gets no row, and rows meet in whole-body
//!   holds.
//! - [`add_noise`]: sensor noise, for the simulator to apply.
//!
//! [`Clip`]: crate::mocap::skeleton::Clip

mod actor;
mod kata;
mod mix;
mod noise;
mod performance;
mod posture;
mod sites;
mod truth;

pub use actor::{joint, Actor, Body, Proportions, JOINT_NAMES};
pub use kata::{Postures, Side};
pub use noise::add_noise;
pub use performance::{ease, part_joints, Performance, JOINT_COUNT, TEMPO_RANGE};
pub use posture::{motion_words, ArmPosture, HeadPosture, LegPosture, TrunkPosture};
pub use sites::{site_poses, MissingJoint, Mount, Sampler, SiteMounts};
pub use truth::{write_truth, Part, TruthRow, UnknownPart};

#[cfg(test)]
mod tests;
