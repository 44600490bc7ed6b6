//! The query socket's commands (downstream programs): motions, takes, devices, the
//! latest frame, and the searches ([`super::search`]). `watch` is handled by the
//! connection itself ([`super::watch`]). Every command here only reads (a search may catch
//! the stored motion-word dictionary up with motions named since).

use super::call::{Call, Commands, Socket};
use super::json::{self, Kind};
use super::protocol::{CmdResult, Code, ProtoError, Reply, DEFAULT_LIMIT, MAX_LIMIT};
use super::search;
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
                "reconnects": s.reconnects,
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
