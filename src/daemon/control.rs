//! The control socket's commands (operators): takes, marks, names, calibration, status,
//! re-keying, flush. Everything that changes capture goes through the pipeline thread
//! ([`Op`]); what only touches the database (naming a motion, purging, discarding a take
//! that is not open) is done here, on the blocking pool.

use super::call::{Call, Commands, Socket};
use super::capture::uncalibrated_warning;
use super::event::{CaptureHandle, Done, Op, Status};
use super::json;
use super::naming;
use super::protocol::{CmdResult, ProtoError, Reply};
use crate::escape::escaped;
use crate::fields;
use crate::key::KeyParams;
use crate::store::{MotionId, StoreError, TakeId};
use crate::time::{rfc3339_ms, utc_now_ms};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// The control socket's commands. `dictionary.rebuild` is the search module's
/// ([`super::search::dictionary_rebuild`]); naming updates the dictionary and the index
/// through [`super::catalog::Catalog`] (see `name`).
pub fn commands() -> Commands {
    let mut c = Commands::new(Socket::Control);
    c.add("take.start", take_start)
        .add("take.stop", take_stop)
        .add("take.discard", take_discard)
        .add("take.purge", take_purge)
        .add("mark", mark)
        .add("name", name)
        .add("calibrate", calibrate)
        .add("status", status)
        .add("rekey", rekey)
        .add("flush", flush)
        .add("dictionary.rebuild", super::search::dictionary_rebuild);
    c
}

/// A take left the searchable motions (discarded or purged): the index and the dictionary
/// follow. The take's state is already changed, so a failure here is the daemon's fault.
fn hide_take(c: &Call<'_>, take: TakeId) -> Result<(), ProtoError> {
    c.ctx.catalog.hide_take(&c.ctx.store, take).map(|_| ()).map_err(ProtoError::internal)
}

fn capture<'a>(c: &Call<'a>) -> &'a CaptureHandle {
    &c.ctx.capture
}

fn take_start(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["actor", "label"])?;
    let actor = c.req.str("actor")?.trim().to_string();
    let label = c.req.opt_str("label")?.map(str::to_string);
    let done = capture(c).call(Op::TakeStart { actor, label, uid: c.uid }, CaptureHandle::TIMEOUT)?;
    Ok(render("take.start", done, c))
}

fn take_stop(c: &Call<'_>) -> CmdResult {
    c.req.allow(&[])?;
    let done = capture(c).call(Op::TakeStop, CaptureHandle::TIMEOUT)?;
    Ok(render("take.stop", done, c))
}

fn take_discard(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["take"])?;
    let take = TakeId(c.req.u64("take")?);
    if capture(c).shared.open_take() == Some(take) {
        let done = capture(c).call(Op::Discard { take }, CaptureHandle::TIMEOUT)?;
        hide_take(c, take)?;
        return Ok(render("take.discard", done, c));
    }
    let rec = c.ctx.store.discard_take(take).map_err(ProtoError::from)?;
    if capture(c).shared.open_take() == Some(take) {
        // Cannot happen (ids are never reused), but never leave a writer on a discarded take.
        let done = capture(c).call(Op::Discard { take }, CaptureHandle::TIMEOUT)?;
        hide_take(c, take)?;
        return Ok(render("take.discard", done, c));
    }
    hide_take(c, take)?;
    tracing::info!("take {take} discarded by uid {:?}", c.uid);
    Ok(Reply::ack("take.discard", fields! { "take" => take.0, "state" => rec.state.name(), "frames" => rec.frames }))
}

fn take_purge(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["take"])?;
    let take = TakeId(c.req.u64("take")?);
    let rec =
        c.ctx.store.take(take).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoTake(take)))?;
    let motions = c.ctx.store.motions_of_take(take).map(|m| m.len()).unwrap_or(0);
    c.ctx.store.purge_take(take).map_err(ProtoError::from)?;
    hide_take(c, take)?;
    tracing::warn!("take {take} purged by uid {:?}: {} frames and {motions} motions deleted", c.uid, rec.frames);
    Ok(Reply::ack("take.purge", fields! { "take" => take.0, "frames" => rec.frames, "motions" => motions }))
}

fn mark(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["part"])?;
    let part = c.req.opt_part("part")?;
    let done = capture(c).call(Op::Mark { part }, CaptureHandle::TIMEOUT)?;
    Ok(render("mark", done, c))
}

fn name(c: &Call<'_>) -> CmdResult {
    let r = c.req;
    if r.has("motion") {
        r.allow(&["motion", "name"])?;
        let id = MotionId(r.u64("motion")?);
        let name = r.str("name")?.trim().to_string();
        let store = &c.ctx.store;
        let before =
            store.motion(id).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoMotion(id)))?;
        let ms = utc_now_ms();
        // Through the dictionary: it subtracts the old name's counts before adding the new
        // one's, which needs the old name, so it must see the change before the store does.
        c.ctx.catalog.name_motion(store, id, &name, c.uid, ms).map_err(ProtoError::from)?;
        let history = store.name_history(id).map_err(ProtoError::from)?;
        let rec =
            store.motion(id).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoMotion(id)))?;
        c.ctx.catalog.committed(&[rec]);
        tracing::debug!("motion {id} named \"{}\" by uid {:?}", escaped(&name), c.uid);
        return Ok(Reply::ack(
            "name",
            fields! {
                "motion" => id.0, "name" => name, "previous" => before.name, "named" => rfc3339_ms(ms),
                "history" => history.len(),
            },
        ));
    }
    if !r.has("take") {
        return Err(ProtoError::bad_argument(
            "name: give \"motion\" and \"name\" (to name one basic motion), or \"take\", \"from\", \"to\" and \
             \"name\" (to name a range of a take's frames, end exclusive)",
        ));
    }
    r.allow(&["take", "part", "from", "to", "name"])?;
    let take = TakeId(r.u64("take")?);
    let part = r.opt_part("part")?;
    let (from, to) = (r.u64("from")?, r.u64("to")?);
    let name = r.str("name")?.trim().to_string();
    // Refused before anything is cut: the dictionary could not use it.
    crate::name::Name::parse(&name, None)
        .map_err(|e| ProtoError::bad_argument(format!("name: the name '{name}' cannot be used: {e}")))?;
    if to < from.saturating_add(2) {
        return Err(ProtoError::bad_argument(format!(
            "name: frames {from}..{to} (end exclusive) hold fewer than the 2 frames a key needs"
        )));
    }
    let store = &c.ctx.store;
    store.take(take).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoTake(take)))?;
    let open = capture(c).shared.open_take() == Some(take);
    let done = if open {
        let op = Op::NameRange { take, part, from, to, name: name.clone(), uid: c.uid };
        capture(c).call(op, CaptureHandle::TIMEOUT)?
    } else {
        Done::RangeStored
    };
    let reply = if let Done::RangeStored = done {
        // Every frame of the range is stored (the open take's were just written).
        let rec =
            store.take(take).map_err(ProtoError::from)?.ok_or_else(|| ProtoError::from(StoreError::NoTake(take)))?;
        let cfg = c.ctx.pipeline();
        let mut stored = naming::name_range(store, &rec, part, from, to, &name, c.uid, &cfg, &c.ctx.model)?;
        let ids: Vec<u64> = stored.iter().map(|m| m.id.0).collect();
        c.ctx.publisher.motions(&mut stored);
        Reply::ack(
            "name",
            fields! {
                "take" => take.0, "part" => part.map(|p| p.name()), "frames" => [from, to], "name" => name,
                "pending" => false, "motions" => ids,
            },
        )
    } else {
        render("name", done, c)
    };
    tracing::debug!("take {take} frames {from}..{to} named \"{}\" by uid {:?}", escaped(&name), c.uid);
    Ok(reply)
}

fn calibrate(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["actor"])?;
    let actor = c.req.str("actor")?.trim().to_string();
    let wait = Duration::from_secs_f64(c.ctx.config.capture.calibration_timeout_s) + Duration::from_secs(5);
    let done = capture(c).call(Op::Calibrate { actor, uid: c.uid }, wait)?;
    Ok(render("calibrate", done, c))
}

fn status(c: &Call<'_>) -> CmdResult {
    c.req.allow(&[])?;
    let done = capture(c).call(Op::Status, CaptureHandle::TIMEOUT)?;
    Ok(render("status", done, c))
}

fn flush(c: &Call<'_>) -> CmdResult {
    c.req.allow(&[])?;
    let done = capture(c).call(Op::Flush, CaptureHandle::TIMEOUT)?;
    Ok(render("flush", done, c))
}

fn rekey(c: &Call<'_>) -> CmdResult {
    c.req.allow(&["n", "m"])?;
    let (n, m) = (c.req.u64("n")?, c.req.u64("m")?);
    let params = KeyParams::new(n.min(usize::MAX as u64) as usize, m.min(255) as u8)
        .map_err(|e| ProtoError::bad_argument(format!("rekey: {e}")))?;
    capture(c).call(Op::BeginRekey, CaptureHandle::TIMEOUT)?;
    let cfg = c.ctx.pipeline();
    let ranges = cfg.ranges_or_default(&c.ctx.model);
    let mut last = Instant::now();
    let started = Instant::now();
    let result = crate::rekey::rekey(&c.ctx.store, params, ranges, &cfg, &c.ctx.model, |done, total| {
        if last.elapsed() >= Duration::from_millis(100) || done == total {
            last = Instant::now();
            c.push(Reply::new("PROGRESS", fields! { "cmd" => "rekey", "done" => done, "total" => total }));
        }
    });
    let ok = result.is_ok();
    let end = capture(c).call(Op::EndRekey { params: ok.then_some(params) }, CaptureHandle::TIMEOUT);
    // Keys changed (even a failed re-keying may have rewritten some): index and dictionary
    // are rebuilt under the parameters in force.
    let reloaded = c.ctx.catalog.reload(&c.ctx.store).map_err(ProtoError::internal);
    let report = result.map_err(|e| ProtoError::internal(format!("rekey: {e}")))?;
    end?;
    reloaded?;
    tracing::info!("re-keyed with n = {n}, m = {m} by uid {:?}: {report:?}", c.uid);
    Ok(Reply::ack(
        "rekey",
        fields! {
            "n" => n, "m" => m, "takes" => report.takes, "motions" => report.motions, "skipped" => report.skipped,
            "seconds" => (started.elapsed().as_secs_f64() * 1000.0).round() / 1000.0,
        },
    ))
}

/// The pipeline thread's typed answer as the reply to `cmd` (docs/PROTOCOL.md).
fn render(cmd: &str, done: Done, c: &Call<'_>) -> Reply {
    let ms = |t: i64| rfc3339_ms(t);
    match done {
        Done::Ack | Done::RangeStored => Reply::ack(cmd, Default::default()),
        Done::TakeStarted(t) => {
            let mut f = fields! {
                "take" => t.take.0, "actor" => t.actor, "label" => t.label, "started" => ms(t.started_ms),
                "calibrated" => t.calibrated, "connected" => t.connected,
            };
            if !t.calibrated {
                f.insert("warning".into(), Value::String(uncalibrated_warning(&t.actor)));
            }
            if !t.connected {
                f.insert("device".into(), "the tracker is not connected: frames are stored when it comes".into());
            }
            Reply::ack(cmd, f)
        }
        Done::TakeStopped(None) => Reply::ack(cmd, fields! { "take" => Value::Null }),
        Done::TakeStopped(Some(t)) => Reply::ack(
            cmd,
            fields! {
                "take" => t.take.0, "state" => t.state.name(), "frames" => t.frames, "motions" => t.motions,
                "gaps" => t.gaps, "stopped" => t.stopped_ms.map(ms),
                "unnamed" => t.unnamed.iter().map(|(f, to, n)| json!({"frames": [f, to], "name": n})).collect::<Vec<_>>(),
            },
        ),
        Done::Discarded { take, state, frames } => {
            Reply::ack(cmd, fields! { "take" => take.0, "state" => state.name(), "frames" => frames })
        }
        Done::Marked { take, seq, part, motions } => {
            let ids: Vec<u64> = motions.iter().map(|m| m.0).collect();
            Reply::ack(
                cmd,
                fields! { "take" => take.0, "seq" => seq, "part" => part.map(|p| p.name()), "motions" => ids },
            )
        }
        Done::NamePending { take, part, from, to, name } => Reply::ack(
            cmd,
            fields! {
                "take" => take.0, "part" => part.map(|p| p.name()), "frames" => [from, to], "name" => name,
                "pending" => true, "motions" => Vec::<u64>::new(),
            },
        ),
        Done::Calibrated(k) => {
            let mut f = fields! {
                "actor" => k.actor, "calibrated" => ms(k.ms), "calibration" => json::calibration(&k.calibration),
            };
            if let Some((take, from)) = k.cutting {
                f.insert("take".into(), Value::from(take.0));
                f.insert("cutting_from".into(), Value::from(from));
            }
            f.insert("since".into(), Value::String(ms(k.since_ms)));
            Reply::ack(cmd, f)
        }
        Done::Status(s) => status_reply(&s, c),
        Done::Flushed { take, frames } => Reply::ack(cmd, fields! { "take" => take.map(|t| t.0), "frames" => frames }),
    }
}

fn status_reply(s: &Status, c: &Call<'_>) -> Reply {
    let cfg = &c.ctx.config;
    let take = s.take.as_ref().map(|t| {
        let mut o = fields! {
            "id" => t.id.0, "actor" => t.actor, "label" => t.label, "uid" => t.uid, "started" => rfc3339_ms(t.started_ms),
            "frames" => t.frames, "motions" => t.motions, "gaps" => t.gaps, "calibrated" => t.cut_from.is_some(),
            "cutting_from" => t.cut_from,
        };
        if t.cut_from.is_none() {
            o.insert("warning".into(), Value::String(uncalibrated_warning(&t.actor)));
        }
        Value::Object(o)
    });
    let calibrating =
        s.calibrating.as_ref().map(|k| json!({"actor": k.actor, "since": rfc3339_ms(k.since_ms), "last": k.last}));
    let actors: Vec<Value> =
        s.actors.iter().map(|(a, ms, uid)| json!({"actor": a, "calibrated": rfc3339_ms(*ms), "uid": uid})).collect();
    let rate = (capture(c).shared.frame_rate() * 1000.0).round() / 1000.0;
    Reply::new(
        "STATUS",
        fields! {
            "device" => json!({
                "protocol": cfg.tracker.protocol.name(),
                "port": cfg.tracker.port,
                "connected": c.ctx.link.snapshot().connected,
                "frame_rate": rate,
            }),
            "take" => take,
            "calibrating" => calibrating,
            "actors" => actors,
            "rekeying" => s.rekeying,
            "frames_seen" => s.frames_seen,
            "watchers" => c.ctx.events.receiver_count(),
            "params" => json!({"n": s.n, "m": s.m}),
            "boundaries" => s.boundaries,
            "db" => cfg.daemon.db.display().to_string(),
            "uptime_s" => s.uptime_s,
            "last_error" => s.last_error,
        },
    )
}
