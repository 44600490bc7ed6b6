//! Naming a range of a take's *stored* frames (a closed take, or frames already written in
//! the open one) as basic motions. Reading, standardizing and keying the range is
//! [`crate::range`]'s, so a range cut here gets the key the live pipeline would give it.

use super::protocol::{Code, ProtoError};
use crate::part::Part;
use crate::pipeline::PipelineConfig;
use crate::range::Standardized;
use crate::standardize::StandardModel;
use crate::store::{BoundarySource, MotionRecord, NameEntry, NewMotion, Store, StoreError, TakeRecord, TakeState};

/// Storing a cut range failed under the daemon: internal.
fn database(e: StoreError) -> ProtoError {
    ProtoError::internal(format!("database: {e}"))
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
    let frames = Standardized::range(store, take, from, to, cfg.upper_frame, model)?;
    let mut cut = Vec::new();
    for p in Part::ALL.into_iter().filter(|p| part.is_none_or(|q| q == *p)) {
        match frames.key(from, to, p, cfg.sites.of(p), &ranges, params) {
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
            .map_err(database)?;
        out.push(rec);
    }
    store.flush().map_err(database)?;
    Ok(out)
}
