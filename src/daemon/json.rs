//! The JSON shapes of takes, motions, frames and calibrations (docs/PROTOCOL.md).
//!
//! Units are the Conventions': positions in metres, orientations unit quaternions written
//! `[x, y, z, w]`; raw frames in the tracker frame (+X forward, +Y right, +Z down),
//! standardized ones per site in the standardized frames (+Z up). Times are UTC RFC 3339.

use super::event::LiveFrame;
use crate::frame::Frame;
use crate::range::Standardized;
use crate::site::{Site, SiteMap};
use crate::standardize::{Calibration, StdFrame};
use crate::store::{MotionRecord, NameEntry, TakeRecord};
use crate::time::rfc3339_ms;
use serde_json::{json, Value};
use std::fmt::Write;

pub fn take(t: &TakeRecord) -> Value {
    json!({
        "id": t.id.0,
        "actor": t.actor,
        "label": t.label,
        "state": t.state.name(),
        "frames": t.frames,
        "started": rfc3339_ms(t.started_ms),
        "stopped": t.stopped_ms.map(rfc3339_ms),
        "uid": t.uid,
        "calibrated": t.calibration.is_some(),
        "gaps": t.gaps.iter().map(|g| json!({"after_seq": g.after_seq, "ms": g.ms})).collect::<Vec<_>>(),
        "source": t.source,
    })
}

pub fn motion(m: &MotionRecord) -> Value {
    json!({
        "id": m.id.0,
        "take": m.take.0,
        "part": m.part.name(),
        "frames": [m.start, m.end],
        "source": m.source,
        "key": m.key.to_string(),
        "name": m.name,
        "named_by": m.named_by,
        "named": m.named_ms.map(rfc3339_ms),
    })
}

pub fn name_entry(n: &NameEntry) -> Value {
    json!({"name": n.name, "uid": n.uid, "time": rfc3339_ms(n.ms)})
}

pub fn calibration(c: &Calibration) -> Value {
    json!({
        "floor_z": c.floor_z,
        "waist_height": c.waist_height,
        "trunk_length": c.trunk_length,
        "right_arm_length": c.right_arm_length,
        "left_arm_length": c.left_arm_length,
    })
}

fn num(out: &mut String, v: f32) {
    if v.is_finite() {
        let _ = write!(out, "{v}");
    } else {
        out.push_str("null");
    }
}

fn vec3(out: &mut String, v: glam::Vec3) {
    out.push('[');
    num(out, v.x);
    out.push(',');
    num(out, v.y);
    out.push(',');
    num(out, v.z);
    out.push(']');
}

fn quat(out: &mut String, q: glam::Quat) {
    out.push('[');
    num(out, q.x);
    out.push(',');
    num(out, q.y);
    out.push(',');
    num(out, q.z);
    out.push(',');
    num(out, q.w);
    out.push(']');
}

/// `[{"site":…,"valid":…,"pos":[…],"quat":[…]}, …]`, sensor order.
pub fn write_raw(out: &mut String, f: &Frame, sites: &SiteMap) {
    out.push('[');
    for (i, s) in f.samples().iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        let _ = write!(
            out,
            "{{\"site\":\"{}\",\"valid\":{},\"pos\":",
            sites.site(i).map_or("unmapped", |s| s.name()),
            s.valid
        );
        vec3(out, s.pose.pos);
        out.push_str(",\"quat\":");
        quat(out, s.pose.rot);
        if s.saturated {
            out.push_str(",\"saturated\":true");
        }
        out.push('}');
    }
    out.push(']');
}

/// The standardized samples of the rig's sites, in site order.
pub fn write_std(out: &mut String, f: &StdFrame, sites: &SiteMap) {
    out.push('[');
    let mut first = true;
    for site in Site::ALL.into_iter().filter(|s| sites.index_of(*s).is_some()) {
        if !first {
            out.push(',');
        }
        first = false;
        let s = f.get(site);
        let _ = write!(out, "{{\"site\":\"{}\",\"valid\":{},\"pos\":", site.name(), s.valid);
        vec3(out, s.pos);
        out.push_str(",\"quat\":");
        quat(out, s.rot);
        out.push('}');
    }
    out.push(']');
}

/// Which form of a frame a client asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Raw,
    Standardized,
}

impl Kind {
    pub fn parse(s: &str) -> Option<Kind> {
        match s {
            "raw" => Some(Kind::Raw),
            "standardized" => Some(Kind::Standardized),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Kind::Raw => "raw",
            Kind::Standardized => "standardized",
        }
    }
}

/// A whole `FRAME` line (with its newline) into `out`, which is cleared first.
pub fn write_frame_line(out: &mut String, live: &LiveFrame, kind: Kind, sites: &SiteMap) {
    out.clear();
    out.push_str("{\"class\":\"FRAME\",");
    write_frame_fields(out, live, kind, sites);
    out.push_str("}\n");
}

/// The members of a frame object (no braces).
pub fn write_frame_fields(out: &mut String, live: &LiveFrame, kind: Kind, sites: &SiteMap) {
    match live.take {
        Some((t, seq)) => {
            let _ = write!(out, "\"take\":{},\"seq\":{seq},", t.0);
        }
        None => out.push_str("\"take\":null,\"seq\":null,"),
    }
    let _ = write!(out, "\"time\":\"{}\",\"kind\":\"{}\",\"sensors\":", rfc3339_ms(live.ms), kind.name());
    match kind {
        Kind::Raw => write_raw(out, &live.frame, sites),
        Kind::Standardized => match &live.std {
            Some(s) => write_std(out, s, sites),
            None => out.push_str("null"),
        },
    }
}

/// A frame object as a JSON value (for `poll`).
pub fn frame_value(live: &LiveFrame, kind: Kind, sites: &SiteMap) -> Value {
    let mut s = String::with_capacity(4096);
    s.push('{');
    write_frame_fields(&mut s, live, kind, sites);
    s.push('}');
    serde_json::from_str(&s).unwrap_or(Value::Null)
}

/// Raw stored frames as an array of `{"seq":…,"sensors":[…]}` (for `motion`).
pub fn raw_frames_value(frames: &[(u64, Frame)], sites: &SiteMap) -> Value {
    frames_value(frames.len(), frames.iter().map(|(seq, f)| (*seq, f)), |s, f| write_raw(s, f, sites))
}

/// Standardized frames as an array of `{"seq":…,"sensors":[…]}`.
pub fn std_frames_value(frames: &Standardized, sites: &SiteMap) -> Value {
    frames_value(frames.len(), frames.frames(), |s, f| write_std(s, f, sites))
}

/// Frames as an array of `{"seq":…,"sensors":…}`, each frame's sensors written by `write`.
fn frames_value<'a, F: 'a>(
    count: usize,
    frames: impl Iterator<Item = (u64, &'a F)>,
    write: impl Fn(&mut String, &F),
) -> Value {
    let mut s = String::with_capacity(count * 1600 + 2);
    s.push('[');
    for (i, (seq, f)) in frames.enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(s, "{{\"seq\":{seq},\"sensors\":");
        write(&mut s, f);
        s.push('}');
    }
    s.push(']');
    serde_json::from_str(&s).unwrap_or(Value::Null)
}

/// A distance as replies show it: levels, to 4 decimals (the library's `f32`, without the
/// float noise of its decimal expansion).
pub fn distance(d: f32) -> Value {
    json!((d as f64 * 1e4).round() / 1e4)
}

/// One hit of a part search: the motion as stored and its distance to the searched key.
pub fn hit(m: &MotionRecord, d: f32) -> Value {
    json!({
        "motion": m.id.0,
        "take": m.take.0,
        "part": m.part.name(),
        "frames": [m.start, m.end],
        "key": m.key.to_string(),
        "distance": distance(d),
        "name": m.name,
    })
}

/// One hit of a body search: a shared range, its summed (or, for `nearest`, mean)
/// distance, the motion standing for each part there, and the range's name (that of the
/// first of its motions, in part order, that has one).
pub fn body_hit(h: &crate::search::BodyHit, names: &[Option<String>]) -> Value {
    let motions: serde_json::Map<String, Value> =
        h.motions.iter().map(|(p, id)| (p.name().into(), json!(id.0))).collect();
    json!({
        "take": h.span.take.0,
        "frames": [h.span.start, h.span.end],
        "distance": distance(h.distance),
        "motions": motions,
        "name": names.iter().flatten().next(),
    })
}

/// One hit of a `ranges` search: the take, the frames `[start, end)`, the teacher name it is
/// nearest to, its distance (mean level difference), the cut intervals it spans and the
/// stored motions (all parts) overlapping it.
pub fn range_hit(h: &crate::search::ranges::TakeHit) -> Value {
    json!({
        "take": h.take.0,
        "frames": [h.hit.start, h.hit.end],
        "name": h.hit.name,
        "distance": distance(h.hit.distance),
        "spans": h.hit.spans,
        "motions": h.motions.iter().map(|m| m.0).collect::<Vec<_>>(),
    })
}

/// The dictionary's entries of `parts`, in part order then entry order: `{part, words, count,
/// formed, partial}` (`formed`: the teacher motions whose postures form the entry; `partial`:
/// the mean level where the variance is under the threshold, `-` elsewhere). The daemon's
/// `dictionary` reply and `buyofu dictionary --db --json` alike.
pub fn dictionary_entries(dict: &crate::dictionary::Dictionary, parts: &[crate::part::Part]) -> Vec<Value> {
    let m = dict.params().m;
    let mut rows = Vec::new();
    for &part in parts {
        for (e, s) in dict.entries(part) {
            rows.push(json!({
                "part": part.name(),
                "words": e.words().iter().map(|w| w.as_str()).collect::<Vec<_>>(),
                "count": s.count,
                "formed": s.formed,
                "partial": s.partial(m, dict.threshold()).to_string(),
            }));
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{Pose, Sample};

    #[test]
    fn frames_are_valid_json_even_with_odd_numbers() {
        let mut f = Frame::new(3);
        f.samples_mut()[0] =
            Sample::valid(Pose { pos: glam::Vec3::new(0.5, f32::NAN, -1.25), rot: glam::Quat::IDENTITY });
        let live = LiveFrame { take: Some((crate::store::TakeId(2), 7)), ms: 0, frame: f, std: None };
        let sites = SiteMap::default_for(3);
        let mut s = String::new();
        write_frame_line(&mut s, &live, Kind::Raw, &sites);
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["class"], "FRAME");
        assert_eq!(v["seq"], 7);
        assert_eq!(v["sensors"][0]["pos"], json!([0.5, null, -1.25]));
        assert_eq!(v["sensors"][2]["site"], "waist");
        write_frame_line(&mut s, &live, Kind::Standardized, &sites);
        let v: Value = serde_json::from_str(&s).unwrap();
        assert!(v["sensors"].is_null());
    }
}
