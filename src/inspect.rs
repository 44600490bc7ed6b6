//! `buyofu inspect`: what a recorded file is made of and where the 15 sites go on it.
//!
//! Per file: the joint tree, the joint chosen for each site and why (the matcher's reason,
//! the CMU or suit profile's name, a `--sites` line), the units and up axis the file was
//! read with, whether it was rebased, its rate, frames and duration. On failure: the reason,
//! the sites that could not be placed, the joints seen and the closest candidates.

use crate::mocap::{asf, bvh, Clip, MocapError, ReadOptions, RigError, SiteRig, UserSites};
use crate::site::Site;
use serde::Serialize;
use std::path::Path;

/// One joint of the tree, depth-first as stored.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointRow {
    pub name: String,
    pub parent: Option<String>,
    pub depth: usize,
}

/// One site: where it sits and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SiteRow {
    pub site: Site,
    /// The joint it turns with (and starts from).
    pub joint: String,
    /// The segment's far end, when the site sits along a segment.
    pub to: Option<String>,
    pub t: f32,
    pub why: String,
}

/// Why a file cannot be imported.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    pub reason: String,
    /// Sites that could not be placed.
    pub unplaced: Vec<Site>,
    /// The joints that came closest to what was missing.
    pub candidates: Vec<String>,
}

/// What `inspect` found in one file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub file: String,
    pub ok: bool,
    /// The joints the sites are placed on (after a rebase, the rebased skeleton's).
    pub joints: Vec<JointRow>,
    /// `hierarchy`, `CMU ASF`, `suit BVH`, `buyofu export` or `--sites`.
    pub profile: Option<String>,
    pub sites: Vec<SiteRow>,
    pub metres_per_unit: Option<f32>,
    pub unit: Option<String>,
    /// The file's world up axis (`+y`, `+z`, …).
    pub up: Option<String>,
    /// The world and skeleton bases the file was read with.
    pub axes: Option<String>,
    /// The file frame the rebase onto a T-pose was planned on, when its zero pose did not
    /// stand or its pelvis was not its root.
    pub rebased_on: Option<usize>,
    pub fps: Option<f32>,
    pub frames: Option<usize>,
    pub duration_s: Option<f64>,
    pub error: Option<Failure>,
}

/// The usual name of a length unit.
pub fn unit_name(metres: f32) -> String {
    for (m, name) in [(1.0, "metre"), (0.01, "centimetre"), (0.001, "millimetre"), (0.0254, "inch")] {
        if ((metres - m) / m).abs() < 1e-4 {
            return name.to_string();
        }
    }
    format!("{metres} m")
}

/// The sites an error says could not be placed: those named in its reason (`right hand`,
/// `left leg` …), else every site the user's file does not give.
fn unplaced_of(e: &RigError, user: Option<&UserSites>) -> Vec<Site> {
    let text = e.to_string().replace('_', " ");
    let mut out: Vec<Site> = Site::ALL
        .into_iter()
        .filter(|s| {
            let name = s.name().replace('_', " ");
            let limb = match s {
                Site::RightUpperArm | Site::RightForearm | Site::RightHand => "right arm",
                Site::LeftUpperArm | Site::LeftForearm | Site::LeftHand => "left arm",
                Site::RightThigh | Site::RightShin | Site::RightFoot => "right leg",
                Site::LeftThigh | Site::LeftShin | Site::LeftFoot => "left leg",
                Site::Waist => "pelvis",
                Site::Head => "head",
                Site::Chest => "chest",
            };
            text.contains(&name) || text.contains(limb)
        })
        .collect();
    if out.is_empty() {
        out = Site::ALL.to_vec();
    }
    out.retain(|s| user.is_none_or(|u| u.get(*s).is_none()));
    out
}

fn candidates_of(e: &RigError) -> Vec<String> {
    match e {
        RigError::Unmatched(m) => m.candidates.clone(),
        RigError::Missing { missing, .. } => missing.clone(),
        RigError::Incomplete { source, .. } => candidates_of(source),
        _ => Vec::new(),
    }
}

/// Inspects one file: a BVH, or an AMC with its ASF `skeleton`; `fps` overrides the file's
/// rate; `sites` lays the user's mapping over the matcher's. Never fails: a file that cannot
/// be read or placed gives a report with `ok: false` and its [`Failure`].
pub fn inspect(path: &Path, skeleton: Option<&Path>, fps: Option<f32>, sites: Option<&Path>) -> Report {
    let mut r = Report {
        file: path.display().to_string(),
        ok: false,
        joints: Vec::new(),
        profile: None,
        sites: Vec::new(),
        metres_per_unit: None,
        unit: None,
        up: None,
        axes: None,
        rebased_on: None,
        fps: None,
        frames: None,
        duration_s: None,
        error: None,
    };
    let fail = |reason: String| Failure { reason, unplaced: Vec::new(), candidates: Vec::new() };
    let user = match sites.map(UserSites::read).transpose() {
        Ok(u) => u,
        Err(e) => {
            r.error = Some(fail(e.to_string()));
            return r;
        }
    };
    let clip = match read(path, skeleton, fps, &mut r) {
        Ok(c) => c,
        Err(e) => {
            r.error = Some(fail(e));
            return r;
        }
    };
    let s = &clip.skeleton;
    let mut depth = vec![0usize; s.len()];
    for (i, j) in s.joints().iter().enumerate() {
        depth[i] = j.parent.map_or(0, |p| depth[p] + 1);
        r.joints.push(JointRow {
            name: j.name.clone(),
            parent: j.parent.map(|p| s.joints()[p].name.clone()),
            depth: depth[i],
        });
    }
    r.fps = Some(clip.fps);
    r.frames = Some(clip.frames());
    r.duration_s = Some(clip.duration());
    match SiteRig::detect_with(s, user.as_ref()) {
        Ok(rig) => {
            r.ok = clip.frames() > 0;
            if clip.frames() == 0 {
                r.error = Some(fail("the recording has no frames".into()));
            }
            r.profile = Some(rig.profile().to_string());
            let name = |i: usize| s.joints()[i].name.clone();
            r.sites = Site::ALL
                .into_iter()
                .map(|site| {
                    let spec = rig.spec(site);
                    SiteRow {
                        site,
                        joint: name(spec.from),
                        to: (spec.to != spec.from).then(|| name(spec.to)),
                        t: spec.t,
                        why: rig.why(site).to_string(),
                    }
                })
                .collect();
        }
        Err(e) => {
            r.error = Some(Failure {
                reason: format!("cannot place the sites: {e}"),
                unplaced: unplaced_of(&e, user.as_ref()),
                candidates: candidates_of(&e),
            })
        }
    }
    r
}

fn read(path: &Path, skeleton: Option<&Path>, fps: Option<f32>, r: &mut Report) -> Result<Clip, String> {
    let opts = ReadOptions { fps, ..ReadOptions::default() };
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let err = |e: MocapError| e.to_string();
    match ext.as_str() {
        "bvh" => {
            let l = bvh::load(path, opts).map_err(err)?;
            r.metres_per_unit = Some(l.scale);
            r.unit = Some(unit_name(l.scale));
            r.up = Some(l.axes.world.up().to_string());
            r.axes = Some(l.axes.to_string());
            r.rebased_on = l.rebased_on;
            Ok(l.clip)
        }
        "amc" => {
            let asf_path = skeleton.ok_or_else(|| {
                format!("{}: an AMC file needs its ASF skeleton (--skeleton FILE.asf)", path.display())
            })?;
            let a = asf::AsfSkeleton::read(asf_path, opts).map_err(err)?;
            let scale = a.metres_per_unit();
            r.metres_per_unit = Some(scale);
            r.unit = Some(if unit_name(scale).ends_with(" m") {
                "ASF length unit (inches × :units length)".to_string()
            } else {
                unit_name(scale)
            });
            r.up = Some(crate::mocap::FileAxes::STANDARD.world.up().to_string());
            r.axes = Some(crate::mocap::FileAxes::STANDARD.to_string());
            a.read_amc(path, opts).map_err(err)
        }
        _ => Err(format!("{}: unknown recording type (expected .bvh or .amc)", path.display())),
    }
}

impl Report {
    /// The report as text, as `buyofu inspect` prints it.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        let mut o = String::new();
        let _ = writeln!(o, "{}: {}", self.file, if self.ok { "ok" } else { "FAILED" });
        if let (Some(fps), Some(frames), Some(d)) = (self.fps, self.frames, self.duration_s) {
            let _ = writeln!(o, "  rate {fps} fps, {frames} frames, {d:.3} s");
        }
        if let (Some(m), Some(u)) = (self.metres_per_unit, &self.unit) {
            let _ = writeln!(o, "  units: {u} ({m} m per unit)");
        }
        if let (Some(up), Some(axes)) = (&self.up, &self.axes) {
            let _ = writeln!(o, "  up axis: {up} ({axes})");
        }
        match self.rebased_on {
            Some(k) => {
                let _ = writeln!(o, "  rebased onto a T-pose planned on frame {k} (the zero pose does not stand or the pelvis is not the root)");
            }
            None if !self.joints.is_empty() => {
                let _ = writeln!(o, "  not rebased (the zero pose stands)");
            }
            None => {}
        }
        if !self.joints.is_empty() {
            let _ = writeln!(o, "  joints ({}):", self.joints.len());
            for j in &self.joints {
                let _ = writeln!(o, "    {}{}", "  ".repeat(j.depth), j.name);
            }
        }
        if !self.sites.is_empty() {
            let _ = writeln!(o, "  sites ({}):", self.profile.as_deref().unwrap_or(""));
            for s in &self.sites {
                let at = match &s.to {
                    Some(to) => format!("{} → {} at {}", s.joint, to, s.t),
                    None => s.joint.clone(),
                };
                let _ = writeln!(o, "    {:<16} {at:<40} {}", s.site.name(), s.why);
            }
        }
        if let Some(f) = &self.error {
            let _ = writeln!(o, "  error: {}", f.reason);
            if !f.unplaced.is_empty() {
                let names: Vec<&str> = f.unplaced.iter().map(|s| s.name()).collect();
                let _ = writeln!(o, "  sites not placed: {}", names.join(", "));
            }
            if !f.candidates.is_empty() {
                let _ = writeln!(o, "  closest candidates: {}", f.candidates.join(", "));
            }
            if !self.joints.is_empty() {
                let names: Vec<&str> = self.joints.iter().map(|j| j.name.as_str()).collect();
                let _ = writeln!(o, "  joints seen: {}", names.join(", "));
            }
        }
        o
    }
}
