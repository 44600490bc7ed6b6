//! buyofu-motion: motion as the tracker's sites see it, recorded or synthetic.
//!
//! The daemon's import (`buyofu import`, `buyofu inspect`, the evaluation) and the simulator
//! (`buyofu-sim`, which plays a file or the built-in performer to its emulated sensors) share
//! this crate. It has no storage and no runtime in it: no sled, no tokio. Frames, sites and units
//! come from `buyofu-tracker`; everything is in the tracker frame (metres, +X forward, +Y right,
//! +Z down). In the order motion travels to the sensors:
//!
//! ```text
//! BVH / ASF+AMC file ─▶ mocap::{bvh, asf} ─Clip─▶ mocap::rig (SiteRig) ─▶ mocap::resample (SitePlayer) ─▶ 15 site poses
//! synthetic (Actor, Performance) ─────────Clip─┘             └─▶ truth: label rows of its basic motions
//! ```
//!
//! The library `buyofu` re-exports these modules at their old paths (`buyofu::mocap`, …).

// The device layer's modules, under the names this crate's code has always used.
use buyofu_tracker::{frame, site, units};

/// Label files: which recording holds which named basic motion.
pub mod labels;
/// BVH and ASF/AMC files from other tools, read into the tracker frame; forward kinematics to the 15 sites.
pub mod mocap;
/// The five body parts of the method (head, arms, trunk, legs) and their representative sites.
pub mod part;
/// The built-in synthetic karate performer (actors, kata, noise, its ground truth) of the simulator, tests and benchmarks.
pub mod synthetic;
