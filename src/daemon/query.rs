//! The query socket's commands (downstream programs): motions, takes, devices, the
//! latest frame, exports (BVH, CSV) and the searches ([`super::search`]). `watch` is handled by the
//! connection itself ([`super::watch`]). Every command here only reads (a search may catch
//! the stored motion-word dictionary up with motions named since).

use super::call::{Call, Commands, Socket};
use super::json::{self, Kind};
use super::protocol::{CmdResult, Code, ProtoError, Reply, DEFAULT_LIMIT, MAX_LIMIT};
use super::search;
use crate::export::{self, Format, FrameKind, What};
use crate::fields;
use crate::range::{self, Standardized};
use crate::store::{MotionId, MotionRecord, StoreError, TakeId};
use crate::time::{rfc3339_ms, utc_now_ms};
use serde_json::Value;

/// The query socket's commands; the search commands (`search`, `search.like`,
/// `search.key`, `words`) are [`super::search`]'s.
pub fn commands() -> Commands {
    let mut c = Commands::new(Socket::Query);
    c.add("motion", motion).add("motions", motions).add("takes", takes).add("devices", devices).add("poll", poll);
    c.add("export", export);
    c.add("search", search::search)
        .add("search.like", search::search_like)
        .add("search.key", search::search_key)
        .add("words", search::words)
        .add("dictionary", search::dictionary);
    c
}

fn motion(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["motion", "frames"])?;
    // The motion's id is `motion`; without it, an integer request `id` names the motion
    // (`{"cmd":"motion","id":12}`), and is echoed as always.
    let id = match (c.req.opt_u64("motion")?, c.req.id.as_ref().and_then(|v| v.as_u64())) {
        (Some(m), _) | (None, Some(m)) => MotionId(m),
        (None, None) => {
            return Err(ProtoError::bad_argument(
                "motion: give the basic motion's id as \"motion\" (or as an integer request \"id\")",
            ))
        }
    };
    let kind = c.req.opt_choice("frames", &["raw", "standardized"])?.and_then(Kind::parse);
    let store = &c.ctx.store;
    let m = store.motion(id).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoMotion(id)))?;
    let history: Vec<Value> = store.name_history(id).map_err(ProtoError::from)?.iter().map(json::name_entry).collect();
    let mut f = fields! { "motion" => json::motion(&m), "history" => history };
    let take =
        || store.take(m.take).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoTake(m.take)));
    // Sensors are labelled with the take's own site map.
    match kind {
        None => {}
        Some(Kind::Raw) => {
            let take = take()?;
            let frames = range::raw_frames(store, m.take, m.start, m.end)?;
            f.insert("kind".into(), Value::from("raw"));
            f.insert("frames".into(), json::raw_frames_value(&frames, &take.sites));
        }
        Some(Kind::Standardized) => {
            let take = take()?;
            let cfg = c.ctx.pipeline();
            let frames = Standardized::range(store, &take, m.start, m.end, cfg.upper_frame, &c.ctx.model)?;
            f.insert("kind".into(), Value::from("standardized"));
            f.insert("frames".into(), json::std_frames_value(&frames, &take.sites));
        }
    }
    Ok(Reply::new("MOTION", f))
}

fn motions(c: &Call<'_>) -> CmdResult {
    let r = c.req;
    r.allow(&["take", "name", "part", "cursor", "limit"])?;
    let take = r.opt_u64("take")?.map(TakeId);
    let name = r.opt_str("name")?;
    let part = r.opt_part("part")?;
    let cursor = r.opt_u64("cursor")?.unwrap_or(0);
    let limit = r.opt_u64("limit")?.unwrap_or(DEFAULT_LIMIT);
    if !(1..=MAX_LIMIT).contains(&limit) {
        return Err(ProtoError::bad_argument(format!("motions: \"limit\" is {limit}; it must be 1 to {MAX_LIMIT}")));
    }
    let store = &c.ctx.store;
    let keep = |m: &MotionRecord| {
        m.id.0 > cursor && name.is_none_or(|n| m.name.as_deref() == Some(n)) && part.is_none_or(|p| m.part == p)
    };
    let mut out: Vec<MotionRecord> = Vec::new();
    match take {
        Some(t) => {
            store.take(t).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoTake(t)))?;
            for m in store.motions_of_take(t).map_err(ProtoError::from)? {
                if keep(&m) {
                    out.push(m);
                    if out.len() as u64 > limit {
                        break;
                    }
                }
            }
        }
        None => {
            for m in store.all_motions().map_err(ProtoError::from)? {
                let m = m.map_err(ProtoError::from)?;
                if keep(&m) {
                    out.push(m);
                    if out.len() as u64 > limit {
                        break;
                    }
                }
            }
        }
    }
    let more = out.len() as u64 > limit;
    out.truncate(limit as usize);
    let next = if more { out.last().map(|m| m.id.0) } else { None };
    Ok(Reply::new("MOTIONS", fields! { "motions" => out.iter().map(json::motion).collect::<Vec<_>>(), "next" => next }))
}

fn takes(c: &Call<'_>) -> CmdResult {
    c.req.allow(&[])?;
    let takes = c.ctx.store.takes().map_err(ProtoError::from)?;
    Ok(Reply::new("TAKES", fields! { "takes" => takes.iter().map(json::take).collect::<Vec<_>>() }))
}

fn devices(c: &Call<'_>) -> CmdResult {
    c.req.allow(&[])?;
    let t = &c.ctx.config.tracker;
    let s = c.ctx.link.snapshot();
    let rate = c.ctx.capture.shared.frame_rate();
    Ok(Reply::new(
        "DEVICES",
        fields! {
            "devices" => [serde_json::json!({
                "protocol": t.protocol.name(),
                "port": t.port,
                "sensors": t.sensors,
                "mode": t.mode,
                "connected": s.connected,
                "frame_rate": (rate * 1000.0).round() / 1000.0,
                "configured_fps": t.fps,
                "link_utilization": (s.utilization * 1e4).round() / 1e4,
                "frames": s.frames,
                "discarded_bytes": s.discarded_bytes,
                "rejected_records": s.rejected_records,
                "saturated_samples": s.saturated_samples,
                "implausible_samples": s.implausible_samples,
                "reconnects": s.reconnects,
                "startups": s.startups,
                "resumes": s.resumes,
                "assumed": s.assumed,
                "overflow": s.overflow,
                "last_error": s.last_error,
            })],
        },
    ))
}

fn poll(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["frames"])?;
    let kind = c.req.opt_choice("frames", &["raw", "standardized"])?.and_then(Kind::parse).unwrap_or(Kind::Raw);
    let latest = c.ctx.capture.shared.latest();
    let frame = latest.as_ref().map(|l| json::frame_value(l, kind, &c.ctx.sites));
    let age_ms = latest.map(|l| utc_now_ms() - l.ms);
    if frame.as_ref().is_some_and(|f| f.is_null()) {
        return Err(ProtoError::new(Code::Internal, "poll: the latest frame could not be written as JSON"));
    }
    Ok(Reply::new(
        "POLL",
        fields! {
            "time" => rfc3339_ms(utc_now_ms()),
            "connected" => c.ctx.link.snapshot().connected,
            "age_ms" => age_ms,
            "frame" => frame,
        },
    ))
}

/// The most frames one `export` reads (one hour at 30 fps): the daemon holds them while it
/// writes the text, and writes it again for each page.
pub const MAX_EXPORT_FRAMES: u64 = 108_000;
/// The text one `export` reply carries (bytes): the default, and the bounds of `"limit"`.
pub const EXPORT_PAGE: u64 = 4 << 20;
pub const MIN_EXPORT_PAGE: u64 = 64 << 10;
pub const MAX_EXPORT_PAGE: u64 = 16 << 20;
/// The most motions one `export` lists.
pub const MAX_EXPORT_MOTIONS: usize = 100;

/// `export {take, from?, to?} | {motion} | {motions}`, `format?`, `frame?`, `offset?`,
/// `limit?`: the files `buyofu export --db` writes, their text in the reply (the daemon
/// writes no file a client names). One take range or motion comes in pages of whole lines
/// (`offset`: 0 or the page's `next`); a list of motions in one reply, every file whole.
fn export(c: &Call<'_>) -> CmdResult {
    let r = c.req;
    r.allow(&["take", "from", "to", "motion", "motions", "format", "frame", "offset", "limit"])?;
    let bad = |msg: String| ProtoError::bad_argument(format!("export: {msg}"));
    let format = match r.opt_str("format")? {
        None => Format::Bvh,
        Some(s) => s.parse::<Format>().map_err(|e| bad(format!("\"format\": {e}")))?,
    };
    let kind = match r.opt_str("frame")? {
        None => FrameKind::Raw,
        Some(s) => s.parse::<FrameKind>().map_err(|e| bad(format!("\"frame\": {e}")))?,
    };
    let limit = r.opt_u64("limit")?.unwrap_or(EXPORT_PAGE);
    if !(MIN_EXPORT_PAGE..=MAX_EXPORT_PAGE).contains(&limit) {
        return Err(bad(format!("\"limit\" is {limit} bytes; it must be {MIN_EXPORT_PAGE} to {MAX_EXPORT_PAGE}")));
    }
    let offset = r.opt_u64("offset")?;
    let (take, from, to, motion) = (r.opt_u64("take")?, r.opt_u64("from")?, r.opt_u64("to")?, r.opt_u64("motion")?);
    if take.is_none() && (from.is_some() || to.is_some()) {
        return Err(bad("\"from\" and \"to\" are frames of a \"take\": give the take".into()));
    }
    let list = export_list(r)?;
    let what: Vec<What> = match (take, motion, list) {
        (Some(t), None, None) => vec![What::Take { take: TakeId(t), from, to }],
        (None, Some(m), None) => vec![What::Motion(MotionId(m))],
        (None, None, Some(ids)) => ids.into_iter().map(What::Motion).collect(),
        _ => {
            return Err(bad(
                "give one of \"take\" (with \"from\" and \"to\" for a range), \"motion\" or \"motions\"".into()
            ))
        }
    };
    let many = r.has("motions");
    if many && offset.is_some() {
        return Err(bad("\"offset\" pages one file (a take, a range or a motion), not a list of motions".into()));
    }
    let store = &c.ctx.store;
    let selections = what.into_iter().map(|w| export::select(store, w)).collect::<Result<Vec<_>, _>>()?;
    let frames: u64 = selections.iter().map(|s| s.to - s.from).sum();
    if frames > MAX_EXPORT_FRAMES {
        let how = if many { "ask for fewer motions at a time" } else { "export it in ranges (\"from\", \"to\")" };
        return Err(ProtoError::new(
            Code::TooLarge,
            format!("export: {frames} frames asked for; one export reads at most {MAX_EXPORT_FRAMES}: {how}"),
        ));
    }
    let cfg = c.ctx.pipeline();
    let mut files = Vec::with_capacity(selections.len());
    let mut bytes = 0u64;
    for sel in &selections {
        let f = export::SiteFrames::read(store, sel, kind, &cfg, &c.ctx.model)?;
        let page = if many {
            export::page(&f, format, 0, usize::MAX)?
        } else {
            export::page(&f, format, offset.unwrap_or(0), limit as usize)?
        };
        bytes += page.text.len() as u64;
        if many && bytes > limit {
            return Err(ProtoError::new(
                Code::TooLarge,
                format!(
                    "export: the {} files come to more than {limit} bytes (\"limit\"): ask for them one at a time, each in pages",
                    selections.len()
                ),
            ));
        }
        files.push(serde_json::json!({
            "file": export::file_name(sel, format),
            "take": sel.take.id.0,
            "frames": [sel.from, sel.to],
            "motion": sel.motion.as_ref().map(|m| m.id.0),
            "bytes": page.bytes,
            "offset": page.offset,
            "next": page.next,
            "text": page.text,
        }));
    }
    Ok(Reply::new("EXPORT", fields! { "format" => format.extension(), "frame" => kind.to_string(), "files" => files }))
}

/// `"motions"` of `export`: 1 to [`MAX_EXPORT_MOTIONS`] motion ids.
fn export_list(r: &super::protocol::Request) -> Result<Option<Vec<MotionId>>, ProtoError> {
    let Some(v) = r.args.get("motions").filter(|v| !v.is_null()) else { return Ok(None) };
    let bad = || {
        ProtoError::bad_argument(format!(
            "export: \"motions\" must be an array of 1 to {MAX_EXPORT_MOTIONS} motion ids (non-negative integers)"
        ))
    };
    let ids = v.as_array().ok_or_else(bad)?;
    if ids.is_empty() || ids.len() > MAX_EXPORT_MOTIONS {
        return Err(bad());
    }
    ids.iter().map(|i| i.as_u64().map(MotionId).ok_or_else(bad)).collect::<Result<Vec<_>, _>>().map(Some)
}
