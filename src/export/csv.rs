//! The 15 sites as CSV: one row per frame, `seq,time,` then `x,y,z,qw,qx,qy,qz` per site
//! in [`Site::ALL`] order; `#` lines above the column names say the take, range, rate,
//! frame and units. A sample invalid in its frame leaves its seven fields empty.

use super::{FrameKind, SiteFrames};
use crate::site::Site;
use std::io::{self, Write};

/// Writes the frames as CSV (see the module doc).
pub fn write(frames: &SiteFrames, out: &mut impl Write) -> io::Result<()> {
    let (first, last) = match (frames.seqs.first(), frames.seqs.last()) {
        (Some(a), Some(b)) => (*a, *b + 1),
        _ => (0, 0),
    };
    writeln!(out, "# buyofu export: take {}, frames {first}..{last} (end exclusive), {} fps", frames.take, frames.fps)?;
    match frames.kind {
        FrameKind::Raw => writeln!(out, "# frame: raw, the tracker frame (+X forward, +Y right, +Z down)")?,
        FrameKind::Standardized => writeln!(
            out,
            "# frame: standardized (+Z up, +X the body's front; head, arms and trunk from the waist sensor, legs from the floor below it; scaled to the standard model)"
        )?,
    }
    writeln!(
        out,
        "# units: seq = the take's frame number; time = seq / fps in seconds; x y z in metres; qw qx qy qz a unit quaternion (the site's orientation in that frame); empty fields: no valid sample"
    )?;
    let mut head = String::from("seq,time");
    for s in Site::ALL {
        for c in ["x", "y", "z", "qw", "qx", "qy", "qz"] {
            head.push_str(&format!(",{}_{c}", s.name()));
        }
    }
    writeln!(out, "{head}")?;
    let mut line = String::new();
    for ((seq, poses), valid) in frames.seqs.iter().zip(&frames.poses).zip(&frames.valid) {
        use std::fmt::Write as _;
        line.clear();
        let _ = write!(line, "{seq},{}", *seq as f64 / frames.fps as f64);
        for (p, v) in poses.iter().zip(valid) {
            if *v {
                let q = p.rot;
                for x in [p.pos.x, p.pos.y, p.pos.z, q.w, q.x, q.y, q.z] {
                    let _ = write!(line, ",{}", x + 0.0);
                }
            } else {
                line.push_str(",,,,,,,");
            }
        }
        writeln!(out, "{line}")?;
    }
    out.flush()
}
