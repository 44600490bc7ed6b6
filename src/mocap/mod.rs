//! Recorded motion files and forward kinematics to the tracker's sites.
//!
//! `buyofu import` and the simulator share this code: a file becomes a [`skeleton::Clip`]
//! in the tracker frame, and a site rig turns its joints into the poses of the 15 sensors.

pub mod skeleton;
