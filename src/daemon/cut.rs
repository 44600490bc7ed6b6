//! Basic motions and frames from a take's *stored* raw frames: naming a range of a closed
//! take (or of frames already written in the open one), and the frames of `motion`.
//! Standardization and keying are the pipeline's own ([`Standardizer`], [`key::key_of`]),
//! so a range cut here gets the key the live pipeline would give it.

use super::protocol::{Code, ProtoError};
use crate::frame::Frame;
use crate::key;
use crate::part::Part;
use crate::pipeline::PipelineConfig;
use crate::standardize::{StandardModel, Standardizer, StdFrame};
use crate::store::{BoundarySource, MotionRecord, NameEntry, NewMotion, Store, TakeId, TakeRecord, TakeState};

fn store_err(e: impl std::fmt::Display) -> ProtoError {
    ProtoError::internal(format!("database: {e}"))
}

/// The raw frames `[from, to)` of a take, every one of them.
pub fn raw_frames(store: &Store, take: TakeId, from: u64, to: u64) -> Result<Vec<(u64, Frame)>, ProtoError> {
    let mut out = Vec::with_capacity(to.saturating_sub(from).min(1 << 16) as usize);
    for r in store.frames_from(take, from) {
        let (seq, f) = r.map_err(store_err)?;
        if seq < from {
            continue;
        }
        if seq >= to {
            break;
        }
        if seq != from + out.len() as u64 {
            return Err(ProtoError::new(
                Code::BadArgument,
                format!("take {take} has no frame {} (stored frames jump to {seq})", from + out.len() as u64),
            ));
        }
        out.push((seq, f));
    }
    if (out.len() as u64) < to - from {
        let have = store.frame_count(take).map_err(store_err)?;
        return Err(ProtoError::bad_argument(format!(
            "take {take} has {have} stored frames (0..{have}); frames {from}..{to} lie beyond"
        )));
    }
    Ok(out)
}

/// The frames `[from, to)` of a take, standardized with its calibration and its own site
/// map (not the configuration's: it may have changed since the take was captured).
pub fn std_frames(
    store: &Store,
    take: &TakeRecord,
    from: u64,
    to: u64,
    cfg: &PipelineConfig,
    model: &StandardModel,
) -> Result<Vec<(u64, StdFrame)>, ProtoError> {
    let Some(cal) = take.calibration else {
        return Err(ProtoError::new(
            Code::NotCalibrated,
            format!("take {} (actor {}) has no calibration: its frames cannot be standardized", take.id, take.actor),
        ));
    };
    let mut std = Standardizer::new(model, cal, &take.sites, cfg.upper_frame);
    let raw = raw_frames(store, take.id, from, to)?;
    let mut out = Vec::with_capacity(raw.len());
    for (seq, f) in &raw {
        let mut s = StdFrame::default();
        std.standardize(f, &mut s);
        out.push((*seq, s));
    }
    Ok(out)
}

/// Cuts `[from, to)` of a take's stored frames as named basic motions (one part, or all
/// five), and stores them, flushed. The take must not be discarded.
#[allow(clippy::too_many_arguments)]
pub fn name_range(
    store: &Store,
    take: &TakeRecord,
    part: Option<Part>,
    from: u64,
    to: u64,
    name: &str,
    uid: Option<u32>,
    cfg: &PipelineConfig,
    model: &StandardModel,
) -> Result<Vec<MotionRecord>, ProtoError> {
    if take.state == TakeState::Discarded {
        return Err(ProtoError::new(
            Code::BadState,
            format!("take {} is discarded: its frames cannot be named", take.id),
        ));
    }
    let params = cfg.key_params().map_err(ProtoError::internal)?;
    let ranges = cfg.ranges_or_default(model);
    let frames = std_frames(store, take, from, to, cfg, model)?;
    let get = |s: u64, site| frames.get(s.wrapping_sub(from) as usize).map(|(_, f)| *f.get(site)).unwrap_or_default();
    let mut cut = Vec::new();
    for p in Part::ALL.into_iter().filter(|p| part.is_none_or(|q| q == *p)) {
        match key::key_of(get, from, to - 1, p, cfg.sites.of(p), &ranges, params) {
            Ok(k) => cut.push((p, k)),
            Err(e) if part.is_some() => {
                return Err(ProtoError::bad_argument(format!("frames {from}..{to} of take {}: {e}", take.id)))
            }
            Err(e) => tracing::debug!("take {} {p} {from}..{to}: {e}", take.id),
        }
    }
    if cut.is_empty() {
        return Err(ProtoError::bad_argument(format!(
            "frames {from}..{to} of take {}: no part has valid samples to key",
            take.id
        )));
    }
    let ms = crate::time::utc_now_ms();
    let mut out = Vec::with_capacity(cut.len());
    for (p, (k, values)) in cut {
        let entry = NameEntry { name: name.to_string(), uid, ms };
        let rec = store
            .insert_motion(NewMotion {
                take: take.id,
                part: p,
                start: from,
                end: to,
                source: BoundarySource::Label,
                key: k,
                values,
                name: Some(entry),
            })
            .map_err(store_err)?;
        out.push(rec);
    }
    store.flush().map_err(store_err)?;
    Ok(out)
}
