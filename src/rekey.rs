//! Re-keying: every key recomputed from the raw frames with new `n` and `m`, keeping the
//! motions' ids, boundaries and names (raw first makes this possible).

use crate::frame::Frame;
use crate::key::{self, KeyParams, Ranges};
use crate::pipeline::PipelineConfig;
use crate::site::SiteMap;
use crate::standardize::{StandardModel, Standardizer, StdFrame};
use crate::store::{Store, StoreError, TakeState};

#[derive(Debug, thiserror::Error)]
pub enum RekeyError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Key(#[from] key::KeyError),
}

/// What a re-keying did.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RekeyReport {
    pub takes: usize,
    pub motions: usize,
    /// Motions left with their old key: their take has no calibration or no frames there.
    pub skipped: usize,
}

/// Recomputes every motion's key with `params` and `ranges`, then records them in the
/// store's meta. `progress(done, total)` counts motions.
pub fn rekey(
    store: &Store,
    params: KeyParams,
    ranges: Ranges,
    cfg: &PipelineConfig,
    model: &StandardModel,
    mut progress: impl FnMut(usize, usize),
) -> Result<RekeyReport, RekeyError> {
    let total = store.motion_count();
    let mut report = RekeyReport::default();
    let mut done = 0;
    for take in store.takes()? {
        let motions = store.motions_of_take(take.id)?;
        if motions.is_empty() || take.state == TakeState::Open {
            continue;
        }
        report.takes += 1;
        let Some(cal) = take.calibration else {
            report.skipped += motions.len();
            continue;
        };
        let mut std = Standardizer::new(model, cal, &SiteMap::default(), cfg.upper_frame);
        let mut first = None;
        let mut frames: Vec<StdFrame> = Vec::new();
        for r in store.frames(take.id) {
            let (seq, f): (u64, Frame) = r?;
            let base = *first.get_or_insert(seq);
            let i = (seq - base) as usize;
            frames.resize(i + 1, StdFrame::default());
            std.standardize(&f, &mut frames[i]);
        }
        let base = first.unwrap_or(0);
        for m in motions {
            done += 1;
            let get =
                |s: u64, site| frames.get(s.wrapping_sub(base) as usize).map(|f| *f.get(site)).unwrap_or_default();
            let sites = cfg.sites.of(m.part);
            match key::key_of(get, m.start, m.end.saturating_sub(1), m.part, sites, &ranges, params) {
                Ok((k, values)) if m.end > m.start + 1 => {
                    store.replace_key(m.id, k, values)?;
                    report.motions += 1;
                }
                _ => report.skipped += 1,
            }
            progress(done, total);
        }
    }
    store.set_params(params, ranges)?;
    store.flush()?;
    Ok(report)
}
