//! ASF skeletons and AMC motions (Acclaim; the CMU motion capture database).
//!
//! # The math
//! ASF gives each bone a `direction` (unit, world axes, rest pose), a `length`, an `axis`
//! (angles and an order such as `XYZ`: the orientation `C` of the bone's own frame in the
//! world) and its `dof`. AMC gives, per frame, the dof values of each bone. In world-aligned
//! joint frames, the local rotation of a bone is `C·M·C⁻¹`, where `M` is the product of the
//! dof rotations applied in dof order (`rx ry rz` → `M = Rz·Ry·Rx`), and `C` likewise from the
//! `axis` angles (about x, y, z) applied in the order of its letters (`XYZ` → `Rz·Ry·Rx`;
//! CMU uses `XYZ` throughout). A bone rotates
//! about its start; its end, `direction × length` further in its own rotated frame, is where
//! its children start. So joint *i* of the [`Clip`] is the start of bone *i*, its offset is
//! its parent bone's `direction × length`, and every leaf bone gets a joint `<bone>_end` at
//! its end (head top, toe and finger tips). The root (joint 0, `root`) sits at
//! `:root position` plus the AMC's `TX TY TZ`; its rotation is `C·M·C⁻¹` with `C` from
//! `:root orientation` and `axis`, `M` from the AMC's rotation values in `order`.
//! Translation and length dofs of other bones (`tx ty tz l`) are read and ignored (fixed bone
//! lengths).
//!
//! # Axis mapping
//! ASF/AMC world axes are y-up, facing +z, the left at +x (CMU subject 135: `lfemur` points
//! to +x and down, the feet's `direction` to +z), so +z → +X, −x → +Y, −y → +Z; other world
//! axes through [`ReadOptions::axes`](super::ReadOptions) (its `world` basis).
//!
//! # Units
//! `:units length L` means lengths are inches × L (Acclaim/VICON), so metres per unit are
//! `0.0254 / L`: CMU's `length 0.45` gives 0.05644. `angle deg|rad` applies to the ASF's
//! angles and, unless the AMC says `:DEGREES` or `:RADIANS`, to the AMC's.
//! [`ReadOptions::scale`](super::ReadOptions) overrides the length.
//!
//! # Rate
//! AMC files carry no rate: [`ReadOptions::fps`](super::ReadOptions), default 120 (CMU).

mod amc;
mod bones;
#[cfg(test)]
mod tests;

use crate::mocap::axes::{self, Conversion, FileAxes};
use crate::mocap::error::{read_text, Source};
use crate::mocap::skeleton::{Clip, Joint, Skeleton};
use crate::mocap::{fps_usable, MocapError, ReadOptions};
use crate::units::INCH;
use glam::Quat;
use std::path::Path;

/// The rate of CMU's AMC files, used when no fps is given.
pub const CMU_FPS: f32 = 120.0;

/// Reads an ASF skeleton and an AMC motion with the default options.
pub fn read(asf_path: impl AsRef<Path>, amc_path: impl AsRef<Path>) -> Result<Clip, MocapError> {
    read_with(asf_path, amc_path, ReadOptions::default())
}

/// Reads an ASF skeleton and an AMC motion.
pub fn read_with(
    asf_path: impl AsRef<Path>,
    amc_path: impl AsRef<Path>,
    opts: ReadOptions,
) -> Result<Clip, MocapError> {
    let (asf_path, amc_path) = (asf_path.as_ref(), amc_path.as_ref());
    let asf = read_text(asf_path)?;
    let amc = read_text(amc_path)?;
    decode(&asf, &Source::new(asf_path.display().to_string()), &amc, &Source::new(amc_path.display().to_string()), opts)
}

/// Parses ASF and AMC text; the names stand for the files in errors.
pub fn parse(asf: &str, asf_name: &str, amc: &str, amc_name: &str) -> Result<Clip, MocapError> {
    parse_with(asf, asf_name, amc, amc_name, ReadOptions::default())
}

/// [`parse`] with options.
pub fn parse_with(asf: &str, asf_name: &str, amc: &str, amc_name: &str, opts: ReadOptions) -> Result<Clip, MocapError> {
    decode(asf, &Source::new(asf_name), amc, &Source::new(amc_name), opts)
}

/// A skeleton read from an ASF, ready to read AMC motions against it: one parse of the ASF
/// serves every AMC of a subject.
#[derive(Clone, Debug)]
pub struct AsfSkeleton {
    asf: bones::Asf,
    skeleton: Skeleton,
    /// Joint of each bone (index 0 = root).
    joint_of_bone: Vec<usize>,
    conv: Conversion,
    name: String,
}

impl AsfSkeleton {
    /// Reads an ASF file.
    pub fn read(path: impl AsRef<Path>, opts: ReadOptions) -> Result<AsfSkeleton, MocapError> {
        let path = path.as_ref();
        let text = read_text(path)?;
        AsfSkeleton::parse(&text, &path.display().to_string(), opts)
    }

    /// Parses ASF text; `name` stands for the file in errors.
    pub fn parse(text: &str, name: &str, opts: ReadOptions) -> Result<AsfSkeleton, MocapError> {
        let src = Source::new(name);
        let asf = bones::parse(text, &src)?;
        let scale = match opts.scale {
            Some(s) if s.is_finite() && s > 0.0 => s,
            Some(s) => return Err(src.invalid(0, format!("scale option {s} is not a positive length"))),
            None => (INCH as f64 / asf.length_unit) as f32,
        };
        let world = opts.axes.unwrap_or(FileAxes::STANDARD).world;
        let conv = Conversion::new(FileAxes { world, skeleton: world }, scale);
        let (skeleton, joint_of_bone) = build_skeleton(&asf, &conv, &src)?;
        Ok(AsfSkeleton { asf, skeleton, joint_of_bone, conv, name: name.to_string() })
    }

    /// The skeleton in the tracker frame (bone starts and leaf ends as joints).
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// Metres per ASF length unit (`0.0254 / length` of `:units`, or the scale option).
    pub fn metres_per_unit(&self) -> f32 {
        self.conv.scale()
    }

    /// The ASF's name for errors.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Reads an AMC motion of this skeleton.
    pub fn read_amc(&self, path: impl AsRef<Path>, opts: ReadOptions) -> Result<Clip, MocapError> {
        let path = path.as_ref();
        let text = read_text(path)?;
        self.parse_amc(&text, &path.display().to_string(), opts)
    }

    /// Parses AMC text; `name` stands for the file in errors.
    pub fn parse_amc(&self, text: &str, name: &str, opts: ReadOptions) -> Result<Clip, MocapError> {
        let src = Source::new(name);
        let fps = match opts.fps {
            None => CMU_FPS,
            Some(f) if fps_usable(f as f64) => f,
            Some(f) => return Err(src.invalid(0, format!("fps option {f} is not a usable rate"))),
        };
        let motion = amc::parse(text, &src, self)?;
        let mut clip =
            Clip { skeleton: self.skeleton.clone(), fps, root: motion.root, local: motion.local, moves: None };
        axes::apply_heading(&mut clip, opts.heading);
        Ok(clip)
    }
}

fn decode(asf: &str, asf_src: &Source, amc: &str, amc_src: &Source, opts: ReadOptions) -> Result<Clip, MocapError> {
    let skeleton = AsfSkeleton::parse(asf, &asf_src.name, opts)?;
    skeleton.parse_amc(amc, &amc_src.name, opts)
}

/// Bones in depth-first order from the root, each leaf followed by its `_end` joint.
fn build_skeleton(asf: &bones::Asf, conv: &Conversion, src: &Source) -> Result<(Skeleton, Vec<usize>), MocapError> {
    let mut joints = Vec::with_capacity(asf.bones.len() * 2);
    let mut joint_of_bone = vec![usize::MAX; asf.bones.len()];
    let mut stack = vec![0usize];
    while let Some(b) = stack.pop() {
        let bone = &asf.bones[b];
        let (parent, offset) = match asf.parent[b] {
            None => (None, conv.world_point(asf.root.position)),
            Some(p) => (Some(joint_of_bone[p]), conv.offset(asf.bones[p].direction * asf.bones[p].length)),
        };
        joint_of_bone[b] = joints.len();
        joints.push(Joint { name: bone.name.clone(), parent, offset });
        if asf.children[b].is_empty() && b != 0 {
            joints.push(Joint {
                name: format!("{}_end", bone.name),
                parent: Some(joint_of_bone[b]),
                offset: conv.offset(bone.direction * bone.length),
            });
        }
        stack.extend(asf.children[b].iter().rev());
    }
    if let Some(b) = joint_of_bone.iter().position(|&j| j == usize::MAX) {
        return Err(src.invalid(
            asf.bones[b].line,
            format!("bone '{}' is not attached to the root by :hierarchy", asf.bones[b].name),
        ));
    }
    let skeleton = Skeleton::new(joints).map_err(|e| src.invalid(1, e.to_string()))?;
    Ok((skeleton, joint_of_bone))
}

/// `C·M·C⁻¹` in the file's axes.
fn conjugate(c: Quat, m: Quat) -> Quat {
    (c * m * c.inverse()).normalize()
}
